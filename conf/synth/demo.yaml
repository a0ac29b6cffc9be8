# Synthetic drone video for the demo profile: moving cars among identical parked look-alikes, sized so that the
# 20-epoch CPU training at imgsz 320 shows what motion adds (one class and a lower altitude keep it learnable on a
# CPU; smoke uses all 10 classes at the 6-60 px of the spec).
seed: ${seed}                  # generator seed (defaults to the project seed)
out_dir: data/raw/synthetic    # written as <out_dir>/VisDrone2019-VID-{train,val}/{sequences,annotations,homographies}
width: 640                     # frame width in pixels
height: 360                    # frame height in pixels
frames: 30                     # frames per sequence (numbered 1..frames, as in VisDrone)
train_sequences: 6             # sequences in the train split
val_sequences: 3               # sequences in the val split
targets: [8, 14]               # labelled moving targets per sequence (min, max)
clutter: [8, 14]               # unlabelled static look-alikes per sequence (min, max); parked cars of the lot are extra
classes: [4]                   # VisDrone categories of targets and look-alike clutter (1..10; 4 = car)
target_size: [12, 120]         # target long side in pixels (min, max); the demo flies at half the altitude: 2x the spec
speed: [0.3, 8.0]              # target speed in pixels per frame (min, max)
jpeg_quality: 90               # JPEG quality of the written frames
noise_sigma: 2.0               # std of additive Gaussian sensor noise (grey levels)
flicker: 0.04                  # max relative brightness change per frame
jitter_px: 2.0                 # std of the high-frequency camera jitter in pixels
