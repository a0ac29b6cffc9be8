# @package _global_
# Paper profile: real VisDrone2019-VID, 640, batch 8, 300 epochs from scratch, all variants and peers (GPU).
defaults:
  - override /data: visdrone
  - override /train: paper
  - override /ablation: paper

profile: paper                 # (str) profile name, written into every info file and table header
