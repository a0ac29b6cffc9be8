"""Atomic file writing: every output is written to a temporary file beside it and moved into place with
``os.replace``, so a killed stage never leaves a half-written file that a later run would trust."""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (parents are created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | Path, obj: Any) -> None:
    """Write ``obj`` as indented JSON to ``path`` atomically."""
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def atomic_imwrite(path: str | Path, image: np.ndarray, params: list[int] | None = None) -> None:
    """Encode ``image`` with OpenCV by the file's extension (.png lossless, .jpg) and write it atomically."""
    import cv2  # local: keeps `pipeline.io` importable without OpenCV for text-only users

    path = Path(path)
    ok, buf = cv2.imencode(path.suffix, image, params or [])
    if not ok:
        raise OSError(f"{path}: OpenCV could not encode a {image.shape} {image.dtype} image as {path.suffix}")
    atomic_write_bytes(path, buf.tobytes())


def clean_stale_tmp(root: str | Path) -> int:
    """Remove temporary files left by a killed run under ``root``; returns how many were removed."""
    n = 0
    for p in Path(root).rglob(".*.tmp"):
        p.unlink(missing_ok=True)
        n += 1
    return n
