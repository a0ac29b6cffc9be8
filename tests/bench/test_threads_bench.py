"""The training-threads benchmark: two real (tiny) train-stage runs, the faster one named."""
from __future__ import annotations

import json

import pytest

from fixtures.tiny import write_packed
from pipeline.bench.threads import bench_threads


@pytest.mark.slow
def test_tiny_run_times_both_settings(smoke_cfg, tmp_path, monkeypatch):
    write_packed(tmp_path / "packed", kinds=("dual",))
    smoke_cfg.data.packed_dir = str(tmp_path / "packed")
    smoke_cfg.train.update(imgsz=64, batch=2, workers=0, plots=False)
    doc = bench_threads(smoke_cfg, tmp_path / "out", run="rgb", epochs=1)
    assert doc["seconds_ultralytics_default"] > 0 and doc["seconds_all"] > 0
    assert doc["speedup_all_cores"] == pytest.approx(doc["seconds_ultralytics_default"] / doc["seconds_all"], rel=0.01)
    assert doc["faster"].startswith("all cores") == (doc["seconds_all"] < doc["seconds_ultralytics_default"])
    assert json.loads((tmp_path / "out" / "threads.json").read_text())["run"] == "rgb"
    assert "| seconds |" in (tmp_path / "out" / "threads.md").read_text()
