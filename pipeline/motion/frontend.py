"""What the two motion front ends share: their parameters, their per-frame result and the seed rule.

Both front ends (:class:`pipeline.motion.offline.OfflineFrontEnd`, the paper's training masks, and
:class:`pipeline.motion.cascade.OnlineFrontEnd`, what runs on the drone) import this module and have the same shape
(:func:`pipeline.motion.build_frontend` makes one; this module imports neither)::

    fe = build_frontend(params, "offline" | "online", stream="val/uav0000086_00000_v")
    fe.reset(stream)                       # a new sequence (or a cut)
    res = fe.push(frame_bgr, frame_number) # -> FrontEndResult: masks at frame size, the two H results, timings

Features are detected once per frame; frame numbers (not positions) decide which frame is t-k, so a gap breaks the
history exactly as in the masks stage. RANSAC is seeded by one rule, :func:`pair_seed`, from (project seed, stream,
frame, interval): a replay gives the same masks whatever the process, thread or order of the sequences.
"""
from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass, field
from typing import Optional, Protocol

import numpy as np

from pipeline.motion.dual import MaskParams, MotionMasks
from pipeline.motion.gmc import FEATURE_KINDS, HomographyResult
from pipeline.motion.kinds import KindsParams

MODES = ("offline", "online")
LONG_MODES = ("cascade", "direct", "refine")  # online H(t, t-long): product of short H's | direct match | refined
# (see pipeline.motion.cascade for what each mode computes and costs)


def pair_seed(seed: int, stream: str, frame: int, k: int) -> int:
    """RANSAC seed of the pair (frame, frame - k) of ``stream``: a stable hash (never Python's salted ``hash``)."""
    h = hashlib.blake2b(f"{int(seed)}/{stream}/{int(frame)}/{int(k)}".encode(), digest_size=4).digest()
    return int.from_bytes(h, "little") & 0x7FFFFFFF


@dataclass(frozen=True)
class FrontEndParams:
    """Plain values of a front end (build one from config with :func:`pipeline.frontend_config.frontend_params`).

    ``features``/``max_features``: detector and keypoint cap (offline: SIFT 4000; online: ORB 500). ``max_side``
    bounds the processing resolution (0/None: native); masks come back at the frame size. ``window``,
    ``long_mode``, ``refine_radius_px`` and ``refine_reproj_px`` are the online front end's: short homographies
    kept, how H(t, t-long) is obtained (:data:`LONG_MODES`), and for ``refine`` the largest correction a tracked
    point may make to the cascade's prediction and the RANSAC inlier threshold of the tracked points (px at
    processing resolution; tracked points are sub-pixel, so the threshold is tighter than ``reproj``). ``kinds``:
    which mask kinds are computed (:mod:`pipeline.motion.kinds`), their parameters and the warm-up rule.
    """

    mask: MaskParams = field(default_factory=MaskParams)
    short: int = 1
    long: int = 5
    features: str = "sift"
    max_features: int = 4000
    ratio: float = 0.75
    reproj: float = 3.0
    min_inliers: int = 15
    max_side: Optional[int] = 1344
    seed: int = 0
    orb_levels: int = 1
    window: Optional[int] = None
    long_mode: str = "cascade"
    refine_radius_px: float = 8.0
    refine_reproj_px: float = 0.5
    kinds: KindsParams = field(default_factory=KindsParams)

    def __post_init__(self) -> None:
        if not 1 <= self.short < self.long:
            raise ValueError(f"intervals must satisfy 1 <= short < long, got short={self.short} long={self.long}")
        if self.features not in FEATURE_KINDS:
            raise ValueError(f"features {self.features!r} is not one of {FEATURE_KINDS}")
        if not 0 < self.ratio < 1:
            raise ValueError(f"ratio {self.ratio} is not in (0, 1)")
        if self.min_inliers < 4:
            raise ValueError(f"a homography needs at least 4 inliers, got min_inliers={self.min_inliers}")
        if self.orb_levels < 1:
            raise ValueError(f"orb_levels must be >= 1, got {self.orb_levels}")
        if self.window is not None and self.window < self.long:
            raise ValueError(f"window ({self.window}) must hold at least `long` ({self.long}) short homographies")
        if self.long_mode not in LONG_MODES:
            raise ValueError(f"long_mode {self.long_mode!r} is not one of {LONG_MODES}")
        for name in ("refine_radius_px", "refine_reproj_px"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")

    @property
    def intervals(self) -> tuple[int, int]:
        return self.short, self.long

    def as_dict(self) -> dict:
        """JSON-ready (fingerprints, records)."""
        return asdict(self)


@dataclass(frozen=True, eq=False)
class FrontEndResult:
    """One frame's output: the masks of every kind at the frame size, the short and long H results (at the processing
    resolution ``proc_shape``), and the timings in ms (``total_ms`` and the front end's own stages)."""

    masks: MotionMasks
    short: HomographyResult
    long: HomographyResult
    proc_shape: tuple[int, int]
    timings: dict = field(default_factory=dict)


class FrontEnd(Protocol):
    """The shape both front ends have."""

    params: FrontEndParams

    def reset(self, stream: str | None = None) -> None: ...

    def push(self, frame: np.ndarray, frame_number: Optional[int] = None) -> FrontEndResult: ...

