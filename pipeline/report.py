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
from typing import Any, Callable, Mapping, Sequence

from pipeline import contracts, paper
from pipeline.config import run_stage
from pipeline.io import atomic_write_text
from pipeline.results import (Entry, load_entries, load_latency, num, reference_context, reference_differences,
                              run_context, timing_section)

log = logging.getLogger("pipeline.report")

REPORTS_DIR = Path("reports")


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


def _stat(e: Entry, key: str) -> str:
    """``mean ± std (n=k)`` over the variant's seeds (summarize) when it has several, else the one run's value."""
    st = (e.summary or {}).get(key)
    if st and len(st["values"]) > 1 and st["std"] is not None:
        return f"{100 * st['mean']:.1f} ± {100 * st['std']:.1f} (n={len(st['values'])})"
    return _pct(e.metrics, key)


def _delta(e: Entry, key: str, base: Entry | None) -> str:
    """The paired difference to rgb over seeds with its 95 % interval (summarize), and whether it is shown."""
    d = (e.summary or {}).get(f"delta_{key}_vs_rgb")
    if d:
        return _paired(d)
    v, b = num((e.metrics or {}).get(key)), num((base.metrics or {}).get(key)) if base is not None and base.ok else None
    return "–" if v is None or b is None else f"{100 * (v - b):+.1f} (seed 0 only)"


def _paired(d: Mapping[str, Any]) -> str:
    """A paired difference (summarize's record) as ``+x.x [lo, hi] shown|not shown``, in points."""
    if d.get("ci95"):
        lo, hi = d["ci95"]
        verdict = "**shown**" if d["shown"] else "not shown"
        return f"{100 * d['mean']:+.1f} [{100 * lo:+.1f}, {100 * hi:+.1f}] {verdict}"
    return f"{100 * d['mean']:+.1f} (1 seed: no interval)"


CONTROL_NOTE = " (control: ceiling, not deployable)"


def _name(name: str, e: Entry | None = None) -> str:
    """A variant's cell: the name, and for the oracle control (true moving boxes as the mask) that it is a ceiling
    and not deployable, in every table it appears in."""
    mask = (e.metrics or {}).get("mask") if e is not None else None
    return f"`{name}`" + (CONTROL_NOTE if mask == contracts.ORACLE_KIND or "oracle" in name else "")


def _missing_row(label: str, why: str, ncols: int) -> list[str]:
    return [label, f"*{why}*"] + [""] * (ncols - 2)


def header_line(ctx: Mapping[str, str], what: str = "accuracy") -> str:
    """The line above every table: this run's protocol, then the paper's."""
    warn = "" if ctx["dataset"].startswith("visdrone") else (
        " **Not VisDrone-VID: these numbers show the pipeline working on this data and are not comparable "
        "with the paper's.**")
    return (f"> **This run**: dataset {ctx['dataset']}, profile `{ctx['profile']}`, epochs {ctx['epochs']}, "
            f"imgsz {ctx['imgsz']}, training device `{ctx['device']}`, evaluated on {ctx['hardware']}"
            f"{', checkpoint ' + ctx['checkpoint'] if ctx.get('checkpoint') else ''}.{warn}  \n"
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
                     _fmt(num(m.get("gflops"))), f"{p.gflops:g}", _stat(e, "map50"), f"{p.map50:.1f}",
                     _stat(e, "map50_95"), f"{p.map50_95:.1f}", fps_note if fps is None else f"{fps:.1f} ({fps_note})",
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
    """Table II: the component ablation; mean ± std over seeds and the paired difference to rgb with its interval."""
    header = ["Row", "variant", "Short (Δt=1)", "Long (Δt=5)", "Fusion", "mAP50 % (ours)", "mAP50 % (paper)",
              "mAP50-95 % (ours)", "mAP50-95 % (paper)", "Δ mAP50 vs baseline [95 % CI] (ours)",
              "Δ mAP50 vs baseline (paper)"]
    base = entries.get("rgb")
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
        rows.append([p.label, f"`{name}`", *flags, _stat(e, "map50"), f"{p.map50:.1f}", _stat(e, "map50_95"),
                     f"{p.map50_95:.1f}", "(baseline)" if name == "rgb" else _delta(e, "map50", base), dp])
    return _table(header, rows)


def table_motion_state(entries: Mapping[str, Entry], names: Sequence[str]) -> str:
    """AP50 and recall with the ground truth split by motion state (beyond the paper: its mechanism, measured)."""
    header = ["variant", "mAP50 moving %", "Δ moving vs rgb [95 % CI]", "mAP50 static %", "Δ static vs rgb [95 % CI]",
              "recall moving % (seed 0)", "recall static % (seed 0)"]
    def cells(name: str, e: Entry, vs_rgb: Callable[[str], str]) -> list[str]:
        return [_name(name, e), _stat(e, "map50_moving"), vs_rgb("map50_moving"), _stat(e, "map50_static"),
                vs_rgb("map50_static"), _pct(e.metrics, "recall_moving"), _pct(e.metrics, "recall_static")]

    return _table(header, _rows_vs_rgb(entries, names, len(header), cells))


def _rows_vs_rgb(entries: Mapping[str, Entry], names: Sequence[str], width: int,
                 cells: Callable[[str, Entry, Callable[[str], str]], list[str]]) -> list[list[str]]:
    """One row per evaluated variant of ``names`` (a missing-data row where it failed): ``cells(name, entry,
    vs_rgb)``, where ``vs_rgb(key)`` is the paired difference to rgb of ``key`` ("(baseline)" on rgb's own row)."""
    base = entries.get("rgb")
    rows = []
    for name in names:
        e = entries.get(name)
        if e is None:
            continue
        if not e.ok:
            rows.append(_missing_row(_name(name, e), e.why, width))
            continue
        rows.append(cells(name, e, lambda key, e=e, b=name == "rgb": "(baseline)" if b else _delta(e, key, base)))
    return rows


POWER_KEYS = (("map50", "class-aware mAP50"), ("map50_agnostic_moving", "class-agnostic AP50, moving boxes"))


def table_power(entries: Mapping[str, Entry], names: Sequence[str]) -> str:
    """What the seeds at hand can show: per comparison with rgb and endpoint, the paired SD, the 95 % half-width
    (the smallest mean difference these seeds can show) and the seeds a half-width of 2 and of 4 points would need
    at that SD (summarize's power numbers)."""
    header = ["variant", "endpoint", "paired seeds", "Δ vs rgb [95 % CI]", "paired SD", "half-width (can show)",
              "seeds for ±2", "seeds for ±4"]
    rows = []
    for name in names:
        e = entries.get(name)
        if name == "rgb" or e is None or not e.ok:
            continue
        for key, label in POWER_KEYS:
            d = (e.summary or {}).get(f"delta_{key}_vs_rgb") or {}
            need = d.get("seeds_for_half_width") or {}
            cap = lambda n: "" if n is None else (f"> {n - 1}" if n >= 1000 else str(n))  # noqa: E731
            rows.append([_name(name, e), label, str(d.get("n", "")), _delta(e, key, entries.get("rgb")),
                         _fmt(None if d.get("sd") is None else 100 * d["sd"]),
                         _fmt(None if d.get("half_width") is None else 100 * d["half_width"]),
                         cap(need.get("0.02")), cap(need.get("0.04"))])
    return _table(header, rows)


REFERENCE_KEYS = (("map50", "class-aware mAP50"), ("map50_moving", "class-aware mAP50, moving boxes"),
                  ("map50_static", "class-aware mAP50, static boxes"),
                  ("map50_agnostic_moving", "class-agnostic AP50, moving boxes"))


def table_reference(cfg: Any, entries: Mapping[str, Entry], names: Sequence[str]) -> str:
    """This profile beside the reference profile (``evaluate.reference_metrics_dir``) on the same seeds: per variant
    and endpoint the mean and the paired difference to rgb with its SD, here and there (the budget's 3x beside the
    demo's 1x)."""
    ref = reference_context(cfg)
    here = f"`{cfg.profile}` ({cfg.train.epochs} epochs)"
    there = f"`{ref.get('profile', cfg.evaluate.reference_metrics_dir)}` ({ref.get('epochs', '?')} epochs)"
    header = ["variant", "endpoint", "seeds", f"mean, {here}", f"mean, {there}", f"Δ vs rgb, {here} [95 % CI]",
              "paired SD", f"Δ vs rgb, {there}, same seeds [95 % CI]", "paired SD"]
    sd = lambda d: _fmt(None if not d or d.get("sd") is None else 100 * d["sd"])  # noqa: E731
    rows = []
    for name in names:
        e = entries.get(name)
        if e is None or not e.runs:  # a variant this profile does not train has no row here
            continue
        if not e.ok:
            rows.append(_missing_row(_name(name, e), e.why, len(header)))
            continue
        refs = reference_differences(cfg, name, [k for k, _ in REFERENCE_KEYS])
        for key, label in REFERENCE_KEYS:
            r = refs[key]
            mine = (e.summary or {}).get(f"delta_{key}_vs_rgb")
            mean = ((e.summary or {}).get(key) or {}).get("mean")
            seeds = ", ".join(str(s) for s in (e.summary or {}).get("seeds", []))
            theirs = ("(baseline)" if name == "rgb" else _paired(r.delta)) if r.mean is not None else f"*{r.why}*"
            rows.append([_name(name, e), label, seeds, _fmt(None if mean is None else 100 * mean),
                         _fmt(None if r.mean is None else 100 * r.mean),
                         "(baseline)" if name == "rgb" else _delta(e, key, entries.get("rgb")), sd(mine),
                         theirs, sd(r.delta)])
    return _table(header, rows)


def table_agnostic(entries: Mapping[str, Entry], names: Sequence[str]) -> str:
    """Found apart from classified: class-agnostic AP50 (every class merged into one) of all, moving and static
    boxes, with the paired difference to rgb, and the class-agnostic recall at the operating point."""
    header = ["variant", "agnostic mAP50 all %", "Δ all vs rgb [95 % CI]", "agnostic AP50 moving %",
              "Δ moving vs rgb [95 % CI]", "agnostic AP50 static %", "Δ static vs rgb [95 % CI]",
              "agnostic recall moving %", "agnostic recall static %", "per-class mAP50 % (for reference)"]
    def cells(name: str, e: Entry, vs_rgb: Callable[[str], str]) -> list[str]:
        out = [_name(name, e)]
        for scope in contracts.AGNOSTIC_SCOPES:
            key = contracts.agnostic_key("map50", scope)
            out += [_stat(e, key), vs_rgb(key)]
        recall = [_stat(e, contracts.agnostic_key("recall", s)) for s in ("moving", "static")]
        return out + recall + [_stat(e, "map50")]

    return _table(header, _rows_vs_rgb(entries, names, len(header), cells))


def _mask_kind_label(kind: str) -> str:
    if kind == contracts.ORACLE_KIND:
        return "`oracle` (sanity row: the true moving boxes)"
    if kind.startswith("online_"):  # online_<mode>_<kind> (pipeline.mask_quality: a mode has no underscore)
        mode, _, k = kind[len("online_"):].partition("_")
        return f"`{k}`, online, long mode `{mode}`"
    return f"`{kind}`"


def table_mask_quality(cfg: Any) -> str:
    """The masks themselves, per kind and split (stage mask_quality): moving boxes covered (by own speed), static
    boxes with motion, background and ghost pixels set, frames without a long reference."""
    path = contracts.mask_quality_path(cfg.evaluate.metrics_dir)
    if not path.is_file():
        return f"*mask_quality stage has not run (no `{path}`): run `dvc repro mask_quality`*"
    try:
        doc = contracts.read_json(path, "run `dvc repro mask_quality`")
        bins = contracts.speed_bin_keys(doc["speed_bins"])
        cover = 100 * float(doc["cover"])
        header = ["mask", "split", "frames", "moving boxes", f"moving covered ≥ {cover:g} % px", "mean covered share",
                  *[f"covered, {lab} px/frame (n)" for _, lab in bins], "static boxes with motion",
                  "background px set", f"ghost t-{doc['intervals']['short']} px set",
                  f"ghost t-{doc['intervals']['long']} px set", "frames without t-" + str(doc["intervals"]["long"]),
                  "moving boxes on them"]
        rows = []
        for kind, by_split in doc["kinds"].items():
            for split, r in by_split.items():
                rows.append([_mask_kind_label(kind), split, str(r["frames"]), str(r["moving_boxes"]),
                             _pct(r, "moving_covered"), _pct(r, "moving_mean_cover"),
                             *[f"{_pct(r['speed'][k], 'covered')} ({r['speed'][k]['boxes']})" for k, _ in bins],
                             _pct(r, "static_false_motion"), _fmt(None if r["background_fp"] is None
                                                                  else 100 * r["background_fp"], 2),
                             _pct(r, "ghost_short"), _pct(r, "ghost_long"), _pct(r, "frames_no_long_ref"),
                             _pct(r, "moving_boxes_no_long_ref")])
    except (KeyError, TypeError, ValueError) as exc:  # the table still renders, saying why
        return f"*{path}: unreadable ({exc!r}); rerun `dvc repro mask_quality`*"
    return _table(header, rows)


def table_attention(entries: Mapping[str, Entry], names: Sequence[str]) -> str:
    """Mean MGA attention A per level inside moving boxes, static boxes, on the background, and where the resized
    mask is set / not set (seed-0 run of each MGA variant)."""
    header = ["variant", "level", "A moving boxes", "A static boxes", "A background", "A mask > 0.5", "A mask = 0"]
    rows = []
    for name in names:
        e = entries.get(name)
        if e is None or not e.ok or not isinstance(e.metrics.get("mga_attention"), Mapping):
            continue
        for level, d in e.metrics["mga_attention"].items():
            rows.append([_name(name, e), level, *(_fmt(num(d.get(k)), 3) for k in
                                               ("moving", "static", "background", "mask_on", "mask_off"))])
    return _table(header, rows) if rows else "*no MGA variant evaluated*"


def _optimizer_steps(cfg: Any, run: str) -> str:
    """A run's optimiser steps, from its training curves in git (evaluate's copy of ``results.csv``), or from its
    timing record where the curves are not committed (runs evaluated before evaluate copied them); "–" where neither
    is there. Neither needs the run folder, so a report rebuilds on a clone without models."""
    from pipeline.results import final_optimizer_steps, read_results_csv

    steps = final_optimizer_steps(read_results_csv(contracts.curves_path(cfg.evaluate.metrics_dir, run)))
    if steps is None:
        steps = timing_section(cfg, run, "train", "optimiser steps").get("optimizer_steps")
    return str(int(steps)) if steps else "–"


def table_schedule(cfg: Any, entries: Mapping[str, Entry], names: Sequence[str]) -> str:
    """Seeds, epochs (evaluate's ``epochs_run``) and optimiser steps (:func:`_optimizer_steps`) of the seed-0 run."""
    header = ["variant", "runs (training seeds)", "epochs run", "optimiser steps (seed-0 run)", "batch", "nbs"]
    rows = []
    for name in names:
        e = entries.get(name)
        if e is None or not e.runs:
            continue
        seeds = (e.summary or {}).get("seeds")
        epochs = (e.metrics or {}).get("epochs_run")
        rows.append([_name(name, e), ", ".join(e.runs) + (f" ({', '.join(map(str, seeds))})" if seeds else ""),
                     str(int(epochs)) if epochs is not None else "–", _optimizer_steps(cfg, e.runs[0]),
                     str(cfg.train.batch), str(cfg.train.nbs)])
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
                     f"{p.recall:.1f}", _stat(e, "map50"), f"{p.map50:.1f}", _stat(e, "map50_95"), f"{p.map50_95:.1f}"])
    return _table(header, rows)


MODE_NOTES = {"cascade": "paper: homography cascade", "direct": "t-5 matched directly",
              "refine": "cascade refined by tracking t-5's keypoints"}


def table_asymmetric(entries: Mapping[str, Entry], modes: Sequence[str], features: str = "orb",
                     serving: str | None = None, variant: str = "dual_mga") -> str:
    """The asymmetric training/inference paradigm: ``variant`` scored with the offline SIFT val masks it was trained
    on, and with the online front end's masks of its kind (detector ``features``), one row per long-interval mode;
    ``serving`` (``masks.online.long_mode``) is marked as the mode the stream and latency stages use."""
    header = [f"Val masks of `{variant}`", "mAP50 % (ours)", "mAP50-95 % (ours)", "P % (ours)", "R % (ours)",
              "mask IoU vs offline (ours)", "front end ms/frame (ours)", "paper"]
    e = entries.get(variant)
    p = paper.TABLE1.get(variant, paper.TABLE1["dual_mga"])
    labels = [f"online {features.upper()}, long mode `{mode}`"
              + " (" + "; ".join(x for x in (MODE_NOTES.get(mode, ""), "serving default" if mode == serving else "")
                                 if x) + ")"
              for mode in modes]
    if e is None or not e.ok:
        why = e.why if e is not None else "not run in this profile"
        return _table(header, [["offline SIFT, independent matching", f"*{why}*", "", "", "", "", "",
                                f"{p.map50:.1f} / {p.map50_95:.1f}" if variant in paper.TABLE1 else "beyond the paper"]]
                      + [[lab, f"*{why}*", "", "", "", "", "", "not measured"] for lab in labels])
    m = e.metrics
    rows = [["offline SIFT, independent matching (training masks)", _pct(m, "map50"), _pct(m, "map50_95"),
             _pct(m, "precision"), _pct(m, "recall"), "1 (reference)", "",
             f"{p.map50:.1f} / {p.map50_95:.1f}" if variant in paper.TABLE1 else "beyond the paper"]]
    for mode, lab in zip(modes, labels):
        k = f"map50_online_{mode}"
        if num(m.get(k)) is None:
            rows.append([lab, f"*not measured ({variant} not in evaluate.online_variants)*", "", "", "", "", "",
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
            rows.append(_missing_row(_name(name, e), e.why, len(header)))
            continue
        m = e.metrics
        ok = m.get("crosscheck_ok")
        rows.append([_name(name, e), _pct(m, "map50"), _pct(m, "coco_map50"), _pct(m, "map50_95"),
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
    # the online front end per long-interval mode (pipeline.latency times every mode on the same frames)
    modes = dict.fromkeys(k[len("frontend_orb_"):-len("_ms")] for d in latency for k in d
                          if k.startswith("frontend_orb_") and k.endswith("_ms"))
    for mode in modes:
        cells = []
        for doc in latency:
            ms = _latency_value(doc, f"frontend_orb_{mode}_ms")
            cells.append("–" if not ms else f"{ms:.2f} ({1000.0 / ms:.1f})")
        if any(c != "–" for c in cells):
            rows.append([f"Front end, ORB, long mode `{mode}`", *cells, "", ""])
    return _table(header, rows)


def recipes_line(cfg: Any) -> str:
    """Which training recipe each Table I model got: train.* for all, plus a peer's own overrides."""
    t = cfg.train
    parts = [f"Training recipe: every run uses `train.*` ({t.epochs} epochs, batch {t.batch}, nbs {t.nbs}, optimizer "
             f"{t.optimizer}, lr0 {t.lr0}, warm-up {t.warmup_epochs} epochs)"]
    for name, v in cfg.ablation.variants.items():
        own = dict(v.get("train") or {})
        if own and name in paper.TABLE1:
            parts.append(f"`{name}` ({paper.TABLE1[name].label}) its own recipe: "
                         + ", ".join(f"{k} {val}" for k, val in own.items()))
    return "; ".join(parts) + "."


def state_line(cfg: Any) -> str:
    """How the motion state of the val boxes was decided (from the motion_state file)."""
    try:
        doc = contracts.read_motion_state(cfg.evaluate.motion_state_dir, "val")
    except Exception as exc:  # noqa: BLE001  the table still renders, saying why
        return f"(motion state unavailable: {exc})"
    c = doc["counts"]
    how = ("the generator's truth (which targets move)" if doc["method"] == "truth" else
           f"each track's own displacement over {doc['interval']} frames after removing the camera motion with the "
           f"masks stage's homographies, moving above {doc['threshold_px_per_frame']} px/frame")
    agree = doc.get("estimate_agreement")
    extra = (f" On this data the homography estimate agrees with the truth on {100 * agree:.1f} % of the boxes."
             if agree is not None else "")
    return (f"Val boxes: {c['moving']} moving, {c['static']} static, {c['unknown']} unknown (ignored in both); the "
            f"state comes from {how}.{extra}")


TRACK_ROWS = ("rgb", "dual_mga")
TRACK_LABELS = {"bytetrack": "ByteTrack", "botsort_own_gmc": "BoT-SORT, its own GMC (sparse optical flow)",
                "botsort": "BoT-SORT, our homography H(t, t-1)"}


def table_tracking(cfg: Any) -> str:
    """Tracking (beyond the paper): one row per detector (rgb, dual_mga) and tracker, from the track stage's files
    (``contracts.track_metrics_path`` / ``track_info_path``), each row saying why when it has no numbers."""
    import json

    from pipeline import contracts

    header = ["Detector", "Tracker", "HOTA %", "MOTA %", "IDF1 %", "ID switches", "tracker ms/frame",
              "front end ms/frame (run for the tracker only)", "GT boxes / ids"]
    t = cfg.get("track")
    variants = list(t.variants) if t is not None else []
    trackers = list(t.trackers) if t is not None else []
    rows = []
    for v in dict.fromkeys([*TRACK_ROWS, *variants]):
        for trk in dict.fromkeys([*TRACK_LABELS, *trackers]):
            label = [f"`{v}`", TRACK_LABELS.get(trk, f"`{trk}`")]
            if v not in variants or trk not in trackers:
                rows.append(label + [f"*not run in this profile (`{cfg.profile}`: track.variants / track.trackers)*"]
                            + [""] * (len(header) - 3))
                continue
            mpath = contracts.track_metrics_path(cfg.evaluate.metrics_dir, v, trk)
            ipath = contracts.track_info_path(cfg.evaluate.metrics_dir, v, trk)
            try:
                m, info = json.loads(mpath.read_text()), json.loads(ipath.read_text())
            except (OSError, ValueError):
                rows.append(label + [f"*missing: run `dvc repro track@{v}-{trk}`*"] + [""] * (len(header) - 3))
                continue
            if str(info.get("profile")) != str(cfg.profile):
                rows.append(label + [f"*stale: {ipath} is from profile `{info.get('profile')}`; run `dvc repro "
                                     f"track@{v}-{trk}`*"] + [""] * (len(header) - 3))
                continue
            ms = timing_section(cfg, f"track_{v}_{trk}", "track", "tracking ms")
            fe = num(ms.get("frontend_ms")) if num(m.get("frontend_for_tracker")) else None
            rows.append(label + [_pct(m, "hota"), _pct(m, "mota"), _pct(m, "idf1"), str(m.get("id_switches", "–")),
                                 _fmt(num(ms.get("tracker_ms")), 2), _fmt(fe, 2) if fe is not None else "–",
                                 f"{m.get('gt_dets', '–')} / {m.get('gt_ids', '–')}"])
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
        "Where a variant was trained with several seeds (`ablation.runs`), its mAP is the mean ± the sample standard "
        "deviation over the seeds (n = seeds), and its difference to the baseline is the mean of the differences "
        f"paired by seed with Student's t 95 % interval (`{contracts.summary_path(cfg.evaluate.summary_dir)}`). "
        "A difference is **shown** "
        "only when its interval excludes 0. Other columns are those of the seed-0 run.",
        "",
        "## Training schedule of this run",
        "", table_schedule(cfg, entries, configured), "",
        "## What these seeds can show (power)",
        "", header_line(ctx), "",
        "Per comparison with rgb: the SD of the differences paired by seed, the 95 % half-width at the seeds at hand "
        "(a mean difference smaller than this cannot be shown), and the seeds that a half-width of 2 and of 4 points "
        "would need if the SD stayed the same (t interval). The paper claims +4.1 mAP50 for its full model.",
        "", table_power(entries, configured), "",
        *(["## Beside the reference profile (same runs, other schedule)",
           "", header_line(ctx), "",
           f"The same variants and seeds in `{cfg.evaluate.reference_metrics_dir}` "
           "(`evaluate.reference_metrics_dir`): the means over the seeds listed, and the differences to rgb paired by "
           "seed with Student's t 95 % interval, here and there.",
           "", table_reference(cfg, entries, configured), ""] if cfg.evaluate.get("reference_metrics_dir") else []),
        "## Table I: comparison with representative detectors",
        "", header_line(ctx), "",
        "GFLOPs are counted at 640 x 640 with the real input channels and the MGA path "
        "(`pipeline.yolo.complexity`); FPS (ours) is the detector alone from the latency stage, on the backend "
        "and hardware named; the last column is the PyTorch inference time per image inside validation.",
        "", table1(entries, latency), "", recipes_line(cfg), "",
        "## Table II: ablation of the components",
        "", header_line(ctx), "", table2(entries), "",
        "## Table III: channel-aware padding",
        "", header_line(ctx), "",
        "P and R at the confidence that maximises the class-mean F1 (ultralytics' `box.mp`/`box.mr`).",
        "", table3(entries), "",
        "## Moving against static targets (beyond the paper)",
        "", header_line(ctx), "",
        "The paper's mechanism is that motion helps the small and dynamic targets: here the same predictions are scored "
        "against the moving and the static ground truth separately (COCO AP50; a detection that matches a box of the "
        f"other state is neither a true nor a false positive). {state_line(cfg)}",
        "", table_motion_state(entries, configured), "",
        "## Found apart from classified: class-agnostic AP (beyond the paper)",
        "", header_line(ctx), "",
        "The same predictions with every class merged into one (COCO AP50 and the recall at "
        "`evaluate.split_recall_conf`, by motion state as above): whether a motion cue helps find targets, whatever "
        "class the detector gives them. Rows marked *control* are not deployable models: the oracle's mask is the "
        "ground truth's moving boxes, a ceiling of what a motion cue buys at this budget.",
        "", table_agnostic(entries, configured), "",
        "## Mask quality per kind (beyond the paper)",
        "", header_line(ctx, "none: the paper shows masks, it does not measure them"), "",
        "The mask MGA reads (4th channel of the packed PNG, set where >= 128) against the ground truth, from stage "
        "`mask_quality` (`reports/metrics/mask_quality.json`): moving boxes with at least the covered share of their "
        "pixels set, overall and by their own speed (camera motion removed, px/frame at frame resolution), static "
        "boxes covered the same way, pixels set outside every box, pixels set in the ghost regions (where a moving "
        "target was at t-k, mapped into frame t by the masks' homography, and no target is now), and the frames "
        "whose long reference is missing (no t-k in the sequence or a failed pair: empty long and dual masks). "
        f"{state_line(cfg)}",
        "", table_mask_quality(cfg), "",
        "## Inside MGA (beyond the paper)",
        "", header_line(ctx), "",
        "Mean attention A of each MGA layer on the val images: inside moving and static ground-truth boxes, on the "
        "background, and where the mask MGA reads (resized bilinearly to the level) is > 0.5 or 0. The paper describes "
        "A ~ 0 in static regions and A > 0 on motion; PyTorch's default initialisation starts at A ~ 0.5 everywhere.",
        "", table_attention(entries, configured), "",
        "## Asymmetric training/inference paradigm (beyond the paper)",
        "", header_line(ctx), "",
        "The model is trained with offline SIFT masks; on the drone it sees masks from the online front end (the "
        "paper: ORB and the homography cascade). The paper claims the model tolerates the cascade's drift but does "
        "not measure it; here the same val frames are scored with the offline masks and with the online masks of "
        "each long-interval mode (`evaluate.online_modes`; how H(t, t-5) is obtained online: "
        "`docs/online-frontend.md`).",
        "", table_asymmetric(entries, [str(x) for x in cfg.evaluate.online_modes], str(cfg.masks.online.features),
                             str(cfg.masks.online.long_mode)), "",
        # every other online variant (a mask kind beyond the paper's: the online front end computes every kind)
        *[x for v in cfg.evaluate.online_variants if str(v) != "dual_mga"
          for x in (table_asymmetric(entries, [str(m) for m in cfg.evaluate.online_modes],
                                     str(cfg.masks.online.features), str(cfg.masks.online.long_mode), str(v)), "")],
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
                  "(files: `<export.latency_dir>/{metrics,info}/<variant>-<backend>.json`; a 3-channel variant's end to end has "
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
                         [[p.label, "*latency stage has not run (no `reports/latency/metrics/*.json`)*", f"{p.ms:.2f}",
                           _fmt(p.fps)] for p in paper.LATENCY]), ""]
    parts += ["## Tracking (beyond the paper)", "", header_line(ctx, "none: the paper leaves tracking to future work"),
              "",
              "ultralytics' ByteTrack and BoT-SORT (their yaml defaults) on each detector's val detections (conf >= "
              "`track.conf`), with the online front end replayed frame by frame as in the stream. BoT-SORT's camera-"
              "motion compensation is either its own (a second motion estimate: sparse optical flow) or our front "
              "end's H(t, t-1), applied as the local affine of H at each track. Scored by TrackEval (HOTA; CLEAR "
              "MOTA and ID switches, Identity IDF1 at IoU 0.5) with the VisDrone-MOT toolkit's rules: category 0 and "
              "11 boxes are ignored regions, the five MOT classes (`track.classes`). Tracker ms is the update call "
              "alone, on the evaluation machine; for `rgb` with our homography the front end runs only for the "
              "tracker, and its cost is the column after.",
              "", table_tracking(cfg), ""]
    parts += ["## Figures", "",
              "- `figures/pr_curves.png`: PR curves at IoU 0.5 of rgb, dual_mga_uniform_pad and dual_mga (Fig. 5)",
              "- `figures/mask_visualisation.png`: one val frame, short / long / refined masks (Fig. 3)",
              "- `figures/qualitative.png`: rgb vs dual_mga on three val frames (Fig. 4; yellow = only ours, "
              "green = only baseline, white = both)",
              "- `figures/training_curves.png`: training loss and val mAP per epoch of every run, with its optimiser steps",
              "- `figures/attention.png`: MGA's mean attention inside moving / static boxes and on the background", ""]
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


def _add_args(parser: Any) -> None:
    parser.add_argument("--out-dir", dest="out_dir", default=str(REPORTS_DIR),
                        help="folder of tables.md (default: %(default)s; the budget runs write reports/budget)")


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point."""
    return run_stage("pipeline.report", __doc__.split("\n", 1)[0], run, argv, extra=_add_args)


if __name__ == "__main__":
    raise SystemExit(main())
