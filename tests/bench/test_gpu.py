"""``python -m pipeline.bench gpu --dry-run``: the GPU check runs end to end on the CPU, so it is ready when a GPU
machine is lent; the wheel set is pinned; a failed or late section does not cost the others, and fails the check
(exit 1, one summary line)."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.bench import wheels
from pipeline.bench.gpu import VARIANTS, Check, plan_for, runs_status, summary_line
from pipeline.config import load_params

REPO = Path(__file__).resolve().parents[2]
SECTIONS = ["machine", "data", "frontend", "dataset", "train", "export", "latency", "tensorrt", "stream"]
NOT_NEEDED_THERE = {"polars", "hydra-core", "dvc", "faster-coco-eval", "lap", "trackeval", "tensorrt"}


def _numbers(obj, path=""):
    """Every (path, value) of a JSON document whose value is a number or a string spelling a non-finite one."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _numbers(v, f"{path}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _numbers(v, f"{path}[{i}]")
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        yield path, obj
    elif isinstance(obj, str) and obj.lower() in ("nan", "inf", "-inf"):
        yield path, float(obj)


def _positive(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0


@pytest.fixture(scope="module")
def dry_run(tmp_path_factory):
    """(gpu.json, gpu.md, files in the output folder) of one dry run through the command line."""
    out = tmp_path_factory.mktemp("gpu")
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run([sys.executable, "-m", "pipeline.bench", "gpu", "--dry-run", "--out", str(out)], cwd=REPO,
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads((out / "gpu.json").read_text()), (out / "gpu.md").read_text(), sorted(p.name for p in out.iterdir())


def test_dry_run_writes_both_files_and_every_section_succeeds(dry_run):
    doc, text, files = dry_run
    assert files == ["gpu.json", "gpu.md"]  # atomic writes leave no temp files; nothing else comes back
    assert doc["dry_run"] is True and doc["device"] == "cpu" and doc["within_budget"] is True
    assert list(doc["sections"]) == SECTIONS
    for name, sec in doc["sections"].items():
        want = ("ok", "not available") if name == "tensorrt" else ("ok",)
        assert sec["status"] in want, (name, sec.get("error") or sec.get("reason"))
        assert sec["seconds"] >= 0
    bad = [(p, v) for p, v in _numbers(doc) if not math.isfinite(v)]
    assert not bad, bad
    m = doc["sections"]["machine"]["result"]
    assert m["cpu_count"] >= 1 and m["torch"] and m["versions"]["ultralytics"]
    assert doc["passed"] is True and doc["summary"].startswith("gpu check passed: machine ok; data ok;")
    assert text.splitlines()[4] == f"**{doc['summary']}**"  # the verdict: first line under the title and machine
    # "FP32" is FP32: the latency and stream sections ran with TF32 off, and the record says so
    for name in ("latency", "stream"):
        assert doc["sections"][name]["result"]["tf32"] == {"cudnn_allow_tf32": False, "matmul_allow_tf32": False}
    assert "TF32" in doc["precision"] and "tf32_defaults" in m


def test_dry_run_numbers_are_measured(dry_run):
    doc = dry_run[0]
    s = doc["sections"]
    size = doc["plan"]["train_sizes"][0]
    for name in VARIANTS:
        r = s["train"]["result"]["runs"][f"{name}@{size}"]
        assert r["status"] == "ok" and r["loss_finite"] and r["amp"] is False  # AMP only on a GPU
        assert r["timed_batches"] == doc["plan"]["train_batches"] - doc["plan"]["train_warmup"]
        assert r["optimizer_steps_timed"] >= 1 and r["accumulate"] == doc["plan"]["nbs"] // doc["plan"]["batch"]
        for v in (r["images_per_s"], r["s_per_batch"]["median"], r["s_per_optimizer_step"], r["setup_s"]):
            assert _positive(v), r
        e = s["export"]["result"]["variants"][f"{name}@{size}"]
        assert e["status"] == "ok" and e["weights"].startswith("trained") and e["parity"]["passed"]
        assert 0 <= e["parity"]["max_abs_diff"] <= e["parity"]["atol"] and e["onnx"]["bytes"] > 0
        d = e["parity_device_torch_vs_onnxruntime"]  # the export stage's own check, for a second pair of runtimes
        assert d["device"] == "cpu" and 0 <= d["max_abs_diff"] <= e["parity"]["atol"] and d["passed"]
        assert d["detections_match"] and d["bound"]["scores"] == e["parity"]["atol"] and len(d["nms"]) == 2
        assert e["parity"]["input_path"]["agree"]
        lat = s["latency"]["result"][str(size)][name]
        for prec in ("fp32", "fp16", "onnxruntime_cpu"):
            assert _positive(lat[prec]["median"]) and lat[prec]["p95"] >= lat[prec]["median"]
            assert lat[prec]["n"] == doc["plan"]["latency_rounds"] * (
                doc["plan"]["ort_iters"] if prec == "onnxruntime_cpu" else doc["plan"]["latency_iters"])
        assert _positive(s["latency"]["result"][str(size)]["detect_ms"][name]["total_ms"]["median"])
    ratio = s["latency"]["result"][str(size)]["ratio_dual_mga_over_rgb"]
    assert all(_positive(v) for v in ratio.values())
    fe = s["frontend"]["result"]
    assert _positive(fe["opencv_all_cores"]["ms"]["median"]) and _positive(fe["opencv_1_thread"]["ms"]["median"])
    st = s["stream"]["result"]
    for k in ("dual_mga_sequential", "dual_mga_pipelined", "rgb_sequential"):
        assert _positive(st["best_of_rounds"][k]["fps"]) and st["best_of_rounds"][k]["frames"] == st["frames"]
    assert _positive(st["pipelined_bound_fps"])


def test_dry_run_markdown_and_imports(dry_run):
    doc, text, _ = dry_run
    trt = doc["sections"]["tensorrt"]
    if trt["status"] == "not available":  # no tensorrt package here: the reason is stated
        assert trt["result"]["reason"] and f"TensorRT: not available: {trt['result']['reason']}" in text
    for heading in ("## Training throughput", "## Detector latency (batch 1)", "## ONNX export and parity",
                    "## Online front end (CPU)", "## Stream end to end", "dual_mga / rgb"):
        assert heading in text
    # what the GPU image lacks and the check must not need (the wheel set has none of these)
    assert not NOT_NEEDED_THERE & {k.lower() for k in doc["imports"]}, doc["imports"]
    assert {"ultralytics", "omegaconf"} <= set(doc["imports"])


def _cfg():
    return load_params(REPO / "params.yaml")


def test_a_failed_section_skips_its_dependants_only(tmp_path, monkeypatch):
    def broken(self):
        raise RuntimeError("synthetic failure")

    monkeypatch.setattr(Check, "data", broken)
    doc = Check(_cfg(), plan_for(True), tmp_path / "out", tmp_path / "work").run()
    secs = doc["sections"]
    assert secs["machine"]["status"] == "ok" and secs["tensorrt"]["status"] in ("ok", "not available")
    assert secs["data"]["status"] == "error" and "RuntimeError: synthetic failure" in secs["data"]["error"]
    for name in ("frontend", "dataset", "train", "export", "latency", "stream"):
        assert secs[name]["status"] == "skipped" and "did not succeed" in secs[name]["reason"], name
    assert secs["frontend"]["after_failure"] == ["data"] and "data error" in secs["frontend"]["reason"]
    text = (tmp_path / "out" / "gpu.md").read_text()
    assert "| data | error |" in text and "synthetic failure" in text
    assert doc["passed"] is False
    assert doc["summary"].startswith("gpu check FAILED: machine ok; data error (RuntimeError: synthetic failure); "
                                     "frontend skipped (after data did not succeed);")


def test_the_command_exits_non_zero_with_the_summary_line_when_a_section_fails(tmp_path, monkeypatch, caplog):
    """`python -m pipeline.bench gpu --dry-run` with one section forced to fail: exit 1, and the one line."""
    from pipeline.bench.__main__ import main

    def broken(self):
        raise RuntimeError("synthetic failure")

    monkeypatch.setattr(Check, "frontend", broken)
    with caplog.at_level("ERROR", logger="pipeline.bench.gpu"):
        code = main(["--params", str(REPO / "params.yaml"), "gpu", "--dry-run", "--out", str(tmp_path)])
    assert code == 1
    line = [r.getMessage() for r in caplog.records if r.getMessage().startswith("gpu check FAILED")]
    assert line and "frontend error (RuntimeError: synthetic failure)" in line[0]
    assert "export skipped (after dataset did not succeed)" in line[0] and "stream skipped" in line[0]
    doc = json.loads((tmp_path / "gpu.json").read_text())
    assert doc["summary"] == line[0] and doc["passed"] is False


def test_train_and_export_report_each_run_and_any_failure_fails_the_section(tmp_path):
    """A train section with one failed run is an error (not ok because another run succeeded); a run skipped by
    the training budget leaves it incomplete; the summary names each run's status. An export that timed out fails
    its variant with the reason."""
    assert runs_status({"rgb@320": {"status": "ok"}, "dual_mga@320": {"status": "error"}}) == "error"
    assert runs_status({"rgb@320": {"status": "ok"}, "rgb@640": {"status": "skipped"}}) == "incomplete"
    assert runs_status({}) == "incomplete" and runs_status({"rgb@320": {"status": "ok"}}) == "ok"
    doc = {"sections": {"machine": {"status": "ok"}, "train": {"status": "error", "result": {"runs": {
        "rgb@320": {"status": "ok"}, "dual_mga@320": {"status": "error", "error": "CUDA out of memory"}}}}}}
    line = summary_line(doc)
    assert line.startswith("gpu check FAILED: machine ok; data not run;")
    assert "train error (rgb@320 ok, dual_mga@320 error)" in line
    check = Check(_cfg(), plan_for(True), tmp_path / "out", tmp_path / "work")
    rec: dict = {}
    c = check.cfg_for(64)
    assert not check._export_record(rec, c, "rgb", None, "pipeline.export timed out after 60 s")
    assert rec == {"status": "error", "error": "pipeline.export timed out after 60 s"}
    # a failed device parity fails the check but leaves the models for the sections after it
    check.doc["sections"]["export"] = {"status": "device parity failed"}
    check.section("after_export", lambda: {"timed": True}, needs=("export",))
    check.doc["sections"]["dataset"] = {"status": "error"}
    check.section("after_dataset", lambda: {}, needs=("dataset",))
    assert check.doc["sections"]["after_export"]["status"] == "ok" and check.doc["passed"] is False
    assert check.doc["sections"]["after_dataset"]["status"] == "skipped"


def test_no_section_starts_after_the_budget(tmp_path):
    doc = Check(_cfg(), plan_for(True, budget_s=0.0), tmp_path / "out", tmp_path / "work").run()
    assert doc["sections"]["machine"]["status"] == "skipped"
    assert "time budget" in doc["sections"]["machine"]["reason"]
    assert json.loads((tmp_path / "out" / "gpu.json").read_text())["within_budget"] is False


def test_wheels_are_pinned_by_constraints(tmp_path):
    pins = wheels.pins()
    assert set(pins) == set(wheels.WHEELS) and all(pins.values())
    lines = {x.strip().lower() for x in wheels.CONSTRAINTS.read_text().splitlines()}
    assert all(f"{p}=={v}".lower() in lines for p, v in pins.items()), pins
    bad = tmp_path / "constraints.txt"
    bad.write_text("numpy==2.4.6\n")
    with pytest.raises(wheels.WheelError, match="no pin for"):
        wheels.pins(bad)
