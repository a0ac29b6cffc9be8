"""Safe extraction of the official VisDrone zip files: nothing may land outside the target folder."""
from __future__ import annotations

import os
import shutil
import stat
import zipfile
from pathlib import Path, PurePosixPath

from pipeline.config import DataError

def _zip_member_parts(name: str, zpath: Path) -> tuple[str, ...]:
    """The path components of a zip member, or :class:`DataError` if it is absolute or has ``..``."""
    norm = name.replace("\\", "/")
    if norm.startswith("/") or (len(norm) > 1 and norm[1] == ":"):
        raise DataError(f"{zpath}: refusing to extract member {name!r}: absolute path. The zip is not a genuine "
                        "VisDrone file; download it again.")
    parts = tuple(p for p in PurePosixPath(norm).parts if p not in ("", "."))
    if ".." in parts:
        raise DataError(f"{zpath}: refusing to extract member {name!r}: '..' component leaves the target folder. "
                        "The zip is not a genuine VisDrone file; download it again.")
    return parts


def safe_extract(zpath: str | Path, dest: str | Path) -> None:
    """Extract zip ``zpath`` into the (new, empty) folder ``dest``, refusing anything that could leave it.

    Absolute member paths, ``..`` components and symlinks whose target leaves ``dest`` raise :class:`DataError`
    before anything is written; symlinks inside ``dest`` are created as symlinks.
    """
    zpath, dest = Path(zpath), Path(dest)
    root = Path(os.path.abspath(dest))
    try:
        zf = zipfile.ZipFile(zpath)
    except (zipfile.BadZipFile, OSError) as exc:
        raise DataError(f"{zpath}: not a readable zip file ({exc}); download it again.") from exc
    with zf:
        plan: list[tuple[zipfile.ZipInfo, tuple[str, ...], str | None]] = []
        for info in zf.infolist():
            parts = _zip_member_parts(info.filename, zpath)
            if not parts:
                continue
            link: str | None = None
            if stat.S_ISLNK(info.external_attr >> 16):
                link = zf.read(info).decode("utf-8", "replace")
                target = os.path.normpath(os.path.join(root, *parts[:-1], link))
                if os.path.isabs(link) or os.path.commonpath([root, target]) != str(root):
                    raise DataError(f"{zpath}: refusing to extract symlink {info.filename!r} -> {link!r}: it leaves "
                                    "the target folder. The zip is not a genuine VisDrone file; download it again.")
            plan.append((info, parts, link))
        for info, parts, link in plan:
            out = root.joinpath(*parts)
            if info.is_dir():
                out.mkdir(parents=True, exist_ok=True)
                continue
            out.parent.mkdir(parents=True, exist_ok=True)
            if link is not None:
                os.symlink(link, out)
                continue
            try:
                with zf.open(info) as src, open(out, "wb") as dst:
                    shutil.copyfileobj(src, dst, 1 << 20)
            except (zipfile.BadZipFile, OSError, EOFError) as exc:
                raise DataError(f"{zpath}: member {info.filename!r} cannot be extracted ({exc}); the zip is corrupt, "
                                "download it again.") from exc
