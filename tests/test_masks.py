"""Stage `masks`: outputs, determinism across n_jobs/backends, resume after a kill, fingerprint, stale files,
edge cases (sequence start, gaps, blank frames, frames of another size)."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from omegaconf import OmegaConf

import pipeline.masks as masks_mod
from pipeline.config import ConfigError, DataError
from pipeline.masks import mask_path, run, stats_path
from pipeline.motion.kinds import KINDS
from fixtures.texture import texture_sequence

H, W = 144, 224


def write_split(interim: Path, raw: Path, split: str, seqs: dict[str, dict[int, np.ndarray]]) -> None:
    """Frames as JPEGs under ``raw`` and a manifest.csv as ingest writes it."""
    rows = []
    for seq, frames in seqs.items():
        for n, img in sorted(frames.items()):
            p = raw / split / seq / f"{n:07d}.jpg"
            p.parent.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(p), img, [cv2.IMWRITE_JPEG_QUALITY, 95])
            rows.append((seq, n, str(p), img.shape[1], img.shape[0]))
    (interim / split).mkdir(parents=True, exist_ok=True)
    with (interim / split / "manifest.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["sequence", "frame", "image", "width", "height"])
        w.writerows(rows)


def frames_of(seed: int, n: int = 8) -> dict[int, np.ndarray]:
    return dict(enumerate(texture_sequence(H, W, n=n, seed=seed, targets=4, clutter=3).frames, start=1))


@pytest.fixture
def stage(smoke_cfg, tmp_path):
    """A config whose manifests list two tiny train sequences and one val sequence."""
    interim, raw = Path(smoke_cfg.data.interim_dir), tmp_path / "frames"
    write_split(interim, raw, "train", {"s1": frames_of(1), "s2": frames_of(2, 6)})
    write_split(interim, raw, "val", {"v1": frames_of(3, 7)})
    smoke_cfg.masks.n_jobs = 1
    smoke_cfg.masks.max_features = 1000
    smoke_cfg.data.splits = ["train", "val"]
    return smoke_cfg, interim, raw


def snapshot(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*.png"))}


def stats_frames(out: Path) -> dict:
    return {str(p.relative_to(out)): json.loads(p.read_text())["frames"] for p in sorted((out / "stats").rglob("*.json"))}


def die_at_write(monkeypatch, n: int, exc: BaseException, flush: int) -> None:
    """The n-th mask PNG write of the next run raises ``exc`` (a kill, a failing disk); stats flushed every ``flush``
    frames. ``monkeypatch.undo()`` heals it."""
    real = masks_mod.atomic_imwrite
    calls = {"n": 0}

    def dying(path, img, params=None):
        calls["n"] += 1
        if calls["n"] == n:
            raise exc
        return real(path, img, params)

    monkeypatch.setattr(masks_mod, "atomic_imwrite", dying)
    monkeypatch.setattr(masks_mod, "STATS_FLUSH_FRAMES", flush)


def test_outputs_and_interval_rules(stage):
    cfg, _, _ = stage
    summary = run(cfg)
    out = Path(cfg.masks.out_dir)
    assert summary["frames"] == 21 and summary["computed"] == 21
    for kind in KINDS:
        for seq, n in (("s1", 8), ("s2", 6)):
            for t in range(1, n + 1):
                m = cv2.imread(str(mask_path(out, kind, "train", seq, t)), cv2.IMREAD_UNCHANGED)
                assert m.shape == (H, W) and m.dtype == np.uint8 and set(np.unique(m)) <= {0, 255}
    st = json.loads(stats_path(out, "train", "s1").read_text())
    assert st["complete"] and list(st["frames"]) == [str(t) for t in range(1, 9)]
    f1, f3, f8 = st["frames"]["1"], st["frames"]["3"], st["frames"]["8"]
    assert f1["short"]["reason"] == "missing_reference" and f1["long"]["failed"]
    assert f3["short"]["ok"] and f3["long"]["reason"] == "missing_reference" and f3["dual_fraction"] == 0
    assert f8["short"]["ok"] and f8["long"]["ok"] and f8["long"]["inliers"] >= 15
    assert f8["short"]["reproj_err_px"] < 1.5
    assert 0 < f8["dual_fraction"] < 0.05
    assert not cv2.imread(str(mask_path(out, "dual", "train", "s1", 3)), 0).any()
    assert cv2.imread(str(mask_path(out, "short", "train", "s1", 3)), 0).any()
    assert json.loads((out / "fingerprint.json").read_text())["hash"] == st["fingerprint"]
    assert not list(out.rglob("*.tmp"))


def test_bit_identical_for_any_n_jobs_and_backend(stage, tmp_path):
    cfg, _, _ = stage
    run(cfg)
    ref = snapshot(Path(cfg.masks.out_dir))
    ref_stats = stats_frames(Path(cfg.masks.out_dir))
    for n_jobs, backend in ((2, "loky"), (2, "threading")):
        cfg.masks.out_dir = str(tmp_path / f"masks_{n_jobs}_{backend}")
        cfg.masks.n_jobs, cfg.masks.backend = n_jobs, backend
        run(cfg)
        assert snapshot(Path(cfg.masks.out_dir)) == ref, (n_jobs, backend)
        assert stats_frames(Path(cfg.masks.out_dir)) == ref_stats


def test_resume_after_kill_recomputes_only_unfinished(stage, monkeypatch):
    cfg, _, _ = stage
    clean = run(cfg)
    out = Path(cfg.masks.out_dir)
    ref = snapshot(out)
    # kill: a fresh run dies after 10 frames' worth of PNGs (in the middle of a frame's three writes)
    import shutil
    shutil.rmtree(out)
    die_at_write(monkeypatch, 32, KeyboardInterrupt("killed"), flush=4)
    with pytest.raises(KeyboardInterrupt):
        run(cfg)
    monkeypatch.undo()
    # every PNG that exists is complete (written whole, then renamed)
    for p in out.rglob("*.png"):
        assert cv2.imread(str(p), cv2.IMREAD_UNCHANGED) is not None
    (out / "short" / "train" / "s1" / ".0000009.png.x.tmp").write_bytes(b"partial")  # a leftover temp file
    again = run(cfg)
    assert 0 < again["skipped"] and again["computed"] < clean["computed"]
    assert again["skipped"] + again["computed"] == clean["frames"]
    assert snapshot(out) == ref
    assert not list(out.rglob("*.tmp"))
    # and a third run has nothing to do
    assert run(cfg)["computed"] == 0


def test_param_change_recomputes_and_stale_files_are_pruned(stage):
    cfg, interim, raw = stage
    run(cfg)
    out = Path(cfg.masks.out_dir)
    assert run(cfg)["computed"] == 0
    cfg.masks.n_jobs = 2  # not a mask parameter: nothing recomputed
    cfg.masks.backend = "threading"
    assert run(cfg)["computed"] == 0
    cfg.masks.tau_l = 30  # a mask parameter: everything recomputed
    assert run(cfg)["computed"] == 21
    # drop a sequence, a frame and a split from the manifests
    write_split(interim, raw, "train", {"s1": {t: f for t, f in frames_of(1).items() if t != 8}})
    cfg.data.splits = ["train"]
    s = run(cfg)
    assert s["frames"] == 7 and s["computed"] == 0
    for kind in KINDS:
        assert not (out / kind / "train" / "s2").exists() and not (out / kind / "val").exists()
        assert not mask_path(out, kind, "train", "s1", 8).exists()
    assert not stats_path(out, "train", "s2").exists() and not stats_path(out, "val", "v1").exists()


def test_regenerated_input_frame_is_recomputed(stage):
    cfg, interim, raw = stage
    run(cfg)
    new = frames_of(1)
    new[4] = np.ascontiguousarray(np.fliplr(new[4]))
    write_split(interim, raw, "train", {"s1": new, "s2": frames_of(2, 6)})
    s = run(cfg)
    # frame 4 and every frame that uses it as t-1 or t-5 (5 and 9 > 8: only 5)
    assert s["computed"] == 2


def test_edge_cases_gap_blank_and_size_change(stage):
    cfg, interim, raw = stage
    fr = frames_of(4, 12)
    seq = {t: fr[t] for t in (1, 2, 3, 4, 5, 6, 8, 9, 10, 11, 12)}  # a gap: no frame 7
    seq[10] = np.full((H, W), 120, np.uint8)                         # a blank frame
    seq[12] = cv2.resize(fr[12], (W + 32, H + 16))                   # a frame of another size
    write_split(interim, raw, "train", {"e": seq})
    cfg.data.splits = ["train"]
    run(cfg)
    out = Path(cfg.masks.out_dir)
    st = json.loads(stats_path(out, "train", "e").read_text())["frames"]
    assert st["8"]["short"]["reason"] == "missing_reference" and st["8"]["long"]["ok"]
    assert st["12"]["long"]["reason"] == "missing_reference"            # 7 is missing
    assert st["12"]["short"]["reason"] == "size_mismatch" and st["12"]["size"] == [W + 32, H + 16]
    assert st["10"]["short"]["reason"] == "too_few_features" and st["11"]["short"]["reason"] == "too_few_features"
    assert st["11"]["long"]["ok"]
    for t in (8, 10, 11, 12):
        assert not cv2.imread(str(mask_path(out, "dual", "train", "e", t)), 0).any()
    assert cv2.imread(str(mask_path(out, "dual", "train", "e", 12)), 0).shape == (H + 16, W + 32)
    summ = json.loads((out / "summary.json").read_text())
    # short: 10 (blank), 11 (against the blank), 12 (size); long: 10 (blank); missing references are not failures
    assert summ["failed_pairs"] == {"short": 3, "long": 1}


def test_bad_data_and_config_errors(stage):
    cfg, interim, raw = stage
    p = raw / "train" / "s1" / "0000003.jpg"
    p.write_bytes(b"not a jpeg")
    with pytest.raises(DataError, match="0000003.jpg: unreadable"):
        run(cfg)
    cv2.imwrite(str(p), np.zeros((10, 10), np.uint8))
    with pytest.raises(DataError, match="manifest says"):
        run(cfg)
    cfg.masks.tau_l = 5
    with pytest.raises(ConfigError, match="tau_l"):
        run(cfg)
    cfg.masks.tau_l = 25
    cfg.masks.backend = "spark"
    with pytest.raises(ConfigError, match="masks.backend"):
        run(cfg)
    cfg.data.interim_dir = str(interim / "nowhere")
    with pytest.raises(DataError, match="no frame manifest"):
        run(cfg)


def test_max_side_masks_at_frame_size(stage):
    cfg, _, _ = stage
    cfg.masks.max_side = 160
    cfg.data.splits = ["val"]
    run(cfg)
    out = Path(cfg.masks.out_dir)
    m = cv2.imread(str(mask_path(out, "dual", "val", "v1", 7)), 0)
    assert m.shape == (H, W)
    st = json.loads(stats_path(out, "val", "v1").read_text())["frames"]["7"]
    assert st["proc_size"] == [160, round(H * 160 / W)] and st["long"]["ok"]


def test_cli(stage, tmp_path):
    cfg, _, _ = stage
    params = tmp_path / "params.yaml"
    OmegaConf.save(cfg, params)
    assert masks_mod.main(["--params", str(params), "data.splits=[val]"]) == 0
    assert mask_path(cfg.masks.out_dir, "dual", "val", "v1", 7).is_file()
    assert masks_mod.main(["--params", str(params), "masks.tau_l=1"]) == 2


def all_files(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


def test_rerun_writes_byte_identical_outputs(stage, tmp_path):
    """Every file of the DVC output (summary.json included) has the same bytes after a rerun from
    scratch and after a resumed rerun; the run's timings go to the record beside the folder."""
    cfg, _, _ = stage
    out = Path(cfg.masks.out_dir)
    run(cfg)
    first = all_files(out)
    assert "summary.json" in first and "seconds" not in first["summary.json"].decode()
    info = json.loads(masks_mod.run_info_path(out).read_text())
    assert info["computed"] == 21 and all("seconds" in s for s in info["sequences"])
    import shutil
    shutil.rmtree(out)
    run(cfg)  # computed again from nothing: other timings, same bytes
    assert all_files(out) == first
    assert run(cfg)["computed"] == 0  # resumed: nothing computed, same bytes
    assert all_files(out) == first
    assert json.loads(masks_mod.run_info_path(out).read_text())["skipped"] == 21


def test_failed_recompute_leaves_old_outputs(stage, monkeypatch):
    """A recompute of another fingerprint that dies midway leaves the old outputs byte-identical; the
    next run resumes the staged recompute and swaps it in whole."""
    cfg, _, _ = stage
    out = Path(cfg.masks.out_dir)
    run(cfg)
    old = all_files(out)
    die_at_write(monkeypatch, 20, OSError("disk went away"), flush=2)
    cfg.masks.tau_l = 30  # a mask parameter: a recompute
    with pytest.raises(OSError):
        run(cfg)
    assert all_files(out) == old
    assert masks_mod.staging_dir(out).is_dir()
    monkeypatch.undo()
    s = run(cfg)
    assert 0 < s["skipped"] < 21 and s["computed"] + s["skipped"] == 21  # resumed in the staging folder
    assert not masks_mod.staging_dir(out).exists()
    new = all_files(out)
    assert new != old and json.loads(new["fingerprint.json"])["hash"] == s["fingerprint"]
    cfg.masks.out_dir = str(out.parent / "fresh")
    run(cfg)
    assert all_files(Path(cfg.masks.out_dir)) == new  # the resumed recompute is the recompute from scratch


def test_unwritable_full_or_file_output_is_one_line(stage, tmp_path, monkeypatch, caplog):
    """No permission, a full disk, out_dir naming a file: one line naming the path, exit 2."""
    import errno
    import os

    import pipeline.io as io_mod

    cfg, _, _ = stage
    cfg.data.splits = ["val"]
    params = tmp_path / "params.yaml"

    def check(out: str, needle: str, monkey: tuple | None = None) -> None:
        cfg.masks.out_dir = out
        OmegaConf.save(cfg, params)
        caplog.clear()
        with monkeypatch.context() as m:
            if monkey:
                m.setattr(*monkey)
            assert masks_mod.main(["--params", str(params)]) == 2
        errors = [r.getMessage() for r in caplog.records if r.levelname == "ERROR"]
        assert len(errors) == 1 and "\n" not in errors[0] and needle in errors[0], errors

    def no_permission(dir=None, prefix="", suffix=""):
        raise PermissionError(errno.EACCES, "Permission denied", os.path.join(dir, prefix + "x" + suffix))

    check(str(tmp_path / "ro"), f"{tmp_path / 'ro'}", (io_mod.tempfile, "mkstemp", no_permission))
    assert "permission denied" in caplog.text

    real_fdopen = os.fdopen

    class Full:
        def __init__(self, fd, mode):
            self.fh = real_fdopen(fd, mode)

        def __enter__(self):
            return self

        def __exit__(self, *a):
            self.fh.close()

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

    check(str(tmp_path / "full"), str(tmp_path / "full" / "fingerprint.json"), (io_mod.os, "fdopen", Full))
    assert "no space left" in caplog.text and not list((tmp_path / "full").rglob("*.tmp"))

    (tmp_path / "afile").write_text("x")
    check(str(tmp_path / "afile"), f"{tmp_path / 'afile'}: is a file")
    check(str(tmp_path / "afile" / "masks"), f"{tmp_path / 'afile'}: is a file")


def test_dask_local_cluster_bit_identical(stage, tmp_path):
    """Through joblib's dask backend: an external cluster on loopback, then the stage's own local cluster."""
    pytest.importorskip("distributed")
    from dask.distributed import LocalCluster

    cfg, _, _ = stage
    run(cfg)
    ref = snapshot(Path(cfg.masks.out_dir))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        cfg.masks.out_dir = str(tmp_path / "masks_dask")
        cfg.masks.backend, cfg.masks.n_jobs = "dask", 2
        cfg.masks.dask_scheduler = cluster.scheduler_address
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        run(cfg)
    assert snapshot(Path(cfg.masks.out_dir)) == ref
    cfg.masks.out_dir, cfg.masks.dask_scheduler = str(tmp_path / "masks_dask_own"), None
    run(cfg)
    assert snapshot(Path(cfg.masks.out_dir)) == ref


def test_dask_missing_extra_is_a_clear_error(stage, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_dask(name, *a, **k):
        if name.startswith("dask") or name.startswith("distributed"):
            raise ImportError(name)
        return real_import(name, *a, **k)

    cfg, _, _ = stage
    cfg.masks.backend = "dask"
    monkeypatch.setattr(builtins, "__import__", no_dask)
    with pytest.raises(ConfigError, match=r"\[dask\]"):
        run(cfg)


def _replay_online(cfg, split: str, seq: str, n: int, raw: Path) -> dict[int, object]:
    """The online front end of ``cfg`` run by hand over the JPEGs of one sequence, as the stage decodes them."""
    from pipeline.frontend_config import make_frontend, stream_id

    fe = make_frontend(cfg, "online", stream=stream_id(split, seq))
    return {t: fe.push(cv2.imread(str(raw / split / seq / f"{t:07d}.jpg"), cv2.IMREAD_GRAYSCALE), t)
            for t in range(1, n + 1)}


@pytest.mark.parametrize("features", ["orb", "sift"])
def test_online_masks_every_long_mode_offline_layout(stage, tmp_path, features):
    """`python -m pipeline.masks masks.mode=online masks.online.long_mode=<mode> masks.online.features=<f>` writes
    the offline layout for every mode, and the masks are exactly the online front end's, frame by frame."""
    from pipeline.motion.frontend import LONG_MODES

    cfg, _, raw = stage
    params = tmp_path / "params.yaml"
    OmegaConf.save(cfg, params)
    long_H = {}
    for mode in LONG_MODES:
        out = tmp_path / f"masks_online_{features}_{mode}"
        args = ["--params", str(params), "masks.mode=online", f"masks.online.long_mode={mode}",
                f"masks.online.features={features}", f"masks.out_dir={out}"]
        assert masks_mod.main(args) == 0, mode
        for split, seq, n in (("train", "s1", 8), ("train", "s2", 6), ("val", "v1", 7)):
            for kind in KINDS:
                names = sorted(p.name for p in (out / kind / split / seq).iterdir())
                assert names == [f"{t:07d}.png" for t in range(1, n + 1)], (mode, kind, split, seq)
                m = cv2.imread(str(mask_path(out, kind, split, seq, n)), cv2.IMREAD_UNCHANGED)
                assert m.shape == (H, W) and m.dtype == np.uint8 and set(np.unique(m)) <= {0, 255}
        st = json.loads(stats_path(out, "train", "s1").read_text())
        assert st["mode"] == "online" and st["complete"]
        assert st["frames"]["5"]["long"]["reason"] == "missing_reference" and st["frames"]["8"]["long"]["ok"]
        fp = json.loads((out / "fingerprint.json").read_text())
        assert fp["mode"] == "online" and fp["params"]["long_mode"] == mode and fp["params"]["features"] == features
        # the stage's masks are the front end's: replay it by hand on the same decoded frames
        c = OmegaConf.merge(cfg, {"masks": {"mode": "online", "online": {"long_mode": mode, "features": features}}})
        ref = _replay_online(c, "train", "s1", 8, raw)
        for t, r in ref.items():
            for kind in KINDS:
                disk = cv2.imread(str(mask_path(out, kind, "train", "s1", t)), cv2.IMREAD_UNCHANGED)
                assert np.array_equal(disk, getattr(r.masks, kind)), (mode, kind, t)
        long_H[mode] = [st["frames"][str(t)]["long"]["H"] for t in (6, 7, 8)]
    # three different estimates of H(t, t-5), not three names for one
    assert long_H["cascade"] != long_H["direct"] and long_H["cascade"] != long_H["refine"]
    assert long_H["direct"] != long_H["refine"]


def test_online_masks_bit_identical_across_jobs(stage, tmp_path):
    cfg, _, _ = stage
    cfg.masks.mode, cfg.masks.online.long_mode = "online", "refine"
    cfg.masks.out_dir = str(tmp_path / "a")
    run(cfg)
    cfg.masks.out_dir, cfg.masks.n_jobs = str(tmp_path / "b"), 2
    run(cfg)
    assert snapshot(tmp_path / "a") == snapshot(tmp_path / "b") and snapshot(tmp_path / "a")


def _mark_sampled(interim: Path, split: str, keep: set[tuple[str, int]]) -> None:
    """Rewrite a manifest with ``sampled`` set for the frames in ``keep`` (what ingest does for data.sample_every)."""
    from pipeline import contracts

    rows = contracts.read_manifest(interim, split)
    rows = [contracts.FrameRow(r.sequence, r.frame, r.image, r.width, r.height, (r.sequence, r.frame) in keep)
            for r in rows]
    contracts.manifest_path(interim, split).write_text(contracts.manifest_text(rows))


@pytest.mark.parametrize("mode", ["offline", "online"])
def test_sampled_frames_only_same_masks_as_all_frames(stage, tmp_path, mode):
    """data.sample_every: masks are written for the sampled frames only, and they are byte-identical to the masks
    of the same frames when every frame is computed (the t-1 / t-5 references are read, not dropped)."""
    cfg, interim, _ = stage
    cfg.masks.mode = mode
    cfg.masks.out_dir = str(tmp_path / "all")
    run(cfg)
    full = snapshot(Path(cfg.masks.out_dir))
    full_stats = stats_frames(Path(cfg.masks.out_dir))
    keep = {("s1", 3), ("s1", 7), ("s1", 8), ("s2", 6)}
    _mark_sampled(interim, "train", keep)
    _mark_sampled(interim, "val", {("v1", 6)})
    cfg.masks.out_dir = str(tmp_path / "sampled")
    summary = run(cfg)
    out = Path(cfg.masks.out_dir)
    assert summary["frames"] == summary["computed"] == 5
    got = snapshot(out)
    want = {f"{k}/{split}/{s}/{t:07d}.png" for k in KINDS for split, s, t in
            [("train", s, t) for s, t in keep] + [("val", "v1", 6)]}
    assert set(got) == want
    assert all(got[name] == full[name] for name in got)
    st = stats_frames(out)
    assert list(st["stats/train/s1.json"]) == ["3", "7", "8"]
    assert st["stats/train/s1.json"]["8"]["long"] == full_stats["stats/train/s1.json"]["8"]["long"]
    # a later change of the sample prunes what is no longer sampled
    _mark_sampled(interim, "train", {("s1", 8)})
    run(cfg)
    assert {n for n in snapshot(out) if "/train/" in n} == {f"{k}/train/s1/0000008.png" for k in KINDS}
