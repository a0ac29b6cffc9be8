"""Stage `ingest`: VisDrone2019-VID folders (or the official zip files) -> frame manifest + YOLO labels.

    python -m pipeline.ingest [--skip-bad] [key=value ...]      # reads params.yaml: data.*

Input (``data.raw_dir``): ``VisDrone2019-VID-<split>/{sequences/<seq>/NNNNNNN.jpg, annotations/<seq>.txt}``
for every split in ``data.splits``, or ``VisDrone2019-VID-<split>.zip`` in raw_dir, which is first extracted
there (safely: absolute paths, ``..`` components and symlinks that leave the target are refused; extracted to a
temporary folder and renamed into place; skipped when the folder already exists).

Output (``data.interim_dir``, built in a temporary folder beside it and renamed into place at the end, so a
failed run never leaves partial output and the previous output is replaced as a whole):

- ``<split>/manifest.csv``: ``sequence,frame,image,width,height,sampled``, sorted by (sequence, frame). ``frame``
  is the integer in the file name (gaps are kept), ``image`` a POSIX path relative to the working directory (the
  repository root), absolute when the frame lies outside it. ``sampled`` (1/0) marks every
  ``data.sample_every[<split>]``-th frame of each sequence, from a phase drawn per sequence from (seed, split,
  sequence) (:func:`pipeline.contracts.sample_phase`): the frames that get masks and are packed, trained on and
  scored. Every frame is listed, sampled or not: the masks' t-1 / t-5 references and the stages that run over
  consecutive frames (track, online_masks, latency) read them.
- ``<split>/labels/<seq>/<frame:07d>.txt``: YOLO rows ``cls xc yc w h`` (normalised, 6 decimals), one file
  per manifest frame, empty when no box is kept.
- ``<split>/ignored.json``: ``{seq: {str(frame): [[left, top, width, height], ...]}}``: the ignored regions
  (category 0) clipped to the image, in pixels, for evaluation. Every sequence has a key.
- ``<split>/others.json``: the category-11 ("others") boxes in the same layout, clipped: not labels, but the
  VisDrone-MOT toolkit's ignored regions besides category 0 (the track stage drops what lies in them).
- ``<split>/tracks.csv``: every kept box with its target id (``pipeline.contracts.TRACK_COLUMNS``), per frame
  in label-row order: the ground-truth tracks for tracking evaluation and for the motion state of each box.
- ``summary.json``: ``{"names": [...], "drop_order": [...], "splits": {split: SUMMARY}}`` where SUMMARY has
  ``sequences``, ``frames``, ``frames_sampled``, ``frames_without_boxes``, ``rows`` (non-blank annotation lines of
  the ingested sequences), ``kept`` ({class name: n}), ``kept_total``, ``clipped`` (kept boxes changed by clipping),
  ``dropped`` ({reason: n}, reasons in ``drop_order``), ``ignored_regions`` (regions written to ignored.json),
  ``bad_items_total`` and ``bad_items`` (``[{"kind", "file", "line", "message"}]``, at most
  :data:`MAX_BAD_ITEMS_LISTED` listed). Every row is counted exactly once:
  ``rows == kept_total + sum(dropped.values())``.

Annotation format and drop rules: :mod:`pipeline.visdrone`; zip safety: :mod:`pipeline.archive`.

Bad input (missing annotation file, annotation file without a sequence folder, sequence folder without frames,
frame file not named by an integer, unreadable/corrupt/truncated frame, bad row, row for a frame with no image)
raises :class:`~pipeline.config.DataError` naming the file (and line); with ``--skip-bad``/``data.skip_bad=true``
it is recorded in summary.json and skipped (a bad frame is left out of the manifest, a bad sequence or file as a
whole).
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import os
import shutil
import tempfile
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from tqdm import tqdm

from pipeline import contracts
from pipeline.archive import safe_extract
from pipeline.config import ConfigError, DataError, run_stage
from pipeline.contracts import CLASS_NAMES, FrameRow, TrackBox, split_dirname
from pipeline.visdrone import (
    DROP_ORDER,
    MAX_BAD_ITEMS_LISTED,
    SKIP_HINT,
    AnnotationRow,
    BadItem,
    convert_rows,
    others_regions,
    format_yolo,
    parse_annotation_text,
)

log = logging.getLogger("pipeline.ingest")

SOURCE_HINT = (
    "VisDrone2019-VID comes from https://github.com/VisDrone/VisDrone-Dataset (Task 2: object detection in videos; "
    "put VisDrone2019-VID-train.zip / VisDrone2019-VID-val.zip or their extracted folders into data.raw_dir). "
    "The default synthetic data is made by `dvc repro synth` (or `python -m pipeline.synth`)."
)
JPEG_SUFFIXES = (".jpg", ".jpeg")
CLI_DESCRIPTION = (
    "VisDrone2019-VID folders (or the official zips) in data.raw_dir -> data.interim_dir: per-split manifest.csv, "
    "YOLO labels (categories 1..10 -> classes 0..9), ignored.json (category 0 regions) and summary.json.\n"
    "Reads seed, data.raw_dir, data.interim_dir, data.splits, data.skip_bad, data.n_jobs (frame-check threads), "
    "data.sample_every (every k-th frame of a split is sampled: masked, packed, trained on, scored).\n"
    "Drops, in this order: bad_row, bad_frame (only with --skip-bad), category 0, category 11, score 0, "
    "empty after clipping. Bad input fails with a message naming file:line unless --skip-bad."
)



# ----------------------------------------------------------------------------------------------- frames


def jpeg_size(data: bytes) -> tuple[int, int] | None:
    """``(width, height)`` from a JPEG's SOF header, or ``None`` if none is found before the scan data."""
    i, n = 2, len(data)
    while i + 4 <= n:
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if marker in (0x01, *range(0xD0, 0xD8)):  # standalone markers
            i += 2
            continue
        seg_len = int.from_bytes(data[i + 2 : i + 4], "big")
        if marker in (0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF):
            if i + 9 > n:
                return None
            h = int.from_bytes(data[i + 5 : i + 7], "big")
            w = int.from_bytes(data[i + 7 : i + 9], "big")
            return (w, h) if w > 0 and h > 0 else None
        if marker == 0xDA or seg_len < 2:  # start of scan before any SOF
            return None
        i += 2 + seg_len
    return None


def probe_frame(path: str | Path) -> tuple[int, int]:
    """Check that ``path`` is a complete, decodable JPEG; returns ``(width, height)``, else :class:`DataError`.

    Checks the SOI/EOI markers (a truncated file has no end marker), reads the size from the header and decodes
    at 1/8 scale with OpenCV (fast) to make sure the data decodes to an image of that size.
    """
    import cv2

    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DataError(f"{path}: cannot read the frame ({exc}). {SKIP_HINT}") from exc
    if len(data) < 4 or data[:2] != b"\xff\xd8":
        raise DataError(f"{path}: not a JPEG file (no start-of-image marker, {len(data)} bytes). {SKIP_HINT}")
    if not data.rstrip(b"\x00\r\n ").endswith(b"\xff\xd9"):
        raise DataError(f"{path}: truncated JPEG (no end-of-image marker, {len(data)} bytes). {SKIP_HINT}")
    size = jpeg_size(data)
    if size is None:
        raise DataError(f"{path}: corrupt JPEG (no frame header with the image size). {SKIP_HINT}")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_REDUCED_GRAYSCALE_8)
    w, h = size
    if img is None or img.shape[:2] != (math.ceil(h / 8), math.ceil(w / 8)):
        raise DataError(f"{path}: corrupt JPEG (OpenCV cannot decode it as a {w}x{h} image). {SKIP_HINT}")
    return w, h


def _probe_or_error(path: Path) -> tuple[int, int] | str:
    try:
        return probe_frame(path)
    except DataError as exc:
        return str(exc)


def relative_posix(path: Path) -> str:
    """``path`` as POSIX relative to the working directory, or absolute when it lies outside it."""
    absolute = Path(os.path.abspath(path))
    try:
        return absolute.relative_to(Path(os.path.abspath(os.getcwd()))).as_posix()
    except ValueError:
        return absolute.as_posix()


# ------------------------------------------------------------------------------------------ raw data / zips


def extract_split_zip(zpath: Path, raw_dir: Path, split: str) -> Path:
    """Extract ``VisDrone2019-VID-<split>.zip`` into ``raw_dir`` (temp folder, then rename); returns the folder.

    The zip may hold ``VisDrone2019-VID-<split>/{sequences,annotations}`` or ``{sequences,annotations}`` at its top.
    """
    target = raw_dir / split_dirname(split)
    tmp = Path(tempfile.mkdtemp(dir=raw_dir, prefix=f".{split_dirname(split)}.extract-"))
    try:
        log.info("extracting %s into %s", zpath, raw_dir)
        safe_extract(zpath, tmp)
        if (tmp / split_dirname(split) / "sequences").is_dir():
            (tmp / split_dirname(split)).rename(target)
        elif (tmp / "sequences").is_dir():
            tmp.rename(target)
        else:
            raise DataError(f"{zpath}: no {split_dirname(split)}/sequences/ (or sequences/) folder in the zip; is it "
                            f"the official VisDrone2019-VID {split} zip? {SOURCE_HINT}")
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return target


def locate_splits(raw_dir: str | Path, splits: Sequence[str]) -> dict[str, Path]:
    """Find (extracting official zips when needed) the folder of every split; :class:`DataError` if missing."""
    raw_dir = Path(raw_dir)
    found: dict[str, Path] = {}
    missing: list[str] = []
    for split in splits:
        folder = raw_dir / split_dirname(split)
        zpath = raw_dir / f"{split_dirname(split)}.zip"
        if not folder.is_dir() and zpath.is_file():
            folder = extract_split_zip(zpath, raw_dir, split)
        if folder.is_dir():
            found[split] = folder
        else:
            missing += [f"{folder}/ (with sequences/ and annotations/)", f"{zpath}"]
    if missing:
        raise DataError(
            f"no VisDrone2019-VID data for split(s) {[s for s in splits if s not in found]} in data.raw_dir={raw_dir}; "
            f"looked for: {', '.join(missing)}. {SOURCE_HINT}"
        )
    for split, folder in found.items():
        for sub in ("sequences", "annotations"):
            if not (folder / sub).is_dir():
                raise DataError(f"{folder}: no {sub}/ folder; a VisDrone2019-VID split holds sequences/<seq>/*.jpg and "
                                f"annotations/<seq>.txt. {SOURCE_HINT}")
    return found


# ----------------------------------------------------------------------------------------------- the stage


@dataclass
class SplitResult:
    """What one split produced: manifest rows, label texts, ignored regions and the summary counts."""

    manifest: list[FrameRow] = field(default_factory=list)
    labels: dict[tuple[str, int], str] = field(default_factory=dict)
    tracks: list[TrackBox] = field(default_factory=list)
    ignored: dict[str, dict[str, list[list[int]]]] = field(default_factory=dict)
    others: dict[str, dict[str, list[list[int]]]] = field(default_factory=dict)
    counts: Counter = field(default_factory=Counter)
    bad: list[BadItem] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        c = self.counts
        kept = {name: c[name] for name in CLASS_NAMES}
        return {
            "sequences": c["sequences"],
            "frames": c["frames"],
            "frames_sampled": c["frames_sampled"],
            "frames_without_boxes": c["frames_without_boxes"],
            "rows": c["rows"],
            "kept": kept,
            "kept_total": sum(kept.values()),
            "clipped": c["clipped"],
            "dropped": {reason: c[reason] for reason in DROP_ORDER},
            "ignored_regions": c["ignored_regions"],
            "bad_items_total": len(self.bad),
            "bad_items": [b.as_dict() for b in self.bad[:MAX_BAD_ITEMS_LISTED]],
        }


class _Recorder:
    """Raise a bad item as DataError (strict) or record it (skip_bad)."""

    def __init__(self, skip_bad: bool, bad: list[BadItem]):
        self.skip_bad, self.bad = skip_bad, bad

    def __call__(self, kind: str, file: str | Path, line: int, message: str) -> None:
        if not self.skip_bad:
            raise DataError(message)
        log.warning("skipping: %s", message)
        self.bad.append(BadItem(kind, str(file), line, message))


def _frame_files(seq_dir: Path, record: _Recorder) -> dict[int, Path]:
    """The frames of a sequence folder by frame number (from the file name); bad names are recorded."""
    frames: dict[int, Path] = {}
    for p in sorted(seq_dir.iterdir()):
        if not p.is_file() or p.suffix.lower() not in JPEG_SUFFIXES:
            continue
        if not p.stem.isdigit():
            record("bad_frame_name", p, 0, f"{p}: frame file name is not a frame number (expected NNNNNNN.jpg). {SKIP_HINT}")
            continue
        n = int(p.stem)
        if n in frames:
            record("duplicate_frame", p, 0, f"{p}: frame {n} also exists as {frames[n].name}. {SKIP_HINT}")
            continue
        frames[n] = p
    return frames


def ingest_split(split_dir: Path, skip_bad: bool = False, n_jobs: int = 1, sample_every: int = 1,
                 seed: int = 0, split: str = "") -> SplitResult:
    """Ingest one VisDrone2019-VID split folder into memory (nothing is written); every ``sample_every``-th frame of
    each sequence is marked sampled (phase from ``seed``, ``split`` and the sequence name)."""
    from joblib import Parallel, delayed

    res = SplitResult()
    record = _Recorder(skip_bad, res.bad)
    seq_root, ann_root = split_dir / "sequences", split_dir / "annotations"
    seq_dirs = sorted(p for p in seq_root.iterdir() if p.is_dir())
    ann_files = {p.stem: p for p in ann_root.iterdir() if p.is_file() and p.suffix == ".txt"}
    seq_names = {p.name for p in seq_dirs}
    for stem in sorted(set(ann_files) - seq_names):
        record("annotation_without_sequence", ann_files[stem], 0,
               f"{ann_files[stem]}: annotation file without a sequence folder {seq_root / stem}/. {SKIP_HINT}")

    # sequences that have an annotation file and frames
    todo: list[tuple[str, Path, dict[int, Path]]] = []
    for seq_dir in seq_dirs:
        ann = ann_root / f"{seq_dir.name}.txt"
        if seq_dir.name not in ann_files:
            record("missing_annotation", ann, 0, f"{ann}: missing annotation file for sequence {seq_dir}/. {SKIP_HINT}")
            continue
        frames = _frame_files(seq_dir, record)
        if not frames:
            record("empty_sequence", seq_dir, 0, f"{seq_dir}/: sequence folder without NNNNNNN.jpg frames. {SKIP_HINT}")
            continue
        todo.append((seq_dir.name, ann, frames))

    # probe every frame (threads: the JPEG decode releases the GIL), in order so the first error is deterministic
    jobs = [(seq, n, p) for seq, _, frames in todo for n, p in sorted(frames.items())]
    sizes: dict[tuple[str, int], tuple[int, int]] = {}
    bad_frames: set[tuple[str, int]] = set()
    results = Parallel(n_jobs=n_jobs, prefer="threads", return_as="generator", batch_size=16)(
        delayed(_probe_or_error)(p) for _, _, p in jobs
    )
    for (seq, n, p), r in tqdm(zip(jobs, results), total=len(jobs), desc=f"frames {split_dir.name}", unit="frame",
                               leave=False, disable=None):
        if isinstance(r, str):
            record("bad_frame", p, 0, r)
            bad_frames.add((seq, n))
        else:
            sizes[(seq, n)] = r

    for seq, ann, frames in tqdm(todo, desc=f"sequences {split_dir.name}", unit="seq", leave=False, disable=None):
        try:
            text = ann.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            record("unreadable_annotation", ann, 0, f"{ann}: cannot read the annotation file ({exc}). {SKIP_HINT}")
            continue
        parse_bad: list[BadItem] | None = [] if skip_bad else None
        rows, n_rows = parse_annotation_text(text, ann, parse_bad)
        for b in parse_bad or ():
            record(b.kind, b.file, b.line, b.message)
        res.counts["rows"] += n_rows
        res.counts["bad_row"] += n_rows - len(rows)
        by_frame: dict[int, list[AnnotationRow]] = defaultdict(list)
        for r in rows:
            if r.frame not in frames:
                record("frame_without_image", ann, r.line,
                       f"{ann}:{r.line}: annotation row for frame {r.frame}, but there is no image "
                       f"{ann.parent.parent / 'sequences' / seq / f'{r.frame:07d}.jpg'}. {SKIP_HINT}")
                res.counts["bad_row"] += 1
            elif (seq, r.frame) in bad_frames:
                res.counts["bad_frame"] += 1
            else:
                by_frame[r.frame].append(r)
        res.counts["sequences"] += 1
        seq_ignored: dict[str, list[list[int]]] = {}
        seq_others: dict[str, list[list[int]]] = {}
        phase = contracts.sample_phase(seed, split, seq, sample_every)
        for n in sorted(frames):
            if (seq, n) not in sizes:
                continue
            w, h = sizes[(seq, n)]
            lab = convert_rows(by_frame.get(n, ()), w, h)
            res.counts.update(lab.counts)
            res.counts["frames"] += 1
            res.counts["frames_without_boxes"] += not lab.boxes
            if lab.ignored:
                seq_ignored[str(n)] = lab.ignored
            others = others_regions(by_frame.get(n, ()), w, h)
            if others:
                seq_others[str(n)] = others
            sampled = contracts.is_sampled(n, phase, sample_every)
            res.counts["frames_sampled"] += sampled
            res.manifest.append(FrameRow(seq, n, relative_posix(frames[n]), w, h, sampled))
            res.labels[(seq, n)] = format_yolo(lab.boxes)
            res.tracks += [TrackBox(seq, n, tid, cls, x1, y1, x2 - x1, y2 - y1) for tid, cls, x1, y1, x2, y2 in lab.kept]
        res.ignored[seq] = seq_ignored
        res.others[seq] = seq_others
    return res


def write_split(res: SplitResult, out: Path) -> None:
    """Write one split's manifest.csv, labels/, tracks.csv and ignored.json under ``out`` (a fresh temporary
    folder; ``out.name`` is the split)."""
    out.mkdir(parents=True)
    split, interim = out.name, out.parent
    contracts.manifest_path(interim, split).write_text(contracts.manifest_text(res.manifest), encoding="utf-8")
    contracts.tracks_path(interim, split).write_text(contracts.tracks_text(res.tracks), encoding="utf-8")
    made: set[str] = set()
    for (seq, n), text in res.labels.items():
        f = contracts.labels_path(interim, split, seq, n)
        if seq not in made:
            f.parent.mkdir(parents=True)
            made.add(seq)
        f.write_text(text, encoding="utf-8")
    contracts.ignored_path(interim, split).write_text(json.dumps(res.ignored, separators=(",", ":")) + "\n",
                                                      encoding="utf-8")
    contracts.others_path(interim, split).write_text(json.dumps(res.others, separators=(",", ":")) + "\n",
                                                     encoding="utf-8")


def replace_dir(tmp: Path, target: Path) -> None:
    """Move the finished folder ``tmp`` to ``target``, replacing an old ``target`` as a whole."""
    old: Path | None = None
    if target.exists() or target.is_symlink():
        old = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.old-"))
        os.replace(target, old / target.name)
    os.replace(tmp, target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def ingest_dataset(
    raw_dir: str | Path,
    interim_dir: str | Path,
    splits: Sequence[str] = ("train", "val"),
    skip_bad: bool = False,
    n_jobs: int = 1,
    sample_every: Mapping[str, int] | None = None,
    seed: int = 0,
) -> dict[str, Any]:
    """Ingest ``splits`` of the VisDrone2019-VID data in ``raw_dir`` into ``interim_dir``; returns the summary.

    ``sample_every``: {split: k}, every k-th frame of each sequence is sampled (a split not named: every frame).

    All or nothing: on :class:`DataError` nothing is written and an existing ``interim_dir`` is left as it was.
    """
    interim_dir = Path(interim_dir)
    folders = locate_splits(raw_dir, splits)
    every = {split: int((sample_every or {}).get(split, 1)) for split in folders}
    for split, k in every.items():
        if k < 1:
            raise ConfigError(f"data.sample_every.{split}: {k}; expected an integer >= 1 (1 = every frame)")
    results = {split: ingest_split(folder, skip_bad, n_jobs, every[split], seed, split)
               for split, folder in folders.items()}
    summary = {
        "names": list(CLASS_NAMES),
        "drop_order": list(DROP_ORDER),
        "splits": {split: res.summary() for split, res in results.items()},
    }
    interim_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=interim_dir.parent, prefix=f".{interim_dir.name}.tmp-"))
    try:
        for split, res in results.items():
            write_split(res, tmp / split)
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
        replace_dir(tmp, interim_dir)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    for split, s in summary["splits"].items():
        log.info("%s: %d sequences, %d frames (%d sampled), %d of %d rows kept, dropped %s, %d clipped, "
                 "%d bad items skipped", split, s["sequences"], s["frames"], s["frames_sampled"], s["kept_total"],
                 s["rows"], s["dropped"], s["clipped"], s["bad_items_total"])
    log.info("wrote %s", interim_dir)
    return summary


def run(cfg: Any, skip_bad: bool = False) -> dict[str, Any]:
    """The stage on a loaded params config (``cfg.data``); ``skip_bad`` ORs with ``data.skip_bad``."""
    d = cfg.data
    return ingest_dataset(
        raw_dir=d.raw_dir,
        interim_dir=d.interim_dir,
        splits=list(d.splits),
        skip_bad=bool(skip_bad or d.skip_bad),
        n_jobs=int(d.get("n_jobs", 1) or 1),
        sample_every=dict(d.get("sample_every") or {}),
        seed=int(cfg.get("seed", 0) or 0),
    )


def _add_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--skip-bad", action="store_true",
                        help="record bad rows/frames/files in summary.json and skip them instead of failing "
                             "(same as data.skip_bad=true)")


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point: ``python -m pipeline.ingest [--skip-bad] [key=value ...]``."""
    return run_stage("pipeline.ingest", CLI_DESCRIPTION, run, argv, extra=_add_args)


if __name__ == "__main__":
    raise SystemExit(main())
