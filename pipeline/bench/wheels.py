"""``python -m pipeline.bench wheels [--dest .whl]``: the wheels the GPU machine lacks for ``pipeline.bench gpu``.

The GPU machine's image (DEVELOPERS.md, *The machine*) has Python 3.12, torch, torchvision, onnx, onnxruntime
(CPU), opencv-python-headless, numpy, scipy, matplotlib, joblib, tqdm, pyyaml, psutil and pytest, and no package
index. What ``pipeline.bench gpu`` imports beyond that travels as wheels in the git-ignored ``.whl/`` of the tree
(carried with ``run``), pinned to ``constraints.txt``, for CPython 3.12 on manylinux x86_64, without dependencies
(the set below is closed by hand and checked by installing it into a clean 3.12 venv next to torch, see the README).

Not in the set, on purpose: polars (ultralytics' only use in a run without plots is reading results.csv back, which
:class:`pipeline.yolo.bench.BenchTrainer` does with ``csv``; its runtime wheel alone is 52 MB), hydra-core and dvc
(never imported on this path), faster-coco-eval (COCO JSON metrics are not computed), lap and trackeval (no
tracking), tensorrt (far over the size limit; the check records it as not available).

A pin without a wheel is built into one (``pip wheel``) when the package is pure Python: antlr4-python3-runtime
4.9.3 is published as a source archive only, and omegaconf 2.3 needs exactly 4.9.*.
"""
from __future__ import annotations

import logging
import re
import subprocess
import sys
import tempfile
from pathlib import Path

log = logging.getLogger(__name__)

# package -> why the GPU check needs it there
WHEELS = {
    "ultralytics": "the trainer, the model and the ONNX exporter",
    "ultralytics-thop": "ultralytics' declared dependency: the FLOPs in model.info() at training setup",
    "onnxslim": "ultralytics' ONNX export with simplify=True (the export stage's setting)",
    "colorama": "onnxslim's dependency missing from the image",
    "omegaconf": "params.yaml (pipeline.config) and the stage functions' DictConfig",
    "antlr4-python3-runtime": "omegaconf's parser runtime (4.9.* exactly)",
}
SOURCE_ONLY = {"antlr4-python3-runtime"}  # pure Python, published without a wheel at the pinned version
LIMIT_MIB = 50.0
PLATFORMS = ("manylinux_2_28_x86_64", "manylinux_2_17_x86_64", "manylinux2014_x86_64")
CONSTRAINTS = Path(__file__).resolve().parents[2] / "constraints.txt"


class WheelError(RuntimeError):
    """A pin that is missing, a download that failed, or a folder over the size limit."""


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def pins(constraints: Path = CONSTRAINTS) -> dict[str, str]:
    """``package==version`` of each of :data:`WHEELS` from ``constraints``."""
    found: dict[str, str] = {}
    for line in constraints.read_text().splitlines():
        m = re.match(r"^([A-Za-z0-9_.\-]+)==([^\s;#]+)", line.strip())
        if m:
            found[_norm(m[1])] = m[2]
    missing = [p for p in WHEELS if _norm(p) not in found]
    if missing:
        raise WheelError(f"{constraints}: no pin for {missing}; add them (see the file's header)")
    return {p: found[_norm(p)] for p in WHEELS}


def _pip(args: list[str]) -> None:
    cmd = [sys.executable, "-m", "pip", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode:
        raise WheelError(f"`{' '.join(cmd)}` failed ({proc.returncode}): {proc.stderr.strip()[-2000:]}")


def fetch(dest: Path, constraints: Path = CONSTRAINTS, limit_mib: float = LIMIT_MIB) -> dict[str, int]:
    """Fill ``dest`` with the pinned wheels (replacing what it held); returns {file name: bytes}. Refuses (and
    leaves ``dest`` untouched) when the set exceeds ``limit_mib``."""
    want = pins(constraints)
    with tempfile.TemporaryDirectory(prefix=".whl.", dir=dest.parent if dest.parent.exists() else None) as td:
        tmp = Path(td)
        binary = [f"{p}=={v}" for p, v in want.items() if p not in SOURCE_ONLY]
        plat = [a for p in PLATFORMS for a in ("--platform", p)]
        _pip(["download", "--no-deps", "--only-binary=:all:", "--python-version", "3.12", "--implementation", "cp",
              *plat, "--dest", str(tmp), *binary])
        for p in SOURCE_ONLY:  # pure Python: the wheel built here is the one every Python 3 takes
            _pip(["wheel", "--no-deps", "--wheel-dir", str(tmp), f"{p}=={want[p]}"])
        files = {f.name: f.stat().st_size for f in sorted(tmp.glob("*.whl"))}
        for p, v in want.items():
            stem = _norm(p).replace("-", "_")
            if not any(_norm(n.split("-")[0]).replace("-", "_") == stem and f"-{v}-" in n for n in files):
                raise WheelError(f"no wheel of {p}=={v} in {sorted(files)}")
        total = sum(files.values())
        if total > limit_mib * 2**20:
            raise WheelError(f"the wheels total {total / 2**20:.1f} MiB, over the {limit_mib:g} MiB limit: {files}")
        dest.mkdir(parents=True, exist_ok=True)
        for old in dest.glob("*.whl"):
            old.unlink()
        for name in files:
            (tmp / name).replace(dest / name)
    return files


def main_wheels(dest: Path) -> int:
    """Fetch into ``dest`` and print the list with sizes and the total; 2 on a refusal."""
    try:
        files = fetch(dest)
    except WheelError as exc:
        log.error("%s", exc)
        return 2
    for name, size in files.items():
        print(f"{size / 2**20:8.2f} MiB  {name}")
    total = sum(files.values())
    print(f"{total / 2**20:8.2f} MiB  total in {dest}/ ({len(files)} wheels; limit {LIMIT_MIB:g} MiB)")
    return 0
