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
    assert p["max_abs_diff"] <= cfg.export.parity_atol and p["frames_beyond_bound"] == 0
    # each runtime's own pre-processing was checked: its channel order and pad fill, against the weights' record
    paths = p["input_path"]
    want = {"channel_order": ["R", "G", "B"] if channels == 3 else ["B", "G", "R", "M"],
            "pad_fill": [114, 114, 114, 0][:channels], "mask_kind": None if channels == 3 else "dual"}
    assert paths["agree"] and paths["expected"] == want and set(paths["runtimes"]) == {"torch", "onnxruntime"}
    for r in paths["runtimes"].values():
        assert r["agrees"] and r["channel_order"] == want["channel_order"] and r["pad_fill"] == want["pad_fill"]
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


def test_the_same_weights_export_to_the_same_bytes(cfg, tmp_path) -> None:
    """A rerun of the export stage must leave its output hash (and every stage that reads it) as it was: no
    export timestamp in the ONNX metadata."""
    import onnx

    from pipeline.yolo.exporter import export_onnx

    import shutil

    pt = shutil.copy2(Path(cfg.export.out_dir) / "rgb" / "model.pt", tmp_path / "model.pt")  # the exporter writes beside it
    a = export_onnx(pt, tmp_path / "a.onnx", IMGSZ, int(cfg.export.opset), False)
    b = export_onnx(pt, tmp_path / "b.onnx", IMGSZ, int(cfg.export.opset), False)
    assert a.read_bytes() == b.read_bytes()
    assert "date" not in {p.key for p in onnx.load(str(a)).metadata_props}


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


def _bound(atol: float = 1e-3, match_iou: float = 0.99):
    from pipeline.parity import Bound

    return Bound(atol, atol, match_iou)


BOUND = _bound()  # the stage's defaults: export.parity_atol for scores and boxes, parity_match_iou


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
    """A score within the measured raw difference of conf or of the max_det cut may fall on either side
    in the two runtimes; any other unmatched detection is a real difference."""
    from pipeline.parity import compare

    frame = [(np.zeros((64, 64, 3), np.uint8), None)]
    eps = 5e-5
    # conf 0.25: anchor 1 is just above it in one runtime and just below in the other
    a = _raw([(10, 10, 0, 0.9), (40, 40, 1, 0.25 + eps)])
    b = _raw([(10, 10, 0, 0.9), (40, 40, 1, 0.25 - eps)])
    r = compare(_stub(a, "one"), _stub(b, "other"), frame, [(0.25, 0.7, 300)], BOUND)
    assert r["max_abs_diff_scores"] == pytest.approx(2 * eps, rel=1e-3)
    assert r["nms"][0]["one"] == 2 and r["nms"][0]["other"] == 1 and r["nms"][0]["matched"] == 1 and r["nms"][0]["borderline"] == 1
    assert r["detections_match"]
    # max_det 2: anchors 1 and 2 tie at 0.5 within the raw difference; each runtime keeps another one
    a = _raw([(10, 10, 0, 0.9), (40, 40, 1, 0.5 + eps), (20, 50, 0, 0.5)])
    b = _raw([(10, 10, 0, 0.9), (40, 40, 1, 0.5 - eps), (20, 50, 0, 0.5)])
    r = compare(_stub(a, "one"), _stub(b, "other"), frame, [(0.1, 0.7, 2)], BOUND)
    assert r["nms"][0]["matched"] == 1 and r["nms"][0]["borderline"] == 2 and r["detections_match"]
    # the same score difference away from any cut: a box that moved is a real difference
    a = _raw([(10, 10, 0, 0.9), (40, 40, 1, 0.5 + eps)])
    b = _raw([(10, 10, 0, 0.9), (20, 50, 1, 0.5 - eps)])
    r = compare(_stub(a, "one"), _stub(b, "other"), frame, [(0.25, 0.7, 300)], BOUND)
    assert r["nms"][0]["borderline"] == 0 and not r["detections_match"]
    # NMS at iou 0.7: two boxes whose IoU sits at the threshold, one runtime keeps both and the other one (the
    # boxes moved by 1e-4 px); the tolerance is the measured box difference (the moved box above is not excused)
    a = _raw([(20, 20, 0, 0.9), (20 + 8 * 0.3 / 1.7 + 1e-4, 20, 0, 0.8)])  # IoU just below 0.7: both kept
    b = _raw([(20, 20, 0, 0.9), (20 + 8 * 0.3 / 1.7 - 1e-4, 20, 0, 0.8)])  # just above: the second suppressed
    r = compare(_stub(a, "one"), _stub(b, "other"), frame, [(0.25, 0.7, 300)], BOUND)
    assert r["nms"][0]["one"] == 2 and r["nms"][0]["other"] == 1, r["nms"]
    assert r["nms"][0]["borderline"] == 1 and r["detections_match"]


def test_parity_tolerates_a_class_tie_that_changes_nms() -> None:
    """An anchor whose two best class scores tie within the measured raw difference may take either class; under
    the other class it meets NMS against another box and is suppressed (seen on the paper test's yolov8s). Away from
    a tie the same missing detection is a real difference."""
    from pipeline.parity import compare

    frame = [(np.zeros((64, 64, 3), np.uint8), None)]
    eps = 5e-8

    def tie(first: float, second: float) -> np.ndarray:
        raw = _raw([(20, 20, 1, 0.9), (21, 20, 0, 0.5)])  # anchor 1 overlaps anchor 0 (IoU ~0.78 > 0.7)
        raw[0, 4, 1], raw[0, 5, 1] = first, second  # anchor 1's scores of class 0 and class 1
        return raw

    a, b = tie(0.5 + eps, 0.5), tie(0.5, 0.5 + eps)  # class 0 in one runtime (kept), class 1 in the other (suppressed)
    r = compare(_stub(a, "one"), _stub(b, "other"), frame, [(0.25, 0.7, 300)], BOUND)
    assert r["nms"][0]["one"] == 2 and r["nms"][0]["other"] == 1, r["nms"]
    assert r["nms"][0]["borderline"] == 1 and r["detections_match"]
    # only the tied anchor's own box is excused, and only a tie within the tolerance makes an anchor ambiguous
    from pipeline.parity import ambiguous_class_boxes, class_borderline

    scores = np.array([[0.5, 0.5 + eps], [0.5, 0.3]], np.float32)
    boxes = np.array([[20, 20, 8, 8], [50, 50, 8, 8]], np.float32)
    amb = ambiguous_class_boxes((scores,), boxes, 0.25, 2 * eps)
    assert amb.tolist() == [[16, 16, 24, 24]]
    assert class_borderline(np.array([16, 16, 24, 24], np.float32), amb, 1e-4)
    assert not class_borderline(np.array([46, 46, 54, 54], np.float32), amb, 1e-4)
    assert not len(ambiguous_class_boxes((scores,), boxes, 0.6, 2 * eps))  # the tie lies under conf


# ---------------------------------------------------------------------------------------------------------------
# runtimes that are wrong by construction fail the detection check


CELL = 8  # the cell network's cell size (px)


def _cell_net(backend: str = "torch", channels: int = 4, **kw):
    """A detector whose network is a pure function of its input: one anchor per 8x8 cell of the 64 px canvas, its
    box the cell, its two class scores the cell's mean of the first and of the last input channel (B and motion for
    4 channels). A channel moved, a pad fill changed or a box shifted changes the detections."""
    from pipeline.yolo.infer import Detector

    class CellNet(Detector):
        def forward(self, x: np.ndarray) -> np.ndarray:
            _, c, h, w = x.shape
            cells = x[0].reshape(c, h // CELL, CELL, w // CELL, CELL).mean((2, 4))
            gy, gx = np.mgrid[0:h // CELL, 0:w // CELL]
            out = np.zeros((1, 6, gy.size), np.float32)
            out[0, 0], out[0, 1] = (gx.ravel() + 0.5) * CELL, (gy.ravel() + 0.5) * CELL
            out[0, 2:4] = CELL
            out[0, 4], out[0, 5] = 0.9 * cells[0].ravel(), 0.95 * cells[-1].ravel()
            return out

    fill = (114, 114, 114, 0)[:channels]
    return CellNet(Path(backend), backend, channels, (64, 64), {0: "a", 1: "b"},
                   mask_kind=kw.pop("mask_kind", "dual" if channels == 4 else None), pad_fill=kw.pop("pad_fill", fill),
                   **kw)


def _cell_inputs(n: int = 3) -> list:
    """Packed-size frames (64 x 40, so the letterbox pads 12 rows): B a horizontal and R a vertical ramp, G flat,
    and a motion mask with a moving block."""
    out = []
    for i in range(n):
        f = np.zeros((40, 64, 3), np.uint8)
        f[:, :, 0] = np.linspace(0, 255, 64, dtype=np.uint8)[None, :]
        f[:, :, 1] = 90
        f[:, :, 2] = np.linspace(255, 0, 40, dtype=np.uint8)[:, None]
        m = np.zeros((40, 64), np.uint8)
        m[8:24, 8 + 8 * i:32 + 8 * i] = 255
        out.append((f, m))
    return out


OPS = [(0.001, 0.7, 300), (0.25, 0.7, 300)]  # the low-confidence evaluation point and the deployment one


def _wrong_runtimes():
    """(what is wrong, the runtime) of every wrong input path and output."""
    def permuted(order):
        det = _cell_net("onnxruntime")
        base = det.preprocess

        def preprocess(frame, mask=None):
            x, info = base(frame, mask)
            return np.ascontiguousarray(x[:, order]), info

        det.preprocess = preprocess
        return det

    shifted = _cell_net("onnxruntime")
    net = shifted.forward

    def forward(x):
        y = net(x).copy()
        y[0, 0] += 2.0  # every box 2 px to the right
        return y

    shifted.forward = forward
    return [("rgb order", permuted([2, 1, 0, 3])), ("motion swapped with blue", permuted([3, 1, 2, 0])),
            ("uniform pad fill", _cell_net("onnxruntime", pad_fill=(114, 114, 114, 114))),
            ("boxes shifted by 2 px", shifted)]


@pytest.mark.parametrize("what", ["rgb order", "motion swapped with blue", "uniform pad fill", "boxes shifted by 2 px"])
def test_a_wrong_runtime_fails_the_detection_check(what: str) -> None:
    """However large its error, a wrong runtime cannot excuse its missing detections as borderline: a frame whose raw
    difference exceeds the bound excuses nothing."""
    from pipeline.parity import compare

    det = dict(_wrong_runtimes())[what]
    r = compare(_cell_net(), det, _cell_inputs(), OPS, BOUND)
    assert r["max_abs_diff"] > 1e-3, r
    assert not r["detections_match"], r["nms"]
    assert all(op["borderline"] == 0 for op in r["nms"]) and r["frames_beyond_bound"] == 3, r


def test_a_right_runtime_passes_and_its_borderline_cases_stay_excused() -> None:
    """The same network with a float32-rounding-sized difference: everything matches or is excused."""
    from pipeline.parity import compare

    det = _cell_net("onnxruntime")
    net = det.forward
    det.forward = lambda x: net(x) + np.float32(2e-5)
    r = compare(_cell_net(), det, _cell_inputs(), OPS, BOUND)
    assert r["detections_match"] and r["frames_beyond_bound"] == 0 and r["max_abs_diff"] < 1e-4, r


@pytest.mark.parametrize("what,differs", [("rgb order", ["channel_order"]), ("motion swapped with blue",
                                                                             ["channel_order", "pad_fill"]),
                                          ("uniform pad fill", ["pad_fill"])])
def test_each_runtimes_own_input_path_is_checked(what: str, differs: list) -> None:
    from pipeline.parity import check_input_paths, input_path

    ref, det = _cell_net(), dict(_wrong_runtimes())[what]
    got = input_path(det)
    assert input_path(ref) == {"backend": "torch", "channel_order": ["B", "G", "R", "M"],
                               "pad_fill": [114, 114, 114, 0], "mask_kind": "dual", "imgsz": [64, 64]}
    paths = check_input_paths([input_path(ref), got], 4, (114, 114, 114, 0), "dual")
    assert paths["runtimes"]["torch"]["agrees"] and paths["runtimes"]["onnxruntime"]["differs"] == differs
    assert not paths["agree"]
    rgb = _cell_net(channels=3)
    assert input_path(rgb)["channel_order"] == ["R", "G", "B"] and input_path(rgb)["pad_fill"] == [114, 114, 114]
    other_kind = _cell_net("onnxruntime", mask_kind="long")
    bad = check_input_paths([input_path(ref), input_path(other_kind)], 4, (114, 114, 114, 0), "dual")
    assert bad["runtimes"]["onnxruntime"]["differs"] == ["mask_kind"]


def test_engine_verdict_passes_fp16_rounding_and_fails_a_wrong_engine(tmp_path) -> None:
    """The TensorRT engine's verdict: within ENGINE_BOUND (FP16) it passes; a shifted box fails it."""
    from pipeline.parity import ENGINE_BOUND, engine_verdict

    fp16 = _cell_net("tensorrt")
    net = fp16.forward
    fp16.forward = lambda x: net(x).astype(np.float16).astype(np.float32)
    record = (4, (114, 114, 114, 0), "dual")
    ok = engine_verdict(_cell_net(), fp16, _cell_inputs(), OPS, record, tmp_path / "model.engine", True)
    assert ok["passed"] and ok["input_path"]["agree"] and ok["parity"]["bound"] == ENGINE_BOUND.as_dict()
    assert 0 < ok["parity"]["max_abs_diff_scores"] <= ENGINE_BOUND.scores
    for what, det in _wrong_runtimes():
        det.backend = "tensorrt"
        bad = engine_verdict(_cell_net(), det, _cell_inputs(), OPS, record, tmp_path / "model.engine", True)
        assert not bad["passed"], what


def test_a_wrong_pad_fill_in_the_onnx_record_fails_the_stage(cfg, tmp_path, monkeypatch) -> None:
    """The ONNX detector letterboxes with the fill its own record says: a wrong one written into the file fails."""
    from pipeline import export
    from pipeline.yolo import record

    real = record.write_input_record

    def wrong(target, rec):
        real(target, record.make_record(rec.channels, rec.mask_kind, [114] * rec.channels, rec.imgsz))

    monkeypatch.setattr(record, "write_input_record", wrong)
    c = cfg.copy()
    c.export.out_dir = str(tmp_path / "export")
    with pytest.raises(export.ParityError, match="onnxruntime differs in pad_fill"):
        export.export_variant(c, "dual_mga")
    rec = json.loads((tmp_path / "export" / "dual_mga" / "export.json").read_text())
    paths = rec["parity"]["input_path"]
    assert paths["runtimes"]["onnxruntime"]["pad_fill"] == [114] * 4
    assert paths["expected"]["pad_fill"] == [114, 114, 114, 0]
    assert rec["parity"]["passed"] is False


def test_a_built_engine_gets_a_verdict_that_can_fail_the_stage(cfg, tmp_path, monkeypatch) -> None:
    """Where TensorRT builds an engine, the record says whether it passed, and a wrong engine fails the stage."""
    from pipeline import export
    from pipeline.yolo import exporter, infer

    real_load = infer.load_detector
    shift = {"px": 0.0}

    def fake_engine(pt, out, *a, **k):
        out.write_bytes(b"engine")
        return out

    def load(weights, device="cpu", **k):
        if Path(weights).suffix != ".engine":
            return real_load(weights, device=device, **k)
        det = real_load(Path(weights).with_suffix(".onnx"))
        det.backend = "tensorrt"
        net = det.forward

        def forward(x):
            y = net(x).copy()
            y[0, 0] += shift["px"]
            return y

        det.forward = forward
        return det

    monkeypatch.setattr(export, "tensorrt_status", lambda: (True, ""))
    monkeypatch.setattr(exporter, "export_engine", fake_engine)
    monkeypatch.setattr(infer, "load_detector", load)
    c = cfg.copy()
    c.export.out_dir = str(tmp_path / "export")
    rec = export.export_variant(c, "rgb")
    trt = rec["tensorrt"]
    assert trt["passed"] and trt["input_path"]["agree"] and trt["parity"]["bound"]["match_iou"] == 0.5
    shift["px"] = 2.0
    with pytest.raises(export.ParityError, match="TensorRT engine does not reproduce"):
        export.export_variant(c, "rgb")
    trt = json.loads((tmp_path / "export" / "rgb" / "export.json").read_text())["tensorrt"]
    assert trt["passed"] is False and trt["parity"]["max_abs_diff_boxes_scored"] >= 2.0
