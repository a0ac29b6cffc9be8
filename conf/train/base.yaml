# Training schedule shared by every profile (ultralytics trainer, from scratch); the profiles change what differs.
epochs: 20                     # (int) epochs per variant
batch: 8                       # (int) images per batch (paper: 8)
nbs: ${.batch}                 # (int) nominal batch: gradients are accumulated over round(nbs / batch) batches per optimiser step. = batch here (one step per batch): the small CPU datasets (180 images) would get < 3 steps per epoch at ultralytics' 64
imgsz: 320                     # (int) training and packing size (long side); paper: 640
optimizer: AdamW               # (str) explicit optimizer (ultralytics' `auto` ignores lr0)
warmup_epochs: 1.0             # (float) epochs of linear lr warm-up (ultralytics default 3; short schedules need less)
lr0: 0.002                     # (float) initial learning rate
device: cpu                    # (str) torch device: cpu | 0 | 0,1 (several GPUs: DDP, see the README)
cpu_threads: 0                 # (int) torch threads for CPU training, set after ultralytics' device selection (0 = every core; ultralytics alone leaves one free)
workers: 2                     # (int) dataloader workers
close_mosaic: 5                # (int) last epochs without mosaic
mosaic: 1.0                    # (float) mosaic probability
hsv_h: 0.015                   # (float) HSV hue gain (colour channels only, every variant)
hsv_s: 0.7                     # (float) HSV saturation gain
hsv_v: 0.4                     # (float) HSV value gain
fliplr: 0.5                    # (float) horizontal flip probability
patience: 0                    # (int) early stopping patience (0 = off)
plots: false                   # (bool) ultralytics plots (labels, batches, curves); off to save CPU time
val_every: 1                   # (int) validate after every k-th epoch and after the last (1 = every epoch, ultralytics' way); only validated epochs can become best.pt, skipped ones have NaN val columns in results.csv. Validation draws no training randomness: last.pt is the same for any k
prefetch: true                 # (bool) with 0 loader workers (ultralytics' choice on the CPU) build the next batches in a thread during the step; the same batches as without it (pipeline/yolo/trainer.py)
out_dir: models                # (str) run directories: <out_dir>/<variant>/
timing_dir: reports/timing     # (str) <timing_dir>/<name>.json: this machine's seconds (a run's training and step floor, evaluate's, online_masks' and track's ms); committed, no stage depends on it
