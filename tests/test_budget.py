"""The profiles beside the default repro: the budget (the demo's data and recipe, 3x the optimiser steps, its own
folders) and the demo's secondary rows (more runs of the demo, its own summary)."""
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
                      "train.timing_dir", "evaluate.metrics_dir", "evaluate.summary_dir", "export.latency_dir",
                      "evaluate.online_variants",  # only the budget's own MGA row
                      "evaluate.reference_metrics_dir"}  # its report shows the demo's same runs (1x) beside its own
    assert budget["evaluate.reference_metrics_dir"] == demo["evaluate.metrics_dir"]
    # 3x the optimiser steps: same data, batch and nbs, 3x the epochs (and the same share without mosaic)
    assert budget["train.epochs"] == 3 * demo["train.epochs"]
    assert budget["train.close_mosaic"] == 3 * demo["train.close_mosaic"]
    assert budget["train.cpu_threads"] == demo["train.cpu_threads"] == 1  # two runs side by side (the pair benchmark's faster schedule)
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


def test_default_repro_stays_within_its_step_budget_and_the_rows_add_only_runs():
    import math

    from omegaconf import OmegaConf

    demo = OmegaConf.to_container(composed("experiment=demo"), resolve=True)
    # optimiser steps of the default `dvc repro`: every run trains epochs x batches of its sampled train frames
    # (nbs = batch: one step per batch)
    synth, train = demo["synth"], demo["train"]
    images = synth["train_sequences"] * math.ceil(synth["frames"] / synth["sample_every"]["train"])
    steps = len(demo["ablation"]["runs"]) * train["epochs"] * math.ceil(images / train["batch"])
    assert train["nbs"] == train["batch"] and steps <= 12_000, steps
    # the primary comparisons keep 5 seeds paired to rgb in the default repro
    seeds = {}
    for v in demo["ablation"]["runs"].values():
        seeds.setdefault(v["variant"], set()).add(v["seed"])
    for name in ("rgb", "dual_mga", "dual_mga_hull", "dual_mga_oracle"):
        assert seeds[name] == {0, 1, 2, 3, 4}, name
    # the rows composition: the demo's runs and more, nothing else trained differently but the thread count its
    # runs were made with (every core, before the demo moved to one thread per run); its summary apart
    rows = _flat(OmegaConf.to_container(composed("experiment=demo_rows"), resolve=True))
    flat = _flat(demo)
    differ = {k for k in flat.keys() | rows.keys() if flat.get(k) != rows.get(k)}
    assert differ == {"ablation.runs", "train.out_dir", "evaluate.summary_dir", "evaluate.online_variants",
                      "train.cpu_threads"}
    assert rows["train.cpu_threads"] == 0 and flat["train.cpu_threads"] == 1
    assert demo["ablation"]["runs"].items() <= rows["ablation.runs"].items()
    extra = [v for r, v in rows["ablation.runs"].items() if r not in demo["ablation"]["runs"]]
    assert all(seeds.get(v["variant"]) for v in extra)  # every variant has its seed 0 in the demo
    # every extra run has its rgb pair (the same seed) in the demo or among the extra runs, and rgb only ever comes
    # with a pair to it
    rgb_seeds = seeds["rgb"] | {v["seed"] for v in extra if v["variant"] == "rgb"}
    assert all(v["seed"] in rgb_seeds for v in extra)
    assert all(any(w["seed"] == v["seed"] and w["variant"] != "rgb" for w in extra)
               for v in extra if v["variant"] == "rgb")
    assert rows["evaluate.summary_dir"] != flat["evaluate.summary_dir"]
    assert not str(rows["train.out_dir"]).startswith(str(flat["train.out_dir"]) + "/")  # not inside models/
