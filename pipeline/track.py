"""Stage ``track@<variant>-<tracker>``: multi-object tracking on a trained variant's detections, scored with TrackEval.

    python -m pipeline.track --variant dual_mga --tracker botsort [key=value ...]

Beyond the paper (its future work). For every val sequence of ``<data.interim_dir>/val/manifest.csv`` in frame
order, the online front end is replayed frame by frame exactly as the stream runs it (:mod:`pipeline.runtime`,
one stage after the other), the variant's detector (``<train.out_dir>/<variant>/weights/<evaluate.weights>.pt``, the
seed-0 run)
gets the mask of its kind when it takes 4 channels, and ultralytics' tracker ``<tracker>`` (:mod:`pipeline.yolo.track`:
``bytetrack``, ``botsort_own_gmc`` = BoT-SORT with its own sparse-optical-flow GMC, ``botsort`` = BoT-SORT with our
H(t, t-1) as its GMC) links the detections (``track.conf`` floor, ultralytics' `yolo track` default 0.1). For a
3-channel detector with ``botsort`` the front end runs for the homography only; its masks are not fed.

Scored against the ground-truth ids of ``<interim>/val/tracks.csv`` by :mod:`pipeline.mot` (TrackEval's HOTA,
CLEAR MOT and Identity, the VisDrone-MOT toolkit's rules: ignored regions = category 0 (``ignored.json``) and 11
(``others.json``) boxes, a box at least half inside them is not evaluated; classes ``track.classes``).

Writes (paths: :mod:`pipeline.contracts`):
- ``<evaluate.metrics_dir>/track_<variant>_<tracker>.json`` (numbers only; not a DVC metric): ``hota``, ``deta``,
  ``assa``, ``loca``, ``mota``, ``motp``, ``idf1``, ``idp``, ``idr``, ``id_switches``, ``frag``, ``mostly_tracked``,
  ``mostly_lost``, ``false_positives``, ``false_negatives``, ``true_positives``, ``gt_dets``, ``tracker_dets``,
  ``gt_ids``, ``pairs``, ``frames``, ``sequences``, ``frontend_for_tracker`` (1 when the front end ran only for the
  tracker's homography);
- ``<evaluate.metrics_dir>/info/track_<variant>_<tracker>.json``: the strings and settings (tracker label and
  ultralytics options, weights, profile, dataset, classes);
- this machine's timings, in the timing record ``<train.timing_dir>/track_<variant>_<tracker>.json`` (section
  ``track``; committed, never a DVC output, so a rerun on unchanged inputs leaves ``dvc.lock`` as it was):
  ``tracker_ms`` (mean ms of the tracker's update per frame), ``frontend_ms`` (mean ms of the front end per frame;
  0 when it does not run), ``detector_ms``, ``hardware``.
"""
from __future__ import annotations

import logging
from typing import Any, Iterator, Sequence

import numpy as np
from omegaconf import DictConfig, OmegaConf

from pipeline import contracts
from pipeline.config import ConfigError, DataError, run_stage, variant as get_variant
from pipeline.env import hardware_string
from pipeline.frontend_config import make_frontend, stream_id
from pipeline.io import atomic_write_json
from pipeline.mot import MotBox, drop_in_regions, score
from pipeline.runtime import OnlineRuntime

log = logging.getLogger("pipeline.track")


def _frames(rows: Sequence[contracts.FrameRow]) -> Iterator[tuple[int, np.ndarray]]:
    import cv2

    for r in rows:
        img = cv2.imread(str(contracts.resolve(r.image)), cv2.IMREAD_COLOR)
        if img is None:
            raise DataError(f"{r.image}: unreadable frame (listed in the val manifest); {contracts.INGEST_HINT}")
        yield r.frame, img


def _regions(ign: dict, oth: dict, seq: str, frame: int) -> list[list[float]]:
    """Ignored regions (category 0 and 11) of one frame as ``xyxy``."""
    regs = [*ign.get(seq, {}).get(str(frame), []), *oth.get(seq, {}).get(str(frame), [])]
    return [[float(x), float(y), float(x + w), float(y + h)] for x, y, w, h in regs]


def run(cfg: DictConfig, variant: str, tracker: str, detector: Any = None) -> dict[str, Any]:
    """Track ``variant``'s detections with ``tracker`` over the val sequences; write and return the metrics.
    ``detector``: an already loaded detector instead of the variant's checkpoint (tests)."""
    from pipeline.yolo.infer import WeightsError, load_detector
    from pipeline.yolo.track import TRACKERS, Tracker

    if tracker not in TRACKERS:
        raise ConfigError(f"--tracker {tracker!r}: expected one of {sorted(TRACKERS)}")
    t = cfg.track
    v = get_variant(cfg, variant)
    if detector is None:
        weights = contracts.require_weights(cfg.train.out_dir, variant, str(cfg.evaluate.weights))
        try:
            det = load_detector(weights, device=str(t.device))
        except WeightsError as exc:
            raise DataError(f"{exc} (track.device={t.device})") from exc
    else:
        det, weights = detector, detector.weights
    channels = int(v.channels)
    if det.channels != channels:
        raise DataError(f"{weights}: {det.channels} input channels, variant {variant!r} has {channels}; retrain it")
    kind = str(v.mask) if channels == 4 else None
    contracts.refuse_oracle(kind, f"track: variant {variant!r}")
    if kind is not None and det.mask_kind is not None and det.mask_kind != kind:
        raise DataError(f"{weights}: trained on {det.mask_kind} masks (recorded), variant {variant!r} says {kind}")
    trk = Tracker(tracker)
    use_frontend = channels == 4 or trk.needs_homography
    frontend = make_frontend(cfg, "online", kinds=[kind] if kind else []) if use_frontend else None  # its kind only
    rt = OnlineRuntime(det, frontend, kind or "dual", channels == 4, trk, float(t.conf), float(t.iou), int(t.max_det))

    interim = cfg.data.interim_dir
    seqs = contracts.by_sequence(contracts.read_manifest(interim, "val"))
    if not seqs:
        raise DataError(f"{contracts.manifest_path(interim, 'val')}: no val frames; {contracts.INGEST_HINT}")
    truth = contracts.read_tracks(interim, "val")
    ign, oth = contracts.read_ignored(interim, "val"), contracts.read_others(interim, "val")
    limit = int(t.max_frames) or None
    gt: dict[str, dict[int, list[MotBox]]] = {}
    pred: dict[str, dict[int, list[MotBox]]] = {}
    frames: dict[str, list[int]] = {}
    ms: dict[str, list[float]] = {"tracker_ms": [], "frontend_ms": [], "detector_ms": []}
    from tqdm import tqdm

    for seq, rows in tqdm(seqs.items(), desc=f"track {variant} {tracker}", unit="seq", disable=None):
        rows = rows[:limit]
        rt.reset(stream_id("val", seq))
        frames[seq] = [r.frame for r in rows]
        size = {r.frame: (r.height, r.width) for r in rows}
        gt[seq], pred[seq] = {}, {}
        for res in rt.run(_frames(rows)):
            h, w = size[res.number]
            regs = _regions(ign, oth, seq, res.number)
            g = [MotBox(res.number, b.target_id, b.cls, b.left, b.top, b.left + b.width, b.top + b.height)
                 for b in truth.get((seq, res.number), [])]
            tr = res.tracks
            p = [MotBox(res.number, int(i), int(c), *map(float, box), float(s))
                 for box, i, s, c in zip(tr.boxes, tr.ids, tr.scores, tr.classes)]
            gt[seq][res.number] = drop_in_regions(g, regs, h, w)
            pred[seq][res.number] = drop_in_regions(p, regs, h, w)
            ms["tracker_ms"].append(res.timings["tracker_ms"])
            ms["frontend_ms"].append(res.timings["frontend_ms"] if use_frontend else 0.0)
            ms["detector_ms"].append(res.timings["detector_ms"])
    classes = [int(c) for c in t.classes]
    try:
        m = score(gt, pred, frames, classes)
    except ValueError as exc:
        raise DataError(f"{variant}/{tracker}: {exc} (classes {classes}; track.classes)") from exc
    r6 = lambda x: round(float(x), 6)  # noqa: E731
    metrics = {k: (r6(x) if isinstance(x, float) else int(x)) for k, x in m.items()}
    metrics.update(frames=int(sum(len(f) for f in frames.values())), sequences=len(frames),
                   frontend_for_tracker=int(use_frontend and channels == 3))
    timing = {k: r6(np.mean(x)) for k, x in ms.items()}
    spec = TRACKERS[tracker]
    info = {"variant": variant, "tracker": tracker, "label": spec.label, "ultralytics_tracker": spec.kind,
            "gmc": spec.gmc or "none", "tracker_settings": {k: str(x) for k, x in trk.settings.items()},
            "weights": str(weights), "channels": channels, "mask_kind": kind, "conf": float(t.conf),
            "iou": float(t.iou), "max_det": int(t.max_det), "max_frames": limit, "classes": classes,
            "class_names": [contracts.CLASS_NAMES[c] for c in classes], "profile": str(cfg.profile),
            "dataset": f"{cfg.data.source} ({cfg.data.raw_dir})",
            "front_end": OmegaConf.to_container(cfg.masks.online, resolve=True) if use_frontend else None,
            "protocol": "TrackEval HOTA/CLEAR/Identity, VisDrone-MOT toolkit rules (pipeline.mot)"}
    d = cfg.evaluate.metrics_dir
    atomic_write_json(contracts.track_info_path(d, variant, tracker), info)
    atomic_write_json(contracts.track_metrics_path(d, variant, tracker), metrics)
    contracts.update_timing(cfg.train.timing_dir, f"track_{variant}_{tracker}", "track",
                            {**timing, "hardware": hardware_string(str(t.device))})
    log.info("wrote %s: HOTA %.3f MOTA %.3f IDF1 %.3f, %d ID switches, tracker %.2f ms/frame",
             contracts.track_metrics_path(d, variant, tracker), metrics["hota"], metrics["mota"], metrics["idf1"],
             metrics["id_switches"], timing["tracker_ms"])
    return metrics


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pipeline.track --variant V --tracker T [key=value ...]``."""
    def extra(p: Any) -> None:
        p.add_argument("--variant", required=True, help="a trained variant (ablation.variants; seed-0 run)")
        p.add_argument("--tracker", required=True, help="bytetrack | botsort_own_gmc | botsort")

    return run_stage("pipeline.track", __doc__.split("\n\n")[0], run, argv, extra)


if __name__ == "__main__":
    raise SystemExit(main())
