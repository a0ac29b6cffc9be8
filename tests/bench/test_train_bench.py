"""The training-throughput benchmark: two real (tiny) train-stage runs, their time split and the last.pt check."""
from __future__ import annotations

import json

import pytest

from pipeline.bench.train import PARTS, bench_train


@pytest.mark.slow
def test_tiny_run_splits_the_time_and_compares_last_pt(smoke_cfg, tmp_path):
    smoke_cfg.train.update(imgsz=64, batch=2, workers=0, plots=False, val_every=2, prefetch=True)
    doc = bench_train(smoke_cfg, tmp_path / "out", run="rgb", epochs=2)
    before, after = doc["runs"]["before"], doc["runs"]["after"]
    assert before["settings"] == {"val_every": 1, "prefetch": False}
    assert after["settings"] == {"val_every": 2, "prefetch": True}
    assert (before["validations"], before["skipped_validations"]) == (2, 0)
    assert (after["validations"], after["skipped_validations"]) == (1, 1)  # epoch 1 skipped, the last validated
    for r in (before, after):
        assert set(r["split_s"]) == set(PARTS)
        assert sum(r["split_s"].values()) == pytest.approx(r["wall_s"], abs=0.05 * len(PARTS))
        assert r["ratio"] == pytest.approx(r["wall_s"] / r["split_s"]["steps"], rel=0.02)
        assert r["optimizer_steps"] > 0 and r["floor_step_s"] > 0 and r["best_pt"]
    assert doc["last_pt_identical"] is True
    assert json.loads((tmp_path / "out" / "train.json").read_text())["run"] == "rgb"
    assert "ratio at the profile's" in (tmp_path / "out" / "train.md").read_text()
