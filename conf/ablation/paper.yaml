# Paper ablation set: the demo set (Tables II and III) plus the Table I peers (RGB, same data and schedule).
defaults:
  - demo
  - _self_

variants:             # (dict[str, variant]) name -> variant; each name becomes train@<name> and evaluate@<name>
  yolov8s:              {arch: yolov8s,  mask: dual, channels: 3, fusion: none, pad: channel_aware}  # (variant) Table I peer
  yolo11n:              {arch: yolo11n,  mask: dual, channels: 3, fusion: none, pad: channel_aware}  # (variant) Table I peer
  rtdetr_l:             {arch: rtdetr-l, mask: dual, channels: 3, fusion: none, pad: channel_aware}  # (variant) Table I peer
