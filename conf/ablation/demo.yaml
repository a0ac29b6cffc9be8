# The demo's runs: a run is a variant trained with one seed; train@<run>, evaluate@<run>. The headline comparison
# (rgb, dual_concat, dual_mga) gets 3 seeds, so that its differences come with an interval (per-epoch val mAP50 swings
# 5-10 points on 90 val frames); the other variants one. A seed-0 run is named like its variant.
defaults:
  - base
  - _self_

runs:                 # (dict[str, run]) run name -> {variant, seed (training seed)}
  rgb:                    {variant: rgb, seed: 0}                     # (run) Table I/II baseline, seed 0
  rgb_s1:                 {variant: rgb, seed: 1}                     # (run) seed 1
  rgb_s2:                 {variant: rgb, seed: 2}                     # (run) seed 2
  dual_concat:            {variant: dual_concat, seed: 0}             # (run) Table II row 4, seed 0
  dual_concat_s1:         {variant: dual_concat, seed: 1}             # (run) seed 1
  dual_concat_s2:         {variant: dual_concat, seed: 2}             # (run) seed 2
  dual_mga:               {variant: dual_mga, seed: 0}                # (run) ours, seed 0
  dual_mga_s1:            {variant: dual_mga, seed: 1}                # (run) seed 1
  dual_mga_s2:            {variant: dual_mga, seed: 2}                # (run) seed 2
  short_mga:              {variant: short_mga, seed: 0}               # (run) Table II row 2
  long_mga:               {variant: long_mga, seed: 0}                # (run) Table II row 3
  dual_mga_uniform_pad:   {variant: dual_mga_uniform_pad, seed: 0}    # (run) Table III
  dual_mga_identity_init: {variant: dual_mga_identity_init, seed: 0}  # (run) identity-like MGA start
