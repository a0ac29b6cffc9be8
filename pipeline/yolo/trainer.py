"""Trainer, validator and predictor subclasses: channel-aware datasets and the variant's model, nothing else changed.

Ultralytics builds trainers as ``Trainer(overrides=dict)`` and validates every key of that dict against its own config
schema, so the ablation variant cannot travel as an override. It is a constructor argument stored on the trainer
(``variant=``), and because a resumed run rebuilds its args from ``last.pt`` (``train_args``), the variant is also
read back from ``<run dir>/variant.yaml`` (written by :mod:`pipeline.train`) when the caller does not pass it.

Multi-GPU (DDP): ultralytics deletes the run directory, pickles the trainer's class, args, model and callbacks, and
each worker rebuilds the trainer as ``cls(cfg, overrides=args, _callbacks=callbacks)``. The variant therefore also
rides along as a (no-op) callback, :class:`VariantRecord`, the one piece of trainer state ultralytics ships to its
workers. The training loop itself is ultralytics' own (no copy, no monkeypatching).
"""
from __future__ import annotations

import logging
from copy import copy
from pathlib import Path
from typing import Any, Mapping, Sequence

from pipeline.yolo.offline import ensure_offline

ensure_offline()

from omegaconf import OmegaConf  # noqa: E402
from ultralytics.models.rtdetr.train import RTDETRTrainer  # noqa: E402
from ultralytics.models.yolo.detect import DetectionPredictor, DetectionTrainer, DetectionValidator  # noqa: E402
from ultralytics.utils import DEFAULT_CFG, RANK  # noqa: E402
from ultralytics.utils.torch_utils import unwrap_model  # noqa: E402

from ultralytics import YOLO  # noqa: E402

from pipeline.contracts import pad_fill  # noqa: E402
from pipeline.yolo.data import ChannelAwareLetterBox, build_channel_aware_dataset  # noqa: E402

log = logging.getLogger(__name__)

VARIANT_FILE = "variant.yaml"  # <run dir>/variant.yaml: {name, variant, train, model, seed, data}
DEFAULT_MGA_HIDDEN = 16


def checkpoint_state(last: Path) -> str:
    """``finished`` (optimizer stripped by ultralytics' final step), ``unfinished`` or ``unreadable``."""
    from ultralytics.utils.patches import torch_load

    try:
        ckpt = torch_load(last, map_location="cpu")
    except Exception as exc:  # a truncated file from a kill during the write: unusable, start over
        log.warning("%s: unreadable checkpoint (%s)", last, exc)
        return "unreadable"
    if not isinstance(ckpt, dict):
        return "unreadable"
    epoch, epochs = ckpt.get("epoch", -1), int((ckpt.get("train_args") or {}).get("epochs", 0))
    if epoch == -1 or ckpt.get("optimizer") is None:
        return "finished"
    # Killed after the last epoch but before ultralytics' final strip: nothing is left to resume.
    return "finished" if epoch + 1 >= epochs else "unfinished"


def read_run_record(run_dir: str | Path) -> dict[str, Any] | None:
    """The resolved config :mod:`pipeline.train` wrote into ``run_dir`` (None if there is none)."""
    path = Path(run_dir) / VARIANT_FILE
    if not path.is_file():
        return None
    rec = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    return rec if isinstance(rec, dict) else None


class VariantRecord:
    """A no-op ``on_pretrain_routine_start`` callback that carries the variant to ultralytics' DDP workers."""

    EVENT = "on_pretrain_routine_start"

    def __init__(self, variant: Mapping[str, Any], mga_hidden: int) -> None:
        self.variant, self.mga_hidden = dict(variant), int(mga_hidden)

    def __call__(self, trainer: Any) -> None:  # the callback does nothing: it is a carrier
        return None

    @classmethod
    def find(cls, callbacks: Mapping[str, Sequence[Any]] | None) -> VariantRecord | None:
        return next((c for c in (callbacks or {}).get(cls.EVENT, []) if isinstance(c, cls)), None)


class _VariantModelMixin:
    """Shared by the YOLO and RT-DETR trainers: the model comes from ``pipeline.yolo.model.build_model(variant)``."""

    variant: dict[str, Any]
    mga_hidden: int

    def __init__(
        self,
        cfg: Any = DEFAULT_CFG,
        overrides: dict[str, Any] | None = None,
        _callbacks: dict | None = None,
        variant: Mapping[str, Any] | None = None,
        mga_hidden: int | None = None,
        cpu_threads: int = 0,
    ) -> None:
        super().__init__(cfg, overrides, _callbacks)
        self._init_variant(variant, mga_hidden)
        if self.device.type == "cpu":
            # ultralytics' select_device leaves one core free (torch threads = cpu_count - 1); train.cpu_threads
            # decides (0 = every core): on 2 cores one YOLOv8n step at batch 8 and 320 px is 1.7x faster on 2 threads
            import os

            import torch

            torch.set_num_threads(int(cpu_threads) or os.cpu_count() or 1)

    def _init_variant(self, variant: Mapping[str, Any] | None, mga_hidden: int | None) -> None:
        """Use the given variant, else the one a DDP launch shipped (:class:`VariantRecord`), else the one recorded
        in the run directory (the resume path)."""
        carried = VariantRecord.find(self.callbacks)
        if variant is None and carried is not None:
            variant = carried.variant
            mga_hidden = carried.mga_hidden if mga_hidden is None else mga_hidden
        record = read_run_record(self.save_dir) if variant is None or mga_hidden is None else None
        if variant is None:
            if not record or "variant" not in record:
                raise ValueError(
                    f"no variant given and no {VARIANT_FILE} in {self.save_dir}; pass variant= (see pipeline.train)"
                )
            variant = record["variant"]
        if mga_hidden is None:
            mga_hidden = int(((record or {}).get("model") or {}).get("mga_hidden", DEFAULT_MGA_HIDDEN))
        self.variant = dict(variant)
        self.mga_hidden = int(mga_hidden)
        if carried is None:
            self.add_callback(VariantRecord.EVENT, VariantRecord(self.variant, self.mga_hidden))
        want = int(self.variant.get("channels", 3))
        if int(self.data["channels"]) != want:  # e.g. an MGA variant pointed at a 3-channel dataset yaml
            raise ValueError(
                f"dataset {self.args.data} has channels={self.data['channels']} but variant {self.variant} needs {want}"
            )

    def train(self) -> Any:
        """ultralytics' train. On a multi-GPU (DDP) launch it deletes the run directory unless resuming
        (``generate_ddp_command``), and with it the records :mod:`pipeline.train` wrote there (``variant.yaml``,
        ``data.yaml``, which the workers and the later stages read); pipeline.train has already cleared a stale run,
        so the launch is told it resumes. Only ``generate_ddp_command`` reads ``self.resume`` in the launching
        process; the workers get ``args.resume`` (unchanged) and train from scratch."""
        if not (self.ddp and not self.resume):
            return super().train()
        self.resume = True
        try:
            return super().train()
        finally:
            self.resume = False

    optimizer_steps: int = 0

    def optimizer_step(self) -> None:
        """ultralytics' step, counted: with gradient accumulation (``nbs`` > batch) a batch is not a step, and the
        count shows how much training a schedule really gave (written into results.csv)."""
        super().optimizer_step()
        self.optimizer_steps += 1

    def save_metrics(self, metrics: dict) -> None:
        """results.csv as ultralytics writes it, plus the cumulative ``optimizer_steps`` column."""
        super().save_metrics({**metrics, "optimizer_steps": self.optimizer_steps})

    def resume_training(self, ckpt: Any) -> None:
        """ultralytics' resume, and the step count carried on from the last results.csv row."""
        super().resume_training(ckpt)
        csv_file = Path(self.save_dir) / "results.csv"
        if csv_file.is_file():
            import csv

            rows = list(csv.DictReader(csv_file.open()))
            if rows and "optimizer_steps" in {k.strip() for k in rows[-1]}:
                last = {k.strip(): v for k, v in rows[-1].items()}
                self.optimizer_steps = int(float(last["optimizer_steps"]))

    def get_model(self, cfg: Any = None, weights: Any = None, verbose: bool = True):
        """The variant's model, freshly built (``cfg`` is ignored: the variant defines the architecture), then
        ``weights`` loaded into it when given (resume: the EMA model of ``last.pt``)."""
        from pipeline.yolo.model import build_model

        model = build_model(self.variant, nc=self.data["nc"], mga_hidden=self.mga_hidden, verbose=verbose and RANK == -1,
                            imgsz=self.args.imgsz)
        model = self.set_model_names_for_load(model)
        if weights:
            model.load(weights)
        return model


class MotionTrainer(_VariantModelMixin, DetectionTrainer):
    """DetectionTrainer with channel-aware datasets (train and val) and the variant's model.

    Args:
        cfg, overrides, _callbacks: as for :class:`~ultralytics.models.yolo.detect.DetectionTrainer`.
        variant: the ablation variant (``arch``, ``channels``, ``fusion``, ...); None = read ``variant.yaml`` from
            the run directory (resume).
        mga_hidden: hidden width of the MGA conv; None = from ``variant.yaml`` (default 16).
        cpu_threads: torch threads for CPU training (0 = every core), set after ultralytics' device selection.
    """


    def build_dataset(self, img_path: str, mode: str = "train", batch: int | None = None):
        """Stock arguments (rect batches for val), channel-aware dataset."""
        gs = max(int(unwrap_model(self.model).stride.max()), 32)
        return build_channel_aware_dataset(self.args, img_path, batch, self.data, mode=mode, rect=mode == "val", stride=gs)

    def get_validator(self) -> MotionValidator:
        """A :class:`MotionValidator` on the trainer's (already channel-aware) val loader."""
        return MotionValidator(self.test_loader, save_dir=self.save_dir, args=copy(self.args), _callbacks=self.callbacks)


class MotionValidator(DetectionValidator):
    """DetectionValidator whose own datasets (standalone ``val``) are channel-aware, i.e. letterboxed per channel."""

    def build_dataset(self, img_path: str, mode: str = "val", batch: int | None = None):
        from ultralytics.data.utils import get_split_fraction

        fraction = get_split_fraction(self.args.fraction, self.args.split or "val")
        return build_channel_aware_dataset(
            self.args, img_path, batch, self.data, mode=mode, stride=self.stride, fraction=fraction
        )


class MotionPredictor(DetectionPredictor):
    """DetectionPredictor whose letterbox pads per channel (114 colour, 0 motion by default).

    The predictor of :class:`MotionYOLO`; with the stock wrapper pass it explicitly:
    ``YOLO("best.pt").predict(img4, predictor=MotionPredictor)``. Stock ``YOLO(...).predict`` would pad the mask
    channel with 114 (spurious motion at every border), and ultralytics offers no hook for the fill.

    Args:
        cfg, overrides, _callbacks: as for :class:`~ultralytics.models.yolo.detect.DetectionPredictor`.
        pad_fill: one fill per input channel; None = channel-aware for the image's channel count (pass the run's
            ``data.yaml`` ``pad_fill`` to reproduce a ``uniform`` variant exactly).
    """

    def __init__(
        self,
        cfg: Any = DEFAULT_CFG,
        overrides: dict[str, Any] | None = None,
        _callbacks: dict | None = None,
        pad_fill: Sequence[int] | None = None,
    ) -> None:
        super().__init__(cfg, overrides, _callbacks)
        self.pad_fill = None if pad_fill is None else tuple(int(v) for v in pad_fill)

    def pre_transform(self, im: list) -> list:
        """Stock letterbox settings (``auto`` exactly as ultralytics decides it), per-channel fill."""
        same_shapes = len({x.shape for x in im}) == 1
        auto = (
            same_shapes
            and self.args.rect
            and not self.scale_fill
            and (self.model.format == "pt" or (getattr(self.model, "dynamic", False) and self.model.format != "imx"))
        )
        channels = im[0].shape[2] if im[0].ndim == 3 else 1
        fill = self.pad_fill or tuple(pad_fill(channels))
        letterbox = ChannelAwareLetterBox(
            self.imgsz, auto=auto, scale_fill=self.scale_fill, stride=self.model.stride, fill=fill
        )
        return [letterbox(image=x) for x in im]


class MotionRTDETRTrainer(_VariantModelMixin, RTDETRTrainer):
    """RT-DETR peer (paper Table I, RGB only): stock RT-DETR data pipeline, the variant's model.

    RT-DETR peers are 3-channel, where channel-aware padding equals the stock 114 everywhere, so its own dataset
    and validator are kept unchanged.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if int(self.variant.get("channels", 3)) != 3:
            raise ValueError(f"RT-DETR peers are RGB only (channels 3), got {self.variant}")


def trainer_class(variant: Mapping[str, Any]) -> type[DetectionTrainer]:
    """The trainer for a variant: RT-DETR's for ``rtdetr-*`` archs, :class:`MotionTrainer` otherwise."""
    return MotionRTDETRTrainer if str(variant.get("arch", "")).startswith("rtdetr") else MotionTrainer


class MotionYOLO(YOLO):
    """``ultralytics.YOLO`` for this project's checkpoints: detect tasks use the channel-aware trainer, validator and
    predictor, so ``MotionYOLO("models/dual_mga/weights/best.pt").predict(bgrm_image)`` letterboxes the motion
    channel with 0, as in training and validation. (RT-DETR checkpoints are routed to ultralytics' RTDETR wrapper by
    ``YOLO`` itself; they are 3-channel, where both fills agree.)"""

    @property
    def task_map(self) -> dict[str, dict[str, Any]]:
        m = dict(super().task_map)
        m["detect"] = {**m["detect"], "trainer": MotionTrainer, "validator": MotionValidator,
                       "predictor": MotionPredictor}
        return m
