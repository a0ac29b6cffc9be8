"""Scoring on plain arrays: COCO mAP through faster-coco-eval, ignored regions, AP split by motion state, box
matching and the PR rows of the DVC plot. numpy (and faster-coco-eval) only: no torch, no ultralytics.

Conventions: boxes are ``xyxy`` in the pixels of the image they belong to; classes are 0..nc-1; an image is an
:class:`ImageBoxes` (``conf`` None for ground truth).
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Sequence

import numpy as np

from pipeline.contracts import AGNOSTIC_SCOPES, MOVING, STATIC  # noqa: F401  AGNOSTIC_SCOPES: re-exported

log = logging.getLogger("pipeline.scoring")

PR_POINTS = 101  # recall grid of the PR file (0, 0.01, ..., 1)
COCO_RECALL = np.linspace(0.0, 1.0, 101)  # COCO's recall thresholds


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


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise IoU of ``xyxy`` boxes (N, 4) x (M, 4)."""
    a, b = np.asarray(a, float).reshape(-1, 4), np.asarray(b, float).reshape(-1, 4)
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.clip(rb - lt, 0, None).prod(2)
    area_a = np.clip(a[:, 2:] - a[:, :2], 0, None).prod(1)
    area_b = np.clip(b[:, 2:] - b[:, :2], 0, None).prod(1)
    return inter / np.maximum(area_a[:, None] + area_b[None] - inter, 1e-9)


def greedy_match(a: np.ndarray, b: np.ndarray, thr: float, cls_a: np.ndarray | None = None,
                 cls_b: np.ndarray | None = None) -> list[tuple[int, int]]:
    """One-to-one matches (i, j) of boxes ``a`` and ``b`` with IoU >= ``thr``, highest IoU first (and, when classes
    are given, only between boxes of the same class)."""
    iou = box_iou(a, b)
    if cls_a is not None and cls_b is not None and iou.size:
        iou[np.asarray(cls_a)[:, None] != np.asarray(cls_b)[None, :]] = 0.0
    out, used_a, used_b = [], set(), set()
    if iou.size:
        for flat in np.argsort(-iou, axis=None, kind="stable"):
            i, j = divmod(int(flat), iou.shape[1])
            if iou[i, j] < thr:
                break
            if i in used_a or j in used_b:
                continue
            used_a.add(i)
            used_b.add(j)
            out.append((i, j))
    return out


def scale_regions(regions: Mapping[str, Sequence[Sequence[float]]], frame_size: tuple[int, int],
                  image_size: tuple[int, int]) -> list[list[float]]:
    """Ignored regions ``[left, top, width, height]`` in frame pixels -> ``xyxy`` in the pixels of an image of
    ``image_size`` (h, w) made from a frame of ``frame_size`` (h, w)."""
    (fh, fw), (ph, pw) = frame_size, image_size
    sx, sy = pw / fw, ph / fh
    return [[l * sx, t * sy, (l + w) * sx, (t + h) * sy] for l, t, w, h in regions]


# ------------------------------------------------------------------------------------------ split by motion state
def _ap_coco(tp: np.ndarray, conf: np.ndarray, n_gt: int) -> float:
    """COCO's AP of one class at one IoU: detections sorted by score (stable), precision envelope, 101 recall
    thresholds (``searchsorted(..., side='left')``), exactly as pycocotools' ``accumulate``."""
    if n_gt == 0:
        return float("nan")
    order = np.argsort(-conf, kind="mergesort")
    tp = tp[order].astype(np.float64)
    tps, fps = np.cumsum(tp), np.cumsum(1.0 - tp)
    rc = tps / n_gt
    pr = tps / np.maximum(tps + fps, np.spacing(1))
    pr = np.maximum.accumulate(pr[::-1])[::-1] if pr.size else pr
    q = np.zeros(COCO_RECALL.size)
    idx = np.searchsorted(rc, COCO_RECALL, side="left")
    ok = idx < pr.size
    q[ok] = pr[idx[ok]]
    return float(q.mean())


def split_scores(gts: Sequence[ImageBoxes], states: Sequence[np.ndarray], dets: Sequence[ImageBoxes], state: int,
                 iou: float = 0.5, recall_conf: float = 0.25, max_det: int = 1000) -> dict[str, float | int]:
    """AP50 and recall of the ground truth in motion ``state`` (:data:`~pipeline.contracts.MOVING` or ``STATIC``).

    ``states[i]`` holds one state per box of ``gts[i]`` (MOVING, STATIC or UNKNOWN). Boxes of any other state are
    COCO "ignore" boxes: per class and image, detections are taken by score; a detection takes the unmatched
    in-state box of highest IoU >= ``iou`` (a true positive); failing that, the unmatched box of another state of
    highest IoU >= ``iou``, and then it is neither a true nor a false positive (ignored, the box consumed); else it is
    a false positive. ``ap50``: COCO's 101-point AP (pycocotools' accumulation), mean over the classes that have
    in-state boxes; with no box of another state it equals COCO's AP50 (a test checks it against faster-coco-eval).
    ``recall``: in-state boxes matched by detections with ``conf >= recall_conf``. At most ``max_det`` detections
    per image (highest scores), as the COCO scorer keeps.
    """
    if state not in (MOVING, STATIC):
        raise ValueError(f"state must be MOVING ({MOVING}) or STATIC ({STATIC}), got {state}")
    by_name = {d.name: d for d in dets}
    per_cls: dict[int, dict[str, list]] = {}
    n_gt: dict[int, int] = {}
    n_hit = n_in = 0
    for g, st in zip(gts, states):
        st = np.asarray(st).reshape(-1)
        if st.size != len(g.cls):
            raise ValueError(f"{g.name}: {st.size} motion states for {len(g.cls)} boxes")
        d = by_name.get(g.name)
        if d is None:
            d = ImageBoxes(g.name, g.height, g.width, conf=np.zeros(0))
        keep = np.argsort(-d.conf, kind="stable")[:max_det]
        for c in np.union1d(np.unique(g.cls), np.unique(d.cls[keep])).astype(int):
            gi = np.flatnonzero(g.cls == c)
            inside = st[gi] == state
            n_gt[c] = n_gt.get(c, 0) + int(inside.sum())
            di = keep[d.cls[keep] == c]
            ious = box_iou(d.boxes[di], g.boxes[gi]) if len(di) and len(gi) else np.zeros((len(di), len(gi)))
            used = np.zeros(len(gi), bool)
            tp, conf = [], []
            hit_at_conf = np.zeros(len(gi), bool)
            for r, j in enumerate(di):
                cand = ious[r].copy()
                cand[used] = -1.0
                best_in = np.where(inside, cand, -1.0)
                k = int(np.argmax(best_in)) if len(gi) else -1
                if k >= 0 and best_in[k] >= iou:
                    used[k] = True
                    tp.append(1)
                    conf.append(d.conf[j])
                    hit_at_conf[k] = d.conf[j] >= recall_conf
                    continue
                best_out = np.where(~inside, cand, -1.0)
                k = int(np.argmax(best_out)) if len(gi) else -1
                if k >= 0 and best_out[k] >= iou:
                    used[k] = True  # ignored detection: consumes the other-state box, counts for nothing
                    continue
                tp.append(0)
                conf.append(d.conf[j])
            acc = per_cls.setdefault(c, {"tp": [], "conf": []})
            acc["tp"] += tp
            acc["conf"] += conf
            n_in += int(inside.sum())
        # recall at the operating point: the same matching restricted to confident detections
        dk = keep[d.conf[keep] >= recall_conf]
        for c in np.unique(g.cls).astype(int):
            gi = np.flatnonzero(g.cls == c)
            inside = st[gi] == state
            di = dk[d.cls[dk] == c]
            if not len(di) or not inside.any():
                continue
            ious = box_iou(d.boxes[di], g.boxes[gi])
            used = np.zeros(len(gi), bool)
            for r in range(len(di)):
                cand = np.where(used, -1.0, ious[r])
                best_in = np.where(inside, cand, -1.0)
                k = int(np.argmax(best_in))
                if best_in[k] >= iou:
                    used[k] = True
                    n_hit += 1
                    continue
                best_out = np.where(~inside, cand, -1.0)
                k = int(np.argmax(best_out))
                if best_out[k] >= iou:
                    used[k] = True
    aps = [_ap_coco(np.asarray(v["tp"]), np.asarray(v["conf"], float), n_gt.get(c, 0)) for c, v in per_cls.items()
           if n_gt.get(c, 0) > 0]
    return {"ap50": float(np.mean(aps)) if aps else float("nan"), "recall": n_hit / n_in if n_in else float("nan"),
            "boxes": int(n_in)}


def class_agnostic_scores(gts: Sequence[ImageBoxes], states: Sequence[np.ndarray], dets: Sequence[ImageBoxes],
                          iou: float = 0.5, recall_conf: float = 0.25, max_det: int = 1000
                          ) -> dict[str, dict[str, float | int]]:
    """"Found" apart from "classified": AP50 and recall with every class merged into one, for all boxes and for the
    moving and the static ones (``{"all" | "moving" | "static": split_scores(...)}``).

    Ground truth and detections keep their boxes and scores and lose their class; then :func:`split_scores` scores
    them (``all``: every box in scope, the unknown ones too). The detections are those of the class-wise NMS, so
    two detections of different classes on one target are one true and one false positive here (as in COCO's
    class-agnostic evaluation without a second NMS). A motion cue that helps find targets but not name them shows
    here and not in the per-class AP.
    """
    def merged(im: ImageBoxes) -> ImageBoxes:
        return ImageBoxes(im.name, im.height, im.width, im.boxes, np.zeros(len(im.cls), int), im.conf)

    g1, d1 = [merged(g) for g in gts], [merged(d) for d in dets]
    kw = {"iou": iou, "recall_conf": recall_conf, "max_det": max_det}
    return {"all": split_scores(g1, [np.full(len(g.cls), MOVING) for g in gts], d1, MOVING, **kw),
            "moving": split_scores(g1, states, d1, MOVING, **kw), "static": split_scores(g1, states, d1, STATIC, **kw)}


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


# ---------------------------------------------------------------------------------------------- mask quality
def pixel_boxes(boxes: np.ndarray, height: int, width: int) -> np.ndarray:
    """``xyxy`` boxes -> the integer pixel ranges ``[x0, y0, x1, y1)`` they touch (floor / ceil, clipped)."""
    b = np.asarray(boxes, np.float64).reshape(-1, 4)
    x0 = np.clip(np.floor(b[:, 0]), 0, width)
    y0 = np.clip(np.floor(b[:, 1]), 0, height)
    x1 = np.clip(np.ceil(b[:, 2]), 0, width)
    y1 = np.clip(np.ceil(b[:, 3]), 0, height)
    return np.stack([x0, y0, x1, y1], 1).astype(np.int64)


def box_coverage(mask: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Share of each box's pixels (:func:`pixel_boxes`) that are set in the boolean ``mask``; NaN for a box
    without pixels in the frame."""
    m = np.asarray(mask, bool)
    out = np.full(len(np.asarray(boxes).reshape(-1, 4)), np.nan)
    for i, (x0, y0, x1, y1) in enumerate(pixel_boxes(boxes, *m.shape)):
        if x1 > x0 and y1 > y0:
            out[i] = float(m[y0:y1, x0:x1].mean())
    return out


def box_union(boxes: np.ndarray, height: int, width: int) -> np.ndarray:
    """Boolean (height, width) mask of the pixels of any of ``boxes`` (:func:`pixel_boxes`)."""
    m = np.zeros((height, width), bool)
    for x0, y0, x1, y1 in pixel_boxes(boxes, height, width):
        m[y0:y1, x0:x1] = True
    return m


def warp_boxes(boxes: np.ndarray, H: np.ndarray) -> np.ndarray:
    """The ``xyxy`` bounding boxes of ``boxes`` after the homography ``H`` (their 4 corners mapped)."""
    b = np.asarray(boxes, np.float64).reshape(-1, 4)
    if not len(b):
        return b
    corners = np.stack([b[:, [0, 1]], b[:, [2, 1]], b[:, [2, 3]], b[:, [0, 3]]], 1).reshape(-1, 2)
    q = np.c_[corners, np.ones(len(corners))] @ np.asarray(H, np.float64).T
    q = (q[:, :2] / q[:, 2:3]).reshape(-1, 4, 2)
    return np.concatenate([q.min(1), q.max(1)], 1)
