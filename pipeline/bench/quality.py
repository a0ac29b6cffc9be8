"""Quality measures of the motion masks against ground truth (the motion benchmark and its tests).

Pure functions on in-memory sequences: ``synthetic_quality`` takes a :class:`pipeline.scene.SyntheticSequence` (or
anything with ``frames``, ``pair_homographies``, ``moving`` and ``clutter`` of the same form).
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from pipeline.motion import build_frontend
from pipeline.motion.dual import MaskParams
from pipeline.motion.frontend import FrontEndParams
from pipeline.motion.kinds import KindsParams, kinds_from_pairs
from pipeline.motion.gmc import (
    corner_error,
    detect_features,
    estimate_homography,
    processing_size,
    resize_to,
    to_gray,
)
from pipeline.scoring import box_coverage, box_union

FAST_PX_PER_FRAME = 1.0  # "fast" movers for the recall split: at least 1 px/frame (slower ones barely move in 1 frame)

DUAL = KindsParams(("dual",))  # the paper's fused mask only (pipeline.motion.kinds)


def _ibox(box: tuple[float, float, float, float], shape: tuple[int, int]) -> tuple[int, int, int, int]:
    x, y, w, h = box
    return (max(0, int(np.floor(x))), max(0, int(np.floor(y))), min(shape[1], int(np.ceil(x + w))),
            min(shape[0], int(np.ceil(y + h))))


def synthetic_quality(seq: Any, params: MaskParams, short: int = 1, long: int = 5, max_features: int = 4000,
                      orb_features: int = 500, min_visible: float = 0.5) -> dict:
    """SIFT H error against the ground truth, dual-mask recall of moving targets and the fraction of static
    background / static clutter pixels set, and the drift of the cascaded H(t, t-long) against a direct SIFT
    estimate (SIFT and ORB cascades). Recall: a visible (>= ``min_visible``) labelled target counts as found
    when its box holds any dual-mask pixel; background = pixels outside every moving object's box."""
    g = [to_gray(f) for f in seq.frames]
    shape = g[0].shape
    feats = [detect_features(x, "sift", max_features) for x in g]
    n = len(g)
    h_err = [float(np.median(corner_error(estimate_homography(feats[t - 2], feats[t - 1], seed=t).H,
                                          seq.pair_homographies[t], shape))) for t in range(2, n + 1)]
    found, speeds, bg, cl = [], [], [], []
    direct: dict[int, np.ndarray] = {}
    for t in range(long + 1, n + 1):
        rs = estimate_homography(feats[t - 1 - short], feats[t - 1], seed=10 * t + 1)
        rl = estimate_homography(feats[t - 1 - long], feats[t - 1], seed=10 * t + 2)
        direct[t] = rl.H
        m = kinds_from_pairs(g[t - 1], (g[t - 1 - short], rs), (g[t - 1 - long], rl), params, DUAL).dual > 0
        # the measures of the mask_quality stage (pipeline.scoring): found = any pixel of the box set
        objs = [o for o in seq.moving[t] if o.box is not None]
        xyxy = np.array([[o.box[0], o.box[1], o.box[0] + o.box[2], o.box[1] + o.box[3]] for o in objs]).reshape(-1, 4)
        moving = box_union(xyxy, *shape)
        for o, cover in zip(objs, box_coverage(m, xyxy)):
            if o.kind == "target" and o.visible >= min_visible:
                found.append(bool(cover > 0))
                speeds.append(float(o.speed))
        clutter = np.zeros(shape, bool)
        for o in seq.clutter[t]:
            if o.box is not None:
                x0, y0, x1, y1 = _ibox(o.box, shape)
                clutter[y0:y1, x0:x1] = True
        bg.append(float(m[~moving].mean()))
        clutter &= ~moving
        if clutter.any():
            cl.append(float(m[clutter].mean()))
    drift = {}
    for kind, nf in (("sift", max_features), ("orb", orb_features)):
        fe = build_frontend(FrontEndParams(params, short, long, features=kind, max_features=nf, max_side=None),
                            "online")
        d = []
        for t, x in enumerate(g, start=1):
            r = fe.push(x)
            if t in direct and r.long.ok:
                d.append(float(np.median(corner_error(r.long.H, direct[t], shape))))
        drift[kind] = float(np.median(d)) if d else float("nan")
    found_a, speeds_a = np.array(found), np.array(speeds)
    fast = speeds_a >= FAST_PX_PER_FRAME
    return {
        "frames": n, "h_err_median_px": float(np.median(h_err)), "h_err_max_px": float(np.max(h_err)),
        "targets_evaluated": int(found_a.size),
        "recall_moving": float(found_a.mean()) if found_a.size else float("nan"),
        "recall_moving_fast": float(found_a[fast].mean()) if fast.any() else float("nan"),
        "recall_moving_slow": float(found_a[~fast].mean()) if (~fast).any() else float("nan"),
        "background_fraction": float(np.mean(bg)), "clutter_fraction": float(np.mean(cl)) if cl else 0.0,
        "cascade_drift_sift_px": drift["sift"], "cascade_drift_orb_px": drift["orb"],
    }


def real_frames_fraction(frames: Sequence[np.ndarray], params: MaskParams, short: int = 1, long: int = 5,
                         max_side: int = 1344, max_features: int = 4000, orb_features: int = 500) -> dict:
    """Mean fraction of pixels set in the dual mask over the frames that have both references: offline
    (SIFT, independent intervals, at ``max_side``) and online (ORB cascade, native resolution)."""
    g = [to_gray(f) for f in frames]
    ps = processing_size(g[0].shape[0], g[0].shape[1], max_side)
    small = [resize_to(x, ps) for x in g]
    feats = [detect_features(x, "sift", max_features) for x in small]
    off = []
    for i in range(long, len(g)):
        rs = estimate_homography(feats[i - short], feats[i], seed=i)
        rl = estimate_homography(feats[i - long], feats[i], seed=i + 1000)
        m = kinds_from_pairs(small[i], (small[i - short], rs), (small[i - long], rl), params, DUAL).dual
        off.append(float((m > 0).mean()))
    fe = build_frontend(FrontEndParams(params, short, long, features="orb", max_features=orb_features,
                                       max_side=None), "online")
    on = [float((r.masks.dual > 0).mean()) for r in (fe.push(x) for x in g)][long:]
    return {"frames": len(g), "offline_dual_fraction": float(np.mean(off)), "online_dual_fraction": float(np.mean(on))}
