# The "discriminator" scenario (`synth=discriminator`; the demo profile of the first committed run, 2026-12, and the
# note shared/notes/mga-attention.md): moving cars among identical parked look-alikes that are NOT labelled. Motion is
# then the only way to tell a target from a distractor, so the task rewards suppressing the static look-alikes,
# which early concatenation can do and MGA's F * (1 + A) cannot. It is not the paper's regime (in VisDrone every
# pedestrian and vehicle is labelled, parked or moving); kept as it was to reproduce that run and to test suppression
# (base.yaml for the rest).
defaults:
  - base
  - _self_

frames: 30                     # (int) frames per sequence, as in that run
train_sequences: 6             # (int) sequences in the train split
val_sequences: 3               # (int) sequences in the val split
sample_every:                  # (dict) every frame is used, as in that run
  train: 1                     # (int) train: every frame
  val: 1                       # (int) val: every frame
targets: [8, 14]               # (list[int]) labelled moving targets per sequence (min, max)
static_targets: [0, 0]         # (list[int]) labelled static targets per sequence (min, max): none in this scenario
clutter: [8, 14]               # (list[int]) unlabelled static look-alikes per sequence (min, max); parked cars of the lot are extra
classes: [4]                   # (list[int]) VisDrone categories of targets and look-alike clutter (4 = car)
target_size: [12, 120]         # (list[float]) target long side in pixels (min, max); the demo flies at half the altitude: 2x the spec
speed: [0.3, 8.0]              # (list[float]) target speed in pixels per frame (min, max)
motion_blur: 0.0               # (float) exposure as a fraction of the frame interval (0 = no smear)
low_contrast: 0.0              # (float) fraction of objects rendered faded into the ground
