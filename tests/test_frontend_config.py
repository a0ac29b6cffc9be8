"""pipeline/frontend_config.py: config -> front end, masks.kinds a subset of the registry of mask kinds, and the
kinds each front end computes (only what is read)."""
from __future__ import annotations

import pytest
import yaml
from omegaconf import open_dict

from conftest import REPO, composed
from pipeline.config import ConfigError, run_spec, validate_params
from pipeline.frontend_config import frontend_params, kinds_params, make_frontend, online_kinds
from pipeline.motion.kinds import KINDS, PAPER_KINDS, REGISTRY


def test_conf_masks_kinds_are_registered():
    """dvc.yaml's pack foreach runs over masks.kinds: registered kinds, each once. The default lists every kind;
    the paper profile only what its runs read (Algorithm 1's three)."""
    conf = yaml.safe_load((REPO / "conf/masks/default.yaml").read_text())
    assert tuple(conf["kinds"]) == KINDS
    for name, keys in (conf.get("kind_params") or {}).items():
        assert set(keys) == set(REGISTRY[name].defaults), name
    for profile in ("demo", "smoke"):
        assert tuple(composed(f"experiment={profile}").masks.kinds) == KINDS, profile
    paper = composed("experiment=paper")
    read = {str(run_spec(paper, n).variant.mask) for n in paper.ablation.runs}
    assert tuple(paper.masks.kinds) == PAPER_KINDS and set(PAPER_KINDS) == read


def test_kinds_params_from_config():
    cfg = composed()
    kp = kinds_params(cfg)
    assert kp.names == KINDS and kp.warmup == str(cfg.masks.warmup)
    assert frontend_params(cfg, "online").kinds == kp == frontend_params(cfg, "offline").kinds
    for name in KINDS:
        assert set(kp.config(name)) == set(REGISTRY[name].defaults)


def test_any_subset_of_the_registry():
    cfg = composed()
    cfg.masks.kinds = ["dual"]
    assert kinds_params(cfg).names == ("dual",) and not kinds_params(cfg).warms  # no kind here reads the warm-up
    cfg.masks.kinds = ["dual_hull", "short"]
    assert frontend_params(cfg, "offline").kinds.names == ("dual_hull", "short")
    # a front end for one model: its kind only (a model's kind need not be in masks.kinds), or none
    fe = make_frontend(cfg, "online", kinds=["long"])
    assert fe.params.kinds.names == ("long",) and fe.params.kinds.params == kinds_params(cfg).params
    assert make_frontend(cfg, "online", kinds=[]).params.kinds.names == ()


def test_kinds_config_errors():
    for bad, match in (([], "masks.kinds: empty"), (["short", "triple"], "masks.kinds.*not registered"),
                       (["dual", "dual"], "masks.kinds.*each kind once")):
        cfg = composed()
        cfg.masks.kinds = bad
        with pytest.raises(ConfigError, match=match):
            kinds_params(cfg)
    with pytest.raises(ConfigError, match="not registered"):
        kinds_params(composed(), ["triple"])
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


def test_online_kinds_are_what_the_online_variants_read():
    cfg = composed("experiment=smoke")
    want = {str(run_spec(cfg, str(n)).variant.mask) for n in cfg.evaluate.online_variants}
    assert set(online_kinds(cfg)) == want and list(online_kinds(cfg)) == [k for k in cfg.masks.kinds if k in want]
    cfg.evaluate.online_variants = []
    assert online_kinds(cfg) == ()
    cfg = composed("experiment=smoke")
    cfg.evaluate.online_variants = ["dual_mga"]
    cfg.masks.kinds = ["short", "long"]
    with pytest.raises(ConfigError, match="run 'dual_mga' reads 'dual' masks, which are not in masks.kinds"):
        online_kinds(cfg)


def test_a_run_whose_mask_is_not_computed_is_refused():
    """masks.kinds: [dual] with a run of short_mga: one line naming the run's mask."""
    cfg = composed("experiment=smoke")
    cfg.masks.kinds = ["dual"]
    with pytest.raises(ConfigError, match=r"short_mga.*'short'") as exc:
        validate_params(cfg)
    assert "\n" not in str(exc.value)


def test_run_mask_must_be_a_kind():
    cfg = composed()
    cfg.ablation.variants.dual_mga.mask = "triple"
    for r in cfg.ablation.runs.values():
        if r.variant == "dual_mga":
            r.mask = "triple"
    with pytest.raises(ConfigError, match=r"ablation.runs.dual_mga.mask: 'triple' is not one of masks.kinds"):
        validate_params(cfg)
    for r in cfg.ablation.runs.values():
        if r.variant == "dual_mga":
            r.mask = KINDS[-1]
    cfg.ablation.variants.dual_mga.mask = KINDS[-1]
    validate_params(cfg)
