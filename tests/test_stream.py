"""pipeline.stream: online inference on a frame folder, a video and the real ARD100 frames; clear errors."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from export_helpers import exported_env, synthetic_frames, write_video

REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "ard100-phantom05" / "sequences" / "phantom05_0600"


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    cfg = exported_env(tmp_path_factory)
    root = tmp_path_factory.getbasetemp() / "stream_src"
    folder = root / "frames"
    folder.mkdir(parents=True, exist_ok=True)
    frames = synthetic_frames(8)
    for i, f in enumerate(frames, start=1):
        cv2.imwrite(str(folder / f"{i:07d}.png"), f)
    video = write_video(root / "clip.avi", frames)
    return cfg, Path(cfg.export.out_dir), folder, video


def test_stream_on_a_frame_folder_with_onnx(env, tmp_path) -> None:
    from pipeline.stream import run_stream

    cfg, exp, folder, _ = env
    s = run_stream(folder, exp / "dual_mga" / "model.onnx", cfg, out=tmp_path / "a.mp4", save_txt=tmp_path / "d.txt",
                   conf=0.0005, progress=False)
    assert s["frames"] == 8 and s["frontend"] and s["channels"] == 4 and s["backend"] == "onnxruntime"
    assert s["stages"]["frontend_ms"]["median"] > 0 and s["fps"]["median"] > 0
    rows = [r.split(",") for r in (tmp_path / "d.txt").read_text().splitlines()]
    assert len(rows) == s["detections"] > 0
    assert all(len(r) == 10 and r[1] == "-1" and r[8] == r[9] == "-1" and 1 <= int(r[7]) <= 10 for r in rows)
    assert {int(r[0]) for r in rows} <= set(range(1, 9))
    cap = cv2.VideoCapture(str(tmp_path / "a.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 8
    cap.release()


def test_stream_on_a_video_with_torch_rgb(env, tmp_path) -> None:
    from pipeline.stream import run_stream

    cfg, exp, _, video = env
    s = run_stream(video, exp / "rgb" / "model.pt", cfg, save_txt=tmp_path / "d.txt", progress=False)
    assert s["frames"] == 8 and not s["frontend"] and s["backend"] == "torch"
    assert s["stages"]["frontend_ms"]["median"] is None


def test_stream_cli_and_summary(env, tmp_path) -> None:
    import json

    from pipeline.stream import main

    cfg, exp, folder, _ = env
    rc = main(["--source", str(folder), "--weights", str(exp / "dual_mga" / "model.pt"), "--no-progress",
               "--summary-json", str(tmp_path / "s.json"), "--params", str(tmp_path / "absent.yaml")])
    assert rc == 0
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["frames"] == 8 and set(s["stages"]) >= {"frontend_ms", "detector_ms", "end_to_end_ms"}


@pytest.mark.skipif(not REAL.is_dir(), reason="ARD100 phantom05 frames not present")
def test_stream_on_real_frames(env, tmp_path) -> None:
    from pipeline.stream import run_stream

    cfg, exp, _, _ = env
    s = run_stream(REAL, exp / "dual_mga" / "model.onnx", cfg, out=tmp_path / "real.avi",
                   save_txt=tmp_path / "real.txt", progress=False)
    assert s["frames"] == 11 and s["frontend"]
    assert s["stages"]["frontend_ms"]["median"] > 0


def test_clear_errors(env, tmp_path, caplog) -> None:
    from pipeline.stream import StreamError, main, run_stream
    from pipeline.yolo.infer import ChannelMismatchError, WeightsError

    cfg, exp, folder, video = env
    onnx4, onnx3 = exp / "dual_mga" / "model.onnx", exp / "rgb" / "model.onnx"
    with pytest.raises(StreamError, match="no such video file or frame folder"):
        run_stream(tmp_path / "nope.mp4", onnx4, cfg, progress=False)
    (tmp_path / "bad.mp4").write_bytes(b"garbage" * 100)
    with pytest.raises(StreamError, match="bad.mp4"):
        run_stream(tmp_path / "bad.mp4", onnx4, cfg, progress=False)
    (tmp_path / "empty").mkdir()
    with pytest.raises(StreamError, match="holds no frames"):
        run_stream(tmp_path / "empty", onnx4, cfg, progress=False)
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "0000001.jpg").write_bytes(b"not a jpeg")
    with pytest.raises(StreamError, match="unreadable image"):
        run_stream(broken, onnx4, cfg, progress=False)
    (tmp_path / "w.tflite").write_bytes(b"x")
    with pytest.raises(WeightsError, match="unsupported weights kind"):
        run_stream(folder, tmp_path / "w.tflite", cfg, progress=False)
    with pytest.raises(ChannelMismatchError, match="--mask on"):
        run_stream(folder, onnx3, cfg, mask="on", progress=False)
    with pytest.raises(ChannelMismatchError, match="--mask off"):
        run_stream(folder, onnx4, cfg, mask="off", progress=False)
    caplog.clear()
    assert main(["--source", str(tmp_path / "nope"), "--weights", str(onnx4), "--params", "absent.yaml"]) == 2
    assert "no such video file" in caplog.text
