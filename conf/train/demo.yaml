# Training schedule of the demo profile: CPU, from scratch, 20 epochs at 320 (sizing measurements in the README).
defaults:
  - base
  - _self_

cpu_threads: 1                 # (int) one torch thread per run: `dvc exp run --queue` + `dvc queue start --jobs 2` trains two runs side by side on 2 cores, faster than one 2-thread run after another (reports/bench/pair.md). The thread count changes the floating-point sums, so it is part of the run
val_every: 5                   # (int) validate after every 5th epoch and the last: the demo reports last.pt (no checkpoint chosen on the images it is scored on), val is for the curves only (time split: reports/bench/train.md)
