# @package _global_
# Demo profile (the default): synthetic drone video, 6 ablation variants, 15 CPU epochs at 320; under an hour.
defaults:
  - override /data: synthetic
  - override /synth: demo
  - override /train: demo
  - override /ablation: demo

profile: demo                  # profile name, written into every metrics file and table header
