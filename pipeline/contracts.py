"""Every on-disk format between the stages, in one place (the prose is ``docs/contracts.md``).

Stages read and write each other's files only through these functions: a stage module never imports another stage
module. Paths are relative to the repository root (where the stages run) unless absolute. Frame numbers are
VisDrone's: the integer in the image file name (``0000001.jpg`` = frame 1), never a list position.

Light on purpose: numpy and OpenCV only (no torch, no ultralytics), so every stage and test can import it.
"""
from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from pipeline.config import DataError
from pipeline.io import atomic_write_text

# ----------------------------------------------------------------------------------------------------- classes
CLASS_NAMES: tuple[str, ...] = (
    "pedestrian", "people", "bicycle", "car", "van", "truck", "tricycle", "awning-tricycle", "bus", "motor",
)
"""The 10 evaluated VisDrone classes; VisDrone category ``c`` (1..10) is class index ``c - 1`` everywhere."""


def mask_kinds(cfg: Any) -> tuple[str, ...]:
    """The mask kinds of params.yaml (``masks.kinds``): a subset of the registry of :mod:`pipeline.motion.kinds`, what
    the masks stage computes and pack packs; read from params so that this module stays light."""
    return tuple(str(k) for k in cfg.masks.kinds)


ORACLE_KIND = "oracle"
"""The ground-truth motion cue (stage oracle_masks): the frame's moving boxes (stage motion_state) rasterised. A
control of the ablation (what a correct, complete motion cue buys: a ceiling), never a deployable mask: there is no
ground truth online, so every online path refuses it (:func:`refuse_oracle`)."""



def pack_kinds(cfg: Any) -> tuple[str, ...]:
    """Every mask kind a packed dataset (and a variant's ``mask``) can be made of: ``masks.kinds`` and the oracle
    (not a kind of the registry: it is drawn from the ground truth, not computed from the frames)."""
    return (*mask_kinds(cfg), ORACLE_KIND)

SPLITS: tuple[str, ...] = ("train", "val")

INGEST_HINT = "run `dvc repro ingest` (or `python -m pipeline.ingest`)"
MASKS_HINT = "run `dvc repro masks` (or `python -m pipeline.masks`)"


# ----------------------------------------------------------------------------------------- raw (VisDrone layout)
def split_dirname(split: str) -> str:
    """``VisDrone2019-VID-<split>``: the folder of one split in the raw data."""
    return f"VisDrone2019-VID-{split}"


def raw_frame_path(raw_dir: str | Path, split: str, seq: str, frame: int) -> Path:
    """One frame of the raw data: ``sequences/<seq>/<frame:07d>.jpg``."""
    return Path(raw_dir) / split_dirname(split) / "sequences" / seq / f"{int(frame):07d}.jpg"


def annotations_path(raw_dir: str | Path, split: str, seq: str) -> Path:
    """The VisDrone-VID annotation file of one sequence: ``annotations/<seq>.txt``."""
    return Path(raw_dir) / split_dirname(split) / "annotations" / f"{seq}.txt"


def homographies_path(raw_dir: str | Path, split: str, seq: str) -> Path:
    """Synthetic data only: ground-truth pair homographies of one sequence (``pipeline.synth``)."""
    return Path(raw_dir) / split_dirname(split) / "homographies" / f"{seq}.json"


def truth_path(raw_dir: str | Path, split: str, seq: str) -> Path:
    """Synthetic data only: per-target truth of one sequence (moving flag and speed), beside the homographies."""
    return Path(raw_dir) / split_dirname(split) / "truth" / f"{seq}.json"


def read_truth(raw_dir: str | Path, split: str, seq: str) -> dict[str, Any] | None:
    """The truth file of a synthetic sequence (None when there is none: real data)."""
    path = truth_path(raw_dir, split, seq)
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except ValueError as exc:
        raise DataError(f"{path}: unreadable truth file ({exc}); rerun `dvc repro synth`") from exc


# ------------------------------------------------------------------------------------------------- manifest
MANIFEST_COLUMNS: tuple[str, ...] = ("sequence", "frame", "image", "width", "height", "sampled")
"""``sampled`` is optional when read (a manifest without it has every frame sampled)."""


@dataclass(frozen=True)
class FrameRow:
    """One frame of a split: sequence name, VisDrone frame number, image path (as in the manifest), size, and
    whether the frame is in the split's sample (``data.sample_every``): only sampled frames get masks and are
    packed, trained on and scored; every frame stays in the manifest as a reference (t-1, t-5) and for the stages
    that run over consecutive frames (track, online_masks, latency)."""

    sequence: str
    frame: int
    image: str
    width: int
    height: int
    sampled: bool = True


def sample_phase(seed: int, split: str, sequence: str, every: int) -> int:
    """The sample's phase in ``[0, every)`` for one sequence: drawn from (seed, split, sequence), so that over the
    sequences every frame position is equally likely to be sampled (systematic sampling with a random start).

    A fixed start would favour or avoid the first frames of every sequence (frames 1..5 have no t-5 reference);
    a random start keeps their share in the sample what it is in the whole sequence, as on VisDrone-VID."""
    import hashlib

    if every <= 1:
        return 0
    h = hashlib.blake2b(f"{int(seed)}/{split}/{sequence}".encode(), digest_size=8).digest()
    return int.from_bytes(h, "big") % int(every)


def is_sampled(frame: int, phase: int, every: int) -> bool:
    """Whether VisDrone frame number ``frame`` (1-based) is in a sample of every ``every``-th frame at ``phase``."""
    return every <= 1 or (int(frame) - 1 - int(phase)) % int(every) == 0


def sampled_rows(rows: Iterable[FrameRow]) -> list[FrameRow]:
    """The sampled frames of a manifest (what is packed, trained on and scored)."""
    return [r for r in rows if r.sampled]


def manifest_path(interim_dir: str | Path, split: str) -> Path:
    """``<interim_dir>/<split>/manifest.csv``."""
    return Path(interim_dir) / split / "manifest.csv"


def read_manifest(interim_dir: str | Path, split: str) -> list[FrameRow]:
    """The frames of ``split``, sorted by (sequence, frame). The one parser of ``manifest.csv``.

    A missing file, a wrong header, a bad row or a frame number listed twice is a :class:`DataError` naming the
    file (and line) and what to do.
    """
    path = manifest_path(interim_dir, split)
    if not path.is_file():
        raise DataError(f"{path}: no frame manifest for split {split!r}; {INGEST_HINT}")
    rows: list[FrameRow] = []
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        missing = set(MANIFEST_COLUMNS[:-1]) - set(reader.fieldnames or ())
        if missing:
            raise DataError(f"{path}: header {reader.fieldnames} lacks {sorted(missing)}; {INGEST_HINT}")
        for line, row in enumerate(reader, start=2):
            try:
                flag = row.get("sampled")
                if flag not in (None, "0", "1"):
                    raise ValueError(f"sampled is {flag!r}, expected 0 or 1")
                rows.append(FrameRow(row["sequence"], int(row["frame"]), row["image"], int(row["width"]),
                                     int(row["height"]), flag != "0"))
            except (TypeError, ValueError) as exc:
                raise DataError(f"{path}:{line}: bad row {row} ({exc}); {INGEST_HINT}") from exc
    rows.sort(key=lambda r: (r.sequence, r.frame))
    for a, b in zip(rows, rows[1:]):
        if (a.sequence, a.frame) == (b.sequence, b.frame):
            raise DataError(f"{path}: sequence {a.sequence} lists frame {a.frame} twice; {INGEST_HINT}")
    return rows


def by_sequence(rows: Iterable[FrameRow]) -> dict[str, list[FrameRow]]:
    """{sequence: [rows in frame order]} (insertion order of the sequences kept)."""
    out: dict[str, list[FrameRow]] = {}
    for r in rows:
        out.setdefault(r.sequence, []).append(r)
    for seq_rows in out.values():
        seq_rows.sort(key=lambda r: r.frame)
    return out


def manifest_text(rows: Iterable[FrameRow]) -> str:
    """The CSV text of a manifest (header + one row per frame, in the order given)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(MANIFEST_COLUMNS)
    w.writerows((r.sequence, r.frame, r.image, r.width, r.height, int(r.sampled)) for r in rows)
    return buf.getvalue()


def resolve(path: str | Path, root: str | Path = ".") -> Path:
    """A manifest or params path made usable from ``root`` (absolute paths are kept)."""
    p = Path(path)
    return p if p.is_absolute() else Path(root) / p


# --------------------------------------------------------------------------------------- labels and regions
def labels_path(interim_dir: str | Path, split: str, seq: str, frame: int) -> Path:
    """YOLO rows ``cls xc yc w h`` (normalised) of one frame; an empty file = no objects."""
    return Path(interim_dir) / split / "labels" / seq / f"{frame:07d}.txt"


def ignored_path(interim_dir: str | Path, split: str) -> Path:
    """``{seq: {str(frame): [[left, top, width, height], ...]}}``: ignored regions (category 0), frame pixels."""
    return Path(interim_dir) / split / "ignored.json"


def read_ignored(interim_dir: str | Path, split: str) -> dict[str, dict[str, list[list[int]]]]:
    """The ignored regions of ``split`` (empty when the file is missing)."""
    path = ignored_path(interim_dir, split)
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text())
    except ValueError as exc:
        raise DataError(f"{path}: unreadable ({exc}); {INGEST_HINT}") from exc


def others_path(interim_dir: str | Path, split: str) -> Path:
    """``{seq: {str(frame): [[left, top, width, height], ...]}}``: the category-11 ("others") boxes, frame pixels
    (not labels; ignored regions of the VisDrone-MOT toolkit, with category 0)."""
    return Path(interim_dir) / split / "others.json"


def read_others(interim_dir: str | Path, split: str) -> dict[str, dict[str, list[list[int]]]]:
    """The category-11 boxes of ``split`` (empty when the file is missing: ingested before it existed)."""
    path = others_path(interim_dir, split)
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text())
    except ValueError as exc:
        raise DataError(f"{path}: unreadable ({exc}); {INGEST_HINT}") from exc


TRACK_COLUMNS: tuple[str, ...] = ("sequence", "frame", "target_id", "cls", "left", "top", "width", "height")


@dataclass(frozen=True)
class TrackBox:
    """One kept ground-truth box with its target id (frame pixels, clipped), in the order of the label rows."""

    sequence: str
    frame: int
    target_id: int
    cls: int
    left: int
    top: int
    width: int
    height: int


def tracks_path(interim_dir: str | Path, split: str) -> Path:
    """``<interim>/<split>/tracks.csv``: every kept box with its target id; per frame in label-row order."""
    return Path(interim_dir) / split / "tracks.csv"


def tracks_text(boxes: Iterable[TrackBox]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(TRACK_COLUMNS)
    w.writerows((b.sequence, b.frame, b.target_id, b.cls, b.left, b.top, b.width, b.height) for b in boxes)
    return buf.getvalue()


def read_tracks(interim_dir: str | Path, split: str) -> dict[tuple[str, int], list[TrackBox]]:
    """{(sequence, frame): [TrackBox in label-row order]} of ``split``."""
    path = tracks_path(interim_dir, split)
    if not path.is_file():
        raise DataError(f"{path}: no ground-truth track file; {INGEST_HINT}")
    out: dict[tuple[str, int], list[TrackBox]] = {}
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        if tuple(reader.fieldnames or ()) != TRACK_COLUMNS:
            raise DataError(f"{path}: header {reader.fieldnames}, expected {list(TRACK_COLUMNS)}; {INGEST_HINT}")
        for line, row in enumerate(reader, start=2):
            try:
                b = TrackBox(row["sequence"], *(int(row[k]) for k in TRACK_COLUMNS[1:]))
            except (TypeError, ValueError) as exc:
                raise DataError(f"{path}:{line}: bad row {row} ({exc}); {INGEST_HINT}") from exc
            out.setdefault((b.sequence, b.frame), []).append(b)
    return out


# ------------------------------------------------------------------------------------------------ motion state
MOVING, STATIC, UNKNOWN = 1, 0, -1


def motion_state_path(state_dir: str | Path, split: str) -> Path:
    """``<state_dir>/<split>.json``: per frame, the motion state of every label row (1 moving, 0 static, -1 unknown)."""
    return Path(state_dir) / f"{split}.json"


def read_motion_state(state_dir: str | Path, split: str) -> dict[str, Any]:
    """``{"method", "threshold_px_per_frame", "frames": {"<seq>/<frame>": [state per label row]},
    "speeds": {"<seq>/<frame>": [own speed in px/frame at frame resolution, or null, per label row]}}``."""
    path = motion_state_path(state_dir, split)
    if not path.is_file():
        raise DataError(f"{path}: no motion-state file; run `dvc repro motion_state`")
    try:
        return json.loads(path.read_text())
    except ValueError as exc:
        raise DataError(f"{path}: unreadable ({exc}); run `dvc repro motion_state`") from exc


# ---------------------------------------------------------------------------------------------------- masks
def mask_path(masks_dir: str | Path, kind: str, split: str, seq: str, frame: int) -> Path:
    """uint8 single-channel PNG, 0 or 255, at the frame's size."""
    return Path(masks_dir) / kind / split / seq / f"{frame:07d}.png"


def mask_root(cfg: Any, kind: str) -> Path:
    """The folder that holds ``<kind>/<split>/<seq>/<frame:07d>.png`` of mask ``kind`` (:func:`mask_path`):
    ``masks.out_dir`` for Algorithm 1's kinds, ``evaluate.oracle_masks_dir`` for the oracle (its own DVC output:
    DVC rejects an output inside another)."""
    return Path(cfg.evaluate.oracle_masks_dir if kind == ORACLE_KIND else cfg.masks.out_dir)


def refuse_oracle(kind: str | None, what: str | Path) -> None:
    """DataError when ``kind`` is the oracle: an online path (stream, tracking, latency, online masks) has no ground
    truth to draw the mask from."""
    if kind == ORACLE_KIND:
        raise DataError(f"{what}: trained on oracle masks (the ground-truth moving boxes), a ceiling of the ablation "
                        "and not deployable: there is no ground truth online; use a motion variant's weights "
                        "(short/long/dual masks)")


def mask_stats_path(masks_dir: str | Path, split: str, seq: str) -> Path:
    """Per frame and interval: ok/failed, reason, inliers, matches, reprojection error and H."""
    return Path(masks_dir) / "stats" / split / f"{seq}.json"


def stats_homography(entry: Mapping[str, Any] | None, interval: str) -> np.ndarray | None:
    """H(t, t-k) at frame resolution of interval ``short`` or ``long`` from one frame's entry of a masks stats file
    (it maps frame t-k's pixels onto frame t's); None when the pair failed or has no reference."""
    e = (entry or {}).get(interval) or {}
    if e.get("failed") or not e.get("H"):
        return None
    H = np.asarray(e["H"], np.float64)
    (w, h), (pw, ph) = entry["size"], entry["proc_size"]
    if (w, h) != (pw, ph):  # estimated at the processing resolution: conjugate by the scale
        S = np.diag([pw / w, ph / h, 1.0])
        H = np.linalg.inv(S) @ H @ S
    return H / H[2, 2]


def read_mask(path: Path, height: int, width: int) -> np.ndarray:
    """A mask PNG, checked: present, decodable, single-channel uint8 at frame size, values 0/255."""
    import cv2

    if not path.is_file():
        raise DataError(f"{path}: motion mask missing; {MASKS_HINT}")
    mask = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if mask is None:
        raise DataError(f"{path}: unreadable or corrupt PNG; delete it and {MASKS_HINT}")
    if mask.ndim != 2 or mask.dtype != np.uint8:
        raise DataError(f"{path}: expected a single-channel uint8 mask, got {mask.shape} {mask.dtype}; {MASKS_HINT}")
    if mask.shape != (height, width):
        raise DataError(f"{path}: mask is {mask.shape[1]}x{mask.shape[0]} but the frame is {width}x{height}; "
                        f"{MASKS_HINT}")
    if np.count_nonzero((mask != 0) & (mask != 255)):
        raise DataError(f"{path}: mask has values other than 0 and 255; {MASKS_HINT}")
    return mask


# --------------------------------------------------------------------------------------------------- packed
PAD_COLOUR = 114  # ultralytics' grey for the colour channels
PAD_MOTION = 0  # "no motion" outside the image (paper Sec. III-E: channel-aware padding)
PAD_MODES: tuple[str, ...] = ("channel_aware", "uniform")


def pad_fill(channels: int, pad: str = "channel_aware") -> list[int]:
    """The per-channel geometric fill of an image of ``channels`` channels: THE channel-aware padding rule.

    ``channel_aware``: 114 for the three colour channels, 0 for every channel after them (the motion mask).
    ``uniform``: 114 everywhere (stock ultralytics; the ablation of paper Table III). Used by pack, the training
    augmentations, the letterbox of validation and prediction, and the exported model's pre-processing.
    """
    if pad not in PAD_MODES:
        raise ValueError(f"pad {pad!r}: expected one of {PAD_MODES}")
    if channels < 1:
        raise ValueError(f"channels must be >= 1, got {channels}")
    if pad == "uniform":
        return [PAD_COLOUR] * channels
    return [PAD_COLOUR if c < 3 else PAD_MOTION for c in range(channels)]


def packed_stem(seq: str, frame: int) -> str:
    """``<seq>_<frame:07d>``: the file stem of a packed image and its label."""
    return f"{seq}_{int(frame):07d}"


def parse_packed_stem(stem: str) -> tuple[str, int]:
    """``<seq>_<frame:07d>`` -> (seq, frame). VisDrone sequence names contain underscores: split at the last one."""
    seq, _, frame = stem.rpartition("_")
    if not seq or not frame.isdigit():
        raise DataError(f"{stem}: not a packed image name <seq>_<frame:07d>")
    return seq, int(frame)


def packed_dir(packed_root: str | Path, kind: str) -> Path:
    """``<data.packed_dir>/<kind>``: one packed dataset per mask kind (``short``, ``long``, ``dual``, ...)."""
    return Path(packed_root) / kind


def packed_image(packed: str | Path, split: str, stem: str) -> Path:
    return Path(packed) / "images" / split / f"{stem}.png"


def packed_label(packed: str | Path, split: str, stem: str) -> Path:
    return Path(packed) / "labels" / split / f"{stem}.txt"


def target_size(width: int, height: int, imgsz: int) -> tuple[int, int]:
    """(w, h) with the long side = ``imgsz`` and the aspect ratio kept (each side at least 1 pixel)."""
    r = imgsz / max(width, height)
    return max(1, round(width * r)), max(1, round(height * r))


def pack_arrays(frame: np.ndarray, mask: np.ndarray, imgsz: int) -> np.ndarray:
    """(H, W, 3) BGR frame + (H, W) uint8 mask -> (h, w, 4) uint8 B, G, R, M with the long side = ``imgsz``.

    Downscaling is ``INTER_AREA`` for all four channels: a small mover stays a fractional blob in the mask (which
    MGA resizes bilinearly anyway) where nearest-neighbour would keep or drop it by aliasing luck. Upscaling is
    ``INTER_LINEAR``, what ultralytics' loader would do. The one definition of a packed image: pack and the
    online-mask sets both call it, so their colour channels are byte-identical.
    """
    import cv2

    stacked = np.dstack([frame, mask])
    h, w = stacked.shape[:2]
    size = target_size(w, h, imgsz)
    if size != (w, h):
        interp = cv2.INTER_AREA if max(size) < max(w, h) else cv2.INTER_LINEAR
        stacked = cv2.resize(stacked, size, interpolation=interp)
    return np.ascontiguousarray(stacked)


def dataset_yaml_text(splits: Iterable[str], channels: int = 4, fill: Sequence[int] | None = None,
                      names: Sequence[str] = CLASS_NAMES) -> str:
    """The dataset yaml of a packed folder.

    No ``path`` key on purpose: without one ultralytics resolves the split folders against the yaml's own folder,
    so the file stays valid from any working directory and when DVC restores the folder elsewhere.
    """
    import yaml

    fill = pad_fill(channels) if fill is None else [int(v) for v in fill]
    splits = list(splits)
    doc: dict[str, Any] = {s: f"images/{s}" for s in splits}
    if "train" not in doc:  # a val-only set (online masks): ultralytics requires a train key
        doc = {"train": f"images/{splits[0]}", **doc}
    doc.update({"names": list(names), "channels": int(channels), "pad_fill": fill})
    header = ("# Packed by pipeline.pack: 4-channel PNGs (B, G, R, motion mask). Paths are relative to this file.\n"
              "# channels: 3 reads the same files as colour only (the RGB baseline).\n")
    return header + yaml.safe_dump(doc, sort_keys=False)


def packed_yaml(packed: str | Path) -> Path:
    """``<packed>/dataset.yaml``: a packed set's ultralytics dataset yaml (written last: while it is missing the
    set is incomplete)."""
    return Path(packed) / "dataset.yaml"


def write_dataset_yaml(packed: str | Path, splits: Iterable[str], channels: int = 4) -> Path:
    path = packed_yaml(packed)
    atomic_write_text(path, dataset_yaml_text(splits, channels))
    return path


def read_yolo_labels(path: str | Path, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """A YOLO label file (``cls xc yc w h`` normalised) -> (``xyxy`` pixel boxes, classes); a missing file is empty.

    Not clipped: ultralytics' validator scores the rows as written (ingest already clipped them to the frame).
    """
    path = Path(path)
    if not path.is_file():
        return np.zeros((0, 4)), np.zeros(0, int)
    rows = []
    for i, line in enumerate(path.read_text().splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) != 5:
            raise DataError(f"{path}:{i}: expected 'cls xc yc w h', got {line!r}")
        try:
            rows.append([float(x) for x in parts])
        except ValueError as exc:
            raise DataError(f"{path}:{i}: expected numbers, got {line!r}") from exc
    if not rows:
        return np.zeros((0, 4)), np.zeros(0, int)
    a = np.asarray(rows)
    xc, yc, w, h = a[:, 1] * width, a[:, 2] * height, a[:, 3] * width, a[:, 4] * height
    return np.stack([xc - w / 2, yc - h / 2, xc + w / 2, yc + h / 2], 1), a[:, 0].astype(int)


def online_root(packed_root: str | Path) -> Path:
    """``<data.packed_dir>_online``: the val sets re-packed with the online front end's masks (beside the packed
    sets, not inside: the training stages depend on the whole ``<data.packed_dir>``, every mask kind)."""
    return Path(f"{str(packed_root).rstrip('/')}_online")


def online_packed(packed_root: str | Path, mode: str, kind: str = "dual") -> Path:
    """``<data.packed_dir>_online/<mode>/<kind>``: the val set of mask ``kind`` from the online front end with
    long-interval ``mode``, e.g. ``data/packed_online/cascade/dual``."""
    return online_root(packed_root) / mode / kind


def online_stats_path(packed: str | Path) -> Path:
    """Statistics of an online-mask val set decided by its inputs (frames, mask IoU against the offline masks,
    failures); the front end's timings are in its timing record (:func:`timing_path`, ``online_masks_<mode>``)."""
    return Path(packed) / "online_stats.json"


# ------------------------------------------------------------------------------------------------------ runs
def run_dir(models_dir: str | Path, run: str) -> Path:
    """``<train.out_dir>/<run>/``: weights/{best,last}.pt, results.csv, args.yaml, data.yaml, variant.yaml."""
    return Path(models_dir) / run


WEIGHTS: tuple[str, ...] = ("last", "best")
"""The checkpoints of a run (``evaluate.weights``): ``last`` = the final epoch's (EMA) weights, chosen on nothing;
``best`` = the epoch of the highest val fitness (ultralytics), i.e. selected on the val images."""


def weights_path(models_dir: str | Path, run: str, which: str) -> Path:
    """``<run_dir>/weights/<which>.pt`` (``which`` in :data:`WEIGHTS`)."""
    if which not in WEIGHTS:
        raise DataError(f"evaluate.weights: {which!r}; expected one of {list(WEIGHTS)}")
    return run_dir(models_dir, run) / "weights" / f"{which}.pt"


def require_weights(models_dir: str | Path, run: str, which: str) -> Path:
    """The ``which`` checkpoint of ``run`` (``evaluate.weights``: last | best), DataError naming the stage to run
    when it is missing."""
    p = weights_path(models_dir, run, which)
    if not p.is_file():
        raise DataError(f"{p}: no trained weights for {run!r}; run `dvc repro train@{run}` first")
    return p


def run_data_yaml(models_dir: str | Path, run: str) -> Path:
    """The run's own dataset yaml: the packed one with the variant's ``channels`` and ``pad_fill``."""
    return run_dir(models_dir, run) / "data.yaml"


def read_data_yaml(path: str | Path) -> dict[str, Any]:
    import yaml

    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: missing; train the run first (`dvc repro train@{path.parent.name}`)")
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise DataError(f"{path}: unreadable dataset yaml ({exc})") from exc
    if not isinstance(doc, dict):
        raise DataError(f"{path}: expected a mapping")
    return doc


def split_images_dir(data_yaml: str | Path, split: str = "val") -> Path:
    """The image folder of ``split`` that a dataset yaml names (resolved as ultralytics resolves it)."""
    data_yaml = Path(data_yaml)
    doc = read_data_yaml(data_yaml)
    root = Path(doc.get("path") or data_yaml.parent)
    if not root.is_absolute() and not root.exists():
        root = data_yaml.parent / root
    item = doc.get(split)
    if isinstance(item, list):
        item = item[0] if item else None
    if not item:
        raise DataError(f"{data_yaml}: no {split!r} split")
    p = Path(item)
    return p if p.is_absolute() else root / p


def val_images(data_yaml: str | Path) -> list[Path]:
    """The val images of a dataset yaml (a packed set's, or a run's copy of it), sorted by name."""
    folder = split_images_dir(data_yaml, "val")
    files = sorted(folder.glob("*.png")) if folder.is_dir() else []
    if not files:
        raise DataError(f"{folder}: no val images (from {data_yaml}); rerun `dvc repro pack`")
    return files


def run_val_images(models_dir: str | Path, run: str) -> list[Path]:
    """A run's val images (its data.yaml), sorted by name: what evaluate scored and export checks parity on."""
    return val_images(run_data_yaml(models_dir, run))


def spread_pick(items: Sequence[Any], n: int) -> list[Any]:
    """``n`` items evenly spread over ``items`` (the ends excluded): a fixed choice, no cherry-picking."""
    if len(items) <= n:
        return list(items)
    idx = sorted({int(round(x)) for x in np.linspace(0, len(items) - 1, n + 2)[1:-1]})
    return [items[i] for i in idx]


# --------------------------------------------------------------------------------------------------- reports
AGNOSTIC_SCOPES: tuple[str, ...] = ("all", "moving", "static")
"""The ground truth of the class-agnostic scores: every box, the moving boxes, the static boxes."""


def agnostic_key(metric: str, scope: str) -> str:
    """The metrics-file key of the class-agnostic ``metric`` (``map50`` | ``recall``) over ``scope`` (one of
    :data:`AGNOSTIC_SCOPES`): ``map50_agnostic``, ``map50_agnostic_moving``, ..., ``recall_agnostic_static``."""
    return f"{metric}_agnostic{'' if scope == 'all' else '_' + scope}"


AGNOSTIC_KEYS: tuple[str, ...] = tuple(agnostic_key(m, s) for m in ("map50", "recall") for s in AGNOSTIC_SCOPES)
"""Every class-agnostic key of a run's metrics file (every class merged into one), written by evaluate and read by
summarize and the report."""


def metrics_path(metrics_dir: str | Path, run: str) -> Path:
    """Numbers only: ``<metrics_dir>/<run>.json`` (the run's detail; not a DVC metric: :func:`headline_path` is)."""
    return Path(metrics_dir) / f"{run}.json"


def online_metrics_path(metrics_dir: str | Path, run: str, mode: str) -> Path:
    """Numbers of a run scored on the online front end's val masks of long-interval ``mode`` (not a DVC metric)."""
    return Path(metrics_dir) / "online" / run / f"{mode}.json"


def summary_path(metrics_dir: str | Path) -> Path:
    """Every variant over its seeds, and its paired difference to the baseline (stage summarize; not a DVC metric)."""
    return Path(metrics_dir) / "summary.json"


def headline_path(metrics_dir: str | Path) -> Path:
    """``map50.json``, ``{"<variant>": mean val mAP50 over its seeds}`` (stage summarize): the one DVC metric, what
    ``dvc exp show`` and ``dvc metrics show/diff`` compare; every other number is in the files beside it."""
    return Path(metrics_dir) / "map50.json"


def mask_quality_path(metrics_dir: str | Path) -> Path:
    """The mask-quality table of every mask kind and online mode (stage mask_quality): ``<metrics_dir>/mask_quality.json``."""
    return Path(metrics_dir) / "mask_quality.json"


def speed_bin_keys(edges: Sequence[float]) -> list[tuple[str, str]]:
    """(json key, label) of the mask-quality speed bins of ``edges``: ``[1, 2, 4]`` -> lt_1 (<1), 1_2 (1-2),
    2_4 (2-4), ge_4 (>=4); a decimal point is spelled ``p`` (``lt_0p5``)."""
    e = [f"{float(x):g}" for x in edges]
    out = [(f"lt_{e[0]}", f"<{e[0]}")] + [(f"{a}_{b}", f"{a}-{b}") for a, b in zip(e, e[1:])]
    return [(k.replace(".", "p"), lab) for k, lab in out + [(f"ge_{e[-1]}", f">={e[-1]}")]]


def track_metrics_path(metrics_dir: str | Path, run: str, tracker: str) -> Path:
    """Numbers only (not a DVC metric): HOTA, MOTA, IDF1, ... of ``tracker`` on ``run``'s detections (the track stage)."""
    return Path(metrics_dir) / f"track_{run}_{tracker}.json"


def track_info_path(metrics_dir: str | Path, run: str, tracker: str) -> Path:
    """The strings and settings of a track evaluation (not a metric): ``<metrics_dir>/info/track_<run>_<tracker>.json``."""
    return Path(metrics_dir) / "info" / f"track_{run}_{tracker}.json"


def info_path(metrics_dir: str | Path, run: str) -> Path:
    """The strings and settings of a run's evaluation (not a DVC metric): ``<metrics_dir>/info/<run>.json``."""
    return Path(metrics_dir) / "info" / f"{run}.json"


def timing_path(timing_dir: str | Path, run: str) -> Path:
    """A machine-dependent record, ``<train.timing_dir>/<name>.json``: a run's ``train`` (seconds, in-run step
    floor, threads, CPU) and ``evaluate`` (hardware, validation ms per image) sections, and the ``online_masks_<mode>``
    and ``track_<variant>_<tracker>`` stages' ms. Committed, never a DVC output or dependency of a computing stage,
    so a rerun on another machine leaves ``dvc.lock`` as it was."""
    return Path(timing_dir) / f"{run}.json"


def update_timing(timing_dir: str | Path, run: str, section: str, entries: dict) -> Path:
    """Set ``section`` of the run's timing record to ``entries`` (the other sections kept); returns the path."""
    import json

    from pipeline.io import atomic_write_json

    path = timing_path(timing_dir, run)
    try:
        doc = json.loads(path.read_text()) if path.is_file() else {}
    except ValueError:
        doc = {}  # a record is informative only: an unreadable one is replaced
    doc[section] = entries
    atomic_write_json(path, doc)
    return path


def curves_path(metrics_dir: str | Path, run: str) -> Path:
    """``<metrics_dir>/curves/<run>.csv``: evaluate's copy of the run's ultralytics ``results.csv`` (the training
    curves), committed in git so that the figures and ``dvc plots show`` need no run folder."""
    return Path(metrics_dir) / "curves" / f"{run}.csv"


def pr_path(metrics_dir: str | Path, run: str) -> Path:
    """``{"pr": [{"recall", "precision"}, ...]}`` at IoU 0.5 (a DVC plot)."""
    return Path(metrics_dir) / "pr" / f"{run}.json"


def detections_path(metrics_dir: str | Path, run: str) -> Path:
    """Detections of the qualitative frames (for the figures stage; evaluate writes them)."""
    return Path(metrics_dir) / "detections" / f"{run}.json"


def latency_metrics_path(latency_dir: str | Path, variant: str, backend: str) -> Path:
    """Numbers only (not a DVC metric): ``<latency_dir>/metrics/<variant>-<backend>.json`` (the latency stage)."""
    return Path(latency_dir) / "metrics" / f"{variant}-{backend}.json"


def latency_info_path(latency_dir: str | Path, variant: str, backend: str) -> Path:
    """The strings and settings of a latency record (not a metric): ``<latency_dir>/info/<variant>-<backend>.json``."""
    return Path(latency_dir) / "info" / f"{variant}-{backend}.json"


LATENCY_INFO_KEYS = ("schema", "variant", "backend", "device", "imgsz", "weights", "profile", "frame_size",
                     "sequences", "hardware", "hardware_label", "versions")
"""The keys of a latency record that are not numbers to compare across experiments (see :func:`split_latency`)."""


def split_latency(record: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(numbers, info) of a latency record: the numbers file holds only numbers; ``meets_goal`` (a verdict) and
    the baseline's name go to the info file. :func:`join_latency` is the inverse."""
    numbers = {k: v for k, v in record.items() if k not in LATENCY_INFO_KEYS}
    info = {k: record[k] for k in LATENCY_INFO_KEYS if k in record}
    ov = numbers.pop("mga_overhead", None)
    if ov:
        numbers["mga_overhead"] = {k: v for k, v in ov.items() if k not in ("baseline", "meets_goal")}
        info["mga_overhead"] = {"baseline": ov.get("baseline"), "meets_goal": ov.get("meets_goal")}
    return numbers, info


def join_latency(numbers: Mapping[str, Any], info: Mapping[str, Any]) -> dict[str, Any]:
    """One latency record from its two files (the record :mod:`pipeline.latency` measured)."""
    out = {**info, **numbers}
    if numbers.get("mga_overhead") or info.get("mga_overhead"):
        out["mga_overhead"] = {**(info.get("mga_overhead") or {}), **(numbers.get("mga_overhead") or {})}
    else:
        out["mga_overhead"] = None
    return out


def read_json(path: str | Path, hint: str) -> Any:
    """A JSON file written by another stage (DataError naming the file and ``hint`` when missing or bad)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: missing; {hint}")
    try:
        return json.loads(path.read_text())
    except ValueError as exc:
        raise DataError(f"{path}: unreadable JSON ({exc}); {hint}") from exc


def to_jsonable(obj: Any) -> Any:
    """numpy scalars and arrays inside ``obj`` as plain Python values."""
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj
