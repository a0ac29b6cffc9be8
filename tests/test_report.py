"""pipeline.report: tables and figures from hand-made metrics files; missing rows say why; PNGs parse."""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from pipeline import paper
from pipeline.report import FIGURES, match_detections, pick_qualitative_frames, run

from test_evaluate import make_tiny_dataset, tiny_cfg


def fake_metrics(name: str, map50: float, profile: str = "smoke", **extra) -> dict:
    """A metrics file as pipeline.evaluate writes it (the keys the report reads)."""
    m = {"variant": name, "map50": map50, "map50_95": map50 / 2, "precision": map50 + 0.1, "recall": map50 - 0.05,
         "coco_map50": map50 + 0.002, "coco_map50_95": map50 / 2 + 0.001, "coco_map50_ignore": map50 + 0.01,
         "coco_map50_95_ignore": map50 / 2, "crosscheck_diff": 0.002, "crosscheck_ok": True,
         "map50_online_masks": None, "map50_95_online_masks": None, "online_mask_iou": None,
         "params": 3013329, "gflops": 8.095, "gflops_imgsz": 0.081, "dataset": "synthetic (data/raw/synthetic)",
         "profile": profile, "epochs": 1, "imgsz": 64, "hardware": "Test CPU x2 cores; torch device cpu",
         "speed_ms": {"preprocess": 0.1, "inference": 3.2, "postprocess": 0.2}}
    m.update(extra)
    return m


def write_metrics(cfg, metrics: dict[str, dict]) -> None:
    d = Path(cfg.evaluate.metrics_dir)
    d.mkdir(parents=True, exist_ok=True)
    for name, m in metrics.items():
        (d / f"{name}.json").write_text(json.dumps(m))
        pr = [{"recall": r, "precision": max(0.0, m["map50"] + 0.3 - r / 2)} for r in np.linspace(0, 1, 101)]
        (d / f"{name}_pr.json").write_text(json.dumps({"pr": pr}))


def _figures_parse(out: Path) -> None:
    for name in FIGURES:
        img = cv2.imread(str(out / "figures" / f"{name}.png"))
        assert img is not None and img.shape[0] > 50 and img.shape[1] > 50, name


def test_report_from_hand_made_metrics(tmp_path, smoke_cfg):
    cfg = smoke_cfg
    write_metrics(cfg, {
        "rgb": fake_metrics("rgb", 0.30),
        "short_mga": fake_metrics("short_mga", 0.40),
        "dual_mga": fake_metrics("dual_mga", 0.55, map50_online_masks=0.50, map50_95_online_masks=0.24,
                                 precision_online_masks=0.6, recall_online_masks=0.45, online_mask_iou=0.71),
        "dual_mga_uniform_pad": fake_metrics("dual_mga_uniform_pad", 0.45, profile="paper"),  # stale
        "yolov8s": fake_metrics("yolov8s", 0.99),  # not configured in smoke: must not be reported
    })
    out = tmp_path / "reports"
    written = run(cfg, out_dir=out)
    assert set(written) == {"tables", *FIGURES}
    md = (out / "tables.md").read_text()
    for heading in ("Table I", "Table II", "Table III", "Asymmetric", "cross-check", "latency"):
        assert heading in md, heading
    # every table carries this run's protocol and the paper's
    assert md.count("> **This run**: dataset synthetic (") >= 5
    assert md.count("profile `smoke`, epochs 1, imgsz 128, training device `cpu`, evaluated on Test CPU") >= 5
    assert "Not VisDrone-VID" in md and paper.SETUP_LINE in md
    # the paper's own numbers, beside ours
    for row in paper.TABLE1.values():
        assert f"| {row.label} |" in md and f"{row.map50:.1f}" in md and f"{row.fps:.1f}" in md
    for row in paper.TABLE2.values():
        assert f"{row.map50:.1f}" in md and f"{row.map50_95:.1f}" in md
    for row in paper.TABLE3.values():
        assert f"{row.precision:.1f}" in md and f"{row.recall:.1f}" in md
    for row in paper.LATENCY:
        assert f"{row.ms:.2f}" in md
    # ours
    assert "| 30.0 | 23.3 |" in md and "| 55.0 | 27.4 |" in md  # rgb, dual_mga mAP50 beside the paper's
    assert "+25.0" in md  # dual_mga vs rgb in Table II
    assert "| 50.0 | 24.0 |" in md and "0.710" in md  # online ORB masks row
    assert "99.0" not in md  # yolov8s metrics file exists but the smoke profile does not configure it
    # rows without numbers say why
    assert "not run in this profile (`smoke` has no variant `rtdetr_l`" in md
    assert "missing: run `dvc repro evaluate@long_mga`" in md
    assert "stale:" in md and "profile `paper`" in md
    assert "latency stage has not run" in md
    _figures_parse(out)


def test_report_with_nothing_evaluated_still_writes_everything(tmp_path, smoke_cfg):
    out = tmp_path / "reports"
    run(smoke_cfg, out_dir=out)
    md = (out / "tables.md").read_text()
    assert md.count("missing: run `dvc repro evaluate@") >= 6
    _figures_parse(out)


def test_latency_table_uses_the_latency_files(tmp_path, smoke_cfg):
    cfg = smoke_cfg
    write_metrics(cfg, {"dual_mga": fake_metrics("dual_mga", 0.5), "rgb": fake_metrics("rgb", 0.3)})
    lat = Path(cfg.export.latency_dir)
    lat.mkdir(parents=True)
    ms = lambda x: {"median": x - 1, "p95": x + 5, "mean": x}  # noqa: E731  (pipeline.latency's format)
    (lat / "dual_mga-onnxruntime.json").write_text(json.dumps({
        "schema": 1, "variant": "dual_mga", "backend": "onnxruntime", "hardware_label": "Test CPU",
        "hardware": {"cpu": "Test CPU"}, "detector_ms": ms(20.0), "frontend_orb_ms": ms(10.0),
        "frontend_sift_ms": ms(100.0), "end_to_end_ms": ms(31.25), "fps": {"median": 33.0, "mean": 32.5},
        "mga_overhead": {"baseline": "rgb", "detector_ratio": 1.04, "end_to_end_ratio": 1.5}}))
    (lat / "dual_mga-torch.json").write_text(json.dumps({"detector_ms": 40.0}))
    (lat / "broken.json").write_text("{not json")
    out = tmp_path / "reports"
    run(cfg, out_dir=out)
    md = (out / "tables.md").read_text()
    assert "| 20.00 (50.0) | 40.00 (25.0) | 13.87 |" in md  # detector: onnxruntime, torch, paper
    assert "| 31.25 (32.0) | – | 26.15 | 38.2 |" in md  # end to end (the torch file has none)
    assert "| 10.00 (100.0) |" in md and "| 100.00 (10.0) |" in md
    assert "measured on Test CPU" in md
    assert "50.0 (onnxruntime, Test CPU)" in md  # Table I FPS prefers onnxruntime over torch
    assert "latency stage has not run" not in md
    assert "detector 1.040x rgb, end to end 1.500x (paper: 79.6 / 72.1 FPS = 1.104x)" in md


def test_match_detections_colours():
    ours = np.array([[0, 0, 10, 10], [50, 50, 60, 60], [100, 100, 110, 110]], float)
    base = np.array([[1, 0, 11, 10], [200, 200, 210, 210], [100, 100, 104, 104]], float)
    both, ours_only, base_only = match_detections(ours, base, 0.5)
    assert both == [0] and ours_only == [1, 2] and base_only == [1, 2]
    assert match_detections(np.zeros((0, 4)), base) == ([], [], [0, 1, 2])


def test_qualitative_frames_are_spread_not_picked():
    imgs = [Path(f"{i}.png") for i in range(10)]
    assert pick_qualitative_frames(imgs) == [imgs[2], imgs[4], imgs[7]]
    assert pick_qualitative_frames(imgs[:2]) == imgs[:2]
    assert pick_qualitative_frames([]) == []
    seq = [Path(f"uav0000086_00000_v_{f:07d}.png") for f in range(1, 13)]  # frames 1..5 have no long reference
    picked = pick_qualitative_frames(seq, 3, min_frame=5)
    assert len(picked) == 3 and all(int(p.stem[-7:]) > 5 for p in picked)


def test_mask_figure_and_qualitative_figure_with_real_models(tmp_path, smoke_cfg):
    """Tiny real models (one epoch) for the qualitative figure; masks and frames from the tiny dataset."""
    from pipeline.train import train

    make_tiny_dataset(tmp_path, imgsz=64)
    cfg = tiny_cfg(smoke_cfg, tmp_path)
    for v in ("rgb", "dual_mga"):
        train(cfg, v, packed_dir=tmp_path / "packed")
    write_metrics(cfg, {"rgb": fake_metrics("rgb", 0.3), "dual_mga": fake_metrics("dual_mga", 0.5)})
    out = tmp_path / "reports"
    run(cfg, out_dir=out)
    _figures_parse(out)
    # not placeholders: a 4-panel mask figure and a 3-panel qualitative figure are wide
    for name in ("mask_visualisation", "qualitative", "training_curves"):
        img = cv2.imread(str(out / "figures" / f"{name}.png"))
        assert img.shape[1] > 2 * img.shape[0], (name, img.shape)


def test_qualitative_figure_draws_the_three_colours(tmp_path, smoke_cfg, monkeypatch):
    """Fake detectors with known boxes: one shared (white), one only ours (yellow), one only baseline (green)."""
    import pipeline.yolo.infer as infer

    make_tiny_dataset(tmp_path, imgsz=64)
    cfg = tiny_cfg(smoke_cfg, tmp_path)
    for v in ("rgb", "dual_mga"):
        w = Path(cfg.train.out_dir) / v / "weights" / "best.pt"
        w.parent.mkdir(parents=True)
        w.write_bytes(b"fake")
        (w.parent.parent / "data.yaml").write_text(f"val: {tmp_path / 'packed/dual/images/val'}\nchannels: 4\n")

    class Fake:
        def __init__(self, boxes, channels):
            self.boxes, self.channels = np.asarray(boxes, np.float32), channels

        def __call__(self, frame, mask=None, **kw):
            assert (mask is not None) == (self.channels == 4)
            n = len(self.boxes)
            return infer.Detections(self.boxes, np.ones(n, np.float32), np.zeros(n, np.int64))

    fakes = {"rgb": Fake([[2, 2, 20, 20], [40, 2, 60, 20]], 3), "dual_mga": Fake([[2, 2, 20, 21], [2, 30, 20, 46]], 4)}
    monkeypatch.setattr(infer, "load_detector", lambda p, *a, **k: fakes[Path(p).parent.parent.name])
    from pipeline.report import figure_qualitative

    path = figure_qualitative(cfg, tmp_path / "q.png", "test")
    img = cv2.imread(str(path))
    b, g, r = (img[:, :, i].astype(int) for i in range(3))
    assert ((r > 200) & (g > 200) & (b < 60)).sum() > 50  # yellow
    assert ((g > 200) & (r < 60) & (b < 60)).sum() > 50  # lime green
    assert ((r > 240) & (g > 240) & (b > 240)).sum() > 50  # white
