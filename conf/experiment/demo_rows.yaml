# @package _global_
# The demo's runs beyond its step cap: the demo profile (its data, schedule and recipe, so the same runs) with the run
# list of conf/ablation/demo_rows.yaml (the secondary rows' seeds 1-2; rgb and dual_mga_hull seeds 5-7). Sixteen runs
# beyond the default `dvc repro` (which stays at most 12,000 optimiser steps): trained and evaluated by hand, stage by
# stage (README, "Runs beyond the demo's step cap"). Their run files sit beside the demo's (the demo's runs are their
# pairs); the summary and tables are this composition's own.
defaults:
  - demo
  - override /ablation: demo_rows

train:                         # (dict) the demo's schedule
  cpu_threads: 0               # (int) the schedule these sixteen runs were made with (every core, one run after another), before the demo moved to one thread per run; the thread count is part of a run (README, "Runs beyond the demo's step cap")
  out_dir: models_rows         # (str) run directories outside the demo's models/ (the demo's figures stage reads models/)
evaluate:                      # (dict) the demo's run files, a summary of its own
  summary_dir: reports/demo_rows  # (str) summary.json and map50.json of every run listed (the demo's and these)
  online_variants: []          # (list[str]) the online tables are the demo's
