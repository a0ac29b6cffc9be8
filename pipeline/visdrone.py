"""The VisDrone-VID / VisDrone-MOT annotation format: strict row parsing, the drop rules, YOLO conversion.

Rows (no header): ``frame,target_id,left,top,width,height,score,category,truncation,occlusion``, exactly 10 integer
fields. Tolerated: blank lines, surrounding whitespace (also around fields), CRLF line ends, a UTF-8 BOM and one
trailing comma. Anything else (9 or 11 fields, ``1.5``, ``abc``, a header line, a category outside 0..11) is a bad
row. VisDrone-VID and VisDrone-MOT share this format (MOT's target ids persist across frames; so do the synthetic
data's).

Drop order (the first reason that applies is the one counted; see :data:`DROP_ORDER`):

1. ``bad_row``: unparseable row, or a row whose frame has no image (bad items, only with skip_bad);
2. ``bad_frame``: the row's frame image is unreadable/corrupt and was skipped (only with skip_bad);
3. ``ignored_region``: category 0 (whatever its score; kept as an ignored region);
4. ``others``: category 11;
5. ``score0``: score == 0 (a category 1..10 row the annotators marked as not to be evaluated);
6. ``empty``: box empty after clipping to the image (or zero/negative width or height as given);
7. otherwise kept as class ``category - 1`` (:data:`pipeline.contracts.CLASS_NAMES`); ``clipped`` counts the kept
   boxes that the clipping changed.

These are the rules of the VisDrone toolkits for both tasks: category 0 regions are where detections and ground truth
are not evaluated (:mod:`pipeline.scoring` applies the toolkit's more-than-half-inside rule), category 11 ("others")
and score-0 rows are not evaluated either.

Pure functions on text and numbers: no files written here.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, NamedTuple

from pipeline.config import DataError
from pipeline.contracts import CLASS_NAMES

DROP_ORDER: tuple[str, ...] = ("bad_row", "bad_frame", "ignored_region", "others", "score0", "empty")
"""Drop reasons in the order they are tested; a row is counted under the first one that applies."""

ANNOTATION_FIELDS: tuple[str, ...] = (
    "frame", "target_id", "left", "top", "width", "height", "score", "category", "truncation", "occlusion",
)
IGNORED_CATEGORY = 0
OTHERS_CATEGORY = 11
MAX_BAD_ITEMS_LISTED = 1000
SKIP_HINT = "Fix or remove it, or use --skip-bad (data.skip_bad=true) to record it in summary.json and skip it."

# --------------------------------------------------------------------------------------------- pure parsing


class AnnotationRow(NamedTuple):
    """One VisDrone-VID annotation row, plus its 1-based line number in the file."""

    frame: int
    target_id: int
    left: int
    top: int
    width: int
    height: int
    score: int
    category: int
    truncation: int
    occlusion: int
    line: int = 0


@dataclass
class BadItem:
    """A bad input item: what kind, which file and line (0 = whole file), and the full message."""

    kind: str
    file: str
    line: int
    message: str

    def as_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "file": self.file, "line": self.line, "message": self.message}


def parse_annotation_line(text: str, path: str | Path = "<annotation>", line: int = 0) -> AnnotationRow | None:
    """Parse one annotation line; ``None`` for a blank line, :class:`DataError` (naming path:line) if bad."""
    s = text.strip()
    if line <= 1:
        s = s.lstrip("\ufeff").strip()
    if not s:
        return None
    parts = [p.strip() for p in s.split(",")]
    if len(parts) == len(ANNOTATION_FIELDS) + 1 and parts[-1] == "":
        parts.pop()  # one trailing comma
    where = f"{path}:{line}"
    if len(parts) != len(ANNOTATION_FIELDS):
        raise DataError(
            f"{where}: expected {len(ANNOTATION_FIELDS)} comma-separated integers "
            f"({','.join(ANNOTATION_FIELDS)}), got {len(parts)} fields: {s[:120]!r}. {SKIP_HINT}"
        )
    values: list[int] = []
    for name, p in zip(ANNOTATION_FIELDS, parts):
        try:
            values.append(int(p))
        except ValueError:
            raise DataError(f"{where}: field {name!r} is not an integer: {p[:40]!r} in {s[:120]!r}. {SKIP_HINT}") from None
    row = AnnotationRow(*values, line=line)
    if not 0 <= row.category <= OTHERS_CATEGORY:
        raise DataError(f"{where}: category {row.category} is outside 0..{OTHERS_CATEGORY} in {s[:120]!r}. {SKIP_HINT}")
    if row.frame < 1:
        raise DataError(f"{where}: frame {row.frame} is not a frame number (VisDrone frames start at 1). {SKIP_HINT}")
    return row


def parse_annotation_text(
    text: str, path: str | Path = "<annotation>", bad: list[BadItem] | None = None
) -> tuple[list[AnnotationRow], int]:
    """Parse a whole annotation file's text; returns ``(rows, n_nonblank_lines)``.

    A bad row raises :class:`DataError` when ``bad`` is None, else it is appended to ``bad`` and skipped.
    """
    rows: list[AnnotationRow] = []
    n = 0
    for i, line in enumerate(text.splitlines(), start=1):
        try:
            row = parse_annotation_line(line, path, i)
        except DataError as exc:
            if bad is None:
                raise
            n += 1
            bad.append(BadItem("bad_row", str(path), i, str(exc)))
            continue
        if row is not None:
            n += 1
            rows.append(row)
    return rows, n


def parse_annotation_file(path: str | Path, bad: list[BadItem] | None = None) -> list[AnnotationRow]:
    """Read and parse a VisDrone-VID annotation file strictly (see :func:`parse_annotation_text`)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: cannot read the annotation file ({exc}). {SKIP_HINT}") from exc
    return parse_annotation_text(text, path, bad)[0]


def clip_box(left: int, top: int, width: int, height: int, img_w: int, img_h: int) -> tuple[int, int, int, int] | None:
    """Clip a pixel box to the image; returns ``(x1, y1, x2, y2)`` or ``None`` when nothing is left."""
    x1, y1 = max(left, 0), max(top, 0)
    x2, y2 = min(left + width, img_w), min(top + height, img_h)
    if x2 <= x1 or y2 <= y1:
        return None
    return x1, y1, x2, y2


class FrameLabels(NamedTuple):
    """What one frame's annotation rows become (see :func:`convert_rows`)."""

    boxes: list[tuple[int, float, float, float, float]]  # YOLO (cls, xc, yc, w, h), normalised
    ignored: list[list[int]]  # category-0 regions clipped to the image, [left, top, width, height] pixels
    counts: Counter  # drop reasons, "clipped", "ignored_regions" and the kept rows per class name
    kept: list[tuple[int, int, int, int, int, int]]  # (target_id, cls, x1, y1, x2, y2) per box, same order


def convert_rows(rows: Iterable[AnnotationRow], width: int, height: int) -> FrameLabels:
    """Filter and convert the rows of one frame of size ``width`` x ``height`` by the drop rules above.

    ``counts`` holds the drop reasons of :data:`DROP_ORDER` from ``ignored_region`` on, ``clipped``,
    ``ignored_regions`` (regions returned) and the kept rows per class name; ``kept`` gives each YOLO box's target
    id and clipped pixel box, in the same order (the ground-truth tracks).
    """
    boxes: list[tuple[int, float, float, float, float]] = []
    kept: list[tuple[int, int, int, int, int, int]] = []
    ignored: list[list[int]] = []
    counts: Counter = Counter()
    for r in rows:
        box = clip_box(r.left, r.top, r.width, r.height, width, height)
        if r.category == IGNORED_CATEGORY:
            counts["ignored_region"] += 1
            if box is not None:
                x1, y1, x2, y2 = box
                ignored.append([x1, y1, x2 - x1, y2 - y1])
                counts["ignored_regions"] += 1
            continue
        if r.category == OTHERS_CATEGORY or not 1 <= r.category <= len(CLASS_NAMES):
            counts["others"] += 1
            continue
        if r.score == 0:
            counts["score0"] += 1
            continue
        if box is None:
            counts["empty"] += 1
            continue
        x1, y1, x2, y2 = box
        if (x1, y1, x2, y2) != (r.left, r.top, r.left + r.width, r.top + r.height):
            counts["clipped"] += 1
        cls = r.category - 1
        counts[CLASS_NAMES[cls]] += 1
        boxes.append((cls, (x1 + x2) / 2 / width, (y1 + y2) / 2 / height, (x2 - x1) / width, (y2 - y1) / height))
        kept.append((r.target_id, cls, x1, y1, x2, y2))
    return FrameLabels(boxes, ignored, counts, kept)


def others_regions(rows: Iterable[AnnotationRow], width: int, height: int) -> list[list[int]]:
    """The category-11 ("others") boxes of one frame, clipped, as ``[left, top, width, height]``: the VisDrone-MOT
    toolkit treats them as ignored regions, like category 0 (``dropObjects.m``), so the track evaluation needs them."""
    out = []
    for r in rows:
        if r.category == OTHERS_CATEGORY:
            box = clip_box(r.left, r.top, r.width, r.height, width, height)
            if box is not None:
                out.append([box[0], box[1], box[2] - box[0], box[3] - box[1]])
    return out


def format_yolo(boxes: Iterable[tuple[int, float, float, float, float]]) -> str:
    """YOLO label text: one ``cls xc yc w h`` line per box, 6 decimals; ``""`` for no boxes."""
    return "".join(f"{c} {xc:.6f} {yc:.6f} {w:.6f} {h:.6f}\n" for c, xc, yc, w, h in boxes)

