"""Motion cues as pure functions on arrays (no files, no config objects).

- :mod:`pipeline.motion.gmc`: features, homography H_{t,t-k} (RANSAC), warping with a valid region,
  compensated difference.
- :mod:`pipeline.motion.dual`: Algorithm 1 (short, long and dual masks).
- :mod:`pipeline.motion.kinds`: the registry of mask kinds (Algorithm 1's three and the fused kinds beyond it).
- :mod:`pipeline.motion.frontend`: what both front ends share (parameters, result, seed rule).
- :mod:`pipeline.motion.offline`: the offline front end (independent matching per interval: the training masks).
- :mod:`pipeline.motion.cascade`: the online front end (what runs on the drone): one detection per frame, H(t, t-long)
  by the paper's homography cascade, a direct match to t-long's kept features, or the cascade refined by tracking.

:func:`build_frontend` (here, above both front ends: they import :mod:`~pipeline.motion.frontend`, never it them)
makes either from a :class:`FrontEndParams`.
"""
from pipeline.motion.cascade import OnlineFrontEnd
from pipeline.motion.dual import MaskParams, MotionMasks
from pipeline.motion.frontend import (
    LONG_MODES,
    MODES,
    FrontEnd,
    FrontEndParams,
    FrontEndResult,
    pair_seed,
)
from pipeline.motion.kinds import (
    KINDS,
    REGISTRY,
    KindInputs,
    KindsParams,
    MaskKind,
    compute_kinds,
    kinds_from_pairs,
    register,
    warm_pair,
)
from pipeline.motion.gmc import (
    FAIL_REASONS,
    Features,
    HomographyResult,
    compensated_diff,
    corner_error,
    detect_features,
    estimate_homography,
    processing_size,
    single_thread_opencv,
    to_gray,
    warp_with_valid,
)
from pipeline.motion.offline import OfflineFrontEnd

__all__ = [
    "FAIL_REASONS", "KINDS", "REGISTRY", "KindInputs", "KindsParams", "MaskKind", "compute_kinds", "register",
    "Features", "FrontEnd", "FrontEndParams", "FrontEndResult", "HomographyResult", "LONG_MODES",
    "MODES", "MaskParams", "MotionMasks", "OfflineFrontEnd", "OnlineFrontEnd", "build_frontend", "compensated_diff",
    "corner_error", "detect_features", "estimate_homography", "kinds_from_pairs", "pair_seed", "processing_size",
    "single_thread_opencv", "to_gray", "warm_pair", "warp_with_valid",
]


def build_frontend(params: FrontEndParams, mode: str = "offline", stream: str = "") -> FrontEnd:
    """The offline (independent matching per interval) or online (one match per frame, cascade) front end."""
    if mode == "offline":
        return OfflineFrontEnd(params, stream)
    if mode == "online":
        return OnlineFrontEnd(params, stream)
    raise ValueError(f"front-end mode {mode!r} is not one of {MODES}")
