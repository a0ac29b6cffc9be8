"""The paper profile, exercised end to end on tiny data (slow: `pytest -m slow -k paper`).

The real paper profile needs VisDrone-VID and about 5 GPU-days; this test composes `experiment=paper` and shrinks only
the data and the schedule (synthetic smoke-sized video, 1 epoch at 64 px, CPU), then runs the whole DAG with
`dvc repro`: all ten runs (Tables II/III variants, the identity-init variant and the Table I peers YOLOv8s, YOLO11n and
RT-DETR-L with its own recipe) train and evaluate, every Table I model is exported and timed, and Table I is rendered
with every row filled.
"""
from __future__ import annotations

import re
import sys

import pytest
import yaml

from repo_helpers import copy_repo as _copy_repo, sh as _sh

PEERS = ("yolov8s", "yolo11n", "rtdetr_l")
TABLE1 = ("rgb", "dual_mga", *PEERS)


@pytest.mark.slow
@pytest.mark.timeout(3600)  # a whole DAG in a copy: minutes on 2 cores, more on a busy machine
def test_paper_profile_shrunk_end_to_end(tmp_path):
    repo = _copy_repo(tmp_path / "repo")
    _sh([sys.executable, "-m", "pipeline.compose", "experiment=paper", "data=synthetic", "synth=smoke",
         "train.epochs=1", "train.imgsz=64", "train.batch=2", "train.nbs=2", "train.workers=0", "train.device=cpu",
         "train.plots=false", "train.close_mosaic=0", "export.latency_frames=2", "export.latency_warmup=1",
         f"export.variants=[{','.join(TABLE1)}]", "track.max_frames=6", "track.device=cpu"], repo)
    params = yaml.safe_load((repo / "params.yaml").read_text())
    assert params["profile"] == "paper" and params["train"]["nbs"] == 2
    assert set(params["ablation"]["variants"]) >= set(PEERS)
    assert params["ablation"]["variants"]["rtdetr_l"]["train"]["optimizer"] == "AdamW"
    _sh(["dvc", "repro"], repo, timeout=3600)

    for run in params["ablation"]["runs"]:
        assert (repo / "reports/metrics" / f"{run}.json").is_file(), run
    for name in TABLE1:
        assert (repo / "models/export" / name / "model.onnx").is_file(), name
        assert list((repo / "reports/latency/metrics").glob(f"{name}-*.json")), name
    md = (repo / "reports/tables.md").read_text()
    table1 = md.split("## Table I")[1].split("## ")[0]
    rows = {r.split("|")[2].strip(" `"): [c.strip() for c in r.split("|")[1:-1]]
            for r in table1.splitlines() if r.startswith("| ") and "`" in r}
    assert set(rows) == set(TABLE1), rows
    for name, cells in rows.items():
        # Params, GFLOPs, mAP50, mAP50-95 and FPS (ours) are numbers in every row
        for col in (2, 4, 6, 8, 10):
            assert re.match(r"^\d", cells[col]), (name, col, cells)
    assert "RT-DETR" in md and "recipe" in md  # Table I notes each peer's recipe
