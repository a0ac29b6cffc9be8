# Root Hydra config. `python -m pipeline.compose [overrides]` (or `dvc exp run -S ...`) composes it into
# params.yaml, which is the only file the stages read. The experiment profile is applied last and may switch
# any group (see conf/experiment/).
defaults:
  - data: synthetic
  - synth: demo
  - masks: default
  - model: yolov8n_mga
  - train: demo
  - ablation: demo
  - evaluate: default
  - export: default
  - experiment: demo
  - _self_

seed: 0            # the one seed of the project: synthetic data, RANSAC, training
