"""The real-texture mask benchmark: the generator's truth, the scoring, the goal, the report; on tiny generated
planes (fast), and on the shared real stills where ../shared is present."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from pipeline.bench import real_texture as rt
from pipeline.motion import compensated_diff, to_gray
from fixtures.texture import texture

from conftest import SHARED

SIZE = (144, 224)


def tiny_inputs(seed: int = 0):
    """Two textured BGR world planes and a few vehicle-like patches (bright/dark textured blocks)."""
    rng = np.random.default_rng(seed)
    planes = [(f"plane{i}", cv2.cvtColor(texture(200, 300, rng), cv2.COLOR_GRAY2BGR)) for i in range(2)]
    vehicles = []
    for i in range(4):
        h, w = int(rng.integers(20, 40)), int(rng.integers(40, 80))
        base = 40 if i % 2 else 220
        patch = np.clip(base + rng.normal(0, 15, (h, w, 3)), 0, 255).astype(np.uint8)
        vehicles.append(rt.Vehicle(patch, rt.elliptic_alpha(h, w), f"v{i}"))
    return planes, vehicles


@pytest.fixture(scope="module")
def tiny_seq():
    planes, vehicles = tiny_inputs()
    # movers of 16-33 px at this width (the default sizes scale with the width: a few pixels at 224)
    return rt.make_sequence(planes[0][1], vehicles, 8, SIZE, 5, seed=3, size_range=(100.0, 200.0))


def test_generator_truth_is_consistent(tiny_seq):
    """Warping t-1 onto t with the true H leaves little outside the movers' boxes (resampling of hard edges and
    noise: the hard edges of the tiny texture at sub-pixel phases), far less than an H one pixel off, and the movers' boxes hold the change: the homographies and the
    boxes are the sequence's real truth."""
    seq = tiny_seq
    assert len(seq.frames) == 8 and seq.frames[0].shape == (*SIZE, 3)
    one_px = np.array([[1, 0, 1.0], [0, 1, 0.0], [0, 0, 1.0]])
    checked = 0
    for t in range(2, 9):
        cur, prev = to_gray(seq.frames[t - 1]), to_gray(seq.frames[t - 2])
        d = compensated_diff(cur, prev, seq.H(t, 1))
        d_off = compensated_diff(cur, prev, one_px @ seq.H(t, 1))
        moving = np.zeros(SIZE, bool)
        for k in (0, 1):
            for tr in seq.truth[t - k]:
                x0, y0, x1, y1 = (int(v) for v in tr.box)
                moving[max(0, y0 - 3):y1 + 4, max(0, x0 - 3):x1 + 4] = True
        true_frac, off_frac = np.mean(d[~moving] > 25), np.mean(d_off[~moving] > 25)
        assert true_frac < 0.005 and true_frac < off_frac / 4, (t, true_frac, off_frac)
        fast = [tr for tr in seq.truth[t] if tr.visible and tr.speed > 1.5]
        for tr in fast:
            x0, y0, x1, y1 = (int(v) for v in tr.box)
            assert (d[y0:y1 + 1, x0:x1 + 1] > 25).any(), (t, tr)
        checked += len(fast)
    assert checked >= 3
    speeds = [tr.speed for tr in seq.truth[5]]
    assert min(speeds) >= 0.3 * 0.9 and max(speeds) <= 4.0 * 1.1


def test_generator_is_deterministic():
    planes, vehicles = tiny_inputs()
    a = rt.make_sequence(planes[1][1], vehicles, 6, SIZE, 4, seed=9)
    b = rt.make_sequence(planes[1][1], vehicles, 6, SIZE, 4, seed=9)
    assert all(np.array_equal(x, y) for x, y in zip(a.frames, b.frames))
    c = rt.make_sequence(planes[1][1], vehicles, 6, SIZE, 4, seed=10)
    assert not np.array_equal(a.frames[3], c.frames[3])


def test_tally_counts_hits_and_false_background():
    truth = {5: [rt.Truth((10, 10, 30, 30), 2.0, True), rt.Truth((60, 10, 80, 30), 0.5, True)]}
    dual = np.zeros((50, 100), np.uint8)
    dual[12:20, 12:20] = 255   # the first mover is found (64 px of 400)
    dual[10, 62] = 255         # a single pixel on the second: < 1 % of its box, not found
    dual[45:47, 90:95] = 255   # 10 pixels of static background
    tl = rt.Tally()
    tl.add(dual, truth, 5, 1, 5)
    s = tl.summary()
    assert s["recall"] == 0.5 and s["recall_by_speed"]["1.5-2.8"] == {"recall": 1.0, "targets": 1}
    assert s["recall_by_speed"]["0.3-0.7"] == {"recall": 0.0, "targets": 1}
    static_px = 50 * 100 - 2 * (20 + 2 * rt.BOX_MARGIN) * (20 + rt.BOX_MARGIN + min(10, rt.BOX_MARGIN))
    assert s["false_background"] == pytest.approx(10 / static_px)


def test_run_on_a_tiny_generated_case(smoke_cfg):
    planes, vehicles = tiny_inputs()
    smoke_cfg.masks.max_features = 1000
    doc = rt.run_real_texture(smoke_cfg, planes, vehicles, sequences=2, frames=9, size=SIZE, movers=5, seed=1)
    src = doc["sources"]
    assert set(src) == {"offline_sift", "reference_true_h", *(f"online_{f}_{m}" for f in ("orb", "sift")
                                                              for m in ("cascade", "direct", "refine"))}
    n_targets = src["reference_true_h"]["targets"]
    assert n_targets > 10 and src["reference_true_h"]["frames"] == 2 * (9 - 5)
    for name, s in src.items():
        assert 0.0 <= s["recall"] <= 1.0 and s["false_background"] >= 0.0, name
        assert s["targets"] == n_targets == sum(b["targets"] for b in s["recall_by_speed"].values()), name
        if name != "reference_true_h":
            assert s["ms_per_frame"] > 0, name
    assert "long_ms" in src["online_orb_refine"] and "long_ms" not in src["offline_sift"]
    # the truth's own masks: no false background to speak of, the fast movers found
    ref = src["reference_true_h"]
    assert ref["false_background"] < 1e-3
    assert ref["recall_by_speed"]["2.8-4"]["recall"] in (None, 1.0)
    assert src["offline_sift"]["recall"] > 0.5 and src["offline_sift"]["false_background"] < 5e-3
    assert doc["setup"]["planes"] == ["plane0", "plane1"]
    goal = rt.judge(src)
    assert set(goal) == {"met_by", "bounds"}
    for name in goal["met_by"]:
        assert src[name]["goals"]["all"]
    json.dumps(doc)


def test_judge_and_markdown():
    def s(recall, fb, ms, feat="orb", mode="cascade"):
        return {"recall": recall, "false_background": fb, "ms_per_frame": ms, "features": feat, "long_mode": mode,
                "recall_by_speed": {"0.3-0.7": {"recall": 0.5, "targets": 2}}}

    src = {"offline_sift": s(0.80, 1e-5, 300.0, "sift", "independent"),
           "online_orb_cascade": s(0.80, 1e-3, 20.0), "online_orb_direct": s(0.79, 1.5e-5, 25.0, mode="direct"),
           "online_orb_refine": s(0.77, 1e-5, 26.0, mode="refine"),
           "online_sift_cascade": s(0.80, 1e-3, 300.0, "sift"),
           "online_sift_refine": s(0.80, 1e-5, 460.0, "sift", "refine")}
    goal = rt.judge(src)
    assert goal["met_by"] == ["online_orb_direct"]
    assert src["online_orb_refine"]["goals"]["recall"] is False          # 0.77 < 0.80 - 0.02
    assert src["online_orb_cascade"]["goals"]["false_background"] is False
    assert src["online_sift_refine"]["goals"]["cost"] is False           # 460 / 300 > 1.5
    assert src["online_orb_direct"]["goals"]["cost_ratio_vs_cascade"] == pytest.approx(1.25)
    goal["setup"] = {"sequences": 1, "frames": 9, "frame_size": [224, 144], "movers": 5, "box_margin_px": 7}
    text = "\n".join(rt.markdown(src, goal))
    assert "**met** by `online_orb_direct`" in text and "not met (recall)" in text
    assert "not met (false_background)" in text and "not met (cost)" in text
    src["online_orb_direct"]["false_background"] = 1e-4
    goal = rt.judge(src)
    goal["setup"] = {}
    assert "**not met** by any online mode" in "\n".join(rt.markdown(src, goal))


def test_absent_shared_data_is_skipped_with_the_reason(smoke_cfg, tmp_path):
    per_source, goal = rt.bench_real_texture(smoke_cfg, 1, 7, auair=tmp_path / "no", ard=tmp_path / "no2")
    assert "offline_sift" in per_source and "online_orb_refine" in per_source
    assert all("real data absent" in v["skipped"] for v in per_source.values())
    assert "real data absent" in goal["skipped"]
    assert "Skipped: real data absent" in "\n".join(rt.markdown(per_source, goal))


@pytest.mark.skipif(not (SHARED / "data" / "auair-stills").is_dir(),
                    reason="../shared/data/auair-stills is absent (real stills for the real-texture benchmark)")
def test_real_stills_load_and_one_small_sequence(smoke_cfg):
    planes, vehicles, why = rt.load_inputs(SHARED / "data" / "auair-stills",
                                           SHARED / "data" / "ard100-phantom05" / "sequences" / "phantom05_0600")
    assert why == "" and len(planes) == 81 and planes[-1][0].startswith("ard100/")
    assert len(vehicles) > 200 and all(v.patch.shape[:2] == v.alpha.shape for v in vehicles)
    doc = rt.run_real_texture(smoke_cfg, planes, vehicles, sequences=1, frames=7, size=(270, 480), movers=6,
                              only=["online_orb_refine"])
    assert doc["setup"]["planes"] == [planes[-1][0]]
    assert doc["sources"]["online_orb_refine"]["frames"] == 2


def test_judge_when_the_offline_masks_have_no_false_background():
    base = {"recall_by_speed": {}, "features": "orb", "ms_per_frame": 20.0}
    src = {"offline_sift": {**base, "recall": 0.8, "false_background": 0.0, "features": "sift"},
           "online_orb_cascade": {**base, "recall": 0.8, "false_background": 1e-5, "long_mode": "cascade"},
           "online_orb_refine": {**base, "recall": 0.8, "false_background": 0.0, "long_mode": "refine"}}
    goal = rt.judge(src)
    assert goal["met_by"] == ["online_orb_refine"]
    assert src["online_orb_refine"]["goals"]["false_background_ratio_vs_offline"] == 1.0
    goal["setup"] = {}
    assert "| inf" in "\n".join(rt.markdown(src, goal))
