"""Load params.yaml (the composed Hydra config) for the stages, in OmegaConf struct mode.

Stages never use ``@hydra.main``: DVC's Hydra composition writes params.yaml (``dvc exp run -S ...``) and the
stages read only that file, so a command line override is a plain OmegaConf dotlist (``synth.seed=3``).
"""
from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Callable, Sequence

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import ConfigAttributeError, ConfigKeyError

PARAMS_FILE = "params.yaml"
CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
log = logging.getLogger("pipeline")


def compose_params(overrides: Sequence[str] = (), conf_dir: str | Path = CONF_DIR) -> str:
    """The YAML text of conf/config.yaml composed with Hydra ``overrides`` and resolved.

    This mirrors DVC's Hydra composition (``dvc exp run -S``): compose, resolve interpolations, dump.
    """
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(Path(conf_dir).resolve()), version_base=None):
        cfg = compose(config_name="config", overrides=list(overrides))
    OmegaConf.resolve(cfg)
    return OmegaConf.to_yaml(cfg)


class ConfigError(ValueError):
    """A params file or an override that cannot be used; the message says which key or file and why."""


def load_params(path: str | Path = PARAMS_FILE, overrides: Sequence[str] = ()) -> DictConfig:
    """Read ``path`` in struct mode and apply dotlist ``overrides`` (``key.sub=value``).

    A key that does not exist, in the file's consumers or in an override, raises :class:`ConfigError` naming it.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(
            f"{path}: no params file here. Run the stages from the repository root, or write one with "
            "`python -m pipeline.compose` (e.g. `python -m pipeline.compose experiment=smoke`)."
        )
    cfg = OmegaConf.load(path)
    if not isinstance(cfg, DictConfig):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    OmegaConf.set_struct(cfg, True)  # a misspelt key is an error, never a silent new key
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"override {item!r}: expected key=value (e.g. synth.seed=3)")
        try:
            cfg.merge_with_dotlist([item])
        except (ConfigKeyError, ConfigAttributeError) as exc:
            key = item.split("=", 1)[0]
            raise ConfigError(f"override {item!r}: no key {key!r} in {path} (misspelt? the keys live in conf/)") from exc
    return cfg


def variant(cfg: DictConfig, name: str) -> DictConfig:
    """The ablation variant ``name`` (``ablation.variants.<name>``), with a clear error for unknown names."""
    variants = cfg.ablation.variants
    if name not in variants:
        raise ConfigError(
            f"unknown variant {name!r}; the configured variants are {sorted(variants)} "
            "(switch the set with `python -m pipeline.compose ablation=<set>` or `dvc exp run -S ablation=<set>`)"
        )
    return variants[name]


def setup_logging(level: int = logging.INFO) -> None:
    """One-line log format for the stages (library code only logs, never prints)."""
    logging.basicConfig(level=level, format="%(asctime)s %(name)s %(levelname)s: %(message)s", datefmt="%H:%M:%S")


def stage_parser(prog: str, description: str) -> argparse.ArgumentParser:
    """The common command line of a stage: ``--params FILE`` and trailing ``key=value`` overrides."""
    parser = argparse.ArgumentParser(
        prog=f"python -m {prog}",
        description=description,
        epilog="Overrides are OmegaConf dotlists applied on top of params.yaml, e.g. `synth.seed=3 masks.n_jobs=1`. "
        "To change the committed configuration, edit conf/ and run `python -m pipeline.compose`.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--params", default=PARAMS_FILE, help="params file to read (default: %(default)s)")
    parser.add_argument("overrides", nargs="*", metavar="key=value", help="dotlist overrides of params.yaml")
    return parser


def run_stage(
    prog: str,
    description: str,
    run: Callable[..., object],
    argv: Sequence[str] | None = None,
    extra: Callable[[argparse.ArgumentParser], None] | None = None,
) -> int:
    """Parse the command line, load params, call ``run(cfg, **extra_args)``; errors become one clear line."""
    parser = stage_parser(prog, description)
    if extra is not None:
        extra(parser)
    args = parser.parse_args(argv)
    setup_logging()
    kwargs = {k: v for k, v in vars(args).items() if k not in ("params", "overrides")}
    try:
        cfg = load_params(args.params, args.overrides)
        run(cfg, **kwargs)
    except (ConfigError, DataError) as exc:
        log.error("%s", exc)
        return 2
    return 0


class DataError(ValueError):
    """Bad input data; the message names the file (and line) and what to do."""

