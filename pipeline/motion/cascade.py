"""Online motion front end (paper Sec. III-E): ORB + homography cascading over a sliding window.

Per new frame: one feature detection (the previous frame's features are kept), one match against frame t-1
and one RANSAC, giving H_{t,t-1}. Longer intervals are products of the short homographies in the window,

    H_{t,t-k} = H_{t,t-1} @ H_{t-1,t-2} @ ... @ H_{t-k+1,t-k},

then the same compensated differences and Algorithm 1 fusion as offline.

Frame numbers: ``push`` takes an optional frame number. A gap (t-1 never pushed), a frame of another size
than the previous one, or the first frame starts a new chain: intervals without a reference, or whose chain
contains a failed short homography, get an all-zero mask (reason ``missing_reference`` / ``size_mismatch`` /
``cascade_broken``). Nothing here raises in the normal flow; a non-image argument is a ``ValueError``.
"""
from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from pipeline.motion.dual import MaskParams, MotionMasks, masks_from_pairs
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


@dataclass(frozen=True, eq=False)
class OnlineResult:
    """Output of one ``push``: the masks (frame size), the short and long pair results and the timings (ms)."""

    masks: MotionMasks
    short: HomographyResult
    long: HomographyResult
    timings: dict = field(default_factory=dict)


@dataclass(eq=False)
class _Entry:
    number: int
    gray: np.ndarray
    feats: Features
    H_prev: Optional[HomographyResult]  # H_{t,t-1} of this frame; None for the first frame of a chain


class OnlineMotionFrontEnd:
    """Streaming dual-interval masks with one detection and one match per frame.

    ``features``: 'orb' (the paper's edge front end) or 'sift' (the offline detector in the same loop, for the
    paper's 135 ms comparison). ``max_side`` bounds the processing resolution (None: native); masks are
    returned at the frame size. ``seed`` seeds RANSAC per frame (seed + frame number), so a replay is identical.
    ``orb_levels``: ORB pyramid levels (see :func:`~pipeline.motion.gmc.detect_features`).
    """

    def __init__(
        self,
        params: MaskParams,
        short: int = 1,
        long: int = 5,
        features: str = "orb",
        max_features: int = 500,
        ratio: float = 0.75,
        reproj: float = 3.0,
        min_inliers: int = 15,
        window: Optional[int] = None,
        max_side: Optional[int] = None,
        seed: int = 0,
        orb_levels: int = 1,
    ) -> None:
        if not 1 <= short < long:
            raise ValueError(f"intervals must satisfy 1 <= short < long, got short={short} long={long}")
        window = long if window is None else int(window)
        if window < long:
            raise ValueError(f"window ({window}) must hold at least `long` ({long}) short homographies")
        self.params, self.short, self.long, self.window = params, int(short), int(long), window
        self.features, self.max_features = features, int(max_features)
        self.ratio, self.reproj, self.min_inliers = float(ratio), float(reproj), int(min_inliers)
        self.max_side, self.seed, self.orb_levels = max_side, int(seed), int(orb_levels)
        # the last `window` frames (+1: the current one), newest last
        self._buf: deque[_Entry] = deque(maxlen=window + 1)
        self._count = 0

    def reset(self) -> None:
        """Forget the history (a new stream, a cut)."""
        self._buf.clear()

    def _cascade(self, k: int) -> tuple[Optional[np.ndarray], HomographyResult]:
        """(reference grey frame t-k, H_{t,t-k}) as a product of the last k short homographies."""
        if len(self._buf) <= k:
            return None, failed("missing_reference")
        entries = list(self._buf)[-(k + 1):]  # t-k .. t
        H = np.eye(3)
        inl = []
        for i, e in enumerate(reversed(entries[1:])):  # t, t-1, ..., t-k+1: H_{t,t-1} @ H_{t-1,t-2} @ ...
            if e.H_prev is None or not e.H_prev.ok:
                # the current frame's own failure keeps its reason; an older broken link breaks the chain
                return None, (e.H_prev if i == 0 and e.H_prev is not None else failed("cascade_broken"))
            H = H @ e.H_prev.H
            inl.append(e.H_prev.inliers)
        H = H / H[2, 2]
        # the product's statistics: the weakest link, and no reprojection error of its own
        return entries[0].gray, HomographyResult(H, True, int(min(inl)), 0, float("nan"), "")

    def push(self, frame: np.ndarray, frame_number: Optional[int] = None) -> OnlineResult:
        """Add the next frame (BGR or grey) and return its masks. ``frame_number`` defaults to a counter."""
        t0 = time.perf_counter()
        number = self._count + 1 if frame_number is None else int(frame_number)
        self._count = number
        gray_full = to_gray(frame)
        full_shape = gray_full.shape
        shape = processing_size(full_shape[0], full_shape[1], self.max_side)
        gray = resize_to(gray_full, shape)
        t1 = time.perf_counter()
        feats = detect_features(gray, self.features, self.max_features, self.orb_levels)
        t2 = time.perf_counter()

        prev = self._buf[-1] if self._buf else None
        if prev is not None and prev.gray.shape != gray.shape:
            self._buf.clear()
            h_short = failed("size_mismatch")
        elif prev is None or prev.number != number - 1:
            self._buf.clear()  # a gap: t-1 is not there, so no chain reaches back across it
            h_short = failed("missing_reference")
        else:
            h_short = estimate_homography(prev.feats, feats, self.ratio, self.reproj, self.min_inliers,
                                          seed=self.seed * 1_000_003 + number)
        self._buf.append(_Entry(number, gray, feats, h_short if prev is not None and self._buf else None))
        t3 = time.perf_counter()

        ref_s, res_s = self._cascade(self.short)
        ref_l, res_l = self._cascade(self.long)
        if h_short.reason == "size_mismatch":
            res_s = res_l = h_short
        t4 = time.perf_counter()
        masks = masks_from_pairs(gray, (ref_s, res_s) if ref_s is not None else None,
                                 (ref_l, res_l) if ref_l is not None else None, self.params)
        if masks.dual.shape != full_shape:
            masks = MotionMasks(*(upscale_mask(m, full_shape) for m in (masks.short, masks.long, masks.dual)))
        t5 = time.perf_counter()
        ms = lambda a, b: 1000.0 * (b - a)  # noqa: E731
        timings = {"prep_ms": ms(t0, t1), "detect_ms": ms(t1, t2), "match_ms": ms(t2, t3),
                   "cascade_ms": ms(t3, t4), "diff_mask_ms": ms(t4, t5), "total_ms": ms(t0, t5)}
        return OnlineResult(masks, res_s, res_l, timings)
