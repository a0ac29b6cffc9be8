# YOLOv8n + Motion-Guided Attention (paper Sec. III-D/E).
base: yolov8n                  # ultralytics model the variants build on (from scratch, no weights)
mga_hidden: 16                 # channels of the MGA 3x3 conv; 16 keeps MGA < 0.1 % of YOLOv8n's parameters
nc: 10                         # classes (VisDrone: pedestrian .. motor)
