"""Synthetic drone video in the VisDrone2019-VID layout, with ground-truth homographies (the ``synth`` stage).

The generator is :mod:`pipeline.scene`. Each frame is a perspective view of a large planar ground texture (fields, roads with lane markings, sidewalks,
buildings, a parking lot, tree canopies, multi-scale noise) through a per-frame ground->image homography: smooth
drift, slow yaw, slight zoom and perspective tilt, plus a few pixels of high-frequency jitter. Moving targets of
the ten VisDrone classes are drawn into the ground plane before the warp, so they undergo the camera motion too;
static look-alikes ("clutter", drawn from the same appearance distribution, never labelled) make appearance alone
ambiguous, so that motion is what tells targets apart. Canopies occlude targets for a few frames; a parking lot of
static cars is annotated as an ignored region (category 0) and a few moving non-class objects as category 11.

    python -m pipeline.synth                        # the configured dataset (params.yaml, synth.*)
    python -m pipeline.synth synth.seed=3 synth.frames=10

Output: ``<synth.out_dir>/VisDrone2019-VID-{train,val}/{sequences,annotations,homographies,truth}``, every path from
:mod:`pipeline.contracts` (the prose is docs/contracts.md).
With ``data.source`` other than ``synthetic`` only ``<synth.out_dir>/SKIPPED.txt`` is written.
In-memory use (tests, benchmarks): :func:`synthesize_sequence`.
"""
from __future__ import annotations

import json
import logging
import os
import shutil
from pathlib import Path
from typing import Sequence

import cv2
from omegaconf import DictConfig, OmegaConf

from pipeline import contracts
from pipeline.config import DataError, run_stage
from pipeline.io import atomic_write_text
from pipeline.scene import SynthParams, SyntheticSequence, sequence_name, sequence_seed, synthesize_sequence

log = logging.getLogger("pipeline.synth")

SKIPPED_FILE = "SKIPPED.txt"
_TMP_PREFIX = ".tmp-"


def write_sequence(seq: SyntheticSequence, raw_dir: str | Path, split: str, jpeg_quality: int = 90) -> None:
    """Write ``seq`` as split ``split`` of the raw layout under ``raw_dir``: frames, annotations, truth and
    homographies at the :mod:`pipeline.contracts` paths. Not atomic by itself: the stage writes into a temporary raw
    folder whose split folder is renamed into place when complete."""
    def write(path: Path, data: bytes) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)

    for t, img in zip(seq.frame_numbers, seq.frames):
        if seq.jpeg is not None:
            data = seq.jpeg[t - 1]
        else:
            ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
            if not ok:
                raise OSError(f"{contracts.raw_frame_path(raw_dir, split, seq.name, t)}: OpenCV could not encode it")
            data = buf.tobytes()
        write(contracts.raw_frame_path(raw_dir, split, seq.name, t), data)
    write(contracts.annotations_path(raw_dir, split, seq.name), seq.annotation_text().encode())
    write(contracts.truth_path(raw_dir, split, seq.name), (json.dumps(seq.truth_json(), indent=1) + "\n").encode())
    hj = seq.homography_json()
    # one pair per line: readable, and json's float repr round-trips float64 exactly
    lines = ",\n".join("    " + json.dumps(pr) for pr in hj["pairs"])
    text = (f'{{\n  "sequence": {json.dumps(hj["sequence"])},\n  "convention": {json.dumps(hj["convention"])},\n'
            f'  "pairs": [\n{lines}\n  ]\n}}\n')
    write(contracts.homographies_path(raw_dir, split, seq.name), text.encode())


def _clear_previous(out_dir: Path) -> None:
    """Remove what an earlier run of this stage wrote; refuse to delete a split folder that looks like real data."""
    if out_dir.exists() and not out_dir.is_dir():
        raise DataError(f"{out_dir}: synth.out_dir exists and is not a folder")
    if not out_dir.is_dir():
        return
    for entry in sorted(out_dir.iterdir()):
        if entry.name == SKIPPED_FILE or entry.name.startswith(_TMP_PREFIX):
            shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
        elif entry.name.startswith(contracts.split_dirname("")) and entry.is_dir():
            if not (entry / "homographies").is_dir() and any(entry.iterdir()):
                raise DataError(
                    f"{entry}: has no homographies/ folder, so it is not synthetic output; refusing to delete it. "
                    "Point synth.out_dir elsewhere or move the real data to data.raw_dir."
                )
            shutil.rmtree(entry)


def run(cfg: DictConfig) -> Path:
    """The ``synth`` stage: write the synthetic train/val splits (or only SKIPPED.txt for real data)."""
    out_dir = Path(cfg.synth.out_dir)
    _clear_previous(out_dir)
    source = OmegaConf.select(cfg, "data.source", default="synthetic")
    if source != "synthetic":
        atomic_write_text(
            out_dir / SKIPPED_FILE,
            f"synth skipped: data.source is {source!r}, so the pipeline reads real data from "
            f"{OmegaConf.select(cfg, 'data.raw_dir', default='data.raw_dir')!r}; nothing was generated.\n",
        )
        log.info("data.source=%s: wrote only %s", source, out_dir / SKIPPED_FILE)
        return out_dir
    from tqdm import tqdm  # local: only the stage shows a progress bar

    p = SynthParams.from_mapping(cfg.synth)
    seed = int(cfg.synth.seed)
    counts = {"train": int(cfg.synth.train_sequences), "val": int(cfg.synth.val_sequences)}
    out_dir.mkdir(parents=True, exist_ok=True)
    n_rows = n_frames = 0
    with tqdm(total=sum(counts.values()) * p.frames, desc="synth", unit="frame") as bar:
        for split, n in counts.items():
            final = out_dir / contracts.split_dirname(split)
            tmp = out_dir / f"{_TMP_PREFIX}{split}-{os.getpid()}"  # a raw folder of its own, this split only
            try:
                for sub in ("sequences", "annotations", "homographies", "truth"):  # even for 0 sequences
                    (tmp / contracts.split_dirname(split) / sub).mkdir(parents=True, exist_ok=True)
                for i in range(n):
                    seq = synthesize_sequence(p, sequence_seed(seed, split, i), name=sequence_name(split, i),
                                              progress=bar.update)
                    write_sequence(seq, tmp, split, p.jpeg_quality)
                    n_rows += len(seq.rows)
                    n_frames += len(seq.frames)
                os.replace(tmp / contracts.split_dirname(split), final)  # the split appears complete or not at all
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
    log.info("wrote %d sequences, %d frames, %d annotation rows (%dx%d, seed %d) under %s",
             sum(counts.values()), n_frames, n_rows, p.width, p.height, seed, out_dir)
    return out_dir


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point (``python -m pipeline.synth --help``)."""
    return run_stage("pipeline.synth", __doc__ or "", run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
