"""``python -m pipeline.bench motion``: per-frame cost and quality of the motion front ends, in one run.

    python -m pipeline.bench motion [--out reports/bench] [--frames 12]

Measured on this machine, OpenCV pinned to one thread (``cv2.setNumThreads(1)``), medians over the frames that have
both references (t > long):

- ``sift_detect_ms``: SIFT detect+compute of one frame at the stage's processing resolution (the floor);
  ``sift_detect_native_ms`` at the frame's own size where that differs (1920x1080 > masks.max_side);
- ``offline_frontend_ms``: :class:`pipeline.motion.offline.OfflineFrontEnd` per frame (the masks stage's compute:
  SIFT once, two independent matches + RANSAC, warps, Algorithm 1) and ``offline_ratio`` = offline_frontend_ms /
  sift_detect_ms (goal <= 1.6);
- ``orb_detect_ms``: ORB detect+compute alone (the online configuration: masks.online.*), for reference;
- ``online_<cascade|direct|refine>_ms``: the online front end per BGR frame in each long mode (grey conversion, one
  ORB detection, the short match, H(t, t-long) by that mode, two warps, Algorithm 1), ``..._long_ms`` the mode's
  own part (the front end's ``long_ms``), ``online_<mode>_vs_cascade`` the cost ratio to the cascade (goal
  <= 1.5, as on real texture); ``online_frontend_ms`` the configured mode (``masks.online.long_mode``);
- ``sift_online_ms``: the configured online front end with SIFT (the paper's 135 ms comparison);
- ``parallel_speedup_2_jobs``: wall time of the masks stage itself (``python -m pipeline.masks`` in a subprocess) on
  the same generated dataset with n_jobs=1 and n_jobs=2 (goal >= 1.7); ``peak_rss_mb_per_worker``: peak RSS of a
  fresh process running the offline front end on 2720x1530 frames (goal <= 1500 MB);
- quality: SIFT H error vs ground truth, dual-mask recall / background / clutter fractions, cascade drift on the
  synthetic video, and the dual-mask fraction on the real 1080p frames;
- ``real_texture``: :mod:`pipeline.bench.real_texture`, real stills as world planes with known homographies and
  real vehicles driven across: per mask source (offline SIFT; online ORB and SIFT in each long mode) ``recall`` (and
  by speed), ``false_background`` and ``ms_per_frame``, and the online long modes' goal (an online mode with false
  background <= 2x offline SIFT's, recall within 0.02 of it, cost <= 1.5x the cascade) marked met or not met.
  The ratio of the online front end to a bare ORB detection is no longer a goal: the fixed costs (warps, blur,
  morphology) dominate it and it says nothing a user can act on.

Frames: :func:`pipeline.scene.synthesize_sequence` at 640x360, 1344x756 and 2720x1530, the real frames in
``../shared/data/ard100-phantom05`` at 1920x1080 (the row is skipped, with the reason, when absent).
"""
from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import cv2
import numpy as np
from omegaconf import OmegaConf

from pipeline import contracts
from pipeline.bench.record import machine, report_lines, write_record
# SYNTH_DEFAULTS is re-exported: pipeline.bench.gpu still imports it from here
from pipeline.bench.synthetic import SYNTH_DEFAULTS, bench_sequence  # noqa: F401
from pipeline.frontend_config import frontend_params, make_frontend
from pipeline.io import atomic_write_text
from pipeline.motion.frontend import LONG_MODES

log = logging.getLogger(__name__)

REAL_DIR = Path("..") / "shared" / "data" / "ard100-phantom05" / "sequences" / "phantom05_0600"
GOALS = {"offline_ratio": ("<=", 1.6), "parallel_speedup_2_jobs": (">=", 1.7), "peak_rss_mb_per_worker": ("<=", 1500.0),
         "online_direct_vs_cascade": ("<=", 1.5), "online_refine_vs_cascade": ("<=", 1.5)}


# ------------------------------------------------------------------------------------------------ frames
def synthetic_frames(width: int, height: int, n: int, seed: int = 0) -> tuple[list[np.ndarray], str, Any]:
    """(BGR frames, generator name, the sequence object) of :func:`pipeline.scene.synthesize_sequence`."""
    seq = bench_sequence(width, height, n, seed, "bench", 0)
    return list(seq.frames), "pipeline.scene", seq


def real_frames() -> tuple[list[np.ndarray], str]:
    """The real 1080p frames (BGR), or ([], reason)."""
    files = sorted(REAL_DIR.glob("*.jpg")) if REAL_DIR.is_dir() else []
    if len(files) < 7:
        return [], f"real frames absent: {REAL_DIR} (relative to the repository root)"
    return [cv2.imread(str(p), cv2.IMREAD_COLOR) for p in files], str(REAL_DIR)


def write_dataset(sequences: dict[str, Sequence[np.ndarray]], root: Path, split: str = "val") -> Path:
    """Frames as JPEG (quality 95) under ``root/frames`` and an interim manifest for them; returns the interim dir."""
    interim = root / "interim"
    rows = []
    for seq, frames in sequences.items():
        for t, f in enumerate(frames, start=1):
            p = root / "frames" / seq / f"{t:07d}.jpg"
            p.parent.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(p), f, [cv2.IMWRITE_JPEG_QUALITY, 95])
            rows.append(contracts.FrameRow(seq, t, str(p), f.shape[1], f.shape[0]))
    path = contracts.manifest_path(interim, split)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(contracts.manifest_text(rows))
    return interim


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
    from pipeline.motion import detect_features, processing_size, to_gray
    from pipeline.motion.gmc import resize_to

    off = frontend_params(cfg, "offline")
    on = frontend_params(cfg, "online")
    grays = [to_gray(f) for f in frames]
    h, w = grays[0].shape
    ps = processing_size(h, w, off.max_side)
    proc = [resize_to(g, ps) for g in grays]
    steady = range(off.long, len(frames))  # 0-based indices of frames with both references
    sift = [_median_ms(lambda g=proc[i]: detect_features(g, off.features, off.max_features), 1) for i in steady]
    row: dict[str, Any] = {"frame_size": [w, h], "processing_size": [ps[1], ps[0]], "frames": len(frames),
                           "sift_detect_ms": float(np.median(sift))}
    if ps != (h, w):
        row["sift_detect_native_ms"] = float(np.median(
            [_median_ms(lambda g=grays[i]: detect_features(g, off.features, off.max_features), 1) for i in steady]))

    def frontend(mode: str, **kw: Any) -> tuple[float, float]:
        """Median (total_ms, long_ms) over the frames with both references."""
        fe = make_frontend(cfg, mode, stream=label, **kw)
        tm = [fe.push(f, t).timings for t, f in enumerate(frames, start=1)]
        return (float(np.median([tm[i]["total_ms"] for i in steady])),
                float(np.median([tm[i].get("long_ms", 0.0) for i in steady])))

    row["offline_frontend_ms"] = frontend("offline")[0]
    row["offline_ratio"] = row["offline_frontend_ms"] / row["sift_detect_ms"]
    orb = [_median_ms(lambda g=grays[i]: detect_features(g, on.features, on.max_features, on.orb_levels), 3)
           for i in steady]
    row["orb_detect_ms"] = float(np.median(orb))
    for m in LONG_MODES:
        row[f"online_{m}_ms"], row[f"online_{m}_long_ms"] = frontend("online", long_mode=m)
    for m in LONG_MODES[1:]:
        row[f"online_{m}_vs_cascade"] = row[f"online_{m}_ms"] / row["online_cascade_ms"]
    row["online_long_mode"] = on.long_mode
    row["online_frontend_ms"] = row[f"online_{on.long_mode}_ms"]
    row["sift_online_ms"] = frontend("online", features="sift", max_features=off.max_features)[0]
    return row


def run_masks_stage(cfg: Any, interim: Path, out: Path, n_jobs: int, split: str = "val") -> float:
    """Wall seconds of ``python -m pipeline.masks`` (a subprocess: the stage as a user runs it) on ``interim``."""
    params = out.parent / f"params_{out.name}.yaml"
    c = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    c.data.interim_dir, c.data.splits = str(interim), [split]
    c.masks.out_dir, c.masks.n_jobs, c.masks.backend, c.masks.mode = str(out), int(n_jobs), "loky", "offline"
    OmegaConf.save(c, params)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pipeline.masks", "--params", str(params)], check=True,
                   capture_output=True, text=True)
    return time.perf_counter() - t0


def bench_parallel(cfg: Any, tmp: Path, n_seq: int = 4, n_frames: int = 14) -> dict:
    """Speed-up of the masks stage with n_jobs=2 over n_jobs=1, on the same generated dataset (bit-identical?)."""
    seqs = {f"s{i}": synthetic_frames(640, 360, n_frames, seed=100 + i)[0] for i in range(n_seq)}
    interim = write_dataset(seqs, tmp / "par")
    t1 = run_masks_stage(cfg, interim, tmp / "par" / "masks1", 1)
    t2 = run_masks_stage(cfg, interim, tmp / "par" / "masks2", 2)
    a, b = tmp / "par" / "masks1", tmp / "par" / "masks2"
    same = all((a / f.relative_to(b)).read_bytes() == f.read_bytes() for f in b.rglob("*.png"))
    return {"parallel_speedup_2_jobs": t1 / t2, "parallel_seconds_1_job": t1, "parallel_seconds_2_jobs": t2,
            "parallel_jobs": f"{n_seq} sequences x {n_frames} frames, 640x360 (masks stage in a subprocess)",
            "parallel_bit_identical": bool(same)}


_RSS_CHILD = """
import json, sys
import cv2
from omegaconf import OmegaConf
from pipeline.frontend_config import make_frontend

def hwm_kb():
    # VmHWM is the peak RSS of this process image (ru_maxrss would keep the parent's peak across fork+exec)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss

cfg = OmegaConf.load(sys.argv[1])
cv2.setNumThreads(1)
base = hwm_kb()
fe = make_frontend(cfg, "offline", stream="rss")
for t, f in enumerate(sys.argv[2:], start=1):
    fe.push(cv2.imread(f, cv2.IMREAD_COLOR), t)
print(json.dumps({"base_kb": base, "peak_kb": hwm_kb()}))
"""


def bench_rss(cfg: Any, tmp: Path, n_frames: int = 7) -> dict:
    """Peak RSS of one fresh process computing offline masks of 2720x1530 frames (a masks worker's job)."""
    frames, _, _ = synthetic_frames(2720, 1530, n_frames, seed=7)
    files = []
    for t, f in enumerate(frames, start=1):
        files.append(str(tmp / "rss" / f"{t:07d}.jpg"))
        Path(files[-1]).parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(files[-1], f, [cv2.IMWRITE_JPEG_QUALITY, 95])
    params = tmp / "rss_params.yaml"
    OmegaConf.save(OmegaConf.create(OmegaConf.to_container(cfg, resolve=True)), params)
    out = subprocess.run([sys.executable, "-c", _RSS_CHILD, str(params), *files], capture_output=True, text=True,
                         check=True)
    doc = json.loads(out.stdout.strip().splitlines()[-1])
    return {"peak_rss_mb_per_worker": doc["peak_kb"] / 1024.0, "rss_after_imports_mb": doc["base_kb"] / 1024.0,
            "rss_frames": f"{n_frames} frames 2720x1530, processed at max_side={cfg.masks.max_side}"}


def bench_quality(cfg: Any, real: list[np.ndarray]) -> dict:
    from pipeline.bench.quality import real_frames_fraction, synthetic_quality

    p = frontend_params(cfg, "offline")
    on = frontend_params(cfg, "online")
    q: dict[str, Any] = {}
    _, _, seq = synthetic_frames(640, 360, 16, seed=1)
    q["synthetic_640x360"] = synthetic_quality(seq, p.mask, p.short, p.long, p.max_features, on.max_features)
    if real:
        q["real_1920x1080"] = real_frames_fraction(real, p.mask, p.short, p.long, p.max_side or 0, p.max_features,
                                                   on.max_features)
    return q


def _goal_met(key: str, value: float) -> bool:
    op, bound = GOALS[key]
    return value <= bound if op == "<=" else value >= bound


TITLE, NOTE = "Motion front-end benchmark", "a load above the CPU count means other work shared the CPUs"


def write_markdown(doc: dict, path: Path) -> None:
    """motion.md (:func:`markdown` below its title and machine line) at ``path``."""
    atomic_write_text(path, "\n".join(report_lines(doc, TITLE, markdown(doc), NOTE)) + "\n")


def markdown(doc: dict) -> list[str]:
    """motion.md below its title and machine line."""
    L = ["OpenCV pinned to 1 thread; medians over "
         f"frames with both references. Synthetic frames from `{doc['generator']}`. Measured in one run of "
         "`python -m pipeline.bench motion`.", "",
         "| resolution | sift_detect_ms | offline_frontend_ms | offline_ratio (goal <= 1.6) | orb_detect_ms | "
         "online cascade ms (long part) | online direct ms (long part), vs cascade (goal <= 1.5) | "
         "online refine ms (long part), vs cascade (goal <= 1.5) | sift_online_ms |",
         "|---|---|---|---|---|---|---|---|---|"]
    for name, r in doc["resolutions"].items():
        if "skipped" in r:
            L.append(f"| {name} | skipped: {r['skipped']} | | | | | | | |")
            continue
        ok = lambda k: "met" if _goal_met(k, r[k]) else "**not met**"  # noqa: E731
        native = f" (native {r['sift_detect_native_ms']:.1f})" if "sift_detect_native_ms" in r else ""
        proc = "" if r["processing_size"] == r["frame_size"] else f" (processed {r['processing_size'][0]}x" \
                                                                     f"{r['processing_size'][1]})"
        mode = lambda m: f"{r[f'online_{m}_ms']:.1f} ({r[f'online_{m}_long_ms']:.2f})"  # noqa: E731
        L.append(f"| {name}{proc} | {r['sift_detect_ms']:.1f}{native} | {r['offline_frontend_ms']:.1f} | "
                 f"{r['offline_ratio']:.2f} {ok('offline_ratio')} | {r['orb_detect_ms']:.1f} | {mode('cascade')} | "
                 f"{mode('direct')}, {r['online_direct_vs_cascade']:.2f} {ok('online_direct_vs_cascade')} | "
                 f"{mode('refine')}, {r['online_refine_vs_cascade']:.2f} {ok('online_refine_vs_cascade')} | "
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
    if "real_texture_goal" in doc:
        from pipeline.bench.real_texture import markdown as real_texture_markdown

        L += [""] + real_texture_markdown(doc["real_texture"], doc["real_texture_goal"])
    if "mask_kinds" in doc:  # every mask kind against ground truth (pipeline/bench/kinds.py)
        from pipeline.bench.kinds import markdown as kinds_markdown

        L += [""] + kinds_markdown(doc["mask_kinds"])
    if "stream" in doc:  # pipelined stream (pipeline/bench/stream.py)
        from pipeline.bench.stream import markdown_lines

        L += [""] + markdown_lines(doc["stream"])
    L += ["", "## Notes", ""] + [f"- {n}" for n in doc["notes"]]
    return L


def bench_kinds_section(cfg: Any, real_sequences: Optional[int] = None,
                        real_frames_per_seq: Optional[int] = None) -> dict:
    """The ``mask_kinds`` section (:mod:`pipeline.bench.kinds`), with its own date and machine: it may be rerun
    alone (``--only kinds``) into an existing motion.json."""
    from pipeline.bench.kinds import bench_kinds

    m = machine(opencv=cv2.__version__)
    doc = bench_kinds(cfg, real_sequences, real_frames_per_seq)
    m["loadavg_1min_end"] = os.getloadavg()[0]
    doc["date"], doc["machine"] = m["date"], (f"{m['cpu']} ({m['cpus']} logical CPUs, load average "
                                              f"{m['loadavg_1min_start']:.1f} -> {m['loadavg_1min_end']:.1f})")
    return doc


def update_kinds(cfg: Any, out_dir: Path, real_sequences: Optional[int] = None,
                 real_frames_per_seq: Optional[int] = None) -> dict:
    """Rerun only the mask-kinds section into ``out_dir/motion.json`` (the other sections stay as they were
    measured) and rewrite ``motion.md``."""
    from pipeline.io import atomic_write_json

    path = out_dir / "motion.json"
    doc = json.loads(path.read_text())
    doc["mask_kinds"] = bench_kinds_section(cfg, real_sequences, real_frames_per_seq)
    atomic_write_json(path, doc)
    write_markdown(doc, out_dir / "motion.md")
    return doc


def bench_motion(cfg: Any, out_dir: Path, n_frames: int = 12, real_sequences: Optional[int] = None,
                 real_frames_per_seq: Optional[int] = None) -> dict:
    """Run the motion benchmark and write ``motion.json`` and ``motion.md`` under ``out_dir``
    (``real_sequences`` / ``real_frames_per_seq``: size of the real-texture benchmark, default
    :data:`pipeline.bench.real_texture.DEFAULTS`; 0 sequences skips it)."""
    from pipeline.bench import real_texture as rt
    from pipeline.bench.stream import bench_stream
    from pipeline.motion import single_thread_opencv

    single_thread_opencv()
    t_all = time.perf_counter()
    doc: dict[str, Any] = {"machine": machine(opencv=cv2.__version__),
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
        log.info("bench pipelined stream")  # pipeline/bench/stream.py: motion.json's `stream` key
        doc["stream"] = bench_stream(cfg, tmp / "stream")
    n_seq = rt.DEFAULTS["sequences"] if real_sequences is None else int(real_sequences)
    if n_seq > 0:
        log.info("bench real texture (%d sequences)", n_seq)
        doc["real_texture"], doc["real_texture_goal"] = rt.bench_real_texture(
            cfg, n_seq, rt.DEFAULTS["frames"] if real_frames_per_seq is None else int(real_frames_per_seq))
    else:
        why = "not run (--real-sequences 0)"
        doc["real_texture"], doc["real_texture_goal"] = {"skipped": why}, {"skipped": why}
    log.info("bench mask kinds")
    doc["mask_kinds"] = bench_kinds_section(cfg, real_sequences, real_frames_per_seq)
    doc["parallel_speedup_2_jobs"] = doc["parallel"]["parallel_speedup_2_jobs"]
    doc["peak_rss_mb_per_worker"] = doc["rss"]["peak_rss_mb_per_worker"]
    doc["notes"] = [
        "sift_detect_ms is measured at the processing resolution the stage uses (masks.max_side); at 1920x1080 the "
        "stage downscales to 1344 wide, so offline_ratio there compares like with like and the native-size SIFT "
        "time is given beside it.",
        "offline_frontend_ms is the offline front end's compute per frame (no file I/O); each frame's SIFT "
        "features are computed once and reused for its t-1 and t-5 pairs (and as reference of t+1 and t+5). The "
        "masks stage adds reading, hashing and decoding the JPEG and writing three PNGs.",
        "The online front-end times take BGR frames (grey conversion included), one ORB detection per frame on one "
        "pyramid level (masks.online.orb_levels=1), in each long mode; the long part is the front end's own long_ms "
        "(the 3x3 product for cascade, a second descriptor match + RANSAC for direct, two Lucas-Kanade passes of "
        "t-5's keypoints into t and t-1 + RANSAC for refine). The fixed costs (two warps of the image and of the valid "
        "region, blur, morphology) dominate all three, which is why the ratio to a bare ORB detection is no longer "
        "a goal.",
        "real_texture times come from the same front ends on 1360x765 real-texture frames (processed at "
        "masks.max_side); its sources run one after the other over each sequence, so compare them as ratios within "
        "one run.",
        "The 2 CPUs of this machine are shared with other work, so figures vary by some 10-30 % between runs; "
        "the ratios come from the same run.",
    ]
    return write_record(doc, out_dir, "motion", TITLE, markdown, NOTE, started=t_all)
