"""Offline motion front end (paper Algorithm 1 and Fig. 3a): the masks the detector is trained on.

Per frame t: SIFT (``params.features``) once; then for each interval k in (short, long) its own ratio-test match
against frame t-k's kept features and its own RANSAC (independent matching: no error is carried from one interval
to the other), the compensated differences and the fusion of Algorithm 1. Features of the frames up to ``long``
back are kept, so every frame is detected once however many pairs it is in.

``observe`` adds a frame's features without computing its masks: the masks stage uses it to resume in the middle
of a sequence (the references of the first pending frame were computed by an earlier run).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Optional

import numpy as np

from pipeline.motion.frontend import FrontEndParams, FrontEndResult, pair_seed
from pipeline.motion.kinds import kinds_from_pairs, warm_pair
from pipeline.motion.gmc import (
    Features,
    HomographyResult,
    detect_features,
    estimate_homography,
    failed,
    processing_size,
    resize_to,
    to_gray,
    upscale_mask,
)


@dataclass(eq=False)
class _Kept:
    gray: np.ndarray  # at processing resolution
    feats: Features
    full_shape: tuple[int, int]


class OfflineFrontEnd:
    """Dual-interval masks with each interval matched independently (see the module docstring)."""

    def __init__(self, params: FrontEndParams, stream: str = "") -> None:
        self.params = params
        self.stream = stream
        self._kept: dict[int, _Kept] = {}
        self._count = 0

    def reset(self, stream: str | None = None) -> None:
        """Forget the history (a new sequence); ``stream`` names it for the seed rule."""
        self._kept.clear()
        self._count = 0
        if stream is not None:
            self.stream = stream

    def has(self, frame_number: int) -> bool:
        """Whether the features of ``frame_number`` are kept."""
        return int(frame_number) in self._kept

    def _prepare(self, frame: np.ndarray) -> _Kept:
        p = self.params
        gray_full = to_gray(frame)
        shape = processing_size(gray_full.shape[0], gray_full.shape[1], p.max_side)
        gray = resize_to(gray_full, shape)
        return _Kept(gray, detect_features(gray, p.features, p.max_features, p.orb_levels), gray_full.shape)

    def observe(self, frame: np.ndarray, frame_number: int) -> None:
        """Keep the features of a reference frame (no masks)."""
        self._kept[int(frame_number)] = self._prepare(frame)

    def _pair(self, t: int, cur: _Kept, k: int) -> tuple[Optional[tuple[np.ndarray, HomographyResult]],
                                                          HomographyResult]:
        """(reference grey frame, H_{t,t-k}) of the pair (t, t-k), matched independently and seeded by the pair's
        rule, and the H result; the pair is None where t-k is not kept or has another size."""
        p = self.params
        ref = self._kept.get(t - k)
        if ref is None:
            return None, failed("missing_reference")
        if ref.full_shape != cur.full_shape:
            return None, failed("size_mismatch")
        res = estimate_homography(ref.feats, cur.feats, p.ratio, p.reproj, p.min_inliers,
                                  seed=pair_seed(p.seed, self.stream, t, k))
        return (ref.gray, res), res

    def push(self, frame: np.ndarray, frame_number: Optional[int] = None) -> FrontEndResult:
        """Masks of the next frame (BGR or grey); ``frame_number`` defaults to a counter."""
        p = self.params
        t0 = time.perf_counter()
        t = self._count + 1 if frame_number is None else int(frame_number)
        self._count = t
        cur = self._kept.get(t) or self._prepare(frame)
        self._kept[t] = cur
        t1 = time.perf_counter()
        (short, res_s), (long, res_l) = (self._pair(t, cur, k) for k in p.intervals)
        warm = None
        if p.kinds.warms and not res_l.ok:  # warm-up: the longest interval short < k < long whose pair succeeds
            warm = warm_pair(lambda k: self._pair(t, cur, k)[0], p.short, p.long)
        t2 = time.perf_counter()
        masks = kinds_from_pairs(cur.gray, short, long, p.mask, p.kinds, warm)
        if masks and masks.shape != cur.full_shape:
            masks = masks.map(lambda m: upscale_mask(m, cur.full_shape))
        for old in [n for n in self._kept if n < t - p.long]:  # frames are pushed in order: never needed again
            del self._kept[old]
        t3 = time.perf_counter()
        ms = lambda a, b: 1000.0 * (b - a)  # noqa: E731
        timings = {"detect_ms": ms(t0, t1), "match_ms": ms(t1, t2), "diff_mask_ms": ms(t2, t3),
                   "total_ms": ms(t0, t3)}
        return FrontEndResult(masks, res_s, res_l, cur.gray.shape, timings)
