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
    assert s["frames"] == 8 and not s["frontend"] and s["backend"] == "torch" and s["frontend_kinds"] == []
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


# ------------------------------------------------------------------------------------------- pipelined, live, record
def test_pipelined_stream_gives_the_same_detections_in_the_same_order(env, tmp_path):
    from pipeline.stream import run_stream

    cfg, exp, folder, _ = env
    w = exp / "dual_mga" / "model.onnx"
    a = run_stream(folder, w, cfg, save_txt=tmp_path / "seq.txt", conf=0.0005, progress=False, pipelined=False)
    b = run_stream(folder, w, cfg, save_txt=tmp_path / "pipe.txt", conf=0.0005, progress=False, pipelined=True,
                   queue_size=1)
    assert not a["pipelined"] and b["pipelined"] and a["frames"] == b["frames"] == 8
    text = (tmp_path / "seq.txt").read_text()
    assert text and text == (tmp_path / "pipe.txt").read_text()
    assert b["throughput_fps"] > 0 and b["stages"]["latency_ms"]["median"] > 0


def test_killed_stream_leaves_a_valid_text_file(env, tmp_path):
    """SIGKILL in the middle: the text file holds complete lines, a prefix of what the full run writes."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from conftest import REPO

    cfg, exp, _, _ = env
    folder = tmp_path / "many"
    folder.mkdir()
    for i, f in enumerate(synthetic_frames(120) * 3, start=1):
        cv2.imwrite(str(folder / f"{i:07d}.png"), f)
    w = exp / "dual_mga" / "model.onnx"
    args = [sys.executable, "-m", "pipeline.stream", "--source", str(folder), "--weights", str(w), "--conf", "0.0005",
            "--no-progress", "--no-pipeline", "--params", str(tmp_path / "absent.yaml"), "--save-txt"]
    out = tmp_path / "killed.txt"
    proc = subprocess.Popen([*args, str(out)], cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        t0 = time.time()
        while time.time() - t0 < 120:
            if out.is_file() and len({ln.split(",")[0] for ln in out.read_text().splitlines()}) >= 5:
                break
            if proc.poll() is not None:
                pytest.fail("the stream ended before it could be killed")
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    killed = out.read_text()
    assert proc.returncode == -signal.SIGKILL and killed.endswith("\n")
    frames = [int(r.split(",")[0]) for r in killed.splitlines()]
    assert len(set(frames)) >= 5 and max(frames) < 360
    assert all(len(r.split(",")) == 10 for r in killed.splitlines())
    full = tmp_path / "full.txt"
    assert subprocess.run([*args, str(full), "--max-frames", str(max(frames) + 1)], cwd=REPO,
                          capture_output=True).returncode == 0
    assert full.read_text().startswith(killed)


class FakeCapture:
    """A camera: ``n`` frames whose first pixel holds their index, one every ``period`` seconds."""

    opened_with: list = []

    def __init__(self, spec, n=40, period=0.002):
        FakeCapture.opened_with.append(spec)
        self.n, self.i, self.period = n, 0, period

    def isOpened(self):
        return True

    def get(self, prop):
        return 30.0 if prop == cv2.CAP_PROP_FPS else 0.0

    def read(self):
        import time

        if self.i >= self.n:
            return False, None
        time.sleep(self.period)
        self.i += 1
        f = synthetic_frames(1)[0].copy()
        f[0, 0] = (self.i % 256, 0, 0)
        return True, f

    def release(self):
        pass


def test_webcam_index_reaches_the_reader_and_stale_frames_are_dropped():
    import time

    from pipeline.runtime import LiveSource, open_source

    FakeCapture.opened_with.clear()
    src = open_source("0", capture=lambda s: FakeCapture(s, n=60))
    assert isinstance(src, LiveSource) and FakeCapture.opened_with == [0] and src.kind == "webcam"
    got = []
    for number, frame in src:
        got.append((number, int(frame[0, 0, 0])))
        time.sleep(0.02)  # a slow consumer: the reader must drop what it cannot take
    src.close()
    assert [n for n, _ in got] == list(range(1, len(got) + 1))  # numbered as processed
    assert src.dropped > 0 and len(got) + src.dropped == src.read == 60
    idx = [i for _, i in got]
    assert idx == sorted(idx) and idx[-1] == 60  # always the newest frame, the last one included


def test_url_source_reaches_the_live_reader(env, tmp_path):
    from pipeline.stream import run_stream

    cfg, exp, _, video = env
    url = video.resolve().as_uri()  # file:///...
    assert url.startswith("file://")
    s = run_stream(url, exp / "dual_mga" / "model.onnx", cfg, save_txt=tmp_path / "u.txt", conf=0.0005,
                   progress=False)
    assert s["source_kind"] == "url" and 1 <= s["frames"] <= 8 and s["frames"] + s["dropped"] == 8
    FakeCapture.opened_with.clear()
    s = run_stream("0", exp / "rgb" / "model.onnx", cfg, progress=False, capture=lambda sp: FakeCapture(sp, n=10))
    assert FakeCapture.opened_with == [0] and s["source_kind"] == "webcam" and s["frames"] >= 1


def test_recorded_mask_kind_is_read_back(env, caplog):
    from pipeline.stream import resolve_mask_kind, run_stream
    from pipeline.yolo.infer import ChannelMismatchError, load_detector

    cfg, exp, folder, _ = env
    for f in ("model.pt", "model.onnx"):
        assert load_detector(exp / "dual_mga" / f).mask_kind == "dual"
        assert load_detector(exp / "rgb" / f).mask_kind is None
    s = run_stream(folder, exp / "dual_mga" / "model.pt", cfg, progress=False, max_frames=2)
    assert s["mask_kind"] == "dual" and s["frontend_kinds"] == ["dual"]  # the one kind the model reads, computed
    with pytest.raises(ChannelMismatchError, match="trained on dual masks"):
        run_stream(folder, exp / "dual_mga" / "model.onnx", cfg, mask_kind="short", progress=False)
    with pytest.raises(ChannelMismatchError, match="colour only"):
        run_stream(folder, exp / "rgb" / "model.onnx", cfg, mask_kind="dual", progress=False)
    assert resolve_mask_kind("long", None, 4, Path("old.pt")) == "long"  # weights without a record: the option
    assert resolve_mask_kind(None, None, 4, Path("old.pt")) == "dual" and "records no mask kind" in caplog.text


def test_device_spellings(env, tmp_path, caplog):
    import torch

    from pipeline.stream import main
    from pipeline.yolo.infer import DeviceError, load_detector, parse_device

    assert [parse_device(d) for d in ("cpu", "0", 0, "cuda", "cuda:1", "0,1", " CPU ")] == [
        "cpu", "cuda:0", "cuda:0", "cuda:0", "cuda:1", "cuda:0", "cpu"]
    with pytest.raises(DeviceError, match="expected cpu"):
        parse_device("mps")
    cfg, exp, folder, _ = env
    if torch.cuda.is_available():
        pytest.skip("a GPU is present: the no-GPU error cannot be checked here")
    for w in ("model.pt", "model.onnx"):
        with pytest.raises(DeviceError, match="--device cuda:0"):
            load_detector(exp / "dual_mga" / w, device="0")
    caplog.clear()
    assert main(["--source", str(folder), "--weights", str(exp / "dual_mga" / "model.pt"), "--device", "0",
                 "--params", str(tmp_path / "absent.yaml"), "--no-progress"]) == 2
    assert "use --device cpu" in caplog.text


def test_annotator_line_width_scales_with_the_frame():
    from pipeline.yolo.annotate import annotate

    def thickness(w, h):
        img = annotate(np.zeros((h, w, 3), np.uint8), np.array([[w * 0.3, h * 0.3, w * 0.6, h * 0.6]]), [3], [0.9],
                       {3: "car"})
        row = img[int(h * 0.5)].any(1)  # a row through the box's middle crosses the left edge (labels sit on top)
        left = int(w * 0.3)
        return int(row[left - 10: left + 10].sum())

    small, big = thickness(320, 192), thickness(2720, 1530)
    assert small >= 2 and big >= 6 and big >= small + 3  # ~0.3 % of the mean side: 2 px at 320x192, 6 at 2.7K


def test_stream_and_latency_build_the_same_onnxruntime_session(env):
    from pipeline.latency import load_detectors
    from pipeline.stream import run_stream
    from pipeline.yolo.infer import ort_settings

    cfg, exp, folder, _ = env
    s = run_stream(folder, exp / "dual_mga" / "model.onnx", cfg, progress=False, pipelined=False, max_frames=2)
    lat = load_detectors(cfg, ["dual_mga"])[("dual_mga", "onnxruntime")]
    assert s["threads"]["detector"] == lat.settings == ort_settings(None, False)
    p = run_stream(folder, exp / "dual_mga" / "model.onnx", cfg, progress=False, pipelined=True, max_frames=2,
                   threads={"opencv": 1, "detector": 1})
    assert p["threads"]["detector"] == ort_settings(1, False)  # the same options, only the thread count split


def test_interrupted_stream_leaves_a_playable_video_and_progress_true_shows_the_bar(env, tmp_path,
                                                                                   monkeypatch) -> None:
    """The video is written beside --out and moved there at close, also when the stream is interrupted
    (an .mp4 is unreadable until its index is written); progress=True enables the bar (it behaved like None)."""
    import tqdm as tqdm_mod

    import pipeline.yolo.annotate as annotate_mod
    from pipeline.stream import run_stream

    cfg, exp, folder, _ = env
    real_annotate, calls, bars = annotate_mod.annotate, {"n": 0}, []

    def dying(*a, **k):
        calls["n"] += 1
        if calls["n"] == 5:
            raise KeyboardInterrupt("killed")
        return real_annotate(*a, **k)

    real_tqdm = tqdm_mod.tqdm

    def spy(*a, **k):
        bars.append(k.get("disable"))
        return real_tqdm(*a, **k)

    monkeypatch.setattr(annotate_mod, "annotate", dying)
    monkeypatch.setattr(tqdm_mod, "tqdm", spy)
    out = tmp_path / "b.mp4"
    with pytest.raises(KeyboardInterrupt):
        run_stream(folder, exp / "dual_mga" / "model.onnx", cfg, out=out, progress=True, pipelined=False)
    assert bars == [False]
    cap = cv2.VideoCapture(str(out))
    assert cap.isOpened() and int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 4
    cap.release()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.mp4"]
