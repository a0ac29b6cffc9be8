"""``python -m pipeline.bench pair``: two demo training runs on the 2-core machine, in a row with 2 torch threads
each against side by side with 1 thread each, in one run; and whether the schedule changes a run's weights.

    python -m pipeline.bench pair [--runs rgb rgb_s1] [--epochs 0]

Each run is the train stage itself (``python -m pipeline.train`` in a subprocess, on the packed data of
``data.packed_dir``: run ``dvc repro pack`` first), into temporary folders, timing records included (the
committed ones are never touched). Three schedules, wall seconds each:

- ``in_a_row``: the two runs one after the other, ``train.cpu_threads`` 2 (what ``dvc repro`` does now);
- ``side_by_side``: both at once, 1 thread each (two processes, as two DVC queue workers would run them);
- ``alone_1_thread``: the first run again, 1 thread, alone: its ``last.pt`` against the side-by-side one's shows
  whether running beside another job changes the weights (it must not: only the thread count may).

``last.pt`` files are compared tensor by tensor (:func:`pipeline.yolo.trainer.same_weights`: not the pickled dates). The thread
count itself changes the floating-point sums, so the 1-thread runs' weights differ from the 2-thread ones; the
record says so and does not count it as a scheduling effect. ``--epochs`` shortens every run (0 = the profile's).
Results to ``reports/bench/pair.{json,md}``.
"""
from __future__ import annotations

import logging
import tempfile
import time
from pathlib import Path
from typing import Any, Sequence

from pipeline.bench.record import machine, write_record
from pipeline.bench.threads import finish_training, start_training

log = logging.getLogger(__name__)


def _last(out_dir: Path, run: str) -> Path:
    return out_dir / run / "weights" / "last.pt"


def bench_pair(cfg: Any, out: Path, runs: Sequence[str] = ("rgb", "rgb_s1"), epochs: int = 0) -> dict:
    """Run the benchmark (see the module docstring) and write pair.{json,md} under ``out``."""
    if len(runs) != 2 or len(set(runs)) != 2:
        raise ValueError(f"--runs: two different runs of ablation.runs, got {list(runs)}")
    missing = [r for r in runs if r not in cfg.ablation.runs]
    if missing:
        raise ValueError(f"--runs: {missing} not in ablation.runs of the params")
    doc: dict[str, Any] = {"machine": machine(), "runs": list(runs), "profile": str(cfg.get("profile", "")),
                           "epochs": int(epochs or cfg.train.epochs), "imgsz": int(cfg.train.imgsz),
                           "batch": int(cfg.train.batch)}
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench_pair_") as td:
        root = Path(td)
        log.info("in a row, 2 threads each: %s then %s", *runs)
        t0 = time.perf_counter()
        for r in runs:
            finish_training(start_training(cfg, r, 2, root / "row", epochs))
        t_row = time.perf_counter() - t0
        log.info("side by side, 1 thread each: %s and %s", *runs)
        t0 = time.perf_counter()
        procs = [start_training(cfg, r, 1, root / f"side_{i}", epochs) for i, r in enumerate(runs)]
        for p in procs:
            finish_training(p)
        t_side = time.perf_counter() - t0
        log.info("alone, 1 thread: %s", runs[0])
        t0 = time.perf_counter()
        finish_training(start_training(cfg, runs[0], 1, root / "alone", epochs))
        t_alone = time.perf_counter() - t0
        from pipeline.yolo.trainer import same_weights

        row, side = [_last(root / "row", r) for r in runs], [_last(root / f"side_{i}", r) for i, r in enumerate(runs)]
        alone = _last(root / "alone", runs[0])
        same = {"side_by_side_vs_alone": same_weights(side[0], alone),  # 1 thread both: only the schedule differs
                "two_threads_vs_one": same_weights(row[0], alone),     # alone both: only the thread count differs
                "two_runs_side_by_side": same_weights(side[0], side[1])}  # two seeds: must differ
    doc.update({
        "seconds_in_a_row_2_threads": round(t_row, 1), "seconds_side_by_side_1_thread": round(t_side, 1),
        "seconds_alone_1_thread": round(t_alone, 1), "speedup_side_by_side": round(t_row / t_side, 3),
        "same_weights": same, "schedule_changes_weights": not same["side_by_side_vs_alone"],
        "thread_count_changes_weights": not same["two_threads_vs_one"],
    })
    return write_record(doc, out, "pair", "Two training runs at once", lambda d: [
        f"Runs `{runs[0]}` and `{runs[1]}` of the `{d['profile']}` profile, {d['epochs']} epochs at {d['imgsz']} px, "
        f"batch {d['batch']}: the whole train stage, measured in one run of `python -m pipeline.bench pair`.", "",
        "| schedule | wall seconds |", "|---|---|",
        f"| in a row, 2 torch threads each | {d['seconds_in_a_row_2_threads']:.1f} |",
        f"| side by side, 1 thread each | {d['seconds_side_by_side_1_thread']:.1f} |",
        f"| (`{runs[0]}` alone, 1 thread) | {d['seconds_alone_1_thread']:.1f} |", "",
        f"Side by side is {d['speedup_side_by_side']:.2f}x as fast as in a row. Running beside another job "
        f"{'CHANGES' if d['schedule_changes_weights'] else 'does not change'} `{runs[0]}`'s `last.pt` (side by side "
        "against alone, both 1 thread); the thread count "
        f"{'changes' if d['thread_count_changes_weights'] else 'does not change'} it (2 threads against 1).", ""],
        started=started)
