"""Model construction for every ablation variant, and the 4-channel YOLOv8n + MGA detection model.

The MGA model's input is (B, 4, H, W): colour channels 0-2 (B, G, R as packed; ultralytics only flips exactly
3-channel images) and the motion mask in channel 3, scaled to 0..1 like the colour. The backbone is built for and
fed the colour channels only; the mask goes to the MGA layers. ``yaml["channels"]`` is 4 so that ultralytics'
exporter, AutoBackend, validator warm-up and autobatch build 4-channel dummies.
"""
from __future__ import annotations

import logging
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from copy import deepcopy
from pathlib import Path
from typing import Any

import torch
import ultralytics.nn.tasks as _tasks
from ultralytics.nn.tasks import DetectionModel, RTDETRDetectionModel, yaml_model_load

from pipeline.contracts import pad_fill
from pipeline.yolo.mga import MGA
from pipeline.yolo.record import make_record, write_input_record

log = logging.getLogger(__name__)

MGA_YAML = Path(__file__).with_name("yolov8n-mga.yaml")
COLOR_CHANNELS = 3  # what the backbone's first conv takes
INPUT_CHANNELS = COLOR_CHANNELS + 1  # colour + motion mask
# Variant `arch` -> ultralytics model yaml. The scale letter in the file name selects the scale
# (yaml_model_load: yolov8s.yaml -> yolov8.yaml with scale 's').
ARCH_YAML = {
    "yolov8n": "yolov8n.yaml",
    "yolov8s": "yolov8s.yaml",
    "yolo11n": "yolo11n.yaml",
    "rtdetr-l": "rtdetr-l.yaml",
}
FUSIONS = ("none", "mga", "concat")
INITS = ("default", "identity")
IDENTITY_A0 = 0.02  # MGA's attention on an all-zero mask after an identity-like init


def register() -> None:
    """Make ``MGA`` resolvable by name in ultralytics' ``parse_model`` (it looks layers up in its module globals).

    Idempotent. Raises if ultralytics itself ever defines a different ``MGA`` (we would otherwise shadow it).
    """
    current = getattr(_tasks, "MGA", None)
    if current is MGA:
        return
    if current is not None and f"{current.__module__}.{current.__qualname__}" != f"{MGA.__module__}.{MGA.__qualname__}":
        raise RuntimeError(f"ultralytics.nn.tasks already defines MGA ({current!r}); refusing to shadow it")
    _tasks.MGA = MGA  # same class re-imported (e.g. importlib.reload) or first registration


def mga_yaml(hidden: int | None = None, nc: int | None = None) -> dict[str, Any]:
    """The MGA model yaml as a dict, with every MGA layer's hidden width set to ``hidden`` (None keeps the file's)."""
    d = yaml_model_load(MGA_YAML)
    if hidden is not None:
        for row in d["head"]:
            if row[2] == "MGA":
                row[3] = [row[3][0], int(hidden)]
    if nc is not None:
        d["nc"] = int(nc)
    return d


class MotionGuidedDetectionModel(DetectionModel):
    """YOLOv8n with MGA at P3/P4/P5; input (B, 4, H, W) = colour + mask.

    A 3-channel input is an error (a dropped mask channel must never pass silently), except for the two 3-channel
    dummies ultralytics itself builds: the stride probe in ``DetectionModel.__init__`` and the FLOPs dummy of
    ``info()`` (``get_flops`` sizes it by the first conv); there it means a zero mask.

    Args:
        cfg: model yaml path or dict (default: ``yolov8n-mga.yaml`` next to this module).
        ch: channels of the network input; must be 4 (the backbone is always built for 3).
        nc: number of classes (overrides the yaml's).
        verbose: log the layer table and summary.
    """

    def __init__(
        self, cfg: str | Path | dict = MGA_YAML, ch: int = INPUT_CHANNELS, nc: int | None = None, verbose: bool = True
    ) -> None:
        if ch != INPUT_CHANNELS:
            raise ValueError(
                f"MotionGuidedDetectionModel takes {INPUT_CHANNELS} input channels (colour + mask), got ch={ch}; "
                "the dataset yaml of an MGA variant needs `channels: 4`"
            )
        register()
        cfg = deepcopy(cfg) if isinstance(cfg, dict) else yaml_model_load(cfg)  # parent stores/mutates the dict
        if not any(row[2] == "MGA" for row in cfg["head"]):
            raise ValueError(f"{cfg.get('yaml_file', 'model yaml')}: no MGA layer; use a stock DetectionModel")
        # Build the layers for colour only; DetectionModel's stride probe then runs a 3-channel dummy (zero mask).
        self.__dict__["_colour_only_ok"] = True  # before nn.Module.__init__: a plain attribute
        try:
            super().__init__(cfg, ch=COLOR_CHANNELS, nc=nc, verbose=verbose)
        finally:
            self._colour_only_ok = False
        self.yaml["channels"] = INPUT_CHANNELS  # what exporter/AutoBackend/autobatch/checkpoints see

    @contextmanager
    def colour_only_dummy(self) -> Iterator[None]:
        """While active, a 3-channel input is read as colour with a zero mask (ultralytics' FLOPs dummy)."""
        old, self._colour_only_ok = self._colour_only_ok, True
        try:
            yield
        finally:
            self._colour_only_ok = old

    def info(self, detailed: bool = False, verbose: bool = True, imgsz: int = 640):
        """ultralytics' summary; its FLOPs dummy has the first conv's 3 channels, read as a zero mask here."""
        with self.colour_only_dummy():
            return super().info(detailed=detailed, verbose=verbose, imgsz=imgsz)

    def mga_layers(self) -> list[MGA]:
        """The MGA modules, in layer order."""
        return [m for m in self.model if isinstance(m, MGA)]

    @staticmethod
    def split_input(x: torch.Tensor, colour_only_ok: bool = False) -> tuple[torch.Tensor, torch.Tensor | None]:
        """(colour, mask) from a (B, 4, H, W) input; a (B, 3, H, W) input only when ``colour_only_ok`` (mask None)."""
        if x.dim() != 4 or x.shape[1] not in (COLOR_CHANNELS, INPUT_CHANNELS):
            raise ValueError(f"expected a (B, 4, H, W) input (colour + motion mask), got {tuple(x.shape)}")
        if x.shape[1] == COLOR_CHANNELS:
            if not colour_only_ok:
                raise ValueError(
                    f"a 3-channel input {tuple(x.shape)} reached an MGA model, which takes colour + motion mask "
                    "(4 channels): the dataset yaml needs `channels: 4` (a packed dataset read with channels 3 drops "
                    "the mask), and inference needs the motion front end")
            return x, None
        return x[:, :COLOR_CHANNELS], x[:, COLOR_CHANNELS:]

    def _predict_once(self, x: torch.Tensor, profile: bool = False, embed: list | None = None):
        """Colour to the stock layer loop, mask to the MGA layers for the duration of this forward.

        Every ultralytics path (predict, augment, loss, stride probe, profiling) funnels through here, so the
        split lives in one place and ultralytics' own loop runs unchanged.
        """
        rgb, mask = self.split_input(x, bool(getattr(self, "_colour_only_ok", False)))
        layers = self.mga_layers()
        for m in layers:
            m.mask = mask
        try:
            return super()._predict_once(rgb, profile=profile, embed=embed)
        finally:
            for m in layers:  # never keep a batch alive in the module (EMA deepcopy, pickling, next forward)
                m.mask = None


def _check_variant(variant: Mapping) -> tuple[str, int, str]:
    """(arch, channels, fusion) of a variant, validated, with a message naming the bad key."""
    missing = [k for k in ("arch", "channels", "fusion") if k not in variant]
    if missing:
        raise ValueError(f"variant {dict(variant)!r} lacks {missing}")
    arch, channels, fusion = str(variant["arch"]), int(variant["channels"]), str(variant["fusion"])
    if arch not in ARCH_YAML:
        raise ValueError(f"unknown arch {arch!r}; known: {sorted(ARCH_YAML)}")
    if fusion not in FUSIONS:
        raise ValueError(f"unknown fusion {fusion!r}; known: {list(FUSIONS)}")
    expected = COLOR_CHANNELS if fusion == "none" else INPUT_CHANNELS
    if channels != expected:
        raise ValueError(f"fusion {fusion!r} needs channels {expected}, got {channels}")
    if fusion == "mga" and arch != "yolov8n":
        raise ValueError(f"fusion 'mga' is defined for yolov8n only (paper Sec. III-E), got arch {arch!r}")
    if arch.startswith("rtdetr") and fusion != "none":
        raise ValueError(f"arch {arch!r} is an RGB peer: fusion must be 'none', got {fusion!r}")
    return arch, channels, fusion


def model_yaml_for(variant: Mapping) -> str:
    """The model yaml a variant is built from (an ultralytics name such as ``yolov8n.yaml``, or our MGA yaml path)."""
    arch, _, fusion = _check_variant(variant)
    return str(MGA_YAML) if fusion == "mga" else ARCH_YAML[arch]


def build_model(variant: Mapping, nc: int = 10, mga_hidden: int = 16, verbose: bool = False,
                imgsz: Any = None) -> DetectionModel:
    """A freshly initialised (from scratch, nothing downloaded) model for an ablation variant.

    Args:
        variant: mapping with ``arch`` (yolov8n | yolov8s | yolo11n | rtdetr-l), ``channels`` (3 | 4),
            ``fusion`` (none | mga | concat) and optionally ``init`` (default | identity: MGA's last bias set so that
            A = 0.02 on an all-zero mask); other keys (mask, pad, train) are ignored here.
        nc: number of classes.
        mga_hidden: hidden width of the MGA 3x3 conv (fusion 'mga' only).
        verbose: log ultralytics' layer table.
        imgsz: the training size, for the input record (:mod:`pipeline.yolo.record`).

    Returns:
        ``MotionGuidedDetectionModel`` (mga), ``DetectionModel`` with a 4-channel first conv (concat),
        ``DetectionModel`` (none) or ``RTDETRDetectionModel`` (rtdetr-l).
    """
    arch, channels, fusion = _check_variant(variant)
    init = str(variant.get("init", "default"))
    if init not in INITS or (init != "default" and fusion != "mga"):
        raise ValueError(f"init {init!r}: expected one of {INITS} ('identity' for fusion 'mga' only)")
    if fusion == "mga":
        model: DetectionModel = MotionGuidedDetectionModel(mga_yaml(hidden=mga_hidden), ch=channels, nc=nc,
                                                           verbose=verbose)
        if init == "identity":
            for m in model.mga_layers():
                m.identity_init(IDENTITY_A0)
    else:
        cls = RTDETRDetectionModel if arch.startswith("rtdetr") else DetectionModel
        model = cls(ARCH_YAML[arch], ch=channels, nc=nc, verbose=verbose)
    # what the model reads, in model.yaml (pickled into every checkpoint): channels, mask kind, pad fill, size
    fill = pad_fill(channels, str(variant["pad"])) if variant.get("pad") else None
    write_input_record(model, make_record(channels, variant.get("mask"), fill, imgsz))
    return model
