# @package _global_
# Screen profile: the demo's data and recipe, one seed (9), the oracle control with several mask-dropout settings
# (conf/ablation/screen.yaml). Its own run, metrics and timing folders; composed into its own params file and run
# stage by stage (README, "The recipe screen"), never by `dvc repro`, whose lock file is the demo's.
defaults:
  - override /data: synthetic
  - override /synth: demo
  - override /train: demo
  - override /ablation: screen

profile: screen                # (str) profile name, written into every info file and table header
train:                         # (dict) the demo's schedule, its own folders
  cpu_threads: 1               # (int) one torch thread per run: two runs side by side on 2 cores, and the same numbers on any machine (the thread count changes the floating-point sums, so it is part of the run)
  out_dir: models_screen       # (str) run directories outside the demo's models/
  timing_dir: reports/screen/timing  # (str) the screen runs' seconds and step floors
evaluate:                      # (dict) outputs apart from the demo's
  metrics_dir: reports/screen/metrics  # (str) metrics, info, summary of the screen runs
  online_variants: []          # (list[str]) the oracle cannot serve online
export:                        # (dict) no latency of its own
  latency_dir: reports/screen/latency  # (str) never written by the screen commands
