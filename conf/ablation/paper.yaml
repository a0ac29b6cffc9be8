# Paper ablation set: Tables II and III (base) plus the Table I peers (RGB, same data), one seed each (the paper
# reports one fixed seed; about 5 GPU-days for these runs). Add `<variant>_s<k>` runs for intervals.
# RT-DETR-L does not train on YOLO's SGD 0.01: ultralytics documents no RT-DETR hyper-parameters beyond its notes
# (F.grid_sample has no deterministic mode; AMP can give NaN in the bipartite matching), so it gets those notes plus the
# RT-DETR authors' recipe (Zhao et al., CVPR 2024): AdamW, lr 1e-4, weight decay 1e-4, ~2000 warm-up iterations
# (3 epochs of VisDrone-VID at batch 8).
defaults:
  - base
  - _self_

variants:             # (dict[str, variant]) name -> variant
  yolov8s:              {arch: yolov8s,  mask: dual, channels: 3, fusion: none, pad: channel_aware}  # (variant) Table I peer
  yolo11n:              {arch: yolo11n,  mask: dual, channels: 3, fusion: none, pad: channel_aware}  # (variant) Table I peer
  rtdetr_l:             {arch: rtdetr-l, mask: dual, channels: 3, fusion: none, pad: channel_aware, train: {optimizer: AdamW, lr0: 0.0001, weight_decay: 0.0001, warmup_epochs: 3.0, deterministic: false, amp: false}, export: {parity_atol: 0.01}}  # (variant) Table I peer, its own recipe; parity bound 10x: 6 decoder layers of attention over 300 queries (measured 6e-3 px at 64 px, untrained)

runs:                 # (dict[str, run]) run name -> {variant, seed (training seed), mask (the variant's, for dvc.yaml)}
  rgb:                    {variant: rgb, seed: 0, mask: dual}                     # (run) Table I/II baseline
  short_mga:              {variant: short_mga, seed: 0, mask: short}               # (run) Table II row 2
  long_mga:               {variant: long_mga, seed: 0, mask: long}                # (run) Table II row 3
  dual_concat:            {variant: dual_concat, seed: 0, mask: dual}             # (run) Table II row 4
  dual_mga:               {variant: dual_mga, seed: 0, mask: dual}                # (run) ours
  dual_mga_uniform_pad:   {variant: dual_mga_uniform_pad, seed: 0, mask: dual}    # (run) Table III
  dual_mga_identity_init: {variant: dual_mga_identity_init, seed: 0, mask: dual}  # (run) identity-like MGA start
  yolov8s:                {variant: yolov8s, seed: 0, mask: dual}                 # (run) Table I peer
  yolo11n:                {variant: yolo11n, seed: 0, mask: dual}                 # (run) Table I peer
  rtdetr_l:               {variant: rtdetr_l, seed: 0, mask: dual}                # (run) Table I peer
