# The demo's runs: a run is a variant trained with one seed; train@<run>, evaluate@<run>. Every row that the reading
# of the results rests on gets 3 seeds, so that its difference to rgb comes with an interval paired by seed (per-epoch
# val mAP50 swings 5-10 points on 90 val frames): the headline (rgb, dual_concat, dual_mga), the single-interval masks
# (short_mga, long_mga: one seed showed +3.4 / +5.3 against a fused dual_mga below rgb) and the oracle control
# (dual_mga_oracle: MGA fed the true moving boxes, a ceiling, not deployable). The padding ablation gets one seed.
# dual_mga_identity_init left the demo (its question is answered: its attention stays at its start); its variant stays
# in base.yaml and the paper set (ablation=paper) runs it. A seed-0 run is named like its variant.
defaults:
  - base
  - _self_

runs:                 # (dict[str, run]) run name -> {variant, seed (training seed), mask (the variant's, for dvc.yaml)}
  rgb:                    {variant: rgb, seed: 0, mask: dual}                     # (run) Table I/II baseline, seed 0
  rgb_s1:                 {variant: rgb, seed: 1, mask: dual}                     # (run) seed 1
  rgb_s2:                 {variant: rgb, seed: 2, mask: dual}                     # (run) seed 2
  dual_concat:            {variant: dual_concat, seed: 0, mask: dual}             # (run) Table II row 4, seed 0
  dual_concat_s1:         {variant: dual_concat, seed: 1, mask: dual}             # (run) seed 1
  dual_concat_s2:         {variant: dual_concat, seed: 2, mask: dual}             # (run) seed 2
  dual_mga:               {variant: dual_mga, seed: 0, mask: dual}                # (run) ours, seed 0
  dual_mga_s1:            {variant: dual_mga, seed: 1, mask: dual}                # (run) seed 1
  dual_mga_s2:            {variant: dual_mga, seed: 2, mask: dual}                # (run) seed 2
  short_mga:              {variant: short_mga, seed: 0, mask: short}               # (run) Table II row 2, seed 0
  short_mga_s1:           {variant: short_mga, seed: 1, mask: short}               # (run) seed 1
  short_mga_s2:           {variant: short_mga, seed: 2, mask: short}               # (run) seed 2
  long_mga:               {variant: long_mga, seed: 0, mask: long}                # (run) Table II row 3, seed 0
  long_mga_s1:            {variant: long_mga, seed: 1, mask: long}                # (run) seed 1
  long_mga_s2:            {variant: long_mga, seed: 2, mask: long}                # (run) seed 2
  dual_mga_oracle:        {variant: dual_mga_oracle, seed: 0, mask: oracle}         # (run) control (ceiling, not deployable), seed 0
  dual_mga_oracle_s1:     {variant: dual_mga_oracle, seed: 1, mask: oracle}         # (run) seed 1
  dual_mga_oracle_s2:     {variant: dual_mga_oracle, seed: 2, mask: oracle}         # (run) seed 2
  dual_mga_uniform_pad:   {variant: dual_mga_uniform_pad, seed: 0, mask: dual}    # (run) Table III
  # one seed (3 seeds only if the oracle row shows a better cue helps at this budget; in the 2026-12-18 demo run
  # its mAP50 difference to rgb is not shown: reports/tables.md)
  dual_mga_hull:          {variant: dual_mga_hull, seed: 0, mask: dual_hull}           # (run) ours on the fused kind dual_hull
  # the recipe beyond the paper (mask dropout p = 0.3, picked on seed 9: conf/ablation/screen.yaml), 3 seeds each
  # paired to rgb: first on the oracle control, where the mask is clean, then on the deployable fused kind
  dual_mga_oracle_md30:    {variant: dual_mga_oracle_md30, seed: 0, mask: oracle}     # (run) control with the recipe, seed 0
  dual_mga_oracle_md30_s1: {variant: dual_mga_oracle_md30, seed: 1, mask: oracle}     # (run) seed 1
  dual_mga_oracle_md30_s2: {variant: dual_mga_oracle_md30, seed: 2, mask: oracle}     # (run) seed 2
  dual_mga_hull_md30:      {variant: dual_mga_hull_md30, seed: 0, mask: dual_hull}    # (run) deployable with the recipe, seed 0
  dual_mga_hull_md30_s1:   {variant: dual_mga_hull_md30, seed: 1, mask: dual_hull}    # (run) seed 1
  dual_mga_hull_md30_s2:   {variant: dual_mga_hull_md30, seed: 2, mask: dual_hull}    # (run) seed 2
  # seeds 3-4 (hull: 1-4) of the primary comparisons, paired to rgb: dual_mga (the paper's claim) and dual_mga_hull
  # (beyond the paper) against rgb, the oracle as the control; at 3 seeds their class-aware intervals were 10-15
  # points wide (reports/tables.md, "What these seeds can show"), so 3 seeds could not decide +4.1 either way
  rgb_s3:                 {variant: rgb, seed: 3, mask: dual}                     # (run) seed 3
  rgb_s4:                 {variant: rgb, seed: 4, mask: dual}                     # (run) seed 4
  dual_mga_s3:            {variant: dual_mga, seed: 3, mask: dual}                # (run) seed 3
  dual_mga_s4:            {variant: dual_mga, seed: 4, mask: dual}                # (run) seed 4
  dual_mga_oracle_s3:     {variant: dual_mga_oracle, seed: 3, mask: oracle}         # (run) seed 3
  dual_mga_oracle_s4:     {variant: dual_mga_oracle, seed: 4, mask: oracle}         # (run) seed 4
  dual_mga_hull_s1:       {variant: dual_mga_hull, seed: 1, mask: dual_hull}           # (run) seed 1
  dual_mga_hull_s2:       {variant: dual_mga_hull, seed: 2, mask: dual_hull}           # (run) seed 2
  dual_mga_hull_s3:       {variant: dual_mga_hull, seed: 3, mask: dual_hull}           # (run) seed 3
  dual_mga_hull_s4:       {variant: dual_mga_hull, seed: 4, mask: dual_hull}           # (run) seed 4
