"""The synthetic drone video generator: pure functions and dataclasses, no files (``pipeline.synth`` writes them).

Each frame is a perspective view of a large planar ground texture (fields, roads with lane markings, sidewalks,
buildings, a parking lot, tree canopies, multi-scale noise) through a per-frame ground->image homography: smooth
drift, slow yaw, slight zoom and perspective tilt, plus a few pixels of high-frequency jitter. Targets of the VisDrone
classes are drawn into the ground plane before the warp, so they undergo the camera motion too. Canopies occlude
targets for a few frames; a parking lot is annotated as an ignored region (category 0) and a few moving non-class
objects as category 11.

In-memory use (tests, benchmarks): :func:`synthesize_sequence`.
"""
from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import cv2
import numpy as np
from omegaconf import DictConfig, OmegaConf

from pipeline.config import ConfigError

CATEGORY_NAMES: dict[int, str] = {
    0: "ignored regions", 1: "pedestrian", 2: "people", 3: "bicycle", 4: "car", 5: "van", 6: "truck",
    7: "tricycle", 8: "awning-tricycle", 9: "bus", 10: "motor", 11: "others",
}
SPLITS: tuple[str, ...] = ("train", "val")
HOMOGRAPHY_CONVENTION = "H maps pixel coordinates of frame t-1 onto frame t"
MIN_VISIBLE = 0.05  # below this visible fraction an object counts as fully hidden: no annotation row


# Per class: sampling weight, size and speed as fractions of the log ranges synth.target_size / synth.speed,
# and where it lives ("lane": any lane, "outer": outer lanes, "walk": sidewalks or fields). The weights are VisDrone's
# class shares (279,556 labelled boxes of 13 VisDrone2019-MOT test-dev sequences: pedestrian 36 %, car 30 %, people
# 12 %, motor 9 %, truck 4 %, van 4 %, tricycle 2 %, awning-tricycle 1 %, bicycle 1 %, bus 0.5 %); the classes in play
# are ``synth.classes``. Static targets and clutter are sampled from this very table, so appearance is no cue to
# motion.
_CLASSES: dict[int, tuple[float, tuple[float, float], tuple[float, float], str]] = {
    1: (0.36, (0.00, 0.15), (0.00, 0.35), "walk"),
    2: (0.12, (0.00, 0.15), (0.00, 0.30), "walk"),
    3: (0.01, (0.15, 0.35), (0.20, 0.55), "outer"),
    4: (0.30, (0.42, 0.60), (0.25, 1.00), "lane"),
    5: (0.04, (0.50, 0.68), (0.25, 0.95), "lane"),
    6: (0.04, (0.68, 0.90), (0.20, 0.80), "lane"),
    7: (0.02, (0.25, 0.42), (0.20, 0.60), "outer"),
    8: (0.01, (0.25, 0.42), (0.20, 0.60), "outer"),
    9: (0.005, (0.82, 1.00), (0.20, 0.80), "lane"),
    10: (0.09, (0.12, 0.30), (0.30, 0.90), "outer"),
}
_OTHER = (0.0, (0.10, 0.40), (0.00, 0.50), "walk")  # category 11: carts and animals

_VEHICLE = [(230, 230, 230), (190, 190, 195), (40, 40, 45), (120, 120, 125), (45, 45, 175), (150, 90, 40),
            (95, 55, 30), (40, 185, 215), (60, 125, 55), (155, 185, 205)]
_SHIRT = [(40, 40, 40), (205, 205, 205), (60, 60, 160), (150, 80, 50), (50, 130, 60), (40, 160, 200),
          (120, 60, 120), (90, 110, 130)]
_HAIR = [(20, 20, 25), (30, 45, 70), (60, 80, 110), (140, 150, 160)]
_CARGO = [(200, 200, 200), (150, 150, 150), (140, 80, 40), (60, 110, 60), (60, 100, 150), (40, 40, 120)]
_AWNING = [(170, 90, 30), (40, 40, 170), (50, 140, 50), (40, 130, 220), (160, 160, 40)]
_FIELD = [(50, 125, 70), (40, 95, 55), (70, 105, 130), (85, 165, 190), (60, 140, 110), (90, 120, 120)]
_ROOF = [(60, 60, 150), (70, 90, 160), (120, 120, 125), (160, 160, 160), (130, 100, 70), (80, 80, 85)]
_GLASS = (55, 45, 40)

_SHIFT = 4  # sub-pixel polygon vertices (1/16 px): a target moving 0.3 px/frame must really move
_ONE = 1 << _SHIFT


# ----------------------------------------------------------------------------------------------- public types
@dataclass(frozen=True)
class SynthParams:
    """The generator's parameters (the ``synth`` config group without seed, out_dir and sequence counts)."""

    width: int
    height: int
    frames: int
    targets: tuple[int, int]
    clutter: tuple[int, int]
    target_size: tuple[float, float]
    speed: tuple[float, float]
    jpeg_quality: int = 90
    noise_sigma: float = 2.0
    flicker: float = 0.04
    jitter_px: float = 2.0
    classes: tuple[int, ...] = tuple(range(1, 11))  # VisDrone categories that targets and clutter are drawn from
    static_targets: tuple[int, int] = (0, 0)  # labelled static targets per sequence (parked, standing)
    motion_blur: float = 0.0  # exposure as a fraction of the frame interval: movers are smeared along their path
    low_contrast: float = 0.0  # fraction of objects (targets, static targets, clutter alike) rendered faded

    @classmethod
    def from_mapping(cls, params: Mapping[str, Any]) -> "SynthParams":
        """Validate ``params`` (a ``synth`` section: DictConfig or dict; extra keys are ignored)."""
        if isinstance(params, SynthParams):
            return params
        if isinstance(params, DictConfig):
            params = OmegaConf.to_container(params, resolve=True)  # type: ignore[assignment]
        missing = [k for k in ("width", "height", "frames", "targets", "clutter", "target_size", "speed")
                   if k not in params]
        if missing:
            raise ConfigError(f"synth: missing keys {missing}")

        def pair(key: str, kind: type) -> tuple:
            v = params[key]
            if not isinstance(v, Sequence) or isinstance(v, str) or len(v) != 2:
                raise ConfigError(f"synth.{key}: expected [min, max], got {v!r}")
            lo, hi = kind(v[0]), kind(v[1])
            if not 0 <= lo <= hi:
                raise ConfigError(f"synth.{key}: expected 0 <= min <= max, got {list(v)}")
            return lo, hi

        p = cls(
            width=int(params["width"]), height=int(params["height"]), frames=int(params["frames"]),
            targets=pair("targets", int), clutter=pair("clutter", int),
            target_size=pair("target_size", float), speed=pair("speed", float),
            jpeg_quality=int(params.get("jpeg_quality", 90)), noise_sigma=float(params.get("noise_sigma", 2.0)),
            flicker=float(params.get("flicker", 0.04)), jitter_px=float(params.get("jitter_px", 2.0)),
            classes=tuple(int(c) for c in params.get("classes", range(1, 11))),
            static_targets=pair("static_targets", int) if "static_targets" in params else (0, 0),
            motion_blur=float(params.get("motion_blur", 0.0)), low_contrast=float(params.get("low_contrast", 0.0)),
        )
        if p.width < 32 or p.height < 32:
            raise ConfigError(f"synth.width/height: at least 32x32, got {p.width}x{p.height}")
        if not p.classes or any(c not in _CLASSES for c in p.classes):
            raise ConfigError(f"synth.classes: a non-empty list of VisDrone categories 1..10, got {list(p.classes)}")
        if p.frames < 1:
            raise ConfigError(f"synth.frames: at least 1, got {p.frames}")
        if p.target_size[0] < 2:
            raise ConfigError(f"synth.target_size: min at least 2 px, got {p.target_size[0]}")
        if p.speed[0] <= 0:
            raise ConfigError(f"synth.speed: min must be > 0 (targets always move), got {p.speed[0]}")
        if not 1 <= p.jpeg_quality <= 100:
            raise ConfigError(f"synth.jpeg_quality: 1..100, got {p.jpeg_quality}")
        if p.noise_sigma < 0 or p.jitter_px < 0 or not 0 <= p.flicker < 1:
            raise ConfigError("synth.noise_sigma/jitter_px must be >= 0 and synth.flicker in [0, 1)")
        if not 0 <= p.motion_blur <= 1:
            raise ConfigError(f"synth.motion_blur: an exposure fraction in [0, 1], got {p.motion_blur}")
        if not 0 <= p.low_contrast <= 1:
            raise ConfigError(f"synth.low_contrast: a fraction in [0, 1], got {p.low_contrast}")
        return p


@dataclass(frozen=True)
class ObjectBox:
    """Ground truth of one object in one frame, including what the annotation file does not say.

    ``box`` is the bounding box (left, top, width, height, float pixels) of the warped outline clipped to the image,
    None when out of view; ``full_box`` is the unclipped one. ``visible`` is the fraction of the outline not under an
    occluder. ``annotated`` says whether an annotation row was written for it in this frame. ``speed`` is the
    ground-plane speed in px/frame (0 for clutter); ``ground_xy`` / ``image_xy`` the centre in ground / image pixels.
    """

    frame: int
    object_id: int
    category: int
    kind: str  # "target" (moving, labelled), "static" (labelled), "other" (category 11), "clutter" (unlabelled)
    box: tuple[float, float, float, float] | None
    full_box: tuple[float, float, float, float]
    visible: float
    truncated: bool
    annotated: bool
    speed: float
    ground_xy: tuple[float, float]
    image_xy: tuple[float, float]


@dataclass
class SyntheticSequence:
    """One generated sequence. Frame ``t`` (VisDrone numbering, 1..T) is ``frames[t - 1]``.

    ``frames`` are BGR uint8 images exactly as decoded from ``jpeg`` (the bytes written to disk) when JPEG
    encoding was on. ``rows`` are the annotation rows (10 ints, sorted by frame and id). ``pair_homographies[t]``
    (t >= 2) maps pixels of frame t-1 onto frame t; ``ground_to_image[t - 1]`` is frame t's absolute homography.
    ``moving[t]`` lists every moving object (targets and category 11) in frame t, hidden or out of view included;
    ``statics[t]`` the labelled static targets; ``clutter[t]`` the static unlabelled look-alikes; ``ignored[t]`` the
    ignored-region boxes (ints).
    """

    name: str
    seed: int
    width: int
    height: int
    frames: list[np.ndarray]
    jpeg: list[bytes] | None
    rows: list[tuple[int, ...]]
    pair_homographies: dict[int, np.ndarray]
    ground_to_image: list[np.ndarray]
    moving: dict[int, list[ObjectBox]]
    clutter: dict[int, list[ObjectBox]]
    ignored: dict[int, list[tuple[int, int, int, int]]]
    statics: dict[int, list[ObjectBox]] = field(default_factory=dict)

    @property
    def frame_numbers(self) -> range:
        """VisDrone frame numbers of the sequence (1..T)."""
        return range(1, len(self.frames) + 1)

    def image(self, t: int) -> np.ndarray:
        """The BGR frame number ``t`` (1-based)."""
        return self.frames[t - 1]

    def annotation_text(self) -> str:
        """The annotation file: one ``frame,target_id,left,top,width,height,score,category,truncation,occlusion``
        line per row."""
        return "".join(",".join(str(v) for v in r) + "\n" for r in self.rows)

    def truth_json(self) -> dict[str, Any]:
        """Per labelled target id: category, kind (``target`` moves, ``static`` does not), ``moving`` and its own
        speed in px/frame at frame resolution: the displacement of its centre between frames t-1 and t after the
        camera motion is removed (centre at t-1 mapped by the pair homography), per frame t >= 2."""
        out: dict[str, Any] = {}
        for group in (self.moving, self.statics):
            by_id: dict[int, dict[int, ObjectBox]] = {}
            for t, boxes in group.items():
                for b in boxes:
                    if b.kind in ("target", "static"):
                        by_id.setdefault(b.object_id, {})[t] = b
            for oid, frames in sorted(by_id.items()):
                speeds = {}
                for t in sorted(frames):
                    if t - 1 in frames and t in self.pair_homographies:
                        prev = _project(self.pair_homographies[t], np.array(frames[t - 1].image_xy))[0]
                        speeds[str(t)] = round(float(np.linalg.norm(np.array(frames[t].image_xy) - prev)), 4)
                first = next(iter(frames.values()))
                vals = list(speeds.values())
                out[str(oid)] = {"category": first.category, "kind": first.kind, "moving": first.kind == "target",
                                 "median_speed_px_per_frame": round(float(np.median(vals)), 4) if vals else 0.0,
                                 "speed_px_per_frame": speeds}
        return {"sequence": self.name, "convention": "speed = |centre(t) - H(t, t-1) centre(t-1)| in frame pixels",
                "targets": out}

    def homography_json(self) -> dict[str, Any]:
        """The homography file's content (floats round-trip exactly through JSON)."""
        return {
            "sequence": self.name,
            "convention": HOMOGRAPHY_CONVENTION,
            "pairs": [{"frame": t, "H": self.pair_homographies[t].tolist()} for t in sorted(self.pair_homographies)],
        }


# ------------------------------------------------------------------------------------------------ seeds, names
def sequence_seed(seed: int, split: str, index: int) -> int:
    """Seed of sequence ``index`` of ``split``: independent streams per (seed, split, index), stable across runs
    (crc32 of the split name, never Python's salted ``hash``)."""
    ss = np.random.SeedSequence([int(seed) % (1 << 63), zlib.crc32(split.encode("utf-8")), int(index)])
    return int(ss.generate_state(1, np.uint64)[0])


def sequence_name(split: str, index: int) -> str:
    """``synth_<split>_<index:03d>``."""
    return f"synth_{split}_{index:03d}"


# ------------------------------------------------------------------------------------------- geometry helpers
def _project(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    pts = np.asarray(pts, np.float64).reshape(-1, 2)
    ph = np.hstack([pts, np.ones((len(pts), 1))]) @ H.T
    return ph[:, :2] / ph[:, 2:3]


def _rot2(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def _t3(x: float, y: float) -> np.ndarray:
    return np.array([[1.0, 0.0, x], [0.0, 1.0, y], [0.0, 0.0, 1.0]])


def _rect(x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], np.float64)


def _ellipse(cx: float, cy: float, rx: float, ry: float, n: int = 16) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([cx + rx * np.cos(a), cy + ry * np.sin(a)], 1)


def _rrect(cx: float, length: float, width: float, r: float, n: int = 3) -> np.ndarray:
    """Rounded rectangle centred at (cx, 0), ``length`` along x."""
    r = min(r, length / 2, width / 2)
    hx, hy = length / 2 - r, width / 2 - r
    pts = []
    for (sx, sy), a0 in (((1, 1), 0.0), ((-1, 1), 90.0), ((-1, -1), 180.0), ((1, -1), 270.0)):
        for k in range(n + 1):
            a = math.radians(a0 + 90.0 * k / n)
            pts.append((cx + sx * hx + r * math.cos(a), sy * hy + r * math.sin(a)))
    return np.array(pts)


def _fill(img: np.ndarray, poly: np.ndarray, color: Any, aa: bool = True) -> None:
    pts = np.round(np.asarray(poly) * _ONE).astype(np.int32)
    cv2.fillPoly(img, [pts], color, lineType=cv2.LINE_AA if aa else cv2.LINE_8, shift=_SHIFT)


def _roi(pts: np.ndarray, shape: tuple[int, ...], pad: int = 2) -> tuple[int, int, int, int] | None:
    x0 = max(int(math.floor(pts[:, 0].min())) - pad, 0)
    y0 = max(int(math.floor(pts[:, 1].min())) - pad, 0)
    x1 = min(int(math.ceil(pts[:, 0].max())) + pad + 1, shape[1])
    y1 = min(int(math.ceil(pts[:, 1].max())) + pad + 1, shape[0])
    return None if x1 <= x0 or y1 <= y0 else (y0, y1, x0, x1)


def _jit(rng: np.random.Generator, color: Sequence[float], s: float = 10.0) -> tuple[float, float, float]:
    c = np.clip(np.asarray(color, np.float64) + rng.normal(0, s, 3), 0, 255)
    return (float(c[0]), float(c[1]), float(c[2]))


def _shade(color: Sequence[float], k: float, add: float = 0.0) -> tuple[float, float, float]:
    c = np.clip(np.asarray(color, np.float64) * k + add, 0, 255)
    return (float(c[0]), float(c[1]), float(c[2]))


def _value_noise(rng: np.random.Generator, h: int, w: int, cell: float) -> np.ndarray:
    """Smooth noise in [-1, 1] with features of about ``cell`` pixels."""
    cell = max(1, int(round(cell)))
    gh, gw = h // cell + 3, w // cell + 3
    g = rng.random((gh, gw), dtype=np.float32) * 2 - 1
    return cv2.resize(g, (gw * cell, gh * cell), interpolation=cv2.INTER_CUBIC)[:h, :w]


def _log_frac(lo: float, hi: float, f: float) -> float:
    return math.exp(math.log(lo) + f * (math.log(hi) - math.log(lo))) if lo > 0 else lo + f * (hi - lo)


# ----------------------------------------------------------------------------------------------------- sprites
@dataclass
class _Sprite:
    outline: np.ndarray  # local coords, x along the heading; box, occlusion and shadow use it
    layers: list[tuple[np.ndarray, tuple[float, float, float]]]


def _sprite(rng: np.random.Generator, cat: int, L: float) -> _Sprite:
    """Top view of an object of category ``cat`` whose long side is ``L`` pixels (local frame, x forward)."""
    pick = lambda pal: _jit(rng, pal[int(rng.integers(len(pal)))])  # noqa: E731
    lay: list[tuple[np.ndarray, tuple[float, float, float]]] = []
    if cat in (1, 2):  # humans: shoulders are the long side (across the heading)
        shirt, hair = pick(_SHIRT), pick(_HAIR)
        if cat == 1:
            out = _ellipse(0, 0, 0.3 * L, 0.5 * L, 12)
            lay = [(out, shirt), (_ellipse(0.03 * L, 0, 0.2 * L, 0.2 * L, 10), hair)]
        else:  # sitting / crouching people: body and legs
            out = _ellipse(0, 0, 0.5 * L, 0.36 * L, 12)
            lay = [(out, _shade(shirt, 0.7)), (_ellipse(-0.12 * L, 0, 0.3 * L, 0.34 * L, 12), shirt),
                   (_ellipse(-0.15 * L, 0, 0.17 * L, 0.17 * L, 10), hair)]
        return _Sprite(out, lay)
    if cat == 3:
        B = L * rng.uniform(0.28, 0.34)
        out = _ellipse(0, 0, 0.5 * L, 0.5 * B, 12)
        lay = [(out, _jit(rng, (45, 45, 50))), (_ellipse(-0.05 * L, 0, 0.18 * L, 0.48 * B, 10), pick(_SHIRT)),
               (_ellipse(0.02 * L, 0, 0.12 * L, 0.36 * B, 8), pick(_HAIR))]
        return _Sprite(out, lay)
    if cat == 10:
        B = L * rng.uniform(0.3, 0.38)
        out = _rrect(0, L, B, 0.4 * B)
        lay = [(out, _shade(pick(_VEHICLE), 0.6)), (_ellipse(-0.06 * L, 0, 0.2 * L, 0.48 * B, 10), pick(_SHIRT)),
               (_ellipse(0.08 * L, 0, 0.13 * L, 0.36 * B, 8), pick(_VEHICLE))]
        return _Sprite(out, lay)
    if cat == 4:
        B = L * rng.uniform(0.42, 0.5)
        body = pick(_VEHICLE)
        out = _rrect(0, L, B, 0.22 * B)
        lay = [(out, body),
               (np.array([[0.1 * L, -0.42 * B], [0.28 * L, -0.36 * B], [0.28 * L, 0.36 * B], [0.1 * L, 0.42 * B]]), _GLASS),
               (np.array([[-0.36 * L, -0.36 * B], [-0.26 * L, -0.4 * B], [-0.26 * L, 0.4 * B], [-0.36 * L, 0.36 * B]]), _GLASS),
               (_rrect(-0.08 * L, 0.34 * L, 0.78 * B, 0.15 * B), _shade(body, 0.85, 15))]
        return _Sprite(out, lay)
    if cat == 5:
        B = L * rng.uniform(0.42, 0.48)
        body = pick(_VEHICLE)
        out = _rrect(0, L, B, 0.12 * B)
        lay = [(out, body), (_rect(0.3 * L, 0.42 * L, -0.42 * B, 0.42 * B), _GLASS),
               (_rrect(-0.08 * L, 0.66 * L, 0.84 * B, 0.08 * B), _shade(body, 0.9, 20))]
        return _Sprite(out, lay)
    if cat == 6:
        B = L * rng.uniform(0.33, 0.4)
        cargo, cab = pick(_CARGO), pick(_VEHICLE)
        out = _rect(-0.5 * L, 0.5 * L, -0.5 * B, 0.5 * B)
        lay = [(out, cargo), (_rect(0.25 * L, 0.29 * L, -0.5 * B, 0.5 * B), (30.0, 30.0, 30.0)),
               (_rrect(0.395 * L, 0.21 * L, B, 0.1 * B), cab), (_rect(0.43 * L, 0.48 * L, -0.42 * B, 0.42 * B), _GLASS)]
        for x in (-0.3, -0.05):
            lay.append((_rect(x * L, (x + 0.03) * L, -0.5 * B, 0.5 * B), _shade(cargo, 0.8)))
        return _Sprite(out, lay)
    if cat == 9:
        B = L * rng.uniform(0.27, 0.32)
        body = pick(_VEHICLE)
        out = _rrect(0, L, B, 0.1 * B)
        lay = [(out, body), (_rect(-0.46 * L, 0.44 * L, -0.38 * B, 0.38 * B), _shade(body, 0.9, 25)),
               (_rect(-0.2 * L, -0.08 * L, -0.25 * B, 0.25 * B), (120.0, 120.0, 125.0)),
               (_rect(0.1 * L, 0.2 * L, -0.25 * B, 0.25 * B), (120.0, 120.0, 125.0)),
               (_rect(0.45 * L, 0.5 * L, -0.4 * B, 0.4 * B), _GLASS)]
        return _Sprite(out, lay)
    if cat == 7:
        B = L * rng.uniform(0.5, 0.6)
        bed = pick(_CARGO)
        out = _rrect(0, L, B, 0.15 * B)
        lay = [(out, bed), (_rect(-0.45 * L, 0.05 * L, -0.4 * B, 0.4 * B), _shade(bed, 0.7)),
               (_rrect(0.3 * L, 0.38 * L, 0.7 * B, 0.2 * B), pick(_VEHICLE)),
               (_ellipse(0.25 * L, 0, 0.12 * L, 0.12 * L, 8), pick(_HAIR))]
        return _Sprite(out, lay)
    if cat == 8:
        B = L * rng.uniform(0.5, 0.6)
        awn = pick(_AWNING)
        out = _rrect(0, L, B, 0.15 * B)
        lay = [(out, awn)]
        for y in (-0.25, 0.05):
            lay.append((_rect(-0.45 * L, 0.38 * L, y * B, (y + 0.15) * B), _shade(awn, 1.1, 30)))
        lay.append((_rect(0.4 * L, 0.5 * L, -0.2 * B, 0.2 * B), (40.0, 40.0, 45.0)))
        return _Sprite(out, lay)
    # category 11: hand carts and animals, moving but of no VisDrone class
    if rng.random() < 0.5:
        B = 0.5 * L
        wood = _jit(rng, (60, 100, 140), 15)
        out = _rect(-0.5 * L, 0.5 * L, -0.5 * B, 0.5 * B)
        lay = [(out, wood), (_rect(-0.45 * L, 0.15 * L, -0.4 * B, 0.4 * B), _shade(wood, 0.7)),
               (_rect(0.15 * L, 0.5 * L, -0.08 * B, 0.08 * B), (40.0, 40.0, 40.0))]
    else:
        fur = _jit(rng, [(40, 60, 90), (30, 30, 30), (200, 200, 200), (60, 110, 150)][int(rng.integers(4))], 10)
        out = _ellipse(0, 0, 0.5 * L, 0.22 * L, 14)
        lay = [(_ellipse(-0.1 * L, 0, 0.4 * L, 0.2 * L, 14), fur), (_ellipse(0.38 * L, 0, 0.12 * L, 0.1 * L, 8), _shade(fur, 0.8))]
    return _Sprite(out, lay)


def _draw_sprite(img: np.ndarray, sp: _Sprite, heading: float, pos: np.ndarray, shadow: np.ndarray
                 ) -> tuple[int, int, int, int] | None:
    """Draw the shadow, then the sprite's layers, into ``img`` (ground); returns the touched ROI."""
    R = _rot2(heading)
    outline = sp.outline @ R.T + pos
    sh = outline + shadow
    roi = _roi(np.vstack([outline, sh]), img.shape)
    if roi is None:
        return None
    y0, y1, x0, x1 = roi
    off = np.array([x0, y0], np.float64)
    view = img[y0:y1, x0:x1]
    m = np.zeros(view.shape[:2], np.uint8)
    _fill(m, sh - off, 255)
    # a soft multiplicative shadow: the same for clutter and targets, so it is no cue either
    view[:] = np.clip(view * (1.0 - 0.4 / 255.0 * m[..., None].astype(np.float32)) + 0.5, 0, 255).astype(np.uint8)
    for poly, col in sp.layers:
        _fill(view, poly @ R.T + pos - off, col)
    return roi


def _draw_object(img: np.ndarray, obj: "_Obj", t: int, exposure: float = 0.0) -> tuple[int, int, int, int] | None:
    """Draw ``obj`` as it is in frame ``t``: smeared along its path over ``exposure`` (a fraction of the frame
    interval; the camera integrates the object's motion while the shutter is open) and faded towards the ground
    when ``obj.alpha`` < 1 (a low-contrast object). Returns the touched ROI."""
    direction = np.array([math.cos(obj.heading), math.sin(obj.heading)])
    smear = float(exposure) * float(obj.speed[t])
    n = min(16, max(1, int(math.ceil(smear / 0.25)) + 1)) if smear > 0 else 1
    if n == 1 and obj.alpha >= 1.0:
        return _draw_sprite(img, obj.sprite, obj.heading, obj.pos[t], obj.shadow)
    offsets = np.linspace(-0.5, 0.5, n) * smear if n > 1 else np.zeros(1)
    R = _rot2(obj.heading)
    pts = np.vstack([obj.sprite.outline @ R.T + obj.pos[t] + direction * o + sh for o in (offsets[0], offsets[-1])
                     for sh in (0.0, obj.shadow)])
    roi = _roi(pts, img.shape)
    if roi is None:
        return None
    y0, y1, x0, x1 = roi
    off = np.array([x0, y0], np.float64)
    orig = img[y0:y1, x0:x1].copy()
    acc = np.zeros(orig.shape, np.float32)
    for o in offsets:
        tmp = orig.copy()
        _draw_sprite(tmp, obj.sprite, obj.heading, obj.pos[t] + direction * o - off, obj.shadow)
        acc += tmp
    out = acc / n
    if obj.alpha < 1.0:
        out = orig.astype(np.float32) * (1.0 - obj.alpha) + out * obj.alpha
    img[y0:y1, x0:x1] = np.clip(out + 0.5, 0, 255).astype(np.uint8)
    return roi


# ------------------------------------------------------------------------------------------------------ camera
def _camera(rng: np.random.Generator, p: SynthParams, margin: float) -> tuple[list[np.ndarray], int, int]:
    """Per-frame ground->image homographies and the ground canvas size that covers every view (plus margin)."""
    W, H, T = p.width, p.height, p.frames
    res = min(W / 640.0, H / 360.0)  # the same flight at a higher resolution moves more pixels
    ang = rng.uniform(0, 2 * np.pi)
    d = np.array([math.cos(ang), math.sin(ang)])
    nrm = np.array([-d[1], d[0]])
    spd = rng.uniform(0.4, 2.5) * res
    wob_a, wob_w, wob_ph = rng.uniform(0, 4) * res, rng.uniform(0.05, 0.2), rng.uniform(0, 2 * np.pi)
    yaw0, yaw_rate = rng.uniform(0, 2 * np.pi), math.radians(rng.uniform(-0.3, 0.3))
    z0, za, zw, zph = rng.uniform(0.95, 1.05), rng.uniform(0.01, 0.04), 2 * np.pi / rng.uniform(40, 120), rng.uniform(0, 2 * np.pi)
    tilt0, tilt_a = rng.uniform(-0.05, 0.05, 2), rng.uniform(0, 0.01, 2)
    tw, tph = 2 * np.pi / rng.uniform(40, 120), rng.uniform(0, 2 * np.pi)
    jit = rng.normal(0, p.jitter_px, (T, 2))
    rjit = rng.normal(0, math.radians(0.05), T)
    world = []
    for t in range(T):
        c = d * spd * t + nrm * wob_a * math.sin(wob_w * t + wob_ph)
        yaw = yaw0 + yaw_rate * t + rjit[t]
        z = z0 * (1 + za * math.sin(zw * t + zph))
        tx, ty = tilt0 + tilt_a * math.sin(tw * t + tph)
        P = np.array([[1.0, 0, 0], [0, 1.0, 0], [tx / (W / 2), ty / (H / 2), 1.0]])  # tilt: perspective foreshortening
        RS = np.eye(3)
        RS[:2, :2] = _rot2(yaw) * z
        world.append(_t3(W / 2 + jit[t, 0], H / 2 + jit[t, 1]) @ P @ RS @ _t3(-c[0], -c[1]))
    corners = np.array([[0, 0], [W, 0], [W, H], [0, H]], np.float64)
    foot = np.vstack([_project(np.linalg.inv(M), corners) for M in world])
    x0, y0 = foot.min(0) - margin
    x1, y1 = foot.max(0) + margin
    G = _t3(x0, y0)  # ground pixel (0, 0) sits at the footprint's corner
    return [M @ G for M in world], int(math.ceil(x1 - x0)), int(math.ceil(y1 - y0))


# ------------------------------------------------------------------------------------------------------- scene
@dataclass
class _Road:
    q: np.ndarray
    d: np.ndarray
    lanes: int
    lane_w: float
    side_w: float

    @property
    def n(self) -> np.ndarray:
        return np.array([-self.d[1], self.d[0]])

    @property
    def half(self) -> float:
        return self.lanes * self.lane_w / 2

    def band(self, off0: float, off1: float, s0: float, s1: float) -> np.ndarray:
        n, d, q = self.n, self.d, self.q
        return np.array([q + d * s0 + n * off0, q + d * s1 + n * off0, q + d * s1 + n * off1, q + d * s0 + n * off1])


@dataclass
class _Obj:
    oid: int
    cat: int
    kind: str
    length: float
    sprite: _Sprite
    heading: float
    pos: np.ndarray  # (T, 2) ground centre per frame
    speed: np.ndarray  # (T,) ground speed per frame
    shadow: np.ndarray
    alpha: float = 1.0  # < 1: a faded (low-contrast) object, blended with the ground

    def outline(self, t: int) -> np.ndarray:
        return self.sprite.outline @ _rot2(self.heading).T + self.pos[t]


class _SceneBuilder:
    """Lays out and paints the ground plane and its objects for one sequence."""

    def __init__(self, p: SynthParams, rng: np.random.Generator, Habs: list[np.ndarray], gw: int, gh: int):
        self.p, self.rng, self.Habs, self.gw, self.gh = p, rng, Habs, gw, gh
        self.Hinv = [np.linalg.inv(M) for M in Habs]
        self.T = p.frames
        self.smin, self.smax = p.target_size
        self.lane_w = max(8.0, 0.4 * self.smax)
        self.side_w = 0.5 * self.lane_w
        self.view = min(p.width, p.height)
        sun = rng.uniform(0, 2 * np.pi)
        self.sun = np.array([math.cos(sun), math.sin(sun)])
        self.roads: list[_Road] = []
        self.lot: np.ndarray | None = None
        self.obstacles: list[tuple[np.ndarray, float]] = []  # (centre, radius) of buildings and the lot

    # -- sampling helpers
    def view_point(self, t: int, margin: float = 0.05) -> np.ndarray:
        W, H = self.p.width, self.p.height
        u = self.rng.uniform([margin * W, margin * H], [(1 - margin) * W, (1 - margin) * H])
        return _project(self.Hinv[t], u)[0]

    def in_view(self, g: np.ndarray, t: int, margin: float = 0.0) -> bool:
        x, y = _project(self.Habs[t], g)[0]
        return margin <= x <= self.p.width - margin and margin <= y <= self.p.height - margin

    def on_road(self, g: np.ndarray, extra: float = 0.0) -> bool:
        return any(abs(float((g - r.q) @ r.n)) < r.half + r.side_w + extra for r in self.roads)

    def sample_class(self, other: bool = False) -> tuple[int, float, tuple[float, float], str]:
        if other:
            cat, spec = 11, _OTHER
        else:
            cats = list(self.p.classes)
            w = np.array([_CLASSES[c][0] for c in cats])
            cat = cats[int(self.rng.choice(len(cats), p=w / w.sum()))]
            spec = _CLASSES[cat]
        _, sf, vf, where = spec
        L = _log_frac(self.smin, self.smax, self.rng.uniform(*sf))
        return cat, L, vf, where

    def place(self, where: str, t: int) -> tuple[np.ndarray, np.ndarray]:
        """A ground point in view at frame ``t`` where an object of this kind lives, and its direction of travel."""
        rng = self.rng
        if where == "walk" and (not self.roads or rng.random() < 0.2):
            a = rng.uniform(0, 2 * np.pi)
            return self.view_point(t), np.array([math.cos(a), math.sin(a)])
        for _ in range(50):
            r = self.roads[int(rng.integers(len(self.roads)))]
            if where == "walk":
                sign = 1.0 if rng.random() < 0.5 else -1.0
                off = sign * (r.half + r.side_w * rng.uniform(0.3, 0.7))
                direction = r.d * (1.0 if rng.random() < 0.5 else -1.0)
            else:
                lane = int(rng.integers(r.lanes)) if where == "lane" else (0 if rng.random() < 0.5 else r.lanes - 1)
                off = (lane + 0.5) * r.lane_w - r.half
                if where == "outer":
                    off += np.sign(off) * 0.2 * r.lane_w
                off += rng.normal(0, 0.05 * r.lane_w)
                direction = r.d if off > 0 else -r.d  # one direction per side of the road
            g0 = self.view_point(t)
            s = float((g0 - r.q) @ r.d)
            g = r.q + r.d * s + r.n * off
            if self.in_view(g, t):
                return g, direction
        a = rng.uniform(0, 2 * np.pi)
        return self.view_point(t), np.array([math.cos(a), math.sin(a)])

    def make_obj(self, oid: int, kind: str, cat: int, L: float, vf: tuple[float, float], where: str) -> _Obj:
        rng, T = self.rng, self.T
        t_ref = int(rng.integers(T))
        g, direction = self.place(where, t_ref)
        sprite = _sprite(rng, cat, L)
        heading = math.atan2(direction[1], direction[0])
        shadow = self.sun * (0.12 * L + 1.0)
        if kind in ("clutter", "static"):
            return _Obj(oid, cat, kind, L, sprite, heading, np.repeat(g[None], T, 0), np.zeros(T), shadow)
        vmin, vmax = self.p.speed
        v0 = _log_frac(vmin, vmax, rng.uniform(*vf))
        # gentle speed changes, kept inside [vmin, vmax] so the configured range holds frame by frame
        v = np.clip(v0 * (1 + 0.12 * np.sin(rng.uniform(0.1, 0.5) * np.arange(T) + rng.uniform(0, 2 * np.pi))), vmin, vmax)
        S = np.concatenate([[0.0], np.cumsum(v[1:])])
        pos = g[None] + direction[None] * (S - S[t_ref])[:, None]
        return _Obj(oid, cat, kind, L, sprite, heading, pos, v, shadow)

    def clear_of(self, obj: _Obj, others: list[_Obj], k: float = 0.5) -> bool:
        for o in others:
            dmin = np.min(np.linalg.norm(obj.pos - o.pos, axis=1))
            if dmin < k * (obj.length + o.length) + 1.0:
                return False
        return True

    # -- layout
    def layout_roads(self) -> None:
        rng, T = self.rng, self.T
        area = (self.p.width * self.p.height) / (640.0 * 360.0)
        n = int(rng.integers(2, 4)) + max(0, int(round(math.sqrt(area))) - 1)
        t_mid = T // 2
        base = rng.uniform(0, np.pi)
        for i in range(min(n, 8)):
            ang = base + (rng.uniform(np.pi / 5, 4 * np.pi / 5) if i == 1 else rng.uniform(0, np.pi) if i > 1 else 0.0)
            q = self.view_point(t_mid, 0.2)
            lanes = int(rng.choice([2, 2, 4]))
            self.roads.append(_Road(q, np.array([math.cos(ang), math.sin(ang)]), lanes, self.lane_w, self.side_w))

    def layout_lot(self) -> tuple[np.ndarray, list[tuple[np.ndarray, float]]] | None:
        """A parking lot beside the first road, in view mid-sequence; returns its polygon and slot poses."""
        if not self.roads:
            return None
        rng, t_mid = self.rng, self.T // 2
        car_L = _log_frac(self.smin, self.smax, _CLASSES[5][1][1])
        slot_w, slot_l = 0.75 * car_L * 0.5 + 2, 1.15 * car_L
        k = int(rng.integers(3, 6))
        depth, length = 2 * slot_l + self.lane_w, k * slot_w
        r = self.roads[0]
        for _ in range(30):
            side = 1.0 if rng.random() < 0.5 else -1.0
            g0 = self.view_point(t_mid, 0.15)
            s = float((g0 - r.q) @ r.d)
            off = side * (r.half + r.side_w + 2 + depth / 2)
            c = r.q + r.d * s + r.n * off
            poly = np.array([c + r.d * sx * length / 2 + r.n * sy * depth / 2 for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
            if all(self.in_view(v, t_mid, -0.25 * self.view) for v in poly) and not any(
                    self.on_road(v) for v in poly) and not self.on_road(c):
                break
        else:
            return None
        self.lot = poly
        self.obstacles.append((c, 0.5 * math.hypot(depth, length)))
        slots = []
        for row in (-1, 1):
            for j in range(k):
                sc = c + r.d * ((j + 0.5) * slot_w - length / 2) + r.n * row * (depth / 2 - slot_l / 2)
                slots.append((sc, math.atan2(*(r.n * row)[::-1])))
        self.lot_dirs = (r.d, r.n, slot_w, slot_l)
        return poly, slots

    # -- painting
    def paint_ground(self) -> np.ndarray:
        rng, gw, gh = self.rng, self.gw, self.gh
        img = np.empty((gh, gw, 3), np.uint8)
        img[:] = np.array(_jit(rng, _FIELD[int(rng.integers(len(_FIELD)))]), np.uint8)
        fs = 0.5 * self.view
        for _ in range(int(math.ceil(1.5 * gw * gh / fs ** 2))):  # patchwork of striped fields
            c = rng.uniform([0, 0], [gw, gh])
            a, b = rng.uniform(0.4, 1.2, 2) * fs
            poly = _rect(-a / 2, a / 2, -b / 2, b / 2) @ _rot2(rng.uniform(0, np.pi)).T + c
            roi = _roi(poly, img.shape, 0)
            if roi is None:
                continue
            y0, y1, x0, x1 = roi
            m = np.zeros((y1 - y0, x1 - x0), np.uint8)
            _fill(m, poly - [x0, y0], 255, aa=False)
            ys, xs = np.mgrid[y0:y1, x0:x1].astype(np.float32)
            ang, period = rng.uniform(0, np.pi), rng.uniform(3, 12)
            stripe = 1 + rng.uniform(0.03, 0.12) * np.sin((xs * math.cos(ang) + ys * math.sin(ang)) * (2 * np.pi / period))
            col = np.array(_jit(rng, _FIELD[int(rng.integers(len(_FIELD)))], 12), np.float32)
            patch = np.clip(col * stripe[..., None], 0, 255).astype(np.uint8)
            view = img[y0:y1, x0:x1]
            view[m > 0] = patch[m > 0]
        # vegetation / soil speckle: blob-like texture at SIFT's finest scales, so that plain fields are not
        # keypoint deserts (blurred sparse impulses: vectorised, cheap even for a 2720x1530 view)
        imp = np.zeros((gh, gw), np.float32)
        n_imp = gw * gh // 40
        idx = rng.integers(0, gw * gh, n_imp)
        imp.flat[idx] = rng.choice(np.array([-1.0, 1.0], np.float32), n_imp) * rng.uniform(70, 180, n_imp).astype(np.float32)
        speck = cv2.GaussianBlur(imp, (0, 0), 1.1) + 12 * _value_noise(rng, gh, gw, 4)
        img[:] = np.clip(img.astype(np.float32) + speck[..., None] + 0.5, 0, 255).astype(np.uint8)
        self.paint_buildings(img)
        self.paint_roads(img)
        if self.lot is not None:
            self.paint_lot(img)
        # multi-scale luminance texture and grain over everything painted so far, so SIFT/ORB find keypoints
        # everywhere; objects are drawn after this, targets and clutter alike
        lum = (1 + 0.10 * _value_noise(rng, gh, gw, fs / 2) + 0.06 * _value_noise(rng, gh, gw, self.lane_w)
               + 0.05 * _value_noise(rng, gh, gw, 3))
        grain = cv2.GaussianBlur(rng.standard_normal((gh, gw), dtype=np.float32), (0, 0), 0.7) * 6
        out = img.astype(np.float32) * lum[..., None] + grain[..., None]
        return np.clip(out + 0.5, 0, 255).astype(np.uint8)

    def paint_buildings(self, img: np.ndarray) -> None:
        rng, gw, gh = self.rng, self.gw, self.gh
        n = int(3 * gw * gh / (5 * self.smax) ** 2) + 1  # attempts; most land on roads or other buildings
        for _ in range(n):
            bw = rng.uniform(1.2, 3) * self.smax
            bh = bw * rng.uniform(0.5, 1)
            c = rng.uniform([0, 0], [gw, gh])
            rad = 0.5 * math.hypot(bw, bh)
            if any(abs(float((c - r.q) @ r.n)) < r.half + r.side_w + rad + 2 for r in self.roads):
                continue
            if any(np.linalg.norm(c - oc) < orad + rad for oc, orad in self.obstacles):
                continue
            self.obstacles.append((c, rad))
            th = math.atan2(self.roads[0].d[1], self.roads[0].d[0]) if self.roads and rng.random() < 0.5 else rng.uniform(0, np.pi)
            R = _rot2(th)
            roof = _jit(rng, _ROOF[int(rng.integers(len(_ROOF)))])
            sh = _rect(-bw / 2, bw / 2, -bh / 2, bh / 2) @ R.T + c + self.sun * 0.3 * self.smax
            _fill(img, sh, (35.0, 40.0, 40.0))
            _fill(img, _rect(-bw / 2, bw / 2, -bh / 2, 0) @ R.T + c, roof)
            _fill(img, _rect(-bw / 2, bw / 2, 0, bh / 2) @ R.T + c, _shade(roof, 0.8))
            _fill(img, _rect(-bw / 2, bw / 2, -0.02 * bh, 0.02 * bh) @ R.T + c, _shade(roof, 1.15, 20))
            for _k in range(int(rng.integers(0, 3))):
                u = rng.uniform([-0.4 * bw, -0.4 * bh], [0.3 * bw, 0.3 * bh])
                e = rng.uniform(0.06, 0.12) * bw
                _fill(img, _rect(u[0], u[0] + e, u[1], u[1] + e * 0.8) @ R.T + c, _jit(rng, (170, 170, 170)))

    def paint_roads(self, img: np.ndarray) -> None:
        rng = self.rng
        S = float(self.gw + self.gh)
        lw = self.lane_w
        white = (225.0, 225.0, 225.0)
        for r in self.roads:
            h, sw = r.half, r.side_w
            _fill(img, r.band(-h - sw, h + sw, -S, S), _jit(rng, (165, 165, 160), 8))
            for s in np.arange(-S, S, sw):  # sidewalk slabs
                for sgn in (-1, 1):
                    _fill(img, r.band(sgn * h, sgn * (h + sw), s, s + 0.08 * sw), (120.0, 120.0, 118.0))
            _fill(img, r.band(-h, h, -S, S), _jit(rng, (85, 85, 80), 10))
            for sgn in (-1, 1):
                _fill(img, r.band(sgn * (h - 0.15 * lw), sgn * (h - 0.08 * lw), -S, S), white)
            for i in range(1, r.lanes):
                off = i * lw - h
                if abs(off) < 1e-6:  # centre line of a two-way road: double solid yellow
                    for o in (-0.1 * lw, 0.04 * lw):
                        _fill(img, r.band(o, o + 0.06 * lw, -S, S), (40.0, 190.0, 220.0))
                else:
                    ph = rng.uniform(0, 3 * lw)
                    for s in np.arange(-S + ph, S, 3 * lw):
                        _fill(img, r.band(off - 0.04 * lw, off + 0.04 * lw, s, s + 1.2 * lw), white)
            R = np.stack([r.d, r.n], 1)  # road-aligned patches, kept inside the carriageway
            for _ in range(int(rng.integers(2, 8))):  # wear patches
                a, b = rng.uniform(0.3, 1.2) * lw, rng.uniform(0.15, 0.4) * lw
                s, o = rng.uniform(-S / 4, S / 4), rng.uniform(-h + b, h - b)
                _fill(img, _ellipse(0, 0, a, b) @ R.T + r.q + r.d * s + r.n * o, _jit(rng, (70, 70, 67), 4))

    def paint_lot(self, img: np.ndarray) -> None:
        d, n, slot_w, slot_l = self.lot_dirs
        poly = self.lot
        _fill(img, poly, _jit(self.rng, (95, 95, 92), 6))
        c = poly.mean(0)
        depth = float(np.linalg.norm(poly[3] - poly[0]))
        length = float(np.linalg.norm(poly[1] - poly[0]))
        k = int(round(length / slot_w))
        for row in (-1, 1):
            for j in range(k + 1):
                a = c + d * (j * slot_w - length / 2) + n * row * (depth / 2)
                b = a - n * row * slot_l
                w = 0.06 * slot_w * d
                _fill(img, np.array([a - w, a + w, b + w, b - w]), (220.0, 220.0, 220.0))

    def paint_canopies(self, img: np.ndarray, canopies: list[tuple[np.ndarray, float]]) -> np.ndarray:
        """Tree canopies over everything; returns their mask (uint8, anti-aliased edge > 0)."""
        rng = self.rng
        mask = np.zeros(img.shape[:2], np.uint8)
        for c, R in canopies:
            lobes = [(c, R)] + [(c + _rot2(rng.uniform(0, 2 * np.pi)) @ np.array([rng.uniform(0.4, 0.8) * R, 0]),
                                 rng.uniform(0.4, 0.7) * R) for _ in range(int(rng.integers(2, 5)))]
            base = _jit(rng, (40, 85, 50), 8)
            for lc, lr in lobes:
                poly = _ellipse(lc[0], lc[1], lr, lr, 20)
                _fill(mask, poly, 255)
                _fill(img, poly, _shade(base, rng.uniform(0.85, 1.15)))
                hl = lc - self.sun * 0.3 * lr
                _fill(img, _ellipse(hl[0], hl[1], 0.45 * lr, 0.45 * lr, 14), _shade(base, 1.25, 10))
            allp = np.vstack([_ellipse(lc[0], lc[1], lr, lr, 8) for lc, lr in lobes])
            roi = _roi(allp, img.shape, 1)
            if roi is None:
                continue
            y0, y1, x0, x1 = roi
            tex = 1 + 0.18 * _value_noise(rng, y1 - y0, x1 - x0, 2)  # leafy texture
            view, mv = img[y0:y1, x0:x1], mask[y0:y1, x0:x1] > 0
            view[mv] = np.clip(view[mv] * tex[mv][:, None], 0, 255).astype(np.uint8)
        return mask


def _visible_fraction(outline: np.ndarray, canopy: np.ndarray) -> float:
    roi = _roi(outline, canopy.shape, 1)
    if roi is None:
        return 1.0
    y0, y1, x0, x1 = roi
    m = np.zeros((y1 - y0, x1 - x0), np.uint8)
    _fill(m, outline - [x0, y0], 1, aa=False)
    n = int(m.sum())
    if n == 0:
        return 1.0
    covered = int(np.count_nonzero(m.astype(bool) & (canopy[y0:y1, x0:x1] >= 128)))
    return 1.0 - covered / n


# ------------------------------------------------------------------------------------------------- generation
def synthesize_sequence(
    params: Mapping[str, Any] | SynthParams,
    seq_seed: int,
    *,
    name: str = "synth",
    encode_jpeg: bool = True,
    progress: Callable[[int], Any] | None = None,
) -> SyntheticSequence:
    """Generate one synthetic drone sequence in memory (no files).

    ``params`` is a ``synth`` config section (or a dict / :class:`SynthParams`) with width, height, frames,
    targets, clutter, target_size, speed, jpeg_quality, noise_sigma, flicker, jitter_px; other keys are ignored,
    so ``{**cfg.synth, "width": 1344, "height": 756}`` works. ``seq_seed`` (e.g. from :func:`sequence_seed`) fixes
    everything: the same params and seed give byte-identical output. With ``encode_jpeg`` the frames are the decoded
    JPEG images (exactly what the stage writes; the bytes are in ``.jpeg``), otherwise the uncompressed renders.
    ``progress(1)`` is called after each frame.
    """
    p = SynthParams.from_mapping(params)
    # independent streams: changing e.g. the noise level must not move the scene
    ss_cam, ss_scene, ss_obj, ss_photo = np.random.SeedSequence(int(seq_seed)).spawn(4)
    rng_scene, rng_obj, rng_photo = (np.random.default_rng(s) for s in (ss_scene, ss_obj, ss_photo))
    margin = 2 * p.target_size[1] + 16
    Habs, gw, gh = _camera(np.random.default_rng(ss_cam), p, margin)
    sb = _SceneBuilder(p, rng_scene, Habs, gw, gh)
    sb.layout_roads()
    lot = sb.layout_lot()

    # the order of the steps below is the order of the draws from rng_obj and rng_scene: keep it, or every
    # committed synthetic frame changes
    sb.rng = rng_obj
    cast = _cast(sb, rng_obj, lot)
    canopies = _canopies(sb, [o for o in cast.movers if o.kind == "target"], rng_obj, rng_scene)
    if p.low_contrast > 0:  # faded objects: the same share among movers, static targets and look-alikes
        for obj in cast.movers + cast.statics + cast.clutter:
            if obj.kind != "other" and rng_obj.random() < p.low_contrast:
                obj.alpha = float(rng_obj.uniform(0.35, 0.6))

    sb.rng = rng_scene
    ground = sb.paint_ground()
    for obj in cast.statics + cast.clutter:
        _draw_object(ground, obj, 0)
    canopy = sb.paint_canopies(ground, canopies)

    frames, jpegs = _render(p, Habs, ground, canopy, cast.movers, rng_photo, encode_jpeg, progress)
    rows, moving, statics, clutter, ignored = _annotate(cast, Habs, canopy, sb.lot, p.width, p.height)
    return SyntheticSequence(name, int(seq_seed), p.width, p.height, frames, jpegs, rows, _pair_homographies(Habs),
                             Habs, moving, clutter, ignored, statics)


@dataclass
class _Cast:
    """Every object of one sequence: movers (targets and category 11), labelled static targets, unlabelled clutter
    (look-alikes and the lot's parked cars), and the object id of the lot's ignored region."""

    movers: list[_Obj]
    statics: list[_Obj]
    clutter: list[_Obj]
    lot_id: int


def _cast(sb: _SceneBuilder, rng: np.random.Generator, lot: tuple[np.ndarray, list[tuple[np.ndarray, float]]] | None
          ) -> _Cast:
    """Sample and place every object (``sb.rng`` is ``rng``); ids ascend in this order."""
    p, T = sb.p, sb.T
    # moving objects first, so clutter can be kept off their paths (no car drives through a parked one)
    movers: list[_Obj] = []
    oid = 1
    for _ in range(int(rng.integers(p.targets[0], p.targets[1] + 1))):
        cat, L, vf, where = sb.sample_class()
        for _try in range(30):
            obj = sb.make_obj(oid, "target", cat, L, vf, where)
            if sb.clear_of(obj, movers, 0.45):
                break
        movers.append(obj)
        oid += 1
    n_other = int(rng.integers(1, 3)) if p.targets[1] > 0 else 0
    for _ in range(n_other):
        cat, L, vf, where = sb.sample_class(other=True)
        movers.append(sb.make_obj(oid, "other", cat, L, vf, where))
        oid += 1
    lot_id = oid
    oid += 1
    # labelled static targets (parked vehicles, standing people): the targets' own appearance distribution, kept off
    # the movers' paths; drawn only when configured, so that other scenarios keep their random streams
    statics: list[_Obj] = []
    if p.static_targets[1] > 0:
        for _ in range(int(rng.integers(p.static_targets[0], p.static_targets[1] + 1))):
            cat, L, vf, where = sb.sample_class()
            for _try in range(40):
                obj = sb.make_obj(oid, "static", cat, L, vf, where)
                if sb.clear_of(obj, movers + statics, 0.55) and not _in_poly(obj.pos[0], sb.lot):
                    statics.append(obj)
                    break
            oid += 1
    clutter: list[_Obj] = []
    for _ in range(int(rng.integers(p.clutter[0], p.clutter[1] + 1))):
        cat, L, vf, where = sb.sample_class()  # the targets' own distribution: appearance is no cue
        for _try in range(40):
            obj = sb.make_obj(oid, "clutter", cat, L, vf, where)
            if sb.clear_of(obj, movers + clutter, 0.55) and not _in_poly(obj.pos[0], sb.lot):
                clutter.append(obj)
                break
        oid += 1
    if lot is not None:  # parked cars and vans: clutter under an ignored region, as in real annotations
        _poly, slots = lot
        for sc, heading in slots:
            if rng.random() < 0.35:
                continue
            cat = 4 if rng.random() < 0.7 else 5
            L = min(_log_frac(sb.smin, sb.smax, rng.uniform(*_CLASSES[cat][1])), 0.95 * sb.lot_dirs[3])
            sp = _sprite(rng, cat, L)
            clutter.append(_Obj(oid, cat, "clutter", L, sp, heading, np.repeat(sc[None], T, 0), np.zeros(T),
                                sb.sun * (0.12 * L + 1.0)))
            oid += 1
    return _Cast(movers, statics, clutter, lot_id)


def _canopies(sb: _SceneBuilder, targets: list[_Obj], rng_obj: np.random.Generator, rng_scene: np.random.Generator
              ) -> list[tuple[np.ndarray, float]]:
    """Tree canopies (ground centre, radius): some right over a target's path (occluded for a few frames), the
    others scattered along roads and fields."""
    T = sb.T
    canopies: list[tuple[np.ndarray, float]] = []
    for o in rng_obj.permutation(len(targets)) if targets else []:
        obj = targets[int(o)]
        v = float(obj.speed.mean())
        R = 0.5 * obj.length + v * rng_obj.uniform(1.0, 2.5)
        if T < 6 or (2 * R + obj.length) / v > 10 or len(canopies) >= max(1, len(targets) // 3):
            continue  # a slow target would stay hidden for most of the sequence
        t_occ = int(rng_obj.integers(T // 4, max(T // 4 + 1, 3 * T // 4)))
        canopies.append((obj.pos[t_occ] + rng_obj.normal(0, 0.1 * obj.length, 2), R))
    for _ in range(int(sb.gw * sb.gh / (6 * sb.smax) ** 2 * 0.3)):
        canopies.append((rng_scene.uniform([0, 0], [sb.gw, sb.gh]), rng_scene.uniform(0.3, 0.8) * sb.smax))
    return canopies


def _render(p: SynthParams, Habs: list[np.ndarray], ground: np.ndarray, canopy: np.ndarray, movers: list[_Obj],
            rng: np.random.Generator, encode_jpeg: bool, progress: Callable[[int], Any] | None
            ) -> tuple[list[np.ndarray], list[bytes] | None]:
    """Every frame: the movers drawn on the painted ground under the canopies, warped into the view, with flicker,
    sensor noise (from ``rng``) and, with ``encode_jpeg``, the JPEG round trip; returns (frames, JPEG bytes or None)."""
    frames: list[np.ndarray] = []
    jpegs: list[bytes] | None = [] if encode_jpeg else None
    work = ground.copy()
    canopy_any = canopy > 0
    for t in range(p.frames):
        touched = []
        for obj in movers:
            roi = _draw_object(work, obj, t, p.motion_blur)
            if roi is None:
                continue
            y0, y1, x0, x1 = roi
            cm = canopy_any[y0:y1, x0:x1]
            work[y0:y1, x0:x1][cm] = ground[y0:y1, x0:x1][cm]  # the canopy stays on top of the target
            touched.append(roi)
        img = cv2.warpPerspective(work, Habs[t], (p.width, p.height), flags=cv2.INTER_LINEAR,
                                  borderMode=cv2.BORDER_REFLECT)
        for y0, y1, x0, x1 in touched:  # undo only what was drawn: cheaper than copying the ground each frame
            work[y0:y1, x0:x1] = ground[y0:y1, x0:x1]
        gain = 1.0 + 0.5 * p.flicker * rng.uniform(-1, 1)  # frame-to-frame change at most `flicker`
        f = img.astype(np.float32) * np.float32(gain)
        if p.noise_sigma > 0:
            f += rng.standard_normal(f.shape, dtype=np.float32) * np.float32(p.noise_sigma)
        img = np.clip(f + 0.5, 0, 255).astype(np.uint8)
        if jpegs is not None:
            ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, p.jpeg_quality])
            if not ok:
                raise RuntimeError("OpenCV could not encode a JPEG frame")
            jpegs.append(buf.tobytes())
            img = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        frames.append(img)
        if progress is not None:
            progress(1)
    return frames, jpegs


_Boxes = dict[int, list[ObjectBox]]


def _annotate(cast: _Cast, Habs: list[np.ndarray], canopy: np.ndarray, lot: np.ndarray | None, W: int, H: int
              ) -> tuple[list[tuple[int, ...]], _Boxes, _Boxes, _Boxes, dict[int, list[tuple[int, int, int, int]]]]:
    """(annotation rows sorted by frame and id, moving, static and clutter boxes by frame, ignored-region boxes by
    frame) of every frame of the view ``Habs``."""
    rows: list[tuple[int, ...]] = []
    moving_boxes: _Boxes = {}
    clutter_boxes: _Boxes = {}
    static_boxes: _Boxes = {}
    ignored: dict[int, list[tuple[int, int, int, int]]] = {}
    for t in range(len(Habs)):
        fn = t + 1
        for group, out in ((cast.movers, moving_boxes), (cast.statics, static_boxes), (cast.clutter, clutter_boxes)):
            lst = out.setdefault(fn, [])
            for obj in group:
                ob, row = _object_box(obj, t, Habs[t], canopy, W, H)
                lst.append(ob)
                if row is not None:
                    rows.append(row)
        ign = ignored.setdefault(fn, [])
        if lot is not None:
            b = _int_box(_project(Habs[t], lot), W, H)
            if b is not None:
                ign.append(b)
                rows.append((fn, cast.lot_id, *b, 0, 0, 0, 0))
    rows.sort(key=lambda r: (r[0], r[1]))
    return rows, moving_boxes, static_boxes, clutter_boxes, ignored


def _pair_homographies(Habs: list[np.ndarray]) -> dict[int, np.ndarray]:
    """``{t: H(t, t-1)}`` for t >= 2 (VisDrone numbering), normalised to H[2, 2] = 1, from the absolute views."""
    pairs = {}
    for t in range(1, len(Habs)):
        Hp = Habs[t] @ np.linalg.inv(Habs[t - 1])
        pairs[t + 1] = Hp / Hp[2, 2]
    return pairs


def _in_poly(pt: np.ndarray, poly: np.ndarray | None) -> bool:
    if poly is None:
        return False
    return cv2.pointPolygonTest(poly.astype(np.float32), (float(pt[0]), float(pt[1])), False) >= 0


def _int_box(pts: np.ndarray, W: int, H: int) -> tuple[int, int, int, int] | None:
    """Integer (left, top, width, height) covering ``pts`` clipped to the image, None when not in view."""
    x0, y0 = np.maximum(pts.min(0), 0)
    x1, y1 = np.minimum(pts.max(0), [W, H])
    if x1 - x0 < 1 or y1 - y0 < 1:
        return None
    l, t = int(math.floor(x0)), int(math.floor(y0))
    r, b = min(int(math.ceil(x1)), W), min(int(math.ceil(y1)), H)
    return l, t, r - l, b - t


def _object_box(obj: _Obj, t: int, Ht: np.ndarray, canopy: np.ndarray, W: int, H: int
                ) -> tuple[ObjectBox, tuple[int, ...] | None]:
    outline = obj.outline(t)
    pts = _project(Ht, outline)
    (bx0, by0), (bx1, by1) = pts.min(0), pts.max(0)
    cx0, cy0, cx1, cy1 = max(bx0, 0.0), max(by0, 0.0), min(bx1, float(W)), min(by1, float(H))
    in_view = cx1 - cx0 >= 1 and cy1 - cy0 >= 1
    vis = _visible_fraction(outline, canopy)
    truncated = bool(in_view and (bx0 < 0 or by0 < 0 or bx1 > W or by1 > H))
    annotated = obj.kind != "clutter" and in_view and vis >= MIN_VISIBLE
    row = None
    if annotated:
        box = _int_box(pts, W, H)
        assert box is not None
        occ = 0 if vis > 0.99 else 1 if vis >= 0.5 else 2  # VisDrone: none, partial (<50 %), heavy
        row = (t + 1, obj.oid, *box, 1, obj.cat, int(truncated), occ)
    c = _project(Ht, obj.pos[t])[0]
    ob = ObjectBox(
        frame=t + 1, object_id=obj.oid, category=obj.cat, kind=obj.kind,
        box=(float(cx0), float(cy0), float(cx1 - cx0), float(cy1 - cy0)) if in_view else None,
        full_box=(float(bx0), float(by0), float(bx1 - bx0), float(by1 - by0)), visible=float(vis),
        truncated=truncated, annotated=annotated, speed=float(obj.speed[t]),
        ground_xy=(float(obj.pos[t][0]), float(obj.pos[t][1])), image_xy=(float(c[0]), float(c[1])),
    )
    return ob, row
