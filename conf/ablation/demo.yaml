# The demo's runs (the default `dvc repro`, at most 12,000 optimiser steps): a run is a variant trained with one seed;
# train@<run>, evaluate@<run>. The primary comparisons, named before their seeds were added, get 5 seeds paired to rgb
# by seed (per-epoch val mAP50 swings 5-10 points on 120 val frames, and the paired SD of a difference is 2-6 points:
# 3 seeds give a 95 % half-width of 5-14 points): dual_mga (the paper's claim) and dual_mga_hull (beyond the paper)
# against rgb, with the oracle control (dual_mga_oracle: MGA fed the true moving boxes, a ceiling, not deployable).
# Every other row gets seed 0 here. Beyond the cap, in `ablation=demo_rows` (conf/experiment/demo_rows.yaml), run by
# hand: seeds 1-2 of the rows that decided nothing at 3 seeds (dual_concat, short_mga, long_mga, the mask-dropout
# recipe) and seeds 5-7 of dual_mga_hull and rgb (undecided at 5 seeds; the stopping rule ends at 8).
# dual_mga_identity_init left the demo (its question is answered: its attention stays at its start); its variant stays
# in base.yaml and the paper set (ablation=paper) runs it. A seed-0 run is named like its variant.
defaults:
  - base
  - _self_

runs:                 # (dict[str, run]) run name -> {variant, seed (training seed), mask (the variant's, for dvc.yaml)}
  rgb:                    {variant: rgb, seed: 0, mask: dual}                     # (run) Table I/II baseline, seed 0
  rgb_s1:                 {variant: rgb, seed: 1, mask: dual}                     # (run) seed 1
  rgb_s2:                 {variant: rgb, seed: 2, mask: dual}                     # (run) seed 2
  rgb_s3:                 {variant: rgb, seed: 3, mask: dual}                     # (run) seed 3
  rgb_s4:                 {variant: rgb, seed: 4, mask: dual}                     # (run) seed 4
  dual_mga:               {variant: dual_mga, seed: 0, mask: dual}                # (run) ours (the paper's), seed 0
  dual_mga_s1:            {variant: dual_mga, seed: 1, mask: dual}                # (run) seed 1
  dual_mga_s2:            {variant: dual_mga, seed: 2, mask: dual}                # (run) seed 2
  dual_mga_s3:            {variant: dual_mga, seed: 3, mask: dual}                # (run) seed 3
  dual_mga_s4:            {variant: dual_mga, seed: 4, mask: dual}                # (run) seed 4
  dual_mga_hull:          {variant: dual_mga_hull, seed: 0, mask: dual_hull}      # (run) ours on the fused kind dual_hull, seed 0
  dual_mga_hull_s1:       {variant: dual_mga_hull, seed: 1, mask: dual_hull}      # (run) seed 1
  dual_mga_hull_s2:       {variant: dual_mga_hull, seed: 2, mask: dual_hull}      # (run) seed 2
  dual_mga_hull_s3:       {variant: dual_mga_hull, seed: 3, mask: dual_hull}      # (run) seed 3
  dual_mga_hull_s4:       {variant: dual_mga_hull, seed: 4, mask: dual_hull}      # (run) seed 4
  dual_mga_oracle:        {variant: dual_mga_oracle, seed: 0, mask: oracle}       # (run) control (ceiling, not deployable), seed 0
  dual_mga_oracle_s1:     {variant: dual_mga_oracle, seed: 1, mask: oracle}       # (run) seed 1
  dual_mga_oracle_s2:     {variant: dual_mga_oracle, seed: 2, mask: oracle}       # (run) seed 2
  dual_mga_oracle_s3:     {variant: dual_mga_oracle, seed: 3, mask: oracle}       # (run) seed 3
  dual_mga_oracle_s4:     {variant: dual_mga_oracle, seed: 4, mask: oracle}       # (run) seed 4
  dual_concat:            {variant: dual_concat, seed: 0, mask: dual}             # (run) Table II row 4, seed 0
  short_mga:              {variant: short_mga, seed: 0, mask: short}              # (run) Table II row 2, seed 0
  long_mga:               {variant: long_mga, seed: 0, mask: long}                # (run) Table II row 3, seed 0
  dual_mga_uniform_pad:   {variant: dual_mga_uniform_pad, seed: 0, mask: dual}    # (run) Table III
  # the recipe beyond the paper (mask dropout p = 0.3, picked on seed 9: conf/ablation/screen.yaml): on the oracle
  # control, where the mask is clean, and on the deployable fused kind (the online tables read its seed 0)
  dual_mga_oracle_md30:   {variant: dual_mga_oracle_md30, seed: 0, mask: oracle}  # (run) control with the recipe, seed 0
  dual_mga_hull_md30:     {variant: dual_mga_hull_md30, seed: 0, mask: dual_hull} # (run) deployable with the recipe, seed 0
