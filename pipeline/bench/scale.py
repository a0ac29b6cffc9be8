"""``python -m pipeline.bench masks``: the masks stage at VisDrone scale: its 2-job speed-up on a workload of at least
a minute, and the hours the paper profile's ~27k frames need on 2, 16 and 64 cores, projected from measured costs.

    python -m pipeline.bench masks [--out reports/bench] [--sequences 6] [--frames 30]

The masks stage itself runs (``python -m pipeline.masks`` in a subprocess, offline SIFT masks, the project's
``masks.*``) on generated 1344x756 sequences (VisDrone-VID's most common frame size, processed natively at
``masks.max_side`` 1344), first with ``masks.n_jobs=1``, then with 2 on fresh output folders; the masks of both runs
must be bit-identical. The projection: hours(n cores) = frames x (seconds per frame on one job) / (n x efficiency),
where efficiency = the measured 2-job speed-up / 2 (assumed to hold per core on machines with at least that many
physical cores; the Dask row adds no scheduler overhead, which was not measured here). VisDrone-VID has 24,201 train
and 2,819 val frames; its 2720x1530 sequences are downscaled to 1344 before SIFT, so they cost about as much.
Results to ``reports/bench/masks.{json,md}``.
"""
from __future__ import annotations

import logging
import tempfile
import time
from pathlib import Path
from typing import Any

from pipeline.bench.motion import run_masks_stage, synthetic_frames, write_dataset
from pipeline.bench.record import machine, write_record

log = logging.getLogger(__name__)

VISDRONE_VID_FRAMES = 24_201 + 2_819
GOAL = 1.7
MIN_SECONDS = 60.0
PROJECTION = (("2 cores, joblib (this machine)", 2), ("16 cores, joblib", 16), ("64 cores, Dask over 4 x 16-core machines", 64))


def bench_masks_scale(cfg: Any, out_dir: Path, sequences: int = 6, frames: int = 30) -> dict:
    """Run the benchmark (see the module docstring) and write masks.{json,md} under ``out_dir``."""
    t_all = time.perf_counter()
    doc: dict[str, Any] = {"machine": machine(),
                           "workload": f"{sequences} sequences x {frames} frames, 1344x756, offline SIFT masks "
                                       f"(masks.max_side {cfg.masks.max_side}, max_features {cfg.masks.max_features})",
                           "goal": f"parallel_speedup_2_jobs >= {GOAL} on a workload of >= {MIN_SECONDS:.0f} s"}
    with tempfile.TemporaryDirectory(prefix="bench_masks_") as td:
        tmp = Path(td)
        seqs = {f"s{i}": synthetic_frames(1344, 756, frames, seed=200 + i)[0] for i in range(sequences)}
        interim = write_dataset(seqs, tmp / "data")
        n = sequences * frames
        t1 = run_masks_stage(cfg, interim, tmp / "data" / "masks1", 1)
        t2 = run_masks_stage(cfg, interim, tmp / "data" / "masks2", 2)
        a, b = tmp / "data" / "masks1", tmp / "data" / "masks2"
        same = all((a / f.relative_to(b)).read_bytes() == f.read_bytes() for f in b.rglob("*.png"))
    speedup = t1 / t2
    per_frame = t1 / n
    eff = speedup / 2
    doc.update({"frames": n, "seconds_1_job": round(t1, 2), "seconds_2_jobs": round(t2, 2),
                "parallel_speedup_2_jobs": round(speedup, 3), "bit_identical": bool(same),
                "seconds_per_frame_1_job": round(per_frame, 4), "efficiency_per_core": round(eff, 3),
                "workload_long_enough": bool(t1 >= MIN_SECONDS), "goal_met": bool(speedup >= GOAL and t1 >= MIN_SECONDS)})
    doc["projection"] = [{"setup": label, "cores": c,
                          "hours": round(VISDRONE_VID_FRAMES * per_frame / (c * eff) / 3600.0, 2)}
                         for label, c in PROJECTION]
    return write_record(doc, out_dir, "masks", "Masks stage at VisDrone scale", markdown, started=t_all)


def markdown(doc: dict) -> list[str]:
    """masks.md below its title and machine line."""
    L = [f"Workload: {doc['workload']}; the stage itself "
         "(`python -m pipeline.masks`) in a subprocess, measured in one run of `python -m pipeline.bench masks`.", "",
         "| figure | value | goal | |", "|---|---|---|---|",
         f"| seconds, n_jobs=1 | {doc['seconds_1_job']:.1f} ({doc['frames']} frames, "
         f"{1000 * doc['seconds_per_frame_1_job']:.0f} ms per frame) | >= {MIN_SECONDS:.0f} s of work | "
         f"{'met' if doc['workload_long_enough'] else '**not met**'} |",
         f"| seconds, n_jobs=2 | {doc['seconds_2_jobs']:.1f} (bit-identical masks: {doc['bit_identical']}) | | |",
         f"| parallel_speedup_2_jobs | {doc['parallel_speedup_2_jobs']:.2f} | >= {GOAL} | "
         f"{'met' if doc['goal_met'] else '**not met**'} |", "",
         f"Projected hours for VisDrone-VID's {VISDRONE_VID_FRAMES:,} frames (per-core efficiency "
         f"{doc['efficiency_per_core']:.2f} from the 2-job run, assumed to hold; not measured beyond 2 cores):", "",
         "| setup | cores | hours |", "|---|---|---|"]
    L += [f"| {r['setup']} | {r['cores']} | {r['hours']:.2f} |" for r in doc["projection"]]
    return L
