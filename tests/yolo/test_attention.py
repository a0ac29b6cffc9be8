"""MGA attention statistics on a hand-made model whose A is known in closed form."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import pipeline.yolo  # noqa: F401
from pipeline.contracts import MOVING, STATIC
from pipeline.yolo import build_model
from pipeline.yolo.attention import attention_stats

S = 64


def _model(w: float, b: float):
    """A = sigmoid(w * M_down + b) exactly: 3x3 conv = identity kernel on the mask, ReLU passes it, 1x1 = w, b."""
    torch.manual_seed(0)
    m = build_model({"arch": "yolov8n", "channels": 4, "fusion": "mga"}).eval()
    with torch.no_grad():
        for layer in m.mga_layers():
            layer.conv3.weight.zero_()
            layer.conv3.weight[0, 0, 1, 1] = 1.0
            layer.conv3.bias.zero_()
            layer.conv1.weight.zero_()
            layer.conv1.weight[0, 0, 0, 0] = w
            layer.conv1.bias.fill_(b)
    return m


def test_attention_inside_moving_static_and_background():
    sig = lambda x: 1 / (1 + math.exp(-x))  # noqa: E731
    model = _model(4.0, -2.0)
    bgr = np.full((S, S, 3), 100, np.uint8)
    mask = np.zeros((S, S), np.uint8)
    mask[:32, :32] = 255  # the moving car's quarter of the image is masked
    boxes = np.array([[0, 0, 32, 32], [32, 32, 64, 64]], float)  # a moving box on the mask, a static box off it
    stats = attention_stats(model, [(bgr, mask, boxes, [MOVING, STATIC])], S)
    p3 = stats["P3"]
    # P3 cells inside the masked quarter read M_down = 1 except at the bilinear edge
    assert p3["moving"] > sig(2.0) - 0.05 and p3["static"] == pytest.approx(sig(-2.0), abs=1e-5)
    assert p3["mask_off"] == pytest.approx(sig(-2.0), abs=1e-5) and p3["mask_on"] > sig(0.0)
    assert set(stats) == {"P3", "P4", "P5"}
    # background: cells in no box (the two other quarters) all read a zero mask here
    assert p3["background"] == pytest.approx(sig(-2.0), abs=1e-5)
    # a mask-blind model (w = 0) has the same A everywhere
    flat = attention_stats(_model(0.0, 0.5), [(bgr, mask, boxes, [MOVING, STATIC])], S)["P4"]
    assert {round(v, 4) for v in flat.values()} == {round(sig(0.5), 4)}
    assert all(not hasattr(layer, "__dict__") or "attention" not in layer.__dict__ for layer in model.mga_layers())
