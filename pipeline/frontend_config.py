"""The one factory from config to a motion front end: ``masks.*`` of params.yaml -> offline or online front end.

(``pipeline/motion/frontend.py`` is the front ends' shared code; this module is what turns params.yaml into one.)

Every user of a front end builds it here (the masks stage, online_masks, latency, stream, tracking, the benchmarks),
so offline and online masks are computed from the same Algorithm 1 parameters and the same seed rule.

- offline: ``masks.features`` / ``masks.max_features`` (SIFT, independent matching per interval);
- online: ``masks.online.features`` / ``max_features`` / ``orb_levels`` / ``window`` / ``long_mode`` /
  ``refine_radius_px`` / ``refine_reproj_px`` (ORB, one detection per frame; H(t, t-long) by cascade, direct match
  or refined cascade: :mod:`pipeline.motion.cascade`).

Which mask kinds a front end computes: ``masks.kinds`` (any non-empty subset of the registry) for the stages that
write them, the one kind a loaded model reads for the stream, tracking and latency (``kinds=``), and
:func:`online_kinds` for the online front end's val sets. Nothing else is computed.
"""
from __future__ import annotations

from typing import Any, Optional, Sequence

from omegaconf import DictConfig

from pipeline.config import ConfigError, run_spec


def mask_params(cfg: DictConfig) -> Any:
    """Algorithm 1 thresholds and kernels (``masks.tau_s`` ... ``masks.kernel_shape``) as a MaskParams."""
    from pipeline.motion.dual import MaskParams

    m = cfg.masks
    try:
        return MaskParams(tau_s=float(m.tau_s), tau_l=float(m.tau_l), blur_ksize=int(m.blur_ksize),
                          open_ksize=int(m.open_ksize), close_ksize=int(m.close_ksize),
                          kernel_shape=str(m.kernel_shape))
    except ValueError as exc:
        raise ConfigError(f"masks: {exc}") from exc


def kinds_params(cfg: DictConfig, kinds: Optional[Sequence[str]] = None) -> Any:
    """The mask kinds to compute, their ``masks.kind_params`` and ``masks.warmup``, as a KindsParams.

    ``kinds``: the kinds this front end computes, any registered ones (a stream's model reads one, which need not be
    in ``masks.kinds``: that list is what the DAG computes; none for a colour-only model's tracker); default
    ``masks.kinds``, any non-empty subset of the registry of :mod:`pipeline.motion.kinds`, each kind once."""
    from omegaconf import OmegaConf

    from pipeline.motion.kinds import KindsParams

    m = cfg.masks
    names = tuple(str(k) for k in (m.kinds if kinds is None else kinds))
    where = "masks.kinds" if kinds is None else "the kinds to compute"
    if kinds is None and not names:
        raise ConfigError("masks.kinds: empty; list at least one kind of the registry (pipeline/motion/kinds.py)")
    params = OmegaConf.to_container(m.kind_params, resolve=True) if m.kind_params is not None else {}
    try:
        return KindsParams(names, {str(k): dict(v or {}) for k, v in params.items()}, str(m.warmup))
    except ValueError as exc:
        raise ConfigError(f"masks: {where} {list(names)}: {exc}") from exc


def online_kinds(cfg: DictConfig) -> tuple[str, ...]:
    """The kinds the online front end's val sets are made of: those the runs of ``evaluate.online_variants`` read
    (their variants' ``mask``), in the order of ``masks.kinds``. A run whose mask is not there is a ConfigError."""
    listed = tuple(str(k) for k in cfg.masks.kinds)
    read = {str(run_spec(cfg, str(name)).variant.mask): str(name) for name in cfg.evaluate.online_variants}
    missing = {k: run for k, run in read.items() if k not in listed}
    if missing:
        k, run = next(iter(missing.items()))
        raise ConfigError(f"evaluate.online_variants: run {run!r} reads {k!r} masks, which are not in masks.kinds "
                          f"{list(listed)}")
    return tuple(k for k in listed if k in read)


def frontend_params(cfg: DictConfig, mode: str = "offline", kinds: Optional[Sequence[str]] = None,
                    **overrides: Any) -> Any:
    """FrontEndParams of ``mode`` from ``seed`` and ``masks.*``, computing ``kinds`` (default ``masks.kinds``; see
    :func:`kinds_params`); ``overrides`` replace single fields (e.g. ``features="sift"`` for the online loop with
    SIFT). Bad values are a ConfigError naming the key."""
    from pipeline.motion.frontend import MODES, FrontEndParams

    if mode not in MODES:
        raise ConfigError(f"front-end mode {mode!r}: expected one of {MODES} (masks.mode)")
    m = cfg.masks
    common = dict(mask=mask_params(cfg), short=int(m.intervals.short), long=int(m.intervals.long),
                  ratio=float(m.ratio), reproj=float(m.ransac_reproj_px), min_inliers=int(m.min_inliers),
                  max_side=int(m.max_side or 0) or None, seed=int(cfg.seed), kinds=kinds_params(cfg, kinds))
    if mode == "offline":
        specific = dict(features=str(m.features), max_features=int(m.max_features))
    else:
        o = m.online
        specific = dict(features=str(o.features), max_features=int(o.max_features), orb_levels=int(o.orb_levels),
                        window=int(o.window), long_mode=str(o.long_mode),
                        refine_radius_px=float(o.refine_radius_px), refine_reproj_px=float(o.refine_reproj_px))
    try:
        return FrontEndParams(**{**common, **specific, **overrides})
    except ValueError as exc:
        raise ConfigError(f"masks ({mode} front end): {exc}") from exc


def make_frontend(cfg: DictConfig, mode: str = "offline", stream: str = "", kinds: Optional[Sequence[str]] = None,
                  **overrides: Any) -> Any:
    """The ``mode`` front end of ``cfg`` computing ``kinds`` (see :func:`frontend_params`; a served model's one kind:
    nothing else is computed), named ``stream`` for the seed rule."""
    from pipeline.motion import build_frontend

    return build_frontend(frontend_params(cfg, mode, kinds, **overrides), mode, stream)


def stream_id(split: str, sequence: str) -> str:
    """The name of a dataset sequence in the seed rule (the masks stage's identity of a pair)."""
    return f"{split}/{sequence}"
