"""pipeline.evaluate: COCO cross-check with known answers, ignored regions, PR rows, and the stage end to end on a
tiny model trained here for one epoch (pipeline.train) on a tiny dataset in the contract layouts."""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from pipeline.evaluate import (
    METRIC_KEYS,
    ImageBoxes,
    coco_scores,
    drop_ignored,
    fraction_inside,
    ignored_regions_for,
    main,
    parse_packed_name,
    pr_rows,
    read_yolo_labels,
)

# ------------------------------------------------------------------------------------------ tiny dataset
FRAME_W, FRAME_H = 128, 96


def make_tiny_dataset(root: Path, imgsz: int, n_seq: int = 2, n_frames: int = 6) -> None:
    """Raw frames, interim manifest/labels/ignored.json, masks and a packed dual dataset (docs/contracts.md).

    A red box moves over a textured, slowly panning background; its mask is exact. Sequence names carry
    underscores like VisDrone's (``uav0000000_00000_v``)."""
    import cv2

    from pipeline.ingest import VISDRONE_NAMES
    from pipeline.pack import dataset_yaml, pack_arrays

    rng = np.random.default_rng(0)
    bg = cv2.GaussianBlur(rng.integers(0, 255, (FRAME_H * 2, FRAME_W * 2, 3), dtype=np.uint8), (0, 0), 2)
    for split in ("train", "val"):
        rows, ignored = [], {}
        for si in range(n_seq):
            seq = f"uav{si:07d}_0000{si}_v"
            for f in range(1, n_frames + 1):
                img = bg[10:10 + FRAME_H, 2 * f:2 * f + FRAME_W].copy()
                x, y = 20 + 6 * f + 10 * si, 30
                cv2.rectangle(img, (x, y), (x + 15, y + 11), (0, 0, 255), -1)
                frame = root / "raw" / split / seq / f"{f:07d}.jpg"
                frame.parent.mkdir(parents=True, exist_ok=True)
                cv2.imwrite(str(frame), img)
                label = f"3 {(x + 8) / FRAME_W:.6f} {(y + 6) / FRAME_H:.6f} {16 / FRAME_W:.6f} {12 / FRAME_H:.6f}\n"
                lab = root / "interim" / split / "labels" / seq / f"{f:07d}.txt"
                lab.parent.mkdir(parents=True, exist_ok=True)
                lab.write_text(label)
                rows.append([seq, f, frame.as_posix(), FRAME_W, FRAME_H])
                mask = np.zeros((FRAME_H, FRAME_W), np.uint8)
                mask[y:y + 12, x:x + 16] = 255
                for kind in ("short", "long", "dual"):
                    mp = root / "masks" / kind / split / seq / f"{f:07d}.png"
                    mp.parent.mkdir(parents=True, exist_ok=True)
                    noise = (rng.random(mask.shape) < 0.03).astype(np.uint8) * 255
                    cv2.imwrite(str(mp), mask if kind == "dual" else np.maximum(mask, noise))
                stem = f"{seq}_{f:07d}"
                out = root / "packed" / "dual" / "images" / split / f"{stem}.png"
                out.parent.mkdir(parents=True, exist_ok=True)
                cv2.imwrite(str(out), pack_arrays(img, mask, imgsz))
                lo = root / "packed" / "dual" / "labels" / split / f"{stem}.txt"
                lo.parent.mkdir(parents=True, exist_ok=True)
                lo.write_text(label)
            ignored[seq] = {"3": [[0, 0, 20, 20]]}
        with open(root / "interim" / split / "manifest.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["sequence", "frame", "image", "width", "height"])
            w.writerows(rows)
        (root / "interim" / split / "ignored.json").write_text(json.dumps(ignored))
    (root / "packed" / "dual" / "dataset.yaml").write_text(dataset_yaml(["train", "val"], VISDRONE_NAMES))


def tiny_cfg(smoke_cfg, root: Path):
    """The smoke config pointed at ``make_tiny_dataset(root)``, 64 px, batch 4."""
    smoke_cfg.data.interim_dir = str(root / "interim")
    smoke_cfg.masks.out_dir = str(root / "masks")
    smoke_cfg.train.imgsz = 64
    smoke_cfg.train.batch = 4
    smoke_cfg.train.workers = 0
    return smoke_cfg


# ------------------------------------------------------------------------------------------ reference scorer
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


# ------------------------------------------------------------------------------------------ unit tests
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


def test_ignored_regions_are_scaled_to_the_packed_image(tmp_path):
    d = tmp_path / "val"
    d.mkdir()
    (d / "manifest.csv").write_text("sequence,frame,image,width,height\nuav0000086_00000_v,3,x.jpg,200,100\n")
    (d / "ignored.json").write_text(json.dumps({"uav0000086_00000_v": {"3": [[10, 20, 30, 40]]}}))
    regs = ignored_regions_for(d, ["uav0000086_00000_v_0000003"], {"uav0000086_00000_v_0000003": (50, 100)})
    assert regs == {"uav0000086_00000_v_0000003": [[5.0, 10.0, 20.0, 30.0]]}


def test_packed_names_split_at_the_last_underscore():
    assert parse_packed_name("uav0000086_00000_v_0000012") == ("uav0000086_00000_v", 12)


def test_read_yolo_labels(tmp_path):
    f = tmp_path / "a.txt"
    f.write_text("3 0.5 0.5 0.2 0.4\n\n")
    boxes, cls = read_yolo_labels(f, 100, 50)
    assert cls.tolist() == [3] and boxes.tolist() == [[40.0, 15.0, 60.0, 35.0]]
    assert read_yolo_labels(tmp_path / "missing.txt", 10, 10)[0].shape == (0, 4)


def test_pr_rows_are_the_class_mean_on_101_points():
    px = np.linspace(0, 1, 1000)
    prec = np.stack([1 - px, np.ones_like(px)])
    rows = pr_rows(px, prec)
    assert len(rows) == 101 and rows[0] == {"recall": 0.0, "precision": 1.0}
    assert rows[50]["recall"] == 0.5 and rows[50]["precision"] == pytest.approx(0.75, abs=1e-3)
    assert rows[-1]["precision"] == pytest.approx(0.5, abs=1e-3)


def test_missing_weights_is_one_clear_error(tmp_path, monkeypatch, caplog):
    monkeypatch.chdir(tmp_path)
    from conftest import composed

    import yaml
    from omegaconf import OmegaConf

    (tmp_path / "params.yaml").write_text(yaml.safe_dump(OmegaConf.to_container(composed("experiment=smoke"))))
    assert main(["--variant", "dual_mga"]) == 2
    assert "dvc repro train@dual_mga" in caplog.text
    assert main(["--variant", "nope"]) == 2
    assert "unknown variant" in caplog.text


# ------------------------------------------------------------------------------------------ the stage
def _check_metrics(m: dict, variant: str) -> None:
    for key in METRIC_KEYS:
        assert key in m, key
    for key in ("map50", "map50_95", "precision", "recall", "coco_map50", "coco_map50_95", "coco_map50_ignore",
                "coco_map50_95_ignore", "gflops", "gflops_imgsz"):
        assert isinstance(m[key], float) and math.isfinite(m[key]) and m[key] >= 0, (key, m[key])
    assert m["variant"] == variant and m["profile"] == "smoke" and m["imgsz"] == 64 and m["epochs"] == 1
    assert m["crosscheck_ok"] is True and m["crosscheck_diff"] <= 0.01
    assert 2.9e6 < m["params"] < 3.1e6  # YOLOv8n (+ MGA) at nc=10, as Table I
    assert 7.5 < m["gflops"] < 8.7 and m["gflops_imgsz"] < m["gflops"]  # 640 vs 64
    assert m["val_images"] == 12 and m["val_instances"] == 12
    assert "synthetic" in m["dataset"] and m["hardware"]


def test_evaluate_stage_end_to_end(tmp_path, smoke_cfg):
    """One real epoch of dual_mga, then the stage: metrics JSON, PR file, online-mask numbers."""
    from pipeline.evaluate import run
    from pipeline.train import train

    make_tiny_dataset(tmp_path, imgsz=64)
    cfg = tiny_cfg(smoke_cfg, tmp_path)
    train(cfg, "dual_mga", packed_dir=tmp_path / "packed")
    m = run(cfg, "dual_mga")
    out = Path(cfg.evaluate.metrics_dir)
    assert json.loads((out / "dual_mga.json").read_text()) == json.loads(json.dumps(m))
    _check_metrics(m, "dual_mga")
    for key in ("map50_online_masks", "map50_95_online_masks"):
        assert isinstance(m[key], float) and math.isfinite(m[key])
    assert m["online_frames"] == 12
    pr = json.loads((out / "dual_mga_pr.json").read_text())["pr"]
    assert len(pr) == 101 and set(pr[0]) == {"recall", "precision"}
    assert all(math.isfinite(r["precision"]) for r in pr)
    # the packed dataset (a DVC output of pack) is left untouched: no label cache written into it
    assert not list((tmp_path / "packed").rglob("*.cache"))


def test_evaluate_rgb_has_no_online_fields(tmp_path, smoke_cfg):
    from pipeline.evaluate import run
    from pipeline.train import train

    make_tiny_dataset(tmp_path, imgsz=64)
    cfg = tiny_cfg(smoke_cfg, tmp_path)
    train(cfg, "rgb", packed_dir=tmp_path / "packed")
    m = run(cfg, "rgb")
    _check_metrics(m, "rgb")
    assert m["channels"] == 3 and m["map50_online_masks"] is None


@pytest.mark.slow
def test_crosscheck_agrees_on_a_model_that_detects(tmp_path, smoke_cfg):
    """40 epochs on the tiny set give mAP50 ~0.99, where protocol differences show: the two scorers must agree
    within 1 point on the validator's own predictions (some labels stick out of the frame here; the validator
    scores them unclipped, so the cross-check must too)."""
    from pipeline.evaluate import run
    from pipeline.train import train

    make_tiny_dataset(tmp_path, imgsz=128, n_seq=3, n_frames=16)
    cfg = tiny_cfg(smoke_cfg, tmp_path)
    cfg.train.imgsz, cfg.train.batch, cfg.train.epochs, cfg.train.mosaic = 128, 8, 40, 0.0
    train(cfg, "dual_mga", packed_dir=tmp_path / "packed")
    m = run(cfg, "dual_mga")
    assert m["map50"] > 0.5, m["map50"]
    assert m["crosscheck_ok"], (m["map50"], m["coco_map50"], m["map50_95"], m["coco_map50_95"])
    assert abs(m["map50"] - m["coco_map50"]) <= 0.01 and abs(m["map50_95"] - m["coco_map50_95"]) <= 0.01
