"""``python -m pipeline.bench gpu --out DIR [--dry-run] [--device cuda:0] [--budget-s S]``: the GPU check, one run.

Made for a short loan of a GPU machine (DEVELOPERS.md, *The machine*; the commands are in the README, "Checking a GPU
machine"): no DVC, no Hydra, no data but what it generates; it calls the stages' own functions and writes only
``DIR/gpu.json`` and ``DIR/gpu.md`` (rewritten atomically after every section, so a run that is killed still leaves
what it measured). ``--dry-run`` is the same code on the CPU at tiny sizes (the test ``tests/bench/test_gpu.py``).

Sections, in order (each one guarded: an exception is recorded with its text and the next section runs; a section
that needs a failed one is skipped and says after which, and so is every section that would start after the time
budget):

1. ``machine``: GPU, torch / CUDA / cuDNN versions, CPU model and count, the runtimes' versions.
2. ``data``: one synthetic sequence (:func:`pipeline.scene.synthesize_sequence`, 1344x756, VisDrone-like), its
   labels through the ingest rules (:func:`pipeline.visdrone.convert_rows`).
3. ``frontend``: the online front end (:func:`pipeline.frontend_config.make_frontend` mode ``online``, the serving
   ``masks.online.long_mode``) on those frames, per frame on the steady frames, OpenCV with its default threads and
   with 1 thread (the pipelined stream's setting); its dual masks feed the next sections.
4. ``dataset``: packed 4-channel PNGs (:func:`pipeline.contracts.pack_arrays`) at every size, the dataset yaml.
5. ``train``: for 320 (demo) and 640 (paper) px and for ``rgb`` and ``dual_mga``, a short run of the project's
   trainer (:class:`pipeline.yolo.bench.BenchTrainer`, i.e. MotionTrainer with results.csv read without polars) with
   the paper profile's recipe (conf/train/paper.yaml: SGD, batch 8, nbs 64 = one optimiser step per 8 batches,
   mosaic, 8 workers), AMP on a GPU, deterministic as pipeline.train sets it; ``warmup_epochs`` 0 and
   ``close_mosaic`` 0 so the few timed batches are steady-state ones. Timed after every batch (GPU sync); the first
   batches are warm-up (excluded). Each run has its status; the section is ``error`` when one failed and
   ``incomplete`` when one was skipped by the training budget.
6. ``export``: the export stage itself (``python -m pipeline.export`` in its own process, as DVC runs it: ONNX
   through ultralytics' exporter, onnxslim, parity against PyTorch with onnxruntime on the CPU, a TensorRT engine
   where TensorRT exists) on the weights the training left (an untrained checkpoint of the same architecture when
   that run did not happen); then the stage's own parity check (:func:`pipeline.parity.compare`, the same bound)
   for the model on the check's device against onnxruntime. A variant whose export fails, times out or fails
   either parity fails the section (a failed device parity alone still lets latency and stream run).
7. ``latency``: the network at batch 1 on a tensor already on the device, FP32 and FP16 (``model.half()``), rgb and
   dual_mga alternating in rounds (same machine state), median and p95, the dual_mga / rgb ratio against the paper's
   x1.104 (79.6 / 72.1 FPS, TensorRT on a Jetson); onnxruntime CPU the same way; and the whole
   :meth:`~pipeline.yolo.infer.Detector.detect` (letterbox, copies, network, NMS) on a frame.
8. ``tensorrt``: "not available: <reason>" unless ``import tensorrt`` works; then the engine's latency and the
   export stage's verdict on it (:data:`pipeline.parity.ENGINE_BOUND`: its measured score and box differences);
   an engine not built, or one that failed its verdict, fails the section.
9. ``stream``: the online runtime (:func:`pipeline.runtime.drive`, what ``pipeline.stream`` runs) with the GPU
   dual_mga detector, sequential and pipelined (front end of frame t+1 in a thread while the detector runs frame t),
   the threads split as the stream splits them (:func:`pipeline.runtime.thread_split`).

Budget: the whole run must fit 7 minutes on one H100 (``--budget-s`` 360 by default: no section starts after it,
training stops at 60 % of it and the latency rounds stop at it; what remains after the budget is one section's
unbreakable tail). Numbers are from one run on one machine, untrained or briefly trained weights (the architecture's
cost, not its accuracy).

Precision: "FP32" means FP32. PyTorch lets cuDNN run FP32 convolutions as TF32 on GPUs that have it; the latency,
detect() and stream sections and the device parity run with TF32 off (:func:`pipeline.yolo.bench.strict_fp32`),
training with PyTorch's defaults as pipeline.train does (both recorded: ``precision``, ``machine.tf32_defaults``).

Verdict: ``passed`` is true when every section is ``ok`` (``tensorrt`` may be ``not available``); ``summary`` says
in one line each section's status (the per-run statuses of train and export, and why a section was skipped). It is
the first line of gpu.md and logged at the end, and the command exits 1 when the check did not pass.
"""
from __future__ import annotations

import datetime as dt
import importlib.metadata as md
import logging
import math
import os
import platform
import shutil
import sys
import tempfile
import time
import traceback
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable

import cv2
import numpy as np

from pipeline.paper import TABLE1

log = logging.getLogger(__name__)

VARIANTS = ("rgb", "dual_mga")
# the paper's Table I detector FPS (pipeline.paper): dual_mga costs rgb's FPS / its own
PAPER = {"fps_rgb": TABLE1["rgb"].fps, "fps_dual_mga": TABLE1["dual_mga"].fps,
         "ratio": round(TABLE1["rgb"].fps / TABLE1["dual_mga"].fps, 3),
         "where": "Table I: Jetson Orin Nano, TensorRT FP16"}
CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
TRAIN_RECIPE_KEYS = ("optimizer", "lr0", "mosaic", "hsv_h", "hsv_s", "hsv_v", "fliplr", "patience")
SCHEMA = 1


@dataclass(frozen=True)
class Plan:
    """Sizes and counts of one run (:func:`plan_for`)."""

    device: str
    dry_run: bool
    budget_s: float
    train_share: float  # training stops at this fraction of the budget
    frame_size: tuple[int, int]  # (w, h) of the generated frames
    frames: int
    train_sizes: tuple[int, ...]
    latency_sizes: tuple[int, ...]  # the first one feeds the stream
    batch: int
    nbs: int
    workers: int
    train_batches: int  # batches per training run, warm-up included
    train_warmup: int
    val_images: int
    latency_warmup: int
    latency_rounds: int
    latency_iters: int  # per round, variant and precision
    ort_iters: int  # onnxruntime CPU: per round and variant
    detect_frames: int
    stream_rounds: int


def plan_for(dry_run: bool, device: str | None = None, budget_s: float | None = None) -> Plan:
    """The full plan for one H100 (7 minutes in all) or the CPU dry run's tiny one."""
    if dry_run:
        return Plan(device=device or "cpu", dry_run=True, budget_s=600.0 if budget_s is None else budget_s, train_share=0.8,
                    frame_size=(320, 180), frames=10, train_sizes=(64,), latency_sizes=(64,), batch=2, nbs=4,
                    workers=0, train_batches=4, train_warmup=1, val_images=2, latency_warmup=1, latency_rounds=2,
                    latency_iters=3, ort_iters=2, detect_frames=3, stream_rounds=1)
    return Plan(device=device or "cuda:0", dry_run=False, budget_s=360.0 if budget_s is None else budget_s, train_share=0.6,
                frame_size=(1344, 756), frames=64, train_sizes=(320, 640), latency_sizes=(640, 320), batch=8, nbs=64,
                workers=8, train_batches=48, train_warmup=8, val_images=4, latency_warmup=30, latency_rounds=6,
                latency_iters=50, ort_iters=10, detect_frames=40, stream_rounds=2)


# ------------------------------------------------------------------------------------------------ helpers
def _finite(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by its string ('nan', 'inf'): strict JSON, and visible."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    if isinstance(obj, dict):
        return {str(k): _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return _finite(obj.item())
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _stats(values: list[float]) -> dict[str, Any]:
    from pipeline.timing import stats

    return {**stats(values), "n": len(values)}


def paper_recipe() -> dict[str, Any]:
    """The paper profile's training recipe (conf/train/base.yaml, then paper.yaml: what Hydra's defaults compose),
    the keys that do not depend on the run's length or the machine."""
    import yaml

    doc: dict[str, Any] = {}
    for name in ("base", "paper"):
        doc.update({k: v for k, v in (yaml.safe_load((CONF_DIR / "train" / f"{name}.yaml").read_text()) or {}).items()
                    if k != "defaults"})
    return {k: doc[k] for k in TRAIN_RECIPE_KEYS if k in doc}


def third_party_imports() -> dict[str, str]:
    """Distribution -> version of every installed distribution that has a module imported by now."""
    mapping = md.packages_distributions()
    names = {d for m in list(sys.modules) if "." not in m for d in mapping.get(m, ())}
    out = {}
    for n in sorted(names, key=str.lower):
        try:
            out[n] = md.version(n)
        except md.PackageNotFoundError:
            continue
    return out


PRECISION = ("FP32 figures (latency, detect(), stream, the device parity) run with TF32 off "
             "(pipeline.yolo.bench.strict_fp32); "
             "training runs with PyTorch's defaults (AMP, cuDNN convolutions in TF32 where the GPU has it), as "
             "pipeline.train does")


class Check:
    """One run of the check: the plan, the shared state between sections, the record, the writer."""

    def __init__(self, cfg: Any, plan: Plan, out: Path, work: Path) -> None:
        self.cfg, self.plan, self.out, self.work = cfg, plan, out, work
        self.t0 = time.perf_counter()
        self.deadline = self.t0 + plan.budget_s
        self.state: dict[str, Any] = {}
        from pipeline.bench.record import machine

        self.doc: dict[str, Any] = {"schema": SCHEMA, "dry_run": plan.dry_run, "device": plan.device,
                                    "date": dt.datetime.now().isoformat(timespec="seconds"),
                                    "machine": machine(opencv=cv2.__version__),
                                    "budget_s": plan.budget_s, "plan": asdict(plan), "paper": PAPER,
                                    "precision": PRECISION, "sections": {}}

    # -- bookkeeping
    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def section(self, name: str, fn: Callable[[], Any], needs: tuple[str, ...] = ()) -> None:
        """Run ``fn`` as section ``name`` (see the module docstring) and write the files."""
        secs = self.doc["sections"]
        failed = [n for n in needs if secs.get(n, {}).get("status") not in USABLE]
        if failed:
            why = ", ".join(f"{n} {secs.get(n, {}).get('status', 'not run')}" for n in failed)
            secs[name] = {"status": "skipped", "reason": f"skipped because an earlier section did not succeed: {why}",
                          "after_failure": failed}
        elif time.perf_counter() > self.deadline:
            secs[name] = {"status": "skipped", "reason": f"time budget: {self.elapsed():.0f} s of "
                                                          f"{self.plan.budget_s:.0f} s used before it started"}
        else:
            log.info("gpu check: %s (%.0f s so far)", name, self.elapsed())
            t = time.perf_counter()
            try:
                result = fn()
                status = result.pop("_status", "ok") if isinstance(result, dict) else "ok"
                secs[name] = {"status": status, "result": result}
            except Exception as exc:  # noqa: BLE001  one section's failure must not cost the others
                log.exception("gpu check: section %s failed", name)
                secs[name] = {"status": "error", "error": f"{type(exc).__name__}: {exc}"[:2000],
                              "traceback": traceback.format_exc()[-3000:]}
            secs[name]["seconds"] = round(time.perf_counter() - t, 2)
        self.write()

    def write(self) -> None:
        """gpu.json and gpu.md as they stand (the project's benchmark record writer: atomic, load average)."""
        from pipeline.bench.record import write_record

        self.doc["elapsed_s"] = round(self.elapsed(), 1)
        self.doc["within_budget"] = self.elapsed() <= self.plan.budget_s
        self.doc["passed"], self.doc["summary"] = passed(self.doc), summary_line(self.doc)
        title = "GPU check" + (", dry run on the CPU" if self.plan.dry_run else "")
        write_record(_finite(self.doc), self.out, "gpu", title, markdown_body, note="at the last write")

    def cfg_for(self, imgsz: int) -> Any:
        """params with the run directories, export folder and size of this check's ``imgsz`` runs."""
        from omegaconf import OmegaConf

        c = OmegaConf.create(OmegaConf.to_container(self.cfg, resolve=True))
        c.train.out_dir = str(self.work / f"models_{imgsz}")
        c.export.out_dir = str(self.work / f"export_{imgsz}")
        c.train.imgsz = int(imgsz)
        OmegaConf.set_struct(c, True)
        return c

    # -- sections
    @staticmethod
    def _fp32(fn: Callable[[], dict[str, Any]]) -> dict[str, Any]:
        """``fn()`` with FP32 as FP32 (:func:`pipeline.yolo.bench.strict_fp32`); the flags it ran with in its
        result."""
        from pipeline.yolo.bench import strict_fp32

        with strict_fp32() as flags:
            return {**fn(), "tf32": flags}

    def machine(self) -> dict[str, Any]:
        import psutil

        from pipeline.env import cpu_model, versions
        from pipeline.yolo.bench import cuda_facts

        facts = cuda_facts(self.plan.device)
        if self.plan.device.startswith("cuda") and not facts["cuda_available"]:
            raise RuntimeError(f"--device {self.plan.device}, but torch sees no CUDA GPU (torch {facts['torch']}, "
                               f"CUDA build {facts['cuda_runtime']}); use --dry-run for the CPU")
        return {**facts, "cpu": cpu_model(), "cpu_count": os.cpu_count(),
                "cpu_affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
                "memory_gib": round(psutil.virtual_memory().total / 2**30, 1), "platform": platform.platform(),
                "opencv_threads": cv2.getNumThreads(),
                "versions": versions()}

    def data(self) -> dict[str, Any]:
        from pipeline.bench.motion import SYNTH_DEFAULTS
        from pipeline.scene import sequence_seed, synthesize_sequence
        from pipeline.visdrone import AnnotationRow, convert_rows, format_yolo

        w, h = self.plan.frame_size
        seq = synthesize_sequence({**SYNTH_DEFAULTS, "width": w, "height": h, "frames": self.plan.frames},
                                  sequence_seed(int(self.cfg.seed), "gpu", 0))
        rows: dict[int, list[AnnotationRow]] = {}
        for r in seq.rows:
            rows.setdefault(int(r[0]), []).append(AnnotationRow(*r))
        labels = [format_yolo(convert_rows(rows.get(t, []), w, h).boxes) for t in seq.frame_numbers]
        self.state.update(frames=list(seq.frames), labels=labels)
        return {"generator": "pipeline.scene.synthesize_sequence", "frames": len(seq.frames), "frame_size": [w, h],
                "boxes": sum(len(x.splitlines()) for x in labels)}

    def frontend(self) -> dict[str, Any]:
        from pipeline.frontend_config import make_frontend

        frames = self.state["frames"]
        long = int(self.cfg.masks.intervals.long)
        kind = str(self.cfg.ablation.variants["dual_mga"].mask)  # the mask the motion variant takes
        out: dict[str, Any] = {"long_mode": str(self.cfg.masks.online.long_mode),
                               "features": str(self.cfg.masks.online.features), "steady_after": long,
                               "frame_size": list(self.plan.frame_size), "mask_kind": kind}
        # importing ultralytics sets cv2.setNumThreads(0) (sequential OpenCV) in this process, as in the stream
        default_threads = cv2.getNumThreads()
        out["opencv_threads_in_process"] = default_threads
        masks = []
        for label, threads in (("opencv_all_cores", os.cpu_count() or 1), ("opencv_1_thread", 1)):
            cv2.setNumThreads(int(threads))
            try:
                fe = make_frontend(self.cfg, "online", stream="gpu-check", kinds=[kind])  # the one kind it reads
                ms, parts = [], {}
                for t, frame in enumerate(frames, start=1):
                    t0 = time.perf_counter()
                    r = fe.push(frame, t)
                    dt_ms = 1e3 * (time.perf_counter() - t0)
                    if label == "opencv_all_cores":
                        masks.append(getattr(r.masks, kind))
                    if t > long:
                        ms.append(dt_ms)
                        for k, v in (r.timings or {}).items():
                            if isinstance(v, (int, float)):
                                parts.setdefault(k, []).append(float(v))
            finally:
                cv2.setNumThreads(default_threads)
            st = _stats(ms)
            out[label] = {"threads": int(threads), "ms": st,
                          "fps_one_core_stream": round(1000.0 / st["median"], 1) if st["median"] else None,
                          "stages_ms_median": {k: round(float(np.median(v)), 3) for k, v in parts.items()}}
        out["cpu_count"] = os.cpu_count()
        self.state["masks"] = masks
        return out

    def dataset(self) -> dict[str, Any]:
        from pipeline.contracts import pack_arrays, write_dataset_yaml

        frames, masks, labels = self.state["frames"], self.state["masks"], self.state["labels"]
        n_train = self.plan.train_batches * self.plan.batch
        sizes = sorted(set(self.plan.train_sizes) | set(self.plan.latency_sizes))
        packed = {}
        for s in sizes:
            root = self.work / f"packed_{s}"
            for split in ("train", "val"):
                (root / "images" / split).mkdir(parents=True, exist_ok=True)
                (root / "labels" / split).mkdir(parents=True, exist_ok=True)
            uniq = []
            for i, (frame, mask, lab) in enumerate(zip(frames, masks, labels)):
                stem = f"gpu_{i + 1:07d}"
                img = root / "images" / "train" / f"{stem}.png"
                cv2.imwrite(str(img), pack_arrays(frame, mask, s))
                (root / "labels" / "train" / f"{stem}.txt").write_text(lab)
                uniq.append(stem)
                if i < self.plan.val_images:
                    for kind, suffix in (("images", ".png"), ("labels", ".txt")):
                        shutil.copyfile(root / kind / "train" / f"{stem}{suffix}", root / kind / "val" / f"{stem}{suffix}")
            # the train split repeats the frames to give exactly train_batches batches (links: no extra bytes)
            for k in range(len(uniq), n_train):
                src, dst = uniq[k % len(uniq)], f"gpu_{k + 1:07d}"
                for kind, suffix in (("images", ".png"), ("labels", ".txt")):
                    a, b = root / kind / "train" / f"{src}{suffix}", root / kind / "train" / f"{dst}{suffix}"
                    try:
                        os.link(a, b)
                    except OSError:
                        shutil.copyfile(a, b)
            for k in range(n_train, len(uniq)):  # more frames than the batches need
                for kind, suffix in (("images", ".png"), ("labels", ".txt")):
                    (root / kind / "train" / f"gpu_{k + 1:07d}{suffix}").unlink()
            write_dataset_yaml(root, ["train", "val"])
            packed[s] = root
        self.state["packed"] = packed
        return {"sizes": sizes, "train_images": n_train, "unique_frames": len(frames),
                "val_images": self.plan.val_images}

    def _run_dir(self, imgsz: int, name: str) -> Path:
        return self.work / f"models_{imgsz}" / name

    def _prepare_run(self, imgsz: int, name: str) -> tuple[dict[str, Any], Path]:
        """(variant, data.yaml) of run ``name`` at ``imgsz``, written as pipeline.train writes it."""
        import yaml
        from omegaconf import OmegaConf

        from pipeline.config import run_spec
        from pipeline.contracts import packed_yaml, pad_fill, run_data_yaml
        from pipeline.io import atomic_write_text

        v = OmegaConf.to_container(run_spec(self.cfg, name).variant, resolve=True)
        assert isinstance(v, dict)
        v.pop("export", None)
        packed = Path(self.state["packed"][imgsz]).resolve()
        src = yaml.safe_load(packed_yaml(packed).read_text())
        # the run's dataset yaml as pipeline.train writes it (docs/contracts.md): the packed splits, the variant's
        # channels and pad_fill, ultralytics' label cache in the run directory
        doc = {"train": str(packed / src["train"]), "val": str(packed / src["val"]), "names": src["names"],
               "channels": int(v["channels"]), "pad_fill": pad_fill(int(v["channels"]), str(v["pad"])),
               "label_cache_dir": "."}
        data_yaml = run_data_yaml(self.work / f"models_{imgsz}", name)
        data_yaml.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(data_yaml, yaml.safe_dump(doc, sort_keys=False))
        return v, data_yaml

    def train(self) -> dict[str, Any]:
        from pipeline.yolo.bench import reset_inference_flags, train_timed

        p = self.plan
        recipe = {**paper_recipe(), "batch": p.batch, "nbs": p.nbs, "workers": p.workers, "plots": False,
                  "close_mosaic": 0, "warmup_epochs": 0.0}
        stop_at = self.t0 + p.train_share * p.budget_s
        runs: dict[str, Any] = {}
        for s in p.train_sizes:
            for name in VARIANTS:
                key = f"{name}@{s}"
                if time.perf_counter() > stop_at:
                    runs[key] = {"status": "skipped", "reason": f"training budget ({p.train_share:.0%} of "
                                                                f"{p.budget_s:.0f} s) used"}
                    continue
                try:
                    v, data_yaml = self._prepare_run(s, name)
                    rec = train_timed(v, data_yaml, self._run_dir(s, name).parent, name,
                                      {**recipe, "imgsz": s}, p.device, p.train_batches, p.train_warmup, stop_at)
                    runs[key] = {"status": "ok", **rec}
                    log.info("train %s: %.1f images/s, %.4f s per batch (median), %s s per optimiser step", key,
                             rec["images_per_s"], rec["s_per_batch"]["median"], rec["s_per_optimizer_step"])
                except Exception as exc:  # noqa: BLE001  the other runs still go
                    log.exception("train %s failed", key)
                    runs[key] = {"status": "error", "error": f"{type(exc).__name__}: {exc}"[:2000]}
        flags = reset_inference_flags()
        return {"_status": runs_status(runs), "recipe": recipe, "deterministic": True,
                "flags_after": flags, "runs": runs}

    def export(self) -> dict[str, Any]:
        import subprocess

        from omegaconf import OmegaConf

        from pipeline import contracts
        from pipeline.yolo.bench import save_untrained

        out: dict[str, Any] = {}
        errors = 0
        trained = self.doc["sections"].get("train", {}).get("result", {}).get("runs", {})
        for s in self.plan.latency_sizes:
            cfg = self.cfg_for(s)
            for name in VARIANTS:
                weights = contracts.weights_path(cfg.train.out_dir, name, str(cfg.evaluate.weights))
                t = trained.get(f"{name}@{s}", {})
                if weights.is_file() and t.get("status") == "ok":
                    out[f"{name}@{s}"] = {"weights": f"trained {t['batches_run']} batches"}
                else:
                    v, _ = self._prepare_run(s, name)
                    save_untrained(v, weights, s)
                    out[f"{name}@{s}"] = {"weights": "untrained (no training run at this size)"}
            # the export stage itself (every variant of export.variants), as dvc would run it: its own process
            params = self.work / f"params_{s}.yaml"
            OmegaConf.save(cfg, params)
            t0 = time.perf_counter()
            left = max(60.0, self.deadline - time.perf_counter() + 60.0)
            try:
                proc = subprocess.run([sys.executable, "-m", "pipeline.export", "--params", str(params)],
                                      capture_output=True, text=True, timeout=min(600.0, left))
                code, tail = proc.returncode, proc.stderr.strip()[-1500:]
            except subprocess.TimeoutExpired as exc:
                code, tail = None, f"pipeline.export timed out after {exc.timeout:.0f} s"
            took = round(time.perf_counter() - t0, 2)
            for name in VARIANTS:
                rec = out[f"{name}@{s}"]
                rec["export_s_all_variants"] = took
                errors += not self._export_record(rec, cfg, name, code, tail)
        states = {r["status"] for r in out.values()}
        status = "ok" if not errors else "device parity failed" if states <= {"ok", "device parity failed"} else "error"
        return {"_status": status, "variants": out}

    def _export_record(self, rec: dict[str, Any], cfg: Any, name: str, code: int | None, tail: str) -> bool:
        """Fill ``rec`` from the export stage's record of ``name`` (exit ``code``, None: timed out; ``tail``: its
        stderr's end) and the device parity; whether both passed."""
        from pipeline import contracts

        folder = Path(cfg.export.out_dir) / name
        path = folder / "export.json"
        if code is None or not path.is_file() or (code and not (folder / "model.onnx").is_file()):
            rec.update(status="error", error=tail if code is None else f"pipeline.export exited {code}: {tail}")
            return False
        e = contracts.read_json(path, "export record")
        rec.update(onnx=e["onnx"], parity=e["parity"], tensorrt=e["tensorrt"])
        trt = e["tensorrt"]
        if not e["parity"]["passed"]:
            rec["status"] = "parity failed"
        elif isinstance(trt, dict) and not trt.get("passed"):
            rec["status"] = "tensorrt parity failed"
        elif code:
            rec["status"], rec["error"] = "error", f"pipeline.export exited {code}: {tail}"
        else:
            rec["status"] = "ok"
        try:
            rec["parity_device_torch_vs_onnxruntime"] = self._device_parity(cfg, name, folder)
        except Exception as exc:  # noqa: BLE001  the record says why
            rec["parity_device_torch_vs_onnxruntime"] = {"error": f"{type(exc).__name__}: {exc}"[:1000],
                                                         "passed": False}
        if rec["status"] == "ok" and not rec["parity_device_torch_vs_onnxruntime"]["passed"]:
            rec["status"] = "device parity failed"
        return rec["status"] == "ok"

    def _device_parity(self, cfg: Any, name: str, folder: Path) -> dict[str, Any]:
        """The export stage's own parity check (:func:`pipeline.parity.compare`, same bound) for a second pair of
        runtimes: the model on the check's device (strict FP32) against onnxruntime on the CPU."""
        from pipeline import contracts
        from pipeline.parity import Bound, compare, read_packed
        from pipeline.yolo.bench import strict_fp32
        from pipeline.yolo.infer import load_detector

        e = cfg.export
        files = contracts.run_val_images(cfg.train.out_dir, name)[: int(e.parity_frames)]
        dev = load_detector(folder / "model.pt", device=self.plan.device)
        ort = load_detector(folder / "model.onnx", device="cpu")
        ops = [(float(cfg.evaluate.conf), float(cfg.evaluate.iou), int(cfg.evaluate.max_det)),
               (float(e.predict_conf), float(cfg.evaluate.iou), int(e.predict_max_det))]
        atol = float(e.parity_atol)
        with strict_fp32():
            par = compare(dev, ort, [read_packed(f, dev.channels) for f in files], ops,
                          Bound(atol, atol, float(e.parity_match_iou)))
        return {"device": self.plan.device, "frames": len(files), **par,
                "passed": bool(par["max_abs_diff"] <= atol and par["detections_match"])}

    def latency(self) -> dict[str, Any]:
        from pipeline.yolo.bench import network_timer
        from pipeline.yolo.infer import load_detector

        p = self.plan
        out: dict[str, Any] = {"input": "random tensor already on the device, batch 1; network only (incl. sync)"}
        for s in p.latency_sizes:
            folder = Path(self.cfg_for(s).export.out_dir)
            dets = {n: load_detector(folder / n / "model.pt", device=p.device) for n in VARIANTS}
            timers = {(n, prec): network_timer(dets[n].model, dets[n].channels, s, p.device, prec == "fp16")
                      for n in VARIANTS for prec in ("fp32", "fp16")}
            ort = {n: load_detector(folder / n / "model.onnx", device="cpu") for n in VARIANTS}
            xs = {n: np.random.default_rng(0).random((1, ort[n].channels, s, s), dtype=np.float32) for n in VARIANTS}
            times: dict[tuple[str, str], list[float]] = {k: [] for k in timers}
            ort_ms: dict[str, list[float]] = {n: [] for n in VARIANTS}
            for fn in timers.values():
                fn(p.latency_warmup)
            for n in VARIANTS:
                ort[n].forward(xs[n])
            rounds = 0
            for r in range(p.latency_rounds):
                if rounds and time.perf_counter() > self.deadline:
                    break
                order = VARIANTS if r % 2 == 0 else VARIANTS[::-1]
                for n in order:
                    for prec in ("fp32", "fp16"):
                        times[(n, prec)] += timers[(n, prec)](p.latency_iters)
                    for _ in range(p.ort_iters):
                        t0 = time.perf_counter()
                        ort[n].forward(xs[n])
                        ort_ms[n].append(1e3 * (time.perf_counter() - t0))
                rounds += 1
            rec: dict[str, Any] = {"rounds": rounds, "rounds_planned": p.latency_rounds}
            for n in VARIANTS:
                rec[n] = {prec: _stats(times[(n, prec)]) for prec in ("fp32", "fp16")}
                rec[n]["onnxruntime_cpu"] = _stats(ort_ms[n])
                for prec in ("fp32", "fp16"):
                    rec[n][prec]["fps"] = round(1000.0 / rec[n][prec]["median"], 1)
            rec["ratio_dual_mga_over_rgb"] = {
                k: round(rec["dual_mga"][k]["median"] / rec["rgb"][k]["median"], 3)
                for k in ("fp32", "fp16", "onnxruntime_cpu")}
            rec["detect_ms"] = self._detect_path(dets)
            out[str(s)] = rec
            del dets, timers
        out["paper_ratio"] = PAPER["ratio"]
        return out

    def _detect_path(self, dets: dict[str, Any]) -> dict[str, Any]:
        """The whole Detector.detect (letterbox, host-device copies, network FP32, NMS) on the generated frames."""
        frames, masks = self.state["frames"], self.state["masks"]
        out: dict[str, Any] = {}
        for n, det in dets.items():
            det.detect(frames[0], masks[0] if det.channels == 4 else None)  # warm-up
            parts: dict[str, list[float]] = {}
            for i in range(self.plan.detect_frames):
                j = i % len(frames)
                det.detect(frames[j], masks[j] if det.channels == 4 else None)
                for k, v in det.last_timings.items():
                    parts.setdefault(k, []).append(v)
            total = [sum(x) for x in zip(*parts.values())]
            out[n] = {"total_ms": _stats(total), **{k: _stats(v)["median"] for k, v in parts.items()}}
        return out

    def tensorrt(self) -> dict[str, Any]:
        from pipeline.yolo.infer import load_detector, tensorrt_available

        ok, why = tensorrt_available()
        if not ok:
            return {"_status": "not available", "available": False, "reason": why}
        out: dict[str, Any] = {"available": True}
        exp = self.doc["sections"].get("export", {}).get("result", {}).get("variants", {})
        for key, rec in exp.items():
            trt = rec.get("tensorrt")
            if not isinstance(trt, dict):  # TensorRT imports here, so an engine that was not built is a failure
                out[key] = {"status": "not built", "reason": str(trt)}
                continue
            det = load_detector(trt["path"], device=self.plan.device)
            x = np.random.default_rng(0).random((1, det.channels, *det.imgsz), dtype=np.float32)
            for _ in range(self.plan.latency_warmup):
                det.forward(x)
            ms = []
            for _ in range(self.plan.latency_rounds * self.plan.latency_iters):
                t0 = time.perf_counter()
                det.forward(x)
                ms.append(1e3 * (time.perf_counter() - t0))
            par = trt.get("parity") or {}
            out[key] = {"status": "ok" if trt.get("passed") else "parity failed", "half": trt.get("half"),
                        "ms_incl_copies": _stats(ms), "parity_passed": trt.get("passed"),
                        "parity_max_abs_diff_scores": par.get("max_abs_diff_scores"),
                        "parity_max_abs_diff_boxes_scored": par.get("max_abs_diff_boxes_scored"),
                        "parity_bound": par.get("bound")}
        engines = {k: r for k, r in out.items() if isinstance(r, dict)}
        out["_status"] = "ok" if engines and all(r["status"] == "ok" for r in engines.values()) else "error"
        return out

    def stream(self) -> dict[str, Any]:
        from pipeline.frontend_config import make_frontend
        from pipeline.runtime import OnlineRuntime, drive, open_source, thread_split
        from pipeline.yolo.infer import load_detector

        p = self.plan
        s = p.latency_sizes[0]
        folder = self.work / "frames"
        folder.mkdir(exist_ok=True)
        for t, f in enumerate(self.state["frames"], start=1):
            cv2.imwrite(str(folder / f"{t:07d}.jpg"), f, [cv2.IMWRITE_JPEG_QUALITY, 95])
        export_dir = Path(self.cfg_for(s).export.out_dir)
        dets = {n: load_detector(export_dir / n / "model.pt", device=p.device) for n in VARIANTS}
        cv_default = cv2.getNumThreads()

        def one(name: str, pipelined: bool, max_frames: int | None = None) -> dict[str, Any]:
            det = dets[name]
            fe = (make_frontend(self.cfg, "online", stream=str(folder), kinds=[det.mask_kind or "dual"])
                  if det.channels == 4 else None)
            threads = thread_split(pipelined)
            if threads["opencv"] is not None:
                cv2.setNumThreads(int(threads["opencv"]))
            try:
                rt = OnlineRuntime(det, fe, det.mask_kind or "dual", det.channels == 4, None, conf=0.25)
                r = drive(rt, open_source(folder), pipelined, 2, max_frames)
            finally:
                cv2.setNumThreads(cv_default)
            st = {k: _stats(v)["median"] for k, v in r["stages"].items() if v}
            return {"fps": round(r["frames"] / r["wall_s"], 2), "frames": r["frames"], "stages_ms_median": st,
                    "opencv_threads": threads["opencv"] or cv_default}

        for n in VARIANTS:
            one(n, False, max_frames=4)  # warm-up
        runs: dict[str, list[dict[str, Any]]] = {}
        for r in range(p.stream_rounds):
            if r and time.perf_counter() > self.deadline:
                break
            for label, name, pipelined in (("dual_mga_sequential", "dual_mga", False),
                                           ("dual_mga_pipelined", "dual_mga", True), ("rgb_sequential", "rgb", False)):
                runs.setdefault(label, []).append(one(name, pipelined))
        best = {k: max(v, key=lambda x: x["fps"]) for k, v in runs.items()}
        seq = best["dual_mga_sequential"]["stages_ms_median"]
        front = seq.get("read_ms", 0.0) + seq.get("frontend_ms", 0.0)
        back = sum(seq.get(k, 0.0) for k in ("preprocess_ms", "detector_ms", "postprocess_ms"))
        bound = 1000.0 / max(front, back)
        return {"imgsz": s, "frame_size": list(p.frame_size), "frames": len(self.state["frames"]),
                "detector": f"dual_mga torch FP32 on {p.device} (TorchDetector)", "best_of_rounds": best,
                "fps_rounds": {k: [x["fps"] for x in v] for k, v in runs.items()},
                "front_thread_ms": round(front, 3), "detector_thread_ms": round(back, 3),
                "pipelined_bound_fps": round(bound, 2),
                "pipelined_fraction_of_bound": round(best["dual_mga_pipelined"]["fps"] / bound, 3)}

    def run(self) -> dict[str, Any]:
        self.section("machine", self.machine)
        self.section("data", self.data, needs=("machine",))
        self.section("frontend", self.frontend, needs=("data",))
        self.section("dataset", self.dataset, needs=("frontend",))
        self.section("train", self.train, needs=("dataset",))
        self.section("export", self.export, needs=("dataset",))
        self.section("latency", lambda: self._fp32(self.latency), needs=("export",))
        self.section("tensorrt", self.tensorrt, needs=("machine",))
        self.section("stream", lambda: self._fp32(self.stream), needs=("export",))
        self.doc["imports"] = third_party_imports()
        self.write()
        return self.doc


SECTIONS = ("machine", "data", "frontend", "dataset", "train", "export", "latency", "tensorrt", "stream")
PASSING = ("ok", "not available")  # a section in any other state fails the check
# what the sections after a section may still use: an export whose only failure is the device parity (the model on
# the GPU against onnxruntime) leaves every model file the latency and stream sections time
USABLE = ("ok", "device parity failed")


def runs_status(runs: dict[str, dict[str, Any]]) -> str:
    """A section's status from its runs': ``error`` when one failed, ``incomplete`` when one was skipped (the
    training budget) or none ran, else ``ok``."""
    states = [r["status"] for r in runs.values()]
    if any(st not in ("ok", "skipped") for st in states):
        return "error"
    return "ok" if states and all(st == "ok" for st in states) else "incomplete"


def passed(doc: dict[str, Any]) -> bool:
    """Whether every section ran and succeeded (TensorRT may be not available)."""
    secs = doc["sections"]
    return all(secs.get(n, {}).get("status") in PASSING for n in SECTIONS)


def summary_line(doc: dict[str, Any]) -> str:
    """One line: the verdict and each section's status, with the per-run statuses of train and export and why a
    section was skipped."""
    parts = []
    for name in SECTIONS:
        sec = doc["sections"].get(name)
        if sec is None:
            parts.append(f"{name} not run")
            continue
        res = sec.get("result") or {}
        runs = res.get("runs") if name == "train" else res.get("variants") if name == "export" else None
        detail = ""
        if isinstance(runs, dict) and runs:
            detail = " (" + ", ".join(f"{k} {r.get('status')}" for k, r in runs.items()) + ")"
        elif sec["status"] == "skipped":
            after = sec.get("after_failure")
            detail = f" (after {', '.join(after)} did not succeed)" if after else " (time budget)"
        elif sec["status"] == "error":
            detail = f" ({str(sec.get('error', '')).splitlines()[0][:120]})" if sec.get("error") else ""
        parts.append(f"{name} {sec['status']}{detail}")
    return f"gpu check {'passed' if passed(doc) else 'FAILED'}: " + "; ".join(parts)


def bench_gpu(cfg: Any, out: Path, dry_run: bool = False, device: str | None = None,
              budget_s: float | None = None) -> dict[str, Any]:
    """Run the check (see the module docstring) and write ``out/gpu.json`` and ``out/gpu.md``; returns the record,
    whose ``passed`` says whether every section succeeded and ``summary`` says so in one line (also logged)."""
    plan = plan_for(dry_run, device, budget_s)
    with tempfile.TemporaryDirectory(prefix="bench_gpu_") as td:
        doc = Check(cfg, plan, Path(out), Path(td)).run()
    log.info("gpu check: %.0f s; wrote %s and %s", doc["elapsed_s"], Path(out) / "gpu.json", Path(out) / "gpu.md")
    (log.info if doc["passed"] else log.error)("%s", doc["summary"])
    return doc


# ------------------------------------------------------------------------------------------------ markdown
def _f(x: Any, nd: int = 2) -> str:
    return f"{x:.{nd}f}" if isinstance(x, (int, float)) and not isinstance(x, bool) else str(x)


def markdown_body(doc: dict[str, Any]) -> list[str]:
    """gpu.md below its title and machine line (every figure in it comes from gpu.json): the verdict line and the
    section table, then one part per section that has results."""
    lines = _md_header(doc) + _md_sections(doc)
    for part in (_md_train, _md_latency, _md_export, _md_tensorrt, _md_frontend, _md_stream, _md_imports):
        lines += part(doc)
    return lines


def _result(doc: dict[str, Any], name: str) -> dict[str, Any]:
    return doc["sections"].get(name, {}).get("result") or {}


def _md_header(doc: dict[str, Any]) -> list[str]:
    """The verdict line, what ran and where, the precision note, the machine and runtimes."""
    m = _result(doc, "machine")
    lines = ["", f"**{doc.get('summary', '')}**", "",
             f"`python -m pipeline.bench gpu{' --dry-run' if doc['dry_run'] else ''}` on device `{doc['device']}`: "
             f"{doc.get('elapsed_s', '?')} s of a {doc['budget_s']:.0f} s budget. One run, one machine; untrained or "
             "briefly trained weights (the architecture's cost, not its accuracy). "
             f"{doc.get('precision', PRECISION)}.", ""]
    if m:
        v = m.get("versions") or {}
        gpu = f"GPU {m.get('gpu') or 'none'}" + (f" ({m.get('gpu_memory_gib')} GiB, compute "
                                                  f"{m.get('compute_capability')})" if m.get("gpu") else "")
        lines += [f"GPU and runtimes: {gpu}; torch {m.get('torch')} (CUDA {m.get('cuda_runtime')}, cuDNN "
                  f"{m.get('cudnn')}); CPU {m.get('cpu')} x{m.get('cpu_count')} (affinity {m.get('cpu_affinity')}), "
                  f"{m.get('memory_gib')} GiB; ultralytics {v.get('ultralytics')}, onnxruntime "
                  f"{v.get('onnxruntime')}.", ""]
    return lines


def _md_sections(doc: dict[str, Any]) -> list[str]:
    """One row per section: status, seconds, the reason or error's first line."""
    lines = ["| section | status | seconds | note |", "|---|---|---|---|"]
    for name, s in doc["sections"].items():
        note = s.get("reason") or s.get("error") or (s.get("result") or {}).get("reason", "")
        note = str(note).splitlines()[0][:200] if note else ""
        lines.append(f"| {name} | {s['status']} | {s.get('seconds', '')} | {note} |")
    return lines + [""]


def _md_train(doc: dict[str, Any]) -> list[str]:
    tr = _result(doc, "train")
    if not tr:
        return []
    rc = tr["recipe"]
    lines = ["## Training throughput", "",
             f"The project's trainer (MotionTrainer, results.csv read without polars), paper recipe "
             f"({rc.get('optimizer')}, batch {rc['batch']}, nbs {rc['nbs']}, mosaic {rc.get('mosaic')}, "
             f"{rc['workers']} workers), deterministic, one short run each; warm-up batches excluded; a batch's time "
             "includes waiting for the dataloader.", "",
             "| run | AMP | images/s | s/batch (median) | s/optimiser step | accumulate | timed batches | "
             "peak GPU GiB | setup s | loss finite |", "|---|---|---|---|---|---|---|---|---|---|"]
    for key, r in tr["runs"].items():
        if r["status"] != "ok":
            lines.append(f"| {key} | {r['status']}: {r.get('reason') or r.get('error', '')} |||||||||")
            continue
        lines.append(f"| {key} | {r['amp']} | {_f(r['images_per_s'], 1)} | {_f(r['s_per_batch']['median'], 4)} | "
                     f"{_f(r['s_per_optimizer_step'], 4)} | {r['accumulate']} | {r['timed_batches']} | "
                     f"{r['peak_gpu_memory_gib']} | {r['setup_s']} | {r['loss_finite']} |")
    return lines + [""]


def _md_latency(doc: dict[str, Any]) -> list[str]:
    lat = _result(doc, "latency")
    if not lat:
        return []
    lines = ["## Detector latency (batch 1)", "",
             f"{lat['input']}; rgb and dual_mga alternating in rounds. Paper: dual_mga costs x{lat['paper_ratio']} "
             f"in FPS ({PAPER['fps_rgb']} / {PAPER['fps_dual_mga']}, {PAPER['where']}).", "",
             "| imgsz | variant | FP32 ms median / p95 | FP16 ms median / p95 | FP16 FPS | onnxruntime CPU ms | "
             "detect() ms (letterbox+copies+net+NMS) |", "|---|---|---|---|---|---|---|"]
    for s, rec in lat.items():
        if not isinstance(rec, dict) or "ratio_dual_mga_over_rgb" not in rec:
            continue
        for n in VARIANTS:
            r = rec[n]
            lines.append(f"| {s} | {n} | {_f(r['fp32']['median'], 3)} / {_f(r['fp32']['p95'], 3)} | "
                         f"{_f(r['fp16']['median'], 3)} / {_f(r['fp16']['p95'], 3)} | {_f(r['fp16']['fps'], 1)} | "
                         f"{_f(r['onnxruntime_cpu']['median'], 2)} | "
                         f"{_f(rec['detect_ms'][n]['total_ms']['median'], 2)} |")
        q = rec["ratio_dual_mga_over_rgb"]
        lines.append(f"| {s} | **dual_mga / rgb** | x{_f(q['fp32'], 3)} | x{_f(q['fp16'], 3)} | "
                     f"(paper x{lat['paper_ratio']}) | x{_f(q['onnxruntime_cpu'], 3)} | |")
    return lines + [""]


def _md_export(doc: dict[str, Any]) -> list[str]:
    ex = _result(doc, "export")
    if not ex:
        return []
    lines = ["## ONNX export and parity", "",
             "`python -m pipeline.export` (the export stage, its own process): onnxruntime CPU against PyTorch CPU "
             "on the packed val frames, each through its own pre-processing; the model on the check's device "
             "against onnxruntime through the same check (`pipeline.parity.compare`).", "",
             "| run | status | weights | export s (both variants) | max abs diff (bound) | detections match | "
             f"input path | {doc['device']} torch vs ORT: max abs diff, detections match |",
             "|---|---|---|---|---|---|---|---|"]
    for key, r in ex["variants"].items():
        par = r.get("parity") or {}
        g = r.get("parity_device_torch_vs_onnxruntime") or {}
        paths = (par.get("input_path") or {}).get("agree", "")
        lines.append(f"| {key} | {r.get('status')} {r.get('error', '')[:120]} | {r.get('weights', '')} | "
                     f"{r.get('export_s_all_variants', '')} | {_f(par.get('max_abs_diff', ''), 6)} "
                     f"({par.get('atol', '')}) | {par.get('detections_match', '')} | "
                     f"{'agrees' if paths is True else 'DIFFERS' if paths is False else ''} | "
                     f"{_f(g.get('max_abs_diff', g.get('error', '')), 6)}, {g.get('detections_match', '')} |")
    return lines + [""]


def _md_tensorrt(doc: dict[str, Any]) -> list[str]:
    trt = doc["sections"].get("tensorrt", {})
    res = trt.get("result") or {}
    lines = ["## TensorRT", ""]
    if res.get("available") is False:
        return lines + [f"TensorRT: not available: {res['reason']}.", ""]
    if not res:
        return lines + [f"TensorRT: {trt.get('status', 'not run')}: {trt.get('reason') or trt.get('error', '')}", ""]
    lines += ["| run | status | ms incl. copies (median) | parity (engine bound) |", "|---|---|---|---|"]
    for key, r in res.items():
        if isinstance(r, dict):
            verdict = {True: "passed", False: "FAILED"}.get(r.get("parity_passed"), "")
            lines.append(f"| {key} | {r['status']} {r.get('reason', '')} | "
                         f"{_f((r.get('ms_incl_copies') or {}).get('median', ''), 3)} | {verdict} |")
    return lines + [""]


def _md_frontend(doc: dict[str, Any]) -> list[str]:
    fe = _result(doc, "frontend")
    if not fe:
        return []
    lines = ["## Online front end (CPU)", "",
             f"ORB, long mode `{fe['long_mode']}`, {fe['frame_size'][0]}x{fe['frame_size'][1]} frames, steady frames "
             f"only (after {fe['steady_after']}); {fe['cpu_count']} CPUs.", "",
             "| OpenCV threads | ms/frame median / p95 | frames/s of one stream |", "|---|---|---|"]
    for label in ("opencv_all_cores", "opencv_1_thread"):
        r = fe[label]
        lines.append(f"| {r['threads']} | {_f(r['ms']['median'])} / {_f(r['ms']['p95'])} | "
                     f"{_f(r['fps_one_core_stream'], 1)} |")
    return lines + [""]


def _md_stream(doc: dict[str, Any]) -> list[str]:
    st = _result(doc, "stream")
    if not st:
        return []
    lines = ["## Stream end to end", "",
             f"`pipeline.runtime.drive` over {st['frames']} JPEG frames {st['frame_size'][0]}x{st['frame_size'][1]}, "
             f"{st['detector']} at {st['imgsz']} px; best of the rounds {st['fps_rounds']}.", "",
             "| run | FPS | front end ms | detector ms (network) |", "|---|---|---|---|"]
    for k, r in st["best_of_rounds"].items():
        sm = r["stages_ms_median"]
        lines.append(f"| {k} | {_f(r['fps'], 1)} | {_f(sm.get('frontend_ms', '-'))} | "
                     f"{_f(sm.get('detector_ms', '-'))} |")
    return lines + ["", f"Pipelined bound 1000 / max(front {_f(st['front_thread_ms'])} ms, detector "
                        f"{_f(st['detector_thread_ms'])} ms) = {_f(st['pipelined_bound_fps'], 1)} FPS; the pipelined "
                        f"run reached {_f(st['pipelined_fraction_of_bound'], 3)} of it.", ""]


def _md_imports(doc: dict[str, Any]) -> list[str]:
    if not doc.get("imports"):
        return []
    return ["## Imported distributions", "", ", ".join(f"{k} {v}" for k, v in doc["imports"].items()), ""]
