"""Real-texture mask benchmark: real aerial stills as world planes, known camera homographies, real vehicles driven
across at known speeds; recall of the movers and false background of every mask source, in one run.

    from pipeline.bench.real_texture import bench_real_texture
    doc = bench_real_texture(cfg)         # python -m pipeline.bench motion runs it (key `real_texture`)

World planes: the 80 real 1920x1080 AU-AIR stills (``../shared/data/auair-stills``) and the first of the 11 real
ARD100 frames (``../shared/data/ard100-phantom05``; its 11 frames are one view, so one plane). Each sequence takes
one plane (evenly spread over the stills; the last sequence the ARD100 frame) and films it with a camera whose
homography world -> frame drifts (0.5-3 px/frame), yaws (up to 0.1 deg/frame), zooms (up to 0.3 %/frame), has a
slowly varying perspective term and per-frame jitter (0.2-1 px, 0.02 deg). Vehicles (Car, Truck, Van, Bus,
Trailer, Motorbike boxes of ``annotations.json``) are cut out of the stills with a feathered elliptical alpha,
scaled to VisDrone-like sizes (sqrt(area) 16-72 px at 1360 wide, i.e. 7.5-34 px at 640) and driven on the world
plane along their long axis at constant speeds, log-uniform in 0.3-4 px/frame at the frame resolution
(VisDrone movers at 640 px width: median ~0.7 px/frame, p90 ~2.8). Parked vehicles of the stills stay where they
are (real static look-alikes). Frames get sensor noise (sigma 1) and a JPEG round trip (quality 90).

Ground truth per frame: every mover's box (the bounding box of its projected patch) and its speed relative to the
static world, in frame pixels (|cam_t(c_t) - cam_t(c_{t-1})|).

Measures, per mask source, pooled over the frames with both references (t > long):

- ``recall``: a mover whose box lies inside the frame counts as found when the dual mask sets at least
  ``MIN_COVER`` (1 %) of its box's pixels (and at least one): a few stray edge pixels do not count. Also by speed
  bin (``SPEED_BINS``, px/frame at the frame resolution).
- ``false_background``: set dual-mask pixels / static pixels, where static = outside every mover's box at t,
  t-short and t-long (where the dual mask legitimately lights up) grown by ``BOX_MARGIN`` px (blur and closing
  spread the mask beyond the box).
- ``ms_per_frame``: the median of the front end's own ``total_ms`` (and ``long_ms`` for the online modes). Each
  source runs over a whole sequence, then the next one (in an order rotated per sequence), so each front end runs
  as it would alone; ratios are meaningful within one run only.

Sources: ``offline_sift`` (the masks stage's front end, independent matching per interval: the training masks),
``online_<orb|sift>_<cascade|direct|refine>`` (the online front end of ``masks.online.*`` with that detector and
long mode; SIFT online uses the offline keypoint cap), and ``reference_true_h`` (Algorithm 1 on the true
homographies: the floor that resampling, noise and JPEG leave; no front end, no timing).

Goal of the online long modes: an online mode with false background <= 2x offline_sift's, recall >= offline_sift's - 0.02, and
per-frame cost <= 1.5x the cascade's with the same detector (``GOAL_*``).
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Sequence

import cv2
import numpy as np

from pipeline.motion.kinds import KindsParams, kinds_from_pairs
from pipeline.motion.frontend import LONG_MODES
from pipeline.motion.gmc import HomographyResult, processing_size, resize_to, to_gray

log = logging.getLogger(__name__)

SHARED_DATA = Path("..") / "shared" / "data"  # relative to the repository root
AUAIR_DIR = SHARED_DATA / "auair-stills"
ARD_DIR = SHARED_DATA / "ard100-phantom05" / "sequences" / "phantom05_0600"
VEHICLE_CLASSES = ("Car", "Truck", "Van", "Bus", "Trailer", "Motorbike")
MIN_VEHICLE_PX = 12           # boxes smaller than this (either side) are too blurred to cut out
SPEED_RANGE = (0.3, 4.0)      # px/frame at the frame resolution (log-uniform)
SPEED_BINS = (0.3, 0.7, 1.5, 2.8, 4.0)
SIZE_RANGE = (16.0, 72.0)     # sqrt(box area) in px at 1360 px width (scaled with the frame width)
VIEW_FRACTION = 0.885         # frame width / world width at zoom 1 (1360 px frames see 1700 of a still's 1920 px)
NOISE_SIGMA = 1.0
JPEG_QUALITY = 90
MIN_COVER = 0.01
BOX_MARGIN = 7                # px: close_ksize // 2 + blur_ksize // 2 + 2 with the default kernels
GOAL_FALSE_BG_RATIO = 2.0
GOAL_RECALL_GAP = 0.02
GOAL_COST_RATIO = 1.5
DEFAULTS = {"sequences": 12, "frames": 15, "width": 1360, "height": 765, "movers": 12, "seed": 0}


# ------------------------------------------------------------------------------------------------ inputs
@dataclass(frozen=True, eq=False)
class Vehicle:
    """A vehicle cut out of a still: BGR patch and its feathered alpha (float32 0..1), and where it came from."""

    patch: np.ndarray
    alpha: np.ndarray
    source: str


def elliptic_alpha(h: int, w: int) -> np.ndarray:
    """A feathered ellipse inscribed in an h x w box (float32 0..1): the vehicle without its box's corners."""
    a = np.zeros((h, w), np.float32)
    cv2.ellipse(a, (w // 2, h // 2), (max(1, int(0.46 * w)), max(1, int(0.46 * h))), 0, 0, 360, 1.0, -1)
    k = max(3, (min(h, w) // 8) | 1)
    return cv2.GaussianBlur(a, (k, k), 0)


def load_inputs(auair: Path = AUAIR_DIR, ard: Path = ARD_DIR) -> tuple[list[tuple[str, np.ndarray]], list[Vehicle],
                                                                       str]:
    """(world planes [(name, BGR)], vehicles, '') from the shared data, or ([], [], reason) when it is absent."""
    ann = auair / "annotations.json"
    ard_first = sorted(ard.glob("*.jpg"))[:1] if ard.is_dir() else []
    if not ann.is_file() or not ard_first:
        return [], [], f"real data absent: {auair} or {ard} (relative to the repository root)"
    doc = json.loads(ann.read_text())
    cats = list(doc["categories"])
    planes: list[tuple[str, np.ndarray]] = []
    vehicles: list[Vehicle] = []
    for a in sorted(doc["annotations"], key=lambda a: a["image_name"]):
        img = cv2.imread(str(auair / "images" / a["image_name"]), cv2.IMREAD_COLOR)
        if img is None:
            continue
        planes.append((a["image_name"], img))
        H, W = img.shape[:2]
        for b in a["bbox"]:
            x, y, w, h = int(b["left"]), int(b["top"]), int(b["width"]), int(b["height"])
            if cats[int(b["class"])] not in VEHICLE_CLASSES or min(w, h) < MIN_VEHICLE_PX:
                continue
            if x <= 0 or y <= 0 or x + w >= W or y + h >= H:  # cut by the image border: not a whole vehicle
                continue
            vehicles.append(Vehicle(img[y:y + h, x:x + w].copy(), elliptic_alpha(h, w), a["image_name"]))
    if not planes or not vehicles:
        return [], [], f"no readable stills or vehicles under {auair}"
    planes.append((f"ard100/{ard_first[0].name}", cv2.imread(str(ard_first[0]), cv2.IMREAD_COLOR)))
    return planes, vehicles, ""


def pick_planes(planes: Sequence[tuple[str, np.ndarray]], n: int) -> list[tuple[str, np.ndarray]]:
    """``n`` planes: evenly spread over the stills, the last one the final plane (the ARD100 frame)."""
    if n <= 1 or len(planes) == 1:
        return [planes[-1]][:n] if n == 1 else list(planes[:n])
    stills = planes[:-1]
    idx = np.linspace(0, len(stills) - 1, n - 1).round().astype(int)
    return [stills[i] for i in idx] + [planes[-1]]


# ------------------------------------------------------------------------------------------------ sequences
@dataclass
class Truth:
    """One mover in one frame: its box (x0, y0, x1, y1) in frame pixels, speed vs the background, visibility."""

    box: tuple[float, float, float, float]
    speed: float
    visible: bool


@dataclass
class RealTextureSequence:
    """Frames (BGR), camera homographies world -> frame, and the movers' truth per frame number (1-based)."""

    name: str
    frames: list[np.ndarray]
    cam: dict[int, np.ndarray]
    truth: dict[int, list[Truth]] = field(default_factory=dict)

    def H(self, t: int, k: int) -> np.ndarray:
        """True H(t, t-k): frame t-k onto frame t."""
        H = self.cam[t] @ np.linalg.inv(self.cam[t - k])
        return H / H[2, 2]


def _camera(n: int, size: tuple[int, int], world: tuple[int, int], rng: np.random.Generator) -> dict[int, np.ndarray]:
    """World -> frame homographies of a drifting, yawing, zooming, jittering camera centred on the world."""
    h, w = size
    WH, WW = world
    drift = rng.uniform(0.5, 3.0) * np.array([np.cos(a := rng.uniform(0, 2 * np.pi)), np.sin(a)])  # frame px/frame
    yaw = np.deg2rad(rng.uniform(-0.1, 0.1))
    zoom = rng.uniform(-0.003, 0.003)
    jitter = rng.uniform(0.2, 1.0)
    persp = rng.uniform(1e-6, 4e-6)
    phase = rng.uniform(0, 2 * np.pi, 2)
    s0 = w / (VIEW_FRACTION * WW)  # world px -> frame px at zoom 1
    cam = {}
    for t in range(1, n + 1):
        u = t - (n + 1) / 2.0  # centred: the path of the camera stays near the world's middle
        s = s0 * (1.0 + zoom * u)
        th = yaw * u + np.deg2rad(rng.normal(0, 0.02))
        off = drift * u + rng.normal(0, jitter, 2)
        c, si = np.cos(th) * s, np.sin(th) * s
        # world centre -> frame centre + offset, rotated and scaled about it; a slowly varying tilt
        A = np.array([[c, -si, 0], [si, c, 0], [0, 0, 1]])
        Tw = np.array([[1, 0, -WW / 2.0], [0, 1, -WH / 2.0], [0, 0, 1]])
        Tf = np.array([[1, 0, w / 2.0 + off[0]], [0, 1, h / 2.0 + off[1]], [0, 0, 1]])
        P = np.array([[1, 0, 0], [0, 1, 0], [persp * np.sin(0.2 * t + phase[0]), persp * np.cos(0.2 * t + phase[1]),
                                             1]])
        C = Tf @ P @ A @ Tw
        cam[t] = C / C[2, 2]
    return cam


def _paste(world: np.ndarray, v: np.ndarray, a: np.ndarray, x: float, y: float) -> None:
    """Alpha-blend patch ``v`` (alpha ``a``) into ``world`` at the sub-pixel top-left (x, y), in place."""
    ph, pw = a.shape
    ix, iy = int(np.floor(x)) - 1, int(np.floor(y)) - 1
    W, H = pw + 3, ph + 3
    if ix < 0 or iy < 0 or ix + W > world.shape[1] or iy + H > world.shape[0]:
        return
    M = np.array([[1, 0, x - ix], [0, 1, y - iy]], np.float64)
    wp = cv2.warpAffine(v, M, (W, H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(np.float32)
    wa = cv2.warpAffine(a, M, (W, H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)[..., None]
    roi = world[iy:iy + H, ix:ix + W].astype(np.float32)
    world[iy:iy + H, ix:ix + W] = np.clip(roi * (1 - wa) + wp * wa + 0.5, 0, 255).astype(np.uint8)


def make_sequence(plane: np.ndarray, vehicles: Sequence[Vehicle], n: int, size: tuple[int, int], movers: int,
                  seed: int, name: str = "", size_range: tuple[float, float] = SIZE_RANGE,
                  speed_range: tuple[float, float] = SPEED_RANGE) -> RealTextureSequence:
    """``n`` frames of ``size`` (h, w) filming ``plane`` with ``movers`` vehicles driving across (see the module
    docstring; ``size_range``: sqrt(area) in px at 1360 px width, ``speed_range``: px/frame); deterministic in
    ``seed``."""
    rng = np.random.default_rng(seed)
    h, w = size
    WH, WW = plane.shape[:2]
    cam = _camera(n, size, (WH, WW), rng)
    mid = cam[(n + 1) // 2]
    inv_mid = np.linalg.inv(mid)
    scale_f = float(np.sqrt(abs(np.linalg.det(mid[:2, :2]))))  # world px -> frame px near the centre
    movs = []
    for _ in range(movers):
        v = vehicles[int(rng.integers(len(vehicles)))]
        ph, pw = v.alpha.shape
        side = np.exp(rng.uniform(*np.log(size_range))) * w / 1360.0 / scale_f  # sqrt(area) in world px
        f = side / np.sqrt(ph * pw)
        nh, nw = max(4, int(round(ph * f))), max(4, int(round(pw * f)))
        patch = cv2.resize(v.patch, (nw, nh), interpolation=cv2.INTER_AREA)
        alpha = cv2.resize(v.alpha, (nw, nh), interpolation=cv2.INTER_AREA)
        speed = np.exp(rng.uniform(*np.log(speed_range))) / scale_f  # world px/frame
        ang = (0.0 if nw >= nh else np.pi / 2) + rng.choice([0.0, np.pi]) + np.deg2rad(rng.uniform(-20, 20))
        vel = speed * np.array([np.cos(ang), np.sin(ang)])
        # the path's middle: inside the central 70 % of the middle frame, mapped onto the world
        fx, fy = rng.uniform(0.15 * w, 0.85 * w), rng.uniform(0.15 * h, 0.85 * h)
        c = cv2.perspectiveTransform(np.array([[[fx, fy]]], np.float64), inv_mid).reshape(2)
        movs.append((patch, alpha, c, vel))
    frames, truth = [], {}
    for t in range(1, n + 1):
        world = plane.copy()
        tr = []
        for patch, alpha, c, vel in movs:
            ph, pw = alpha.shape
            ct = c + vel * (t - (n + 1) / 2.0)
            x, y = ct[0] - pw / 2.0, ct[1] - ph / 2.0
            _paste(world, patch, alpha, x, y)
            corners = np.array([[[x, y]], [[x + pw, y]], [[x + pw, y + ph]], [[x, y + ph]]], np.float64)
            q = cv2.perspectiveTransform(corners, cam[t]).reshape(-1, 2)
            box = (float(q[:, 0].min()), float(q[:, 1].min()), float(q[:, 0].max()), float(q[:, 1].max()))
            both = np.array([[ct], [ct - vel]], np.float64)  # this frame's centre and the previous one's
            pc = cv2.perspectiveTransform(both, cam[t]).reshape(2, 2)
            speed_f = float(np.linalg.norm(pc[0] - pc[1]))
            vis = box[0] >= 2 and box[1] >= 2 and box[2] <= w - 2 and box[3] <= h - 2
            tr.append(Truth(box, speed_f, bool(vis)))
        frame = cv2.warpPerspective(world, cam[t], (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101)
        if NOISE_SIGMA > 0:
            frame = np.clip(frame + rng.normal(0, NOISE_SIGMA, frame.shape) + 0.5, 0, 255).astype(np.uint8)
        if JPEG_QUALITY:
            ok, buf = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
            frame = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        frames.append(frame)
        truth[t] = tr
    return RealTextureSequence(name, frames, cam, truth)


# ------------------------------------------------------------------------------------------------ scoring
def speed_bin(speed: float) -> Optional[str]:
    """The label of the speed bin of ``speed`` ('0.3-0.7', ...); None outside the bins."""
    for a, b in zip(SPEED_BINS[:-1], SPEED_BINS[1:]):
        if a <= speed < b or (b == SPEED_BINS[-1] and speed == b):
            return f"{a:g}-{b:g}"
    return None


@dataclass
class Tally:
    """Counts of one mask source, summed over frames."""

    found: dict[str, int] = field(default_factory=dict)
    total: dict[str, int] = field(default_factory=dict)
    static_set: int = 0
    static_px: int = 0
    ms: list[float] = field(default_factory=list)
    long_ms: list[float] = field(default_factory=list)
    long_failed: int = 0
    frames: int = 0

    def add(self, dual: np.ndarray, truth: dict[int, list[Truth]], t: int, short: int, long: int) -> None:
        """Score frame t's dual mask (frame size) against the truth."""
        h, w = dual.shape
        m = dual > 0
        moving = np.zeros((h, w), bool)
        for k in (0, short, long):
            for tr in truth.get(t - k, []):
                x0, y0, x1, y1 = tr.box
                moving[max(0, int(np.floor(y0)) - BOX_MARGIN):max(0, int(np.ceil(y1)) + BOX_MARGIN),
                       max(0, int(np.floor(x0)) - BOX_MARGIN):max(0, int(np.ceil(x1)) + BOX_MARGIN)] = True
        for tr in truth[t]:
            b = speed_bin(tr.speed)
            if not tr.visible or b is None:
                continue
            x0, y0, x1, y1 = (int(np.floor(tr.box[0])), int(np.floor(tr.box[1])), int(np.ceil(tr.box[2])),
                              int(np.ceil(tr.box[3])))
            area = max(1, (x1 - x0) * (y1 - y0))
            hit = int(np.count_nonzero(m[y0:y1, x0:x1])) >= max(1.0, MIN_COVER * area)
            self.total[b] = self.total.get(b, 0) + 1
            self.found[b] = self.found.get(b, 0) + int(hit)
        static = ~moving
        self.static_set += int(np.count_nonzero(m & static))
        self.static_px += int(np.count_nonzero(static))
        self.frames += 1

    def summary(self) -> dict[str, Any]:
        n, f = sum(self.total.values()), sum(self.found.values())
        bins = [f"{a:g}-{b:g}" for a, b in zip(SPEED_BINS[:-1], SPEED_BINS[1:])]
        out: dict[str, Any] = {
            "recall": f / n if n else float("nan"),
            "recall_by_speed": {b: {"recall": (self.found.get(b, 0) / self.total[b]) if self.total.get(b) else None,
                                    "targets": self.total.get(b, 0)} for b in bins},
            "false_background": self.static_set / self.static_px if self.static_px else float("nan"),
            "targets": n, "frames": self.frames, "long_failures": self.long_failed}
        if self.ms:
            out["ms_per_frame"] = float(np.median(self.ms))
        if self.long_ms:
            out["long_ms"] = float(np.median(self.long_ms))
        return out


def sources(cfg: Any) -> dict[str, tuple[str, dict]]:
    """Mask source name -> (front-end mode, overrides of :func:`pipeline.frontend_config.make_frontend`)."""
    from pipeline.frontend_config import frontend_params

    off = frontend_params(cfg, "offline")
    out: dict[str, tuple[str, dict]] = {"offline_sift": ("offline", {"features": "sift"})}
    for feat in ("orb", "sift"):
        extra = {} if feat == "orb" else {"max_features": off.max_features}
        for mode in LONG_MODES:
            out[f"online_{feat}_{mode}"] = ("online", {"features": feat, "long_mode": mode, **extra})
    return out


def _true_h_masks(seq: RealTextureSequence, t: int, cfg: Any) -> np.ndarray:
    """Algorithm 1 with the true homographies, at the front ends' processing resolution, back at frame size."""
    from pipeline.frontend_config import frontend_params
    from pipeline.motion.gmc import upscale_mask

    p = frontend_params(cfg, "offline")
    g = {k: to_gray(seq.frames[t - 1 - k]) for k in (0, p.short, p.long)}
    h, w = g[0].shape
    ps = processing_size(h, w, p.max_side)
    S = np.diag([ps[1] / w, ps[0] / h, 1.0])
    small = {k: resize_to(v, ps) for k, v in g.items()}

    def pair(k: int) -> tuple[np.ndarray, HomographyResult]:
        H = S @ seq.H(t, k) @ np.linalg.inv(S)
        return small[k], HomographyResult(H / H[2, 2], True, 0, 0, 0.0, "")

    return upscale_mask(kinds_from_pairs(small[0], pair(p.short), pair(p.long), p.mask, KindsParams(("dual",))).dual,
                        (h, w))


def run_real_texture(cfg: Any, planes: Sequence[tuple[str, np.ndarray]], vehicles: Sequence[Vehicle],
                     sequences: int, frames: int, size: tuple[int, int], movers: int, seed: int = 0,
                     only: Optional[Sequence[str]] = None) -> dict[str, Any]:
    """Generate ``sequences`` sequences and score every mask source (``only``: a subset) on them; returns
    ``{"sources": {name: summary}, "setup": {...}}``."""
    from pipeline.frontend_config import frontend_params, make_frontend
    from pipeline.scene import sequence_seed

    p = frontend_params(cfg, "offline")
    if frames <= p.long:
        raise ValueError(f"frames ({frames}) must exceed the long interval ({p.long})")
    srcs = {k: v for k, v in sources(cfg).items() if only is None or k in only}
    tallies = {k: Tally() for k in [*srcs, "reference_true_h"]}
    used = []
    for i, (pname, plane) in enumerate(pick_planes(planes, sequences)):
        seq = make_sequence(plane, vehicles, frames, size, movers, sequence_seed(seed, "real_texture", i), pname)
        used.append(pname)
        stream = f"real_texture/{i}"
        log.info("real texture %d/%d: %s, %d frames %dx%d", i + 1, sequences, pname, frames, size[1], size[0])
        names = list(srcs)
        names = names[i % len(names):] + names[:i % len(names)]  # a rotating order: no source always runs first
        for k in names:
            # one source over the whole sequence, then the next: each front end runs as it would alone (feeding them
            # frame by frame in turn made the ORB front end right after offline SIFT ~2x slower, an order effect)
            mode, kw = srcs[k]
            fe = make_frontend(cfg, mode, stream=stream, **kw)
            tl = tallies[k]
            for t, frame in enumerate(seq.frames, start=1):
                res = fe.push(frame, t)
                if t <= p.long:
                    continue
                tl.add(res.masks.dual, seq.truth, t, p.short, p.long)
                tl.ms.append(float(res.timings["total_ms"]))
                if "long_ms" in res.timings:
                    tl.long_ms.append(float(res.timings["long_ms"]))
                tl.long_failed += int(not res.long.ok)
        for t in range(p.long + 1, frames + 1):
            tallies["reference_true_h"].add(_true_h_masks(seq, t, cfg), seq.truth, t, p.short, p.long)
    out = {k: tl.summary() for k, tl in tallies.items()}
    for k, (mode, kw) in srcs.items():
        out[k].update({"mode": mode, "features": kw.get("features"),
                       "long_mode": kw.get("long_mode") if mode == "online" else "independent"})
    out["reference_true_h"].update({"mode": "truth", "features": None, "long_mode": "true homographies"})
    setup = {"sequences": sequences, "frames": frames, "frame_size": [size[1], size[0]], "movers": movers,
             "seed": seed, "planes": used, "vehicles": len(vehicles), "speed_bins": list(SPEED_BINS),
             "size_range_px_at_1360": list(SIZE_RANGE), "noise_sigma": NOISE_SIGMA, "jpeg_quality": JPEG_QUALITY,
             "min_cover": MIN_COVER, "box_margin_px": BOX_MARGIN, "processing_max_side": p.max_side}
    return {"sources": out, "setup": setup}


def judge(sources_doc: dict[str, dict]) -> dict[str, Any]:
    """The online long modes' goal per online source: false background <= 2x offline_sift's, recall >=
    offline_sift's - 0.02, ms per frame <= 1.5x the cascade with the same detector. Adds ``goals`` to each online
    source and returns ``{"met_by": [...], "bounds": {...}}``."""
    off = sources_doc.get("offline_sift", {})
    if "recall" not in off:
        return {"met_by": [], "bounds": None}
    fb_max = GOAL_FALSE_BG_RATIO * off["false_background"]
    rec_min = off["recall"] - GOAL_RECALL_GAP
    met_by = []
    for name, s in sources_doc.items():
        if not name.startswith("online_") or "recall" not in s:
            continue
        casc = sources_doc.get(f"online_{s['features']}_cascade", {})
        cost_ratio = s["ms_per_frame"] / casc["ms_per_frame"] if casc.get("ms_per_frame") else float("nan")
        g = {"false_background": bool(s["false_background"] <= fb_max), "recall": bool(s["recall"] >= rec_min),
             "cost": bool(cost_ratio <= GOAL_COST_RATIO), "cost_ratio_vs_cascade": cost_ratio,
             # (offline with no false background at all: equal if this source has none either, else infinitely worse)
             "false_background_ratio_vs_offline": (s["false_background"] / off["false_background"]
                                                   if off["false_background"]
                                                   else (1.0 if s["false_background"] == 0 else float("inf")))}
        g["all"] = g["false_background"] and g["recall"] and g["cost"]
        s["goals"] = g
        if g["all"]:
            met_by.append(name)
    return {"met_by": met_by, "bounds": {"false_background_max": fb_max, "recall_min": rec_min,
                                         "cost_ratio_max": GOAL_COST_RATIO}}


def bench_real_texture(cfg: Any, sequences: int = DEFAULTS["sequences"], frames: int = DEFAULTS["frames"],
                       size: tuple[int, int] = (DEFAULTS["height"], DEFAULTS["width"]),
                       movers: int = DEFAULTS["movers"], seed: int = DEFAULTS["seed"],
                       auair: Path = AUAIR_DIR, ard: Path = ARD_DIR) -> tuple[dict[str, dict], dict[str, Any]]:
    """The benchmark on the shared real data: (one object per mask source, the goal with the setup). When
    ``../shared`` is absent every source's object is ``{"skipped": reason}`` and so is the goal."""
    planes, vehicles, why = load_inputs(auair, ard)
    if why:
        log.warning("real-texture benchmark skipped: %s", why)
        return {name: {"skipped": why} for name in [*sources(cfg), "reference_true_h"]}, {"skipped": why}
    doc = run_real_texture(cfg, planes, vehicles, sequences, frames, size, movers, seed)
    goal = judge(doc["sources"])
    goal["setup"] = doc["setup"]
    return doc["sources"], goal


def _fmt(v: Any, spec: str) -> str:
    if isinstance(v, float) and np.isinf(v):
        return "inf"
    return "n/a" if v is None or (isinstance(v, float) and np.isnan(v)) else format(v, spec)


def markdown(sources_doc: dict[str, dict], goal: dict[str, Any]) -> list[str]:
    """The real-texture section of motion.md: one row per mask source, the goal marked met / not met."""
    L = ["## Real texture", ""]
    if "skipped" in goal:
        return L + [f"Skipped: {goal['skipped']}"]
    st = goal.get("setup", {})
    bins = [f"{a:g}-{b:g}" for a, b in zip(SPEED_BINS[:-1], SPEED_BINS[1:])]
    L += [f"{st.get('sequences')} sequences x {st.get('frames')} frames at {st.get('frame_size', ['?', '?'])[0]}x"
          f"{st.get('frame_size', ['?', '?'])[1]} (processed at max_side {st.get('processing_max_side')}), "
          f"{st.get('movers')} real vehicles per sequence driven across real stills (AU-AIR, ARD100) with known "
          "homographies; scored on the frames with both references. Recall: the dual mask covers >= 1 % of a mover's "
          "box; false background: set pixels outside every mover's box at t, t-1 and t-5 (grown by "
          f"{st.get('box_margin_px')} px) / those pixels. Speeds in px/frame at the frame resolution "
          "(targets per bin in brackets). ms/frame: the front end's own median total, this machine, this run.", "",
          "| mask source | recall | " + " | ".join(f"recall {b} px/f" for b in bins)
          + " | false background | vs offline | ms/frame (long part) | vs cascade | goal |",
          "|---|---|" + "---|" * len(bins) + "---|---|---|---|---|"]
    for name, s in sources_doc.items():
        if "recall" not in s:
            continue
        by = s.get("recall_by_speed", {})
        cells = [f"{_fmt(by.get(b, {}).get('recall'), '.3f')} ({by.get(b, {}).get('targets', 0)})" for b in bins]
        g = s.get("goals")
        if g is None:
            verdict = "reference" if name == "offline_sift" else "floor (no front end)"
        else:
            miss = [k for k in ("false_background", "recall", "cost") if not g[k]]
            verdict = "**met**" if g["all"] else "not met (" + ", ".join(miss) + ")"
        ms = s.get("ms_per_frame")
        long_part = f" ({_fmt(s.get('long_ms'), '.2f')})" if "long_ms" in s else ""
        L.append(f"| `{name}` | {_fmt(s['recall'], '.3f')} | " + " | ".join(cells)
                 + f" | {_fmt(s['false_background'], '.2e')} | "
                 f"{_fmt(g['false_background_ratio_vs_offline'], '.3g') + 'x' if g else ''} | "
                 f"{_fmt(ms, '.1f') + long_part if ms is not None else ''} | "
                 f"{_fmt(g['cost_ratio_vs_cascade'], '.2f') + 'x' if g else ''} | {verdict} |")
    b = goal.get("bounds") or {}
    met = goal.get("met_by") or []
    L += ["", f"Goal: an online mode with false background <= {GOAL_FALSE_BG_RATIO:g}x offline_sift's "
          f"(<= {_fmt(b.get('false_background_max'), '.2e')}), recall >= offline_sift's - {GOAL_RECALL_GAP:g} "
          f"(>= {_fmt(b.get('recall_min'), '.3f')}) and ms/frame <= {GOAL_COST_RATIO:g}x the cascade with the same "
          "detector: " + ("**met** by " + ", ".join(f"`{m}`" for m in met) if met else "**not met** by any online mode")
          + "."]
    return L
