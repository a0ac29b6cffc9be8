"""Dual-interval motion mask: Algorithm 1 of the paper, Step 2 and Step 3, literally.

    D_s = Threshold(GaussianBlur(Delta_{t,short}, blur x blur), tau_s)
    D_l = Open(Threshold(Delta_{t,long}, tau_l), K_open)
    M   = Close(D_s AND D_l, K_close)

``Threshold(x, tau)`` is OpenCV's THRESH_BINARY: a pixel is set when x > tau (strictly). Masks are uint8 0/255.
A missing difference (no frame t-k, or a failed homography) is ``None`` and gives an all-zero mask for that
interval, hence an all-zero dual mask. These are the steps; the kinds ``short``, ``long`` and ``dual`` of
:mod:`pipeline.motion.kinds` are made of them (every caller computes masks through that registry).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterator, Mapping, Optional, Sequence

import cv2
import numpy as np

KERNEL_SHAPES = {"ellipse": cv2.MORPH_ELLIPSE, "rect": cv2.MORPH_RECT, "cross": cv2.MORPH_CROSS}


@dataclass(frozen=True)
class MaskParams:
    """Thresholds and kernels of Algorithm 1 (plain values; build it from config with ``MaskParams(**d)``)."""

    tau_s: float = 12
    tau_l: float = 25
    blur_ksize: int = 5
    open_ksize: int = 3
    close_ksize: int = 7
    kernel_shape: str = "ellipse"

    def __post_init__(self) -> None:
        if not self.tau_l > self.tau_s:
            raise ValueError(f"tau_l ({self.tau_l}) must be greater than tau_s ({self.tau_s}) (paper Sec. III-C)")
        if self.blur_ksize < 1 or self.blur_ksize % 2 == 0:
            raise ValueError(f"blur_ksize must be a positive odd integer, got {self.blur_ksize}")
        for name in ("open_ksize", "close_ksize"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.kernel_shape not in KERNEL_SHAPES:
            raise ValueError(f"kernel_shape must be one of {sorted(KERNEL_SHAPES)}, got {self.kernel_shape!r}")

    def kernel(self, size: int) -> np.ndarray:
        """Structuring element of ``size`` in the configured shape."""
        return cv2.getStructuringElement(KERNEL_SHAPES[self.kernel_shape], (int(size), int(size)))


class MotionMasks(Mapping[str, np.ndarray]):
    """One frame's masks by kind (uint8, 0/255, same size), in the order they were computed; ``m.dual`` is
    ``m["dual"]``. Algorithm 1 gives the three masks short, long and dual; the front ends compute every kind of
    :mod:`pipeline.motion.kinds`."""

    def __init__(self, masks: Mapping[str, np.ndarray]) -> None:
        self._masks = dict(masks)

    def __getitem__(self, kind: str) -> np.ndarray:
        return self._masks[kind]

    def __iter__(self) -> Iterator[str]:
        return iter(self._masks)

    def __len__(self) -> int:
        return len(self._masks)

    def __getattr__(self, kind: str) -> np.ndarray:
        try:
            return self.__dict__["_masks"][kind]
        except KeyError:
            raise AttributeError(f"no {kind!r} mask (kinds: {list(self.__dict__.get('_masks', {}))})") from None

    def map(self, fn: Callable[[np.ndarray], np.ndarray]) -> "MotionMasks":
        """The same kinds with ``fn`` applied to each mask (e.g. resized to the frame size)."""
        return MotionMasks({k: fn(m) for k, m in self._masks.items()})

    @property
    def shape(self) -> tuple[int, int]:
        return next(iter(self._masks.values())).shape

    @staticmethod
    def zeros(shape: tuple[int, int], kinds: Sequence[str] = ("short", "long", "dual")) -> "MotionMasks":
        """All-zero masks (a frame with neither reference)."""
        return MotionMasks({k: np.zeros(shape, np.uint8) for k in kinds})


def short_mask(diff: Optional[np.ndarray], params: MaskParams, shape: tuple[int, int]) -> np.ndarray:
    """D_s: Gaussian blur then the low threshold tau_s."""
    if diff is None:
        return np.zeros(shape, np.uint8)
    k = int(params.blur_ksize)
    blurred = cv2.GaussianBlur(diff, (k, k), 0)
    return cv2.threshold(blurred, float(params.tau_s), 255, cv2.THRESH_BINARY)[1]


def long_mask(diff: Optional[np.ndarray], params: MaskParams, shape: tuple[int, int]) -> np.ndarray:
    """D_l: the strict threshold tau_l then a morphological opening."""
    if diff is None:
        return np.zeros(shape, np.uint8)
    raw = cv2.threshold(diff, float(params.tau_l), 255, cv2.THRESH_BINARY)[1]
    return cv2.morphologyEx(raw, cv2.MORPH_OPEN, params.kernel(params.open_ksize))


def fused_mask(d_s: np.ndarray, d_l: np.ndarray, params: MaskParams) -> np.ndarray:
    """M = Close(D_s AND D_l, K_close): Algorithm 1's fusion of the two binarised masks."""
    inter = cv2.bitwise_and(d_s, d_l)
    return cv2.morphologyEx(inter, cv2.MORPH_CLOSE, params.kernel(params.close_ksize))


def check_differences(diffs: Sequence[Optional[np.ndarray]], shape: Optional[tuple[int, int]],
                      who: str) -> tuple[int, int]:
    """The frame shape the differences share (``None`` entries = no reference; ``shape`` needed when all are
    ``None``); ValueError naming ``who`` when one is not uint8 of that shape."""
    present = [d for d in diffs if d is not None]
    if shape is None:
        if not present:
            raise ValueError(f"{who}: every difference is missing; pass shape=(h, w)")
        shape = present[0].shape
    for d in present:
        if d.dtype != np.uint8 or d.shape != tuple(shape):
            raise ValueError(f"difference maps must be uint8 of shape {tuple(shape)}, got {d.dtype} {d.shape}")
    return tuple(shape)
