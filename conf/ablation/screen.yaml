# The recipe screen: mask dropout (pipeline/yolo/data.py MaskDropout, a variant's train.mask_dropout) on the oracle
# control, one seed that no reported row uses (9), so that the setting picked here is trained afresh for the reported
# seeds. Every setting's numbers are committed, the losing ones too. The pick is made on the val images (the demo has
# no separate test split): say so wherever the picked setting is reported.
defaults:
  - base
  - _self_

variants:             # (dict[str, variant]) the screened settings (the oracle's variant with one train.mask_dropout each)
  dual_mga_oracle_md15: {arch: yolov8n, mask: oracle, channels: 4, fusion: mga, pad: channel_aware, train: {mask_dropout: 0.15}}  # (variant) p = 0.15
  dual_mga_oracle_md60: {arch: yolov8n, mask: oracle, channels: 4, fusion: mga, pad: channel_aware, train: {mask_dropout: 0.6}}  # (variant) p = 0.6

runs:                 # (dict[str, run]) run name -> {variant, seed (training seed), mask (the variant's, for dvc.yaml)}
  rgb_s9:                  {variant: rgb, seed: 9, mask: dual}                      # (run) the baseline at the screen's seed
  dual_mga_oracle_s9:      {variant: dual_mga_oracle, seed: 9, mask: oracle}        # (run) p = 0 (the committed oracle)
  dual_mga_oracle_md15_s9: {variant: dual_mga_oracle_md15, seed: 9, mask: oracle}   # (run) p = 0.15
  dual_mga_oracle_md30_s9: {variant: dual_mga_oracle_md30, seed: 9, mask: oracle}   # (run) p = 0.3
  dual_mga_oracle_md60_s9: {variant: dual_mga_oracle_md60, seed: 9, mask: oracle}   # (run) p = 0.6
