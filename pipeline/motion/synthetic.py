"""Textured frames warped by known homographies, for the motion tests and the benchmark.

A stand-in that depends on nothing but numpy and OpenCV (``pipeline.synth`` writes the project's dataset; this
makes arrays in memory): a static textured world seen by a camera whose homography drifts and jitters, with
moving targets and static look-alike clutter drawn into the world. Ground truth: ``pair_H[t]`` maps frame t-1
onto frame t, ``cam[t]`` maps world onto frame t (so ``H(t, t-k) = cam[t] @ inv(cam[t-k])``), and the moving
targets' boxes in frame coordinates.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


def texture(h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    """Multi-octave noise plus random shapes: an aerial-like, feature-rich grey texture (uint8)."""
    img = np.zeros((h, w), np.float32)
    for cell, amp in ((64, 60.0), (16, 40.0), (4, 25.0)):
        small = rng.standard_normal((max(2, h // cell), max(2, w // cell))).astype(np.float32)
        img += amp * cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)
    img = img + 128.0
    out = np.clip(img, 0, 255).astype(np.uint8)
    for _ in range(int(h * w / 2500)):
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        s = int(rng.integers(3, 20))
        col = int(rng.integers(0, 256))
        if rng.random() < 0.5:
            cv2.rectangle(out, (x, y), (x + s, y + int(rng.integers(3, 20))), col, -1)
        else:
            cv2.circle(out, (x, y), s // 2, col, -1)
    return out


@dataclass
class TextureSequence:
    """Frames (uint8 grey), ground truth pair homographies and the moving targets' boxes (x0, y0, x1, y1)."""

    frames: list[np.ndarray]
    pair_H: dict[int, np.ndarray]          # t (1-based frame number) -> H mapping frame t-1 onto t
    cam: dict[int, np.ndarray]             # t -> H mapping world onto frame t
    boxes: dict[int, list[tuple[float, float, float, float]]]  # moving targets per frame, frame coordinates
    clutter: dict[int, list[tuple[float, float, float, float]]]  # static look-alikes per frame

    def H(self, t: int, k: int) -> np.ndarray:
        """Ground-truth H(t, t-k)."""
        H = self.cam[t] @ np.linalg.inv(self.cam[t - k])
        return H / H[2, 2]


def texture_sequence(h: int = 360, w: int = 640, n: int = 8, seed: int = 0, targets: int = 6, clutter: int = 6,
                     speed: tuple[float, float] = (2.0, 5.0), size: tuple[int, int] = (10, 24),
                     drift_px: float = 3.0, jitter_px: float = 1.0, rot_deg: float = 0.3,
                     noise_sigma: float = 1.5) -> TextureSequence:
    """``n`` frames of ``h`` x ``w``: camera drift + jitter + slight rotation/zoom/perspective (a true
    homography), targets moving at ``speed`` px/frame, static clutter of the same look."""
    rng = np.random.default_rng(seed)
    margin = int(0.25 * max(h, w)) + int(n * drift_px) + 16
    WH, WW = h + 2 * margin, w + 2 * margin
    world = texture(WH, WW, rng)
    # targets and clutter: bright/dark textured squares in world coordinates
    def blob() -> tuple[np.ndarray, int]:
        s = int(rng.integers(size[0], size[1] + 1))
        base = int(rng.choice([30, 225]))
        patch = np.clip(base + rng.normal(0, 12, (s, s)), 0, 255).astype(np.uint8)
        return patch, s

    tgts = []
    for _ in range(targets):
        patch, s = blob()
        pos = np.array([rng.uniform(margin + 20, margin + w - 20 - s), rng.uniform(margin + 20, margin + h - 20 - s)])
        ang = rng.uniform(0, 2 * np.pi)
        vel = rng.uniform(*speed) * np.array([np.cos(ang), np.sin(ang)])
        tgts.append((patch, s, pos, vel))
    clut = []
    for _ in range(clutter):
        patch, s = blob()
        pos = np.array([rng.uniform(margin + 10, margin + w - 10 - s), rng.uniform(margin + 10, margin + h - 10 - s)])
        clut.append((patch, s, pos))
    static_world = world.copy()
    for patch, s, pos in clut:
        x, y = int(pos[0]), int(pos[1])
        static_world[y:y + s, x:x + s] = patch

    frames, cam, pair_H, boxes, clutter_boxes = [], {}, {}, {}, {}
    offset = np.array([margin, margin], np.float64)
    vel_cam = rng.uniform(-drift_px, drift_px, 2)
    for t in range(1, n + 1):
        offset = offset + vel_cam + rng.normal(0, jitter_px, 2)
        th = np.deg2rad(rot_deg * (t - 1) + rng.normal(0, rot_deg / 3))
        sc = 1.0 + 0.002 * (t - 1)
        c, s_ = np.cos(th) * sc, np.sin(th) * sc
        cx, cy = w / 2, h / 2
        # world -> frame: translate by -offset, rotate/scale about the frame centre, a small perspective term
        T = np.array([[1, 0, -offset[0]], [0, 1, -offset[1]], [0, 0, 1]])
        R = np.array([[c, -s_, cx - c * cx + s_ * cy], [s_, c, cy - s_ * cx - c * cy], [0, 0, 1]])
        P = np.array([[1, 0, 0], [0, 1, 0], [2e-6 * np.sin(t), 2e-6 * np.cos(t), 1]])
        C = P @ R @ T
        cam[t] = C / C[2, 2]
        img = static_world.copy()
        fb = []
        for patch, s, pos, vel in tgts:
            p = pos + vel * (t - 1)
            x, y = int(round(p[0])), int(round(p[1]))
            if 0 <= x and 0 <= y and x + s < WW and y + s < WH:
                img[y:y + s, x:x + s] = patch
                fb.append(_box_in_frame(cam[t], x, y, s))
        boxes[t] = [b for b in fb if b[2] > 0 and b[3] > 0 and b[0] < w and b[1] < h]
        clutter_boxes[t] = [_box_in_frame(cam[t], int(p[0]), int(p[1]), s) for _, s, p in clut]
        frame = cv2.warpPerspective(img, cam[t], (w, h), flags=cv2.INTER_LINEAR)
        if noise_sigma > 0:
            frame = np.clip(frame + rng.normal(0, noise_sigma, frame.shape), 0, 255).astype(np.uint8)
        frames.append(frame)
        if t > 1:
            H = cam[t] @ np.linalg.inv(cam[t - 1])
            pair_H[t] = H / H[2, 2]
    return TextureSequence(frames, pair_H, cam, boxes, clutter_boxes)


def _box_in_frame(C: np.ndarray, x: int, y: int, s: int) -> tuple[float, float, float, float]:
    pts = np.array([[[x, y]], [[x + s, y]], [[x + s, y + s]], [[x, y + s]]], np.float64)
    q = cv2.perspectiveTransform(pts, C).reshape(-1, 2)
    return float(q[:, 0].min()), float(q[:, 1].min()), float(q[:, 0].max()), float(q[:, 1].max())
