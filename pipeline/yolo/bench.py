"""The torch side of the GPU check (:mod:`pipeline.bench.gpu`): a timed training run through the project's trainer,
network timing at batch 1 (FP32 and FP16), an untrained checkpoint in a run directory, the CUDA facts, and FP32
without TF32 (:func:`strict_fp32`).

Kept here because only ``pipeline/yolo/`` imports torch and ultralytics; the orchestration, the data and the report
live in :mod:`pipeline.bench.gpu`.
"""
from __future__ import annotations

import contextlib
import copy
import csv
import logging
import math
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping

from pipeline.yolo.offline import ensure_offline

ensure_offline()

import torch  # noqa: E402

from pipeline.yolo.trainer import MotionTrainer  # noqa: E402

log = logging.getLogger(__name__)


def ultralytics_device(device: str) -> str:
    """``cpu`` | ``cuda:<i>`` -> ultralytics' spelling (``cpu`` | ``<i>``)."""
    return "cpu" if device == "cpu" else device.split(":", 1)[1]


def sync(device: str) -> None:
    """Wait for the GPU (no-op on the CPU): a timer read after it covers the queued kernels."""
    if device.startswith("cuda"):
        torch.cuda.synchronize(device)


def cuda_facts(device: str) -> dict[str, Any]:
    """torch and CUDA versions and, on a GPU, its name, memory and compute capability."""
    out: dict[str, Any] = {"torch": torch.__version__, "cuda_runtime": torch.version.cuda,
                           "cudnn": torch.backends.cudnn.version() if torch.backends.cudnn.is_available() else None,
                           "cuda_available": torch.cuda.is_available(),
                           "gpu_count": torch.cuda.device_count() if torch.cuda.is_available() else 0,
                           "tf32_defaults": {"cudnn_allow_tf32": torch.backends.cudnn.allow_tf32,
                                             "matmul_allow_tf32": torch.backends.cuda.matmul.allow_tf32}}
    if device.startswith("cuda") and torch.cuda.is_available():
        p = torch.cuda.get_device_properties(device)
        out.update(gpu=p.name, gpu_memory_gib=round(p.total_memory / 2**30, 2),
                   compute_capability=f"{p.major}.{p.minor}")
    else:
        out["gpu"] = None
    return out


@contextlib.contextmanager
def strict_fp32() -> Iterator[dict[str, bool]]:
    """FP32 that is FP32: cuDNN convolutions and CUDA matmuls without TF32 inside the block (PyTorch lets cuDNN
    convolutions run as TF32 by default on GPUs that have it), the previous flags restored after."""
    old = torch.backends.cudnn.allow_tf32, torch.backends.cuda.matmul.allow_tf32
    torch.backends.cudnn.allow_tf32 = torch.backends.cuda.matmul.allow_tf32 = False
    try:
        yield {"cudnn_allow_tf32": False, "matmul_allow_tf32": False}
    finally:
        torch.backends.cudnn.allow_tf32, torch.backends.cuda.matmul.allow_tf32 = old


def reset_inference_flags() -> dict[str, Any]:
    """Undo what a deterministic ultralytics training run leaves set process-wide (deterministic algorithms,
    cudnn.deterministic), so that inference timings after it see torch's defaults; returns the flags in force."""
    torch.use_deterministic_algorithms(False)
    torch.backends.cudnn.deterministic = False
    torch.backends.cudnn.benchmark = False
    return {"deterministic_algorithms": torch.are_deterministic_algorithms_enabled(),
            "cudnn_deterministic": torch.backends.cudnn.deterministic, "cudnn_benchmark": torch.backends.cudnn.benchmark}


class BenchTrainer(MotionTrainer):
    """:class:`~pipeline.yolo.trainer.MotionTrainer` unchanged except that ``results.csv`` is read back with the
    ``csv`` module instead of polars.

    ``BaseTrainer.read_results_csv`` (called by every checkpoint save) is ultralytics' only use of polars in a run
    without plots, and polars' runtime wheel (52 MB) alone exceeds the GPU machine's 50 MiB wheel budget. The result
    has polars' ``to_dict(as_series=False)`` shape: column name -> list of values.
    """

    def read_results_csv(self) -> dict[str, list[Any]]:
        try:
            with open(self.csv, newline="") as fh:
                rows = list(csv.DictReader(fh))
        except OSError:
            return {}
        out: dict[str, list[Any]] = {}
        for row in rows:
            for key, value in row.items():
                try:
                    v: Any = float(value)
                except (TypeError, ValueError):
                    v = value
                out.setdefault(key, []).append(v)
        return out


class BatchTimer:
    """ultralytics callbacks: the time after every training batch (after a GPU sync) and the optimiser steps so far;
    sets ``trainer.stop`` after ``batches`` batches or at ``deadline`` (``time.perf_counter`` seconds)."""

    def __init__(self, device: str, batches: int, deadline: float) -> None:
        self.device, self.batches, self.deadline = device, int(batches), float(deadline)
        self.t: list[float] = []
        self.steps: list[int] = []
        self.stopped_by_deadline = False

    def on_train_start(self, trainer: Any) -> None:
        sync(self.device)
        self.t, self.steps = [time.perf_counter()], [int(trainer.optimizer_steps)]

    def on_train_batch_end(self, trainer: Any) -> None:
        sync(self.device)
        now = time.perf_counter()
        self.t.append(now)
        self.steps.append(int(trainer.optimizer_steps))
        if len(self.t) - 1 >= self.batches:
            trainer.stop = True
        elif now > self.deadline:
            trainer.stop = self.stopped_by_deadline = True


def train_timed(variant: Mapping[str, Any], data_yaml: Path, project: Path, name: str, recipe: Mapping[str, Any],
                device: str, batches: int, warmup: int, deadline: float, mga_hidden: int = 16) -> dict[str, Any]:
    """Train ``variant`` on ``data_yaml`` for at most ``batches`` batches with :class:`BenchTrainer` (the project's
    trainer through its normal API) and time the batches after the first ``warmup``.

    ``recipe``: ultralytics train arguments (batch, nbs, optimizer, ...). The run goes to ``project/name`` (weights,
    results.csv), AMP on a GPU as :mod:`pipeline.train` decides it. Returns the throughput record.
    """
    from pipeline.yolo.model import model_yaml_for

    overrides = {**dict(recipe), "model": model_yaml_for(variant), "data": str(data_yaml), "project": str(project),
                 "name": name, "exist_ok": True, "seed": 0, "deterministic": True, "pretrained": False,
                 "amp": device != "cpu", "val": False, "device": ultralytics_device(device), "epochs": 1}
    timer = BatchTimer(device, batches, deadline)
    t0 = time.perf_counter()
    trainer = BenchTrainer(overrides=overrides, variant=dict(variant), mga_hidden=mga_hidden)
    trainer.add_callback("on_train_start", timer.on_train_start)
    trainer.add_callback("on_train_batch_end", timer.on_train_batch_end)
    if device.startswith("cuda"):
        torch.cuda.reset_peak_memory_stats(device)
    trainer.train()
    total = time.perf_counter() - t0
    dts = [b - a for a, b in zip(timer.t, timer.t[1:])]
    timed = dts[warmup:]
    if not timed:
        raise RuntimeError(f"{name}: {len(dts)} batches ran, none after the {warmup} warm-up batches "
                           f"(deadline reached: {timer.stopped_by_deadline})")
    steps = timer.steps[-1] - timer.steps[warmup]
    batch = int(trainer.batch_size)
    seconds = sum(timed)
    tl = trainer.tloss  # the epoch's mean losses: {name: tensor} in this ultralytics, a tensor in older ones
    loss = {str(k): float(v) for k, v in tl.items()} if isinstance(tl, dict) else \
        {str(i): float(v) for i, v in enumerate(tl.tolist() if tl is not None else [])}
    return {
        "batch": batch, "imgsz": int(trainer.args.imgsz), "amp": bool(trainer.amp), "accumulate": int(trainer.accumulate),
        "batches_run": len(dts), "warmup_batches": int(warmup), "timed_batches": len(timed),
        "timed_seconds": round(seconds, 4), "images_per_s": round(batch * len(timed) / seconds, 2),
        "s_per_batch": {"median": round(sorted(timed)[len(timed) // 2], 5), "mean": round(seconds / len(timed), 5),
                        "max": round(max(timed), 5)},
        "optimizer_steps_timed": int(steps),
        "s_per_optimizer_step": round(seconds / steps, 5) if steps else None,
        "setup_s": round(timer.t[0] - t0, 2) if timer.t else None, "total_s": round(total, 2),
        "loss_finite": bool(loss) and all(math.isfinite(x) for x in loss.values()),
        "loss": {k: round(x, 4) for k, x in loss.items()},
        "peak_gpu_memory_gib": round(torch.cuda.max_memory_allocated(device) / 2**30, 3)
        if device.startswith("cuda") else None,
        "stopped_by_deadline": timer.stopped_by_deadline, "workers": int(trainer.args.workers),
        "weights": str(Path(trainer.save_dir) / "weights" / "best.pt"),
    }


def save_untrained(variant: Mapping[str, Any], path: Path, imgsz: int, nc: int = 10, seed: int = 0) -> Path:
    """A freshly initialised model of ``variant`` as an ultralytics checkpoint at ``path`` (the layout of a train
    run's ``best.pt``), for the export and latency checks when no training ran: the real architecture and cost,
    boxes that mean nothing."""
    from ultralytics import __version__

    from pipeline.yolo.model import build_model

    torch.manual_seed(seed)
    model = build_model(dict(variant), nc=nc, imgsz=int(imgsz))
    model.names = {i: f"class{i}" for i in range(nc)}
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"epoch": -1, "model": copy.deepcopy(model).half(), "ema": None,
                "train_args": {"imgsz": int(imgsz), "task": "detect"}, "version": __version__}, path)
    return path


def network_timer(model: Any, channels: int, imgsz: int, device: str, half: bool) -> Callable[[int], list[float]]:
    """A function ``run(n) -> n latencies in ms`` of ``model`` at batch 1 on a random (1, C, imgsz, imgsz) input that
    is already on ``device``: the network alone (what the paper's detector FPS counts), FP16 when ``half`` (a copy of
    the model converted with ``.half()``)."""
    m = copy.deepcopy(model).half() if half else model
    m.eval()
    x = torch.rand(1, channels, imgsz, imgsz, device=device, dtype=torch.float16 if half else torch.float32)

    def run(n: int) -> list[float]:
        out = []
        with torch.inference_mode():
            for _ in range(n):
                t0 = time.perf_counter()
                m(x)
                sync(device)
                out.append(1e3 * (time.perf_counter() - t0))
        return out

    return run
