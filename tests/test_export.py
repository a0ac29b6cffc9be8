"""pipeline.export and the shared detector wrapper pipeline.yolo.infer: ONNX parity, letterbox, NMS, errors."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from export_helpers import IMGSZ, exported_env


@pytest.fixture(scope="module")
def cfg(tmp_path_factory):
    return exported_env(tmp_path_factory)


@pytest.mark.parametrize("name,channels", [("rgb", 3), ("dual_mga", 4)])
def test_onnx_parity(cfg, name: str, channels: int) -> None:
    out = Path(cfg.export.out_dir) / name
    rec = json.loads((out / "export.json").read_text())
    assert sorted(p.name for p in out.iterdir()) == ["export.json", "model.onnx", "model.pt"]
    assert rec["onnx"]["input"] == "images"
    assert rec["onnx"]["input_shape"] == [1, channels, IMGSZ, IMGSZ]
    assert rec["onnx"]["opset"] == cfg.export.opset
    p = rec["parity"]
    assert p["passed"] and p["detections_match"] and p["frames"] == cfg.export.parity_frames
    assert p["max_abs_diff"] <= cfg.export.parity_atol
    assert {r["conf"] for r in p["nms"]} == {cfg.evaluate.conf, 0.25}
    # every detection has its partner, but those within the raw score difference of a cut (either side is right)
    assert all(r["match"] and r["torch"] + r["onnxruntime"] == 2 * r["matched"] + r["borderline"] for r in p["nms"])
    assert rec["tensorrt"].startswith("skipped: ") or isinstance(rec["tensorrt"], dict)
    from pipeline.yolo.infer import load_detector  # the weights' input record, in the ONNX file too

    fill = [114, 114, 114, 0][:channels]
    for f in ("model.pt", "model.onnx"):
        det = load_detector(out / f)
        assert (det.channels, list(det.pad_fill), det.imgsz) == (channels, fill, (IMGSZ, IMGSZ)), f
    # the train stage's folder is left alone (ultralytics would write last.onnx next to last.pt)
    assert cfg.evaluate.weights == "last"  # smoke (and demo): the final epoch's checkpoint, not one selected on val
    assert sorted(x.name for x in (Path(cfg.train.out_dir) / name / "weights").iterdir()) == ["last.pt"]


def test_onnx_and_torch_detect_the_same_boxes_in_frame_coordinates(cfg) -> None:
    from export_helpers import synthetic_frames
    from pipeline.yolo.infer import load_detector

    frame = synthetic_frames(1)[0]
    mask = np.zeros(frame.shape[:2], np.uint8)
    mask[20:40, 30:60] = 255
    a = load_detector(Path(cfg.export.out_dir) / "dual_mga" / "model.pt")
    b = load_detector(Path(cfg.export.out_dir) / "dual_mga" / "model.onnx")
    assert (a.channels, b.channels, a.imgsz, b.imgsz) == (4, 4, (IMGSZ, IMGSZ), (IMGSZ, IMGSZ))
    da, db = a(frame, mask, conf=0.0005), b(frame, mask, conf=0.0005)
    assert len(da) == len(db) > 0
    np.testing.assert_allclose(da.boxes, db.boxes, atol=1e-2)
    h, w = frame.shape[:2]
    assert da.boxes[:, [0, 2]].max() <= w and da.boxes[:, [1, 3]].max() <= h and da.boxes.min() >= 0


def test_parity_failure_fails_the_stage_but_keeps_the_record(cfg, tmp_path) -> None:
    from pipeline import export

    c = cfg.copy()
    c.export.out_dir = str(tmp_path / "export")
    c.export.parity_atol = 0.0
    c.export.parity_frames = 1
    with pytest.raises(export.ParityError, match="parity_atol"):
        export.export_variant(c, "rgb")
    rec = json.loads((tmp_path / "export" / "rgb" / "export.json").read_text())
    assert rec["parity"]["passed"] is False and rec["parity"]["max_abs_diff"] > 0


def test_missing_weights_is_a_clear_error(cfg, tmp_path) -> None:
    from pipeline import export
    from pipeline.config import DataError

    c = cfg.copy()
    c.train.out_dir = str(tmp_path / "nothing")
    with pytest.raises(DataError, match=r"train@rgb"):
        export.export_variant(c, "rgb")


def test_letterbox_matches_channel_aware_letterbox() -> None:
    import pipeline.yolo  # noqa: F401
    from pipeline.yolo.data import ChannelAwareLetterBox
    from pipeline.yolo.infer import letterbox

    rng = np.random.default_rng(0)
    lb = ChannelAwareLetterBox(new_shape=(64, 64), auto=False, fill=(114, 114, 114, 0))
    for shape in [(38, 64, 4), (37, 64, 4), (64, 40, 4), (64, 64, 4)]:
        img = rng.integers(0, 255, shape, np.uint8)
        mine, info = letterbox(img, (64, 64))
        assert (mine == lb(image=img)).all(), shape
    mine, info = letterbox(rng.integers(0, 255, (38, 64, 4), np.uint8), (64, 64))
    assert (mine[:13, :, 3] == 0).all() and (mine[:13, :, :3] == 114).all() and info.pad == (0, 13)


def test_letterbox_boxes_back_to_frame() -> None:
    from pipeline.yolo.infer import letterbox

    _, info = letterbox(np.zeros((1080, 1920, 3), np.uint8), (640, 640))
    assert info.gain == pytest.approx(1 / 3) and info.pad == (0, 140)
    canvas = np.array([[10, 150, 40, 170]], np.float32)
    np.testing.assert_allclose(info.to_frame(canvas), [[30, 30, 120, 90]], atol=1e-4)


def test_numpy_nms_matches_ultralytics() -> None:
    import torch
    from ultralytics.utils.nms import non_max_suppression as ul_nms

    from pipeline.yolo.infer import non_max_suppression

    rng = np.random.default_rng(1)
    n, nc = 400, 10
    xy = rng.uniform(0, 200, (2, n))
    wh = rng.uniform(5, 40, (2, n))
    scores = rng.uniform(0, 1, (nc, n)) ** 3
    pred = np.concatenate([xy, wh, scores])[None].astype(np.float32)
    for conf, iou, max_det in [(0.25, 0.7, 300), (0.01, 0.45, 50)]:
        d = non_max_suppression(pred, conf, iou, max_det)
        u = ul_nms(torch.from_numpy(pred), conf, iou, max_det=max_det)[0].numpy()
        assert len(d) == len(u)
        np.testing.assert_allclose(d.boxes, u[:, :4], atol=1e-4)
        np.testing.assert_allclose(d.scores, u[:, 4], atol=1e-6)
        assert (d.classes == u[:, 5]).all()


def test_weights_of_the_wrong_kind(tmp_path) -> None:
    from pipeline.yolo.infer import WeightsError, load_detector

    with pytest.raises(WeightsError, match="no such weights file"):
        load_detector(tmp_path / "missing.onnx")
    (tmp_path / "w.h5").write_bytes(b"x")
    with pytest.raises(WeightsError, match="unsupported weights kind"):
        load_detector(tmp_path / "w.h5")
    (tmp_path / "bad.onnx").write_bytes(b"not an onnx file")
    with pytest.raises(WeightsError, match="onnxruntime cannot load"):
        load_detector(tmp_path / "bad.onnx")
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(WeightsError, match="not a loadable ultralytics checkpoint"):
        load_detector(tmp_path / "bad.pt")


def test_channel_mismatch(cfg) -> None:
    from export_helpers import synthetic_frames
    from pipeline.yolo.infer import ChannelMismatchError, load_detector

    frame = synthetic_frames(1)[0]
    rgb = load_detector(Path(cfg.export.out_dir) / "rgb" / "model.onnx")
    mga = load_detector(Path(cfg.export.out_dir) / "dual_mga" / "model.onnx")
    with pytest.raises(ChannelMismatchError, match="3-channel"):
        rgb(frame, np.zeros(frame.shape[:2], np.uint8))
    with pytest.raises(ChannelMismatchError, match="4-channel"):
        mga(frame, None)


def test_engine_without_tensorrt_is_a_clear_error(tmp_path) -> None:
    from pipeline.yolo.infer import WeightsError, load_detector, tensorrt_available

    ok, why = tensorrt_available()
    if ok:
        pytest.skip("TensorRT is available here")
    (tmp_path / "m.engine").write_bytes(b"\0" * 16)
    with pytest.raises(WeightsError, match="TensorRT"):
        load_detector(tmp_path / "m.engine")


def _stub(raw: np.ndarray, backend: str):
    """A detector (named ``backend``) whose network returns ``raw`` (1, 4 + nc, anchors) whatever the input."""
    from pipeline.yolo.infer import Detector

    class Stub(Detector):
        def forward(self, x: np.ndarray) -> np.ndarray:
            return raw

    return Stub(Path(backend), backend, 3, (64, 64), {0: "a", 1: "b"})


def _raw(rows: list[tuple[float, float, int, float]]) -> np.ndarray:
    """(1, 6, N) head output of anchors (cx, cy, class, score), 8 px boxes, two classes."""
    out = np.zeros((1, 6, len(rows)), np.float32)
    for k, (cx, cy, c, sc) in enumerate(rows):
        out[0, :4, k] = (cx, cy, 8, 8)
        out[0, 4 + c, k] = sc
    return out


def test_parity_tolerates_scores_at_the_threshold_and_the_max_det_cut() -> None:
    """Issue 21.5: a score within the measured raw difference of conf or of the max_det cut may fall on either side
    in the two runtimes; any other unmatched detection is a real difference."""
    from pipeline.export import compare

    frame = [(np.zeros((64, 64, 3), np.uint8), None)]
    eps = 5e-5
    # conf 0.25: anchor 1 is just above it in one runtime and just below in the other
    a = _raw([(10, 10, 0, 0.9), (40, 40, 1, 0.25 + eps)])
    b = _raw([(10, 10, 0, 0.9), (40, 40, 1, 0.25 - eps)])
    r = compare(_stub(a, "one"), _stub(b, "other"), frame, [(0.25, 0.7, 300)], 0.5)
    assert r["max_abs_diff_scores"] == pytest.approx(2 * eps, rel=1e-3)
    assert r["nms"][0]["one"] == 2 and r["nms"][0]["other"] == 1 and r["nms"][0]["matched"] == 1 and r["nms"][0]["borderline"] == 1
    assert r["detections_match"]
    # max_det 2: anchors 1 and 2 tie at 0.5 within the raw difference; each runtime keeps another one
    a = _raw([(10, 10, 0, 0.9), (40, 40, 1, 0.5 + eps), (20, 50, 0, 0.5)])
    b = _raw([(10, 10, 0, 0.9), (40, 40, 1, 0.5 - eps), (20, 50, 0, 0.5)])
    r = compare(_stub(a, "one"), _stub(b, "other"), frame, [(0.1, 0.7, 2)], 0.5)
    assert r["nms"][0]["matched"] == 1 and r["nms"][0]["borderline"] == 2 and r["detections_match"]
    # the same score difference away from any cut: a box that moved is a real difference
    a = _raw([(10, 10, 0, 0.9), (40, 40, 1, 0.5 + eps)])
    b = _raw([(10, 10, 0, 0.9), (20, 50, 1, 0.5 - eps)])
    r = compare(_stub(a, "one"), _stub(b, "other"), frame, [(0.25, 0.7, 300)], 0.5)
    assert r["nms"][0]["borderline"] == 0 and not r["detections_match"]
    # NMS at iou 0.7: two boxes whose IoU sits at the threshold, one runtime keeps both and the other one (the
    # boxes moved by 1e-4 px); the tolerance is the measured box difference (the moved box above is not excused)
    a = _raw([(20, 20, 0, 0.9), (20 + 8 * 0.3 / 1.7 + 1e-4, 20, 0, 0.8)])  # IoU just below 0.7: both kept
    b = _raw([(20, 20, 0, 0.9), (20 + 8 * 0.3 / 1.7 - 1e-4, 20, 0, 0.8)])  # just above: the second suppressed
    r = compare(_stub(a, "one"), _stub(b, "other"), frame, [(0.25, 0.7, 300)], 0.5)
    assert r["nms"][0]["one"] == 2 and r["nms"][0]["other"] == 1, r["nms"]
    assert r["nms"][0]["borderline"] == 1 and r["detections_match"]


def test_parity_tolerates_a_class_tie_that_changes_nms() -> None:
    """An anchor whose two best class scores tie within the measured raw difference may take either class; under
    the other class it meets NMS against another box and is suppressed (seen on the paper test's yolov8s). Away from
    a tie the same missing detection is a real difference."""
    from pipeline.export import compare

    frame = [(np.zeros((64, 64, 3), np.uint8), None)]
    eps = 5e-8

    def tie(first: float, second: float) -> np.ndarray:
        raw = _raw([(20, 20, 1, 0.9), (21, 20, 0, 0.5)])  # anchor 1 overlaps anchor 0 (IoU ~0.78 > 0.7)
        raw[0, 4, 1], raw[0, 5, 1] = first, second  # anchor 1's scores of class 0 and class 1
        return raw

    a, b = tie(0.5 + eps, 0.5), tie(0.5, 0.5 + eps)  # class 0 in one runtime (kept), class 1 in the other (suppressed)
    r = compare(_stub(a, "one"), _stub(b, "other"), frame, [(0.25, 0.7, 300)], 0.5)
    assert r["nms"][0]["one"] == 2 and r["nms"][0]["other"] == 1, r["nms"]
    assert r["nms"][0]["borderline"] == 1 and r["detections_match"]
    # only the tied anchor's own box is excused, and only a tie within the tolerance makes an anchor ambiguous
    from pipeline.export import ambiguous_class_boxes, class_borderline

    scores = np.array([[0.5, 0.5 + eps], [0.5, 0.3]], np.float32)
    boxes = np.array([[20, 20, 8, 8], [50, 50, 8, 8]], np.float32)
    amb = ambiguous_class_boxes((scores,), boxes, 0.25, 2 * eps)
    assert amb.tolist() == [[16, 16, 24, 24]]
    assert class_borderline(np.array([16, 16, 24, 24], np.float32), amb, 1e-4)
    assert not class_borderline(np.array([46, 46, 54, 54], np.float32), amb, 1e-4)
    assert not len(ambiguous_class_boxes((scores,), boxes, 0.6, 2 * eps))  # the tie lies under conf
