"""pipeline/frontend_config.py: config -> front end, and masks.kinds held to the registry of mask kinds."""
from __future__ import annotations

import pytest
import yaml
from omegaconf import open_dict

from conftest import REPO, composed
from pipeline.config import ConfigError, validate_params
from pipeline.frontend_config import frontend_params, kinds_params
from pipeline.motion.kinds import KINDS, REGISTRY


def test_conf_masks_kinds_is_the_registry():
    """dvc.yaml's pack foreach runs over masks.kinds: it must be the registry, in its order."""
    conf = yaml.safe_load((REPO / "conf/masks/default.yaml").read_text())
    assert tuple(conf["kinds"]) == KINDS
    for name, keys in (conf.get("kind_params") or {}).items():
        assert set(keys) == set(REGISTRY[name].defaults), name
    for profile in ("demo", "smoke", "paper"):
        assert tuple(composed(f"experiment={profile}").masks.kinds) == KINDS, profile


def test_kinds_params_from_config():
    cfg = composed()
    kp = kinds_params(cfg)
    assert kp.names == KINDS and kp.warmup == str(cfg.masks.warmup)
    assert frontend_params(cfg, "online").kinds == kp == frontend_params(cfg, "offline").kinds
    for name in KINDS:
        assert set(kp.config(name)) == set(REGISTRY[name].defaults)


def test_kinds_config_errors():
    cfg = composed()
    cfg.masks.kinds = ["short", "dual"]
    with pytest.raises(ConfigError, match="masks.kinds.*registry"):
        kinds_params(cfg)
    cfg = composed()
    cfg.masks.warmup = "sometimes"
    with pytest.raises(ConfigError, match="masks.warmup"):
        validate_params(cfg)
    cfg = composed()
    name = next(k for k in KINDS if REGISTRY[k].defaults)
    with open_dict(cfg):
        cfg.masks.kind_params[name]["nope"] = 1
    with pytest.raises(ConfigError, match="unknown keys"):
        kinds_params(cfg)


def test_variant_mask_must_be_a_kind():
    cfg = composed()
    cfg.ablation.variants.dual_mga.mask = "triple"
    with pytest.raises(ConfigError, match=r"ablation.variants.dual_mga.mask: 'triple' is not one of masks.kinds"):
        validate_params(cfg)
    cfg.ablation.variants.dual_mga.mask = KINDS[-1]
    validate_params(cfg)
