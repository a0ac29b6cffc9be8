"""Parameter and FLOP counts that include the MGA mask path and the real (3 or 4 channel) input.

Ultralytics' own GFLOPs (``get_flops``/``model.info()``) build their dummy from the first conv's in-channels, so an
MGA model is profiled on a 3-channel image (mask treated as zeros, no mask resize). Here the dummy has
``model.yaml["channels"]`` channels and the whole forward is counted with ``torch.utils.flop_counter``.
Convention: GFLOPs = 2 x multiply-accumulates / 1e9, as ultralytics/thop report (FlopCounterMode counts a MAC as 2).
FlopCounterMode counts convolutions and matrix products; element-wise ops (activations, the MGA product, bilinear
resize) are not counted, as in thop's convention for YOLO.
"""
from __future__ import annotations

import logging
from copy import deepcopy
from typing import Any

import torch
from torch import nn
from torch.utils.flop_counter import FlopCounterMode

log = logging.getLogger(__name__)


def count_params(model: nn.Module) -> int:
    """All parameters (trainable or not, e.g. the fixed DFL conv), as ultralytics' summary counts them."""
    return sum(p.numel() for p in model.parameters())


def input_channels(model: nn.Module) -> int:
    """Channels of the network input: ``model.yaml['channels']``, else the first conv's in-channels."""
    yaml = getattr(model, "yaml", None)
    if isinstance(yaml, dict) and "channels" in yaml:
        return int(yaml["channels"])
    first = next(m for m in model.modules() if isinstance(m, nn.Conv2d))
    return int(first.in_channels)


def count_gflops(model: nn.Module, imgsz: int | tuple[int, int] = 640, channels: int | None = None) -> float:
    """GFLOPs of one eval-mode forward on a (1, channels, h, w) input; the model itself is left untouched.

    Args:
        model: any ultralytics model (or nn.Module taking one image tensor).
        imgsz: square size or (h, w).
        channels: input channels (default: :func:`input_channels`).
    """
    h, w = (imgsz, imgsz) if isinstance(imgsz, int) else imgsz
    ch = input_channels(model) if channels is None else int(channels)
    p = next(model.parameters())
    m = deepcopy(model).float().eval()  # a copy: eval() and head caches (anchors, shape) must not leak out
    x = torch.zeros(1, ch, h, w, device=p.device)
    counter = FlopCounterMode(display=False)
    with torch.no_grad(), counter:
        m(x)
    return counter.get_total_flops() / 1e9


def ultralytics_gflops(model: nn.Module, imgsz: int = 640) -> float:
    """Ultralytics' own figure (thop on a dummy with the first layer's in-channels), for cross-checks."""
    from contextlib import nullcontext

    from ultralytics.utils.torch_utils import get_flops

    allow = getattr(model, "colour_only_dummy", None)  # an MGA model reads ultralytics' 3-channel dummy as no mask
    with allow() if allow is not None else nullcontext():
        return float(get_flops(model, imgsz=imgsz))


def complexity(model: nn.Module, imgsz: int = 640) -> dict[str, Any]:
    """``{"params", "gflops", "gflops_ultralytics", "imgsz", "channels"}`` for reports and metrics files."""
    return {
        "params": count_params(model),
        "gflops": count_gflops(model, imgsz),
        "gflops_ultralytics": ultralytics_gflops(model, imgsz),
        "imgsz": imgsz,
        "channels": input_channels(model),
    }
