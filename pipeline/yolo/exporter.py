"""ultralytics' exporter for the export stage: ONNX always, a TensorRT engine where TensorRT and a GPU exist.

Both export from a copy of the checkpoint in a work folder: ultralytics writes its output next to the ``.pt``, and
``models/<variant>/`` is the train stage's output, which must not change.
"""
from __future__ import annotations

import shutil
from pathlib import Path

from pipeline.yolo.offline import ensure_offline

ensure_offline()

from ultralytics import YOLO  # noqa: E402


def export_onnx(pt: Path, onnx_path: Path, imgsz: int, opset: int, dynamic: bool) -> Path:
    """``pt`` -> ``onnx_path`` (batch 1, simplified with onnxslim, static unless ``dynamic``). The same weights give
    the same bytes: ultralytics' export timestamp (metadata ``date``) is dropped, so a rerun of the export stage
    leaves its output hash, and the stages that read it, as they were."""
    import onnx

    f = YOLO(str(pt)).export(format="onnx", imgsz=int(imgsz), opset=int(opset), simplify=True, dynamic=bool(dynamic),
                             batch=1, device="cpu", verbose=False)
    model = onnx.load(str(f))
    kept = [p for p in model.metadata_props if p.key != "date"]
    del model.metadata_props[:]
    model.metadata_props.extend(kept)
    onnx.save(model, str(f))
    if Path(f).resolve() != Path(onnx_path).resolve():
        shutil.move(str(f), onnx_path)
    return Path(onnx_path)


def export_engine(pt: Path, engine_path: Path, imgsz: int, half: bool, dynamic: bool, opset: int) -> Path:
    """``pt`` -> a TensorRT engine at ``engine_path`` on GPU 0 (FP16 when ``half``). Raises what TensorRT raises."""
    work = Path(engine_path).parent / "trt"
    work.mkdir(exist_ok=True)
    src = work / "model.pt"
    shutil.copy2(pt, src)
    f = YOLO(str(src)).export(format="engine", imgsz=int(imgsz), quantize=16 if half else 32, dynamic=bool(dynamic),
                              simplify=True, opset=int(opset), batch=1, device=0, verbose=False)
    shutil.move(str(f), engine_path)
    shutil.rmtree(work, ignore_errors=True)
    return Path(engine_path)


def set_torch_threads(n: int) -> None:
    """torch's intra-op threads (CPU inference and export)."""
    import torch

    torch.set_num_threads(max(1, int(n)))


def export_untrained(variant: dict, imgsz: int, out_dir: Path, nc: int = 10, seed: int = 0) -> Path:
    """A freshly initialised (untrained) model of ``variant`` saved as an ultralytics checkpoint and exported to
    ``out_dir/model.onnx``: a detector with the real architecture and cost for speed benchmarks (its boxes mean
    nothing). The ONNX metadata gets the model's input record as the export stage writes it."""
    import copy

    import torch
    from ultralytics import __version__

    from pipeline.yolo.model import build_model
    from pipeline.yolo.record import read_input_record, write_input_record

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    model = build_model(variant, nc=nc, imgsz=int(imgsz))
    model.names = {i: f"class{i}" for i in range(nc)}
    pt = out_dir / "model.pt"
    torch.save({"epoch": -1, "model": copy.deepcopy(model).half(), "ema": None,
                "train_args": {"imgsz": int(imgsz), "task": "detect"}, "version": __version__}, pt)
    path = export_onnx(pt, out_dir / "model.onnx", int(imgsz), 17, False)
    write_input_record(path, read_input_record(model.yaml, pt, imgsz=int(imgsz)))
    return path
