# Root Hydra config. `python -m pipeline.compose [overrides]` (or `dvc exp run -S ...`) composes it into
# params.yaml, which is the only file the stages read. The experiment profile is applied last and may switch
# any group (see conf/experiment/). Every key's comment starts with its type, as in ultralytics' default.yaml;
# pipeline/schema.py holds the same types and params.yaml is checked against it when a stage loads it.
defaults:
  - data: synthetic
  - synth: demo
  - masks: default
  - model: yolov8n_mga
  - train: demo
  - ablation: demo
  - evaluate: default
  - export: default
  - track: default
  - experiment: demo
  - _self_

seed: 0            # (int) the one seed of the project: synthetic data, RANSAC, training (runs add their own offset)
