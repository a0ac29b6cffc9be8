# @package _global_
# Smoke profile: tiny synthetic data, 1 epoch at 128, every stage; the whole DAG in a few minutes for CI.
defaults:
  - override /data: synthetic
  - override /synth: smoke
  - override /train: smoke
  - override /ablation: smoke

profile: smoke                 # (str) profile name, written into every info file and table header
export:                        # (dict) export/latency settings shrunk for CI
  latency_frames: 8            # (int) fewer timed frames in CI
  latency_warmup: 2            # (int) fewer warm-up frames in CI
track:                         # (dict) tracking shrunk for CI: one detector, the two code paths (no GMC, our homography)
  variants: [dual_mga]         # (list[str]) the motion variant only
  trackers: [bytetrack, botsort]  # (list[str]) ByteTrack and BoT-SORT with our homography
