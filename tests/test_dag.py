"""End to end: the whole DVC DAG on the smoke profile in a throw-away copy of the repository.

This is the default test run's one end-to-end smoke: every stage runs, every table and figure file is
produced and parses, and a second `dvc repro` finds nothing to do.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest


from pipeline.compose import compose_params

from conftest import REPO
from repo_helpers import copy_repo as _copy_repo, sh as _sh


def test_dvc_exp_run_composes_like_pipeline_compose(tmp_path):
    """`dvc exp run -S experiment=smoke` writes the same params.yaml as `python -m pipeline.compose`."""
    repo = tmp_path / "repo"
    repo.mkdir()
    shutil.copytree(REPO / "conf", repo / "conf")
    shutil.copytree(REPO / ".dvc", repo / ".dvc", ignore=shutil.ignore_patterns("tmp", "cache"))
    shutil.copy2(REPO / "params.yaml", repo / "params.yaml")
    (repo / "dvc.yaml").write_text("stages:\n  noop:\n    cmd: python -c pass\n    params:\n      - seed\n")
    _sh(["git", "init", "-q"], repo)
    _sh(["git", "-c", "user.email=ci@example.com", "-c", "user.name=ci", "add", "-A"], repo)
    _sh(["git", "-c", "user.email=ci@example.com", "-c", "user.name=ci", "commit", "-qm", "x"], repo)
    _sh(["dvc", "exp", "run", "-S", "experiment=smoke"], repo, timeout=120)
    assert (repo / "params.yaml").read_text() == compose_params(["experiment=smoke"])


@pytest.mark.timeout(1800)  # a whole DAG in a copy: minutes on 2 cores, more on a busy machine
def test_smoke_dag_end_to_end(tmp_path):
    repo = _copy_repo(tmp_path / "repo")
    _sh([sys.executable, "-m", "pipeline.compose", "experiment=smoke"], repo)
    _sh(["dvc", "repro"], repo, timeout=1200)

    import yaml  # PyYAML comes with DVC and ultralytics

    params = yaml.safe_load((repo / "params.yaml").read_text())
    runs = list(params["ablation"]["runs"])
    for split in ("train", "val"):
        assert (repo / "data/interim" / split / "manifest.csv").is_file()
        assert any((repo / "data/masks/dual" / split).rglob("*.png"))
    for v in runs:
        assert (repo / "models" / v / "weights" / "best.pt").is_file(), v
        metrics = json.loads((repo / "reports/metrics" / f"{v}.json").read_text())
        for key in ("map50", "map50_95", "precision", "recall", "params", "gflops"):
            assert key in metrics, (v, key)
        info = json.loads((repo / "reports/metrics/info" / f"{v}.json").read_text())
        assert info["profile"] == "smoke" and info["dataset"].startswith("synthetic")
        assert "map50_moving" in metrics and "map50_static" in metrics
    summary = json.loads((repo / "reports/metrics/summary.json").read_text())
    assert set(summary) == set(params["ablation"]["variants"])
    assert summary["dual_mga"]["seeds"] == [0, 1] and summary["dual_mga"]["delta_map50_vs_rgb"]["n"] == 2
    for v in params["evaluate"]["online_variants"]:
        for mode in params["evaluate"]["online_modes"]:
            assert "map50" in json.loads((repo / "reports/metrics/online" / v / f"{mode}.json").read_text())
    for v in params["export"]["variants"]:
        assert (repo / params["export"]["out_dir"] / v / "model.onnx").is_file()
        assert list((repo / "reports/latency/metrics").glob(f"{v}-*.json")), v
    for v in params["track"]["variants"]:
        for t in params["track"]["trackers"]:
            m = json.loads((repo / "reports/metrics" / f"track_{v}_{t}.json").read_text())
            assert {"hota", "mota", "idf1", "id_switches", "tracker_ms", "frames"} <= set(m), (v, t)
    tables = (repo / "reports/tables.md").read_text()
    assert "Tracking (beyond the paper)" in tables
    for heading in ("Table I", "Table II", "Table III"):
        assert heading in tables
    import cv2

    assert "online ORB, long mode `cascade`" in tables
    figures = sorted((repo / "reports/figures").glob("*.png"))
    assert len(figures) >= 4
    for fig in figures:
        assert cv2.imread(str(fig)) is not None, fig
    # `dvc metrics show` lists only numbers (strings live in the info files), and every metric file of the DAG.
    shown = json.loads(subprocess.run(["dvc", "metrics", "show", "--json"], cwd=repo, capture_output=True,
                                      text=True, timeout=120, check=True).stdout)
    files = next(iter(shown.values()))["data"]
    assert any(f.startswith("reports/latency/metrics") for f in files) and "reports/metrics/summary.json" in files

    def leaves(d):
        if isinstance(d, (dict, list)):
            return [x for v in (d.values() if isinstance(d, dict) else d) for x in leaves(v)]
        return [d]

    for f, doc in files.items():  # null (std of one seed) and lists (seeds, ci95) are numbers or nothing to DVC
        bad = [v for v in leaves(doc.get("data", {}))
               if v is not None and (not isinstance(v, (int, float)) or isinstance(v, bool))]
        assert not bad and "error" not in doc, (f, bad[:5], doc.get("error"))
    # Everything is cached: a second repro has nothing to do.
    status = _sh(["dvc", "status"], repo, timeout=120)
    assert "changed" not in status, status
