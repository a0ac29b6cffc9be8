"""The registry of mask kinds: every list of kinds in the project is drawn from :data:`REGISTRY`.

A kind is a name, a pure function of one frame's :class:`KindInputs` (the compensated differences of Algorithm 1 and
its binarised masks D_s, D_l) and its own config keys (``masks.kind_params.<name>.*``, with the defaults given
here). Algorithm 1's three masks are entries like any other::

    short  D_s = Threshold(GaussianBlur(Delta_s), tau_s)
    long   D_l = Open(Threshold(Delta_l, tau_l))
    dual   M   = Close(D_s AND D_l)                    (the paper's fusion; zero without both references)

``masks.kinds`` (conf/masks) is any subset of the registry: the masks stage writes one folder and pack one packed set
per kind of it (dvc.yaml's ``pack`` foreach runs over it), and a run's variant's ``mask`` is one of them (or the
oracle). online_masks packs the kinds the online variants read. Adding a kind is one function, one :func:`register` call below and its config
(``masks.kinds`` and, if it has parameters, ``masks.kind_params.<name>``)::

    def _mine(x: KindInputs, c: Mapping[str, Any]) -> np.ndarray:
        return cv2.bitwise_or(x.d_s, x.d_l)             # uint8 0/255 of x.shape

    register(MaskKind("mine", _mine, "D_s OR D_l"))

Kinds are computed in the order they are listed; a function sees the inputs only (never another kind's output),
so the order does not matter. ``version`` enters the masks' fingerprint: bump it when a kind's function changes
what it computes.

Warm-up (``masks.warmup``): a frame without a t-long reference (frames 2..long of a sequence, or after a gap or a
reset) has no Delta_l; Algorithm 1 gives it a zero long and dual mask, and the paper's kinds keep that. With
``warmup: longest`` the front ends also compute ``diff_warm`` = Delta_{t,t-k} for the longest short < k < long that
has a reference (frames 3..long: t-2..t-4; not k = short, whose difference is the short one with the same homography
error, so an AND of the two lights up misregistered edges); kinds beyond the paper's may use it in place of Delta_l,
and say so with ``MaskKind(..., warm=True)``. The front ends look for that pair (:func:`warm_pair`) only when a kind
they compute reads it (:attr:`KindsParams.warms`).

Only what is read is computed: a front end computes the kinds of its :class:`KindsParams` (a model's one kind, or
``masks.kinds``), and :class:`KindInputs` computes each difference and binarised mask on first use, so a kind that
reads Delta_s only never warps t-long. The masks of a kind do not depend on which other kinds are computed beside it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Callable, Mapping, Optional, Union

import cv2
import numpy as np

from pipeline.motion.dual import MaskParams, MotionMasks, check_differences, fused_mask, long_mask, short_mask
from pipeline.motion.gmc import HomographyResult, compensated_diff

WARMUP_MODES = ("none", "longest")  # masks.warmup


Lazy = Union[None, np.ndarray, Callable[[], Optional[np.ndarray]]]
"""A difference map, None (no such reference) or a function computing one (called at most once, on first use)."""


class KindInputs:
    """What every kind of one frame is computed from (uint8 arrays of ``shape``, at processing resolution).

    ``diff_short`` / ``diff_long``: Delta_{t,short} and Delta_{t,long}, None without that reference (or a failed
    homography). ``diff_warm``: only with ``masks.warmup: longest``, a kind that reads it and no Delta_l:
    Delta_{t,t-k} for the longest interval k < long that has a reference (else None). ``d_s`` / ``d_l``: Algorithm
    1's binarised short and long masks (zero without their difference). Each is computed on first use."""

    def __init__(self, shape: tuple[int, int], params: MaskParams, diff_short: Lazy, diff_long: Lazy,
                 diff_warm: Lazy = None) -> None:
        self.shape = tuple(shape)
        self.params = params
        self._lazy = {"diff_short": diff_short, "diff_long": diff_long, "diff_warm": diff_warm}

    def _get(self, name: str) -> Optional[np.ndarray]:
        v = self._lazy[name]
        return v() if callable(v) else v

    @cached_property
    def diff_short(self) -> Optional[np.ndarray]:
        return self._get("diff_short")

    @cached_property
    def diff_long(self) -> Optional[np.ndarray]:
        return self._get("diff_long")

    @cached_property
    def diff_warm(self) -> Optional[np.ndarray]:
        return self._get("diff_warm")

    @cached_property
    def d_s(self) -> np.ndarray:
        return short_mask(self.diff_short, self.params, self.shape)

    @cached_property
    def d_l(self) -> np.ndarray:
        return long_mask(self.diff_long, self.params, self.shape)

    def zeros(self) -> np.ndarray:
        return np.zeros(self.shape, np.uint8)


KindFn = Callable[[KindInputs, Mapping[str, Any]], np.ndarray]


@dataclass(frozen=True)
class MaskKind:
    """One registered kind: ``fn(inputs, its config) -> uint8 0/255 mask``; ``defaults`` are its config keys
    (``masks.kind_params.<name>.*``); ``paper``: one of Algorithm 1's three (kept exactly as the paper's);
    ``warm``: it reads ``diff_warm`` (the warm-up pair is looked for only for such a kind)."""

    name: str
    fn: KindFn
    doc: str
    defaults: Mapping[str, Any] = field(default_factory=dict)
    paper: bool = False
    version: int = 1
    warm: bool = False


REGISTRY: dict[str, MaskKind] = {}


def register(kind: MaskKind) -> MaskKind:
    """Add ``kind`` to the registry (a name may be registered once)."""
    if kind.name in REGISTRY:
        raise ValueError(f"mask kind {kind.name!r} is registered twice")
    if not kind.name.isidentifier():
        raise ValueError(f"mask kind {kind.name!r}: a name must be an identifier (it is a folder and a CLI value)")
    REGISTRY[kind.name] = kind
    return kind


# ------------------------------------------------------------------------------------------ Algorithm 1's kinds
def _short(x: KindInputs, c: Mapping[str, Any]) -> np.ndarray:
    return x.d_s


def _long(x: KindInputs, c: Mapping[str, Any]) -> np.ndarray:
    return x.d_l


def _dual(x: KindInputs, c: Mapping[str, Any]) -> np.ndarray:
    if x.diff_short is None or x.diff_long is None:  # Algorithm 1: no fused mask without both references
        return x.zeros()
    return fused_mask(x.d_s, x.d_l, x.params)


register(MaskKind("short", _short, "D_s: blurred short-interval difference > tau_s (Algorithm 1)", paper=True))
register(MaskKind("long", _long, "D_l: long-interval difference > tau_l, opened (Algorithm 1)", paper=True))
register(MaskKind("dual", _dual, "Close(D_s AND D_l) (Algorithm 1, the paper's fusion)", paper=True))


# ------------------------------------------------------------------------------------------ kinds beyond the paper
def convex_parts(m: np.ndarray) -> np.ndarray:
    """Each connected part of the binary mask ``m`` replaced by its filled convex hull."""
    out = np.zeros_like(m)
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    for c in contours:
        cv2.drawContours(out, [cv2.convexHull(c)], -1, 255, -1)
    return out


def _dual_hull(x: KindInputs, c: Mapping[str, Any]) -> np.ndarray:
    """The paper's AND, closed with a wider kernel, each part filled out to its convex hull; warmed up: without
    Delta_l (frames 3..long, a gap, a failed long pair) the longest existing interval stands in for it
    (``masks.warmup: longest``).

    Why: on a slow mover the AND keeps the parts of the outline that both intervals see; the closing joins the
    nearby parts and the hull fills the body between them, while isolated false pixels stay isolated (nothing
    grows through the single-interval masks, whose static edges and ghosts cost 2-130x the AND's false
    background: the alternatives are measured in pipeline/bench/kinds.py, reports/bench/motion.md)."""
    dl_img = x.diff_long if x.diff_long is not None else x.diff_warm
    if x.diff_short is None or dl_img is None:
        return x.zeros()
    d_l = x.d_l if x.diff_long is not None else long_mask(dl_img, x.params, x.shape)
    inter = cv2.bitwise_and(x.d_s, d_l)
    return convex_parts(cv2.morphologyEx(inter, cv2.MORPH_CLOSE, x.params.kernel(int(c["close_ksize"]))))


register(MaskKind("dual_hull", _dual_hull, "Close(D_s AND D_l) with a wider kernel, each part filled to its convex "
                  "hull; warm-up from the longest interval", defaults={"close_ksize": 11}, warm=True))


KINDS: tuple[str, ...] = tuple(REGISTRY)
"""Every registered kind, in registry order (Algorithm 1's three first)."""
PAPER_KINDS: tuple[str, ...] = tuple(k for k, v in REGISTRY.items() if v.paper)


# ------------------------------------------------------------------------------------------ computing them
@dataclass(frozen=True)
class KindsParams:
    """Which kinds a front end computes (none: the homographies only, e.g. for a colour-only model's tracker), each
    kind's config (defaults filled in) and the warm-up rule."""

    names: tuple[str, ...] = KINDS
    params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    warmup: str = "none"

    def __post_init__(self) -> None:
        unknown = [k for k in self.names if k not in REGISTRY]
        if unknown:
            raise ValueError(f"mask kinds {unknown} are not registered (pipeline/motion/kinds.py: {list(KINDS)})")
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"mask kinds {list(self.names)}: each kind once")
        if self.warmup not in WARMUP_MODES:
            raise ValueError(f"warmup {self.warmup!r} is not one of {WARMUP_MODES}")
        for name, conf in self.params.items():
            if name not in REGISTRY:
                raise ValueError(f"kind_params.{name}: no such mask kind (registered: {list(KINDS)})")
            extra = sorted(set(conf) - set(REGISTRY[name].defaults))
            if extra:
                raise ValueError(f"kind_params.{name}: unknown keys {extra} (its keys: {sorted(REGISTRY[name].defaults)})")

    def config(self, name: str) -> dict[str, Any]:
        """The config of kind ``name``: its defaults, overridden by ``params[name]``."""
        return {**REGISTRY[name].defaults, **dict(self.params.get(name, {}))}

    def versions(self) -> dict[str, int]:
        """Kind -> code version (the masks' fingerprint)."""
        return {k: REGISTRY[k].version for k in self.names}

    def only(self, names: tuple[str, ...]) -> "KindsParams":
        """The same parameters and warm-up rule for the kinds ``names`` only (e.g. the one a model reads)."""
        return KindsParams(tuple(names), self.params, self.warmup)

    @property
    def warms(self) -> bool:
        """Whether the front end looks for the warm-up pair: ``warmup: longest`` and a kind here that reads it."""
        return self.warmup == "longest" and any(REGISTRY[k].warm for k in self.names)


def _compute(x: KindInputs, kinds: KindsParams) -> MotionMasks:
    return MotionMasks({k: REGISTRY[k].fn(x, kinds.config(k)) for k in kinds.names})


def compute_kinds(diff_short: Optional[np.ndarray], diff_long: Optional[np.ndarray], params: MaskParams,
                  kinds: KindsParams, shape: Optional[tuple[int, int]] = None,
                  diff_warm: Optional[np.ndarray] = None) -> MotionMasks:
    """Every kind of ``kinds`` for one frame from its compensated differences (``None`` = no such reference);
    ``diff_warm`` is read only where :attr:`KindsParams.warms` and there is no ``diff_long``."""
    shape = check_differences((diff_short, diff_long, diff_warm), shape, "compute_kinds")
    warm = diff_warm if (kinds.warms and diff_long is None) else None
    return _compute(KindInputs(shape, params, diff_short, diff_long, warm), kinds)


Pair = Optional[tuple[np.ndarray, HomographyResult]]  # (reference grey frame, its H onto the current frame)


def warm_pair(pair_of: Callable[[int], Pair], short: int, long: int) -> Pair:
    """The warm-up pair: the first usable ``pair_of(k)`` (not None, its H ok) for k = long-1 down to short+1.

    Not k = short: its difference is the short one with the same homography error, so an AND of the two lights up
    misregistered edges. ``pair_of`` is the front end's own way to get H(t, t-k) (None where t-k is not there)."""
    for k in range(long - 1, short, -1):
        pair = pair_of(k)
        if pair is not None and pair[1].ok:
            return pair
    return None


def _diff(cur: np.ndarray, pair: Pair) -> Optional[np.ndarray]:
    if pair is None or not pair[1].ok:
        return None
    return compensated_diff(cur, pair[0], pair[1].H)


def kinds_from_pairs(cur: np.ndarray, short: Pair, long: Pair, params: MaskParams, kinds: KindsParams,
                     warm: Pair = None) -> MotionMasks:
    """Every kind of ``kinds`` from the homographies: each reference warped onto ``cur`` and differenced (on first
    use: only the differences the kinds read), then each kind's function. A missing pair or failed result is a
    missing difference; ``warm`` (:func:`warm_pair`) is used only when ``long`` gives none and
    :attr:`KindsParams.warms`."""
    long_ok = long is not None and long[1].ok
    x = KindInputs(cur.shape, params, lambda: _diff(cur, short), lambda: _diff(cur, long),
                   (lambda: _diff(cur, warm)) if (kinds.warms and not long_ok) else None)
    return _compute(x, kinds)
