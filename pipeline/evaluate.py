"""Stage `evaluate@<variant>`: score a trained variant on the val split, cross-check with faster-coco-eval.

    python -m pipeline.evaluate --variant dual_mga [evaluate.max_det=500 ...]

Reads ``<train.out_dir>/<variant>/weights/best.pt`` and ``<train.out_dir>/<variant>/data.yaml`` (the run's
dataset yaml: channels and ``pad_fill``) and writes

- ``<evaluate.metrics_dir>/<variant>.json``: the metrics (schema: :data:`METRIC_KEYS` and :func:`run`);
- ``<evaluate.metrics_dir>/<variant>_pr.json``: ``{"pr": [{"recall": r, "precision": p}, ...]}`` the class-mean
  PR curve at IoU 0.5 (101 recall points), for ``dvc plots``.

Protocols
- Primary numbers (``map50``, ``map50_95``, ``precision``, ``recall``): ultralytics' validator (the project's
  channel-aware dataset, i.e. the letterbox fills 114 in the colour channels and 0 in the motion channel),
  ``rect`` batches at the training image size, ``conf``/``iou``/``max_det`` from ``evaluate``. AP is its
  101-point interpolated AP (trapezoid over the interpolated envelope); P and R are taken at the one confidence
  that maximises the class-mean F1 at IoU 0.5 (paper Table III).
- Cross-check (``coco_map50``, ``coco_map50_95``): the *same* predictions (the validator's, after NMS, scaled
  to the packed image) scored by faster-coco-eval's COCO API (``iouType='bbox'``, ``maxDets`` raised to
  ``max_det``, area range "all") against ground truth read afresh from the label files. COCO's AP is the
  101-point step interpolation with its own greedy matching, so both scorers agree to a fraction of a point on
  the same inputs (ultralytics' trapezoid tops out at 0.995 for perfect predictions, COCO's at 1.0: a known
  half-point offset); ``crosscheck_ok`` records whether both mAPs agree within ``evaluate.crosscheck_tol``, and a
  disagreement is logged as an error (the metrics file is still written, so the report shows it).
- Ignored regions (VisDrone category 0): ultralytics has no notion of them, so in both numbers above a
  detection inside an ignored region is a false positive and nothing is ignored (the same protocol on both
  sides, which is what the agreement check needs). ``coco_map50_ignore``/``coco_map50_95_ignore`` apply the
  VisDrone toolkit's rule on top: ground-truth boxes and detections with more than ``evaluate.ignore_overlap``
  of their area inside the union of the frame's ignored regions (``ignored.json``, scaled to the packed image)
  are removed before the COCO scoring.
- Online masks (``dual_mga`` only, when ``evaluate.online_masks``): the val sequences are replayed in frame
  order through the online ORB cascade (:class:`pipeline.motion.cascade.OnlineMotionFrontEnd`); each val frame
  is packed again with the online dual mask by pack's own :func:`pipeline.pack.pack_arrays` (so the colour
  channels equal the offline packed ones byte for byte) and the same validator scores the result
  (``map50_online_masks``, ``map50_95_online_masks``; ``online_mask_iou`` = mean IoU of online vs offline
  dual masks).
"""
from __future__ import annotations

import argparse
import csv
import json
import logging
import math
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from pipeline.config import DataError, run_stage, variant as get_variant
from pipeline.env import cpu_model
from pipeline.io import atomic_write_json

log = logging.getLogger("pipeline.evaluate")

METRIC_KEYS: tuple[str, ...] = (
    "variant", "map50", "map50_95", "precision", "recall", "f1",
    "coco_map50", "coco_map50_95", "coco_map50_ignore", "coco_map50_95_ignore", "crosscheck_diff", "crosscheck_ok",
    "map50_online_masks", "map50_95_online_masks", "online_mask_iou",
    "params", "gflops", "gflops_imgsz", "dataset", "profile", "epochs", "imgsz", "hardware",
)
"""Keys every metrics JSON has (online-mask fields are ``null`` where not measured)."""

PR_POINTS = 101  # recall grid of the PR file (0, 0.01, ..., 1)
TABLE1_IMGSZ = 640  # Table I reports complexity at 640 x 640


# --------------------------------------------------------------------------------------------- boxes and GT
@dataclass
class ImageBoxes:
    """Boxes of one image in its pixel coordinates (``xyxy``); ``conf`` is ``None`` for ground truth."""

    name: str  # file stem, ``<seq>_<frame:07d>`` for packed images
    height: int
    width: int
    boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    cls: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    conf: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.boxes = np.asarray(self.boxes, dtype=np.float64).reshape(-1, 4)
        self.cls = np.asarray(self.cls, dtype=np.int64).reshape(-1)
        if self.conf is not None:
            self.conf = np.asarray(self.conf, dtype=np.float64).reshape(-1)
        if len(self.cls) != len(self.boxes) or (self.conf is not None and len(self.conf) != len(self.boxes)):
            raise ValueError(f"{self.name}: {len(self.boxes)} boxes, {len(self.cls)} classes, "
                             f"{None if self.conf is None else len(self.conf)} scores")


def read_yolo_labels(path: str | Path, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """YOLO label file (``cls xc yc w h`` normalised) -> (``xyxy`` pixel boxes, classes). A missing file is empty."""
    path = Path(path)
    if not path.is_file():
        return np.zeros((0, 4)), np.zeros(0, int)
    rows = []
    for i, line in enumerate(path.read_text().splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) != 5:
            raise DataError(f"{path}:{i}: expected 'cls xc yc w h', got {line!r}")
        rows.append([float(x) for x in parts])
    if not rows:
        return np.zeros((0, 4)), np.zeros(0, int)
    a = np.asarray(rows)
    xc, yc, w, h = a[:, 1] * width, a[:, 2] * height, a[:, 3] * width, a[:, 4] * height
    boxes = np.stack([xc - w / 2, yc - h / 2, xc + w / 2, yc + h / 2], 1)
    return boxes, a[:, 0].astype(int)  # not clipped: the validator scores unclipped labels too (ingest clips)


def parse_packed_name(stem: str) -> tuple[str, int]:
    """``<seq>_<frame:07d>`` -> (seq, frame). VisDrone sequence names contain underscores: split at the last one."""
    seq, _, frame = stem.rpartition("_")
    if not seq or not frame.isdigit():
        raise DataError(f"{stem}: not a packed image name <seq>_<frame:07d>")
    return seq, int(frame)


# --------------------------------------------------------------------------------------------- COCO scoring
def coco_scores(gts: Sequence[ImageBoxes], dets: Sequence[ImageBoxes], nc: int, max_det: int) -> dict[str, float]:
    """mAP50 and mAP50-95 (fractions) of ``dets`` against ``gts`` with faster-coco-eval's COCO API.

    Images are matched by ``name``; every image of ``gts`` is evaluated (an image missing from ``dets`` has no
    detections). Classes are 0..nc-1 (COCO category ids 1..nc); classes without ground truth are left out of
    the mean, as ultralytics does. ``maxDets`` is ``[1, 10, max_det]`` so dense frames are not cut at 100.
    """
    from faster_coco_eval import COCO, COCOeval_faster

    ids = {g.name: i + 1 for i, g in enumerate(gts)}
    images, annotations = [], []
    for g in gts:
        images.append({"id": ids[g.name], "file_name": g.name, "height": int(g.height), "width": int(g.width)})
        for b, c in zip(g.boxes, g.cls):
            w, h = float(b[2] - b[0]), float(b[3] - b[1])
            annotations.append({"id": len(annotations) + 1, "image_id": ids[g.name], "category_id": int(c) + 1,
                                "bbox": [float(b[0]), float(b[1]), w, h], "area": w * h, "iscrowd": 0})
    if not annotations:
        log.warning("COCO cross-check: no ground-truth boxes, mAP undefined (reported as 0)")
        return {"map50": 0.0, "map50_95": 0.0}
    results = []
    for d in dets:
        if d.name not in ids:
            raise ValueError(f"detections for image {d.name!r} that has no ground-truth entry")
        order = np.argsort(-d.conf, kind="stable")[:max_det] if d.conf is not None else np.arange(len(d.boxes))
        for j in order:
            b = d.boxes[j]
            results.append({"image_id": ids[d.name], "category_id": int(d.cls[j]) + 1,
                            "bbox": [float(b[0]), float(b[1]), float(b[2] - b[0]), float(b[3] - b[1])],
                            "score": float(d.conf[j]) if d.conf is not None else 1.0})
    if not results:
        return {"map50": 0.0, "map50_95": 0.0}
    gt_api = COCO({"images": images, "annotations": annotations,
                   "categories": [{"id": c + 1, "name": str(c)} for c in range(nc)]})
    dt_api = gt_api.loadRes(results)
    ev = COCOeval_faster(gt_api, dt_api, iouType="bbox", print_function=log.debug)
    ev.params.maxDets = [1, 10, int(max_det)]
    ev.evaluate()
    ev.accumulate()
    ev.summarize()
    s = ev.stats_as_dict
    return {"map50": max(float(s["AP_50"]), 0.0), "map50_95": max(float(s["AP_all"]), 0.0)}


def fraction_inside(boxes: np.ndarray, regions: Iterable[Sequence[float]], height: int, width: int) -> np.ndarray:
    """Fraction of each ``xyxy`` box's area inside the union of ``regions`` (``[x1, y1, x2, y2]`` pixels).

    Computed on the pixel grid with an integral image, so overlapping regions are counted once.
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    regions = [r for r in regions]
    if not len(boxes) or not regions:
        return np.zeros(len(boxes))
    m = np.zeros((height, width), np.uint8)
    for x1, y1, x2, y2 in regions:
        xa, ya = max(int(math.floor(x1)), 0), max(int(math.floor(y1)), 0)
        xb, yb = min(int(math.ceil(x2)), width), min(int(math.ceil(y2)), height)
        if xb > xa and yb > ya:
            m[ya:yb, xa:xb] = 1
    ii = np.zeros((height + 1, width + 1), np.int64)
    ii[1:, 1:] = m.cumsum(0).cumsum(1)
    out = np.zeros(len(boxes))
    for i, (x1, y1, x2, y2) in enumerate(boxes):
        xa, ya = min(max(int(round(x1)), 0), width), min(max(int(round(y1)), 0), height)
        xb, yb = min(max(int(round(x2)), 0), width), min(max(int(round(y2)), 0), height)
        area = (xb - xa) * (yb - ya)
        if area > 0:
            out[i] = (ii[yb, xb] - ii[ya, xb] - ii[yb, xa] + ii[ya, xa]) / area
    return out


def drop_ignored(
    images: Sequence[ImageBoxes], regions: Mapping[str, Sequence[Sequence[float]]], overlap: float
) -> tuple[list[ImageBoxes], int]:
    """Copies of ``images`` without the boxes that lie more than ``overlap`` inside that image's ``regions``
    (``name -> [[x1, y1, x2, y2], ...]``); returns them and how many boxes were removed."""
    out, removed = [], 0
    for im in images:
        frac = fraction_inside(im.boxes, regions.get(im.name, ()), im.height, im.width)
        keep = frac <= overlap
        removed += int((~keep).sum())
        out.append(ImageBoxes(im.name, im.height, im.width, im.boxes[keep], im.cls[keep],
                              None if im.conf is None else im.conf[keep]))
    return out, removed


def ignored_regions_for(
    interim_split: Path, names: Iterable[str], sizes: Mapping[str, tuple[int, int]]
) -> dict[str, list[list[float]]]:
    """Ignored regions (``ignored.json``, frame pixels ``[l, t, w, h]``) of the packed images ``names``, as
    ``xyxy`` in packed-image pixels (scaled by packed size / frame size from the manifest)."""
    ign_file, manifest = interim_split / "ignored.json", interim_split / "manifest.csv"
    if not ign_file.is_file() or not manifest.is_file():
        log.warning("%s or %s missing: coco_*_ignore is computed without ignored regions", ign_file, manifest)
        return {}
    ignored = json.loads(ign_file.read_text())
    frame_size = {}
    with manifest.open(newline="") as fh:
        for row in csv.DictReader(fh):
            frame_size[(row["sequence"], int(row["frame"]))] = (int(row["height"]), int(row["width"]))
    out: dict[str, list[list[float]]] = {}
    for name in names:
        seq, frame = parse_packed_name(name)
        regs = ignored.get(seq, {}).get(str(frame), [])
        if not regs:
            continue
        if (seq, frame) not in frame_size:
            raise DataError(f"{manifest}: no row for {seq} frame {frame} (packed image {name})")
        fh_, fw_ = frame_size[(seq, frame)]
        ph, pw = sizes[name]
        sx, sy = pw / fw_, ph / fh_
        out[name] = [[l * sx, t * sy, (l + w) * sx, (t + h) * sy] for l, t, w, h in regs]
    return out


# --------------------------------------------------------------------------------------------- helpers
def pr_rows(px: np.ndarray, prec_values: np.ndarray, points: int = PR_POINTS) -> list[dict[str, float]]:
    """Class-mean PR curve (ultralytics' ``box.px`` recall grid, ``box.prec_values`` per class at IoU 0.5) as
    ``points`` rows ``{"recall", "precision"}`` on an even recall grid."""
    px = np.asarray(px, dtype=np.float64)
    prec = np.asarray(prec_values, dtype=np.float64)
    if prec.ndim == 1:
        prec = prec[None]
    mean = prec.mean(0) if prec.size else np.zeros_like(px)
    grid = np.linspace(0.0, 1.0, points)
    yi = np.interp(grid, px, mean) if len(px) else np.zeros_like(grid)
    return [{"recall": round(float(r), 4), "precision": round(float(p), 6)} for r, p in zip(grid, yi)]


def hardware_string(device: str) -> str:
    """CPU model (``/proc/cpuinfo``, else ``platform``), core count, and the torch device it ran on."""
    cpu = cpu_model()
    dev = str(device)
    try:
        import torch

        if dev != "cpu" and torch.cuda.is_available():
            idx = int(dev.split(",")[0]) if dev.split(",")[0].isdigit() else 0
            dev = f"cuda:{idx} ({torch.cuda.get_device_name(idx)})"
    except Exception:  # noqa: BLE001 - the string is informative only
        pass
    return f"{cpu} x{os.cpu_count()} cores; torch device {dev}"


def _finite(x: Any) -> float:
    x = float(x)
    if not math.isfinite(x):
        raise DataError(f"non-finite metric value {x}")
    return x


def _epochs_run(run_dir: Path) -> int | None:
    res = run_dir / "results.csv"
    if not res.is_file():
        return None
    with res.open(newline="") as fh:
        return sum(1 for _ in csv.DictReader(fh))


# --------------------------------------------------------------------------------------------- validation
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


# --------------------------------------------------------------------------------------------- online masks
def online_frontend(cfg: Any) -> Any:
    """The online ORB cascade front end exactly as the drone runs it (:func:`pipeline.stream.make_frontend`)."""
    from pipeline.stream import make_frontend

    return make_frontend(cfg)


def build_online_dataset(cfg: Any, data: Mapping[str, Any], data_yaml: Path, out_dir: Path) -> tuple[Path, dict]:
    """Val images of ``data_yaml``'s dataset with the motion channel replaced by the online cascade's dual mask.

    Sequences are replayed in frame order (manifest, real frame numbers, so gaps break the chain as online).
    Writes ``out_dir/images/val/*.png`` (4 channels), ``out_dir/labels/val/*.txt`` and ``out_dir/dataset.yaml``;
    returns the yaml and stats (``online_mask_iou``, ``online_frontend_ms``, frames, failed short homographies).
    """
    import cv2
    import yaml
    from tqdm import tqdm
    import pipeline.yolo  # noqa: F401  (offline switches first)
    from ultralytics.data.utils import img2label_paths

    from pipeline.pack import pack_arrays

    root = Path(data.get("path") or data_yaml.parent)
    if not root.is_absolute() and not root.exists():
        root = data_yaml.parent / root
    val_images = root / str(data["val"])
    manifest = Path(cfg.data.interim_dir) / "val" / "manifest.csv"
    if not manifest.is_file():
        raise DataError(f"{manifest}: no val manifest (run `dvc repro ingest`); needed for the online masks")
    seqs: dict[str, list[tuple[int, str]]] = {}
    with manifest.open(newline="") as fh:
        for row in csv.DictReader(fh):
            seqs.setdefault(row["sequence"], []).append((int(row["frame"]), row["image"]))
    img_out, lab_out = out_dir / "images" / "val", out_dir / "labels" / "val"
    img_out.mkdir(parents=True, exist_ok=True)
    lab_out.mkdir(parents=True, exist_ok=True)
    total = sum(len(v) for v in seqs.values())
    ious, times, written, short_failed = [], [], 0, 0
    with tqdm(total=total, desc="online masks (val)", unit="frame", disable=None) as bar:
        for seq, frames in sorted(seqs.items()):
            fe = online_frontend(cfg)
            for frame, image in sorted(frames):
                bar.update(1)
                bgr = cv2.imread(image, cv2.IMREAD_COLOR)
                if bgr is None:
                    raise DataError(f"{image}: unreadable frame ({seq} frame {frame}, {manifest})")
                res = fe.push(bgr, frame)
                times.append(float(res.timings.get("total_ms", float("nan"))))
                short_failed += int(not res.short.ok and res.short.reason not in ("missing_reference",))
                name = f"{seq}_{frame:07d}"
                packed_file = val_images / f"{name}.png"
                if not packed_file.is_file():
                    continue  # not packed (e.g. left out by pack); the offline val set has no such image either
                packed = cv2.imread(str(packed_file), cv2.IMREAD_UNCHANGED)
                if packed is None or packed.ndim != 3 or packed.shape[2] != 4:
                    raise DataError(f"{packed_file}: expected a 4-channel packed PNG")
                packed_online = pack_arrays(bgr, res.masks.dual, int(cfg.train.imgsz))  # pack's own resize
                if packed_online.shape != packed.shape:
                    raise DataError(f"{packed_file}: packed {packed.shape} but packing {image} at train.imgsz "
                                    f"{cfg.train.imgsz} gives {packed_online.shape}; re-run `dvc repro pack@dual`")
                on, offline = packed_online[:, :, 3] > 127, packed[:, :, 3] > 127
                union = int((on | offline).sum())
                if union:
                    ious.append(float((on & offline).sum()) / union)
                packed = packed_online  # B, G, R as pack wrote them; M from the online cascade
                cv2.imwrite(str(img_out / f"{name}.png"), packed, [cv2.IMWRITE_PNG_COMPRESSION, 1])
                label = Path(img2label_paths([str(packed_file)])[0])
                if label.is_file():
                    shutil.copyfile(label, lab_out / f"{name}.txt")
                written += 1
    if not written:
        raise DataError(f"{val_images}: no packed val image matches a manifest frame; cannot score online masks")
    online_data = {k: v for k, v in dict(data).items() if k not in ("path", "train", "val", "test")}
    online_data.update(path=str(out_dir.resolve()), train="images/val", val="images/val")
    yaml_file = out_dir / "dataset.yaml"
    yaml_file.write_text(yaml.safe_dump(online_data, sort_keys=False))
    t = np.asarray(times, dtype=np.float64)
    stats = {
        "online_mask_iou": round(float(np.mean(ious)), 4) if ious else None,
        "online_frontend_ms": round(float(np.nanmean(t)), 3) if len(t) else None,
        "online_frames": int(written),
        "online_short_failures": int(short_failed),
    }
    log.info("online masks: %d val frames, mean IoU with the offline masks %s, front end %.1f ms/frame on "
             "this hardware", written, stats["online_mask_iou"], stats["online_frontend_ms"] or float("nan"))
    return yaml_file, stats


# --------------------------------------------------------------------------------------------- the stage
def _paths(cfg: Any, name: str) -> tuple[Path, Path, Path]:
    run_dir = Path(cfg.train.out_dir) / name
    weights, data_yaml = run_dir / "weights" / "best.pt", run_dir / "data.yaml"
    for p in (weights, data_yaml):
        if not p.is_file():
            raise DataError(f"{p}: missing; train the variant first (`dvc repro train@{name}`)")
    return run_dir, weights, data_yaml


def run(cfg: Any, variant: str) -> dict[str, Any]:
    """Evaluate ``variant`` on val; write and return its metrics dict (see the module docstring)."""
    import yaml

    v = get_variant(cfg, variant)
    ev = cfg.evaluate
    run_dir, weights, data_yaml = _paths(cfg, variant)
    data = yaml.safe_load(data_yaml.read_text())
    channels = int(data.get("channels", v.channels))
    if channels != int(v.channels):
        raise DataError(f"{data_yaml}: channels {channels} but variant {variant} has channels {v.channels}")
    imgsz, device = int(cfg.train.imgsz), str(cfg.train.device)
    model = load_model(weights, v.arch)
    log.info("evaluate %s: %s on %s (val), imgsz %d, conf %g, iou %g, max_det %d", variant, weights, data_yaml,
             imgsz, ev.conf, ev.iou, ev.max_det)
    val = validate(model, data_yaml, v.arch, imgsz, int(cfg.train.batch), ev.conf, ev.iou, ev.max_det, device)

    # independent cross-check: same predictions, GT from the label files, faster-coco-eval
    gts = ground_truth(val.predictions, val.im_files)
    coco = coco_scores(gts, val.predictions, val.nc, int(ev.max_det))
    diff = max(abs(val.map50 - coco["map50"]), abs(val.map50_95 - coco["map50_95"]))
    ok = bool(diff <= float(ev.crosscheck_tol))
    if ok:
        log.info("cross-check ok: ultralytics mAP50 %.4f / mAP50-95 %.4f, faster-coco-eval %.4f / %.4f",
                 val.map50, val.map50_95, coco["map50"], coco["map50_95"])
    else:
        log.error("CROSS-CHECK FAILED for %s: ultralytics mAP50 %.4f / mAP50-95 %.4f vs faster-coco-eval %.4f / "
                  "%.4f (|diff| %.4f > tol %.4f)", variant, val.map50, val.map50_95, coco["map50"],
                  coco["map50_95"], diff, float(ev.crosscheck_tol))
    regions = ignored_regions_for(Path(cfg.data.interim_dir) / "val", [p.name for p in val.predictions],
                                  {p.name: (p.height, p.width) for p in val.predictions})
    gts_i, gt_removed = drop_ignored(gts, regions, float(ev.ignore_overlap))
    dts_i, dt_removed = drop_ignored(val.predictions, regions, float(ev.ignore_overlap))
    coco_i = coco_scores(gts_i, dts_i, val.nc, int(ev.max_det))

    # complexity (Table I is at 640; the training size is what this profile runs at)
    from pipeline.yolo.complexity import count_gflops, count_params

    net = model.model
    params = int(count_params(net))
    gflops_640 = float(count_gflops(net, TABLE1_IMGSZ, channels))
    gflops_imgsz = float(count_gflops(net, imgsz, channels))

    metrics: dict[str, Any] = {
        "variant": variant,
        "arch": str(v.arch), "mask": str(v.mask), "channels": channels, "fusion": str(v.fusion), "pad": str(v.pad),
        "map50": round(val.map50, 6), "map50_95": round(val.map50_95, 6),
        "precision": round(val.precision, 6), "recall": round(val.recall, 6),
        "f1": round(2 * val.precision * val.recall / (val.precision + val.recall), 6)
        if val.precision + val.recall > 0 else 0.0,
        "coco_map50": round(coco["map50"], 6), "coco_map50_95": round(coco["map50_95"], 6),
        "coco_map50_ignore": round(coco_i["map50"], 6), "coco_map50_95_ignore": round(coco_i["map50_95"], 6),
        "ignored_gt_removed": gt_removed, "ignored_dt_removed": dt_removed,
        "crosscheck_diff": round(diff, 6), "crosscheck_tol": float(ev.crosscheck_tol), "crosscheck_ok": ok,
        "map50_online_masks": None, "map50_95_online_masks": None, "online_mask_iou": None,
        "params": params, "gflops": round(gflops_640, 3), "gflops_imgsz": round(gflops_imgsz, 3),
        "dataset": f"{cfg.data.source} ({cfg.data.raw_dir})",
        "profile": str(cfg.profile),
        "epochs": int(cfg.train.epochs), "epochs_run": _epochs_run(run_dir),
        "imgsz": imgsz, "batch": int(cfg.train.batch),
        "hardware": hardware_string(device),
        "val_images": len(val.predictions), "val_instances": int(sum(len(g.cls) for g in gts)),
        "conf": float(ev.conf), "iou": float(ev.iou), "max_det": int(ev.max_det),
        "speed_ms": val.speed,
        "weights": str(weights),
    }

    if variant == "dual_mga" and bool(ev.online_masks):
        scratch = Path(cfg.data.interim_dir).parent  # beside the data (the online val set can be GBs), not /tmp
        scratch.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix=".evaluate-online-", dir=scratch) as tmp:
            online_yaml, stats = build_online_dataset(cfg, data, data_yaml, Path(tmp) / "dual")
            onl = validate(model, online_yaml, v.arch, imgsz, int(cfg.train.batch), ev.conf, ev.iou, ev.max_det,
                           device)
        metrics.update(map50_online_masks=round(onl.map50, 6), map50_95_online_masks=round(onl.map50_95, 6),
                       precision_online_masks=round(onl.precision, 6), recall_online_masks=round(onl.recall, 6),
                       **stats)
        log.info("online ORB-cascade masks: mAP50 %.4f (offline SIFT %.4f)", onl.map50, val.map50)

    out = Path(ev.metrics_dir)
    atomic_write_json(out / f"{variant}_pr.json", {"pr": pr_rows(val.px, val.prec_values)})
    atomic_write_json(out / f"{variant}.json", metrics)
    log.info("wrote %s: mAP50 %.4f mAP50-95 %.4f P %.4f R %.4f (COCO %.4f / %.4f, crosscheck_ok=%s)",
             out / f"{variant}.json", val.map50, val.map50_95, val.precision, val.recall, coco["map50"],
             coco["map50_95"], ok)
    return metrics


def _add_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--variant", required=True, help="ablation variant to evaluate (ablation.variants.<name>)")


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point."""
    return run_stage("pipeline.evaluate", __doc__.split("\n", 1)[0], run, argv, extra=_add_args)


if __name__ == "__main__":
    raise SystemExit(main())
