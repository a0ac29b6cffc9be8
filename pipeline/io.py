"""Atomic file writing: every output is written to a temporary file beside it and moved into place with
``os.replace``, so a killed stage never leaves a half-written file that a later run would trust.

A write that the file system refuses (no permission, a full disk, a file where a folder should be) raises
:class:`OutputError`, one line naming the path and what to do; the stages turn it into exit 2.
"""
from __future__ import annotations

import errno
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np


class OutputError(OSError):
    """An output that cannot be written; the message names the path, the cause and what to do."""


def output_error(path: str | Path, exc: OSError) -> OutputError:
    """``exc`` (raised while writing ``path``) as one :class:`OutputError` line naming the path and the remedy."""
    if isinstance(exc, OutputError):
        return exc
    path = Path(path)
    name = getattr(exc, "filename", None)
    where = Path(name) if name and not str(name).endswith(".tmp") else path  # never our temporary's name
    code = exc.errno
    if code in (errno.ENOSPC, getattr(errno, "EDQUOT", -1)):
        msg = f"{where}: no space left on the device; free some space (or choose another output folder) and rerun"
    elif code in (errno.EACCES, errno.EPERM):
        msg = f"{where}: permission denied; make it writable or choose another output folder"
    elif code == errno.EROFS:
        msg = f"{where}: read-only file system; choose another output folder"
    elif code in (errno.ENOTDIR, errno.EEXIST) or isinstance(exc, (NotADirectoryError, FileExistsError)):
        blocker = next((p for p in (path, *path.parents) if p.exists() and not p.is_dir()), where)
        msg = (f"{blocker}: is a file, not a folder" + ("" if blocker == path else f" (the output is {path})")
               + "; remove it or choose another output folder")
    else:
        msg = f"{where}: cannot write ({exc.strerror or exc})"
    return OutputError(msg)


def ensure_dir(path: str | Path) -> Path:
    """Create the folder ``path`` (and its parents); an :class:`OutputError` when that is impossible."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise output_error(path, exc) from None
    return path


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (parents are created); :class:`OutputError` when it cannot be."""
    path = Path(path)
    ensure_dir(path.parent)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise output_error(path, exc) from None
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
    what = f"a {getattr(image, 'shape', '?')} {getattr(image, 'dtype', '?')} image as {path.suffix or '(no extension)'}"
    try:
        ok, buf = cv2.imencode(path.suffix, image, params or [])
    except cv2.error as exc:  # an unknown extension or an unsupported shape/dtype raises instead of returning False
        reason = (str(exc).strip().splitlines() or ["?"])[-1]
        raise OutputError(f"{path}: OpenCV cannot encode {what} ({reason}); use .png or .jpg and a uint8 "
                          "image of 1, 3 or 4 channels") from None
    if not ok:
        raise OutputError(f"{path}: OpenCV could not encode {what}; use .png or .jpg and a uint8 image of 1, 3 or 4 "
                          "channels")
    atomic_write_bytes(path, buf.tobytes())


def clean_stale_tmp(root: str | Path) -> int:
    """Remove temporary files left by a killed run under ``root``; returns how many were removed."""
    n = 0
    for p in Path(root).rglob(".*.tmp"):
        p.unlink(missing_ok=True)
        n += 1
    return n
