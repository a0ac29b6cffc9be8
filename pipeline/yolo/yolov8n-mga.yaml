# YOLOv8n + Motion-Guided Attention (paper Sec. III-D/E), built by pipeline.yolo.model.MotionGuidedDetectionModel.
# Backbone and neck (layers 0-21) are ultralytics' yolov8.yaml at scale n, index for index, so the stock layer
# numbers keep their meaning (P3/P4/P5 neck outputs at 15/18/21). One MGA per level is appended (22-24) and Detect
# reads the MGA outputs: the motion prior modulates exactly what enters the head ("prior to the detection head"),
# while the top-down/bottom-up paths stay as in the baseline. The backbone receives the 3 colour channels only;
# the model feeds channel 4 (the mask, 0..1) to the MGA layers.
# MGA is not an ultralytics module: parse_model passes its args verbatim (no width scaling) and sets c2 = ch[f],
# so the args are the real channel counts at scale n and the hidden width (overridden by build_model's mga_hidden).

nc: 10 # number of classes (VisDrone)
scales: # only n: the MGA channel counts below are those of YOLOv8n
  # [depth, width, max_channels]
  n: [0.33, 0.25, 1024]

# YOLOv8.0n backbone
backbone:
  # [from, repeats, module, args]
  - [-1, 1, Conv, [64, 3, 2]] # 0-P1/2
  - [-1, 1, Conv, [128, 3, 2]] # 1-P2/4
  - [-1, 3, C2f, [128, True]]
  - [-1, 1, Conv, [256, 3, 2]] # 3-P3/8
  - [-1, 6, C2f, [256, True]]
  - [-1, 1, Conv, [512, 3, 2]] # 5-P4/16
  - [-1, 6, C2f, [512, True]]
  - [-1, 1, Conv, [1024, 3, 2]] # 7-P5/32
  - [-1, 3, C2f, [1024, True]]
  - [-1, 1, SPPF, [1024, 5]] # 9

# YOLOv8.0n head + MGA
head:
  - [-1, 1, nn.Upsample, [None, 2, "nearest"]]
  - [[-1, 6], 1, Concat, [1]] # cat backbone P4
  - [-1, 3, C2f, [512]] # 12

  - [-1, 1, nn.Upsample, [None, 2, "nearest"]]
  - [[-1, 4], 1, Concat, [1]] # cat backbone P3
  - [-1, 3, C2f, [256]] # 15 (P3/8-small), 64 channels at scale n

  - [-1, 1, Conv, [256, 3, 2]]
  - [[-1, 12], 1, Concat, [1]] # cat head P4
  - [-1, 3, C2f, [512]] # 18 (P4/16-medium), 128 channels at scale n

  - [-1, 1, Conv, [512, 3, 2]]
  - [[-1, 9], 1, Concat, [1]] # cat head P5
  - [-1, 3, C2f, [1024]] # 21 (P5/32-large), 256 channels at scale n

  - [15, 1, MGA, [64, 16]] # 22 MGA(P3/8): [feature channels, hidden]
  - [18, 1, MGA, [128, 16]] # 23 MGA(P4/16)
  - [21, 1, MGA, [256, 16]] # 24 MGA(P5/32)

  - [[22, 23, 24], 1, Detect, [nc]] # 25 Detect(MGA(P3), MGA(P4), MGA(P5))
