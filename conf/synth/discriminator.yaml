# The "discriminator" scenario (`synth=discriminator`; the demo profile of the first committed run, 2026-12, and the
# note shared/notes/mga-attention.md): moving cars among identical parked look-alikes that are NOT labelled. Motion is
# then the only way to tell a target from a distractor, so the task rewards suppressing the static look-alikes,
# which early concatenation can do and MGA's F * (1 + A) cannot. It is not the paper's regime (in VisDrone every
# pedestrian and vehicle is labelled, parked or moving); kept to reproduce that run and to test suppression.
seed: ${seed}                  # (int) generator seed (defaults to the project seed)
out_dir: data/raw/synthetic    # (str) written as <out_dir>/VisDrone2019-VID-{train,val}/{sequences,annotations,homographies}
width: 640                     # (int) frame width in pixels
height: 360                    # (int) frame height in pixels
frames: 30                     # (int) frames per sequence (numbered 1..frames, as in VisDrone)
train_sequences: 6             # (int) sequences in the train split
val_sequences: 3               # (int) sequences in the val split
targets: [8, 14]               # (list[int]) labelled moving targets per sequence (min, max)
clutter: [8, 14]               # (list[int]) unlabelled static look-alikes per sequence (min, max); parked cars of the lot are extra
classes: [4]                   # (list[int]) VisDrone categories of targets and look-alike clutter (1..10; 4 = car)
target_size: [12, 120]         # (list[float]) target long side in pixels (min, max); the demo flies at half the altitude: 2x the spec
speed: [0.3, 8.0]              # (list[float]) target speed in pixels per frame (min, max)
jpeg_quality: 90               # (int) JPEG quality of the written frames
noise_sigma: 2.0               # (float) std of additive Gaussian sensor noise (grey levels)
flicker: 0.04                  # (float) max relative brightness change per frame
jitter_px: 2.0                 # (float) std of the high-frequency camera jitter in pixels
static_targets: [0, 0]         # (list[int]) labelled static targets per sequence (min, max): none in this scenario
motion_blur: 0.0               # (float) exposure as a fraction of the frame interval (0 = no smear)
low_contrast: 0.0              # (float) fraction of objects rendered faded into the ground
