# Training schedule of the smoke profile: one short epoch, every variant, in CI.
epochs: 1                      # epochs per variant
batch: 4                       # images per batch (paper: 8)
imgsz: 128                     # training and packing size (long side); paper: 640
optimizer: AdamW               # explicit optimizer (`auto` ignores lr0)
warmup_epochs: 0.0             # epochs of linear lr warm-up (ultralytics default 3; short schedules need less)
lr0: 0.002                     # initial learning rate
device: cpu                    # torch device: cpu | 0 | 0,1 ...
workers: 0                     # dataloader workers
close_mosaic: 0                # last epochs without mosaic
mosaic: 1.0                    # mosaic probability
hsv_h: 0.015                   # HSV hue gain (colour channels only, every variant)
hsv_s: 0.7                     # HSV saturation gain
hsv_v: 0.4                     # HSV value gain
fliplr: 0.5                    # horizontal flip probability
patience: 0                    # early stopping patience (0 = off)
plots: false                   # ultralytics plots (labels, batches, curves); off to save CPU time
out_dir: models                # run directories: <out_dir>/<variant>/
