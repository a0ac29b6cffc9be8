"""Offline switches for ultralytics: no network, no pip, no settings frozen in the user's home.

Call :func:`ensure_offline` before ``ultralytics`` is imported anywhere in the project (importing
``pipeline.yolo`` does it). Ultralytics reads ``YOLO_OFFLINE``, ``YOLO_AUTOINSTALL`` and ``YOLO_CONFIG_DIR`` once, at
its own import, so setting them later has no effect.
"""
from __future__ import annotations

import json
import logging
import os
import shutil
import sys
from pathlib import Path

log = logging.getLogger(__name__)

# Logger integrations that default on when their package is installed (dvclive would create DVC experiment refs
# inside `dvc repro`); `sync` and `hub` phone home. Keys missing from this ultralytics release are skipped.
_SETTINGS_OFF = ("sync", "dvc", "mlflow", "comet", "clearml", "raytune", "tensorboard", "wandb", "neptune", "hub")
# check_font() looks for exactly these names in USER_CONFIG_DIR before making an HTTP HEAD request.
_FONT_NAMES = ("Arial.ttf", "Arial.Unicode.ttf")

_done: Path | None = None


def _project_paths(root: Path) -> dict[str, str]:
    """Settings paths ultralytics would otherwise derive from its own install location (e.g. runs under ~/.pyenv)."""
    return {
        "datasets_dir": str(root / "data"),
        "weights_dir": str(root / ".cache" / "weights"),
        "runs_dir": str(root / "runs"),
    }


def _preseed_settings(file: Path, paths: dict[str, str]) -> None:
    """Write the keys we care about before ultralytics first creates settings.json.

    Ultralytics reads its settings (and freezes RUNS_DIR/DATASETS_DIR from them) at import, so values set only after
    import would apply from the next process on. A partial file is completed with ultralytics' defaults at import
    (it logs one schema warning then), keeping our values.
    """
    if file.exists():
        return
    file.parent.mkdir(parents=True, exist_ok=True)
    tmp = file.with_name(f".{file.name}.{os.getpid()}")
    tmp.write_text(json.dumps({**paths, **{k: False for k in _SETTINGS_OFF}}, indent=2), encoding="utf-8")
    os.replace(tmp, file)


def _repo_root() -> Path:
    """The repository root: the package's parent in an editable checkout, else the working directory."""
    root = Path(__file__).resolve().parents[2]
    return root if (root / "pyproject.toml").is_file() else Path.cwd()


def _install_fonts(config_dir: Path) -> None:
    """Put matplotlib's DejaVuSans where check_font() looks, under both names it asks for, so nothing is fetched."""
    missing = [config_dir / name for name in _FONT_NAMES if not (config_dir / name).is_file()]
    if not missing:
        return
    import matplotlib  # MPLCONFIGDIR is set by now, so this does not touch the user's home

    src = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
    if not src.is_file():
        log.warning("no %s to stand in for Arial; ultralytics may try to download its font", src)
        return
    for dst in missing:
        tmp = dst.with_name(f".{dst.name}.{os.getpid()}")  # write then rename: parallel stages may race here
        shutil.copyfile(src, tmp)
        os.replace(tmp, dst)


def ensure_offline(workdir: Path | None = None) -> Path:
    """Set the project's offline switches, then import ultralytics and turn its integrations off. Idempotent.

    Only the first call acts (a later ``workdir`` is ignored). An existing ``YOLO_CONFIG_DIR`` (or other switch) in
    the environment is respected.

    Args:
        workdir: directory that holds ``.cache/`` (default: the repository root).

    Returns:
        The ultralytics user config directory in use (``$YOLO_CONFIG_DIR/Ultralytics``).
    """
    global _done
    if _done is not None:
        return _done
    late = "ultralytics" in sys.modules and "YOLO_CONFIG_DIR" not in os.environ
    root = Path(workdir if workdir is not None else _repo_root()).resolve()
    cache = root / ".cache"
    own_config = "YOLO_CONFIG_DIR" not in os.environ  # only then do we also own the settings' paths
    os.environ.setdefault("YOLO_OFFLINE", "1")  # is_online() -> False: no DNS probes, no online checks
    os.environ.setdefault("YOLO_AUTOINSTALL", "0")  # check_requirements must never pip-install into the env
    os.environ.setdefault("YOLO_CONFIG_DIR", str(cache / "ultralytics"))  # settings.json stays in the project
    os.environ.setdefault("MPLCONFIGDIR", str(cache / "matplotlib"))
    for key in ("YOLO_CONFIG_DIR", "MPLCONFIGDIR"):
        Path(os.environ[key]).mkdir(parents=True, exist_ok=True)
    if late:
        log.warning(
            "ultralytics was imported before pipeline.yolo.offline.ensure_offline(): its online/autoinstall "
            "flags and config dir were already fixed; import pipeline.yolo first"
        )

    # Project paths go into settings only when the settings file is the project-local one: after a late import,
    # SETTINGS is the user's home file and must not be pointed at this checkout.
    paths = _project_paths(root) if own_config and not late else {}
    if own_config and not late:
        _preseed_settings(Path(os.environ["YOLO_CONFIG_DIR"]) / "Ultralytics" / "settings.json", paths)

    from ultralytics.utils import SETTINGS, USER_CONFIG_DIR

    want = {**{k: False for k in _SETTINGS_OFF}, **paths}
    change = {k: v for k, v in want.items() if k in SETTINGS and SETTINGS[k] != v}
    if change:  # only write when something changes: every update rewrites settings.json
        SETTINGS.update(change)
    _install_fonts(Path(USER_CONFIG_DIR))
    _done = Path(USER_CONFIG_DIR)
    return _done
