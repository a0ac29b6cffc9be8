"""Reading what the evaluation stages wrote, for the report, figures and summarize stages.

Only the *configured* runs are read (never a glob: stale files of removed variants must not be reported). A run
without numbers carries the reason instead: "not run in this profile", "missing: run ..." or "stale" (its files were
written by another profile).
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

from pipeline import contracts

log = logging.getLogger("pipeline.results")


@dataclass
class Entry:
    """One configured (or paper-only) variant: the metrics of its first run (seed 0 where there is one) merged with
    its info, its summary over seeds, or why there are none."""

    name: str
    metrics: dict[str, Any] | None
    why: str = ""  # reason shown instead of numbers when metrics is None
    summary: dict[str, Any] | None = None  # summarize's record of the variant (mean/std over seeds, paired deltas)
    runs: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return self.metrics is not None


def load_summary(cfg: Any) -> dict[str, Any]:
    """summarize's ``summary.json`` (empty when the stage has not run)."""
    f = contracts.summary_path(cfg.evaluate.summary_dir)
    if not f.is_file():
        return {}
    try:
        return json.loads(f.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        log.warning("%s: unreadable (%s); the tables show the seed-0 runs only", f, exc)
        return {}


def run_files(mdir: str | Path, run: str) -> tuple[dict[str, Any] | None, str]:
    """(the run's metrics merged with its info, "") from the metrics folder ``mdir``, or (None, why)."""
    docs = []
    for f in (contracts.metrics_path(mdir, run), contracts.info_path(mdir, run)):
        if not f.is_file():
            return None, f"missing: run `dvc repro evaluate@{run}`"
        try:
            docs.append(json.loads(f.read_text()))
        except (OSError, json.JSONDecodeError) as exc:
            return None, f"unreadable {f} ({exc}): run `dvc repro evaluate@{run}`"
    return {**docs[1], **docs[0]}, ""


def load_run(cfg: Any, run: str) -> tuple[dict[str, Any] | None, str]:
    """(metrics merged with info and online scores, "") of one run, or (None, why)."""
    mdir = cfg.evaluate.metrics_dir
    m, why = run_files(mdir, run)
    if m is None:
        return None, why
    m.update(timing_section(cfg, run, "evaluate", "run's timings"))  # hardware, speed_ms (machine-dependent)
    for mode in cfg.evaluate.online_modes:  # online-mask scores, as `<key>_online_<mode>`
        online = contracts.online_metrics_path(mdir, run, str(mode))
        if online.is_file():
            try:
                m.update({f"{k}_online_{mode}": v for k, v in json.loads(online.read_text()).items()})
            except (OSError, json.JSONDecodeError) as exc:
                log.warning("%s: unreadable (%s); the online-mask row is left out", online, exc)
                continue
            ms = num(timing_section(cfg, f"online_masks_{mode}", "online_masks", "front end's ms").get("frontend_ms"))
            if ms is not None:
                m[f"frontend_ms_online_{mode}"] = ms
    if str(m.get("profile")) != str(cfg.profile):
        return None, (f"stale: {contracts.info_path(mdir, run)} is from profile `{m.get('profile')}`, not "
                      f"`{cfg.profile}`; run `dvc repro evaluate@{run}`")
    return m, ""


def timing_section(cfg: Any, name: str, section: str, what: str = "timings") -> dict[str, Any]:
    """Section ``section`` of the timing record ``<train.timing_dir>/<name>.json``: this machine's seconds, for
    display only (not a DVC output). Empty when the record is missing; a warning naming ``what`` is left out when it
    is unreadable, since a timing is informative only."""
    f = contracts.timing_path(cfg.train.timing_dir, name)
    if not f.is_file():
        return {}
    try:
        return dict(json.loads(f.read_text()).get(section) or {})
    except (OSError, ValueError, AttributeError, TypeError) as exc:
        log.warning("%s: unreadable (%s); the %s are left out", f, exc, what)
        return {}


def load_entries(cfg: Any, names: Sequence[str]) -> dict[str, Entry]:
    """The entries of variants ``names`` (configured or not), each with the reason when it cannot be shown."""
    from pipeline.config import runs_of

    configured = set(cfg.ablation.variants)
    summary = load_summary(cfg)
    out: dict[str, Entry] = {}
    for name in names:
        if name not in configured:
            out[name] = Entry(name, None, f"not run in this profile (`{cfg.profile}` has no variant `{name}`; "
                                          "the paper profile runs it)")
            continue
        runs = sorted(runs_of(cfg, name), key=lambda r: r.seed)
        if not runs:
            out[name] = Entry(name, None, f"not run in this profile (no run of `{name}` in ablation.runs)")
            continue
        m, why = load_run(cfg, runs[0].name)
        out[name] = Entry(name, m, why, summary.get(name), tuple(r.name for r in runs))
    return out


@dataclass
class Reference:
    """One variant and endpoint in the reference profile (``evaluate.reference_metrics_dir``), on the seeds this
    profile pairs to rgb: its mean, its paired difference to rgb (summarize's record), or why there are none."""

    mean: float | None
    delta: dict[str, Any] | None
    why: str = ""


def reference_context(cfg: Any) -> dict[str, Any]:
    """Profile, epochs and the rest of the reference profile's seed-0 rgb run (empty when it cannot be read)."""
    ref = cfg.evaluate.get("reference_metrics_dir")
    if not ref:
        return {}
    m, why = run_files(ref, "rgb")
    if m is None:
        log.warning("reference `%s`: %s; the reference profile is left unnamed", ref, why)
    return m or {}


def reference_differences(cfg: Any, name: str, keys: Sequence[str], baseline: str = "rgb") -> dict[str, Reference]:
    """Each of ``keys`` of variant ``name`` in the reference profile's metrics, read under this profile's run names
    (the reference must use the same names for the same variant and seed: the budget and the demo do), over the
    seeds where this profile has both ``name`` and ``baseline``; the differences are paired by seed with
    summarize's t interval. Every run file is read once."""
    from pipeline.config import runs_of
    from pipeline.stats import paired_difference

    ref = cfg.evaluate.get("reference_metrics_dir")
    none = lambda why: {k: Reference(None, None, why) for k in keys}  # noqa: E731
    if not ref:
        return none("no reference profile (evaluate.reference_metrics_dir is null)")
    base = {r.seed: r.name for r in runs_of(cfg, baseline)}
    runs = [r for r in sorted(runs_of(cfg, name), key=lambda r: r.seed) if r.seed in base]
    if not runs:
        return none(f"no run of `{name}` paired to `{baseline}` in this profile")
    docs: dict[str, dict[str, Any]] = {}
    for run_name, variant in [(r.name, name) for r in runs] + [(base[r.seed], baseline) for r in runs]:
        m, why = run_files(ref, run_name)
        if m is None:
            return none(f"in the reference `{ref}`: {why}")
        if str(m.get("variant")) != variant:
            return none(f"{contracts.info_path(ref, run_name)} is of variant `{m.get('variant')}`, not `{variant}`")
        docs[run_name] = m
    out: dict[str, Reference] = {}
    for key in keys:
        vals = [num(docs[r.name].get(key)) for r in runs]
        base_vals = [num(docs[base[r.seed]].get(key)) for r in runs]
        if any(v is None for v in vals + base_vals):
            out[key] = Reference(None, None, f"a run in `{ref}` has no `{key}`")
        elif name == baseline:
            out[key] = Reference(float(np.mean(vals)), None)
        else:
            out[key] = Reference(float(np.mean(vals)), paired_difference([a - b for a, b in zip(vals, base_vals)]))
    return out


def num(v: Any) -> float | None:
    if isinstance(v, Mapping):
        for k in ("mean_ms", "mean", "median", "value", "ms"):  # the paper reports averages
            if k in v:
                return num(v[k])
        return None
    if isinstance(v, bool) or v is None:
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def load_latency(latency_dir: str | Path) -> list[dict[str, Any]]:
    """Every latency record (``metrics/`` joined with ``info/``, see :func:`pipeline.contracts.join_latency`) of the
    latency stage; empty when it has not run; sorted by file name."""
    d = Path(latency_dir) / "metrics"
    out = []
    for f in sorted(d.glob("*.json")) if d.is_dir() else []:
        try:
            numbers = json.loads(f.read_text())
            info_file = Path(latency_dir) / "info" / f.name
            info = json.loads(info_file.read_text()) if info_file.is_file() else {}
        except (OSError, json.JSONDecodeError) as exc:
            log.warning("%s: unreadable latency file (%s); skipped", f, exc)
            continue
        if isinstance(numbers, dict) and isinstance(info, dict):
            doc = contracts.join_latency(numbers, info)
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



def final_optimizer_steps(cols: Mapping[str, np.ndarray]) -> int | None:
    """The optimiser steps a run made: the last value of its ``results.csv``'s cumulative ``optimizer_steps`` column
    (:func:`read_results_csv`'s columns); None without that column."""
    steps = cols.get("optimizer_steps")
    return int(steps[-1]) if steps is not None and len(steps) else None


def run_context(cfg: Any, entries: Mapping[str, Entry]) -> dict[str, str]:
    """Dataset, profile, epochs, image size and hardware of this run (hardware as recorded by evaluate)."""
    hw = sorted({str(e.metrics.get("hardware")) for e in entries.values() if e.ok and e.metrics.get("hardware")})
    if not hw:
        from pipeline.env import hardware_string

        hw = [hardware_string(str(cfg.train.device)) + " (this machine; nothing evaluated yet)"]
    return {
        "dataset": f"{cfg.data.source} ({cfg.data.raw_dir})",
        "profile": str(cfg.profile),
        "epochs": str(cfg.train.epochs),
        "imgsz": str(cfg.train.imgsz),
        "hardware": "; ".join(hw),
        "device": str(cfg.train.device),
        "checkpoint": CHECKPOINT_TEXT.get(str(cfg.evaluate.weights), str(cfg.evaluate.weights)),
    }


CHECKPOINT_TEXT = {
    "last": "`last.pt` (the final epoch: no checkpoint selected on the images it is scored on)",
    "best": "`best.pt` (the epoch of the highest val fitness, scored on that same val split: the paper's protocol)",
}
"""How the tables name the scored checkpoint (``evaluate.weights``)."""


def subtitle(ctx: Mapping[str, str]) -> str:
    """The line under every figure's title: which data, profile, schedule."""
    return f"{ctx['dataset']}, profile {ctx['profile']}, epochs {ctx['epochs']}, imgsz {ctx['imgsz']}"
