"""The online runtime that the stream and the track stage share: frame sources, and the per-frame loop
front end -> detector -> tracker, run one stage after the other or pipelined.

Sources (:func:`open_source`):
- a video file (anything OpenCV decodes) or a folder of frames (sorted by name; a numeric stem such as VisDrone's
  ``0000001.jpg`` is the frame number, so a gap in the numbers breaks the motion history as in the masks stage);
- a live source: a webcam index (``0``, ``1``, ...) or a URL (``rtsp://``, ``rtmp://``, ``http(s)://``, ``tcp://``,
  ``udp://``, ``file://``). A reader thread keeps only the newest frame, as ultralytics' stream loader does without
  ``buffer``: a frame the loop has not taken when the next one arrives is dropped (``dropped`` counts them), so the
  output never lags behind the camera. Frames are numbered as the loop receives them (1, 2, ...): for the motion front
  end, frame t-1 is the previous frame *processed*, so the motion intervals are in processed frames.

The loop (:class:`OnlineRuntime`): per frame, the online front end (H(t, t-1), the masks), the detector (the mask of
the model's kind when it takes 4 channels), and the tracker when one is given (with H(t, t-1) for BoT-SORT with our
homography). ``pipelined=True`` runs the read and the front end of frame t+1 in a thread while the detector (and the
tracker) run frame t, through a bounded queue; a single producer and a single consumer keep the frames in order,
and every stage is deterministic (RANSAC is seeded per pair), so the outputs are the same as the sequential loop's.
OpenCV and onnxruntime release the GIL in their kernels, which is what lets the two threads overlap.
"""
from __future__ import annotations

import logging
import os
import queue
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

import cv2
import numpy as np

log = logging.getLogger("pipeline.runtime")

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")
URL_PREFIXES = ("rtsp://", "rtmp://", "http://", "https://", "tcp://", "udp://", "file://")
LIVE_READ_FAILURES = 3  # consecutive failed reads that end a live source (a camera unplugged, a stream closed)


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
    dropped: int = 0  # never: a file is read at the loop's pace

    @property
    def name(self) -> str:
        return str(self.path)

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

    def close(self) -> None:
        """Nothing to release (the capture is closed when the iteration ends)."""


class LiveSource:
    """A webcam or a URL read by a background thread that keeps only the newest frame (see the module docstring).

    ``capture`` builds the capture from the index or URL (default ``cv2.VideoCapture``; tests pass a fake).
    """

    def __init__(self, spec: int | str, kind: str, capture: Callable[[Any], Any] | None = None) -> None:
        self.spec, self.kind = spec, kind
        self.cap = (capture or cv2.VideoCapture)(spec)
        what = f"camera {spec}" if kind == "webcam" else str(spec)
        if not self.cap.isOpened():
            raise StreamError(f"--source {spec}: OpenCV cannot open {what} (no such device, unreachable URL or "
                              "unsupported stream)")
        fps = float(self.cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = fps if 0 < fps < 1000 else 30.0
        self.count: int | None = None
        ok, first = self.cap.read()
        if not ok or first is None:
            self.cap.release()
            raise StreamError(f"--source {spec}: {what} opened but delivered no frame")
        self.read = 1  # frames the reader took from the capture
        self.dropped = 0  # frames replaced by a newer one before the loop took them
        self._latest: np.ndarray | None = first
        self._ended = False
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._reader, name=f"reader-{spec}", daemon=True)
        self._thread.start()

    @property
    def name(self) -> str:
        return str(self.spec)

    def _reader(self) -> None:
        fails = 0
        while not self._stop.is_set():
            ok, img = self.cap.read()
            if not ok or img is None:
                fails += 1
                if fails >= LIVE_READ_FAILURES:
                    break
                continue
            fails = 0
            with self._cond:
                self.read += 1
                if self._latest is not None:
                    self.dropped += 1  # stale: a newer frame is here before the loop took this one
                self._latest = img
                self._cond.notify()
        with self._cond:
            self._ended = True
            self._cond.notify_all()

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        n = 0
        while True:
            with self._cond:
                while self._latest is None and not self._ended:
                    self._cond.wait(0.5)
                if self._latest is None:
                    return
                img, self._latest = self._latest, None
            n += 1
            yield n, img

    def close(self) -> None:
        """Stop the reader thread and release the capture."""
        self._stop.set()
        self._thread.join(timeout=5)
        self.cap.release()


def open_source(source: str | int | Path, capture: Callable[[Any], Any] | None = None) -> FrameSource | LiveSource:
    """A :class:`FrameSource` (video file, frame folder) or :class:`LiveSource` (webcam index, URL); clear errors for
    anything else."""
    s = str(source).strip()
    if s.isdigit():
        return LiveSource(int(s), "webcam", capture)
    if s.lower().startswith(URL_PREFIXES):
        return LiveSource(s, "url", capture)
    path = Path(s)
    if not path.exists():
        raise StreamError(f"{path}: no such video file or frame folder (a webcam is an index such as 0, a stream "
                          "a rtsp:// or http(s):// URL)")
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise StreamError(f"{path}: folder holds no frames ({', '.join(IMAGE_SUFFIXES)})")
        stems = [p.stem for p in files]
        if all(st.isdigit() for st in stems):
            numbers = [int(st) for st in stems]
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
# the loop


@dataclass(eq=False)
class FrameResult:
    """One processed frame: its number and image, the detections, the tracks (None without a tracker), the front
    end's result (None without a front end), the stage timings in ms, and ``t_start`` (``time.perf_counter`` when
    its read began: the caller's latency reference)."""

    number: int
    frame: np.ndarray
    dets: Any
    tracks: Any
    frontend: Any
    timings: dict[str, float]
    t_start: float


@dataclass(eq=False)
class _Front:
    number: int
    frame: np.ndarray
    fe: Any
    read_ms: float
    frontend_ms: float
    t_start: float


class _Failure:
    def __init__(self, exc: BaseException) -> None:
        self.exc = exc


_END = object()


class OnlineRuntime:
    """Front end -> detector -> tracker per frame (see the module docstring).

    Args:
        detector: a :class:`pipeline.yolo.infer.Detector`.
        frontend: the online front end (None: no motion at all; then a 4-channel detector cannot run).
        mask_kind: which of the front end's masks feeds a 4-channel detector.
        feed_mask: whether the detector takes the mask (False for a 3-channel detector whose front end runs only for
            the tracker's homography).
        tracker: a :class:`pipeline.yolo.track.Tracker` or None.
        conf, iou, max_det: the detector's operating point.
    """

    def __init__(self, detector: Any, frontend: Any = None, mask_kind: str = "dual", feed_mask: bool = True,
                 tracker: Any = None, conf: float = 0.25, iou: float = 0.7, max_det: int = 300) -> None:
        if tracker is not None and tracker.needs_homography and frontend is None:
            raise StreamError(f"tracker {tracker.name!r} takes the front end's homography, but no front end runs")
        self.detector, self.frontend, self.mask_kind = detector, frontend, mask_kind
        self.feed_mask, self.tracker = feed_mask and frontend is not None, tracker
        self.conf, self.iou, self.max_det = conf, iou, max_det

    def reset(self, stream: str | None = None) -> None:
        """A new sequence: the front end's history and the tracker's tracks are forgotten."""
        if self.frontend is not None:
            self.frontend.reset(stream)
        if self.tracker is not None:
            self.tracker.reset()

    def _front(self, it: Iterator[tuple[int, np.ndarray]]) -> _Front | None:
        t0 = time.perf_counter()
        try:
            number, frame = next(it)
        except StopIteration:
            return None
        t1 = time.perf_counter()
        fe = self.frontend.push(frame, number) if self.frontend is not None else None
        t2 = time.perf_counter()
        return _Front(number, frame, fe, 1e3 * (t1 - t0), 1e3 * (t2 - t1), t0)

    def _back(self, f: _Front) -> FrameResult:
        mask = getattr(f.fe.masks, self.mask_kind) if self.feed_mask else None
        dets = self.detector.detect(f.frame, mask, conf=self.conf, iou=self.iou, max_det=self.max_det)
        timings = {"read_ms": f.read_ms, "frontend_ms": f.frontend_ms, **self.detector.last_timings}
        tracks = None
        if self.tracker is not None:
            H = None
            if self.tracker.needs_homography and f.fe.short.ok:
                from pipeline.yolo.track import homography_to_frame

                H = homography_to_frame(f.fe.short.H, f.fe.proc_shape, f.frame.shape[:2])
            t0 = time.perf_counter()
            tracks = self.tracker.update(dets, f.frame, H)
            timings["tracker_ms"] = 1e3 * (time.perf_counter() - t0)
        return FrameResult(f.number, f.frame, dets, tracks, f.fe, timings, f.t_start)

    def run(self, frames: Iterable[tuple[int, np.ndarray]], pipelined: bool = False, queue_size: int = 2,
            max_frames: int | None = None) -> Iterator[FrameResult]:
        """The processed frames of ``frames`` in order (at most ``max_frames``)."""
        it = iter(frames)
        if not pipelined:
            n = 0
            while max_frames is None or n < max_frames:
                f = self._front(it)
                if f is None:
                    return
                n += 1
                yield self._back(f)
            return
        if queue_size < 1:
            raise StreamError(f"queue size {queue_size}: at least 1")
        q: queue.Queue = queue.Queue(maxsize=queue_size)
        stop = threading.Event()

        def put(item: Any) -> bool:
            while not stop.is_set():
                try:
                    q.put(item, timeout=0.1)
                    return True
                except queue.Full:
                    continue
            return False

        def producer() -> None:
            try:
                n = 0
                while not stop.is_set() and (max_frames is None or n < max_frames):
                    f = self._front(it)
                    if f is None:
                        break
                    n += 1
                    if not put(f):
                        return
            except BaseException as exc:  # noqa: BLE001  handed to the consumer, which raises it in order
                put(_Failure(exc))
                return
            put(_END)

        th = threading.Thread(target=producer, name="stream-front-end", daemon=True)
        th.start()
        try:
            while True:
                item = q.get()
                if item is _END:
                    return
                if isinstance(item, _Failure):
                    raise item.exc
                yield self._back(item)
        finally:
            stop.set()
            th.join(timeout=30)


STAGES = ("read_ms", "frontend_ms", "preprocess_ms", "detector_ms", "postprocess_ms", "tracker_ms", "write_ms",
          "end_to_end_ms", "latency_ms")
COMPUTE = ("frontend_ms", "preprocess_ms", "detector_ms", "postprocess_ms", "tracker_ms")


def thread_split(pipelined: bool, cpus: int | None = None) -> dict[str, int | None]:
    """Threads of the front end (OpenCV) and the detector: pipelined, OpenCV 1 and the detector the other CPUs (at
    least 1); sequential, every CPU for each (None: the libraries' defaults, as in the latency stage)."""
    n = cpus or os.cpu_count() or 1
    if not pipelined:
        return {"opencv": None, "detector": None}
    return {"opencv": 1, "detector": max(1, n - 1)}


def drive(rt: OnlineRuntime, src: Any, pipelined: bool, queue_size: int, max_frames: int | None = None,
          on_frame: Callable[[FrameResult], None] | None = None, bar: Any = None) -> dict[str, Any]:
    """Run ``rt`` over ``src`` (closed at the end), call ``on_frame`` on each result (the outputs: its time is
    ``write_ms``), and return the timings: ``frames``, ``detections``, ``stages`` (per-stage lists of ms: read,
    frontend when it runs, preprocess, detector, postprocess, tracker, write, end_to_end = the compute stages,
    latency = from the start of a frame's read to the end of its outputs) and ``wall_s``."""
    times: dict[str, list[float]] = {k: [] for k in STAGES}
    n_frames = n_dets = 0
    gen = rt.run(src, pipelined=pipelined, queue_size=queue_size, max_frames=max_frames)
    t_begin = time.perf_counter()
    try:
        for res in gen:
            t0 = time.perf_counter()
            if on_frame is not None:
                on_frame(res)
            t1 = time.perf_counter()
            tm = res.timings
            for k in ("read_ms", "frontend_ms", "preprocess_ms", "detector_ms", "postprocess_ms", "tracker_ms"):
                if k in tm and (k != "frontend_ms" or rt.frontend is not None):
                    times[k].append(tm[k])
            times["write_ms"].append(1e3 * (t1 - t0))
            times["end_to_end_ms"].append(sum(tm.get(k, 0.0) for k in COMPUTE))
            times["latency_ms"].append(1e3 * (t1 - res.t_start))
            n_frames += 1
            n_dets += len(res.dets)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(fps=f"{n_frames / max(t1 - t_begin, 1e-6):.1f}", dets=len(res.dets))
    finally:
        wall = time.perf_counter() - t_begin
        src.close()  # first: a live source's reader ends, so the front-end thread is not left waiting for frames
        gen.close()
    return {"frames": n_frames, "detections": n_dets, "stages": times, "wall_s": wall}
