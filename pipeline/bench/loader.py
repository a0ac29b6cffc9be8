"""``python -m pipeline.bench loader``: training images per second through the real dataloader, 4-channel packed PNGs
(the channel-aware pipeline) against ultralytics' stock 3-channel pipeline on the same frames as JPEG, in one run.

    python -m pipeline.bench loader [--out reports/bench] [--images 64] [--batches 24]

On a GPU the dataloader may bound the training cost: this measures whether the 4-channel path (PNG decoding with an
alpha-like 4th channel, the channel-aware mosaic/perspective/HSV) keeps up with the stock RGB path. Both loaders are
ultralytics' own (``pipeline.yolo.data.train_loader``): imgsz 640, mosaic and every training augmentation, workers 2,
batch 8, the same synthetic frames (``pipeline.scene``, 1344x756 packed to 640 as the paper profile packs them).

Rows (each the median over rounds of ``--batches`` batches after a warm-up, rounds alternating between the loaders so
that both see the same machine state):

- ``jpeg_rgb_stock``: the baseline: JPEG quality 95 (VisDrone's frames are JPEG), stock ultralytics dataset;
- ``png4_level3``: the packed PNGs as pack writes them (compression level 3), channel-aware dataset;
- ``png4_level1`` / ``png4_level0``: the same with a faster PNG compression (lossless at every level);
- ``tiff4_raw``: uncompressed 4-channel TIFF (lossless, no entropy decoding);
- ``png4_cache_ram``: the level-3 PNGs with ultralytics' ``cache=ram`` (decoded once, then kept in memory: at
  VisDrone-VID scale ~24k x 640x360x4 bytes = 22 GB);
- ``png4_cache_disk``: ultralytics' ``cache=disk`` (decoded once to uncompressed ``.npy`` files beside the images).

Goal: the 4-channel loader at least 0.8x the stock one (``ratio`` = images/s of a row / of ``jpeg_rgb_stock``).
Results to ``reports/bench/loader.{json,md}``.
"""
from __future__ import annotations

import logging
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pipeline import contracts
from pipeline.bench.record import machine, write_record
from pipeline.env import versions

log = logging.getLogger(__name__)

GOAL = 0.8
IMGSZ, BATCH, WORKERS = 640, 8, 2
ROWS = ("jpeg_rgb_stock", "png4_level3", "png4_level1", "png4_level0", "tiff4_raw", "png4_cache_ram",
        "png4_cache_disk")


def write_sets(root: Path, n_images: int, seed: int = 0) -> dict[str, Path]:
    """The same frames (with their masks and labels) in every format of the benchmark; returns the image folders."""
    from pipeline.scene import sequence_seed, synthesize_sequence

    params = {"width": 1344, "height": 756, "frames": 8, "targets": [8, 12], "static_targets": [8, 12],
              "clutter": [0, 0], "classes": [1, 2, 4, 5, 6, 10], "target_size": [40, 240], "speed": [1.0, 12.0],
              "jpeg_quality": 95, "noise_sigma": 2.0, "flicker": 0.04, "jitter_px": 2.0, "motion_blur": 0.5,
              "low_contrast": 0.25}
    folders = {name: root / name / "images" / "train" for name in ("jpeg", "png3", "png1", "png0", "tiff")}
    for f in folders.values():
        f.mkdir(parents=True, exist_ok=True)
    i = 0
    seq_i = 0
    while i < n_images:
        seq = synthesize_sequence(params, sequence_seed(seed, "bench-loader", seq_i), encode_jpeg=True)
        seq_i += 1
        for t in seq.frame_numbers:
            if i >= n_images:
                break
            img = seq.image(t)
            mask = np.zeros(img.shape[:2], np.uint8)
            labels = []
            for o in seq.moving[t] + seq.statics[t]:
                if o.annotated and o.box is not None and 1 <= o.category <= len(contracts.CLASS_NAMES):
                    x, y, w, h = o.box  # category 11 ("others") is not a label (as in ingest)
                    mask[int(y):int(y + h), int(x):int(x + w)] = 255 if o.kind == "target" else 0
                    labels.append(f"{o.category - 1} {(x + w / 2) / seq.width:.6f} {(y + h / 2) / seq.height:.6f} "
                                  f"{w / seq.width:.6f} {h / seq.height:.6f}")
            packed = contracts.pack_arrays(img, mask, IMGSZ)
            stem = f"b_{i:07d}"
            cv2.imwrite(str(folders["jpeg"] / f"{stem}.jpg"), np.ascontiguousarray(packed[:, :, :3]),
                        [cv2.IMWRITE_JPEG_QUALITY, 95])
            for name, params_ in (("png3", [cv2.IMWRITE_PNG_COMPRESSION, 3]), ("png1", [cv2.IMWRITE_PNG_COMPRESSION, 1]),
                                  ("png0", [cv2.IMWRITE_PNG_COMPRESSION, 0])):
                cv2.imwrite(str(folders[name] / f"{stem}.png"), packed, params_)
            cv2.imwrite(str(folders["tiff"] / f"{stem}.tif"), packed, [cv2.IMWRITE_TIFF_COMPRESSION, 1])
            for name, folder in folders.items():
                lab = folder.parent.parent / "labels" / "train" / f"{stem}.txt"
                lab.parent.mkdir(parents=True, exist_ok=True)
                lab.write_text("\n".join(labels) + ("\n" if labels else ""))
            i += 1
    return folders


def _data(channels: int) -> dict[str, Any]:
    names = dict(enumerate(contracts.CLASS_NAMES))
    return {"names": names, "nc": len(names), "channels": channels, "pad_fill": contracts.pad_fill(channels)}


def _rate(loader: Any, batches: int) -> float:
    """Images per second over ``batches`` batches of an ultralytics dataloader (epochs chained: its iterator ends
    after one epoch, the workers stay alive)."""

    def batches_forever() -> Any:
        while True:
            yield from loader

    it = batches_forever()
    # Drain what the workers prefetched while another row was measured (prefetch_factor batches per worker, plus
    # the one in flight): only batches made while the clock runs count.
    for _ in range(WORKERS * int(getattr(loader, "prefetch_factor", None) or 2) + 1):
        next(it)
    t0 = time.perf_counter()
    n = 0
    for _ in range(batches):
        b = next(it)
        n += int(b["img"].shape[0])
    return n / (time.perf_counter() - t0)


def bench_loader(out_dir: Path, n_images: int = 64, batches: int = 24, rounds: int = 3) -> dict:
    """Measure every row (see the module docstring); write ``loader.{json,md}`` under ``out_dir``."""
    from pipeline.yolo.data import train_loader

    t_all = time.perf_counter()
    doc: dict[str, Any] = {"machine": machine(versions=versions()),
                           "setup": {"imgsz": IMGSZ, "batch": BATCH, "workers": WORKERS, "images": n_images,
                                     "batches_per_round": batches, "rounds": rounds}, "goal": f">= {GOAL}"}
    with tempfile.TemporaryDirectory(prefix="bench_loader_") as td:
        folders = write_sets(Path(td), n_images)
        doc["bytes_per_image"] = {k: int(sum(f.stat().st_size for f in folder.iterdir()) / n_images)
                                  for k, folder in folders.items()}
        specs = {"jpeg_rgb_stock": (folders["jpeg"], 3, False, False),
                 "png4_level3": (folders["png3"], 4, True, False), "png4_level1": (folders["png1"], 4, True, False),
                 "png4_level0": (folders["png0"], 4, True, False), "tiff4_raw": (folders["tiff"], 4, True, False),
                 "png4_cache_ram": (folders["png3"], 4, True, "ram"),
                 "png4_cache_disk": (folders["png1"], 4, True, "disk")}
        loaders = {k: train_loader(_data(ch), str(folder), IMGSZ, BATCH, WORKERS, aware, cache)
                   for k, (folder, ch, aware, cache) in specs.items()}
        rates: dict[str, list[float]] = {k: [] for k in ROWS}
        for r in range(rounds):
            for k in (ROWS if r % 2 == 0 else ROWS[::-1]):  # alternate the order: the same machine state for all
                rates[k].append(_rate(loaders[k], batches))
                log.info("round %d %s: %.1f images/s", r, k, rates[k][-1])
        for ld in loaders.values():
            ld.reset() if hasattr(ld, "reset") else None
    base = float(np.median(rates["jpeg_rgb_stock"]))
    doc["rows"] = {k: {"images_per_s": round(float(np.median(v)), 2), "rounds": [round(x, 2) for x in v],
                       "ratio": round(float(np.median(v)) / base, 3)} for k, v in rates.items()}
    packed = doc["rows"]["png4_level3"]["ratio"]
    doc["ratio_4ch_vs_stock"] = packed
    doc["goal_met"] = bool(packed >= GOAL)
    best = max((k for k in ROWS if k != "jpeg_rgb_stock"), key=lambda k: doc["rows"][k]["images_per_s"])
    doc["fastest_4ch"] = best
    return write_record(doc, out_dir, "loader", "Training dataloader benchmark", markdown, started=t_all)


def markdown(doc: dict) -> list[str]:
    """loader.md below its title and machine line."""
    L = [f"ultralytics' training dataloader, imgsz {IMGSZ}, batch "
         f"{BATCH}, workers {WORKERS}, mosaic and every training augmentation, {doc['setup']['images']} frames "
         f"(1344x756 packed to 640); medians of {doc['setup']['rounds']} alternating rounds of "
         f"{doc['setup']['batches_per_round']} batches, measured in one run of `python -m pipeline.bench loader`.", "",
         "| loader | images/s | ratio to stock RGB JPEG | bytes per image |", "|---|---|---|---|"]
    size = {"jpeg_rgb_stock": "jpeg", "png4_level3": "png3", "png4_level1": "png1", "png4_level0": "png0",
            "tiff4_raw": "tiff", "png4_cache_ram": "png3",
            "png4_cache_disk": "png1"}
    for k, r in doc["rows"].items():
        L.append(f"| `{k}` | {r['images_per_s']:.1f} | {r['ratio']:.2f} | {doc['bytes_per_image'][size[k]]:,} |")
    L += ["", f"Goal: the 4-channel loader (`png4_level3`, what pack writes) at least {GOAL}x the stock one: "
          f"{doc['ratio_4ch_vs_stock']:.2f}, **{'met' if doc['goal_met'] else 'not met'}**. Fastest 4-channel "
          f"variant: `{doc['fastest_4ch']}`.", ""]
    return L
