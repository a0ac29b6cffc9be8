"""Tracking: ultralytics' trackers with our homography as BoT-SORT's GMC, the TrackEval wiring, synthetic ids."""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from track_helpers import OracleDetector, gt_boxes, iou, read_rows, synthetic_sequence, write_frames


# ------------------------------------------------------------------------------------------------ the affine from H
def test_local_affine_is_exact_at_the_point_and_its_jacobian():
    from pipeline.yolo.track import local_affine

    H = np.array([[1.02, 0.03, 5.0], [-0.02, 0.99, -3.0], [2e-4, -1e-4, 1.0]])
    x, y = 410.0, 230.0
    A = local_affine(H, x, y)
    p = H @ [x, y, 1]
    assert np.allclose(A @ [x, y, 1], p[:2] / p[2], atol=1e-9)
    eps = 1e-3
    def h(u, v):  # noqa: E306
        q = H @ [u, v, 1]
        return q[:2] / q[2]
    J = np.stack([(h(x + eps, y) - h(x - eps, y)) / (2 * eps), (h(x, y + eps) - h(x, y - eps)) / (2 * eps)], 1)
    assert np.allclose(A[:, :2], J, atol=1e-6)
    # one affine for the whole frame would be off at a far track; the local one is not
    far = local_affine(H, 0.0, 0.0)
    assert np.abs(far @ [x, y, 1] - p[:2] / p[2]).max() > 1.0


def test_homography_to_frame_rescales():
    from pipeline.yolo.track import homography_to_frame

    H = np.array([[1, 0, 4.0], [0, 1, -2.0], [0, 0, 1]])  # translation at half resolution
    Hf = homography_to_frame(H, (100, 200), (200, 400))
    assert np.allclose(Hf, [[1, 0, 8.0], [0, 1, -4.0], [0, 0, 1]])


def test_our_homography_keeps_an_id_that_bytetrack_loses():
    """A 10 px box whose camera shifts it by 15 px: no IoU with its prediction, unless H moves the prediction."""
    from pipeline.yolo.infer import Detections
    from pipeline.yolo.track import Tracker

    def det(x):
        return Detections(np.array([[x, 50, x + 10, 60]], np.float32), np.array([0.9], np.float32),
                          np.array([3], np.int64))

    frame = np.zeros((120, 160, 3), np.uint8)
    H = np.array([[1, 0, 15.0], [0, 1, 0], [0, 0, 1]])
    ours, byte = Tracker("botsort"), Tracker("bytetrack")
    a1, b1 = ours.update(det(20), frame, None), byte.update(det(20), frame)
    assert a1.ids.tolist() == [1] and b1.ids.tolist() == [1]
    a2, b2 = ours.update(det(35), frame, H), byte.update(det(35), frame)
    assert a2.ids.tolist() == [1] and np.allclose(a2.boxes[0], [35, 50, 45, 60], atol=1.0)
    assert 1 not in b2.ids.tolist()  # ByteTrack has no camera-motion compensation: the track is lost


# --------------------------------------------------------------------------------------- the stream with tracking
@pytest.fixture(scope="module")
def seq_env(tmp_path_factory):
    seq = synthetic_sequence(seed=0, frames=24)
    folder = write_frames(seq, tmp_path_factory.mktemp("trackseq") / "frames")
    return seq, folder


def _stream_cfg():
    from omegaconf import OmegaConf

    from pipeline.compose import compose_params

    cfg = OmegaConf.create(compose_params(["experiment=smoke"]))
    cfg.masks.min_inliers = 8
    return cfg


def test_stream_track_ids_persist_across_frames(seq_env, tmp_path):
    """`--track botsort --save-txt`: on a synthetic sequence with camera motion, the rows matched to one target
    carry one id over at least 10 frames (oracle detections: this measures the tracker and its compensation)."""
    from pipeline.stream import run_stream

    seq, folder = seq_env
    gt = gt_boxes(seq)
    s = run_stream(folder, "oracle", _stream_cfg(), save_txt=tmp_path / "t.txt", track="botsort", progress=False,
                   detector=OracleDetector(gt), conf=0.1)
    assert s["tracker"] == "botsort" and s["frontend"] and not s["mask_fed"]
    rows = read_rows(tmp_path / "t.txt")
    assert rows and all(len(r) == 10 and r[1] >= 1 for r in rows)
    by_frame = defaultdict(list)
    for r in rows:
        by_frame[int(r[0])].append(r)
    visible = defaultdict(list)
    for f, boxes in gt.items():
        for tid, _c, *b in boxes:
            visible[tid].append((f, b))
    checked = 0
    for tid, seen in visible.items():
        if len(seen) < 12:
            continue
        ids = []
        for f, b in seen[2:]:  # a new track is confirmed on its second frame
            m = [r for r in by_frame[f] if iou(b, [r[2], r[3], r[2] + r[4], r[3] + r[5]]) >= 0.5]
            if m:
                ids.append(int(m[0][1]))
        assert len(ids) >= 10, (tid, len(ids))
        assert len(set(ids)) == 1, (tid, ids)
        checked += 1
    assert checked >= 2


def test_our_homography_makes_no_second_motion_estimate(seq_env, monkeypatch):
    """BoT-SORT with our H: ultralytics' GMC estimators and its optical flow are never called, our front end runs
    once per frame (its own Lucas-Kanade in long mode `refine` is the one motion estimate, counted apart); BoT-SORT
    with its own GMC calls its estimator every frame (so the count can fail)."""
    import sys

    import cv2
    from ultralytics.trackers.utils import gmc as gmc_mod

    from pipeline.motion.cascade import OnlineFrontEnd
    from pipeline.stream import run_stream

    seq, folder = seq_env
    calls: dict[str, int] = defaultdict(int)

    def counting(name, fn):
        def wrapper(*a, **k):
            calls[name] += 1
            return fn(*a, **k)
        return wrapper

    for name in ("apply_sparseoptflow", "apply_features", "apply_ecc"):
        monkeypatch.setattr(gmc_mod.GMC, name, counting(name, getattr(gmc_mod.GMC, name)))
    lk = cv2.calcOpticalFlowPyrLK

    def counting_lk(*a, **k):  # who calls: our front end (pipeline.motion) or anyone else
        caller = sys._getframe(1).f_globals.get("__name__", "")
        calls["lk_frontend" if caller.startswith("pipeline.motion") else "lk"] += 1
        return lk(*a, **k)

    monkeypatch.setattr(cv2, "calcOpticalFlowPyrLK", counting_lk)
    monkeypatch.setattr(OnlineFrontEnd, "push", counting("frontend", OnlineFrontEnd.push))
    n = len(seq.frames)
    for pipelined in (False, True):
        calls.clear()
        run_stream(folder, "oracle", _stream_cfg(), track="botsort", progress=False, pipelined=pipelined,
                   detector=OracleDetector(gt_boxes(seq)), conf=0.1)
        assert calls["frontend"] == n
        assert calls["apply_sparseoptflow"] == calls["apply_features"] == calls["apply_ecc"] == calls["lk"] == 0
    calls.clear()
    run_stream(folder, "oracle", _stream_cfg(), track="botsort_own_gmc", progress=False,
               detector=OracleDetector(gt_boxes(seq)), conf=0.1)
    assert calls["frontend"] == 0  # a 3-channel model with the tracker's own GMC needs no front end
    assert calls["apply_sparseoptflow"] == n and calls["lk"] >= n - 1


def test_homography_gmc_compensates_every_frame_with_an_estimate(seq_env):
    from pipeline.frontend_config import make_frontend
    from pipeline.runtime import OnlineRuntime, open_source
    from pipeline.yolo.track import Tracker

    seq, folder = seq_env
    trk = Tracker("botsort")
    fe = make_frontend(_stream_cfg(), "online")
    rt = OnlineRuntime(OracleDetector(gt_boxes(seq)), fe, "dual", False, trk, 0.1)
    res = list(rt.run(open_source(folder)))
    ok = sum(r.frontend.short.ok for r in res)
    assert ok >= len(res) - 2 and trk.impl.gmc.calls == ok


# ------------------------------------------------------------------------------------------------- the metrics
def _boxes(frames, ids, shift=0.0):
    from pipeline.mot import MotBox

    out = {}
    for f in frames:
        out[f] = [MotBox(f, ids(f, k), 3, 10 + 3 * f + 40 * k + shift, 20, 30 + 3 * f + 40 * k + shift, 40)
                  for k in range(2)]
    return out


def test_perfect_tracker_scores_one_and_an_id_switch_lowers_idf1():
    from pipeline.mot import score

    frames = list(range(1, 21))
    gt = {"s": _boxes(frames, lambda f, k: k + 1)}
    perfect = score(gt, gt, {"s": frames})
    assert perfect["hota"] == pytest.approx(1.0) and perfect["mota"] == pytest.approx(1.0)
    assert perfect["idf1"] == pytest.approx(1.0) and perfect["id_switches"] == 0
    switched = {"s": _boxes(frames, lambda f, k: k + 1 if (k == 1 or f <= 10) else 9)}
    s = score(gt, switched, {"s": frames})
    assert s["id_switches"] == 1 and s["idf1"] < 0.9 and s["hota"] < 1.0
    assert s["mota"] == pytest.approx(1 - 1 / 40)  # MOTA = 1 - (FN + FP + IDSW) / GT


def test_visdrone_rules_ignored_regions_and_classes():
    from pipeline.mot import MotBox, drop_in_regions, score

    frames = [1, 2, 3]
    gt = {"s": {f: [MotBox(f, 1, 3, 10, 10, 30, 30)] for f in frames}}
    fp = {"s": {f: [MotBox(f, 1, 3, 10, 10, 30, 30), MotBox(f, 5, 3, 100, 100, 120, 120)] for f in frames}}
    assert score(gt, fp, {"s": frames})["false_positives"] == 3
    region = [[95, 95, 125, 125]]
    kept = {"s": {f: drop_in_regions(b, region, 200, 200) for f, b in fp["s"].items()}}
    assert score(gt, kept, {"s": frames})["false_positives"] == 0  # a box inside an ignored region is not evaluated
    half = drop_in_regions([MotBox(1, 1, 3, 0, 0, 20, 10)], [[10, 0, 20, 10]], 50, 50)
    assert half == []  # exactly half inside: dropped (the toolkit keeps a box only when less than half is inside)
    other_class = {"s": {f: [MotBox(f, 1, 2, 10, 10, 30, 30)] for f in frames}}  # bicycle: not a MOT class
    s = score(gt, {**gt, **{"s": {**gt["s"], **other_class["s"]}}}, {"s": frames})
    assert s["false_negatives"] == 3 and s["false_positives"] == 0


# ----------------------------------------------------------------------------------------- synthetic ground truth
def test_synthetic_ids_are_stable_per_target_across_frames_and_occlusions():
    from omegaconf import OmegaConf

    from pipeline.compose import compose_params
    from pipeline.scene import synthesize_sequence

    synth = OmegaConf.create(compose_params(["experiment=smoke"])).synth  # the smoke data, 30 frames, seeds 0..4
    seqs = [synthesize_sequence({**OmegaConf.to_container(synth), "frames": 30}, s) for s in range(5)]
    gaps = sum(_check_ids(seq) for seq in seqs)
    assert gaps >= 1  # at least one occlusion was exercised


def _check_ids(seq) -> int:
    cat_of: dict[int, set] = defaultdict(set)
    frames_of: dict[int, list] = defaultdict(list)
    for r in seq.rows:
        fr, tid, *_rest = r
        cat_of[tid].add(r[7])
        frames_of[tid].append(fr)
    assert all(len(c) == 1 for c in cat_of.values())  # one category per id
    for fr in seq.frame_numbers:  # ids unique within a frame
        ids = [r[1] for r in seq.rows if r[0] == fr]
        assert len(ids) == len(set(ids))
    # a target hidden under a canopy for some frames comes back under the same id, where it really is
    gaps = 0
    for tid, frs in frames_of.items():
        obj = {o.frame: o for t in seq.frame_numbers for o in seq.moving[t] if o.object_id == tid}
        for a, b in zip(frs, frs[1:]):
            if b - a > 1:
                hidden = [obj[t] for t in range(a + 1, b)]
                assert all(not o.annotated for o in hidden)
                assert all(o.box is None or o.visible < 0.05 for o in hidden)  # out of view or hidden
                if not any(o.box is not None for o in hidden):
                    continue  # left the view and came back: not an occlusion
                row = next(r for r in seq.rows if r[0] == b and r[1] == tid)
                box = obj[b].box
                assert abs(row[2] - box[0]) <= 1 and abs(row[3] - box[1]) <= 1
                gaps += 1
    return gaps


# ------------------------------------------------------------------------------------------------- the stage
def test_track_stage_on_ingested_synthetic_data(tmp_path):
    """synth -> ingest -> track with oracle detections: the stage's replay, ground truth, regions and files."""
    import json

    from omegaconf import OmegaConf

    from pipeline import contracts, ingest, synth, track
    from pipeline.compose import compose_params

    cfg = OmegaConf.create(compose_params(["experiment=smoke"]))
    cfg.synth.out_dir = cfg.data.raw_dir = str(tmp_path / "raw")
    cfg.data.interim_dir = str(tmp_path / "interim")
    cfg.evaluate.metrics_dir = str(tmp_path / "metrics")
    cfg.train.timing_dir = str(tmp_path / "timing")
    cfg.synth.frames, cfg.synth.train_sequences, cfg.synth.val_sequences = 16, 1, 2
    cfg.masks.min_inliers = 8
    synth.run(cfg)
    ingest.run(cfg)
    truth = contracts.read_tracks(cfg.data.interim_dir, "val")
    rows = contracts.read_manifest(cfg.data.interim_dir, "val")
    boxes = {i: [(b.target_id, b.cls, b.left, b.top, b.left + b.width, b.top + b.height)
                 for b in truth.get((r.sequence, r.frame), [])] for i, r in enumerate(rows)}
    oracle = OracleDetector(boxes, jitter=0.5)
    m = track.run(cfg, "rgb", "botsort", detector=oracle)
    assert oracle.i == len(rows) == m["frames"] and m["sequences"] == 2
    assert m["hota"] > 0.7 and m["mota"] > 0.7 and m["idf1"] > 0.7 and m["frontend_for_tracker"] == 1
    doc = json.loads(contracts.track_metrics_path(cfg.evaluate.metrics_dir, "rgb", "botsort").read_text())
    assert doc == m and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in doc.values())
    # this machine's timings go to the stage's timing record, not into the DVC outputs
    assert not {"tracker_ms", "frontend_ms", "detector_ms"} & set(doc)
    timing = json.loads(contracts.timing_path(cfg.train.timing_dir, "track_rgb_botsort").read_text())["track"]
    assert timing["tracker_ms"] > 0 and timing["frontend_ms"] > 0 and timing["hardware"]
    info = json.loads(contracts.track_info_path(cfg.evaluate.metrics_dir, "rgb", "botsort").read_text())
    assert "hardware" not in info
    assert info["gmc"] == "homography" and info["profile"] == "smoke" and info["class_names"][1] == "car"
    assert (tmp_path / "interim" / "val" / "others.json").is_file()


MOT_ANN = (Path(__file__).resolve().parents[2] / "shared" / "data" / "visdrone-mot-testdev-annotations"
           / "uav0000249_02688_v.txt")


@pytest.mark.skipif(not MOT_ANN.is_file(), reason="VisDrone-MOT test-dev annotations not present (../shared/data)")
def test_real_visdrone_mot_annotations_through_ingest_and_scoring(tmp_path):
    """Real VisDrone2019-MOT rows (first 15 frames, blank 1344x756 frames) through the same ingest: ids persist,
    ignored regions are kept, and the ground truth scored against itself is perfect after the toolkit's drops."""
    import cv2
    from omegaconf import OmegaConf

    from pipeline import contracts, ingest
    from pipeline.compose import compose_params
    from pipeline.mot import MotBox, drop_in_regions, score

    seq, n = MOT_ANN.stem, 15
    for split in ("train", "val"):
        root = tmp_path / "raw" / contracts.split_dirname(split)
        (root / "sequences" / seq).mkdir(parents=True)
        (root / "annotations").mkdir()
        rows = [ln for ln in MOT_ANN.read_text().splitlines() if ln.strip() and int(ln.split(",")[0]) <= n]
        (root / "annotations" / f"{seq}.txt").write_text("\n".join(rows) + "\n")
        for f in range(1, n + 1):
            cv2.imwrite(str(root / "sequences" / seq / f"{f:07d}.jpg"), np.zeros((756, 1344, 3), np.uint8))
    cfg = OmegaConf.create(compose_params(["experiment=smoke"]))
    cfg.data.raw_dir, cfg.data.interim_dir = str(tmp_path / "raw"), str(tmp_path / "interim")
    ingest.run(cfg)
    truth = contracts.read_tracks(cfg.data.interim_dir, "val")
    ign = contracts.read_ignored(cfg.data.interim_dir, "val")
    frames_of = defaultdict(set)
    for boxes in truth.values():
        for b in boxes:
            frames_of[b.target_id].add(b.frame)
    assert sum(len(f) == n for f in frames_of.values()) >= 10  # real MOT ids persist over the frames
    assert sum(len(v) for v in ign[seq].values()) > 0
    gt = {seq: {}}
    for f in range(1, n + 1):
        regs = [[x, y, x + w, y + h] for x, y, w, h in ign[seq].get(str(f), [])]
        g = [MotBox(f, b.target_id, b.cls, b.left, b.top, b.left + b.width, b.top + b.height)
             for b in truth.get((seq, f), [])]
        gt[seq][f] = drop_in_regions(g, regs, 756, 1344)
    m = score(gt, gt, {seq: list(range(1, n + 1))})
    assert m["hota"] == pytest.approx(1.0) and m["idf1"] == pytest.approx(1.0) and m["gt_ids"] >= 10
