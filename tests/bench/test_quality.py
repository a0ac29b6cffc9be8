"""Correctness on the project's synthetic video (ground-truth H and moving boxes) and on real drone frames.

The measured figures are also in reports/bench/motion.md (``python -m pipeline.bench motion``)."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from pipeline.bench.quality import real_frames_fraction, synthetic_quality
from pipeline.motion import (
    FrontEndParams,
    MaskParams,
    build_frontend,
    corner_error,
    detect_features,
    estimate_homography,
    KindsParams,
    kinds_from_pairs,
    single_thread_opencv,
    to_gray,
)

single_thread_opencv()


def online(**kw):
    """The online front end on native-resolution frames (the tests' frames are small)."""
    return build_frontend(FrontEndParams(**{"max_side": None, **kw}), "online")
REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "ard100-phantom05" / "sequences" / "phantom05_0600"


@pytest.fixture(scope="module")
def synth_seq():
    from pipeline import scene
    params = {"width": 640, "height": 360, "frames": 11, "targets": [8, 12], "clutter": [8, 12],
              "target_size": [8, 40], "speed": [0.3, 8.0], "jpeg_quality": 90, "noise_sigma": 2.0,
              "flicker": 0.04, "jitter_px": 2.0}
    return scene.synthesize_sequence(params, scene.sequence_seed(0, "val", 0))


def test_synthetic_sift_homography_error_recall_background(synth_seq):
    q = synthetic_quality(synth_seq, MaskParams(), max_features=4000)
    # reported: {q}
    assert q["h_err_median_px"] < 1.0, q
    assert q["recall_moving"] >= 0.7 and q["recall_moving_fast"] >= 0.9, q
    assert q["background_fraction"] < 0.002 and q["clutter_fraction"] < 0.01, q
    assert q["cascade_drift_sift_px"] < 1.0 and q["cascade_drift_orb_px"] < 4.0, q


def test_synthetic_pair_h_per_frame(synth_seq):
    g = [to_gray(f) for f in synth_seq.frames]
    shape = g[0].shape
    feats = [detect_features(x, "sift", 4000) for x in g]
    errs = [np.median(corner_error(estimate_homography(feats[t - 2], feats[t - 1], seed=t).H,
                                   synth_seq.pair_homographies[t], shape)) for t in range(2, len(g) + 1)]
    assert max(errs) < 1.0, errs


@pytest.mark.skipif(not REAL.is_dir(), reason=f"real reference frames absent ({REAL})")
def test_real_frames_background_nearly_empty():
    frames = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in sorted(REAL.glob("*.jpg"))]
    assert len(frames) >= 6 and frames[0].shape == (1080, 1920)
    frac = real_frames_fraction(frames, MaskParams(), max_side=1344)
    # reported in reports/bench/motion.md; measured about 0.07 % (the moving cars)
    assert frac["offline_dual_fraction"] < 0.005, frac
    assert frac["online_dual_fraction"] < 0.01, frac


@pytest.mark.skipif(not REAL.is_dir(), reason=f"real reference frames absent ({REAL})")
def test_real_frames_online_matches_offline_geometry():
    frames = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in sorted(REAL.glob("*.jpg"))[:6]]
    small = [cv2.resize(f, (960, 540), interpolation=cv2.INTER_AREA) for f in frames]
    fe = online(features="orb", max_features=500)
    res = [fe.push(f) for f in small][-1]
    direct = estimate_homography(detect_features(small[0], "sift", 4000), detect_features(small[5], "sift", 4000))
    assert res.long.ok and direct.ok
    assert np.median(corner_error(res.long.H, direct.H, small[0].shape)) < 3.0
    m = kinds_from_pairs(small[5], (small[4], res.short), (small[0], direct), MaskParams(), KindsParams(("dual",)))
    assert m.dual.mean() / 255 < 0.01
