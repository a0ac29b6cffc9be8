"""pipeline.latency: real per-frame measurements for both variants and every available backend."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from export_helpers import exported_env
from pipeline.results import load_latency


def _only_numbers(doc) -> bool:
    if isinstance(doc, dict):
        return all(_only_numbers(v) for v in doc.values())
    return isinstance(doc, (int, float)) and not isinstance(doc, bool)


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    from pipeline import latency

    cfg = exported_env(tmp_path_factory)
    for sub in ("metrics", "info"):  # an earlier run's record of a backend this run does not measure
        stale = Path(cfg.export.latency_dir) / sub / "dual_mga-tensorrt.json"
        stale.parent.mkdir(parents=True, exist_ok=True)
        stale.write_text("{}")
    return cfg, latency.run(cfg)


def test_latency_files_and_schema(records) -> None:
    cfg, recs = records
    out = Path(cfg.export.latency_dir)
    names = ["dual_mga-onnxruntime.json", "dual_mga-torch.json", "rgb-onnxruntime.json", "rgb-torch.json"]
    assert sorted(p.name for p in (out / "metrics").iterdir()) == names
    assert sorted(p.name for p in (out / "info").iterdir()) == names  # the stale tensorrt record is gone
    # the stage's DVC output names the records and holds no timing: a rerun on unchanged inputs hashes the same
    index = json.loads((out / "records.json").read_text())["records"]
    assert sorted(f"{r['variant']}-{r['backend']}.json" for r in index) == names
    assert all(set(r) == {"variant", "backend", "channels", "imgsz", "weights", "profile", "frames", "warmup"}
               for r in index)
    by_file = {r["_file"]: r for r in load_latency(out)}
    for p in (out / "metrics").iterdir():
        assert _only_numbers(json.loads(p.read_text())), p  # what `dvc metrics show` lists
        r = by_file[p.name]
        assert r["schema"] == 2 and r["frames"] == cfg.export.latency_frames
        for k in ("frontend_orb_ms", "frontend_sift_ms", "preprocess_ms", "detector_ms", "postprocess_ms",
                  "end_to_end_ms", "frontend_orb_cascade_ms", "frontend_orb_direct_ms", "frontend_orb_refine_ms"):
            assert set(r[k]) == {"median", "p95", "mean"} and r[k]["median"] > 0, (p.name, k)
            assert r[k]["p95"] >= r[k]["median"]
        assert r["fps"]["median"] == pytest.approx(1000 / r["end_to_end_ms"]["median"], rel=1e-2)
        serving = r[f"frontend_orb_{cfg.masks.online.long_mode}_ms"]
        assert serving == r["frontend_orb_ms"]  # the serving mode's column is the front end the detectors got
        assert r["hardware"]["cpu_threads"] >= 1 and r["hardware"]["cpu"]
        assert r["versions"]["onnxruntime"] and r["versions"]["torch"]


def test_end_to_end_and_mga_overhead(records) -> None:
    cfg, recs = records
    assert [r for r in load_latency(cfg.export.latency_dir) if r.pop("_file")] == sorted(
        recs, key=lambda r: (r["variant"], r["backend"]))  # the two files join back into the measured record
    by = {(r["variant"], r["backend"]): r for r in recs}
    for backend in ("torch", "onnxruntime"):
        rgb, mga = by[("rgb", backend)], by[("dual_mga", backend)]
        assert rgb["mga_overhead"] is None
        o = mga["mga_overhead"]
        assert o["baseline"] == "rgb" and o["goal"] == 1.05
        assert o["detector_ratio"] == pytest.approx(mga["detector_ms"]["median"] / rgb["detector_ms"]["median"],
                                                    rel=1e-3)
        # the motion variant pays for the ORB front end, the RGB baseline does not
        assert mga["end_to_end_ms"]["median"] > mga["frontend_orb_ms"]["median"]
        assert rgb["end_to_end_ms"]["median"] < rgb["detector_ms"]["median"] + rgb["frontend_orb_ms"]["median"] + 50


def test_schedule_times_only_frames_with_history() -> None:
    from pipeline.contracts import FrameRow
    from pipeline.latency import schedule

    frames = [FrameRow("a", n, f"{n}.jpg", 8, 8) for n in range(1, 8)] + [FrameRow("b", n, f"b{n}.jpg", 8, 8)
                                                                         for n in (1, 2, 4)]
    plan = list(schedule(frames, long=5, warmup=1, timed=3))
    timed = [(f.sequence, f.frame) for f, _, t in plan if t]
    assert timed == [("a", 7), ("a", 6), ("a", 7)]  # a6 is warm-up; b has no 5-frame chain; replay restarts a
    assert [f.frame for f, new, _ in plan if new][:3] == [1, 1, 4]


def test_schedule_rejects_short_sequences() -> None:
    from pipeline.config import DataError
    from pipeline.contracts import FrameRow
    from pipeline.latency import schedule

    with pytest.raises(DataError, match="consecutive"):
        list(schedule([FrameRow("a", n, "x", 8, 8) for n in (1, 2, 3)], long=5, warmup=0, timed=1))

