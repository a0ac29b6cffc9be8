"""Stage summarize: means and sample standard deviations over seeds, paired differences with Student's t interval."""
from __future__ import annotations

import json
import math

import pytest

from pipeline import contracts
from pipeline.stats import paired_difference, spread
from pipeline.summarize import run


def test_spread_and_paired_interval_by_hand():
    s = spread([0.5, 0.6, 0.7])
    assert s["mean"] == pytest.approx(0.6) and s["std"] == pytest.approx(0.1)
    assert spread([0.5])["std"] is None
    d = paired_difference([0.10, 0.12, 0.14])  # mean 0.12, sd 0.02, t(0.975, 2) = 4.3027
    half = 4.302653 * 0.02 / math.sqrt(3)
    assert d["ci95"] == pytest.approx([0.12 - half, 0.12 + half], abs=1e-5) and d["shown"] == 1 and d["n"] == 3
    assert paired_difference([-0.05, 0.02, 0.06])["shown"] == 0  # the interval holds 0
    one = paired_difference([0.3])
    assert one["ci95"] is None and one["shown"] == 0


def _metrics(cfg, run: str, map50: float) -> None:
    f = contracts.metrics_path(cfg.evaluate.metrics_dir, run)
    f.parent.mkdir(parents=True, exist_ok=True)
    doc = {"map50": map50, "map50_95": map50 / 2, "map50_moving": map50 + 0.1, "map50_static": map50 - 0.1}
    for k in ("map50", "recall"):  # class-agnostic: a little above the per-class numbers
        doc.update({f"{k}_agnostic": map50 + 0.05, f"{k}_agnostic_moving": map50 + 0.15,
                    f"{k}_agnostic_static": map50 - 0.05})
    f.write_text(json.dumps(doc))


def test_stage_pairs_by_seed(smoke_cfg):
    cfg = smoke_cfg  # runs: rgb, rgb_s1, dual_mga, dual_mga_s1 (+ single-seed variants)
    for r in cfg.ablation.runs:
        _metrics(cfg, r, 0.3)
    _metrics(cfg, "rgb_s1", 0.2)
    _metrics(cfg, "dual_mga", 0.5)
    _metrics(cfg, "dual_mga_s1", 0.3)
    s = run(cfg)
    assert json.loads(contracts.summary_path(cfg.evaluate.metrics_dir).read_text()) == json.loads(json.dumps(s))
    assert s["rgb"]["seeds"] == [0, 1] and s["rgb"]["map50"]["values"] == [0.3, 0.2]
    d = s["dual_mga"]["delta_map50_vs_rgb"]
    assert d["values"] == [pytest.approx(0.2), pytest.approx(0.1)] and d["n"] == 2  # (0.5 - 0.3), (0.3 - 0.2)
    assert "delta_map50_vs_rgb" not in s["rgb"]
    assert s["short_mga"]["delta_map50_vs_rgb"]["n"] == 1  # seed 0 only: no interval
    assert s["dual_mga"]["delta_map50_moving_vs_rgb"]["mean"] == pytest.approx(0.15)
    # the one DVC metric: one number per variant, its mean mAP50 over seeds
    head = json.loads(contracts.headline_path(cfg.evaluate.metrics_dir).read_text())
    assert head == {v: s[v]["map50"]["mean"] for v in s}
    assert set(s) == {str(r.variant) for r in cfg.ablation.runs.values()}  # every variant that has a run
    assert head["rgb"] == pytest.approx(0.25) and head["dual_mga"] == pytest.approx(0.4)
    for k in ("map50_agnostic", "map50_agnostic_moving", "map50_agnostic_static", "recall_agnostic_moving"):
        assert s["dual_mga"][f"delta_{k}_vs_rgb"]["mean"] == pytest.approx(0.15), k
    assert s["rgb"]["map50_agnostic_moving"]["values"] == [pytest.approx(0.45), pytest.approx(0.35)]
    # a metrics file without the class-agnostic keys (evaluated before they existed) is a clear error
    _metrics(cfg, "dual_mga_s1", 0.3)
    f = contracts.metrics_path(cfg.evaluate.metrics_dir, "dual_mga_s1")
    f.write_text(json.dumps({k: v for k, v in json.loads(f.read_text()).items() if "agnostic" not in k}))
    from pipeline.config import DataError

    with pytest.raises(DataError, match="map50_agnostic"):
        run(cfg)


def test_missing_run_is_a_clear_error(smoke_cfg):
    from pipeline.config import DataError

    with pytest.raises(DataError, match="dvc repro evaluate@"):
        run(smoke_cfg)


def test_a_null_metric_is_null_and_a_missing_key_names_the_runs_file(smoke_cfg, tmp_path, caplog):
    """A split without boxes has no AP: evaluate writes null, and summarize carries it (no "rerun evaluate", no
    TypeError when the baseline's is null); a key that is absent names the run's own file and exits 2 in one line."""
    from omegaconf import OmegaConf

    from pipeline.summarize import main

    cfg = smoke_cfg
    for r in cfg.ablation.runs:
        _metrics(cfg, r, 0.3)

    def set_null(run: str, key: str) -> None:
        f = contracts.metrics_path(cfg.evaluate.metrics_dir, run)
        f.write_text(json.dumps({**json.loads(f.read_text()), key: None}))

    set_null("rgb_s1", "map50_static")  # the baseline's, in one seed
    set_null("dual_mga", "recall_agnostic_static")  # a variant's
    s = run(cfg)
    assert s["rgb"]["map50_static"] is None and s["dual_mga"]["delta_map50_static_vs_rgb"] is None
    assert s["dual_mga"]["map50_static"]["values"] == [pytest.approx(0.2)] * 2  # its own runs are not null
    assert s["dual_mga"]["recall_agnostic_static"] is None
    assert s["dual_mga"]["delta_recall_agnostic_static_vs_rgb"] is None
    assert s["dual_mga"]["delta_map50_vs_rgb"]["n"] == 2  # the other keys are unchanged
    f = contracts.metrics_path(cfg.evaluate.metrics_dir, "dual_mga_s1")
    f.write_text(json.dumps({k: v for k, v in json.loads(f.read_text()).items() if k != "map50_moving"}))
    from pipeline.config import DataError

    with pytest.raises(DataError, match=r"dual_mga_s1\.json: no 'map50_moving' .*dvc repro -f evaluate@dual_mga_s1"):
        run(cfg)
    params = tmp_path / "params.yaml"
    OmegaConf.save(cfg, params)
    caplog.clear()
    assert main(["--params", str(params)]) == 2
    errors = [r.getMessage() for r in caplog.records if r.levelname == "ERROR"]
    assert len(errors) == 1 and "dual_mga_s1.json" in errors[0] and "\n" not in errors[0]
