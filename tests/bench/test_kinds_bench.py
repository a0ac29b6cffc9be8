"""pipeline/bench/kinds.py: every mask kind against ground truth, the candidates registered for the run only."""
from __future__ import annotations

import numpy as np

from pipeline.bench import kinds as B
from pipeline.motion import kinds as K


def test_candidates_are_registered_for_the_run_only():
    before = dict(K.REGISTRY)
    with B.candidates_registered() as names:
        assert set(names) == set(B.CANDIDATES) and all(n in K.REGISTRY for n in names)
        K.KindsParams(K.KINDS + names)  # the front ends accept them for the run
    assert K.REGISTRY == before


def test_score_cover30_and_false_background():
    s = B.Score()
    mask = np.zeros((50, 50), np.uint8)
    mask[10:20, 10:13] = 255        # 30 % of the first box
    mask[30:40, 30:32] = 255        # 20 % of the second
    mask[2, 45] = 255               # one static pixel set (outside both boxes grown by BOX_MARGIN)
    static = B._static((50, 50), [(10, 10, 20, 20), (30, 30, 40, 40)])
    s.add(mask, [(10, 10, 20, 20), (30, 30, 40, 40)], static)
    out = s.summary()
    assert out["boxes"] == 2 and out["cover30"] == 0.5
    assert out["false_background"] == 1 / np.count_nonzero(static)


def test_judge_says_met_and_not_met():
    def src(cover, fb):
        return {"all": {"cover30": cover, "false_background": fb}, "steady": {"cover30": cover, "false_background": fb}}

    doc = {"synthetic": {"dual": src(0.1, 1e-6), "good": src(0.25, 1.5e-6), "noisy": src(0.4, 3e-6)},
           "real_texture": {"dual": src(0.2, 1e-7), "good": src(0.31, 1e-7), "noisy": src(0.5, 1e-7)}}
    v = B.judge(doc, ("dual", "good", "noisy"))
    assert v["good"]["all_met"] and v["good"]["synthetic"]["cover_ratio"] == 2.5
    assert not v["noisy"]["all_met"] and v["noisy"]["synthetic"]["met"] is False and v["noisy"]["real_texture"]["met"]
    md = "\n".join(B.markdown({**doc, "verdict": v, "kinds": {n: n for n in v}, "registered": ["dual", "good"]}))
    assert "| `good` |" in md and "**met**" in md and "not met (synthetic)" in md and "`noisy` (candidate)" in md


def test_synthetic_source_runs_every_kind(smoke_cfg):
    with B.candidates_registered({"cand_close11": B.CANDIDATES["cand_close11"]}) as cands:
        names = K.KINDS + cands
        doc = B.run_synthetic(smoke_cfg, names, max_sequences=1)
    for n in names:
        a = doc[n]["all"]
        assert a["boxes"] > 0 and 0 <= a["cover30"] <= 1 and 0 <= a["false_background"] <= 1
    assert doc["dual"]["warmup"]["cover30"] == 0  # Algorithm 1: no fused mask before t-5
    assert doc["dual_hull"]["all"]["cover30"] >= doc["dual"]["all"]["cover30"]
