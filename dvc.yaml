# The DAG from raw video to the paper's tables. Every stage is one module: `python -m pipeline.<stage> --help`.
# Stages read only params.yaml (composed from conf/ by `python -m pipeline.compose` or `dvc exp run -S ...`) and talk
# to each other only through files (pipeline/contracts.py, docs/contracts.md). Each stage's `deps` list its own
# module plus every project file it imports (transitively, file by file), and its `params` the keys it reads (key by
# key; a foreach stage only its own run's entry): tests/test_architecture.py derives both from the source and its
# failure message prints the lists to paste. So an edit reruns only the stages that import or read it.
stages:
  synth:  # embedded default data: synthetic drone video in the VisDrone2019-VID layout (no-op for real data)
    cmd: python -m pipeline.synth
    deps:
      - pipeline/config.py
      - pipeline/contracts.py
      - pipeline/io.py
      - pipeline/scene.py
      - pipeline/schema.py
      - pipeline/synth.py
    params:
      - data.raw_dir
      - data.source
      - synth
    outs:
      - ${synth.out_dir}

  ingest:  # VisDrone-VID folders or zips -> per-split frame manifest, YOLO labels, tracks, ignored regions, summary
    cmd: python -m pipeline.ingest
    deps:
      - pipeline/archive.py
      - pipeline/config.py
      - pipeline/contracts.py
      - pipeline/ingest.py
      - pipeline/io.py
      - pipeline/schema.py
      - pipeline/visdrone.py
      - ${data.raw_dir}
    params:
      - data.interim_dir
      - data.n_jobs
      - data.raw_dir
      - data.sample_every
      - data.skip_bad
      - data.splits
      - seed
    outs:
      - ${data.interim_dir}

  masks:  # Algorithm 1 offline: SIFT + RANSAC per interval, a mask per kind of masks.kinds (resumable cache)
    cmd: python -m pipeline.masks
    deps:
      - pipeline/config.py
      - pipeline/contracts.py
      - pipeline/frontend_config.py
      - pipeline/io.py
      - pipeline/masks.py
      - pipeline/motion/__init__.py
      - pipeline/motion/cascade.py
      - pipeline/motion/dual.py
      - pipeline/motion/frontend.py
      - pipeline/motion/gmc.py
      - pipeline/motion/kinds.py
      - pipeline/motion/offline.py
      - pipeline/schema.py
      - ${data.interim_dir}
      - ${data.raw_dir}
    params:
      - data.interim_dir
      - data.splits
      - masks
      - seed
    outs:
      - ${masks.out_dir}:
          persist: true

  motion_state:  # moving or static, for every ground-truth box (synthetic truth, or tracks + the masks' homographies)
    cmd: python -m pipeline.motion_state
    deps:
      - pipeline/config.py
      - pipeline/contracts.py
      - pipeline/io.py
      - pipeline/motion_state.py
      - pipeline/schema.py
      - ${data.interim_dir}
      - ${data.raw_dir}
      - ${masks.out_dir}
    params:
      - data.interim_dir
      - data.raw_dir
      - data.splits
      - evaluate.motion_state_dir
      - evaluate.motion_threshold_px_per_frame
      - masks.intervals.long
      - masks.out_dir
    outs:
      - ${evaluate.motion_state_dir}

  oracle_masks:  # control, not deployable: the moving boxes of motion_state rasterised as a mask kind (the masks' layout, its own folder)
    cmd: python -m pipeline.oracle_masks
    deps:
      - pipeline/config.py
      - pipeline/contracts.py
      - pipeline/io.py
      - pipeline/oracle_masks.py
      - pipeline/schema.py
      - ${data.interim_dir}   # manifest, tracks.csv (the boxes in label-row order)
      - ${evaluate.motion_state_dir}
    params:
      - data.interim_dir
      - data.splits
      - evaluate.motion_state_dir
      - evaluate.oracle_masks_dir
      - masks.out_dir
    outs:
      - ${evaluate.oracle_masks_dir}

  pack:  # colour + mask -> 4-channel PNGs at the training size, labels, dataset yaml (one per mask kind)
    foreach: ${masks.kinds}  # the registry of pipeline/motion/kinds.py (a test checks conf/masks against it)
    do:
      cmd: python -m pipeline.pack --kind ${item}
      deps:
        - pipeline/config.py
        - pipeline/contracts.py
        - pipeline/io.py
        - pipeline/pack.py
        - pipeline/schema.py
        - ${data.interim_dir}
        - ${masks.out_dir}/${item}
      params:
        - data.interim_dir
        - data.n_jobs
        - data.packed_dir
        - data.splits
        - evaluate.oracle_masks_dir
        - masks.kinds
        - masks.out_dir
        - train.imgsz
      outs:
        - ${data.packed_dir}/${item}:
            persist: true

  pack_oracle:  # pack@<kind> for the oracle control's masks (not a kind of masks.kinds: drawn from the truth)
    cmd: python -m pipeline.pack --kind oracle
    deps:
      - pipeline/config.py
      - pipeline/contracts.py
      - pipeline/io.py
      - pipeline/pack.py
      - pipeline/schema.py
      - ${data.interim_dir}
      - ${evaluate.oracle_masks_dir}/oracle
    params:
      - data.interim_dir
      - data.n_jobs
      - data.packed_dir
      - data.splits
      - evaluate.oracle_masks_dir
      - masks.kinds
      - masks.out_dir
      - train.imgsz
    outs:
      - ${data.packed_dir}/oracle:
          persist: true

  online_masks:  # the val set re-packed with the online front end's masks of the kinds evaluate.online_variants read, one folder per long mode (asymmetric paradigm)
    foreach: ${evaluate.online_modes}
    do:
      cmd: python -m pipeline.online_masks --mode ${item}
      deps:
        - pipeline/config.py
        - pipeline/contracts.py
        - pipeline/env.py
        - pipeline/frontend_config.py
        - pipeline/io.py
        - pipeline/motion/__init__.py
        - pipeline/motion/cascade.py
        - pipeline/motion/dual.py
        - pipeline/motion/frontend.py
        - pipeline/motion/gmc.py
        - pipeline/motion/kinds.py
        - pipeline/motion/offline.py
        - pipeline/online_masks.py
        - pipeline/schema.py
        - ${data.interim_dir}
        - ${data.raw_dir}
        - ${masks.out_dir}   # the offline masks of those kinds (the mask IoU of each kind)
      params:
        - ablation   # the masks of the online variants' runs (frontend_config.online_kinds)
        - data.interim_dir
        - data.packed_dir
        - evaluate.online_modes
        - evaluate.online_variants
        - masks.blur_ksize
        - masks.close_ksize
        - masks.features
        - masks.intervals
        - masks.kernel_shape
        - masks.kind_params
        - masks.kinds
        - masks.max_features
        - masks.max_side
        - masks.min_inliers
        - masks.online
        - masks.open_ksize
        - masks.out_dir
        - masks.ransac_reproj_px
        - masks.ratio
        - masks.tau_l
        - masks.tau_s
        - masks.warmup
        - seed
        - train.imgsz
      outs:
        - ${data.packed_dir}_online/${item}

  train:  # one run (a variant with a training seed), from scratch, ultralytics trainer subclass (resumes)
    foreach: ${ablation.runs}
    do:
      cmd: python -m pipeline.train --run ${key}
      deps:
        - pipeline/config.py
        - pipeline/contracts.py
        - pipeline/io.py
        - pipeline/schema.py
        - pipeline/train.py
        - pipeline/yolo/__init__.py
        - pipeline/yolo/data.py
        - pipeline/yolo/mga.py
        - pipeline/yolo/model.py
        - pipeline/yolo/offline.py
        - pipeline/yolo/record.py
        - pipeline/yolo/trainer.py
        - pipeline/yolo/yolov8n-mga.yaml
        - ${data.packed_dir}/${item.mask}  # the one packed set the run reads (the run's mask: its variant's, checked)
      params:  # train.* that define the run; not device / timing_dir (where it runs and where its seconds go: a
        # queued job on GPU k is restored by `dvc repro` from DVC's run cache, see the README). cpu_threads is listed:
        # the torch thread count changes the floating-point sums and so the weights (0 = every core of the machine)
        - data.packed_dir
        - model
        - train.batch
        - train.close_mosaic
        - train.cpu_threads
        - train.epochs
        - train.fliplr
        - train.hsv_h
        - train.hsv_s
        - train.hsv_v
        - train.imgsz
        - train.lr0
        - train.mosaic
        - train.nbs
        - train.optimizer
        - train.out_dir
        - train.patience
        - train.plots
        - train.prefetch
        - train.val_every
        - train.warmup_epochs
        - train.workers
        - ablation.runs.${key}
        - ablation.variants.${item.variant}
      outs:  # not persist (DVC's run cache skips persistent outputs); an interrupted run resumes from its copy in
        # <train.out_dir>/.resume/<run> (pipeline/train.py)
        - ${train.out_dir}/${key}/weights
        - ${train.out_dir}/${key}/data.yaml
        - ${train.out_dir}/${key}/variant.yaml
        - ${train.out_dir}/${key}/args.yaml
        - ${train.out_dir}/${key}/results.csv  # the training curves (drawn by the top-level plots below)

  evaluate:  # val mAP, P/R at max-F1, moving vs static, MGA attention, params/GFLOPs, COCO cross-check, detections
    foreach: ${ablation.runs}
    do:
      cmd: python -m pipeline.evaluate --run ${key}
      deps:
        - pipeline/config.py
        - pipeline/contracts.py
        - pipeline/env.py
        - pipeline/evaluate.py
        - pipeline/io.py
        - pipeline/schema.py
        - pipeline/scoring.py
        - pipeline/yolo/__init__.py
        - pipeline/yolo/attention.py
        - pipeline/yolo/complexity.py
        - pipeline/yolo/data.py
        - pipeline/yolo/infer.py
        - pipeline/yolo/mga.py
        - pipeline/yolo/model.py
        - pipeline/yolo/offline.py
        - pipeline/yolo/record.py
        - pipeline/yolo/trainer.py
        - pipeline/yolo/validate.py
        - pipeline/yolo/yolov8n-mga.yaml
        - ${train.out_dir}/${key}/weights/${evaluate.weights}.pt
        - ${train.out_dir}/${key}/data.yaml
        - ${train.out_dir}/${key}/results.csv   # the training curves, copied to curves/<run>.csv
        - ${data.packed_dir}/${item.mask}  # the run's packed set (val images and labels)
        - ${data.interim_dir}   # val manifest, ignored.json (coco_*_ignore)
        - ${evaluate.motion_state_dir}
      params:
        - data.interim_dir
        - data.packed_dir
        - data.raw_dir
        - data.source
        - evaluate.conf
        - evaluate.crosscheck_tol
        - evaluate.ignore_overlap
        - evaluate.iou
        - evaluate.max_det
        - evaluate.metrics_dir
        - evaluate.motion_state_dir
        - evaluate.qualitative_conf
        - evaluate.qualitative_frames
        - evaluate.split_recall_conf
        - evaluate.weights
        - masks.intervals.long
        - profile
        - train.batch
        - train.device
        - train.epochs
        - train.imgsz
        - train.out_dir
        - ablation.runs.${key}
        - ablation.variants.${item.variant}
      plots:
        - ${evaluate.metrics_dir}/pr/${key}.json:
            cache: false
            x: recall
            y: precision
            title: PR curve at IoU 0.5 (class mean), ${key}
      outs:  # the run's numbers (not a DVC metric: summarize's map50.json is), what they are about, detections
        - ${evaluate.metrics_dir}/${key}.json:
            cache: false
        - ${evaluate.metrics_dir}/info/${key}.json:
            cache: false
        - ${evaluate.metrics_dir}/detections/${key}.json:
            cache: false
        - ${evaluate.metrics_dir}/curves/${key}.csv:   # in git: the top-level training-curve plots read it
            cache: false

  summarize:  # every variant over its seeds, paired differences to rgb with 95 % intervals
    cmd: python -m pipeline.summarize
    deps:
      - pipeline/config.py
      - pipeline/contracts.py
      - pipeline/io.py
      - pipeline/schema.py
      - pipeline/stats.py
      - pipeline/summarize.py
      - ${evaluate.metrics_dir}/info   # written with each run's metrics (DVC links summarize after every evaluate)
    params:
      - ablation
      - evaluate.metrics_dir
      - evaluate.summary_dir
    outs:
      - ${evaluate.summary_dir}/summary.json:
          cache: false
    metrics:  # the one DVC metric: each variant's mean mAP50 (`dvc exp show`, `dvc metrics show`)
      - ${evaluate.summary_dir}/map50.json:
          cache: false

  mask_quality:  # per mask kind and online mode: moving boxes covered by speed, static false motion, background, ghosts, no long reference
    cmd: python -m pipeline.mask_quality
    deps:
      - pipeline/config.py
      - pipeline/contracts.py
      - pipeline/io.py
      - pipeline/mask_quality.py
      - pipeline/schema.py
      - pipeline/scoring.py
      - ${data.interim_dir}   # manifest, tracks.csv
      - ${evaluate.motion_state_dir}
      - ${masks.out_dir}/stats  # H(t, t-k) (ghost regions), failed long pairs
      - ${data.packed_dir}    # every packed kind, the oracle's too (the masks MGA reads)
      - ${data.packed_dir}_online  # every online-mask val set
    params:
      - data.interim_dir
      - data.packed_dir
      - data.splits
      - evaluate.metrics_dir
      - evaluate.motion_state_dir
      - evaluate.online_modes
      - evaluate.quality_cover
      - evaluate.quality_speed_bins
      - masks.intervals
      - masks.kinds
      - masks.out_dir
      - train.imgsz
    outs:  # a table read by the report (not a DVC metric: summarize's map50.json is the one)
      - ${evaluate.metrics_dir}/mask_quality.json:
          cache: false

  evaluate_online:  # a variant scored on the online front end's val masks of one long mode
    matrix:
      variant: ${evaluate.online_variants}
      mode: ${evaluate.online_modes}
    cmd: python -m pipeline.evaluate --variant ${item.variant} --online ${item.mode}
    deps:
      - pipeline/config.py
      - pipeline/contracts.py
      - pipeline/env.py
      - pipeline/evaluate.py
      - pipeline/io.py
      - pipeline/schema.py
      - pipeline/scoring.py
      - pipeline/yolo/__init__.py
      - pipeline/yolo/attention.py
      - pipeline/yolo/complexity.py
      - pipeline/yolo/data.py
      - pipeline/yolo/infer.py
      - pipeline/yolo/mga.py
      - pipeline/yolo/model.py
      - pipeline/yolo/offline.py
      - pipeline/yolo/record.py
      - pipeline/yolo/trainer.py
      - pipeline/yolo/validate.py
      - pipeline/yolo/yolov8n-mga.yaml
      - ${train.out_dir}/${item.variant}/weights/${evaluate.weights}.pt
      - ${train.out_dir}/${item.variant}/data.yaml
      - ${data.packed_dir}_online/${item.mode}   # every kind's online val set of that mode
    params:
      - data.interim_dir
      - data.packed_dir
      - data.raw_dir
      - data.source
      - evaluate.conf
      - evaluate.crosscheck_tol
      - evaluate.ignore_overlap
      - evaluate.iou
      - evaluate.max_det
      - evaluate.metrics_dir
      - evaluate.motion_state_dir
      - evaluate.qualitative_conf
      - evaluate.qualitative_frames
      - evaluate.split_recall_conf
      - evaluate.weights
      - masks.intervals.long
      - profile
      - train.batch
      - train.device
      - train.epochs
      - train.imgsz
      - train.out_dir
      - ablation.runs.${item.variant}
      - ablation.variants.${item.variant}
    outs:
      - ${evaluate.metrics_dir}/online/${item.variant}/${item.mode}.json:
          cache: false

  export:  # trained weights -> ONNX (+ TensorRT FP16 engine where tensorrt and a GPU exist), parity-checked against PyTorch
    foreach: ${export.variants}
    do:
      cmd: python -m pipeline.export --variant ${item}
      deps:
        - pipeline/config.py
        - pipeline/contracts.py
        - pipeline/env.py
        - pipeline/export.py
        - pipeline/io.py
        - pipeline/parity.py
        - pipeline/schema.py
        - pipeline/scoring.py
        - pipeline/yolo/__init__.py
        - pipeline/yolo/data.py
        - pipeline/yolo/exporter.py
        - pipeline/yolo/infer.py
        - pipeline/yolo/mga.py
        - pipeline/yolo/model.py
        - pipeline/yolo/offline.py
        - pipeline/yolo/record.py
        - pipeline/yolo/yolov8n-mga.yaml
        # the parity inputs are the run's val images (data.yaml -> <data.packed_dir>/<mask>/images/val); they are
        # covered through the weights: train@<variant> depends on the packed data
        - ${train.out_dir}/${item}/weights/${evaluate.weights}.pt
        - ${train.out_dir}/${item}/data.yaml
      params:
        - evaluate.conf
        - evaluate.iou
        - evaluate.max_det
        - evaluate.weights
        - export.dynamic
        - export.opset
        - export.out_dir
        - export.parity_atol
        - export.parity_frames
        - export.parity_match_iou
        - export.predict_conf
        - export.predict_max_det
        - export.tensorrt_half
        - export.variants
        - train.imgsz
        - train.out_dir
        - ablation.runs.${item}
        - ablation.variants.${item}
      outs:
        - ${export.out_dir}/${item}

  latency:  # per-frame median/p95 of the online and offline front ends, detector per backend, end to end; rgb vs dual_mga in one run
    cmd: python -m pipeline.latency
    deps:
      - pipeline/config.py
      - pipeline/contracts.py
      - pipeline/env.py
      - pipeline/frontend_config.py
      - pipeline/io.py
      - pipeline/latency.py
      - pipeline/motion/__init__.py
      - pipeline/motion/cascade.py
      - pipeline/motion/dual.py
      - pipeline/motion/frontend.py
      - pipeline/motion/gmc.py
      - pipeline/motion/kinds.py
      - pipeline/motion/offline.py
      - pipeline/schema.py
      - pipeline/timing.py
      - pipeline/yolo/__init__.py
      - pipeline/yolo/data.py
      - pipeline/yolo/exporter.py
      - pipeline/yolo/infer.py
      - pipeline/yolo/mga.py
      - pipeline/yolo/model.py
      - pipeline/yolo/offline.py
      - pipeline/yolo/record.py
      - pipeline/yolo/yolov8n-mga.yaml
      - ${export.out_dir}
      - ${data.interim_dir}
      - ${data.raw_dir}
    params:
      - ablation
      - data.interim_dir
      - evaluate.iou
      - export.latency_dir
      - export.latency_frames
      - export.latency_warmup
      - export.mga_overhead_goal
      - export.out_dir
      - export.predict_conf
      - export.predict_max_det
      - export.variants
      - masks.blur_ksize
      - masks.close_ksize
      - masks.features
      - masks.intervals
      - masks.kernel_shape
      - masks.kind_params
      - masks.kinds
      - masks.max_features
      - masks.max_side
      - masks.min_inliers
      - masks.online
      - masks.open_ksize
      - masks.ransac_reproj_px
      - masks.ratio
      - masks.tau_l
      - masks.tau_s
      - masks.warmup
      - profile
      - seed
    outs:  # which records were written, without a timing: every number (<export.latency_dir>/{metrics,info}/
      # <variant>-<backend>.json, committed; report.py joins and shows them) is this machine's, so none is a DVC
      # output and a rerun on unchanged inputs leaves dvc.lock as it was
      - ${export.latency_dir}/records.json:
          cache: false

  track:  # ultralytics' ByteTrack / BoT-SORT (own GMC | our homography) on a variant's detections over the val sequences; HOTA/MOTA/IDF1 (TrackEval)
    matrix:
      variant: ${track.variants}
      tracker: ${track.trackers}
    cmd: python -m pipeline.track --variant ${item.variant} --tracker ${item.tracker}
    deps:
      - pipeline/config.py
      - pipeline/contracts.py
      - pipeline/env.py
      - pipeline/frontend_config.py
      - pipeline/io.py
      - pipeline/mot.py
      - pipeline/motion/__init__.py
      - pipeline/motion/cascade.py
      - pipeline/motion/dual.py
      - pipeline/motion/frontend.py
      - pipeline/motion/gmc.py
      - pipeline/motion/kinds.py
      - pipeline/motion/offline.py
      - pipeline/runtime.py
      - pipeline/schema.py
      - pipeline/scoring.py
      - pipeline/track.py
      - pipeline/yolo/__init__.py
      - pipeline/yolo/data.py
      - pipeline/yolo/infer.py
      - pipeline/yolo/mga.py
      - pipeline/yolo/model.py
      - pipeline/yolo/offline.py
      - pipeline/yolo/record.py
      - pipeline/yolo/track.py
      - pipeline/yolo/yolov8n-mga.yaml
      - ${train.out_dir}/${item.variant}/weights/${evaluate.weights}.pt
      - ${data.interim_dir}   # val manifest, tracks.csv (ground-truth ids), ignored.json, others.json
      - ${data.raw_dir}       # the val frames
    params:
      - data.interim_dir
      - data.raw_dir
      - data.source
      - evaluate.metrics_dir
      - evaluate.weights
      - masks.blur_ksize
      - masks.close_ksize
      - masks.features
      - masks.intervals
      - masks.kernel_shape
      - masks.kind_params
      - masks.kinds
      - masks.max_features
      - masks.max_side
      - masks.min_inliers
      - masks.online
      - masks.open_ksize
      - masks.ransac_reproj_px
      - masks.ratio
      - masks.tau_l
      - masks.tau_s
      - masks.warmup
      - profile
      - seed
      - track.classes
      - track.conf
      - track.device
      - track.iou
      - track.max_det
      - track.max_frames
      - train.out_dir
      - ablation.variants.${item.variant}
    outs:
      - ${evaluate.metrics_dir}/track_${item.variant}_${item.tracker}.json:
          cache: false
      - ${evaluate.metrics_dir}/info/track_${item.variant}_${item.tracker}.json:
          cache: false

  report:  # reports/tables.md: the paper's tables beside the paper's numbers
    cmd: python -m pipeline.report
    deps:
      - pipeline/config.py
      - pipeline/contracts.py
      - pipeline/env.py
      - pipeline/io.py
      - pipeline/paper.py
      - pipeline/report.py
      - pipeline/results.py
      - pipeline/schema.py
      - pipeline/stats.py
      - ${evaluate.metrics_dir} # every evaluate@<variant> file (DVC links the stages through it)
      - ${export.latency_dir}/records.json  # which latency records exist (their numbers are read for display only)
    params:
      - ablation
      - data.raw_dir
      - data.source
      - evaluate.metrics_dir
      - evaluate.motion_state_dir
      - evaluate.online_modes
      - evaluate.online_variants   # an asymmetric table per online variant
      - evaluate.reference_metrics_dir  # null here; a profile that names one runs its report by hand
      - evaluate.summary_dir
      - evaluate.weights
      - export.latency_dir
      - masks.online.features
      - masks.online.long_mode
      - profile
      - track
      - train.batch
      - train.device
      - train.epochs
      - train.imgsz
      - train.lr0
      - train.nbs
      - train.optimizer
      - train.warmup_epochs
    outs:  # the val ms per image, the hardware and the latency, front-end and tracker ms come from the timing records
      # (train.timing_dir) and the latency stage's files, read for display only and not a dependency: a rerun on
      # another machine leaves the report's inputs as they were
      - reports/tables.md:
          cache: false

  figures:  # Figs. 3, 4, 5 and the training curves (no inference: evaluate wrote the detections)
    cmd: python -m pipeline.figures
    deps:
      - pipeline/config.py
      - pipeline/contracts.py
      - pipeline/env.py
      - pipeline/figures.py
      - pipeline/io.py
      - pipeline/results.py
      - pipeline/schema.py
      - pipeline/scoring.py
      - pipeline/stats.py
      - ${evaluate.metrics_dir} # PR curves, training curves, detections of the qualitative frames
      - ${data.interim_dir}     # val manifest (mask figure frame)
      - ${masks.out_dir}        # val masks of every kind (Fig. 3)
      - ${data.packed_dir}/dual # val images (Fig. 4)
    params:
      - ablation
      - data.interim_dir
      - data.packed_dir
      - data.raw_dir
      - data.source
      - evaluate.metrics_dir
      - evaluate.online_modes
      - evaluate.qualitative_conf
      - evaluate.qualitative_match_iou
      - evaluate.summary_dir
      - evaluate.weights
      - masks.intervals
      - masks.kinds
      - masks.out_dir
      - profile
      - train.batch
      - train.device
      - train.epochs
      - train.imgsz
      - train.nbs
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

# The training curves, one chart per metric, every variant's seed-0 run overlaid (the legend names each run's file:
# reports/metrics/curves/<run>.csv, evaluate's copy of models/<run>/results.csv, in git). `dvc plots show` renders
# them offline (reports/figures has the same as PNG). `template: runs` is .dvc/plots/runs.json, DVC's `linear`
# template coloured by file: one colour and legend entry per run (DVC's own colours by git revision and tells the
# files apart by dash pattern, of which it has 7, so a chart of 10 runs drew 3 pairs alike).
  - train_box_loss:
      template: runs
      title: "training box loss per epoch (seed-0 runs)"
      x: epoch
      y:
        reports/metrics/curves/rgb.csv: train/box_loss
        reports/metrics/curves/dual_concat.csv: train/box_loss
        reports/metrics/curves/short_mga.csv: train/box_loss
        reports/metrics/curves/long_mga.csv: train/box_loss
        reports/metrics/curves/dual_mga.csv: train/box_loss
        reports/metrics/curves/dual_mga_uniform_pad.csv: train/box_loss
        reports/metrics/curves/dual_mga_oracle.csv: train/box_loss
        reports/metrics/curves/dual_mga_hull.csv: train/box_loss
        reports/metrics/curves/dual_mga_oracle_md30.csv: train/box_loss
        reports/metrics/curves/dual_mga_hull_md30.csv: train/box_loss
  - train_cls_loss:
      template: runs
      title: "training classification loss per epoch (seed-0 runs)"
      x: epoch
      y:
        reports/metrics/curves/rgb.csv: train/cls_loss
        reports/metrics/curves/dual_concat.csv: train/cls_loss
        reports/metrics/curves/short_mga.csv: train/cls_loss
        reports/metrics/curves/long_mga.csv: train/cls_loss
        reports/metrics/curves/dual_mga.csv: train/cls_loss
        reports/metrics/curves/dual_mga_uniform_pad.csv: train/cls_loss
        reports/metrics/curves/dual_mga_oracle.csv: train/cls_loss
        reports/metrics/curves/dual_mga_hull.csv: train/cls_loss
        reports/metrics/curves/dual_mga_oracle_md30.csv: train/cls_loss
        reports/metrics/curves/dual_mga_hull_md30.csv: train/cls_loss
  - val_map50:
      template: runs
      title: "val mAP50 per validated epoch (every 5th and the last) (seed-0 runs)"
      x: epoch
      y:
        reports/metrics/curves/rgb.csv: metrics/mAP50(B)
        reports/metrics/curves/dual_concat.csv: metrics/mAP50(B)
        reports/metrics/curves/short_mga.csv: metrics/mAP50(B)
        reports/metrics/curves/long_mga.csv: metrics/mAP50(B)
        reports/metrics/curves/dual_mga.csv: metrics/mAP50(B)
        reports/metrics/curves/dual_mga_uniform_pad.csv: metrics/mAP50(B)
        reports/metrics/curves/dual_mga_oracle.csv: metrics/mAP50(B)
        reports/metrics/curves/dual_mga_hull.csv: metrics/mAP50(B)
        reports/metrics/curves/dual_mga_oracle_md30.csv: metrics/mAP50(B)
        reports/metrics/curves/dual_mga_hull_md30.csv: metrics/mAP50(B)
  - val_map50_95:
      template: runs
      title: "val mAP50-95 per validated epoch (seed-0 runs)"
      x: epoch
      y:
        reports/metrics/curves/rgb.csv: metrics/mAP50-95(B)
        reports/metrics/curves/dual_concat.csv: metrics/mAP50-95(B)
        reports/metrics/curves/short_mga.csv: metrics/mAP50-95(B)
        reports/metrics/curves/long_mga.csv: metrics/mAP50-95(B)
        reports/metrics/curves/dual_mga.csv: metrics/mAP50-95(B)
        reports/metrics/curves/dual_mga_uniform_pad.csv: metrics/mAP50-95(B)
        reports/metrics/curves/dual_mga_oracle.csv: metrics/mAP50-95(B)
        reports/metrics/curves/dual_mga_hull.csv: metrics/mAP50-95(B)
        reports/metrics/curves/dual_mga_oracle_md30.csv: metrics/mAP50-95(B)
        reports/metrics/curves/dual_mga_hull_md30.csv: metrics/mAP50-95(B)
