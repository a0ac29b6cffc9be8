"""train stage: every variant trains one epoch, same seed -> same weights, interrupted runs resume."""
from __future__ import annotations

import csv
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from pipeline.config import ConfigError, DataError
from pipeline.train import train
from pipeline.yolo.trainer import checkpoint_state
from fixtures.tiny import write_packed as _write_packed

IMGSZ = 64
SMOKE_VARIANTS = ["rgb", "short_mga", "long_mga", "dual_concat", "dual_mga", "dual_mga_uniform_pad",
                  "dual_mga_identity_init"]


@pytest.fixture
def tiny(smoke_cfg, tmp_path: Path):
    """(cfg, packed_dir): the smoke profile shrunk to 64 px, batch 2, one epoch, on tiny packed data."""
    packed = tmp_path / "packed"
    _write_packed(packed)
    smoke_cfg.train.imgsz = IMGSZ
    smoke_cfg.train.batch = 2
    smoke_cfg.train.epochs = 1
    smoke_cfg.train.workers = 0
    smoke_cfg.train.plots = False
    smoke_cfg.data.packed_dir = str(packed)
    return smoke_cfg, packed


def _results(run: Path) -> list[dict[str, str]]:
    with (run / "results.csv").open() as fh:
        return [{k.strip(): v.strip() for k, v in row.items()} for row in csv.DictReader(fh)]


def _weights(path: Path) -> dict[str, torch.Tensor]:
    from ultralytics.utils.patches import torch_load

    return torch_load(path, map_location="cpu")["model"].float().state_dict()


@pytest.mark.parametrize("name", SMOKE_VARIANTS)
def test_each_variant_trains_one_epoch(tiny, name: str):
    cfg, packed = tiny
    from pipeline.yolo.data import ChannelAwareDataset

    seen = {}

    def loaders(trainer) -> None:
        import torch

        seen.update(train=trainer.train_loader.dataset, val=trainer.test_loader.dataset,
                    accumulate=trainer.accumulate, args_nbs=trainer.args.nbs, threads=torch.get_num_threads(),
                    batches=len(trainer.train_loader))

    run = train(cfg, name, packed_dir=packed, callbacks={"on_train_start": [loaders]})
    # the nominal batch really used: one optimiser step per round(nbs / batch) batches
    assert seen["args_nbs"] == cfg.train.nbs and seen["accumulate"] == max(round(cfg.train.nbs / cfg.train.batch), 1)
    import os

    assert seen["threads"] == (cfg.train.cpu_threads or os.cpu_count())  # after ultralytics' device selection
    assert run == Path(cfg.train.out_dir).resolve() / name
    v = cfg.ablation.variants[name]
    fill = tuple([114] * v.channels if v.pad == "uniform" else [114, 114, 114, 0][: v.channels])
    for split in ("train", "val"):
        assert isinstance(seen[split], ChannelAwareDataset) and seen[split].pad_fill == fill, split
    for f in ("weights/best.pt", "weights/last.pt", "results.csv", "args.yaml", "data.yaml", "variant.yaml"):
        assert (run / f).is_file(), f
    rows = _results(run)
    assert len(rows) == 1
    steps = int(float(rows[0]["optimizer_steps"]))  # results.csv counts the real optimiser steps
    assert 1 <= steps <= seen["batches"] and (seen["accumulate"] > 1 or steps == seen["batches"])
    for key in ("train/box_loss", "train/cls_loss", "train/dfl_loss", "val/box_loss"):
        assert math.isfinite(float(rows[0][key])), (key, rows[0][key])
    assert float(rows[0]["train/box_loss"]) > 0  # the boxes survived augmentation and were learnt from
    data = OmegaConf.load(run / "data.yaml")
    assert data.channels == v.channels
    assert list(data.pad_fill) == ([114] * v.channels if v.pad == "uniform" else [114, 114, 114, 0][: v.channels])
    assert not list(packed.rglob("*.cache"))  # the label cache stays in the run dir, the pack output is untouched
    assert checkpoint_state(run / "weights" / "last.pt") == "finished"
    model = _weights(run / "weights" / "best.pt")
    first = next(t for k, t in model.items() if k.endswith("conv.weight"))
    assert first.shape[1] == (4 if v.fusion == "concat" else 3)  # MGA: the backbone sees colour only
    from pipeline.yolo.infer import load_detector  # the trained checkpoint records what it reads (the stream's input)

    det = load_detector(run / "weights" / "best.pt")
    assert det.channels == v.channels and det.mask_kind == (v.mask if v.channels == 4 else None)


def test_finished_run_is_kept_and_changed_config_starts_over(tiny, caplog: pytest.LogCaptureFixture):
    cfg, packed = tiny
    run = train(cfg, "dual_mga", packed_dir=packed)
    stamp = (run / "weights" / "last.pt").stat().st_mtime_ns
    caplog.set_level("INFO", logger="pipeline.train")
    train(cfg, "dual_mga", packed_dir=packed)
    assert (run / "weights" / "last.pt").stat().st_mtime_ns == stamp
    assert "finished with this configuration; kept" in caplog.text
    cfg.train.lr0 = 0.001
    train(cfg, "dual_mga", packed_dir=packed)
    assert "configuration changed" in caplog.text
    assert OmegaConf.load(run / "variant.yaml").train.lr0 == 0.001


def test_same_seed_gives_identical_weights(tiny, tmp_path: Path):
    cfg, packed = tiny
    runs = []
    for out in ("a", "b"):
        cfg.train.out_dir = str(tmp_path / out)
        runs.append(train(cfg, "dual_mga", packed_dir=packed))
    wa, wb = (_weights(r / "weights" / "last.pt") for r in runs)
    assert wa.keys() == wb.keys()
    for k in wa:
        assert torch.equal(wa[k], wb[k]), k


class _Interrupt(Exception):
    """Stands in for a kill after the first epoch's checkpoint."""


def test_interrupted_run_resumes(tiny):
    cfg, packed = tiny
    cfg.train.epochs = 2
    cfg.train.close_mosaic = 1  # the resumed epoch is also the close_mosaic epoch

    def stop(trainer) -> None:
        if trainer.epoch == 0:
            raise _Interrupt

    with pytest.raises(_Interrupt):
        train(cfg, "dual_mga", packed_dir=packed, callbacks={"on_model_save": [stop]})
    run = Path(cfg.train.out_dir).resolve() / "dual_mga"
    assert checkpoint_state(run / "weights" / "last.pt") == "unfinished"
    assert len(_results(run)) == 1

    # a bare ultralytics-style resume (no variant passed) finds the variant in the run's variant.yaml
    from pipeline.yolo.trainer import MotionTrainer

    bare = MotionTrainer(overrides={"resume": str(run / "weights" / "last.pt")})
    assert bare.variant == dict(cfg.ablation.variants.dual_mga) and bare.mga_hidden == cfg.model.mga_hidden
    assert bare.resume and Path(bare.save_dir) == run

    # `dvc repro` deletes a stage's outputs before it runs it: the run resumes from its copy in .resume/
    from pipeline.train import resume_dir

    assert (resume_dir(run) / "weights" / "last.pt").is_file()
    for out in ("weights", "data.yaml", "variant.yaml", "args.yaml", "results.csv"):
        p = run / out
        shutil.rmtree(p) if p.is_dir() else p.unlink()

    seen = {}

    def after_close(trainer) -> None:
        pre = trainer.train_loader.dataset.transforms.transforms[0].transforms
        seen["pre"] = [(type(t).__name__, getattr(t, "p", None), getattr(t, "fill", None)) for t in pre]

    train(cfg, "dual_mga", packed_dir=packed, callbacks={"on_train_start": [lambda t: seen.update(start=t.start_epoch)],
                                                         "on_train_epoch_end": [after_close]})
    assert seen["start"] == 1  # continued at epoch 2 instead of starting over
    fill = (114, 114, 114, 0)
    assert seen["pre"][0] == ("ChannelAwareMosaic", 0.0, fill)  # closed, and still channel-aware
    assert seen["pre"][-1][0] == "ChannelAwareRandomPerspective" and seen["pre"][-1][2] == fill
    assert [int(r["epoch"]) for r in _results(run)] == [1, 2]
    assert checkpoint_state(run / "weights" / "last.pt") == "finished"
    assert not resume_dir(run).exists()  # finished: the copy is gone


def test_missing_packed_data_and_bad_variant(tiny, tmp_path: Path):
    cfg, packed = tiny
    with pytest.raises(DataError, match="dvc repro pack@dual"):
        train(cfg, "dual_mga", packed_dir=tmp_path / "nowhere")
    with pytest.raises(ConfigError, match="unknown run"):
        train(cfg, "nope", packed_dir=packed)
    OmegaConf.set_struct(cfg, False)
    cfg.ablation.variants.bad = {"arch": "yolov8n", "mask": "dual", "channels": 3, "fusion": "mga", "pad": "uniform"}
    cfg.ablation.runs.bad = {"variant": "bad", "seed": 0}
    with pytest.raises(ConfigError, match="needs channels 4"):
        train(cfg, "bad", packed_dir=packed)


def test_nbs_sets_the_accumulation_and_a_second_seed_trains_differently(tiny):
    cfg, packed = tiny
    cfg.train.nbs = 8  # batch 2: 4 batches per optimiser step (ultralytics caps it at the run's 2 x 2 batches)
    cfg.train.epochs, cfg.train.close_mosaic = 2, 0
    seen = {}
    run = train(cfg, "dual_mga_s1", packed_dir=packed,
                callbacks={"on_train_start": [lambda t: seen.update(acc=t.accumulate, seed=t.args.seed)]})
    assert seen == {"acc": 4, "seed": 1} and run.name == "dual_mga_s1"
    assert OmegaConf.load(run / "variant.yaml").seed == 1


def test_peer_recipe_overrides_the_schedule(tiny):
    """A variant's own `train` block (RT-DETR's recipe in the paper profile) reaches its trainer; nbs too."""
    cfg, packed = tiny
    OmegaConf.set_struct(cfg, False)
    cfg.ablation.variants.rgb.train = {"optimizer": "AdamW", "lr0": 0.0001, "weight_decay": 0.0001}
    seen = {}
    train(cfg, "rgb", packed_dir=packed, callbacks={"on_train_start": [
        lambda t: seen.update(opt=t.args.optimizer, lr0=t.args.lr0, wd=t.args.weight_decay, nbs=t.args.nbs)]})
    assert seen == {"opt": "AdamW", "lr0": 0.0001, "wd": 0.0001, "nbs": cfg.train.nbs}


def test_rtdetr_trainer_builds_model(tiny):
    """The RT-DETR peer (paper profile only) must at least build through its trainer subclass."""
    from pipeline.yolo.trainer import MotionRTDETRTrainer, trainer_class
    from ultralytics.nn.tasks import RTDETRDetectionModel

    cfg, packed = tiny
    variant = {"arch": "rtdetr-l", "mask": "dual", "channels": 3, "fusion": "none", "pad": "channel_aware"}
    assert trainer_class(variant) is MotionRTDETRTrainer
    run = Path(cfg.train.out_dir) / "rtdetr_l"
    run.mkdir(parents=True)
    from pipeline.train import write_data_yaml

    data_yaml = write_data_yaml(run, (packed / "dual").resolve(), 3, [114, 114, 114])
    trainer = MotionRTDETRTrainer(
        overrides={"model": "rtdetr-l.yaml", "data": str(data_yaml), "project": str(run.parent.resolve()),
                   "name": "rtdetr_l", "exist_ok": True, "device": "cpu", "imgsz": IMGSZ, "nbs": 16, "batch": 4},
        variant=variant,
    )
    assert isinstance(trainer.get_model(verbose=False), RTDETRDetectionModel)
    assert trainer.args.nbs == 16  # the nominal batch reaches the peer's trainer as well


def test_standalone_validator_is_channel_aware(tiny):
    """What the evaluate stage runs: MotionValidator on best.pt with the run's data.yaml."""
    from pipeline.yolo.data import ChannelAwareDataset
    from pipeline.yolo.trainer import MotionValidator

    cfg, packed = tiny
    run = train(cfg, "dual_mga", packed_dir=packed)
    best = str(run / "weights" / "best.pt")
    val = MotionValidator(args={"data": str(run / "data.yaml"), "model": best, "imgsz": IMGSZ, "batch": 2,
                                "device": "cpu", "plots": False})
    metrics = val(model=best)
    assert isinstance(val.dataloader.dataset, ChannelAwareDataset)
    assert val.dataloader.dataset.pad_fill == (114, 114, 114, 0)
    assert math.isfinite(metrics["metrics/mAP50(B)"])

    # the predictor's letterbox pads the motion channel with 0 as well
    from pipeline.yolo.trainer import MotionPredictor

    pred = MotionPredictor(overrides={"imgsz": IMGSZ, "device": "cpu", "verbose": False, "save": False})
    pred.setup_model(best, verbose=False)
    pred.imgsz = (IMGSZ, IMGSZ)
    img = np.full((36, 64, 4), 50, np.uint8)
    img[..., 3] = 255
    out = pred.pre_transform([img])[0]
    assert out.shape == (64, 64, 4)
    assert np.all(out[:14, :, 3] == 0) and np.all(out[:14, :, :3] == 114) and np.all(out[14:50, :, 3] == 255)
    results = pred(source=[img], model=best)
    assert len(results) == 1
    # ... and it is what MotionYOLO(best.pt).predict uses (the stock YOLO wrapper would pad the mask with 114)
    from pipeline.yolo.trainer import MotionYOLO

    wrapper = MotionYOLO(str(best))
    wrapper.predict([img], imgsz=IMGSZ, device="cpu", verbose=False)
    assert isinstance(wrapper.predictor, MotionPredictor)
    assert np.all(wrapper.predictor.pre_transform([img])[0][:14, :, 3] == 0)


def test_cli(tiny, tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """``python -m pipeline.train --variant rgb`` from a working directory holding data/packed/."""
    from pipeline.train import main

    cfg, packed = tiny
    monkeypatch.chdir(tmp_path)
    (tmp_path / "data").mkdir()
    packed.rename(tmp_path / "data" / "packed")
    cfg.data.packed_dir = "data/packed"
    params = tmp_path / "params.yaml"
    params.write_text(OmegaConf.to_yaml(cfg))
    assert main(["--params", str(params), "--variant", "rgb", "train.lr0=0.003"]) == 0
    assert OmegaConf.load(Path(cfg.train.out_dir) / "rgb" / "variant.yaml").train.lr0 == 0.003
    assert main(["--params", str(params), "--variant", "nope"]) == 2


def test_trainer_survives_the_ddp_relaunch(tiny, tmp_path: Path, monkeypatch):
    """ultralytics' multi-GPU launch: the run dir keeps pipeline.train's records, and ultralytics' own generated
    worker script (run here in a subprocess, with `trainer.train()` swapped for a print) rebuilds our trainer with the
    variant, from the pickled class, args and callbacks alone (the worker sees no variant= argument)."""
    import json
    import subprocess
    import sys

    import ultralytics.engine.trainer as engine
    import ultralytics.utils.dist as dist

    from pipeline.train import write_data_yaml
    from pipeline.yolo.trainer import VARIANT_FILE, MotionTrainer

    cfg, packed = tiny
    variant = dict(cfg.ablation.variants.dual_mga)
    run_dir = tmp_path / "models" / "dual_mga"
    run_dir.mkdir(parents=True)
    data_yaml = write_data_yaml(run_dir, packed / "dual", 4, [114, 114, 114, 0])
    (run_dir / VARIANT_FILE).write_text("variant: {}\n")  # what pipeline.train writes before training
    trainer = MotionTrainer(overrides={"model": "yolov8n.yaml", "data": str(data_yaml), "project": str(run_dir.parent),
                                       "name": "dual_mga", "exist_ok": True, "epochs": 1, "imgsz": 64, "device": "cpu",
                                       "plots": False}, variant=variant, mga_hidden=8)
    trainer.ddp, trainer.world_size = True, 2  # what `device=0,1` gives on a 2-GPU machine
    monkeypatch.setattr(dist, "USER_CONFIG_DIR", tmp_path / "ultralytics_cfg")
    (tmp_path / "ultralytics_cfg").mkdir()
    seen = {}
    real_run = subprocess.run

    def launch(cmd, check):  # instead of torch.distributed.run: ultralytics' generated file, one "worker"
        assert cmd[cmd.index("--nproc_per_node") + 1] == "2"
        src = Path(cmd[-1]).read_text()
        assert "trainer.train()" in src
        worker = tmp_path / "worker.py"
        worker.write_text(src.replace("trainer.train()", "import json; print(json.dumps([trainer.variant, "
                                      "trainer.mga_hidden, str(trainer.save_dir)]))"))
        out = real_run([sys.executable, str(worker)], capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr[-3000:]
        seen["worker"] = json.loads(out.stdout.strip().splitlines()[-1])
        seen["records_during_launch"] = sorted(p.name for p in run_dir.iterdir())

    monkeypatch.setattr(engine.subprocess, "run", launch)
    trainer.train()
    assert seen["worker"][0] == variant and seen["worker"][1] == 8
    assert Path(seen["worker"][2]).resolve() == run_dir.resolve()
    assert {"data.yaml", VARIANT_FILE} <= set(seen["records_during_launch"])  # not deleted by the launch
    assert trainer.resume is False


def _state(path: Path) -> dict[str, torch.Tensor]:
    from ultralytics.utils.patches import torch_load

    return torch_load(path, map_location="cpu")


def test_val_every_and_prefetch_leave_last_pt_bit_identical(tiny, tmp_path: Path):
    """Validating every 2nd epoch (and the last) with the batches built in a thread learns exactly what validating
    every epoch with main-thread loading learns: a skipped validation replays the val loader's random draws, and
    the prefetch thread draws the same augmentations in the same order."""
    cfg, packed = tiny
    cfg.train.epochs, cfg.train.close_mosaic = 3, 1
    runs = {}
    for label, val_every, prefetch in (("every", 1, False), ("sparse", 2, True)):
        cfg.train.out_dir, cfg.train.val_every, cfg.train.prefetch = str(tmp_path / label), val_every, prefetch
        seen = {}
        runs[label] = train(cfg, "dual_mga", packed_dir=packed,
                            callbacks={"on_train_start": [lambda t: seen.update(loader=type(t.train_loader).__name__)]})
        assert seen["loader"] == ("PrefetchInfiniteDataLoader" if prefetch else "InfiniteDataLoader")
    wa, wb = (_weights(r / "weights" / "last.pt") for r in runs.values())
    assert wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)
    every, sparse = _results(runs["every"]), _results(runs["sparse"])
    assert [r["train/box_loss"] for r in every] == [r["train/box_loss"] for r in sparse]
    key = "metrics/mAP50-95(B)"
    assert [math.isnan(float(r[key])) for r in sparse] == [True, False, False]  # epoch 1 skipped, 2 and 3 validated
    assert not any(math.isnan(float(r[key])) for r in every)
    assert every[-1][key] == sparse[-1][key]  # the same last epoch, validated in both
    best = _state(runs["sparse"] / "weights" / "best.pt")
    assert math.isfinite(float(best["train_metrics"]["fitness"]))  # best.pt is a validated epoch


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_train_outputs_hash_the_same_in_two_checkouts(tiny, tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """The train stage's declared outputs (dvc.yaml: weights/, data.yaml, variant.yaml, args.yaml, and results.csv
    as a plot) are byte-identical for the same inputs in two checkouts at different paths; the run-dependent values
    (seconds, date, git) are in info.json, which no stage reads."""
    cfg, _ = tiny
    cfg.train.epochs, cfg.train.close_mosaic, cfg.train.val_every = 2, 1, 1
    cfg.train.out_dir, cfg.data.packed_dir = "models", "data/packed"  # relative, as in params.yaml
    outs = ("weights/best.pt", "weights/last.pt", "data.yaml", "variant.yaml", "args.yaml", "results.csv")
    hashes = []
    for checkout in ("a", "b/deeper"):
        root = tmp_path / checkout
        root.mkdir(parents=True)
        monkeypatch.chdir(root)
        _write_packed(Path("data/packed"))
        run = train(cfg, "dual_mga")
        assert sorted(p.name for p in (run / "weights").iterdir()) == ["best.pt", "last.pt"]  # all of weights/
        hashes.append({f: _sha256(run / f) for f in outs})
        assert str(tmp_path) not in (run / "args.yaml").read_text()
        ckpt = _state(run / "weights" / "best.pt")
        assert "date" not in ckpt and "git" not in ckpt and str(tmp_path) not in str(ckpt["train_args"])
        assert all(math.isnan(float(r["time"])) for r in _results(run))
        import json

        info = json.loads((run / "info.json").read_text())
        assert set(info["epoch_seconds"]) == {"1", "2"} and info["date"] and "git" in info
    assert hashes[0] == hashes[1]


def test_mask_dropout_recipe_reaches_the_data_yaml_and_only_the_variant_that_asks(tiny):
    """The recipe beyond the paper is one variant key (train.mask_dropout): it goes into the run's data.yaml (not to
    ultralytics, which would refuse it), the training loader drops masks, and a paper row's yaml has no such key."""
    import yaml

    from pipeline.yolo.data import MaskDropout

    cfg, packed = tiny
    OmegaConf.set_struct(cfg, False)
    cfg.ablation.variants.dual_mga.train = {"mask_dropout": 0.5}
    seen = {}
    run = train(cfg, "dual_mga", packed_dir=packed, callbacks={"on_train_start": [
        lambda t: seen.update(tf=[type(x).__name__ for x in t.train_loader.dataset.transforms.transforms],
                              val=[type(x).__name__ for x in t.test_loader.dataset.transforms.transforms])]})
    assert yaml.safe_load((run / "data.yaml").read_text())["mask_dropout"] == 0.5
    assert seen["tf"][-2:] == [MaskDropout.__name__, "Format"] and MaskDropout.__name__ not in seen["val"]
    plain = train(cfg, "rgb", packed_dir=packed)
    assert "mask_dropout" not in yaml.safe_load((plain / "data.yaml").read_text())


@pytest.mark.parametrize("p, match", [(1.0, r"must be a number in \[0, 1\)"), ("half", "must be a number"),
                                      (0.3, "no motion channel to drop")])
def test_bad_mask_dropout_is_refused_in_one_line(tiny, p, match):
    cfg, packed = tiny
    OmegaConf.set_struct(cfg, False)
    name = "rgb" if match.startswith("no motion") else "dual_mga"
    cfg.ablation.variants[name].train = {"mask_dropout": p}
    with pytest.raises(ConfigError, match=match) as e:
        train(cfg, name, packed_dir=packed)
    assert f"ablation.variants.{name}.train.mask_dropout" in str(e.value) and "\n" not in str(e.value)


def test_timing_record_holds_the_step_floor_outside_the_outputs(tiny, tmp_path: Path):
    """The run's seconds and in-run step floor go to <train.timing_dir>/<run>.json, not into a DVC output."""
    import json

    cfg, packed = tiny
    OmegaConf.set_struct(cfg, False)
    cfg.train.timing_dir = str(tmp_path / "timing")
    run = train(cfg, "rgb", packed_dir=packed)
    doc = json.loads((tmp_path / "timing" / "rgb.json").read_text())["train"]
    assert doc["floor_step_seconds"] > 0 and doc["timed_batches"] >= 1 and doc["optimizer_steps"] >= 1
    import os

    # the training's threads (ultralytics' final validation resets the count before the record is written)
    assert doc["torch_threads"] == (int(cfg.train.cpu_threads) or os.cpu_count())
    assert doc["train_seconds"] >= doc["floor_step_seconds"]
    assert not any(p.name == "rgb.json" for p in run.rglob("*.json"))


def test_ddp_with_skipped_validations_and_early_stopping_is_refused():
    """Under DDP the ranks could disagree on a skipped validation when early stopping may stop (ultralytics updates
    the stopper on rank 0 only) and hang: val_every > 1 with patience > 0 on several devices is refused."""
    import inspect

    from pipeline.yolo.trainer import _VariantModelMixin, check_ddp_validation

    with pytest.raises(ValueError, match="val_every 5 with patience 3 on 2 devices"):
        check_ddp_validation(2, 5, 3)
    for agreed in ((2, 1, 3), (2, 5, 0), (0, 5, 3), (1, 5, 3)):  # every epoch validated / no stopper / one process
        check_ddp_validation(*agreed)
    assert "check_ddp_validation(self.world_size" in inspect.getsource(_VariantModelMixin.__init__)
