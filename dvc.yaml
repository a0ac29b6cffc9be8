# The DAG from raw video to the paper's tables. Every stage is one module: `python -m pipeline.<stage> --help`.
# Stages read only params.yaml (composed from conf/ by `python -m pipeline.compose` or `dvc exp run -S ...`) and talk
# to each other only through files (pipeline/contracts.py, docs/contracts.md). Each stage's `deps` list its own
# module plus the project modules it imports (tests/test_architecture.py checks them against the imports).
stages:
  synth:  # embedded default data: synthetic drone video in the VisDrone2019-VID layout (no-op for real data)
    cmd: python -m pipeline.synth
    deps:
      - pipeline/synth.py
      - pipeline/scene.py
      - pipeline/contracts.py
      - pipeline/config.py
      - pipeline/schema.py
      - pipeline/io.py
    params:
      - seed
      - data.source
      - synth
    outs:
      - ${synth.out_dir}

  ingest:  # VisDrone-VID folders or zips -> per-split frame manifest, YOLO labels, tracks, ignored regions, summary
    cmd: python -m pipeline.ingest
    deps:
      - pipeline/ingest.py
      - pipeline/visdrone.py
      - pipeline/archive.py
      - pipeline/contracts.py
      - pipeline/config.py
      - pipeline/schema.py
      - pipeline/io.py
      - ${data.raw_dir}
    params:
      - data.raw_dir
      - data.interim_dir
      - data.splits
      - data.skip_bad
    outs:
      - ${data.interim_dir}

  masks:  # Algorithm 1 offline: SIFT + RANSAC per interval, a mask per kind of masks.kinds (resumable cache)
    cmd: python -m pipeline.masks
    deps:
      - pipeline/masks.py
      - pipeline/frontend_config.py
      - pipeline/motion
      - pipeline/contracts.py
      - pipeline/config.py
      - pipeline/schema.py
      - pipeline/io.py
      - ${data.interim_dir}
      - ${data.raw_dir}
    params:
      - seed
      - data.splits
      - masks
    outs:
      - ${masks.out_dir}:
          persist: true

  motion_state:  # moving or static, for every ground-truth box (synthetic truth, or tracks + the masks' homographies)
    cmd: python -m pipeline.motion_state
    deps:
      - pipeline/motion_state.py
      - pipeline/contracts.py
      - pipeline/config.py
      - pipeline/schema.py
      - pipeline/io.py
      - ${data.interim_dir}
      - ${data.raw_dir}
      - ${masks.out_dir}
    params:
      - data.splits
      - masks.intervals
      - evaluate.motion_state_dir
      - evaluate.motion_threshold_px_per_frame
    outs:
      - ${evaluate.motion_state_dir}

  pack:  # colour + mask -> 4-channel PNGs at the training size, labels, dataset yaml (one per mask kind)
    foreach: ${masks.kinds}  # the registry of pipeline/motion/kinds.py (a test checks conf/masks against it)
    do:
      cmd: python -m pipeline.pack --kind ${item}
      deps:
        - pipeline/pack.py
        - pipeline/contracts.py
        - pipeline/config.py
        - pipeline/schema.py
        - pipeline/io.py
        - ${data.interim_dir}
        - ${masks.out_dir}/${item}
      params:
        - train.imgsz
        - data.packed_dir
      outs:
        - ${data.packed_dir}/${item}:
            persist: true

  online_masks:  # the val set re-packed with the online front end's masks, every kind, one folder per long mode (asymmetric paradigm)
    foreach: ${evaluate.online_modes}
    do:
      cmd: python -m pipeline.online_masks --mode ${item}
      deps:
        - pipeline/online_masks.py
        - pipeline/frontend_config.py
        - pipeline/motion
        - pipeline/contracts.py
        - pipeline/config.py
        - pipeline/schema.py
        - pipeline/io.py
        - ${data.interim_dir}
        - ${data.raw_dir}
        - ${masks.out_dir}   # every kind's offline masks (the mask IoU of each kind)
      params:
        - seed
        - masks
        - train.imgsz
        - data.packed_dir
      outs:
        - ${data.packed_dir}_online/${item}

  train:  # one run (a variant with a training seed), from scratch, ultralytics trainer subclass (resumes)
    foreach: ${ablation.runs}
    do:
      cmd: python -m pipeline.train --run ${key}
      deps:
        - pipeline/train.py
        - pipeline/yolo
        - pipeline/contracts.py
        - pipeline/config.py
        - pipeline/schema.py
        - pipeline/io.py
        # every mask kind (pack@<kind> of masks.kinds): DVC cannot look the run's variant's mask up; the folder holds
        # the packed sets only (the online ones are beside it, pack's state is in .dvcignore)
        - ${data.packed_dir}
      params:  # train.* that define the run; not device / cpu_threads (where it runs: a queued job on GPU k is
        # restored by `dvc repro` from DVC's run cache, see the README)
        - model
        - train.epochs
        - train.batch
        - train.nbs
        - train.imgsz
        - train.optimizer
        - train.lr0
        - train.warmup_epochs
        - train.workers
        - train.close_mosaic
        - train.mosaic
        - train.hsv_h
        - train.hsv_s
        - train.hsv_v
        - train.fliplr
        - train.patience
        - train.plots
        - train.out_dir
        - ablation.runs.${key}
        - ablation.variants.${item.variant}
      outs:  # not persist (DVC's run cache skips persistent outputs); an interrupted run resumes from its copy in
        # <train.out_dir>/.resume/<run> (pipeline/train.py)
        - ${train.out_dir}/${key}/weights
        - ${train.out_dir}/${key}/data.yaml
        - ${train.out_dir}/${key}/variant.yaml
        - ${train.out_dir}/${key}/args.yaml
      plots:  # the training curves: `dvc plots show` (optimizer_steps is a column too)
        - ${train.out_dir}/${key}/results.csv:
            x: epoch
            y: metrics/mAP50(B)
            title: val mAP50 per epoch

  evaluate:  # val mAP, P/R at max-F1, moving vs static, MGA attention, params/GFLOPs, COCO cross-check, detections
    foreach: ${ablation.runs}
    do:
      cmd: python -m pipeline.evaluate --run ${key}
      deps:
        - pipeline/evaluate.py
        - pipeline/scoring.py
        - pipeline/yolo
        - pipeline/contracts.py
        - pipeline/config.py
        - pipeline/schema.py
        - pipeline/env.py
        - pipeline/io.py
        - ${train.out_dir}/${key}/weights/best.pt
        - ${train.out_dir}/${key}/data.yaml
        - ${data.packed_dir}    # every mask kind's packed set (as train)
        - ${data.interim_dir}   # val manifest, ignored.json (coco_*_ignore)
        - ${evaluate.motion_state_dir}
      params:
        - profile
        - data.source
        - data.raw_dir
        - train.epochs
        - train.imgsz
        - train.batch
        - train.device
        - masks.intervals
        - evaluate
        - ablation.runs.${key}
        - ablation.variants.${item.variant}
      metrics:
        - ${evaluate.metrics_dir}/${key}.json:
            cache: false
      plots:
        - ${evaluate.metrics_dir}/pr/${key}.json:
            cache: false
            x: recall
            y: precision
            title: PR curve at IoU 0.5 (class mean)
      outs:
        - ${evaluate.metrics_dir}/info/${key}.json:
            cache: false
        - ${evaluate.metrics_dir}/detections/${key}.json:
            cache: false

  summarize:  # every variant over its seeds, paired differences to rgb with 95 % intervals
    cmd: python -m pipeline.summarize
    deps:
      - pipeline/summarize.py
      - pipeline/contracts.py
      - pipeline/config.py
      - pipeline/schema.py
      - pipeline/io.py
      - ${evaluate.metrics_dir}/info   # written with each run's metrics (DVC links summarize after every evaluate)
    params:
      - ablation.runs
      - evaluate.metrics_dir
    metrics:
      - ${evaluate.metrics_dir}/summary.json:
          cache: false

  evaluate_online:  # a variant scored on the online front end's val masks of one long mode
    matrix:
      variant: ${evaluate.online_variants}
      mode: ${evaluate.online_modes}
    cmd: python -m pipeline.evaluate --variant ${item.variant} --online ${item.mode}
    deps:
      - pipeline/evaluate.py
      - pipeline/scoring.py
      - pipeline/yolo
      - pipeline/contracts.py
      - pipeline/config.py
      - pipeline/schema.py
      - pipeline/env.py
      - pipeline/io.py
      - ${train.out_dir}/${item.variant}/weights/best.pt
      - ${train.out_dir}/${item.variant}/data.yaml
      - ${data.packed_dir}_online/${item.mode}   # every kind's online val set of that mode
    params:
      - train.imgsz
      - train.batch
      - train.device
      - evaluate
      - ablation.variants
    metrics:
      - ${evaluate.metrics_dir}/online/${item.variant}/${item.mode}.json:
          cache: false

  export:  # trained weights -> ONNX (+ TensorRT FP16 engine where tensorrt and a GPU exist), parity-checked against PyTorch
    foreach: ${export.variants}
    do:
      cmd: python -m pipeline.export --variant ${item}
      deps:
        - pipeline/export.py
        - pipeline/scoring.py
        - pipeline/yolo
        - pipeline/contracts.py
        - pipeline/config.py
        - pipeline/schema.py
        - pipeline/env.py
        - pipeline/io.py
        # the parity inputs are the run's val images (data.yaml -> <data.packed_dir>/<mask>/images/val); they are
        # covered through best.pt: train@<variant> depends on the packed data
        - ${train.out_dir}/${item}/weights/best.pt
        - ${train.out_dir}/${item}/data.yaml
      params:
        - train.imgsz
        - export
        - ablation          # the run's variant (channels, mask; a variant's own export.parity_atol)
        - evaluate.conf
        - evaluate.iou
        - evaluate.max_det
      outs:
        - ${export.out_dir}/${item}

  latency:  # per-frame median/p95 of the online and offline front ends, detector per backend, end to end; rgb vs dual_mga in one run
    cmd: python -m pipeline.latency
    deps:
      - pipeline/latency.py
      - pipeline/frontend_config.py
      - pipeline/motion
      - pipeline/yolo
      - pipeline/timing.py
      - pipeline/contracts.py
      - pipeline/config.py
      - pipeline/schema.py
      - pipeline/env.py
      - pipeline/io.py
      - ${export.out_dir}
      - ${data.interim_dir}
      - ${data.raw_dir}
    params:
      - seed
      - masks
      - evaluate.iou
      - export
    outs:
      - ${export.latency_dir}/info:
          cache: false  # strings and settings of each record (small, committed; report.py joins them)
    metrics:
      - ${export.latency_dir}/metrics:
          cache: false  # numbers only, one file per variant and backend (`dvc metrics show`)

  track:  # ultralytics' ByteTrack / BoT-SORT (own GMC | our homography) on a variant's detections over the val sequences; HOTA/MOTA/IDF1 (TrackEval)
    matrix:
      variant: ${track.variants}
      tracker: ${track.trackers}
    cmd: python -m pipeline.track --variant ${item.variant} --tracker ${item.tracker}
    deps:
      - pipeline/track.py
      - pipeline/runtime.py
      - pipeline/mot.py
      - pipeline/scoring.py
      - pipeline/frontend_config.py
      - pipeline/motion
      - pipeline/yolo
      - pipeline/contracts.py
      - pipeline/config.py
      - pipeline/schema.py
      - pipeline/env.py
      - pipeline/io.py
      - ${train.out_dir}/${item.variant}/weights/best.pt
      - ${data.interim_dir}   # val manifest, tracks.csv (ground-truth ids), ignored.json, others.json
      - ${data.raw_dir}       # the val frames
    params:
      - seed
      - profile
      - data.source
      - data.raw_dir
      - masks
      - track
      - ablation.variants
    metrics:
      - ${evaluate.metrics_dir}/track_${item.variant}_${item.tracker}.json:
          cache: false
    outs:
      - ${evaluate.metrics_dir}/info/track_${item.variant}_${item.tracker}.json:
          cache: false

  report:  # reports/tables.md: the paper's tables beside the paper's numbers
    cmd: python -m pipeline.report
    deps:
      - pipeline/report.py
      - pipeline/results.py
      - pipeline/paper.py
      - pipeline/contracts.py
      - pipeline/config.py
      - pipeline/schema.py
      - pipeline/env.py
      - pipeline/io.py
      - ${evaluate.metrics_dir} # every evaluate@<variant> file (DVC links the stages through it)
      - ${export.latency_dir}   # latency JSON files (Edge Latency Analysis table)
    params:
      - profile
      - data.source
      - data.raw_dir
      - train.epochs
      - train.imgsz
      - train.device
      - train.batch
      - train.nbs
      - ablation.variants
      - ablation.runs
      - evaluate
      - export.latency_dir
      - track
      - masks.online.features   # the asymmetric table's row labels (detector, serving long mode)
      - masks.online.long_mode
    outs:
      - reports/tables.md:
          cache: false

  figures:  # Figs. 3, 4, 5 and the training curves (no inference: evaluate wrote the detections)
    cmd: python -m pipeline.figures
    deps:
      - pipeline/figures.py
      - pipeline/results.py
      - pipeline/scoring.py
      - pipeline/contracts.py
      - pipeline/config.py
      - pipeline/schema.py
      - pipeline/env.py
      - pipeline/io.py
      - ${evaluate.metrics_dir} # PR curves, detections of the qualitative frames
      - ${train.out_dir}        # results.csv (training curves), data.yaml of dual_mga (its val images)
      - ${data.interim_dir}     # val manifest (mask figure frame)
      - ${masks.out_dir}        # val masks of every kind (Fig. 3)
      - ${data.packed_dir}/dual # val images (Fig. 4)
    params:
      - profile
      - data.source
      - data.raw_dir
      - data.interim_dir
      - train.epochs
      - train.imgsz
      - train.device
      - train.out_dir
      - masks.out_dir
      - masks.intervals
      - masks.kinds             # Fig. 3's panels
      - ablation.variants
      - ablation.runs
      - evaluate
    outs:
      - reports/figures:
          cache: false

# Fig. 5 of the paper as one DVC plot (`dvc plots show`)
plots:
  - pr_curves_fig5:
      template: linear
      title: "Fig. 5: PR curves at IoU 0.5 (rgb, dual_mga_uniform_pad, dual_mga)"
      x: recall
      y:
        reports/metrics/pr/rgb.json: precision
        reports/metrics/pr/dual_mga_uniform_pad.json: precision
        reports/metrics/pr/dual_mga.json: precision
