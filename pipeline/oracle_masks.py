"""Stage ``oracle_masks``: the ground-truth motion cue, a control of the ablation (``dual_mga_oracle``).

    python -m pipeline.oracle_masks [key=value ...]

What a correct and complete "where it moves" cue buys MGA at this budget: the ceiling of any motion mask, NOT a
deployable model (there is no ground truth online: the stream, tracking, latency and online-mask paths refuse it,
:func:`pipeline.contracts.refuse_oracle`). For every sampled frame (``data.sample_every``) of every split in
``data.splits`` the boxes that the motion_state stage marks moving (the synthetic truth, or on real data the tracks and the masks' homographies) are
rasterised as 255 on a zero mask at the frame's size; static and unknown boxes stay 0.

Reads ``<data.interim_dir>/<split>/manifest.csv`` and ``tracks.csv`` (the boxes in label-row order, frame pixels) and
``<evaluate.motion_state_dir>/<split>.json`` (one state per label row). Writes
``<evaluate.oracle_masks_dir>/oracle/<split>/<seq>/<frame:07d>.png``: the masks stage's layout
(:func:`pipeline.contracts.mask_path`) in its own folder, so that ``pack@oracle`` packs it like any mask kind. Every
file is written atomically; files of frames no longer in a manifest are removed.
"""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from omegaconf import DictConfig

from pipeline import contracts
from pipeline.config import DataError, run_stage
from pipeline.contracts import MOVING, ORACLE_KIND
from pipeline.io import atomic_imwrite

log = logging.getLogger("pipeline.oracle_masks")

STATE_HINT = "rerun `dvc repro motion_state`"


def rasterise(boxes: Sequence[contracts.TrackBox], states: Sequence[int], height: int, width: int) -> np.ndarray:
    """uint8 (height, width) mask: 255 inside every box whose state is MOVING, 0 elsewhere. A box covers the pixels
    ``[left, left + width) x [top, top + height)`` (clipped to the frame), as its label does."""
    m = np.zeros((height, width), np.uint8)
    for b, s in zip(boxes, states):
        if s != MOVING:
            continue
        x0, y0 = max(0, b.left), max(0, b.top)
        x1, y1 = min(width, b.left + b.width), min(height, b.top + b.height)
        if x1 > x0 and y1 > y0:
            m[y0:y1, x0:x1] = 255
    return m


def oracle_split(cfg: DictConfig, split: str) -> dict[str, int]:
    """Write the oracle masks of ``split``; returns counts (frames, frames with a moving box, moving boxes)."""
    interim, out_root = cfg.data.interim_dir, contracts.mask_root(cfg, ORACLE_KIND)
    rows = contracts.sampled_rows(contracts.read_manifest(interim, split))  # the frames pack packs (data.sample_every)
    tracks = contracts.read_tracks(interim, split)
    doc = contracts.read_motion_state(cfg.evaluate.motion_state_dir, split)
    state_file = contracts.motion_state_path(cfg.evaluate.motion_state_dir, split)
    frames = doc.get("frames", {})
    written: set[Path] = set()
    n_set = n_moving = 0
    for r in rows:
        boxes = tracks.get((r.sequence, r.frame), [])
        states = frames.get(f"{r.sequence}/{r.frame}", [])
        if len(states) != len(boxes):
            raise DataError(f"{state_file}: {len(states)} motion states for the {len(boxes)} boxes of {r.sequence} "
                            f"frame {r.frame} in {contracts.tracks_path(interim, split)}; {STATE_HINT}")
        mask = rasterise(boxes, states, r.height, r.width)
        path = contracts.mask_path(out_root, ORACLE_KIND, split, r.sequence, r.frame)
        atomic_imwrite(path, mask)
        written.add(path)
        k = sum(1 for s in states if s == MOVING)
        n_moving += k
        n_set += int(k > 0)
    split_dir = out_root / ORACLE_KIND / split
    for p in sorted(split_dir.rglob("*.png")) if split_dir.is_dir() else ():
        if p not in written:  # a frame no longer in the manifest
            p.unlink()
    return {"frames": len(rows), "frames_with_motion": n_set, "moving_boxes": n_moving}


def run(cfg: DictConfig) -> dict[str, Any]:
    """Write the oracle masks of every split of ``data.splits``; returns the counts by split."""
    out: dict[str, Any] = {}
    for split in cfg.data.splits:
        out[str(split)] = oracle_split(cfg, str(split))
        log.info("oracle masks %s: %s -> %s", split, out[str(split)],
                 contracts.mask_root(cfg, ORACLE_KIND) / ORACLE_KIND / str(split))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pipeline.oracle_masks [key=value ...]``."""
    return run_stage("pipeline.oracle_masks", __doc__.split("\n\n")[0], run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
