"""Motion cues as pure functions on arrays (no files, no config objects).

- :mod:`pipeline.motion.gmc`: features, homography H_{t,t-k} (RANSAC), warping with a valid region,
  compensated difference.
- :mod:`pipeline.motion.dual`: Algorithm 1 (short, long and dual masks).
- :mod:`pipeline.motion.cascade`: the online ORB front end with homography cascading.
"""
from pipeline.motion.cascade import OnlineMotionFrontEnd, OnlineResult
from pipeline.motion.dual import MaskParams, MotionMasks, dual_interval_mask, masks_from_pairs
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

__all__ = [
    "FAIL_REASONS", "Features", "HomographyResult", "MaskParams", "MotionMasks", "OnlineMotionFrontEnd",
    "OnlineResult", "compensated_diff", "corner_error", "detect_features", "dual_interval_mask",
    "estimate_homography", "masks_from_pairs", "processing_size", "single_thread_opencv", "to_gray",
    "warp_with_valid",
]
