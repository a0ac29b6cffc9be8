# @package _global_
# Paper profile: real VisDrone2019-VID, 640, batch 8, 300 epochs from scratch, all variants and peers (GPU).
defaults:
  - override /data: visdrone
  - override /train: paper
  - override /ablation: paper

profile: paper                 # (str) profile name, written into every info file and table header
masks:                         # (dict) the paper's masks and online front end
  kinds: [short, long, dual]   # (list[str]) Algorithm 1's three only: what the paper's variants read (conf/ablation/paper.yaml)
  online:                      # (dict) see conf/masks/default.yaml
    long_mode: cascade         # (str) the paper's homography cascade (Sec. III-E), whatever the demo default is
evaluate:                      # (dict) the paper's protocol
  weights: best                # (str) best.pt, the epoch of the highest val mAP, scored on that same val split (as the paper reports); the demo reports last.pt
