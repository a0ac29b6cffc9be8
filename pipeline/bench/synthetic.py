"""The benchmarks' own synthetic scene: denser than the demo's (more movers, look-alike clutter), at any size.

One home for the parameters that the motion, stream and GPU benchmarks generate their frames with, so that each of
them can import it without importing another benchmark.
"""
from __future__ import annotations

from typing import Any

SYNTH_DEFAULTS: dict[str, Any] = {"targets": [8, 12], "clutter": [8, 12], "target_size": [8, 40], "speed": [0.3, 8.0],
                                  "jpeg_quality": 90, "noise_sigma": 2.0, "flicker": 0.04, "jitter_px": 2.0}
"""The ``synth`` parameters without width, height and frames (:class:`pipeline.scene.SynthParams`)."""


def bench_sequence(width: int, height: int, frames: int, seed: int, stream: str, index: int = 0) -> Any:
    """The :class:`pipeline.scene.SyntheticSequence` of :data:`SYNTH_DEFAULTS` at ``width`` x ``height``, seeded by
    ``sequence_seed(seed, stream, index)`` (each benchmark names its own stream: the same frames every run)."""
    from pipeline.scene import sequence_seed, synthesize_sequence  # local: importing the constants stays cheap

    return synthesize_sequence({**SYNTH_DEFAULTS, "width": width, "height": height, "frames": frames},
                               sequence_seed(seed, stream, index))
