"""Stage oracle_masks: the true moving boxes rasterised in the masks' layout, packed as one more kind; the online
paths refuse a model trained on them."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from pipeline import contracts
from pipeline.config import DataError
from pipeline.contracts import MOVING, STATIC, UNKNOWN, TrackBox


def test_rasterise_sets_exactly_the_moving_boxes():
    from pipeline.oracle_masks import rasterise

    boxes = [TrackBox("s", 1, 1, 3, 2, 1, 4, 3), TrackBox("s", 1, 2, 3, 10, 5, 3, 3),
             TrackBox("s", 1, 3, 3, 14, 6, 5, 5)]  # moving, static, moving and cut by the frame's edge
    m = rasterise(boxes, [MOVING, STATIC, MOVING], 8, 16)
    assert m.dtype == np.uint8 and set(np.unique(m)) == {0, 255}
    assert (m[1:4, 2:6] == 255).all() and np.count_nonzero(m) == 12 + 2 * 2
    assert (m[5:8, 10:13] == 0).all()  # the static box
    assert not rasterise(boxes, [UNKNOWN, UNKNOWN, STATIC], 8, 16).any()  # unknown is not "moving"


@pytest.fixture
def tiny(tmp_path, smoke_cfg):
    from fixtures.tiny import make_tiny_dataset, tiny_cfg

    make_tiny_dataset(tmp_path, imgsz=64)
    cfg = tiny_cfg(smoke_cfg, tmp_path)
    cfg.evaluate.oracle_masks_dir = str(tmp_path / "oracle_masks")
    return cfg


def test_stage_writes_the_masks_layout_and_pack_packs_it(tiny, tmp_path):
    from pipeline.oracle_masks import run
    from pipeline.pack import pack

    counts = run(tiny)
    assert counts["val"] == {"frames": 12, "frames_with_motion": 12, "moving_boxes": 12}
    root = contracts.mask_root(tiny, "oracle")
    assert root == tmp_path / "oracle_masks" and contracts.mask_root(tiny, "dual") == tmp_path / "masks"
    tracks = contracts.read_tracks(tiny.data.interim_dir, "val")
    for (seq, frame), boxes in tracks.items():
        m = contracts.read_mask(contracts.mask_path(root, "oracle", "val", seq, frame), 96, 128)
        mov = boxes[0]  # target 1 moves, target 2 is parked (the truth files)
        assert (m[mov.top:mov.top + mov.height, mov.left:mov.left + mov.width] == 255).all()
        assert np.count_nonzero(m) == mov.width * mov.height
    # a stale file (a frame no longer in the manifest) is removed on the next run
    stale = contracts.mask_path(root, "oracle", "val", "gone", 1)
    stale.parent.mkdir(parents=True)
    cv2.imwrite(str(stale), np.zeros((96, 128), np.uint8))
    run(tiny)
    assert not stale.exists()
    out = pack(tiny, "oracle")
    assert out == tmp_path / "packed" / "oracle" and (out / "dataset.yaml").is_file()
    img = cv2.imread(str(next((out / "images" / "val").glob("*.png"))), cv2.IMREAD_UNCHANGED)
    assert img.shape == (48, 64, 4) and img[..., 3].max() == 255


def test_a_state_file_that_does_not_match_the_tracks_is_a_clear_error(tiny):
    import json

    from pipeline.oracle_masks import run

    f = contracts.motion_state_path(tiny.evaluate.motion_state_dir, "train")
    doc = json.loads(f.read_text())
    key = next(iter(doc["frames"]))
    doc["frames"][key] = [1]
    f.write_text(json.dumps(doc))
    with pytest.raises(DataError, match="rerun `dvc repro motion_state`"):
        run(tiny)


def test_online_paths_refuse_an_oracle_model(caplog):
    from pipeline.stream import resolve_mask_kind

    with pytest.raises(DataError, match="not deployable"):
        resolve_mask_kind(None, "oracle", 4, Path("dual_mga_oracle.pt"))
    with pytest.raises(DataError, match="no ground truth online"):
        contracts.refuse_oracle("oracle", "track: variant 'dual_mga_oracle'")
    contracts.refuse_oracle("dual", "x")  # every other kind passes
    contracts.refuse_oracle(None, "x")
    from pipeline.yolo.record import InputRecord, RecordError

    assert InputRecord(4, "oracle").mask_kind == "oracle"  # recorded and read back, so that the stream can refuse it
    with pytest.raises(RecordError, match="mask kind"):
        InputRecord(4, "not a name")
