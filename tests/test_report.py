"""pipeline.report: tables.md from hand-made metrics files; missing rows say why."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pipeline import contracts, paper
from pipeline.report import run

INFO_KEYS = ("variant", "dataset", "profile", "epochs", "imgsz", "hardware", "speed_ms")


def fake_metrics(name: str, map50: float, profile: str = "smoke", **extra) -> dict:
    """What pipeline.evaluate writes for a run (metrics and info keys together; write_metrics splits them)."""
    m = {"variant": name, "map50": map50, "map50_95": map50 / 2, "precision": map50 + 0.1, "recall": map50 - 0.05,
         "coco_map50": map50 + 0.002, "coco_map50_95": map50 / 2 + 0.001, "coco_map50_ignore": map50 + 0.01,
         "coco_map50_95_ignore": map50 / 2, "crosscheck_diff": 0.002, "crosscheck_ok": 1,
         "params": 3013329, "gflops": 8.095, "gflops_imgsz": 0.081, "dataset": "synthetic (data/raw/synthetic)",
         "profile": profile, "epochs": 1, "imgsz": 64, "hardware": "Test CPU x2 cores; torch device cpu",
         "speed_ms": {"preprocess": 0.1, "inference": 3.2, "postprocess": 0.2}}
    m.update(extra)
    return m


def write_metrics(cfg, metrics: dict[str, dict]) -> None:
    """Metrics (numbers), info (the rest) and PR files in evaluate's layout."""
    d = cfg.evaluate.metrics_dir
    for name, m in metrics.items():
        for path, doc in ((contracts.metrics_path(d, name), {k: v for k, v in m.items() if k not in INFO_KEYS}),
                          (contracts.info_path(d, name), {k: v for k, v in m.items() if k in INFO_KEYS})):
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(doc))
        pr = [{"recall": r, "precision": max(0.0, m["map50"] + 0.3 - r / 2)} for r in np.linspace(0, 1, 101)]
        contracts.pr_path(d, name).parent.mkdir(parents=True, exist_ok=True)
        contracts.pr_path(d, name).write_text(json.dumps({"pr": pr}))


def test_report_from_hand_made_metrics(tmp_path, smoke_cfg):
    cfg = smoke_cfg
    write_metrics(cfg, {
        "rgb": fake_metrics("rgb", 0.30),
        "short_mga": fake_metrics("short_mga", 0.40),
        "dual_mga": fake_metrics("dual_mga", 0.55, map50_online_cascade=0.50, map50_95_online_cascade=0.24,
                                 precision_online_cascade=0.6, recall_online_cascade=0.45,
                                 mask_iou_online_cascade=0.71, frontend_ms_online_cascade=9.5,
                                 map50_online_direct=0.53, map50_95_online_direct=0.26, precision_online_direct=0.61,
                                 recall_online_direct=0.47, mask_iou_online_direct=0.83,
                                 frontend_ms_online_direct=11.5),
        "dual_mga_uniform_pad": fake_metrics("dual_mga_uniform_pad", 0.45, profile="paper"),  # stale
        "yolov8s": fake_metrics("yolov8s", 0.99),  # not configured in smoke: must not be reported
    })
    out = tmp_path / "reports"
    written = run(cfg, out_dir=out)
    assert set(written) == {"tables"}
    md = (out / "tables.md").read_text()
    for heading in ("Table I", "Table II", "Table III", "Asymmetric", "cross-check", "latency", "Moving against",
                    "Inside MGA", "Training schedule"):
        assert heading in md, heading
    # every table carries this run's protocol and the paper's
    assert md.count("> **This run**: dataset synthetic (") >= 5
    assert md.count("profile `smoke`, epochs 1, imgsz 128, training device `cpu`, evaluated on Test CPU") >= 5
    assert md.count("torch device cpu, checkpoint `last.pt` (the final epoch: no checkpoint selected") >= 5  # evaluate.weights
    assert "Not VisDrone-VID" in md and paper.SETUP_LINE in md
    # the paper's own numbers, beside ours
    for row in paper.TABLE1.values():
        assert f"| {row.label} |" in md and f"{row.map50:.1f}" in md and f"{row.fps:.1f}" in md
    for row in paper.TABLE2.values():
        assert f"{row.map50:.1f}" in md and f"{row.map50_95:.1f}" in md
    for row in paper.TABLE3.values():
        assert f"{row.precision:.1f}" in md and f"{row.recall:.1f}" in md
    for row in paper.LATENCY:
        assert f"{row.ms:.2f}" in md
    # ours
    assert "| 30.0 | 23.3 |" in md and "| 55.0 | 27.4 |" in md  # rgb, dual_mga mAP50 beside the paper's
    assert "+25.0" in md  # dual_mga vs rgb in Table II
    assert "| 50.0 | 24.0 |" in md and "0.710" in md and "| 9.5 |" in md  # online ORB masks row (cascade)
    # one row per long mode of evaluate.online_modes: measured ones with numbers, the others say so
    assert list(cfg.evaluate.online_modes) == ["cascade", "direct", "refine"]
    rows = {m: next(line for line in md.splitlines() if f"long mode `{m}`" in line) for m in ("cascade", "direct",
                                                                                              "refine")}
    assert "(Δ mAP50 -5.0)" in rows["cascade"] and "paper: homography cascade" in rows["cascade"]
    assert "(Δ mAP50 -2.0)" in rows["direct"] and "| 53.0 | 26.0 |" in rows["direct"] and "0.830" in rows["direct"]
    assert "| 11.5 |" in rows["direct"]
    assert "not measured" in rows["refine"]
    assert sum("serving default" in r for r in rows.values()) == 1
    assert f"long mode `{cfg.masks.online.long_mode}`" in next(r for r in rows.values() if "serving default" in r)
    assert "99.0" not in md  # yolov8s metrics file exists but the smoke profile does not configure it
    # rows without numbers say why
    assert "not run in this profile (`smoke` has no variant `rtdetr_l`" in md
    assert "missing: run `dvc repro evaluate@long_mga`" in md
    assert "stale:" in md and "profile `paper`" in md
    assert "latency stage has not run" in md


def test_seeds_give_mean_std_and_paired_intervals(tmp_path, smoke_cfg):
    cfg = smoke_cfg
    write_metrics(cfg, {"rgb": fake_metrics("rgb", 0.30, map50_moving=0.2, map50_static=0.4, recall_moving=0.5,
                                            recall_static=0.6),
                        "dual_mga": fake_metrics("dual_mga", 0.50, map50_moving=0.45, map50_static=0.41,
                                                 mga_attention={"P3": {"moving": 0.8, "static": 0.3,
                                                                       "background": 0.25, "mask_on": 0.9,
                                                                       "mask_off": 0.2}})})
    summary = {"rgb": {"seeds": [0, 1], "map50": {"mean": 0.31, "std": 0.02, "values": [0.3, 0.32]}},
               "dual_mga": {"seeds": [0, 1], "map50": {"mean": 0.48, "std": 0.03, "values": [0.5, 0.46]},
                            "delta_map50_vs_rgb": {"mean": 0.17, "ci95": [0.05, 0.29], "values": [0.2, 0.14],
                                                   "n": 2, "shown": 1},
                            "delta_map50_moving_vs_rgb": {"mean": 0.2, "ci95": [-0.1, 0.5], "values": [0.25, 0.15],
                                                          "n": 2, "shown": 0}}}
    contracts.summary_path(cfg.evaluate.metrics_dir).write_text(json.dumps(summary))
    md = (run(cfg, out_dir=tmp_path)["tables"]).read_text()
    assert "48.0 ± 3.0 (n=2)" in md and "31.0 ± 2.0 (n=2)" in md
    assert "+17.0 [+5.0, +29.0] **shown**" in md
    assert "+20.0 [-10.0, +50.0] not shown" in md  # the moving split's interval holds 0
    assert "| `dual_mga` | P3 | 0.800 | 0.300 | 0.250 | 0.900 | 0.200 |" in md
    assert "A difference is **shown** only when its interval excludes 0" in md


def test_report_with_nothing_evaluated_still_writes_everything(tmp_path, smoke_cfg):
    out = tmp_path / "reports"
    run(smoke_cfg, out_dir=out)
    md = (out / "tables.md").read_text()
    assert md.count("missing: run `dvc repro evaluate@") >= 6


def test_latency_table_uses_the_latency_files(tmp_path, smoke_cfg):
    cfg = smoke_cfg
    write_metrics(cfg, {"dual_mga": fake_metrics("dual_mga", 0.5), "rgb": fake_metrics("rgb", 0.3)})
    from pipeline import contracts

    lat = Path(cfg.export.latency_dir)
    (lat / "metrics").mkdir(parents=True)
    (lat / "info").mkdir(parents=True)
    ms = lambda x: {"median": x - 1, "p95": x + 5, "mean": x}  # noqa: E731  (pipeline.latency's format)
    numbers, info = contracts.split_latency({
        "schema": 1, "variant": "dual_mga", "backend": "onnxruntime", "hardware_label": "Test CPU",
        "hardware": {"cpu": "Test CPU"}, "detector_ms": ms(20.0), "frontend_orb_ms": ms(10.0),
        "frontend_sift_ms": ms(100.0), "frontend_orb_direct_ms": ms(12.5), "end_to_end_ms": ms(31.25), "fps": {"median": 33.0, "mean": 32.5},
        "mga_overhead": {"baseline": "rgb", "detector_ratio": 1.04, "end_to_end_ratio": 1.5}})
    (lat / "metrics" / "dual_mga-onnxruntime.json").write_text(json.dumps(numbers))
    (lat / "info" / "dual_mga-onnxruntime.json").write_text(json.dumps(info))
    (lat / "metrics" / "dual_mga-torch.json").write_text(json.dumps({"detector_ms": 40.0}))  # no info file
    (lat / "metrics" / "broken.json").write_text("{not json")
    out = tmp_path / "reports"
    run(cfg, out_dir=out)
    md = (out / "tables.md").read_text()
    assert "| 20.00 (50.0) | 40.00 (25.0) | 13.87 |" in md  # detector: onnxruntime, torch, paper
    assert "| 31.25 (32.0) | – | 26.15 | 38.2 |" in md  # end to end (the torch file has none)
    assert "| 10.00 (100.0) |" in md and "| 100.00 (10.0) |" in md
    assert "| Front end, ORB, long mode `direct` | 12.50 (80.0) | – |" in md
    assert "measured on Test CPU" in md
    assert "50.0 (onnxruntime, Test CPU)" in md  # Table I FPS prefers onnxruntime over torch
    assert "latency stage has not run" not in md
    assert "detector 1.040x rgb, end to end 1.500x (paper: 79.6 / 72.1 FPS = 1.104x)" in md


def test_tracking_table(tmp_path, smoke_cfg):
    from pipeline.report import table_tracking

    cfg = smoke_cfg  # smoke: dual_mga x {bytetrack, botsort}
    d = cfg.evaluate.metrics_dir
    m = {"hota": 0.612, "mota": 0.5, "idf1": 0.7, "id_switches": 3, "frontend_for_tracker": 0, "gt_dets": 120,
         "gt_ids": 9}
    contracts.update_timing(cfg.train.timing_dir, "track_dual_mga_botsort", "track",
                            {"tracker_ms": 0.84, "frontend_ms": 9.1, "detector_ms": 30.0, "hardware": "Test CPU"})
    for path, doc in ((contracts.track_metrics_path(d, "dual_mga", "botsort"), m),
                      (contracts.track_info_path(d, "dual_mga", "botsort"), {"profile": "smoke"}),
                      (contracts.track_metrics_path(d, "dual_mga", "bytetrack"), m),
                      (contracts.track_info_path(d, "dual_mga", "bytetrack"), {"profile": "paper"})):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(doc))
    md = table_tracking(cfg)
    lines = md.splitlines()
    assert len(lines) == 2 + 6  # rgb and dual_mga x three trackers
    ours = next(ln for ln in lines if "`dual_mga`" in ln and "our homography" in ln)
    assert "| 61.2 | 50.0 | 70.0 | 3 | 0.84 | – | 120 / 9 |" in ours
    assert "stale" in next(ln for ln in lines if "`dual_mga`" in ln and "| ByteTrack" in ln)
    assert "not run in this profile" in next(ln for ln in lines if "`rgb`" in ln and "our homography" in ln)
    assert "not run in this profile" in next(ln for ln in lines if "`dual_mga`" in ln and "own GMC" in ln)


def test_class_agnostic_table_and_the_oracle_labelled_a_control(tmp_path, smoke_cfg):
    cfg = smoke_cfg
    agn = lambda a, m, s: {"map50_agnostic": a, "map50_agnostic_moving": m, "map50_agnostic_static": s,  # noqa: E731
                           "recall_agnostic_moving": m + 0.1, "recall_agnostic_static": s + 0.1}
    write_metrics(cfg, {"rgb": fake_metrics("rgb", 0.30, **agn(0.6, 0.5, 0.7)),
                        "dual_mga_oracle": fake_metrics("dual_mga_oracle", 0.35, mask="oracle",
                                                        **agn(0.65, 0.62, 0.55))})
    md = (run(cfg, out_dir=tmp_path)["tables"]).read_text()
    assert "## Found apart from classified" in md
    row = next(line for line in md.splitlines() if line.startswith("| `dual_mga_oracle` (control")
               and "65.0" in line)
    assert "| 65.0 | +5.0 (seed 0 only) | 62.0 | +12.0 (seed 0 only) | 55.0 | -15.0 (seed 0 only) | 72.0 | 65.0 | 35.0 |" in row
    # the control is labelled in every table it appears in
    for line in md.splitlines():
        if "`dual_mga_oracle`" in line:
            assert "(control: ceiling, not deployable)" in line, line
    assert "*mask_quality stage has not run" in md


def test_mask_quality_table(tmp_path, smoke_cfg):
    cfg = smoke_cfg
    rec = {"frames": 90, "moving_boxes": 400, "moving_covered": 0.15, "moving_mean_cover": 0.13,
           "speed": {"lt_1": {"boxes": 100, "covered": 0.06, "mean_cover": 0.05},
                     "1_2": {"boxes": 100, "covered": 0.1, "mean_cover": 0.1},
                     "2_4": {"boxes": 100, "covered": 0.2, "mean_cover": 0.2},
                     "ge_4": {"boxes": 100, "covered": None, "mean_cover": None}}, "speed_unknown": 0,
           "static_boxes": 300, "static_false_motion": 0.0, "static_mean_cover": 0.0, "background_fp": 0.0009,
           "ghost_short": 0.01, "ghost_long": None, "frames_no_long_ref": 0.1667, "moving_boxes_no_long_ref": 0.17}
    doc = {"cover": 0.3, "speed_bins": [1.0, 2.0, 4.0], "set_threshold": 128, "intervals": {"short": 1, "long": 5},
           "kinds": {"dual": {"val": rec}, "oracle": {"val": rec}, "online_cascade_dual": {"val": rec}}}
    f = contracts.mask_quality_path(cfg.evaluate.metrics_dir)
    f.parent.mkdir(parents=True, exist_ok=True)
    f.write_text(json.dumps(doc))
    md = (run(cfg, out_dir=tmp_path)["tables"]).read_text()
    assert "| mask | split | frames | moving boxes | moving covered ≥ 30 % px |" in md
    assert ("| `dual` | val | 90 | 400 | 15.0 | 13.0 | 6.0 (100) | 10.0 (100) | 20.0 (100) | – (100) | 0.0 | 0.09 "
            "| 1.0 | – | 16.7 | 17.0 |") in md
    assert "| `oracle` (sanity row: the true moving boxes) | val |" in md
    assert "| `dual`, online, long mode `cascade` | val |" in md
    f.write_text("{}")
    assert "unreadable" in (run(cfg, out_dir=tmp_path)["tables"]).read_text()


def test_timing_section_reads_one_section_and_warns_on_an_unreadable_record(smoke_cfg, caplog):
    from pipeline.results import timing_section

    cfg = smoke_cfg
    contracts.update_timing(cfg.train.timing_dir, "track_rgb_bytetrack", "track", {"tracker_ms": 0.5})
    assert timing_section(cfg, "track_rgb_bytetrack", "track") == {"tracker_ms": 0.5}
    assert timing_section(cfg, "track_rgb_bytetrack", "evaluate") == {}  # another section: empty
    assert timing_section(cfg, "no_such_run", "track") == {} and not caplog.records  # missing: empty, silent
    contracts.timing_path(cfg.train.timing_dir, "broken").write_text("{not json")
    assert timing_section(cfg, "broken", "track", "tracking ms") == {}
    assert "broken.json: unreadable" in caplog.text and "tracking ms are left out" in caplog.text


def test_reference_table_pairs_the_same_seeds_in_another_profiles_metrics(tmp_path, smoke_cfg):
    """The budget's report: this profile's means and paired differences beside the reference profile's (the demo's)
    on the same runs; the numbers below are computed by hand."""
    from pipeline.summarize import run as summarize

    cfg = smoke_cfg
    cfg.ablation.runs = {k: cfg.ablation.runs[k] for k in ("rgb", "rgb_s1", "dual_mga", "dual_mga_s1")}
    keys = {k: 0.4 for k in ("map50_moving", "map50_static", *contracts.AGNOSTIC_KEYS)}
    here = {"rgb": 0.50, "rgb_s1": 0.52, "dual_mga": 0.55, "dual_mga_s1": 0.53}  # deltas +5, +1: mean +3.0
    there = {"rgb": 0.30, "rgb_s1": 0.34, "dual_mga": 0.31, "dual_mga_s1": 0.32}  # deltas +1, -2: mean -0.5
    variant = lambda run: run.split("_s")[0]  # noqa: E731
    write_metrics(cfg, {r: fake_metrics(variant(r), v, **keys) for r, v in here.items()})
    ref = tmp_path / "reference"
    ref_cfg = cfg.copy()
    ref_cfg.evaluate.metrics_dir = str(ref)
    write_metrics(ref_cfg, {r: fake_metrics(variant(r), v, profile="demo", epochs=20, **keys) for r, v in there.items()})
    summarize(cfg)

    assert "Beside the reference profile" not in run(cfg, out_dir=tmp_path / "none")["tables"].read_text()
    cfg.evaluate.reference_metrics_dir = str(ref)
    md = run(cfg, out_dir=tmp_path)["tables"].read_text()
    section = md.split("## Beside the reference profile")[1].split("\n## ")[0]
    assert "`demo` (20 epochs)" in section and "`smoke` (1 epochs)" in section
    ours = next(ln for ln in section.splitlines() if ln.startswith("| `dual_mga`") and "| class-aware mAP50 |" in ln)
    cells = [c.strip() for c in ours.strip("|").split("|")]
    assert cells[2:5] == ["0, 1", "54.0", "31.5"]
    assert cells[5].startswith("+3.0 [") and cells[6] == "2.8"  # SD of (+5, +1)
    assert cells[7].startswith("-0.5 [") and cells[8] == "2.1"  # SD of (+1, -2)
    base = next(ln for ln in section.splitlines() if ln.startswith("| `rgb`") and "| class-aware mAP50 |" in ln)
    assert "| 51.0 | 32.0 | (baseline) |" in base
    assert "`dual_concat`" not in section  # not trained in this profile: no row

    # a reference run of another variant under the same name is refused in its row, not paired
    contracts.info_path(ref, "dual_mga_s1").write_text(json.dumps({"variant": "rgb"}))
    md = run(cfg, out_dir=tmp_path)["tables"].read_text()
    assert "dual_mga_s1.json is of variant `rgb`, not `dual_mga`" in md


def test_schedule_reads_the_curves_in_git_then_the_timing_record_never_the_run_folder(tmp_path, smoke_cfg):
    """The training-schedule table rebuilds on a clone without run folders: epochs from the run's metrics
    (evaluate's ``epochs_run``), optimiser steps from its curves copy (evaluate's), else from its timing record (runs
    evaluated before the copy existed), else "–"."""
    from pipeline.report import _optimizer_steps

    cfg = smoke_cfg
    curves = contracts.curves_path(cfg.evaluate.metrics_dir, "rgb")
    curves.parent.mkdir(parents=True, exist_ok=True)
    curves.write_text("epoch,train/box_loss,optimizer_steps\n1,3.0,23\n2,2.5,46\n3,2.2,69\n")
    contracts.update_timing(cfg.train.timing_dir, "rgb", "train", {"epoch_seconds": {"1": 1.0}, "optimizer_steps": 5})
    assert _optimizer_steps(cfg, "rgb") == "69"  # the curves win over the timing record
    contracts.update_timing(cfg.train.timing_dir, "dual_mga", "train",
                            {"epoch_seconds": {"1": 1.0}, "optimizer_steps": 1380})  # epochs: the metrics' 60
    assert _optimizer_steps(cfg, "dual_mga") == "1380"  # no curves copy: the timing record
    assert _optimizer_steps(cfg, "short_mga") == "–"  # neither
    write_metrics(cfg, {"rgb": fake_metrics("rgb", 0.30, epochs_run=3),
                        "dual_mga": fake_metrics("dual_mga", 0.35, epochs_run=60)})
    md = (run(cfg, out_dir=tmp_path / "reports")["tables"]).read_text()
    assert "| `rgb` | rgb, rgb_s1 | 3 | 69 |" in md and "| `dual_mga` | dual_mga, dual_mga_s1 | 60 | 1380 |" in md, md
    assert not contracts.run_dir(cfg.train.out_dir, "rgb").exists()  # no run folder was needed
