# Synthetic drone video for the demo profile: moving cars among identical parked look-alikes, sized so that the
# 20-epoch CPU training at imgsz 320 shows what motion adds (one class and a lower altitude keep it learnable on a
# CPU; smoke uses all 10 classes at the 6-60 px of the spec).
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
