# Synthetic drone video for the smoke profile: the smallest data that exercises every stage (base.yaml for the rest).
defaults:
  - base
  - _self_

width: 320                     # (int) frame width in pixels
height: 192                    # (int) frame height in pixels
frames: 12                     # (int) frames per sequence: short, so frames 1-5 (no t-5) are many; a smoke test, not a measurement
train_sequences: 2             # (int) sequences in the train split
val_sequences: 1               # (int) sequences in the val split
sample_every:                  # (dict) every frame is used (the sampling code runs with k = 1)
  train: 1                     # (int) train: every frame
  val: 1                       # (int) val: every frame
targets: [4, 6]                # (list[int]) labelled moving targets per sequence (min, max)
static_targets: [3, 5]         # (list[int]) labelled static targets per sequence (min, max): the moving/static split runs in CI
classes: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10] # (list[int]) every VisDrone category (1..10), so every class path runs
target_size: [6, 30]           # (list[float]) target long side in pixels (min, max)
speed: [0.3, 8.0]              # (list[float]) target speed in pixels per frame (min, max)
