"""Boxes and labels drawn with ultralytics' ``Annotator``: the line width and the label size scale with the frame
(about 0.3 % of its mean side, at least 2 px), so a box stays readable on a 2.7K frame as on a 640 px one."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from pipeline.yolo.offline import ensure_offline

ensure_offline()

from ultralytics.utils.plotting import Annotator, colors  # noqa: E402


def annotate(frame: np.ndarray, boxes: np.ndarray, classes: Sequence[int], scores: Sequence[float],
             names: dict[int, str], track_ids: Sequence[int] | None = None) -> np.ndarray:
    """A copy of the BGR ``frame`` with each ``xyxy`` box and its label (``name score``, or ``#id name score`` for a
    track). Colours follow the class, or the track id when tracking (as ``yolo track`` draws them)."""
    ann = Annotator(np.ascontiguousarray(frame.copy()), line_width=None, pil=False)
    ids = [None] * len(boxes) if track_ids is None else list(track_ids)
    for box, c, s, tid in zip(np.asarray(boxes, np.float32).reshape(-1, 4), classes, scores, ids):
        label = f"{names.get(int(c), str(int(c)))} {float(s):.2f}"
        if tid is not None:
            label = f"#{int(tid)} {label}"
        ann.box_label(box.tolist(), label, color=colors(int(tid if tid is not None else c), True))
    return ann.result()
