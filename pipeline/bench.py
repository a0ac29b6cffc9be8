"""Benchmarks: ``python -m pipeline.bench <what>``; one subcommand per benchmark (others can be added).

    python -m pipeline.bench motion [--out reports/bench] [--frames 12]

``motion``: per-frame cost of the motion front ends, measured in one run on this machine, OpenCV pinned to one
thread (``cv2.setNumThreads(1)``), medians over the frames that have both references (t > long):

- ``sift_detect_ms``: SIFT detect+compute of one frame at the stage's processing resolution (the floor);
  ``sift_detect_native_ms`` at the frame's own size where that differs (1920x1080 > masks.max_side);
- ``offline_mask_ms``: the masks stage's worker (``pipeline.masks.process_sequence``) per frame: read, digest,
  decode, SIFT once, two independent matches + RANSAC, warps, Algorithm 1, three PNG writes; and
  ``offline_ratio`` = offline_mask_ms / sift_detect_ms (goal <= 1.6);
- ``orb_detect_ms``: ORB detect+compute alone (the online configuration: masks.online.*);
- ``online_frontend_ms``: ``OnlineMotionFrontEnd.push`` per BGR frame (grey conversion, one ORB detection, one
  match, cascade, two warps, Algorithm 1); ``online_ratio`` = online_frontend_ms / orb_detect_ms (goal <= 2.0);
- ``sift_online_ms``: the same front end with SIFT (the paper's 135 ms comparison);
- ``parallel_speedup_2_jobs``: the stage's worker over the same job list with n_jobs=1 and n_jobs=2 (loky, pool
  warmed first; goal >= 1.7); ``peak_rss_mb_per_worker``: peak RSS of a fresh process running the worker on
  2720x1530 frames (goal <= 1500 MB);
- quality: SIFT H error vs ground truth, dual-mask recall / background / clutter fractions, cascade drift on the
  synthetic video, and the dual-mask fraction on the real 1080p frames.

Frames: ``pipeline.synth.synthesize_sequence`` at 640x360, 1344x756 and 2720x1530 (the stand-in
``pipeline.motion.synthetic`` when pipeline.synth is missing; the report says which), the real frames in
``../shared/data/ard100-phantom05`` at 1920x1080 (the row is skipped, with the reason, when absent).
"""
from __future__ import annotations

import argparse
import datetime as dt
import json
import logging
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import cv2
import numpy as np

from pipeline.config import PARAMS_FILE, load_params, setup_logging
from pipeline.io import atomic_write_json, atomic_write_text

log = logging.getLogger(__name__)

REAL_DIR = Path("..") / "shared" / "data" / "ard100-phantom05" / "sequences" / "phantom05_0600"
GOALS = {"offline_ratio": ("<=", 1.6), "online_ratio": ("<=", 2.0), "parallel_speedup_2_jobs": (">=", 1.7),
         "peak_rss_mb_per_worker": ("<=", 1500.0)}
SYNTH_DEFAULTS = {"targets": [8, 12], "clutter": [8, 12], "target_size": [8, 40], "speed": [0.3, 8.0],
                  "jpeg_quality": 90, "noise_sigma": 2.0, "flicker": 0.04, "jitter_px": 2.0}


# ------------------------------------------------------------------------------------------------ frames
def synthetic_frames(width: int, height: int, n: int, seed: int = 0) -> tuple[list[np.ndarray], str, Any]:
    """(BGR frames, generator name, the sequence object) from pipeline.synth, else the in-memory stand-in."""
    try:
        from pipeline.synth import sequence_seed, synthesize_sequence
    except ImportError:
        from pipeline.motion.synthetic import texture_sequence

        seq = texture_sequence(height, width, n=n, seed=seed)
        return [cv2.cvtColor(f, cv2.COLOR_GRAY2BGR) for f in seq.frames], "pipeline.motion.synthetic", seq
    params = {**SYNTH_DEFAULTS, "width": width, "height": height, "frames": n}
    seq = synthesize_sequence(params, sequence_seed(seed, "bench", 0))
    return list(seq.frames), "pipeline.synth", seq


def real_frames() -> tuple[list[np.ndarray], str]:
    """The real 1080p frames (BGR), or ([], reason)."""
    files = sorted(REAL_DIR.glob("*.jpg")) if REAL_DIR.is_dir() else []
    if len(files) < 7:
        return [], f"real frames absent: {REAL_DIR} (relative to the repository root)"
    return [cv2.imread(str(p), cv2.IMREAD_COLOR) for p in files], str(REAL_DIR)


def write_job(frames: Sequence[np.ndarray], root: Path, seq: str, out_dir: Path, split: str = "bench") -> Any:
    """Write frames as JPEG (quality 95) under ``root`` and return the masks stage's job for them."""
    from pipeline.masks import FrameRow, SeqJob

    rows = []
    for t, f in enumerate(frames, start=1):
        p = root / seq / f"{t:07d}.jpg"
        p.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(p), f, [cv2.IMWRITE_JPEG_QUALITY, 95])
        rows.append(FrameRow(t, str(p), f.shape[1], f.shape[0]))
    return SeqJob(split, seq, tuple(rows), str(out_dir))


# ------------------------------------------------------------------------------------------------ timing
def _median_ms(fn: Callable[[], Any], reps: int) -> float:
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1000.0 * float(np.median(ts))


def bench_resolution(frames: list[np.ndarray], cfg: Any, tmp: Path, label: str) -> dict:
    """The per-frame figures for one resolution."""
    from pipeline.masks import params_from_cfg, process_sequence
    from pipeline.motion import OnlineMotionFrontEnd, detect_features, processing_size, to_gray
    from pipeline.motion.gmc import resize_to

    p = params_from_cfg(cfg)
    on = cfg.masks.online
    grays = [to_gray(f) for f in frames]
    h, w = grays[0].shape
    ps = processing_size(h, w, p.max_side)
    proc = [resize_to(g, ps) for g in grays]
    steady = range(p.long, len(frames))  # 0-based indices of frames with both references
    sift = [_median_ms(lambda g=proc[i]: detect_features(g, p.features, p.max_features), 1) for i in steady]
    row: dict[str, Any] = {"frame_size": [w, h], "processing_size": [ps[1], ps[0]], "frames": len(frames),
                           "sift_detect_ms": float(np.median(sift))}
    if ps != (h, w):
        row["sift_detect_native_ms"] = float(np.median(
            [_median_ms(lambda g=grays[i]: detect_features(g, p.features, p.max_features), 1) for i in steady]))
    job = write_job(frames, tmp / f"frames_{label}", "seq", tmp / f"masks_{label}")
    res = process_sequence(job, p)
    row["offline_mask_ms"] = float(np.median([res["frame_ms"][i + 1] for i in steady]))
    row["offline_ratio"] = row["offline_mask_ms"] / row["sift_detect_ms"]
    orb = [_median_ms(lambda g=grays[i]: detect_features(g, str(on.features), int(on.max_features),
                                                        int(on.get("orb_levels", 1))), 3) for i in steady]
    row["orb_detect_ms"] = float(np.median(orb))

    def frontend(kind: str, nf: int) -> float:
        fe = OnlineMotionFrontEnd(p.mask, p.short, p.long, features=kind, max_features=nf, ratio=p.ratio,
                                  reproj=p.reproj, min_inliers=p.min_inliers, window=int(on.window),
                                  seed=p.seed, orb_levels=int(on.get("orb_levels", 1)))
        ms = [fe.push(f).timings["total_ms"] for f in frames]
        return float(np.median([ms[i] for i in steady]))

    row["online_frontend_ms"] = frontend(str(on.features), int(on.max_features))
    row["online_ratio"] = row["online_frontend_ms"] / row["orb_detect_ms"]
    row["sift_online_ms"] = frontend("sift", p.max_features)
    return row


def bench_parallel(cfg: Any, tmp: Path, n_seq: int = 4, n_frames: int = 14) -> dict:
    """Speed-up of the stage's worker over the same job list, n_jobs=1 vs 2 (loky pool warmed up first)."""
    from joblib import Parallel, delayed

    from pipeline.masks import params_from_cfg, run_jobs

    p = params_from_cfg(cfg)
    jobs = []
    for i in range(n_seq):
        frames, _, _ = synthetic_frames(640, 360, n_frames, seed=100 + i)
        jobs.append(write_job(frames, tmp / "par_frames", f"s{i}", tmp / "par_masks"))
    with_out = lambda d: [type(j)(j.split, j.sequence, j.frames, str(d)) for j in jobs]  # noqa: E731
    Parallel(n_jobs=2)(delayed(os.getpid)() for _ in range(4))  # start the pool outside the timing
    t0 = time.perf_counter()
    run_jobs(with_out(tmp / "par1"), p, 1, progress=False)
    t1 = time.perf_counter()
    run_jobs(with_out(tmp / "par2"), p, 2, "loky", progress=False)
    t2 = time.perf_counter()
    same = all((tmp / "par1" / f.relative_to(tmp / "par2")).read_bytes() == f.read_bytes()
               for f in (tmp / "par2").rglob("*.png"))
    return {"parallel_speedup_2_jobs": (t1 - t0) / (t2 - t1), "parallel_seconds_1_job": t1 - t0,
            "parallel_seconds_2_jobs": t2 - t1, "parallel_jobs": f"{n_seq} sequences x {n_frames} frames, 640x360",
            "parallel_bit_identical": bool(same)}


_RSS_CHILD = """
import json, sys, pickle
from pipeline.masks import process_sequence

def hwm_kb():
    # VmHWM is the peak RSS of this process image (ru_maxrss would keep the parent's peak across fork+exec)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss

job, params = pickle.load(open(sys.argv[1], "rb"))
base = hwm_kb()
process_sequence(job, params)
print(json.dumps({"base_kb": base, "peak_kb": hwm_kb()}))
"""


def bench_rss(cfg: Any, tmp: Path, n_frames: int = 7) -> dict:
    """Peak RSS of one worker process computing masks of 2720x1530 frames (fresh interpreter)."""
    import pickle

    from pipeline.masks import params_from_cfg

    frames, _, _ = synthetic_frames(2720, 1530, n_frames, seed=7)
    job = write_job(frames, tmp / "rss_frames", "big", tmp / "rss_masks")
    arg = tmp / "rss_job.pkl"
    arg.write_bytes(pickle.dumps((job, params_from_cfg(cfg))))
    out = subprocess.run([sys.executable, "-c", _RSS_CHILD, str(arg)], capture_output=True, text=True, check=True)
    doc = json.loads(out.stdout.strip().splitlines()[-1])
    return {"peak_rss_mb_per_worker": doc["peak_kb"] / 1024.0, "rss_after_imports_mb": doc["base_kb"] / 1024.0,
            "rss_frames": f"{n_frames} frames 2720x1530, processed at max_side={cfg.masks.max_side}"}


def bench_quality(cfg: Any, real: list[np.ndarray]) -> dict:
    from pipeline.masks import params_from_cfg
    from pipeline.motion.quality import real_frames_fraction, synthetic_quality

    p = params_from_cfg(cfg)
    on = cfg.masks.online
    q: dict[str, Any] = {}
    frames, gen, seq = synthetic_frames(640, 360, 16, seed=1)
    if gen == "pipeline.synth":
        q["synthetic_640x360"] = synthetic_quality(seq, p.mask, p.short, p.long, p.max_features,
                                                   int(on.max_features))
    else:
        q["synthetic_640x360"] = "pipeline.synth not available"
    if real:
        q["real_1920x1080"] = real_frames_fraction(real, p.mask, p.short, p.long, p.max_side, p.max_features,
                                                   int(on.max_features))
    return q


def _goal_met(key: str, value: float) -> bool:
    op, bound = GOALS[key]
    return value <= bound if op == "<=" else value >= bound


def write_markdown(doc: dict, path: Path) -> None:
    L = [f"# Motion front-end benchmark ({doc['machine']['date']})", "",
         f"Machine: {doc['machine']['cpu']} ({doc['machine']['cpus']} logical CPUs, shared), Python "
         f"{doc['machine']['python']}, OpenCV {doc['machine']['opencv']}; 1-min load average "
         f"{doc['machine'].get('loadavg_1min_start', float('nan')):.1f} at the start and "
         f"{doc['machine'].get('loadavg_1min_end', float('nan')):.1f} at the end (a load above the CPU count means other "
         "work shared the CPUs); "
         "OpenCV pinned to 1 thread; medians over "
         f"frames with both references. Synthetic frames from `{doc['generator']}`. Measured in one run of "
         "`python -m pipeline.bench motion`.", "",
         "| resolution | sift_detect_ms | offline_mask_ms | offline_ratio (goal <= 1.6) | orb_detect_ms | "
         "online_frontend_ms | online_ratio (goal <= 2.0) | sift_online_ms |", "|---|---|---|---|---|---|---|---|"]
    for name, r in doc["resolutions"].items():
        if "skipped" in r:
            L.append(f"| {name} | skipped: {r['skipped']} | | | | | | |")
            continue
        ok = lambda k: "met" if _goal_met(k, r[k]) else "**not met**"  # noqa: E731
        native = f" (native {r['sift_detect_native_ms']:.1f})" if "sift_detect_native_ms" in r else ""
        proc = "" if r["processing_size"] == r["frame_size"] else f" (processed {r['processing_size'][0]}x" \
                                                                     f"{r['processing_size'][1]})"
        L.append(f"| {name}{proc} | {r['sift_detect_ms']:.1f}{native} | {r['offline_mask_ms']:.1f} | "
                 f"{r['offline_ratio']:.2f} {ok('offline_ratio')} | {r['orb_detect_ms']:.1f} | "
                 f"{r['online_frontend_ms']:.1f} | {r['online_ratio']:.2f} {ok('online_ratio')} | "
                 f"{r['sift_online_ms']:.1f} |")
    par, rss = doc["parallel"], doc["rss"]
    L += ["", "| figure | value | goal | |", "|---|---|---|---|",
          f"| parallel_speedup_2_jobs ({par['parallel_jobs']}) | {par['parallel_speedup_2_jobs']:.2f} "
          f"({par['parallel_seconds_1_job']:.1f} s -> {par['parallel_seconds_2_jobs']:.1f} s, bit-identical: "
          f"{par['parallel_bit_identical']}) | >= 1.7 | "
          f"{'met' if _goal_met('parallel_speedup_2_jobs', par['parallel_speedup_2_jobs']) else '**not met**'} |",
          f"| peak_rss_mb_per_worker ({rss['rss_frames']}) | {rss['peak_rss_mb_per_worker']:.0f} MB "
          f"({rss['rss_after_imports_mb']:.0f} MB after imports) | <= 1500 | "
          f"{'met' if _goal_met('peak_rss_mb_per_worker', rss['peak_rss_mb_per_worker']) else '**not met**'} |"]
    q = doc["quality"]
    L += ["", "## Quality", ""]
    s = q.get("synthetic_640x360")
    if isinstance(s, dict):
        L += [f"Synthetic 640x360, {s['frames']} frames, {s['targets_evaluated']} visible moving-target instances:",
              "",
              f"- SIFT H error vs ground truth (median corner reprojection): median {s['h_err_median_px']:.3f} px, "
              f"max {s['h_err_max_px']:.3f} px (goal < 1 px)",
              f"- dual-mask recall of moving targets: {s['recall_moving']:.3f} (>= 1 px/frame: "
              f"{s['recall_moving_fast']:.3f}, slower: {s['recall_moving_slow']:.3f})",
              f"- fraction of static background pixels set: {s['background_fraction']:.5f}; of static clutter "
              f"pixels: {s['clutter_fraction']:.5f}",
              f"- cascaded H(t,t-5) vs direct SIFT H(t,t-5), median corner drift: SIFT cascade "
              f"{s['cascade_drift_sift_px']:.3f} px, ORB cascade {s['cascade_drift_orb_px']:.3f} px"]
    else:
        L.append(f"Synthetic: {s}")
    r = q.get("real_1920x1080")
    if r:
        L += ["", f"Real frames (ARD100 phantom05_0600, {r['frames']} frames 1920x1080): fraction of pixels set in "
              f"the dual mask {r['offline_dual_fraction']:.5f} offline (SIFT at max_side), "
              f"{r['online_dual_fraction']:.5f} online (ORB cascade); the set pixels are the moving cars."]
    L += ["", "## Notes", ""] + [f"- {n}" for n in doc["notes"]]
    atomic_write_text(path, "\n".join(L) + "\n")


def bench_motion(cfg: Any, out_dir: Path, n_frames: int = 12) -> dict:
    """Run the motion benchmark and write ``motion.json`` and ``motion.md`` under ``out_dir``."""
    from pipeline.motion import single_thread_opencv

    single_thread_opencv()
    t_all = time.perf_counter()
    doc: dict[str, Any] = {"machine": {
        "date": dt.datetime.now().isoformat(timespec="seconds"), "python": platform.python_version(),
        "opencv": cv2.__version__, "cpus": os.cpu_count(), "cpu": platform.processor() or platform.machine(),
        "loadavg_1min_start": os.getloadavg()[0]},
        "goals": {k: f"{op} {b}" for k, (op, b) in GOALS.items()}, "resolutions": {}}
    with tempfile.TemporaryDirectory(prefix="bench_motion_") as td:
        tmp = Path(td)
        gen = ""
        for w, h in ((640, 360), (1344, 756)):
            frames, gen, _ = synthetic_frames(w, h, n_frames)
            log.info("bench %dx%d (%s)", w, h, gen)
            doc["resolutions"][f"{w}x{h}"] = bench_resolution(frames, cfg, tmp, f"{w}x{h}")
        doc["generator"] = gen
        real, where = real_frames()
        if real:
            log.info("bench 1920x1080 (real frames)")
            doc["resolutions"]["1920x1080"] = bench_resolution(real, cfg, tmp, "real")
            doc["resolutions"]["1920x1080"]["source"] = where
        else:
            doc["resolutions"]["1920x1080"] = {"skipped": where}
        log.info("bench parallel speed-up")
        doc["parallel"] = bench_parallel(cfg, tmp)
        log.info("bench peak RSS at 2720x1530")
        doc["rss"] = bench_rss(cfg, tmp)
        log.info("bench quality")
        doc["quality"] = bench_quality(cfg, real)
    doc["parallel_speedup_2_jobs"] = doc["parallel"]["parallel_speedup_2_jobs"]
    doc["peak_rss_mb_per_worker"] = doc["rss"]["peak_rss_mb_per_worker"]
    doc["seconds"] = time.perf_counter() - t_all
    doc["machine"]["loadavg_1min_end"] = os.getloadavg()[0]  # other work on the shared cores skews the figures
    doc["notes"] = [
        "sift_detect_ms is measured at the processing resolution the stage uses (masks.max_side); at 1920x1080 the "
        "stage downscales to 1344 wide, so offline_ratio there compares like with like and the native-size SIFT "
        "time is given beside it.",
        "offline_mask_ms includes reading, hashing and decoding the JPEG and writing three PNGs; each frame's SIFT "
        "features are computed once and reused for its t-1 and t-5 pairs (and as reference of t+1 and t+5).",
        "online_frontend_ms takes BGR frames (grey conversion included). The ORB detector runs on one pyramid level "
        "(masks.online.orb_levels=1): it is the most accurate choice for consecutive frames and cheaper in absolute "
        "time than OpenCV's 8 levels, which makes the ratio to the detection larger: the fixed costs (two warps of "
        "the image and of the valid region, blur, morphology) do not shrink with it.",
        "The 2 CPUs of this machine are shared with other work, so figures vary by some 10-30 % between runs; "
        "the ratios come from the same run.",
    ]
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out_dir / "motion.json", doc)
    write_markdown(doc, out_dir / "motion.md")
    log.info("wrote %s and %s (%.0f s)", out_dir / "motion.json", out_dir / "motion.md", doc["seconds"])
    return doc


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipeline.bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--params", default=PARAMS_FILE, help="params file (default: %(default)s)")
    sub = parser.add_subparsers(dest="what", required=True)
    m = sub.add_parser("motion", help="motion front ends: offline masks stage, online ORB cascade, SIFT online")
    m.add_argument("--out", default="reports/bench", help="output folder (default: %(default)s)")
    m.add_argument("--frames", type=int, default=12, help="frames per synthetic resolution (default: %(default)s)")
    args = parser.parse_args(argv)
    setup_logging()
    cfg = load_params(args.params)
    if args.what == "motion":
        bench_motion(cfg, Path(args.out), args.frames)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
