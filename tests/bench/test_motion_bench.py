"""The benchmark module: the per-resolution figures on tiny frames, the report, the subcommand dispatch."""
from __future__ import annotations

import json

import pytest

from pipeline.bench import motion as bench
from pipeline.bench.__main__ import main as bench_main
from fixtures.texture import texture_sequence

import cv2


def test_bench_resolution_keys(smoke_cfg, tmp_path):
    frames = [cv2.cvtColor(f, cv2.COLOR_GRAY2BGR) for f in texture_sequence(144, 224, n=7, seed=2).frames]
    smoke_cfg.masks.max_features = 800
    row = bench.bench_resolution(frames, smoke_cfg, tmp_path, "tiny")
    for k in ("sift_detect_ms", "offline_frontend_ms", "offline_ratio", "orb_detect_ms", "online_frontend_ms",
              "online_cascade_ms", "online_direct_ms", "online_refine_ms", "online_direct_long_ms",
              "online_refine_long_ms", "sift_online_ms"):
        assert row[k] > 0, k
    assert "online_ratio" not in row  # no longer a goal: the fixed costs dominate it
    assert row["offline_ratio"] == pytest.approx(row["offline_frontend_ms"] / row["sift_detect_ms"])
    for m in ("direct", "refine"):
        assert row[f"online_{m}_vs_cascade"] == pytest.approx(row[f"online_{m}_ms"] / row["online_cascade_ms"])
    assert row["online_frontend_ms"] == row[f"online_{smoke_cfg.masks.online.long_mode}_ms"]


def test_markdown_states_goals(tmp_path):
    r = {"frame_size": [640, 360], "processing_size": [640, 360], "frames": 12, "sift_detect_ms": 100.0,
         "offline_frontend_ms": 150.0, "offline_ratio": 1.5, "orb_detect_ms": 5.0, "online_frontend_ms": 15.0,
         "online_cascade_ms": 15.0, "online_cascade_long_ms": 0.01, "online_direct_ms": 18.0,
         "online_direct_long_ms": 3.0, "online_direct_vs_cascade": 1.2, "online_refine_ms": 24.0,
         "online_refine_long_ms": 9.0, "online_refine_vs_cascade": 1.6, "sift_online_ms": 120.0}
    doc = {"machine": {"date": "d", "python": "3", "opencv": "5", "cpus": 2, "cpu": "x"}, "generator": "g",
           "resolutions": {"640x360": r, "1920x1080": {"skipped": "absent"}},
           "parallel": {"parallel_jobs": "j", "parallel_speedup_2_jobs": 1.8, "parallel_seconds_1_job": 2.0,
                        "parallel_seconds_2_jobs": 1.1, "parallel_bit_identical": True},
           "rss": {"rss_frames": "f", "peak_rss_mb_per_worker": 400.0, "rss_after_imports_mb": 100.0},
           "quality": {"synthetic_640x360": "n/a"}, "notes": ["n"],
           "real_texture": {"offline_sift": {"skipped": "real data absent: x"}},
           "real_texture_goal": {"skipped": "real data absent: x"}}
    bench.write_markdown(doc, tmp_path / "m.md")
    text = (tmp_path / "m.md").read_text()
    assert "1.50 met" in text and "skipped: absent" in text
    assert "1.20 met" in text and "1.60 **not met**" in text  # direct / refine cost vs the cascade
    assert "## Real texture" in text and "Skipped: real data absent: x" in text
    json.dumps(doc)


def test_subcommand_required():
    with pytest.raises(SystemExit):
        bench_main([])
