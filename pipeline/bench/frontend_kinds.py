"""``python -m pipeline.bench frontend-kinds``: the online front end's ms per frame computing every kind of
``masks.kinds`` (what the stream computed for any model) against the one kind a model reads, in one run.

    python -m pipeline.bench frontend-kinds [--out reports/bench] [--frames 30] [--reps 3]

For each source (the synthetic video at VisDrone's 1344x756, and the real 1080p frames of
``../shared/data/ard100-phantom05`` when present: processed at ``masks.max_side``, the masks resized back per kind),
each long mode (the configured ``masks.online.long_mode`` and the paper's cascade) and each set of kinds (every kind of
``masks.kinds``; each kind alone; none, as for a colour-only model's tracker), a fresh front end replays the frames.
The sets take turns within each repetition (so a load spike on the shared cores hits them alike), OpenCV pinned to
one thread. Per set: the median ``total_ms`` over the frames with a t-long reference (steady), over the warm-up frames
2..long (where the warm-up pair is looked for only for a kind that reads it), and the mean over every frame; the ratio
to every kind; and whether each kind's masks are byte-identical to the same kind computed with every kind (they must
be: a kind does not depend on the kinds beside it).
"""
from __future__ import annotations

import hashlib
import logging
import time
from pathlib import Path
from typing import Any, Optional, Sequence

import cv2
import numpy as np

from pipeline.bench.record import machine, write_record
from pipeline.frontend_config import make_frontend

log = logging.getLogger(__name__)

NAME = "frontend_kinds"
TITLE = "Online front end: every mask kind vs the model's one kind"


def _sources(frames: int) -> dict[str, list[np.ndarray]]:
    from pipeline.bench.motion import real_frames, synthetic_frames

    out = {"synthetic_1344x756": synthetic_frames(1344, 756, frames, seed=0)[0]}
    real, why = real_frames()
    if real:
        out["real_1920x1080"] = real[:frames]
    else:
        log.info("real frames skipped: %s", why)
    return out


def _replay(cfg: Any, frames: Sequence[np.ndarray], mode: str, kinds: Sequence[str],
            label: str) -> tuple[list[float], dict[str, str]]:
    """(total_ms per frame, kind -> digest of its masks over every frame) of a fresh online front end."""
    fe = make_frontend(cfg, "online", stream=label, kinds=list(kinds), long_mode=mode)
    ms: list[float] = []
    digests = {k: hashlib.blake2b(digest_size=16) for k in kinds}
    for t, f in enumerate(frames, start=1):
        res = fe.push(f, t)
        ms.append(float(res.timings["total_ms"]))
        for k in kinds:
            digests[k].update(res.masks[k].tobytes())
    return ms, {k: d.hexdigest() for k, d in digests.items()}


def bench_source(cfg: Any, frames: Sequence[np.ndarray], label: str, modes: Sequence[str], reps: int) -> dict:
    """Every set of kinds on ``frames`` in each long mode, the sets taking turns within each repetition."""
    every = tuple(str(k) for k in cfg.masks.kinds)
    sets = {"every": every, **{k: (k,) for k in every}, "none": ()}
    long = int(cfg.masks.intervals.long)
    steady = list(range(long, len(frames)))  # 0-based indices of frames with a t-long reference
    warmup = list(range(1, min(long, len(frames))))  # frames 2..long
    out: dict[str, Any] = {"frame_size": [frames[0].shape[1], frames[0].shape[0]], "frames": len(frames), "modes": {}}
    for mode in modes:
        ms: dict[str, list[list[float]]] = {s: [] for s in sets}
        digests: dict[str, dict[str, str]] = {}
        for r in range(reps):
            for s, kinds in sets.items():
                times, dg = _replay(cfg, frames, mode, kinds, label)
                ms[s].append(times)
                digests.setdefault(s, dg)
            log.info("%s, %s: repetition %d/%d", label, mode, r + 1, reps)
        rows: dict[str, Any] = {}
        for s, kinds in sets.items():
            a = np.asarray(ms[s])  # reps x frames
            rows[s] = {"kinds": list(kinds),
                       "steady_ms": float(np.median(a[:, steady])) if steady else None,
                       "warmup_ms": float(np.median(a[:, warmup])) if warmup else None,
                       "mean_ms": float(a.mean()),
                       "masks_identical": all(digests[s][k] == digests["every"][k] for k in kinds)}
        for row in rows.values():
            for key in ("steady_ms", "warmup_ms", "mean_ms"):
                base = rows["every"][key]
                row[f"{key[:-3]}_ratio"] = row[key] / base if row[key] is not None and base else None
        out["modes"][mode] = rows
    return out


def bench(cfg: Any, out_dir: Path, frames: int = 30, reps: int = 3) -> dict[str, Any]:
    """The benchmark: every source; writes ``<out_dir>/frontend_kinds.{json,md}``."""
    t0 = time.perf_counter()
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        doc: dict[str, Any] = {"machine": machine(opencv=cv2.__version__), "masks_kinds": list(cfg.masks.kinds),
                               "warmup": str(cfg.masks.warmup), "reps": int(reps)}
        configured = str(cfg.masks.online.long_mode)
        modes = [configured] + [m for m in ("cascade",) if m != configured]
        doc["sources"] = {label: bench_source(cfg, f, label, modes, int(reps))
                          for label, f in _sources(int(frames)).items()}
    finally:
        cv2.setNumThreads(threads)
    return write_record(doc, out_dir, NAME, TITLE, markdown, started=t0)


def _f(v: Optional[float], spec: str = ".1f") -> str:
    return "n/a" if v is None else format(v, spec)


def markdown(doc: dict[str, Any]) -> list[str]:
    """The tables: per source and long mode, one row per set of kinds."""
    L = [f"`masks.kinds` {doc['masks_kinds']}, `masks.warmup` {doc['warmup']}; {doc['reps']} repetitions, the sets "
         "taking turns; OpenCV on one thread. *every*: what the stream and latency computed for any model before "
         "(every kind of masks.kinds); a kind alone: "
         "what it computes for a model that reads that kind now; *none*: a colour-only model's tracker (homographies "
         "only). Steady: frames with a t-long reference; warm-up: frames 2..long (the warm-up pair is looked for only "
         "for a kind that reads it); ratios to *every* in the same run.", ""]
    for label, src in doc["sources"].items():
        for mode, rows in src["modes"].items():
            L += [f"## {label} ({src['frames']} frames), long mode `{mode}`", "",
                  "| kinds computed | steady ms | vs every | warm-up ms | vs every | mean ms | vs every | masks identical |",
                  "|---|---|---|---|---|---|---|---|"]
            for s, r in rows.items():
                L.append(f"| {s} | {_f(r['steady_ms'])} | {_f(r['steady_ratio'], '.2f')} | {_f(r['warmup_ms'])} | "
                         f"{_f(r['warmup_ratio'], '.2f')} | {_f(r['mean_ms'])} | {_f(r['mean_ratio'], '.2f')} | "
                         f"{'yes' if r['masks_identical'] else '**no**'} |")
            L.append("")
    return L
