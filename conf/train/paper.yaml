# Training schedule of the paper (Sec. IV-A): 300 epochs, batch 8, 640, from scratch, on a GPU.
defaults:
  - base
  - _self_

epochs: 300                    # (int) epochs per variant
imgsz: 640                     # (int) training and packing size (long side); paper: 640
nbs: 64                        # (int) nominal batch (ultralytics' default, most likely what the paper ran): VisDrone-VID's 24k images give ~375 optimiser steps per epoch at batch 8
optimizer: SGD                 # (str) explicit optimizer (ultralytics' `auto` ignores lr0)
warmup_epochs: 3.0             # (float) epochs of linear lr warm-up (ultralytics default 3; short schedules need less)
lr0: 0.01                      # (float) initial learning rate
device: "0"                    # (str) torch device: cpu | 0 | 0,1 (several GPUs: DDP, see the README)
workers: 8                     # (int) dataloader workers
close_mosaic: 10               # (int) last epochs without mosaic
plots: true                    # (bool) ultralytics plots (labels, batches, PR curves, results.png)
