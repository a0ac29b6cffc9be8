"""Global motion compensation (paper Sec. III-C): features, homography H_{t,t-k}, warping with a valid region.

Everything here is a pure function on numpy arrays: no files, no config objects.

Conventions
- Frames are single-channel ``uint8`` grey images (``to_gray`` converts BGR).
- ``H`` maps pixel coordinates of the reference frame ``t-k`` onto the current frame ``t``
  (``x_t ~ H x_{t-k}``), the convention of the synthetic ground truth.
- Failures of the normal flow (a textureless frame, too few matches or inliers, a degenerate ``H``, frames of
  different sizes) are *results* (``HomographyResult.ok == False`` with a ``reason``), never exceptions.
  Exceptions (``ValueError``) are raised only for programming errors such as a colour image where grey is
  expected, so that OpenCV never sees an argument it would fail on deep inside.

Determinism: OpenCV's RANSAC draws from OpenCV's global (per-thread) RNG, so ``estimate_homography`` reseeds
it with ``cv2.setRNGSeed(seed)`` right before each call; keypoints are sorted into a canonical order because
OpenCV's parallel detectors may emit them in thread order; the matcher is a brute-force one (exact, no
randomised index). Callers that need bit-identical results across processes also call
``cv2.setNumThreads(1)`` (see :func:`single_thread_opencv`), as the parallel detectors may otherwise keep a
different set of keypoints at the ``max_features`` cut.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import cv2
import numpy as np

FEATURE_KINDS = ("sift", "orb")

# Sanity bounds of an estimated homography (why: RANSAC on a few clustered or collinear matches can return a
# finite but absurd H; between frames of a UAV video the scale change is far from 4x and the view never folds).
MAX_AREA_CHANGE = 4.0  # |det| of the upper-left 2x2 block of the normalised H must lie in [1/4, 4]


def single_thread_opencv() -> None:
    """Pin OpenCV to one thread: workers of a process pool must not oversubscribe the cores, and SIFT/ORB keep
    the same keypoints only when their parallel loops run in one fixed order."""
    cv2.setNumThreads(1)


def to_gray(frame: np.ndarray) -> np.ndarray:
    """Grey ``uint8`` view of a BGR, BGRA or grey frame (clear ``ValueError`` for anything else)."""
    if not isinstance(frame, np.ndarray) or frame.dtype != np.uint8:
        raise ValueError(f"expected a uint8 numpy image, got {type(frame).__name__} {getattr(frame, 'dtype', '')}")
    if frame.ndim == 2:
        return frame
    if frame.ndim == 3 and frame.shape[2] == 1:
        return frame[:, :, 0]
    if frame.ndim == 3 and frame.shape[2] == 3:
        return cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    if frame.ndim == 3 and frame.shape[2] == 4:
        return cv2.cvtColor(frame, cv2.COLOR_BGRA2GRAY)
    raise ValueError(f"expected a HxW, HxWx1, HxWx3 or HxWx4 image, got shape {frame.shape}")


def _check_gray(gray: np.ndarray, name: str = "gray") -> None:
    if not isinstance(gray, np.ndarray) or gray.dtype != np.uint8 or gray.ndim != 2:
        raise ValueError(
            f"{name}: expected a 2-D uint8 grey image, got {type(gray).__name__} "
            f"{getattr(gray, 'shape', '')} {getattr(gray, 'dtype', '')} (use motion.to_gray first)"
        )
    if gray.shape[0] < 8 or gray.shape[1] < 8:
        raise ValueError(f"{name}: image {gray.shape} is too small (at least 8x8)")


@dataclass(frozen=True, eq=False)
class Features:
    """Keypoints of one frame as plain arrays (picklable, so workers can pass them around).

    ``pts``: (N, 2) float32 pixel coordinates (x, y); ``desc``: (N, D) descriptors (float32 for SIFT,
    uint8 for ORB); ``shape``: (height, width) of the image they were detected on; ``kind``: detector name.
    """

    pts: np.ndarray
    desc: np.ndarray
    shape: tuple[int, int]
    kind: str

    def __len__(self) -> int:
        return int(self.pts.shape[0])


_DETECTORS: dict[tuple[str, int, int], object] = {}


def _detector(kind: str, max_features: int, orb_levels: int) -> object:
    # Detectors are cached per process: creating SIFT is cheap but ORB's pyramid buffers are not.
    key = (kind, max_features, orb_levels)
    det = _DETECTORS.get(key)
    if det is None:
        if kind == "sift":
            det = cv2.SIFT_create(nfeatures=max(0, max_features))
        elif kind == "orb":
            # ORB needs a positive cap; its FAST threshold 20 is the OpenCV default.
            det = cv2.ORB_create(nfeatures=max_features if max_features > 0 else 5000, nlevels=int(orb_levels))
        else:
            raise ValueError(f"unknown feature kind {kind!r}; expected one of {FEATURE_KINDS}")
        _DETECTORS[key] = det
    return det


def detect_features(gray: np.ndarray, kind: str = "sift", max_features: int = 0, orb_levels: int = 1) -> Features:
    """Detect and describe keypoints of a grey frame; a textureless frame gives zero features, not an error.

    ``max_features`` caps the keypoints (strongest first; 0 = no cap for SIFT, 5000 for ORB). ``orb_levels`` is
    ORB's pyramid depth: 1 by default, because consecutive video frames differ by far less than ORB's 1.2x level
    step and keypoints of coarse levels are localised only to a few pixels (measured on the synthetic video:
    cascaded H(t,t-5) drift 0.6 px with 1 level, 1.8 px with 3, 4.9 px with OpenCV's default 8). Keypoints are
    returned in a canonical order (response, then position) so the result does not depend on OpenCV's
    thread schedule.
    """
    _check_gray(gray)
    if orb_levels < 1:
        raise ValueError(f"orb_levels must be >= 1, got {orb_levels}")
    det = _detector(kind, int(max_features), int(orb_levels))
    kps, desc = det.detectAndCompute(gray, None)
    dim, dtype = (128, np.float32) if kind == "sift" else (32, np.uint8)
    if not kps or desc is None:
        return Features(np.zeros((0, 2), np.float32), np.zeros((0, dim), dtype), gray.shape, kind)
    pts = np.array([kp.pt for kp in kps], dtype=np.float32)
    resp = np.array([kp.response for kp in kps], dtype=np.float32)
    order = np.lexsort((pts[:, 0], pts[:, 1], -resp))
    return Features(np.ascontiguousarray(pts[order]), np.ascontiguousarray(desc[order]), gray.shape, kind)


@dataclass(frozen=True, eq=False)
class HomographyResult:
    """Outcome of one homography estimate.

    ``H``: 3x3 float64 mapping the reference frame onto the current one (identity when ``ok`` is False, only
    as a placeholder: a failed pair must give a zero mask, never be warped); ``inliers``: RANSAC inliers;
    ``matches``: matches that passed the ratio test; ``reproj_err_px``: mean reprojection error of the
    inliers in pixels (NaN if failed); ``reason``: '' if ok, else one of ``FAIL_REASONS``.
    """

    H: np.ndarray = field(default_factory=lambda: np.eye(3))
    ok: bool = False
    inliers: int = 0
    matches: int = 0
    reproj_err_px: float = float("nan")
    reason: str = ""

    def as_dict(self) -> dict:
        """JSON-ready statistics (the H itself is not stored)."""
        err = None if not np.isfinite(self.reproj_err_px) else round(float(self.reproj_err_px), 4)
        return {"ok": self.ok, "inliers": self.inliers, "matches": self.matches, "reproj_err_px": err,
                "reason": self.reason}


FAIL_REASONS = (
    "missing_reference",  # no frame t-k in the sequence (start or a gap): set by callers
    "size_mismatch",      # the two frames have different sizes
    "too_few_features",   # a textureless frame (fewer than 4 keypoints)
    "too_few_matches",    # fewer than max(4, min_inliers) matches passed the ratio test
    "too_few_inliers",    # RANSAC found fewer than min_inliers inliers (or no model)
    "degenerate",         # non-finite H, folded or with an absurd scale change
    "cascade_broken",     # online: a short homography of the window failed, so the product is unknown
)


def failed(reason: str, matches: int = 0, inliers: int = 0) -> HomographyResult:
    """A failed result with ``reason`` (one of ``FAIL_REASONS``)."""
    assert reason in FAIL_REASONS, reason
    return HomographyResult(np.eye(3), False, inliers, matches, float("nan"), reason)


_MATCHERS: dict[int, cv2.BFMatcher] = {}
_BLOCK = 1024  # query rows per distance block: bounds memory to _BLOCK x N floats whatever max_features is


def _ratio_match_l2(q: np.ndarray, t: np.ndarray, ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact brute-force L2 ratio test by matrix products (about 4x faster than cv2.BFMatcher here).

    OpenCV's SIFT descriptors are integers 0..255 stored as float32, so every dot product (at most
    128 * 255**2 < 2**24) and every squared distance is an integer that float32 represents exactly: the result
    is exact and independent of the BLAS summation order or thread count (bit-identical across workers).
    Ties of the nearest neighbour go to the lowest index, like an argmin.
    """
    q32 = np.ascontiguousarray(q, np.float32)
    t32 = np.ascontiguousarray(t, np.float32)
    tn = np.einsum("ij,ij->i", t32, t32)
    qn = np.einsum("ij,ij->i", q32, q32)
    qi_all, ti_all = [], []
    r2 = float(ratio) ** 2
    for a in range(0, q32.shape[0], _BLOCK):
        blk = q32[a:a + _BLOCK]
        d = blk @ t32.T
        d *= -2.0
        d += tn[None, :]  # |t|^2 - 2 q.t = squared distance - |q|^2 (the row constant added back below)
        rows = np.arange(blk.shape[0])
        j1 = np.argmin(d, axis=1)
        d1 = d[rows, j1] + qn[a:a + _BLOCK]
        d[rows, j1] = np.inf
        d2 = d.min(axis=1) + qn[a:a + _BLOCK]
        keep = d1 < r2 * d2  # d1/d2 < ratio on distances == on squared distances with ratio^2
        qi_all.append(rows[keep] + a)
        ti_all.append(j1[keep])
    return np.concatenate(ti_all).astype(np.int64), np.concatenate(qi_all).astype(np.int64)


def match_features(ref: Features, cur: Features, ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """Lowe-ratio matches between two feature sets: (ref_idx, cur_idx) int arrays, ordered by cur_idx.

    Brute force, exact and deterministic (FLANN's randomised trees are seeded from the C library's rand, which
    is not ours to seed): matrix products for SIFT (L2), cv2.BFMatcher for ORB (Hamming).
    """
    if len(ref) < 2 or len(cur) < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    if ref.kind != cur.kind:
        raise ValueError(f"cannot match {ref.kind} features against {cur.kind} features")
    if ref.kind == "sift":
        return _ratio_match_l2(cur.desc, ref.desc, ratio)
    matcher = _MATCHERS.get(cv2.NORM_HAMMING)
    if matcher is None:
        matcher = _MATCHERS[cv2.NORM_HAMMING] = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=False)
    # query = current frame, train = reference frame
    knn = matcher.knnMatch(cur.desc, ref.desc, k=2)
    qi, ti = [], []
    for pair in knn:
        if len(pair) == 2 and pair[0].distance < ratio * pair[1].distance:
            qi.append(pair[0].queryIdx)
            ti.append(pair[0].trainIdx)
    return np.asarray(ti, np.int64), np.asarray(qi, np.int64)


def check_homography(H: np.ndarray, shape: tuple[int, int]) -> bool:
    """True when ``H`` is finite, keeps orientation, changes area (at the origin and of the whole frame) by less
    than ``MAX_AREA_CHANGE`` and maps the image corners to a convex quadrilateral in front of the camera."""
    if H is None or H.shape != (3, 3) or not np.all(np.isfinite(H)) or abs(H[2, 2]) < 1e-12:
        return False
    Hn = H / H[2, 2]
    det = float(np.linalg.det(Hn[:2, :2]))
    if not (1.0 / MAX_AREA_CHANGE <= det <= MAX_AREA_CHANGE):
        return False
    h, w = shape
    corners = np.array([[0, 0, 1], [w, 0, 1], [w, h, 1], [0, h, 1]], np.float64).T
    proj = Hn @ corners
    if np.any(proj[2] <= 1e-9):
        return False
    q = (proj[:2] / proj[2]).T
    edges = np.roll(q, -1, axis=0) - q
    cross = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
    if not np.all(cross > 0):
        return False
    # the whole frame's area change too (strong perspective passes the 2x2 test at the origin only)
    area = 0.5 * abs(float(np.dot(q[:, 0], np.roll(q[:, 1], -1)) - np.dot(q[:, 1], np.roll(q[:, 0], -1))))
    return 1.0 / MAX_AREA_CHANGE <= area / float(w * h) <= MAX_AREA_CHANGE


def estimate_homography(
    ref: Features,
    cur: Features,
    ratio: float = 0.75,
    reproj: float = 3.0,
    min_inliers: int = 15,
    seed: int = 0,
    max_iters: int = 2000,
    confidence: float = 0.995,
) -> HomographyResult:
    """H mapping the reference frame (``ref``, frame t-k) onto the current one (``cur``, frame t).

    Ratio test, then RANSAC with inlier threshold ``reproj`` px (OpenCV refines the model on the inliers);
    fewer than ``min_inliers`` inliers or a degenerate H give a failed result. ``seed`` reseeds OpenCV's RNG
    first, so the result depends only on the inputs and the seed.
    """
    if ref.shape != cur.shape:
        return failed("size_mismatch")
    if len(ref) < 4 or len(cur) < 4:
        return failed("too_few_features")
    ri, ci = match_features(ref, cur, ratio)
    n_match = int(ri.size)
    if n_match < max(4, min_inliers):
        return failed("too_few_matches", matches=n_match)
    src = ref.pts[ri].reshape(-1, 1, 2)
    dst = cur.pts[ci].reshape(-1, 1, 2)
    return fit_homography(src, dst, cur.shape, reproj, min_inliers, seed, max_iters, confidence)


def fit_homography(
    src: np.ndarray,
    dst: np.ndarray,
    shape: tuple[int, int],
    reproj: float,
    min_inliers: int,
    seed: int,
    max_iters: int,
    confidence: float,
    accept: Optional[Callable[[np.ndarray], bool]] = None,
) -> HomographyResult:
    """RANSAC fit of H mapping ``src`` onto ``dst`` (matched points, N x 1 x 2 float32) and its checks: at least
    ``min_inliers`` inliers, :func:`check_homography` on a frame of ``shape``, then ``accept(H)`` (normalised H)
    when given; a failed check is a failed result. ``seed`` reseeds OpenCV's RNG first (results depend only on the
    inputs and the seed). ``matches`` of the result is ``len(src)``; the error is the mean inlier reprojection."""
    n_match = int(src.shape[0])
    cv2.setRNGSeed(int(seed) & 0x7FFFFFFF)
    H, inl = cv2.findHomography(src, dst, cv2.RANSAC, float(reproj), maxIters=int(max_iters),
                                confidence=float(confidence))
    if H is None or inl is None:
        return failed("too_few_inliers", matches=n_match)
    inl = inl.ravel().astype(bool)
    n_inl = int(inl.sum())
    if n_inl < min_inliers:
        return failed("too_few_inliers", matches=n_match, inliers=n_inl)
    if not check_homography(H, shape):
        return failed("degenerate", matches=n_match, inliers=n_inl)
    H = H / H[2, 2]
    if accept is not None and not accept(H):
        return failed("degenerate", matches=n_match, inliers=n_inl)
    proj = cv2.perspectiveTransform(src[inl].astype(np.float64), H)
    err = float(np.mean(np.linalg.norm(proj - dst[inl], axis=2)))
    return HomographyResult(H, True, n_inl, n_match, err, "")


def warp_with_valid(img: np.ndarray, H: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Warp ``img`` (frame t-k) into frame t's coordinates with ``H``; also return the valid region R.

    R is the same warp applied to an all-ones image (nearest neighbour, border 0): 1 where frame t-k has
    data. The image itself is warped bilinearly with a replicated border, so the pixels at the rim of R are not
    blended with black (which would light up a false motion frame along the border).
    """
    _check_gray(img, "img")
    h, w = int(shape[0]), int(shape[1])
    H = np.asarray(H, np.float64)
    warped = cv2.warpPerspective(img, H, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    ones = np.ones(img.shape, np.uint8)
    valid = cv2.warpPerspective(ones, H, (w, h), flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT,
                                borderValue=0)
    return warped, valid


def compensated_diff(cur: np.ndarray, ref: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Delta_{t,k} = |I_t - W(I_{t-k}, H)| * R_{t-k} (uint8)."""
    _check_gray(cur, "cur")
    warped, valid = warp_with_valid(ref, H, cur.shape)
    diff = cv2.absdiff(cur, warped)
    return cv2.multiply(diff, valid)


def corner_error(H_est: np.ndarray, H_true: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Distances in pixels between the image corners mapped by ``H_est`` and by ``H_true`` (4 values)."""
    h, w = shape
    c = np.array([[[0, 0]], [[w - 1, 0]], [[w - 1, h - 1]], [[0, h - 1]]], np.float64)
    a = cv2.perspectiveTransform(c, np.asarray(H_est, np.float64))
    b = cv2.perspectiveTransform(c, np.asarray(H_true, np.float64))
    return np.linalg.norm(a - b, axis=2).ravel()


def processing_size(height: int, width: int, max_side: int | None) -> tuple[int, int]:
    """(height, width) at which a frame is processed: scaled down (aspect kept) so the long side is at most
    ``max_side``; ``None`` or 0 keeps the native size. Frames are never scaled up."""
    if not max_side or max(height, width) <= max_side:
        return int(height), int(width)
    s = float(max_side) / max(height, width)
    return max(8, int(round(height * s))), max(8, int(round(width * s)))


def resize_to(gray: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Area-downscale (or keep) a grey frame to ``shape`` (height, width)."""
    if gray.shape == tuple(shape):
        return gray
    return cv2.resize(gray, (int(shape[1]), int(shape[0])), interpolation=cv2.INTER_AREA)


def upscale_mask(mask: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Nearest-neighbour resize of a 0/255 mask to the frame size (keeps it binary)."""
    if mask.shape == tuple(shape):
        return mask
    return cv2.resize(mask, (int(shape[1]), int(shape[0])), interpolation=cv2.INTER_NEAREST)
