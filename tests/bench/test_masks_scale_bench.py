"""The masks-at-scale benchmark: the projection arithmetic and a tiny run of the real stage."""
from __future__ import annotations

import pytest

from pipeline.bench import scale


@pytest.mark.slow
def test_tiny_run_projects_from_measured_costs(smoke_cfg, tmp_path):
    doc = scale.bench_masks_scale(smoke_cfg, tmp_path, sequences=2, frames=3)
    assert doc["frames"] == 6 and doc["bit_identical"] is True
    assert doc["workload_long_enough"] is (doc["seconds_1_job"] >= scale.MIN_SECONDS)
    per_frame, eff = doc["seconds_1_job"] / 6, doc["parallel_speedup_2_jobs"] / 2
    for row in doc["projection"]:  # hours = frames x s/frame / (cores x efficiency)
        want = scale.VISDRONE_VID_FRAMES * per_frame / (row["cores"] * eff) / 3600
        assert row["hours"] == pytest.approx(want, rel=0.02, abs=0.01)
    assert [r["cores"] for r in doc["projection"]] == [2, 16, 64]
    assert "Projected hours" in (tmp_path / "masks.md").read_text()
