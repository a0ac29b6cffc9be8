"""Whether two runtimes of one detector agree: the export stage's parity check, and the GPU check's for a second pair.

One home for the comparison (:func:`compare`), its bound (:class:`Bound`; :data:`ENGINE_BOUND` for TensorRT), each
runtime's own input path (:func:`input_path`, :func:`check_input_paths`) and the engine's verdict
(:func:`engine_verdict`). The rules are in :mod:`pipeline.export`'s docstring; the detectors are
:class:`pipeline.yolo.infer.Detector` (any object with ``preprocess``, ``forward``, ``parts``, ``decode``, ``head``,
``backend``, ``channels``, ``imgsz``, ``mask_kind``).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pipeline.config import DataError
from pipeline.scoring import greedy_match

log = logging.getLogger("pipeline.parity")


class ParityError(DataError):
    """The exported model does not reproduce the PyTorch outputs within the configured bound."""


def read_packed(path: Path, channels: int) -> tuple[np.ndarray, np.ndarray | None]:
    """(BGR frame, mask or None) of a packed 4-channel PNG, as the model of ``channels`` reads it."""
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DataError(f"{path}: unreadable image")
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    frame = np.ascontiguousarray(img[:, :, :3])
    if channels == 3:
        return frame, None
    if img.shape[2] < 4:
        raise DataError(f"{path}: {img.shape[2]} channels, a {channels}-channel model needs the motion channel")
    return frame, np.ascontiguousarray(img[:, :, 3])


def match_detections(a: Any, b: Any, iou: float) -> int:
    """How many detections of ``a`` have a one-to-one partner in ``b`` with the same class and IoU >= ``iou``."""
    return len(_pairs(a, b, iou))


def _pairs(a: Any, b: Any, iou: float) -> list[tuple[int, int]]:
    if len(a) == 0 or len(b) == 0:
        return []
    return list(greedy_match(a.boxes, b.boxes, iou, a.classes, b.classes))


def borderline(score: float, conf: float, max_det: int, other: Any, tol: float) -> bool:
    """Whether a detection without a partner may lack it because its score is within ``tol`` (the measured raw score
    difference) of a cut: of the ``conf`` threshold, or of the ``max_det`` cut of ``other`` (full, and its lowest
    kept score within ``tol`` of this one). A score that close may fall on either side in the two runtimes."""
    if abs(float(score) - conf) <= tol:
        return True
    return len(other) >= max_det and float(score) <= float(np.min(other.scores)) + tol


def _iou_range(a: np.ndarray, b: np.ndarray, eps: float) -> tuple[float, float]:
    """Bounds of the IoU of xyxy boxes ``a`` and ``b`` when every corner may move by up to ``eps`` px."""
    def area(x: np.ndarray) -> float:
        return float(max(0.0, x[2] - x[0]) * max(0.0, x[3] - x[1]))

    def inter(x: np.ndarray, y: np.ndarray) -> float:
        return area(np.array([max(x[0], y[0]), max(x[1], y[1]), min(x[2], y[2]), min(x[3], y[3])]))

    e = np.array([-eps, -eps, eps, eps])
    ga, gb, sa, sb = a + e, b + e, a - e, b - e  # grown and shrunk
    i_max, i_min = inter(ga, gb), inter(sa, sb)
    u_min = max(area(sa), area(sb), area(sa) + area(sb) - i_max)
    u_max = area(ga) + area(gb) - i_min
    return (i_min / u_max if u_max > 0 else 0.0), (min(1.0, i_max / u_min) if u_min > 0 else 1.0)


def nms_borderline(own: Any, i: int, iou: float, tol: float, eps: float) -> bool:
    """Whether detection ``i`` of ``own`` may be missing from the other runtime because of NMS: it overlaps a kept
    detection of the same class with at least its score (within ``tol``) by an IoU that corners moved by ``eps``
    (the measured box difference) can carry across the NMS threshold ``iou``."""
    for k in range(len(own)):
        if k != i and own.classes[k] == own.classes[i] and float(own.scores[k]) >= float(own.scores[i]) - tol:
            lo, hi = _iou_range(own.boxes[i].astype(np.float64), own.boxes[k].astype(np.float64), eps)
            if lo <= iou < hi:
                return True
    return False


def ambiguous_class_boxes(scores: Sequence[np.ndarray], boxes: np.ndarray, conf: float, tol: float) -> np.ndarray:
    """xyxy boxes of the anchors whose best class may differ between the runtimes: in one of them (``scores``: each
    runtime's (N, nc) class scores) the two best class scores lie within ``tol`` and the best is within ``tol`` of
    ``conf`` or above. Such an anchor's detection may carry another class, and so meet NMS against another box, in
    the other runtime."""
    from pipeline.yolo.infer import xywh2xyxy

    amb = np.zeros(boxes.shape[0], bool)
    for sc in scores:
        if sc.shape[-1] < 2:
            continue
        top2 = np.sort(sc, axis=1)[:, -2:]
        amb |= (top2[:, 1] - top2[:, 0] <= tol) & (top2[:, 1] > conf - tol)
    return xywh2xyxy(boxes[amb].astype(np.float32)) if amb.any() else np.zeros((0, 4), np.float32)


def class_borderline(box: np.ndarray, ambiguous: np.ndarray, eps: float) -> bool:
    """Whether a detection's box is that of an anchor of :func:`ambiguous_class_boxes` (every corner within
    ``eps``, the measured box difference)."""
    if not len(ambiguous):
        return False
    return bool((np.abs(ambiguous - box[None, :]).max(1) <= eps + 1e-4).any())


def agreement(da: Any, db: Any, op: tuple[float, float, int], match_iou: float, tol: float,
              eps: float = 0.0, ambiguous: np.ndarray | None = None, excuse: bool = True) -> tuple[int, int]:
    """(matched, borderline) of two runtimes' detections of one frame at operating point ``op``: one-to-one
    matches (same class, IoU >= ``match_iou``), and the unmatched ones that :func:`borderline` (a score at the conf
    or max_det cut, within ``tol``), :func:`nms_borderline` (an overlap at the NMS threshold, within box
    movements of ``eps``) or :func:`class_borderline` (an anchor whose best class is a tie within ``tol``)
    excuses. ``excuse=False`` (a frame whose raw difference exceeds the bound): nothing is excused."""
    conf, iou, max_det = op
    pairs = _pairs(da, db, match_iou)
    if not excuse:
        return len(pairs), 0
    amb = np.zeros((0, 4), np.float32) if ambiguous is None else ambiguous
    excused = 0
    for own, other, side in ((da, db, 0), (db, da, 1)):
        for i in sorted(set(range(len(own))) - {p[side] for p in pairs}):
            excused += bool(borderline(float(own.scores[i]), conf, max_det, other, tol)
                            or nms_borderline(own, i, iou, tol, eps)
                            or class_borderline(own.boxes[i].astype(np.float32), amb, eps))
    return len(pairs), int(excused)


@dataclass(frozen=True)
class Bound:
    """What a runtime may differ from the reference by: ``scores`` (class scores), ``boxes`` (box coordinates in
    input pixels, raw head output), ``match_iou`` (IoU of two detections that are the same one). ``scored_boxes``:
    the box difference is taken over the anchors that can become a detection (best score above the lowest conf of
    the operating points in either runtime) instead of every anchor; FP16 rounds the boxes of the many empty
    anchors as much as those of the detections, and only the detections matter."""

    scores: float
    boxes: float
    match_iou: float
    scored_boxes: bool = False

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {"scores": self.scores, "boxes_px": self.boxes, "match_iou": self.match_iou,
                "box_difference_over": "scored anchors" if self.scored_boxes else "every anchor"}


# TensorRT engines: FP16 keeps 11 significant bits (a box coordinate near 640 px rounds to 0.5 px, a score near 1 to
# 5e-4) and the engine's kernels accumulate in their own order; the bound leaves room for that and no more. A channel
# swapped, a pad fill changed or a box shifted by a pixel is outside it. The GPU check (`python -m pipeline.bench gpu`)
# records each engine's measured differences against it.
ENGINE_BOUND = Bound(scores=0.01, boxes=1.0, match_iou=0.5, scored_boxes=True)

# the channel order every runtime must feed a model of C channels (what training fed it: ultralytics flips exactly
# three channels to RGB, and leaves B, G, R, motion as read; pipeline/yolo/model.py)
TRAINED_ORDER = {3: ["R", "G", "B"], 4: ["B", "G", "R", "M"]}
_PROBE = {"B": 11, "G": 22, "R": 33, "M": 44}  # a probe frame's constant value per channel


def input_path(det: Any) -> dict[str, Any]:
    """What ``det``'s own pre-processing feeds its network, probed: a frame of one constant value per channel (B, G,
    R and motion, see ``_PROBE``), half as tall as the model, through :meth:`Detector.preprocess`; the channel order
    is read where the frame lies, the pad fill in the letterbox's padding (None where nothing is padded: RT-DETR
    stretches)."""
    h, w = det.imgsz
    frame = np.empty((max(2, h // 2), w, 3), np.uint8)
    frame[:] = (_PROBE["B"], _PROBE["G"], _PROBE["R"])
    mask = np.full(frame.shape[:2], _PROBE["M"], np.uint8) if det.channels == 4 else None
    x, info = det.preprocess(frame, mask)
    planes = np.rint(np.asarray(x, np.float64)[0] * 255).astype(int)
    names = {v: k for k, v in _PROBE.items()}
    order = [names.get(int(planes[c, h // 2, w // 2]), str(int(planes[c, h // 2, w // 2])))
             for c in range(planes.shape[0])]
    padded = info.pad[1] > 0
    fill = [int(planes[c, 0, w // 2]) for c in range(planes.shape[0])] if padded else None
    return {"backend": det.backend, "channel_order": order, "pad_fill": fill, "mask_kind": det.mask_kind,
            "imgsz": list(det.imgsz)}


def check_input_paths(paths: Sequence[dict[str, Any]], channels: int, pad_fill: Sequence[int],
                      mask_kind: str | None) -> dict[str, Any]:
    """Each runtime's probed input path (:func:`input_path`) against the weights' record: the channel order
    training used (``TRAINED_ORDER``), its pad fill and mask kind. A runtime without a recorded mask kind (weights
    older than the record) is not held to it; one that records another kind is."""
    want = {"channel_order": TRAINED_ORDER.get(channels), "pad_fill": [int(v) for v in pad_fill],
            "mask_kind": mask_kind}
    runtimes = {}
    for p in paths:
        bad = [k for k in ("channel_order", "pad_fill") if p[k] is not None and p[k] != want[k]]
        if p["mask_kind"] is not None and p["mask_kind"] != mask_kind:
            bad.append("mask_kind")
        runtimes[p["backend"]] = {**{k: v for k, v in p.items() if k != "backend"}, "differs": bad,
                                  "agrees": not bad}
    return {"expected": want, "runtimes": runtimes, "agree": all(r["agrees"] for r in runtimes.values())}


def compare(ref: Any, other: Any, inputs: list[tuple[np.ndarray, np.ndarray | None]],
            ops: Sequence[tuple[float, float, int]], bound: Bound) -> dict[str, Any]:
    """Raw-output differences and detection agreement of two detectors on the same frames, each through its own
    pre-processing (so a runtime that letterboxes, fills or orders channels otherwise differs here).

    YOLO heads: the raw head output (boxes in input pixels, class scores) is compared anchor by anchor. RT-DETR's
    decoder already selects its top-k queries by score, so near-equal scores may be ranked differently by the two
    runtimes: there the raw difference is taken over the one-to-one matched detections of the first operating point
    (same class, IoU >= ``bound.match_iou``) instead of row by row.

    Detections agree when every detection has a partner, except those whose score lies within the frame's measured
    raw score difference of the conf threshold or of the max_det cut (:func:`borderline`), whose overlap with a
    kept box lies within the measured box difference of the NMS threshold (:func:`nms_borderline`), or whose anchor's
    two best class scores tie within that difference (:func:`class_borderline`: the class, and so the NMS it meets,
    may differ): within the tolerance either side of a cut is right, so exact set equality there would fail correct
    exports. The excuses are bounded: a frame whose measured score or box difference exceeds ``bound`` excuses
    nothing (``frames_beyond_bound``), so a runtime that is wrong cannot buy excuses with its own error.
    """
    from pipeline.yolo.infer import MAX_WH

    d_box = d_cls = d_box_scored = 0.0
    beyond = 0
    low_conf = min(op[0] for op in ops)
    counts = {op: [0, 0, 0, 0] for op in ops}  # ref, other, matched, borderline
    for frame, mask in inputs:
        (xa, _), (xb, _) = ref.preprocess(frame, mask), other.preprocess(frame, mask)
        ya, yb = ref.forward(xa), other.forward(xb)
        if ya.shape != yb.shape:
            raise ParityError(f"output shapes differ: {ref.backend} {ya.shape} vs {other.backend} {yb.shape}")
        (ba, sa), (bb, sb) = ref.parts(ya), other.parts(yb)
        if ref.head == "yolo":
            frame_cls = float(np.abs(sa.astype(np.float64) - sb).max()) if sa.size else 0.0
            frame_box = float(np.abs(ba.astype(np.float64) - bb).max()) if ba.size else 0.0
            scored = (sa.max(1) > low_conf) | (sb.max(1) > low_conf) if sa.size else np.zeros(0, bool)
            frame_box_scored = float(np.abs(ba[scored].astype(np.float64) - bb[scored]).max()) if scored.any() else 0.0
            box_for_bound = frame_box_scored if bound.scored_boxes else frame_box
            # a corner moves by up to |dcx| + |dw| / 2; NMS adds class offsets in float32, which rounds at their ulp
            eps = 1.5 * box_for_bound + float(np.spacing(np.float32(MAX_WH * max(1, sa.shape[-1]))))
        else:
            frame_cls = frame_box = 0.0
            da, db = ref.decode(ya, *ops[0]), other.decode(yb, *ops[0])
            for i, j in greedy_match(da.boxes, db.boxes, bound.match_iou, da.classes, db.classes):
                frame_box = max(frame_box, float(np.abs(da.boxes[i].astype(np.float64) - db.boxes[j]).max()))
                frame_cls = max(frame_cls, abs(float(da.scores[i]) - float(db.scores[j])))
            frame_box_scored = box_for_bound = frame_box
            eps = frame_box  # no NMS in RT-DETR's decoder: eps is not used by its cuts
        d_cls, d_box, d_box_scored = max(d_cls, frame_cls), max(d_box, frame_box), max(d_box_scored, frame_box_scored)
        excuse = frame_cls <= bound.scores and box_for_bound <= bound.boxes
        beyond += not excuse
        for op in ops:
            da, db = ref.decode(ya, *op), other.decode(yb, *op)
            amb = ambiguous_class_boxes((sa, sb), ba, op[0], frame_cls) if ref.head == "yolo" else None
            matched, excused = agreement(da, db, op, bound.match_iou, frame_cls, eps, amb, excuse)
            c = counts[op]
            c[0] += len(da)
            c[1] += len(db)
            c[2] += matched
            c[3] += excused
    nms = [{"conf": op[0], "iou": op[1], "max_det": op[2], ref.backend: c[0], other.backend: c[1],
            "matched": c[2], "borderline": c[3], "match": c[0] + c[1] == 2 * c[2] + c[3]} for op, c in counts.items()]
    return {"max_abs_diff": max(d_box, d_cls), "max_abs_diff_boxes": d_box, "max_abs_diff_scores": d_cls,
            "max_abs_diff_boxes_scored": d_box_scored, "bound": bound.as_dict(), "frames_beyond_bound": beyond,
            "nms": nms, "detections_match": all(r["match"] for r in nms), "head": ref.head}


def paths_line(paths: dict[str, Any]) -> str:
    """'agrees' or which runtime differs in what, for one line of the log or an error."""
    if paths["agree"]:
        return "agrees with the weights' record"
    return "; ".join(f"{b} differs in {', '.join(r['differs'])}" for b, r in paths["runtimes"].items() if r["differs"])


def engine_verdict(ref: Any, det: Any, inputs: list[tuple[np.ndarray, np.ndarray | None]],
                   ops: Sequence[tuple[float, float, int]], record: tuple[int, Sequence[int], str | None],
                   path: Path, half: bool) -> dict[str, Any]:
    """The engine's record: its parity against PyTorch within :data:`ENGINE_BOUND`, its input path, the verdict."""
    par = compare(ref, det, inputs, ops, ENGINE_BOUND)
    paths = check_input_paths([input_path(ref), input_path(det)], *record)
    passed = bool(par["max_abs_diff_scores"] <= ENGINE_BOUND.scores and par["max_abs_diff_boxes_scored"]
                  <= ENGINE_BOUND.boxes and par["detections_match"] and paths["agree"])
    (log.info if passed else log.error)(
        "TensorRT engine (%s) vs PyTorch: scores %.3g (bound %g), boxes %.3g px over scored anchors (bound %g), "
        "detections %s, input path %s: %s", "FP16" if half else "FP32", par["max_abs_diff_scores"], ENGINE_BOUND.scores,
        par["max_abs_diff_boxes_scored"], ENGINE_BOUND.boxes, "match" if par["detections_match"] else "DIFFER",
        paths_line(paths), "passed" if passed else "FAILED")
    return {"path": str(path), "half": half, "parity": par, "input_path": paths, "passed": passed}
