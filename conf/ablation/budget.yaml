# The budget runs: the key rows of the demo at about 3x its optimiser steps, 3 seeds each, paired to rgb by seed
# (the 1x demo's paired SD is 2-6 mAP50 points: one seed decides nothing). Does a motion cue (Algorithm 1's, or the
# true moving boxes of the oracle control) help once the detector is trained longer, and does the seed noise shrink?
# Composed by the `budget` profile (conf/experiment/budget.yaml); run by hand, never by the default repro.
defaults:
  - base
  - _self_

runs:                 # (dict[str, run]) run name -> {variant, seed (training seed), mask (the variant's, for dvc.yaml)}
  rgb:                    {variant: rgb, seed: 0, mask: dual}                 # (run) baseline, seed 0
  rgb_s1:                 {variant: rgb, seed: 1, mask: dual}                 # (run) seed 1
  rgb_s2:                 {variant: rgb, seed: 2, mask: dual}                 # (run) seed 2
  dual_mga:               {variant: dual_mga, seed: 0, mask: dual}            # (run) ours, seed 0
  dual_mga_s1:            {variant: dual_mga, seed: 1, mask: dual}            # (run) seed 1
  dual_mga_s2:            {variant: dual_mga, seed: 2, mask: dual}            # (run) seed 2
  dual_mga_oracle:        {variant: dual_mga_oracle, seed: 0, mask: oracle}   # (run) control (ceiling, not deployable), seed 0
  dual_mga_oracle_s1:     {variant: dual_mga_oracle, seed: 1, mask: oracle}   # (run) seed 1
  dual_mga_oracle_s2:     {variant: dual_mga_oracle, seed: 2, mask: oracle}   # (run) seed 2
