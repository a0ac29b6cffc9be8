"""Stage ``mask_quality``: how good is each motion mask, measured against where the targets are and how they move.

    python -m pipeline.mask_quality [key=value ...]

The detection table says whether a mask helped; this one says what the mask was. For every offline mask kind
(:func:`pipeline.contracts.pack_kinds`: every kind of ``masks.kinds``, and the oracle as a sanity row) on every
split of ``data.splits``, and for the online front end's masks in each long mode of ``evaluate.online_modes`` (val;
named ``online_<mode>_<kind>``; the kinds stage online_masks computes, those ``evaluate.online_variants`` read), it
reads the mask MGA reads, the 4th channel of the
packed PNG (``<data.packed_dir>/<kind>/images/<split>/``, ``<data.packed_dir>_online/<mode>/<kind>/images/val/``,
long side ``train.imgsz``; a pixel is set when it is >= 128, i.e. more than half covered by set frame pixels after
pack's ``INTER_AREA`` resize), the ground-truth boxes (``tracks.csv``, scaled to the packed size), their motion state
and own speed (stage motion_state: the synthetic truth, or the tracks and the masks' homographies on real data) and
the masks stage's homographies (``stats/``). Written to ``<evaluate.metrics_dir>/mask_quality.json``
(:func:`pipeline.contracts.mask_quality_path`)::

    {"cover", "speed_bins", "set_threshold", "intervals": {"short", "long"},        # numbers only: a DVC metric
     "kinds": {kind: {split: {
        "frames", "moving_boxes", "moving_covered", "moving_mean_cover",
        "speed": {"lt_1" | "1_2" | "2_4" | "ge_4": {"boxes", "covered", "mean_cover"}}, "speed_unknown",
        "static_boxes", "static_false_motion", "static_mean_cover", "background_fp", "ghost_short", "ghost_long",
        "frames_no_long_ref", "moving_boxes_no_long_ref"}}}}

- ``moving_covered``: share of moving boxes with at least ``evaluate.quality_cover`` (0.3) of their pixels set;
  ``moving_mean_cover``: the mean share set. The same by own speed (px/frame at frame resolution; bin edges
  ``evaluate.quality_speed_bins``); ``speed_unknown`` counts moving boxes without a speed.
- ``static_false_motion``: share of static boxes covered (same rule): motion where nothing moves.
- ``background_fp``: share of the pixels outside every ground-truth box that are set (pooled over frames).
- ``ghost_short`` / ``ghost_long``: share set of the ghost region of interval k: where a moving target was at t-k
  (its box mapped into frame t by the masks stage's H(t, t-k)) and no target is at t (pooled; frames whose pair
  failed are left out). Frame differencing leaves a copy of a mover there; the dual AND is meant to remove it.
- ``frames_no_long_ref``: share of frames without a usable long reference (no frame t-k in the sequence, or the
  pair failed): their long and dual masks are empty. ``moving_boxes_no_long_ref``: share of moving boxes on them.

Shares are null where their denominator is empty. The per-box measures are :func:`pipeline.scoring.box_coverage`
and :func:`pipeline.scoring.box_union`, the ones the motion benchmark uses (:mod:`pipeline.bench.quality`).
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import cv2
import numpy as np
from omegaconf import DictConfig

from pipeline import contracts
from pipeline.config import DataError, run_stage
from pipeline.contracts import MOVING, STATIC
from pipeline.io import atomic_write_json
from pipeline.scoring import box_coverage, box_union, warp_boxes

log = logging.getLogger("pipeline.mask_quality")

SET_THRESHOLD = 128  # a packed mask pixel more than half covered by set frame pixels (INTER_AREA) counts as set
ONLINE_SPLIT = "val"  # the online_masks stage packs the val split only


def online_name(mode: str, kind: str) -> str:
    """The key of mask ``kind`` of the online front end in long-interval ``mode``: ``online_<mode>_<kind>``."""
    return f"online_{mode}_{kind}"


def _share(num: float, den: float) -> float | None:
    return round(float(num) / den, 6) if den else None


@dataclass
class Tally:
    """Counts pooled over the frames of one mask kind and split."""

    edges: Sequence[float]
    cover: float
    frames: int = 0
    moving: list[float] = field(default_factory=list)  # covered share of every moving box
    speeds: list[float] = field(default_factory=list)  # its own speed (NaN: unknown)
    static: list[float] = field(default_factory=list)
    bg_set: int = 0
    bg_all: int = 0
    ghost_set: dict[str, int] = field(default_factory=lambda: {"short": 0, "long": 0})
    ghost_all: dict[str, int] = field(default_factory=lambda: {"short": 0, "long": 0})
    no_long_frames: int = 0
    no_long_moving: int = 0

    def add(self, mask: np.ndarray, boxes: np.ndarray, states: Sequence[int], speeds: Sequence[float | None],
            ghosts: dict[str, np.ndarray | None], no_long_ref: bool) -> None:
        """One frame: ``mask`` (bool), its ``xyxy`` boxes in the mask's pixels with their states and speeds, the
        ghost regions by interval (None: that pair failed) and whether the frame lacks a long reference."""
        st = np.asarray(states, int).reshape(-1)
        cov = box_coverage(mask, boxes)
        ok = ~np.isnan(cov)
        mv, sv = ok & (st == MOVING), ok & (st == STATIC)
        self.moving += cov[mv].tolist()
        self.speeds += [np.nan if s is None else float(s) for s, m in zip(speeds, mv) if m]
        self.static += cov[sv].tolist()
        outside = ~box_union(boxes, *mask.shape)
        self.bg_set += int(np.count_nonzero(mask & outside))
        self.bg_all += int(np.count_nonzero(outside))
        for k, region in ghosts.items():
            if region is not None:
                self.ghost_set[k] += int(np.count_nonzero(mask & region))
                self.ghost_all[k] += int(np.count_nonzero(region))
        self.frames += 1
        if no_long_ref:
            self.no_long_frames += 1
            self.no_long_moving += int(mv.sum())

    def result(self) -> dict[str, Any]:
        """The record of the module docstring."""
        mv, sp, stc = np.asarray(self.moving), np.asarray(self.speeds), np.asarray(self.static)

        def cov(a: np.ndarray) -> dict[str, Any]:
            return {"boxes": int(a.size), "covered": _share((a >= self.cover).sum(), a.size),
                    "mean_cover": round(float(a.mean()), 6) if a.size else None}

        lo = [-np.inf, *self.edges]
        hi = [*self.edges, np.inf]
        keys = [k for k, _ in contracts.speed_bin_keys(self.edges)]
        speed = {key: cov(mv[(sp >= a) & (sp < b)]) for key, a, b in zip(keys, lo, hi)}
        m, s = cov(mv), cov(stc)
        return {"frames": self.frames, "moving_boxes": m["boxes"], "moving_covered": m["covered"],
                "moving_mean_cover": m["mean_cover"], "speed": speed, "speed_unknown": int(np.isnan(sp).sum()),
                "static_boxes": s["boxes"], "static_false_motion": s["covered"], "static_mean_cover": s["mean_cover"],
                "background_fp": _share(self.bg_set, self.bg_all),
                "ghost_short": _share(self.ghost_set["short"], self.ghost_all["short"]),
                "ghost_long": _share(self.ghost_set["long"], self.ghost_all["long"]),
                "frames_no_long_ref": _share(self.no_long_frames, self.frames),
                "moving_boxes_no_long_ref": _share(self.no_long_moving, mv.size)}


@dataclass
class FrameTruth:
    """What one frame's masks are measured against, at the packed size."""

    row: contracts.FrameRow
    size: tuple[int, int]  # packed (w, h)
    boxes: np.ndarray
    states: list[int]
    speeds: list[float | None]
    ghosts: dict[str, np.ndarray | None]
    no_long_ref: bool


def _xyxy(boxes: Sequence[contracts.TrackBox], sx: float = 1.0, sy: float = 1.0) -> np.ndarray:
    return np.array([[b.left * sx, b.top * sy, (b.left + b.width) * sx, (b.top + b.height) * sy]
                     for b in boxes], np.float64).reshape(-1, 4)


def read_stats(masks_dir: str | Path, split: str, seq: str) -> dict[str, Any]:
    """The per-frame entries of the masks stage's stats file of ``seq``. A missing or unreadable file is an error, not
    an empty one: without it every ghost region and every failed long pair of the sequence would go uncounted."""
    f = contracts.mask_stats_path(masks_dir, split, seq)
    if not f.is_file():
        raise DataError(f"{f}: missing masks stats (the homographies of {split}/{seq}); run `dvc repro masks`")
    try:
        doc = json.loads(f.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise DataError(f"{f}: unreadable masks stats ({exc}); rerun `dvc repro masks`") from None
    frames = doc.get("frames") if isinstance(doc, dict) else None
    if not isinstance(frames, dict):
        raise DataError(f"{f}: no per-frame entries; rerun `dvc repro masks`")
    return frames


def split_truth(cfg: DictConfig, split: str) -> tuple[list[FrameTruth], str]:
    """Every frame of ``split`` with its boxes, states, speeds, ghost regions (packed size); and the state method."""
    interim, imgsz = cfg.data.interim_dir, int(cfg.train.imgsz)
    ks = {"short": int(cfg.masks.intervals.short), "long": int(cfg.masks.intervals.long)}
    rows = contracts.read_manifest(interim, split)
    tracks = contracts.read_tracks(interim, split)
    doc = contracts.read_motion_state(cfg.evaluate.motion_state_dir, split)
    state_file = contracts.motion_state_path(cfg.evaluate.motion_state_dir, split)
    if "speeds" not in doc:
        raise DataError(f"{state_file}: no per-box speeds (written before they existed); rerun `dvc repro motion_state`")
    stats = {seq: read_stats(cfg.masks.out_dir, split, seq) for seq in contracts.by_sequence(rows)}
    frames_of = {seq: {r.frame for r in rs} for seq, rs in contracts.by_sequence(rows).items()}
    out = []
    for r in contracts.sampled_rows(rows):  # the frames with masks (data.sample_every); t-k may be unsampled
        key = f"{r.sequence}/{r.frame}"
        boxes = tracks.get((r.sequence, r.frame), [])
        states, speeds = doc["frames"].get(key, []), doc["speeds"].get(key, [])
        if len(states) != len(boxes) or len(speeds) != len(boxes):
            raise DataError(f"{state_file}: {len(states)} states / {len(speeds)} speeds for the {len(boxes)} boxes of "
                            f"{key}; rerun `dvc repro motion_state`")
        pw, ph = contracts.target_size(r.width, r.height, imgsz)
        sx, sy = pw / r.width, ph / r.height
        xyxy = _xyxy(boxes, sx, sy)
        here = box_union(xyxy, ph, pw)
        entry = stats[r.sequence].get(str(r.frame))
        if entry is None:
            raise DataError(f"{contracts.mask_stats_path(cfg.masks.out_dir, split, r.sequence)}: no entry for frame "
                            f"{r.frame}, a frame with masks; rerun `dvc repro masks`")
        ghosts: dict[str, np.ndarray | None] = {}
        for name, k in ks.items():
            H = contracts.stats_homography(entry, name)
            prev = tracks.get((r.sequence, r.frame - k), [])
            prev_states = doc["frames"].get(f"{r.sequence}/{r.frame - k}", [])
            if H is None or not prev:
                ghosts[name] = None
                continue
            moving_prev = [b for b, s in zip(prev, prev_states) if s == MOVING]
            where = warp_boxes(_xyxy(moving_prev), H)  # frame t-k's boxes in frame t's pixels
            ghosts[name] = box_union(where * [sx, sy, sx, sy], ph, pw) & ~here if len(where) else np.zeros_like(here)
        long_e = (entry or {}).get("long") or {}
        no_ref = (r.frame - ks["long"]) not in frames_of[r.sequence] or bool(long_e.get("failed"))
        out.append(FrameTruth(r, (pw, ph), xyxy, list(states), list(speeds), ghosts, no_ref))
    return out, str(doc.get("method"))


def kind_quality(packed: Path, split: str, truth: Sequence[FrameTruth], cover: float, edges: Sequence[float],
                 hint: str) -> dict[str, Any]:
    """The record of one packed mask kind on ``split``; ``hint`` says how to make a missing file."""
    tally = Tally(edges, cover)
    for ft in truth:
        path = contracts.packed_image(packed, split, contracts.packed_stem(ft.row.sequence, ft.row.frame))
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise DataError(f"{path}: missing or unreadable packed image; {hint}")
        if img.ndim != 3 or img.shape[2] != 4 or (img.shape[1], img.shape[0]) != ft.size:
            raise DataError(f"{path}: expected a {ft.size[0]}x{ft.size[1]} 4-channel PNG (train.imgsz "
                            f"{max(ft.size)}), got {img.shape}; {hint}")
        tally.add(img[:, :, 3] >= SET_THRESHOLD, ft.boxes, ft.states, ft.speeds, ft.ghosts, ft.no_long_ref)
    return tally.result()


def run(cfg: DictConfig) -> dict[str, Any]:
    """Measure every offline kind on every split and every online mode on val; write and return the document."""
    ev = cfg.evaluate
    cover, edges = float(ev.quality_cover), [float(x) for x in ev.quality_speed_bins]
    if not edges or any(b <= a for a, b in zip(edges, edges[1:])):
        raise DataError(f"evaluate.quality_speed_bins {edges}: expected increasing bin edges, e.g. [1.0, 2.0, 4.0]")
    doc: dict[str, Any] = {"cover": cover, "speed_bins": edges, "set_threshold": SET_THRESHOLD,
                           "intervals": {"short": int(cfg.masks.intervals.short),
                                         "long": int(cfg.masks.intervals.long)},
                           "kinds": {}}
    root = cfg.data.packed_dir
    for split in [str(s) for s in cfg.data.splits]:
        truth, method = split_truth(cfg, split)
        log.info("%s: motion state and speeds by %s", split, method)
        for kind in contracts.pack_kinds(cfg):
            stage = "pack_oracle" if kind == contracts.ORACLE_KIND else f"pack@{kind}"
            doc["kinds"].setdefault(kind, {})[split] = kind_quality(
                contracts.packed_dir(root, kind), split, truth, cover, edges, f"run `dvc repro {stage}`")
        if split == ONLINE_SPLIT:
            for mode in [str(m) for m in ev.online_modes]:
                # the kinds online_masks wrote (the ones evaluate.online_variants read: frontend_config.online_kinds);
                # each mode's folder is that stage's output, replaced whole, so no other kind is there
                for kind in [k for k in contracts.mask_kinds(cfg) if contracts.online_packed(root, mode, k).is_dir()]:
                    doc["kinds"].setdefault(online_name(mode, kind), {})[split] = kind_quality(
                        contracts.online_packed(root, mode, kind), split, truth, cover, edges,
                        f"run `dvc repro online_masks@{mode}`")
    out = contracts.mask_quality_path(ev.metrics_dir)
    atomic_write_json(out, doc)
    for kind, by_split in doc["kinds"].items():
        for split, r in by_split.items():
            log.info("%s %s: moving covered %s (mean %s), static false motion %s, background %s, ghosts %s / %s", kind,
                     split, r["moving_covered"], r["moving_mean_cover"], r["static_false_motion"], r["background_fp"],
                     r["ghost_short"], r["ghost_long"])
    log.info("wrote %s", out)
    return doc


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pipeline.mask_quality [key=value ...]``."""
    return run_stage("pipeline.mask_quality", __doc__.split("\n\n")[0], run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
