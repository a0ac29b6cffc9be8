"""Channel-aware padding and colour-only HSV, run through the real ultralytics augmentation pipeline.

The packed samples have colour values in 0..100 (never the pad grey 114) and a motion channel of 255 everywhere, so
a pixel whose colour is exactly 114 in all three channels, with a 5x5 neighbourhood of such pixels, is pure padding
(bilinear warps blend at most a couple of pixels at the edges); there the motion channel must hold the fill exactly.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from pipeline.yolo.data import (
    ChannelAwareDataset,
    ChannelAwareHSV,
    ChannelAwareLetterBox,
    ChannelAwareMosaic,
    ChannelAwareRandomPerspective,
    resolve_fill,
)
from pipeline.contracts import pad_fill
from ultralytics.cfg import get_cfg
from ultralytics.data.augment import LetterBox, Mosaic, RandomHSV, RandomPerspective

IMGSZ = 64
W, H = 64, 36  # packed frames: long side = IMGSZ, wide like VisDrone, so every geometry pads
MOTION = 255
FILLS = {"channel_aware": 0, "uniform": 114}


def _write_packed(root: Path, n: int = 4, w: int = W, h: int = H, seed: int = 0) -> Path:
    """A tiny packed split: (h, w, 4) PNGs with colour noise in 0..100, motion 255, one box each."""
    rng = np.random.default_rng(seed)
    img_dir, lbl_dir = root / "images" / "train", root / "labels" / "train"
    img_dir.mkdir(parents=True)
    lbl_dir.mkdir(parents=True)
    for i in range(n):
        im = np.empty((h, w, 4), np.uint8)
        im[..., :3] = rng.integers(0, 101, (h, w, 3), dtype=np.uint8)
        im[..., 3] = MOTION
        cv2.imwrite(str(img_dir / f"s_{i:07d}.png"), im)
        (lbl_dir / f"s_{i:07d}.txt").write_text("3 0.5 0.5 0.4 0.5\n")
    return img_dir


def _data(pad: str, channels: int = 4) -> dict:
    return {"names": {i: f"c{i}" for i in range(10)}, "nc": 10, "channels": channels, "pad_fill": pad_fill(channels, pad)}


def _hyp(**kw):
    base = dict(hsv_h=0.0, hsv_s=0.0, hsv_v=0.0, fliplr=0.5, mosaic=1.0, translate=0.2, scale=0.5)
    base.update(kw)
    return get_cfg(overrides=base)


def _dataset(
    img_dir: Path, pad: str, augment: bool = True, rect: bool = False, channels: int = 4, imgsz: int = IMGSZ, **hyp
) -> ChannelAwareDataset:
    return ChannelAwareDataset(
        img_path=str(img_dir), imgsz=imgsz, augment=augment, hyp=_hyp(**hyp), rect=rect, batch_size=2,
        stride=32, pad=0.5 if not augment else 0.0, data=_data(pad, channels), task="detect",
    )


def _img(sample: dict) -> np.ndarray:
    return sample["img"].numpy().transpose(1, 2, 0)  # CHW tensor -> HWC (4 channels are never flipped to RGB)


def _pure_pad(img: np.ndarray) -> np.ndarray:
    grey = np.all(img[..., :3] == 114, axis=2).astype(np.uint8)
    return cv2.erode(grey, np.ones((5, 5), np.uint8), borderType=cv2.BORDER_REPLICATE).astype(bool)


def _check_pads(img: np.ndarray, fill: int, min_frac: float = 0.02) -> None:
    pad = _pure_pad(img)
    if min_frac:
        assert pad.mean() > min_frac, "the test image has no padding to check"
    assert np.all(img[..., 3][pad] == fill)
    assert np.all(img[..., :3][pad] == 114)  # colour pads stay the stock grey


@pytest.fixture(scope="module")
def packed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _write_packed(tmp_path_factory.mktemp("packed"))


def test_pad_fill_and_resolve():
    assert pad_fill(4, "channel_aware") == [114, 114, 114, 0] == pad_fill(4)
    assert pad_fill(3, "channel_aware") == [114, 114, 114]
    assert pad_fill(4, "uniform") == [114] * 4
    assert resolve_fill(None, 4) == (114, 114, 114, 0)  # no fill given: the channel-aware rule
    assert resolve_fill(7, 2) == (7, 7)
    with pytest.raises(ValueError, match="one per channel"):
        resolve_fill([114, 114, 114], 4)
    with pytest.raises(ValueError):
        pad_fill(4, "zero")


@pytest.mark.parametrize("pad", ["channel_aware", "uniform"])
def test_train_pipeline_is_channel_aware_and_survives_close_mosaic(packed: Path, pad: str):
    ds = _dataset(packed, pad)

    def stock_left(t) -> list:
        found = []
        if type(t) in (Mosaic, RandomPerspective, RandomHSV, LetterBox):
            found.append(type(t).__name__)
        for sub in getattr(t, "transforms", []) or []:
            found += stock_left(sub)
        if getattr(t, "pre_transform", None) is not None:
            found += stock_left(t.pre_transform)
        return found

    assert stock_left(ds.transforms) == []
    names = {type(t).__name__ for t in ds.transforms.transforms[0].transforms}
    assert {"ChannelAwareMosaic", "ChannelAwareRandomPerspective"} <= names
    ds.close_mosaic(_hyp())
    assert stock_left(ds.transforms) == []
    assert ds.transforms.transforms[0].transforms[0].p == 0.0  # mosaic really off


@pytest.mark.parametrize("pad", ["channel_aware", "uniform"])
def test_train_with_mosaic_pads_motion_with_fill(packed: Path, pad: str):
    ds = _dataset(packed, pad, mosaic=1.0)
    for i in range(4):
        img = _img(ds[i])
        assert img.shape == (IMGSZ, IMGSZ, 4)
        _check_pads(img, FILLS[pad], min_frac=0.0)
    # over a few samples the mosaic canvas and the warp border always leave some padding
    pads = [_pure_pad(_img(ds[i])).mean() for i in range(4)]
    assert max(pads) > 0.02


@pytest.mark.parametrize("pad", ["channel_aware", "uniform"])
def test_train_after_close_mosaic_pads_motion_with_fill(packed: Path, pad: str):
    """Without mosaic the RandomPerspective border is the only pad of a training image (no LetterBox in training)."""
    ds = _dataset(packed, pad, mosaic=1.0, degrees=10.0, translate=0.2, scale=0.5)
    ds.close_mosaic(_hyp(degrees=10.0, translate=0.2, scale=0.5))
    for i in range(4):
        img = _img(ds[i])
        assert img.shape == (IMGSZ, IMGSZ, 4)
        _check_pads(img, FILLS[pad])  # 64x36 frame in a 64x64 output: always padded


@pytest.mark.parametrize("pad", ["channel_aware", "uniform"])
@pytest.mark.parametrize("rect", [False, True])
def test_val_letterbox_pads_motion_with_fill(tmp_path: Path, pad: str, rect: bool):
    """Validation letterbox, square and ``rect`` batches (128x40 frames: rect batch shape 64x160, else 128x128)."""
    img_dir = _write_packed(tmp_path, n=2, w=128, h=40)
    ds = _dataset(img_dir, pad, augment=False, rect=rect, imgsz=128)
    img = _img(ds[0])
    assert img.shape == ((64, 160, 4) if rect else (128, 128, 4))
    grey = np.all(img[..., :3] == 114, axis=2)  # no resize (scaleup=False): pads are exactly the grey pixels
    assert grey.sum() == img.shape[0] * img.shape[1] - 40 * 128
    assert np.all(img[..., 3][grey] == FILLS[pad])
    assert np.all(img[..., 3][~grey] == MOTION)


def test_mosaic9_canvas_fill(packed: Path):
    ds = _dataset(packed, "channel_aware", mosaic=1.0)
    mosaic = ChannelAwareMosaic(ds, imgsz=IMGSZ, p=1.0, n=9, fill=(114, 114, 114, 0))
    out = mosaic(ds.get_image_and_label(0))["img"]
    grey = np.all(out[..., :3] == 114, axis=2)  # mosaic pastes without interpolation: exact pad pixels
    assert grey.mean() > 0.1
    assert np.all(out[..., 3][grey] == 0)
    assert np.all(out[..., 3][~grey] == MOTION)


def test_perspective_warp_fill_direct():
    img = np.full((40, 60, 4), 50, np.uint8)
    img[..., 3] = MOTION
    rp = ChannelAwareRandomPerspective(degrees=0, translate=0.0, scale=0.0, perspective=0.0005, size=(80, 80),
                                       fill=(114, 114, 114, 0))
    from ultralytics.utils.instance import Instances

    labels = {"img": img, "cls": np.zeros((0, 1)), "instances": Instances(np.zeros((0, 4)), np.zeros((0, 0, 2)))}
    out = rp(labels)["img"]
    pad = _pure_pad(out)
    assert pad.mean() > 0.2 and np.all(out[..., 3][pad] == 0)


def test_letterbox_image_only_predictor_call():
    """The predictor calls ``LetterBox(...)(image=x)``; the per-channel fill must apply there too."""
    img = np.full((30, 64, 4), 50, np.uint8)
    img[..., 3] = MOTION
    out = ChannelAwareLetterBox((64, 64), auto=False, stride=32, fill=(114, 114, 114, 0))(image=img)
    assert out.shape == (64, 64, 4)
    assert np.all(out[:17, :, 3] == 0) and np.all(out[:17, :, :3] == 114)
    assert np.all(out[17:47, :, 3] == MOTION)


def test_hsv_changes_colour_only_and_matches_rgb():
    rng = np.random.default_rng(1)
    img4 = rng.integers(0, 256, (32, 32, 4), dtype=np.uint8)
    motion = img4[..., 3].copy()
    hsv = ChannelAwareHSV(hgain=0.5, sgain=0.5, vgain=0.5)
    np.random.seed(3)
    out4 = hsv({"img": img4.copy()})["img"]
    np.random.seed(3)
    out3 = RandomHSV(hgain=0.5, sgain=0.5, vgain=0.5)({"img": np.ascontiguousarray(img4[..., :3])})["img"]
    assert not np.array_equal(out4[..., :3], img4[..., :3])  # colour jittered ...
    assert np.array_equal(out4[..., :3], out3)  # ... exactly as an RGB image with the same draws
    assert np.array_equal(out4[..., 3], motion)  # motion channel bit-identical


def test_hsv_in_real_pipeline_leaves_motion_identical(tmp_path: Path):
    """Square frames, no geometry: the pipeline output differs from the input only by the colour jitter."""
    img_dir = _write_packed(tmp_path, n=2, w=IMGSZ, h=IMGSZ)
    ds = _dataset(img_dir, "channel_aware", mosaic=0.0, translate=0.0, scale=0.0, fliplr=0.0,
                  hsv_h=0.5, hsv_s=0.9, hsv_v=0.9)
    src = cv2.imread(str(sorted(img_dir.iterdir())[0]), cv2.IMREAD_UNCHANGED)
    out = _img(ds[0])
    assert np.array_equal(out[..., 3], src[..., 3])
    assert not np.array_equal(out[..., :3], src[..., :3])


def test_three_channel_read_of_packed_png(packed: Path):
    """The RGB baseline reads the same 4-channel files as 3 channels: colour only, stock pipeline values."""
    ds = _dataset(packed, "channel_aware", augment=False, channels=3)
    img = _img(ds[0])
    assert img.shape[2] == 3
    src = cv2.imread(str(sorted(packed.iterdir())[0]), cv2.IMREAD_UNCHANGED)
    rows = ~np.all(img == 114, axis=(1, 2))
    assert np.array_equal(img[rows][..., ::-1], src[..., :3])  # Format flips exactly-3-channel images to RGB
