"""Stage `masks`: offline dual-interval motion masks (paper Algorithm 1, SIFT + RANSAC per interval).

    python -m pipeline.masks [key=value ...]      # reads params.yaml: seed, data.interim_dir, data.splits, masks.*
    python -m pipeline.masks masks.mode=online masks.out_dir=data/masks_online   # the online front end's masks
    python -m pipeline.masks masks.mode=online masks.online.long_mode=refine masks.out_dir=data/masks_refine

For every sampled frame t of every split (``<data.interim_dir>/<split>/manifest.csv``, ``sampled=1``: every
``data.sample_every``-th frame; the other frames are read only as references) and each interval k in
``masks.intervals`` (default 1 and 5: frame *numbers* t-1 and t-5 of the same sequence), H_{t,t-k} is estimated
independently (SIFT, ratio test, RANSAC); frame t-k is warped onto t with a valid region, differenced, and the
mask of every kind of ``masks.kinds`` is written (``docs/contracts.md``; any subset of the registry of
:mod:`pipeline.motion.kinds`: Algorithm 1's short, long and dual, and the kinds beyond it; nothing else is computed):

- ``<out_dir>/<kind>/<split>/<seq>/<frame:07d>.png``: uint8 0/255, frame size, lossless, one folder per kind;
- ``<out_dir>/stats/<split>/<seq>.json``: per frame and interval: ok/failed, reason, inliers, matches, mean
  inlier reprojection error (px at processing resolution) and H (at processing resolution, ``proc_size``);
- ``<out_dir>/fingerprint.json`` (what the masks depend on) and ``<out_dir>/summary.json`` (totals and failed
  pairs: only what the inputs decide, so a rerun on the same inputs writes the same bytes and DVC's hash holds);
- ``<out_dir>.run.json`` beside the folder, not a stage output: what this run did (frames computed or already
  done, seconds per sequence).

A frame with no t-k (sequence start, a gap in the numbers), a failed pair (textureless frame, too few inliers,
degenerate H) or a reference of another size (``size_mismatch``) gets a zero mask for that interval, hence a
zero dual mask; it is counted in the stats, never an error. An unreadable image, or one whose size differs from
the manifest, is a :class:`~pipeline.config.DataError`.

``masks.mode``: ``offline`` (default, the training masks: :class:`pipeline.motion.offline.OfflineFrontEnd`) or
``online`` (the drone's front end, :class:`pipeline.motion.cascade.OnlineFrontEnd` with ``masks.online.*``, replayed
frame by frame over each sequence), written in the same layout so that the same tools compare both. Online, every
long-interval mode (``masks.online.long_mode=cascade|direct|refine``) and detector (``masks.online.features=orb|sift``)
works; each combination has its own fingerprint, so give each its own ``masks.out_dir``. Both front ends
come from :func:`pipeline.frontend_config.make_frontend`.

Work unit: one sequence per job, so each frame's features are computed once and reused for every pair it is in
(t with t-1 and t-5, and later as the reference of t+1 and t+5). Offline, only the sampled frames and their
references are read and detected (a mask depends only on t, t-1 and t-5, so it is the same as with every frame
computed); online, every frame is replayed and the sampled ones are written. Jobs run with joblib (``masks.n_jobs``,
``masks.backend``: loky processes by default, threading, or ``dask`` for a Dask distributed cluster at
``masks.dask_scheduler``, or a local one on loopback when null). Results are bit-identical for any n_jobs and
backend: OpenCV is pinned to one thread in every job, keypoints are put in a canonical order, the SIFT matcher
is exact, and RANSAC is reseeded per pair from (seed, split, sequence, frame, interval).

Resume and staleness (``out_dir`` is a DVC ``persist: true`` out): every file is written to a temporary file
and moved into place (``os.replace``), so no truncated PNG is ever visible. ``fingerprint.json`` holds a hash of
every mask parameter, the seed, the code version and OpenCV's version; when it differs from the current one the
outputs are wiped and recomputed. Within a fingerprint, a frame is done when its PNG of every kind exists and its stats
entry records the same input key (a digest of the bytes of frames t, t-short and t-long and the interval
layout), so a rerun after a kill recomputes only unfinished frames (online mode: every frame of a sequence with an unfinished
frame, since the cascade needs its history), and regenerated input frames are recomputed (file by file).
Splits, sequences and frames that are no longer in the manifest are removed once the run is complete.

A recompute never deletes first: when the fingerprint changed, the new masks are computed in a staging folder
beside ``out_dir`` (``.<name>.next``, itself resumable) and swapped in only when complete, so a failed or killed
recompute leaves the old masks as they were. An output that cannot be written (no permission, a full disk,
``out_dir`` naming a file) is one line naming the path (:class:`pipeline.io.OutputError`), exit 2.

Resolution: ``masks.max_side`` (default 1344) bounds the processing size; larger frames are area-downscaled,
the masks computed there and resized back to the frame size (nearest). 1344 is VisDrone-VID's common frame width
(1344x756, 1360x765 are processed natively) while its 2720x1530 sequences are processed at half size: SIFT's time
and memory grow with the pixel count (4x for 2.7K), and a 2.7K frame's RANSAC threshold and the 5x5 blur were
tuned at this scale.
"""
from __future__ import annotations

import errno
import hashlib
import json
import logging
import os
import shutil
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Optional, Sequence

import cv2
import numpy as np
from omegaconf import DictConfig

from pipeline import contracts
from pipeline.config import ConfigError, DataError, run_stage
from pipeline.contracts import FrameRow, mask_path
from pipeline.contracts import mask_stats_path as stats_path
from pipeline.frontend_config import frontend_params, stream_id
from pipeline.io import atomic_imwrite, atomic_write_json, clean_stale_tmp, ensure_dir, output_error
from pipeline.motion import build_frontend
from pipeline.motion.frontend import MODES, FrontEndParams
from pipeline.motion.gmc import HomographyResult, single_thread_opencv

log = logging.getLogger(__name__)

CODE_VERSION = "masks-2"  # bump when a change of this module or pipeline/motion changes the masks
BACKENDS = ("loky", "threading", "multiprocessing", "dask")
STATS_FLUSH_FRAMES = 25  # stats JSON rewritten every this many computed frames: bounds work lost to a kill


@dataclass(frozen=True)
class StageParams:
    """What the masks depend on: the front end's mode and its plain values (the fingerprint is their hash)."""

    mode: str = "offline"
    frontend: FrontEndParams = field(default_factory=FrontEndParams)

    @property
    def short(self) -> int:
        return self.frontend.short

    @property
    def long(self) -> int:
        return self.frontend.long

    @property
    def kinds(self) -> tuple[str, ...]:
        """The mask kinds written (``masks.kinds``: a subset of :mod:`pipeline.motion.kinds`)."""
        return self.frontend.kinds.names

    def fingerprint(self) -> dict:
        """What the outputs depend on: mode, parameters (the kinds and theirs included), code version, each kind's
        code version and OpenCV version (SIFT may change)."""
        doc = {"code": CODE_VERSION, "opencv": cv2.__version__, "mode": self.mode, "params": self.frontend.as_dict(),
               "kind_versions": self.frontend.kinds.versions()}
        doc["hash"] = hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]
        return doc


def params_from_cfg(cfg: DictConfig) -> StageParams:
    """StageParams from params.yaml (``seed``, ``masks.mode`` and ``masks.*``); bad values are a ConfigError."""
    mode = str(cfg.masks.mode)
    if mode not in MODES:
        raise ConfigError(f"masks.mode: {mode!r} is not one of {MODES}")
    return StageParams(mode, frontend_params(cfg, mode))


@dataclass(frozen=True)
class SeqJob:
    """One sequence of one split: the unit of parallel work."""

    split: str
    sequence: str
    frames: tuple[FrameRow, ...]
    out_dir: str


# ----------------------------------------------------------------------------------------------- worker
def _decode(data: bytes, row: FrameRow) -> np.ndarray:
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE) if data else None
    if img is None:
        raise DataError(f"{row.image}: unreadable or corrupt image (frame {row.frame})")
    if img.shape != (row.height, row.width):
        raise DataError(f"{row.image}: image is {img.shape[1]}x{img.shape[0]} but the manifest says "
                        f"{row.width}x{row.height}; rerun the ingest stage")
    return img


def _load_stats(path: Path, fp_hash: str) -> dict:
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    if doc.get("fingerprint") != fp_hash:
        return {}
    return doc.get("frames", {})


def _pair_stats(k: int, res: HomographyResult) -> dict:
    H = [[round(float(v), 12) for v in row] for row in res.H] if res.ok else None
    return {"interval": k, "failed": not res.ok, **res.as_dict(), "H": H}


def process_sequence(job: SeqJob, params: StageParams) -> dict:
    """Compute (or resume) the masks of one sequence; returns a small summary. Runs in a worker."""
    single_thread_opencv()
    t_start = time.perf_counter()
    fp = params.fingerprint()["hash"]
    spath = stats_path(job.out_dir, job.split, job.sequence)
    old = _load_stats(spath, fp)
    rows = {r.frame: r for r in job.frames}
    # Masks are written for the sampled frames only (data.sample_every); their references are read as needed.
    targets = [t for t, r in rows.items() if r.sampled]

    def read(t: int) -> bytes:
        try:
            return Path(rows[t].image).read_bytes()
        except OSError as exc:
            raise DataError(f"{rows[t].image}: cannot read frame {t} of {job.split}/{job.sequence} ({exc})") from exc

    # the digests identify the inputs of every frame; the bytes are not kept (a long 2.7K sequence would not
    # fit in a worker's memory) but read again for the frames that are computed
    needed = set(rows) if params.mode == "online" else \
        {u for t in targets for u in (t, t - params.short, t - params.long) if u in rows}
    digest = {t: hashlib.blake2b(read(t), digest_size=8).hexdigest() for t in sorted(needed)}

    def key(t: int) -> str:
        return "|".join([digest[t]] + [digest.get(t - k, "-") for k in (params.short, params.long)])

    kinds = params.kinds
    existing = {kind: {p.name for p in (Path(job.out_dir) / kind / job.split / job.sequence).glob("*.png")}
                for kind in kinds}
    frames_stats: dict[str, dict] = {}
    pending: list[int] = []
    for t in targets:
        name = f"{t:07d}.png"
        entry = old.get(str(t))
        if entry is not None and entry.get("key") == key(t) and all(name in existing[k] for k in kinds):
            frames_stats[str(t)] = entry
        else:
            pending.append(t)
    replay = params.mode == "online" and bool(pending)
    if replay:
        pending = list(rows)  # the cascade's state depends on every earlier frame: replay the whole sequence

    def write_stats(complete: bool) -> None:
        ordered = {str(t): frames_stats[str(t)] for t in rows if str(t) in frames_stats}
        atomic_write_json(spath, {"split": job.split, "sequence": job.sequence, "fingerprint": fp, "mode": params.mode,
                                  "complete": complete, "intervals": {"short": params.short, "long": params.long},
                                  "frames": ordered})

    fe = build_frontend(params.frontend, params.mode, stream_id(job.split, job.sequence))
    since_flush = 0
    frame_ms: dict[int, float] = {}
    hash_ms = 1000.0 * (time.perf_counter() - t_start) / max(1, len(targets))  # the digest pass, spread over frames
    for t in pending:
        t_frame = time.perf_counter()
        if params.mode == "offline":  # a resumed run starts mid-sequence: the references' features first
            for k in range(params.short, params.long + 1):  # every interval: the warm-up may use any k < long
                if t - k in rows and not fe.has(t - k):
                    fe.observe(_decode(read(t - k), rows[t - k]), t - k)
        res = fe.push(_decode(read(t), rows[t]), t)
        if not rows[t].sampled:  # an online replay passes through every frame; only sampled ones are written
            continue
        masks = res.masks
        for kind, mask in masks.items():  # registry order
            atomic_imwrite(mask_path(job.out_dir, kind, job.split, job.sequence, t), mask,
                           [cv2.IMWRITE_PNG_COMPRESSION, 1])
        frames_stats[str(t)] = {
            "key": key(t), "size": [rows[t].width, rows[t].height], "proc_size": [res.proc_shape[1], res.proc_shape[0]],
            "short": _pair_stats(params.short, res.short), "long": _pair_stats(params.long, res.long),
            "dual_fraction": round(float(np.count_nonzero(masks.dual)) / masks.dual.size, 6),
        }
        frame_ms[t] = hash_ms + 1000.0 * (time.perf_counter() - t_frame)
        since_flush += 1
        if since_flush >= STATS_FLUSH_FRAMES:
            write_stats(False)
            since_flush = 0
    write_stats(True)
    failed_pairs = {kind: sum(1 for s in frames_stats.values() if s[kind]["failed"]
                              and s[kind]["reason"] != "missing_reference") for kind in ("short", "long")}
    computed = len(frame_ms)
    return {"split": job.split, "sequence": job.sequence, "frames": len(targets), "computed": computed,
            "skipped": len(targets) - computed, "failed_pairs": failed_pairs,
            "seconds": round(time.perf_counter() - t_start, 3), "frame_ms": frame_ms}


# ----------------------------------------------------------------------------------------------- driver
def _prune(out: Path, manifests: dict[str, dict[str, list[FrameRow]]], kinds: Sequence[str]) -> int:
    """Remove mask files and stats of splits/sequences/frames that are not in the manifests."""
    removed = 0
    for kind in kinds:
        root = out / kind
        if not root.is_dir():
            continue
        for split_dir in [p for p in root.iterdir() if p.is_dir()]:
            seqs = manifests.get(split_dir.name)
            if seqs is None:
                shutil.rmtree(split_dir)
                removed += 1
                continue
            for seq_dir in [p for p in split_dir.iterdir() if p.is_dir()]:
                if seq_dir.name not in seqs:
                    shutil.rmtree(seq_dir)
                    removed += 1
                    continue
                want = {f"{r.frame:07d}.png" for r in seqs[seq_dir.name] if r.sampled}
                for png in seq_dir.glob("*.png"):
                    if png.name not in want:
                        png.unlink()
                        removed += 1
    stats = out / "stats"
    if stats.is_dir():
        for split_dir in [p for p in stats.iterdir() if p.is_dir()]:
            seqs = manifests.get(split_dir.name)
            for f in split_dir.glob("*.json"):
                if seqs is None or f.stem not in seqs:
                    f.unlink()
                    removed += 1
    return removed


def _fingerprint_hash(folder: Path) -> Optional[str]:
    try:
        return json.loads((folder / "fingerprint.json").read_text()).get("hash")
    except (OSError, ValueError, AttributeError):
        return None


def staging_dir(out: Path) -> Path:
    """Where a recompute of another fingerprint is written before it replaces ``out`` (beside it: one rename)."""
    return out.parent / f".{out.name}.next"


def run_info_path(out: Path) -> Path:
    """The run's record (computed/skipped frames, seconds): beside ``out``, not in the DVC output."""
    return out.parent / f"{out.name}.run.json"


def prepare_output(out: Path, params: StageParams) -> Path:
    """The folder to compute in, with the current fingerprint written and temporaries of a killed run removed.

    ``out`` itself when it holds this fingerprint's masks (resume) or none; otherwise the staging folder
    (:func:`staging_dir`, resumed when a killed recompute of this fingerprint left one), so the old masks stay
    in place until :func:`commit_output` swaps the complete new ones in.
    """
    fp = params.fingerprint()
    stage, old = staging_dir(out), out.parent / f".{out.name}.old"
    if not out.exists() and old.exists():  # killed between the two renames of commit_output
        os.replace(old, out)
    if out.exists() and not out.is_dir():
        raise output_error(out, NotADirectoryError(errno.ENOTDIR, "not a directory", str(out)))
    current = _fingerprint_hash(out)
    has_masks = any((out / d).exists() for d in (*params.kinds, "stats"))
    work = out if current == fp["hash"] or not has_masks else stage
    if stage.exists() and (work == out or _fingerprint_hash(stage) != fp["hash"]):
        shutil.rmtree(stage)  # a staging folder of yet another fingerprint
    if work == stage:
        log.info("mask parameters changed (fingerprint %s -> %s): computing in %s; %s stays as it is until the "
                 "new masks are complete", current, fp["hash"], stage, out)
    ensure_dir(work)
    n = clean_stale_tmp(work)
    if n:
        log.info("removed %d temporary files of an interrupted run", n)
    atomic_write_json(work / "fingerprint.json", fp)
    return work


def commit_output(work: Path, out: Path) -> None:
    """Swap a complete staging folder ``work`` in place of ``out`` (nothing to do when they are the same)."""
    if work == out:
        return
    old = out.parent / f".{out.name}.old"
    if old.exists():
        shutil.rmtree(old)
    try:
        os.replace(out, old)
        os.replace(work, out)
    except OSError as exc:
        raise output_error(out, exc) from None
    shutil.rmtree(old, ignore_errors=True)
    log.info("replaced the masks of the previous fingerprint in %s", out)


@contextmanager
def parallel_backend(backend: str, n_jobs: int, scheduler: Optional[str] = None) -> Iterator[None]:
    """joblib backend context: local processes/threads, or a Dask distributed client (an optional extra)."""
    import joblib

    if backend not in BACKENDS:
        raise ConfigError(f"masks.backend: {backend!r} is not one of {BACKENDS}")
    if backend != "dask":
        extra = {"inner_max_num_threads": 1} if backend == "loky" else {}  # one BLAS/OpenMP thread per worker
        with joblib.parallel_config(backend=backend, **extra):
            yield
        return
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:
        raise ConfigError("masks.backend=dask needs the dask extra: pip install -e '.[dask]'") from exc
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=max(1, n_jobs), threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None)
        client = Client(cluster)
    try:
        log.info("dask scheduler %s (%d workers)", client.scheduler.address,
                 len(client.scheduler_info().get("workers", {})))
        with joblib.parallel_config(backend="dask"):
            yield
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_jobs(jobs: Sequence[SeqJob], params: StageParams, n_jobs: int, backend: str = "loky",
             scheduler: Optional[str] = None, progress: bool = True) -> list[dict]:
    """Run ``process_sequence`` over ``jobs`` in parallel with a progress bar; returns the job summaries."""
    from joblib import Parallel, delayed
    from tqdm import tqdm

    # longest sequences first: with few workers the last job decides the wall time
    order = sorted(jobs, key=lambda j: -len(j.frames))
    total = sum(1 for j in order for r in j.frames if r.sampled)
    results: list[dict] = []
    with parallel_backend(backend, n_jobs, scheduler), \
            tqdm(total=total, unit="frame", desc="masks", disable=not progress) as bar:
        par = Parallel(n_jobs=n_jobs, return_as="generator_unordered")
        for res in par(delayed(process_sequence)(j, params) for j in order):
            results.append(res)
            bar.update(res["frames"])
    return sorted(results, key=lambda r: (r["split"], r["sequence"]))


def run(cfg: DictConfig) -> dict:
    """The stage: masks for every sampled frame of every split in ``data.splits``; returns the summary and the run's
    record."""
    params = params_from_cfg(cfg)
    out = Path(cfg.masks.out_dir)
    interim = Path(cfg.data.interim_dir)
    manifests = {split: contracts.by_sequence(contracts.read_manifest(interim, split)) for split in cfg.data.splits}
    work = prepare_output(out, params)
    jobs = [SeqJob(split, seq, tuple(rows), str(work)) for split, seqs in manifests.items()
            for seq, rows in seqs.items()]
    n_jobs = int(cfg.masks.n_jobs)
    log.info("masks (%s): %d sequences, %d sampled frames of %d, n_jobs=%d, backend=%s, fingerprint %s", params.mode,
             len(jobs), sum(1 for j in jobs for r in j.frames if r.sampled), sum(len(j.frames) for j in jobs), n_jobs,
             cfg.masks.backend, params.fingerprint()["hash"])
    results = run_jobs(jobs, params, n_jobs, str(cfg.masks.backend), cfg.masks.dask_scheduler)
    removed = _prune(work, manifests, params.kinds)  # after the jobs: a failed run removes nothing
    if removed:
        log.info("removed %d stale mask files/folders (not in the manifests)", removed)
    # summary.json is a DVC output: only what the inputs decide; what this run did goes to the run record
    summary = {"fingerprint": params.fingerprint()["hash"], "frames": sum(r["frames"] for r in results),
               "failed_pairs": {k: sum(r["failed_pairs"][k] for r in results) for k in ("short", "long")},
               "sequences": [{k: r[k] for k in ("split", "sequence", "frames", "failed_pairs")} for r in results]}
    atomic_write_json(work / "summary.json", summary)
    commit_output(work, out)
    info = {"fingerprint": summary["fingerprint"], "computed": sum(r["computed"] for r in results),
            "skipped": sum(r["skipped"] for r in results),
            "sequences": [{k: r[k] for k in ("split", "sequence", "computed", "skipped", "seconds")} for r in results]}
    atomic_write_json(run_info_path(out), info)
    log.info("masks: %d frames (%d computed, %d already done), failed pairs short=%d long=%d -> %s (run record %s)",
             summary["frames"], info["computed"], info["skipped"], summary["failed_pairs"]["short"],
             summary["failed_pairs"]["long"], out, run_info_path(out))
    return {**summary, "computed": info["computed"], "skipped": info["skipped"]}


def main(argv: Sequence[str] | None = None) -> int:
    return run_stage("pipeline.masks", __doc__.split("\n\n")[0], run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
