# Synthetic drone video for the smoke profile: the smallest data that exercises every stage.
seed: ${seed}                  # generator seed (defaults to the project seed)
out_dir: data/raw/synthetic    # written as <out_dir>/VisDrone2019-VID-{train,val}/{sequences,annotations,homographies}
width: 320                     # frame width in pixels
height: 192                    # frame height in pixels
frames: 12                     # frames per sequence (numbered 1..frames, as in VisDrone)
train_sequences: 2             # sequences in the train split
val_sequences: 1               # sequences in the val split
targets: [4, 6]                # labelled moving targets per sequence (min, max)
clutter: [4, 6]                # unlabelled static look-alikes per sequence (min, max); parked cars of the lot are extra
classes: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10] # VisDrone categories of targets and look-alike clutter (1..10; 4 = car)
target_size: [6, 30]           # target long side in pixels (min, max)
speed: [0.3, 8.0]              # target speed in pixels per frame (min, max)
jpeg_quality: 90               # JPEG quality of the written frames
noise_sigma: 2.0               # std of additive Gaussian sensor noise (grey levels)
flicker: 0.04                  # max relative brightness change per frame
jitter_px: 2.0                 # std of the high-frequency camera jitter in pixels
