# Training schedule of the demo profile: CPU, from scratch, 20 epochs at 320 (sizing measurements in the README).
defaults:
  - base
  - _self_

val_every: 5                   # (int) validate after every 5th epoch and the last: the demo reports last.pt (no checkpoint chosen on the images it is scored on), val is for the curves only (time split: reports/bench/train.md)
