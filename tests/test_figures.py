"""pipeline.figures: every figure is written (a placeholder that says why when inputs are missing); the
qualitative figure draws evaluate's detections in the three colours."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np

from fixtures.tiny import make_tiny_dataset, tiny_cfg
from pipeline import contracts
from pipeline.figures import FIGURES, match_detections, run
from test_report import fake_metrics, write_metrics


def _figures_parse(out: Path) -> None:
    for name in FIGURES:
        img = cv2.imread(str(out / f"{name}.png"))
        assert img is not None and img.shape[0] > 50 and img.shape[1] > 50, name


def test_figures_with_nothing_evaluated_still_writes_everything(tmp_path, smoke_cfg):
    written = run(smoke_cfg, out_dir=tmp_path / "figures")
    assert set(written) == set(FIGURES)
    _figures_parse(tmp_path / "figures")


def test_pr_figure_from_hand_made_metrics(tmp_path, smoke_cfg):
    write_metrics(smoke_cfg, {n: fake_metrics(n, 0.3 + 0.1 * i) for i, n in
                              enumerate(("rgb", "dual_mga_uniform_pad", "dual_mga"))})
    run(smoke_cfg, out_dir=tmp_path)
    img = cv2.imread(str(tmp_path / "pr_curves.png"))
    assert img.shape[0] > 400  # the 6.4 x 5 in plot, not the 2.2 in high placeholder


def test_match_detections_colours():
    ours = np.array([[0, 0, 10, 10], [50, 50, 60, 60], [100, 100, 110, 110]], float)
    base = np.array([[1, 0, 11, 10], [200, 200, 210, 210], [100, 100, 104, 104]], float)
    both, ours_only, base_only = match_detections(ours, base, 0.5)
    assert both == [0] and ours_only == [1, 2] and base_only == [1, 2]
    assert match_detections(np.zeros((0, 4)), base, 0.5) == ([], [], [0, 1, 2])


def test_qualitative_frames_are_spread_not_picked():
    imgs = [Path(f"{i}.png") for i in range(10)]
    assert contracts.spread_pick(imgs, 3) == [imgs[2], imgs[4], imgs[7]]
    assert contracts.spread_pick(imgs[:2], 3) == imgs[:2]
    assert contracts.spread_pick([], 3) == []


def test_mask_figure_and_qualitative_figure_with_real_models(tmp_path, smoke_cfg):
    """Tiny real models (one epoch) evaluated for the qualitative figure; masks and frames from the tiny dataset."""
    from pipeline.evaluate import run as evaluate
    from pipeline.train import train

    make_tiny_dataset(tmp_path, imgsz=64)
    cfg = tiny_cfg(smoke_cfg, tmp_path)
    cfg.evaluate.online_variants = []
    for v in ("rgb", "dual_mga"):
        train(cfg, v)
        evaluate(cfg, v)
    shutil.rmtree(cfg.train.out_dir)  # as on a fresh clone: the figures read what evaluate wrote and the packed set
    out = tmp_path / "figures"
    run(cfg, out_dir=out)
    _figures_parse(out)
    # not placeholders: a 4-panel mask figure and a 3-panel qualitative figure are wide
    for name in ("mask_visualisation", "qualitative", "training_curves", "pr_curves"):
        img = cv2.imread(str(out / f"{name}.png"))
        assert img.shape[1] > (2 if name != "pr_curves" else 1) * img.shape[0] * 0.9, (name, img.shape)


def test_qualitative_figure_draws_the_three_colours(tmp_path, smoke_cfg):
    """Detections files with known boxes: one shared (white), one only ours (yellow), one only baseline (green)."""
    from pipeline.figures import figure_qualitative

    make_tiny_dataset(tmp_path, imgsz=64)
    cfg = tiny_cfg(smoke_cfg, tmp_path)
    name = sorted(p.stem for p in (tmp_path / "packed/dual/images/val").glob("*.png"))[3]
    boxes = {"rgb": [[2, 2, 20, 20], [40, 2, 60, 20]], "dual_mga": [[2, 2, 20, 21], [2, 30, 20, 46]]}
    for v, b in boxes.items():
        f = contracts.detections_path(cfg.evaluate.metrics_dir, v)
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(json.dumps({"conf": 0.25, "images": [{"name": name, "height": 48, "width": 64, "boxes": b,
                                                             "cls": [0, 0], "conf": [0.9, 0.9]}]}))
    path = figure_qualitative(cfg, tmp_path / "q.png", "test")
    img = cv2.imread(str(path))
    b, g, r = (img[:, :, i].astype(int) for i in range(3))
    assert ((r > 200) & (g > 200) & (b < 60)).sum() > 50  # yellow
    assert ((g > 200) & (r < 60) & (b < 60)).sum() > 50  # lime green
    assert ((r > 240) & (g > 240) & (b > 240)).sum() > 50  # white


def test_training_curves_skip_epochs_without_validation(tmp_path, smoke_cfg, monkeypatch):
    """train.val_every > 1 leaves NaN val columns in results.csv (and its copy evaluate keeps): the val curves join
    the validated epochs."""
    import matplotlib.axes

    from pipeline.figures import figure_training

    curves = contracts.curves_path(smoke_cfg.evaluate.metrics_dir, "rgb")
    curves.parent.mkdir(parents=True)
    curves.write_text(
        "epoch,time,train/box_loss,train/cls_loss,train/dfl_loss,metrics/mAP50(B),metrics/mAP50-95(B),optimizer_steps\n"
        + "".join(f"{e},nan,1,1,1,{'nan' if e % 2 else 0.1 * e},{'nan' if e % 2 else 0.05 * e},{e}\n"
                  for e in range(1, 6)))
    plotted = []
    plot = matplotlib.axes.Axes.plot
    monkeypatch.setattr(matplotlib.axes.Axes, "plot", lambda ax, x, y, *a, **k: plotted.append(
        (list(x), list(y))) or plot(ax, x, y, *a, **k))
    figure_training(smoke_cfg, tmp_path / "curves.png", "test")
    assert plotted[1] == ([2.0, 4.0], [0.2, 0.4])  # val mAP50: epochs 2 and 4 only (5 is not validated here)
    assert len(plotted[0][0]) == 5  # the train loss of every epoch


def test_dvc_training_curve_charts_name_every_seed0_run():
    """`dvc plots show`'s training charts: one chart per metric, each overlaying every variant's seed-0 curves file,
    one colour and legend entry per run (the `runs` template), drawn from the curves committed in git."""
    import subprocess

    import yaml

    repo = Path(__file__).resolve().parents[1]
    params = yaml.safe_load((repo / "params.yaml").read_text())
    seed0 = {r for r, spec in params["ablation"]["runs"].items() if int(spec.get("seed", 0)) == 0}
    plots = {k: v for p in yaml.safe_load((repo / "dvc.yaml").read_text())["plots"] for k, v in p.items()}
    curves = {k: v for k, v in plots.items() if any("/curves/" in f for f in v["y"])}
    assert len(curves) == 4 and all(v["template"] == "runs" for v in curves.values()), curves
    want = {str(contracts.curves_path(params["evaluate"]["metrics_dir"], r)) for r in seed0}
    assert all(set(v["y"]) == want for v in curves.values()), (want, curves)
    out = subprocess.run(["dvc", "plots", "show", "--json", *curves], cwd=repo, capture_output=True, text=True,
                         timeout=300, check=True).stdout
    for name, (chart,) in json.loads(out)["data"].items():
        spec = chart["content"]
        assert spec["encoding"]["color"]["field"] == "filename" and "strokeDash" not in spec["encoding"], name
        assert {v["filename"] for v in spec["data"]["values"]} == {Path(f).name for f in want}, name
