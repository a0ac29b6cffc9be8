"""pipeline.bench stream: sequential and pipelined FPS from one run, the goal judged on the measured stages."""
from __future__ import annotations

import json


def test_bench_stream_writes_both_fps_and_the_goal(tmp_path, smoke_cfg):
    from pipeline.bench.stream import GOAL_FRACTION, bench

    rec = bench(smoke_cfg, tmp_path / "bench", n_frames=8, rounds=1, imgsz=64)
    doc = json.loads((tmp_path / "bench" / "stream.json").read_text())
    assert doc["pipelined_fps"] == rec["pipelined_fps"] > 0 and doc["sequential_fps"] > 0
    goal = GOAL_FRACTION * 1000 / max(rec["frontend_ms"], rec["detector_ms"])
    assert abs(rec["goal_fps"] - goal) < 0.01 and rec["goal_met"] == (rec["pipelined_fps"] >= rec["goal_fps"])
    assert rec["standin"]["pipelined_fps"] > 0 and rec["threads"]["opencv"] == 1
    md = (tmp_path / "bench" / "stream.md").read_text()
    verdict = "| met |" if rec["goal_met"] else "| **not met** |"  # the row states the measured verdict
    assert "pipelined FPS" in md and md.count(verdict) == 1
    other = "| **not met** |" if rec["goal_met"] else "| met |"
    assert other not in md
    assert md.startswith("# Stream benchmark (") and "Machine: " in md and "at the end" in md
