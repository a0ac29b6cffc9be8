"""Stage ``train@<run>``: train one run (an ablation variant with one seed) from scratch with ultralytics.

    python -m pipeline.train --run dual_mga_s1 [key=value ...]      # --variant is the same option

Reads ``train.*``, ``model.*``, ``ablation.runs.<run>`` (variant and training seed) and its variant
``ablation.variants.<variant>`` (whose optional ``train`` overrides replace train.* for that variant: a peer's own
recipe, or ``mask_dropout: p``, the recipe beyond the paper of :class:`pipeline.yolo.data.MaskDropout`, which goes
into the run's data.yaml instead of ultralytics' arguments); reads the packed dataset of the variant's mask (``<data.packed_dir>/<mask>/dataset.yaml``). Writes the run
directory ``<train.out_dir>/<run>/``:
``weights/best.pt``, ``weights/last.pt``, ``results.csv``, ``args.yaml`` (ultralytics), ``data.yaml`` (the dataset
yaml of this run: ``channels`` 3 or 4 and the variant's ``pad_fill``) and ``variant.yaml`` (the resolved variant,
training, model and data settings; what decides whether an interrupted run may be resumed). Beside the outputs, the
run's seconds and its in-run step time (the floor: the median forward+backward+optimiser step, measured in the run)
go to ``<train.timing_dir>/<run>.json`` (committed with the run's metrics, read by no stage: a rerun on another
machine leaves ``dvc.lock`` as it was).

Schedule: ``train.nbs`` is ultralytics' nominal batch: gradients are accumulated over ``round(nbs / batch)`` batches
before each optimiser step. ``train.cpu_threads`` sets torch's intra-op threads for CPU training after ultralytics'
device selection (which leaves one core free: ``cpu_count - 1``).

Resume: after every epoch the run's files (``last.pt``, ``results.csv``, ``args.yaml``, ``variant.yaml``) are copied
to ``<train.out_dir>/.resume/<run>/`` (not a DVC output: ``dvc repro`` deletes a stage's outputs before it runs it,
and DVC's run cache, which lets a repro restore a run that a queued experiment trained, only works for outputs that
are not ``persist``). When ``weights/last.pt`` (in the run directory, or else in that copy) is from an unfinished run
whose ``variant.yaml`` equals the current one, training continues from it (ultralytics ``resume``); when the
configuration changed, the run starts over (logged). A finished run with an unchanged configuration is kept as is
(DVC decides whether the stage runs at all). The copy is removed when the run finishes.
"""
from __future__ import annotations

import hashlib
import logging
import os
import shutil
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from omegaconf import DictConfig, OmegaConf

from pipeline import contracts
from pipeline.config import ConfigError, DataError, run_spec, run_stage
from pipeline.io import atomic_write_text

log = logging.getLogger("pipeline.train")

RECORD_VERSION = 2  # bump when the meaning of a run changes, so old unfinished runs are not resumed
# train.* keys passed to ultralytics unchanged (the rest of train.* is ours: out_dir).
RECIPE_KEYS = ("mask_dropout",)  # the variant's train.* keys that are ours, not ultralytics' (they go into data.yaml)
TRAIN_KEYS = (
    "epochs", "batch", "nbs", "imgsz", "optimizer", "lr0", "warmup_epochs", "device", "workers", "close_mosaic",
    "mosaic", "hsv_h", "hsv_s", "hsv_v", "fliplr", "patience", "plots",
)


def dataset_fingerprint(root: Path) -> str:
    """A cheap fingerprint of a packed dataset: its yaml text and every image/label file's relative name and size.

    Used only to refuse resuming a run on data that changed; sizes (not mtimes) so that a DVC checkout of the same
    data does not count as a change.
    """
    h = hashlib.sha256(contracts.packed_yaml(root).read_bytes())
    for sub in ("images", "labels"):
        for p in sorted((root / sub).rglob("*")):
            if p.is_file():
                h.update(f"{p.relative_to(root).as_posix()}:{p.stat().st_size}\n".encode())
    return h.hexdigest()[:16]


def run_record(cfg: DictConfig, name: str, packed: Path, packed_label: str | None = None) -> dict[str, Any]:
    """Everything that defines run ``name`` (compared on resume, written as variant.yaml).

    ``packed_label`` names the dataset in the record (default: ``packed``); pass the path as configured (e.g.
    ``data/packed/dual``) so that moving the checkout does not count as a configuration change.
    """
    spec = run_spec(cfg, name)
    v = OmegaConf.to_container(spec.variant, resolve=True)
    assert isinstance(v, dict)
    v.pop("export", None)  # how a variant is exported does not define its training run
    try:
        pad_fill = contracts.pad_fill(int(v["channels"]), str(v["pad"]))
    except (KeyError, ValueError) as exc:
        raise ConfigError(f"ablation.variants.{name}: {exc}") from exc
    train = OmegaConf.to_container(cfg.train, resolve=True)
    assert isinstance(train, dict)
    train.pop("timing_dir", None)  # where the seconds are recorded does not define the run
    model = OmegaConf.to_container(cfg.model, resolve=True)
    return {
        "version": RECORD_VERSION,
        "name": name,
        "variant_name": spec.variant_name,
        "variant": v,
        "pad_fill": pad_fill,
        "seed": spec.seed,
        "train": {**train, **(v.get("train") or {})},  # the variant's own recipe wins
        "model": model,
        "data": {"packed": packed_label or packed.as_posix(), "fingerprint": dataset_fingerprint(packed)},
    }


def write_data_yaml(run_dir: Path, packed: Path, channels: int, pad_fill: Sequence[int],
                    recipe: Mapping[str, Any] | None = None) -> Path:
    """The run's dataset yaml: the packed one with ``channels`` and ``pad_fill`` of the variant, and the variant's
    :data:`RECIPE_KEYS` when set (absent otherwise, so a paper row's yaml is unchanged).

    Split paths are relative to the yaml (no ``path`` key; ultralytics then resolves against the yaml's folder, from
    any CWD). ``label_cache_dir: .`` keeps ultralytics' label cache in the run directory instead of inside the
    packed dataset (a DVC output of ``pack`` that must not change after it ran).
    """
    src = OmegaConf.to_container(OmegaConf.load(contracts.packed_yaml(packed)), resolve=True)
    assert isinstance(src, dict)
    doc: dict[str, Any] = {}
    for split in ("train", "val", "test"):
        if src.get(split):
            doc[split] = Path(os.path.relpath((packed / src[split]).resolve(), run_dir.resolve())).as_posix()
    doc.update(names=src["names"], channels=int(channels), pad_fill=[int(x) for x in pad_fill], label_cache_dir=".")
    doc.update({k: v for k, v in (recipe or {}).items() if v})
    path = run_dir / "data.yaml"
    atomic_write_text(path, "# Written by pipeline.train for this run (see its module docstring).\n"
                      + OmegaConf.to_yaml(OmegaConf.create(doc)))
    return path


def recipe_of(variant: Mapping[str, Any], name: str) -> dict[str, Any]:
    """The variant's :data:`RECIPE_KEYS` (checked: ``mask_dropout`` in [0, 1) and only for a motion-channel model)."""
    recipe = {k: (variant.get("train") or {})[k] for k in RECIPE_KEYS if k in (variant.get("train") or {})}
    p = recipe.get("mask_dropout")
    if p is not None:
        if not isinstance(p, (int, float)) or not 0.0 <= float(p) < 1.0:
            raise ConfigError(f"ablation.variants.{name}.train.mask_dropout: {p!r} must be a number in [0, 1)")
        if p and int(variant.get("channels", 3)) <= 3:
            raise ConfigError(f"ablation.variants.{name}.train.mask_dropout: {p} on a {variant.get('channels')}-channel "
                              "variant, which has no motion channel to drop")
        recipe["mask_dropout"] = float(p)
    return recipe


def write_timing(timing_dir: str | Path, run: str, run_dir: Path) -> Path | None:
    """Copy the run's ``info.json`` (seconds, step floor, machine) into its timing record, section ``train``."""
    import json

    from pipeline.yolo.trainer import INFO_FILE

    src = run_dir / INFO_FILE
    if not src.is_file():
        return None
    return contracts.update_timing(timing_dir, run, "train", json.loads(src.read_text()))


def _clear_run(run_dir: Path) -> None:
    """Remove a previous run's files (ultralytics would otherwise mix its plots/weights into the new run)."""
    if run_dir.exists():
        shutil.rmtree(run_dir)


RESUME_FILES = ("weights/last.pt", "results.csv", "args.yaml", "variant.yaml")  # variant.yaml: trainer.VARIANT_FILE


def resume_dir(run_dir: Path) -> Path:
    """``<train.out_dir>/.resume/<run>``: the copy of an unfinished run that survives DVC deleting the outputs."""
    return run_dir.parent / ".resume" / run_dir.name


def snapshot_run(run_dir: Path) -> None:
    """Copy the resumable files of ``run_dir`` to :func:`resume_dir` (each through a temp file: a kill mid-copy
    leaves the previous copy)."""
    snap = resume_dir(run_dir)
    for rel in RESUME_FILES:
        src = run_dir / rel
        if src.is_file():
            dst = snap / rel
            dst.parent.mkdir(parents=True, exist_ok=True)
            tmp = dst.with_name(f".{dst.name}.tmp")
            shutil.copy2(src, tmp)
            os.replace(tmp, dst)


def restore_run(run_dir: Path) -> bool:
    """Put the snapshot back when the run directory has no ``last.pt`` (DVC deleted it); True when it did."""
    snap = resume_dir(run_dir)
    if (run_dir / "weights" / "last.pt").is_file() or not (snap / "weights" / "last.pt").is_file():
        return False
    _clear_run(run_dir)
    shutil.copytree(snap, run_dir)
    log.info("%s: restored the interrupted run from %s", run_dir.name, snap)
    return True


def train(
    cfg: DictConfig,
    run: str,
    packed_dir: str | Path | None = None,
    callbacks: Mapping[str, Sequence[Callable[[Any], None]]] | None = None,
) -> Path:
    """Train (or resume, or keep) run ``run``; returns the run directory.

    Args:
        cfg: the params.
        run: a key of ``ablation.runs`` (a seed-0 run is named like its variant).
        packed_dir: parent of the packed datasets (default ``data.packed_dir``).
        callbacks: extra ultralytics callbacks, ``{event: [fn, ...]}`` (tests use them to interrupt a run).
    """
    from pipeline.yolo.model import model_yaml_for
    from pipeline.yolo.trainer import VARIANT_FILE, checkpoint_state, read_run_record, trainer_class

    name = run
    mask = run_spec(cfg, name).variant.get("mask")
    if not mask:
        raise ConfigError(f"ablation.variants.{run_spec(cfg, name).variant_name}: no `mask` (short | long | dual)")
    packed_label = contracts.packed_dir(cfg.data.packed_dir if packed_dir is None else packed_dir, str(mask)).as_posix()
    packed = Path(packed_label).resolve()
    if not contracts.packed_yaml(packed).is_file():
        raise DataError(
            f"{contracts.packed_yaml(packed)}: packed dataset for mask {mask!r} missing; "
            f"run `dvc repro pack@{mask}` (or `python -m pipeline.pack --kind {mask}`)"
        )
    record = run_record(cfg, name, packed, packed_label)
    v = record["variant"]
    try:
        model_yaml = model_yaml_for(v)
    except ValueError as exc:
        raise ConfigError(f"ablation.variants.{record['variant_name']}: {exc}") from exc

    run_dir = contracts.run_dir(cfg.train.out_dir, name).resolve()
    restore_run(run_dir)
    last = run_dir / "weights" / "last.pt"
    resume = False
    if last.is_file():
        old = read_run_record(run_dir)
        state = checkpoint_state(last)
        if old != record:
            log.info("%s: configuration changed since the run in %s; starting over", name, run_dir)
        elif state == "finished":
            log.info("%s: run in %s is finished with this configuration; kept", name, run_dir)
            return run_dir
        elif state == "unfinished":
            log.info("%s: resuming the interrupted run from %s", name, last)
            resume = True
    if not resume:
        _clear_run(run_dir)
        shutil.rmtree(resume_dir(run_dir), ignore_errors=True)
    run_dir.mkdir(parents=True, exist_ok=True)
    recipe = recipe_of(v, record["variant_name"])
    data_yaml = write_data_yaml(run_dir, packed, int(v["channels"]), record["pad_fill"], recipe)
    atomic_write_text(run_dir / VARIANT_FILE, OmegaConf.to_yaml(OmegaConf.create(record)))

    t = record["train"]
    device = str(t["device"])
    if resume:
        # Ultralytics restores every training arg from last.pt; only the dataset yaml is re-pointed.
        overrides: dict[str, Any] = {"resume": str(last), "data": str(data_yaml)}
    else:
        overrides = {k: t[k] for k in TRAIN_KEYS if k in t}
        overrides.update(
            model=model_yaml,  # a yaml, never a *.pt name: nothing is downloaded, training is from scratch
            data=str(data_yaml),
            project=str(run_dir.parent),  # absolute: a relative project lands under ultralytics' runs_dir
            name=name,
            exist_ok=True,
            seed=record["seed"],
            deterministic=True,
            pretrained=False,
            amp=device not in ("cpu", "mps"),  # mixed precision on GPUs only; explicit, so CPU runs stay fp32
            val=True,
            device=device,
        )
        # the variant's own recipe (e.g. RT-DETR's optimizer, or its deterministic/amp notes) wins over train.*
        overrides.update({k: val for k, val in (v.get("train") or {}).items()
                          if k not in ("cpu_threads", "out_dir", "timing_dir", *RECIPE_KEYS)})
    cls = trainer_class(v)
    trainer = cls(overrides=overrides, variant=v, mga_hidden=int(record["model"]["mga_hidden"]),
                  cpu_threads=int(t.get("cpu_threads", 0)), val_every=int(t.get("val_every", 1)),
                  prefetch=bool(t.get("prefetch", False)))
    # ultralytics saves (and calls on_model_save) on rank 0 only
    trainer.add_callback("on_model_save", lambda tr: snapshot_run(Path(tr.save_dir)))
    for event, fns in (callbacks or {}).items():
        for fn in fns:
            trainer.add_callback(event, fn)
    if Path(trainer.save_dir).resolve() != run_dir:
        raise RuntimeError(f"ultralytics chose run dir {trainer.save_dir}, expected {run_dir}")
    log.info("%s: training %s (%s) on %s for %s epochs", name, model_yaml, v, data_yaml, t["epochs"])
    trainer.train()
    shutil.rmtree(resume_dir(run_dir), ignore_errors=True)  # finished: nothing left to resume
    timing_dir = cfg.train.get("timing_dir")
    if timing_dir:
        log.info("%s: seconds and step floor in %s", name, write_timing(timing_dir, name, run_dir))
    return run_dir


def load_callbacks(spec: str | None) -> dict[str, list[Callable[[Any], None]]] | None:
    """``MODULE:FUNCTION`` -> ``FUNCTION()``, extra ultralytics callbacks ``{event: [fn, ...]}`` (instrumentation:
    ``python -m pipeline.bench train`` times a run of this stage in its own process); None for None."""
    if not spec:
        return None
    module, _, name = spec.partition(":")
    if not module or not name:
        raise ConfigError(f"--callbacks {spec!r}: expected MODULE:FUNCTION")
    import importlib

    try:
        factory = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"--callbacks {spec!r}: {exc}") from exc
    return factory()


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m pipeline.train --variant NAME [--callbacks MODULE:FUNCTION] [key=value ...]``."""

    def extra(parser: Any) -> None:
        parser.add_argument("--run", "--variant", dest="run", required=True,
                            help="run to train (a key of ablation.runs; a seed-0 run is named like its variant)")
        parser.add_argument("--callbacks", default=None, metavar="MODULE:FUNCTION",
                            help="extra ultralytics callbacks from FUNCTION() (instrumentation; default: none)")

    return run_stage(
        "pipeline.train",
        "Train one run (a variant with a seed) from scratch into <train.out_dir>/<run>/ (resumes an interrupted run). "
        "Reads train.*, model.*, ablation.runs.<run>, its variant and <data.packed_dir>/<mask>/dataset.yaml.",
        lambda cfg, run, callbacks=None: train(cfg, run, callbacks=load_callbacks(callbacks)),
        argv,
        extra,
    )


if __name__ == "__main__":
    raise SystemExit(main())
