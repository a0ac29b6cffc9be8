"""``python -m pipeline.bench threads``: one whole demo training run with torch on every core against one thread
less (ultralytics' own choice on CPU: ``select_device`` sets ``cpu_count - 1`` threads), in one run.

    python -m pipeline.bench threads [--run rgb] [--epochs 0]

Trains run ``--run`` of the params (the train stage itself, ``python -m pipeline.train`` in a subprocess, on the
packed data of ``data.packed_dir``: run ``dvc repro pack`` first) twice into temporary folders: ``train.cpu_threads``
= ``cpu_count - 1``, then 0 (every core). ``--epochs`` shortens both (0 = the profile's). The faster setting is what
``train.cpu_threads`` should be. Results to ``reports/bench/threads.{json,md}``.
"""
from __future__ import annotations

import logging
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from pipeline.bench.record import machine, write_record

log = logging.getLogger(__name__)


def start_training(cfg: Any, run: str, threads: int, out_dir: Path, epochs: int) -> subprocess.Popen:
    """Start ``python -m pipeline.train --run run`` with ``train.cpu_threads=threads`` into ``out_dir`` (its timing
    record too: a benchmark never touches the committed ones); ``epochs`` > 0 shortens it."""
    c = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    c.train.cpu_threads, c.train.out_dir = int(threads), str(out_dir)
    c.train.timing_dir = str(out_dir / "timing")
    if epochs:
        c.train.epochs = int(epochs)
    out_dir.mkdir(parents=True, exist_ok=True)
    params = out_dir.parent / f"params_{out_dir.name}.yaml"
    OmegaConf.save(c, params)
    return subprocess.Popen([sys.executable, "-m", "pipeline.train", "--params", str(params), "--run", run],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def finish_training(proc: subprocess.Popen) -> None:
    """Wait for a :func:`start_training` process; a failure raises with its stderr's tail."""
    _, err = proc.communicate()
    if proc.returncode:
        raise RuntimeError(f"pipeline.train failed ({proc.returncode}): {err[-3000:]}")


def time_training(cfg: Any, run: str, threads: int, out_dir: Path, epochs: int) -> float:
    """Wall seconds of ``python -m pipeline.train --run run`` with ``train.cpu_threads=threads`` into ``out_dir``."""
    t0 = time.perf_counter()
    finish_training(start_training(cfg, run, threads, out_dir, epochs))
    return time.perf_counter() - t0


def bench_threads(cfg: Any, out: Path, run: str = "rgb", epochs: int = 0) -> dict:
    """Run the benchmark (see the module docstring) and write threads.{json,md} under ``out``."""
    n = os.cpu_count() or 1
    doc: dict[str, Any] = {"machine": machine(cpus=n),
                           "run": run, "profile": str(cfg.get("profile", "")),
                           "epochs": int(epochs or cfg.train.epochs), "imgsz": int(cfg.train.imgsz),
                           "batch": int(cfg.train.batch)}
    with tempfile.TemporaryDirectory(prefix="bench_threads_") as td:
        fewer = max(n - 1, 1)
        log.info("training %s with %d torch thread(s)", run, fewer)
        t_fewer = time_training(cfg, run, fewer, Path(td) / "fewer", epochs)
        log.info("training %s with every core (%d threads)", run, n)
        t_all = time_training(cfg, run, 0, Path(td) / "all", epochs)
    doc.update({"threads_ultralytics_default": fewer, "seconds_ultralytics_default": round(t_fewer, 1),
                "threads_all": n, "seconds_all": round(t_all, 1), "speedup_all_cores": round(t_fewer / t_all, 3),
                "faster": "all cores (train.cpu_threads: 0)" if t_all < t_fewer else f"{fewer} threads"})
    return write_record(doc, out, "threads", "CPU training threads", lambda d: [
        f"Run `{run}` of the `{doc['profile']}` profile, {doc['epochs']} "
        f"epochs at {doc['imgsz']} px, batch {doc['batch']}: the whole train stage, measured in one run of "
        "`python -m pipeline.bench threads`.", "",
        "| torch threads | seconds |", "|---|---|",
        f"| {fewer} (ultralytics' choice: cpu_count - 1) | {t_fewer:.1f} |",
        f"| {n} (every core, `train.cpu_threads: 0`) | {t_all:.1f} |", "",
        f"Every core is {doc['speedup_all_cores']:.2f}x as fast; faster: {doc['faster']}.", ""])
