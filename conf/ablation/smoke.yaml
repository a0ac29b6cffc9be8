# Smoke runs: every variant once (seed 0), so CI exercises each code path (1 epoch), and one second seed of the
# baseline so that the summary's paired intervals run too.
defaults:
  - base
  - _self_

runs:                 # (dict[str, run]) run name -> {variant, seed (training seed)}
  rgb:                    {variant: rgb, seed: 0}                     # (run) baseline
  rgb_s1:                 {variant: rgb, seed: 1}                     # (run) baseline, seed 1
  short_mga:              {variant: short_mga, seed: 0}               # (run) Table II row 2
  long_mga:               {variant: long_mga, seed: 0}                # (run) Table II row 3
  dual_concat:            {variant: dual_concat, seed: 0}             # (run) Table II row 4
  dual_mga:               {variant: dual_mga, seed: 0}                # (run) ours
  dual_mga_s1:            {variant: dual_mga, seed: 1}                # (run) ours, seed 1
  dual_mga_uniform_pad:   {variant: dual_mga_uniform_pad, seed: 0}    # (run) Table III
  dual_mga_identity_init: {variant: dual_mga_identity_init, seed: 0}  # (run) identity-like MGA start
  dual_mga_oracle:        {variant: dual_mga_oracle, seed: 0}         # (run) control: the true moving boxes as the mask
  dual_mga_hull:          {variant: dual_mga_hull, seed: 0}           # (run) ours on the fused kind dual_hull
