"""The loader benchmark: its frames in every format decode to the same pixels; a tiny run fills every row."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from pipeline.bench import loader as bench


def test_formats_hold_the_same_pixels_and_valid_labels(tmp_path):
    folders = bench.write_sets(tmp_path, 3)
    for stem in ("b_0000000", "b_0000002"):
        png = cv2.imread(str(folders["png3"] / f"{stem}.png"), cv2.IMREAD_UNCHANGED)
        assert png.shape[2] == 4 and png[..., 3].max() == 255  # the mask channel is there
        for name, ext in (("png1", "png"), ("png0", "png"), ("tiff", "tif")):
            other = cv2.imread(str(folders[name] / f"{stem}.{ext}"), cv2.IMREAD_UNCHANGED)
            np.testing.assert_array_equal(other, png)  # lossless formats: bit-identical
        jpg = cv2.imread(str(folders["jpeg"] / f"{stem}.jpg"))
        assert np.abs(jpg.astype(int) - png[..., :3]).mean() < 3  # the same frame, JPEG quality 95
        rows = (folders["png3"].parent.parent / "labels" / "train" / f"{stem}.txt").read_text().split()
        classes = {int(v) for v in rows[::5]}
        assert rows and classes <= set(range(10))  # VisDrone classes 0..9 only; category 11 is not a label


@pytest.mark.slow
def test_tiny_run_measures_every_row(tmp_path):
    doc = bench.bench_loader(tmp_path, n_images=16, batches=4, rounds=1)
    assert set(doc["rows"]) == set(bench.ROWS)
    assert all(r["images_per_s"] > 0 for r in doc["rows"].values())
    assert doc["rows"]["jpeg_rgb_stock"]["ratio"] == 1.0
    assert doc["goal_met"] == (doc["ratio_4ch_vs_stock"] >= bench.GOAL)
    assert json.loads((tmp_path / "loader.json").read_text())["rows"] == doc["rows"]
    assert "**met**" in (tmp_path / "loader.md").read_text() or "**not met**" in (tmp_path / "loader.md").read_text()
