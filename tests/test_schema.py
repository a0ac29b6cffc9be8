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
    assert schema.CHOICES_FROM["ablation.runs.*.mask"] == "masks.kinds"


def _demo():
    from omegaconf import OmegaConf

    from pipeline.config import compose_params

    return OmegaConf.create(compose_params([]))


def test_masks_kinds_may_be_a_subset_when_the_runs_read_only_those():
    from pipeline.config import validate_params

    cfg = _demo()
    cfg.masks.kinds = ["dual"]
    cfg.ablation.runs = {"rgb": {"variant": "rgb", "seed": 0, "mask": "dual"},
                         "dual_mga": {"variant": "dual_mga", "seed": 0, "mask": "dual"},
                         "dual_mga_oracle": {"variant": "dual_mga_oracle", "seed": 0, "mask": "oracle"}}
    typed = validate_params(cfg)
    assert list(typed.masks.kinds) == ["dual"]


def test_a_run_whose_mask_is_not_computed_is_refused_in_one_line():
    import pytest

    from pipeline.config import ConfigError, validate_params

    cfg = _demo()
    cfg.masks.kinds = ["dual"]
    with pytest.raises(ConfigError, match=r"ablation\.runs\.\w+\.mask: '\w+' is not one of masks\.kinds") as e:
        validate_params(cfg)
    assert "\n" not in str(e.value)
    import re

    run, mask = re.search(r"ablation\.runs\.(\w+)\.mask: '(\w+)'", str(e.value)).groups()
    assert cfg.ablation.runs[run].mask == mask and mask not in ("dual", "oracle")  # the first run it cannot serve
    cfg = _demo()
    cfg.masks.kinds = ["dual", "dual"]
    with pytest.raises(ConfigError, match="each mask kind once"):
        validate_params(cfg)


def test_a_run_names_its_variants_mask_or_is_refused():
    import pytest

    from pipeline.config import ConfigError, validate_params

    cfg = _demo()
    cfg.ablation.runs.rgb.mask = "short"
    with pytest.raises(ConfigError, match=r"ablation.runs.rgb.mask: 'short' is not the mask of its variant 'rgb'"):
        validate_params(cfg)
    del cfg.ablation.runs.rgb["mask"]  # code-built params: filled in from the variant
    assert validate_params(cfg).ablation.runs.rgb.mask == "dual"
