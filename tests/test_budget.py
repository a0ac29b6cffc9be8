"""The budget profile: the demo's data and recipe, 3x the optimiser steps, its own folders."""
from __future__ import annotations

from conftest import composed


def _flat(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict) and k != "runs":
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def test_budget_is_the_demo_longer_in_its_own_folders():
    from omegaconf import OmegaConf

    demo = _flat(OmegaConf.to_container(composed("experiment=demo"), resolve=True))
    budget = _flat(OmegaConf.to_container(composed("experiment=budget"), resolve=True))
    differ = {k for k in demo.keys() | budget.keys() if demo.get(k) != budget.get(k)}
    assert differ == {"profile", "ablation.runs", "train.epochs", "train.close_mosaic", "train.out_dir",
                      "train.timing_dir", "evaluate.metrics_dir", "export.latency_dir",
                      "evaluate.online_variants"}  # only the budget's own MGA row
    # 3x the optimiser steps: same data, batch and nbs, 3x the epochs (and the same share without mosaic)
    assert budget["train.epochs"] == 3 * demo["train.epochs"]
    assert budget["train.close_mosaic"] == 3 * demo["train.close_mosaic"]
    # the key rows, 3 seeds each, paired to rgb by seed
    rows = {}
    for r, v in budget["ablation.runs"].items():
        rows.setdefault(v["variant"], set()).add(v["seed"])
    assert rows == {"rgb": {0, 1, 2}, "dual_mga": {0, 1, 2}, "dual_mga_oracle": {0, 1, 2}}
    # no budget folder inside a folder a demo stage reads or writes, nor the other way round (DVC would see a
    # changed dependency: the figures stage reads all of train.out_dir, report all of evaluate.metrics_dir)
    own = ("train.out_dir", "train.timing_dir", "evaluate.metrics_dir", "export.latency_dir")
    demo_dirs = [str(demo[k]) for k in own]
    for key in own:
        b = str(budget[key])
        assert all(b != d and not b.startswith(d + "/") and not d.startswith(b + "/") for d in demo_dirs), key


def test_report_writes_where_it_is_told(tmp_path, smoke_cfg):
    import yaml
    from omegaconf import OmegaConf

    from pipeline.report import main

    params = tmp_path / "params-budget.yaml"
    params.write_text(yaml.safe_dump(OmegaConf.to_container(smoke_cfg, resolve=True)))
    assert main(["--params", str(params), "--out-dir", str(tmp_path / "budget")]) == 0
    assert (tmp_path / "budget" / "tables.md").is_file()
