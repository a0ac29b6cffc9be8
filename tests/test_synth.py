"""Tests of the synthetic drone video generator (pipeline.synth): layout, format, determinism, geometry."""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from omegaconf import OmegaConf

from pipeline.compose import compose_params
from pipeline.config import ConfigError, DataError
from pipeline import scene, synth

TINY = dict(width=160, height=96, frames=7, train_sequences=1, val_sequences=1, targets=[4, 5], clutter=[3, 4],
            target_size=[6, 24])


@pytest.fixture(scope="module")
def smoke_cfg():
    """The real smoke profile, shrunk to a few tiny frames."""
    cfg = OmegaConf.create(compose_params(["experiment=smoke"]))
    for k, v in TINY.items():
        cfg.synth[k] = v
    OmegaConf.set_struct(cfg, True)
    return cfg


def _cfg(base, out: Path, **synth_overrides):
    cfg = OmegaConf.create(OmegaConf.to_container(base))
    cfg.synth.out_dir = str(out)
    for k, v in synth_overrides.items():
        cfg.synth[k] = v
    return cfg


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _read_rows(path: Path) -> list[list[int]]:
    rows = []
    for line in path.read_text().splitlines():
        cols = line.split(",")
        assert len(cols) == 10, line
        rows.append([int(c) for c in cols])  # int() rejects floats: the columns must be integers
    return rows


def test_stage_layout_and_annotation_format(tmp_path, smoke_cfg):
    params = tmp_path / "params.yaml"
    params.write_text(OmegaConf.to_yaml(smoke_cfg))
    out = tmp_path / "raw"
    assert synth.main(["--params", str(params), f"synth.out_dir={out}"]) == 0
    W, H, T = TINY["width"], TINY["height"], TINY["frames"]
    cats: set[int] = set()
    for split, n in (("train", 1), ("val", 1)):
        root = out / f"VisDrone2019-VID-{split}"
        seqs = sorted(p.name for p in (root / "sequences").iterdir())
        assert seqs == [f"synth_{split}_{i:03d}" for i in range(n)]
        for seq in seqs:
            names = sorted(p.name for p in (root / "sequences" / seq).iterdir())
            assert names == [f"{t:07d}.jpg" for t in range(1, T + 1)]
            img = cv2.imread(str(root / "sequences" / seq / names[0]))
            assert img.shape == (H, W, 3)
            rows = _read_rows(root / "annotations" / f"{seq}.txt")
            assert rows
            for f, tid, left, top, w, h, score, cat, trunc, occ in rows:
                assert 1 <= f <= T and tid >= 1
                assert left >= 0 and top >= 0 and w >= 1 and h >= 1 and left + w <= W and top + h <= H
                assert score == (0 if cat == 0 else 1)
                assert 0 <= cat <= 11 and trunc in (0, 1) and occ in (0, 1, 2)
                cats.add(cat)
            hj = json.loads((root / "homographies" / f"{seq}.json").read_text())
            assert hj["sequence"] == seq and hj["convention"] == scene.HOMOGRAPHY_CONVENTION
            assert [p["frame"] for p in hj["pairs"]] == list(range(2, T + 1))
            # the file holds the in-memory float64 matrices exactly
            mem = scene.synthesize_sequence(smoke_cfg.synth, scene.sequence_seed(smoke_cfg.synth.seed, split, 0))
            for pr in hj["pairs"]:
                assert np.array_equal(np.array(pr["H"], np.float64), mem.pair_homographies[pr["frame"]])
            assert rows == [list(r) for r in mem.rows]
            truth = json.loads((root / "truth" / f"{seq}.json").read_text())
            assert truth["sequence"] == seq and truth["targets"] == json.loads(json.dumps(mem.truth_json()))["targets"]
            labelled = {r[1] for r in rows if 1 <= r[7] <= 10}
            assert labelled <= {int(k) for k in truth["targets"]}  # every labelled target has its truth
    assert {0, 11} <= cats and len(cats & set(range(1, 11))) >= 2
    assert not list(out.glob(".tmp-*"))


def test_help(capsys):
    with pytest.raises(SystemExit) as exc:
        synth.main(["--help"])
    assert exc.value.code == 0
    assert "VisDrone2019-VID" in capsys.readouterr().out


def test_same_seed_same_bytes_other_seed_differs(tmp_path, smoke_cfg):
    synth.run(_cfg(smoke_cfg, tmp_path / "a", frames=3))
    synth.run(_cfg(smoke_cfg, tmp_path / "b", frames=3))
    synth.run(_cfg(smoke_cfg, tmp_path / "c", frames=3, seed=smoke_cfg.synth.seed + 1))
    a, b, c = (_tree(tmp_path / k) for k in "abc")
    assert a == b
    assert a.keys() == c.keys()
    assert all(a[k] != c[k] for k in a if k.endswith(".jpg") or k.endswith(".txt"))
    assert scene.sequence_seed(0, "train", 0) != scene.sequence_seed(0, "val", 0) != scene.sequence_seed(0, "train", 1)


def test_rerun_replaces_previous_output_and_skips_for_real_data(tmp_path, smoke_cfg):
    out = tmp_path / "raw"
    cfg = _cfg(smoke_cfg, out, frames=2)
    synth.run(cfg)
    stale = out / "VisDrone2019-VID-train" / "sequences" / "stale_seq" / "0000001.jpg"
    stale.parent.mkdir()
    stale.write_bytes(b"x")
    (out / ".tmp-VisDrone2019-VID-val-999").mkdir()  # left by a killed run
    synth.run(cfg)
    assert not stale.parent.exists() and not list(out.glob(".tmp-*"))
    cfg.data.source = "visdrone"
    synth.run(cfg)
    assert [p.name for p in out.iterdir()] == [synth.SKIPPED_FILE]
    assert "visdrone" in (out / synth.SKIPPED_FILE).read_text()
    cfg.data.source = "synthetic"
    synth.run(cfg)
    assert sorted(p.name for p in out.iterdir()) == ["VisDrone2019-VID-train", "VisDrone2019-VID-val"]
    # a split folder without homographies/ looks like real VisDrone data: never deleted
    real = tmp_path / "real"
    (real / "VisDrone2019-VID-train" / "annotations").mkdir(parents=True)
    with pytest.raises(DataError):
        synth.run(_cfg(smoke_cfg, real, frames=2))


def _seq(smoke_cfg, seed: int = 7, **kw):
    return scene.synthesize_sequence({**smoke_cfg.synth, **kw}, seed, name="t")


def test_homographies_align_the_static_background(smoke_cfg):
    seq = _seq(smoke_cfg, width=192, height=128, frames=6)
    W, H = seq.width, seq.height
    for t in range(2, 7):
        Hp = seq.pair_homographies[t]
        ref = seq.ground_to_image[t - 1] @ np.linalg.inv(seq.ground_to_image[t - 2])
        np.testing.assert_allclose(Hp, ref / ref[2, 2], rtol=0, atol=1e-12)
        prev = cv2.cvtColor(seq.image(t - 1), cv2.COLOR_BGR2GRAY).astype(np.float32)
        cur = cv2.cvtColor(seq.image(t), cv2.COLOR_BGR2GRAY).astype(np.float32)
        warped = cv2.warpPerspective(prev, Hp, (W, H))
        valid = cv2.erode(cv2.warpPerspective(np.ones((H, W), np.uint8), Hp, (W, H)), np.ones((5, 5), np.uint8)) > 0
        keep = np.ones((H, W), np.uint8)
        for ob in seq.moving[t] + seq.moving[t - 1]:  # mask out the movers at both times, in frame t
            x, y, w, h = ob.full_box
            pts = np.array([[x, y], [x + w, y], [x, y + h], [x + w, y + h]], np.float64)
            if ob.frame == t - 1:
                pts = cv2.perspectiveTransform(pts[None], Hp)[0]
            (x0, y0), (x1, y1) = pts.min(0) - 4, pts.max(0) + 4
            cv2.rectangle(keep, (int(x0), int(y0)), (int(x1), int(y1)), 0, -1)
        m = valid & (keep > 0)
        assert m.mean() > 0.3
        warped *= cur[m].mean() / warped[m].mean()  # brightness flicker is not geometry
        aligned = float(np.abs(warped - cur)[m].mean())
        unaligned = float(np.abs(prev - cur)[m].mean())
        assert aligned < 5.0, (t, aligned)
        assert aligned < 0.5 * unaligned, (t, aligned, unaligned)


def test_speeds_in_range_and_clutter_static(smoke_cfg):
    vmin, vmax = smoke_cfg.synth.speed
    seen = []
    for seed in (1, 2):
        seq = _seq(smoke_cfg, seed, frames=6, targets=[8, 10])
        for t in range(2, 7):
            Hp = seq.pair_homographies[t]
            prev = {o.object_id: o for o in seq.moving[t - 1]}
            for o in seq.moving[t]:
                p = prev[o.object_id]
                d = float(np.hypot(o.ground_xy[0] - p.ground_xy[0], o.ground_xy[1] - p.ground_xy[1]))
                assert vmin - 1e-9 <= d <= vmax + 1e-9
                assert d == pytest.approx(o.speed)
                # in the image, relative to the compensated background: about the ground speed (zoom ~ 1)
                rel = np.subtract(o.image_xy, cv2.perspectiveTransform(np.array([[p.image_xy]]), Hp)[0, 0])
                assert 0.5 * vmin <= float(np.hypot(*rel)) <= 1.5 * vmax
                seen.append(d)
            prev_c = {o.object_id: o for o in seq.clutter[t - 1]}
            for o in seq.clutter[t]:
                assert o.ground_xy == prev_c[o.object_id].ground_xy and o.speed == 0
                moved = cv2.perspectiveTransform(np.array([[prev_c[o.object_id].image_xy]]), Hp)[0, 0]
                assert np.allclose(moved, o.image_xy, atol=1e-6)
    assert min(seen) < 1.0 and max(seen) > 2.0  # slow and fast movers both occur


def test_clutter_is_unlabelled_lookalike_and_rows_match_truth(smoke_cfg):
    seq = _seq(smoke_cfg, 3, frames=4, clutter=[6, 8])
    W, H = seq.width, seq.height
    clutter_ids = {o.object_id for o in seq.clutter[1]}
    clutter_cats = {o.category for o in seq.clutter[1]}
    assert len(clutter_ids) >= 6 and clutter_cats <= set(range(1, 11))
    target_cats = {o.category for o in seq.moving[1] if o.kind == "target"}
    assert target_cats <= set(range(1, 11))
    for r in seq.rows:
        assert r[1] not in clutter_ids
    for t in seq.frame_numbers:
        expect = sorted(o.object_id for o in seq.moving[t] + seq.statics[t] if o.annotated)
        got = sorted(r[1] for r in seq.rows if r[0] == t and r[7] != 0)
        assert got == expect
        for o in seq.clutter[t]:
            assert not o.annotated
        for o in seq.moving[t] + seq.clutter[t]:
            if o.box is not None:
                x, y, w, h = o.box
                assert x >= 0 and y >= 0 and x + w <= W + 1e-9 and y + h <= H + 1e-9
                assert o.truncated == (o.full_box != o.box and not np.allclose(o.full_box, o.box))
        # no labelled box sits on a clutter box (clutter is kept off the targets' paths)
        for r in (r for r in seq.rows if r[0] == t and 1 <= r[7] <= 10):
            for o in seq.clutter[t]:
                if o.box is not None:
                    assert _iou(r[2:6], o.box) < 0.3


def _iou(a, b) -> float:
    ax1, ay1, bx1, by1 = a[0] + a[2], a[1] + a[3], b[0] + b[2], b[1] + b[3]
    iw = max(0.0, min(ax1, bx1) - max(a[0], b[0]))
    ih = max(0.0, min(ay1, by1) - max(a[1], b[1]))
    inter = iw * ih
    return inter / (a[2] * a[3] + b[2] * b[3] - inter)


def test_static_targets_are_labelled_and_the_truth_says_who_moves(smoke_cfg):
    vmin = smoke_cfg.synth.speed[0]
    seq = _seq(smoke_cfg, 5, frames=8, static_targets=[4, 6])
    truth = seq.truth_json()["targets"]
    statics = {o.object_id for o in seq.statics[1]}
    movers = {o.object_id for o in seq.moving[1] if o.kind == "target"}
    assert len(statics) >= 4 and statics.isdisjoint(movers)
    rows = [r for r in seq.rows if 1 <= r[7] <= 10]
    labelled = {r[1] for r in rows}
    assert statics & labelled and movers & labelled
    for oid in labelled:
        t = truth[str(oid)]
        assert t["moving"] == (oid in movers) and t["kind"] == ("target" if oid in movers else "static")
        if t["moving"]:
            assert t["median_speed_px_per_frame"] >= 0.5 * vmin
        else:
            assert t["median_speed_px_per_frame"] < 1e-6  # the camera's motion is removed: a parked car is still
    for oid in labelled:  # an id is one object: one category in every frame
        assert len({r[7] for r in rows if r[1] == oid}) == 1


def test_default_demo_scenario_is_the_papers_regime():
    """Every target labelled, static or moving, and at least 30 % of each among the labelled val targets."""
    from conftest import composed

    cfg = composed()
    assert cfg.synth.clutter[1] == 0 and cfg.synth.static_targets[0] > 0
    kinds = []
    for i in range(int(cfg.synth.val_sequences)):
        seq = scene.synthesize_sequence({**cfg.synth, "frames": 8}, scene.sequence_seed(cfg.synth.seed, "val", i),
                                        encode_jpeg=False)
        truth = seq.truth_json()["targets"]
        kinds += [truth[str(oid)]["moving"] for oid in {r[1] for r in seq.rows if 1 <= r[7] <= 10}]
    moving = float(np.mean(kinds))
    assert 0.3 <= moving <= 0.7, moving


def test_discriminator_scenario_has_unlabelled_lookalikes():
    from conftest import composed

    cfg = composed("synth=discriminator")
    assert cfg.synth.static_targets[1] == 0 and cfg.synth.clutter[0] > 0
    seq = scene.synthesize_sequence({**cfg.synth, "frames": 3}, 1, encode_jpeg=False)
    assert seq.clutter[1] and not any(o.annotated for o in seq.clutter[1])


def test_motion_blur_smears_a_mover_and_low_contrast_fades_it(smoke_cfg):
    base = {**smoke_cfg.synth, "frames": 4, "noise_sigma": 0.0, "flicker": 0.0, "jitter_px": 0.0, "targets": [6, 6],
            "static_targets": [0, 0], "speed": [6.0, 8.0], "low_contrast": 0.0}
    sharp = scene.synthesize_sequence({**base, "motion_blur": 0.0}, 4, encode_jpeg=False)
    blurred = scene.synthesize_sequence({**base, "motion_blur": 1.0}, 4, encode_jpeg=False)
    faded = scene.synthesize_sequence({**base, "motion_blur": 0.0, "low_contrast": 1.0}, 4, encode_jpeg=False)
    grad = lambda img: float(np.abs(np.diff(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(float), axis=1)).sum())  # noqa: E731
    boxes = [o.box for o in sharp.moving[2] if o.kind == "target" and o.box is not None]
    assert boxes
    edges = {}
    for name, seq in (("sharp", sharp), ("blurred", blurred), ("faded", faded)):
        img = seq.image(2)
        edges[name] = sum(grad(img[int(y):int(y + h) + 1, int(x):int(x + w) + 1]) for x, y, w, h in boxes)
    assert edges["blurred"] < 0.95 * edges["sharp"] and edges["faded"] < 0.9 * edges["sharp"], edges


def test_occlusion_column_follows_visibility(smoke_cfg):
    occluded = 0
    for seed in range(4):
        seq = _seq(smoke_cfg, seed, frames=12, targets=[6, 8])
        occ = {(r[0], r[1]): r[9] for r in seq.rows if r[7] != 0}
        for t in seq.frame_numbers:
            for o in seq.moving[t]:
                if o.visible < scene.MIN_VISIBLE:
                    assert (t, o.object_id) not in occ  # fully hidden: no row
                elif (t, o.object_id) in occ:
                    assert occ[(t, o.object_id)] == (0 if o.visible > 0.99 else 1 if o.visible >= 0.5 else 2)
        occluded += sum(v > 0 for v in occ.values())
    assert occluded > 0


def test_bad_params_are_config_errors(smoke_cfg):
    with pytest.raises(ConfigError, match="targets"):
        scene.synthesize_sequence({**smoke_cfg.synth, "targets": [5, 3]}, 0)
    with pytest.raises(ConfigError, match="width"):
        scene.synthesize_sequence({**smoke_cfg.synth, "width": 8}, 0)
    with pytest.raises(ConfigError, match="speed"):
        scene.synthesize_sequence({**smoke_cfg.synth, "speed": [0, 3]}, 0)


def test_benchmark_resolution_in_memory(smoke_cfg):
    seq = scene.synthesize_sequence({**smoke_cfg.synth, "width": 1344, "height": 756, "frames": 2}, 11,
                                    encode_jpeg=False)
    assert seq.frames[0].shape == (756, 1344, 3) and seq.jpeg is None and set(seq.pair_homographies) == {2}
