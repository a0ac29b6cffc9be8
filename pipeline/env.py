"""Facts about the machine and the runtimes a measurement ran on (written beside metrics, latency and benchmarks).

The one home of the hardware and version probes; torch is imported lazily and only to ask about CUDA.
"""
from __future__ import annotations

import os
import platform
import sys
from pathlib import Path
from typing import Any

RUNTIMES = (("torch", "torch"), ("onnx", "onnx"), ("onnxruntime", "onnxruntime"), ("cv2", "opencv"),
            ("ultralytics", "ultralytics"), ("tensorrt", "tensorrt"))


def cpu_model() -> str:
    """The CPU model name (``/proc/cpuinfo``, else ``platform``), or ``"unknown CPU"``."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def gpu_name(index: int = 0) -> str | None:
    """The name of CUDA device ``index`` as torch sees it, or None (no torch, no CUDA)."""
    try:
        import torch

        if torch.cuda.is_available():
            return str(torch.cuda.get_device_name(index))
    except Exception:  # noqa: BLE001 - informative only
        pass
    return None


def hardware() -> dict[str, Any]:
    """CPU model, logical CPUs, torch threads, GPU (if any), platform and the 1/5/15-min load average."""
    try:
        import torch

        torch_threads = torch.get_num_threads()
    except Exception:  # noqa: BLE001
        torch_threads = None
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    return {"cpu": cpu_model(), "cpu_threads": os.cpu_count(), "torch_threads": torch_threads, "gpu": gpu_name(),
            "platform": platform.platform(), "load_avg": load}


def hardware_label(hw: dict[str, Any] | None = None) -> str:
    """One-line label of the hardware (for table captions): ``<cpu> (<n> threads), no GPU | GPU <name>``."""
    hw = hardware() if hw is None else hw
    s = f"{hw['cpu']} ({hw['cpu_threads']} threads)"
    return s + (f", GPU {hw['gpu']}" if hw.get("gpu") else ", no GPU")


def cpu_string() -> str:
    """CPU model and core count, ``<cpu> x<n> cores`` (the device-free part of :func:`hardware_string`)."""
    return f"{cpu_model()} x{os.cpu_count()} cores"


def hardware_string(device: str) -> str:
    """CPU model, core count, and the torch device a stage ran on (``cuda:0 (<name>)`` on a GPU)."""
    dev = str(device)
    if dev != "cpu":
        first = dev.split(",")[0].replace("cuda:", "")
        idx = int(first) if first.isdigit() else 0
        name = gpu_name(idx)
        if name:
            dev = f"cuda:{idx} ({name})"
    return f"{cpu_string()}; torch device {dev}"


def versions() -> dict[str, str | None]:
    """Python and runtime versions (None where a runtime is not installed or does not import)."""
    out: dict[str, str | None] = {"python": sys.version.split()[0]}
    for mod, name in RUNTIMES:
        try:
            out[name] = __import__(mod).__version__
        except Exception:  # noqa: BLE001  not installed or broken
            out[name] = None
    return out
