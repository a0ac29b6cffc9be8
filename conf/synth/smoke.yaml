# Synthetic drone video for the smoke profile: the smallest data that exercises every stage.
seed: ${seed}                  # (int) generator seed (defaults to the project seed)
out_dir: data/raw/synthetic    # (str) written as <out_dir>/VisDrone2019-VID-{train,val}/{sequences,annotations,homographies}
width: 320                     # (int) frame width in pixels
height: 192                    # (int) frame height in pixels
frames: 12                     # (int) frames per sequence (numbered 1..frames, as in VisDrone)
train_sequences: 2             # (int) sequences in the train split
val_sequences: 1               # (int) sequences in the val split
targets: [4, 6]                # (list[int]) labelled moving targets per sequence (min, max)
static_targets: [3, 5]         # (list[int]) labelled static targets per sequence (min, max): the moving/static split runs in CI
clutter: [0, 0]                # (list[int]) unlabelled static look-alikes per sequence (min, max); parked cars of the lot are extra
classes: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10] # (list[int]) VisDrone categories of targets and look-alike clutter (1..10; 4 = car)
target_size: [6, 30]           # (list[float]) target long side in pixels (min, max)
speed: [0.3, 8.0]              # (list[float]) target speed in pixels per frame (min, max)
jpeg_quality: 90               # (int) JPEG quality of the written frames
noise_sigma: 2.0               # (float) std of additive Gaussian sensor noise (grey levels)
flicker: 0.04                  # (float) max relative brightness change per frame
jitter_px: 2.0                 # (float) std of the high-frequency camera jitter in pixels
motion_blur: 0.5               # (float) exposure as a fraction of the frame interval (0 = no smear)
low_contrast: 0.25             # (float) fraction of objects rendered faded into the ground
