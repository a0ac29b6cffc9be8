# Smoke ablation set: the demo set (every Table II/III variant), so CI exercises each code path (1 epoch).
defaults:
  - demo
  - _self_
