"""The record every benchmark writes: the machine it ran on (date, CPU, load average at the start and at the end)
and its ``<name>.json`` / ``<name>.md`` pair under the output folder, written atomically."""
from __future__ import annotations

import datetime as dt
import logging
import os
import platform
import time
from pathlib import Path
from typing import Any, Callable, Optional

from pipeline.env import cpu_model
from pipeline.io import atomic_write_json, atomic_write_text, ensure_dir

log = logging.getLogger(__name__)


def machine(**extra: Any) -> dict[str, Any]:
    """The machine record at the start of a benchmark (``extra``: more fields, e.g. library versions)."""
    return {"date": dt.datetime.now().isoformat(timespec="seconds"), "cpu": cpu_model(), "cpus": os.cpu_count(),
            "python": platform.python_version(), "loadavg_1min_start": os.getloadavg()[0], **extra}


def machine_line(m: dict[str, Any], note: str = "") -> str:
    """``Machine: CPU (N logical CPUs)[, OpenCV x]; 1-min load average a at the start, b at the end[ (note)].``"""
    opencv = f", OpenCV {m['opencv']}" if "opencv" in m else ""
    return (f"Machine: {m['cpu']} ({m['cpus']} logical CPUs), Python {m['python']}{opencv}; 1-min load average "
            f"{m.get('loadavg_1min_start', float('nan')):.1f} at the start, "
            f"{m.get('loadavg_1min_end', float('nan')):.1f} at the end{f' ({note})' if note else ''}.")


def report_lines(doc: dict[str, Any], title: str, body: list[str], note: str = "") -> list[str]:
    """A benchmark's markdown: ``# title (date)``, the machine line (``note`` in brackets), then ``body``, whose
    first line continues the machine's paragraph."""
    m = doc["machine"]
    return [f"# {title} ({m['date']})", "", machine_line(m, note)] + body


def write_record(doc: dict[str, Any], out_dir: Path, name: str, title: str,
                 body: Callable[[dict[str, Any]], list[str]], note: str = "",
                 started: Optional[float] = None) -> dict[str, Any]:
    """Close ``doc`` (``seconds`` since ``started`` when given, and the load average at the end: other work on shared
    cores skews the figures) and write ``<name>.json`` and ``<name>.md`` (:func:`report_lines` of ``body(doc)``)
    under ``out_dir``; returns ``doc``."""
    if started is not None:
        doc["seconds"] = round(time.perf_counter() - started, 1)
    doc["machine"]["loadavg_1min_end"] = os.getloadavg()[0]
    ensure_dir(out_dir)
    atomic_write_json(out_dir / f"{name}.json", doc)
    atomic_write_text(out_dir / f"{name}.md", "\n".join(report_lines(doc, title, body(doc), note)).rstrip("\n") + "\n")
    log.info("wrote %s and %s", out_dir / f"{name}.json", out_dir / f"{name}.md")
    return doc
