"""pipeline.scoring: the COCO cross-check with known answers, ignored regions, PR rows, box matching and the AP
split by motion state on hand-built cases."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.contracts import MOVING, STATIC, UNKNOWN
from pipeline.scoring import (
    ImageBoxes,
    box_coverage,
    box_union,
    class_agnostic_scores,
    coco_scores,
    drop_ignored,
    fraction_inside,
    greedy_match,
    pr_rows,
    scale_regions,
    split_scores,
    warp_boxes,
)


def ultralytics_scores(gts: list[ImageBoxes], dets: list[ImageBoxes]) -> dict[str, float]:
    """mAP50 / mAP50-95 of ultralytics' own matching (DetectionValidator.match_predictions) and ap_per_class."""
    import torch

    import pipeline.yolo  # noqa: F401
    from ultralytics.models.yolo.detect.val import DetectionValidator
    from ultralytics.utils.metrics import ap_per_class, box_iou

    v = DetectionValidator()
    tps, confs, pcls, tcls = [], [], [], []
    for g, d in zip(gts, dets):
        o = np.argsort(-d.conf, kind="stable")
        if len(g.cls) and len(d.cls):
            iou = box_iou(torch.tensor(g.boxes), torch.tensor(d.boxes[o]))
            tp = v.match_predictions(torch.tensor(d.cls[o]), torch.tensor(g.cls), iou).numpy()
        else:
            tp = np.zeros((len(d.cls), 10), bool)
        tps.append(tp), confs.append(d.conf[o]), pcls.append(d.cls[o]), tcls.append(g.cls)
    ap = ap_per_class(np.concatenate(tps), np.concatenate(confs), np.concatenate(pcls), np.concatenate(tcls))[5]
    return {"map50": float(ap[:, 0].mean()), "map50_95": float(ap.mean())}


def _gt(name: str, boxes, cls) -> ImageBoxes:
    return ImageBoxes(name, 200, 300, boxes, cls)


def test_perfect_predictions_score_one_in_both():
    gts = [_gt("a_0000001", [[10, 10, 50, 40], [100, 100, 140, 150]], [0, 3]),
           _gt("a_0000002", [[20, 30, 60, 90]], [3])]
    dets = [ImageBoxes(g.name, g.height, g.width, g.boxes, g.cls, np.ones(len(g.cls))) for g in gts]
    coco = coco_scores(gts, dets, nc=10, max_det=1000)
    assert coco == pytest.approx({"map50": 1.0, "map50_95": 1.0})
    # ultralytics' trapezoid over its sentinel-padded envelope tops out at 0.995 (the last 1/100 of recall is
    # half-counted): a known half-point offset, inside the 1-point agreement bound
    assert ultralytics_scores(gts, dets) == pytest.approx({"map50": 0.995, "map50_95": 0.995}, abs=1e-6)


def test_half_right_scores_half_in_both():
    """Two objects of one class, only one detected exactly (and nothing else): recall 0.5 at precision 1, so
    AP = 0.5 up to the 101-point interpolation (COCO counts 51 of 101 recall points: 0.505)."""
    gts = [_gt("a_0000001", [[10, 10, 50, 40]], [0]), _gt("a_0000002", [[20, 30, 60, 90]], [0])]
    dets = [ImageBoxes("a_0000001", 200, 300, [[10, 10, 50, 40]], [0], [0.9]),
            ImageBoxes("a_0000002", 200, 300, np.zeros((0, 4)), [], [])]
    coco = coco_scores(gts, dets, nc=10, max_det=100)
    ultra = ultralytics_scores(gts, dets)
    for s in (coco, ultra):
        assert s["map50"] == pytest.approx(0.5, abs=0.006)
        assert s["map50_95"] == pytest.approx(0.5, abs=0.006)
    assert abs(coco["map50"] - ultra["map50"]) <= 0.01


def test_cross_check_agrees_on_a_random_dense_case():
    """Jittered, partly misclassified detections plus false positives; more than 100 per image (maxDets)."""
    rng = np.random.default_rng(0)
    gts, dets = [], []
    for i in range(12):
        n = int(rng.integers(0, 40)) if i % 2 else 150  # every other image denser than 100
        xy = rng.uniform(0, 600, (n, 2))
        b = np.concatenate([xy, xy + rng.uniform(5, 60, (n, 2))], 1)
        c = rng.integers(0, 4, n)
        gts.append(ImageBoxes(f"s_{i:07d}", 700, 700, b, c))
        keep = rng.random(n) < 0.8
        db = b[keep] + rng.normal(0, 3, (int(keep.sum()), 4))
        dc = c[keep].copy()
        flip = rng.random(len(dc)) < 0.1
        dc[flip] = rng.integers(0, 4, int(flip.sum()))
        m = int(rng.integers(0, 30))
        fxy = rng.uniform(0, 600, (m, 2))
        db = np.concatenate([db, np.concatenate([fxy, fxy + rng.uniform(5, 60, (m, 2))], 1)])
        dc = np.concatenate([dc, rng.integers(0, 4, m)])
        dets.append(ImageBoxes(gts[-1].name, 700, 700, db, dc, rng.random(len(db))))
    coco, ultra = coco_scores(gts, dets, nc=10, max_det=1000), ultralytics_scores(gts, dets)
    assert 0.2 < ultra["map50"] < 0.9
    assert abs(coco["map50"] - ultra["map50"]) <= 0.01
    assert abs(coco["map50_95"] - ultra["map50_95"]) <= 0.01
    # COCO's default maxDets of 100 would cut the dense images: max_det must be honoured
    assert coco_scores(gts, dets, nc=10, max_det=100)["map50"] < coco["map50"]


def test_no_ground_truth_and_no_detections_are_zero_not_errors():
    assert coco_scores([_gt("a_0000001", np.zeros((0, 4)), [])], [], 10, 100) == {"map50": 0.0, "map50_95": 0.0}
    assert coco_scores([_gt("a_0000001", [[1, 1, 5, 5]], [0])], [], 10, 100) == {"map50": 0.0, "map50_95": 0.0}


def test_fraction_inside_counts_the_union_once():
    regions = [[0, 0, 10, 10], [0, 0, 10, 10], [5, 0, 15, 10]]  # duplicates and overlap
    boxes = np.array([[0, 0, 10, 10], [10, 0, 20, 10], [20, 20, 30, 30]], float)
    assert fraction_inside(boxes, regions, 40, 40) == pytest.approx([1.0, 0.5, 0.0])


def test_drop_ignored_removes_boxes_mostly_inside():
    im = ImageBoxes("a_0000001", 40, 40, [[0, 0, 10, 10], [8, 0, 18, 10], [20, 20, 30, 30]], [0, 1, 2], [0.9, 0.8, 0.7])
    (kept,), removed = drop_ignored([im], {"a_0000001": [[0, 0, 10, 10]]}, 0.5)
    assert removed == 1 and kept.cls.tolist() == [1, 2] and kept.conf.tolist() == [0.8, 0.7]
    (same,), none = drop_ignored([im], {}, 0.5)
    assert none == 0 and len(same.cls) == 3


def test_ignored_regions_are_scaled_to_the_image():
    assert scale_regions([[10, 20, 30, 40]], (100, 200), (50, 100)) == [[5.0, 10.0, 20.0, 30.0]]


def test_pr_rows_are_the_class_mean_on_101_points():
    px = np.linspace(0, 1, 1000)
    prec = np.stack([1 - px, np.ones_like(px)])
    rows = pr_rows(px, prec)
    assert len(rows) == 101 and rows[0] == {"recall": 0.0, "precision": 1.0}
    assert rows[50]["recall"] == 0.5 and rows[50]["precision"] == pytest.approx(0.75, abs=1e-3)
    assert rows[-1]["precision"] == pytest.approx(0.5, abs=1e-3)




# ------------------------------------------------------------------------------------------ split by motion state
def test_split_ap_on_a_hand_built_case():
    """One moving and one static car; detections hit the moving one (0.9), the static one (0.8) and nothing (0.7).

    Moving split: TP at 0.9, the hit on the static car is ignored, the miss is a FP: precision 1 up to recall 1 at
    the first detection, so AP50 = 1 and recall 1. Static split: the moving hit is ignored, TP at 0.8, then the FP:
    AP50 = 1 as well. A detector that found only the static car gets AP 0 on the moving split."""
    g = ImageBoxes("s_0000001", 100, 100, [[10, 10, 20, 20], [50, 50, 60, 60]], [3, 3])
    st = [np.array([MOVING, STATIC])]
    d = ImageBoxes(g.name, 100, 100, [[10, 10, 20, 20], [50, 50, 60, 60], [80, 80, 90, 90]], [3, 3, 3],
                   [0.9, 0.8, 0.7])
    mov = split_scores([g], st, [d], MOVING)
    stat = split_scores([g], st, [d], STATIC)
    assert mov == {"ap50": pytest.approx(1.0), "recall": 1.0, "boxes": 1}
    assert stat == {"ap50": pytest.approx(1.0), "recall": 1.0, "boxes": 1}
    # without the ignore rule the static hit would be a FP ranked above the miss: the moving AP would still be 1,
    # but ranked first it is not: put the static hit above the moving one
    d2 = ImageBoxes(g.name, 100, 100, d.boxes, d.cls, [0.8, 0.9, 0.7])
    assert split_scores([g], st, [d2], MOVING)["ap50"] == pytest.approx(1.0)  # ignored, not a FP above the TP
    only_static = ImageBoxes(g.name, 100, 100, [[50, 50, 60, 60]], [3], [0.9])
    assert split_scores([g], st, [only_static], MOVING) == {"ap50": 0.0, "recall": 0.0, "boxes": 1}
    assert split_scores([g], st, [only_static], STATIC)["ap50"] == pytest.approx(1.0)
    # a low-confidence hit counts for AP but not for the recall at the operating point
    low = ImageBoxes(g.name, 100, 100, [[10, 10, 20, 20]], [3], [0.1])
    r = split_scores([g], st, [low], MOVING, recall_conf=0.25)
    assert r["ap50"] == pytest.approx(1.0) and r["recall"] == 0.0


def test_split_ap_counts_a_false_positive_ranked_first():
    g = ImageBoxes("s_0000001", 100, 100, [[10, 10, 20, 20]], [3])
    d = ImageBoxes(g.name, 100, 100, [[70, 70, 80, 80], [10, 10, 20, 20]], [3, 3], [0.9, 0.8])
    # precision 0 then 1/2 at recall 1: COCO's envelope gives 0.5 at every recall threshold
    assert split_scores([g], [np.array([MOVING])], [d], MOVING)["ap50"] == pytest.approx(0.5)


def test_split_ap_with_one_state_equals_coco_ap50():
    """With every box in the split's state, nothing is ignored: the split AP50 is COCO's AP50 (faster-coco-eval)."""
    rng = np.random.default_rng(3)
    gts, dets, states = [], [], []
    for i in range(10):
        n = int(rng.integers(1, 30))
        xy = rng.uniform(0, 400, (n, 2))
        b = np.concatenate([xy, xy + rng.uniform(5, 50, (n, 2))], 1)
        c = rng.integers(0, 3, n)
        gts.append(ImageBoxes(f"s_{i:07d}", 500, 500, b, c))
        states.append(np.full(n, MOVING))
        keep = rng.random(n) < 0.7
        db = np.concatenate([b[keep] + rng.normal(0, 4, (int(keep.sum()), 4)), rng.uniform(0, 450, (5, 4))])
        db[-5:, 2:] = db[-5:, :2] + 20
        db[:, 2:] = np.maximum(db[:, 2:], db[:, :2] + 1)  # a detector's boxes are never inverted
        dc = np.concatenate([c[keep], rng.integers(0, 3, 5)])
        dets.append(ImageBoxes(gts[-1].name, 500, 500, db, dc, rng.random(len(db))))
    ours = split_scores(gts, states, dets, MOVING, max_det=1000)["ap50"]
    assert ours == pytest.approx(coco_scores(gts, dets, nc=3, max_det=1000)["map50"], abs=1e-9)


def test_split_ap_unknown_boxes_are_ignored_in_both_splits():
    g = ImageBoxes("s_0000001", 100, 100, [[10, 10, 20, 20], [50, 50, 60, 60]], [0, 0])
    st = [np.array([MOVING, UNKNOWN])]
    d = ImageBoxes(g.name, 100, 100, [[50, 50, 60, 60], [10, 10, 20, 20]], [0, 0], [0.9, 0.8])
    assert split_scores([g], st, [d], MOVING)["ap50"] == pytest.approx(1.0)
    assert np.isnan(split_scores([g], st, [d], STATIC)["ap50"])  # no static box: undefined, not 0
    with pytest.raises(ValueError, match="motion states"):
        split_scores([g], [np.array([MOVING])], [d], MOVING)


def test_greedy_match_is_one_to_one_highest_iou_first():
    a = np.array([[0, 0, 10, 10], [1, 1, 11, 11]], float)
    b = np.array([[1, 1, 11, 11]], float)
    assert greedy_match(a, b, 0.5) == [(1, 0)]
    assert greedy_match(a, b, 0.5, np.array([0, 1]), np.array([0])) == [(0, 0)]


# ------------------------------------------------------------------------------------------- class-agnostic
def test_class_agnostic_scores_count_a_found_but_misnamed_target():
    """A moving car detected as a van and a static car detected as a car: per class, the moving split has AP 0 (the
    van is a false positive, the car missed); class-agnostic, both are found (AP 1 and recall 1 in every scope)."""
    g = ImageBoxes("s_0000001", 100, 100, [[10, 10, 20, 20], [50, 50, 60, 60]], [3, 3])
    st = [np.array([MOVING, STATIC])]
    d = ImageBoxes(g.name, 100, 100, [[10, 10, 20, 20], [50, 50, 60, 60]], [4, 3], [0.9, 0.8])
    assert split_scores([g], st, [d], MOVING)["ap50"] == 0.0
    ag = class_agnostic_scores([g], st, [d])
    assert set(ag) == {"all", "moving", "static"}
    for scope, n in (("all", 2), ("moving", 1), ("static", 1)):
        assert ag[scope] == {"ap50": pytest.approx(1.0), "recall": 1.0, "boxes": n}, scope
    # a miss of the static car: all = one of two found (recall 1/2), moving untouched, static 0
    d1 = ImageBoxes(g.name, 100, 100, [[10, 10, 20, 20]], [4], [0.9])
    ag = class_agnostic_scores([g], st, [d1])
    assert ag["all"]["recall"] == 0.5 and ag["moving"]["ap50"] == pytest.approx(1.0) and ag["static"]["ap50"] == 0.0


def test_class_agnostic_all_equals_single_class_coco_ap50():
    """Scope ``all`` is COCO's AP50 of the data with every class relabelled 0 (faster-coco-eval, nc=1)."""
    rng = np.random.default_rng(5)
    gts, dets, states = [], [], []
    for i in range(8):
        n = int(rng.integers(1, 20))
        xy = rng.uniform(0, 400, (n, 2))
        b = np.concatenate([xy, xy + rng.uniform(5, 50, (n, 2))], 1)
        gts.append(ImageBoxes(f"s_{i:07d}", 500, 500, b, rng.integers(0, 4, n)))
        states.append(rng.choice([MOVING, STATIC, UNKNOWN], n))
        db = b + rng.normal(0, 3, b.shape)
        db[:, 2:] = np.maximum(db[:, 2:], db[:, :2] + 1)
        dets.append(ImageBoxes(gts[-1].name, 500, 500, db, rng.integers(0, 4, n), rng.random(n)))
    one = lambda ims: [ImageBoxes(x.name, x.height, x.width, x.boxes, np.zeros(len(x.cls), int), x.conf)  # noqa: E731
                       for x in ims]
    ag = class_agnostic_scores(gts, states, dets)
    assert ag["all"]["ap50"] == pytest.approx(coco_scores(one(gts), one(dets), nc=1, max_det=1000)["map50"], abs=1e-9)
    assert ag["all"]["boxes"] == sum(len(g.cls) for g in gts)
    assert ag["moving"]["boxes"] + ag["static"]["boxes"] == sum(int((s != UNKNOWN).sum()) for s in states)


# --------------------------------------------------------------------------------------------- mask quality
def test_box_coverage_of_a_mask_covering_exactly_half_a_box():
    m = np.zeros((20, 30), bool)
    m[4:8, 10:20] = True  # the top half of the box [10, 4, 20, 12)
    cov = box_coverage(m, np.array([[10, 4, 20, 12], [0, 0, 5, 5], [25.2, 15.5, 29.9, 19.1], [40, 0, 50, 5]]))
    assert cov[0] == 0.5 and cov[1] == 0.0 and cov[2] == 0.0 and np.isnan(cov[3])  # the last is off the frame
    u = box_union(np.array([[0, 0, 2, 2], [1, 1, 3, 3]]), 5, 5)
    assert u.sum() == 7  # the overlap counted once
    assert u[0, 0] and not u[0, 2]
    shift = np.array([[1.0, 0, 5], [0, 1, -2], [0, 0, 1]])
    assert warp_boxes(np.array([[10, 10, 20, 20]]), shift).tolist() == [[15, 8, 25, 18]]
