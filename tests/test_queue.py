"""Variants side by side through DVC's experiment queue (README "Several variants at once"), on CPU with 2 jobs.

Each queued experiment trains one run with its own ``train.device`` (here both ``cpu``; ``0`` and ``1`` on a
2-GPU machine). ``train.device`` is not a parameter of the train stage, so DVC's run cache, filled by the queued
jobs, lets a plain ``dvc repro`` in the workspace restore both runs instead of training them again.
"""
from __future__ import annotations

import sys
import time

import pytest

from repo_helpers import copy_repo, sh

RUNS = ("rgb", "dual_mga")


@pytest.mark.slow
@pytest.mark.timeout(2400)  # a whole DAG in a copy: minutes on 2 cores, more on a busy machine
def test_queue_trains_two_runs_at_once_and_repro_restores_them(tmp_path):
    repo = copy_repo(tmp_path / "repo")
    sh([sys.executable, "-m", "pipeline.compose", "experiment=smoke"], repo)
    sh(["dvc", "repro", "pack"], repo, timeout=1200)  # the data stages, committed: a queued job starts from HEAD
    sh(["git", "add", "-A"], repo)
    sh(["git", "-c", "user.email=ci@example.com", "-c", "user.name=ci", "commit", "-qm", "data"], repo)
    for run in RUNS:
        # -S composes params.yaml from conf/ (DVC's Hydra integration): name the profile, then the job's device
        sh(["dvc", "exp", "run", "--queue", f"train@{run}", "-S", "experiment=smoke", "-S", "train.device=cpu",
            "-n", f"q-{run}"], repo)
    t0 = time.perf_counter()
    sh(["dvc", "queue", "start", "--jobs", "2"], repo)
    deadline = t0 + 1500
    while time.perf_counter() < deadline:
        status = sh(["dvc", "queue", "status"], repo, timeout=120)
        if not any(w in status for w in ("Running", "Queued")):
            break
        time.sleep(5)
    wall = time.perf_counter() - t0
    assert all(f"q-{run}" in status for run in RUNS), status
    assert status.count("Success") == len(RUNS), status + "\n" + sh(["dvc", "queue", "logs", f"q-{RUNS[0]}"], repo)
    print(f"queue: {len(RUNS)} runs with 2 jobs in {wall:.0f} s")

    logs = sh(["dvc", "queue", "logs", f"q-{RUNS[0]}"], repo)
    assert "Running stage 'train@rgb'" in logs and "Running stage 'pack" not in logs, logs[-3000:]  # data reused

    out = sh(["dvc", "repro", *(f"train@{run}" for run in RUNS)], repo, timeout=600)
    for run in RUNS:
        assert f"Stage 'train@{run}' is cached - skipping run" in out, out
        assert (repo / "models" / run / "weights" / "best.pt").is_file()
