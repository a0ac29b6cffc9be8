"""Channel-aware dataset and augmentation for colour + motion input (paper Sec. III-E / IV-A).

Stock ultralytics fills every geometric pad with 114 in *all* channels, which paints grey "motion" into the mask
channel at image borders, and it skips HSV jitter for anything that is not exactly 3 channels. This module fixes both
with small subclasses of the stock transforms; the fill per channel travels in the dataset dict
(``data["pad_fill"]``, written into the run's data.yaml), never in a module global, so DataLoader workers see it.

How each geometric fill is made per-channel:

* :class:`ChannelAwareMosaic`: the stock canvas is built first (114 everywhere); then every canvas pixel that no tile
  covered is set to the per-channel fill. The coverage comes from the layout that ``get_params`` computed, so it is
  exact for the 4-tile and the 9-tile mosaic.
* :class:`ChannelAwareRandomPerspective`: the stock warp runs (border 114); each channel whose fill is not 114 is then
  warped again on its own, with the same matrix ``M`` and its own border value, and written over the stock result.
  This is also the only pad of a training image after ``close_mosaic`` (training has no LetterBox).
* :class:`ChannelAwareLetterBox`: the stock letterbox runs; the pad bands (top/bottom/left/right from
  ``get_params``) are rewritten per channel. Used for validation (``rect`` batches included: the batch shape comes in
  as ``rect_shape`` and the same bands are filled) and is what a predictor's ``pre_transform`` should use.
* :class:`ChannelAwareHSV`: stock :class:`RandomHSV` applied to the first three (colour) channels only, so a 4-channel
  run gets exactly the colour jitter an RGB run gets (same random draws) and the motion channel stays bit-identical.

Beyond the paper, one training recipe lives here too: :class:`MaskDropout` (dataset key ``mask_dropout`` = p) sets the
motion channel of a fraction p of the training images to its "no motion" fill after mosaic and the geometric
augmentations, so that a motion-guided model also learns to find targets where the mask says nothing (static ones).
Absent or 0: the transform is not built and a run draws exactly what it drew before.

:class:`ChannelAwareDataset` builds the stock pipeline (``super().build_transforms``) and swaps these in, so every
other stock transform and its hyper-parameters stay untouched; ``close_mosaic`` calls ``build_transforms`` again and so
keeps them.
"""
from __future__ import annotations

import logging
import random
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pipeline.contracts import PAD_COLOUR, pad_fill
from pipeline.yolo.offline import ensure_offline

ensure_offline()  # before the first ultralytics import (idempotent; pipeline.yolo's __init__ does it too)

import cv2  # noqa: E402
from ultralytics.data.augment import (  # noqa: E402
    BaseMixTransform,
    Compose,
    LetterBox,
    Mosaic,
    RandomHSV,
    RandomPerspective,
)
from ultralytics.data.dataset import YOLODataset  # noqa: E402

log = logging.getLogger(__name__)

STOCK_FILL = PAD_COLOUR  # the grey ultralytics hard-codes for every pad


def resolve_fill(fill: int | Sequence[int] | None, channels: int) -> tuple[int, ...]:
    """Normalise a ``pad_fill`` value (None = channel-aware, a scalar, or one value per channel) to a tuple."""
    if fill is None:
        return tuple(pad_fill(channels))
    if isinstance(fill, (int, np.integer)):
        return (int(fill),) * channels
    fill = tuple(int(v) for v in fill)
    if len(fill) != channels:
        raise ValueError(f"pad_fill {list(fill)} has {len(fill)} values for {channels}-channel images; give one per channel")
    if any(not 0 <= v <= 255 for v in fill):
        raise ValueError(f"pad_fill {list(fill)}: values must be uint8 (0..255)")
    return fill


def _odd_channels(fill: Sequence[int], n: int) -> list[int]:
    """Channels (of ``n``) whose fill differs from the stock 114: the only ones the overrides must touch."""
    return [c for c in range(n) if c < len(fill) and fill[c] != STOCK_FILL]


def _fill_of(transform: Any, img: np.ndarray) -> tuple[int, ...]:
    """The transform's fill, sized to the image (a 3-channel image under a 4-value fill uses the first three)."""
    fill = tuple(getattr(transform, "fill", ()) or ())
    c = img.shape[2] if img.ndim == 3 else 1
    return fill[:c] if len(fill) >= c else (STOCK_FILL,) * c


class ChannelAwareMosaic(Mosaic):
    """Mosaic whose empty canvas is filled per channel (4- and 9-tile)."""

    def __init__(self, dataset: Any, imgsz: int = 640, p: float = 1.0, n: int = 4, fill: Sequence[int] = ()) -> None:
        super().__init__(dataset, imgsz=imgsz, p=p, n=n)
        self.fill = tuple(fill)

    def apply_image(self, labels: dict[str, Any], params: dict[str, Any] | None = None) -> dict[str, Any]:
        """Build the stock mosaic, then refill the pixels no tile covered (they hold the stock 114)."""
        labels = super().apply_image(labels, params)
        img = labels["img"]
        odd = _odd_channels(_fill_of(self, img), img.shape[2])
        if not odd:
            return labels
        layout = params["layout"]
        if self.n == 4:
            covered = np.zeros((self.imgsz * 2, self.imgsz * 2), dtype=bool)
            for item in layout:
                covered[item["y1a"] : item["y2a"], item["x1a"] : item["x2a"]] = True
        else:  # 9 tiles on a 3s canvas, cropped by the border exactly as the stock code crops the image
            covered = np.zeros((self.imgsz * 3, self.imgsz * 3), dtype=bool)
            for item in layout:
                covered[item["y1"] : item["y2"], item["x1"] : item["x2"]] = True
            covered = covered[-self.border[0] : self.border[0], -self.border[1] : self.border[1]]
        empty = ~covered
        for c in odd:
            np.copyto(img[..., c], np.uint8(self.fill[c]), where=empty)
        return labels


class ChannelAwareRandomPerspective(RandomPerspective):
    """RandomPerspective whose border is filled per channel."""

    def __init__(self, *args: Any, fill: Sequence[int] = (), **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.fill = tuple(fill)

    def apply_image(self, labels: dict[str, Any], params: dict[str, Any] | None = None) -> dict[str, Any]:
        """Stock warp (border 114), then re-warp each channel with a non-114 fill using the same ``M``."""
        src = labels["img"]
        labels = super().apply_image(labels, params)
        if src.ndim == 2:  # single-channel input: the stock warp already re-added the channel axis to the output
            src = src[..., None]
        odd = _odd_channels(_fill_of(self, src), src.shape[2])
        if not odd:
            return labels
        out, M, size = labels["img"], params["M"], params["size"]
        for c in odd:
            # One channel at a time: a single border value, and no 4-channel tiling of borderValue to worry about.
            # (OpenCV's channel copies: numpy's strided ones cost several times more on a 1280x1280 mosaic.)
            ch = cv2.extractChannel(np.ascontiguousarray(src), c)
            if self.perspective:
                warped = cv2.warpPerspective(ch, M, dsize=size, borderValue=self.fill[c])
            else:
                warped = cv2.warpAffine(ch, M[:2], dsize=size, borderValue=self.fill[c])
            cv2.insertChannel(warped, out, c)
        return labels


class ChannelAwareLetterBox(LetterBox):
    """LetterBox whose pad bands are filled per channel (validation, ``rect`` batches, prediction)."""

    def __init__(self, *args: Any, fill: Sequence[int] = (), **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.fill = tuple(fill)

    def apply_image(self, labels: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        """Stock letterbox, then rewrite the top/bottom/left/right bands of each channel with a non-114 fill."""
        labels = super().apply_image(labels, params)
        img = labels["img"]
        odd = _odd_channels(_fill_of(self, img), img.shape[2])
        if not odd:
            return labels
        h, w = img.shape[:2]
        top, bottom, left, right = params["top"], params["bottom"], params["left"], params["right"]
        for c in odd:
            v = self.fill[c]
            img[:top, :, c] = v
            img[h - bottom :, :, c] = v
            img[:, :left, c] = v
            img[:, w - right :, c] = v
        return labels


class ChannelAwareHSV(RandomHSV):
    """RandomHSV on the colour channels of any image with >= 3 channels; the extra (motion) channels are untouched.

    Stock RandomHSV returns early for anything but 3 channels, so without this a 4-channel variant would train without
    colour jitter while ``rgb`` gets it, and the ablation would compare two different augmentation recipes.
    """

    def apply_image(self, labels: dict[str, Any], params: dict[str, Any] | None = None) -> dict[str, Any]:
        img = labels["img"]
        if img.ndim != 3 or img.shape[2] <= 3:
            return super().apply_image(labels, params)  # 3 channels: stock; 1 channel: stock skip
        img = np.ascontiguousarray(img)
        # The stock code converts in place and needs a contiguous BGR image: copy the colour channels out and back
        # with OpenCV (numpy's strided copies cost ~4x the whole HSV jitter at 640x640).
        bgr = np.empty((*img.shape[:2], 3), np.uint8)
        cv2.mixChannels([img], [bgr], [0, 0, 1, 1, 2, 2])
        bgr = super().apply_image({"img": bgr}, params)["img"]  # same random draws as a 3-channel image
        cv2.mixChannels([bgr], [img], [0, 0, 1, 1, 2, 2])
        labels["img"] = img
        return labels


class MaskDropout:
    """With probability ``p``, set every channel after the colour ones to its pad fill (0: "no motion").

    Placed right before ultralytics' ``Format``, i.e. after mosaic, perspective, HSV and flips, so that it acts on the
    image the network sees. One draw from Python's ``random`` per image (the stream ultralytics' augmentations use,
    seeded per run and per loader worker).
    """

    def __init__(self, p: float, fill: Sequence[int], colour_channels: int = 3) -> None:
        if not 0.0 <= float(p) < 1.0:
            raise ValueError(f"mask_dropout must be in [0, 1), got {p}")
        self.p, self.fill, self.colour_channels = float(p), tuple(int(v) for v in fill), int(colour_channels)

    def __call__(self, labels: dict[str, Any]) -> dict[str, Any]:
        img = labels["img"]
        if random.random() < self.p and img.ndim == 3 and img.shape[2] > self.colour_channels:
            for c in range(self.colour_channels, img.shape[2]):
                img[..., c] = self.fill[c] if c < len(self.fill) else 0
        return labels

    def __repr__(self) -> str:
        return f"MaskDropout(p={self.p})"


def _swap_transforms(root: Compose, fill: tuple[int, ...]) -> Compose:
    """Replace every stock Mosaic/RandomPerspective/RandomHSV/LetterBox in the composed tree by its channel-aware
    subclass, keeping the instances' settings and the sharing between branches (MixUp, CutMix and CopyPaste reuse the
    same pre-transform objects).
    """
    kinds = {
        Mosaic: ChannelAwareMosaic,
        RandomPerspective: ChannelAwareRandomPerspective,
        RandomHSV: ChannelAwareHSV,
        LetterBox: ChannelAwareLetterBox,
    }
    memo: dict[int, Any] = {}

    def swap(t: Any) -> Any:
        if id(t) in memo:
            return memo[id(t)]
        new = t
        cls = kinds.get(type(t))  # exact type: never re-wrap a subclass
        if cls is not None:
            new = cls.__new__(cls)
            new.__dict__.update(t.__dict__)  # same settings, whatever the stock constructor's signature is
            new.fill = fill
        memo[id(t)] = new
        if isinstance(new, Compose):
            new.transforms = [swap(x) for x in new.transforms]
        if isinstance(new, BaseMixTransform) and new.pre_transform is not None:
            new.pre_transform = swap(new.pre_transform)
        return new

    return swap(root)


class ChannelAwareDataset(YOLODataset):
    """YOLODataset with per-channel padding, colour-only HSV and an optional label-cache location.

    Dataset dict keys read here (besides the stock ones):

    * ``pad_fill``: one fill value per channel (or a scalar); absent or None: channel-aware,
      :func:`pipeline.contracts.pad_fill` (114 in the colour channels, 0 in the motion channel; stock ultralytics
      fills 114 everywhere, which a ``uniform`` variant asks for with ``[114, 114, 114, 114]``).
    * ``mask_dropout``: p of :class:`MaskDropout` for the training images (absent or 0: none).
    * ``label_cache_dir``: where the ``<split>.cache`` label cache goes, relative to the yaml file (or absolute).
      Stock ultralytics writes it beside the labels, i.e. inside the packed dataset, which is the DVC output of
      ``pack``: writing there would make DVC see a modified output and rerun ``pack``. Default: stock location.
    """

    def __init__(self, *args: Any, data: dict, **kwargs: Any) -> None:
        channels = int(data.get("channels", 3))
        self.pad_fill = resolve_fill(data.get("pad_fill"), channels)  # before super(): it builds the transforms
        super().__init__(*args, data=data, **kwargs)

    def build_transforms(self, hyp: Any) -> Compose:
        """The stock pipeline with the channel-aware transforms swapped in (called again by ``close_mosaic``), and
        :class:`MaskDropout` before ``Format`` when the dataset asks for it (training only)."""
        transforms = _swap_transforms(super().build_transforms(hyp), self.pad_fill)
        p = float(self.data.get("mask_dropout") or 0.0)
        if p > 0 and self.augment:
            transforms.insert(len(transforms.transforms) - 1, MaskDropout(p, self.pad_fill))
        return transforms

    def _label_cache_path(self, cache_path: Path) -> Path:
        where = self.data.get("label_cache_dir")
        if not where:
            return cache_path
        where = Path(where)
        if not where.is_absolute():
            where = Path(self.data.get("yaml_file") or ".").resolve().parent / where
        where.mkdir(parents=True, exist_ok=True)
        return where / cache_path.name

    def _load_or_scan_cache(self, cache_path: Path, cache_hash: str) -> tuple[dict, bool]:
        """Stock cache logic, pointed at ``label_cache_dir`` (see the class docstring for why)."""
        return super()._load_or_scan_cache(self._label_cache_path(Path(cache_path)), cache_hash)


def build_channel_aware_dataset(
    cfg: Any,
    img_path: str | list[str],
    batch: int | None,
    data: dict[str, Any],
    mode: str = "train",
    rect: bool = False,
    stride: int = 32,
    fraction: float | None = None,
) -> ChannelAwareDataset:
    """:func:`ultralytics.data.build.build_yolo_dataset` for detection, building a :class:`ChannelAwareDataset`.

    Same arguments and the same derived settings (pad 0.5 and rect for evaluation, ``cfg.rect`` honoured, the split
    fraction), so trainer and validator get exactly the stock dataset apart from the transforms.
    """
    from ultralytics.data.utils import get_split_fraction
    from ultralytics.utils import colorstr

    if cfg.task != "detect":
        raise ValueError(f"channel-aware datasets are for task=detect, not {cfg.task!r}")
    if data.get("complete"):
        fraction = 1.0
    elif fraction is None:
        fraction = get_split_fraction(cfg.fraction, "train" if mode == "train" else cfg.split)
    return ChannelAwareDataset(
        img_path=img_path,
        imgsz=cfg.imgsz,
        batch_size=batch,
        augment=mode == "train",
        hyp=cfg,
        rect=cfg.rect or rect,
        cache=cfg.cache or None,
        single_cls=cfg.single_cls or False,
        stride=stride,
        pad=0.0 if mode == "train" else 0.5,
        prefix=colorstr(f"{mode}: "),
        task=cfg.task,
        classes=cfg.classes,
        data=data,
        fraction=fraction,
    )


def train_loader(data: dict[str, Any], img_path: str, imgsz: int, batch: int, workers: int, channel_aware: bool,
                 cache: bool | str = False, seed: int = 0) -> Any:
    """The training dataloader ultralytics' trainer builds (mosaic, random perspective, HSV, flips), outside a
    trainer: the channel-aware dataset of this project, or ultralytics' stock one (``channel_aware=False``).

    ``data`` is a dataset dict (``names``, ``nc``, ``channels``, ``pad_fill``); ``cache``: ultralytics' image cache
    (False | "ram" | "disk"). For the loader benchmark.
    """
    from ultralytics.cfg import get_cfg
    from ultralytics.data.build import build_dataloader, build_yolo_dataset

    cfg = get_cfg(overrides={"imgsz": int(imgsz), "cache": cache, "seed": int(seed), "mode": "train"})
    if channel_aware:
        ds = build_channel_aware_dataset(cfg, img_path, batch, data, mode="train", stride=32)
    else:
        ds = build_yolo_dataset(cfg, img_path, batch, data, mode="train", stride=32)
    return build_dataloader(ds, batch, workers, shuffle=True, rank=-1, pin_memory=False, device="cpu")
