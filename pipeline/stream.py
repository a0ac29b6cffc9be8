"""Online inference, frame by frame, the way it runs on the drone: ORB cascade front end + detector (+ tracker).

    python -m pipeline.stream --source SOURCE --weights models/export/dual_mga/model.onnx \\
        [--out annotated.mp4] [--save-txt detections.txt] [--track bytetrack|botsort|botsort_own_gmc] \\
        [--device cpu|0|cuda:0] [--pipeline|--no-pipeline] [--mask auto|on|off] [--conf 0.25] [key=value ...]

- ``--source``: a video file, a folder of frames, a webcam index (``0``) or a stream URL (``rtsp://``, ``http(s)://``,
  ...): see :mod:`pipeline.runtime` (a live source drops stale frames, as ``yolo predict`` does).
- ``--weights``: ``.pt`` (ultralytics checkpoint, PyTorch), ``.onnx`` (onnxruntime) or ``.engine`` (TensorRT).
  The input channels and the mask kind come from the weights (recorded at train/export time): 4 = colour + motion
  mask, 3 = colour only. ``--mask-kind`` is needed only for weights that do not record it; one that contradicts the
  record is an error.
- ``--device``: ``cpu``, a GPU index (``0``) or ``cuda:0``, as ultralytics spells it; a GPU that the backend cannot
  use is an error, never a silent CPU run.
- ``--mask auto`` (default) runs the online front end exactly when the model takes 4 channels (or the tracker needs
  its homography); ``on``/``off`` force it and a contradiction with the weights is an error.
- The front end is the online one of :func:`pipeline.frontend_config.make_frontend` with the ``masks.*`` settings of
  ``--params`` (params.yaml; the composed defaults of conf/ when absent): ORB, one detection and one match per
  frame, H(t, t-long) by the configured long mode; masks are all zero until the history exists. It computes the one
  mask kind the model reads (its record names it), none for a colour-only model, and nothing else.
- ``--pipeline`` (default): the read and the front end of frame t+1 run in a thread while the detector runs frame t
  (bounded queue of ``--queue`` frames, 2 for files and 1 for live sources, whose queued frames go stale; the same
  outputs in the same order as ``--no-pipeline``). The threads are
  split: OpenCV gets one thread, the detector the others (onnxruntime intra-op / torch threads = CPUs - 1).
  ``--no-pipeline`` runs one stage after the other with every CPU for each (the latency stage's settings).
- ``--track``: ultralytics' ByteTrack or BoT-SORT on the detections (:mod:`pipeline.yolo.track`). ``botsort`` takes
  the front end's H(t, t-1) as its camera-motion compensation (no second motion estimate; the front end then runs
  even for a 3-channel model, whose input stays colour only); ``botsort_own_gmc`` is BoT-SORT with its own GMC.
- ``--out``: annotated video (.mp4 = mp4v, .avi = MJPG), boxes drawn with ultralytics' ``Annotator``. It is
  written to ``.<name>.partial<suffix>`` beside it and moved into place when the stream ends, also on an error,
  Ctrl-C or SIGTERM (then with the frames done so far): an .mp4 is playable only once closed (its index is written
  last), so ``--out`` never names a half-written one; a SIGKILL leaves only the partial file;
  ``--save-txt``: the VisDrone-VID/MOT layout ``frame,target_id,left,top,width,height,score,category,truncation,
  occlusion`` (category = class index + 1; target_id the track id when tracking, else -1; truncation and occlusion
  -1). The file is appended to and flushed after every frame, so a killed run keeps every frame it finished.
- A progress bar shows the rate; at the end the summary is logged (per-stage median / p95 / mean ms: read,
  frontend, preprocess, detector, postprocess, tracker, write; end_to_end = frontend + preprocess + detector +
  postprocess + tracker; latency = from the start of a frame's read to its output written; throughput FPS =
  frames / wall time), and with ``--summary-json`` written as JSON.

A missing or unreadable source, weights of an unsupported kind or that do not load, a bad device and a channel or
mask-kind contradiction are one clear error line and exit status 2.
"""
from __future__ import annotations

import argparse
import logging
import os
import signal
from pathlib import Path
from typing import Any, Sequence

import cv2
import numpy as np
from omegaconf import DictConfig, OmegaConf

from pipeline import contracts
from pipeline.config import PARAMS_FILE, ConfigError, DataError, compose_params, load_params, setup_logging
from pipeline.frontend_config import make_frontend
from pipeline.motion.kinds import KINDS
from pipeline.io import OutputError, atomic_write_json, ensure_dir
from pipeline.runtime import STAGES, OnlineRuntime, StreamError, drive, open_source, thread_split
from pipeline.timing import stats

log = logging.getLogger("pipeline.stream")

MASK_MODES = ("auto", "on", "off")
MASK_KINDS = KINDS  # every registered kind (pipeline.motion.kinds): a model may read any; the front end computes it
TRACKERS = ("bytetrack", "botsort", "botsort_own_gmc")  # pipeline.yolo.track.TRACKERS (kept light: no import)
FOURCC = {".mp4": "mp4v", ".m4v": "mp4v", ".mov": "mp4v", ".avi": "MJPG", ".mkv": "MJPG"}

__all__ = ["StreamError", "open_source", "run_stream", "main", "mot_rows", "resolve_mask_mode", "resolve_mask_kind"]


# ----------------------------------------------------------------------------------------------------------------
# outputs


def mot_rows(frame_number: int, dets: Any, tracks: Any = None) -> list[str]:
    """VisDrone-VID/MOT rows ``frame,id,left,top,width,height,score,category,-1,-1`` (category = class + 1): one per
    confirmed track (its id and box) when ``tracks`` is given, else one per detection with id -1."""
    rows = []
    if tracks is not None:
        for (x1, y1, x2, y2), tid, s, c in zip(tracks.boxes, tracks.ids, tracks.scores, tracks.classes):
            rows.append(f"{frame_number},{int(tid)},{x1:.1f},{y1:.1f},{x2 - x1:.1f},{y2 - y1:.1f},{s:.4f},"
                        f"{int(c) + 1},-1,-1")
        return rows
    for (x1, y1, x2, y2), s, c in zip(dets.boxes, dets.scores, dets.classes):
        rows.append(f"{frame_number},-1,{x1:.1f},{y1:.1f},{x2 - x1:.1f},{y2 - y1:.1f},{s:.4f},{int(c) + 1},-1,-1")
    return rows


class RowsFile:
    """The detections text file, written frame by frame: truncated at the start, then each frame's rows appended
    in one write and flushed, so a killed run leaves every finished frame, each line complete. (Deliberately not the
    temp-file + rename of the other outputs: keeping what was done is the point.)"""

    def __init__(self, path: Path) -> None:
        if path.suffix.lower() != ".txt":
            raise StreamError(f"--save-txt {path}: expected a .txt file")
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.fh = path.open("w", encoding="utf-8")
        self.rows = 0

    def write(self, rows: Sequence[str]) -> None:
        if rows:
            self.fh.write("".join(r + "\n" for r in rows))
            self.fh.flush()
            self.rows += len(rows)

    def close(self) -> None:
        self.fh.close()


class VideoOut:
    """Annotated video writer; the size is fixed by the first frame (later frames are resized to it). Frames go to a
    partial file beside ``path`` (same suffix: OpenCV picks the container by it), moved to ``path`` by close()."""

    def __init__(self, path: Path, fps: float) -> None:
        code = FOURCC.get(path.suffix.lower())
        if code is None:
            raise StreamError(f"{path}: unsupported video suffix; use one of {sorted(FOURCC)}")
        ensure_dir(path.parent)
        self.path, self.fps, self.code, self.writer, self.size = path, fps, code, None, None
        self.partial = path.parent / f".{path.stem}.partial{path.suffix}"

    def write(self, img: np.ndarray) -> None:
        if self.writer is None:
            self.size = (img.shape[1], img.shape[0])
            self.writer = cv2.VideoWriter(str(self.partial), cv2.VideoWriter_fourcc(*self.code), self.fps, self.size)
            if not self.writer.isOpened():
                raise StreamError(f"{self.path}: OpenCV cannot write a {self.code} video here")
        if (img.shape[1], img.shape[0]) != self.size:
            img = cv2.resize(img, self.size, interpolation=cv2.INTER_AREA)
        self.writer.write(img)

    def close(self) -> None:
        """Finish the container (an .mp4 writes its index here) and move it into place."""
        if self.writer is not None:
            self.writer.release()
            self.writer = None
            os.replace(self.partial, self.path)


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
    lines.append(f"frames {summary['frames']} (dropped by the live reader: {summary['dropped']}), detections "
                 f"{summary['detections']}, throughput {summary['throughput_fps']} FPS "
                 f"({'pipelined' if summary['pipelined'] else 'sequential'}), 1000 / end-to-end ms {f['median']} "
                 f"(median), backend {summary['backend']}, front end {'on' if summary['frontend'] else 'off'}"
                 + (f", tracker {summary['tracker']}" if summary.get("tracker") else ""))
    return "\n".join(lines)


def resolve_mask_mode(mode: str, channels: int, weights: Path) -> bool:
    """Whether the mask feeds the detector, checked against the model's channels (ChannelMismatchError otherwise)."""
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


def resolve_mask_kind(given: str | None, recorded: str | None, channels: int, weights: Path) -> str | None:
    """The mask that feeds the model: the one its weights record; ``given`` (``--mask-kind``) only fills in for
    weights without a record, and one that contradicts the record (or a colour-only model) is an error."""
    from pipeline.yolo.infer import ChannelMismatchError

    if given is not None and given not in MASK_KINDS:
        raise StreamError(f"--mask-kind {given!r}: expected one of {MASK_KINDS}")
    if channels != 4:
        if given is not None:
            raise ChannelMismatchError(f"{weights}: --mask-kind {given}, but the model takes {channels} channels "
                                       "(colour only, no mask); drop --mask-kind")
        return None
    if recorded is not None:
        contracts.refuse_oracle(recorded, weights)
        if recorded not in MASK_KINDS:
            raise StreamError(f"{weights}: trained on {recorded!r} masks, which the front end does not compute "
                              f"(registered kinds: {list(MASK_KINDS)}, pipeline/motion/kinds.py)")
        if given is not None and given != recorded:
            raise ChannelMismatchError(f"{weights}: --mask-kind {given}, but the weights were trained on {recorded} "
                                       "masks (recorded in the file); drop --mask-kind")
        return recorded
    if given is None:
        log.warning("%s records no mask kind (weights from before the record): using dual masks; pass "
                    "--mask-kind if the model was trained on another", weights)
        return "dual"
    return given


def run_stream(
    source: str | Path,
    weights: str | Path,
    cfg: DictConfig,
    out: str | Path | None = None,
    save_txt: str | Path | None = None,
    mask: str = "auto",
    mask_kind: str | None = None,
    conf: float = 0.25,
    iou: float = 0.7,
    max_det: int = 300,
    device: str = "cpu",
    max_frames: int | None = None,
    progress: bool | None = None,
    pipelined: bool = True,
    queue_size: int | None = None,
    track: str | None = None,
    threads: dict[str, int | None] | None = None,
    capture: Any = None,
    detector: Any = None,
) -> dict[str, Any]:
    """Run the detector (and the tracker) on every frame of ``source``; returns the summary (see
    :func:`summary_table`). ``threads``: ``{"opencv", "detector"}`` (default :func:`thread_split`); ``capture``:
    the capture factory of a live source; ``detector``: an already loaded detector instead of ``weights`` (tests,
    benchmarks)."""
    from pipeline.yolo.infer import load_detector

    if track is not None and track not in TRACKERS:
        raise StreamError(f"--track {track!r}: expected one of {TRACKERS}")
    if save_txt is not None and Path(save_txt).suffix.lower() != ".txt":
        raise StreamError(f"--save-txt {save_txt}: expected a .txt file")
    threads = thread_split(pipelined) if threads is None else threads
    det = detector if detector is not None else load_detector(weights, device=device, threads=threads["detector"])
    feed = resolve_mask_mode(mask, det.channels, Path(weights))
    kind = resolve_mask_kind(mask_kind, det.mask_kind, det.channels, Path(weights))
    tracker = None
    if track is not None:
        from pipeline.yolo.track import Tracker

        tracker = Tracker(track)
    use_frontend = feed or (tracker is not None and tracker.needs_homography)
    # the front end computes the one kind the model reads (none for a colour-only model's tracker), nothing else
    frontend = make_frontend(cfg, "online", stream=str(source), kinds=[kind] if feed else []) if use_frontend else None
    rt = OnlineRuntime(det, frontend, kind or "dual", feed, tracker, conf, iou, max_det)
    src = open_source(source, capture)
    try:
        writer = VideoOut(Path(out), src.fps) if out else None
        rows = RowsFile(Path(save_txt)) if save_txt else None
    except BaseException:
        src.close()  # a live source's reader thread must not outlive a failed start
        raise
    if queue_size is None:  # a live frame waiting in the queue goes stale too: keep one there
        queue_size = 1 if src.kind in ("webcam", "url") else 2
    cv_threads = cv2.getNumThreads()
    if threads["opencv"] is not None:
        cv2.setNumThreads(int(threads["opencv"]))
    total = src.count if max_frames is None else min(src.count or max_frames, max_frames)
    from tqdm import tqdm

    bar = tqdm(total=total, desc=f"stream {Path(src.name).name or src.name}", unit="frame",
               disable=None if progress is None else not progress)  # None: tqdm's own rule (off without a TTY)

    def outputs(res: Any) -> None:
        if rows is not None:
            rows.write(mot_rows(res.number, res.dets, res.tracks))
        if writer is not None:
            from pipeline.yolo.annotate import annotate

            t = res.tracks
            d = res.dets
            writer.write(annotate(res.frame, t.boxes, t.classes, t.scores, det.names, t.ids) if t is not None
                         else annotate(res.frame, d.boxes, d.classes, d.scores, det.names))

    try:
        run = drive(rt, src, pipelined, queue_size, max_frames, outputs, bar)
    finally:
        bar.close()
        if writer is not None:
            writer.close()
        if rows is not None:
            rows.close()
        cv2.setNumThreads(cv_threads)
    n_frames, n_dets, times, wall = run["frames"], run["detections"], run["stages"], run["wall_s"]
    if n_frames == 0:
        raise StreamError(f"{src.name}: no frames processed")
    e2e = np.asarray(times["end_to_end_ms"])
    summary = {
        "source": src.name, "source_kind": src.kind, "weights": str(weights), "backend": det.backend,
        "device": det.device, "channels": det.channels, "imgsz": list(det.imgsz), "frontend": use_frontend,
        "mask_fed": feed, "mask_kind": kind if feed else None,
        "frontend_kinds": list(frontend.params.kinds.names) if frontend is not None else [], "tracker": track,
        "pipelined": bool(pipelined), "queue": int(queue_size) if pipelined else None,
        "threads": {"opencv": cv2.getNumThreads() if threads["opencv"] is None else threads["opencv"],
                    "detector": det.settings},
        "frames": n_frames, "dropped": int(getattr(src, "dropped", 0)), "detections": n_dets,
        "rows": rows.rows if rows is not None else None,
        "stages": {k: stats(v) for k, v in times.items()},
        "throughput_fps": round(n_frames / wall, 2) if wall > 0 else None, "wall_s": round(wall, 3),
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


def _terminate(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pipeline.stream --source S --weights W [...]``; exit status 2 on a clear error."""
    p = argparse.ArgumentParser(prog="python -m pipeline.stream", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--source", required=True,
                   help="video file, folder of frames, webcam index (0) or stream URL (rtsp://, http(s)://, ...)")
    p.add_argument("--weights", required=True, help=".pt, .onnx or .engine")
    p.add_argument("--out", default=None, help="annotated video to write (.mp4 or .avi)")
    p.add_argument("--save-txt", default=None,
                   help="detections (or tracks) in VisDrone-VID/MOT text format (.txt), flushed per frame")
    p.add_argument("--track", default=None, choices=TRACKERS,
                   help="track with ultralytics' ByteTrack / BoT-SORT (botsort: our homography as its GMC)")
    p.add_argument("--mask", default="auto", choices=MASK_MODES, help="motion mask into the model (default: %(default)s)")
    p.add_argument("--mask-kind", default=None, choices=MASK_KINDS,
                   help="mask of a 4-channel model whose weights do not record it (default: the recorded one)")
    p.add_argument("--conf", type=float, default=None,
                   help="confidence threshold (default 0.25, 0.1 with --track as in `yolo track`)")
    p.add_argument("--iou", type=float, default=0.7, help="NMS IoU (default %(default)s)")
    p.add_argument("--max-det", type=int, default=300, help="detections per frame (default %(default)s)")
    p.add_argument("--device", default="cpu", help="cpu | 0 | cuda:0 (default %(default)s)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--pipeline", dest="pipeline", action="store_true", default=True,
                   help="front end of frame t+1 while the detector runs frame t (default)")
    g.add_argument("--no-pipeline", dest="pipeline", action="store_false", help="one stage after the other")
    p.add_argument("--queue", type=int, default=None,
                   help="frames queued between the two threads (default: 2 for files, 1 for live sources)")
    p.add_argument("--max-frames", type=int, default=None, help="stop after this many frames")
    p.add_argument("--summary-json", default=None, help="also write the summary as JSON here")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--params", default=PARAMS_FILE, help="params file for masks.* (default: %(default)s)")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="dotlist overrides (e.g. masks.online.max_features=800)")
    args = p.parse_args(argv)
    setup_logging()
    from pipeline.yolo.infer import WeightsError

    conf = args.conf if args.conf is not None else (0.1 if args.track else 0.25)
    old_term = signal.signal(signal.SIGTERM, _terminate)  # a `kill` closes the outputs like Ctrl-C does
    try:
        cfg = stream_config(args.params, args.overrides)
        summary = run_stream(args.source, args.weights, cfg, out=args.out, save_txt=args.save_txt, mask=args.mask,
                             mask_kind=args.mask_kind, conf=conf, iou=args.iou, max_det=args.max_det,
                             device=args.device, max_frames=args.max_frames, progress=not args.no_progress,
                             pipelined=args.pipeline, queue_size=args.queue, track=args.track)
    except (StreamError, WeightsError, ConfigError, DataError, OutputError) as exc:
        log.error("%s", exc)
        return 2
    except KeyboardInterrupt:  # Ctrl-C on a camera: what was written stays (the text file is flushed per frame)
        log.warning("interrupted")
        return 130
    finally:
        signal.signal(signal.SIGTERM, old_term)
    log.info("per-stage latency (%s):\n%s", args.source, summary_table(summary))
    if args.summary_json:
        atomic_write_json(args.summary_json, summary)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
