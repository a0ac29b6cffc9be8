"""Online motion front end (paper Sec. III-E): ORB + homography cascading over a sliding window.

Per new frame: one feature detection (the previous frames' features are kept), one match against frame t-1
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
from dataclasses import dataclass
from typing import Optional

import numpy as np

from pipeline.motion.dual import MotionMasks, masks_from_pairs
from pipeline.motion.frontend import FrontEndParams, FrontEndResult, pair_seed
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
class _Entry:
    number: int
    gray: np.ndarray
    feats: Features
    H_prev: Optional[HomographyResult]  # H_{t,t-1} of this frame; None for the first frame of a chain


class OnlineFrontEnd:
    """Streaming dual-interval masks with one detection and one match per frame.

    ``params.features``: 'orb' (the paper's edge front end) or 'sift' (the offline detector in the same loop, for the
    paper's 135 ms comparison). ``params.window`` short homographies are kept (default: ``long``).
    """

    def __init__(self, params: FrontEndParams, stream: str = "") -> None:
        self.params = params
        self.stream = stream
        self.window = params.long if params.window is None else int(params.window)
        if params.long_mode != "cascade":
            raise ValueError(f"long_mode {params.long_mode!r} is not implemented by this front end")
        # the last `window` frames (+1: the current one), newest last
        self._buf: deque[_Entry] = deque(maxlen=self.window + 1)
        self._count = 0

    def reset(self, stream: str | None = None) -> None:
        """Forget the history (a new stream, a cut); ``stream`` names it for the seed rule."""
        self._buf.clear()
        self._count = 0
        if stream is not None:
            self.stream = stream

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

    def push(self, frame: np.ndarray, frame_number: Optional[int] = None) -> FrontEndResult:
        """Add the next frame (BGR or grey) and return its masks. ``frame_number`` defaults to a counter."""
        p = self.params
        t0 = time.perf_counter()
        number = self._count + 1 if frame_number is None else int(frame_number)
        self._count = number
        gray_full = to_gray(frame)
        full_shape = gray_full.shape
        shape = processing_size(full_shape[0], full_shape[1], p.max_side)
        gray = resize_to(gray_full, shape)
        t1 = time.perf_counter()
        feats = detect_features(gray, p.features, p.max_features, p.orb_levels)
        t2 = time.perf_counter()

        prev = self._buf[-1] if self._buf else None
        if prev is not None and prev.gray.shape != gray.shape:
            self._buf.clear()
            h_short = failed("size_mismatch")
        elif prev is None or prev.number != number - 1:
            self._buf.clear()  # a gap: t-1 is not there, so no chain reaches back across it
            h_short = failed("missing_reference")
        else:
            h_short = estimate_homography(prev.feats, feats, p.ratio, p.reproj, p.min_inliers,
                                          seed=pair_seed(p.seed, self.stream, number, 1))
        self._buf.append(_Entry(number, gray, feats, h_short if prev is not None and self._buf else None))
        t3 = time.perf_counter()

        ref_s, res_s = self._cascade(p.short)
        ref_l, res_l = self._cascade(p.long)
        if h_short.reason == "size_mismatch":
            res_s = res_l = h_short
        t4 = time.perf_counter()
        masks = masks_from_pairs(gray, (ref_s, res_s) if ref_s is not None else None,
                                 (ref_l, res_l) if ref_l is not None else None, p.mask)
        if masks.dual.shape != full_shape:
            masks = MotionMasks(*(upscale_mask(m, full_shape) for m in (masks.short, masks.long, masks.dual)))
        t5 = time.perf_counter()
        ms = lambda a, b: 1000.0 * (b - a)  # noqa: E731
        timings = {"prep_ms": ms(t0, t1), "detect_ms": ms(t1, t2), "match_ms": ms(t2, t3),
                   "cascade_ms": ms(t3, t4), "diff_mask_ms": ms(t4, t5), "total_ms": ms(t0, t5)}
        return FrontEndResult(masks, res_s, res_l, gray.shape, timings)
