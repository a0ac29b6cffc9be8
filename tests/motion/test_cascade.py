"""Online front end: one detection per frame, the three long modes (cascade, direct, refine), zero masks without
history."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

import pipeline.motion.cascade as cascade
from pipeline.motion import (
    LONG_MODES,
    MaskParams,
    FrontEndParams,
    build_frontend,
    corner_error,
    detect_features,
    estimate_homography,
    KindsParams,
    kinds_from_pairs,
    pair_seed,
    single_thread_opencv,
)
from pipeline.motion import gmc
from fixtures.texture import texture, texture_sequence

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
    assert set(out[-1].timings) >= {"detect_ms", "match_ms", "long_ms", "diff_mask_ms", "total_ms"}


@pytest.mark.parametrize("mode", LONG_MODES)
def test_one_detection_per_frame_in_every_mode(seq, monkeypatch, mode):
    """Every mode detects once per frame; cascade matches once per frame, direct once more per frame with a t-5,
    refine tracks instead (t-5's keypoints into t and into t-1 by Lucas-Kanade, no second descriptor match)."""
    calls = {"detect": 0, "estimate": 0, "track": 0}

    def counted(name, fn):
        def f(*a, **k):
            calls[name] += 1
            return fn(*a, **k)
        return f

    monkeypatch.setattr(cascade, "detect_features", counted("detect", gmc.detect_features))
    monkeypatch.setattr(cascade, "estimate_homography", counted("estimate", gmc.estimate_homography))
    monkeypatch.setattr(cascade, "track_homography", counted("track", cascade.track_homography))
    fe = online(features="orb", max_features=500, long_mode=mode)
    out = [fe.push(f) for f in seq.frames]
    n, with_long = len(seq.frames), len(seq.frames) - 5
    want = {"cascade": {"detect": n, "estimate": n - 1, "track": 0},
            "direct": {"detect": n, "estimate": n - 1 + with_long, "track": 0},
            "refine": {"detect": n, "estimate": n - 1, "track": 2 * with_long}}[mode]
    assert calls == want
    assert all(r.long.ok for r in out[5:])
    assert all(r.timings["long_ms"] >= 0 and r.timings["total_ms"] >= r.timings["long_ms"] for r in out)


def _known_pair(shape=SHAPE, seed=3):
    """Frame 1 and frame 6 = frame 1 seen through a known homography (both rendered from one textured world)."""
    h, w = shape
    world = texture(h + 80, w + 80, np.random.default_rng(seed))
    T = np.array([[1, 0, -40], [0, 1, -40], [0, 0, 1.0]])
    Hk = np.array([[1.01, 0.02, 3.2], [-0.015, 0.995, -2.1], [1e-5, -2e-5, 1.0]])
    return (cv2.warpPerspective(world, T, (w, h), flags=cv2.INTER_LINEAR),
            cv2.warpPerspective(world, Hk @ T, (w, h), flags=cv2.INTER_LINEAR), Hk)


@pytest.mark.parametrize("features,max_features,tol_px", [("sift", 2000, 0.05), ("orb", 500, 0.5)])
def test_direct_gives_the_exact_h_of_a_known_pair(features, max_features, tol_px):
    """Frames 2-5 are blank, so no chain exists: direct matches frame 6 against frame 1's kept features (one
    estimate with the pair's seed) and recovers the known H; the cascade has nothing to multiply."""
    f1, f6, Hk = _known_pair()
    blank = np.full(SHAPE, 90, np.uint8)
    frames = [f1, blank, blank, blank, blank, f6]
    res = {}
    for mode in ("direct", "cascade"):
        fe = online(features=features, max_features=max_features, long_mode=mode, seed=7)
        fe.reset("known")
        res[mode] = [fe.push(f, t) for t, f in enumerate(frames, start=1)][-1]
    d = res["direct"].long
    assert d.ok and d.inliers >= 15
    assert np.max(corner_error(d.H, Hk, SHAPE)) < tol_px
    # exactly one direct estimate of (frame 1, frame 6) with the pair seed: bit-identical to doing it by hand
    by_hand = estimate_homography(detect_features(f1, features, max_features), detect_features(f6, features,
                                  max_features), seed=pair_seed(7, "known", 6, 5))
    assert np.array_equal(d.H, by_hand.H) and d.inliers == by_hand.inliers
    assert not res["cascade"].long.ok and not res["cascade"].masks.dual.any()


def test_refine_corrects_the_cascade_drift(seq):
    """On ORB keypoints the cascade drifts by about a pixel at 320x240; refine's tracked correction is an order of
    magnitude closer to the truth, direct in between."""
    err = {}
    for mode in LONG_MODES:
        fe = online(features="orb", max_features=500, long_mode=mode)
        out = [fe.push(f) for f in seq.frames]
        err[mode] = [float(np.median(corner_error(out[t - 1].long.H, seq.H(t, 5), SHAPE)))
                     for t in range(6, len(seq.frames) + 1)]
    assert max(err["refine"]) < 0.3, err
    assert np.median(err["refine"]) < np.median(err["cascade"]) / 3, err
    assert np.median(err["direct"]) < np.median(err["cascade"]), err


def test_refine_falls_back_to_a_direct_match_when_the_chain_is_broken(monkeypatch):
    """No chain (blank frames between): refine matches t-5 directly and tracks from that match, which corrects
    ORB's integer keypoints; with the tracking refused, the direct match itself is the result."""
    f1, f6, Hk = _known_pair()
    blank = np.full(SHAPE, 90, np.uint8)
    frames = [f1, blank, blank, blank, blank, f6]
    res = {}
    for mode in ("direct", "refine"):
        fe = online(features="orb", max_features=500, long_mode=mode)
        res[mode] = [fe.push(f, t) for t, f in enumerate(frames, start=1)][-1]
    err = {m: np.max(corner_error(r.long.H, Hk, SHAPE)) for m, r in res.items()}
    assert res["refine"].long.ok and err["refine"] < 0.1 < err["direct"], err
    monkeypatch.setattr(cascade, "track_homography", lambda *a, **k: gmc.failed("too_few_matches"))
    fe = online(features="orb", max_features=500, long_mode="refine")
    r = [fe.push(f, t) for t, f in enumerate(frames, start=1)][-1]
    assert np.array_equal(r.long.H, res["direct"].long.H)


def test_track_homography_recovers_h_from_a_wrong_prediction():
    f1, f6, Hk = _known_pair()
    pts = detect_features(f1, "orb", 500).pts
    off = np.array([[1, 0, 2.5], [0, 1, -2.0], [0, 0, 1.0]]) @ Hk  # the prediction is 3 px off
    r = cascade.track_homography(f1, f6, pts, off, radius=8.0, reproj=0.5, seed=1)
    assert r.ok and r.inliers >= 100 and np.max(corner_error(r.H, Hk, SHAPE)) < 0.1
    # a correction larger than the radius is refused (the caller then keeps its prediction)
    far = np.array([[1, 0, 12.0], [0, 1, 0.0], [0, 0, 1.0]]) @ Hk
    assert not cascade.track_homography(f1, f6, pts, far, radius=4.0, seed=1).ok
    assert cascade.track_homography(f1, f6[:100], pts, Hk, radius=4.0).reason == "size_mismatch"


@pytest.mark.parametrize("mode", LONG_MODES)
def test_every_mode_is_deterministic(seq, mode):
    runs = []
    for _ in range(2):
        fe = online(features="orb", max_features=500, long_mode=mode)
        runs.append([fe.push(f) for f in seq.frames])
    for a, b in zip(*runs):
        assert np.array_equal(a.long.H, b.long.H) and np.array_equal(a.masks.dual, b.masks.dual)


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
    off = kinds_from_pairs(seq.frames[5], (seq.frames[4], res[5].short), (seq.frames[0], direct), MaskParams(),
                           KindsParams(("dual",)))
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
    with pytest.raises(ValueError, match="long_mode"):
        online(long_mode="bogus")
    with pytest.raises(ValueError, match="refine_reproj_px"):
        online(refine_reproj_px=0)
    with pytest.raises(ValueError):
        online().push(np.zeros((20, 20), np.float64))
