"""End to end: the whole DVC DAG on the smoke profile in a throw-away copy of the repository.

This is the default test run's one end-to-end smoke: every stage runs, every table and figure file is
produced and parses, and a second `dvc repro` finds nothing to do.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

from pipeline.compose import compose_params

from conftest import REPO


def _sh(args: list[str], cwd: Path, timeout: int = 900) -> str:
    proc = subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{' '.join(args)} failed ({proc.returncode}):\n{proc.stdout[-4000:]}\n{proc.stderr[-6000:]}"
    return proc.stdout + proc.stderr


def _copy_repo(dest: Path) -> Path:
    """Copy the working tree as git sees it (tracked + untracked-not-ignored) into a fresh git repo."""
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=REPO,
                           capture_output=True, check=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        src = REPO / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    _sh(["git", "init", "-q"], dest)
    _sh(["git", "-c", "user.email=ci@example.com", "-c", "user.name=ci", "add", "-A"], dest)
    _sh(["git", "-c", "user.email=ci@example.com", "-c", "user.name=ci", "commit", "-qm", "copy"], dest)
    return dest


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


def test_smoke_dag_end_to_end(tmp_path):
    repo = _copy_repo(tmp_path / "repo")
    _sh([sys.executable, "-m", "pipeline.compose", "experiment=smoke"], repo)
    _sh(["dvc", "repro"], repo, timeout=1200)

    import yaml  # PyYAML comes with DVC and ultralytics

    params = yaml.safe_load((repo / "params.yaml").read_text())
    variants = list(params["ablation"]["variants"])
    for split in ("train", "val"):
        assert (repo / "data/interim" / split / "manifest.csv").is_file()
        assert any((repo / "data/masks/dual" / split).rglob("*.png"))
    for v in variants:
        assert (repo / "models" / v / "weights" / "best.pt").is_file(), v
        metrics = json.loads((repo / "reports/metrics" / f"{v}.json").read_text())
        for key in ("map50", "map50_95", "precision", "recall", "params", "gflops"):
            assert key in metrics, (v, key)
        info = json.loads((repo / "reports/metrics/info" / f"{v}.json").read_text())
        assert info["profile"] == "smoke" and info["dataset"].startswith("synthetic")
    for v in params["evaluate"]["online_variants"]:
        for mode in params["evaluate"]["online_modes"]:
            assert "map50" in json.loads((repo / "reports/metrics/online" / v / f"{mode}.json").read_text())
    for v in params["export"]["variants"]:
        assert (repo / params["export"]["out_dir"] / v / "model.onnx").is_file()
        assert list((repo / "reports/latency").glob(f"{v}-*.json")), v
    tables = (repo / "reports/tables.md").read_text()
    for heading in ("Table I", "Table II", "Table III"):
        assert heading in tables
    import cv2

    assert "online ORB, long mode `cascade`" in tables
    figures = sorted((repo / "reports/figures").glob("*.png"))
    assert len(figures) >= 4
    for fig in figures:
        assert cv2.imread(str(fig)) is not None, fig
    # Everything is cached: a second repro has nothing to do.
    status = _sh(["dvc", "status"], repo, timeout=120)
    assert "changed" not in status, status
