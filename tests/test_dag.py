"""End to end: the whole DVC DAG on the smoke profile in a throw-away copy of the repository.

This is the default test run's one end-to-end smoke: every stage runs, every table and figure file is
produced and parses, and a second `dvc repro` finds nothing to do.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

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


@pytest.mark.timeout(2100)  # a whole DAG in a copy: minutes on 2 cores, 20+ on a machine shared by 7 jobs
def test_smoke_dag_end_to_end(tmp_path):
    repo = _copy_repo(tmp_path / "repo")
    _sh([sys.executable, "-m", "pipeline.compose", "experiment=smoke"], repo)
    # every stage process records the params keys it reads (tests/params_trace/sitecustomize.py)
    trace = tmp_path / "params_trace"
    trace.mkdir()
    env = {**os.environ, "PIPELINE_PARAMS_TRACE": str(trace),
           "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO / "tests" / "params_trace"), os.environ.get("PYTHONPATH")]))}
    proc = subprocess.run(["dvc", "repro"], cwd=repo, env=env, capture_output=True, text=True, timeout=1500)
    assert proc.returncode == 0, f"dvc repro failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-6000:]}"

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
        curves = repo / "reports/metrics/curves" / f"{v}.csv"  # the training curves, in git beside the metrics
        assert curves.read_text() == (repo / "models" / v / "results.csv").read_text(), v
    summary = json.loads((repo / "reports/metrics/summary.json").read_text())
    assert set(summary) == {r["variant"] for r in params["ablation"]["runs"].values()}  # every variant with a run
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
            assert {"hota", "mota", "idf1", "id_switches", "frames"} <= set(m) and "tracker_ms" not in m, (v, t)
            timing = json.loads((repo / params["train"]["timing_dir"] / f"track_{v}_{t}.json").read_text())
            assert timing["track"]["tracker_ms"] > 0, (v, t)
    quality = json.loads((repo / "reports/metrics/mask_quality.json").read_text())["kinds"]
    assert {"short", "long", "dual", "oracle"} <= set(quality) and set(quality["dual"]) == {"train", "val"}
    assert all(f"online_{m}_dual" in quality for m in params["evaluate"]["online_modes"])
    assert quality["oracle"]["val"]["moving_covered"] > 0.9  # the truth covers the moving boxes it is made of
    tables = (repo / "reports/tables.md").read_text()
    assert "Tracking (beyond the paper)" in tables
    assert "## Mask quality per kind" in tables and "## Found apart from classified" in tables
    assert "`dual_mga_oracle` (control: ceiling, not deployable)" in tables
    for heading in ("Table I", "Table II", "Table III"):
        assert heading in tables
    import cv2

    assert "online ORB, long mode `cascade`" in tables
    figures = sorted((repo / "reports/figures").glob("*.png"))
    assert len(figures) >= 4
    for fig in figures:
        assert cv2.imread(str(fig)) is not None, fig
    # The static analysis that derives each stage's params (tests/test_architecture.py) covers every key a stage
    # process really read, so dvc.yaml misses none.
    from test_architecture import _key_prefix, module_file, params_read

    traces = [json.loads(f.read_text()) for f in sorted(trace.glob("*.json"))]
    assert len(traces) >= len(runs), [t["argv"] for t in traces]
    for t in traces:
        rel = Path(t["argv"][0]).resolve().relative_to((repo / "pipeline").resolve()).with_suffix("")
        static = params_read(module_file("pipeline." + ".".join(rel.parts)))
        missed = [k for k in t["keys"] if _key_prefix(k.split(".")) == k
                  and not any(k == s or k.startswith(s + ".") or s.startswith(k + ".") for s in static)]
        assert not missed, (t["argv"], missed)
    # The one DVC metric (map50.json: each variant's mean mAP50) is what `dvc metrics show` and `dvc exp show`
    # list; every other number is a plain JSON output (as DVC metrics, their 843 columns were unreadable).
    shown = json.loads(subprocess.run(["dvc", "metrics", "show", "--json"], cwd=repo, capture_output=True,
                                      text=True, timeout=120, check=True).stdout)
    files = next(iter(shown.values()))["data"]
    assert list(files) == ["reports/metrics/map50.json"], list(files)
    doc = files["reports/metrics/map50.json"]
    assert "error" not in doc and doc["data"] == {v: summary[v]["map50"]["mean"] for v in summary}
    assert all(isinstance(x, float) for x in doc["data"].values())
    table = _sh(["dvc", "metrics", "show"], repo, timeout=120)
    assert max(len(line) for line in table.splitlines()) <= 200, table
    exp = json.loads(subprocess.run(["dvc", "exp", "show", "--json"], cwd=repo, capture_output=True, text=True,
                                    timeout=120, check=True).stdout)
    ws = exp[0]["data"]
    n_metric_columns = sum(len(leaves_of(f["data"])) for f in ws["metrics"].values())
    assert n_metric_columns == len(summary) <= 60, n_metric_columns
    # `dvc exp show` in a 200-column terminal (its pager; the table as less shows it): the first screen shows
    # every metric header and value in full, before the params and deps that scroll in from the right.
    first = _exp_show_screen(repo, 200).splitlines()
    header = next(line for line in first if "Experiment" in line)
    row = next(line for line in first if line.lstrip().startswith("workspace"))
    end = max(header.find(v) + len(v) for v in summary)
    assert all(v in header for v in summary) and "…" not in header[:end] + row[:end], "\n".join(first)
    # Offline plots: the HTML template (.dvc/config plots.html_template) inlines vega; no script is fetched.
    _sh(["dvc", "plots", "show"], repo, timeout=300)
    html = (repo / "dvc_plots" / "index.html").read_text()
    assert "<script src=" not in html and "vegaEmbed(" in html and "vega-lite 5.2.0" in html
    # Everything is cached: a second repro has nothing to do.
    status = _sh(["dvc", "status"], repo, timeout=120)
    assert "changed" not in status, status
    # Deps are per file, so an edit of pipeline/yolo/track.py reruns the track stages only.
    track_py = repo / "pipeline/yolo/track.py"
    original = track_py.read_text()
    track_py.write_text(original + "# touched by tests/test_dag.py\n")
    status = _sh(["dvc", "status"], repo, timeout=120)
    assert "track@" in status and "train@" not in status and "evaluate@" not in status, status
    track_py.write_text(original)
    # A rerun of the masks stage with unchanged inputs writes the same data (timings are not in it), so
    # dvc.lock keeps its hashes and no stage downstream is out of date. The masks are removed first: a resumed run
    # that skips every frame would prove nothing (on the smoke data the recompute takes seconds).
    lock = (repo / "dvc.lock").read_text()
    shutil.rmtree(repo / params["masks"]["out_dir"])
    _sh(["dvc", "repro", "-f", "-s", "masks"], repo, timeout=600)
    assert _outs(repo, "masks") == _outs_of(lock, "masks")
    status = _sh(["dvc", "status"], repo, timeout=120)
    assert "changed" not in status, status
    # Timings are not in dvc.lock: a forced rerun of every timed stage on unchanged inputs writes the same outputs
    # (the seconds, step floors and ms go to timing records and the latency files, which no stage declares).
    lock = (repo / "dvc.lock").read_text()
    ev, mode = params["evaluate"]["online_variants"][0], params["evaluate"]["online_modes"][0]
    tv, tt = params["track"]["variants"][0], params["track"]["trackers"][0]
    for stage in ("train@rgb", "evaluate@rgb", f"online_masks@{mode}", f"evaluate_online@{ev}-{mode}",
                  f"track@{tv}-{tt}", "latency"):
        _sh(["dvc", "repro", "-f", "-s", stage], repo, timeout=900)
        assert _outs(repo, stage) == _outs_of(lock, stage), stage
    assert json.loads((repo / params["train"]["timing_dir"] / f"online_masks_{mode}.json").read_text())
    timing = json.loads((repo / params["train"]["timing_dir"] / "rgb.json").read_text())
    assert timing["train"]["floor_step_seconds"] > 0 and "inference" in timing["evaluate"]["speed_ms"]
    assert "speed_ms" not in json.loads((repo / "reports/metrics/info/rgb.json").read_text())
    status = _sh(["dvc", "status"], repo, timeout=120)
    assert "changed" not in status, status
    # Per-run deps: a change of the oracle's packed set reruns the oracle's runs and no other run.
    oracle_runs = {r for r, x in params["ablation"]["runs"].items() if x["mask"] == "oracle"}
    assert oracle_runs and len(oracle_runs) < len(runs)
    label = sorted((repo / params["data"]["packed_dir"] / "oracle" / "labels" / "val").glob("*.txt"))[0]
    original = label.read_text()
    label.write_text(original + "\n")
    changed = _changed_stages(_sh(["dvc", "status"], repo, timeout=120))
    per_run = {s for s in changed if s.startswith(("train@", "evaluate@"))}
    assert per_run == {f"{s}@{r}" for s in ("train", "evaluate") for r in oracle_runs}, changed
    label.write_text(original)
    # Adding a mask kind (the toy kind of tests/test_kinds_dag.py) leaves every run unchanged, before and after the
    # new kind's masks and packed set are made.
    from test_kinds_dag import ANCHOR, TOY

    reg = repo / "pipeline/motion/kinds.py"
    reg.write_text(reg.read_text().replace(ANCHOR, TOY + ANCHOR, 1))
    conf = repo / "conf/masks/default.yaml"
    text = conf.read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("kinds: ["))
    conf.write_text(text.replace(line, line.replace("]", ", toy]", 1), 1).replace(
        "kind_params:", "kind_params:\n  toy:\n    grow: 3", 1))
    _sh([sys.executable, "-m", "pipeline.compose", "experiment=smoke"], repo)
    for when in ("before", "after"):
        changed = _changed_stages(_sh(["dvc", "status"], repo, timeout=120))
        assert not {s for s in changed if s.startswith(("train@", "evaluate@"))}, (when, changed)
        if when == "before":
            _sh(["dvc", "repro", "pack@toy"], repo, timeout=600)


def _changed_stages(status: str) -> set[str]:
    """The stage names `dvc status` lists (its unindented ``name:`` lines)."""
    return {ln.strip().rstrip(":") for ln in status.splitlines() if ln.strip() and not ln[0].isspace()
            and ln.rstrip().endswith(":")}


def leaves_of(d) -> list:
    """The leaf values of a nested dict (what `dvc exp show` makes columns of)."""
    if isinstance(d, dict):
        return [x for v in d.values() for x in leaves_of(v)]
    return [d]


def _outs_of(lock_text: str, stage: str) -> list:
    import yaml

    return yaml.safe_load(lock_text)["stages"][stage]["outs"]


def _outs(repo, stage: str) -> list:
    return _outs_of((repo / "dvc.lock").read_text(), stage)


def _exp_show_screen(repo, columns: int) -> str:
    """The first ``columns`` characters of every line `dvc exp show` prints on a terminal that wide (DVC renders for
    its pager, which chops lines; `cat` as the pager keeps them)."""
    import fcntl
    import os
    import pty
    import re
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 50, columns, 0, 0))
    env = {**os.environ, "DVC_PAGER": "cat", "COLUMNS": str(columns), "TERM": "xterm"}
    env.pop("LESS", None)
    proc = subprocess.Popen(["dvc", "exp", "show"], cwd=repo, stdin=slave, stdout=slave, stderr=slave, env=env)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:  # the child closed its end
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=120)
    os.close(master)
    text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", b"".join(chunks).decode("utf-8", "replace"))
    return "\n".join(line[:columns] for line in text.replace("\r", "").splitlines())
