"""Atomic writes: an image that cannot be encoded is one output error naming the file, and nothing is written."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.io import OutputError, atomic_imwrite


@pytest.mark.parametrize("name, image", [("x.xyz", np.zeros((4, 4, 3), np.uint8)),     # no encoder for the extension
                                         ("x.png", np.zeros((4, 4, 7), np.uint8))])    # 7 channels: PNG cannot
def test_an_image_that_cannot_be_encoded_is_one_output_error(tmp_path, name, image):
    path = tmp_path / name
    with pytest.raises(OutputError) as e:
        atomic_imwrite(path, image)
    msg = str(e.value)
    assert msg.startswith(str(path)) and "\n" not in msg and "use .png or .jpg" in msg
    assert not path.exists() and not list(tmp_path.iterdir())  # no half-written output, no temporary left


def test_a_good_image_round_trips(tmp_path):
    import cv2

    img = np.arange(48, dtype=np.uint8).reshape(4, 4, 3)
    atomic_imwrite(tmp_path / "ok.png", img)
    assert np.array_equal(cv2.imread(str(tmp_path / "ok.png")), img)
