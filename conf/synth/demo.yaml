# Synthetic drone video for the demo profile: the paper's regime, exactly base.yaml (its comments give the reasons
# for every number: sizes, speeds and density from VisDrone, long sequences sampled every k-th frame).
defaults:
  - base
  - _self_
