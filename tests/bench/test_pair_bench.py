"""The two-at-once benchmark: real (tiny) train-stage runs in a row and side by side, and the weights compared."""
from __future__ import annotations

import json

import pytest

from fixtures.tiny import write_packed
from pipeline.bench.pair import bench_pair


@pytest.mark.slow
def test_tiny_runs_in_a_row_and_side_by_side(smoke_cfg, tmp_path):
    write_packed(tmp_path / "packed", kinds=("dual",))
    smoke_cfg.data.packed_dir = str(tmp_path / "packed")
    smoke_cfg.train.update(imgsz=64, batch=2, workers=0, plots=False)
    runs = [r for r, x in smoke_cfg.ablation.runs.items() if x.variant == "rgb"][:2]
    doc = bench_pair(smoke_cfg, tmp_path / "out", runs=runs, epochs=1)
    assert doc["seconds_in_a_row_2_threads"] > 0 and doc["seconds_side_by_side_1_thread"] > 0
    assert doc["speedup_side_by_side"] == pytest.approx(
        doc["seconds_in_a_row_2_threads"] / doc["seconds_side_by_side_1_thread"], rel=0.01)
    assert not doc["same_weights"]["two_runs_side_by_side"]  # two seeds, two different sets of weights
    assert not doc["schedule_changes_weights"]  # a run beside another job trains the same weights as alone
    assert json.loads((tmp_path / "out" / "pair.json").read_text())["runs"] == runs
    assert "side by side, 1 thread each" in (tmp_path / "out" / "pair.md").read_text()


def test_two_different_known_runs_are_required(smoke_cfg, tmp_path):
    with pytest.raises(ValueError, match="two different runs"):
        bench_pair(smoke_cfg, tmp_path, runs=["rgb", "rgb"])
    with pytest.raises(ValueError, match="not in ablation.runs"):
        bench_pair(smoke_cfg, tmp_path, runs=["rgb", "no_such_run"])
