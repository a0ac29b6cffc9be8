"""The paper's own numbers (Section IV, Tables I-III and the edge latency paragraph), as data.

The report stage prints these beside ours, so every table shows what the paper measured (VisDrone-VID val,
640 x 640, 300 epochs from scratch, training on an RTX 4090, speed on a Jetson Orin Nano with TensorRT FP16)
next to what this run measured. Accuracy values are percentages as printed in the paper; keys of the row
dictionaries are our ablation variant names (``conf/ablation/*.yaml``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

SETUP_LINE = (
    "VisDrone-VID val, imgsz 640, 300 epochs from scratch, batch 8; trained on an NVIDIA RTX 4090, "
    "FPS/latency on an NVIDIA Jetson Orin Nano (TensorRT FP16)"
)
"""One-line description of the paper's protocol, used in every table header."""


@dataclass(frozen=True)
class Table1Row:
    """Table I: comparison with representative detectors at 640 x 640."""

    label: str
    params_m: float  # millions of parameters
    gflops: float
    map50: float  # %
    map50_95: float  # %
    fps: float  # Jetson Orin Nano, TensorRT FP16


@dataclass(frozen=True)
class Table2Row:
    """Table II: ablation of the components (short / long interval, fusion)."""

    label: str
    short: bool
    long: bool
    fusion: str  # "none" | "mga" | "concat"
    map50: float  # %
    map50_95: float  # %


@dataclass(frozen=True)
class Table3Row:
    """Table III: channel-aware padding; P and R at the max-F1 confidence."""

    label: str
    precision: float  # %
    recall: float  # %
    map50: float  # %
    map50_95: float  # %


TABLE1: dict[str, Table1Row] = {
    "rtdetr_l": Table1Row("RT-DETR-L", 32.0, 103.5, 30.3, 15.5, 33.5),
    "yolov8s": Table1Row("YOLOv8s", 11.1, 28.5, 28.5, 13.6, 43.7),
    "yolo11n": Table1Row("YOLO11n", 2.58, 6.3, 26.0, 12.2, 68.5),
    "rgb": Table1Row("YOLOv8n (Baseline)", 3.01, 8.1, 23.3, 10.4, 79.6),
    "dual_mga": Table1Row("Ours", 3.01, 8.1, 27.4, 12.1, 72.1),
}
"""Table I rows in the paper's order, keyed by our variant names."""

TABLE2: dict[str, Table2Row] = {
    "rgb": Table2Row("Baseline (YOLOv8n, RGB)", False, False, "none", 23.3, 10.4),
    "short_mga": Table2Row("Short-term + MGA", True, False, "mga", 24.4, 11.3),
    "long_mga": Table2Row("Long-term + MGA", False, True, "mga", 22.4, 9.5),
    "dual_concat": Table2Row("Dual-interval, Concat", True, True, "concat", 22.7, 9.8),
    "dual_mga": Table2Row("Dual-interval + MGA (ours)", True, True, "mga", 27.4, 12.1),
}
"""Table II rows in the paper's order, keyed by our variant names."""

TABLE3: dict[str, Table3Row] = {
    "dual_mga_uniform_pad": Table3Row("Ours w/o Mixed Pad", 36.2, 28.6, 24.6, 11.0),
    "dual_mga": Table3Row("Ours", 36.6, 33.2, 27.4, 12.1),
}
"""Table III rows in the paper's order, keyed by our variant names."""


@dataclass(frozen=True)
class LatencyRow:
    """One line of the edge latency paragraph (Sec. IV-D)."""

    label: str
    key: str  # the field of a latency JSON it is compared with
    ms: float
    fps: Optional[float] = None


LATENCY: tuple[LatencyRow, ...] = (
    LatencyRow("End to end (front end + detector)", "end_to_end_ms", 26.15, 38.2),
    LatencyRow("Detector (paper: MGA-YOLOv8n, TensorRT FP16)", "detector_ms", 13.87),
    LatencyRow("Front end, ORB homography cascade (paper: ARM CPU)", "frontend_orb_ms", 12.28),
    LatencyRow("Front end, offline SIFT independent matching", "frontend_sift_ms", 135.27),
)
"""Edge latency paragraph: Jetson Orin Nano."""

LATENCY_HARDWARE = "NVIDIA Jetson Orin Nano (detector: TensorRT FP16; front end: ARM CPU)"
"""Where the paper measured the latency numbers."""
