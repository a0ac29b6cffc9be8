"""Stage mask_quality on the tiny dataset with hand-made masks whose every number can be computed by hand."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from pipeline import contracts
from pipeline.config import DataError

W, H = 128, 96  # the tiny frames; packed at imgsz 128: the packed size is the frame size


def _stats(root, split: str, seq: str, n: int) -> None:
    """Masks stats with the tiny background's true pan: a ground point moves -2 px per frame."""
    shift = lambda k: [[1.0, 0, -2.0 * k], [0, 1, 0], [0, 0, 1]]  # noqa: E731  H(t, t-k)
    frames = {}
    for t in range(1, n + 1):
        frames[str(t)] = {"size": [W, H], "proc_size": [W, H], **{
            name: ({"failed": False, "H": shift(k)} if t - k >= 1 else
                   {"failed": True, "reason": "missing_reference", "H": None})
            for name, k in (("short", 1), ("long", 5))}}
    f = contracts.mask_stats_path(root, split, seq)
    f.parent.mkdir(parents=True, exist_ok=True)
    f.write_text(json.dumps({"frames": frames}))


@pytest.fixture
def tiny(tmp_path, smoke_cfg):
    from fixtures.tiny import make_tiny_dataset, tiny_cfg

    make_tiny_dataset(tmp_path, imgsz=64)
    for f in (tmp_path / "raw").rglob("truth/*.json"):  # the mover's own speed: 1.5 px/frame (bin 1-2)
        doc = json.loads(f.read_text())
        doc["targets"]["1"]["speed_px_per_frame"] = {str(t): 1.5 for t in range(1, 7)}
        doc["targets"]["2"]["speed_px_per_frame"] = {str(t): 0.0 for t in range(1, 7)}
        f.write_text(json.dumps(doc))
    for split in ("train", "val"):
        for seq in ("uav0000000_00000_v", "uav0000001_00001_v"):
            _stats(tmp_path / "masks", split, seq, 6)
    cfg = tiny_cfg(smoke_cfg, tmp_path)
    cfg.train.imgsz = W
    cfg.evaluate.online_modes = ["cascade"]
    return cfg


def _write_kinds(cfg) -> None:
    """Packed PNGs of every kind with a hand-made mask: dual = the top half of the mover's box and a 10x10 block of
    background; short = the mover's box and its ghost of t-1 (8 px behind it, after the pan); long = both boxes;
    oracle = the mover's box; online = nothing set."""
    tracks = contracts.read_tracks(cfg.data.interim_dir, "val") | contracts.read_tracks(cfg.data.interim_dir, "train")
    for split in ("train", "val"):
        for r in contracts.read_manifest(cfg.data.interim_dir, split):
            mov, stat = tracks[(r.sequence, r.frame)]
            masks = {k: np.zeros((H, W), np.uint8) for k in (*contracts.pack_kinds(cfg), "online")}
            masks["dual"][mov.top:mov.top + 6, mov.left:mov.left + mov.width] = 255
            masks["dual"][0:10, 100:110] = 255
            masks["short"][mov.top:mov.top + mov.height, max(0, mov.left - 8):mov.left + mov.width] = 255
            for b in (mov, stat):
                masks["long"][b.top:b.top + b.height, b.left:b.left + b.width] = 255
            masks["oracle"][mov.top:mov.top + mov.height, mov.left:mov.left + mov.width] = 255
            stem = contracts.packed_stem(r.sequence, r.frame)
            folders = [(contracts.packed_dir(cfg.data.packed_dir, k), masks[k]) for k in contracts.pack_kinds(cfg)]
            if split == "val":  # every kind of the online front end: nothing set
                folders += [(contracts.online_packed(cfg.data.packed_dir, "cascade", k), masks["online"])
                            for k in contracts.mask_kinds(cfg)]
            for folder, m in folders:
                p = contracts.packed_image(folder, split, stem)
                p.parent.mkdir(parents=True, exist_ok=True)
                cv2.imwrite(str(p), np.dstack([np.zeros((H, W, 3), np.uint8), m]))


def test_hand_computed_quality(tiny):
    from pipeline.mask_quality import run

    _write_kinds(tiny)
    doc = run(tiny)
    assert json.loads(contracts.mask_quality_path(tiny.evaluate.metrics_dir).read_text()) == json.loads(json.dumps(doc))
    online = [f"online_cascade_{k}" for k in contracts.mask_kinds(tiny)]
    assert set(doc["kinds"]) == {*contracts.pack_kinds(tiny), *online} and "oracle" in doc["kinds"]
    assert set(doc["kinds"]["online_cascade_dual"]) == {"val"} and set(doc["kinds"]["dual"]) == {"train", "val"}
    dual = doc["kinds"]["dual"]["val"]
    # exactly half of every moving box (6 of its 12 rows): covered (>= 30 %), mean share 0.5
    assert dual["moving_boxes"] == 12 and dual["moving_covered"] == 1.0 and dual["moving_mean_cover"] == 0.5
    assert dual["speed"]["1_2"] == {"boxes": 12, "covered": 1.0, "mean_cover": 0.5}
    assert dual["speed"]["lt_1"] == {"boxes": 0, "covered": None, "mean_cover": None} and dual["speed_unknown"] == 0
    assert dual["static_boxes"] == 12 and dual["static_false_motion"] == 0.0 and dual["static_mean_cover"] == 0.0
    outside = W * H - 16 * 12 - 14 * 10  # the two boxes never overlap
    assert dual["background_fp"] == pytest.approx(100 / outside, abs=1e-6)
    assert dual["ghost_short"] == 0.0 and dual["ghost_long"] == 0.0
    # 6 frames per sequence, long interval 5: frames 1-5 have no t-5
    assert dual["frames"] == 12 and dual["frames_no_long_ref"] == pytest.approx(5 / 6, abs=1e-6)
    assert dual["moving_boxes_no_long_ref"] == pytest.approx(5 / 6, abs=1e-6)
    short = doc["kinds"]["short"]["val"]
    # the mover steps 6 px/frame in the image, the ground -2: its t-1 box lands 8 px behind it, 8 x 12 px outside
    # the box of t, all set in the short mask; the t-5 ghost (40 px behind) is not set
    assert short["ghost_short"] == 1.0 and short["ghost_long"] == 0.0
    assert short["background_fp"] > 0 and short["moving_mean_cover"] == 1.0
    long = doc["kinds"]["long"]["val"]
    assert long["static_false_motion"] == 1.0 and long["static_mean_cover"] == 1.0 and long["background_fp"] == 0.0
    oracle = doc["kinds"]["oracle"]["train"]
    assert oracle["moving_covered"] == 1.0 and oracle["static_false_motion"] == 0.0 and oracle["background_fp"] == 0.0
    online = doc["kinds"]["online_cascade_dual"]["val"]
    assert online["moving_covered"] == 0.0 and online["moving_mean_cover"] == 0.0


def test_missing_pack_and_old_state_file_are_clear_errors(tiny):
    from pipeline.mask_quality import run

    with pytest.raises(DataError, match=r"dvc repro pack@short"):
        run(tiny)
    f = contracts.motion_state_path(tiny.evaluate.motion_state_dir, "train")
    doc = json.loads(f.read_text())
    del doc["speeds"]
    f.write_text(json.dumps(doc))
    with pytest.raises(DataError, match="no per-box speeds"):
        run(tiny)
    assert contracts.speed_bin_keys([1.0, 2.0, 4.0]) == [("lt_1", "<1"), ("1_2", "1-2"), ("2_4", "2-4"),
                                                         ("ge_4", ">=4")]
    assert contracts.speed_bin_keys([0.5]) == [("lt_0p5", "<0.5"), ("ge_0p5", ">=0.5")]


def test_missing_or_incomplete_masks_stats_are_errors_not_empty(tiny):
    """Without the masks stage's stats the ghosts and the frames without a t-5 reference would go uncounted: a
    missing file, an unreadable one or one without a sampled frame's entry is a one-line error naming it."""
    from pipeline.mask_quality import run

    _write_kinds(tiny)
    f = contracts.mask_stats_path(tiny.masks.out_dir, "val", "uav0000001_00001_v")
    good = f.read_text()
    f.unlink()
    with pytest.raises(DataError, match=r"uav0000001_00001_v\.json: missing masks stats .*dvc repro masks"):
        run(tiny)
    f.write_text("{not json")
    with pytest.raises(DataError, match=r"unreadable masks stats"):
        run(tiny)
    doc = json.loads(good)
    del doc["frames"]["3"]
    f.write_text(json.dumps(doc))
    with pytest.raises(DataError, match=r"no entry for frame 3, a frame with masks; rerun `dvc repro masks`"):
        run(tiny)
