# @package _global_
# Demo profile (the default): synthetic drone video, the ablation variants, 20 CPU epochs at 320 (see the README).
defaults:
  - override /data: synthetic
  - override /synth: demo
  - override /train: demo
  - override /ablation: demo

profile: demo                  # (str) profile name, written into every info file and table header
