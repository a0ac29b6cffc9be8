"""Tests of the ingest stage on tiny generated VisDrone-VID layouts in tmp_path (and the real annotation files
in ../shared/data when present)."""
from __future__ import annotations

import csv
import json
import stat
import zipfile
from collections import Counter, defaultdict
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
import pytest

from pipeline.config import DataError
from pipeline.contracts import CLASS_NAMES, read_tracks
from pipeline.ingest import ingest_dataset, main, probe_frame
from pipeline.visdrone import (
    DROP_ORDER,
    AnnotationRow,
    convert_rows,
    parse_annotation_file,
    parse_annotation_text,
)

REPO = Path(__file__).resolve().parents[1]
REAL_ANN = REPO / ".." / "shared" / "data" / "visdrone-mot-testdev-annotations"
REAL_SIZES = {  # from shared/data/README.md
    "uav0000009_03358_v": (1360, 765),
    "uav0000119_02301_v": (1360, 765),
    "uav0000249_02688_v": (1344, 756),
    "uav0000370_00001_v": (2720, 1530),
}
NAMES = ["pedestrian", "people", "bicycle", "car", "van", "truck", "tricycle", "awning-tricycle", "bus", "motor"]


@lru_cache(maxsize=None)
def jpeg(w: int, h: int, value: int = 100) -> bytes:
    ok, buf = cv2.imencode(".jpg", np.full((h, w, 3), value, np.uint8), [cv2.IMWRITE_JPEG_QUALITY, 50])
    assert ok
    return buf.tobytes()


def make_seq(split_dir: Path, seq: str, frames, size=(64, 48), rows: str | None = "") -> None:
    """A sequence folder with uniform JPEG frames and (unless rows is None) its annotation file."""
    d = split_dir / "sequences" / seq
    d.mkdir(parents=True, exist_ok=True)
    (split_dir / "annotations").mkdir(parents=True, exist_ok=True)
    for n in frames:
        (d / f"{n:07d}.jpg").write_bytes(jpeg(*size))
    if rows is not None:
        (split_dir / "annotations" / f"{seq}.txt").write_text(rows)


# s1: 64x48, frames 1,2,3,5 (gap at 4). Lines are numbered for the error messages below.
S1_ROWS = (
    "1,1,10,10,20,10,1,4,0,0\n"     # 1 car, kept
    "1,2,0,0,64,48,1,1,0,0\n"       # 2 pedestrian, kept, full image
    "1,3,50,40,30,20,1,9,0,0\n"     # 3 bus, clipped to 50..64 x 40..48
    "2,4,5,5,10,10,0,0,0,0\n"       # 4 ignored region
    "2,5,5,5,10,10,1,11,0,0\n"      # 5 others
    "2,6,5,5,10,10,0,4,0,0\n"       # 6 score 0
    "3,7,70,10,5,5,1,10,0,0\n"      # 7 outside the image -> empty
    "3,8,-4,-2,8,6,1,10,1,2\n"      # 8 motor, clipped to 0..4 x 0..4
    "5,9,1,2,3,4,1,2,0,0\n"         # 9 people, kept
)
# s2: 32x32, frames 1,2
S2_ROWS = "1,1,0,0,16,16,1,3,0,0\n"  # bicycle


def make_dataset(root: Path, split: str = "train") -> Path:
    split_dir = root / f"VisDrone2019-VID-{split}"
    make_seq(split_dir, "s1", [1, 2, 3, 5], (64, 48), S1_ROWS)
    make_seq(split_dir, "s2", [1, 2], (32, 32), S2_ROWS)
    return split_dir


def read_manifest(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def read_labels(path: Path) -> list[list[float]]:
    return [[float(v) for v in line.split()] for line in path.read_text().splitlines()]


def leftovers(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "raw").mkdir()
    return tmp_path


# ------------------------------------------------------------------------------------------ layout / content


def test_layout_manifest_labels(work):
    make_dataset(work / "raw")
    summary = ingest_dataset("raw", "interim", ["train"])
    out = work / "interim" / "train"
    manifest = read_manifest(out / "manifest.csv")
    assert list(manifest[0]) == ["sequence", "frame", "image", "width", "height", "sampled"]
    assert {r["sampled"] for r in manifest} == {"1"}  # no data.sample_every: every frame is sampled
    assert [(r["sequence"], int(r["frame"])) for r in manifest] == [("s1", 1), ("s1", 2), ("s1", 3), ("s1", 5),
                                                                    ("s2", 1), ("s2", 2)]
    assert manifest[3]["image"] == "raw/VisDrone2019-VID-train/sequences/s1/0000005.jpg"  # gap kept, relative POSIX
    assert (manifest[0]["width"], manifest[0]["height"]) == ("64", "48")
    assert (manifest[4]["width"], manifest[4]["height"]) == ("32", "32")

    labels = out / "labels"
    assert sorted(p.name for p in (labels / "s1").iterdir()) == ["0000001.txt", "0000002.txt", "0000003.txt",
                                                                 "0000005.txt"]
    assert (labels / "s1" / "0000001.txt").read_text() == (
        "3 0.312500 0.312500 0.312500 0.208333\n"
        "0 0.500000 0.500000 1.000000 1.000000\n"
        "8 0.890625 0.916667 0.218750 0.166667\n"
    )
    assert (labels / "s1" / "0000002.txt").read_text() == ""  # only dropped rows: empty file
    assert (labels / "s1" / "0000003.txt").read_text() == "9 0.031250 0.041667 0.062500 0.083333\n"
    assert (labels / "s1" / "0000005.txt").read_text() == "1 0.039062 0.083333 0.046875 0.083333\n"
    assert (labels / "s2" / "0000002.txt").read_text() == ""

    assert json.loads((out / "ignored.json").read_text()) == {"s1": {"2": [[5, 5, 10, 10]]}, "s2": {}}

    disk = json.loads((work / "interim" / "summary.json").read_text())
    assert disk == summary
    assert disk["names"] == NAMES and disk["drop_order"] == list(DROP_ORDER)
    s = disk["splits"]["train"]
    assert s["sequences"] == 2 and s["frames"] == 6 and s["frames_without_boxes"] == 2
    assert s["rows"] == 10 and s["kept_total"] == 6 and s["clipped"] == 2
    assert s["kept"] == {**{n: 0 for n in NAMES}, "pedestrian": 1, "people": 1, "bicycle": 1, "car": 1, "bus": 1,
                         "motor": 1}
    assert s["dropped"] == {"bad_row": 0, "bad_frame": 0, "ignored_region": 1, "others": 1, "score0": 1, "empty": 1}
    assert s["rows"] == s["kept_total"] + sum(s["dropped"].values())
    assert s["ignored_regions"] == 1 and s["bad_items_total"] == 0 and s["bad_items"] == []
    assert leftovers(work) == []


def test_rerun_replaces_old_output(work):
    make_dataset(work / "raw")
    (work / "interim" / "stale").mkdir(parents=True)
    ingest_dataset("raw", "interim", ["train"])
    assert sorted(p.name for p in (work / "interim").iterdir()) == ["summary.json", "train"]
    assert leftovers(work) == []


def test_class_mapping():
    assert CLASS_NAMES == tuple(NAMES)
    rows = [AnnotationRow(1, c, 0, 0, 4, 4, 1, c, 0, 0) for c in range(1, 11)]
    boxes, ignored, counts, kept = convert_rows(rows, 8, 8)
    assert [b[0] for b in boxes] == list(range(10))
    assert all(counts[n] == 1 for n in NAMES) and ignored == []


def test_clipping_and_drop_order():
    R = AnnotationRow
    rows = [
        R(1, 1, -5, -5, 20, 20, 1, 4, 0, 0),   # clipped to 0..15
        R(1, 2, 90, 40, 20, 20, 1, 4, 0, 0),   # clipped to 90..100 x 40..50
        R(1, 3, 100, 0, 5, 5, 1, 4, 0, 0),     # right of the image: empty
        R(1, 4, 10, 10, 0, 5, 1, 4, 0, 0),     # zero width: empty
        R(1, 5, 200, 200, 5, 5, 0, 4, 0, 0),   # score 0 and empty: counted as score0 (earlier reason)
        R(1, 6, 200, 200, 5, 5, 0, 11, 0, 0),  # category 11 and score 0: counted as others
        R(1, 7, -10, 40, 30, 30, 0, 0, 0, 0),  # ignored region, clipped
        R(1, 8, 500, 500, 5, 5, 0, 0, 0, 0),   # ignored region outside: counted, not stored
    ]
    boxes, ignored, counts, kept = convert_rows(rows, 100, 50)
    assert [(c, round(xc * 100, 4), round(yc * 50, 4), round(w * 100, 4), round(h * 50, 4)) for c, xc, yc, w, h in boxes] \
        == [(3, 7.5, 7.5, 15, 15), (3, 95, 45, 10, 10)]
    assert ignored == [[0, 40, 20, 10]]
    assert kept == [(1, 3, 0, 0, 15, 15), (2, 3, 90, 40, 100, 50)]  # target ids and clipped pixel boxes
    assert counts == Counter({"car": 2, "clipped": 2, "empty": 2, "score0": 1, "others": 1, "ignored_region": 2,
                              "ignored_regions": 1})


def test_parse_tolerance(tmp_path):
    p = tmp_path / "a.txt"
    p.write_bytes(b"\xef\xbb\xbf1,0,1,2,3,4,1,4,0,0\r\n\r\n  2, 0, 1,2,3,4,1,4,0,0 ,\n\n")
    rows = parse_annotation_file(p)
    assert [(r.frame, r.line) for r in rows] == [(1, 1), (2, 3)]
    assert rows[1] == AnnotationRow(2, 0, 1, 2, 3, 4, 1, 4, 0, 0, line=3)


@pytest.mark.parametrize("line, what", [
    ("1,0,1,2,3,4,1,4,0", "got 9 fields"),
    ("1,0,1,2,3,4,1,4,0,0,7", "got 11 fields"),
    ("1,0,1,2,3,4,1,4,0,0,,", "got 12 fields"),
    ("1,0,a,2,3,4,1,4,0,0", "'left' is not an integer"),
    ("1,0,1.5,2,3,4,1,4,0,0", "'left' is not an integer"),
    ("frame,id,left,top,w,h,score,cat,trunc,occ", "'frame' is not an integer"),
    ("1,0,1,2,3,4,1,12,0,0", "category 12"),
    ("0,0,1,2,3,4,1,4,0,0", "frame 0"),
])
def test_parse_bad_rows(line, what):
    text = "1,0,1,2,3,4,1,4,0,0\n" + line + "\n"
    with pytest.raises(DataError, match=r"f\.txt:2: .*" + what + r".*--skip-bad"):
        parse_annotation_text(text, "f.txt")
    bad = []
    rows, n = parse_annotation_text(text, "f.txt", bad)
    assert len(rows) == 1 and n == 2 and [(b.kind, b.file, b.line) for b in bad] == [("bad_row", "f.txt", 2)]


def test_probe_frame(tmp_path):
    good = tmp_path / "good.jpg"
    good.write_bytes(jpeg(50, 30))
    assert probe_frame(good) == (50, 30)
    cut = tmp_path / "cut.jpg"
    cut.write_bytes(jpeg(50, 30)[:300])
    with pytest.raises(DataError, match="cut.jpg: truncated JPEG"):
        probe_frame(cut)


# --------------------------------------------------------------------------------------------- bad input


def _truncate(split: Path) -> None:
    p = split / "sequences/s1/0000002.jpg"
    p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2])


def _corrupt(split: Path) -> None:  # JPEG markers at both ends, garbage in between
    p = split / "sequences/s1/0000002.jpg"
    data = bytearray(p.read_bytes())
    data[2:-2] = bytes(range(256)) * ((len(data) - 4) // 256) + b"\x00" * ((len(data) - 4) % 256)
    p.write_bytes(bytes(data))


def _not_jpeg(split: Path) -> None:
    (split / "sequences/s1/0000002.jpg").write_text("not an image")


def _append(line: str):
    def f(split: Path) -> None:
        with open(split / "annotations/s1.txt", "a") as fh:
            fh.write(line + "\n")
    return f


BAD_CASES = {
    # case: (break the layout, message must match, bad item (kind, file suffix, line), manifest frames after skip)
    "missing_annotation": (lambda s: (s / "annotations/s2.txt").unlink(), r"s2\.txt: missing annotation file",
                           ("missing_annotation", "annotations/s2.txt", 0), 4),
    "truncated_frame": (_truncate, r"0000002\.jpg: truncated JPEG", ("bad_frame", "s1/0000002.jpg", 0), 5),
    "corrupt_frame": (_corrupt, r"0000002\.jpg: corrupt JPEG", ("bad_frame", "s1/0000002.jpg", 0), 5),
    "not_jpeg": (_not_jpeg, r"0000002\.jpg: not a JPEG", ("bad_frame", "s1/0000002.jpg", 0), 5),
    "wrong_columns": (_append("5,1,1,1,1,1,1,1,1"), r"s1\.txt:10: expected 10 comma-separated integers",
                      ("bad_row", "annotations/s1.txt", 10), 6),
    "non_number": (_append("5,1,1,x,1,1,1,1,1,1"), r"s1\.txt:10: field 'top' is not an integer",
                   ("bad_row", "annotations/s1.txt", 10), 6),
    "frame_without_image": (_append("4,1,1,1,1,1,1,1,1,1"), r"s1\.txt:10: annotation row for frame 4, but there "
                            r"is no image .*0000004\.jpg", ("frame_without_image", "annotations/s1.txt", 10), 6),
    "annotation_without_sequence": (lambda s: (s / "annotations/s9.txt").write_text(S2_ROWS),
                                    r"s9\.txt: annotation file without a sequence folder",
                                    ("annotation_without_sequence", "annotations/s9.txt", 0), 6),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_input(work, case):
    breaker, pattern, (kind, file_suffix, line), n_frames = BAD_CASES[case]
    split = make_dataset(work / "raw")
    breaker(split)
    (work / "old").mkdir()
    (work / "old" / "marker").write_text("previous output")
    with pytest.raises(DataError, match=pattern + r".*--skip-bad"):
        ingest_dataset("raw", "interim", ["train"])
    with pytest.raises(DataError, match=pattern):
        ingest_dataset("raw", "old", ["train"])
    assert not (work / "interim").exists()
    assert (work / "old" / "marker").read_text() == "previous output"  # an old output is left alone on failure
    assert leftovers(work) == []

    summary = ingest_dataset("raw", "interim", ["train"], skip_bad=True)
    s = summary["splits"]["train"]
    assert s["bad_items_total"] == 1
    item = s["bad_items"][0]
    assert item["kind"] == kind and item["file"].endswith(file_suffix) and item["line"] == line
    assert item["message"].startswith(item["file"])
    assert s["frames"] == n_frames == len(read_manifest(work / "interim/train/manifest.csv"))
    assert s["rows"] == s["kept_total"] + sum(s["dropped"].values())
    if kind == "bad_frame":  # the frame's rows (ignored, others, score 0) are dropped with it
        assert s["dropped"]["bad_frame"] == 3 and s["dropped"]["ignored_region"] == 0
        assert not (work / "interim/train/labels/s1/0000002.txt").exists()
    if kind in ("bad_row", "frame_without_image"):
        assert s["dropped"]["bad_row"] == 1
    assert json.loads((work / "interim/summary.json").read_text()) == summary


def _write_params(work: Path, **data) -> Path:
    """The composed paper profile (real VisDrone layout) with its data section pointed at ``work``."""
    from omegaconf import OmegaConf

    from conftest import composed

    cfg = composed("experiment=paper")
    for k, v in {"raw_dir": "raw", "interim_dir": "interim", "splits": ["train"], "skip_bad": False, "n_jobs": 1,
                 **data}.items():
        cfg.data[k] = v
    p = work / "params.yaml"
    OmegaConf.save(cfg, p)
    return p


def test_cli_skip_bad_flag(work, capsys):
    split = make_dataset(work / "raw")
    _append("4,1,1,1,1,1,1,1,1,1")(split)
    params = _write_params(work)
    assert main(["--params", str(params)]) == 2
    assert not (work / "interim").exists()
    assert main(["--params", str(params), "--skip-bad"]) == 0
    assert json.loads((work / "interim/summary.json").read_text())["splits"]["train"]["bad_items_total"] == 1
    assert main(["--params", str(params), "data.skip_bad=true", "data.interim_dir=other"]) == 0
    assert (work / "other/train/manifest.csv").is_file()
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0 and "--skip-bad" in capsys.readouterr().out


def test_no_data_error_lists_paths(work):
    with pytest.raises(DataError) as exc:
        ingest_dataset("raw", "interim", ["train", "val"])
    msg = str(exc.value)
    for split in ("train", "val"):
        assert f"raw/VisDrone2019-VID-{split}/" in msg and f"raw/VisDrone2019-VID-{split}.zip" in msg
    assert "https://github.com/VisDrone/VisDrone-Dataset" in msg and "Task 2" in msg
    assert "dvc repro synth" in msg and "python -m pipeline.synth" in msg
    assert not (work / "interim").exists()


def test_split_folder_without_annotations(work):
    (work / "raw/VisDrone2019-VID-train/sequences").mkdir(parents=True)
    with pytest.raises(DataError, match=r"VisDrone2019-VID-train: no annotations/ folder"):
        ingest_dataset("raw", "interim", ["train"])


# ------------------------------------------------------------------------------------------------------ zips


def _zip_tree(src: Path, zpath: Path, prefix: str) -> None:
    with zipfile.ZipFile(zpath, "w") as zf:
        for p in sorted(src.rglob("*")):
            if p.is_file():
                zf.write(p, prefix + p.relative_to(src).as_posix())


@pytest.mark.parametrize("prefix", ["VisDrone2019-VID-train/", ""])
def test_zip_extraction(work, prefix):
    make_dataset(work / "src")
    zpath = work / "raw" / "VisDrone2019-VID-train.zip"
    _zip_tree(work / "src" / "VisDrone2019-VID-train", zpath, prefix)
    summary = ingest_dataset("raw", "interim", ["train"])
    assert (work / "raw/VisDrone2019-VID-train/annotations/s1.txt").read_text() == S1_ROWS
    assert summary["splits"]["train"]["frames"] == 6
    assert read_manifest(work / "interim/train/manifest.csv")[0]["image"] == \
        "raw/VisDrone2019-VID-train/sequences/s1/0000001.jpg"
    assert leftovers(work / "raw") == []
    zpath.write_bytes(b"garbage")  # already extracted: the zip is not opened again
    assert ingest_dataset("raw", "interim", ["train"]) == summary


def _evil_symlink(zf: zipfile.ZipFile) -> None:
    info = zipfile.ZipInfo("VisDrone2019-VID-train/sequences/s1")
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    zf.writestr(info, "../../../outside")


@pytest.mark.parametrize("evil, what", [
    (lambda zf: zf.writestr("VisDrone2019-VID-train/../../evil.txt", "x"), "'..' component"),
    (lambda zf: zf.writestr("/tmp/evil-visdrone-ingest-test.txt", "x"), "absolute path"),
    (_evil_symlink, "symlink .* leaves the target folder"),
])
def test_malicious_zip_refused(work, evil, what):
    zpath = work / "raw" / "VisDrone2019-VID-train.zip"
    with zipfile.ZipFile(zpath, "w") as zf:
        zf.writestr("VisDrone2019-VID-train/annotations/s1.txt", S1_ROWS)
        evil(zf)
    with pytest.raises(DataError, match=r"VisDrone2019-VID-train\.zip: refusing to extract .*" + what):
        ingest_dataset("raw", "interim", ["train"])
    assert sorted(p.name for p in (work / "raw").iterdir()) == ["VisDrone2019-VID-train.zip"]
    assert not (work / "evil.txt").exists() and not Path("/tmp/evil-visdrone-ingest-test.txt").exists()
    assert not (work / "interim").exists()


def test_corrupt_zip(work):
    (work / "raw" / "VisDrone2019-VID-train.zip").write_bytes(b"PK not really")
    with pytest.raises(DataError, match=r"VisDrone2019-VID-train\.zip: not a readable zip file"):
        ingest_dataset("raw", "interim", ["train"])


# ------------------------------------------------------------------------------ real VisDrone annotation files


def independent_count(path: Path, w: int, h: int):
    """Count the raw rows of a VisDrone annotation file with plain csv, in the documented drop order."""
    kept, dropped, clipped = Counter(), Counter(), 0
    labels: dict[int, list[list[float]]] = defaultdict(list)
    ignored: dict[str, list[list[int]]] = defaultdict(list)
    with open(path, newline="") as fh:
        for rec in csv.reader(fh):
            if not rec:
                continue
            assert len(rec) == 10
            frame, _, left, top, bw, bh, score, cat, _, _ = (int(v) for v in rec)
            x1, y1, x2, y2 = max(left, 0), max(top, 0), min(left + bw, w), min(top + bh, h)
            empty = x2 <= x1 or y2 <= y1
            if cat == 0:
                dropped["ignored_region"] += 1
                if not empty:
                    ignored[str(frame)].append([x1, y1, x2 - x1, y2 - y1])
            elif cat == 11:
                dropped["others"] += 1
            elif score == 0:
                dropped["score0"] += 1
            elif empty:
                dropped["empty"] += 1
            else:
                kept[NAMES[cat - 1]] += 1
                clipped += (x1, y1, x2, y2) != (left, top, left + bw, top + bh)
                labels[frame].append([cat - 1, (x1 + x2) / 2 / w, (y1 + y2) / 2 / h, (x2 - x1) / w, (y2 - y1) / h])
    return kept, dropped, clipped, labels, dict(ignored)


def _check_real(work: Path, sizes: dict[str, tuple[int, int]]) -> dict:
    split = work / "raw" / "VisDrone2019-VID-val"
    max_frame = {}
    for seq, (w, h) in sizes.items():
        ann = REAL_ANN / f"{seq}.txt"
        with open(ann, newline="") as fh:
            max_frame[seq] = max(int(r[0]) for r in csv.reader(fh) if r)
        make_seq(split, seq, range(1, max_frame[seq] + 1), (w, h), ann.read_text())
    summary = ingest_dataset("raw", "interim", ["val"], n_jobs=2)["splits"]["val"]
    out = work / "interim" / "val"
    manifest = read_manifest(out / "manifest.csv")
    ignored_out = json.loads((out / "ignored.json").read_text())

    kept, dropped, clipped, rows, frames_wo = Counter(), Counter(), 0, 0, 0
    for seq, (w, h) in sizes.items():
        k, d, c, labels, ign = independent_count(REAL_ANN / f"{seq}.txt", w, h)
        kept += k
        dropped += d
        clipped += c
        rows += sum(k.values()) + sum(d.values())
        assert ignored_out[seq] == ign
        seq_rows = [r for r in manifest if r["sequence"] == seq]
        assert [int(r["frame"]) for r in seq_rows] == list(range(1, max_frame[seq] + 1))
        assert all((int(r["width"]), int(r["height"])) == (w, h) for r in seq_rows)
        for n in range(1, max_frame[seq] + 1):
            got = read_labels(out / "labels" / seq / f"{n:07d}.txt")
            want = labels.get(n, [])
            assert len(got) == len(want), (seq, n)
            frames_wo += not want
            if want:
                np.testing.assert_allclose(np.array(got), np.array(want), atol=6e-7, err_msg=f"{seq} frame {n}")
    assert summary["kept"] == {n: kept[n] for n in NAMES}
    assert summary["dropped"] == {r: dropped[r] for r in DROP_ORDER}
    assert summary["clipped"] == clipped
    assert summary["rows"] == rows == summary["kept_total"] + sum(summary["dropped"].values())
    assert summary["frames"] == len(manifest) == sum(max_frame.values())
    assert summary["frames_without_boxes"] == frames_wo
    assert summary["sequences"] == len(sizes) and summary["bad_items_total"] == 0
    assert summary["ignored_regions"] == sum(len(v) for s in ignored_out.values() for v in s.values())
    # the ground-truth tracks: one row per kept box, per frame in label-row order, with the annotation's target ids
    tracks = read_tracks(work / "interim", "val")
    assert sum(len(v) for v in tracks.values()) == summary["kept_total"]
    seq = next(iter(sizes))
    frame = max(tracks, key=lambda k: len(tracks[k]) if k[0] == seq else -1)[1]
    w, h = sizes[seq]
    got = read_labels(out / "labels" / seq / f"{frame:07d}.txt")
    for lab, tb in zip(got, tracks[(seq, frame)]):
        assert lab[0] == tb.cls and abs(lab[1] * w - (tb.left + tb.width / 2)) < 1e-3
    rows = [[int(v) for v in r] for r in csv.reader(open(REAL_ANN / f"{seq}.txt")) if r]
    want_ids = sorted(r[1] for r in rows if r[0] == frame and 1 <= r[7] <= 10 and r[6] != 0
                      and min(r[2] + r[4], w) > max(r[2], 0) and min(r[3] + r[5], h) > max(r[3], 0))
    assert sorted(tb.target_id for tb in tracks[(seq, frame)]) == want_ids
    return summary


needs_real = pytest.mark.skipif(
    not REAL_ANN.is_dir(), reason=f"real VisDrone annotations not found at {REAL_ANN} (shared/ is not in this checkout)"
)


@needs_real
def test_real_annotations_at_real_size(work):
    s = _check_real(work, REAL_SIZES)
    assert s["dropped"]["ignored_region"] > 0 and s["dropped"]["score0"] == 0  # score 0 rows are all category 0
    assert s["kept_total"] > 20000


@needs_real
def test_real_annotations_clipped_to_smaller_frames(work):
    # the real rows of the 2720x1530 sequence on frames of a quarter of the area: many boxes clipped or emptied
    s = _check_real(work, {"uav0000370_00001_v": (1360, 765)})
    assert s["clipped"] > 0 and s["dropped"]["empty"] > 0


# ------------------------------------------------------------------------------------------------ sampling


def test_sample_every_marks_every_kth_frame_from_a_per_sequence_phase(work):
    """data.sample_every: every k-th frame of each sequence is sampled, at a phase drawn per (seed, split,
    sequence); every frame stays in the manifest (the masks' references, tracking)."""
    from pipeline import contracts

    split_dir = work / "raw" / "VisDrone2019-VID-train"
    for seq in ("a", "b", "c", "d"):
        make_seq(split_dir, seq, range(1, 21), size=(16, 16))
    summary = ingest_dataset("raw", "interim", ["train"], sample_every={"train": 4}, seed=3)
    rows = contracts.read_manifest(work / "interim", "train")
    assert len(rows) == 80 and summary["splits"]["train"]["frames"] == 80
    phases = set()
    for seq, seq_rows in contracts.by_sequence(rows).items():
        picked = [r.frame for r in seq_rows if r.sampled]
        phase = contracts.sample_phase(3, "train", seq, 4)
        assert picked == list(range(1 + phase, 21, 4))  # every 4th, from the sequence's own phase
        phases.add(phase)
    assert summary["splits"]["train"]["frames_sampled"] == sum(r.sampled for r in rows) == 20
    # the phase depends on the seed and the sequence, not on a fixed start (which would favour or avoid frames 1-5)
    assert len(phases) > 1
    assert contracts.sample_phase(3, "train", "a", 1) == 0 and contracts.is_sampled(7, 0, 1)


def test_sample_phase_is_uniform_over_sequences():
    """Over many sequences the phase is near-uniform: the sample keeps each frame position's share (a frame in 1..5
    is sampled about 5/k of the time per sequence, as its share in the whole sequence)."""
    from pipeline.contracts import sample_phase

    counts = Counter(sample_phase(0, "train", f"seq{i}", 10) for i in range(5000))
    assert set(counts) == set(range(10))
    assert max(counts.values()) / min(counts.values()) < 1.25


def test_sample_every_below_one_is_a_config_error(work):
    from pipeline.config import ConfigError

    make_dataset(work / "raw")
    with pytest.raises(ConfigError, match=r"data.sample_every.train"):
        ingest_dataset("raw", "interim", ["train"], sample_every={"train": 0})
    assert not (work / "interim").exists()


def test_manifest_without_sampled_column_reads_as_all_sampled(tmp_path):
    from pipeline import contracts

    path = contracts.manifest_path(tmp_path, "val")
    path.parent.mkdir(parents=True)
    path.write_text("sequence,frame,image,width,height\ns,1,a.jpg,8,8\n")
    assert [r.sampled for r in contracts.read_manifest(tmp_path, "val")] == [True]
    path.write_text("sequence,frame,image,width,height,sampled\ns,1,a.jpg,8,8,2\n")
    with pytest.raises(DataError, match=r"manifest.csv:2: .*sampled"):
        contracts.read_manifest(tmp_path, "val")
