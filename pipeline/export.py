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
(:func:`pipeline.parity.compare`): the excuses cannot grow with the error. Each runtime's input path is probed
(:func:`pipeline.parity.input_path`: the channel order and pad fill its pre-processing feeds the network, its mask
kind) and must agree with the weights' record.

The TensorRT engine gets the same check against :data:`pipeline.parity.ENGINE_BOUND` (FP16: scores, boxes in pixels
over the anchors that can become detections, a match IoU of 0.5); an engine that is built and fails it fails the
stage, with the record kept.
"""
from __future__ import annotations

import logging
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from omegaconf import DictConfig, OmegaConf

from pipeline import contracts
from pipeline.config import ConfigError, DataError, run_spec, run_stage
from pipeline.env import versions
from pipeline.io import atomic_write_json
from pipeline.parity import (ENGINE_BOUND, Bound, ParityError, check_input_paths, compare, engine_verdict,
                             input_path, paths_line, read_packed)

log = logging.getLogger("pipeline.export")

INPUT_NAME = "images"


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
                 "match" if par["detections_match"] else "DIFFER", paths_line(parity["input_path"]))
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
            f"{paths_line(parity['input_path'])} (details in {out / 'export.json'})"
        )
    if isinstance(trt, dict) and not trt["passed"]:
        p = trt["parity"]
        raise ParityError(
            f"{name}: the TensorRT engine does not reproduce PyTorch within the engine bound "
            f"(pipeline.parity.ENGINE_BOUND {ENGINE_BOUND.as_dict()}): scores {p['max_abs_diff_scores']:.3g}, boxes "
            f"{p['max_abs_diff_boxes_scored']:.3g} px, detections match: {p['detections_match']}, input path: "
            f"{paths_line(trt['input_path'])}; set export.tensorrt_half=false or leave TensorRT out "
            f"(details in {out / 'export.json'})"
        )
    log.info("%s: wrote %s (tensorrt: %s)", name, out, trt if isinstance(trt, str) else trt["path"])
    return record


def build_engine(pt: Path, tmp: Path, out: Path, imgsz: int, cfg: DictConfig, ref: Any,
                 inputs: list[tuple[np.ndarray, np.ndarray | None]], ops: Sequence[tuple[float, float, int]],
                 record: tuple[int, Sequence[int], str | None]) -> Any:
    """TensorRT engine through ultralytics' exporter (FP16 when ``export.tensorrt_half``), checked against PyTorch
    on the parity frames, each through its own pre-processing, within :data:`pipeline.parity.ENGINE_BOUND`; its
    input path against the weights' ``record`` (channels, pad fill, mask kind). A build or load failure is recorded as ``"skipped:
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
