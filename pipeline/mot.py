"""Multi-object tracking scores through TrackEval (HOTA, CLEAR MOT, Identity) with the VisDrone-MOT toolkit's rules.

No metric is computed here: TrackEval's own ``HOTA``, ``CLEAR`` and ``Identity`` classes score each (sequence,
class) pair from its data dict (ids relabelled 0..n-1 per pair, IoU similarities from TrackEval's box-IoU), and
their ``combine_sequences`` sums the pairs. What this module adds is the protocol of the VisDrone2018/2019-MOT
toolkit (``evaluateTrackB.m``, ``dropObjects.m``, ``classEval.m``), for real VisDrone-MOT and synthetic data alike:

- ignored regions are the category-0 boxes *and* the category-11 ("others") boxes of the frame; a ground-truth box
  or a tracker box with at least half of its area inside them is dropped (the toolkit keeps a box when
  ``inside / area < 0.5``); score-0 ground truth is not evaluated (ingest already dropped it);
- scores are computed per class over the toolkit's five MOT classes (pedestrian, car, van, truck, bus: 0-based
  classes 0, 3, 4, 5, 8, :data:`VISDRONE_MOT_CLASSES`), a tracker box counting for the class it carries in that
  frame, at IoU 0.5 (CLEAR MOT and Identity; HOTA averages its own alpha grid 0.05..0.95), and summed over
  sequences and classes (the toolkit's ``evaluateBenchmark`` over all sequence-class results);
- a ground-truth id that changes class is, per class, a separate trajectory (the toolkit's ``breakGts``).

numpy, scipy and TrackEval only (no torch, no ultralytics).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from pipeline.scoring import fraction_inside

VISDRONE_MOT_CLASSES: tuple[int, ...] = (0, 3, 4, 5, 8)
"""0-based classes the VisDrone-MOT toolkit evaluates: pedestrian, car, van, truck, bus."""
IGNORE_INSIDE = 0.5  # a box with at least this fraction of its area in ignored regions is not evaluated
IOU = 0.5  # CLEAR MOT / Identity match threshold of the toolkit


@dataclass(frozen=True)
class MotBox:
    """One box of one frame: its track or target id, 0-based class, ``xyxy`` pixels and score (1 for ground truth)."""

    frame: int
    id: int
    cls: int
    x1: float
    y1: float
    x2: float
    y2: float
    score: float = 1.0


Frames = Mapping[int, Sequence[MotBox]]


def drop_in_regions(boxes: Sequence[MotBox], regions: Iterable[Sequence[float]], height: int, width: int,
                    inside: float = IGNORE_INSIDE) -> list[MotBox]:
    """``boxes`` without those having at least ``inside`` of their area in the ``xyxy`` ``regions``."""
    regions = list(regions)
    if not boxes or not regions:
        return list(boxes)
    frac = fraction_inside(np.array([[b.x1, b.y1, b.x2, b.y2] for b in boxes]), regions, height, width)
    return [b for b, f in zip(boxes, frac) if f < inside]


def _box_ious(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    from trackeval.datasets._base_dataset import _BaseDataset

    if not len(a) or not len(b):
        return np.zeros((len(a), len(b)))
    return _BaseDataset._calculate_box_ious(a.astype(np.float64), b.astype(np.float64), box_format="x0y0x1y1")


def sequence_data(gt: Frames, pred: Frames, frames: Sequence[int], cls: int) -> dict[str, Any]:
    """TrackEval's data dict of one sequence and one class: per timestep the ids (relabelled 0..n-1) and the IoU
    similarities of the boxes of class ``cls``."""
    g_ids = sorted({b.id for f in frames for b in gt.get(f, ()) if b.cls == cls})
    t_ids = sorted({b.id for f in frames for b in pred.get(f, ()) if b.cls == cls})
    gmap, tmap = {v: i for i, v in enumerate(g_ids)}, {v: i for i, v in enumerate(t_ids)}
    data: dict[str, Any] = {"num_timesteps": len(frames), "num_gt_ids": len(g_ids), "num_tracker_ids": len(t_ids),
                            "gt_ids": [], "tracker_ids": [], "similarity_scores": [], "num_gt_dets": 0,
                            "num_tracker_dets": 0}
    for f in frames:
        gb = [b for b in gt.get(f, ()) if b.cls == cls]
        tb = [b for b in pred.get(f, ()) if b.cls == cls]
        ids_g, ids_t = [gmap[b.id] for b in gb], [tmap[b.id] for b in tb]
        if len(set(ids_g)) != len(ids_g) or len(set(ids_t)) != len(ids_t):
            raise ValueError(f"frame {f}: an id appears twice in one frame (class {cls})")
        data["gt_ids"].append(np.asarray(ids_g, int))
        data["tracker_ids"].append(np.asarray(ids_t, int))
        data["similarity_scores"].append(_box_ious(np.array([[b.x1, b.y1, b.x2, b.y2] for b in gb]).reshape(-1, 4),
                                                   np.array([[b.x1, b.y1, b.x2, b.y2] for b in tb]).reshape(-1, 4)))
        data["num_gt_dets"] += len(gb)
        data["num_tracker_dets"] += len(tb)
    return data


def score(gt: Mapping[str, Frames], pred: Mapping[str, Frames], frames: Mapping[str, Sequence[int]],
          classes: Sequence[int] = VISDRONE_MOT_CLASSES) -> dict[str, float]:
    """HOTA, DetA, AssA, MOTA, MOTP, IDF1, IDP, IDR, ID switches, ... of ``pred`` against ``gt`` (both
    ``{sequence: {frame: [MotBox]}}``, already without the boxes in ignored regions) over ``frames`` of each
    sequence and the given classes, combined over every (sequence, class) pair that has ground truth or
    tracker boxes."""
    from trackeval.metrics import CLEAR, HOTA, Identity

    quiet = {"THRESHOLD": IOU, "PRINT_CONFIG": False}
    metrics = {"HOTA": HOTA(), "CLEAR": CLEAR(dict(quiet)), "Identity": Identity(dict(quiet))}
    per: dict[str, dict[str, Any]] = {name: {} for name in metrics}
    for seq, fr in frames.items():
        for c in classes:
            data = sequence_data(gt.get(seq, {}), pred.get(seq, {}), list(fr), int(c))
            if data["num_gt_dets"] == 0 and data["num_tracker_dets"] == 0:
                continue
            for name, m in metrics.items():
                per[name][f"{seq}/{c}"] = m.eval_sequence(data)
    if not per["HOTA"]:
        raise ValueError("nothing to score: no ground truth and no tracker box in the evaluated classes")
    comb = {name: m.combine_sequences(per[name]) for name, m in metrics.items()}
    h, c, i = comb["HOTA"], comb["CLEAR"], comb["Identity"]
    return {
        "hota": float(np.mean(h["HOTA"])), "deta": float(np.mean(h["DetA"])), "assa": float(np.mean(h["AssA"])),
        "loca": float(np.mean(h["LocA"])),
        "mota": float(c["MOTA"]), "motp": float(c["MOTP"]), "id_switches": int(c["IDSW"]), "frag": int(c["Frag"]),
        "mostly_tracked": int(c["MT"]), "mostly_lost": int(c["ML"]), "false_positives": int(c["CLR_FP"]),
        "false_negatives": int(c["CLR_FN"]), "true_positives": int(c["CLR_TP"]),
        "idf1": float(i["IDF1"]), "idp": float(i["IDP"]), "idr": float(i["IDR"]),
        "gt_dets": int(c["CLR_TP"] + c["CLR_FN"]), "tracker_dets": int(c["CLR_TP"] + c["CLR_FP"]),
        "gt_ids": int(sum(int(v["MT"] + v["PT"] + v["ML"]) for v in per["CLEAR"].values())),
        "pairs": len(per["HOTA"]),
    }
