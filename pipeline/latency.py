"""Stage ``latency``: per-frame latency of the front ends and of every exported detector (paper Sec. IV-A).

    python -m pipeline.latency [key=value ...]

Inputs: ``<export.out_dir>/<variant>/{model.pt,model.onnx[,model.engine]}`` for every variant of
``export.variants`` and the val frames of ``<data.interim_dir>/val/manifest.csv`` (decoded once, before timing, at
their native resolution: what a camera delivers).

Protocol (single process, ``time.perf_counter``, torch and onnxruntime on all CPUs): the val sequences are
replayed in frame order (cyclically if they are short). A frame is *steady* when its chain (consecutive frame
numbers) reaches back ``masks.intervals.long`` frames, i.e. the cascade has its full history; only steady frames
are timed. The first ``export.latency_warmup`` steady frames are untimed warm-up, then ``export.latency_frames``
frames are timed. First pass: per frame, the online ORB cascade (:func:`pipeline.stream.make_frontend`, forced
to ORB) and the offline-style SIFT front end (:class:`OfflineSiftFrontEnd`: SIFT once per frame, each interval
matched independently with its own RANSAC, as the masks stage does); the ORB masks are kept as the detectors'
inputs. Then one pass per backend: on every frame each variant's detector runs (preprocess, network, NMS), in an
order that alternates every frame, so that ``rgb`` and ``dual_mga`` see the same machine state (and no other
runtime's idle threads compete with them). ``end_to_end_ms`` of a frame is the sum of its measured stages.

Output ``<export.latency_dir>/<variant>-<backend>.json`` (backend: ``torch`` | ``onnxruntime`` | ``tensorrt``), one
flat record each; every ``*_ms`` value is ``{"median", "p95", "mean"}`` in milliseconds over the timed frames::

    {"schema": 1, "variant": "dual_mga", "backend": "onnxruntime", "device": "cpu", "channels": 4,
     "imgsz": [h, w], "weights": "models/export/dual_mga/model.onnx", "profile": "smoke",
     "frames": 40, "warmup": 5, "frame_size": [w, h], "sequences": [...],
     "frontend_orb_ms": {...},        # online ORB cascade (counted in end_to_end for 4-channel variants only)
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

import csv
import logging
import os
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np
from omegaconf import DictConfig, OmegaConf

from pipeline.config import ConfigError, DataError, run_stage, variant as get_variant
from pipeline.env import cpu_model
from pipeline.io import atomic_write_json
from pipeline.stream import make_frontend, mask_params, stats

log = logging.getLogger("pipeline.latency")

SCHEMA = 1
BASELINE = "rgb"
MGA_GOAL = 1.05
BACKEND_FILES = {"torch": "model.pt", "onnxruntime": "model.onnx", "tensorrt": "model.engine"}
MAX_CYCLES = 1000  # safety bound on replays of the val frames


# ----------------------------------------------------------------------------------------------------------------
# offline-style SIFT front end


class OfflineSiftFrontEnd:
    """Algorithm 1 as the offline masks stage computes it, one frame at a time: SIFT keypoints once per frame
    (kept for the frames ``long`` back), then H(t, t-short) and H(t, t-long) each by its own matching + RANSAC,
    compensated differences and fusion. Used for timing (the paper's 135.27 ms) and gives the same kind of masks."""

    def __init__(self, cfg: DictConfig) -> None:
        m = cfg.masks
        self.params = mask_params(cfg)
        self.short, self.long = int(m.intervals.short), int(m.intervals.long)
        self.kind, self.max_features = str(m.features), int(m.max_features)
        self.ratio, self.reproj, self.min_inliers = float(m.ratio), float(m.ransac_reproj_px), int(m.min_inliers)
        self.max_side = int(m.max_side) if m.max_side else None
        self.seed = int(cfg.seed)
        self._cache: dict[int, tuple[np.ndarray, Any]] = {}

    def reset(self) -> None:
        """Forget the history."""
        self._cache.clear()

    def push(self, frame: np.ndarray, number: int) -> Any:
        """Masks (:class:`pipeline.motion.dual.MotionMasks`, frame size) of frame ``number``."""
        from pipeline.motion.dual import MotionMasks, masks_from_pairs
        from pipeline.motion.gmc import detect_features, estimate_homography, processing_size, resize_to, to_gray
        from pipeline.motion.gmc import upscale_mask

        gray_full = to_gray(frame)
        shape = processing_size(gray_full.shape[0], gray_full.shape[1], self.max_side)
        gray = resize_to(gray_full, shape)
        feats = detect_features(gray, self.kind, self.max_features)
        pairs = []
        for k in (self.short, self.long):
            ref = self._cache.get(number - k)
            if ref is None or ref[0].shape != gray.shape:
                pairs.append(None)
                continue
            res = estimate_homography(ref[1], feats, self.ratio, self.reproj, self.min_inliers,
                                      seed=self.seed * 1_000_003 + number * 31 + k)
            pairs.append((ref[0], res))
        self._cache[number] = (gray, feats)
        for old in [n for n in self._cache if n <= number - self.long]:
            if old != number - self.long:
                del self._cache[old]
        masks = masks_from_pairs(gray, pairs[0], pairs[1], self.params)
        if masks.dual.shape != gray_full.shape:
            masks = MotionMasks(*(upscale_mask(x, gray_full.shape) for x in (masks.short, masks.long, masks.dual)))
        return masks


# ----------------------------------------------------------------------------------------------------------------
# frames


@dataclass(frozen=True)
class Frame:
    sequence: str
    number: int
    path: Path


def read_val_manifest(cfg: DictConfig, split: str = "val") -> list[Frame]:
    """Frames of ``<data.interim_dir>/<split>/manifest.csv`` in (sequence, frame) order."""
    manifest = Path(cfg.data.interim_dir) / split / "manifest.csv"
    if not manifest.is_file():
        raise DataError(f"{manifest}: no {split} manifest; run `dvc repro ingest` first")
    out = []
    with manifest.open(newline="") as fh:
        for line, row in enumerate(csv.DictReader(fh), start=2):
            try:
                out.append(Frame(row["sequence"], int(row["frame"]), Path(row["image"])))
            except (KeyError, TypeError, ValueError) as exc:
                raise DataError(f"{manifest}:{line}: bad row ({exc})") from exc
    if not out:
        raise DataError(f"{manifest}: no frames")
    return sorted(out, key=lambda f: (f.sequence, f.number))


def schedule(frames: Sequence[Frame], long: int, warmup: int, timed: int) -> Iterator[tuple[Frame, bool, bool]]:
    """``(frame, new_chain, timed)`` in replay order until ``timed`` steady frames were yielded as timed.

    A chain restarts at a new sequence, a gap in the frame numbers and each replay; a frame is steady when the
    chain reaches ``long`` frames back. The first ``warmup`` steady frames are yielded untimed.
    """
    steady_seen = n_timed = 0
    for _ in range(MAX_CYCLES):
        prev: Frame | None = None
        pos = 0
        steady_this_cycle = 0
        for f in frames:
            new = prev is None or f.sequence != prev.sequence or f.number != prev.number + 1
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
# environment


def hardware() -> dict[str, Any]:
    """CPU model, threads, GPU (if any), platform."""
    cpu = cpu_model()
    gpu = None
    try:
        import torch

        if torch.cuda.is_available():
            gpu = torch.cuda.get_device_name(0)
        torch_threads = torch.get_num_threads()
    except Exception:  # noqa: BLE001
        torch_threads = None
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    return {"cpu": cpu, "cpu_threads": os.cpu_count(),
            "torch_threads": torch_threads, "gpu": gpu, "platform": platform.platform(), "load_avg": load}


def versions() -> dict[str, str | None]:
    """Runtime versions (None where missing)."""
    out: dict[str, str | None] = {"python": sys.version.split()[0]}
    for mod, name in (("torch", "torch"), ("onnxruntime", "onnxruntime"), ("cv2", "opencv"),
                      ("ultralytics", "ultralytics"), ("tensorrt", "tensorrt")):
        try:
            out[name] = __import__(mod).__version__
        except Exception:  # noqa: BLE001
            out[name] = None
    return out


def hardware_label(hw: dict[str, Any]) -> str:
    """One-line label of the hardware (for table captions)."""
    s = f"{hw['cpu']} ({hw['cpu_threads']} threads)"
    return s + (f", GPU {hw['gpu']}" if hw.get("gpu") else ", no GPU")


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
            v = get_variant(cfg, name)
            if det.channels != int(v.channels):
                raise DataError(f"{path}: {det.channels} input channels, variant {name!r} has {v.channels}")
            dets[(name, backend)] = det
    return dets


def measure(cfg: DictConfig) -> list[dict[str, Any]]:
    """Time everything (see the module docstring) and return the records (not written)."""
    import cv2
    import torch

    import pipeline.yolo  # noqa: F401  offline switches, MGA registration

    e = cfg.export
    names = list(OmegaConf.to_container(e.variants))
    if not names:
        raise ConfigError("export.variants is empty")
    n_threads = os.cpu_count() or 1
    torch.set_num_threads(n_threads)
    cv2.setNumThreads(n_threads)
    dets = load_detectors(cfg, names)
    keys = list(dets)
    mask_kind = {n: str(get_variant(cfg, n).mask) for n in names}
    frames = read_val_manifest(cfg)
    long = int(cfg.masks.intervals.long)
    orb, sift = make_frontend(cfg, features="orb"), OfflineSiftFrontEnd(cfg)
    images: dict[Path, np.ndarray] = {}
    plan = list(schedule(frames, long, int(e.latency_warmup), int(e.latency_frames)))
    for f, _, _ in plan:  # decode once, before timing
        if f.path not in images:
            img = cv2.imread(str(f.path), cv2.IMREAD_COLOR)
            if img is None:
                raise DataError(f"{f.path}: unreadable frame (listed in the val manifest)")
            images[f.path] = img
    rec: dict[str, list[float]] = {"frontend_orb_ms": [], "frontend_sift_ms": []}
    per: dict[tuple[str, str], dict[str, list[float]]] = {
        k: {"preprocess_ms": [], "detector_ms": [], "postprocess_ms": [], "end_to_end_ms": []} for k in keys}
    conf, iou, max_det = 0.25, float(cfg.evaluate.iou), 300
    from tqdm import tqdm

    # Pass 1: the front ends, frame by frame (the ORB masks are kept: they are the detectors' inputs).
    kinds = sorted({mask_kind[n] for n, b in keys if dets[(n, b)].channels == 4})
    masks: list[dict[str, np.ndarray]] = []
    orb_ms: list[float] = []
    for f, new, timed in tqdm(plan, desc="latency: front ends", unit="frame", disable=None):
        img = images[f.path]
        if new:
            orb.reset()
            sift.reset()
        t0 = time.perf_counter()
        res = orb.push(img, f.number)
        t1 = time.perf_counter()
        sift.push(img, f.number)
        t2 = time.perf_counter()
        masks.append({k: getattr(res.masks, k) for k in kinds})
        orb_ms.append(1e3 * (t1 - t0))
        if timed:
            rec["frontend_orb_ms"].append(1e3 * (t1 - t0))
            rec["frontend_sift_ms"].append(1e3 * (t2 - t1))
    # Pass 2, one per backend (so one runtime's idle threads never compete with another's): every variant on the
    # same frame, in an order that alternates every frame.
    for backend in dict.fromkeys(b for _, b in keys):
        group = [k for k in keys if k[1] == backend]
        i_timed = 0
        for i, (f, _, timed) in enumerate(tqdm(plan, desc=f"latency: {backend}", unit="frame", disable=None)):
            img = images[f.path]
            shift = i_timed % len(group)
            for k in group[shift:] + group[:shift]:
                det = dets[k]
                mask = masks[i][mask_kind[k[0]]] if det.channels == 4 else None
                det.detect(img, mask, conf, iou, max_det)  # untimed frames warm the runtime up
                if not timed:
                    continue
                t = det.last_timings
                for s in ("preprocess_ms", "detector_ms", "postprocess_ms"):
                    per[k][s].append(t[s])
                per[k]["end_to_end_ms"].append((orb_ms[i] if det.channels == 4 else 0.0) + sum(t.values()))
            i_timed += timed

    hw, ver = hardware(), versions()
    first = images[plan[0][0].path]
    seqs = sorted({f.sequence for f, _, t in plan if t})
    records = []
    for k in keys:
        name, backend = k
        det = dets[k]
        p = per[k]
        e2e, dms = np.asarray(p["end_to_end_ms"]), np.asarray(p["detector_ms"])
        r: dict[str, Any] = {
            "schema": SCHEMA, "variant": name, "backend": backend, "device": det.device, "channels": det.channels,
            "imgsz": list(det.imgsz), "weights": str(det.weights), "profile": str(cfg.get("profile", "")),
            "frames": int(e2e.size), "warmup": int(e.latency_warmup), "frame_size": [first.shape[1], first.shape[0]],
            "sequences": seqs,
            "frontend_orb_ms": stats(rec["frontend_orb_ms"]), "frontend_sift_ms": stats(rec["frontend_sift_ms"]),
            **{s: stats(p[s]) for s in ("preprocess_ms", "detector_ms", "postprocess_ms", "end_to_end_ms")},
            "fps": {"median": round(1e3 / float(np.median(e2e)), 2),
                    "p95": round(1e3 / float(np.percentile(e2e, 95)), 2),
                    "mean": round(1e3 / float(e2e.mean()), 2)},
            "detector_fps": {"median": round(1e3 / float(np.median(dms)), 2), "mean": round(1e3 / float(dms.mean()), 2)},
            "mga_overhead": None, "hardware": hw, "hardware_label": hardware_label(hw), "versions": ver,
        }
        records.append(r)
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
                "goal": MGA_GOAL, "meets_goal": bool(ratio <= MGA_GOAL),
            }
    return records


def run(cfg: DictConfig) -> list[dict[str, Any]]:
    """Measure and write ``<latency_dir>/<variant>-<backend>.json``."""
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
        path = out / f"{r['variant']}-{r['backend']}.json"
        atomic_write_json(path, r)
        o = r["mga_overhead"]
        log.info("%s: detector %.2f ms (median), end to end %.2f ms = %.1f FPS, ORB front end %.2f ms, SIFT %.2f ms%s",
                 path, r["detector_ms"]["median"], r["end_to_end_ms"]["median"], r["fps"]["median"],
                 r["frontend_orb_ms"]["median"], r["frontend_sift_ms"]["median"],
                 f"; MGA overhead x{o['detector_ratio']:.3f} (goal <= {o['goal']})" if o else "")
    return records


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pipeline.latency [key=value ...]``."""
    return run_stage("pipeline.latency", __doc__.split("\n\n")[0], run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
