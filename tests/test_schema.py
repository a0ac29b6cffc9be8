"""schema.CHOICES repeats constants the code defines (so that the schema stays import-light): they must agree."""
from __future__ import annotations

from pipeline import schema


def _code_constants() -> dict[str, tuple]:
    from pipeline import masks, stream
    from pipeline.contracts import CLASS_NAMES, WEIGHTS
    from pipeline.motion.dual import KERNEL_SHAPES
    from pipeline.motion.frontend import LONG_MODES, MODES
    from pipeline.motion.gmc import FEATURE_KINDS
    from pipeline.motion.kinds import WARMUP_MODES
    from pipeline.yolo.model import ARCH_YAML, FUSIONS, INITS
    from pipeline.yolo.track import TRACKERS

    assert set(stream.TRACKERS) == set(TRACKERS)  # the stream's light copy of the trackers
    return {
        "masks.mode": MODES, "masks.features": FEATURE_KINDS, "masks.kernel_shape": tuple(KERNEL_SHAPES),
        "masks.warmup": WARMUP_MODES, "masks.backend": masks.BACKENDS, "masks.online.features": FEATURE_KINDS,
        "masks.online.long_mode": LONG_MODES, "ablation.variants.*.arch": tuple(ARCH_YAML),
        "ablation.variants.*.fusion": FUSIONS, "ablation.variants.*.init": INITS,
        "evaluate.online_modes.*": LONG_MODES, "track.trackers.*": tuple(TRACKERS),
        "track.classes.*": tuple(range(len(CLASS_NAMES))), "evaluate.weights": WEIGHTS,
    }


# values the code checks where it uses them, with no tuple of their own
NO_CONSTANT = {"data.source", "ablation.variants.*.channels", "ablation.variants.*.pad"}


def test_choices_agree_with_the_code():
    code = _code_constants()
    assert set(schema.CHOICES) == set(code) | NO_CONSTANT, "a CHOICES key without its code constant in this test"
    for key, values in code.items():
        assert set(schema.CHOICES[key]) == set(values), (key, schema.CHOICES[key], values)


def test_mask_choices_follow_masks_kinds():
    assert "ablation.variants.*.mask" not in schema.CHOICES
    assert schema.CHOICES_FROM["ablation.variants.*.mask"] == "masks.kinds"
