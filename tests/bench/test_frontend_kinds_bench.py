"""pipeline/bench/frontend_kinds.py: every kind against each kind alone, timed in one run, the masks identical."""
from __future__ import annotations

from conftest import composed
from fixtures.texture import texture_sequence
from pipeline.bench import frontend_kinds as B


def test_every_set_of_kinds_timed_and_identical(tmp_path):
    cfg = composed()
    frames = texture_sequence(120, 160, n=8, seed=3, targets=2).frames
    src = B.bench_source(cfg, frames, "tiny", ["cascade"], reps=1)
    rows = src["modes"]["cascade"]
    assert list(rows) == ["every", *cfg.masks.kinds, "none"]
    assert rows["every"]["kinds"] == list(cfg.masks.kinds) and rows["dual"]["kinds"] == ["dual"]
    assert rows["none"]["kinds"] == [] and rows["every"]["steady_ratio"] == 1.0
    assert all(r["masks_identical"] and r["steady_ms"] > 0 and r["warmup_ms"] > 0 for r in rows.values())
    md = "\n".join(B.markdown({"masks_kinds": list(cfg.masks.kinds), "warmup": "longest", "reps": 1,
                               "sources": {"tiny": src}}))
    assert "| dual |" in md and "**no**" not in md
