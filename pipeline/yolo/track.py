"""ultralytics' own trackers (ByteTrack, BoT-SORT) on our detections, with our homography as BoT-SORT's camera-motion
compensation.

    trk = Tracker("botsort")                     # or "bytetrack", "botsort_own_gmc"
    out = trk.update(dets, frame_bgr, H_frame)   # H(t, t-1) in frame pixels (None: no estimate for this frame)
    out.boxes, out.ids, out.scores, out.classes

Trackers (:data:`TRACKERS`), each with ultralytics' yaml (``cfg/trackers/{bytetrack,botsort}.yaml``) unchanged:
- ``bytetrack``: no camera-motion compensation at all;
- ``botsort_own_gmc``: BoT-SORT with its own GMC (the yaml's ``gmc_method``, sparse optical flow): a second motion
  estimate per frame, kept for comparison;
- ``botsort``: BoT-SORT whose GMC object is swapped for :class:`HomographyGMC`, which holds the front end's
  H(t, t-1) and estimates nothing (:class:`HomographyBOTSORT`).

From H to BoT-SORT's 2x3 affine: the **local affine of H at each track** (:func:`local_affine`, the first-order
Taylor expansion of the homography at the track's predicted centre). ultralytics warps a Kalman state (centre, size,
velocities) with one 2x3 matrix (``multi_gmc``); per track, the local affine sends the centre exactly where H sends
it and maps the box extent and the velocity with H's Jacobian there, so the only error left is second order in the
box size. One least-squares affine over all boxes would instead leave, at every track, the residual of H's
perspective part, which grows with the distance from the boxes' centroid (a tilted camera, a wide view), and it is
undefined with fewer than three tracks. The cost is one 8x8 product per track.

Everything here is ultralytics' code, reached by subclassing: the association loop, the Kalman filters and
``multi_gmc`` are theirs.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from pipeline.yolo.offline import ensure_offline

ensure_offline()

from ultralytics.trackers.bot_sort import BOTSORT  # noqa: E402
from ultralytics.trackers.byte_tracker import BYTETracker  # noqa: E402
from ultralytics.trackers.utils.gmc import GMC  # noqa: E402
from ultralytics.trackers.utils.stracks import multi_gmc  # noqa: E402
from ultralytics.utils import YAML, IterableSimpleNamespace  # noqa: E402
from ultralytics.utils.checks import check_yaml  # noqa: E402


@dataclass(frozen=True)
class TrackerSpec:
    """One tracker configuration: ultralytics' tracker type, its GMC (None | 'own' | 'homography') and a label."""

    kind: str
    gmc: str | None
    label: str


TRACKERS: dict[str, TrackerSpec] = {
    "bytetrack": TrackerSpec("bytetrack", None, "ByteTrack"),
    "botsort_own_gmc": TrackerSpec("botsort", "own", "BoT-SORT, its own GMC"),
    "botsort": TrackerSpec("botsort", "homography", "BoT-SORT, our homography"),
}
"""The tracker names of ``pipeline.stream --track`` and of ``track.trackers``."""


def needs_homography(name: str) -> bool:
    """Whether tracker ``name`` takes the front end's H(t, t-1)."""
    return TRACKERS[name].gmc == "homography"


def local_affine(H: np.ndarray, x: float, y: float) -> np.ndarray:
    """The 2x3 affine that agrees with the homography ``H`` to first order at ``(x, y)``: ``A @ [x, y, 1] = H(x, y)``
    exactly, and ``A[:, :2]`` is the Jacobian of ``H`` there."""
    H = np.asarray(H, np.float64)
    p = H @ np.array([x, y, 1.0])
    w = p[2]
    u, v = p[0] / w, p[1] / w
    J = (H[:2, :2] - np.outer([u, v], H[2, :2])) / w
    A = np.empty((2, 3))
    A[:, :2] = J
    A[:, 2] = np.array([u, v]) - J @ np.array([x, y])
    return A


def homography_to_frame(H: np.ndarray, proc_shape: tuple[int, int], frame_shape: tuple[int, int]) -> np.ndarray:
    """A homography estimated at the front end's processing resolution ``proc_shape`` (h, w), in frame pixels."""
    sy, sx = proc_shape[0] / frame_shape[0], proc_shape[1] / frame_shape[1]
    if sx == 1 and sy == 1:
        return np.asarray(H, np.float64)
    S = np.diag([sx, sy, 1.0])
    Hf = np.linalg.inv(S) @ np.asarray(H, np.float64) @ S
    return Hf / Hf[2, 2]


class HomographyGMC(GMC):
    """BoT-SORT's GMC object, replaced: it holds the front end's H(t, t-1) for the current frame and never estimates
    motion itself. ``calls`` counts the frames it compensated; ``apply`` (the stock hook, used only by a stock
    BOTSORT given this object) returns the local affine at the frame centre."""

    def __init__(self) -> None:
        super().__init__(method=None)  # builds no detector, matcher or optical flow
        self.method = "homography"  # not None: the tracker's hook skips a GMC whose method is None
        self.H: np.ndarray | None = None
        self.calls = 0

    def set_homography(self, H: np.ndarray | None) -> None:
        """H(t, t-1) in frame pixels for the next update; None when the front end has no estimate (no warp)."""
        self.H = None if H is None else np.asarray(H, np.float64)

    def apply(self, raw_frame: np.ndarray, detections: Any = None) -> np.ndarray:
        self.calls += 1
        if self.H is None:
            return np.eye(2, 3)
        h, w = raw_frame.shape[:2]
        return local_affine(self.H, w / 2, h / 2)

    def reset_params(self) -> None:
        super().reset_params()
        self.H = None


class HomographyBOTSORT(BOTSORT):
    """BoT-SORT with :class:`HomographyGMC`: each track's Kalman state is warped by the local affine of H at its
    predicted centre (see the module docstring), through ultralytics' own ``multi_gmc``."""

    def __init__(self, args: Any) -> None:
        args.gmc_method = "none"  # the stock GMC is never built with an estimator: ours replaces it
        super().__init__(args)
        self.gmc = HomographyGMC()

    def _pre_first_associate(self, strack_pool: list, unconfirmed: list, img: np.ndarray | None,
                             results_high: Any) -> None:
        H = self.gmc.H
        if H is None:
            return
        self.gmc.calls += 1
        for track in [*strack_pool, *unconfirmed]:
            multi_gmc([track], local_affine(H, float(track.mean[0]), float(track.mean[1])))


class _Boxes:
    """The Results-like detections ultralytics' trackers read: ``xyxy``, ``xywh``, ``conf``, ``cls``, boolean
    indexing and ``len``."""

    def __init__(self, xyxy: np.ndarray, conf: np.ndarray, cls: np.ndarray) -> None:
        self.xyxy = np.asarray(xyxy, np.float32).reshape(-1, 4)
        self.conf = np.asarray(conf, np.float32).reshape(-1)
        self.cls = np.asarray(cls, np.float32).reshape(-1)

    @property
    def xywh(self) -> np.ndarray:
        b = self.xyxy
        return np.stack([(b[:, 0] + b[:, 2]) / 2, (b[:, 1] + b[:, 3]) / 2, b[:, 2] - b[:, 0], b[:, 3] - b[:, 1]], 1)

    def __len__(self) -> int:
        return int(self.conf.shape[0])

    def __getitem__(self, idx: Any) -> "_Boxes":
        return _Boxes(self.xyxy[idx], self.conf[idx], self.cls[idx])


@dataclass(frozen=True, eq=False)
class TrackOutput:
    """The confirmed tracks of one frame: ``boxes`` (N, 4) xyxy (the tracker's state), ``ids`` (N,) int,
    ``scores``, ``classes`` and ``det_index`` (the detection each track was updated with)."""

    boxes: np.ndarray
    ids: np.ndarray
    scores: np.ndarray
    classes: np.ndarray
    det_index: np.ndarray

    def __len__(self) -> int:
        return int(self.ids.shape[0])


def tracker_config(kind: str, overrides: Mapping[str, Any] | None = None) -> IterableSimpleNamespace:
    """ultralytics' tracker yaml of ``kind`` (``bytetrack`` | ``botsort``), with ``overrides`` (unknown keys refused)."""
    cfg = dict(YAML.load(check_yaml(f"{kind}.yaml")))
    for k, v in (overrides or {}).items():
        if k not in cfg:
            raise ValueError(f"tracker option {k!r} is not in ultralytics' {kind}.yaml (keys: {sorted(cfg)})")
        cfg[k] = v
    return IterableSimpleNamespace(**cfg)


class Tracker:
    """One of :data:`TRACKERS` over a stream of :class:`pipeline.yolo.infer.Detections`."""

    def __init__(self, name: str, overrides: Mapping[str, Any] | None = None) -> None:
        if name not in TRACKERS:
            raise ValueError(f"tracker {name!r}: expected one of {sorted(TRACKERS)}")
        self.name, self.spec = name, TRACKERS[name]
        cfg = tracker_config(self.spec.kind, overrides)
        if self.spec.kind == "bytetrack":
            self.impl: BYTETracker = BYTETracker(cfg)
        elif self.spec.gmc == "homography":
            self.impl = HomographyBOTSORT(cfg)
        else:
            self.impl = BOTSORT(cfg)
        self.settings = {k: getattr(self.impl.args, k) for k in vars(self.impl.args)}

    @property
    def needs_homography(self) -> bool:
        return self.spec.gmc == "homography"

    def reset(self) -> None:
        """A new sequence: no tracks, ids from 1 again."""
        self.impl.reset()

    def update(self, dets: Any, frame: np.ndarray, H: np.ndarray | None = None) -> TrackOutput:
        """Update with one frame's detections; ``H``: H(t, t-1) in frame pixels (ours only; None = no warp)."""
        if isinstance(self.impl, HomographyBOTSORT):
            self.impl.gmc.set_homography(H)
        out = self.impl.update(_Boxes(dets.boxes, dets.scores, dets.classes), frame)
        out = np.asarray(out, np.float32).reshape(-1, 8)
        return TrackOutput(out[:, :4].copy(), out[:, 4].astype(np.int64), out[:, 5].copy(), out[:, 6].astype(np.int64),
                           out[:, 7].astype(np.int64))
