"""The validator wrapper of the evaluate stage: ultralytics' own validator, channel-aware, keeping its predictions.

:func:`validate` runs the variant's validator (:class:`pipeline.yolo.trainer.MotionValidator`, or ultralytics'
RT-DETR validator for that peer) once over a split and returns its metrics, its PR curve and every image's final
predictions (after NMS, in the pixels of the image as stored), so that other scorers can score exactly the same
detections.
"""
from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pipeline.config import DataError
from pipeline.contracts import read_yolo_labels
from pipeline.scoring import ImageBoxes


def _finite(x: Any) -> float:
    x = float(x)
    if not math.isfinite(x):
        raise DataError(f"non-finite metric value {x}")
    return x



@dataclass
class Validation:
    """What one validator pass produced."""

    map50: float
    map50_95: float
    precision: float
    recall: float
    px: np.ndarray
    prec_values: np.ndarray
    speed: dict[str, float]
    predictions: list[ImageBoxes]  # per image, packed-image pixels
    im_files: list[str]
    nc: int


def _unletterbox(validator: Any, predn: dict, pbatch: dict) -> np.ndarray:
    """Predicted boxes from the letterboxed input back to the original image, *without* the clipping of
    ``scale_boxes``: the validator matches unclipped boxes against unclipped labels, so the cross-check must too
    (a box that sticks out of the frame would otherwise score differently in the two scorers)."""
    boxes = predn["bboxes"].detach().cpu().double().numpy().copy()
    ratio_pad = pbatch.get("ratio_pad")
    if ratio_pad is None:  # no letterbox record: ultralytics' own (clipping) rescale
        return validator.scale_preds(predn, pbatch)["bboxes"].detach().cpu().numpy()
    gain, (padw, padh) = float(ratio_pad[0][0]), ratio_pad[1]
    boxes[:, [0, 2]] -= float(padw)
    boxes[:, [1, 3]] -= float(padh)
    return boxes / gain


def _collecting(base: type) -> type:
    """Subclass of the validator class ``base`` that also keeps each image's final predictions."""

    class CollectingValidator(base):  # type: ignore[misc, valid-type]
        """``base`` plus ``self.collected``: the predictions it scored, scaled to the original (packed) image."""

        def init_metrics(self, model: Any) -> None:  # noqa: D401
            super().init_metrics(model)
            self.collected: list[ImageBoxes] = []

        def update_metrics(self, preds: list[dict], batch: dict) -> None:
            super().update_metrics(preds, batch)
            for si, pred in enumerate(preds):
                pbatch = self._prepare_batch(si, batch)
                predn = self._prepare_pred(pred)
                h, w = (int(x) for x in pbatch["ori_shape"])
                self.collected.append(ImageBoxes(
                    Path(pbatch["im_file"]).stem, h, w, _unletterbox(self, predn, pbatch),
                    predn["cls"].detach().cpu().numpy().astype(int), predn["conf"].detach().cpu().numpy()))

    CollectingValidator.__name__ = f"Collecting{base.__name__}"
    return CollectingValidator


def load_model(weights: Path, arch: str) -> Any:
    """The ultralytics model wrapper of ``weights`` (RT-DETR checkpoints get the RT-DETR wrapper)."""
    import pipeline.yolo  # noqa: F401  (offline switches + MGA registration before the checkpoint unpickles)
    from ultralytics import RTDETR, YOLO

    return RTDETR(str(weights)) if str(arch).startswith("rtdetr") else YOLO(str(weights))


def validator_class(arch: str) -> type:
    """The validator that scores a variant: the project's channel-aware MotionValidator, or ultralytics'
    RT-DETR validator for the RT-DETR peer (3 channels only, where channel-aware and stock padding agree)."""
    if str(arch).startswith("rtdetr"):
        from ultralytics.models.rtdetr.val import RTDETRValidator

        return RTDETRValidator
    from pipeline.yolo.trainer import MotionValidator

    return MotionValidator


def validate(
    model: Any, data_yaml: Path, arch: str, imgsz: int, batch: int, conf: float, iou: float, max_det: int,
    device: str,
) -> Validation:
    """One pass of the variant's validator over the val split of ``data_yaml``; keeps the predictions."""
    cls = _collecting(validator_class(arch))
    args = {**model.overrides, "rect": True, "data": str(data_yaml), "imgsz": int(imgsz), "batch": int(batch),
            "conf": float(conf), "iou": float(iou), "max_det": int(max_det), "split": "val", "plots": False,
            "save_json": False, "save_txt": False, "device": str(device), "verbose": False, "mode": "val"}
    with tempfile.TemporaryDirectory(prefix="evaluate-") as tmp:
        validator = cls(save_dir=Path(tmp), args=args, _callbacks=model.callbacks)
        validator(model=model.model)
    box = validator.metrics.box
    return Validation(
        map50=_finite(box.map50), map50_95=_finite(box.map), precision=_finite(box.mp), recall=_finite(box.mr),
        px=np.asarray(box.px), prec_values=np.asarray(box.prec_values),
        speed={k: round(float(v), 3) for k, v in validator.speed.items()},
        predictions=list(validator.collected), im_files=list(validator.dataloader.dataset.im_files),
        nc=len(validator.names),
    )


def ground_truth(predictions: Sequence[ImageBoxes], im_files: Sequence[str]) -> list[ImageBoxes]:
    """Ground truth of the validated images, read afresh from the label files (ultralytics' images->labels
    rule), in the pixels of each image as the validator loaded it."""
    import pipeline.yolo  # noqa: F401  (offline switches first)
    from ultralytics.data.utils import img2label_paths

    label_of = {Path(f).stem: Path(lb) for f, lb in zip(im_files, img2label_paths(list(im_files)))}
    out = []
    for p in predictions:
        boxes, cls = read_yolo_labels(label_of[p.name], p.width, p.height)
        out.append(ImageBoxes(p.name, p.height, p.width, boxes, cls))
    return out


