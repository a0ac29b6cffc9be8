"""Stage `figures`: the paper's figures from what the other stages wrote (no inference here).

    python -m pipeline.figures [key=value ...]

Writes ``reports/figures/``:

- ``pr_curves.png`` (Fig. 5): PR curves at IoU 0.5 of rgb, dual_mga_uniform_pad and dual_mga (evaluate's PR files);
- ``mask_visualisation.png`` (Fig. 3): one val frame with its short, long and refined masks, then every other kind of
  ``masks.kinds`` (the masks stage);
- ``qualitative.png`` (Fig. 4): rgb vs dual_mga on the val frames evaluate chose (evenly spread, no
  cherry-picking), from the detections evaluate wrote: yellow = only ours, green = only baseline, white = both;
- ``training_curves.png``: training loss and val mAP per epoch of every configured run (evaluate's copies of the
  runs' ``results.csv``, :func:`pipeline.contracts.curves_path`), with each run's optimiser steps;
- ``attention.png``: MGA's mean attention per level inside moving / static boxes and on the background.

A figure whose inputs are missing is still written, with the reason in it.
"""
from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from pipeline import contracts
from pipeline.config import run_stage
from pipeline.io import atomic_write_bytes
from pipeline.results import (Entry, final_optimizer_steps, load_entries, read_results_csv, run_context,
                              subtitle)
from pipeline.scoring import greedy_match

log = logging.getLogger("pipeline.figures")

FIGURES_DIR = Path("reports/figures")
FIGURES = ("pr_curves", "mask_visualisation", "qualitative", "training_curves", "attention")
PR_STYLE = {  # Fig. 5 of the paper: baseline yellow dashed, w/o mixed pad grey dash-dot, ours solid red
    "rgb": ("YOLOv8n baseline (rgb)", "#e6b800", "--"),
    "dual_mga_uniform_pad": ("Ours w/o mixed pad (dual_mga_uniform_pad)", "#7f7f7f", "-."),
    "dual_mga": ("Ours (dual_mga)", "#d62728", "-"),
}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    _plt().close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return path


def placeholder(path: Path, title: str, why: str) -> Path:
    """A small PNG that says which figure this is and why it has no content."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 2.2))
    ax.axis("off")
    ax.text(0.5, 0.62, title, ha="center", va="center", fontsize=13, weight="bold")
    ax.text(0.5, 0.3, why, ha="center", va="center", fontsize=10, wrap=True)
    return _save(fig, path)


def figure_pr(cfg: Any, entries: Mapping[str, Entry], path: Path, subtitle: str) -> Path:
    """Fig. 5: PR curves (IoU 0.5, class mean) of rgb, dual_mga_uniform_pad and dual_mga."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 5))
    drawn, notes = 0, []
    for name, (label, colour, style) in PR_STYLE.items():
        f = contracts.pr_path(cfg.evaluate.metrics_dir, name)
        e = entries.get(name)
        if e is None or not e.ok or not f.is_file():
            notes.append(f"{name}: {e.why if e is not None and not e.ok else 'no PR file'}")
            continue
        rows = json.loads(f.read_text())
        rows = rows.get("pr", rows) if isinstance(rows, dict) else rows
        r = [row["recall"] for row in rows]
        p = [row["precision"] for row in rows]
        ax.plot(r, p, style, color=colour, lw=2, label=f"{label}, mAP50 {100 * e.metrics['map50']:.1f}")
        drawn += 1
    ax.set(xlim=(0, 1), ylim=(0, 1.02), xlabel="Recall", ylabel="Precision",
           title=f"Precision-recall at IoU 0.5 (class mean)\n{subtitle}")
    ax.grid(alpha=0.3)
    if drawn:
        ax.legend(loc="upper right", fontsize=8)
    if notes:
        import textwrap

        text = "\n".join(textwrap.fill(n, 95, subsequent_indent="    ") for n in notes)
        ax.text(0.0, -0.13, text, transform=ax.transAxes, fontsize=7, va="top", color="0.3")
    return _save(fig, path)


def pick_mask_frame(cfg: Any, rows: Sequence[contracts.FrameRow]) -> contracts.FrameRow | None:
    """The val frame for Fig. 3: every kind's mask present, the long interval reachable, most refined-mask pixels
    (ties: first in manifest order). Reads only the dual masks."""
    import cv2

    long_k = int(cfg.masks.intervals.long)
    best, best_n = None, -1
    for r in rows:
        if r.frame <= long_k:
            continue
        paths = {k: contracts.mask_path(cfg.masks.out_dir, k, "val", r.sequence, r.frame)
                 for k in contracts.mask_kinds(cfg)}
        if not all(p.is_file() for p in paths.values()):
            continue
        m = cv2.imread(str(paths["dual"]), cv2.IMREAD_GRAYSCALE)
        n = -1 if m is None else int(np.count_nonzero(m))
        if n > best_n:
            best, best_n = r, n
    return best


def figure_masks(cfg: Any, path: Path, subtitle: str) -> Path:
    """Fig. 3: (a) RGB frame, (b) short-term mask D_s, (c) long-term mask D_l, (d) refined motion mask M, then every
    other kind of ``masks.kinds``."""
    import cv2

    title = "Mask visualisation (Fig. 3)"
    manifest = contracts.manifest_path(cfg.data.interim_dir, "val")
    if not manifest.is_file():
        return placeholder(path, title, "missing: no val manifest; run `dvc repro ingest`")
    r = pick_mask_frame(cfg, contracts.read_manifest(cfg.data.interim_dir, "val"))
    if r is None:
        return placeholder(path, title, f"missing: no val frame with masks of every kind under {cfg.masks.out_dir}; "
                                        "run `dvc repro masks`")
    frame = cv2.imread(str(contracts.resolve(r.image)), cv2.IMREAD_COLOR)
    if frame is None:
        return placeholder(path, title, f"missing: cannot read {r.image}")
    kinds = contracts.mask_kinds(cfg)
    masks = [cv2.imread(str(contracts.mask_path(cfg.masks.out_dir, k, "val", r.sequence, r.frame)),
                        cv2.IMREAD_GRAYSCALE) for k in kinds]
    s, l_ = cfg.masks.intervals.short, cfg.masks.intervals.long
    paper = {"short": f"Short-term diff D_s (Δt={s})", "long": f"Long-term diff D_l (Δt={l_})",
             "dual": "Refined motion map M"}  # the paper's panels; every other kind of masks.kinds after them
    titles = ["(a) Original RGB frame"] + [f"({chr(ord('b') + i)}) {paper.get(k, f'mask kind `{k}`')}"
                                           for i, k in enumerate(kinds)]
    plt = _plt()
    h, w = frame.shape[:2]
    n = 1 + len(kinds)
    fig, axes = plt.subplots(1, n, figsize=(4 * n, 4 * n * h / w / n + 1.0))
    axes[0].imshow(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
    for ax, m in zip(axes[1:], masks):
        ax.imshow(m if m is not None else np.zeros((h, w)), cmap="gray", vmin=0, vmax=255)
    for ax, t in zip(axes, titles):
        ax.set_title(t, fontsize=11)
        ax.axis("off")
    fig.suptitle(f"val {r.sequence} frame {r.frame} (offline SIFT masks) - {subtitle}", fontsize=10)
    return _save(fig, path)


def match_detections(ours: np.ndarray, base: np.ndarray, thr: float) -> tuple[list[int], list[int], list[int]]:
    """One-to-one greedy matching by IoU (highest first, class-agnostic): (ours matched = "both", ours only,
    baseline only), as indices into ``ours`` / ``ours`` / ``base``."""
    pairs = greedy_match(ours, base, thr)
    both, used_b = sorted(i for i, _ in pairs), {j for _, j in pairs}
    return both, [i for i in range(len(ours)) if i not in set(both)], [j for j in range(len(base)) if j not in used_b]


def figure_qualitative(cfg: Any, path: Path, subtitle: str) -> Path:
    """Fig. 4: rgb vs dual_mga on the val frames evaluate chose; yellow = only ours, green = only baseline,
    white = both (IoU >= ``evaluate.qualitative_match_iou``)."""
    import cv2

    title = "Qualitative comparison (Fig. 4)"
    names = ("rgb", "dual_mga")
    dets = {}
    for n in names:
        if n not in cfg.ablation.variants:
            return placeholder(path, title, f"not run in this profile (`{cfg.profile}` has no variant `{n}`)")
        f = contracts.detections_path(cfg.evaluate.metrics_dir, n)
        if not f.is_file():
            return placeholder(path, title, f"missing: {f}; run `dvc repro evaluate@{n}`")
        dets[n] = {im["name"]: im for im in json.loads(f.read_text())["images"]}
    frames = [k for k in dets["dual_mga"] if k in dets["rgb"]]
    if not frames:
        return placeholder(path, title, "missing: rgb and dual_mga detections are of different frames; "
                                        "run `dvc repro evaluate`")
    try:  # the packed set dual_mga was trained and scored on (its run folder need not be here)
        packed = contracts.packed_dir(cfg.data.packed_dir, str(cfg.ablation.variants["dual_mga"].mask))
        images = {p.stem: p for p in contracts.val_images(contracts.packed_yaml(packed))}
    except Exception as exc:  # noqa: BLE001  a figure never fails the stage
        return placeholder(path, title, f"missing: {exc}")
    conf, match_iou = float(cfg.evaluate.qualitative_conf), float(cfg.evaluate.qualitative_match_iou)
    plt = _plt()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Rectangle

    fig, axes = plt.subplots(1, len(frames), figsize=(5.5 * len(frames), 4.6), squeeze=False)
    counts = np.zeros(3, int)
    for ax, name in zip(axes[0], frames):
        img = cv2.imread(str(images.get(name, "")), cv2.IMREAD_UNCHANGED) if name in images else None
        if img is None or img.ndim != 3:
            ax.set_title(f"cannot read {name}")
            ax.axis("off")
            continue
        bgr = np.ascontiguousarray(img[:, :, :3])
        boxes = {n: np.asarray(dets[n][name]["boxes"], float).reshape(-1, 4) for n in names}
        both, ours_only, base_only = match_detections(boxes["dual_mga"], boxes["rgb"], match_iou)
        counts += [len(both), len(ours_only), len(base_only)]
        ax.imshow(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
        lw = max(1.0, img.shape[1] / 400)
        for idx, src, colour in ((both, "dual_mga", "white"), (ours_only, "dual_mga", "yellow"),
                                 (base_only, "rgb", "lime")):
            for i in idx:
                x1, y1, x2, y2 = boxes[src][i]
                ax.add_patch(Rectangle((x1, y1), x2 - x1, y2 - y1, fill=False, ec=colour, lw=lw))
        ax.set_title(f"{name}: both {len(both)}, only ours {len(ours_only)}, only baseline {len(base_only)}",
                     fontsize=9)
        ax.axis("off")
    handles = [Line2D([], [], color=c, lw=3, label=lab) for c, lab in
               (("yellow", "only ours (dual_mga)"), ("lime", "only baseline (rgb)"), ("white", "both"))]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=9, facecolor="0.4", labelcolor="white")
    fig.suptitle(f"rgb vs dual_mga, conf {conf}, match IoU >= {match_iou} - {subtitle}", fontsize=10)
    log.info("qualitative: %d shared, %d only ours, %d only baseline detections", *counts)
    return _save(fig, path)


def figure_training(cfg: Any, path: Path, subtitle: str) -> Path:
    """Training curves of every configured run: train loss (box + cls + dfl), val mAP50, val mAP50-95; the legend
    gives each run's optimiser steps (with gradient accumulation a batch is not a step)."""
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    panels = ("train loss (box + cls + dfl)", "val mAP50", "val mAP50-95")
    missing = []
    colours = {v: f"C{i % 10}" for i, v in enumerate(cfg.ablation.variants)}
    for name, r in cfg.ablation.runs.items():
        cols = read_results_csv(contracts.curves_path(cfg.evaluate.metrics_dir, name))
        if "epoch" not in cols:
            missing.append(name)
            continue
        ep = cols["epoch"]
        loss = sum(cols[k] for k in ("train/box_loss", "train/cls_loss", "train/dfl_loss") if k in cols)
        steps = final_optimizer_steps(cols)
        label = f"{name} ({steps} steps)" if steps is not None else name
        style = "-" if int(r.seed) == 0 else ":"  # seed-0 runs solid, the other seeds dotted
        for ax, y in zip(axes, [loss, cols.get("metrics/mAP50(B)"), cols.get("metrics/mAP50-95(B)")]):
            if y is not None and not np.isscalar(y):
                ok = np.isfinite(y)  # epochs without validation (train.val_every > 1) have NaN val columns
                ax.plot(ep[ok], y[ok], style, color=colours.get(str(r.variant)),
                        marker="o" if ok.sum() < 20 else None, ms=2, label=label)
    for ax, t in zip(axes, panels):
        ax.set(title=t, xlabel="epoch")
        ax.grid(alpha=0.3)
    if axes[1].get_lines():
        axes[1].legend(fontsize=6, ncol=2)
    note = f"\nno training curves for: {', '.join(missing)} (run `dvc repro evaluate@<run>`)" if missing else ""
    fig.suptitle(f"Training curves (batch {cfg.train.batch}, nbs {cfg.train.nbs}) - {subtitle}{note}", fontsize=10)
    return _save(fig, path)


def figure_attention(cfg: Any, entries: Mapping[str, Entry], path: Path, subtitle: str) -> Path:
    """MGA's mean attention per level inside moving boxes, static boxes and on the background (seed-0 runs)."""
    title = "Inside MGA: mean attention A"
    docs = {n: e.metrics["mga_attention"] for n, e in entries.items()
            if e.ok and isinstance(e.metrics.get("mga_attention"), Mapping)}
    if not docs:
        return placeholder(path, title, "missing: no MGA variant evaluated (run `dvc repro evaluate`)")
    plt = _plt()
    keys = (("moving", "moving boxes", "#d62728"), ("static", "static boxes", "#1f77b4"),
            ("background", "background", "#7f7f7f"))
    fig, axes = plt.subplots(1, len(docs), figsize=(4.2 * len(docs), 3.6), squeeze=False)
    for ax, (name, doc) in zip(axes[0], docs.items()):
        levels = list(doc)
        x = np.arange(len(levels))
        for i, (k, lab, col) in enumerate(keys):
            vals = [doc[lv].get(k) if doc[lv].get(k) is not None else np.nan for lv in levels]
            ax.bar(x + (i - 1) * 0.27, vals, 0.27, label=lab, color=col)
        ax.set(xticks=x, xticklabels=levels, ylim=(0, 1), title=name, ylabel="mean A")
        ax.grid(alpha=0.3, axis="y")
    axes[0][0].legend(fontsize=8)
    fig.suptitle(f"{title} (F_out = F (1 + A)) - {subtitle}", fontsize=10)
    return _save(fig, path)


# ------------------------------------------------------------------------------------------------ stage
def run(cfg: Any, out_dir: str | Path = FIGURES_DIR) -> dict[str, Path]:
    """Write every figure under ``out_dir``; returns their paths by name."""
    out_dir = Path(out_dir)
    entries = load_entries(cfg, list(dict.fromkeys([*PR_STYLE, *cfg.ablation.variants])))
    sub = subtitle(run_context(cfg, entries))
    makers = {"pr_curves": lambda p: figure_pr(cfg, entries, p, sub),
              "mask_visualisation": lambda p: figure_masks(cfg, p, sub),
              "qualitative": lambda p: figure_qualitative(cfg, p, sub),
              "training_curves": lambda p: figure_training(cfg, p, sub),
              "attention": lambda p: figure_attention(cfg, entries, p, sub)}
    written = {name: make(out_dir / f"{name}.png") for name, make in makers.items()}
    log.info("wrote %d figures under %s", len(written), out_dir)
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point."""
    return run_stage("pipeline.figures", __doc__.split("\n", 1)[0], run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
