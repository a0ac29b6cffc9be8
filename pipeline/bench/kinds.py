"""Mask kinds against ground truth: how much of each moving box a kind keeps, and what it sets on static background.

    from pipeline.bench.kinds import bench_kinds
    doc = bench_kinds(cfg)        # python -m pipeline.bench motion (key `mask_kinds`), or `motion --only kinds`

Every registered kind (:mod:`pipeline.motion.kinds`) and the candidate fusions that lost (:data:`CANDIDATES`, kept
here so that the choice can be rerun) are computed by the production code: the candidates are registered for the
run only, and the offline front end (the masks stage's, SIFT, independent matching per interval) computes them all
in one pass, with the configured ``masks.warmup``. Three sources:

- ``synthetic``: the demo's synthetic video (``synth.*`` of params.yaml: its train and val sequences, generated in
  memory exactly as ``pipeline.synth`` writes them), scored against the generator's truth (every labelled moving
  target with at least half of it visible), on every frame of every sequence (the frames the detector trains on;
  frame 1 has no reference for any kind);
- ``real_texture``: the real-texture sequences of :mod:`pipeline.bench.real_texture` (real stills, known
  homographies, real vehicles at 0.3-4 px/frame), on the frames with a t-long reference (t > long, as that
  benchmark) and separately on the warm-up frames 2..long;
- ``real_texture_true_h``: the same with the true homographies instead of the front end's (the fusion alone).

Measures per kind: ``cover30`` = share of moving boxes with at least :data:`COVER` (30 %) of their pixels set
(:func:`pipeline.scoring.box_coverage`, the mask_quality stage's measure);
``false_background`` = set pixels / static pixels, static = outside every mover's box at t-k for k = 0..long grown
by :data:`BOX_MARGIN` px (where a mask may legitimately light up: the mover now and where it was, the ghost of
Algorithm 1's long interval included); ``ms`` = the kind's own median compute per frame (the mask function alone,
on the front end's differences). Ratios are against ``dual`` (the paper's AND) of the same source.

Goal of a fused kind to replace the AND: a kind with false background <= 2x the AND's that covers >= 1.5x the AND's share of moving boxes on
real texture and >= 2x on the synthetic truth.
"""
from __future__ import annotations

import dataclasses
import logging
import time
from contextlib import contextmanager
from typing import Any, Iterator, Mapping, Optional, Sequence

import cv2
import numpy as np

from pipeline.motion import kinds as K
from pipeline.scoring import box_coverage

log = logging.getLogger(__name__)

COVER = 0.30
BOX_MARGIN = 7  # px, as pipeline.bench.real_texture
GOAL_FALSE_BG = 2.0
GOAL_REAL = 1.5
GOAL_SYNTH = 2.0
REFERENCE = "dual"


# ------------------------------------------------------------------------------------------ candidate fusions
def _seeds(x: K.KindInputs, warm: bool) -> tuple[Optional[np.ndarray], Optional[np.ndarray], Optional[np.ndarray]]:
    """(Delta_l or its warm-up stand-in, D_l of it, D_s AND D_l), or Nones without both differences."""
    dl_img = x.diff_long if x.diff_long is not None else (x.diff_warm if warm else None)
    if x.diff_short is None or dl_img is None:
        return None, None, None
    d_l = x.d_l if x.diff_long is not None else K.long_mask(dl_img, x.params, x.shape)
    return dl_img, d_l, cv2.bitwise_and(x.d_s, d_l)


def _components_with_seeds(extent: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    n, labels = cv2.connectedComponents(((extent > 0) | (seeds > 0)).astype(np.uint8), connectivity=8)
    keep = np.zeros(n, bool)
    keep[np.unique(labels[seeds > 0])] = True
    keep[0] = False
    return np.where(keep[labels], 255, 0).astype(np.uint8)


def _close(m: np.ndarray, params: Any, k: int) -> np.ndarray:
    """Morphological closing of ``m`` with the kinds' ``k`` px kernel (``params.kernel``)."""
    return cv2.morphologyEx(m, cv2.MORPH_CLOSE, params.kernel(int(k)))


def _recon(x: K.KindInputs, c: Mapping[str, Any]) -> np.ndarray:
    """Morphological reconstruction of the AND through D_s OR D_l."""
    _, d_l, seeds = _seeds(x, bool(c["warm"]))
    if seeds is None:
        return x.zeros()
    return _close(_components_with_seeds(cv2.bitwise_or(x.d_s, d_l), seeds), x.params, x.params.close_ksize)


def _recon_long(x: K.KindInputs, c: Mapping[str, Any]) -> np.ndarray:
    """Reconstruction of the AND through D_l only (the components of D_l that the short interval confirms)."""
    _, d_l, seeds = _seeds(x, bool(c["warm"]))
    if seeds is None:
        return x.zeros()
    return _close(_components_with_seeds(d_l, seeds), x.params, x.params.close_ksize)


def _geodesic(x: K.KindInputs, c: Mapping[str, Any]) -> np.ndarray:
    """The AND grown at most ``radius`` px (3x3 steps) inside D_s OR D_l."""
    _, d_l, seeds = _seeds(x, bool(c["warm"]))
    if seeds is None:
        return x.zeros()
    allowed = cv2.bitwise_or(x.d_s, d_l)
    k3 = np.ones((3, 3), np.uint8)
    m = seeds
    for _ in range(int(c["radius"])):
        m = cv2.bitwise_and(cv2.dilate(m, k3), allowed)
    return _close(m, x.params, x.params.close_ksize)


def _closing(x: K.KindInputs, c: Mapping[str, Any]) -> np.ndarray:
    """Close(D_s AND D_l) with a larger kernel."""
    _, _, seeds = _seeds(x, bool(c["warm"]))
    return x.zeros() if seeds is None else _close(seeds, x.params, int(c["close_ksize"]))


def hysteresis_fuse(ds_img: np.ndarray, dl_img: np.ndarray, params: Any, low: float, close_ksize: int,
                    seeds: np.ndarray) -> np.ndarray:
    """The connected parts of the weak extent {blur(Delta_s) > low*tau_s AND Delta_l > low*tau_l} that hold a seed
    pixel, OR the seeds, then closed with ``close_ksize``."""
    k = int(params.blur_ksize)
    weak = (cv2.GaussianBlur(ds_img, (k, k), 0) > low * float(params.tau_s)) & (dl_img > low * float(params.tau_l))
    return _close(_components_with_seeds(weak.astype(np.uint8), seeds), params, close_ksize)


def _hyst(x: K.KindInputs, c: Mapping[str, Any]) -> np.ndarray:
    """Hysteresis on the differences, seeded by the AND."""
    dl_img, _, seeds = _seeds(x, bool(c["warm"]))
    if seeds is None:
        return x.zeros()
    return hysteresis_fuse(x.diff_short, dl_img, x.params, float(c["low"]), int(c["close_ksize"]), seeds)


def _long_near_short(x: K.KindInputs, c: Mapping[str, Any]) -> np.ndarray:
    """D_l where D_s (dilated ``radius`` px) is near: the long mask minus the parts no short motion is near."""
    _, d_l, seeds = _seeds(x, bool(c["warm"]))
    if seeds is None:
        return x.zeros()
    near = cv2.dilate(x.d_s, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * int(c["radius"]) + 1,) * 2))
    return _close(cv2.bitwise_and(d_l, near), x.params, x.params.close_ksize)


def fill_holes(m: np.ndarray) -> np.ndarray:
    """``m`` with every hole (background not connected to the image border) filled."""
    h, w = m.shape
    pad = np.zeros((h + 2, w + 2), np.uint8)
    pad[1:-1, 1:-1] = m
    reach = pad.copy()
    cv2.floodFill(reach, np.zeros((h + 4, w + 4), np.uint8), (0, 0), 255)
    return cv2.bitwise_or(m, cv2.bitwise_not(reach[1:-1, 1:-1]))


def _close_fill(x: K.KindInputs, c: Mapping[str, Any]) -> np.ndarray:
    """Close(AND) with ``close_ksize``, then holes filled (``fill``) or each part's convex hull (``hull``)."""
    _, _, seeds = _seeds(x, bool(c["warm"]))
    if seeds is None:
        return x.zeros()
    m = _close(seeds, x.params, int(c["close_ksize"]))
    return K.convex_parts(m) if c["shape"] == "hull" else fill_holes(m)


CANDIDATES: dict[str, tuple[K.KindFn, dict[str, Any], str]] = {
    "cand_recon": (_recon, {"warm": False}, "reconstruction of the AND through D_s OR D_l"),
    "cand_recon_long": (_recon_long, {"warm": False}, "reconstruction of the AND through D_l"),
    "cand_geodesic3": (_geodesic, {"warm": False, "radius": 3}, "the AND grown <= 3 px inside D_s OR D_l"),
    "cand_close11": (_closing, {"warm": False, "close_ksize": 11}, "Close(AND) with an 11 px kernel"),
    "cand_close11_warm": (_closing, {"warm": True, "close_ksize": 11}, "Close(AND) 11 px, warm-up"),
    "cand_hyst07": (_hyst, {"warm": True, "low": 0.7, "close_ksize": 7}, "hysteresis 0.7, warm-up"),
    "cand_hyst07_nowarm": (_hyst, {"warm": False, "low": 0.7, "close_ksize": 7},
                           "hysteresis 0.7, no warm-up"),
    "cand_hyst05": (_hyst, {"warm": True, "low": 0.5, "close_ksize": 7}, "hysteresis 0.5, warm-up"),
    "cand_hyst07_close11": (_hyst, {"warm": True, "low": 0.7, "close_ksize": 11},
                            "hysteresis 0.7, 11 px closing, warm-up"),
    "cand_dual_warm": (_closing, {"warm": True, "close_ksize": 7}, "the AND with the warm-up only"),
    "cand_long_near_short5": (_long_near_short, {"warm": False, "radius": 5}, "D_l within 5 px of D_s"),
    "cand_close15": (_closing, {"warm": True, "close_ksize": 15}, "Close(AND) 15 px, warm-up"),
    "cand_close15_nowarm": (_closing, {"warm": False, "close_ksize": 15}, "Close(AND) 15 px, no warm-up"),
    "cand_close21": (_closing, {"warm": True, "close_ksize": 21}, "Close(AND) 21 px, warm-up"),
    "cand_close11_fill": (_close_fill, {"warm": True, "close_ksize": 11, "shape": "fill"},
                          "Close(AND) 11 px, holes filled, warm-up"),
    "cand_close11_hull_nowarm": (_close_fill, {"warm": False, "close_ksize": 11, "shape": "hull"},
                                 "Close(AND) 11 px, convex hull of each part, no warm-up"),
    "cand_close15_hull": (_close_fill, {"warm": True, "close_ksize": 15, "shape": "hull"},
                          "Close(AND) 15 px, convex hull of each part, warm-up"),
}


@contextmanager
def candidates_registered(cands: Mapping[str, tuple[K.KindFn, dict, str]] = CANDIDATES) -> Iterator[tuple[str, ...]]:
    """Register the candidate fusions for the duration (they are never in the registry otherwise)."""
    added = []
    try:
        for name, (fn, conf, doc) in cands.items():
            K.REGISTRY[name] = K.MaskKind(name, fn, doc, defaults=conf, warm=bool(conf.get("warm")))
            added.append(name)
        yield tuple(added)
    finally:
        for name in added:
            K.REGISTRY.pop(name, None)


# ------------------------------------------------------------------------------------------ scoring
@dataclasses.dataclass
class Score:
    """Counts of one kind on one source (summed over frames), and its compute times."""

    boxes: int = 0
    covered: int = 0
    static_set: int = 0
    static_px: int = 0
    ms: list = dataclasses.field(default_factory=list)

    def add(self, mask: np.ndarray, boxes: Sequence[tuple[float, float, float, float]], static: np.ndarray) -> None:
        """One frame: ``mask`` (set where > 0), the moving ``xyxy`` boxes in its pixels, the static pixels (bool).

        The cover is :func:`pipeline.scoring.box_coverage`, the mask-quality stage's measure; a box without pixels in
        the frame is not counted, as there."""
        m = mask > 0
        cov = box_coverage(m, np.asarray(boxes, np.float64).reshape(-1, 4))
        cov = cov[~np.isnan(cov)]
        self.boxes += int(cov.size)
        self.covered += int(np.count_nonzero(cov >= COVER))
        self.static_set += int(np.count_nonzero(m & static))
        self.static_px += int(np.count_nonzero(static))

    def summary(self) -> dict[str, Any]:
        return {"cover30": self.covered / self.boxes if self.boxes else float("nan"),
                "false_background": self.static_set / self.static_px if self.static_px else float("nan"),
                "boxes": self.boxes, "ms": float(np.median(self.ms)) if self.ms else None}


def _ibox(x0: float, y0: float, x1: float, y1: float, shape: tuple[int, int]) -> tuple[int, int, int, int]:
    return (max(0, int(np.floor(x0))), max(0, int(np.floor(y0))), min(shape[1], int(np.ceil(x1))),
            min(shape[0], int(np.ceil(y1))))


def _static(shape: tuple[int, int], boxes: list[tuple[float, float, float, float]]) -> np.ndarray:
    moving = np.zeros(shape, bool)
    for x0, y0, x1, y1 in boxes:
        a, b, c, d = _ibox(x0 - BOX_MARGIN, y0 - BOX_MARGIN, x1 + BOX_MARGIN, y1 + BOX_MARGIN, shape)
        moving[b:d, a:c] = True
    return ~moving


class _Timed:
    """Wraps every kind's function to time it (the front end calls them; the wrapper only measures)."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self.names = names
        self.ms: dict[str, list[float]] = {n: [] for n in names}
        self._orig: dict[str, K.MaskKind] = {}

    def __enter__(self) -> "_Timed":
        for n in self.names:
            kind = K.REGISTRY[n]
            self._orig[n] = kind

            def fn(x: K.KindInputs, c: Mapping[str, Any], _f: K.KindFn = kind.fn, _n: str = n) -> np.ndarray:
                _ = (x.d_s, x.d_l, x.diff_warm)  # the shared inputs, computed on first use, are not the kind's time
                t0 = time.perf_counter()
                out = _f(x, c)
                self.ms[_n].append(1000.0 * (time.perf_counter() - t0))
                return out

            K.REGISTRY[n] = dataclasses.replace(kind, fn=fn)
        return self

    def __exit__(self, *exc: Any) -> None:
        K.REGISTRY.update(self._orig)


# ------------------------------------------------------------------------------------------ sources
def _kinds_params(cfg: Any, names: tuple[str, ...]) -> K.KindsParams:
    from pipeline.frontend_config import kinds_params

    base = kinds_params(cfg)
    return K.KindsParams(names, dict(base.params), base.warmup)


def _offline(cfg: Any, kp: K.KindsParams, stream: str) -> Any:
    from pipeline.frontend_config import frontend_params
    from pipeline.motion import build_frontend

    return build_frontend(dataclasses.replace(frontend_params(cfg, "offline"), kinds=kp), "offline", stream)


def run_synthetic(cfg: Any, names: tuple[str, ...], max_sequences: Optional[int] = None) -> dict[str, Any]:
    """Every kind of ``names`` on the demo's synthetic sequences (``synth.*``), offline front end, every frame."""
    from pipeline.scene import SynthParams, sequence_name, sequence_seed, synthesize_sequence

    p = SynthParams.from_mapping(cfg.synth)
    seed = int(cfg.synth.seed)
    long = int(cfg.masks.intervals.long)
    kp = _kinds_params(cfg, names)
    scores = {n: {"all": Score(), "steady": Score(), "warmup": Score()} for n in names}
    jobs = [(split, i) for split, n in (("train", int(cfg.synth.train_sequences)),
                                        ("val", int(cfg.synth.val_sequences))) for i in range(n)]
    jobs = jobs[:max_sequences] if max_sequences else jobs
    with _Timed(names) as timed:
        for split, i in jobs:
            seq = synthesize_sequence(p, sequence_seed(seed, split, i), name=sequence_name(split, i))
            log.info("mask kinds: synthetic %s (%d frames)", seq.name, len(seq.frames))
            fe = _offline(cfg, kp, f"{split}/{seq.name}")
            for t, frame in enumerate(seq.frames, start=1):
                res = fe.push(frame, t)
                shape = frame.shape[:2]
                targets = [(o.box[0], o.box[1], o.box[0] + o.box[2], o.box[1] + o.box[3])
                           for o in seq.moving.get(t, []) if o.box is not None and o.kind == "target"
                           and o.visible >= 0.5]
                near = [(o.box[0], o.box[1], o.box[0] + o.box[2], o.box[1] + o.box[3]) for k in range(long + 1)
                        for o in seq.moving.get(t - k, []) if o.box is not None]
                static = _static(shape, near)
                for n in names:
                    for part in ("all", "steady" if t > long else "warmup"):
                        scores[n][part].add(res.masks[n], targets, static)
    for n in names:
        scores[n]["all"].ms = timed.ms[n]
    return {n: {part: s.summary() for part, s in v.items()} for n, v in scores.items()} | {
        "setup": {"sequences": [f"{s}/{i}" for s, i in jobs], "frames_per_sequence": p.frames,
                  "frame_size": [p.width, p.height], "source": "synth.* of params.yaml (pipeline.scene)"}}


def run_real_texture(cfg: Any, names: tuple[str, ...], sequences: int, frames: int) -> dict[str, Any]:
    """Every kind of ``names`` on the real-texture sequences: offline front end and true homographies."""
    from pipeline.bench import real_texture as rt
    from pipeline.frontend_config import frontend_params
    from pipeline.motion.gmc import HomographyResult, processing_size, resize_to, to_gray, upscale_mask
    from pipeline.scene import sequence_seed

    planes, vehicles, why = rt.load_inputs()
    if why:
        return {"skipped": why}
    p = frontend_params(cfg, "offline")
    kp = _kinds_params(cfg, names)
    size = (rt.DEFAULTS["height"], rt.DEFAULTS["width"])
    out: dict[str, Any] = {}
    srcs = {"real_texture": {n: {"steady": Score(), "warmup": Score()} for n in names},
            "real_texture_true_h": {n: {"steady": Score(), "warmup": Score()} for n in names}}
    with _Timed(names) as timed:
        for i, (pname, plane) in enumerate(rt.pick_planes(planes, sequences)):
            seq = rt.make_sequence(plane, vehicles, frames, size, rt.DEFAULTS["movers"],
                                   sequence_seed(rt.DEFAULTS["seed"], "real_texture", i), pname)
            log.info("mask kinds: real texture %d/%d (%s)", i + 1, sequences, pname)
            fe = _offline(cfg, kp, f"real_texture/{i}")
            g = [to_gray(f) for f in seq.frames]
            h, w = g[0].shape
            ps = processing_size(h, w, p.max_side)
            S = np.diag([ps[1] / w, ps[0] / h, 1.0])
            small = [resize_to(x, ps) for x in g]
            for t, frame in enumerate(seq.frames, start=1):
                res = fe.push(frame, t)
                if t == 1:
                    continue

                def pair(k: int, t: int = t) -> Optional[tuple[np.ndarray, HomographyResult]]:
                    if t - k < 1:
                        return None
                    H = S @ seq.H(t, k) @ np.linalg.inv(S)
                    return small[t - 1 - k], HomographyResult(H / H[2, 2], True, 0, 0, 0.0, "")

                warm = K.warm_pair(pair, p.short, p.long)
                true = K.kinds_from_pairs(small[t - 1], pair(p.short), pair(p.long), p.mask, kp,
                                          warm).map(lambda m: upscale_mask(m, (h, w)))
                targets = [tr.box for tr in seq.truth[t] if tr.visible and rt.speed_bin(tr.speed) is not None]
                static = _static((h, w), [tr.box for k in range(p.long + 1) for tr in seq.truth.get(t - k, [])])
                part = "steady" if t > p.long else "warmup"
                for n in names:
                    srcs["real_texture"][n][part].add(res.masks[n], targets, static)
                    srcs["real_texture_true_h"][n][part].add(true[n], targets, static)
    for src, by in srcs.items():
        out[src] = {n: {part: s.summary() for part, s in v.items()} for n, v in by.items()}
    for n in names:  # the front end's calls and the true-H calls alternate; both are the same function
        out["real_texture"][n]["steady"]["ms"] = float(np.median(timed.ms[n])) if timed.ms[n] else None
    out["setup"] = {"sequences": sequences, "frames": frames, "frame_size": [size[1], size[0]],
                    "processing_max_side": p.max_side}
    return out


# ------------------------------------------------------------------------------------------ the verdict
def judge(doc: dict[str, Any], names: tuple[str, ...]) -> dict[str, Any]:
    """Ratios to the AND per kind and source, and the goal per kind (met / not met)."""
    rows: dict[str, Any] = {}
    for n in names:
        r: dict[str, Any] = {}
        for src, part, goal in (("synthetic", "all", GOAL_SYNTH), ("real_texture", "steady", GOAL_REAL),
                                ("real_texture_true_h", "steady", None)):
            d = doc.get(src, {})
            if n not in d or REFERENCE not in d:
                continue
            a, ref = d[n][part], d[REFERENCE][part]
            cov = a["cover30"] / ref["cover30"] if ref["cover30"] else float("inf")
            fb = a["false_background"] / ref["false_background"] if ref["false_background"] else (
                1.0 if a["false_background"] == 0 else float("inf"))
            r[src] = {"cover_ratio": cov, "false_background_ratio": fb, "goal_cover": goal,
                      "met": None if goal is None else bool(cov >= goal and fb <= GOAL_FALSE_BG)}
        met = [v["met"] for v in r.values() if v["met"] is not None]
        r["all_met"] = bool(met) and all(met) and len(met) == 2
        rows[n] = r
    return rows


def bench_kinds(cfg: Any, sequences: Optional[int] = None, frames: Optional[int] = None,
                synthetic_sequences: Optional[int] = None, candidates: bool = True) -> dict[str, Any]:
    """The benchmark: every registered kind (and the candidate fusions) on the three sources, and the verdict."""
    from pipeline.bench import real_texture as rt
    from pipeline.motion import single_thread_opencv

    single_thread_opencv()
    t0 = time.perf_counter()
    with candidates_registered(CANDIDATES if candidates else {}) as cands:
        names = K.KINDS + cands
        doc: dict[str, Any] = {"kinds": {n: K.REGISTRY[n].doc for n in names}, "registered": list(K.KINDS),
                               "warmup": str(cfg.masks.warmup),
                               "kind_params": {n: _kinds_params(cfg, names).config(n) for n in names}}
        doc["synthetic"] = run_synthetic(cfg, names, synthetic_sequences)
        doc.update(run_real_texture(cfg, names, rt.DEFAULTS["sequences"] if sequences is None else int(sequences),
                                    rt.DEFAULTS["frames"] if frames is None else int(frames)))
        doc["real_texture_setup"] = doc.pop("setup", {})
    doc["verdict"] = judge(doc, names)
    doc["seconds"] = time.perf_counter() - t0
    return doc


def _f(v: Any, spec: str) -> str:
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return "n/a"
    if isinstance(v, float) and np.isinf(v):
        return "inf"
    return format(v, spec)


def markdown(doc: dict[str, Any]) -> list[str]:
    """The mask-kinds section of motion.md: one row per kind, the goal marked met / not met."""
    L = ["## Mask kinds", ""]
    if "verdict" not in doc:
        return L + [f"Skipped: {doc.get('skipped', 'not run')}"]
    syn, real, true = doc.get("synthetic", {}), doc.get("real_texture", {}), doc.get("real_texture_true_h", {})
    st = syn.get("setup", {})
    L += [f"Measured {doc.get('date', '')} on {doc.get('machine', 'this machine')}; the ms are the kind's own compute "
          "per frame (median), comparable within this run only. Offline front end (SIFT, independent matching: "
          f"the training masks), warm-up `{doc.get('warmup')}`. Cover30: share of moving boxes with >= 30 % of their "
          "pixels set; false bg: set pixels outside every mover's box at t..t-5 (grown 7 px) / those pixels; ratios "
          "to the paper's AND (`dual`) of the same source. Synthetic: the demo's synth profile "
          f"({len(st.get('sequences', []))} sequences x {st.get('frames_per_sequence')} frames "
          f"{st.get('frame_size', ['?', '?'])[0]}x{st.get('frame_size', ['?', '?'])[1]}), every frame. Real texture: "
          f"{doc.get('real_texture_setup', {}).get('sequences', '?')} sequences x "
          f"{doc.get('real_texture_setup', {}).get('frames', '?')} "
          "frames of pipeline.bench.real_texture, frames with a t-5 reference (warm-up frames 2-5 in the last "
          "columns). Goal: false bg <= 2x the AND's with cover30 >= 2x the AND's (synthetic) and >= 1.5x (real "
          "texture).", "",
          "| kind | synthetic cover30 (x AND) | false bg (x AND) | real texture cover30 (x AND) | false bg (x AND) | "
          "true H cover30 (x AND) | false bg (x AND) | real warm-up cover30 | ms | goal |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for n, v in doc["verdict"].items():
        def cell(src: dict, part: str, key: str, ratio_key: str, vsrc: str) -> str:
            if n not in src:
                return "n/a"
            val = src[n][part][key]
            rr = v.get(vsrc, {}).get(ratio_key)
            return f"{_f(val, '.3f' if key == 'cover30' else '.2e')} ({_f(rr, '.2f')}x)"

        reg = "" if n in doc.get("registered", []) else " (candidate)"
        if n == REFERENCE:
            verdict = "reference (the paper's AND)"
        elif n in ("short", "long"):
            verdict = "(Algorithm 1's single intervals)"
        else:
            miss = [s for s in ("synthetic", "real_texture") if v.get(s, {}).get("met") is False]
            verdict = "**met**" if v["all_met"] else "not met (" + ", ".join(miss) + ")"
        L.append(f"| `{n}`{reg} | {cell(syn, 'all', 'cover30', 'cover_ratio', 'synthetic')} | "
                 f"{cell(syn, 'all', 'false_background', 'false_background_ratio', 'synthetic')} | "
                 f"{cell(real, 'steady', 'cover30', 'cover_ratio', 'real_texture')} | "
                 f"{cell(real, 'steady', 'false_background', 'false_background_ratio', 'real_texture')} | "
                 f"{cell(true, 'steady', 'cover30', 'cover_ratio', 'real_texture_true_h')} | "
                 f"{cell(true, 'steady', 'false_background', 'false_background_ratio', 'real_texture_true_h')} | "
                 f"{_f(real.get(n, {}).get('warmup', {}).get('cover30'), '.3f')} | "
                 f"{_f(syn.get(n, {}).get('all', {}).get('ms'), '.2f')} | {verdict} |")
    L += ["", "Kinds: " + "; ".join(f"`{n}`: {d}" for n, d in doc["kinds"].items()) + "."]
    if doc.get("note"):
        L += ["", doc["note"]]
    return L
