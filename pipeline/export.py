"""Stage ``export@<variant>``: trained weights -> ONNX (+ TensorRT FP16 engine where possible), checked against PyTorch.

    python -m pipeline.export --variant dual_mga [key=value ...]
    python -m pipeline.export                      # every variant in export.variants

Input: ``<train.out_dir>/<variant>/weights/<evaluate.weights>.pt`` (the checkpoint evaluate scores) and the val
images of the run's dataset yaml
(``<train.out_dir>/<variant>/data.yaml``, :func:`pipeline.contracts.run_val_images`).

Output ``<export.out_dir>/<variant>/`` (written in a temporary folder and moved into place whole):
- ``model.onnx``: one input named ``images``, shape (1, C, imgsz, imgsz) with C = 4 (B, G, R, motion) for motion
  variants and 3 (R, G, B) for ``rgb``; one output ``output0`` (1, 4 + nc, anchors): xywh in input pixels + class
  scores (no NMS inside). Exported through ultralytics' exporter (opset ``export.opset``, onnxslim, static shape
  unless ``export.dynamic``); ultralytics' metadata (names, imgsz, channels, stride) is kept in the file, and the
  weights' input record (:mod:`pipeline.yolo.record`: channels, ``mask_kind``, ``pad_fill``, imgsz) is written into
  it, so that the stream needs no ``--mask-kind`` and pads as the model was trained.
- ``model.pt``: a copy of the checkpoint, so the folder is self-contained (the latency stage times it on PyTorch).
- ``model.engine``: TensorRT engine (FP16 when ``export.tensorrt_half``), only where the ``tensorrt`` package and a
  CUDA GPU are present. Otherwise nothing is built and export.json says ``"tensorrt": "skipped: <reason>"``.
  On a Jetson, build it from model.onnx with ``trtexec --onnx=model.onnx --saveEngine=model.engine --fp16``.
- ``export.json``::

    {"variant", "channels", "imgsz": [h, w], "weights",
     "onnx": {"path", "input", "input_shape", "output", "output_shape", "opset", "dynamic", "bytes"},
     "parity": {"frames", "source", "atol", "max_abs_diff", "max_abs_diff_boxes", "max_abs_diff_scores",
                "max_abs_diff_boxes_scored", "bound": {"scores", "boxes_px", "match_iou", "box_difference_over"},
                "frames_beyond_bound", "within_atol",
                "nms": [{"conf", "iou", "max_det", "torch", "onnxruntime", "matched", "borderline", "match"}, ...],
                "detections_match",
                "input_path": {"expected": {"channel_order", "pad_fill", "mask_kind"},
                               "runtimes": {"torch" | "onnxruntime": {"channel_order", "pad_fill", "mask_kind",
                                                                     "imgsz", "differs", "agrees"}},
                               "agree"},
                "passed"},
     "tensorrt": "skipped: <reason>" | {"path", "half", "parity": {... as above, "tensorrt" for "onnxruntime"},
                                        "input_path": {...}, "passed"},
     "versions": {"torch", "onnx", "onnxruntime", "ultralytics", "tensorrt"}}

Parity (the stage fails when it does not hold): on ``export.parity_frames`` real packed val images, each runtime
through its own pre-processing (letterbox with the pad fill of its own input record, its channel order), the
largest |onnx - torch| over the raw head output (boxes in input pixels and class scores) must be <=
``export.parity_atol``, and after NMS (at the evaluation operating point ``evaluate.conf``/``iou``/``max_det`` and at
the deployment one ``export.predict_conf``/``predict_max_det``) both must give the same detections: one-to-one
matches with the same class and IoU >= ``export.parity_match_iou``, except ``borderline`` ones, whose score lies
within the frame's measured raw score difference of the conf threshold or of the ``max_det`` cut, or whose overlap
with a kept box of its class lies within the measured box difference of the NMS threshold (either side of the cut is
then right). Only a frame whose measured difference is itself within the bound excuses anything
(:func:`compare`): the excuses cannot grow with the error. Each runtime's input path is probed
(:func:`input_path`: the channel order and pad fill its pre-processing feeds the network, its mask kind) and must
agree with the weights' record.

The TensorRT engine gets the same check against :data:`ENGINE_BOUND` (FP16: scores, boxes in pixels over the
anchors that can become detections, a match IoU of 0.5); an engine that is built and fails it fails the stage,
with the record kept.
"""
from __future__ import annotations

import logging
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from omegaconf import DictConfig, OmegaConf

from pipeline import contracts
from pipeline.config import ConfigError, DataError, run_spec, run_stage
from pipeline.env import versions
from pipeline.io import atomic_write_json
from pipeline.scoring import greedy_match

log = logging.getLogger("pipeline.export")

INPUT_NAME = "images"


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


def ensure_input_name(path: Path, name: str = INPUT_NAME) -> dict[str, Any]:
    """Rename the single graph input to ``name`` if needed; return input/output names, shapes and opset."""
    import onnx

    model = onnx.load(str(path))
    inputs = [i for i in model.graph.input if i.name not in {t.name for t in model.graph.initializer}]
    if len(inputs) != 1:
        raise DataError(f"{path}: {len(inputs)} graph inputs; the detector has one image input")
    old = inputs[0].name
    if old != name:
        for node in model.graph.node:
            node.input[:] = [name if x == old else x for x in node.input]
        inputs[0].name = name
        onnx.save(model, str(path))
        log.info("%s: input %r renamed to %r", path, old, name)

    def dims(v: Any) -> list[int | str]:
        return [d.dim_value if d.HasField("dim_value") else d.dim_param for d in v.type.tensor_type.shape.dim]

    out = model.graph.output[0]
    opset = max((o.version for o in model.opset_import if o.domain in ("", "ai.onnx")), default=None)
    return {"input": name, "input_shape": dims(inputs[0]), "output": out.name, "output_shape": dims(out),
            "opset": opset}


def tensorrt_status() -> tuple[bool, str]:
    """Whether a TensorRT engine can be built here, and why not."""
    from pipeline.yolo.infer import tensorrt_available

    return tensorrt_available()


# ----------------------------------------------------------------------------------------------------------------
# the stage


def export_variant(cfg: DictConfig, name: str) -> dict[str, Any]:
    """Export one variant (see the module docstring); returns the export.json record."""
    import pipeline.yolo  # noqa: F401  offline switches + MGA registration before ultralytics loads a checkpoint
    from pipeline.yolo.exporter import export_onnx, set_torch_threads
    from pipeline.yolo.infer import load_detector
    from pipeline.yolo.record import RecordError, make_record, write_input_record

    spec = run_spec(cfg, name)
    v = spec.variant
    e = cfg.export
    unknown = set(v.get("export") or {}) - {"parity_atol"}
    if unknown:
        raise ConfigError(f"ablation.variants.{spec.variant_name}.export: unknown key(s) {sorted(unknown)}; "
                          "only parity_atol can differ per variant")
    atol = float((v.get("export") or {}).get("parity_atol", e.parity_atol))
    atol_key = f"ablation.variants.{spec.variant_name}.export.parity_atol" if "parity_atol" in (v.get("export") or {}) \
        else "export.parity_atol"
    weights = contracts.require_weights(cfg.train.out_dir, name, str(cfg.evaluate.weights))
    imgsz = int(cfg.train.imgsz)
    set_torch_threads(os.cpu_count() or 1)
    out = Path(e.out_dir) / name
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}.", suffix=".tmp", dir=out.parent))
    try:
        # Export from a copy: ultralytics writes next to the .pt, and models/<variant>/ is the train stage's output.
        pt = tmp / "model.pt"
        shutil.copy2(weights, pt)
        log.info("%s: exporting %s to ONNX at %d px (opset %s)", name, weights, imgsz, e.opset)
        onnx_path = export_onnx(pt, tmp / "model.onnx", imgsz, int(e.opset), bool(e.dynamic))
        info = ensure_input_name(onnx_path)
        mask_kind = str(v.mask) if int(v.channels) == 4 else None
        fill = tuple(contracts.pad_fill(int(v.channels), str(v.pad)))

        ref = load_detector(pt, device="cpu")
        if ref.mask_kind is not None and ref.mask_kind != mask_kind:
            raise DataError(f"{weights}: the checkpoint records mask kind {ref.mask_kind!r} but variant {name!r} has "
                            f"{mask_kind!r}; retrain it (`dvc repro -f train@{name}`)")
        if ref.pad_fill is not None and ref.pad_fill != fill:
            raise DataError(f"{weights}: the checkpoint records pad fill {list(ref.pad_fill)} but variant {name!r} "
                            f"pads with {list(fill)}; retrain it (`dvc repro -f train@{name}`)")
        # the weights' input record goes into the ONNX file (older weights: completed from the variant)
        try:
            write_input_record(onnx_path, make_record(int(v.channels), mask_kind, ref.pad_fill or fill, imgsz))
        except RecordError as exc:
            raise DataError(str(exc)) from None
        ort_det = load_detector(onnx_path, device="cpu")
        if ort_det.channels != int(v.channels) or ref.channels != int(v.channels):
            raise DataError(f"{name}: variant has {v.channels} channels but the model takes {ref.channels} "
                            f"(onnx {ort_det.channels}); retrain it (`dvc repro -f train@{name}`)")
        files = contracts.run_val_images(cfg.train.out_dir, name)[: max(1, int(e.parity_frames))]
        folder = files[0].parent
        inputs = [read_packed(p, ref.channels) for p in files]
        ops = [(float(cfg.evaluate.conf), float(cfg.evaluate.iou), int(cfg.evaluate.max_det)),
               (float(e.predict_conf), float(cfg.evaluate.iou), int(e.predict_max_det))]
        par = compare(ref, ort_det, inputs, ops, Bound(atol, atol, float(e.parity_match_iou)))
        parity = {"frames": len(inputs), "source": str(folder), "atol": atol, **par}
        parity["within_atol"] = par["max_abs_diff"] <= atol
        parity["input_path"] = check_input_paths([input_path(ref), input_path(ort_det)], int(v.channels),
                                                 ref.pad_fill or fill, mask_kind)
        parity["passed"] = bool(parity["within_atol"] and par["detections_match"] and parity["input_path"]["agree"])
        log.info("%s: ONNX vs PyTorch on %d val images, each through its own pre-processing: max |diff| %.3g "
                 "(boxes %.3g px, scores %.3g), detections %s, input path %s", name, len(inputs), par["max_abs_diff"],
                 par["max_abs_diff_boxes"], par["max_abs_diff_scores"],
                 "match" if par["detections_match"] else "DIFFER", _paths_line(parity["input_path"]))
        del ort_det

        ok, why = tensorrt_status()
        trt: Any = f"skipped: {why}"
        if ok and parity["passed"]:
            trt = build_engine(pt, tmp, out, imgsz, cfg, ref, inputs, ops, (int(v.channels), ref.pad_fill or fill,
                                                                            mask_kind))
        elif ok:
            trt = "skipped: the ONNX parity failed (the engine is built from the same export)"

        record = {
            "variant": name,
            "channels": ref.channels,
            "imgsz": list(ref.imgsz),
            "weights": str(weights),
            "onnx": {"path": str(out / "model.onnx"), **info, "dynamic": bool(e.dynamic),
                     "bytes": onnx_path.stat().st_size},
            "parity": parity,
            "tensorrt": trt,
            "versions": versions(),
        }
        for junk in tmp.iterdir():
            if junk.name not in {"model.pt", "model.onnx", "model.engine"}:
                shutil.rmtree(junk) if junk.is_dir() else junk.unlink()
        atomic_write_json(tmp / "export.json", record)
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    if not parity["passed"]:
        raise ParityError(
            f"{name}: ONNX does not reproduce PyTorch: max |diff| {par['max_abs_diff']:.3g} "
            f"(bound {atol_key}={atol}), detections match: {par['detections_match']}, input path: "
            f"{_paths_line(parity['input_path'])} (details in {out / 'export.json'})"
        )
    if isinstance(trt, dict) and not trt["passed"]:
        p = trt["parity"]
        raise ParityError(
            f"{name}: the TensorRT engine does not reproduce PyTorch within the engine bound "
            f"(pipeline.export.ENGINE_BOUND {ENGINE_BOUND.as_dict()}): scores {p['max_abs_diff_scores']:.3g}, boxes "
            f"{p['max_abs_diff_boxes_scored']:.3g} px, detections match: {p['detections_match']}, input path: "
            f"{_paths_line(trt['input_path'])}; set export.tensorrt_half=false or leave TensorRT out "
            f"(details in {out / 'export.json'})"
        )
    log.info("%s: wrote %s (tensorrt: %s)", name, out, trt if isinstance(trt, str) else trt["path"])
    return record


def _paths_line(paths: dict[str, Any]) -> str:
    """'agrees' or which runtime differs in what, for one line of the log or an error."""
    if paths["agree"]:
        return "agrees with the weights' record"
    return "; ".join(f"{b} differs in {', '.join(r['differs'])}" for b, r in paths["runtimes"].items() if r["differs"])


def build_engine(pt: Path, tmp: Path, out: Path, imgsz: int, cfg: DictConfig, ref: Any,
                 inputs: list[tuple[np.ndarray, np.ndarray | None]], ops: Sequence[tuple[float, float, int]],
                 record: tuple[int, Sequence[int], str | None]) -> Any:
    """TensorRT engine through ultralytics' exporter (FP16 when ``export.tensorrt_half``), checked against PyTorch
    on the parity frames, each through its own pre-processing, within :data:`ENGINE_BOUND`; its input path against
    the weights' ``record`` (channels, pad fill, mask kind). A build or load failure is recorded as ``"skipped:
    <reason>"`` so the stage still succeeds on machines whose TensorRT cannot build it; an engine that is built and
    fails the check fails the stage (:func:`export_variant`)."""
    from pipeline.yolo.exporter import export_engine
    from pipeline.yolo.infer import load_detector

    e = cfg.export
    try:
        engine = export_engine(pt, tmp / "model.engine", imgsz, bool(e.tensorrt_half), bool(e.dynamic), int(e.opset))
        det = load_detector(engine, device="cuda:0")
    except Exception as exc:  # noqa: BLE001  any TensorRT/driver failure must not fail the ONNX export
        log.warning("TensorRT engine not built: %s", exc)
        return f"skipped: TensorRT build failed ({type(exc).__name__}: {exc})"
    return engine_verdict(ref, det, inputs, ops, record, out / "model.engine", bool(e.tensorrt_half))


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
        _paths_line(paths), "passed" if passed else "FAILED")
    return {"path": str(path), "half": half, "parity": par, "input_path": paths, "passed": passed}


def run(cfg: DictConfig, variant: str | None = None) -> list[dict[str, Any]]:
    """Export ``variant`` (default: every variant in ``export.variants``)."""
    names = [variant] if variant else list(OmegaConf.to_container(cfg.export.variants))
    if not names:
        raise ConfigError("export.variants is empty")
    for n in names:
        run_spec(cfg, n)  # unknown runs fail before any work
    return [export_variant(cfg, n) for n in names]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pipeline.export [--variant NAME] [key=value ...]``."""
    def extra(p: Any) -> None:
        p.add_argument("--variant", default=None, help="variant to export (default: all of export.variants)")

    return run_stage("pipeline.export", __doc__.split("\n\n")[0], run, argv, extra)


if __name__ == "__main__":
    raise SystemExit(main())
