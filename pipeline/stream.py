"""Online inference, frame by frame, the way it runs on the drone: ORB cascade front end + detector.

    python -m pipeline.stream --source VIDEO_OR_FRAME_DIR --weights models/export/dual_mga/model.onnx \\
        [--out annotated.mp4] [--save-txt detections.txt] [--mask auto|on|off] [--conf 0.25] [key=value ...]

- ``--source``: a video file (anything OpenCV reads) or a folder of frames (.jpg/.png/...; sorted by name; a
  numeric file stem such as VisDrone's ``0000001.jpg`` is the frame number, so a gap in the numbers breaks the
  motion history exactly as in the masks stage).
- ``--weights``: ``.pt`` (ultralytics checkpoint, PyTorch), ``.onnx`` (onnxruntime) or ``.engine`` (TensorRT).
  The input channels come from the weights: 4 = colour + motion mask, 3 = colour only.
- ``--mask auto`` (default) runs the online front end exactly when the model takes 4 channels; ``on``/``off`` force
  it and a contradiction with the weights is an error (a 3-channel model cannot take a mask; a 4-channel model
  without its front end would see no motion at all).
- The front end is the online one of :func:`pipeline.frontends.make_frontend` with the ``masks.*`` settings of
  ``--params`` (params.yaml; the composed defaults of conf/ when absent): ORB, one detection and one match per
  frame, H(t, t-long) by cascading; masks are all zero until the history exists (the first ``long`` frames).
- ``--out``: annotated video (.mp4 = mp4v, .avi = MJPG); ``--save-txt``: one text file in the VisDrone-VID/MOT
  layout ``frame,target_id,left,top,width,height,score,category,truncation,occlusion`` with target_id, truncation
  and occlusion -1 (no tracking) and category = class index + 1 (VisDrone's 1..10).
- A progress bar shows the processing rate; at the end a per-stage latency table (median / p95 / mean ms:
  read, frontend, preprocess, detector, postprocess, write, end_to_end = frontend + preprocess + detector +
  postprocess) is logged, and with ``--summary-json`` written as JSON.

A missing or unreadable source, weights of an unsupported kind or that do not load, and a channel mismatch are
one clear error line and exit status 2.
"""
from __future__ import annotations

import argparse
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

import cv2
import numpy as np
from omegaconf import DictConfig, OmegaConf

from pipeline.config import PARAMS_FILE, ConfigError, DataError, compose_params, load_params, setup_logging
from pipeline.frontends import make_frontend
from pipeline.io import atomic_write_json, atomic_write_text
from pipeline.timing import stats

log = logging.getLogger("pipeline.stream")

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")
MASK_MODES = ("auto", "on", "off")
MASK_KINDS = ("dual", "short", "long")
STAGES = ("read_ms", "frontend_ms", "preprocess_ms", "detector_ms", "postprocess_ms", "write_ms", "end_to_end_ms")
FOURCC = {".mp4": "mp4v", ".m4v": "mp4v", ".mov": "mp4v", ".avi": "MJPG", ".mkv": "MJPG"}


class StreamError(ValueError):
    """A source, output or option problem; the message says which and what to do."""


# ----------------------------------------------------------------------------------------------------------------
# sources


@dataclass
class FrameSource:
    """Frames of a video or a folder: iterate for ``(frame_number, BGR frame)``; ``fps`` (nominal), ``count``."""

    path: Path
    kind: str  # 'video' | 'folder'
    fps: float
    count: int | None
    files: list[Path] = field(default_factory=list)
    numbers: list[int] = field(default_factory=list)

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        if self.kind == "folder":
            for number, f in zip(self.numbers, self.files):
                img = cv2.imread(str(f), cv2.IMREAD_COLOR)
                if img is None:
                    raise StreamError(f"{f}: unreadable image (corrupt or not an image)")
                yield number, img
            return
        cap = cv2.VideoCapture(str(self.path))
        try:
            n = 0
            while True:
                ok, img = cap.read()
                if not ok:
                    break
                n += 1
                yield n, img
            if n == 0:
                raise StreamError(f"{self.path}: OpenCV opened the video but decoded no frame (corrupt or empty)")
        finally:
            cap.release()


def open_source(source: str | Path) -> FrameSource:
    """A :class:`FrameSource` for a video file or a folder of frames (clear errors for anything else)."""
    path = Path(source)
    if not path.exists():
        raise StreamError(f"{path}: no such video file or frame folder")
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise StreamError(f"{path}: folder holds no frames ({', '.join(IMAGE_SUFFIXES)})")
        stems = [p.stem for p in files]
        if all(s.isdigit() for s in stems):
            numbers = [int(s) for s in stems]
            files = [f for _, f in sorted(zip(numbers, files))]
            numbers = sorted(numbers)
        else:
            numbers = list(range(1, len(files) + 1))
        return FrameSource(path, "folder", 25.0, len(files), files, numbers)
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise StreamError(f"{path}: OpenCV cannot open it as a video (unsupported or corrupt file)")
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
    finally:
        cap.release()
    return FrameSource(path, "video", fps if 0 < fps < 1000 else 25.0, count if count > 0 else None)


# ----------------------------------------------------------------------------------------------------------------
# outputs


def _colour(c: int) -> tuple[int, int, int]:
    rng = np.random.default_rng(c + 7)
    return tuple(int(v) for v in rng.integers(64, 256, 3))


def draw(frame: np.ndarray, dets: Any, names: dict[int, str]) -> np.ndarray:
    """A copy of ``frame`` with boxes and ``name score`` labels."""
    out = frame.copy()
    for (x1, y1, x2, y2), s, c in zip(dets.boxes, dets.scores, dets.classes):
        col = _colour(int(c))
        p1, p2 = (int(round(x1)), int(round(y1))), (int(round(x2)), int(round(y2)))
        cv2.rectangle(out, p1, p2, col, 1, cv2.LINE_AA)
        cv2.putText(out, f"{names.get(int(c), c)} {s:.2f}", (p1[0], max(10, p1[1] - 3)), cv2.FONT_HERSHEY_SIMPLEX,
                    0.4, col, 1, cv2.LINE_AA)
    return out


def mot_rows(frame_number: int, dets: Any) -> list[str]:
    """VisDrone-VID/MOT rows ``frame,-1,left,top,width,height,score,category,-1,-1`` (category = class + 1)."""
    rows = []
    for (x1, y1, x2, y2), s, c in zip(dets.boxes, dets.scores, dets.classes):
        rows.append(f"{frame_number},-1,{x1:.1f},{y1:.1f},{x2 - x1:.1f},{y2 - y1:.1f},{s:.4f},{int(c) + 1},-1,-1")
    return rows


class VideoOut:
    """Annotated video writer; the size is fixed by the first frame (later frames are resized to it)."""

    def __init__(self, path: Path, fps: float) -> None:
        code = FOURCC.get(path.suffix.lower())
        if code is None:
            raise StreamError(f"{path}: unsupported video suffix; use one of {sorted(FOURCC)}")
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path, self.fps, self.code, self.writer, self.size = path, fps, code, None, None

    def write(self, img: np.ndarray) -> None:
        if self.writer is None:
            self.size = (img.shape[1], img.shape[0])
            self.writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*self.code), self.fps, self.size)
            if not self.writer.isOpened():
                raise StreamError(f"{self.path}: OpenCV cannot write a {self.code} video here")
        if (img.shape[1], img.shape[0]) != self.size:
            img = cv2.resize(img, self.size, interpolation=cv2.INTER_AREA)
        self.writer.write(img)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.release()


# ----------------------------------------------------------------------------------------------------------------
# the loop


def summary_table(summary: dict[str, Any]) -> str:
    """Plain-text table of the per-stage latencies of a stream summary."""
    lines = [f"{'stage':<16}{'median ms':>11}{'p95 ms':>10}{'mean ms':>10}"]
    for k in STAGES:
        s = summary["stages"][k]
        if s["median"] is None:
            continue
        lines.append(f"{k[:-3]:<16}{s['median']:>11.2f}{s['p95']:>10.2f}{s['mean']:>10.2f}")
    f = summary["fps"]
    lines.append(f"frames {summary['frames']}, detections {summary['detections']}, "
                 f"end-to-end FPS {f['median']} (median) / {f['mean']} (mean), backend {summary['backend']}, "
                 f"front end {'on' if summary['frontend'] else 'off'}")
    return "\n".join(lines)


def resolve_mask_mode(mode: str, channels: int, weights: Path) -> bool:
    """Whether the front end runs, checked against the model's channels (ChannelMismatchError otherwise)."""
    from pipeline.yolo.infer import ChannelMismatchError

    if mode not in MASK_MODES:
        raise StreamError(f"--mask {mode!r}: expected one of {MASK_MODES}")
    if mode == "auto":
        return channels == 4
    if mode == "on" and channels != 4:
        raise ChannelMismatchError(
            f"{weights}: --mask on, but the model takes {channels} channels (colour only); use the weights of a "
            "motion variant (4 channels) or --mask auto"
        )
    if mode == "off" and channels == 4:
        raise ChannelMismatchError(
            f"{weights}: --mask off, but the model takes 4 channels (colour + motion mask) and needs the front end; "
            "use --mask auto, or 3-channel (rgb) weights"
        )
    return mode == "on"


def run_stream(
    source: str | Path,
    weights: str | Path,
    cfg: DictConfig,
    out: str | Path | None = None,
    save_txt: str | Path | None = None,
    mask: str = "auto",
    mask_kind: str = "dual",
    conf: float = 0.25,
    iou: float = 0.7,
    max_det: int = 300,
    device: str = "cpu",
    max_frames: int | None = None,
    progress: bool | None = None,
) -> dict[str, Any]:
    """Run the detector on every frame of ``source``; returns the summary (see :func:`summary_table`)."""
    from pipeline.yolo.infer import load_detector

    if mask_kind not in MASK_KINDS:
        raise StreamError(f"--mask-kind {mask_kind!r}: expected one of {MASK_KINDS}")
    src = open_source(source)
    det = load_detector(weights, device=device)
    use_mask = resolve_mask_mode(mask, det.channels, Path(weights))
    frontend = make_frontend(cfg, "online", stream=str(source)) if use_mask else None
    writer = VideoOut(Path(out), src.fps) if out else None
    if save_txt and Path(save_txt).suffix.lower() != ".txt":
        raise StreamError(f"--save-txt {save_txt}: expected a .txt file")
    rows: list[str] = []
    times: dict[str, list[float]] = {k: [] for k in STAGES}
    n_frames = n_dets = 0
    total = src.count if max_frames is None else min(src.count or max_frames, max_frames)
    from tqdm import tqdm

    bar = tqdm(total=total, desc=f"stream {src.path.name}", unit="frame", disable=progress is False or None)
    try:
        it = iter(src)
        while max_frames is None or n_frames < max_frames:
            t0 = time.perf_counter()
            try:
                number, frame = next(it)
            except StopIteration:
                break
            t1 = time.perf_counter()
            m = getattr(frontend.push(frame, number).masks, mask_kind) if frontend is not None else None
            t2 = time.perf_counter()
            dets = det.detect(frame, m, conf=conf, iou=iou, max_det=max_det)
            t3 = time.perf_counter()
            if save_txt:
                rows.extend(mot_rows(number, dets))
            if writer is not None:
                writer.write(draw(frame, dets, det.names))
            t4 = time.perf_counter()
            ms = lambda a, b: 1e3 * (b - a)  # noqa: E731
            times["read_ms"].append(ms(t0, t1))
            times["frontend_ms"].append(ms(t1, t2) if frontend is not None else 0.0)
            for k, v in det.last_timings.items():
                times[k].append(v)
            times["write_ms"].append(ms(t3, t4))
            times["end_to_end_ms"].append(ms(t1, t3))
            n_frames += 1
            n_dets += len(dets)
            bar.update(1)
            bar.set_postfix(fps=f"{1e3 / max(np.mean(times['end_to_end_ms'][-20:]), 1e-6):.1f}", dets=len(dets))
    finally:
        bar.close()
        if writer is not None:
            writer.close()
    if n_frames == 0:
        raise StreamError(f"{src.path}: no frames processed")
    if save_txt:
        atomic_write_text(save_txt, "\n".join(rows) + ("\n" if rows else ""))
    e2e = np.asarray(times["end_to_end_ms"])
    summary = {
        "source": str(src.path), "weights": str(weights), "backend": det.backend, "channels": det.channels,
        "imgsz": list(det.imgsz), "frontend": use_mask, "mask_kind": mask_kind if use_mask else None,
        "frames": n_frames, "detections": n_dets,
        "stages": {k: stats(v) if (k != "frontend_ms" or use_mask) else stats([]) for k, v in times.items()},
        "fps": {"median": round(1e3 / float(np.median(e2e)), 2), "mean": round(1e3 / float(e2e.mean()), 2)},
        "out": str(out) if out else None, "save_txt": str(save_txt) if save_txt else None,
    }
    return summary


# ----------------------------------------------------------------------------------------------------------------
# CLI


def stream_config(params: str | Path = PARAMS_FILE, overrides: Sequence[str] = ()) -> DictConfig:
    """params.yaml (+ dotlist overrides) when present, else the composed defaults of conf/."""
    if Path(params).is_file():
        return load_params(params, overrides)
    cfg = OmegaConf.create(compose_params())
    OmegaConf.set_struct(cfg, True)
    cfg.merge_with_dotlist(list(overrides))
    log.info("%s not found: using the default configuration of conf/", params)
    return cfg


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pipeline.stream --source S --weights W [...]``; exit status 2 on a clear error."""
    p = argparse.ArgumentParser(prog="python -m pipeline.stream", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--source", required=True, help="video file or folder of frames")
    p.add_argument("--weights", required=True, help=".pt, .onnx or .engine")
    p.add_argument("--out", default=None, help="annotated video to write (.mp4 or .avi)")
    p.add_argument("--save-txt", default=None, help="detections in VisDrone-VID/MOT text format (.txt)")
    p.add_argument("--mask", default="auto", choices=MASK_MODES, help="motion front end (default: %(default)s)")
    p.add_argument("--mask-kind", default="dual", choices=MASK_KINDS,
                   help="which mask feeds a 4-channel model (the variant's training mask; default %(default)s)")
    p.add_argument("--conf", type=float, default=0.25, help="confidence threshold (default %(default)s)")
    p.add_argument("--iou", type=float, default=0.7, help="NMS IoU (default %(default)s)")
    p.add_argument("--max-det", type=int, default=300, help="detections per frame (default %(default)s)")
    p.add_argument("--device", default="cpu", help="cpu | cuda[:i] (default %(default)s)")
    p.add_argument("--max-frames", type=int, default=None, help="stop after this many frames")
    p.add_argument("--summary-json", default=None, help="also write the summary as JSON here")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--params", default=PARAMS_FILE, help="params file for masks.* (default: %(default)s)")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="dotlist overrides (e.g. masks.online.max_features=800)")
    args = p.parse_args(argv)
    setup_logging()
    from pipeline.yolo.infer import WeightsError

    try:
        cfg = stream_config(args.params, args.overrides)
        summary = run_stream(args.source, args.weights, cfg, out=args.out, save_txt=args.save_txt, mask=args.mask,
                             mask_kind=args.mask_kind, conf=args.conf, iou=args.iou, max_det=args.max_det,
                             device=args.device, max_frames=args.max_frames, progress=not args.no_progress)
    except (StreamError, WeightsError, ConfigError, DataError) as exc:
        log.error("%s", exc)
        return 2
    log.info("per-stage latency (%s):\n%s", args.source, summary_table(summary))
    if args.summary_json:
        atomic_write_json(args.summary_json, summary)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
