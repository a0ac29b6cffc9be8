"""Benchmarks: ``python -m pipeline.bench <what>``, one module per benchmark, results written to ``reports/bench/``.

- ``motion`` (:mod:`pipeline.bench.motion`): the motion front ends' per-frame cost, the masks stage's parallel
  speed-up and memory, and the masks' quality against ground truth.

Speed goals live here, not in timed tests; every ratio is measured within one run (the machine is noisy).
"""
