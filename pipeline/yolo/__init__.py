"""Everything that touches ultralytics: offline switches, the MGA module and model, complexity counts.

Importing this package sets the offline switches before ultralytics is imported (:func:`ensure_offline`) and
registers the MGA layer with ultralytics' yaml parser (:func:`register`).
"""
from __future__ import annotations

from pipeline.yolo.offline import ensure_offline

ensure_offline()  # must precede every ultralytics import below

from pipeline.yolo.mga import MGA  # noqa: E402
from pipeline.yolo.model import (  # noqa: E402
    MGA_YAML,
    MotionGuidedDetectionModel,
    build_model,
    model_yaml_for,
    register,
)

register()

__all__ = [
    "MGA",
    "MGA_YAML",
    "MotionGuidedDetectionModel",
    "build_model",
    "ensure_offline",
    "model_yaml_for",
    "register",
]
