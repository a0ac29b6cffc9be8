"""Compose conf/ into params.yaml with Hydra's compose API: the same file `dvc exp run -S ...` writes.

    python -m pipeline.compose                      # the committed default (demo profile)
    python -m pipeline.compose experiment=smoke     # the CI profile
    python -m pipeline.compose experiment=paper data.raw_dir=/datasets/visdrone
"""
from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Sequence

from pipeline.config import PARAMS_FILE, compose_params, setup_logging
from pipeline.io import OutputError, atomic_write_text

log = logging.getLogger(__name__)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m pipeline.compose",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", default=PARAMS_FILE, help="file to write (default: %(default)s)")
    parser.add_argument("--check", action="store_true", help="only check that --out equals the composition")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides: group=option, key=value, +key=value")
    args = parser.parse_args(argv)
    setup_logging()
    text = compose_params(args.overrides)
    out = Path(args.out)
    if args.check:
        if not out.is_file() or out.read_text() != text:
            log.error("%s differs from the composition of conf/ %s; run `python -m pipeline.compose`", out, args.overrides)
            return 1
        log.info("%s is in sync with conf/", out)
        return 0
    try:
        atomic_write_text(out, text)
    except OutputError as exc:
        log.error("%s", exc)
        return 2
    log.info("wrote %s (%s)", out, " ".join(args.overrides) or "defaults")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
