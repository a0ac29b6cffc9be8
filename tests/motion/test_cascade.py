"""Online front end: one detection and one match per frame, cascaded H(t, t-5), zero masks without history."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.motion import (
    MaskParams,
    FrontEndParams,
    build_frontend,
    corner_error,
    detect_features,
    estimate_homography,
    masks_from_pairs,
    single_thread_opencv,
)
from pipeline.motion import gmc
from fixtures.texture import texture_sequence

single_thread_opencv()


def online(**kw):
    """The online front end on native-resolution frames (the tests' frames are small)."""
    return build_frontend(FrontEndParams(**{"max_side": None, **kw}), "online")
SHAPE = (240, 320)


@pytest.fixture(scope="module")
def seq():
    return texture_sequence(*SHAPE, n=9, seed=5, targets=5)


def test_history_rules_and_cascade(seq):
    fe = online(short=1, long=5, features="orb", max_features=800)
    out = [fe.push(f) for f in seq.frames]
    assert out[0].short.reason == "missing_reference" and not out[0].masks.short.any()
    for r in out[1:5]:
        assert r.short.ok and r.long.reason == "missing_reference" and not r.masks.dual.any()
    for t in range(6, 10):
        r = out[t - 1]
        assert r.short.ok and r.long.ok
        # ORB keypoints are coarse and five pair errors add up: a few pixels of drift at 320x240 (measured
        # 0.4-3.1 px over seeds and feature counts); the SIFT test below bounds the cascade itself tighter
        assert np.median(corner_error(r.long.H, seq.H(t, 5), SHAPE)) < 4.0
    assert out[-1].masks.dual.any()
    assert set(out[-1].timings) >= {"detect_ms", "match_ms", "diff_mask_ms", "total_ms"}


def test_one_detection_and_one_match_per_frame(seq, monkeypatch):
    calls = {"detect": 0, "estimate": 0}
    real_d, real_e = gmc.detect_features, gmc.estimate_homography

    def d(*a, **k):
        calls["detect"] += 1
        return real_d(*a, **k)

    def e(*a, **k):
        calls["estimate"] += 1
        return real_e(*a, **k)

    import pipeline.motion.cascade as cascade
    monkeypatch.setattr(cascade, "detect_features", d)
    monkeypatch.setattr(cascade, "estimate_homography", e)
    fe = online(features="orb", max_features=500)
    for f in seq.frames:
        fe.push(f)
    assert calls == {"detect": len(seq.frames), "estimate": len(seq.frames) - 1}


def test_cascade_equals_product_and_matches_offline_masks(seq):
    """With SIFT online, the product of the short H's is close to a direct estimate (the drift is small)."""
    fe = online(features="sift", max_features=2000, seed=0)
    res = [fe.push(f) for f in seq.frames[:6]]
    Hs = [r.short.H for r in res[1:6]]
    prod = Hs[4] @ Hs[3] @ Hs[2] @ Hs[1] @ Hs[0]
    assert np.allclose(res[5].long.H, prod / prod[2, 2])
    direct = estimate_homography(detect_features(seq.frames[0], "sift", 2000),
                                 detect_features(seq.frames[5], "sift", 2000), seed=1)
    drift = np.median(corner_error(res[5].long.H, direct.H, SHAPE))
    assert drift < 1.0, drift
    # same masks as offline, up to the homography difference: nearly identical
    off = masks_from_pairs(seq.frames[5], (seq.frames[4], res[5].short), (seq.frames[0], direct), MaskParams())
    inter = np.count_nonzero(off.dual & res[5].masks.dual)
    union = np.count_nonzero(off.dual | res[5].masks.dual)
    assert union and inter / union > 0.8


def test_gap_size_change_blank_frame(seq):
    fe = online(features="orb", max_features=500)
    for t in range(1, 7):
        fe.push(seq.frames[t - 1], frame_number=t)
    r = fe.push(seq.frames[7], frame_number=8)  # frame 7 missing
    assert r.short.reason == "missing_reference" and r.long.reason == "missing_reference"
    assert not r.masks.dual.any() and not r.masks.short.any()
    r = fe.push(seq.frames[8], frame_number=9)
    assert r.short.ok and r.long.reason == "missing_reference"
    # a frame of another size: zero masks at that frame's size, then a new chain
    big = np.zeros((300, 400), np.uint8) + seq.frames[0][:1, :1]
    r = fe.push(big, frame_number=10)
    assert r.short.reason == "size_mismatch" and r.masks.dual.shape == (300, 400) and not r.masks.dual.any()
    # a blank frame: the pair fails, masks are zero, the chain through it is broken afterwards
    fe.reset()
    for t in range(1, 4):
        fe.push(seq.frames[t - 1], frame_number=t)
    r = fe.push(np.full(SHAPE, 90, np.uint8), frame_number=4)
    assert r.short.reason == "too_few_features"
    assert not r.masks.short.any() and not r.masks.dual.any()
    r = fe.push(seq.frames[4], frame_number=5)
    assert r.short.reason == "too_few_features"
    for t in range(6, 9):
        r = fe.push(seq.frames[t - 1], frame_number=t)
    assert r.short.ok and r.long.reason == "cascade_broken" and not r.masks.dual.any()


def test_max_side_returns_frame_size_masks(seq):
    fe = online(features="orb", max_features=500, max_side=160)
    r = [fe.push(f) for f in seq.frames[:6]][-1]
    assert r.masks.dual.shape == SHAPE and r.long.ok


def test_bad_arguments():
    with pytest.raises(ValueError, match="short < long"):
        online(short=5, long=1)
    with pytest.raises(ValueError, match="window"):
        online(long=5, window=3)
    with pytest.raises(ValueError):
        online().push(np.zeros((20, 20), np.float64))
