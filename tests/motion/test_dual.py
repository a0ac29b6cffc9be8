"""Algorithm 1 (Steps 2-3), literally, and its zero-mask rules: the registry's kinds short, long and dual."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from pipeline.motion import KindsParams, MaskParams, MotionMasks, compute_kinds, kinds_from_pairs
from pipeline.motion.gmc import HomographyResult, failed
from pipeline.motion.kinds import PAPER_KINDS

P = MaskParams(tau_s=12, tau_l=25, blur_ksize=5, open_ksize=3, close_ksize=7, kernel_shape="ellipse")
PAPER = KindsParams(PAPER_KINDS)


def paper_masks(diff_short, diff_long, params, shape=None) -> MotionMasks:
    """Algorithm 1's three masks from the compensated differences."""
    return compute_kinds(diff_short, diff_long, params, PAPER, shape)


def paper_masks_from_pairs(cur, short, long, params) -> MotionMasks:
    """Algorithm 1's three masks from the homographies."""
    return kinds_from_pairs(cur, short, long, params, PAPER)


def test_matches_the_algorithm_step_by_step():
    rng = np.random.default_rng(0)
    ds = rng.integers(0, 40, (60, 80)).astype(np.uint8)
    dl = rng.integers(0, 60, (60, 80)).astype(np.uint8)
    m = paper_masks(ds, dl, P)
    k_open = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
    k_close = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7))
    d_s = np.where(cv2.GaussianBlur(ds, (5, 5), 0) > 12, 255, 0).astype(np.uint8)
    d_l = cv2.morphologyEx(np.where(dl > 25, 255, 0).astype(np.uint8), cv2.MORPH_OPEN, k_open)
    fused = cv2.morphologyEx(d_s & d_l, cv2.MORPH_CLOSE, k_close)
    assert np.array_equal(m.short, d_s) and np.array_equal(m.long, d_l) and np.array_equal(m.dual, fused)
    for a in (m.short, m.long, m.dual):
        assert a.dtype == np.uint8 and set(np.unique(a)) <= {0, 255}


def test_thresholds_are_strict_and_open_removes_specks():
    ds = np.zeros((40, 40), np.uint8)
    dl = np.zeros((40, 40), np.uint8)
    dl[5, 5] = 200               # an isolated pixel: removed by the opening
    dl[20:30, 20:30] = 26        # just above tau_l
    dl[0:10, 30:40] = 25         # equal to tau_l: not set
    ds[18:32, 18:32] = 100
    m = paper_masks(ds, dl, P)
    assert m.long[5, 5] == 0 and m.long[25, 25] == 255 and m.long[5, 35] == 0
    assert m.dual[25, 25] == 255 and m.dual[5, 5] == 0


def test_missing_interval_gives_zero_masks():
    d = np.full((30, 30), 100, np.uint8)
    m = paper_masks(d, None, P)
    assert m.short.any() and not m.long.any() and not m.dual.any()
    m = paper_masks(None, d, P)
    assert not m.short.any() and m.long.any() and not m.dual.any()
    m = paper_masks(None, None, P, shape=(30, 30))
    assert m.dual.shape == (30, 30) and not m.dual.any()
    with pytest.raises(ValueError, match="shape"):
        paper_masks(None, None, P)
    z = MotionMasks.zeros((5, 6))
    assert z.short.shape == (5, 6) and not z.dual.any()


def test_failed_pair_gives_zero_mask_for_that_interval():
    cur = np.full((30, 30), 200, np.uint8)
    ref = np.zeros((30, 30), np.uint8)
    ok = HomographyResult(np.eye(3), True, 50, 60, 0.1, "")
    m = paper_masks_from_pairs(cur, (ref, ok), (ref, failed("too_few_inliers")), P)
    assert m.short.all() and not m.long.any() and not m.dual.any()
    m = paper_masks_from_pairs(cur, (ref, ok), (ref, ok), P)
    assert m.dual.all()


def test_params_validated():
    with pytest.raises(ValueError, match="tau_l"):
        MaskParams(tau_s=30, tau_l=20)
    with pytest.raises(ValueError, match="odd"):
        MaskParams(blur_ksize=4)
    with pytest.raises(ValueError, match="kernel_shape"):
        MaskParams(kernel_shape="hexagon")
    with pytest.raises(ValueError, match="uint8"):
        paper_masks(np.zeros((5, 5), np.float32), None, P)
