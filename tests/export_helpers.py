"""Tiny untrained checkpoints, packed val images, a val manifest and a synthetic video for the export, latency and
stream tests. Built once per test session (cached under pytest's session temp dir)."""
from __future__ import annotations

import copy
import csv
from pathlib import Path

import cv2
import numpy as np
from omegaconf import DictConfig, OmegaConf

from pipeline.compose import compose_params
from pipeline.contracts import CLASS_NAMES

IMGSZ = 64  # model size of the test checkpoints (the smallest that keeps all three strides meaningful)
FRAME_W, FRAME_H = 160, 96  # synthetic frames
N_FRAMES = 9


def composed_smoke(root: Path) -> DictConfig:
    """The smoke profile with every path under ``root`` and tiny latency settings."""
    cfg = OmegaConf.create(compose_params(["experiment=smoke"]))
    OmegaConf.set_struct(cfg, True)
    cfg.data.interim_dir = str(root / "interim")
    cfg.train.out_dir = str(root / "models")
    cfg.train.timing_dir = str(root / "timing")
    cfg.train.imgsz = IMGSZ
    cfg.export.out_dir = str(root / "models" / "export")
    cfg.export.latency_dir = str(root / "reports" / "latency")
    cfg.export.parity_frames = 3
    cfg.export.latency_frames = 3
    cfg.export.latency_warmup = 1
    cfg.masks.online.max_features = 300
    cfg.masks.max_features = 300
    cfg.masks.min_inliers = 8
    return cfg


def save_checkpoint(model, path: Path, imgsz: int) -> None:
    """Save ``model`` the way ultralytics' trainer does (FP16 module under 'model', train args with imgsz)."""
    import torch
    from ultralytics import __version__

    path.parent.mkdir(parents=True, exist_ok=True)
    m = copy.deepcopy(model).half()
    torch.save({"epoch": -1, "model": m, "ema": None, "train_args": {"imgsz": imgsz, "task": "detect"},
                "version": __version__}, path)


def synthetic_frames(n: int = N_FRAMES, w: int = FRAME_W, h: int = FRAME_H, seed: int = 0) -> list[np.ndarray]:
    """A textured scene panned by ~1 px per frame with a bright square moving across it (BGR uint8)."""
    rng = np.random.default_rng(seed)
    big = cv2.GaussianBlur(rng.integers(0, 255, (h + 40, w + 40, 3), np.uint8), (3, 3), 0)
    frames = []
    for i in range(n):
        f = big[10 + i // 2: 10 + i // 2 + h, 10 + i: 10 + i + w].copy()
        x, y = 20 + 6 * i, 30 + 2 * i
        f[y:y + 10, x:x + 10] = (40, 220, 250)
        frames.append(f)
    return frames


def build_env(root: Path) -> DictConfig:
    """Checkpoints for rgb and dual_mga, packed val PNGs, a val manifest of synthetic frames; returns the cfg."""
    import pipeline.yolo  # noqa: F401
    from pipeline.yolo import build_model

    cfg = composed_smoke(root)
    if (root / "done").is_file():
        return cfg
    import torch

    torch.manual_seed(0)
    frames = synthetic_frames()
    packed = root / "packed" / "dual" / "images" / "val"
    packed.mkdir(parents=True, exist_ok=True)
    seq_dir = root / "raw" / "seq1"
    seq_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for i, f in enumerate(frames, start=1):
        p = seq_dir / f"{i:07d}.jpg"
        cv2.imwrite(str(p), f)
        rows.append({"sequence": "seq1", "frame": i, "image": str(p), "width": FRAME_W, "height": FRAME_H})
        mask = np.zeros(f.shape[:2], np.uint8)
        mask[30 + 2 * i: 40 + 2 * i, 20 + 6 * i: 30 + 6 * i] = 255
        small = cv2.resize(np.dstack([f, mask]), (IMGSZ, round(IMGSZ * FRAME_H / FRAME_W)), interpolation=cv2.INTER_AREA)
        cv2.imwrite(str(packed / f"seq1_{i:07d}.png"), small)
    man = root / "interim" / "val" / "manifest.csv"
    man.parent.mkdir(parents=True, exist_ok=True)
    with man.open("w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=["sequence", "frame", "image", "width", "height"])
        wr.writeheader()
        wr.writerows(rows)
    for name in ("rgb", "dual_mga"):
        v = cfg.ablation.variants[name]
        model = build_model(v, nc=len(CLASS_NAMES), mga_hidden=int(cfg.model.mga_hidden))
        model.names = {i: f"class{i}" for i in range(len(CLASS_NAMES))}
        run = Path(cfg.train.out_dir) / name
        save_checkpoint(model, run / "weights" / f"{cfg.evaluate.weights}.pt", IMGSZ)  # the checkpoint export reads
        (run / "data.yaml").write_text(
            f"path: {root / 'packed' / 'dual'}\ntrain: images/val\nval: images/val\nchannels: {v.channels}\n")
    (root / "done").write_text("ok\n")
    return cfg


def write_video(path: Path, frames: list[np.ndarray], fps: float = 10.0) -> Path:
    """Frames as an MJPG .avi (decodable by every OpenCV build)."""
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (frames[0].shape[1], frames[0].shape[0]))
    for f in frames:
        wr.write(f)
    wr.release()
    return path


def exported_env(tmp_path_factory) -> DictConfig:
    """``build_env`` + ``pipeline.export.run`` once per session; returns the cfg."""
    from pipeline import export

    root = tmp_path_factory.getbasetemp() / "export_env"
    cfg = build_env(root)
    if not (root / "exported").is_file():
        export.run(cfg)
        (root / "exported").write_text("ok\n")
    return cfg
