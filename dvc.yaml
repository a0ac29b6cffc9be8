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

  evaluate:  # val mAP50/mAP50-95, P/R at max-F1, params/GFLOPs, faster-coco-eval cross-check (+ online-mask mAP for dual_mga)
    foreach: ${ablation.variants}
    do:
      cmd: python -m pipeline.evaluate --variant ${key}
      deps:
        - pipeline/evaluate.py
        - pipeline/pack.py      # pack_arrays: the online-mask val set is packed exactly as pack does
        - pipeline/stream.py    # make_frontend: the online ORB cascade as the drone runs it
        - pipeline/yolo
        - pipeline/motion
        - ${train.out_dir}/${key}/weights/best.pt
        - ${train.out_dir}/${key}/data.yaml
        - data/packed/${item.mask}
        - ${data.interim_dir}   # val manifest (online replay), ignored.json (coco_*_ignore)
        - ${data.raw_dir}       # val frames for the online front end
      params:
        - seed
        - profile
        - data.source
        - data.raw_dir
        - train.epochs
        - train.imgsz
        - train.batch
        - train.device
        - masks
        - evaluate
        - ablation.variants.${key}
      metrics:
        - ${evaluate.metrics_dir}/${key}.json:
            cache: false
      plots:
        - ${evaluate.metrics_dir}/${key}_pr.json:
            cache: false
            x: recall
            y: precision
            title: PR curve at IoU 0.5 (class mean)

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

  report:  # paper tables beside the paper's numbers + Figs. 3, 4, 5 and training curves
    cmd: python -m pipeline.report
    deps:
      - pipeline/report.py
      - pipeline/paper.py
      - pipeline/evaluate.py    # hardware_string, parse_packed_name
      - pipeline/yolo/infer.py  # qualitative figure (rgb vs dual_mga predictions)
      - ${evaluate.metrics_dir} # every evaluate@<variant> metrics + PR file (DVC links the stages through it)
      - ${train.out_dir}        # results.csv (training curves), best.pt + data.yaml (qualitative)
      - ${data.interim_dir}     # val manifest (mask figure frame)
      - ${masks.out_dir}        # short/long/dual val masks (Fig. 3)
      - data/packed/dual        # val images (Fig. 4)
      - ${export.latency_dir}   # latency JSON files (Edge Latency Analysis table)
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
      - ablation.variants
      - evaluate
      - export.latency_dir
    outs:
      - reports/tables.md:
          cache: false
      - reports/figures:
          cache: false

# Fig. 5 of the paper as one DVC plot (`dvc plots show`)
plots:
  - pr_curves_fig5:
      template: linear
      title: "Fig. 5: PR curves at IoU 0.5 (rgb, dual_mga_uniform_pad, dual_mga)"
      x: recall
      y:
        reports/metrics/rgb_pr.json: precision
        reports/metrics/dual_mga_uniform_pad_pr.json: precision
        reports/metrics/dual_mga_pr.json: precision
