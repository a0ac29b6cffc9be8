"""pipeline.yolo.record: one input record (channels, mask kind, pad fill, size) in the weights and every export,
read by every loader."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.yolo.record import InputRecord, RecordError, make_record, read_input_record


def test_record_values_round_trip_as_yaml_and_metadata() -> None:
    r = make_record(4, "dual", [114, 114, 114, 114], 64)
    assert r == InputRecord(4, "dual", (114, 114, 114, 114), (64, 64))
    assert read_input_record(r.as_dict(), "m.pt") == r
    assert read_input_record(r.as_metadata(), "m.onnx") == r
    rgb = make_record(3, "dual", None, [320, 256])  # a colour-only model keeps no mask kind
    assert rgb.mask_kind is None and read_input_record(rgb.as_metadata(), "m.onnx", imgsz=(320, 256)) == rgb
    assert read_input_record({}, "old.pt", 4, 640) == InputRecord(4, None, None, (640, 640))  # predates the record
    with pytest.raises(RecordError, match="bad.onnx: unreadable input record"):
        read_input_record({"channels": "4", "pad_fill": "[114, 0]"}, "bad.onnx")


def _pad_band(det, mask_value: int = 255) -> np.ndarray:
    """The motion channel of the letterbox pad band of a wide frame (the model is square)."""
    frame = np.full((32, 64, 3), 50, np.uint8)
    x, _ = det.preprocess(frame, np.full((32, 64), mask_value, np.uint8))
    return np.unique(np.round(x[0, 3, :8] * 255).astype(int))  # top rows: pad


@pytest.mark.parametrize("variant_name,fill", [("dual_mga_uniform_pad", 114), ("dual_mga", 0)])
def test_pad_fill_round_trips_through_weights_and_onnx_and_infer_uses_it(smoke_cfg, tmp_path, variant_name,
                                                                         fill) -> None:
    from omegaconf import OmegaConf

    from pipeline.yolo.exporter import export_untrained
    from pipeline.yolo.infer import load_detector

    variant = OmegaConf.to_container(smoke_cfg.ablation.variants[variant_name])
    onnx_path = export_untrained(variant, 64, tmp_path)
    want = (114, 114, 114, fill)
    for path in (tmp_path / "model.pt", onnx_path):
        det = load_detector(path)
        assert (det.channels, det.mask_kind, det.pad_fill, det.imgsz) == (4, "dual", want, (64, 64)), path
        assert det.describe()["pad_fill"] == list(want)
        assert _pad_band(det).tolist() == [fill], path  # the pad of the motion channel is the model's own fill
