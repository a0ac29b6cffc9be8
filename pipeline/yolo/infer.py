"""Backend-agnostic detector: ``.pt`` (PyTorch), ``.onnx`` (onnxruntime), ``.engine`` (TensorRT, where available).

One frame in, boxes in the frame's own pixel coordinates out, identically for every backend:

    det = load_detector("models/export/dual_mga/model.onnx")
    dets = det(frame_bgr, mask)          # mask: (H, W) uint8 0/255 at the frame size; None for a 3-channel model
    dets.boxes, dets.scores, dets.classes

Pre-processing (:func:`letterbox`, :meth:`Detector.preprocess`) mirrors training and validation, through the one
channel-aware letterbox of the project (:class:`pipeline.yolo.data.ChannelAwareLetterBox`, the one validation uses):
- the frame (and its mask) is resized so that its long side fits the model size (``INTER_AREA`` when shrinking, as
  pack does; ``INTER_LINEAR`` when enlarging), then padded to the model size centred, with the fill the model was
  trained with, read from its input record (:mod:`pipeline.yolo.record`: channels, mask kind, pad fill, size, in
  the checkpoint and in the ONNX metadata); weights without a recorded fill get :func:`pipeline.contracts.pad_fill`
  (114 in the colour channels, 0 in the motion channel);
- channel order as the model was trained: a 3-channel model gets RGB (ultralytics flips exactly-3-channel images),
  a 4-channel model gets B, G, R, M (ultralytics does not flip other channel counts; see pipeline/yolo/model.py);
- float32 in [0, 1], NCHW, batch 1.

Post-processing is one numpy NMS (:func:`non_max_suppression`, the semantics of ultralytics'
``ops.non_max_suppression`` for a detect head: best class per anchor, score > conf, class-aware greedy NMS at
``iou``, at most ``max_det``), so every backend gives detections through the same code.

Errors: a file of an unknown kind or one that does not load raises :class:`WeightsError`; a mask given to a
3-channel model, or none given to a 4-channel one, raises :class:`ChannelMismatchError`.
"""
from __future__ import annotations

import ast
import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pipeline.yolo.record import InputRecord, RecordError, read_input_record

log = logging.getLogger(__name__)

WEIGHT_SUFFIXES = {".pt": "torch", ".onnx": "onnxruntime", ".engine": "tensorrt"}
BACKENDS = tuple(WEIGHT_SUFFIXES.values())
MAX_WH = 7680  # class offset of the class-aware NMS (ultralytics' value)


class WeightsError(ValueError):
    """A weights file that is missing, of an unsupported kind, or that its backend cannot load."""


class ChannelMismatchError(WeightsError):
    """The model's input channels do not match what the caller feeds (mask given to RGB weights or vice versa)."""


class DeviceError(WeightsError):
    """A ``--device`` that is not a device name, or names a GPU that this machine or backend cannot use."""


def parse_device(device: str | int | None) -> str:
    """ultralytics' device spellings -> ``'cpu'`` or ``'cuda:<i>'``.

    ``cpu``; ``0`` / ``1`` / ``0,1`` (GPU index; the first of a list: one stream runs on one GPU); ``cuda`` (GPU 0);
    ``cuda:1``. Anything else (``mps``, ``gpu``, ``-1``) is a :class:`DeviceError`. Availability is checked by the
    backend that loads the weights.
    """
    s = ("cpu" if device is None else str(device)).strip().lower().replace(" ", "")
    if s in ("", "cpu"):
        return "cpu"
    idx = "0" if s == "cuda" else s.removeprefix("cuda:").split(",")[0]
    if not idx.isdigit():
        raise DeviceError(f"--device {device!r}: expected cpu, a GPU index (0, 1, ...), cuda or cuda:<i>")
    return f"cuda:{int(idx)}"


def _check_torch_gpu(device: str, weights: Path) -> None:
    import torch

    if not torch.cuda.is_available():
        raise DeviceError(f"{weights}: --device {device}, but torch sees no CUDA GPU here; use --device cpu")
    i = int(device.split(":")[1])
    if i >= torch.cuda.device_count():
        raise DeviceError(f"{weights}: --device {device}, but torch sees {torch.cuda.device_count()} GPU(s); "
                          "use a smaller index or --device cpu")


def ort_settings(threads: int | None = None, spinning: bool = False) -> dict[str, Any]:
    """The onnxruntime session settings of every timed or streamed run (the stream and the latency stage build their
    sessions from this one function, so their numbers are comparable): ``intra_op_num_threads`` (default: all CPUs),
    ``inter_op_num_threads`` 1, sequential execution, and whether idle worker threads spin."""
    return {"intra_op_num_threads": int(threads or os.cpu_count() or 1), "inter_op_num_threads": 1,
            "execution_mode": "sequential", "allow_spinning": bool(spinning)}


def ort_session_options(settings: dict[str, Any]) -> Any:
    """An ``onnxruntime.SessionOptions`` from :func:`ort_settings`."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = int(settings["intra_op_num_threads"])
    opts.inter_op_num_threads = int(settings["inter_op_num_threads"])
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    if not settings["allow_spinning"]:  # idle worker threads sleep instead of spinning (else they steal the CPU from
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")  # the next stage, e.g. the front end)
    return opts


# ----------------------------------------------------------------------------------------------------------------
# Pre- and post-processing (numpy only)


@dataclass(frozen=True)
class LetterboxInfo:
    """How a frame of ``shape`` (h, w) was placed on the model canvas ``new_shape`` (h, w).

    ``gain``: resize factor; ``pad``: (left, top) padding in canvas pixels.
    """

    shape: tuple[int, int]
    new_shape: tuple[int, int]
    gain: float
    pad: tuple[int, int]
    gain_xy: tuple[float, float] | None = None  # a stretched frame (RT-DETR's scale_fill): one gain per axis

    def to_frame(self, boxes: np.ndarray) -> np.ndarray:
        """Map xyxy boxes from canvas to frame pixel coordinates (clipped to the frame)."""
        b = np.asarray(boxes, np.float32).copy()
        if b.size == 0:
            return b.reshape(0, 4)
        b[:, [0, 2]] -= self.pad[0]
        b[:, [1, 3]] -= self.pad[1]
        gx, gy = self.gain_xy or (self.gain, self.gain)
        b[:, [0, 2]] /= gx
        b[:, [1, 3]] /= gy
        h, w = self.shape
        b[:, [0, 2]] = b[:, [0, 2]].clip(0, w)
        b[:, [1, 3]] = b[:, [1, 3]].clip(0, h)
        return b


def letterbox(
    image: np.ndarray,
    new_shape: tuple[int, int],
    fill: tuple[int, ...] | None = None,
    interpolation: int | None = None,
    scale_fill: bool = False,
) -> tuple[np.ndarray, LetterboxInfo]:
    """``image`` (H, W[, C]) uint8 letterboxed to ``new_shape`` (h, w) by :class:`ChannelAwareLetterBox`, and where
    it was placed.

    ``fill``: one value per channel (default :func:`pipeline.contracts.pad_fill`). ``interpolation``: default
    ``INTER_AREA`` when shrinking (what a large frame needs to avoid aliasing, and what pack uses) and
    ``INTER_LINEAR`` when enlarging. ``auto=False``, centred: a frame already at the model's long side is padded
    exactly as in validation.
    """
    from pipeline.contracts import pad_fill
    from pipeline.yolo.data import ChannelAwareLetterBox

    if image.ndim == 2:
        image = image[:, :, None]
    h0, w0, c = image.shape
    nh, nw = int(new_shape[0]), int(new_shape[1])
    fill = tuple(pad_fill(c)) if fill is None else tuple(int(v) for v in fill)
    if len(fill) != c:
        raise ValueError(f"fill has {len(fill)} values for a {c}-channel image")
    if interpolation is None:
        interpolation = cv2.INTER_AREA if min(nh / h0, nw / w0) < 1 else cv2.INTER_LINEAR
    lb = ChannelAwareLetterBox((nh, nw), auto=False, scale_fill=scale_fill, scaleup=True, center=True,
                               interpolation=interpolation, fill=fill)
    labels = {"img": np.ascontiguousarray(image)}
    params = lb.get_params(labels)
    out = lb.apply_image(labels, params)["img"]
    if out.ndim == 2:
        out = out[:, :, None]
    rx, ry = (float(r) for r in params["ratio"])
    return np.ascontiguousarray(out), LetterboxInfo((h0, w0), (nh, nw), rx, (int(params["left"]), int(params["top"])),
                                                   (rx, ry) if scale_fill else None)


def xywh2xyxy(x: np.ndarray) -> np.ndarray:
    """Centre-size boxes to corner boxes."""
    y = np.empty_like(x)
    y[:, 0] = x[:, 0] - x[:, 2] / 2
    y[:, 1] = x[:, 1] - x[:, 3] / 2
    y[:, 2] = x[:, 0] + x[:, 2] / 2
    y[:, 3] = x[:, 1] + x[:, 3] / 2
    return y


def nms_boxes(boxes: np.ndarray, scores: np.ndarray, iou: float) -> np.ndarray:
    """Greedy NMS: indices of the kept boxes, highest score first (torchvision.ops.nms semantics)."""
    order = np.argsort(-scores, kind="stable")
    x1, y1, x2, y2 = boxes[:, 0], boxes[:, 1], boxes[:, 2], boxes[:, 3]
    areas = (x2 - x1).clip(0) * (y2 - y1).clip(0)
    keep = []
    while order.size:
        i = order[0]
        keep.append(i)
        if order.size == 1:
            break
        rest = order[1:]
        iw = (np.minimum(x2[i], x2[rest]) - np.maximum(x1[i], x1[rest])).clip(0)
        ih = (np.minimum(y2[i], y2[rest]) - np.maximum(y1[i], y1[rest])).clip(0)
        inter = iw * ih
        ov = inter / (areas[i] + areas[rest] - inter + 1e-9)
        order = rest[ov <= iou]
    return np.asarray(keep, np.int64)


@dataclass(frozen=True, eq=False)
class Detections:
    """Detections of one frame: ``boxes`` (N, 4) xyxy float32 pixels, ``scores`` (N,), ``classes`` (N,) int."""

    boxes: np.ndarray
    scores: np.ndarray
    classes: np.ndarray

    def __len__(self) -> int:
        return int(self.scores.shape[0])

    @staticmethod
    def empty() -> "Detections":
        return Detections(np.zeros((0, 4), np.float32), np.zeros(0, np.float32), np.zeros(0, np.int64))


def non_max_suppression(
    pred: np.ndarray, conf: float = 0.25, iou: float = 0.7, max_det: int = 300, max_nms: int = 30000
) -> Detections:
    """NMS of one raw detect-head output (4 + nc, N) or (1, 4 + nc, N): xywh + class scores per anchor.

    Same rules as ultralytics' ``ops.non_max_suppression`` (single label, not agnostic): best class per anchor,
    keep score > ``conf``, at most ``max_nms`` candidates by score, class-aware greedy NMS, ``max_det`` kept.
    Boxes stay in canvas coordinates.
    """
    p = np.asarray(pred, np.float32)
    if p.ndim == 3:
        if p.shape[0] != 1:
            raise ValueError(f"batch of {p.shape[0]}: call once per image")
        p = p[0]
    p = p.T  # (N, 4 + nc)
    cls_scores = p[:, 4:]
    j = cls_scores.argmax(1)
    s = cls_scores[np.arange(p.shape[0]), j]
    keep = s > conf
    if not keep.any():
        return Detections.empty()
    boxes, s, j = xywh2xyxy(p[keep, :4]), s[keep], j[keep]
    if s.size > max_nms:
        top = np.argsort(-s, kind="stable")[:max_nms]
        boxes, s, j = boxes[top], s[top], j[top]
    k = nms_boxes(boxes + (j[:, None] * MAX_WH).astype(np.float32), s, iou)[:max_det]
    return Detections(boxes[k], s[k], j[k].astype(np.int64))


# ----------------------------------------------------------------------------------------------------------------
# Backends


@dataclass(eq=False)
class Detector:
    """A loaded model: ``backend`` name, input ``channels`` (3 or 4), model size ``imgsz`` (h, w), class ``names``.

    Call it on a BGR frame (and a mask for a 4-channel model). ``last_timings`` holds the milliseconds of the
    last call: ``preprocess_ms``, ``detector_ms`` (the network, incl. host/device copies), ``postprocess_ms``.
    ``mask_kind``: the motion mask the model was trained on (``short`` | ``long`` | ``dual``) as recorded in the
    checkpoint (``model.yaml["mask_kind"]``) or the ONNX metadata at train/export time; None for a 3-channel model
    or weights that predate the record. ``settings``: the backend's thread settings (onnxruntime: ort_settings).
    """

    weights: Path
    backend: str
    channels: int
    imgsz: tuple[int, int]
    names: dict[int, str]
    device: str = "cpu"
    last_timings: dict[str, float] = field(default_factory=dict)
    mask_kind: str | None = None
    settings: dict[str, Any] = field(default_factory=dict)
    head: str = "yolo"
    pad_fill: tuple[int, ...] | None = None  # the recorded training fill; None: channel-aware (older weights)  # yolo: (1, 4 + nc, anchors), NMS needed | rtdetr: (1, queries, 6) top-k, normalised, no NMS

    # -- subclasses implement `forward`
    def forward(self, x: np.ndarray) -> np.ndarray:
        """Raw head output of a preprocessed input (1, C, h, w) float32: (1, 4 + nc, N) for a YOLO head, (1, k, 6)
        ``[cx, cy, w, h, score, class]`` normalised for RT-DETR's decoder."""
        raise NotImplementedError

    def decode(self, raw: np.ndarray, conf: float, iou: float, max_det: int) -> Detections:
        """Detections on the model canvas: ultralytics' NMS rules for a YOLO head; RT-DETR's own top-k (score >
        conf, at most max_det, no NMS, as its predictor does)."""
        if self.head == "yolo":
            return non_max_suppression(raw, conf, iou, max_det)
        r = np.asarray(raw, np.float32).reshape(-1, 6)
        h, w = self.imgsz
        keep = r[:, 4] > conf
        r = r[keep][np.argsort(-r[keep][:, 4], kind="stable")][:max_det]
        boxes = xywh2xyxy(r[:, :4] * np.array([w, h, w, h], np.float32))
        return Detections(boxes, r[:, 4].copy(), r[:, 5].astype(np.int64))

    def parts(self, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(boxes in canvas pixels, scores) of a raw output, per anchor or query: what the parity check compares."""
        if self.head == "yolo":
            r = np.asarray(raw, np.float32)[0]
            return r[:4].T, r[4:].T
        r = np.asarray(raw, np.float32).reshape(-1, 6)
        h, w = self.imgsz
        return r[:, :4] * np.array([w, h, w, h], np.float32), r[:, 4:5]

    def check_mask(self, has_mask: bool) -> None:
        """Raise :class:`ChannelMismatchError` when a mask is (not) given to a 3- (4-)channel model."""
        if self.channels == 4 and not has_mask:
            raise ChannelMismatchError(
                f"{self.weights}: a 4-channel (colour + motion) model needs a motion mask per frame; run it with "
                "the motion front end (pipeline.stream --mask auto|on), or use 3-channel (rgb) weights"
            )
        if self.channels == 3 and has_mask:
            raise ChannelMismatchError(
                f"{self.weights}: a 3-channel (colour-only) model cannot take a motion mask; drop --mask on or "
                "use weights of a motion variant (4 channels)"
            )
        if self.channels not in (3, 4):
            raise ChannelMismatchError(f"{self.weights}: {self.channels} input channels; expected 3 or 4")

    def preprocess(self, frame: np.ndarray, mask: np.ndarray | None = None) -> tuple[np.ndarray, LetterboxInfo]:
        """Letterboxed (1, C, h, w) float32 input in [0, 1] and the placement (see the module docstring)."""
        if not isinstance(frame, np.ndarray) or frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(f"expected a BGR uint8 (H, W, 3) frame, got {getattr(frame, 'shape', type(frame))}")
        self.check_mask(mask is not None)
        if mask is not None:
            if mask.shape[:2] != frame.shape[:2] or mask.dtype != np.uint8:
                raise ValueError(f"mask {mask.shape} {mask.dtype} does not match the frame {frame.shape} (uint8)")
            img = np.dstack([frame, mask.reshape(frame.shape[:2])])  # B, G, R, M
        else:
            img = frame[:, :, ::-1]  # a 3-channel model was trained on RGB
        # RT-DETR is trained and validated on frames stretched to the square (ultralytics' scale_fill)
        canvas, info = letterbox(np.ascontiguousarray(img), self.imgsz, fill=self.pad_fill,
                                 scale_fill=self.head == "rtdetr")
        x = canvas.transpose(2, 0, 1)[None].astype(np.float32) / 255.0
        return np.ascontiguousarray(x), info

    def detect(
        self,
        frame: np.ndarray,
        mask: np.ndarray | None = None,
        conf: float = 0.25,
        iou: float = 0.7,
        max_det: int = 300,
    ) -> Detections:
        """Detections of one frame in its pixel coordinates; timings in :attr:`last_timings`."""
        t0 = time.perf_counter()
        x, info = self.preprocess(frame, mask)
        t1 = time.perf_counter()
        raw = self.forward(x)
        t2 = time.perf_counter()
        d = self.decode(raw, conf, iou, max_det)
        d = Detections(info.to_frame(d.boxes), d.scores, d.classes)
        t3 = time.perf_counter()
        self.last_timings = {"preprocess_ms": 1e3 * (t1 - t0), "detector_ms": 1e3 * (t2 - t1),
                             "postprocess_ms": 1e3 * (t3 - t2)}
        return d

    __call__ = detect

    def describe(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {"weights": str(self.weights), "backend": self.backend, "channels": self.channels,
                "imgsz": list(self.imgsz), "device": self.device, "mask_kind": self.mask_kind,
                "pad_fill": None if self.pad_fill is None else list(self.pad_fill), "settings": dict(self.settings)}


def _imgsz(v: Any) -> tuple[int, int]:
    if isinstance(v, str):
        v = ast.literal_eval(v)
    if isinstance(v, (int, float)):
        return int(v), int(v)
    v = list(v)
    return (int(v[0]), int(v[0])) if len(v) == 1 else (int(v[0]), int(v[1]))


def _names(v: Any, nc: int | None = None) -> dict[int, str]:
    if isinstance(v, str):
        try:
            v = ast.literal_eval(v)
        except (ValueError, SyntaxError):
            v = None
    if isinstance(v, dict):
        return {int(k): str(n) for k, n in v.items()}
    if isinstance(v, (list, tuple)):
        return dict(enumerate(map(str, v)))
    return {i: f"class{i}" for i in range(nc or 0)}


@dataclass(eq=False)
class TorchDetector(Detector):
    """A ``.pt`` ultralytics checkpoint run with PyTorch (fused, FP32, eval)."""

    model: Any = None

    def forward(self, x: np.ndarray) -> np.ndarray:
        import torch

        with torch.inference_mode():
            t = torch.from_numpy(x).to(self.device)
            y = self.model(t)
            y = y[0] if isinstance(y, (list, tuple)) else y
            return y.float().cpu().numpy()


@dataclass(eq=False)
class OnnxDetector(Detector):
    """An ONNX file run with onnxruntime (CUDA provider when present and requested, else CPU)."""

    session: Any = None
    input_name: str = "images"

    def forward(self, x: np.ndarray) -> np.ndarray:
        return self.session.run(None, {self.input_name: x})[0]


@dataclass(eq=False)
class TensorRTDetector(Detector):
    """A serialized TensorRT engine (ultralytics' metadata header optional), run through ultralytics' backend."""

    engine: Any = None

    def forward(self, x: np.ndarray) -> np.ndarray:
        import torch

        t = torch.from_numpy(x).to(self.engine.device)
        if self.engine.fp16:
            t = t.half()
        y = self.engine.forward(t)
        y = y[0] if isinstance(y, (list, tuple)) else y
        torch.cuda.synchronize(self.engine.device)
        return y.float().cpu().numpy()


def _record(values: Any, path: Path, channels: int | None = None, imgsz: Any = None) -> InputRecord:
    """The input record stored in ``path`` (:mod:`pipeline.yolo.record`), a WeightsError when unreadable."""
    try:
        return read_input_record(values or {}, path, channels, imgsz)
    except RecordError as exc:
        raise WeightsError(str(exc)) from None


def _load_torch(path: Path, device: str, threads: int | None = None) -> TorchDetector:
    import pipeline.yolo  # noqa: F401  offline switches + MGA registration before unpickling
    from ultralytics.nn.tasks import load_checkpoint

    if device != "cpu":
        _check_torch_gpu(device, path)
    if threads:
        import torch

        torch.set_num_threads(int(threads))
    try:
        model, ckpt = load_checkpoint(str(path), device=device, fuse=True)
    except Exception as exc:  # noqa: BLE001  a corrupt file, a non-checkpoint pickle, a missing class
        raise WeightsError(f"{path}: not a loadable ultralytics checkpoint ({type(exc).__name__}: {exc})") from exc
    model.eval()
    args = ckpt.get("train_args") or {}
    rec = _record(getattr(model, "yaml", {}), path, 3)
    # the size training ended with (ultralytics may round the requested one to the stride), else the record's
    imgsz = _imgsz(args["imgsz"]) if args.get("imgsz") else (rec.imgsz or _imgsz(640))
    nc = int(getattr(model, "nc", 0) or 0)
    import torch

    from ultralytics.nn.tasks import RTDETRDetectionModel

    head = "rtdetr" if isinstance(model, RTDETRDetectionModel) else "yolo"
    return TorchDetector(path, "torch", rec.channels, imgsz, _names(getattr(model, "names", None), nc), device,
                         mask_kind=rec.mask_kind, settings={"torch_threads": torch.get_num_threads()}, model=model,
                         head=head, pad_fill=rec.pad_fill)


def _load_onnx(path: Path, device: str, threads: int | None, spinning: bool = False) -> OnnxDetector:
    import onnxruntime as ort

    settings = ort_settings(threads, spinning)
    opts = ort_session_options(settings)
    providers: list[Any] = ["CPUExecutionProvider"]
    if device != "cpu":
        if "CUDAExecutionProvider" not in ort.get_available_providers():
            raise DeviceError(f"{path}: --device {device}, but this onnxruntime has no CUDA provider "
                              f"({ort.get_available_providers()}); install onnxruntime-gpu or use --device cpu")
        providers.insert(0, ("CUDAExecutionProvider", {"device_id": int(device.split(":")[1])}))
    try:
        sess = ort.InferenceSession(str(path), sess_options=opts, providers=providers)
    except Exception as exc:  # noqa: BLE001  onnxruntime raises its own exception types
        raise WeightsError(f"{path}: onnxruntime cannot load it ({type(exc).__name__}: {exc})") from exc
    inp = sess.get_inputs()[0]
    meta = sess.get_modelmeta().custom_metadata_map
    shape = list(inp.shape)
    if len(shape) != 4:
        raise WeightsError(f"{path}: input {inp.name!r} has shape {shape}; expected (1, C, H, W)")
    channels = shape[1] if isinstance(shape[1], int) else int(meta.get("channels", 3))
    if "channels" in meta and str(meta["channels"]).isdigit() and int(meta["channels"]) != int(channels):
        raise ChannelMismatchError(f"{path}: the metadata says {meta['channels']} input channels but the graph input "
                                   f"{inp.name!r} has {channels}; re-export the model (`dvc repro export`)")
    imgsz = (shape[2], shape[3]) if isinstance(shape[2], int) and isinstance(shape[3], int) else \
        _imgsz(meta.get("imgsz", 640))  # the graph's own size first: it is what the session accepts
    rec = _record(meta, path, int(channels), imgsz)
    out_shape = sess.get_outputs()[0].shape
    # RT-DETR's decoder exports (1, queries, 6): [cx, cy, w, h, score, class]; a YOLO head (1, 4 + nc, anchors)
    head = "rtdetr" if len(out_shape) == 3 and out_shape[-1] == 6 and "RTDETR" in str(meta.get("head", "RTDETR")) \
        and out_shape[1] != 6 else "yolo"
    nc = out_shape[1] - 4 if head == "yolo" and len(out_shape) == 3 and isinstance(out_shape[1], int) else None
    dev = device if sess.get_providers()[0].startswith("CUDA") else "cpu"
    return OnnxDetector(path, "onnxruntime", int(channels), imgsz, _names(meta.get("names"), nc), dev,
                        mask_kind=rec.mask_kind, settings=settings, session=sess, input_name=inp.name, head=head,
                        pad_fill=rec.pad_fill)


def tensorrt_available() -> tuple[bool, str]:
    """(True, '') when the ``tensorrt`` package imports and a CUDA GPU is visible, else (False, why not)."""
    try:
        import tensorrt  # noqa: F401
    except ImportError:
        return False, "the tensorrt package is not installed"
    except Exception as exc:  # noqa: BLE001  a broken install (missing libnvinfer) raises OSError etc.
        return False, f"the tensorrt package does not import ({type(exc).__name__}: {exc})"
    try:
        import torch

        if not torch.cuda.is_available():
            return False, "no CUDA GPU visible to torch"
    except Exception as exc:  # noqa: BLE001
        return False, f"torch cannot query CUDA ({exc})"
    return True, ""


def _load_engine(path: Path, device: str) -> TensorRTDetector:
    ok, why = tensorrt_available()
    if not ok:
        raise WeightsError(f"{path}: a TensorRT engine needs TensorRT and a CUDA GPU here: {why}")
    import pipeline.yolo  # noqa: F401
    import torch
    from ultralytics.nn.backends.tensorrt import TensorRTBackend

    dev = torch.device(device if device.startswith("cuda") else "cuda:0")
    try:
        eng = TensorRTBackend(str(path), device=dev, fp16=True)
    except Exception as exc:  # noqa: BLE001
        raise WeightsError(f"{path}: TensorRT cannot load it ({type(exc).__name__}: {exc}); an engine only runs "
                           "on the TensorRT version and GPU it was built for") from exc
    shape = tuple(eng.bindings["images"].shape)
    nc, head = None, "yolo"
    for name in eng.output_names:
        s = eng.bindings[name].shape
        if len(s) == 3 and s[-1] == 6 and s[1] != 6:  # RT-DETR's decoder: (1, queries, 6)
            head = "rtdetr"
        else:
            nc = s[1] - 4 if len(s) == 3 else nc
    names = getattr(eng, "names", None) or None
    sibling = path.with_suffix(".onnx")
    sib_meta: dict[str, str] = {}
    if sibling.is_file():  # an engine built with trtexec has no metadata; ours never has the mask kind
        try:
            import onnx

            sib_meta = {p.key: p.value for p in onnx.load(str(sibling), load_external_data=False).metadata_props}
        except Exception:  # noqa: BLE001  names and the mask kind are then unknown, not wrong
            sib_meta = {}
    names = names or sib_meta.get("names")
    sib_meta.pop("channels", None)  # the engine's own binding says how many channels it takes
    rec = _record(sib_meta, sibling, int(shape[1]), (int(shape[2]), int(shape[3])))
    return TensorRTDetector(path, "tensorrt", int(shape[1]), (int(shape[2]), int(shape[3])), _names(names, nc),
                            str(dev), mask_kind=rec.mask_kind, engine=eng, head=head, pad_fill=rec.pad_fill)


def load_detector(
    weights: str | Path, device: str | int = "cpu", threads: int | None = None, ort_spinning: bool = False
) -> Detector:
    """Load ``weights`` by its suffix: ``.pt`` (torch), ``.onnx`` (onnxruntime), ``.engine`` (TensorRT).

    ``device``: any spelling of :func:`parse_device` (``cpu``, ``0``, ``cuda:0``); a GPU that torch or
    onnxruntime cannot use is a :class:`DeviceError` (never a silent fall-back to the CPU). TensorRT is always GPU.
    ``threads``: onnxruntime intra-op threads, or torch's threads (default: all CPUs / torch's default).
    ``ort_spinning``: let onnxruntime's idle threads spin (lowest latency when it runs alone; off by default, since
    other CPU work, e.g. the front end or another backend, runs between inferences: see :func:`ort_settings`).
    Raises :class:`WeightsError` with the reason for a missing file, an unknown suffix or a load failure.
    """
    device = parse_device(device)
    path = Path(weights)
    if not path.is_file():
        raise WeightsError(f"{path}: no such weights file")
    kind = WEIGHT_SUFFIXES.get(path.suffix.lower())
    if kind is None:
        raise WeightsError(
            f"{path}: unsupported weights kind {path.suffix or '(no suffix)'!r}; expected one of "
            f"{sorted(WEIGHT_SUFFIXES)} (an ultralytics checkpoint, an exported ONNX file, a TensorRT engine)"
        )
    if kind == "torch":
        det: Detector = _load_torch(path, device, threads)
    elif kind == "onnxruntime":
        det = _load_onnx(path, device, threads, ort_spinning)
    else:
        det = _load_engine(path, device)
    if det.channels not in (3, 4):
        raise ChannelMismatchError(f"{path}: {det.channels} input channels; expected 3 (colour) or 4 (colour+mask)")
    log.info("loaded %s (%s, %d channels, %dx%d)", path, det.backend, det.channels, det.imgsz[1], det.imgsz[0])
    return det
