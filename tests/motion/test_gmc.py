"""GMC: features, homography estimation against ground truth, failure results, warping with a valid region."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from pipeline.motion import (
    compensated_diff,
    corner_error,
    detect_features,
    estimate_homography,
    single_thread_opencv,
    to_gray,
    warp_with_valid,
)
from pipeline.motion.gmc import check_homography, match_features, processing_size
from fixtures.texture import texture_sequence

single_thread_opencv()
SHAPE = (240, 320)


@pytest.fixture(scope="module")
def seq():
    return texture_sequence(*SHAPE, n=6, seed=3)


@pytest.mark.parametrize("kind", ["sift", "orb"])
def test_homography_matches_ground_truth(seq, kind):
    feats = [detect_features(f, kind, 2000) for f in seq.frames]
    errs = []
    for t in range(2, len(seq.frames) + 1):
        res = estimate_homography(feats[t - 2], feats[t - 1], 0.75, 3.0, 15, seed=t)
        assert res.ok, res.reason
        assert res.inliers >= 15 and res.matches >= res.inliers
        errs.append(np.median(corner_error(res.H, seq.pair_H[t], SHAPE)))
    # the 1 px bound is for SIFT; ORB is checked at a looser bound (it is the online detector)
    assert np.median(errs) < (1.0 if kind == "sift" else 2.0), errs


def test_long_interval_direct_estimate(seq):
    f1, f6 = detect_features(seq.frames[0], "sift"), detect_features(seq.frames[5], "sift")
    res = estimate_homography(f1, f6, seed=0)
    assert res.ok
    assert np.median(corner_error(res.H, seq.H(6, 5), SHAPE)) < 1.0


def test_exact_matcher_agrees_with_opencv_bruteforce(seq):
    a, b = detect_features(seq.frames[0], "sift", 800), detect_features(seq.frames[1], "sift", 800)
    ri, ci = match_features(a, b, 0.75)
    knn = cv2.BFMatcher(cv2.NORM_L2).knnMatch(b.desc, a.desc, k=2)
    ref = {(m.trainIdx, m.queryIdx) for m, n in knn if m.distance < 0.75 * n.distance}
    assert set(zip(ri.tolist(), ci.tolist())) == ref


def test_deterministic_with_seed(seq):
    a, b = detect_features(seq.frames[0], "orb", 500), detect_features(seq.frames[1], "orb", 500)
    r1 = estimate_homography(a, b, seed=7)
    cv2.setRNGSeed(123)  # whatever happened to the global RNG before
    r2 = estimate_homography(a, b, seed=7)
    assert np.array_equal(r1.H, r2.H) and r1.inliers == r2.inliers


def test_textureless_and_degenerate_pairs_fail_cleanly(seq):
    blank = np.full(SHAPE, 128, np.uint8)
    fb = detect_features(blank, "sift")
    assert len(fb) == 0
    ft = detect_features(seq.frames[0], "sift")
    for a, b in ((fb, ft), (ft, fb), (fb, fb)):
        res = estimate_homography(a, b)
        assert not res.ok and res.reason == "too_few_features" and np.array_equal(res.H, np.eye(3))
    # unrelated textures: matches do not agree on one model
    other = detect_features(texture_sequence(*SHAPE, n=1, seed=99).frames[0], "sift")
    res = estimate_homography(other, ft, min_inliers=15)
    assert not res.ok and res.reason in ("too_few_matches", "too_few_inliers", "degenerate")
    assert res.as_dict()["reproj_err_px"] is None


def test_size_mismatch_is_a_result(seq):
    big = cv2.resize(seq.frames[1], (400, 300))
    res = estimate_homography(detect_features(seq.frames[0], "sift"), detect_features(big, "sift"))
    assert not res.ok and res.reason == "size_mismatch"


def test_check_homography():
    assert check_homography(np.eye(3), SHAPE)
    assert not check_homography(np.full((3, 3), np.nan), SHAPE)
    assert not check_homography(np.diag([10.0, 10.0, 1.0]), SHAPE)     # absurd zoom
    assert not check_homography(np.diag([-1.0, 1.0, 1.0]), SHAPE)      # mirror
    assert not check_homography(np.array([[1, 0, 0], [0, 1, 0], [-0.01, 0, 1.0]]), SHAPE)  # horizon in view
    assert not check_homography(np.array([[1, 0, 0], [0, 1, 0], [0.03, 0, 1.0]]), SHAPE)  # frame shrinks > 4x


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ValueError, match="2-D uint8"):
        detect_features(np.zeros((50, 50), np.float32))
    with pytest.raises(ValueError, match="2-D uint8"):
        detect_features(np.zeros((50, 50, 3), np.uint8))
    with pytest.raises(ValueError, match="too small"):
        detect_features(np.zeros((4, 4), np.uint8))
    with pytest.raises(ValueError, match="unknown feature kind"):
        detect_features(np.zeros((50, 50), np.uint8), "surf")
    assert to_gray(np.zeros((10, 12, 3), np.uint8)).shape == (10, 12)


def test_warp_valid_region_and_compensated_diff(seq):
    H = np.array([[1, 0, 20.0], [0, 1, 10.0], [0, 0, 1]])  # shift right 20, down 10
    img = seq.frames[0]
    warped, valid = warp_with_valid(img, H, SHAPE)
    assert valid.dtype == np.uint8 and set(np.unique(valid)) <= {0, 1}
    assert valid[:10].max() == 0 and valid[:, :20].max() == 0 and valid[10:, 20:].min() == 1
    assert np.array_equal(warped[10:, 20:], img[:-10, :-20])
    # a perfectly compensated pair differs by nothing; the uncovered band is masked out, not a false edge
    cur = warped.copy()
    cur[:10] = 0
    cur[:, :20] = 255
    d = compensated_diff(cur, img, H)
    assert d.max() == 0


def test_processing_size():
    assert processing_size(1530, 2720, 1344) == (756, 1344)
    assert processing_size(756, 1344, 1344) == (756, 1344)
    assert processing_size(360, 640, 0) == (360, 640)
