"""Load params.yaml (the composed Hydra config) for the stages, in OmegaConf struct mode.

Stages never use ``@hydra.main``: DVC's Hydra composition writes params.yaml (``dvc exp run -S ...``) and the
stages read only that file, so a command line override is a plain OmegaConf dotlist (``synth.seed=3``).
"""
from __future__ import annotations

import argparse
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import ConfigAttributeError, ConfigKeyError

from pipeline.io import OutputError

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


def _check_override(item: str) -> None:
    """Refuse what only composition can do: a config-group switch (``ablation=paper``) or Hydra's ``+``/``~``."""
    from pipeline.schema import GROUPS

    key = item.split("=", 1)[0]
    if key.startswith(("+", "~")):
        raise ConfigError(f"override {item!r}: adding or deleting keys is Hydra composition, not a stage override; "
                          f"use `python -m pipeline.compose {item}` or `dvc exp run -S '{item}'`")
    if key in GROUPS:
        raise ConfigError(
            f"override {item!r} switches the config group {key!r}, which only composition can do: run "
            f"`python -m pipeline.compose {item}` (rewrites params.yaml) or `dvc exp run -S {item}`, then the stage")


def _source(key: str, where: str, overrides: Sequence[str]) -> str:
    """Where the value of ``key`` came from: the command-line override that set it (or a parent of it), else ``where``."""
    for item in reversed(overrides):  # the last override of a key wins
        k = item.split("=", 1)[0]
        if key == k or key.startswith(k + ".") or key.startswith(k + "["):
            return f"override {item!r}"
    return where


def validate_params(cfg: DictConfig, where: str = PARAMS_FILE, overrides: Sequence[str] = ()) -> DictConfig:
    """``cfg`` checked against :mod:`pipeline.schema`: types (converted where lossless), missing keys, unknown keys
    and the keys with a fixed set of values. Every problem is a one-line :class:`ConfigError` naming the key, and
    the command-line override (of ``overrides``) when the value came from one, else the file ``where``."""
    from omegaconf.errors import OmegaConfBaseException

    from pipeline.schema import CHOICES, CHOICES_ALSO, CHOICES_FROM, Params

    try:
        typed = OmegaConf.merge(OmegaConf.structured(Params), cfg)
    except OmegaConfBaseException as exc:
        key = getattr(exc, "full_key", None) or "?"
        msg = str(getattr(exc, "msg", None) or exc).splitlines()[0]
        raise ConfigError(f"{_source(key, where, overrides)}: {key}: {msg} (the types are in pipeline/schema.py and "
                          "the conf/ comments)") from None
    missing = sorted(OmegaConf.missing_keys(typed))
    if missing:
        raise ConfigError(f"{where}: missing keys {missing}; recompose it with `python -m pipeline.compose`")
    kinds = list(typed.masks.kinds)
    if not kinds or len(set(kinds)) != len(kinds):
        raise ConfigError(f"{_source('masks.kinds', where, overrides)}: masks.kinds: {kinds} must name each mask kind "
                          "once (any non-empty subset of the registry, pipeline/motion/kinds.py)")
    for name, r in typed.ablation.runs.items():
        v = typed.ablation.variants.get(r.variant)
        if v is None:
            continue  # reported below, with the list of variants
        if r.mask is None:
            r.mask = v.mask  # code-built params; composed ones write it out (dvc.yaml reads it)
        elif r.mask != v.mask:
            raise ConfigError(f"{_source(f'ablation.runs.{name}.mask', where, overrides)}: ablation.runs.{name}.mask: "
                              f"{r.mask!r} is not the mask of its variant {r.variant!r} ({v.mask!r})")
    for pattern, allowed in CHOICES.items():
        for key, value in _expand(typed, pattern):
            if value not in allowed:
                raise ConfigError(f"{_source(key, where, overrides)}: {key}: {value!r} is not one of {list(allowed)}")
    for pattern, source in CHOICES_FROM.items():
        allowed = [v for _, v in _expand(typed, source + ".*")] + list(CHOICES_ALSO.get(pattern, ()))
        for key, value in _expand(typed, pattern):
            if value not in allowed:
                raise ConfigError(f"{_source(key, where, overrides)}: {key}: {value!r} is not one of {source} "
                                  f"{allowed}")
    variants = typed.ablation.variants
    for name, r in typed.ablation.runs.items():
        if r.variant not in variants:
            raise ConfigError(f"{where}: ablation.runs.{name}.variant: {r.variant!r} is not a variant "
                              f"({sorted(variants)})")
        if name in variants and r.variant != name:
            raise ConfigError(f"{where}: ablation.runs.{name}: a run named like a variant must be that variant, "
                              f"not {r.variant!r}")
    OmegaConf.set_struct(typed, True)
    return typed


def _expand(cfg: Any, pattern: str) -> list[tuple[str, Any]]:
    """(key, value) pairs of a dotted ``pattern`` where ``*`` stands for every item of a dict or list."""
    out: list[tuple[str, Any]] = []

    def walk(node: Any, parts: list[str], prefix: str) -> None:
        if not parts:
            out.append((prefix.lstrip("."), node))
            return
        head, rest = parts[0], parts[1:]
        if head == "*":
            items = node.items() if hasattr(node, "items") else enumerate(node or ())
            for k, v in items:
                walk(v, rest, f"{prefix}.{k}")
        elif node is not None and head in node:
            walk(node[head], rest, f"{prefix}.{head}")

    walk(cfg, pattern.split("."), "")
    return out


def load_params(path: str | Path = PARAMS_FILE, overrides: Sequence[str] = ()) -> DictConfig:
    """Read ``path`` in struct mode, apply dotlist ``overrides`` (``key.sub=value``) and check it against the schema.

    A key that does not exist (in the file or in an override), a value of the wrong type, a config-group switch
    given to a stage: each raises one :class:`ConfigError` naming it.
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
        _check_override(item)
        try:
            cfg.merge_with_dotlist([item])
        except (ConfigKeyError, ConfigAttributeError) as exc:
            key = item.split("=", 1)[0]
            raise ConfigError(f"override {item!r}: no key {key!r} in {path} (misspelt? the keys live in conf/)") from exc
    return validate_params(cfg, str(path), overrides)


def variant(cfg: DictConfig, name: str) -> DictConfig:
    """The ablation variant ``name`` (``ablation.variants.<name>``), with a clear error for unknown names."""
    variants = cfg.ablation.variants
    if name not in variants:
        raise ConfigError(
            f"unknown variant {name!r}; the configured variants are {sorted(variants)} "
            "(switch the set with `python -m pipeline.compose ablation=<set>` or `dvc exp run -S ablation=<set>`)"
        )
    return variants[name]


@dataclass(frozen=True)
class RunSpec:
    """One run: a variant trained with one seed (``ablation.runs.<name>``)."""

    name: str
    variant_name: str
    variant: DictConfig
    seed: int


def run_spec(cfg: DictConfig, name: str) -> RunSpec:
    """The run ``name`` of ``ablation.runs``, with a clear error listing the configured runs."""
    runs = cfg.ablation.runs
    if name not in runs:
        raise ConfigError(
            f"unknown run {name!r}; the configured runs are {sorted(runs)} (a run is a variant with a seed; switch "
            "the set with `python -m pipeline.compose ablation=<set>` or `dvc exp run -S ablation=<set>`)"
        )
    r = runs[name]
    return RunSpec(name, str(r.variant), variant(cfg, str(r.variant)), int(r.seed))


def runs_of(cfg: DictConfig, variant_name: str) -> list[RunSpec]:
    """Every configured run of ``variant_name``, in the order of ``ablation.runs``."""
    return [run_spec(cfg, n) for n, r in cfg.ablation.runs.items() if str(r.variant) == variant_name]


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
    except (ConfigError, DataError, OutputError) as exc:
        log.error("%s", exc)
        return 2
    return 0


class DataError(ValueError):
    """Bad input data; the message names the file (and line) and what to do."""

