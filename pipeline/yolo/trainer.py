"""Trainer, validator and predictor subclasses: channel-aware datasets and the variant's model, nothing else changed.

Ultralytics builds trainers as ``Trainer(overrides=dict)`` and validates every key of that dict against its own config
schema, so the ablation variant cannot travel as an override. It is a constructor argument stored on the trainer
(``variant=``), and because a resumed run rebuilds its args from ``last.pt`` (``train_args``), the variant is also
read back from ``<run dir>/variant.yaml`` (written by :mod:`pipeline.train`) when the caller does not pass it.

Multi-GPU (DDP): ultralytics deletes the run directory, pickles the trainer's class, args, model and callbacks, and
each worker rebuilds the trainer as ``cls(cfg, overrides=args, _callbacks=callbacks)``. The variant therefore also
rides along as a (no-op) callback, :class:`VariantRecord`, the one piece of trainer state ultralytics ships to its
workers. The training loop itself is ultralytics' own (no copy, no monkeypatching).

Throughput (``python -m pipeline.bench train`` measures it), none of which changes what is learned:

* ``val_every`` = k: validate after every k-th epoch and after the last (ultralytics validates every epoch when
  ``val=True``). A skipped epoch's val columns in results.csv are NaN and it is never a ``best.pt`` candidate.
  Validation draws from Python's ``random`` (one draw per val image, in ultralytics' ``Format``), which the training
  augmentations share; a skipped validation still loads the val images (no inference) so that it draws the same,
  and ``last.pt`` is bit-identical to a run that validates every epoch (tests/test_train.py checks it). Under DDP
  with early stopping (``patience`` > 0) the ranks could disagree on a skipped validation (ultralytics updates the
  stopper on rank 0 only) and hang in its collectives, so that combination is refused.
* ``prefetch``: with 0 loader workers (ultralytics' choice on the CPU) a background thread builds the next batches
  of the epoch while the main thread runs forward/backward. Only that thread draws from ``random``/``np.random``
  (augmentation), in the same order as the main thread did, so the batches are the same as without it.

Outputs that hash the same on a rerun: results.csv's ``time`` column is NaN (the seconds go to ``<run>/info.json``,
which no stage reads, with the in-run step floor: the median seconds from ``on_train_batch_start`` to
``on_train_batch_end``, i.e. forward, loss, backward and, once per accumulation, the optimiser step); ``args.yaml`` and the final ``best.pt``/``last.pt`` carry paths relative to the working
directory and no date or git record (:func:`normalise_checkpoint`).
"""
from __future__ import annotations

import json
import logging
import math
import os
import queue
import threading
import time
from copy import copy
from pathlib import Path
from typing import Any, Mapping, Sequence

from pipeline.yolo.offline import ensure_offline

ensure_offline()

from omegaconf import OmegaConf  # noqa: E402
from ultralytics.data.build import InfiniteDataLoader  # noqa: E402
from ultralytics.models.rtdetr.train import RTDETRTrainer  # noqa: E402
from ultralytics.models.yolo.detect import DetectionPredictor, DetectionTrainer, DetectionValidator  # noqa: E402
from ultralytics.utils import DEFAULT_CFG, RANK  # noqa: E402
from ultralytics.utils.torch_utils import unwrap_model  # noqa: E402

from ultralytics import YOLO  # noqa: E402

from pipeline.contracts import pad_fill  # noqa: E402
from pipeline.yolo.data import ChannelAwareLetterBox, build_channel_aware_dataset  # noqa: E402

log = logging.getLogger(__name__)

VARIANT_FILE = "variant.yaml"  # <run dir>/variant.yaml: {name, variant, train, model, seed, data}
INFO_FILE = "info.json"  # <run dir>/info.json: run-dependent values (seconds, date, git) that no stage reads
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


REPO_ROOT = Path(__file__).resolve().parents[2]  # the checkout holding this package (pipeline/yolo/trainer.py)


def relative_paths(values: Mapping[str, Any], root: str | Path | None = None) -> dict[str, Any]:
    """``values`` with every absolute path string under ``root`` (default: the working directory, the repository
    root of a stage) or under the checkout of this package (the MGA model yaml) made relative (posix), so that the
    same run in another checkout records the same text."""
    bases = [Path(root or Path.cwd()).resolve(), REPO_ROOT]
    out = {}
    for k, v in values.items():
        if isinstance(v, str) and os.path.isabs(v):
            p = Path(v).resolve()
            for base in bases:
                if p.is_relative_to(base):
                    v = p.relative_to(base).as_posix()
                    break
            # else: outside the checkout (e.g. a dataset on another disk), inherently run-dependent: kept
        out[k] = v
    return out


def normalise_checkpoint(path: str | Path, root: str | Path | None = None) -> None:
    """Rewrite a finished ultralytics checkpoint without its run-dependent fields: no ``date`` and no ``git`` record
    (the commit, branch and absolute root of the checkout), and ``train_args`` and the model's ``args`` with paths
    relative to ``root`` (see :func:`relative_paths`). Written through a temp file (a kill leaves the old file).

    What stays: ultralytics' version and licence strings, the weights, the metrics and results.csv's rows.
    """
    import torch
    from ultralytics.utils.patches import torch_load

    path = Path(path)
    ckpt = torch_load(path, map_location="cpu")
    ckpt.pop("date", None)
    ckpt.pop("git", None)
    if isinstance(ckpt.get("train_args"), dict):
        ckpt["train_args"] = relative_paths(ckpt["train_args"], root)
    for key in ("model", "ema"):
        m = ckpt.get(key)
        if m is not None and isinstance(getattr(m, "args", None), Mapping):
            m.args = relative_paths(dict(m.args), root)
        if m is not None and isinstance(getattr(m, "yaml", None), dict) and "yaml_file" in m.yaml:
            m.yaml = relative_paths(m.yaml, root)
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(ckpt, tmp)
    os.replace(tmp, path)


class PrefetchInfiniteDataLoader(InfiniteDataLoader):
    """ultralytics' InfiniteDataLoader whose epoch is produced by a background thread, ``depth`` batches ahead.

    For loaders without worker processes (ultralytics sets ``workers=0`` on the CPU): decoding and augmentation
    (OpenCV, NumPy; both release the GIL) then overlap the forward/backward of the main thread. The thread makes
    the same ``next()`` calls on the same iterator in the same order as the main thread would; it is the only
    thread that draws from ``random``/``np.random`` during an epoch (the training step draws from neither) and it
    stops at the epoch's last batch, before ultralytics changes the dataset (``close_mosaic``) or validates, so every
    batch is the one the main thread would have built. Installed by :meth:`MotionTrainer.get_dataloader`.
    """

    depth = 2

    def __iter__(self):
        if self.iterator is None:
            self.iterator = self._get_iterator()
        it, n = self.iterator, len(self)
        q: queue.Queue = queue.Queue(maxsize=self.depth)
        stop = threading.Event()

        def produce() -> None:
            try:
                for _ in range(n):
                    if stop.is_set():
                        return
                    q.put((None, next(it)))
            except BaseException as exc:  # noqa: BLE001  re-raised in the consumer
                q.put((exc, None))

        worker = threading.Thread(target=produce, name="train-prefetch", daemon=True)
        worker.start()
        try:
            for _ in range(n):
                exc, batch = q.get()
                if exc is not None:
                    raise exc
                yield batch
        finally:  # also when the loop breaks early (OOM retry, stop): let the thread finish, then go on
            stop.set()
            while worker.is_alive():
                try:
                    q.get(timeout=0.05)
                except queue.Empty:
                    pass
            worker.join()


def same_weights(a: str | Path, b: str | Path) -> bool:
    """Whether two checkpoints hold bit-identical model tensors (same keys, ``torch.equal`` for each)."""
    import torch
    from ultralytics.utils.patches import torch_load

    sa, sb = (torch_load(p, map_location="cpu")["model"].float().state_dict() for p in (a, b))
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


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

    def __init__(self, variant: Mapping[str, Any], mga_hidden: int, val_every: int = 1, prefetch: bool = False) -> None:
        self.variant, self.mga_hidden = dict(variant), int(mga_hidden)
        # every rank must skip the same validations (validate() broadcasts the EMA buffers under DDP)
        self.val_every, self.prefetch = int(val_every), bool(prefetch)

    def __call__(self, trainer: Any) -> None:  # the callback does nothing: it is a carrier
        return None

    @classmethod
    def find(cls, callbacks: Mapping[str, Sequence[Any]] | None) -> VariantRecord | None:
        return next((c for c in (callbacks or {}).get(cls.EVENT, []) if isinstance(c, cls)), None)


def check_ddp_validation(world_size: int, val_every: int, patience: int) -> None:
    """Refuse ``val_every`` > 1 with early stopping under DDP: :meth:`validation_due` reads the stopper, which
    ultralytics updates on rank 0 only, so the ranks could disagree on a skipped validation and hang."""
    if world_size > 1 and val_every > 1 and patience > 0:
        raise ValueError(f"val_every {val_every} with patience {patience} on {world_size} devices (DDP): the ranks "
                         "could disagree on a skipped validation and hang; set train.val_every: 1 or train.patience: 0")


class _StepClock:
    """Callbacks that time each training batch (seconds into ``trainer._step_seconds``); they read the clock only."""

    @staticmethod
    def start(trainer: Any) -> None:
        trainer._step_t0 = time.perf_counter()

    @staticmethod
    def stop(trainer: Any) -> None:
        t0 = getattr(trainer, "_step_t0", None)
        if t0 is not None and hasattr(trainer, "_step_seconds"):
            trainer._step_seconds.append(time.perf_counter() - t0)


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
        val_every: int | None = None,
        prefetch: bool | None = None,
    ) -> None:
        super().__init__(cfg, overrides, _callbacks)
        carried = VariantRecord.find(self.callbacks)
        self.val_every = max(int(val_every if val_every is not None else getattr(carried, "val_every", 1)), 1)
        self.prefetch = bool(prefetch if prefetch is not None else getattr(carried, "prefetch", False))
        self._init_variant(variant, mga_hidden)
        check_ddp_validation(self.world_size, self.val_every, int(self.args.patience or 0))
        self._step_seconds: list[float] = []
        self.add_callback("on_train_batch_start", _StepClock.start)
        self.add_callback("on_train_batch_end", _StepClock.stop)
        if RANK in {-1, 0}:  # ultralytics' args.yaml, with paths relative to the checkout (the same in any clone)
            from ultralytics.utils import YAML

            YAML.save(self.save_dir / "args.yaml", relative_paths(vars(self.args)))
        import torch

        if self.device.type == "cpu":
            # ultralytics' select_device leaves one core free (torch threads = cpu_count - 1); train.cpu_threads
            # decides (0 = every core; the speed of each setting: reports/bench/threads.md)
            import os

            torch.set_num_threads(int(cpu_threads) or os.cpu_count() or 1)
        # the training's thread count (ultralytics' final validation resets it: read it here, not at the end)
        self._torch_threads = torch.get_num_threads()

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
            self.add_callback(VariantRecord.EVENT, VariantRecord(self.variant, self.mga_hidden, self.val_every,
                                                                 self.prefetch))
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

    def validation_due(self) -> bool:
        """Validate this epoch: every ``val_every``-th, the last, and whenever ultralytics' early stopping may stop."""
        final = self.epoch + 1 >= self.epochs
        return final or (self.epoch + 1) % self.val_every == 0 or self.stopper.possible_stop or self.stop

    def replay_validation_draws(self) -> None:
        """Load the val images as a validation would, without inference: the val transforms draw from Python's
        ``random`` (ultralytics' ``Format`` flips BGR with probability ``bgr``, one draw per image, in the main
        process when the loader has no workers), so a skipped validation must draw the same for the training
        augmentations that follow to be the ones of a run that validates every epoch."""
        for _ in getattr(self, "test_loader", None) or ():  # a DDP rank without a val loader draws nothing
            pass

    def validate(self) -> tuple[dict | None, float | None]:
        """ultralytics' validation when :meth:`validation_due`; otherwise NaN metrics (results.csv) and fitness None,
        which ultralytics' early stopping ignores and which never equals ``best_fitness`` (no best.pt write)."""
        if self.validation_due():
            return super().validate()
        self.replay_validation_draws()
        if self.best_fitness is None:  # ultralytics would write best.pt while best_fitness == fitness (None == None)
            self.best_fitness = float("-inf")  # replaced by the first real validation (any fitness > -inf)
        return {k: float("nan") for k in self.metrics}, None

    def save_metrics(self, metrics: dict) -> None:
        """results.csv as ultralytics writes it (its own format), plus the cumulative ``optimizer_steps`` column, and
        with ``time`` NaN: the seconds since the start go to ``<run>/info.json`` so the csv hashes the same on a
        rerun. (The column stays: ultralytics' ``plot_results`` addresses the columns by position.)"""
        metrics = {**metrics, "optimizer_steps": self.optimizer_steps}
        keys, vals = list(metrics), list(metrics.values())
        n = len(metrics) + 2
        self.csv.parent.mkdir(parents=True, exist_ok=True)
        header = "" if self.csv.exists() else ("%s," * n % ("epoch", "time", *keys)).rstrip(",") + "\n"
        with open(self.csv, "a", encoding="utf-8") as f:
            f.write(header + ("%.6g," * n % (self.epoch + 1, math.nan, *vals)).rstrip(",") + "\n")
        self._record_info(epoch_seconds={str(self.epoch + 1): round(time.time() - self.train_time_start, 3)})

    def _record_info(self, **entries: Any) -> None:
        """Merge ``entries`` into ``<run>/info.json`` (dict values merged one level deep; not a stage output)."""
        from pipeline.io import atomic_write_json

        path = Path(self.save_dir) / INFO_FILE
        try:
            doc = json.loads(path.read_text()) if path.is_file() else {}
        except ValueError:
            doc = {}
        for k, v in entries.items():
            doc[k] = {**doc.get(k, {}), **v} if isinstance(v, dict) and isinstance(doc.get(k), dict) else v
        atomic_write_json(path, doc)

    def final_eval(self) -> None:
        """ultralytics' final step (optimizer stripped from last.pt and best.pt, best.pt validated), then both
        checkpoints rewritten without run-dependent fields (:func:`normalise_checkpoint`); the date and git record
        they held go to ``info.json``."""
        super().final_eval()
        if RANK not in {-1, 0}:
            return
        from datetime import datetime

        from ultralytics.utils import GIT, __version__

        self._record_info(date=datetime.now().astimezone().isoformat(), ultralytics=__version__,
                          git={"root": str(GIT.root), "branch": GIT.branch, "commit": GIT.commit},
                          train_seconds=round(time.time() - self.train_time_start, 3), **self._step_floor())
        for f in (self.last, self.best):
            if Path(f).is_file():
                normalise_checkpoint(f)

    def _step_floor(self) -> dict[str, Any]:
        """The in-run step floor for info.json: median and count of the timed batches, the optimiser steps, the
        torch threads and the machine (to scale this run's seconds on another machine)."""
        import os
        import platform
        import statistics

        import torch

        sec = getattr(self, "_step_seconds", [])
        return {"floor_step_seconds": round(statistics.median(sec), 4) if sec else None, "timed_batches": len(sec),
                "optimizer_steps": self.optimizer_steps, "batch": int(self.batch_size),
                "torch_threads": getattr(self, "_torch_threads", torch.get_num_threads()),
                "cpu": platform.processor() or platform.machine(),
                "cpu_count": os.cpu_count(),
                "loadavg_end": [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else None}

    def get_dataloader(self, dataset_path: str, batch_size: int = 16, rank: int = 0, mode: str = "train"):
        """ultralytics' loader; the train loader prefetches in a thread (``prefetch``) when it has no workers."""
        loader = super().get_dataloader(dataset_path, batch_size, rank, mode)
        if mode == "train" and self.prefetch and loader.num_workers == 0 and type(loader) is InfiniteDataLoader:
            loader.__class__ = PrefetchInfiniteDataLoader  # same object and state, only __iter__ differs
        return loader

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
