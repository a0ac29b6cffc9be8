"""Records which params keys a stage process really reads (the smoke DAG test's check of the static analysis in
tests/test_architecture.py). Active only with ``PIPELINE_PARAMS_TRACE=<dir>`` and this folder on ``PYTHONPATH``:
each ``python -m pipeline.<stage>`` process then writes ``<dir>/<pid>-<ns>.json`` with its argv and the full keys it got
from a DictConfig (attribute, item or ``.get``), not counting the schema check of ``pipeline.config``."""
import atexit
import json
import os
import sys
import time

_DIR = os.environ.get("PIPELINE_PARAMS_TRACE")
if _DIR:
    from omegaconf import DictConfig

    _seen: set = set()
    _SKIP = {"validate_params", "_expand", "load_params", "_check_override"}  # the schema check reads every key

    def _checking(frame) -> bool:
        """True inside the schema check (``pipeline.config.validate_params`` and what it calls)."""
        while frame is not None:
            if frame.f_code.co_name in _SKIP and frame.f_code.co_filename.endswith("config.py"):
                return True
            frame = frame.f_back
        return False

    def _wrap(name):
        orig = getattr(DictConfig, name)

        def read(self, key, *args, **kwargs):
            value = orig(self, key, *args, **kwargs)
            caller = sys._getframe(1)
            if isinstance(key, str) and "omegaconf" not in caller.f_code.co_filename and not _checking(caller):
                try:
                    _seen.add(self._get_full_key(key))
                except Exception:  # a node without a parent chain: nothing to name
                    pass
            return value

        setattr(DictConfig, name, read)

    for _name in ("__getattr__", "__getitem__", "get"):
        _wrap(_name)

    @atexit.register
    def _write() -> None:
        if sys.argv and os.sep + "pipeline" + os.sep in sys.argv[0]:
            path = os.path.join(_DIR, f"{os.getpid()}-{time.time_ns()}.json")  # pids are reused
            with open(path, "w") as fh:
                json.dump({"argv": sys.argv, "keys": sorted(_seen)}, fh)
