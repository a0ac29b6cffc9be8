"""Stage `report`: the paper's tables and figures from this run's metrics, each beside the paper's numbers.

    python -m pipeline.report [key=value ...]

Reads, for the *configured* variants only (``ablation.variants``; never a glob, so stale files of removed
variants are not reported): ``<evaluate.metrics_dir>/<variant>.json`` and ``<variant>_pr.json`` (pipeline.evaluate),
``<train.out_dir>/<variant>/results.csv`` (training curves) and ``weights/best.pt`` + ``data.yaml`` (qualitative
figure); ``<export.latency_dir>/*.json`` when the latency stage has run; ``<data.interim_dir>/val/manifest.csv``,
the val masks ``<masks.out_dir>/{short,long,dual}/val/...`` and the packed val images (mask figure).

Writes ``reports/tables.md`` (Tables I, II, III, the asymmetric training/inference row, the metric cross-check
and the latency table) and ``reports/figures/{pr_curves,mask_visualisation,qualitative,training_curves}.png``.

Every table starts with a header naming this run's dataset, profile, epochs, image size and hardware next to the
paper's protocol, so that a demo (synthetic data, CPU) result cannot be mistaken for a VisDrone result. A row
without numbers says why: "not run in this profile" (the variant is not in this profile's ablation set),
"missing: run `dvc repro evaluate@x`" (configured but not evaluated) or "stale" (its metrics file was written by
another profile). A figure whose inputs are missing is still written, with the reason in it.

Latency files (pipeline.latency): ``<variant>-<backend>.json`` with ``detector_ms``, ``frontend_orb_ms``,
``frontend_sift_ms``, ``end_to_end_ms`` (each a number or ``{"mean", "median", "p95"}``: the mean is shown, as the
paper reports averages), ``variant``, ``backend``, ``hardware_label`` (or ``hardware``) and ``mga_overhead``. FPS is
``1000 / mean ms`` (the paper's 38.2 FPS = 1000 / 26.15 ms).
"""
from __future__ import annotations

import csv
import json
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from pipeline import paper
from pipeline.config import run_stage
from pipeline.io import atomic_write_bytes, atomic_write_text

log = logging.getLogger("pipeline.report")

REPORTS_DIR = Path("reports")
FIGURES = ("pr_curves", "mask_visualisation", "qualitative", "training_curves")
QUAL_CONF = 0.25  # operating point of the qualitative figure (ultralytics' predict default)
QUAL_MATCH_IOU = 0.5  # a detection of both models = IoU >= this (class-agnostic, one-to-one)
PR_STYLE = {  # Fig. 5 of the paper: baseline yellow dashed, w/o mixed pad grey dash-dot, ours solid red
    "rgb": ("YOLOv8n baseline (rgb)", "#e6b800", "--"),
    "dual_mga_uniform_pad": ("Ours w/o mixed pad (dual_mga_uniform_pad)", "#7f7f7f", "-."),
    "dual_mga": ("Ours (dual_mga)", "#d62728", "-"),
}
LATENCY_KEYS = ("end_to_end_ms", "detector_ms", "frontend_orb_ms", "frontend_sift_ms")


# ------------------------------------------------------------------------------------------------ inputs
@dataclass
class Entry:
    """One configured (or paper-only) variant: its metrics, or why there are none."""

    name: str
    metrics: dict[str, Any] | None
    why: str = ""  # reason shown instead of numbers when metrics is None

    @property
    def ok(self) -> bool:
        return self.metrics is not None


def load_entries(cfg: Any, names: Sequence[str]) -> dict[str, Entry]:
    """Metrics of ``names`` (configured or not), each with the reason when it cannot be shown."""
    configured = set(cfg.ablation.variants)
    mdir = Path(cfg.evaluate.metrics_dir)
    out: dict[str, Entry] = {}
    for name in names:
        if name not in configured:
            out[name] = Entry(name, None, f"not run in this profile (`{cfg.profile}` has no variant `{name}`; "
                                          "the paper profile runs it)")
            continue
        f = mdir / f"{name}.json"
        if not f.is_file():
            out[name] = Entry(name, None, f"missing: run `dvc repro evaluate@{name}`")
            continue
        try:
            m = json.loads(f.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            out[name] = Entry(name, None, f"unreadable {f} ({exc}): run `dvc repro evaluate@{name}`")
            continue
        if str(m.get("profile")) != str(cfg.profile):
            out[name] = Entry(name, None, f"stale: {f} is from profile `{m.get('profile')}`, not `{cfg.profile}`; "
                                          f"run `dvc repro evaluate@{name}`")
            continue
        out[name] = Entry(name, m)
    return out


def _num(v: Any) -> float | None:
    if isinstance(v, Mapping):
        for k in ("mean_ms", "mean", "median", "value", "ms"):  # the paper reports averages
            if k in v:
                return _num(v[k])
        return None
    if isinstance(v, bool) or v is None:
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def load_latency(latency_dir: str | Path) -> list[dict[str, Any]]:
    """Every ``<variant>-<backend>.json`` of the latency stage (empty when it has not run), sorted by name."""
    d = Path(latency_dir)
    out = []
    for f in sorted(d.glob("*.json")) if d.is_dir() else []:
        try:
            doc = json.loads(f.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            log.warning("%s: unreadable latency file (%s); skipped", f, exc)
            continue
        if isinstance(doc, dict):
            stem = f.stem
            doc.setdefault("variant", stem.split("-", 1)[0])
            doc.setdefault("backend", stem.split("-", 1)[1] if "-" in stem else "?")
            doc["_file"] = f.name
            out.append(doc)
    return out


def read_results_csv(path: str | Path) -> dict[str, np.ndarray]:
    """ultralytics' ``results.csv`` as column arrays (names stripped); empty dict when missing or empty."""
    path = Path(path)
    if not path.is_file():
        return {}
    with path.open(newline="") as fh:
        rows = [{k.strip(): v for k, v in r.items() if k} for r in csv.DictReader(fh)]
    if not rows:
        return {}
    cols = {}
    for k in rows[0]:
        try:
            cols[k] = np.array([float(r[k]) for r in rows])
        except (TypeError, ValueError):
            continue
    return cols


# ------------------------------------------------------------------------------------------------ tables
def _pct(m: Mapping[str, Any] | None, key: str) -> str:
    v = None if m is None else _num(m.get(key))
    return "–" if v is None else f"{100 * v:.1f}"


def _fmt(v: float | None, nd: int = 1) -> str:
    return "–" if v is None else f"{v:.{nd}f}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _missing_row(label: str, why: str, ncols: int) -> list[str]:
    return [label, f"*{why}*"] + [""] * (ncols - 2)


def run_context(cfg: Any, entries: Mapping[str, Entry]) -> dict[str, str]:
    """Dataset, profile, epochs, image size and hardware of this run (hardware as recorded by evaluate)."""
    hw = sorted({str(e.metrics.get("hardware")) for e in entries.values() if e.ok and e.metrics.get("hardware")})
    if not hw:
        from pipeline.evaluate import hardware_string

        hw = [hardware_string(str(cfg.train.device)) + " (this machine; nothing evaluated yet)"]
    return {
        "dataset": f"{cfg.data.source} ({cfg.data.raw_dir})",
        "profile": str(cfg.profile),
        "epochs": str(cfg.train.epochs),
        "imgsz": str(cfg.train.imgsz),
        "hardware": "; ".join(hw),
        "device": str(cfg.train.device),
    }


def header_line(ctx: Mapping[str, str], what: str = "accuracy") -> str:
    """The line above every table: this run's protocol, then the paper's."""
    warn = "" if ctx["dataset"].startswith("visdrone") else (
        " **Not VisDrone-VID: these numbers show the pipeline working on this data and are not comparable "
        "with the paper's.**")
    return (f"> **This run**: dataset {ctx['dataset']}, profile `{ctx['profile']}`, epochs {ctx['epochs']}, "
            f"imgsz {ctx['imgsz']}, training device `{ctx['device']}`, evaluated on {ctx['hardware']}.{warn}  \n"
            f"> **Paper** ({what}): {paper.SETUP_LINE}.")


def table1(entries: Mapping[str, Entry], latency: Sequence[Mapping[str, Any]]) -> str:
    """Table I: params, GFLOPs (640), mAP50, mAP50-95, FPS, ours beside the paper's."""
    header = ["Model", "variant", "Params M (ours)", "Params M (paper)", "GFLOPs@640 (ours)", "GFLOPs@640 (paper)",
              "mAP50 % (ours)", "mAP50 % (paper)", "mAP50-95 % (ours)", "mAP50-95 % (paper)", "FPS (ours)",
              "FPS (paper, Orin Nano TRT FP16)", "val ms/img (ours, PyTorch)"]
    rows = []
    for name, p in paper.TABLE1.items():
        e = entries[name]
        if not e.ok:
            rows.append([p.label, f"`{name}`", f"*{e.why}*", f"{p.params_m:g}", "", f"{p.gflops:g}", "",
                         f"{p.map50:.1f}", "", f"{p.map50_95:.1f}", "", f"{p.fps:.1f}", ""])
            continue
        m = e.metrics
        params = _num(m.get("params"))
        fps, fps_note = _detector_fps(name, latency)
        inf = _num((m.get("speed_ms") or {}).get("inference"))
        rows.append([p.label, f"`{name}`", _fmt(None if params is None else params / 1e6, 2), f"{p.params_m:g}",
                     _fmt(_num(m.get("gflops"))), f"{p.gflops:g}", _pct(m, "map50"), f"{p.map50:.1f}",
                     _pct(m, "map50_95"), f"{p.map50_95:.1f}", fps_note if fps is None else f"{fps:.1f} ({fps_note})",
                     f"{p.fps:.1f}", _fmt(inf)])
    return _table(header, rows)


def _hardware(doc: Mapping[str, Any]) -> str:
    hw = doc.get("hardware_label") or doc.get("hardware") or "unknown hardware"
    if isinstance(hw, Mapping):
        hw = ", ".join(str(hw[k]) for k in ("cpu", "gpu") if hw.get(k)) or "unknown hardware"
    return str(hw).replace("|", "/")


def _latency_value(doc: Mapping[str, Any], key: str) -> float | None:
    return _num(doc.get(key))


def _detector_fps(name: str, latency: Sequence[Mapping[str, Any]]) -> tuple[float | None, str]:
    """Detector FPS of ``name`` from the latency files (TensorRT > onnxruntime > torch), with its backend."""
    order = {"tensorrt": 0, "trt": 0, "engine": 0, "onnxruntime": 1, "onnx": 1, "torch": 2, "pt": 2}
    docs = sorted((d for d in latency if d.get("variant") == name and _latency_value(d, "detector_ms")),
                  key=lambda d: order.get(str(d.get("backend")), 9))
    if not docs:
        return None, "latency stage not run"
    d = docs[0]
    ms = _latency_value(d, "detector_ms")
    return 1000.0 / ms, f"{d.get('backend')}, {_hardware(d)}"


def table2(entries: Mapping[str, Entry]) -> str:
    """Table II: the component ablation."""
    header = ["Row", "variant", "Short (Δt=1)", "Long (Δt=5)", "Fusion", "mAP50 % (ours)", "mAP50 % (paper)",
              "mAP50-95 % (ours)", "mAP50-95 % (paper)", "Δ mAP50 vs baseline (ours)", "Δ mAP50 vs baseline (paper)"]
    base = entries.get("rgb")
    base50 = _num(base.metrics.get("map50")) if base is not None and base.ok else None
    rows = []
    for name, p in paper.TABLE2.items():
        e = entries[name]
        flags = ["✓" if p.short else "✗", "✓" if p.long else "✗",
                 {"none": "✗", "mga": "MGA", "concat": "Concat"}[p.fusion]]
        dp = f"{p.map50 - paper.TABLE2['rgb'].map50:+.1f}"
        if not e.ok:
            rows.append([p.label, f"`{name}`", *flags, f"*{e.why}*", f"{p.map50:.1f}", "", f"{p.map50_95:.1f}", "",
                         dp])
            continue
        v50 = _num(e.metrics.get("map50"))
        d_ours = "–" if base50 is None or v50 is None else f"{100 * (v50 - base50):+.1f}"
        rows.append([p.label, f"`{name}`", *flags, _pct(e.metrics, "map50"), f"{p.map50:.1f}",
                     _pct(e.metrics, "map50_95"), f"{p.map50_95:.1f}", d_ours, dp])
    return _table(header, rows)


def table3(entries: Mapping[str, Entry]) -> str:
    """Table III: channel-aware padding (P and R at the max-F1 confidence)."""
    header = ["Model", "variant", "P % (ours)", "P % (paper)", "R % (ours)", "R % (paper)", "mAP50 % (ours)",
              "mAP50 % (paper)", "mAP50-95 % (ours)", "mAP50-95 % (paper)"]
    rows = []
    for name, p in paper.TABLE3.items():
        e = entries[name]
        if not e.ok:
            rows.append([p.label, f"`{name}`", f"*{e.why}*", f"{p.precision:.1f}", "", f"{p.recall:.1f}", "",
                         f"{p.map50:.1f}", "", f"{p.map50_95:.1f}"])
            continue
        m = e.metrics
        rows.append([p.label, f"`{name}`", _pct(m, "precision"), f"{p.precision:.1f}", _pct(m, "recall"),
                     f"{p.recall:.1f}", _pct(m, "map50"), f"{p.map50:.1f}", _pct(m, "map50_95"), f"{p.map50_95:.1f}"])
    return _table(header, rows)


def table_asymmetric(entries: Mapping[str, Entry]) -> str:
    """The asymmetric training/inference paradigm: ours scored with offline SIFT vs online ORB-cascade val masks."""
    header = ["Val masks of `dual_mga`", "mAP50 % (ours)", "mAP50-95 % (ours)", "P % (ours)", "R % (ours)",
              "mask IoU vs offline (ours)", "paper"]
    e = entries.get("dual_mga")
    p = paper.TABLE1["dual_mga"]
    if e is None or not e.ok:
        why = e.why if e is not None else "not run in this profile"
        return _table(header, [["offline SIFT, independent matching", f"*{why}*", "", "", "", "",
                                f"{p.map50:.1f} / {p.map50_95:.1f}"],
                               ["online ORB, homography cascade", f"*{why}*", "", "", "", "", "not measured"]])
    m = e.metrics
    rows = [["offline SIFT, independent matching (training masks)", _pct(m, "map50"), _pct(m, "map50_95"),
             _pct(m, "precision"), _pct(m, "recall"), "1 (reference)", f"{p.map50:.1f} / {p.map50_95:.1f}"]]
    if _num(m.get("map50_online_masks")) is None:
        rows.append(["online ORB, homography cascade", "*not measured (evaluate.online_masks=false)*", "", "", "", "",
                     "not measured"])
    else:
        iou = _num(m.get("online_mask_iou"))
        d = 100 * (_num(m["map50_online_masks"]) - _num(m["map50"]))
        rows.append([f"online ORB, homography cascade (Δ mAP50 {d:+.1f})", _pct(m, "map50_online_masks"),
                     _pct(m, "map50_95_online_masks"), _pct(m, "precision_online_masks"),
                     _pct(m, "recall_online_masks"), _fmt(iou, 3),
                     "not measured (claims the model tolerates the cascade's drift)"])
    return _table(header, rows)


def table_crosscheck(entries: Mapping[str, Entry]) -> str:
    """ultralytics vs faster-coco-eval on the same predictions, and the COCO mAP with VisDrone ignored regions."""
    header = ["variant", "mAP50 ultralytics", "mAP50 COCO", "mAP50-95 ultralytics", "mAP50-95 COCO",
              "max abs Δ (points)",
              "agree", "COCO mAP50 (ignored regions)", "COCO mAP50-95 (ignored regions)"]
    rows = []
    for name, e in entries.items():
        if not e.ok:
            rows.append(_missing_row(f"`{name}`", e.why, len(header)))
            continue
        m = e.metrics
        ok = m.get("crosscheck_ok")
        rows.append([f"`{name}`", _pct(m, "map50"), _pct(m, "coco_map50"), _pct(m, "map50_95"),
                     _pct(m, "coco_map50_95"),
                     _fmt(None if _num(m.get("crosscheck_diff")) is None else 100 * _num(m["crosscheck_diff"]), 2),
                     "yes" if ok else "**NO**", _pct(m, "coco_map50_ignore"), _pct(m, "coco_map50_95_ignore")])
    return _table(header, rows)


def table_latency(latency: Sequence[Mapping[str, Any]]) -> str:
    """Latency per component (rows) and latency file (columns: variant, backend), mean ms (FPS = 1000 / ms),
    beside the paper's Jetson numbers."""
    header = ["Component", *[f"`{d.get('variant')}` {d.get('backend')}: ms (FPS)" for d in latency],
              "paper ms", "paper FPS"]
    rows = []
    for p in paper.LATENCY:
        cells = []
        for doc in latency:
            ms = _latency_value(doc, p.key)
            cells.append("–" if not ms else f"{ms:.2f} ({1000.0 / ms:.1f})")
        rows.append([p.label, *cells, f"{p.ms:.2f}", _fmt(p.fps)])
    return _table(header, rows)


def render_tables(cfg: Any, entries: Mapping[str, Entry], latency: Sequence[Mapping[str, Any]]) -> str:
    """The whole ``tables.md``."""
    ctx = run_context(cfg, entries)
    configured = [n for n in cfg.ablation.variants]
    parts = [
        "# Results: this run beside the paper",
        "",
        "Generated by `python -m pipeline.report` (`dvc repro report`); do not edit. Percentages; paper numbers "
        "from Section IV of the paper. Rows without numbers say why.",
        "",
        "## Table I: comparison with representative detectors",
        "", header_line(ctx), "",
        "GFLOPs are counted at 640 x 640 with the real input channels and the MGA path "
        "(`pipeline.yolo.complexity`); FPS (ours) is the detector alone from the latency stage, on the backend "
        "and hardware named; the last column is the PyTorch inference time per image inside validation.",
        "", table1(entries, latency), "",
        "## Table II: ablation of the components",
        "", header_line(ctx), "", table2(entries), "",
        "## Table III: channel-aware padding",
        "", header_line(ctx), "",
        "P and R at the confidence that maximises the class-mean F1 (ultralytics' `box.mp`/`box.mr`).",
        "", table3(entries), "",
        "## Asymmetric training/inference paradigm (beyond the paper)",
        "", header_line(ctx), "",
        "The model is trained with offline SIFT masks; on the drone it sees masks from the ORB homography cascade. "
        "The paper claims the model tolerates the cascade's drift but does not measure it; here the same val "
        "frames are scored with both.",
        "", table_asymmetric(entries), "",
        "## Metric cross-check (ultralytics vs faster-coco-eval)",
        "", header_line(ctx), "",
        "Same predictions, two scorers; neither ignores anything (a detection in a VisDrone ignored region is a "
        "false positive in both). The last two columns drop ground truth and detections that lie more than "
        "half inside an ignored region (the VisDrone toolkit's rule) before COCO scoring.",
        "", table_crosscheck({n: entries[n] for n in configured}), "",
        "## Edge latency",
        "",
    ]
    if latency:
        hws = ", ".join(sorted({_hardware(d) for d in latency}))
        parts += [f"> **This run**: dataset {ctx['dataset']}, profile `{ctx['profile']}`, measured on {hws} "
                  "(files: `<export.latency_dir>/<variant>-<backend>.json`; a 3-channel variant's end to end has "
                  "no front end).  \n"
                  f"> **Paper**: {paper.LATENCY_HARDWARE}.", "", table_latency(latency), ""]
        for doc in latency:
            ov = doc.get("mga_overhead")
            if isinstance(ov, Mapping) and _num(ov.get("detector_ratio")) is not None:
                parts.append(f"- MGA overhead, `{doc['_file']}`: detector {_num(ov['detector_ratio']):.3f}x "
                             f"{ov.get('baseline', 'rgb')}" + (f", end to end {_num(ov['end_to_end_ratio']):.3f}x"
                                                              if _num(ov.get("end_to_end_ratio")) else "")
                             + f" (paper: 79.6 / 72.1 FPS = {79.6 / 72.1:.3f}x)")
        parts.append("")
    else:
        parts += [f"> **Paper**: {paper.LATENCY_HARDWARE}.", "",
                  _table(["Component", "ms (ours)", "ms (paper)", "FPS (paper)"],
                         [[p.label, "*latency stage has not run (no `reports/latency/*.json`)*", f"{p.ms:.2f}",
                           _fmt(p.fps)] for p in paper.LATENCY]), ""]
    parts += ["## Figures", "",
              "- `figures/pr_curves.png`: PR curves at IoU 0.5 of rgb, dual_mga_uniform_pad and dual_mga (Fig. 5)",
              "- `figures/mask_visualisation.png`: one val frame, short / long / refined masks (Fig. 3)",
              "- `figures/qualitative.png`: rgb vs dual_mga on three val frames (Fig. 4; yellow = only ours, "
              "green = only baseline, white = both)",
              "- `figures/training_curves.png`: training loss and val mAP per epoch", ""]
    return "\n".join(parts)


# ------------------------------------------------------------------------------------------------ figures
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
        f = Path(cfg.evaluate.metrics_dir) / f"{name}_pr.json"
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


def _val_items(cfg: Any) -> list[dict[str, Any]]:
    """Val frames of the manifest (sequence, frame, image path, size), in order."""
    manifest = Path(cfg.data.interim_dir) / "val" / "manifest.csv"
    if not manifest.is_file():
        return []
    with manifest.open(newline="") as fh:
        return [{"sequence": r["sequence"], "frame": int(r["frame"]), "image": r["image"],
                 "width": int(r["width"]), "height": int(r["height"])} for r in csv.DictReader(fh)]


def _mask_file(cfg: Any, kind: str, seq: str, frame: int) -> Path:
    return Path(cfg.masks.out_dir) / kind / "val" / seq / f"{frame:07d}.png"


def pick_mask_frame(cfg: Any, items: Sequence[Mapping[str, Any]]) -> Mapping[str, Any] | None:
    """The val frame for Fig. 3: all three masks present, the long interval reachable, most refined-mask pixels
    (ties: first in manifest order). Reads only the dual masks."""
    import cv2

    long_k = int(cfg.masks.intervals.long)
    best, best_n = None, -1
    for it in items:
        if it["frame"] <= long_k:
            continue
        paths = [_mask_file(cfg, k, it["sequence"], it["frame"]) for k in ("short", "long", "dual")]
        if not all(p.is_file() for p in paths):
            continue
        m = cv2.imread(str(paths[2]), cv2.IMREAD_GRAYSCALE)
        n = -1 if m is None else int(np.count_nonzero(m))
        if n > best_n:
            best, best_n = it, n
    return best


def figure_masks(cfg: Any, path: Path, subtitle: str) -> Path:
    """Fig. 3: (a) RGB frame, (b) short-term mask D_s, (c) long-term mask D_l, (d) refined motion mask M."""
    import cv2

    items = _val_items(cfg)
    if not items:
        return placeholder(path, "Mask visualisation (Fig. 3)", "missing: no val manifest; run `dvc repro ingest`")
    it = pick_mask_frame(cfg, items)
    if it is None:
        return placeholder(path, "Mask visualisation (Fig. 3)",
                           f"missing: no val frame with short/long/dual masks under {cfg.masks.out_dir}; "
                           "run `dvc repro masks`")
    frame = cv2.imread(str(it["image"]), cv2.IMREAD_COLOR)
    if frame is None:
        return placeholder(path, "Mask visualisation (Fig. 3)", f"missing: cannot read {it['image']}")
    masks = [cv2.imread(str(_mask_file(cfg, k, it["sequence"], it["frame"])), cv2.IMREAD_GRAYSCALE)
             for k in ("short", "long", "dual")]
    s, l_ = cfg.masks.intervals.short, cfg.masks.intervals.long
    titles = ["(a) Original RGB frame", f"(b) Short-term diff D_s (Δt={s})", f"(c) Long-term diff D_l (Δt={l_})",
              "(d) Refined motion map M"]
    plt = _plt()
    h, w = frame.shape[:2]
    fig, axes = plt.subplots(1, 4, figsize=(16, 16 * h / w / 4 + 1.0))
    axes[0].imshow(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
    for ax, m in zip(axes[1:], masks):
        ax.imshow(m if m is not None else np.zeros((h, w)), cmap="gray", vmin=0, vmax=255)
    for ax, t in zip(axes, titles):
        ax.set_title(t, fontsize=11)
        ax.axis("off")
    fig.suptitle(f"val {it['sequence']} frame {it['frame']} (offline SIFT masks) - {subtitle}", fontsize=10)
    return _save(fig, path)


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise IoU of ``xyxy`` boxes (N, 4) x (M, 4)."""
    a, b = np.asarray(a, float).reshape(-1, 4), np.asarray(b, float).reshape(-1, 4)
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.clip(rb - lt, 0, None).prod(2)
    area_a = np.clip(a[:, 2:] - a[:, :2], 0, None).prod(1)
    area_b = np.clip(b[:, 2:] - b[:, :2], 0, None).prod(1)
    return inter / np.maximum(area_a[:, None] + area_b[None] - inter, 1e-9)


def match_detections(
    ours: np.ndarray, base: np.ndarray, thr: float = QUAL_MATCH_IOU
) -> tuple[list[int], list[int], list[int]]:
    """One-to-one greedy matching by IoU (highest first, class-agnostic): (ours matched = "both", ours only,
    baseline only), as indices into ``ours`` / ``ours`` / ``base``."""
    iou = box_iou(ours, base)
    both, used_o, used_b = [], set(), set()
    if iou.size:
        for flat in np.argsort(-iou, axis=None, kind="stable"):
            i, j = divmod(int(flat), iou.shape[1])
            if iou[i, j] < thr:
                break
            if i in used_o or j in used_b:
                continue
            used_o.add(i)
            used_b.add(j)
            both.append(i)
    ours_only = [i for i in range(len(ours)) if i not in used_o]
    return sorted(both), ours_only, [j for j in range(len(base)) if j not in used_b]


def _val_images_of(cfg: Any, name: str) -> list[Path]:
    """Packed val images the run of ``name`` validated on (its data.yaml), else data/packed/<mask>/images/val."""
    import yaml

    run_dir = Path(cfg.train.out_dir) / name
    d = None
    try:
        data = yaml.safe_load((run_dir / "data.yaml").read_text())
        root = Path(data.get("path") or run_dir)
        root = root if root.is_absolute() or root.exists() else run_dir / root
        d = root / str(data["val"])
    except (OSError, KeyError, TypeError, AttributeError):
        pass
    if d is None or not d.is_dir():
        d = Path("data/packed") / str(cfg.ablation.variants[name].mask) / "images" / "val"
    return sorted(d.glob("*.png")) if d.is_dir() else []


def pick_qualitative_frames(images: Sequence[Path], n: int = 3, min_frame: int = 0) -> list[Path]:
    """``n`` val images evenly spread over the (sorted) val set: no cherry-picking. Images whose frame number is
    ``<= min_frame`` (no long-interval reference, so an all-zero motion mask) are skipped while enough remain."""
    from pipeline.evaluate import parse_packed_name

    def frame_of(p: Path) -> int:
        try:
            return parse_packed_name(p.stem)[1]
        except ValueError:
            return min_frame + 1

    usable = [p for p in images if frame_of(p) > min_frame]
    images = usable if len(usable) >= min(n, len(images)) else list(images)
    if not images:
        return []
    if len(images) <= n:
        return list(images)
    idx = sorted({int(round(x)) for x in np.linspace(0, len(images) - 1, n + 2)[1:-1]})
    return [images[i] for i in idx]


def figure_qualitative(cfg: Any, path: Path, subtitle: str) -> Path:
    """Fig. 4: rgb vs dual_mga at conf 0.25 on three val frames; yellow = only ours, green = only baseline,
    white = both (IoU >= 0.5)."""
    import cv2

    title = "Qualitative comparison (Fig. 4)"
    names = ("rgb", "dual_mga")
    for n in names:
        if n not in cfg.ablation.variants:
            return placeholder(path, title, f"not run in this profile (`{cfg.profile}` has no variant `{n}`)")
        if not (Path(cfg.train.out_dir) / n / "weights" / "best.pt").is_file():
            return placeholder(path, title,
                               f"missing: {cfg.train.out_dir}/{n}/weights/best.pt; run `dvc repro train@{n}`")
    frames = pick_qualitative_frames(_val_images_of(cfg, "dual_mga"), 3, int(cfg.masks.intervals.long))
    if not frames:
        return placeholder(path, title, "missing: no packed val images; run `dvc repro pack@dual`")
    from pipeline.yolo.infer import load_detector

    dets = {n: load_detector(Path(cfg.train.out_dir) / n / "weights" / "best.pt") for n in names}
    plt = _plt()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Rectangle

    fig, axes = plt.subplots(1, len(frames), figsize=(5.5 * len(frames), 4.6), squeeze=False)
    counts = np.zeros(3, int)
    for ax, f in zip(axes[0], frames):
        img = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
        if img is None or img.ndim != 3:
            ax.set_title(f"cannot read {f.name}")
            ax.axis("off")
            continue
        bgr = np.ascontiguousarray(img[:, :, :3])
        mask = np.ascontiguousarray(img[:, :, 3]) if img.shape[2] == 4 else None
        out = {}
        for n, det in dets.items():
            out[n] = det(bgr, mask if det.channels == 4 else None, conf=QUAL_CONF, iou=float(cfg.evaluate.iou),
                         max_det=int(cfg.evaluate.max_det))
        both, ours_only, base_only = match_detections(out["dual_mga"].boxes, out["rgb"].boxes)
        counts += [len(both), len(ours_only), len(base_only)]
        ax.imshow(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
        lw = max(1.0, img.shape[1] / 400)
        for idx, src, colour in ((both, "dual_mga", "white"), (ours_only, "dual_mga", "yellow"),
                                 (base_only, "rgb", "lime")):
            for i in idx:
                x1, y1, x2, y2 = out[src].boxes[i]
                ax.add_patch(Rectangle((x1, y1), x2 - x1, y2 - y1, fill=False, ec=colour, lw=lw))
        ax.set_title(f"{f.stem}: both {len(both)}, only ours {len(ours_only)}, only baseline {len(base_only)}",
                     fontsize=9)
        ax.axis("off")
    handles = [Line2D([], [], color=c, lw=3, label=lab) for c, lab in
               (("yellow", "only ours (dual_mga)"), ("lime", "only baseline (rgb)"), ("white", "both"))]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=9, facecolor="0.4", labelcolor="white")
    fig.suptitle(f"rgb vs dual_mga, conf {QUAL_CONF}, match IoU >= {QUAL_MATCH_IOU} - {subtitle}", fontsize=10)
    log.info("qualitative: %d shared, %d only ours, %d only baseline detections", *counts)
    return _save(fig, path)


def figure_training(cfg: Any, path: Path, subtitle: str) -> Path:
    """Training curves of every configured variant: train loss (box + cls + dfl), val mAP50, val mAP50-95."""
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    panels = (("train loss (box + cls + dfl)", None), ("val mAP50", "metrics/mAP50(B)"),
              ("val mAP50-95", "metrics/mAP50-95(B)"))
    missing = []
    for name in cfg.ablation.variants:
        cols = read_results_csv(Path(cfg.train.out_dir) / name / "results.csv")
        if "epoch" not in cols:
            missing.append(name)
            continue
        ep = cols["epoch"]
        loss = sum(cols[k] for k in ("train/box_loss", "train/cls_loss", "train/dfl_loss") if k in cols)
        series = [loss, cols.get("metrics/mAP50(B)"), cols.get("metrics/mAP50-95(B)")]
        for ax, y in zip(axes, series):
            if y is not None and not np.isscalar(y):
                ax.plot(ep, y, marker="o" if len(ep) < 20 else None, ms=3, label=name)
    for ax, (t, _) in zip(axes, panels):
        ax.set(title=t, xlabel="epoch")
        ax.grid(alpha=0.3)
        if ax.get_lines():
            ax.legend(fontsize=7)
    note = f"\nno results.csv for: {', '.join(missing)} (run `dvc repro train@<variant>`)" if missing else ""
    fig.suptitle(f"Training curves - {subtitle}{note}", fontsize=10)
    return _save(fig, path)


# ------------------------------------------------------------------------------------------------ stage
def run(cfg: Any, out_dir: str | Path = REPORTS_DIR) -> dict[str, Path]:
    """Write ``tables.md`` and the four figures under ``out_dir``; returns their paths by name."""
    out_dir = Path(out_dir)
    names = list(dict.fromkeys([*paper.TABLE1, *paper.TABLE2, *paper.TABLE3, *cfg.ablation.variants]))
    entries = load_entries(cfg, names)
    latency = load_latency(cfg.export.latency_dir)
    for e in entries.values():
        if e.ok and e.metrics.get("crosscheck_ok") is False:
            log.error("%s: the ultralytics/COCO cross-check failed (see tables.md)", e.name)
    tables = render_tables(cfg, entries, latency)
    written = {"tables": out_dir / "tables.md"}
    atomic_write_text(written["tables"], tables)
    ctx = run_context(cfg, entries)
    subtitle = f"{ctx['dataset']}, profile {ctx['profile']}, epochs {ctx['epochs']}, imgsz {ctx['imgsz']}"
    figs = out_dir / "figures"
    makers = {"pr_curves": lambda p: figure_pr(cfg, entries, p, subtitle),
              "mask_visualisation": lambda p: figure_masks(cfg, p, subtitle),
              "qualitative": lambda p: figure_qualitative(cfg, p, subtitle),
              "training_curves": lambda p: figure_training(cfg, p, subtitle)}
    for name, make in makers.items():
        written[name] = make(figs / f"{name}.png")
    log.info("wrote %s and %d figures under %s", written["tables"], len(makers), figs)
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point."""
    return run_stage("pipeline.report", __doc__.split("\n", 1)[0], run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
