"""``python -m pipeline.bench stream``: the pipelined stream against the sequential one, in one run.

    python -m pipeline.bench stream [--out reports/bench] [--frames 48]

What is timed: the stream's loop (:func:`pipeline.runtime.drive`, which ``pipeline.stream`` runs, without writing
outputs) on a folder of synthetic 640x360 frames
(:func:`pipeline.scene.synthesize_sequence`, camera motion and movers), the online front end of ``masks.online.*``
and an untrained ``dual_mga`` (4 channels, MGA) exported to ONNX at 320 px (the real architecture and cost; its
boxes mean nothing), onnxruntime on the CPU. Both modes run with the threads split the same way (OpenCV 1 thread,
onnxruntime ``CPUs - 1`` intra-op threads, no spinning: :func:`pipeline.runtime.thread_split`; one session for
both), alternately,
``rounds`` times each after a warm-up; each mode's best round is kept (the machine is shared: the best round is the
one least disturbed).

- ``frontend_ms``: median per frame of the producer thread's work (read + front end) in the sequential runs;
  ``detector_ms``: median of the consumer's work (preprocess + network + postprocess); ``network_ms`` the network
  alone;
- ``sequential_fps`` / ``pipelined_fps``: frames / wall time of the whole run (what a user sees);
- goal (the loop overlaps the front end and the detector): ``pipelined_fps >= 0.85 * 1000 / max(frontend_ms, detector_ms)``;
- ``standin``: the same two runs with a stand-in detector that sleeps for the measured ``detector_ms`` (the GIL and
  the CPUs are free while it waits), i.e. the overlap the loop achieves when the detector does not compete with the
  front end for the CPUs, as on a GPU or an accelerator (the paper's Jetson). On a shared 2-CPU machine the real
  detector's run shows what is left when the CPUs are the bottleneck.
"""
from __future__ import annotations

import logging
import os
import time
from pathlib import Path
from typing import Any

import cv2

log = logging.getLogger(__name__)

GOAL_FRACTION = 0.85
VARIANT = {"arch": "yolov8n", "mask": "dual", "channels": 4, "fusion": "mga", "pad": "channel_aware"}


def write_frames(folder: Path, n: int, width: int = 640, height: int = 360, seed: int = 0) -> Path:
    """``n`` synthetic frames as PNG (lossless: reading costs what a decoder costs, not JPEG artefacts)."""
    from pipeline.bench.synthetic import bench_sequence

    seq = bench_sequence(width, height, n, seed, "bench", 1)
    folder.mkdir(parents=True, exist_ok=True)
    for t in seq.frame_numbers:
        cv2.imwrite(str(folder / f"{t:07d}.png"), seq.image(t))
    return folder


class _StandIn:
    """A 4-channel 'detector' that sleeps ``ms`` per frame and finds nothing (see the module docstring)."""

    backend, channels, mask_kind, device, imgsz = "sleep", 4, "dual", "cpu", (320, 320)

    def __init__(self, ms: float) -> None:
        self.ms, self.names, self.settings, self.last_timings = ms, {}, {}, {}

    def detect(self, frame: Any, mask: Any = None, conf: float = 0.25, iou: float = 0.7, max_det: int = 300) -> Any:
        from pipeline.yolo.infer import Detections

        t0 = time.perf_counter()
        time.sleep(self.ms / 1000.0)
        self.last_timings = {"preprocess_ms": 0.0, "detector_ms": 1e3 * (time.perf_counter() - t0),
                             "postprocess_ms": 0.0}
        return Detections.empty()


def _run(cfg: Any, folder: Path, det: Any, pipelined: bool, max_frames: int | None = None) -> dict:
    """One pass of the stream loop over ``folder``: throughput and per-stage stats."""
    from pipeline.frontend_config import make_frontend
    from pipeline.runtime import OnlineRuntime, drive, open_source
    from pipeline.timing import stats

    rt = OnlineRuntime(det, make_frontend(cfg, "online", stream=str(folder)), "dual", True, None, conf=0.25)
    r = drive(rt, open_source(folder), pipelined, 2, max_frames)
    return {"throughput_fps": round(r["frames"] / r["wall_s"], 2), "frames": r["frames"],
            "stages": {k: stats(v) for k, v in r["stages"].items()}}


def bench_stream(cfg: Any, tmp_dir: Path, n_frames: int = 48, rounds: int = 2, imgsz: int = 320) -> dict:
    """Sequential and pipelined stream FPS from one run (see the module docstring); returns the record."""
    from pipeline.runtime import thread_split
    from pipeline.yolo.exporter import export_untrained
    from pipeline.yolo.infer import load_detector

    tmp_dir = Path(tmp_dir)
    onnx_path = export_untrained(VARIANT, imgsz, tmp_dir / "model")
    folder = write_frames(tmp_dir / "frames", n_frames)
    threads = thread_split(True)
    det = load_detector(onnx_path, threads=threads["detector"])
    cv_threads = cv2.getNumThreads()
    cv2.setNumThreads(int(threads["opencv"]))
    try:
        _run(cfg, folder, det, False, max_frames=8)  # warm-up (onnxruntime, caches)
        runs: dict[str, list[dict]] = {"sequential": [], "pipelined": []}
        t0 = time.perf_counter()
        for _ in range(max(1, rounds)):
            for mode in ("sequential", "pipelined"):
                runs[mode].append(_run(cfg, folder, det, mode == "pipelined"))
        best = {m: max(r, key=lambda x: x["throughput_fps"]) for m, r in runs.items()}
        seq = best["sequential"]
        st = seq["stages"]
        front = st["read_ms"]["median"] + st["frontend_ms"]["median"]
        back = st["preprocess_ms"]["median"] + st["detector_ms"]["median"] + st["postprocess_ms"]["median"]
        goal = GOAL_FRACTION * 1000.0 / max(front, back)
        standin = {f"{m}_fps": _run(cfg, folder, _StandIn(back), m == "pipelined")["throughput_fps"]
                   for m in ("sequential", "pipelined")}
    finally:
        cv2.setNumThreads(cv_threads)
    pipe = best["pipelined"]["throughput_fps"]
    standin.update(detector_ms=round(back, 3), goal_fps=round(goal, 2),
                   goal_met=bool(standin["pipelined_fps"] >= goal))
    rec = {
        "pipelined_fps": pipe, "sequential_fps": seq["throughput_fps"],
        "pipelined_fps_rounds": [r["throughput_fps"] for r in runs["pipelined"]],
        "sequential_fps_rounds": [r["throughput_fps"] for r in runs["sequential"]],
        "speedup": round(pipe / seq["throughput_fps"], 3),
        "frontend_ms": round(front, 3), "read_ms": st["read_ms"]["median"],
        "frontend_only_ms": st["frontend_ms"]["median"],
        "detector_ms": round(back, 3), "network_ms": st["detector_ms"]["median"],
        "pipelined_latency_ms": best["pipelined"]["stages"]["latency_ms"]["median"],
        "sequential_latency_ms": st["latency_ms"]["median"],
        "goal_fps": round(goal, 2), "goal": f"pipelined_fps >= {GOAL_FRACTION} x 1000 / max(frontend_ms, detector_ms)",
        "goal_met": bool(pipe >= goal), "standin": standin,
        "frames": n_frames, "rounds": rounds, "frame_size": [640, 360], "imgsz": imgsz, "model": "dual_mga (untrained)",
        "backend": det.backend, "ort_settings": det.settings,
        "threads": {"opencv": threads["opencv"], "onnxruntime": threads["detector"]},
        "cpus": os.cpu_count(), "queue": 2, "seconds": round(time.perf_counter() - t0, 1),
    }
    log.info("stream: sequential %.1f FPS, pipelined %.1f FPS (goal >= %.1f: %s); front end %.1f ms, detector %.1f ms",
             rec["sequential_fps"], pipe, goal, "met" if rec["goal_met"] else "not met", front, back)
    return rec


def markdown_lines(rec: dict) -> list[str]:
    """The stream section of a benchmark report."""
    return ["## Pipelined stream", "",
            f"`pipeline.stream` on {rec['frames']} synthetic {rec['frame_size'][0]}x{rec['frame_size'][1]} frames, "
            f"{rec['model']} ONNX at {rec['imgsz']} px, {rec['backend']}; threads split: OpenCV "
            f"{rec['threads']['opencv']}, onnxruntime {rec['threads']['onnxruntime']} of {rec['cpus']} CPUs (shared "
            f"machine: best of {rec['rounds']} alternating rounds per mode).", "",
            "| figure | value |", "|---|---|",
            f"| front-end thread: read + front end (ms/frame, median) | {rec['frontend_ms']:.2f} "
            f"({rec['read_ms']:.2f} + {rec['frontend_only_ms']:.2f}) |",
            f"| detector thread: preprocess + network + NMS (ms/frame, median) | {rec['detector_ms']:.2f} "
            f"(network {rec['network_ms']:.2f}) |",
            f"| sequential FPS (frames / wall) | {rec['sequential_fps']:.1f} (rounds {rec['sequential_fps_rounds']}) |",
            f"| pipelined FPS (frames / wall) | {rec['pipelined_fps']:.1f} (rounds {rec['pipelined_fps_rounds']}) |",
            f"| speed-up | {rec['speedup']:.2f}x |",
            f"| per-frame latency, sequential / pipelined (ms, median) | {rec['sequential_latency_ms']:.1f} / "
            f"{rec['pipelined_latency_ms']:.1f} |",
            f"| goal: pipelined >= 0.85 x 1000 / max(front end, detector) = {rec['goal_fps']:.1f} FPS | "
            f"{'met' if rec['goal_met'] else '**not met**'} |",
            f"| stand-in detector sleeping {rec['standin']['detector_ms']:.1f} ms (no CPU contention): sequential / "
            f"pipelined FPS | {rec['standin']['sequential_fps']:.1f} / {rec['standin']['pipelined_fps']:.1f} (goal "
            f"{'met' if rec['standin']['goal_met'] else '**not met**'}) |", "",
            "With the real detector both threads need the CPUs: on a machine whose cores are busy (see the load "
            "average) the pipeline cannot overlap more than the free cores allow. The stand-in row shows the overlap "
            "itself, as when the network runs on a GPU or an accelerator.", ""]


def bench(cfg: Any, out_dir: Path, n_frames: int = 48, rounds: int = 2, imgsz: int = 320) -> dict:
    """Run :func:`bench_stream` and write ``stream.json`` and ``stream.md`` under ``out_dir``."""
    import tempfile

    from pipeline.bench.record import machine, write_record

    start = machine(opencv=cv2.__version__)
    with tempfile.TemporaryDirectory(prefix="bench_stream_") as td:
        rec = bench_stream(cfg, Path(td), n_frames, rounds, imgsz)
    rec["machine"] = start
    return write_record(rec, out_dir, "stream", "Stream benchmark", lambda r: [""] + markdown_lines(r),
                        note="above the CPU count: other work shared the CPUs")
