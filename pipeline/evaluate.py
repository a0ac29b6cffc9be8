"""Stage `evaluate@<run>`: score a trained run on the val split, cross-check with faster-coco-eval.

    python -m pipeline.evaluate --run dual_mga_s1 [evaluate.max_det=500 ...]      # --variant is the same option
    python -m pipeline.evaluate --run dual_mga --online cascade   # the same model on the online masks' val set

Reads ``<train.out_dir>/<run>/weights/<evaluate.weights>.pt`` (``last``: no selection; ``best``: chosen on val),
the run's dataset yaml (``data.yaml``: channels and ``pad_fill``), its training curves (``results.csv``)
and the motion state of every val box (stage motion_state), and writes (paths: :mod:`pipeline.contracts`)

- ``<evaluate.metrics_dir>/<run>.json``: numbers only (keys :data:`METRIC_KEYS`, plus ``mga_attention`` for MGA
  variants; not a DVC metric: summarize's ``map50.json`` is);
- ``<evaluate.metrics_dir>/info/<run>.json``: what the numbers are about (run, variant, seed, dataset, profile,
  weights, operating point): strings and settings, not a metric; the same on any machine (the hardware and the
  validation ms per image go to the run's timing record, ``<train.timing_dir>/<run>.json``, section ``evaluate``);
- ``<evaluate.metrics_dir>/pr/<run>.json``: ``{"pr": [{"recall", "precision"}, ...]}``, the class-mean PR curve
  at IoU 0.5 on 101 recall points (a DVC plot);
- ``<evaluate.metrics_dir>/detections/<run>.json``: the detections (conf >= ``evaluate.qualitative_conf``) on
  ``evaluate.qualitative_frames`` val images spread evenly over the val set, for the figures stage;
- ``<evaluate.metrics_dir>/curves/<run>.csv``: a copy of the run's ``results.csv``, in git, so that the figures
  stage and ``dvc plots show`` draw the training curves on a machine whose DVC cache holds no run folder.

Protocols
- Primary numbers (``map50``, ``map50_95``, ``precision``, ``recall``): ultralytics' validator with the project's
  channel-aware dataset (:mod:`pipeline.yolo.validate`), ``rect`` batches at the training image size,
  ``conf``/``iou``/``max_det`` from ``evaluate``. AP is its 101-point interpolated AP; P and R are taken at the one
  confidence that maximises the class-mean F1 at IoU 0.5 (paper Table III).
- Cross-check (``coco_map50``, ``coco_map50_95``): the *same* predictions scored by faster-coco-eval against ground
  truth read afresh from the label files (:mod:`pipeline.scoring`). Both scorers agree to a fraction of a point on
  the same inputs (ultralytics' trapezoid tops out at 0.995, COCO's at 1.0); ``crosscheck_ok`` (1/0) records
  agreement within ``evaluate.crosscheck_tol``; a disagreement is logged as an error.
- Ignored regions (VisDrone category 0): in both numbers above a detection inside an ignored region is a false
  positive. ``coco_map50_ignore`` / ``coco_map50_95_ignore`` apply the VisDrone toolkit's rule on top (ground truth
  and detections more than ``evaluate.ignore_overlap`` inside the frame's ignored regions are removed).
- Moving against static (``map50_moving``, ``map50_static``, ``recall_moving``, ``recall_static``, ``boxes_*``): the
  same predictions, ground truth split by motion state (:func:`pipeline.scoring.split_scores`: COCO's AP50; a
  detection that matches a box of the other state is neither a true nor a false positive; recall at
  ``evaluate.split_recall_conf``). How the state was decided is in the motion_state file (truth on synthetic data).
- Found apart from classified (``map50_agnostic``, ``recall_agnostic`` and their ``_moving`` / ``_static``): the same
  scores with every class merged into one (:func:`pipeline.scoring.class_agnostic_scores`), for all boxes and by
  motion state.
- Inside MGA (``mga_attention``, MGA variants): the mean attention A per level inside moving boxes, static boxes, on
  the background, and where the resized mask is set / not set (:mod:`pipeline.yolo.attention`).
- Online masks (``--online <mode>``, stage ``evaluate_online@<variant>-<mode>``, a matrix over
  ``evaluate.online_variants`` and ``evaluate.online_modes``): the same validator on the val set the online_masks
  stage packed with the online front end's dual masks of that long-interval mode, written to
  ``<evaluate.metrics_dir>/online/<variant>/<mode>.json``: ``map50``, ``map50_95``, ``precision``, ``recall``,
  ``mask_iou`` (online vs offline masks). The front end's ms per frame is this machine's: it stays in the
  online_masks stage's timing record (``<train.timing_dir>/online_masks_<mode>.json``, not a DVC output) and the
  report reads it from there, so a rerun on another machine leaves ``dvc.lock`` as it was.
"""
from __future__ import annotations

import argparse
import logging
import tempfile
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from pipeline import contracts
from pipeline.config import ConfigError, DataError, run_spec, run_stage
from pipeline.env import hardware_string
from pipeline.io import atomic_write_json, atomic_write_text
from pipeline.contracts import AGNOSTIC_KEYS, AGNOSTIC_SCOPES, MOVING, STATIC, agnostic_key
from pipeline.scoring import class_agnostic_scores, coco_scores, drop_ignored, pr_rows, scale_regions, split_scores

log = logging.getLogger("pipeline.evaluate")

METRIC_KEYS: tuple[str, ...] = (
    "map50", "map50_95", "precision", "recall", "f1",
    "coco_map50", "coco_map50_95", "coco_map50_ignore", "coco_map50_95_ignore", "crosscheck_diff", "crosscheck_ok",
    "map50_moving", "map50_static", "recall_moving", "recall_static", "boxes_moving", "boxes_static",
    *AGNOSTIC_KEYS, "params", "gflops", "gflops_imgsz", "epochs_run", "val_images", "val_instances",
)
"""Keys every metrics JSON has (numbers only; online-mask keys are added for ``evaluate.online_variants``)."""

TABLE1_IMGSZ = 640  # Table I reports complexity at 640 x 640


def regions_for(cfg: Any, predictions: Sequence[Any]) -> dict[str, list[list[float]]]:
    """Ignored regions of the validated images, as ``xyxy`` in the pixels of each image as scored."""
    interim = cfg.data.interim_dir
    ignored = contracts.read_ignored(interim, "val")
    if not ignored:
        log.warning("%s missing or empty: coco_*_ignore equals coco_*", contracts.ignored_path(interim, "val"))
        return {}
    frames = {(r.sequence, r.frame): (r.height, r.width) for r in contracts.read_manifest(interim, "val")}
    out = {}
    for p in predictions:
        seq, frame = contracts.parse_packed_stem(p.name)
        regs = ignored.get(seq, {}).get(str(frame), [])
        if regs:
            if (seq, frame) not in frames:
                raise DataError(f"{contracts.manifest_path(interim, 'val')}: no row for {seq} frame {frame} "
                                f"(packed image {p.name})")
            out[p.name] = scale_regions(regs, frames[(seq, frame)], (p.height, p.width))
    return out


def online_yaml(tmp: Path, packed: Path, run_data: dict[str, Any]) -> Path:
    """A dataset yaml for the online-mask val set ``packed`` with the run's channels and fill (label cache in
    ``tmp``: the packed folder is a DVC output and must not change)."""
    import yaml

    doc = {"path": str(packed.resolve()), "train": "images/val", "val": "images/val", "names": run_data["names"],
           "channels": int(run_data["channels"]), "pad_fill": list(run_data["pad_fill"]),
           "label_cache_dir": str(tmp.resolve())}
    path = tmp / "data.yaml"
    atomic_write_text(path, yaml.safe_dump(doc, sort_keys=False))
    return path


def qualitative(cfg: Any, predictions: Sequence[Any]) -> dict[str, Any]:
    """The detections of the figures' val images: ``evaluate.qualitative_frames`` images spread over the sorted val
    set (skipping frames without a long-interval reference while enough remain), conf >= qualitative_conf."""
    long_k = int(cfg.masks.intervals.long)
    preds = sorted(predictions, key=lambda p: p.name)
    usable = [p for p in preds if contracts.parse_packed_stem(p.name)[1] > long_k]
    n = int(cfg.evaluate.qualitative_frames)
    chosen = contracts.spread_pick(usable if len(usable) >= n else preds, n)
    c = float(cfg.evaluate.qualitative_conf)
    images = []
    for p in chosen:
        k = p.conf >= c
        images.append({"name": p.name, "height": p.height, "width": p.width, "boxes": np.round(p.boxes[k], 2),
                       "cls": p.cls[k], "conf": np.round(p.conf[k], 4)})
    return contracts.to_jsonable({"conf": c, "images": images})


def motion_states(cfg: Any, gts: Sequence[Any]) -> list[np.ndarray]:
    """The motion state of every ground-truth box of the validated images (label-row order), from motion_state."""
    doc = contracts.read_motion_state(cfg.evaluate.motion_state_dir, "val")
    out = []
    for g in gts:
        seq, frame = contracts.parse_packed_stem(g.name)
        st = np.asarray(doc["frames"].get(f"{seq}/{frame}", []), int)
        if st.size != len(g.cls):
            raise DataError(f"{contracts.motion_state_path(cfg.evaluate.motion_state_dir, 'val')}: {st.size} motion "
                            f"states for the {len(g.cls)} boxes of {g.name}; rerun `dvc repro motion_state`")
        out.append(st)
    return out


def read_curves(cfg: Any, run: str) -> str:
    """The run's ultralytics ``results.csv`` (one row per epoch): its training curves, copied next to the metrics."""
    res = contracts.run_dir(cfg.train.out_dir, run) / "results.csv"
    if not res.is_file():
        raise DataError(f"{res}: no training curves for {run!r}; run `dvc repro train@{run}`")
    return res.read_text()


def load(cfg: Any, variant: str) -> tuple[Any, Any, Path, dict[str, Any]]:
    """(variant config, ultralytics model, run data yaml, its content) of a trained run, checked."""
    from pipeline.yolo.validate import load_model

    v = run_spec(cfg, variant).variant
    weights = contracts.require_weights(cfg.train.out_dir, variant, str(cfg.evaluate.weights))
    data_yaml = contracts.run_data_yaml(cfg.train.out_dir, variant)
    data = contracts.read_data_yaml(data_yaml)
    if int(data.get("channels", v.channels)) != int(v.channels):
        raise DataError(f"{data_yaml}: channels {data.get('channels')} but variant {variant} has channels {v.channels}")
    model = load_model(weights, v.arch)
    check_channels(weights, int((getattr(model.model, "yaml", None) or {}).get("channels", v.channels)),
                   int(v.channels), data_yaml, data)
    return v, model, data_yaml, data


def check_channels(weights: Path, model_channels: int, variant_channels: int, data_yaml: Path,
                   data: dict[str, Any]) -> None:
    """The channels the weights record against the variant's and the first val image's: a DataError naming the file
    instead of a traceback from inside the network (a dual model fed colour-only images)."""
    import cv2

    if model_channels != variant_channels:
        raise DataError(f"{weights}: the weights read {model_channels} channels but the variant has {variant_channels}; "
                        f"retrain the run (`dvc repro train@{weights.parent.parent.name}`)")
    val = data_yaml.parent / str(data.get("val", ""))
    first = next((p for p in sorted(val.iterdir()) if p.suffix.lower() in (".png", ".jpg", ".jpeg")), None) \
        if val.is_dir() else None
    img = cv2.imread(str(first), cv2.IMREAD_UNCHANGED) if first is not None else None
    if img is None:
        return  # no readable val image: the validator reports the empty or unreadable set itself
    have = 1 if img.ndim == 2 else int(img.shape[2])
    if have < model_channels:
        raise DataError(f"{first}: a {have}-channel image, but {weights} reads {model_channels} channels (colour + "
                        f"motion mask); evaluate it on the packed masks set (`dvc repro pack`), or evaluate a "
                        f"{have}-channel variant")


def operating_point(cfg: Any) -> tuple[float, float, int]:
    """(conf, iou, max_det) of the evaluation protocol."""
    ev = cfg.evaluate
    return float(ev.conf), float(ev.iou), int(ev.max_det)


def run_online(cfg: Any, variant: str, mode: str) -> dict[str, Any]:
    """Score ``variant`` on the online-mask val set of long-interval ``mode``; write the online metrics."""
    from pipeline.yolo.validate import validate

    v, model, _, data = load(cfg, variant)
    contracts.refuse_oracle(str(v.mask), f"evaluate --online: {variant!r}")
    if int(v.channels) != 4:
        raise ConfigError(f"evaluate --online: {variant!r} is not a motion variant (channels {v.channels}); only "
                          "those see the online masks")
    packed = contracts.online_packed(cfg.data.packed_dir, mode, str(v.mask))
    stats = contracts.read_json(contracts.online_stats_path(packed), f"run `dvc repro online_masks@{mode}`")
    with tempfile.TemporaryDirectory(prefix="evaluate-online-") as tmp:
        onl = validate(model, online_yaml(Path(tmp), packed, data), v.arch, int(cfg.train.imgsz),
                       int(cfg.train.batch), *operating_point(cfg), str(cfg.train.device))
    r6 = lambda x: round(float(x), 6)  # noqa: E731
    out = {"map50": r6(onl.map50), "map50_95": r6(onl.map50_95), "precision": r6(onl.precision),
           "recall": r6(onl.recall), "mask_iou": stats["mask_iou"] if stats["mask_iou"] is not None else 0.0,
           "frames": stats["frames"]}
    log.info("%s on online masks (%s): mAP50 %.4f, mask IoU with the offline masks %s", variant, mode, onl.map50,
             stats["mask_iou"])
    atomic_write_json(contracts.online_metrics_path(cfg.evaluate.metrics_dir, variant, mode), out)
    return out


def run(cfg: Any, variant: str, online: str | None = None) -> dict[str, Any]:
    """Evaluate ``variant`` on val (``online``: on the online-mask val set of that long mode); write and return its
    metrics."""
    from pipeline.yolo.complexity import count_gflops, count_params
    from pipeline.yolo.validate import ground_truth, validate

    if online:
        return run_online(cfg, variant, online)
    ev = cfg.evaluate
    v, model, data_yaml, data = load(cfg, variant)
    curves = read_curves(cfg, variant)
    channels = int(v.channels)
    imgsz, device, batch = int(cfg.train.imgsz), str(cfg.train.device), int(cfg.train.batch)
    op = operating_point(cfg)
    log.info("evaluate %s on %s (val), imgsz %d, conf %g, iou %g, max_det %d", variant, data_yaml, imgsz, *op)
    val = validate(model, data_yaml, v.arch, imgsz, batch, *op, device)

    # independent cross-check: same predictions, GT from the label files, faster-coco-eval
    gts = ground_truth(val.predictions, val.im_files)
    coco = coco_scores(gts, val.predictions, val.nc, int(ev.max_det))
    diff = max(abs(val.map50 - coco["map50"]), abs(val.map50_95 - coco["map50_95"]))
    ok = bool(diff <= float(ev.crosscheck_tol))
    if ok:
        log.info("cross-check ok: ultralytics mAP50 %.4f / mAP50-95 %.4f, faster-coco-eval %.4f / %.4f",
                 val.map50, val.map50_95, coco["map50"], coco["map50_95"])
    else:
        log.error("CROSS-CHECK FAILED for %s: ultralytics mAP50 %.4f / mAP50-95 %.4f vs faster-coco-eval %.4f / "
                  "%.4f (|diff| %.4f > tol %.4f)", variant, val.map50, val.map50_95, coco["map50"],
                  coco["map50_95"], diff, float(ev.crosscheck_tol))
    regions = regions_for(cfg, val.predictions)
    gts_i, gt_removed = drop_ignored(gts, regions, float(ev.ignore_overlap))
    dts_i, dt_removed = drop_ignored(val.predictions, regions, float(ev.ignore_overlap))
    coco_i = coco_scores(gts_i, dts_i, val.nc, int(ev.max_det))

    states = motion_states(cfg, gts)
    split = {st: split_scores(gts, states, val.predictions, code, iou=0.5, recall_conf=float(ev.split_recall_conf),
                              max_det=int(ev.max_det)) for st, code in (("moving", MOVING), ("static", STATIC))}
    agnostic = class_agnostic_scores(gts, states, val.predictions, iou=0.5, recall_conf=float(ev.split_recall_conf),
                                     max_det=int(ev.max_det))

    net = model.model
    r6 = lambda x: round(float(x), 6)  # noqa: E731
    nan_none = lambda x: None if x != x else r6(x)  # noqa: E731  (a split without boxes has no AP)
    metrics: dict[str, Any] = {
        "map50": r6(val.map50), "map50_95": r6(val.map50_95), "precision": r6(val.precision),
        "recall": r6(val.recall),
        "f1": r6(2 * val.precision * val.recall / (val.precision + val.recall)) if val.precision + val.recall else 0.0,
        "coco_map50": r6(coco["map50"]), "coco_map50_95": r6(coco["map50_95"]),
        "coco_map50_ignore": r6(coco_i["map50"]), "coco_map50_95_ignore": r6(coco_i["map50_95"]),
        "crosscheck_diff": r6(diff), "crosscheck_ok": int(ok),
        "map50_moving": nan_none(split["moving"]["ap50"]), "map50_static": nan_none(split["static"]["ap50"]),
        "recall_moving": nan_none(split["moving"]["recall"]), "recall_static": nan_none(split["static"]["recall"]),
        "boxes_moving": split["moving"]["boxes"], "boxes_static": split["static"]["boxes"],
        **{agnostic_key(m, sc): nan_none(agnostic[sc][k])
           for m, k in (("map50", "ap50"), ("recall", "recall")) for sc in AGNOSTIC_SCOPES},
        "params": int(count_params(net)), "gflops": round(float(count_gflops(net, TABLE1_IMGSZ, channels)), 3),
        "gflops_imgsz": round(float(count_gflops(net, imgsz, channels)), 3),
        "epochs_run": max(0, len(curves.splitlines()) - 1),
        "val_images": len(val.predictions), "val_instances": int(sum(len(g.cls) for g in gts)),
    }
    if str(v.fusion) == "mga":
        from pipeline.yolo.attention import attention_stats, packed_inputs

        files = contracts.run_val_images(cfg.train.out_dir, variant)
        metrics["mga_attention"] = attention_stats(net, packed_inputs(files, gts, states), imgsz)
        log.info("MGA attention (mean A): %s", metrics["mga_attention"])
    spec = run_spec(cfg, variant)
    state_doc = contracts.read_motion_state(ev.motion_state_dir, "val")
    info = {
        "run": variant, "variant": spec.variant_name, "seed": spec.seed,
        "motion_state": {k: state_doc[k] for k in ("method", "threshold_px_per_frame", "interval", "counts",
                                                   "estimate_agreement")},
        "arch": str(v.arch), "mask": str(v.mask), "channels": channels, "fusion": str(v.fusion),
        "pad": str(v.pad), "dataset": f"{cfg.data.source} ({cfg.data.raw_dir})", "profile": str(cfg.profile),
        "epochs": int(cfg.train.epochs), "imgsz": imgsz, "batch": batch,
        "weights": str(contracts.weights_path(cfg.train.out_dir, variant, str(ev.weights))), "conf": op[0],
        "iou": op[1], "max_det": op[2], "crosscheck_tol": float(ev.crosscheck_tol), "ignored_gt_removed": gt_removed,
        "ignored_dt_removed": dt_removed,
    }
    d = ev.metrics_dir
    atomic_write_json(contracts.pr_path(d, variant), {"pr": pr_rows(val.px, val.prec_values)})
    atomic_write_text(contracts.curves_path(d, variant), curves)
    atomic_write_json(contracts.detections_path(d, variant), qualitative(cfg, val.predictions))
    atomic_write_json(contracts.info_path(d, variant), info)
    atomic_write_json(contracts.metrics_path(d, variant), metrics)
    # this machine's numbers: beside the outputs, so that a rerun elsewhere leaves dvc.lock unchanged
    contracts.update_timing(cfg.train.timing_dir, variant, "evaluate",
                            {"hardware": hardware_string(device), "speed_ms": val.speed})
    log.info("wrote %s: mAP50 %.4f mAP50-95 %.4f P %.4f R %.4f (COCO %.4f / %.4f, crosscheck_ok=%s)",
             contracts.metrics_path(d, variant), val.map50, val.map50_95, val.precision, val.recall, coco["map50"],
             coco["map50_95"], ok)
    return metrics


def _add_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--run", "--variant", dest="variant", required=True,
                        help="run to evaluate (ablation.runs.<name>; a seed-0 run is named like its variant)")
    parser.add_argument("--online", default=None, metavar="MODE",
                        help="score on the online front end's val masks of this long mode (online_masks stage)")


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point."""
    return run_stage("pipeline.evaluate", __doc__.split("\n", 1)[0], run, argv, extra=_add_args)


if __name__ == "__main__":
    raise SystemExit(main())
