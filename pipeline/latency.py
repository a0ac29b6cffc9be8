"""Stage ``latency``: per-frame latency of the front ends and of every exported detector (paper Sec. IV-A).

    python -m pipeline.latency [key=value ...]

Inputs: ``<export.out_dir>/<variant>/{model.pt,model.onnx[,model.engine]}`` for every variant of
``export.variants`` and the val frames of ``<data.interim_dir>/val/manifest.csv`` (decoded once, before timing, at
their native resolution: what a camera delivers).

Protocol (single process, ``time.perf_counter``, torch and onnxruntime on all CPUs): the val sequences are
replayed in frame order (cyclically if they are short). A frame is *steady* when its chain (consecutive frame
numbers) reaches back ``masks.intervals.long`` frames, i.e. the cascade has its full history; only steady frames
are timed. The first ``export.latency_warmup`` steady frames are untimed warm-up, then ``export.latency_frames``
frames are timed. First pass: per frame, the online front end (:func:`pipeline.frontend_config.make_frontend` mode
``online``, forced to ORB) and the offline front end (mode ``offline``: the very code that made the training
masks, SIFT once per frame, each interval matched independently with its own RANSAC); the ORB masks are kept as the
detectors' inputs. Then one pass per backend: on every frame each variant's detector runs (preprocess, network, NMS), in an
order that alternates every frame, so that ``rgb`` and ``dual_mga`` see the same machine state (and no other
runtime's idle threads compete with them). ``end_to_end_ms`` of a frame is the sum of its measured stages.

Output, per variant and backend (``torch`` | ``onnxruntime`` | ``tensorrt``), one record split in two files
(:func:`pipeline.contracts.split_latency`): the numbers in ``<export.latency_dir>/metrics/<variant>-<backend>.json``
(numbers only; not a DVC metric), the strings and settings (schema, variant, backend, device,
imgsz, weights, profile, frame_size, sequences, hardware, versions, the overhead's baseline and verdict) in
``<export.latency_dir>/info/<variant>-<backend>.json`` (this machine's timings: committed, never DVC outputs, so a
rerun leaves ``dvc.lock`` as it was), and ``<export.latency_dir>/records.json``, the stage's one DVC output: the
records written (variant, backend, channels, imgsz, weights, profile, frames, warmup; no timing). Joined, the record is; every ``*_ms`` value is
``{"median", "p95", "mean"}`` in milliseconds over the timed frames::

    {"schema": 1, "variant": "dual_mga", "backend": "onnxruntime", "device": "cpu", "channels": 4,
     "imgsz": [h, w], "weights": "models/export/dual_mga/model.onnx", "profile": "smoke",
     "frames": 40, "warmup": 5, "frame_size": [w, h], "sequences": [...],
     "frontend_orb_ms": {...},        # online ORB front end, the serving masks.online.long_mode (counted in
                                      # end_to_end for 4-channel variants only)
     "frontend_orb_<mode>_ms": {...}, # the same front end with each long mode (cascade | direct | refine)
     "frontend_sift_ms": {...},       # offline-style SIFT front end (for the paper's 135.27 ms comparison)
     "preprocess_ms": {...},          # channel-aware letterbox + normalisation
     "detector_ms": {...},            # the network on this backend (incl. host<->device copies)
     "postprocess_ms": {...},         # NMS + boxes back to frame coordinates
     "end_to_end_ms": {...},          # frontend_orb (4-channel only) + preprocess + detector + postprocess
     "fps": {"median", "p95", "mean"},  # 1000 / end_to_end_ms (p95 = the slow 5 %: 1000 / p95 ms)
     "detector_fps": {"median", "mean"},  # 1000 / detector_ms (the paper's Table I FPS is the detector's)
     "mga_overhead": null | {"baseline": "rgb", "detector_ratio", "end_to_end_ratio", "fps_baseline",
                             "detector_fps_baseline", "goal": 1.05, "meets_goal"},
     "hardware": {"cpu", "cpu_threads", "torch_threads", "gpu", "platform", "load_avg"},  # load: 1/5/15 min
     "hardware_label": "<cpu> (<n> threads), no GPU | GPU <name>",
     "versions": {"python", "torch", "onnxruntime", "opencv", "ultralytics", "tensorrt"}}

``mga_overhead`` is filled for every 4-channel variant when the baseline (``rgb``) was timed on the same backend in
the same run: ratio = median(variant) / median(rgb) (detector only, and end to end); the paper's Jetson TensorRT
figures are 79.6 / 72.1 FPS = 1.104; the goal here is <= 1.05 on onnxruntime. A backend that is not available
(no TensorRT engine or no GPU) has no file; the reason is logged.
"""
from __future__ import annotations

import logging
import os
import time
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np
from omegaconf import DictConfig, OmegaConf

from pipeline import contracts
from pipeline.config import ConfigError, DataError, run_spec, run_stage
from pipeline.contracts import FrameRow
from pipeline.env import hardware, hardware_label, versions
from pipeline.frontend_config import make_frontend, stream_id
from pipeline.io import atomic_write_json
from pipeline.timing import stats

log = logging.getLogger("pipeline.latency")

SCHEMA = 2
BASELINE = "rgb"
MAX_CYCLES = 1000  # safety bound on replays of the val frames
BACKEND_FILES = {"torch": "model.pt", "onnxruntime": "model.onnx", "tensorrt": "model.engine"}


RECORDS_FILE = "records.json"
RECORD_KEYS = ("variant", "backend", "channels", "imgsz", "weights", "profile", "frames", "warmup")


def schedule(frames: Sequence[FrameRow], long: int, warmup: int, timed: int) -> Iterator[tuple[FrameRow, bool, bool]]:
    """``(frame, new_chain, timed)`` in replay order until ``timed`` steady frames were yielded as timed.

    A chain restarts at a new sequence, a gap in the frame numbers and each replay; a frame is steady when the
    chain reaches ``long`` frames back. The first ``warmup`` steady frames are yielded untimed.
    """
    steady_seen = n_timed = 0
    for _ in range(MAX_CYCLES):
        prev: FrameRow | None = None
        pos = 0
        steady_this_cycle = 0
        for f in frames:
            new = prev is None or f.sequence != prev.sequence or f.frame != prev.frame + 1
            pos = 0 if new else pos + 1
            prev = f
            steady = pos >= long
            is_timed = steady and steady_seen >= warmup
            steady_seen += steady
            steady_this_cycle += steady
            yield f, new, is_timed
            n_timed += is_timed
            if n_timed >= timed:
                return
        if steady_this_cycle == 0:
            raise DataError(f"no val sequence has more than {long} consecutive frames: nothing to time")


# ----------------------------------------------------------------------------------------------------------------
# the stage


def load_detectors(cfg: DictConfig, names: Sequence[str]) -> dict[tuple[str, str], Any]:
    """Every available (variant, backend) detector; missing exports are a DataError, unavailable backends a log."""
    from pipeline.yolo.infer import WeightsError, load_detector, tensorrt_available

    dets: dict[tuple[str, str], Any] = {}
    trt_ok, why = tensorrt_available()
    for name in names:
        folder = Path(cfg.export.out_dir) / name
        for backend, fname in BACKEND_FILES.items():
            path = folder / fname
            if backend == "tensorrt" and not trt_ok:
                log.info("%s: TensorRT not timed: %s", name, why)
                continue
            if not path.is_file():
                if backend == "tensorrt":
                    log.info("%s: no %s (TensorRT was not available at export)", name, path)
                    continue
                raise DataError(f"{path}: missing; run `dvc repro export@{name}` first")
            device = "cuda:0" if backend == "tensorrt" else "cpu"
            try:
                det = load_detector(path, device=device, ort_spinning=False)
            except WeightsError as exc:
                if backend == "tensorrt":
                    log.warning("%s: TensorRT engine not usable here: %s", name, exc)
                    continue
                raise
            v = run_spec(cfg, name).variant
            if det.channels != int(v.channels):
                raise DataError(f"{path}: {det.channels} input channels, variant {name!r} has {v.channels}")
            dets[(name, backend)] = det
    return dets


def measure(cfg: DictConfig) -> list[dict[str, Any]]:
    """Time everything (see the module docstring) and return the records (not written)."""
    import cv2

    import pipeline.yolo  # noqa: F401  offline switches, MGA registration
    from pipeline.yolo.exporter import set_torch_threads

    e = cfg.export
    names = list(OmegaConf.to_container(e.variants))
    if not names:
        raise ConfigError("export.variants is empty")
    n_threads = os.cpu_count() or 1
    set_torch_threads(n_threads)
    cv2.setNumThreads(n_threads)
    dets = load_detectors(cfg, names)
    mask_kind = {n: str(run_spec(cfg, n).variant.mask) for n in names}
    for n in names:
        if int(run_spec(cfg, n).variant.channels) == 4:
            contracts.refuse_oracle(mask_kind[n], f"export.variants: {n!r}")
    frames = contracts.read_manifest(cfg.data.interim_dir, "val")
    if not frames:
        raise DataError(f"{contracts.manifest_path(cfg.data.interim_dir, 'val')}: no frames")
    plan = list(schedule(frames, int(cfg.masks.intervals.long), int(e.latency_warmup), int(e.latency_frames)))
    images = _decode(plan)
    kinds = sorted({mask_kind[n] for (n, _), det in dets.items() if det.channels == 4})
    rec, masks, orb_ms = _time_frontends(cfg, plan, images, kinds)
    per = _time_detectors(plan, images, dets, masks, orb_ms, mask_kind,
                          (float(e.predict_conf), float(cfg.evaluate.iou), int(e.predict_max_det)))
    first = images[plan[0][0].image]
    context = {"profile": str(cfg.get("profile", "")), "warmup": int(e.latency_warmup),
               "frame_size": [first.shape[1], first.shape[0]],
               "sequences": sorted({f.sequence for f, _, t in plan if t})}
    hw, ver = hardware(), versions()
    records = [_record(name, backend, det, per[(name, backend)], rec, context, hw, ver)
               for (name, backend), det in dets.items()]
    _add_overhead(records, float(e.mga_overhead_goal))
    return records


def _decode(plan: Sequence[tuple[FrameRow, bool, bool]]) -> dict[Path, np.ndarray]:
    """Every frame of ``plan``, decoded once before timing (decoding is not part of what is timed)."""
    import cv2

    images: dict[Path, np.ndarray] = {}
    for f, _, _ in plan:
        if f.image not in images:
            img = cv2.imread(str(contracts.resolve(f.image)), cv2.IMREAD_COLOR)
            if img is None:
                raise DataError(f"{f.image}: unreadable frame (listed in the val manifest)")
            images[f.image] = img
    return images


def _time_frontends(cfg: DictConfig, plan: Sequence[tuple[FrameRow, bool, bool]], images: dict[Path, np.ndarray],
                    kinds: Sequence[str]) -> tuple[dict[str, list[float]], list[dict[str, np.ndarray]], list[float]]:
    """Pass 1, frame by frame: the serving ORB front end, the SIFT one and ORB with every other long mode.

    Returns the timed ms per record key, the serving front end's ``kinds`` masks of every frame (the detectors'
    inputs) and its ms of every frame (timed or not: the detectors' end to end adds them)."""
    from tqdm import tqdm

    from pipeline.motion.frontend import LONG_MODES

    serving = str(cfg.masks.online.long_mode)
    # Every front end computes the kinds the 4-channel detectors read, nothing else (none for colour-only ones).
    orb = make_frontend(cfg, "online", kinds=kinds, features="orb")
    sift = make_frontend(cfg, "offline", kinds=kinds)
    # The other long-interval modes, timed on the same frames (their masks are not fed to the detectors).
    others = {m: make_frontend(cfg, "online", kinds=kinds, features="orb", long_mode=m) for m in LONG_MODES
              if m != serving}
    rec: dict[str, list[float]] = {"frontend_orb_ms": [], "frontend_sift_ms": [],
                                   **{f"frontend_orb_{m}_ms": [] for m in LONG_MODES}}
    masks: list[dict[str, np.ndarray]] = []
    orb_ms: list[float] = []
    for f, new, timed in tqdm(plan, desc="latency: front ends", unit="frame", disable=None):
        img = images[f.image]
        if new:
            for fe in (orb, sift, *others.values()):
                fe.reset(stream_id("val", f.sequence))
        t0 = time.perf_counter()
        res = orb.push(img, f.frame)
        t1 = time.perf_counter()
        sift.push(img, f.frame)
        t2 = time.perf_counter()
        other_ms = {}
        for m, fe in others.items():
            t3 = time.perf_counter()
            fe.push(img, f.frame)
            other_ms[m] = 1e3 * (time.perf_counter() - t3)
        masks.append({k: getattr(res.masks, k) for k in kinds})
        orb_ms.append(1e3 * (t1 - t0))
        if timed:
            rec["frontend_orb_ms"].append(1e3 * (t1 - t0))
            rec["frontend_sift_ms"].append(1e3 * (t2 - t1))
            rec[f"frontend_orb_{serving}_ms"].append(1e3 * (t1 - t0))
            for m, ms in other_ms.items():
                rec[f"frontend_orb_{m}_ms"].append(ms)
    return rec, masks, orb_ms


_STAGES = ("preprocess_ms", "detector_ms", "postprocess_ms")


def _time_detectors(plan: Sequence[tuple[FrameRow, bool, bool]], images: dict[Path, np.ndarray],
                    dets: dict[tuple[str, str], Any], masks: Sequence[dict[str, np.ndarray]], orb_ms: Sequence[float],
                    mask_kind: dict[str, str], nms: tuple[float, float, int]
                    ) -> dict[tuple[str, str], dict[str, list[float]]]:
    """Pass 2, one per backend (so one runtime's idle threads never compete with another's): every variant on the
    same frame, in an order that alternates every frame. ``masks[i][kind]`` is frame i's mask of that kind; ``nms``
    is (conf, iou, max_det). Returns the timed ms of each stage and end to end per (variant, backend)."""
    from tqdm import tqdm

    keys = list(dets)
    per: dict[tuple[str, str], dict[str, list[float]]] = {k: {s: [] for s in (*_STAGES, "end_to_end_ms")}
                                                          for k in keys}
    for backend in dict.fromkeys(b for _, b in keys):
        group = [k for k in keys if k[1] == backend]
        i_timed = 0
        for i, (f, _, timed) in enumerate(tqdm(plan, desc=f"latency: {backend}", unit="frame", disable=None)):
            img = images[f.image]
            shift = i_timed % len(group)
            for k in group[shift:] + group[:shift]:
                det = dets[k]
                mask = masks[i][mask_kind[k[0]]] if det.channels == 4 else None
                det.detect(img, mask, *nms)  # untimed frames warm the runtime up
                if not timed:
                    continue
                t = det.last_timings
                for s in _STAGES:
                    per[k][s].append(t[s])
                per[k]["end_to_end_ms"].append((orb_ms[i] if det.channels == 4 else 0.0) + sum(t.values()))
            i_timed += timed
    return per


def _record(name: str, backend: str, det: Any, p: dict[str, list[float]], rec: dict[str, list[float]],
            context: dict[str, Any], hw: dict[str, Any], ver: dict[str, Any]) -> dict[str, Any]:
    """The record of one (variant, backend) (the module docstring's), ``mga_overhead`` not yet filled."""
    from pipeline.motion.frontend import LONG_MODES

    e2e, dms = np.asarray(p["end_to_end_ms"]), np.asarray(p["detector_ms"])
    return {
        "schema": SCHEMA, "variant": name, "backend": backend, "device": det.device, "channels": det.channels,
        "imgsz": list(det.imgsz), "weights": str(det.weights), "profile": context["profile"],
        "frames": int(e2e.size), "warmup": context["warmup"], "frame_size": context["frame_size"],
        "sequences": context["sequences"],
        "frontend_orb_ms": stats(rec["frontend_orb_ms"]), "frontend_sift_ms": stats(rec["frontend_sift_ms"]),
        **{f"frontend_orb_{m}_ms": stats(rec[f"frontend_orb_{m}_ms"]) for m in LONG_MODES},
        **{s: stats(p[s]) for s in (*_STAGES, "end_to_end_ms")},
        "fps": {"median": round(1e3 / float(np.median(e2e)), 2),
                "p95": round(1e3 / float(np.percentile(e2e, 95)), 2),
                "mean": round(1e3 / float(e2e.mean()), 2)},
        "detector_fps": {"median": round(1e3 / float(np.median(dms)), 2), "mean": round(1e3 / float(dms.mean()), 2)},
        "mga_overhead": None, "hardware": hw, "hardware_label": hardware_label(hw), "versions": ver,
    }


def _add_overhead(records: list[dict[str, Any]], goal: float) -> None:
    """Fill ``mga_overhead`` of every 4-channel record whose backend also timed the baseline (in place)."""
    by_key = {(r["variant"], r["backend"]): r for r in records}
    for r in records:
        base = by_key.get((BASELINE, r["backend"]))
        if r["channels"] == 4 and base is not None:
            ratio = r["detector_ms"]["median"] / base["detector_ms"]["median"]
            r["mga_overhead"] = {
                "baseline": BASELINE,
                "detector_ratio": round(ratio, 4),
                "end_to_end_ratio": round(r["end_to_end_ms"]["median"] / base["end_to_end_ms"]["median"], 4),
                "fps_baseline": base["fps"]["median"], "detector_fps_baseline": base["detector_fps"]["median"],
                "goal": goal, "meets_goal": bool(ratio <= goal),
            }


def run(cfg: DictConfig) -> list[dict[str, Any]]:
    """Measure and write ``<latency_dir>/{metrics,info}/<variant>-<backend>.json``."""
    try:
        load1 = os.getloadavg()[0]
    except OSError:
        load1 = 0.0
    if load1 > 0.5 * (os.cpu_count() or 1):
        log.warning("the machine is busy (load average %.1f on %d CPUs): the timings will be noisy", load1,
                    os.cpu_count() or 1)
    records = measure(cfg)
    out = Path(cfg.export.latency_dir)
    for r in records:
        numbers, info = contracts.split_latency(r)
        path = contracts.latency_metrics_path(out, r["variant"], r["backend"])
        atomic_write_json(contracts.latency_info_path(out, r["variant"], r["backend"]), info)
        atomic_write_json(path, numbers)
        o = r["mga_overhead"]
        log.info("%s: detector %.2f ms (median), end to end %.2f ms = %.1f FPS, ORB front end %.2f ms, SIFT %.2f ms%s",
                 path, r["detector_ms"]["median"], r["end_to_end_ms"]["median"], r["fps"]["median"],
                 r["frontend_orb_ms"]["median"], r["frontend_sift_ms"]["median"],
                 f"; MGA overhead x{o['detector_ratio']:.3f} (goal <= {o['goal']})" if o else "")
    # the stage's one DVC output: which records this run wrote, without a timing (the same on every machine with the
    # same backends), so report can follow latency in the DAG while every measured number stays out of dvc.lock
    atomic_write_json(out / RECORDS_FILE, {"records": [{k: r[k] for k in RECORD_KEYS} for r in records]})
    written = {contracts.latency_metrics_path(out, r["variant"], r["backend"]).name for r in records}
    for sub in ("metrics", "info"):  # a record of an earlier run (a backend this machine lacks) would read as current
        for f in sorted((out / sub).glob("*.json")) if (out / sub).is_dir() else []:
            if f.name not in written:
                log.info("%s: removed (not measured in this run)", f)
                f.unlink()
    return records


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pipeline.latency [key=value ...]``."""
    return run_stage("pipeline.latency", __doc__.split("\n\n")[0], run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
