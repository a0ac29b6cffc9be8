"""What MGA's attention does on real inputs: the mean of A per pyramid level inside moving boxes, inside static
boxes and on the background, and where the resized mask is set against where it is not.

The paper says "in static regions where A ~ 0, the original features are preserved ... in dynamic regions where
A > 0, the features are selectively enhanced". Whether a trained model's A follows the mask at all is measured here,
on the val images as the detector sees them (the channel-aware letterbox of :mod:`pipeline.yolo.infer`).

Statistic of one level with stride s on the letterboxed ``imgsz`` canvas: a feature cell belongs to a box when the
cell's centre lies inside the box (a box too small to hold a centre takes the cell holding its own centre);
background = cells whose centre is inside the image (not the padding) and inside no ground-truth box; mask on / off =
cells where the bilinearly resized mask (what MGA itself reads) is > 0.5 / == 0. Means over every such cell of every
image.
"""
from __future__ import annotations

from typing import Any, Iterable, Sequence

import numpy as np
import torch

from pipeline.contracts import MOVING, STATIC
from pipeline.yolo.infer import letterbox
from pipeline.yolo.mga import MGA

LEVELS = ("P3", "P4", "P5")


def attention_stats(model: torch.nn.Module, images: Iterable[tuple[np.ndarray, np.ndarray, np.ndarray, Sequence[int]]],
                    imgsz: int) -> dict[str, dict[str, float | None]]:
    """``{level: {"moving", "static", "background", "mask_on", "mask_off"}}`` (a key is left out where no cell
    qualifies).

    Args:
        model: an MGA model (its MGA layers are found in order P3, P4, P5).
        images: ``(bgr, mask, boxes_xyxy, states)`` per image in its own pixels (packed val images), states
            MOVING / STATIC / UNKNOWN per box.
        imgsz: the square model input size.
    """
    layers = [m for m in model.modules() if isinstance(m, MGA)]
    if len(layers) != len(LEVELS):
        raise ValueError(f"expected {len(LEVELS)} MGA layers, found {len(layers)}")
    seen: list[tuple[torch.Tensor, torch.Tensor]] = []

    def keep(layer: MGA):
        def attention(mask: torch.Tensor | None, feat: torch.Tensor) -> torch.Tensor:
            a = MGA.attention(layer, mask, feat)
            m = torch.nn.functional.interpolate(mask.to(feat.dtype), size=feat.shape[-2:], mode="bilinear",
                                                align_corners=False) if mask is not None else torch.zeros_like(a)
            seen.append((a.detach(), m.detach()))
            return a
        return attention

    sums = {lv: {k: [0.0, 0] for k in ("moving", "static", "background", "mask_on", "mask_off")} for lv in LEVELS}
    p = next(model.parameters())
    for layer in layers:
        layer.attention = keep(layer)  # instance attribute: this model only, removed below
    try:
        with torch.no_grad():
            for bgr, mask, boxes, states in images:
                canvas, info = letterbox(np.dstack([bgr, mask]), (imgsz, imgsz))
                x = torch.from_numpy(np.ascontiguousarray(canvas.transpose(2, 0, 1))[None]).to(p.device).float() / 255
                seen.clear()
                model(x)
                b = np.asarray(boxes, np.float64).reshape(-1, 4) * info.gain
                b[:, [0, 2]] += info.pad[0]
                b[:, [1, 3]] += info.pad[1]
                h0, w0 = info.shape
                content = np.array([info.pad[0], info.pad[1], info.pad[0] + w0 * info.gain, info.pad[1] + h0 * info.gain])
                for lv, (a, m) in zip(LEVELS, seen):
                    a, m = a[0, 0].cpu().numpy(), m[0, 0].cpu().numpy()
                    s = imgsz / a.shape[1]
                    cy, cx = (np.mgrid[0:a.shape[0], 0:a.shape[1]] + 0.5) * s
                    in_img = (cx >= content[0]) & (cx < content[2]) & (cy >= content[1]) & (cy < content[3])
                    any_box = np.zeros(a.shape, bool)
                    for box, st in zip(b, states):
                        cells = (cx >= box[0]) & (cx < box[2]) & (cy >= box[1]) & (cy < box[3])
                        if not cells.any():
                            i = min(int((box[1] + box[3]) / 2 / s), a.shape[0] - 1)
                            j = min(int((box[0] + box[2]) / 2 / s), a.shape[1] - 1)
                            cells[max(i, 0), max(j, 0)] = True
                        any_box |= cells
                        key = "moving" if st == MOVING else "static" if st == STATIC else None
                        if key:
                            sums[lv][key][0] += float(a[cells].sum())
                            sums[lv][key][1] += int(cells.sum())
                    for key, sel in (("background", in_img & ~any_box), ("mask_on", in_img & (m > 0.5)),
                                     ("mask_off", in_img & (m == 0))):
                        sums[lv][key][0] += float(a[sel].sum())
                        sums[lv][key][1] += int(sel.sum())
    finally:
        for layer in layers:
            del layer.attention  # back to the class's method
    # a statistic without a single qualifying cell (e.g. no P5 cell where a small mask stays > 0.5) is left out
    return {lv: {k: round(v[0] / v[1], 5) for k, v in d.items() if v[1]} for lv, d in sums.items()}


def packed_inputs(files: Sequence[Any], gts: Sequence[Any], states: Sequence[np.ndarray]):
    """``(bgr, mask, boxes, states)`` per packed val image (4-channel PNGs), for :func:`attention_stats`."""
    import cv2

    by_name = {g.name: (g, s) for g, s in zip(gts, states)}
    for f in files:
        img = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
        if img is None or img.ndim != 3 or img.shape[2] != 4 or f.stem not in by_name:
            continue
        g, s = by_name[f.stem]
        yield np.ascontiguousarray(img[:, :, :3]), np.ascontiguousarray(img[:, :, 3]), g.boxes, list(s)
