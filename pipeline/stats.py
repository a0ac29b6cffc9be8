"""Paired statistics over seeds: mean and sample SD, the mean paired difference with Student's t interval, and the
seeds a half-width would need (used by summarize and by the report's reference table)."""
from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np


def spread(values: Sequence[float]) -> dict[str, Any]:
    """``{"mean", "std", "values"}`` (std: sample standard deviation, None for a single value)."""
    a = np.asarray(values, np.float64)
    return {"mean": round(float(a.mean()), 6), "std": round(float(a.std(ddof=1)), 6) if a.size > 1 else None,
            "values": [round(float(v), 6) for v in a]}


MAX_SEEDS = 1000  # seeds_for_half_width stops counting here
HALF_WIDTHS = (0.02, 0.04)  # the half-widths of the power numbers: 2 and 4 mAP points


def seeds_needed(sd: float, half_width: float, level: float = 0.95) -> int:
    """The least n >= 2 with t(n - 1) * sd / sqrt(n) <= ``half_width`` (:data:`MAX_SEEDS` when none up to it)."""
    from scipy import stats

    if sd <= 0:
        return 2
    for n in range(2, MAX_SEEDS):
        if float(stats.t.ppf(0.5 + level / 2, n - 1)) * sd / math.sqrt(n) <= half_width:
            return n
    return MAX_SEEDS


def paired_difference(deltas: Sequence[float], level: float = 0.95) -> dict[str, Any]:
    """Mean of paired differences with Student's t interval; ``shown`` = the interval excludes 0."""
    from scipy import stats

    d = np.asarray(deltas, np.float64)
    out: dict[str, Any] = {"mean": round(float(d.mean()), 6), "ci95": None, "values": [round(float(v), 6) for v in d],
                           "n": int(d.size), "shown": 0}
    if d.size > 1:
        half = float(stats.t.ppf(0.5 + level / 2, d.size - 1)) * float(d.std(ddof=1)) / math.sqrt(d.size)
        lo, hi = float(d.mean()) - half, float(d.mean()) + half
        out["ci95"] = [round(lo, 6), round(hi, 6)]
        out["shown"] = int(lo > 0 or hi < 0)
        sd = float(d.std(ddof=1))
        out.update(sd=round(sd, 6), half_width=round(half, 6),
                   seeds_for_half_width={f"{h:g}": seeds_needed(sd, h, level) for h in HALF_WIDTHS})
    else:
        out.update(sd=None, half_width=None, seeds_for_half_width=None)
    return out
