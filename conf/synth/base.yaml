# Synthetic drone video: the keys every scenario sets, with the demo's values (the paper's regime). demo.yaml,
# smoke.yaml and discriminator.yaml start from this file (Hydra defaults list) and override only what differs.
#
# The demo is in the paper's regime: as in VisDrone-VID, every pedestrian and vehicle of the classes in play is
# labelled, parked or moving; motion is meant to help the small, blurred and faded moving ones. Each number below is
# fixed from what VisDrone is like (never tuned towards a variant); the measurements are of 279,556 labelled boxes of
# 13 VisDrone2019-MOT test-dev sequences (DESIGN.md) and, for motion, of the 4 annotation files in shared/data (a
# RANSAC homography fitted to the box centres of t-5 and t). The demo trains at imgsz 320, so sizes and speeds are
# set to VisDrone's *at its processing resolution 640*: here they are at 320 after packing, i.e. twice VisDrone's at
# this 640x360 frame size (a lower flight over a smaller field of view).
#
# Sequence length and sampling: VisDrone-VID's sequences average about 430 frames (24,201 train frames in 56
# sequences), so only ~1 % of its frames lack the t-5 reference of the long interval (frames 1-5 of a sequence) and
# have an all-zero long and dual mask. Short sequences would make that share large (30 frames: 17 %), which starves
# exactly the long and dual masks. So the sequences are long (300 frames: 5/300 = 1.7 % without t-5) and only every
# k-th frame is trained on and scored (sample_every), which keeps the optimiser steps and the evaluation cost of
# short data while every sampled frame keeps its true t-1 and t-5 neighbours. The sample starts at a phase drawn per
# sequence (pipeline.contracts.sample_phase), so the first frames are neither favoured nor dropped: their share in
# the sample is, in expectation, their share in the sequence, as on VisDrone.
seed: ${seed}                  # (int) generator seed (defaults to the project seed)
out_dir: data/raw/synthetic    # (str) written as <out_dir>/VisDrone2019-VID-{train,val}/{sequences,annotations,homographies,truth}
width: 640                     # (int) frame width in pixels
height: 360                    # (int) frame height in pixels
frames: 300                    # (int) frames per sequence (numbered 1..frames, as in VisDrone); 10 s at 30 fps, long enough that < 3 % of the frames lack t-5
train_sequences: 9             # (int) sequences in the train split
val_sequences: 8               # (int) sequences in the val split: more sequences, more distinct targets scored (not more frames of the same ones)
sample_every:                  # (dict) every k-th frame of a split is masked, packed, trained on and scored (data.sample_every reads it); all frames are kept as references and for tracking
  train: 15                    # (int) train: 9 sequences x 300 / 15 = 180 images, 23 batches of 8 per epoch, as with the earlier 6 x 30 frames (the optimiser steps of the demo's budget)
  val: 20                      # (int) val: 8 x 300 / 20 = 120 images, frames 0.7 s apart (evaluation cost 1.3x the earlier 90 images, for 8 sequences' targets instead of 3)
targets: [10, 20]              # (list[int]) labelled moving targets per sequence (min, max): over 300 frames targets enter and leave the view; 8.4 in view per sampled frame (seed 0), 16.7 boxes per frame with the static ones (the density of VisDrone's denser sequences at 320)
static_targets: [20, 40]       # (list[int]) labelled static targets per sequence (min, max): the camera drifts past them, 8.4 in view per sampled frame (seed 0: 50 % of the boxes); VisDrone has ~49 % static boxes (< 0.5 px/frame at native size)
clutter: [0, 0]                # (list[int]) unlabelled static look-alikes per sequence (min, max): none (every target is labelled)
classes: [1, 2, 4, 5, 6, 10]   # (list[int]) VisDrone categories in play: pedestrian, people, car, van, truck, motor = 95 % of VisDrone's boxes
target_size: [26, 160]         # (list[float]) target long side in pixels (min, max): box sqrt(area) at 320 p10/p50/p90 11/15/32 px, 53 % < 16 px, 90 % < 32 px (VisDrone at 640: 9/16/34, 51 %, 88 %)
speed: [0.6, 8.0]              # (list[float]) target speed in px/frame (min, max): movers' own speed at 320 p10/p50/p90 0.36/0.69/2.7 (VisDrone at 640: 0.29/0.69/2.8)
motion_blur: 0.5               # (float) exposure as a fraction of the frame interval (1/60 s at 30 fps, common in dim light): movers are smeared along their path
low_contrast: 0.25             # (float) fraction of objects (moving and static alike) rendered faded into the ground (dark cars on asphalt, grey roofs)
jpeg_quality: 90               # (int) JPEG quality of the written frames
noise_sigma: 2.0               # (float) std of additive Gaussian sensor noise (grey levels)
flicker: 0.04                  # (float) max relative brightness change per frame
jitter_px: 2.0                 # (float) std of the high-frequency camera jitter in pixels
