# The DAG from raw video to the paper's tables. Every stage is one module: `python -m pipeline.<stage> --help`.
# Stages read only params.yaml (composed from conf/ by `python -m pipeline.compose` or `dvc exp run -S ...`).
stages:
  synth:  # embedded default data: synthetic drone video in the VisDrone2019-VID layout (no-op for real data)
    cmd: python -m pipeline.synth
    deps:
      - pipeline/synth.py
    params:
      - seed
      - data.source
      - synth
    outs:
      - ${synth.out_dir}

  ingest:  # VisDrone-VID folders or zips -> per-split frame manifest, YOLO labels, ignored regions, summary
    cmd: python -m pipeline.ingest
    deps:
      - pipeline/ingest.py
      - ${data.raw_dir}
    params:
      - data.raw_dir
      - data.interim_dir
      - data.splits
      - data.skip_bad
    outs:
      - ${data.interim_dir}

  masks:  # Algorithm 1 offline: SIFT + RANSAC per interval, short/long/dual masks (resumable cache)
    cmd: python -m pipeline.masks
    deps:
      - pipeline/masks.py
      - pipeline/motion
      - ${data.interim_dir}
      - ${data.raw_dir}
    params:
      - seed
      - data.splits
      - masks.out_dir
      - masks.intervals
      - masks.features
      - masks.max_features
      - masks.ratio
      - masks.ransac_reproj_px
      - masks.min_inliers
      - masks.max_side
      - masks.tau_s
      - masks.tau_l
      - masks.blur_ksize
      - masks.open_ksize
      - masks.close_ksize
      - masks.kernel_shape
    outs:
      - ${masks.out_dir}:
          persist: true

  pack:  # colour + mask -> 4-channel PNGs at the training size, labels, dataset yaml (one per mask kind)
    foreach:
      - short
      - long
      - dual
    do:
      cmd: python -m pipeline.pack --kind ${item}
      deps:
        - pipeline/pack.py
        - ${data.interim_dir}
        - ${masks.out_dir}/${item}
      params:
        - train.imgsz
      outs:
        - data/packed/${item}:
            persist: true

  train:  # one ablation variant, from scratch, ultralytics trainer subclass (resumes an interrupted run)
    foreach: ${ablation.variants}
    do:
      cmd: python -m pipeline.train --variant ${key}
      deps:
        - pipeline/train.py
        - pipeline/yolo
        - data/packed/${item.mask}
      params:
        - seed
        - model
        - train
        - ablation.variants.${key}
      outs:
        - ${train.out_dir}/${key}:
            persist: true

  export:  # trained weights -> ONNX (+ TensorRT FP16 engine where tensorrt and a GPU exist), parity-checked against PyTorch
    foreach: ${export.variants}
    do:
      cmd: python -m pipeline.export --variant ${item}
      deps:
        - pipeline/export.py
        - pipeline/yolo
        # the parity inputs are the run's val images (data.yaml -> data/packed/<mask>/images/val); they are covered
        # through best.pt: train@<variant> depends on data/packed/<mask>
        - ${train.out_dir}/${item}/weights/best.pt
        - ${train.out_dir}/${item}/data.yaml
      params:
        - train.imgsz
        - export.opset
        - export.dynamic
        - export.parity_atol
        - export.parity_frames
        - export.tensorrt_half
        - evaluate.conf
        - evaluate.iou
        - evaluate.max_det
      outs:
        - ${export.out_dir}/${item}

  latency:  # per-frame median/p95 of ORB and SIFT front ends, detector per backend, end to end; rgb vs dual_mga in one run
    cmd: python -m pipeline.latency
    deps:
      - pipeline/latency.py
      - pipeline/stream.py
      - pipeline/motion
      - pipeline/yolo
      - ${export.out_dir}
      - ${data.interim_dir}
      - ${data.raw_dir}
    params:
      - seed
      - masks
      - evaluate.iou
      - export.variants
      - export.latency_frames
      - export.latency_warmup
    outs:
      - ${export.latency_dir}:
          cache: false  # small JSON files, committed: pipeline/report.py renders them
