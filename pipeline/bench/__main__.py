"""``python -m pipeline.bench <what> [options]``: run one benchmark and write its results under ``--out``."""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Optional, Sequence

from pipeline.config import PARAMS_FILE, ConfigError, load_params, setup_logging


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipeline.bench", description=__doc__)
    parser.add_argument("--params", default=PARAMS_FILE, help="params file (default: %(default)s)")
    sub = parser.add_subparsers(dest="what", required=True)
    m = sub.add_parser("motion", help="motion front ends: offline masks, online long modes, SIFT online, real-texture masks")
    m.add_argument("--out", default="reports/bench", help="output folder (default: %(default)s)")
    m.add_argument("--frames", type=int, default=12, help="frames per synthetic resolution (default: %(default)s)")
    m.add_argument("--real-sequences", type=int, default=None,
                   help="real-texture sequences (default: pipeline.bench.real_texture.DEFAULTS; 0 skips it)")
    m.add_argument("--real-frames", type=int, default=None, help="frames per real-texture sequence")
    m.add_argument("--only", choices=["kinds"], default=None,
                   help="rerun one section into the existing motion.json (kinds: every mask kind vs ground truth)")
    st = sub.add_parser("stream", help="the pipelined stream against the sequential one")
    st.add_argument("--out", default="reports/bench", help="output folder (default: %(default)s)")
    st.add_argument("--frames", type=int, default=48, help="synthetic frames per run (default: %(default)s)")
    fk = sub.add_parser("frontend-kinds", help="the online front end computing every mask kind vs the model's one kind")
    fk.add_argument("--out", default="reports/bench", help="output folder (default: %(default)s)")
    fk.add_argument("--frames", type=int, default=30, help="frames per source (default: %(default)s)")
    fk.add_argument("--reps", type=int, default=3, help="repetitions, the kind sets taking turns (default: %(default)s)")
    lo = sub.add_parser("loader", help="training dataloader: 4-channel packed PNGs vs the stock 3-channel JPEG path")
    lo.add_argument("--out", default="reports/bench", help="output folder (default: %(default)s)")
    lo.add_argument("--images", type=int, default=64, help="frames in each format (default: %(default)s)")
    lo.add_argument("--batches", type=int, default=24, help="batches per measured round (default: %(default)s)")
    ma = sub.add_parser("masks", help="masks stage at VisDrone scale: 2-job speed-up, projected hours")
    ma.add_argument("--out", default="reports/bench", help="output folder (default: %(default)s)")
    ma.add_argument("--sequences", type=int, default=6, help="generated 1344x756 sequences (default: %(default)s)")
    ma.add_argument("--frames", type=int, default=30, help="frames per sequence (default: %(default)s)")
    th = sub.add_parser("threads", help="a whole CPU training run: every core vs ultralytics' cpu_count - 1 threads")
    th.add_argument("--out", default="reports/bench", help="output folder (default: %(default)s)")
    th.add_argument("--run", default="rgb", help="run of ablation.runs to train (default: %(default)s)")
    th.add_argument("--epochs", type=int, default=0, help="epochs (default: 0 = the profile's)")
    pa = sub.add_parser("pair", help="two training runs: in a row with 2 threads each vs side by side with 1 thread each")
    pa.add_argument("--out", default="reports/bench", help="output folder (default: %(default)s)")
    pa.add_argument("--runs", nargs=2, default=["rgb", "rgb_s1"], help="two runs of ablation.runs (default: %(default)s)")
    pa.add_argument("--epochs", type=int, default=0, help="epochs of every run (default: 0 = the profile's)")
    gp = sub.add_parser("gpu", help="the GPU check for a short GPU loan: training, latency, export, stream; exit 1 when a section fails")
    gp.add_argument("--out", default="reports/bench", help="output folder for gpu.json and gpu.md (default: %(default)s)")
    gp.add_argument("--dry-run", action="store_true", help="the same code on the CPU at tiny sizes (the test's run)")
    gp.add_argument("--device", default=None, help="torch device (default: cuda:0; cpu with --dry-run)")
    gp.add_argument("--budget-s", type=float, default=None,
                    help="no section starts after this many seconds (default: 360; 600 with --dry-run)")
    wh = sub.add_parser("wheels", help="fetch the wheels the GPU machine lacks for `gpu` into a git-ignored folder")
    wh.add_argument("--dest", default=".whl", help="wheel folder (default: %(default)s)")
    tr = sub.add_parser("train", help="a demo training run's wall time split, before/after the throughput settings")
    tr.add_argument("--out", default="reports/bench", help="output folder (default: %(default)s)")
    tr.add_argument("--run", default="rgb", help="run of ablation.runs to train (default: %(default)s)")
    tr.add_argument("--epochs", type=int, default=0, help="epochs (default: 0 = the profile's)")
    tr.add_argument("--train-sequences", type=int, default=0, help="train sequences (default: 0 = the profile's)")
    tr.add_argument("--val-sequences", type=int, default=0, help="val sequences (default: 0 = the profile's)")
    tr.add_argument("--threads", type=int, default=0, help="torch threads (default: 0 = train.cpu_threads)")
    args = parser.parse_args(argv)
    setup_logging()
    try:
        cfg = load_params(args.params)
    except ConfigError as exc:
        parser.exit(2, f"error: {exc}\n")
    if args.what == "motion":
        from pipeline.bench.motion import bench_motion, update_kinds

        if args.only == "kinds":
            update_kinds(cfg, Path(args.out), args.real_sequences, args.real_frames)
        else:
            bench_motion(cfg, Path(args.out), args.frames, args.real_sequences, args.real_frames)
    elif args.what == "frontend-kinds":
        from pipeline.bench.frontend_kinds import bench as bench_frontend_kinds

        bench_frontend_kinds(cfg, Path(args.out), args.frames, args.reps)
    elif args.what == "loader":
        from pipeline.bench.loader import bench_loader

        bench_loader(Path(args.out), args.images, args.batches)
    elif args.what == "masks":
        from pipeline.bench.scale import bench_masks_scale

        bench_masks_scale(cfg, Path(args.out), args.sequences, args.frames)
    elif args.what == "threads":
        from pipeline.bench.threads import bench_threads

        bench_threads(cfg, Path(args.out), args.run, args.epochs)
    elif args.what == "pair":
        from pipeline.bench.pair import bench_pair

        bench_pair(cfg, Path(args.out), args.runs, args.epochs)
    elif args.what == "train":
        from pipeline.bench.train import bench_train

        bench_train(cfg, Path(args.out), args.run, args.epochs, args.train_sequences, args.val_sequences,
                    args.threads)
    elif args.what == "stream":
        from pipeline.bench.stream import bench

        bench(cfg, Path(args.out), args.frames)
    elif args.what == "gpu":
        from pipeline.bench.gpu import bench_gpu

        doc = bench_gpu(cfg, Path(args.out), args.dry_run, args.device, args.budget_s)
        return 0 if doc["passed"] else 1
    elif args.what == "wheels":
        from pipeline.bench.wheels import main_wheels

        return main_wheels(Path(args.dest))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
