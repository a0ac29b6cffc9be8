"""Stage `report`: ``reports/tables.md``, the paper's tables from this run's metrics, each beside the paper's numbers.

    python -m pipeline.report [key=value ...]

Reads, for the *configured* variants only (``ablation.variants``; never a glob): the metrics and info files of
evaluate (:mod:`pipeline.results`) and ``<export.latency_dir>/*.json`` when the latency stage has run. Writes Tables
I, II and III, the asymmetric training/inference table, the metric cross-check and the latency table. (The figures
are the figures stage's.)

Every table starts with a header naming this run's dataset, profile, epochs, image size and hardware next to the
paper's protocol, so that a demo (synthetic data, CPU) result cannot be mistaken for a VisDrone result. A row
without numbers says why: "not run in this profile", "missing: run `dvc repro evaluate@x`" or "stale".

Latency files (pipeline.latency): ``<variant>-<backend>.json`` with ``detector_ms``, ``frontend_orb_ms``,
``frontend_sift_ms``, ``end_to_end_ms`` (each a number or ``{"mean", "median", "p95"}``: the mean is shown, as the
paper reports averages), ``variant``, ``backend``, ``hardware_label`` (or ``hardware``) and ``mga_overhead``. FPS is
``1000 / mean ms`` (the paper's 38.2 FPS = 1000 / 26.15 ms).
"""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Mapping, Sequence

from pipeline import paper
from pipeline.config import run_stage
from pipeline.io import atomic_write_text
from pipeline.results import Entry, load_entries, load_latency, num, run_context

log = logging.getLogger("pipeline.report")

REPORTS_DIR = Path("reports")
LATENCY_KEYS = ("end_to_end_ms", "detector_ms", "frontend_orb_ms", "frontend_sift_ms")


# ------------------------------------------------------------------------------------------------ tables
def _pct(m: Mapping[str, Any] | None, key: str) -> str:
    v = None if m is None else num(m.get(key))
    return "–" if v is None else f"{100 * v:.1f}"


def _fmt(v: float | None, nd: int = 1) -> str:
    return "–" if v is None else f"{v:.{nd}f}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _missing_row(label: str, why: str, ncols: int) -> list[str]:
    return [label, f"*{why}*"] + [""] * (ncols - 2)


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
        params = num(m.get("params"))
        fps, fps_note = _detector_fps(name, latency)
        inf = num((m.get("speed_ms") or {}).get("inference"))
        rows.append([p.label, f"`{name}`", _fmt(None if params is None else params / 1e6, 2), f"{p.params_m:g}",
                     _fmt(num(m.get("gflops"))), f"{p.gflops:g}", _pct(m, "map50"), f"{p.map50:.1f}",
                     _pct(m, "map50_95"), f"{p.map50_95:.1f}", fps_note if fps is None else f"{fps:.1f} ({fps_note})",
                     f"{p.fps:.1f}", _fmt(inf)])
    return _table(header, rows)


def _hardware(doc: Mapping[str, Any]) -> str:
    hw = doc.get("hardware_label") or doc.get("hardware") or "unknown hardware"
    if isinstance(hw, Mapping):
        hw = ", ".join(str(hw[k]) for k in ("cpu", "gpu") if hw.get(k)) or "unknown hardware"
    return str(hw).replace("|", "/")


def _latency_value(doc: Mapping[str, Any], key: str) -> float | None:
    return num(doc.get(key))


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
    base50 = num(base.metrics.get("map50")) if base is not None and base.ok else None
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
        v50 = num(e.metrics.get("map50"))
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


MODE_NOTES = {"cascade": "paper: homography cascade", "direct": "t-5 matched directly",
              "refine": "cascade refined by tracking t-5's keypoints"}


def table_asymmetric(entries: Mapping[str, Entry], modes: Sequence[str], features: str = "orb",
                     serving: str | None = None) -> str:
    """The asymmetric training/inference paradigm: ours scored with the offline SIFT val masks it was trained on,
    and with the online front end's masks (detector ``features``), one row per long-interval mode; ``serving``
    (``masks.online.long_mode``) is marked as the mode the stream and latency stages use."""
    header = ["Val masks of `dual_mga`", "mAP50 % (ours)", "mAP50-95 % (ours)", "P % (ours)", "R % (ours)",
              "mask IoU vs offline (ours)", "front end ms/frame (ours)", "paper"]
    e = entries.get("dual_mga")
    p = paper.TABLE1["dual_mga"]
    labels = [f"online {features.upper()}, long mode `{mode}`"
              + " (" + "; ".join(x for x in (MODE_NOTES.get(mode, ""), "serving default" if mode == serving else "")
                                 if x) + ")"
              for mode in modes]
    if e is None or not e.ok:
        why = e.why if e is not None else "not run in this profile"
        return _table(header, [["offline SIFT, independent matching", f"*{why}*", "", "", "", "", "",
                                f"{p.map50:.1f} / {p.map50_95:.1f}"]]
                      + [[lab, f"*{why}*", "", "", "", "", "", "not measured"] for lab in labels])
    m = e.metrics
    rows = [["offline SIFT, independent matching (training masks)", _pct(m, "map50"), _pct(m, "map50_95"),
             _pct(m, "precision"), _pct(m, "recall"), "1 (reference)", "", f"{p.map50:.1f} / {p.map50_95:.1f}"]]
    for mode, lab in zip(modes, labels):
        k = f"map50_online_{mode}"
        if num(m.get(k)) is None:
            rows.append([lab, "*not measured (dual_mga not in evaluate.online_variants)*", "", "", "", "", "",
                         "not measured"])
            continue
        d = 100 * (num(m[k]) - num(m["map50"]))
        rows.append([f"{lab} (Δ mAP50 {d:+.1f})", _pct(m, k), _pct(m, f"map50_95_online_{mode}"),
                     _pct(m, f"precision_online_{mode}"), _pct(m, f"recall_online_{mode}"),
                     _fmt(num(m.get(f"mask_iou_online_{mode}")), 3), _fmt(num(m.get(f"frontend_ms_online_{mode}"))),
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
                     _fmt(None if num(m.get("crosscheck_diff")) is None else 100 * num(m["crosscheck_diff"]), 2),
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
        "The model is trained with offline SIFT masks; on the drone it sees masks from the online front end (the "
        "paper: ORB and the homography cascade). The paper claims the model tolerates the cascade's drift but does "
        "not measure it; here the same val frames are scored with the offline masks and with the online masks of "
        "each long-interval mode (`evaluate.online_modes`; how H(t, t-5) is obtained online: "
        "`docs/online-frontend.md`).",
        "", table_asymmetric(entries, [str(x) for x in cfg.evaluate.online_modes], str(cfg.masks.online.features),
                             str(cfg.masks.online.long_mode)), "",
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
            if isinstance(ov, Mapping) and num(ov.get("detector_ratio")) is not None:
                parts.append(f"- MGA overhead, `{doc['_file']}`: detector {num(ov['detector_ratio']):.3f}x "
                             f"{ov.get('baseline', 'rgb')}" + (f", end to end {num(ov['end_to_end_ratio']):.3f}x"
                                                              if num(ov.get("end_to_end_ratio")) else "")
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



# ------------------------------------------------------------------------------------------------ stage
def run(cfg: Any, out_dir: str | Path = REPORTS_DIR) -> dict[str, Path]:
    """Write ``tables.md`` under ``out_dir``; returns its path."""
    out_dir = Path(out_dir)
    names = list(dict.fromkeys([*paper.TABLE1, *paper.TABLE2, *paper.TABLE3, *cfg.ablation.variants]))
    entries = load_entries(cfg, names)
    latency = load_latency(cfg.export.latency_dir)
    for e in entries.values():
        if e.ok and not e.metrics.get("crosscheck_ok"):
            log.error("%s: the ultralytics/COCO cross-check failed (see tables.md)", e.name)
    written = {"tables": out_dir / "tables.md"}
    atomic_write_text(written["tables"], render_tables(cfg, entries, latency))
    log.info("wrote %s", written["tables"])
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point."""
    return run_stage("pipeline.report", __doc__.split("\n", 1)[0], run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
