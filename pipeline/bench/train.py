"""``python -m pipeline.bench train``: where a demo training run's wall time goes, and what the throughput settings
(``train.val_every``, ``train.prefetch``) save, measured in one run of the benchmark.

    python -m pipeline.bench train [--run rgb] [--epochs 0] [--train-sequences 0] [--val-sequences 0] [--threads 0]

Builds the demo data in a temporary folder with the stages themselves (``synth``, ``ingest``, ``masks``, ``pack``
of the run's mask kind, each in its own process; the profile's sizes unless ``--train-sequences``/``--val-sequences``
shrink them), then trains run ``--run`` twice, back to back, with the real train stage (``python -m pipeline.train
--callbacks pipeline.bench.train:split_callbacks``, :class:`pipeline.yolo.trainer.MotionTrainer`) at the profile's
imgsz, batch and nbs:

- ``before``: the settings of the committed demo: validation after every epoch (``val_every: 1``), batches built in
  the main thread between steps (``prefetch: false``);
- ``after``: the profile's settings as configured now.

``--epochs`` shortens both runs (0 = the profile's); ``close_mosaic`` is scaled with it, so that the share of
mosaic epochs stays the profile's. ``--threads`` sets ``train.cpu_threads`` for both (0 = the profile's): on a
CPU shared with other jobs, two OpenMP threads wait for each other at every parallel region and a step can take
100x its time alone; one thread degrades gracefully.

Each run's wall time (from the stage's call of its ``train`` function to ultralytics' ``on_train_end``; the process
start is ``process_s``) is split with ultralytics callbacks and wrappers on the trainer instance (its behaviour
unchanged):

- ``steps``: from ``on_train_batch_start`` to ``on_train_batch_end``: preprocess, forward, loss, backward, the
  optimiser step and the EMA update, per batch;
- ``loader``: waiting for the next batch (from the end of one step, or from the epoch's start, to the next step);
- ``validation``: the per-epoch validations (a skipped one replays the val loader's random draws: counted here);
- ``final_eval``: ultralytics' last step (optimizer stripped from the checkpoints, ``best.pt`` validated) and the
  checkpoints' normalisation;
- ``checkpointing``: ``save_model`` (last.pt / best.pt every epoch) and the ``on_model_save`` callbacks (the resume
  copy of :mod:`pipeline.train`);
- ``plotting``: ultralytics' plots (off in the demo: ``plots: false``);
- ``setup``: from the call to ``on_train_start`` (dataset yaml, model, label cache, optimizer);
- ``other``: the rest (per-epoch bookkeeping: results.csv, EMA attributes, scheduler, progress bar).

The **floor** is the run's own ``steps`` time (the forward+backward+optimiser steps, measured in the run, under the
same machine load as the rest of it; on a shared machine a separately timed loop differs by 3x from one minute to
the next). The **ratio** of a run is its wall time over that floor, i.e. wall time per optimiser step over the mean
step; ``loop_ratio`` leaves out what happens once per run (``setup``, ``final_eval``), and ``profile_ratio`` adds
those once to the loop of a run of the profile's own length (``profile_steps``): the ratio the profile's run would
have when ``--epochs`` or the sequences shrink the benchmark. Goal: ``profile_ratio`` of ``after`` at most 1.5x.
One caveat: the prefetch thread loads *during* the steps, so on a saturated CPU it lengthens them a little, which
lowers the ``after`` ratio; the wall time after/before is the plain measure of what the settings save. For
reference, ``ratio_separate_floor`` uses the median of 6 steps timed alone at the end of the run (in
``on_train_end``), on mosaic batches drawn beforehand (``floor_step_s``).

The two runs are also checked for the claim of ``val_every`` and ``prefetch``: their ``last.pt`` weights must be
bit-identical (``last_pt_identical``). Results to ``reports/bench/train.{json,md}``.
"""
from __future__ import annotations

import json
import logging
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

from omegaconf import DictConfig, OmegaConf

from pipeline.bench.record import machine, write_record
from pipeline.io import atomic_write_json

log = logging.getLogger(__name__)

GOAL = 1.5
FLOOR_STEPS, FLOOR_WARMUP = 6, 2
PARTS = ("steps", "loader", "validation", "final_eval", "checkpointing", "plotting", "setup", "other")
BEFORE = {"val_every": 1, "prefetch": False}  # the committed demo's behaviour
LOAD_NOTE = ("other jobs shared the machine: 7 agents on its 2 cores when the committed numbers were measured; "
             "absolute seconds are noisy, the ratios compare runs measured back to back")


def bench_config(cfg: DictConfig, root: Path, epochs: int = 0, train_sequences: int = 0,
                 val_sequences: int = 0, threads: int = 0) -> DictConfig:
    """The params with every data and model path under ``root`` and the optional shrinking applied."""
    c = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    if threads:
        c.train.cpu_threads = int(threads)
    c.synth.out_dir = c.data.raw_dir = str(root / "raw")
    c.data.interim_dir = str(root / "interim")
    c.masks.out_dir = str(root / "masks")
    c.data.packed_dir = str(root / "packed")
    c.train.out_dir = str(root / "models")
    if train_sequences:
        c.synth.train_sequences = int(train_sequences)
    if val_sequences:
        c.synth.val_sequences = int(val_sequences)
    if epochs:
        full = int(c.train.epochs)
        c.train.close_mosaic = int(round(int(c.train.close_mosaic) * int(epochs) / max(full, 1)))
        c.train.epochs = int(epochs)
    return c


def _stage(module: str, params: Path, *args: str) -> None:
    """``python -m pipeline.<module> --params params [args]`` (each stage in its own process, as DVC runs it)."""
    proc = subprocess.run([sys.executable, "-m", f"pipeline.{module}", "--params", str(params), *args],
                          capture_output=True, text=True)
    if proc.returncode:
        raise RuntimeError(f"pipeline.{module} failed ({proc.returncode}): {proc.stderr[-3000:]}")


def build_data(c: DictConfig, kind: str, root: Path) -> None:
    """synth, ingest, masks and pack (mask ``kind``) of the bench config ``c``, each stage in its own process."""
    params = root / "params_data.yaml"
    OmegaConf.save(c, params)
    for module, args in (("synth", ()), ("ingest", ()), ("masks", ()), ("pack", ("--kind", kind))):
        _stage(module, params, *args)


SPLIT_ENV = "PIPELINE_BENCH_TRAIN_SPLIT"  # where split_callbacks() writes the split of the run it instruments


class Split:
    """Callbacks and instance wrappers that split one training run's wall time into :data:`PARTS`."""

    def __init__(self) -> None:
        self.t = dict.fromkeys(PARTS + ("_replay",), 0.0)  # _replay: inside validation, reported apart
        self.t0 = self.mark = self.batch_start = 0.0
        self.trainer: Any = None
        self.validations = self.skipped = 0

    def callbacks(self) -> dict[str, list[Callable[[Any], None]]]:
        return {"on_train_start": [self.on_train_start], "on_train_epoch_start": [self.on_epoch_start],
                "on_train_batch_start": [self.on_batch_start], "on_train_batch_end": [self.on_batch_end],
                "on_train_end": [self.on_train_end]}

    def _timed(self, part: str, fn: Callable[..., Any], count: str | None = None) -> Callable[..., Any]:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.t[part] += time.perf_counter() - t
                if count:
                    setattr(self, count, getattr(self, count) + 1)
        return wrapper

    def on_train_end(self, tr: Any) -> None:
        """Close the split (the wall time ends here: after ultralytics' final step), time the floor on this
        trainer, and write it all to ``$PIPELINE_BENCH_TRAIN_SPLIT``."""
        wall = time.perf_counter() - self.t0
        replay = self.t.pop("_replay")
        self.t["other"] = max(wall - sum(v for k, v in self.t.items() if k != "other"), 0.0)
        doc = {"wall_s": wall, "split_s": dict(self.t), "optimizer_steps": int(tr.optimizer_steps),
               "batches_per_epoch": len(tr.train_loader), "validations": self.validations - self.skipped,
               "skipped_validations": self.skipped, "skipped_validation_replay_s": replay,
               "floor_steps_s": floor_step(tr, FLOOR_STEPS, FLOOR_WARMUP)}
        atomic_write_json(Path(os.environ[SPLIT_ENV]), doc)


    def on_train_start(self, tr: Any) -> None:
        self.t["setup"] = time.perf_counter() - self.t0
        self.trainer = tr
        tr.validate = self._timed("validation", tr.validate, "validations")
        tr.replay_validation_draws = self._timed("_replay", tr.replay_validation_draws, "skipped")
        tr.save_model = self._timed("checkpointing", tr.save_model)
        tr.final_eval = self._timed("final_eval", tr.final_eval)
        for name in ("plot_training_samples", "plot_metrics", "plot_training_labels"):
            setattr(tr, name, self._timed("plotting", getattr(tr, name)))
        run_callbacks = tr.run_callbacks

        def timed_callbacks(event: str) -> None:  # the resume copy runs as an on_model_save callback
            if event != "on_model_save":
                return run_callbacks(event)
            t = time.perf_counter()
            run_callbacks(event)
            self.t["checkpointing"] += time.perf_counter() - t

        tr.run_callbacks = timed_callbacks

    def on_epoch_start(self, tr: Any) -> None:
        self.mark = time.perf_counter()

    def on_batch_start(self, tr: Any) -> None:
        self.batch_start = time.perf_counter()
        self.t["loader"] += self.batch_start - self.mark

    def on_batch_end(self, tr: Any) -> None:
        self.mark = time.perf_counter()
        self.t["steps"] += self.mark - self.batch_start


def split_callbacks() -> dict[str, list[Callable[[Any], None]]]:
    """The callbacks of a :class:`Split` started now, for ``python -m pipeline.train --callbacks
    pipeline.bench.train:split_callbacks`` (called right before the stage's ``train``)."""
    split = Split()
    split.t0 = time.perf_counter()
    return split.callbacks()


def floor_step(trainer: Any, n: int = FLOOR_STEPS, warmup: int = FLOOR_WARMUP) -> list[float]:
    """Seconds of ``n`` forward+backward+optimiser steps of ``trainer``'s model on mosaic batches of its train set
    (drawn first, so that no loading overlaps a step), after ``warmup`` untimed ones."""
    trainer.prefetch = False
    loader = trainer.get_dataloader(trainer.data["train"], batch_size=trainer.batch_size, rank=-1, mode="train")
    batches = []
    for b in loader:
        batches.append(b)
        if len(batches) >= n + warmup:
            break
    model = trainer.model
    model.train()
    out = []
    for i in range(n + warmup):
        t = time.perf_counter()
        batch = trainer.preprocess_batch(dict(batches[i % len(batches)]))
        loss, _ = model(batch)
        trainer.scaler.scale(loss.sum()).backward()
        trainer.optimizer_step()
        if i >= warmup:
            out.append(time.perf_counter() - t)
    return out


def profile_steps(cfg: DictConfig) -> int:
    """Optimiser steps of a run at the profile's own size (synthetic data; nbs <= batch: one step per batch)."""
    every = int((cfg.synth.get("sample_every") or {}).get("train", 1) or 1)  # every k-th frame is a training image
    n_train = int(cfg.synth.train_sequences) * -(-int(cfg.synth.frames) // every)
    batches = -(-n_train // int(cfg.train.batch))
    return int(cfg.train.epochs) * max(batches // max(round(int(cfg.train.nbs) / int(cfg.train.batch)), 1), 1)


def timed_run(c: DictConfig, run: str, label: str, settings: dict[str, Any], root: Path,
              full_steps: int = 0) -> tuple[dict[str, Any], Path]:
    """Train ``run`` with ``settings`` over train.* into ``<out_dir>/<label>`` (the train stage in its own process,
    instrumented by :func:`split_callbacks`); its split, floor and ratios, and its run dir. ``full_steps``: the
    optimiser steps of the profile's own run, for the extrapolated ``profile_ratio``."""
    rc = OmegaConf.create(OmegaConf.to_container(c, resolve=True))
    rc.train.out_dir = str(Path(c.train.out_dir) / label)
    for k, v in settings.items():
        rc.train[k] = v
    params, split_file = root / f"params_{label}.yaml", root / f"split_{label}.json"
    OmegaConf.save(rc, params)
    log.info("bench train: %s run of %s (%s)", label, run, settings)
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pipeline.train", "--params", str(params), "--run", run,
                           "--callbacks", "pipeline.bench.train:split_callbacks"],
                          env={**os.environ, SPLIT_ENV: str(split_file)}, capture_output=True, text=True)
    if proc.returncode:
        raise RuntimeError(f"pipeline.train failed ({proc.returncode}): {proc.stderr[-3000:]}")
    process = time.perf_counter() - t
    sp = json.loads(split_file.read_text())
    wall, parts, steps = sp["wall_s"], sp["split_s"], int(sp["optimizer_steps"])
    floors = sp["floor_steps_s"]
    floor = statistics.median(floors)
    per_step = wall / max(steps, 1)
    fixed = parts["setup"] + parts["final_eval"]  # once per run, whatever its length
    loop_ratio = (wall - fixed) / max(parts["steps"], 1e-9)
    in_loop = parts["steps"] / max(steps, 1)
    full_steps = int(full_steps or steps)
    run_dir = Path(rc.train.out_dir) / run
    doc = {
        "settings": {k: rc.train[k] for k in ("val_every", "prefetch")},
        "wall_s": round(wall, 2), "process_s": round(process, 2), "optimizer_steps": steps,
        "batches_per_epoch": sp["batches_per_epoch"], "validations": sp["validations"],
        "skipped_validations": sp["skipped_validations"],
        "skipped_validation_replay_s": round(sp["skipped_validation_replay_s"], 2),
        "split_s": {k: round(v, 2) for k, v in parts.items()},
        "split_share": {k: round(v / wall, 4) for k, v in parts.items()},
        "in_loop_step_s": round(in_loop, 4),
        "floor_step_s": round(floor, 4), "floor_steps_s": [round(x, 4) for x in floors],
        "wall_per_step_s": round(per_step, 4),
        "ratio": round(wall / max(parts["steps"], 1e-9), 3),
        "loop_ratio": round(loop_ratio, 3),
        "profile_steps": full_steps,
        "profile_ratio": round(loop_ratio + fixed / max(full_steps * in_loop, 1e-9), 3),
        "ratio_separate_floor": round(per_step / floor, 3),
        "best_pt": (run_dir / "weights" / "best.pt").is_file(),
    }
    return doc, run_dir


TITLE = "Training throughput"


def _md(doc: dict[str, Any]) -> list[str]:
    """The markdown body (after the machine line of :func:`pipeline.bench.record.report_lines`)."""
    b, a = doc["runs"]["before"], doc["runs"]["after"]
    L = ["",
         f"Run `{doc['run']}` of the `{doc['profile']}` profile: {doc['epochs']} epochs (close_mosaic "
         f"{doc['close_mosaic']}), imgsz {doc['imgsz']}, batch {doc['batch']}, nbs {doc['nbs']}, "
         f"{doc['torch_threads']} torch thread(s), "
         f"{doc['train_images']} train / {doc['val_images']} val images (the demo data built by the stages "
         "in a temporary folder); the two runs back to back (each its own train-stage process) in one run of "
         "`python -m pipeline.bench train`.", "",
         "| part | before: s | share | after: s | share |", "|---|---|---|---|---|"]
    for k in PARTS:
        L.append(f"| {k} | {b['split_s'][k]:.1f} | {100 * b['split_share'][k]:.1f} % | {a['split_s'][k]:.1f} | "
                 f"{100 * a['split_share'][k]:.1f} % |")
    L += [f"| **wall** | **{b['wall_s']:.1f}** | | **{a['wall_s']:.1f}** | |", "",
          "| | before | after |", "|---|---|---|"]
    for key, name in (("settings", "settings"), ("optimizer_steps", "optimiser steps"),
                      ("validations", "validations (per epoch)"), ("skipped_validations", "skipped validations"),
                      ("wall_per_step_s", "wall s per optimiser step"),
                      ("in_loop_step_s", "floor: s per step in the run"),
                      ("ratio", "ratio to the floor (this run)"), ("loop_ratio", "ratio, epochs only"),
                      ("profile_ratio", f"**ratio at the profile's {b['profile_steps']} steps**"),
                      ("floor_step_s", f"s per step timed alone after the run (median of {FLOOR_STEPS})"),
                      ("ratio_separate_floor", "ratio to that")):
        L.append(f"| {name} | {b[key]} | {a[key]} |")
    L += ["", f"Goal: at most {GOAL}x the floor per optimiser step (at the profile's length): before "
          f"{b['profile_ratio']:.2f}, after {a['profile_ratio']:.2f}, "
          f"**{'met' if a['profile_ratio'] <= GOAL else 'not met'}**. Wall time after / before: "
          f"{a['wall_s'] / b['wall_s']:.2f}.", "",
          f"`last.pt` weights of the two runs bit-identical: **{doc['last_pt_identical']}** (validation every epoch "
          "and main-thread loading against the settings after); `best.pt` written: before "
          f"{b['best_pt']}, after {a['best_pt']}.", ""]
    if doc.get("torch_threads", 0) < (doc["machine"].get("cpus") or 0):
        L += [f"With {doc['torch_threads']} torch thread(s) on {doc['machine']['cpus']} CPUs the steps are slower "
              "against the parts that run on one thread (loading, NMS and metrics in validation) than with every "
              "core, so on an otherwise idle machine these ratios would be higher (not measured here).", ""]
    if b["split_s"]["setup"] > 2 * a["split_s"]["setup"]:
        L += ["The first run's `setup` is longer, probably because it also holds what the process does only once "
              "(imports on first use; not separated); the ratio at the profile's length spreads it over that many "
              "steps.", ""]
    return L


def bench_train(cfg: DictConfig, out: Path, run: str = "rgb", epochs: int = 0, train_sequences: int = 0,
                val_sequences: int = 0, threads: int = 0) -> dict[str, Any]:
    """Run the benchmark (see the module docstring) and write train.{json,md} under ``out``."""
    from pipeline.config import run_spec

    kind = str(run_spec(cfg, run).variant.get("mask") or "dual")
    after = {k: cfg.train.get(k, v) for k, v in BEFORE.items()}
    started = time.perf_counter()
    doc: dict[str, Any] = {
        "machine": machine(),
        "load_note": LOAD_NOTE,
        "run": run, "profile": str(cfg.get("profile", ""))}
    with tempfile.TemporaryDirectory(prefix="bench_train_") as td:
        c = bench_config(cfg, Path(td), epochs, train_sequences, val_sequences, threads)
        t = time.perf_counter()
        build_data(c, kind, Path(td))
        doc["data_build_s"] = round(time.perf_counter() - t, 1)
        packed = Path(c.data.packed_dir) / kind
        doc.update(torch_threads=int(c.train.cpu_threads) or os.cpu_count(), epochs=int(c.train.epochs),
                   close_mosaic=int(c.train.close_mosaic), imgsz=int(c.train.imgsz),
                   batch=int(c.train.batch), nbs=int(c.train.nbs),
                   train_images=len(list((packed / "images" / "train").glob("*.png"))),
                   val_images=len(list((packed / "images" / "val").glob("*.png"))))
        runs, dirs = {}, {}
        for label, settings in (("before", BEFORE), ("after", after)):
            runs[label], dirs[label] = timed_run(c, run, label, settings, Path(td), profile_steps(cfg))
        doc["runs"] = runs
        from pipeline.yolo.trainer import same_weights

        doc["last_pt_identical"] = same_weights(dirs["before"] / "weights" / "last.pt",
                                                dirs["after"] / "weights" / "last.pt")
    doc["goal"] = {"max_profile_ratio": GOAL, "met": runs["after"]["profile_ratio"] <= GOAL}
    write_record(doc, out, "train", TITLE, _md, note=LOAD_NOTE, started=started)
    log.info("bench train: profile ratio before %.2f, after %.2f; last.pt identical %s -> %s",
             runs["before"]["profile_ratio"], runs["after"]["profile_ratio"], doc["last_pt_identical"],
             out / "train.md")
    return doc
