# Training schedule of the paper (Sec. IV-A): 300 epochs, batch 8, 640, from scratch, on a GPU.
epochs: 300                    # epochs per variant
batch: 8                       # images per batch (paper: 8)
imgsz: 640                     # training and packing size (long side); paper: 640
optimizer: SGD                 # explicit optimizer (`auto` ignores lr0)
warmup_epochs: 3.0             # epochs of linear lr warm-up (ultralytics default 3; short schedules need less)
lr0: 0.01                      # initial learning rate
device: "0"                   # torch device: cpu | 0 | 0,1 ...
workers: 8                     # dataloader workers
close_mosaic: 10               # last epochs without mosaic
mosaic: 1.0                    # mosaic probability
hsv_h: 0.015                   # HSV hue gain (colour channels only, every variant)
hsv_s: 0.7                     # HSV saturation gain
hsv_v: 0.4                     # HSV value gain
fliplr: 0.5                    # horizontal flip probability
patience: 0                    # early stopping patience (0 = off)
plots: true                    # ultralytics plots (labels, batches, PR curves, results.png)
out_dir: models                # run directories: <out_dir>/<variant>/
