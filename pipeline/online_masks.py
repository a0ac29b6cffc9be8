"""Stage ``online_masks``: the val set re-packed with the masks the drone would see (the asymmetric paradigm).

    python -m pipeline.online_masks --mode cascade [key=value ...]      # one long-interval mode
    python -m pipeline.online_masks                                     # every mode of evaluate.online_modes

The paper trains on offline SIFT masks (independent matching per interval) and serves with ORB and a homography
cascade. This stage replays the exact online front end (:func:`pipeline.frontend_config.make_frontend` with mode
``online``, i.e. ``masks.online.*``) frame by frame over every val sequence of the manifest, in frame order (real
frame numbers: a gap breaks the chain as it would online), once per long-interval mode in
``evaluate.online_modes``, and packs each sampled frame (the frames pack packs: ``data.sample_every``) with
:func:`pipeline.contracts.pack_arrays` exactly as pack does (same colour bytes, the online mask in channel 4).

Output, per mode and per mask kind that the runs of ``evaluate.online_variants`` read
(:func:`pipeline.frontend_config.online_kinds`: the front end computes those kinds only, nothing else):
``<data.packed_dir>_online/<mode>/<kind>/`` (:func:`pipeline.contracts.online_packed`) with
``images/val/*.png``, ``labels/val/*.txt``, ``dataset.yaml`` and ``online_stats.json``: ``{"mode", "kind",
"frames" (packed: the sampled val frames), "frames_replayed" (every val frame), "mask_iou" (mean IoU of the online
and offline masks of that kind over the packed frames where either is set), "short_failures", "long_failures"}``
(failures over every replayed frame). The front end's ms per frame (this machine, every replayed frame) go to
the timing record ``<train.timing_dir>/online_masks_<mode>.json`` (:func:`pipeline.contracts.timing_path`, section
``online_masks``; committed, never a DVC output), so a rerun on unchanged inputs hashes the same. evaluate
scores the online-mask set of its variant's kind (``map50_online_<mode>``). Each mode's folder is written beside its
final place and moved in whole.
"""
from __future__ import annotations

import logging
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Sequence

import cv2
import numpy as np
from omegaconf import DictConfig
from tqdm import tqdm

from pipeline import contracts
from pipeline.config import ConfigError, DataError, run_stage
from pipeline.env import cpu_string
from pipeline.frontend_config import make_frontend, online_kinds, stream_id
from pipeline.io import atomic_imwrite, atomic_write_json

log = logging.getLogger("pipeline.online_masks")

SPLIT = "val"
PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 3]
NOT_A_FAILURE = ("missing_reference",)  # the start of a chain is not a failure


def replay(cfg: DictConfig, mode: str, tmp: Path) -> tuple[dict[str, Any], dict[str, float]]:
    """Replay the online front end of long-interval ``mode`` over the val manifest, pack every frame of every mask
    kind of :func:`~pipeline.frontend_config.online_kinds` into ``tmp/<kind>``; return the statistics by kind (decided by the inputs) and the front end's ms per frame
    (this machine's: the caller keeps them out of the outputs)."""
    rows = contracts.read_manifest(cfg.data.interim_dir, SPLIT)
    imgsz = int(cfg.train.imgsz)
    kinds = online_kinds(cfg)
    fe = make_frontend(cfg, "online", kinds=kinds, long_mode=mode)
    ious: dict[str, list[float]] = {k: [] for k in kinds}
    ms: list[float] = []
    fails = {"short": 0, "long": 0}
    packed = 0
    for seq, seq_rows in tqdm(contracts.by_sequence(rows).items(), desc=f"online masks ({mode})", unit="seq",
                              disable=None):
        fe.reset(stream_id(SPLIT, seq))
        for r in seq_rows:
            img = cv2.imread(str(contracts.resolve(r.image)), cv2.IMREAD_COLOR)
            if img is None or img.shape[:2] != (r.height, r.width):
                raise DataError(f"{r.image}: unreadable, or not {r.width}x{r.height} as "
                                f"{contracts.manifest_path(cfg.data.interim_dir, SPLIT)} says; "
                                f"{contracts.INGEST_HINT}")
            res = fe.push(img, r.frame)
            ms.append(float(res.timings["total_ms"]))
            fails["short"] += int(not res.short.ok and res.short.reason not in NOT_A_FAILURE)
            fails["long"] += int(not res.long.ok and res.long.reason not in NOT_A_FAILURE)
            if not r.sampled:  # replayed for the front end's history; only the sampled frames are scored
                continue
            packed += 1
            stem = contracts.packed_stem(seq, r.frame)
            label = contracts.labels_path(cfg.data.interim_dir, SPLIT, seq, r.frame)
            for kind in kinds:
                mask = res.masks[kind]
                offline = contracts.read_mask(contracts.mask_path(cfg.masks.out_dir, kind, SPLIT, seq, r.frame),
                                              r.height, r.width)
                union = int(np.count_nonzero((mask > 0) | (offline > 0)))
                if union:
                    ious[kind].append(float(np.count_nonzero((mask > 0) & (offline > 0))) / union)
                out = tmp / kind
                atomic_imwrite(contracts.packed_image(out, SPLIT, stem), contracts.pack_arrays(img, mask, imgsz),
                               PNG_PARAMS)
                dst = contracts.packed_label(out, SPLIT, stem)
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(label, dst)
    a = np.asarray(ms)
    common = {"mode": mode, "frames": packed, "frames_replayed": int(a.size),
              "short_failures": fails["short"], "long_failures": fails["long"]}
    timing = {"mean": round(float(a.mean()), 3), "median": round(float(np.median(a)), 3)}
    return {k: {**common, "kind": k, "mask_iou": round(float(np.mean(ious[k])), 4) if ious[k] else None}
            for k in kinds}, timing


def run(cfg: DictConfig, mode: str | None = None) -> dict[str, Any]:
    """Write the online-mask val sets of ``mode`` (default: every mode of ``evaluate.online_modes``), one per mask
    kind; returns the statistics by folder (``<mode>/<kind>``)."""
    from pipeline.motion.frontend import LONG_MODES

    modes = [mode] if mode else [str(m) for m in cfg.evaluate.online_modes]
    for m in modes:
        if m not in LONG_MODES:
            raise ConfigError(f"--mode {m!r}: expected one of {LONG_MODES}")
    root = contracts.online_root(cfg.data.packed_dir)
    root.mkdir(parents=True, exist_ok=True)
    out: dict[str, Any] = {}
    any_kind = bool(online_kinds(cfg))
    if not any_kind:
        log.info("evaluate.online_variants reads no mask kind: the online val sets are empty")
    for m in modes:
        tmp = Path(tempfile.mkdtemp(prefix=f".{m}.", dir=root))
        try:
            stats, timing = replay(cfg, m, tmp) if any_kind else ({}, {})
            for kind, st in stats.items():
                contracts.write_dataset_yaml(tmp / kind, [SPLIT])
                atomic_write_json(contracts.online_stats_path(tmp / kind), st)
            contracts.update_timing(cfg.train.timing_dir, f"online_masks_{m}", "online_masks",
                                    {"mode": m, "frontend_ms": timing, "hardware": cpu_string()})
            final = root / m
            if final.exists():
                shutil.rmtree(final)
            os.replace(tmp, final)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        for kind, st in stats.items():
            out[f"{m}/{kind}"] = {**st, "frontend_ms": timing}
            log.info("%s: %d val frames, mask IoU with the offline masks %s, front end %.1f ms/frame",
                     contracts.online_packed(cfg.data.packed_dir, m, kind), st["frames"], st["mask_iou"],
                     timing["mean"])
    return out


def _add_args(parser: Any) -> None:
    parser.add_argument("--mode", default=None, help="long-interval mode (default: every evaluate.online_modes)")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pipeline.online_masks [key=value ...]``."""
    return run_stage("pipeline.online_masks", __doc__.split("\n\n")[0], run, argv, extra=_add_args)


if __name__ == "__main__":
    raise SystemExit(main())
