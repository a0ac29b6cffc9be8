"""The registry of mask kinds: Algorithm 1's three exactly, the kinds beyond it, the warm-up rule, the front ends."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.motion import FrontEndParams, LONG_MODES, MaskParams, build_frontend
from pipeline.motion import kinds as K
from pipeline.motion.gmc import HomographyResult
from fixtures.texture import texture_sequence

P = MaskParams()
SHAPE = (120, 160)


def _diffs(seed=0):
    rng = np.random.default_rng(seed)
    ds = rng.integers(0, 40, SHAPE).astype(np.uint8)
    dl = rng.integers(0, 60, SHAPE).astype(np.uint8)
    ds[40:70, 50:90] = 90  # a mover both intervals see
    dl[40:70, 50:90] = 120
    return ds, dl


def test_registry_shape():
    assert K.KINDS[:3] == ("short", "long", "dual") == K.PAPER_KINDS
    assert set(K.KINDS) == set(K.REGISTRY) and len(K.KINDS) > 3
    for name, kind in K.REGISTRY.items():
        assert kind.name == name and name.isidentifier() and kind.doc
    with pytest.raises(ValueError, match="twice"):
        K.register(K.MaskKind("dual", lambda x, c: x.d_s, "again"))


def test_a_kind_does_not_depend_on_the_kinds_beside_it():
    """Each kind computed alone equals the same kind computed with every other kind (only what is read is
    computed: the inputs are computed on first use, never altered)."""
    ds, dl = _diffs()
    for warmup in K.WARMUP_MODES:
        for a, b, w in ((ds, dl, None), (ds, None, dl), (None, dl, None), (ds, None, None)):
            every = K.compute_kinds(a, b, P, K.KindsParams(warmup=warmup), SHAPE, diff_warm=w)
            assert list(every) == list(K.KINDS)
            for k in K.KINDS:
                alone = K.compute_kinds(a, b, P, K.KindsParams((k,), warmup=warmup), SHAPE, diff_warm=w)
                assert list(alone) == [k] and np.array_equal(alone[k], every[k]), (warmup, k)
    # the warm-up difference never reaches the paper's kinds
    warm = K.compute_kinds(ds, None, P, K.KindsParams(warmup="longest"), SHAPE, diff_warm=dl)
    cold = K.compute_kinds(ds, None, P, K.KindsParams(K.PAPER_KINDS, warmup="none"), SHAPE)
    assert not warm.dual.any() and not warm.long.any()
    assert all(np.array_equal(warm[k], cold[k]) for k in K.PAPER_KINDS)


def test_inputs_are_computed_on_first_use_only():
    """A kind that reads Delta_s only never computes Delta_l (a front end computing one kind does its work only)."""
    calls = []

    def diff(name, d):
        return lambda: calls.append(name) or d

    ds, dl = _diffs()
    cur, ref = np.full(SHAPE, 200, np.uint8), np.zeros(SHAPE, np.uint8)
    x = K.KindInputs(SHAPE, P, diff("short", ds), diff("long", dl), diff("warm", dl))
    assert np.array_equal(K.REGISTRY["short"].fn(x, {}), K.compute_kinds(ds, None, P, K.KindsParams(("short",))).short)
    assert calls == ["short"]
    x.d_s, x.d_l, x.diff_long
    assert calls == ["short", "long"]  # each once
    ok = HomographyResult(np.eye(3), True, 50, 60, 0.1, "")
    assert K.KindsParams(("dual",), warmup="longest").warms is False  # no kind here reads the warm-up
    assert K.KindsParams(warmup="longest").warms and not K.KindsParams(warmup="none").warms
    m = K.kinds_from_pairs(cur, (ref, ok), None, P, K.KindsParams(("short",)))
    assert list(m) == ["short"] and m.short.all()


def test_every_kind_is_a_binary_mask_and_zero_without_references():
    ds, dl = _diffs(1)
    for warmup in K.WARMUP_MODES:
        kp = K.KindsParams(warmup=warmup)
        for m in K.compute_kinds(ds, dl, P, kp).values():
            assert m.shape == SHAPE and m.dtype == np.uint8 and set(np.unique(m)) <= {0, 255}
        assert not any(m.any() for m in K.compute_kinds(None, None, P, kp, SHAPE).values())


def test_fused_kind_fills_a_slow_movers_outline():
    """dual_hull: where the AND keeps only the parts of a slow mover's outline that both intervals see, a few px
    apart, the wider closing joins them and the hull fills the body; an isolated false pixel stays one pixel."""
    ds = np.zeros(SHAPE, np.uint8)
    dl = np.zeros(SHAPE, np.uint8)
    for a in (ds, dl):  # the leading and trailing edges of a slow mover, 8 px apart
        a[40:60, 50:53] = 100
        a[40:60, 61:64] = 100
    ds[100, 20] = dl[100, 20] = 200  # one false pixel both intervals share
    m = K.compute_kinds(ds, dl, P, K.KindsParams())
    assert not m.dual[50, 57] and m.dual_hull[50, 57]
    assert np.count_nonzero(m.dual_hull) > 1.5 * np.count_nonzero(m.dual)
    assert not np.any(m.dual & ~m.dual_hull)  # it only adds to the AND
    assert np.count_nonzero(m.dual_hull[90:110, 10:30]) == np.count_nonzero(m.dual[90:110, 10:30]) <= 1
    assert K.convex_parts(np.zeros(SHAPE, np.uint8)).max() == 0


def test_warmup_rule():
    ds, dl = _diffs(2)
    ok = HomographyResult(np.eye(3), True, 50, 60, 0.1, "")
    bad = HomographyResult(np.eye(3), False, 0, 0, float("nan"), "too_few_inliers")
    ref = np.zeros(SHAPE, np.uint8)
    tried = []

    def pair_of(k):  # t-4 is not there, t-3 fails, t-2 succeeds
        tried.append(k)
        return None if k == 4 else (ref, bad if k == 3 else ok)

    assert K.warm_pair(pair_of, 1, 5)[1] is ok and tried == [4, 3, 2]  # longest first, never k = short
    assert K.warm_pair(lambda k: None, 1, 5) is None and K.warm_pair(lambda k: (ref, ok), 1, 2) is None
    off = K.compute_kinds(ds, None, P, K.KindsParams(warmup="none"), SHAPE, diff_warm=dl)
    on = K.compute_kinds(ds, None, P, K.KindsParams(warmup="longest"), SHAPE, diff_warm=dl)
    assert not off.dual_hull.any() and on.dual_hull.any() and not on.dual.any()
    # with t-long there, the warm-up difference is not used at all
    a = K.compute_kinds(ds, dl, P, K.KindsParams(warmup="longest"), SHAPE, diff_warm=np.zeros(SHAPE, np.uint8))
    b = K.compute_kinds(ds, dl, P, K.KindsParams(warmup="none"), SHAPE)
    assert all(np.array_equal(a[k], b[k]) for k in K.KINDS)


def test_kinds_params_validated():
    with pytest.raises(ValueError, match="not registered"):
        K.KindsParams(names=("short", "triple"))
    with pytest.raises(ValueError, match="warmup"):
        K.KindsParams(warmup="always")
    with pytest.raises(ValueError, match="each kind once"):
        K.KindsParams(names=("dual", "dual"))
    assert K.KindsParams(("dual_hull", "short")).names == ("dual_hull", "short")  # any subset, in any order
    assert K.KindsParams(()).names == () and not K.KindsParams((), warmup="longest").warms  # none: homographies only
    with pytest.raises(ValueError, match="unknown keys"):
        K.KindsParams(params={"dual_hull": {"nope": 1}})
    assert K.KindsParams(params={"dual_hull": {"close_ksize": 9}}).config("dual_hull")["close_ksize"] == 9


def test_kinds_from_pairs_missing_and_failed():
    cur = np.full(SHAPE, 200, np.uint8)
    ref = np.zeros(SHAPE, np.uint8)
    ok = HomographyResult(np.eye(3), True, 50, 60, 0.1, "")
    bad = HomographyResult(np.eye(3), False, 0, 0, float("nan"), "too_few_inliers")
    kp = K.KindsParams(warmup="longest")
    m = K.kinds_from_pairs(cur, (ref, ok), (ref, bad), P, kp, warm=(ref, ok))
    assert m.short.all() and not m.long.any() and not m.dual.any() and m.dual_hull.all()
    m = K.kinds_from_pairs(cur, (ref, ok), None, P, kp)
    assert not m.dual_hull.any()


@pytest.fixture(scope="module")
def seq():
    return texture_sequence(180, 240, n=8, seed=7, targets=4)


@pytest.mark.parametrize("mode", ["offline", *LONG_MODES])
def test_front_ends_give_every_kind_and_warm_up(seq, mode):
    """Offline and every online long mode compute every registered kind; with warm-up, frames 3..long get the
    fused kind from the longest interval while the paper's dual stays zero (Algorithm 1)."""
    kw = dict(max_side=None, kinds=K.KindsParams(warmup="longest"))
    if mode != "offline":
        kw.update(features="orb", max_features=800, long_mode=mode)
    fe = build_frontend(FrontEndParams(**kw), "offline" if mode == "offline" else "online")
    res = [fe.push(f, t) for t, f in enumerate(seq.frames, start=1)]
    for r in res:
        assert list(r.masks) == list(K.KINDS)
    for t in (3, 4, 5):
        assert not res[t - 1].masks.dual.any() and res[t - 1].masks.dual_hull.any(), t
    assert not res[0].masks.dual_hull.any() and not res[1].masks.dual_hull.any()  # frame 2: no k > short yet
    assert res[6].masks.dual.any()
    # without warm-up the fused kind starts blind, like the AND
    fe = build_frontend(FrontEndParams(**{**kw, "kinds": K.KindsParams(warmup="none")}),
                        "offline" if mode == "offline" else "online")
    cold = [fe.push(f, t) for t, f in enumerate(seq.frames, start=1)]
    assert not any(cold[t - 1].masks.dual_hull.any() for t in range(1, 6))
    for t in range(6, len(seq.frames) + 1):
        for k in K.KINDS:
            assert np.array_equal(cold[t - 1].masks[k], res[t - 1].masks[k]), (mode, t, k)


@pytest.mark.parametrize("mode", ["offline", "cascade"])
def test_a_front_end_for_one_kind_or_none(seq, mode):
    """A front end computing one kind gives that kind only, byte-identical to the same kind computed with every
    other; with none it gives the homographies and no mask."""
    kw = dict(max_side=None, kinds=K.KindsParams(warmup="longest"))
    if mode != "offline":
        kw.update(features="orb", max_features=800, long_mode=mode)
    fe_mode = "offline" if mode == "offline" else "online"
    fe = build_frontend(FrontEndParams(**kw), fe_mode)
    every = [fe.push(f, t) for t, f in enumerate(seq.frames, start=1)]
    for k in ("dual", "dual_hull"):
        fe = build_frontend(FrontEndParams(**{**kw, "kinds": K.KindsParams((k,), warmup="longest")}), fe_mode)
        for t, f in enumerate(seq.frames, start=1):
            r = fe.push(f, t)
            assert list(r.masks) == [k] and np.array_equal(r.masks[k], every[t - 1].masks[k]), (k, t)
    fe = build_frontend(FrontEndParams(**{**kw, "kinds": K.KindsParams(())}), fe_mode)
    for t, f in enumerate(seq.frames, start=1):
        r = fe.push(f, t)
        assert len(r.masks) == 0 and r.short.ok == every[t - 1].short.ok and r.long.ok == every[t - 1].long.ok
        if r.short.ok:
            assert np.array_equal(r.short.H, every[t - 1].short.H)
