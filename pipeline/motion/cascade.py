"""Online motion front end (paper Sec. III-E): ORB, one detection per frame, three ways to get H(t, t-long).

Per new frame: one feature detection (the previous frames' features and grey images are kept in a window), one
match against frame t-1 and one RANSAC, giving H_{t,t-1}. The long interval's homography depends on
``params.long_mode`` (:data:`pipeline.motion.frontend.LONG_MODES`):

- ``cascade`` (the paper's): the product of the short homographies in the window,
  ``H_{t,t-k} = H_{t,t-1} @ H_{t-1,t-2} @ ... @ H_{t-k+1,t-k}``; a 3x3 product, no image work. Each link's
  sub-pixel error adds up, and on real texture the drift lights up high-contrast static edges in the long
  difference.
- ``direct``: frame t's features matched against frame t-long's kept features (the same ratio test and RANSAC as
  the short pair, seeded with ``pair_seed(seed, stream, t, long)``): one more match + RANSAC per frame, no extra
  detection, no drift. Like the offline masks, it does not need the chain: a failed short pair in between does
  not break it.
- ``refine``: the cascade product as the prediction, corrected by tracking frame t-long's kept keypoints into
  frame t with pyramidal Lucas-Kanade started at the predicted positions (``cv2.calcOpticalFlowPyrLK`` with
  ``OPTFLOW_USE_INITIAL_FLOW``: sub-pixel correspondences from the image pair itself, no descriptor matching),
  keeping points whose correction is at most ``params.refine_radius_px``, then RANSAC with the tight inlier
  threshold ``params.refine_reproj_px`` (``pair_seed`` again) and OpenCV's least-squares refit on the inliers.
  The same keypoints are tracked into frame t-short too, and the short pair becomes
  ``H_{t,t-short} = H_{t,t-long} @ inv(H_{t-short,t-long})``: ORB puts many keypoints on vehicles, and over one
  frame a slow mover stays within any inlier threshold, so the directly matched short H bends toward the movers
  exactly where the short mask must see them; over ``long - short`` frames they are outliers. The corrected short
  H replaces the matched one in the window, so the next predictions drift less. A tracked H that moves a frame
  corner more than ``EXTRAPOLATION_FACTOR`` radii from its prediction is refused (clustered inliers on a
  textureless plane). Where the tracking from the cascade fails (or the chain is broken), t-long's features are
  matched directly (as ``direct``) and the tracking starts again from that match; where that fails too, the
  direct match, or if it failed the product, is used as is. Why the tight threshold: tracked points are sub-pixel, and at the short pairs' 3 px a slow
  mover, or a cluster of points that locked onto the next period of a repetitive facade, still fits a homography
  that bends to it (measured on 120 long pairs of the real-texture benchmark, tracked from the ORB cascade: 0.5 px
  left 2 more than 1 px off at a corner, 1 px 8, 2 px 26). Cost: two Lucas-Kanade passes per frame, no extra detection or match.

Each mode's cost is in the result's ``timings``: ``match_ms`` (the short pair's match), ``long_ms`` (everything the
mode adds: the product; the direct match + RANSAC; the two tracking passes, their RANSACs and the derived short H)
beside ``prep_ms``, ``detect_ms``, ``diff_mask_ms`` and ``total_ms``. Every mode detects features exactly once per
frame.

Frame numbers: ``push`` takes an optional frame number. A gap (t-1 never pushed), a frame of another size
than the previous one, or the first frame starts a new chain: intervals without a reference, or (``cascade``)
whose chain contains a failed short homography, get an all-zero mask (reason ``missing_reference`` /
``size_mismatch`` / ``cascade_broken``). Nothing here raises in the normal flow; a non-image argument is a
``ValueError``.
"""
from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass
from typing import Optional

import cv2
import numpy as np

from pipeline.motion.frontend import LONG_MODES, FrontEndParams, FrontEndResult, pair_seed
from pipeline.motion.kinds import kinds_from_pairs, warm_pair
from pipeline.motion.gmc import (
    Features,
    HomographyResult,
    check_homography,
    corner_error,
    detect_features,
    estimate_homography,
    failed,
    fit_homography,
    processing_size,
    resize_to,
    to_gray,
    upscale_mask,
)

# Lucas-Kanade settings of ``refine``: a 15 px window on 1 pyramid level absorbs the cascade's usual few pixels of
# error (a 21 px window on 2 levels gave the same recall and false background on the real-texture benchmark for
# 1.3x the tracking time); 30 iterations / 0.01 px is OpenCV's usual stopping rule
LK_WINDOW = 15
LK_LEVELS = 1
LK_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01)
# a tracked H may move the frame corners at most this many search radii from the prediction (measured on the
# real-texture benchmark's textureless plane: unguarded fits from one cluster put corners 20-40 px off)
EXTRAPOLATION_FACTOR = 2.0


@dataclass(eq=False)
class _Entry:
    number: int
    gray: np.ndarray
    feats: Features
    H_prev: Optional[HomographyResult]  # H_{t,t-1} of this frame; None for the first frame of a chain


def track_homography(ref_gray: np.ndarray, cur_gray: np.ndarray, ref_pts: np.ndarray, H_pred: np.ndarray,
                     radius: float, reproj: float = 1.0, min_inliers: int = 15, seed: int = 0,
                     max_iters: int = 2000, confidence: float = 0.995, window: Optional[int] = None,
                     levels: Optional[int] = None) -> HomographyResult:
    """Correct a predicted H (reference frame -> current frame) by tracking ``ref_pts`` of the reference frame into
    the current one with pyramidal Lucas-Kanade, started at the positions ``H_pred`` predicts.

    Points that are lost, leave the frame or move more than ``radius`` px from their prediction are dropped; the
    rest go through RANSAC (OpenCV's RNG reseeded with ``seed``) and OpenCV's least-squares refit on the inliers.
    Fewer than ``min_inliers`` inliers, a degenerate H, or one that moves a frame corner more than
    ``EXTRAPOLATION_FACTOR * radius`` from the prediction give a failed result (the caller decides what to fall
    back to). ``matches`` counts the tracked points kept.
    """
    if ref_gray.shape != cur_gray.shape:
        return failed("size_mismatch")
    if ref_pts.shape[0] < 4:
        return failed("too_few_features")
    p0 = np.ascontiguousarray(ref_pts, np.float32).reshape(-1, 1, 2)
    pred = cv2.perspectiveTransform(p0.astype(np.float64), np.asarray(H_pred, np.float64)).astype(np.float32)
    p1, st, _ = cv2.calcOpticalFlowPyrLK(ref_gray, cur_gray, p0, pred.copy(), winSize=(int(window or LK_WINDOW),) * 2,
                                         maxLevel=int(LK_LEVELS if levels is None else levels), criteria=LK_CRITERIA,
                                         flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
    if p1 is None or st is None:
        return failed("too_few_matches")
    h, w = cur_gray.shape
    q = p1.reshape(-1, 2)
    keep = (st.ravel() == 1) & np.all(np.isfinite(q), axis=1)
    keep &= (q[:, 0] >= 0) & (q[:, 0] <= w - 1) & (q[:, 1] >= 0) & (q[:, 1] <= h - 1)
    keep &= np.linalg.norm(q - pred.reshape(-1, 2), axis=1) <= float(radius)
    n = int(keep.sum())
    if n < max(4, min_inliers):
        return failed("too_few_matches", matches=n)
    # no point moved more than `radius`, yet a fit that swings a frame corner far beyond is refused: the inliers are
    # clustered (texture in one corner of a textureless plane) and the far corners are extrapolated
    return fit_homography(p0[keep], p1[keep], cur_gray.shape, reproj, min_inliers, seed, max_iters, confidence,
                          accept=lambda H: not (np.max(corner_error(H, H_pred, cur_gray.shape))
                                                > EXTRAPOLATION_FACTOR * float(radius)))


class OnlineFrontEnd:
    """Streaming dual-interval masks with one detection per frame (see the module docstring for the long modes).

    ``params.features``: 'orb' (the paper's edge front end) or 'sift' (the offline detector in the same loop, for the
    paper's 135 ms comparison). ``params.window`` short homographies are kept (default: ``long``).
    """

    def __init__(self, params: FrontEndParams, stream: str = "") -> None:
        self.params = params
        self.stream = stream
        self.window = params.long if params.window is None else int(params.window)
        if params.long_mode not in LONG_MODES:
            raise ValueError(f"long_mode {params.long_mode!r} is not one of {LONG_MODES}")
        # the last `window` frames (+1: the current one), newest last
        self._buf: deque[_Entry] = deque(maxlen=self.window + 1)
        self._count = 0

    def reset(self, stream: str | None = None) -> None:
        """Forget the history (a new stream, a cut); ``stream`` names it for the seed rule."""
        self._buf.clear()
        self._count = 0
        if stream is not None:
            self.stream = stream

    def _ref(self, k: int) -> Optional[_Entry]:
        """The kept entry k frames before the current one (the buffer holds consecutive frame numbers only)."""
        if len(self._buf) <= k:
            return None
        e = self._buf[-1 - k]
        return e if e.number == self._buf[-1].number - k else None

    def _cascade(self, k: int, end: int = 0) -> tuple[Optional[np.ndarray], HomographyResult]:
        """(reference grey frame t-end-k, H_{t-end,t-end-k}) as a product of the k short homographies between
        them (``end`` = 0: ending at the current frame t)."""
        if len(self._buf) <= k + end:
            return None, failed("missing_reference")
        last = len(self._buf) - 1 - end  # index of frame t-end
        if k == 1 and self._buf[last].H_prev is not None:  # the short pair itself, with its own statistics
            return self._buf[last - 1].gray, self._buf[last].H_prev
        entries = list(self._buf)[last - k:last + 1]  # t-end-k .. t-end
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

    def _direct(self, k: int) -> tuple[Optional[np.ndarray], HomographyResult]:
        """(reference grey frame t-k, H_{t,t-k}) from matching frame t's features against frame t-k's kept ones."""
        p = self.params
        ref, cur = self._ref(k), self._buf[-1]
        if ref is None:
            return None, failed("missing_reference")
        res = estimate_homography(ref.feats, cur.feats, p.ratio, p.reproj, p.min_inliers,
                                  seed=pair_seed(p.seed, self.stream, cur.number, k))
        return ref.gray, res

    def _track(self, k: int, end: int = 0, pred: Optional[np.ndarray] = None) -> Optional[HomographyResult]:
        """H_{t-end,t-end-k} by tracking frame t-end-k's keypoints into frame t-end from ``pred`` (default: the
        cascade's prediction); None where there is nothing to predict from or the tracking fails."""
        p = self.params
        ref, cur = self._ref(k + end), self._ref(end)
        if pred is None:
            _, casc = self._cascade(k, end)
            pred = casc.H if casc.ok else None
        if ref is None or cur is None or pred is None:
            return None
        res = track_homography(ref.gray, cur.gray, ref.feats.pts, pred, p.refine_radius_px, p.refine_reproj_px,
                               p.min_inliers, seed=pair_seed(p.seed, self.stream, cur.number, k))
        return res if res.ok else None

    def _refine(self, k: int) -> tuple[Optional[np.ndarray], HomographyResult, bool]:
        """(reference grey frame t-k, H_{t,t-k}, whether tracking gave it): the cascade product corrected by
        tracking t-k's keypoints. Where that fails (a grossly wrong link puts the prediction out of the tracker's
        reach) or the chain is broken, t-k's kept features are matched directly and the tracking starts from that
        match instead; where that fails too, the direct match (or, if it failed, the product) is the result."""
        ref_gray, casc = self._cascade(k)
        ref = self._ref(k)
        if ref is None:
            return None, casc, False
        tracked = self._track(k) if casc.ok else None
        if tracked is not None:
            return ref.gray, tracked, True
        _, direct = self._direct(k)
        if direct.ok:
            tracked = self._track(k, pred=direct.H)
            return ref.gray, (tracked if tracked is not None else direct), tracked is not None
        return (ref_gray, casc, False) if casc.ok else (ref.gray, direct, False)

    def _refine_short(self, long_res: HomographyResult) -> Optional[HomographyResult]:
        """H_{t,t-short} = H_{t,t-long} @ inv(H_{t-short,t-long}), the second also tracked from t-long's keypoints.

        Why not track t-short's keypoints into t: ORB puts its keypoints on high-contrast vehicles (on asphalt, up to
        two thirds of them on the movers of the real-texture benchmark), and over one frame a slow mover moves less
        than the inlier threshold, so the fit bends toward the movers exactly where the short mask must see them.
        Over ``long - short`` frames the movers are outliers."""
        p = self.params
        mid = self._track(p.long - p.short, end=p.short)
        if mid is None:
            return None
        H = long_res.H @ np.linalg.inv(mid.H)
        cur = self._buf[-1]
        if not check_homography(H, cur.gray.shape):
            return None
        return HomographyResult(H / H[2, 2], True, min(long_res.inliers, mid.inliers),
                                min(long_res.matches, mid.matches), float("nan"), "")

    def _long_pair(self, k: int) -> Optional[tuple[np.ndarray, HomographyResult]]:
        """(reference grey frame t-k, H_{t,t-k}) as this long mode gives it (product, direct match or refined
        product of k frames); None where t-k is not in the window. The warm-up's pair of interval k."""
        p = self.params
        if self._ref(k) is None:
            return None
        if p.long_mode == "refine":
            ref, res, _ = self._refine(k)
        else:
            ref, res = (self._cascade if p.long_mode == "cascade" else self._direct)(k)
        return (ref, res) if ref is not None else None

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
        ref_s, res_s = self._cascade(p.short)  # the short pair itself when short == 1
        t4 = time.perf_counter()
        if p.long_mode == "refine":
            ref_l, res_l, tracked = self._refine(p.long)
            short = self._refine_short(res_l) if tracked and ref_s is not None else None
            if short is not None:
                res_s = short
                if p.short == 1:
                    # the corrected link also predicts the next frames better (ORB's own short H is biased by the
                    # movers); the extrapolation guard of track_homography keeps a bad correction out of the chain
                    # (without it, one bad correction on a textureless plane spoiled the next frames, up to 50 px)
                    self._buf[-1].H_prev = short
        else:
            ref_l, res_l = (self._cascade if p.long_mode == "cascade" else self._direct)(p.long)
        if h_short.reason == "size_mismatch":
            ref_s = ref_l = None
            res_s = res_l = h_short
        warm = None
        if p.kinds.warms and (ref_l is None or not res_l.ok) and h_short.reason != "size_mismatch":
            warm = warm_pair(self._long_pair, p.short, p.long)  # the longest interval short < k < long this mode gives
        t5 = time.perf_counter()
        masks = kinds_from_pairs(gray, (ref_s, res_s) if ref_s is not None else None,
                                 (ref_l, res_l) if ref_l is not None else None, p.mask, p.kinds, warm)
        if masks and masks.shape != full_shape:
            masks = masks.map(lambda m: upscale_mask(m, full_shape))
        t6 = time.perf_counter()
        ms = lambda a, b: 1000.0 * (b - a)  # noqa: E731
        timings = {"prep_ms": ms(t0, t1), "detect_ms": ms(t1, t2), "match_ms": ms(t2, t4), "long_ms": ms(t4, t5),
                   "diff_mask_ms": ms(t5, t6), "total_ms": ms(t0, t6)}
        return FrontEndResult(masks, res_s, res_l, gray.shape, timings)
