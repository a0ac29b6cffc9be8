# YOLOv8n + Motion-Guided Attention (paper Sec. III-D/E). The classes are VisDrone's 10 (pipeline/contracts.py).
mga_hidden: 16               # (int) channels of the MGA 3x3 conv; 16 keeps MGA < 0.1 % of YOLOv8n's parameters
