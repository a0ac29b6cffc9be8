"""Summaries of per-frame timings (latency stage, stream, benchmarks): one definition of median / p95 / mean."""
from __future__ import annotations

from typing import Sequence

import numpy as np


def stats(values: Sequence[float]) -> dict[str, float | None]:
    """median, p95 and mean of ``values`` in ms (None when empty), rounded to 0.001."""
    if not len(values):
        return {"median": None, "p95": None, "mean": None}
    a = np.asarray(values, np.float64)
    return {"median": round(float(np.median(a)), 3), "p95": round(float(np.percentile(a, 95)), 3),
            "mean": round(float(a.mean()), 3)}
