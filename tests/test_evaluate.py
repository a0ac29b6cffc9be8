"""Stage `evaluate`: end to end on a tiny model trained here for one epoch (pipeline.train) on a tiny dataset in the
contract layouts (tests/fixtures/tiny.py)."""
from __future__ import annotations

import json
import math

import pytest

from fixtures.tiny import make_tiny_dataset, tiny_cfg
from pipeline import contracts
from pipeline.config import DataError
from pipeline.evaluate import METRIC_KEYS, main


def test_missing_weights_is_one_clear_error(tmp_path, monkeypatch, caplog):
    monkeypatch.chdir(tmp_path)
    from conftest import composed

    import yaml
    from omegaconf import OmegaConf

    (tmp_path / "params.yaml").write_text(yaml.safe_dump(OmegaConf.to_container(composed("experiment=smoke"))))
    assert main(["--variant", "dual_mga"]) == 2
    assert "dvc repro train@dual_mga" in caplog.text
    assert main(["--variant", "nope"]) == 2
    assert "unknown run" in caplog.text


# ------------------------------------------------------------------------------------------ the stage
def _check_metrics(cfg, m: dict, variant: str) -> dict:
    for key in METRIC_KEYS:
        assert key in m, key
    def numbers(d, where=""):  # numbers only (nested dicts of numbers allowed): a DVC metric
        for key, v in d.items():
            if isinstance(v, dict):
                numbers(v, f"{where}{key}.")
            else:
                assert isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v), (where + key, v)

    numbers(m)
    assert m["crosscheck_ok"] == 1 and m["crosscheck_diff"] <= 0.01
    assert 2.9e6 < m["params"] < 3.1e6  # YOLOv8n (+ MGA) at nc=10, as Table I
    assert 7.5 < m["gflops"] < 8.7 and m["gflops_imgsz"] < m["gflops"]  # 640 vs 64
    assert m["val_images"] == 12 and m["val_instances"] == 24 and m["epochs_run"] == 1
    assert m["boxes_moving"] == 12 and m["boxes_static"] == 12  # the motion state of every box, from the truth
    for k in ("map50_moving", "map50_static", "recall_moving", "recall_static"):
        assert 0 <= m[k] <= 1, k
    from pipeline.contracts import AGNOSTIC_KEYS

    for k in AGNOSTIC_KEYS:  # class-agnostic: every class merged, all / moving / static boxes
        assert 0 <= m[k] <= 1, k
    info = json.loads(contracts.info_path(cfg.evaluate.metrics_dir, variant).read_text())
    assert info["variant"] == variant and info["profile"] == "smoke" and info["imgsz"] == 64 and info["epochs"] == 1
    assert info["motion_state"]["method"] == "truth" and info["seed"] == 0
    assert "synthetic" in info["dataset"]
    # this machine's numbers are in the run's timing record, not in the info file (a DVC output)
    assert "hardware" not in info and "speed_ms" not in info
    timing = json.loads(contracts.timing_path(cfg.train.timing_dir, variant).read_text())["evaluate"]
    assert timing["hardware"] and timing["speed_ms"]["inference"] > 0
    return info


def test_evaluate_stage_end_to_end(tmp_path, smoke_cfg):
    """One real epoch of dual_mga, the online-mask val set, then the stage: metrics, info, PR, curves, detections."""
    from pipeline.evaluate import run
    from pipeline.frontend_config import online_kinds
    from pipeline.online_masks import run as online_masks
    from pipeline.train import train

    make_tiny_dataset(tmp_path, imgsz=64)
    cfg = tiny_cfg(smoke_cfg, tmp_path)
    cfg.masks.online.max_features = 300
    cfg.masks.min_inliers = 8
    train(cfg, "dual_mga")
    stats = online_masks(cfg)
    kinds = list(online_kinds(cfg))  # the kinds the online variants read, in every long mode; no other
    assert "dual" in kinds and len(kinds) < len(cfg.masks.kinds)
    assert list(stats) == [f"{m}/{k}" for m in cfg.evaluate.online_modes for k in kinds]
    for m in cfg.evaluate.online_modes:
        assert sorted(p.name for p in (contracts.online_root(cfg.data.packed_dir) / str(m)).iterdir()) == sorted(kinds)
    # a rerun on the same inputs writes the same bytes (timings go to the stage's timing record, outside the outputs)
    root = contracts.online_root(cfg.data.packed_dir)
    first = {p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}
    online_masks(cfg)
    assert {p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()} == first and first
    mode0 = str(cfg.evaluate.online_modes[0])
    timing = json.loads(contracts.timing_path(cfg.train.timing_dir, f"online_masks_{mode0}").read_text())
    assert timing["online_masks"]["frontend_ms"]["mean"] > 0 and timing["online_masks"]["mode"] == mode0
    m = run(cfg, "dual_mga")
    d = cfg.evaluate.metrics_dir
    assert json.loads(contracts.metrics_path(d, "dual_mga").read_text()) == json.loads(json.dumps(m))
    _check_metrics(cfg, m, "dual_mga")
    att = m["mga_attention"]  # MGA's attention, measured per level
    assert list(att) == ["P3", "P4", "P5"]
    for level in att.values():
        assert {"moving", "static", "background", "mask_off"} <= set(level) <= {"moving", "static", "background",
                                                                              "mask_on", "mask_off"}
        assert all(0 < v < 1 for v in level.values())
    for mode in cfg.evaluate.online_modes:
        on = run(cfg, "dual_mga", online=mode)
        assert json.loads(contracts.online_metrics_path(d, "dual_mga", mode).read_text()) == on
        assert 0 <= on["map50"] <= 1 and 0 <= on["mask_iou"] <= 1 and on["frames"] == 12 and "frontend_ms" not in on
        assert all(stats[f"{mode}/{k}"]["frames"] == 12 and stats[f"{mode}/{k}"]["kind"] == k for k in kinds)
    pr = json.loads(contracts.pr_path(d, "dual_mga").read_text())["pr"]
    assert len(pr) == 101 and set(pr[0]) == {"recall", "precision"}
    assert all(math.isfinite(r["precision"]) for r in pr)
    # the training curves, copied next to the metrics (in git: the figures need no run folder)
    res = contracts.run_dir(cfg.train.out_dir, "dual_mga") / "results.csv"
    assert contracts.curves_path(d, "dual_mga").read_text() == res.read_text()
    res.unlink()  # a run folder without its curves is one error naming the file and the stage to run
    with pytest.raises(DataError, match=r"results\.csv.*dvc repro train@dual_mga"):
        run(cfg, "dual_mga")
    q = json.loads(contracts.detections_path(d, "dual_mga").read_text())
    assert len(q["images"]) == cfg.evaluate.qualitative_frames and q["conf"] == cfg.evaluate.qualitative_conf
    assert all(min(c for c in im["conf"]) >= q["conf"] for im in q["images"] if im["conf"])
    # the packed datasets (DVC outputs) are left untouched: no label cache written into them
    assert not list((tmp_path / "packed").rglob("*.cache"))


def test_evaluate_rgb_has_no_online_fields(tmp_path, smoke_cfg):
    from pipeline.evaluate import run
    from pipeline.train import train

    make_tiny_dataset(tmp_path, imgsz=64)
    cfg = tiny_cfg(smoke_cfg, tmp_path)
    train(cfg, "rgb")
    m = run(cfg, "rgb")
    info = _check_metrics(cfg, m, "rgb")
    assert info["channels"] == 3 and "mga_attention" not in m


@pytest.mark.slow
def test_crosscheck_agrees_on_a_model_that_detects(tmp_path, smoke_cfg):
    """40 epochs on the tiny set give mAP50 ~0.99, where protocol differences show: the two scorers must agree
    within 1 point on the validator's own predictions (some labels stick out of the frame here; the validator
    scores them unclipped, so the cross-check must too)."""
    from pipeline.evaluate import run
    from pipeline.train import train

    make_tiny_dataset(tmp_path, imgsz=128, n_seq=3, n_frames=16)
    cfg = tiny_cfg(smoke_cfg, tmp_path)
    cfg.train.imgsz, cfg.train.batch, cfg.train.epochs, cfg.train.mosaic = 128, 8, 40, 0.0
    cfg.evaluate.online_variants = []
    train(cfg, "dual_mga")
    m = run(cfg, "dual_mga")
    assert m["map50"] > 0.5, m["map50"]
    assert m["crosscheck_ok"], (m["map50"], m["coco_map50"], m["map50_95"], m["coco_map50_95"])
    assert abs(m["map50"] - m["coco_map50"]) <= 0.01 and abs(m["map50_95"] - m["coco_map50_95"]) <= 0.01


def _untrained_run(cfg, run: str, images: int) -> None:
    """An untrained checkpoint of ``run``'s variant and a run data.yaml whose val images have ``images`` channels."""
    import copy

    import cv2
    import numpy as np
    import torch
    from omegaconf import OmegaConf
    from ultralytics import __version__

    from pipeline.yolo.model import build_model

    v = OmegaConf.to_container(cfg.ablation.variants[cfg.ablation.runs[run].variant])
    model = build_model(v, nc=10)
    model.names = {i: f"c{i}" for i in range(10)}
    weights = contracts.weights_path(cfg.train.out_dir, run, str(cfg.evaluate.weights))
    weights.parent.mkdir(parents=True)
    torch.save({"epoch": -1, "model": copy.deepcopy(model).half(), "ema": None,
                "train_args": {"imgsz": 64, "task": "detect"}, "version": __version__}, weights)
    val = weights.parent.parent / "images" / "val"
    val.mkdir(parents=True)
    cv2.imwrite(str(val / "a.png"), np.full((36, 64, images), 90, np.uint8))
    (weights.parent.parent / "data.yaml").write_text(
        f"train: images/val\nval: images/val\nnames: {[f'c{i}' for i in range(10)]}\nchannels: {v['channels']}\n"
        f"pad_fill: {[114, 114, 114, 0][:v['channels']]}\n")


@pytest.mark.parametrize("run", ["dual_mga", "dual_concat"])
def test_dual_model_on_colour_images_is_one_line(tmp_path, smoke_cfg, monkeypatch, caplog, run):
    """A 4-channel model given 3-channel images: one line naming the image, exit 2 (was a traceback)."""
    from omegaconf import OmegaConf

    _untrained_run(smoke_cfg, run, images=3)
    params = tmp_path / "params.yaml"
    OmegaConf.save(smoke_cfg, params)
    assert main(["--params", str(params), "--variant", run]) == 2
    errors = [r.getMessage() for r in caplog.records if r.levelname == "ERROR"]
    assert len(errors) == 1 and "\n" not in errors[0], errors
    assert errors[0].startswith(str(tmp_path)) and "a.png: a 3-channel image" in errors[0] and "reads 4" in errors[0]


def test_weights_choice_names_the_checkpoint(tmp_path):
    """evaluate.weights picks the checkpoint every consumer loads: last (no selection) or best (selected on val)."""
    from pipeline.config import DataError

    (tmp_path / "r" / "weights").mkdir(parents=True)
    (tmp_path / "r" / "weights" / "last.pt").write_bytes(b"x")
    assert contracts.require_weights(tmp_path, "r", "last") == tmp_path / "r" / "weights" / "last.pt"
    with pytest.raises(DataError, match=r"best\.pt: no trained weights"):
        contracts.require_weights(tmp_path, "r", "best")
    with pytest.raises(DataError, match=r"evaluate.weights: 'final'"):
        contracts.require_weights(tmp_path, "r", "final")


@pytest.mark.parametrize("profile, which", [("demo", "last"), ("smoke", "last"), ("paper", "best")])
def test_profiles_report_their_protocol_checkpoint(profile, which):
    from conftest import composed

    assert composed(f"experiment={profile}").evaluate.weights == which
