# @package _global_
# Budget profile: the demo's data and recipe, the key rows (rgb, dual_mga, dual_mga_oracle) trained for 3x the demo's
# epochs (so 3x its optimiser steps: same batch, nbs and images per epoch), 3 seeds each. Its own run, metrics and
# report folders, so that it never touches the demo's: composed into its own params file and run stage by stage
# (README, "The budget runs"), not by `dvc repro`, whose lock file is the demo's.
defaults:
  - override /data: synthetic
  - override /synth: demo
  - override /train: demo
  - override /ablation: budget

profile: budget                # (str) profile name, written into every info file and table header
train:                         # (dict) the demo's schedule, longer
  epochs: 60                   # (int) 3x the demo's 20 epochs (a test keeps the ratio when the demo's changes)
  close_mosaic: 15             # (int) 3x the demo's 5: the same share of the schedule without mosaic
  out_dir: models_budget       # (str) run directories outside the demo's models/ (its figures stage reads all of models/)
  timing_dir: reports/budget/timing  # (str) the budget runs' seconds and step floors
track:                         # (dict) the demo's tracking window (the budget commands do not track)
  max_frames: 60               # (int) as the demo: frames 1-60 of each val sequence
evaluate:                      # (dict) outputs apart from the demo's
  metrics_dir: reports/budget/metrics  # (str) metrics, info, summary of the budget runs
  reference_metrics_dir: reports/metrics  # (str) the demo's run files: its report shows the same runs at 1x beside these at 3x
  online_variants: [dual_mga]  # (list[str]) the budget's one deployable MGA row (dual_mga_hull is not among its runs)
export:                        # (dict) no latency of its own: the budget report's latency section says so
  latency_dir: reports/budget/latency  # (str) never written by the budget commands
