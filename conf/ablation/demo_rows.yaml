# The demo's runs beyond its 12,000-step cap, paired by seed to the demo's own runs (the same profile: data, schedule,
# recipe, so a run here is the run the demo would make). Two kinds, composed by conf/experiment/demo_rows.yaml and
# run by hand (README, "Runs beyond the demo's step cap"):
# - seeds 1-2 of the rows that decided nothing at 3 seeds (no interval to rgb excluded 0 or the paper's +4.1):
#   dual_concat, short_mga, long_mga and the mask-dropout recipe;
# - seeds 5-7 of the primary comparison still undecided at 5 seeds (dual_mga_hull against rgb: its interval held
#   both 0 and +4.1), with rgb's seeds 5-7 as its pairs; the stopping rule ends at 8 seeds.
defaults:
  - demo
  - _self_

runs:                 # (dict[str, run]) the demo's runs (from `demo` above) and these
  dual_concat_s1:          {variant: dual_concat, seed: 1, mask: dual}                # (run) seed 1
  dual_concat_s2:          {variant: dual_concat, seed: 2, mask: dual}                # (run) seed 2
  short_mga_s1:            {variant: short_mga, seed: 1, mask: short}                 # (run) seed 1
  short_mga_s2:            {variant: short_mga, seed: 2, mask: short}                 # (run) seed 2
  long_mga_s1:             {variant: long_mga, seed: 1, mask: long}                   # (run) seed 1
  long_mga_s2:             {variant: long_mga, seed: 2, mask: long}                   # (run) seed 2
  dual_mga_oracle_md30_s1: {variant: dual_mga_oracle_md30, seed: 1, mask: oracle}     # (run) seed 1
  dual_mga_oracle_md30_s2: {variant: dual_mga_oracle_md30, seed: 2, mask: oracle}     # (run) seed 2
  dual_mga_hull_md30_s1:   {variant: dual_mga_hull_md30, seed: 1, mask: dual_hull}    # (run) seed 1
  dual_mga_hull_md30_s2:   {variant: dual_mga_hull_md30, seed: 2, mask: dual_hull}    # (run) seed 2
  rgb_s5:                  {variant: rgb, seed: 5, mask: dual}                        # (run) seed 5 (the pair of dual_mga_hull_s5)
  rgb_s6:                  {variant: rgb, seed: 6, mask: dual}                        # (run) seed 6
  rgb_s7:                  {variant: rgb, seed: 7, mask: dual}                        # (run) seed 7
  dual_mga_hull_s5:        {variant: dual_mga_hull, seed: 5, mask: dual_hull}         # (run) seed 5
  dual_mga_hull_s6:        {variant: dual_mga_hull, seed: 6, mask: dual_hull}         # (run) seed 6
  dual_mga_hull_s7:        {variant: dual_mga_hull, seed: 7, mask: dual_hull}         # (run) seed 7
