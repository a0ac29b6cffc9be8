"""A synthetic sequence with camera motion and its ground truth, an oracle detector that returns the ground-truth
boxes (so that a tracking test measures the tracker and its motion compensation, not an untrained network)."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from pipeline.contracts import CLASS_NAMES

SMOKE_SYNTH = {"width": 320, "height": 192, "frames": 24, "targets": [4, 6], "clutter": [4, 6],
               "target_size": [10, 30], "speed": [0.5, 4.0], "jpeg_quality": 90, "noise_sigma": 2.0, "flicker": 0.04,
               "jitter_px": 2.0}


def synthetic_sequence(seed: int = 0, frames: int = 24):
    from pipeline.scene import synthesize_sequence

    return synthesize_sequence({**SMOKE_SYNTH, "frames": frames}, seed)


def write_frames(seq, folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for t in seq.frame_numbers:
        cv2.imwrite(str(folder / f"{t:07d}.jpg"), seq.image(t), [cv2.IMWRITE_JPEG_QUALITY, 95])
    return folder


def gt_boxes(seq) -> dict[int, list[tuple[int, int, float, float, float, float]]]:
    """{frame: [(target_id, cls, x1, y1, x2, y2)]} of the labelled rows (categories 1..10)."""
    out: dict[int, list] = {t: [] for t in seq.frame_numbers}
    for r in seq.rows:
        fr, tid, left, top, w, h, _score, cat = r[:8]
        if 1 <= cat <= 10:
            out[fr].append((tid, cat - 1, float(left), float(top), float(left + w), float(top + h)))
    return out


class OracleDetector:
    """Returns each frame's ground-truth boxes (in order of the calls) with a fixed score and +-``jitter`` px noise."""

    backend, channels, mask_kind, device = "oracle", 3, None, "cpu"
    imgsz = (64, 64)

    def __init__(self, boxes: dict[int, list], jitter: float = 1.0, seed: int = 0) -> None:
        self.frames = [boxes[k] for k in sorted(boxes)]
        self.i = 0
        self.rng = np.random.default_rng(seed)
        self.jitter = jitter
        self.names = dict(enumerate(CLASS_NAMES))
        self.settings: dict = {}
        self.last_timings: dict = {}
        self.weights = Path("oracle")

    def reset(self, boxes: dict[int, list]) -> None:
        self.frames, self.i = [boxes[k] for k in sorted(boxes)], 0

    def detect(self, frame, mask=None, conf=0.25, iou=0.7, max_det=300):
        from pipeline.yolo.infer import Detections

        rows = self.frames[self.i]
        self.i += 1
        self.last_timings = {"preprocess_ms": 0.0, "detector_ms": 0.0, "postprocess_ms": 0.0}
        if not rows:
            return Detections.empty()
        b = np.array([r[2:] for r in rows], np.float32)
        b += self.rng.uniform(-self.jitter, self.jitter, b.shape).astype(np.float32)
        return Detections(b, np.full(len(rows), 0.9, np.float32), np.array([r[1] for r in rows], np.int64))


def iou(a, b) -> float:
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    return inter / ((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter + 1e-9)


def read_rows(path: Path) -> list[list[float]]:
    return [[float(x) for x in line.split(",")] for line in path.read_text().splitlines() if line.strip()]
