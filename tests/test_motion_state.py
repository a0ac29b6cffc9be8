"""Stage motion_state: the synthetic truth, and the homography estimate on hand-made tracks with a known camera."""
from __future__ import annotations

import json

import numpy as np
import pytest

from pipeline import contracts
from pipeline.contracts import MOVING, STATIC, UNKNOWN, TrackBox
from pipeline.motion_state import estimate_states, run


def _stats(H_by_frame: dict[int, np.ndarray], size=(200, 100), proc=(200, 100)) -> dict:
    return {str(t): {"size": list(size), "proc_size": list(proc),
                     "long": {"failed": H is None, "H": None if H is None else H.tolist()}}
            for t, H in H_by_frame.items()}


def test_estimate_removes_the_camera_motion():
    """The camera pans 3 px/frame: a parked car moves 3 px/frame in the image but 0 after compensation; a car driving
    1 px/frame against the pan is moving; a track seen only once is unknown."""
    k = 5
    T = np.array([[1.0, 0, 3.0 * k], [0, 1, 0], [0, 0, 1]])  # H(t, t-5): the background shifted by 15 px
    tracks = {}
    for t in (1, 6):
        shift = 3.0 * (t - 1)
        tracks[("s", t)] = [TrackBox("s", t, 1, 3, int(20 + shift), 10, 10, 8),       # parked
                            TrackBox("s", t, 2, 3, int(60 + shift + t - 1), 40, 10, 8)]  # driving 1 px/frame
    tracks[("s", 6)].append(TrackBox("s", 6, 3, 0, 150, 50, 4, 8))  # seen once
    st = estimate_states(tracks, {"s": _stats({6: T, 11: T})}, k, threshold=0.5)
    assert st[("s", 6)] == [STATIC, MOVING, UNKNOWN]
    assert st[("s", 1)] == [STATIC, MOVING]  # no frame -4: the pair (6, 1) is used instead
    # where the pair (t, t-k) failed, the pair (t+k, t) is used; with neither the box is unknown
    tracks[("s", 11)] = [TrackBox("s", 11, 1, 3, 20 + 30, 10, 10, 8)]
    st = estimate_states(tracks, {"s": _stats({6: None, 11: T})}, k, 0.5)
    assert st[("s", 6)][:2] == [STATIC, UNKNOWN] and st[("s", 1)] == [UNKNOWN, UNKNOWN]


def test_estimate_scales_an_h_of_the_processing_resolution():
    """H estimated at half size (masks.max_side) is conjugated back to frame pixels."""
    k = 5
    half = np.array([[1.0, 0, 5.0], [0, 1, 0], [0, 0, 1]])  # 5 px at half size = 10 px at frame size
    tracks = {("s", 1): [TrackBox("s", 1, 1, 3, 20, 10, 10, 8)], ("s", 6): [TrackBox("s", 6, 1, 3, 30, 10, 10, 8)]}
    st = estimate_states(tracks, {"s": _stats({6: half}, size=(400, 200), proc=(200, 100))}, k, 0.5)
    assert st[("s", 6)] == [STATIC]


def test_stage_uses_the_truth_and_reports_the_estimate_agreement(tmp_path, smoke_cfg):
    from fixtures.tiny import make_tiny_dataset, tiny_cfg

    make_tiny_dataset(tmp_path, imgsz=64)
    cfg = tiny_cfg(smoke_cfg, tmp_path)  # runs the stage
    doc = contracts.read_motion_state(cfg.evaluate.motion_state_dir, "val")
    assert doc["method"] == "truth" and doc["counts"] == {"moving": 12, "static": 12, "unknown": 0}
    assert all(v == [MOVING, STATIC] for v in doc["frames"].values())
    assert doc["estimate_agreement"] is None  # the tiny dataset has no masks stats: nothing to compare
    # without truth files the stage falls back to the estimate
    for f in (tmp_path / "raw").rglob("truth/*.json"):
        f.unlink()
    assert run(cfg)["val"]["method"] == "homography"


def test_unknown_target_in_truth_is_a_clear_error(tmp_path, smoke_cfg):
    from fixtures.tiny import make_tiny_dataset, tiny_cfg
    from pipeline.config import DataError

    make_tiny_dataset(tmp_path, imgsz=64)
    cfg = tiny_cfg(smoke_cfg, tmp_path)
    f = next((tmp_path / "raw").rglob("truth/*.json"))
    doc = json.loads(f.read_text())
    del doc["targets"]["2"]
    f.write_text(json.dumps(doc))
    with pytest.raises(DataError, match="no truth for target 2"):
        run(cfg)


def test_stage_keeps_the_sampled_frames_only(tmp_path, smoke_cfg):
    """The counts (which the report prints) cover the scored frames, the sampled ones; every frame keeps its states
    (mask_quality reads the states at t-k)."""
    from fixtures.tiny import make_tiny_dataset, tiny_cfg

    make_tiny_dataset(tmp_path, imgsz=64)
    cfg = tiny_cfg(smoke_cfg, tmp_path)
    rows = contracts.read_manifest(cfg.data.interim_dir, "val")
    keep = {(r.sequence, r.frame) for r in rows[::3]}
    rows = [contracts.FrameRow(r.sequence, r.frame, r.image, r.width, r.height, (r.sequence, r.frame) in keep)
            for r in rows]
    contracts.manifest_path(cfg.data.interim_dir, "val").write_text(contracts.manifest_text(rows))
    doc = run(cfg)["val"]
    assert set(doc["frames"]) == {f"{r.sequence}/{r.frame}" for r in rows} and len(keep) < len(rows)
    assert doc["counts"] == {"moving": len(keep), "static": len(keep), "unknown": 0}
