# Training schedule of the demo profile: CPU, from scratch, 20 epochs at 320 (sizing measurements in the README).
defaults:
  - base
  - _self_
