"""pack stage: 4-channel PNGs, labels, dataset yaml; idempotent, pruning, clear errors on bad masks."""
from __future__ import annotations

import csv
import os
from pathlib import Path

import cv2
import numpy as np
import pytest
from omegaconf import OmegaConf

from pipeline.config import DataError
from pipeline.contracts import pack_arrays, pad_fill, target_size
from pipeline.pack import STATE_DIRNAME, main, pack

FW, FH = 160, 90  # frame size of the fake ingest output
IMGSZ = 64


def _fake_inputs(cfg, root: Path, frames: dict[str, list[int]] | None = None, kind: str = "dual") -> None:
    """Fake ingest + masks output for the train and val splits: JPEG frames, labels, 0/255 masks, manifests."""
    frames = frames or {"train": [1, 2, 3], "val": [1, 2]}
    rng = np.random.default_rng(0)
    for split, numbers in frames.items():
        split_dir = Path(cfg.data.interim_dir) / split
        rows = []
        for f in numbers:
            seq = f"seq_{split}"
            img = rng.integers(0, 256, (FH, FW, 3), dtype=np.uint8)
            img_path = root / "raw" / split / seq / f"{f:07d}.jpg"
            img_path.parent.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(img_path), img)
            lbl = split_dir / "labels" / seq / f"{f:07d}.txt"
            lbl.parent.mkdir(parents=True, exist_ok=True)
            lbl.write_text(f"{f % 10} 0.500000 0.500000 0.200000 0.300000\n")
            mask = np.zeros((FH, FW), np.uint8)
            mask[20:50, 40:100] = 255
            mpath = Path(cfg.masks.out_dir) / kind / split / seq / f"{f:07d}.png"
            mpath.parent.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(mpath), mask)
            rows.append({"sequence": seq, "frame": f, "image": str(img_path), "width": FW, "height": FH})
        with (split_dir / "manifest.csv").open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=["sequence", "frame", "image", "width", "height"])
            w.writeheader()
            w.writerows(rows)


@pytest.fixture
def cfg(smoke_cfg, tmp_path: Path):
    smoke_cfg.train.imgsz = IMGSZ
    _fake_inputs(smoke_cfg, tmp_path)
    return smoke_cfg


def _mtimes(out: Path) -> dict[str, int]:
    return {str(p.relative_to(out)): p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.name != "dataset.yaml"}


def test_target_size_and_pack_arrays():
    assert target_size(1344, 756, 640) == (640, 360)
    assert target_size(90, 160, 64) == (36, 64)
    frame = np.full((90, 160, 3), 7, np.uint8)
    mask = np.zeros((90, 160), np.uint8)
    mask[:, :80] = 255
    out = pack_arrays(frame, mask, 64)
    assert out.shape == (36, 64, 4) and out.dtype == np.uint8
    assert np.all(out[..., :3] == 7)
    assert out[0, 0, 3] == 255 and out[0, -1, 3] == 0


def test_pack_writes_4_channel_pngs_labels_and_yaml(cfg, tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    out = pack(cfg, "dual", out_root=tmp_path / "packed")
    assert out == tmp_path / "packed" / "dual"
    pngs = sorted((out / "images" / "train").glob("*.png"))
    assert [p.name for p in pngs] == [f"seq_train_{f:07d}.png" for f in (1, 2, 3)]
    im = cv2.imread(str(pngs[0]), cv2.IMREAD_UNCHANGED)
    assert im.shape == (36, 64, 4)  # long side = train.imgsz
    assert set(np.unique(im[..., 3])) >= {0, 255}
    src = cv2.imread(str(tmp_path / "raw" / "train" / "seq_train" / "0000001.jpg"))
    np.testing.assert_array_equal(im[..., :3], cv2.resize(src, (64, 36), interpolation=cv2.INTER_AREA))
    assert (out / "labels" / "val" / "seq_val_0000002.txt").read_text().startswith("2 0.5")

    doc = OmegaConf.to_container(OmegaConf.load(out / "dataset.yaml"))
    assert doc["channels"] == 4 and doc["pad_fill"] == pad_fill(4) == [114, 114, 114, 0]
    assert doc["names"][0] == "pedestrian" and len(doc["names"]) == 10
    assert doc["train"] == "images/train" and "path" not in doc

    # ultralytics resolves the split paths against the yaml's folder from any working directory
    from pipeline.yolo import ensure_offline

    ensure_offline()
    from ultralytics.data.utils import check_det_dataset

    monkeypatch.chdir(tmp_path / "raw")
    data = check_det_dataset(str(out / "dataset.yaml"))
    assert Path(data["train"]) == (out / "images" / "train").resolve()
    assert data["channels"] == 4 and data["nc"] == 10
    assert not (tmp_path / "packed" / "dual" / STATE_DIRNAME).exists()  # the state is outside the DVC output


def test_pack_is_idempotent_incremental_and_prunes(cfg, tmp_path: Path):
    out = pack(cfg, "dual", out_root=tmp_path / "packed")
    before = _mtimes(out)
    yaml_text = (out / "dataset.yaml").read_text()
    pack(cfg, "dual", out_root=tmp_path / "packed")
    assert _mtimes(out) == before  # nothing rewritten
    assert (out / "dataset.yaml").read_text() == yaml_text

    # a changed mask repacks exactly that frame
    mpath = Path(cfg.masks.out_dir) / "dual" / "train" / "seq_train" / "0000002.png"
    cv2.imwrite(str(mpath), np.zeros((FH, FW), np.uint8))
    os.utime(mpath, ns=(1, 10**18))
    pack(cfg, "dual", out_root=tmp_path / "packed")
    after = _mtimes(out)
    changed = {k for k in after if after[k] != before.get(k)}
    assert changed == {"images/train/seq_train_0000002.png", "labels/train/seq_train_0000002.txt"}
    assert cv2.imread(str(out / "images/train/seq_train_0000002.png"), cv2.IMREAD_UNCHANGED)[..., 3].max() == 0

    # a frame dropped from the manifest is pruned; an ultralytics label cache in the output is removed
    (out / "labels" / "train.cache").write_bytes(b"x")
    _fake_inputs(cfg, tmp_path, frames={"train": [1, 2], "val": [1, 2]})
    pack(cfg, "dual", out_root=tmp_path / "packed")
    assert sorted(p.name for p in (out / "images" / "train").iterdir()) == ["seq_train_0000001.png", "seq_train_0000002.png"]
    assert not (out / "labels" / "train.cache").exists()

    # a new pack parameter repacks everything
    cfg.train.imgsz = 32
    pack(cfg, "dual", out_root=tmp_path / "packed")
    assert cv2.imread(str(out / "images/val/seq_val_0000001.png"), cv2.IMREAD_UNCHANGED).shape == (18, 32, 4)


@pytest.mark.parametrize(
    "damage, match",
    [
        ("missing", "motion mask missing"),
        ("corrupt", "unreadable or corrupt"),
        ("size", "mask is 80x45 but the frame is 160x90"),
        ("rgb", "single-channel"),
        ("values", "other than 0 and 255"),
    ],
)
def test_bad_masks_give_clear_errors(cfg, tmp_path: Path, damage: str, match: str):
    mpath = Path(cfg.masks.out_dir) / "dual" / "val" / "seq_val" / "0000002.png"
    if damage == "missing":
        mpath.unlink()
    elif damage == "corrupt":
        mpath.write_bytes(b"\x89PNG\r\n\x1a\n not really")
    elif damage == "size":
        cv2.imwrite(str(mpath), np.zeros((45, 80), np.uint8))
    elif damage == "rgb":
        cv2.imwrite(str(mpath), np.zeros((FH, FW, 3), np.uint8))
    else:
        cv2.imwrite(str(mpath), np.full((FH, FW), 7, np.uint8))
    with pytest.raises(DataError, match=match) as exc:
        pack(cfg, "dual", out_root=tmp_path / "packed")
    assert str(mpath) in str(exc.value) and "dvc repro masks" in str(exc.value)
    assert not (tmp_path / "packed" / "dual" / "dataset.yaml").exists()  # an incomplete pack has no yaml


def test_cli_reports_errors_in_one_line(cfg, tmp_path: Path, caplog: pytest.LogCaptureFixture, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the CLI writes data/packed/ under the working directory
    params = tmp_path / "params.yaml"
    params.write_text(OmegaConf.to_yaml(cfg))
    (Path(cfg.masks.out_dir) / "short").mkdir()  # no short masks at all
    assert main(["--params", str(params), "--kind", "short"]) == 2
    assert "motion mask missing" in caplog.text


def test_pack_packs_only_the_sampled_frames(cfg, tmp_path: Path):
    """Only the manifest's sampled frames (data.sample_every) are packed; a frame that stops being sampled is pruned."""
    from pipeline import contracts

    def mark(split: str, keep: set[int]) -> None:
        rows = contracts.read_manifest(cfg.data.interim_dir, split)
        rows = [contracts.FrameRow(r.sequence, r.frame, r.image, r.width, r.height, r.frame in keep) for r in rows]
        contracts.manifest_path(cfg.data.interim_dir, split).write_text(contracts.manifest_text(rows))

    mark("train", {1, 3})
    mark("val", {2})
    out = pack(cfg, "dual", out_root=tmp_path / "packed")
    names = lambda split: sorted(p.name for p in (out / "images" / split).glob("*.png"))  # noqa: E731
    assert names("train") == ["seq_train_0000001.png", "seq_train_0000003.png"]
    assert names("val") == ["seq_val_0000002.png"]
    assert sorted(p.name for p in (out / "labels" / "train").glob("*.txt")) == ["seq_train_0000001.txt",
                                                                             "seq_train_0000003.txt"]
    mark("train", {3})
    pack(cfg, "dual", out_root=tmp_path / "packed")
    assert names("train") == ["seq_train_0000003.png"]
