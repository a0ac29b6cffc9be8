data:
  source: synthetic
  raw_dir: data/raw/synthetic
  interim_dir: data/interim
  packed_dir: data/packed
  splits:
  - train
  - val
  sample_every:
    train: 15
    val: 20
  skip_bad: false
  n_jobs: 2
synth:
  seed: 0
  out_dir: data/raw/synthetic
  width: 640
  height: 360
  frames: 300
  train_sequences: 9
  val_sequences: 8
  sample_every:
    train: 15
    val: 20
  targets:
  - 10
  - 20
  static_targets:
  - 20
  - 40
  clutter:
  - 0
  - 0
  classes:
  - 1
  - 2
  - 4
  - 5
  - 6
  - 10
  target_size:
  - 26
  - 160
  speed:
  - 0.6
  - 8.0
  motion_blur: 0.5
  low_contrast: 0.25
  jpeg_quality: 90
  noise_sigma: 2.0
  flicker: 0.04
  jitter_px: 2.0
masks:
  mode: offline
  out_dir: data/masks
  intervals:
    short: 1
    long: 5
  features: sift
  max_features: 4000
  ratio: 0.75
  ransac_reproj_px: 3.0
  min_inliers: 15
  max_side: 1344
  tau_s: 12
  tau_l: 25
  blur_ksize: 5
  open_ksize: 3
  close_ksize: 7
  kernel_shape: ellipse
  kinds:
  - short
  - long
  - dual
  - dual_hull
  warmup: longest
  kind_params:
    dual_hull:
      close_ksize: 11
  n_jobs: 2
  backend: loky
  dask_scheduler: null
  online:
    features: orb
    max_features: 500
    orb_levels: 1
    window: 5
    long_mode: refine
    refine_radius_px: 8.0
    refine_reproj_px: 0.5
model:
  mga_hidden: 16
train:
  epochs: 20
  batch: 8
  nbs: 8
  imgsz: 320
  optimizer: AdamW
  warmup_epochs: 1.0
  lr0: 0.002
  device: cpu
  cpu_threads: 1
  workers: 2
  close_mosaic: 5
  mosaic: 1.0
  hsv_h: 0.015
  hsv_s: 0.7
  hsv_v: 0.4
  fliplr: 0.5
  patience: 0
  plots: false
  val_every: 5
  prefetch: true
  out_dir: models
  timing_dir: reports/timing
ablation:
  variants:
    rgb:
      arch: yolov8n
      mask: dual
      channels: 3
      fusion: none
      pad: channel_aware
    short_mga:
      arch: yolov8n
      mask: short
      channels: 4
      fusion: mga
      pad: channel_aware
    long_mga:
      arch: yolov8n
      mask: long
      channels: 4
      fusion: mga
      pad: channel_aware
    dual_concat:
      arch: yolov8n
      mask: dual
      channels: 4
      fusion: concat
      pad: channel_aware
    dual_mga:
      arch: yolov8n
      mask: dual
      channels: 4
      fusion: mga
      pad: channel_aware
    dual_mga_uniform_pad:
      arch: yolov8n
      mask: dual
      channels: 4
      fusion: mga
      pad: uniform
    dual_mga_identity_init:
      arch: yolov8n
      mask: dual
      channels: 4
      fusion: mga
      pad: channel_aware
      init: identity
    dual_mga_oracle:
      arch: yolov8n
      mask: oracle
      channels: 4
      fusion: mga
      pad: channel_aware
    dual_mga_hull:
      arch: yolov8n
      mask: dual_hull
      channels: 4
      fusion: mga
      pad: channel_aware
    dual_mga_oracle_md30:
      arch: yolov8n
      mask: oracle
      channels: 4
      fusion: mga
      pad: channel_aware
      train:
        mask_dropout: 0.3
    dual_mga_hull_md30:
      arch: yolov8n
      mask: dual_hull
      channels: 4
      fusion: mga
      pad: channel_aware
      train:
        mask_dropout: 0.3
  runs:
    rgb:
      variant: rgb
      seed: 0
      mask: dual
    rgb_s1:
      variant: rgb
      seed: 1
      mask: dual
    rgb_s2:
      variant: rgb
      seed: 2
      mask: dual
    rgb_s3:
      variant: rgb
      seed: 3
      mask: dual
    rgb_s4:
      variant: rgb
      seed: 4
      mask: dual
    dual_mga:
      variant: dual_mga
      seed: 0
      mask: dual
    dual_mga_s1:
      variant: dual_mga
      seed: 1
      mask: dual
    dual_mga_s2:
      variant: dual_mga
      seed: 2
      mask: dual
    dual_mga_s3:
      variant: dual_mga
      seed: 3
      mask: dual
    dual_mga_s4:
      variant: dual_mga
      seed: 4
      mask: dual
    dual_mga_hull:
      variant: dual_mga_hull
      seed: 0
      mask: dual_hull
    dual_mga_hull_s1:
      variant: dual_mga_hull
      seed: 1
      mask: dual_hull
    dual_mga_hull_s2:
      variant: dual_mga_hull
      seed: 2
      mask: dual_hull
    dual_mga_hull_s3:
      variant: dual_mga_hull
      seed: 3
      mask: dual_hull
    dual_mga_hull_s4:
      variant: dual_mga_hull
      seed: 4
      mask: dual_hull
    dual_mga_oracle:
      variant: dual_mga_oracle
      seed: 0
      mask: oracle
    dual_mga_oracle_s1:
      variant: dual_mga_oracle
      seed: 1
      mask: oracle
    dual_mga_oracle_s2:
      variant: dual_mga_oracle
      seed: 2
      mask: oracle
    dual_mga_oracle_s3:
      variant: dual_mga_oracle
      seed: 3
      mask: oracle
    dual_mga_oracle_s4:
      variant: dual_mga_oracle
      seed: 4
      mask: oracle
    dual_concat:
      variant: dual_concat
      seed: 0
      mask: dual
    short_mga:
      variant: short_mga
      seed: 0
      mask: short
    long_mga:
      variant: long_mga
      seed: 0
      mask: long
    dual_mga_uniform_pad:
      variant: dual_mga_uniform_pad
      seed: 0
      mask: dual
    dual_mga_oracle_md30:
      variant: dual_mga_oracle_md30
      seed: 0
      mask: oracle
    dual_mga_hull_md30:
      variant: dual_mga_hull_md30
      seed: 0
      mask: dual_hull
evaluate:
  weights: last
  conf: 0.001
  iou: 0.7
  max_det: 1000
  metrics_dir: reports/metrics
  summary_dir: reports/metrics
  reference_metrics_dir: null
  crosscheck_tol: 0.01
  ignore_overlap: 0.5
  motion_state_dir: data/motion_state
  oracle_masks_dir: data/oracle_masks
  motion_threshold_px_per_frame: 0.5
  split_recall_conf: 0.25
  online_variants:
  - dual_mga
  - dual_mga_hull
  - dual_mga_hull_md30
  online_modes:
  - cascade
  - direct
  - refine
  qualitative_frames: 3
  qualitative_conf: 0.25
  qualitative_match_iou: 0.5
  quality_cover: 0.3
  quality_speed_bins:
  - 1.0
  - 2.0
  - 4.0
export:
  variants:
  - rgb
  - dual_mga
  out_dir: models/export
  opset: 17
  dynamic: false
  parity_atol: 0.001
  parity_frames: 8
  parity_match_iou: 0.99
  predict_conf: 0.25
  predict_max_det: 300
  tensorrt_half: true
  latency_frames: 40
  latency_warmup: 5
  mga_overhead_goal: 1.05
  latency_dir: reports/latency
track:
  variants:
  - rgb
  - dual_mga
  trackers:
  - bytetrack
  - botsort_own_gmc
  - botsort
  conf: 0.1
  iou: 0.7
  max_det: 300
  device: cpu
  max_frames: 60
  classes:
  - 0
  - 3
  - 4
  - 5
  - 8
profile: demo
seed: 0
