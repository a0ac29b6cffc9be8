"""Stage ``pack@<kind>``: frame + motion mask -> one 4-channel PNG (B, G, R, M) per frame, YOLO labels, dataset yaml.

    python -m pipeline.pack --kind dual [key=value ...]

Inputs (docs/contracts.md, :mod:`pipeline.contracts`): ``<data.interim_dir>/<split>/manifest.csv`` and ``labels/<seq>/<frame:07d>.txt`` from
ingest, ``<masks.out_dir>/<kind>/<split>/<seq>/<frame:07d>.png`` from masks (the oracle:
``<evaluate.oracle_masks_dir>/oracle/...`` from oracle_masks, :func:`pipeline.contracts.mask_root`). Output
``<data.packed_dir>/<kind>/``:
``images/<split>/<seq>_<frame:07d>.png``, ``labels/<split>/<seq>_<frame:07d>.txt`` and ``dataset.yaml`` with
``channels: 4`` and ``pad_fill: [114, 114, 114, 0]``. The RGB baseline reads the same PNGs with ``channels: 3``
(OpenCV drops the 4th channel), so there is one packed copy per mask kind, not per variant.

Resizing: the long side becomes ``train.imgsz`` (disk stays bounded, and ultralytics then loads the file without
resizing it again). Downscaling uses ``INTER_AREA`` for all four channels: for the mask this keeps a small mover as
a fractional blob (e.g. a 2-pixel target at VisDrone's 2.1x reduction) where nearest-neighbour would drop or keep it
by aliasing luck; the mask is then no longer strictly binary at blob edges, which matches what the MGA sees anyway
(it resizes M bilinearly to each feature map). Upscaling uses ``INTER_LINEAR``, what ultralytics' loader would do.

Idempotent and resumable: every file is written atomically; a state file outside the DVC output
(``<data.packed_dir>/.pack-state/<kind>.json``) records the pack parameters and each output's source signature (size and
mtime of frame, mask and label), so an unchanged file is skipped and a killed run continues where it stopped. The
state lives outside ``<data.packed_dir>/<kind>/`` so that the output's content (and DVC hash) depends only on the data.
Stale outputs (frames no longer in a manifest, or no longer sampled) are pruned. Only the manifest's sampled frames
(``sampled=1``: every ``data.sample_every``-th frame, chosen by ingest) are packed.
"""
from __future__ import annotations

import json
import logging
import shutil
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import cv2
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from pipeline import contracts
from pipeline.config import ConfigError, DataError, run_stage
from pipeline.contracts import INGEST_HINT, mask_kinds, pack_arrays, read_mask, resolve
from pipeline.io import atomic_imwrite, atomic_write_bytes, atomic_write_json, clean_stale_tmp

log = logging.getLogger("pipeline.pack")

STATE_DIRNAME = ".pack-state"
PACK_VERSION = 1  # bump when the packing itself changes, so every file is rewritten
PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 3]  # level 3: fast; PNG is lossless at any level
CHECKPOINT_EVERY = 256  # files between state-file updates (bounds the work a kill can lose)


@dataclass(frozen=True)
class Item:
    """One frame to pack: its sources and its output stem."""

    split: str
    sequence: str
    frame: int
    image: Path
    label: Path
    mask: Path
    width: int
    height: int

    @property
    def stem(self) -> str:
        return contracts.packed_stem(self.sequence, self.frame)


def _signature(*paths: Path) -> list[list[int]]:
    """(size, mtime_ns) of each source: changes when a source is rewritten, without reading it."""
    out = []
    for p in paths:
        st = p.stat()
        out.append([st.st_size, st.st_mtime_ns])
    return out


def items_of(cfg: DictConfig, split: str, kind: str, root: Path = Path(".")) -> list[Item]:
    """The sampled frames of ``split`` (``data.sample_every``, marked by ingest) with their label and ``kind`` mask
    paths (the manifest parsed by contracts): the frames that are trained on and scored."""
    interim, masks = resolve(cfg.data.interim_dir, root), resolve(contracts.mask_root(cfg, kind), root)
    return [Item(split, r.sequence, r.frame, resolve(r.image, root),
                 contracts.labels_path(interim, split, r.sequence, r.frame),
                 contracts.mask_path(masks, kind, split, r.sequence, r.frame), r.width, r.height)
            for r in contracts.sampled_rows(contracts.read_manifest(interim, split))]


def _pack_one(item: Item, out: Path, imgsz: int) -> None:
    """Write the packed PNG and the label copy of one frame (both atomically)."""
    if not item.image.is_file():
        raise DataError(f"{item.image}: frame listed in the manifest is missing; {INGEST_HINT}")
    if not item.label.is_file():
        raise DataError(f"{item.label}: label file missing for {item.sequence} frame {item.frame}; {INGEST_HINT}")
    mask = read_mask(item.mask, item.height, item.width)
    frame = cv2.imread(str(item.image), cv2.IMREAD_COLOR)
    if frame is None:
        raise DataError(f"{item.image}: unreadable or corrupt frame; {INGEST_HINT}")
    if frame.shape[:2] != mask.shape:
        raise DataError(
            f"{item.image}: frame is {frame.shape[1]}x{frame.shape[0]}, manifest says {item.width}x{item.height}; "
            f"{INGEST_HINT}"
        )
    atomic_imwrite(contracts.packed_image(out, item.split, item.stem), pack_arrays(frame, mask, imgsz), PNG_PARAMS)
    atomic_write_bytes(contracts.packed_label(out, item.split, item.stem), item.label.read_bytes())


def _prune(out: Path, keep: set[Path]) -> int:
    """Remove files under ``images/`` and ``labels/`` that are not in ``keep`` (stale frames, old splits, caches)."""
    n = 0
    for sub in ("images", "labels"):
        base = out / sub
        if not base.exists():
            continue
        for p in sorted(base.rglob("*"), reverse=True):
            if p.is_file() and p not in keep:
                p.unlink()
                n += 1
            elif p.is_dir() and not any(p.iterdir()):
                p.rmdir()
    for p in out.iterdir():  # anything else at the top (e.g. an ultralytics *.cache) is not ours
        if p.name not in ("images", "labels", "dataset.yaml"):
            shutil.rmtree(p) if p.is_dir() else p.unlink()
            n += 1
    return n


def pack(cfg: DictConfig, kind: str, out_root: str | Path | None = None, root: str | Path = ".") -> Path:
    """Pack every split of ``cfg.data.splits`` for mask ``kind``; returns the output folder ``<out_root>/<kind>``.

    Args:
        cfg: the params (reads data.interim_dir, data.splits, data.n_jobs, masks.out_dir, train.imgsz).
        kind: a mask kind of ``masks.kinds`` (the registry of :mod:`pipeline.motion.kinds`).
        out_root: parent of the per-kind output folders (default ``data.packed_dir``).
        root: what relative paths in params and manifests are relative to (the repository root).
    """
    if kind not in contracts.pack_kinds(cfg):
        raise ConfigError(f"--kind {kind!r}: expected one of masks.kinds {list(mask_kinds(cfg))} or "
                          f"{contracts.ORACLE_KIND!r}")
    root = Path(root)
    out_root = resolve(cfg.data.packed_dir if out_root is None else out_root, root)
    out = out_root / kind
    imgsz = int(cfg.train.imgsz)
    n_jobs = max(1, int(OmegaConf.select(cfg, "data.n_jobs", default=1) or 1))
    splits = list(cfg.data.splits)
    if "train" not in splits or "val" not in splits:
        raise ConfigError(f"data.splits {splits}: packing needs a train and a val split")
    params = {"version": PACK_VERSION, "kind": kind, "imgsz": imgsz, "png": PNG_PARAMS}

    out.mkdir(parents=True, exist_ok=True)
    n_tmp = clean_stale_tmp(out)
    if n_tmp:
        log.info("removed %d temporary files of a killed run under %s", n_tmp, out)
    state_file = out_root / STATE_DIRNAME / f"{kind}.json"
    old: dict[str, Any] = {}
    if state_file.is_file():
        try:
            old = json.loads(state_file.read_text())
        except ValueError:
            log.warning("%s: unreadable pack state, repacking everything", state_file)
    done: dict[str, Any] = old.get("files", {}) if old.get("params") == params else {}
    if old and not done:
        log.info("pack parameters changed (%s -> %s): repacking every frame", old.get("params"), params)
    # The yaml is written last: while it is missing the folder is visibly incomplete.
    contracts.packed_yaml(out).unlink(missing_ok=True)

    items = [it for split in splits for it in items_of(cfg, split, kind, root)]
    if not items:
        raise DataError(f"no frames in the manifests of {splits} under {cfg.data.interim_dir}; {INGEST_HINT}")
    state: dict[str, Any] = {"params": params, "files": {}}
    todo = []
    for it in items:
        key = f"{it.split}/{it.stem}"
        try:
            sig = _signature(it.image, it.mask, it.label)
        except FileNotFoundError:
            sig = None  # _pack_one raises the precise error
        outs = (contracts.packed_image(out, it.split, it.stem), contracts.packed_label(out, it.split, it.stem))
        if sig is not None and done.get(key) == sig and all(p.is_file() for p in outs):
            state["files"][key] = sig
        else:
            todo.append((it, key, sig))
    log.info("pack@%s: %d frames, %d up to date, %d to write (imgsz %d, %d threads)", kind, len(items),
             len(items) - len(todo), len(todo), imgsz, n_jobs)

    def work(job: tuple[Item, str, Any]) -> tuple[str, Any]:
        it, key, _ = job
        _pack_one(it, out, imgsz)
        return key, _signature(it.image, it.mask, it.label)

    # Threads: OpenCV's decode/resize/encode release the GIL, so they overlap without process start-up costs.
    pool = ThreadPoolExecutor(max_workers=n_jobs)
    try:
        with tqdm(total=len(todo), desc=f"pack@{kind}", unit="frame") as bar:
            for i, (key, sig) in enumerate(pool.map(work, todo), start=1):
                state["files"][key] = sig
                bar.update()
                if i % CHECKPOINT_EVERY == 0:
                    atomic_write_json(state_file, state)
    finally:
        # On the first bad file: drop the queued frames at once, and keep what was written for the next run.
        pool.shutdown(wait=True, cancel_futures=True)
        atomic_write_json(state_file, state)

    keep = {f(out, it.split, it.stem) for it in items for f in (contracts.packed_image, contracts.packed_label)}
    n_pruned = _prune(out, keep)
    if n_pruned:
        log.info("pruned %d stale files under %s", n_pruned, out)
    log.info("pack@%s: wrote %s", kind, contracts.write_dataset_yaml(out, splits))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m pipeline.pack --kind <a kind of masks.kinds> [key=value ...]``."""

    def extra(parser: Any) -> None:
        parser.add_argument("--kind", required=True, help="which motion mask to pack (a kind of masks.kinds)")

    return run_stage(
        "pipeline.pack",
        "Frames + motion masks -> 4-channel PNGs (B,G,R,M), YOLO labels and dataset.yaml in <data.packed_dir>/<kind>/. "
        "Reads data.interim_dir, data.splits, data.n_jobs, masks.out_dir (evaluate.oracle_masks_dir), train.imgsz.",
        lambda cfg, kind: pack(cfg, kind),
        argv,
        extra,
    )


if __name__ == "__main__":
    raise SystemExit(main())
