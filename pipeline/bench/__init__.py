"""Benchmarks: ``python -m pipeline.bench <what>``, one module per benchmark, results written to ``reports/bench/``.

- ``motion`` (:mod:`pipeline.bench.motion`): the motion front ends' per-frame cost, the masks stage's parallel
  speed-up and memory, and the masks' quality against ground truth.
- ``stream`` (:mod:`pipeline.bench.stream`): the pipelined stream against the sequential one (also the ``stream`` key
  of ``motion.json``).

Shared by the benchmarks, never importing one: :mod:`pipeline.bench.record` (the machine record and the
``<name>.json`` / ``<name>.md`` pair) and :mod:`pipeline.bench.synthetic` (their synthetic scene).

Speed goals live here, not in timed tests; every ratio is measured within one run (the machine is noisy).
"""
