"""Stage `summarize`: every variant over its seeds, and each variant's difference to the baseline with an interval.

    python -m pipeline.summarize [key=value ...]

Reads the metrics file of every configured run (``ablation.runs``; never a glob) and writes
``<evaluate.summary_dir>/summary.json`` (the metrics folder unless a profile puts it apart) (read by the report; not a DVC metric)::

    {"<variant>": {"seeds": [0, 1, 2],
                   "map50": {"mean", "std", "values"}, "map50_95": {...}, "map50_moving": {...}, "map50_static": {...},
                   "map50_agnostic": {...}, "map50_agnostic_moving": {...}, ..., "recall_agnostic_static": {...},
                   "delta_map50_vs_rgb": {"mean", "ci95": [lo, hi], "values", "n", "shown",   # not for rgb
                                          "sd", "half_width", "seeds_for_half_width": {"0.02": n, "0.04": n}},
                   "delta_map50_95_vs_rgb": {...}, "delta_<every key above>_vs_rgb": {...}}}

The differences are paired by seed (the run of the variant and the baseline's run with the same training seed see
the same data and the same seeded augmentations); ``ci95`` is Student's t interval of the mean paired difference
(n - 1 degrees of freedom; with 3 seeds t = 4.30, so an interval is wide unless the seeds agree). ``shown`` is 1 when
the interval excludes 0 and 0 otherwise (also 0 with a single seed: no interval). ``std`` is the sample standard
deviation over seeds (null with one seed).

Power, with each difference: ``sd`` is the sample SD of the paired differences, ``half_width`` the 95 % half-width
at the seeds at hand (the smallest mean difference these seeds can show), and ``seeds_for_half_width`` the seeds a
half-width of 2 and of 4 points (0.02, 0.04) would need if the SD stayed what it is (the least n with
t(n - 1) * sd / sqrt(n) <= h; null with one seed, capped at :data:`pipeline.stats.MAX_SEEDS`: "more than that").

A metric that evaluate legitimately wrote as null in some run (a split without boxes has no AP: ``map50_static``
when val holds no static box) is null here, and so is its difference to the baseline wherever either side is null;
the report then shows no number. A metrics file that lacks a key (written before the key existed) is an error that
names the run's file and the stage to rerun.

It also writes ``<evaluate.summary_dir>/map50.json``, ``{"<variant>": mean mAP50}``: the project's one DVC
metric, one column per variant, so that ``dvc exp show`` and ``dvc metrics show`` stay readable in a terminal (every
other number is in summary.json, the per-run files and ``reports/tables.md``).
"""
from __future__ import annotations

import logging
from typing import Any, Sequence

from omegaconf import DictConfig

from pipeline import contracts
from pipeline.config import DataError, run_stage, runs_of
from pipeline.io import atomic_write_json
from pipeline.stats import paired_difference, spread

log = logging.getLogger("pipeline.summarize")

BASELINE = "rgb"
# class-agnostic (every class merged into one): "found" apart from "classified", all / moving / static
KEYS = ("map50", "map50_95", "map50_moving", "map50_static", *contracts.AGNOSTIC_KEYS)


def headline(summary: dict[str, Any]) -> dict[str, Any]:
    """The DVC metric, ``map50.json``: each variant's mean val mAP50 over its seeds (``summary.json``'s
    ``map50.mean``), keyed by variant alone so that ``dvc metrics show`` stays narrow (the file name says what)."""
    return {name: doc["map50"]["mean"] if doc["map50"] else None for name, doc in summary.items()}


def run(cfg: DictConfig) -> dict[str, Any]:
    """Write ``summary.json`` (see the module docstring); returns it."""
    mdir = cfg.evaluate.metrics_dir
    per: dict[str, dict[int, dict[str, Any]]] = {}
    for name in cfg.ablation.variants:
        for spec in runs_of(cfg, str(name)):
            path = contracts.metrics_path(mdir, spec.name)
            m = contracts.read_json(path, f"run `dvc repro evaluate@{spec.name}`")
            missing = [k for k in KEYS if k not in m]
            if missing:
                raise DataError(f"{path}: no {', '.join(map(repr, missing))} (evaluated before they existed); rerun "
                                f"`dvc repro -f evaluate@{spec.name}`")
            per.setdefault(str(name), {})[spec.seed] = m
    summary: dict[str, Any] = {}
    base = per.get(BASELINE, {})
    for name, by_seed in per.items():
        seeds = sorted(by_seed)
        doc: dict[str, Any] = {"seeds": seeds}
        for k in KEYS:
            vals = [by_seed[s][k] for s in seeds]
            doc[k] = None if any(v is None for v in vals) else spread(vals)
        if name != BASELINE and base:
            common = [s for s in seeds if s in base]
            for k in KEYS:
                if common:
                    pairs = [(by_seed[s][k], base[s][k]) for s in common]
                    doc[f"delta_{k}_vs_{BASELINE}"] = None if any(a is None or b is None for a, b in pairs) else \
                        paired_difference([a - b for a, b in pairs])
        summary[name] = doc
    atomic_write_json(contracts.summary_path(cfg.evaluate.summary_dir), summary)
    atomic_write_json(contracts.headline_path(cfg.evaluate.summary_dir), headline(summary))
    for name, doc in summary.items():
        d = doc.get(f"delta_map50_vs_{BASELINE}")
        log.info("%s (seeds %s): mAP50 %s +- %s%s", name, doc["seeds"], (doc["map50"] or {}).get("mean"),
                 (doc["map50"] or {}).get("std"),
                 f"; vs {BASELINE} {d['mean']:+.4f} CI95 {d['ci95']} ({'shown' if d['shown'] else 'not shown'})"
                 if d else "")
    return summary


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pipeline.summarize [key=value ...]``."""
    return run_stage("pipeline.summarize", __doc__.split("\n\n")[0], run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
