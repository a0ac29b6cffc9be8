# Training schedule of the smoke profile: one short epoch, every variant, in CI.
defaults:
  - base
  - _self_

epochs: 1                      # (int) epochs per variant
batch: 4                       # (int) images per batch (paper: 8)
imgsz: 128                     # (int) training and packing size (long side); paper: 640
warmup_epochs: 0.0             # (float) epochs of linear lr warm-up (ultralytics default 3; short schedules need less)
workers: 0                     # (int) dataloader workers
close_mosaic: 0                # (int) last epochs without mosaic
val_every: 5                   # (int) as the demo (the last epoch is always validated)
