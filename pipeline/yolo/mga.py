"""Motion-Guided Attention (paper Sec. III-D).

Given a feature map F (B, C, H', W') and the binary motion mask M (B, 1, H, W), scaled to 0..1:

    M_down = bilinear(M, (H', W'))                         (align_corners=False)
    A      = sigmoid(Conv1x1(ReLU(Conv3x3(M_down))))        (1 -> hidden -> 1 channels, biases on)
    F_out  = F * (1 + A)

ultralytics' ``parse_model`` cannot route the raw network input to a later layer, so the mask is not a forward
argument: the parent model (:class:`pipeline.yolo.model.MotionGuidedDetectionModel`) puts it in :attr:`MGA.mask`
for the duration of one forward and clears it afterwards.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class MGA(nn.Module):
    """Motion-guided residual spatial attention: ``F * (1 + A(M))``; channel count unchanged.

    Args:
        c1: channels of the feature map it modulates (checked at forward; parse_model passes args verbatim).
        hidden: output channels of the 3x3 conv on the mask.
    """

    def __init__(self, c1: int, hidden: int = 16) -> None:
        super().__init__()
        self.c1 = int(c1)
        self.hidden = int(hidden)
        self.conv3 = nn.Conv2d(1, self.hidden, kernel_size=3, stride=1, padding=1, bias=True)
        self.act = nn.ReLU()
        self.conv1 = nn.Conv2d(self.hidden, 1, kernel_size=1, bias=True)
        # Set by the parent model per forward; None means "no mask" and is treated as all zeros (e.g. the
        # 3-channel stride probe in DetectionModel.__init__ and ultralytics' 3-channel FLOPs dummy).
        self.mask: torch.Tensor | None = None

    def attention(self, mask: torch.Tensor | None, feat: torch.Tensor) -> torch.Tensor:
        """The attention map A (B, 1, H', W') for ``feat``'s spatial size; ``mask`` None -> zero mask."""
        if mask is None:
            m = feat.new_zeros(feat.shape[0], 1, *feat.shape[-2:])
        else:
            if not torch.jit.is_tracing() and (mask.dim() != 4 or mask.shape[1] != 1):  # shapes are fixed in a trace
                raise ValueError(f"MGA mask must be (B, 1, H, W), got {tuple(mask.shape)}")
            m = F.interpolate(mask.to(feat.dtype), size=feat.shape[-2:], mode="bilinear", align_corners=False)
        return torch.sigmoid(self.conv1(self.act(self.conv3(m))))

    @torch.no_grad()
    def identity_init(self, a0: float = 0.02) -> None:
        """Set the last bias so that ``A = a0`` on an all-zero mask (the paper's "A ~ 0 in static regions" as the
        starting point; PyTorch's default init gives A ~ 0.5 everywhere, a mask-blind 1.5x gain). The weights stay
        random, so the mask path still gets gradients."""
        r = torch.relu(self.conv3.bias)  # the 3x3 conv's output on a zero mask
        self.conv1.bias.fill_(float(torch.logit(torch.tensor(a0))) - float((self.conv1.weight.flatten() * r).sum()))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Modulate ``x`` with the mask currently in :attr:`mask`."""
        if not torch.jit.is_tracing() and x.shape[1] != self.c1:
            raise ValueError(f"MGA built for {self.c1} channels got a {x.shape[1]}-channel feature map")
        return x * (1 + self.attention(self.mask, x))

    def extra_repr(self) -> str:
        return f"c1={self.c1}, hidden={self.hidden}"
