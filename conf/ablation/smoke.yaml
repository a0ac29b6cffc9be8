# Smoke runs: every variant once (seed 0), so CI exercises each code path (1 epoch), and one second seed of the
# baseline so that the summary's paired intervals run too.
defaults:
  - base
  - _self_

runs:                 # (dict[str, run]) run name -> {variant, seed (training seed), mask (the variant's, for dvc.yaml)}
  rgb:                    {variant: rgb, seed: 0, mask: dual}                     # (run) baseline
  rgb_s1:                 {variant: rgb, seed: 1, mask: dual}                     # (run) baseline, seed 1
  short_mga:              {variant: short_mga, seed: 0, mask: short}               # (run) Table II row 2
  long_mga:               {variant: long_mga, seed: 0, mask: long}                # (run) Table II row 3
  dual_concat:            {variant: dual_concat, seed: 0, mask: dual}             # (run) Table II row 4
  dual_mga:               {variant: dual_mga, seed: 0, mask: dual}                # (run) ours
  dual_mga_s1:            {variant: dual_mga, seed: 1, mask: dual}                # (run) ours, seed 1
  dual_mga_uniform_pad:   {variant: dual_mga_uniform_pad, seed: 0, mask: dual}    # (run) Table III
  dual_mga_identity_init: {variant: dual_mga_identity_init, seed: 0, mask: dual}  # (run) identity-like MGA start
  dual_mga_oracle:        {variant: dual_mga_oracle, seed: 0, mask: oracle}         # (run) control: the true moving boxes as the mask
  dual_mga_hull:          {variant: dual_mga_hull, seed: 0, mask: dual_hull}           # (run) ours on the fused kind dual_hull
