"""MGA module, MGA model, variant builders, complexity counts, checkpoint round trip and ONNX export."""
from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
from copy import deepcopy
from pathlib import Path

import pytest
import torch
import yaml

import pipeline.yolo  # noqa: F401  (offline switches + registration before any ultralytics import)
from pipeline.config import compose_params
from pipeline.yolo import MGA, MotionGuidedDetectionModel, build_model, model_yaml_for, register
from pipeline.yolo.complexity import count_gflops, count_params, input_channels, ultralytics_gflops

REPO = Path(__file__).resolve().parents[2]
PAPER_VARIANTS = yaml.safe_load(compose_params(["experiment=paper"]))["ablation"]["variants"]
RGB = {"arch": "yolov8n", "channels": 3, "fusion": "none"}
MGA_V = {"arch": "yolov8n", "channels": 4, "fusion": "mga"}
CONCAT = {"arch": "yolov8n", "channels": 4, "fusion": "concat"}
S = 64  # small input keeps the forward tests fast on 2 cores


def _mask(b: int = 1, size: int = S) -> torch.Tensor:
    """A binary mask with one moving blob, as the packed PNG gives it after /255.

    Large on purpose: bilinear resizing (no antialias, as in the paper) samples the mask near each cell centre, so
    a blob smaller than a P5 cell (32 px) can vanish from M_down at P5.
    """
    m = torch.zeros(b, 1, size, size)
    m[:, :, size // 8 : 5 * size // 8, size // 4 : 3 * size // 4] = 1.0
    return m


def _out(y) -> torch.Tensor:
    """The inference tensor of a YOLO eval forward (a tuple (y, feats) in 8.4)."""
    return y[0] if isinstance(y, (tuple, list)) else y


@pytest.fixture(scope="module")
def mga_model() -> MotionGuidedDetectionModel:
    torch.manual_seed(0)
    return build_model(MGA_V).eval()


@pytest.fixture(scope="module")
def complexity_640() -> dict[str, tuple[int, float]]:
    """(params, GFLOPs at 640) for rgb, dual_mga, dual_concat, built once."""
    out = {}
    for name, v in (("rgb", RGB), ("dual_mga", MGA_V), ("dual_concat", CONCAT)):
        m = build_model(v, nc=10)
        out[name] = (count_params(m), count_gflops(m, 640))
    return out


# ---------------------------------------------------------------- offline + registration


def test_offline_switches_set() -> None:
    from ultralytics.utils import SETTINGS, USER_CONFIG_DIR

    assert os.environ["YOLO_OFFLINE"] == "1" and os.environ["YOLO_AUTOINSTALL"] == "0"
    assert Path(USER_CONFIG_DIR) == Path(os.environ["YOLO_CONFIG_DIR"]) / "Ultralytics"
    assert not str(USER_CONFIG_DIR).startswith(str(Path.home() / ".config"))
    for font in ("Arial.ttf", "Arial.Unicode.ttf"):  # check_font() finds these and makes no HTTP request
        assert (Path(USER_CONFIG_DIR) / font).stat().st_size > 0
    for key in ("sync", "dvc", "mlflow", "comet", "clearml", "raytune", "tensorboard", "wandb"):
        assert SETTINGS[key] is False, key


def test_register_idempotent() -> None:
    import ultralytics.nn.tasks as tasks

    register()
    register()
    assert tasks.MGA is MGA


# ---------------------------------------------------------------- MGA module


def test_mga_matches_hand_computation() -> None:
    """2x2 blocks of a 4x4 mask -> bilinear (align_corners=False) gives block means; centre-only 3x3 kernels."""
    mga = MGA(c1=2, hidden=2)
    with torch.no_grad():
        mga.conv3.weight.zero_()
        mga.conv3.weight[0, 0, 1, 1] = 1.0  # h0 = m
        mga.conv3.weight[1, 0, 1, 1] = -1.0  # h1 = 0.5 - m
        mga.conv3.bias.copy_(torch.tensor([0.0, 0.5]))
        mga.conv1.weight.copy_(torch.tensor([2.0, -1.0]).view(1, 2, 1, 1))
        mga.conv1.bias.fill_(0.1)
    mask = torch.tensor([[1, 1, 0, 0], [1, 0, 0, 0], [0, 0, 1, 1], [0, 0, 1, 1]], dtype=torch.float32).view(1, 1, 4, 4)
    feat = torch.arange(1, 9, dtype=torch.float32).view(1, 2, 2, 2)
    m_down = [[0.75, 0.0], [0.0, 1.0]]  # means of the 2x2 blocks
    relu = lambda v: max(v, 0.0)  # noqa: E731
    a = [[1 / (1 + math.exp(-(2 * relu(m) - relu(0.5 - m) + 0.1))) for m in row] for row in m_down]
    a_t = torch.tensor(a).view(1, 1, 2, 2)
    mga.mask = mask
    torch.testing.assert_close(mga.attention(mask, feat), a_t)
    torch.testing.assert_close(mga(feat), feat * (1 + a_t))
    assert mga(feat).shape == feat.shape


def test_mga_none_mask_is_zero_mask() -> None:
    torch.manual_seed(1)
    mga = MGA(8, 4)
    feat = torch.randn(2, 8, 5, 7)
    mga.mask = None
    y_none = mga(feat)
    mga.mask = torch.zeros(2, 1, 40, 56)
    torch.testing.assert_close(y_none, mga(feat))


def test_mga_rejects_wrong_channels() -> None:
    with pytest.raises(ValueError, match="channels"):
        MGA(8)(torch.zeros(1, 4, 3, 3))


# ---------------------------------------------------------------- MGA model


def test_mga_model_layout(mga_model: MotionGuidedDetectionModel) -> None:
    assert mga_model.yaml["channels"] == 4
    assert mga_model.model[0].conv.in_channels == 3  # backbone takes colour only
    layers = mga_model.mga_layers()
    assert [m.i for m in layers] == [22, 23, 24] and [m.f for m in layers] == [15, 18, 21]
    assert [m.c1 for m in layers] == [64, 128, 256] and all(m.hidden == 16 for m in layers)
    assert mga_model.model[-1].f == [22, 23, 24]
    assert mga_model.stride.tolist() == [8.0, 16.0, 32.0]
    assert build_model(MGA_V, mga_hidden=4).mga_layers()[0].hidden == 4


def test_identity_init_starts_at_a_small_attention() -> None:
    """init: identity sets MGA's last bias so that A = 0.02 on an all-zero mask, the weights stay random."""
    torch.manual_seed(1)
    m = build_model({**MGA_V, "init": "identity"})
    d = build_model(MGA_V)
    for layer, ref in zip(m.mga_layers(), d.mga_layers()):
        feat = torch.zeros(1, layer.c1, 8, 8)
        assert float(layer.attention(torch.zeros(1, 1, S, S), feat).mean()) == pytest.approx(0.02, abs=1e-6)
        assert layer.conv3.weight.abs().sum() > 0  # not zeroed: the mask path still learns
        assert abs(float(ref.attention(torch.zeros(1, 1, S, S), feat).mean()) - 0.5) < 0.2  # PyTorch's default
    with pytest.raises(ValueError, match="init"):
        build_model({**RGB, "init": "identity"})


def test_mask_changes_output(mga_model: MotionGuidedDetectionModel) -> None:
    model = deepcopy(mga_model)
    torch.manual_seed(2)
    with torch.no_grad():  # weights where A clearly depends on M: A = sigmoid(0.5 * box3x3(M_down) - 1)
        for m in model.mga_layers():
            m.conv3.weight.fill_(0.5)
            m.conv3.bias.zero_()
            m.conv1.weight.fill_(1.0 / m.hidden)
            m.conv1.bias.fill_(-1.0)
    rgb = torch.rand(1, 3, S, S)
    with torch.no_grad():
        y_mask = model(torch.cat([rgb, _mask()], 1))
        y_zero = model(torch.cat([rgb, torch.zeros(1, 1, S, S)], 1))
        with pytest.raises(ValueError, match="3-channel input"):  # a dropped mask channel never passes silently
            model(rgb)
        with model.colour_only_dummy():  # ... except for ultralytics' own 3-channel dummies: a zero mask
            y_rgb = model(rgb)
    # An untrained eval-mode net shrinks activations layer by layer, so the head's output is ~ its biases and
    # moves little in absolute terms; the features Detect receives change by a large relative amount.
    assert not torch.equal(_out(y_mask), _out(y_zero))
    for f_mask, f_zero in zip(y_mask[1]["feats"], y_zero[1]["feats"]):  # per level
        ratio = (f_mask / f_zero)[f_zero != 0]  # (1 + A(M)) / (1 + A(0)): 1 away from the blob, > 1 on it
        assert ratio.min() > 0.999 and ratio.max() > 1.05
    torch.testing.assert_close(_out(y_rgb), _out(y_zero))
    assert all(m.mask is None for m in model.mga_layers())  # nothing kept after a forward


def test_backbone_sees_colour_only(mga_model: MotionGuidedDetectionModel) -> None:
    """Layers 0-21 (backbone + neck) do not depend on the mask; the MGA layers do."""
    outs: dict[int, list[torch.Tensor]] = {}
    hooks = [
        m.register_forward_hook(lambda mod, _i, o: outs.setdefault(mod.i, []).append(o.detach().clone()))
        for m in mga_model.model[:25]
    ]
    torch.manual_seed(3)
    rgb = torch.rand(1, 3, S, S)
    try:
        with torch.no_grad():
            mga_model(torch.cat([rgb, _mask()], 1))
            mga_model(torch.cat([rgb, 1 - _mask()], 1))
    finally:
        for h in hooks:
            h.remove()
    for i in range(22):
        torch.testing.assert_close(outs[i][0], outs[i][1], rtol=0, atol=0, msg=f"layer {i} depends on the mask")
    assert all(not torch.equal(outs[i][0], outs[i][1]) for i in (22, 23, 24))


def test_zero_attention_is_identity() -> None:
    """With A forced to 0 the MGA layers are the identity: the model equals stock YOLOv8n with the same weights."""
    torch.manual_seed(4)
    mga = build_model(MGA_V).eval()
    with torch.no_grad():
        for m in mga.mga_layers():
            m.conv1.weight.zero_()
            m.conv1.bias.fill_(-1e4)  # sigmoid(-1e4) == 0 exactly in float32
    stock = build_model(RGB).eval()
    sd = {
        k.replace("model.25.", "model.22."): v
        for k, v in mga.state_dict().items()
        if not k.startswith(("model.22.", "model.23.", "model.24."))
    }
    stock.load_state_dict(sd, strict=True)
    rgb = torch.rand(2, 3, S, S)
    with torch.no_grad():
        y_mga = _out(mga(torch.cat([rgb, _mask(2)], 1)))
        y_stock = _out(stock(rgb))
    torch.testing.assert_close(y_mga, y_stock, rtol=0, atol=0)


def test_input_channel_errors(mga_model: MotionGuidedDetectionModel) -> None:
    with pytest.raises(ValueError, match=r"expected a \(B, 4, H, W\) input"):
        mga_model(torch.zeros(1, 5, S, S))
    with pytest.raises(ValueError, match="channels: 4"):  # e.g. a packed dataset read with channels 3
        mga_model(torch.zeros(1, 3, S, S))
    with pytest.raises(ValueError, match="channels"):
        MotionGuidedDetectionModel(ch=3, verbose=False)


def test_train_loss_reaches_mga() -> None:
    from ultralytics.cfg import get_cfg

    torch.manual_seed(5)
    model = build_model(MGA_V)
    model.args = get_cfg()  # the trainer attaches the hyperparameters the same way
    model.train()
    img = torch.cat([torch.rand(2, 3, S, S), _mask(2)], 1)
    batch = {
        "img": img,
        "batch_idx": torch.tensor([0.0, 1.0]),
        "cls": torch.tensor([[1.0], [2.0]]),
        "bboxes": torch.tensor([[0.45, 0.35, 0.25, 0.25], [0.3, 0.3, 0.1, 0.1]]),
    }
    loss, _ = model(batch)
    loss.sum().backward()
    assert all(m.conv3.weight.grad is not None and m.conv3.weight.grad.abs().sum() > 0 for m in model.mga_layers())


def test_fuse_keeps_output() -> None:
    torch.manual_seed(6)
    model = build_model(MGA_V).eval()
    x = torch.cat([torch.rand(1, 3, S, S), _mask()], 1)
    with torch.no_grad():
        y = _out(model(x))
        y_fused = _out(model.fuse(verbose=False)(x))
    torch.testing.assert_close(y, y_fused, rtol=1e-4, atol=1e-3)


# ---------------------------------------------------------------- variants


@pytest.mark.parametrize("name", sorted(PAPER_VARIANTS))
def test_every_variant_builds_and_runs(name: str) -> None:
    v = PAPER_VARIANTS[name]
    model = build_model(v, nc=10).eval()
    assert input_channels(model) == v["channels"]
    first_conv = next(m for m in model.modules() if isinstance(m, torch.nn.Conv2d))
    assert first_conv.in_channels == (3 if v["fusion"] == "mga" else v["channels"])
    with torch.no_grad():
        y = _out(model(torch.rand(1, v["channels"], S, S)))
    if v["arch"].startswith("rtdetr"):
        assert y.dim() == 3 and y.shape[0] == 1 and y.shape[-1] in (6, 4 + 10)  # 8.4 decodes to (x1y1x2y2, conf, cls)
    else:
        assert y.shape == (1, 4 + 10, (S // 8) ** 2 + (S // 16) ** 2 + (S // 32) ** 2)
    assert isinstance(model, MotionGuidedDetectionModel) == (v["fusion"] == "mga")
    assert model_yaml_for(v).endswith("yolov8n-mga.yaml" if v["fusion"] == "mga" else f"{v['arch']}.yaml")


@pytest.mark.parametrize(
    "bad",
    [
        {"arch": "yolov8n", "channels": 3, "fusion": "mga"},
        {"arch": "yolov8n", "channels": 4, "fusion": "none"},
        {"arch": "yolov8s", "channels": 4, "fusion": "mga"},
        {"arch": "rtdetr-l", "channels": 4, "fusion": "concat"},
        {"arch": "yolov9z", "channels": 3, "fusion": "none"},
        {"arch": "yolov8n", "channels": 4, "fusion": "late"},
        {"arch": "yolov8n", "fusion": "none"},
    ],
)
def test_bad_variants_raise(bad: dict) -> None:
    with pytest.raises(ValueError):
        build_model(bad)


# ---------------------------------------------------------------- complexity


def test_rgb_complexity(complexity_640: dict) -> None:
    params, gflops = complexity_640["rgb"]
    assert 3.00e6 <= params <= 3.02e6
    assert 8.0 <= gflops <= 8.3
    ref = ultralytics_gflops(build_model(RGB), 640)  # thop; also counts BN/activations, so slightly higher
    assert abs(gflops - ref) / ref < 0.03


def test_mga_overhead_small(complexity_640: dict) -> None:
    (p0, g0), (p1, g1) = complexity_640["rgb"], complexity_640["dual_mga"]
    assert p1 - p0 == 3 * (16 * 9 + 16 + 16 + 1)  # three MGA blocks, hidden 16
    assert 0 < (g1 - g0) / g0 < 0.01
    assert 0 < (p1 - p0) / p0 < 0.01


def test_concat_complexity(complexity_640: dict) -> None:
    (p0, g0), (p1, g1) = complexity_640["rgb"], complexity_640["dual_concat"]
    assert p1 - p0 == 16 * 3 * 3  # one more input channel on the first conv (16 filters at scale n)
    assert 0 < g1 - g0 < 0.1


def test_gflops_counts_the_mask_path(mga_model: MotionGuidedDetectionModel) -> None:
    assert count_gflops(mga_model, 128) == pytest.approx(count_gflops(mga_model, 128, channels=4))
    assert mga_model.model.training is False  # count_gflops works on a copy


# ---------------------------------------------------------------- checkpoint + export


def _save_ckpt(model: torch.nn.Module, path: Path) -> None:
    """An ultralytics-style checkpoint (what the trainer writes as best.pt: the pickled model + train args)."""
    torch.save({"model": model, "ema": None, "train_args": {}, "epoch": -1}, path)


def test_checkpoint_loads_in_fresh_process(tmp_path: Path, mga_model: MotionGuidedDetectionModel) -> None:
    ckpt, xfile, yfile = tmp_path / "best.pt", tmp_path / "x.pt", tmp_path / "y.pt"
    _save_ckpt(mga_model, ckpt)
    x = torch.cat([torch.rand(1, 3, S, S), _mask()], 1)
    torch.save(x, xfile)
    with torch.no_grad():
        expected = _out(mga_model(x))
    # Ultralytics is imported first and must import pipeline.yolo.model while unpickling, as `YOLO("best.pt")` does.
    code = textwrap.dedent(
        f"""
        import torch
        from ultralytics.nn.tasks import load_checkpoint
        model, _ = load_checkpoint({str(ckpt)!r})
        assert type(model).__module__ == "pipeline.yolo.model", type(model)
        assert model.yaml["channels"] == 4
        with torch.no_grad():
            y = model(torch.load({str(xfile)!r}))
        torch.save(y[0] if isinstance(y, (tuple, list)) else y, {str(yfile)!r})
        """
    )
    cfg = tmp_path / "cfg"
    env = {**os.environ, "YOLO_CONFIG_DIR": str(cfg), "MPLCONFIGDIR": str(cfg / "mpl")}
    env.update(YOLO_OFFLINE="1", YOLO_AUTOINSTALL="0")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    torch.testing.assert_close(torch.load(yfile), expected)


def test_onnx_export_has_four_channels(tmp_path: Path, mga_model: MotionGuidedDetectionModel) -> None:
    import numpy as np
    import onnx
    import onnxruntime as ort
    from ultralytics import YOLO

    mga_model = deepcopy(mga_model)
    with torch.no_grad():  # an MGA whose attention clearly depends on the mask (see test_mask_changes_output)
        for m in mga_model.mga_layers():
            m.conv3.weight.fill_(0.5)
            m.conv3.bias.zero_()
            m.conv1.weight.fill_(1.0 / m.hidden)
            m.conv1.bias.fill_(-1.0)
    torch.manual_seed(3)
    ckpt = tmp_path / "best.pt"
    _save_ckpt(mga_model, ckpt)
    f = YOLO(str(ckpt)).export(format="onnx", imgsz=S, simplify=True)
    graph = onnx.load(f).graph
    assert [d.dim_value for d in graph.input[0].type.tensor_type.shape.dim] == [1, 4, S, S]
    x = torch.cat([torch.rand(1, 3, S, S), _mask()], 1)
    sess = ort.InferenceSession(str(f), providers=["CPUExecutionProvider"])
    y_onnx = sess.run(None, {sess.get_inputs()[0].name: x.numpy()})[0]
    with torch.no_grad():
        y_torch = _out(mga_model(x)).numpy()
    np.testing.assert_allclose(y_onnx, y_torch, rtol=1e-3, atol=1e-3)
    x0 = x.clone()
    x0[:, 3] = 0
    y_onnx0 = sess.run(None, {sess.get_inputs()[0].name: x0.numpy()})[0]
    assert not np.allclose(y_onnx0, y_onnx)  # the exported graph really uses the mask channel
