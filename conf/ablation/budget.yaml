# The budget runs: the key rows of the demo at about 3x its optimiser steps, one seed each. Does a
# motion cue (Algorithm 1's, or the true moving boxes of the oracle control) help once the detector is trained
# longer? Composed by the `budget` profile (conf/experiment/budget.yaml); run by hand, never by the default repro.
defaults:
  - base
  - _self_

runs:                 # (dict[str, run]) run name -> {variant, seed (training seed), mask (the variant's, for dvc.yaml)}
  rgb:                    {variant: rgb, seed: 0, mask: dual}                     # (run) baseline, seed 0
  dual_mga:               {variant: dual_mga, seed: 0, mask: dual}                # (run) ours, seed 0
  dual_mga_oracle:        {variant: dual_mga_oracle, seed: 0, mask: oracle}         # (run) control (ceiling, not deployable), seed 0
