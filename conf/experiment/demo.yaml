# @package _global_
# Demo profile (the default): synthetic drone video, the ablation variants, 20 CPU epochs at 320 (see the README).
defaults:
  - override /data: synthetic
  - override /synth: demo
  - override /train: demo
  - override /ablation: demo

profile: demo                  # (str) profile name, written into every info file and table header
track:                         # (dict) tracking over a fixed contiguous window of every val sequence
  max_frames: 60               # (int) frames 1-60 of each of the 8 val sequences (2 s; 480 frames per tracker): the whole 300-frame sequences would cost 5x the detector and front-end time for the same targets
evaluate:                      # (dict) the demo also scores the fused kind on the online front end's masks
  online_variants: [dual_mga, dual_mga_hull, dual_mga_hull_md30]  # (list[str]) ours, ours on dual_hull, and that with mask dropout, each on every long mode's online masks (the asymmetric tables)
