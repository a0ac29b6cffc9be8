"""Stage `motion_state`: is each ground-truth box moving or static? (For the AP split by motion state.)

    python -m pipeline.motion_state [key=value ...]

The paper's claim is that motion helps the small and dynamic targets; checking it needs every labelled box marked
moving or static. Reads ``<interim>/<split>/tracks.csv`` (every kept box with its target id, in label-row order)
and writes ``<evaluate.motion_state_dir>/<split>.json`` (:func:`pipeline.contracts.read_motion_state`; ``counts`` and
``estimate_agreement`` over the sampled frames of the manifest, ``data.sample_every``: the scored ones)::

    {"split", "method": "truth" | "homography", "threshold_px_per_frame", "interval",
     "frames": {"<seq>/<frame>": [1 | 0 | -1 per label row]},     # moving | static | unknown
     "speeds": {"<seq>/<frame>": [px/frame | null per label row]},  # own speed (truth, or the estimate below)
     "counts": {"moving", "static", "unknown"}, "estimate_agreement": fraction | null}

How the state is decided:

- ``truth`` (synthetic data): the generator's truth file (``raw/.../truth/<seq>.json``) says which targets move.
- ``homography`` (real data, or synthetic data without a truth file): a target's own speed is the displacement of
  its box centre over the long interval k (``masks.intervals.long``) after the camera motion is removed with the
  masks stage's offline H(t, t-k) (``stats/<split>/<seq>.json``): ``|c_t - H(t, t-k) c_{t-k}| / k`` px/frame at frame
  resolution; when the track has no box at t-k (or that pair failed) the pair (t+k, t) is used; with neither the
  box is ``unknown`` (ignored in both splits). Moving when the speed exceeds
  ``evaluate.motion_threshold_px_per_frame`` (0.5: VisDrone's boxes jitter by a few tenths of a pixel per frame, and
  about half of them stay below 0.5 px/frame at native size).

On synthetic data both are computed and ``estimate_agreement`` says how often the homography estimate agrees with the
truth: how far to trust it on real data.
"""
from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from omegaconf import DictConfig

from pipeline import contracts
from pipeline.config import DataError, run_stage
from pipeline.contracts import MOVING, STATIC, UNKNOWN
from pipeline.io import atomic_write_json

log = logging.getLogger("pipeline.motion_state")


def _centre(b: contracts.TrackBox) -> np.ndarray:
    return np.array([b.left + b.width / 2.0, b.top + b.height / 2.0])


def _apply(H: np.ndarray, p: np.ndarray) -> np.ndarray:
    q = H @ np.array([p[0], p[1], 1.0])
    return q[:2] / q[2]


def estimate_states(tracks: dict[tuple[str, int], list[contracts.TrackBox]], stats: dict[str, dict[str, Any]],
                    k: int, threshold: float) -> dict[tuple[str, int], list[int]]:
    """Per (seq, frame), the homography estimate of each box's state (see the module docstring).

    ``stats[seq]`` is the ``frames`` mapping of the masks stage's stats file of that sequence."""
    return {key: [UNKNOWN if v is None else MOVING if v > threshold else STATIC for v in speeds]
            for key, speeds in estimate_speeds(tracks, stats, k).items()}


def estimate_speeds(tracks: dict[tuple[str, int], list[contracts.TrackBox]], stats: dict[str, dict[str, Any]],
                    k: int) -> dict[tuple[str, int], list[float | None]]:
    """Per (seq, frame), each box's own speed in px/frame (camera motion removed, see the module docstring), None
    where neither pair exists."""
    where = {(b.sequence, b.frame, b.target_id): b for boxes in tracks.values() for b in boxes}
    out: dict[tuple[str, int], list[float | None]] = {}
    for (seq, t), boxes in tracks.items():
        st = stats.get(seq, {})
        states = []
        for b in boxes:
            speed = None
            before, after = where.get((seq, t - k, b.target_id)), where.get((seq, t + k, b.target_id))
            H = contracts.stats_homography(st.get(str(t)), "long")
            if before is not None and H is not None:
                speed = float(np.linalg.norm(_centre(b) - _apply(H, _centre(before)))) / k
            else:
                H2 = contracts.stats_homography(st.get(str(t + k)), "long")
                if after is not None and H2 is not None:
                    speed = float(np.linalg.norm(_centre(after) - _apply(H2, _centre(b)))) / k
            states.append(speed)
        out[(seq, t)] = states
    return out


def truth_speeds(tracks: dict[tuple[str, int], list[contracts.TrackBox]], raw_dir: str, split: str
                 ) -> dict[tuple[str, int], list[float | None]]:
    """Per (seq, frame), each box's own speed from the synthetic truth (px/frame between t-1 and t; the target's
    median speed at a frame without one); call after :func:`truth_states` has checked the files."""
    out: dict[tuple[str, int], list[float | None]] = {}
    truths: dict[str, dict[str, Any]] = {}
    for (seq, t), boxes in tracks.items():
        if seq not in truths:
            truths[seq] = (contracts.read_truth(raw_dir, split, seq) or {}).get("targets", {})
        row: list[float | None] = []
        for b in boxes:
            info = truths[seq].get(str(b.target_id)) or {}
            v = (info.get("speed_px_per_frame") or {}).get(str(t), info.get("median_speed_px_per_frame"))
            row.append(None if v is None else float(v))
        out[(seq, t)] = row
    return out


def truth_states(tracks: dict[tuple[str, int], list[contracts.TrackBox]], raw_dir: str, split: str
                 ) -> dict[tuple[str, int], list[int]] | None:
    """Per (seq, frame), each box's state from the synthetic truth files (None when a sequence has none)."""
    truths: dict[str, dict[str, Any]] = {}
    out: dict[tuple[str, int], list[int]] = {}
    for (seq, t), boxes in tracks.items():
        if seq not in truths:
            doc = contracts.read_truth(raw_dir, split, seq)
            if doc is None:
                return None
            truths[seq] = doc["targets"]
        states = []
        for b in boxes:
            info = truths[seq].get(str(b.target_id))
            if info is None:
                raise DataError(f"{contracts.truth_path(raw_dir, split, seq)}: no truth for target {b.target_id} "
                                f"(frame {t}); rerun `dvc repro synth`")
            states.append(MOVING if info["moving"] else STATIC)
        out[(seq, t)] = states
    return out


def run(cfg: DictConfig) -> dict[str, Any]:
    """Write the motion state of every box of every split in ``data.splits``; returns the documents by split."""
    k, thr = int(cfg.masks.intervals.long), float(cfg.evaluate.motion_threshold_px_per_frame)
    out_dir = Path(cfg.evaluate.motion_state_dir)
    docs = {}
    for split in cfg.data.splits:
        tracks = contracts.read_tracks(cfg.data.interim_dir, split)
        stats: dict[str, dict[str, Any]] = {}
        for seq in {s for s, _ in tracks}:
            f = contracts.mask_stats_path(cfg.masks.out_dir, split, seq)
            if f.is_file():
                stats[seq] = json.loads(f.read_text()).get("frames", {})
        # every frame gets its states (mask_quality's ghosts look at t-k, which may be unsampled); the counts and
        # the agreement are over the sampled frames (data.sample_every): those that are scored and reported
        sampled = {(r.sequence, r.frame) for r in contracts.sampled_rows(contracts.read_manifest(cfg.data.interim_dir,
                                                                                                  split))}
        est_speeds = estimate_speeds(tracks, stats, k)
        estimate = {key: [UNKNOWN if v is None else MOVING if v > thr else STATIC for v in sp]
                    for key, sp in est_speeds.items()}
        truth = truth_states(tracks, cfg.data.raw_dir, split)
        chosen, method = (truth, "truth") if truth is not None else (estimate, "homography")
        speeds = truth_speeds(tracks, cfg.data.raw_dir, split) if truth is not None else est_speeds
        flat = [s for key, v in chosen.items() if key in sampled for s in v]
        agree = None
        if truth is not None:
            pairs = [(a, b) for key in truth if key in sampled for a, b in zip(truth[key], estimate[key])
                     if b != UNKNOWN]
            agree = round(float(np.mean([a == b for a, b in pairs])), 4) if pairs else None
        doc = {"split": split, "method": method, "threshold_px_per_frame": thr, "interval": k,
               "counts": {"moving": flat.count(MOVING), "static": flat.count(STATIC), "unknown": flat.count(UNKNOWN)},
               "estimate_agreement": agree,
               "frames": {f"{seq}/{t}": v for (seq, t), v in sorted(chosen.items())},
               "speeds": {f"{seq}/{t}": [None if x is None else round(x, 3) for x in v]
                          for (seq, t), v in sorted(speeds.items())}}
        atomic_write_json(contracts.motion_state_path(out_dir, split), doc)
        docs[split] = doc
        log.info("%s: %s boxes by %s (threshold %.2f px/frame over %d frames)%s", split, doc["counts"], method, thr,
                 k, f"; the homography estimate agrees with the truth on {agree:.1%}" if agree is not None else "")
    return docs


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pipeline.motion_state [key=value ...]``."""
    return run_stage("pipeline.motion_state", __doc__.split("\n\n")[0], run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
