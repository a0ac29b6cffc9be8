# Ablation variants of paper Tables II and III (every profile trains them; see demo/smoke/paper for the runs).
# Keys of a variant:
#   arch:     ultralytics model it is built from (yolov8n | yolov8s | yolo11n | rtdetr-l), from scratch
#   mask:     packed dataset it reads (<data.packed_dir>/<mask>): a kind of masks.kinds (short | long | dual | ...)
#             or oracle (the ground-truth moving boxes rasterised, stage oracle_masks: a control, not deployable;
#             online paths refuse it)
#   channels: 3 = colour only (the motion channel of the packed PNG is not read) | 4 = colour + motion
#   fusion:   none | mga (MGA at P3/P4/P5, backbone sees colour only) | concat (mask as 4th input channel)
#   pad:      channel_aware (fill 114 colour, 0 motion) | uniform (114 everywhere, stock ultralytics)
#   init:     (optional) default (PyTorch's) | identity (MGA's last bias set so that A = 0.02 on an all-zero mask)
#   train:    (optional) overrides of train.* for this variant only (a peer's own recipe), or mask_dropout: p, the
#             recipe beyond the paper: the motion channel of a fraction p of the training images set to "no motion"
#             after mosaic and the other augmentations (pipeline/yolo/data.py MaskDropout)
#   export:   (optional) {parity_atol: float}: this variant's ONNX parity bound instead of export.parity_atol
variants:             # (dict[str, variant]) name -> variant
  rgb:                  {arch: yolov8n, mask: dual,  channels: 3, fusion: none,   pad: channel_aware}  # (variant) Table I/II baseline
  short_mga:            {arch: yolov8n, mask: short, channels: 4, fusion: mga,    pad: channel_aware}  # (variant) Table II row 2
  long_mga:             {arch: yolov8n, mask: long,  channels: 4, fusion: mga,    pad: channel_aware}  # (variant) Table II row 3
  dual_concat:          {arch: yolov8n, mask: dual,  channels: 4, fusion: concat, pad: channel_aware}  # (variant) Table II row 4
  dual_mga:             {arch: yolov8n, mask: dual,  channels: 4, fusion: mga,    pad: channel_aware}  # (variant) ours
  dual_mga_uniform_pad: {arch: yolov8n, mask: dual,  channels: 4, fusion: mga,    pad: uniform}        # (variant) Table III
  dual_mga_identity_init: {arch: yolov8n, mask: dual, channels: 4, fusion: mga,   pad: channel_aware, init: identity}  # (variant) ours, A = 0.02 at the start (the paper's "A ~ 0 in static regions")
  dual_mga_oracle:      {arch: yolov8n, mask: oracle, channels: 4, fusion: mga,   pad: channel_aware}  # (variant) control, NOT deployable: MGA fed the true moving boxes (train and val), the ceiling of a motion cue at this budget
  dual_mga_hull:        {arch: yolov8n, mask: dual_hull, channels: 4, fusion: mga,  pad: channel_aware}  # (variant) beyond the paper: ours on the fused kind dual_hull
  dual_mga_oracle_md30: {arch: yolov8n, mask: oracle, channels: 4, fusion: mga, pad: channel_aware, train: {mask_dropout: 0.3}}  # (variant) beyond the paper, control: the oracle with mask dropout p = 0.3 in training (the setting picked on the val images of seed 9, conf/ablation/screen.yaml)
  dual_mga_hull_md30:   {arch: yolov8n, mask: dual_hull, channels: 4, fusion: mga, pad: channel_aware, train: {mask_dropout: 0.3}}  # (variant) beyond the paper: dual_mga_hull with the same mask dropout
