"""params.yaml is the composition of conf/, and the loader refuses misspelt keys."""
from __future__ import annotations

import re
import subprocess
import sys

import pytest
from omegaconf import OmegaConf

from pipeline.compose import compose_params, main as compose_main
from pipeline.config import ConfigError, load_params, variant

from conftest import REPO, composed


def test_committed_params_equal_fresh_composition():
    assert (REPO / "params.yaml").read_text() == compose_params([]), (
        "params.yaml is out of sync with conf/: run `python -m pipeline.compose`"
    )


def test_compose_check_flag(tmp_path):
    out = tmp_path / "p.yaml"
    assert compose_main(["--out", str(out), "experiment=smoke"]) == 0
    assert compose_main(["--out", str(out), "--check", "experiment=smoke"]) == 0
    assert compose_main(["--out", str(out), "--check"]) == 1  # demo differs from smoke


@pytest.mark.parametrize("profile", ["demo", "smoke", "paper"])
def test_profiles_compose(profile):
    cfg = composed(f"experiment={profile}")
    assert cfg.profile == profile
    assert set(cfg.ablation.variants) >= {"rgb", "short_mga", "long_mga", "dual_concat", "dual_mga",
                                         "dual_mga_uniform_pad"}
    assert cfg.masks.tau_l > cfg.masks.tau_s  # Algorithm 1 requires tau_l > tau_s
    assert cfg.masks.intervals.short == 1 and cfg.masks.intervals.long == 5


def test_paper_profile_is_the_papers_schedule():
    cfg = composed("experiment=paper")
    assert (cfg.train.epochs, cfg.train.batch, cfg.train.imgsz) == (300, 8, 640)
    assert cfg.data.source == "visdrone"
    assert {"yolov8s", "yolo11n", "rtdetr_l"} <= set(cfg.ablation.variants)
    # the paper's online front end (Sec. III-E), whatever the demo's default long mode is; every mode is measured
    assert cfg.masks.online.long_mode == "cascade" and cfg.masks.online.features == "orb"
    assert list(cfg.evaluate.online_modes) == ["cascade", "direct", "refine"]


def test_every_conf_key_has_a_comment_that_starts_with_its_type():
    """Every key line in conf/ carries a one-line comment (nanoGPT style) starting with its type, as in
    ultralytics' default.yaml: ``epochs: 20  # (int) epochs per variant``."""
    bad = []
    for path in sorted((REPO / "conf").rglob("*.yaml")):
        for n, line in enumerate(path.read_text().splitlines(), 1):
            s = line.strip()
            if not s or s.startswith("#") or s.startswith("- ") or s == "defaults:":
                continue
            if ":" in s and not re.search(r"#\s*\([a-z_\[\], |]+\) \S", s):
                bad.append(f"{path.relative_to(REPO)}:{n}: {s}")
    assert not bad, "keys without a '# (type) comment':\n" + "\n".join(bad)


@pytest.mark.parametrize("profile", ["demo", "smoke", "paper"])
def test_schema_matches_conf_key_for_key(profile):
    """pipeline/schema.py and conf/ agree: every composed key has a schema type and no schema key is missing."""
    from pipeline.config import validate_params

    from pipeline.schema import OPTIONAL

    cfg = composed(f"experiment={profile}")
    typed = validate_params(cfg)
    assert OmegaConf.to_container(typed) == OmegaConf.to_container(validate_params(typed))
    optional = [re.compile(re.escape(p).replace(r"\*", r"[^.]+") + r"(\..*)?$") for p in OPTIONAL]
    extra = {k for k in _keys(OmegaConf.to_container(typed)) if not any(o.match(k) for o in optional)}
    assert extra - set(_keys(OmegaConf.to_container(cfg))) == set()
    assert set(_keys(OmegaConf.to_container(cfg))) - set(_keys(OmegaConf.to_container(typed))) == set()


def _keys(d: dict, prefix: str = "") -> list[str]:
    out = []
    for k, v in d.items():
        out += _keys(v, f"{prefix}{k}.") if isinstance(v, dict) else [f"{prefix}{k}"]
    return out


def test_wrong_type_and_group_switch_are_one_clear_line(tmp_path, caplog):
    from pipeline.masks import main as masks_main
    from pipeline.train import main as train_main

    p = tmp_path / "params.yaml"
    p.write_text(compose_params(["experiment=smoke"]))
    with pytest.raises(ConfigError, match=r"train\.epochs: Value 'abc'"):
        load_params(p, ["train.epochs=abc"])
    with pytest.raises(ConfigError, match=r"masks\.features: 'surf' is not one of"):
        load_params(p, ["masks.features=surf"])
    with pytest.raises(ConfigError, match=r"ablation\.variants\.rgb\.fusion"):
        load_params(p, ["ablation.variants.rgb.fusion=sum"])
    with pytest.raises(ConfigError, match=r"pipeline.compose ablation=paper"):
        load_params(p, ["ablation=paper"])
    with pytest.raises(ConfigError, match=r"dvc exp run -S"):
        load_params(p, ["+train.foo=1"])
    assert load_params(p, ["train.epochs=3"]).train.epochs == 3
    assert train_main(["--params", str(p), "--variant", "rgb", "train.epochs=abc"]) == 2
    errors = [r for r in caplog.records if r.levelname == "ERROR"]
    assert len(errors) == 1 and "train.epochs" in errors[0].getMessage() and "\n" not in errors[0].getMessage()
    assert masks_main(["--params", str(p), "experiment=paper"]) == 2


@pytest.mark.parametrize("override,where", [
    ("train.epochs=abc", r"override 'train\.epochs=abc': train\.epochs: Value 'abc'"),
    ("masks.mode=fast", r"override 'masks\.mode=fast': masks\.mode: 'fast' is not one of"),
    ("ablation.variants.rgb={arch: yolov8n, mask: dual, channels: 3, fusion: none, pad: diagonal}",
     r"override 'ablation\.variants\.rgb=\{.*\}': ablation\.variants\.rgb\.pad: 'diagonal'"),  # a parent key
    (None, r"PARAMS: masks\.mode: 'fast'"),  # a bad value in the file names the file, not an override
])
def test_cli_values_are_reported_as_cli_values(tmp_path, override, where):
    """A bad value given on the command line names the override; one in the file names the file."""
    p = tmp_path / "params.yaml"
    text = compose_params(["experiment=smoke"])
    p.write_text(text if override else text.replace("mode: offline", "mode: fast", 1))
    with pytest.raises(ConfigError, match="^" + where.replace("PARAMS", re.escape(str(p)))):
        load_params(p, [override or "train.epochs=3"])


def test_load_params_struct_mode(tmp_path):
    p = tmp_path / "params.yaml"
    p.write_text(compose_params(["experiment=smoke"]))
    cfg = load_params(p, ["synth.seed=3", "masks.n_jobs=1"])
    assert cfg.synth.seed == 3 and cfg.masks.n_jobs == 1
    with pytest.raises(ConfigError, match="synth.sed"):
        load_params(p, ["synth.sed=3"])
    with pytest.raises(ConfigError, match="key=value"):
        load_params(p, ["synth.seed"])
    with pytest.raises(Exception, match="tau_x"):
        _ = cfg.masks.tau_x  # struct mode: reading a misspelt key is an error naming it
    with pytest.raises(ConfigError, match="no params file"):
        load_params(tmp_path / "absent.yaml")


def test_runs_name_existing_variants():
    from pipeline.config import run_spec, runs_of, validate_params

    cfg = composed()
    # the primary comparisons have seeds 0-4, paired to rgb's; the rows that decided nothing keep seed 0 here (their
    # seeds 1-2 are in ablation=demo_rows, with dual_mga_hull's and rgb's seeds 5-7)
    assert {r.seed for r in runs_of(cfg, "dual_mga")} == {0, 1, 2, 3, 4}
    assert {r.seed for r in runs_of(cfg, "dual_mga_hull")} == {r.seed for r in runs_of(cfg, "rgb")}
    assert {r.seed for r in runs_of(cfg, "dual_concat")} == {0}
    rows = composed("experiment=demo_rows")  # beyond the demo's step cap: the rows' seeds 1-2, hull and rgb 5-7
    assert {r.seed for r in runs_of(rows, "dual_concat")} == {0, 1, 2}
    assert {r.seed for r in runs_of(rows, "dual_mga_hull")} == {r.seed for r in runs_of(rows, "rgb")} == set(range(8))
    spec = run_spec(cfg, "dual_mga_s1")
    assert spec.variant_name == "dual_mga" and spec.seed == 1 and spec.variant.fusion == "mga"
    with pytest.raises(ConfigError, match="unknown run"):
        run_spec(cfg, "dual_mga_s9")
    cfg.ablation.runs.rgb_s1.variant = "nope"
    with pytest.raises(ConfigError, match=r"ablation\.runs\.rgb_s1\.variant"):
        validate_params(cfg)


def test_unknown_variant_names_the_configured_ones():
    cfg = composed("experiment=smoke")
    assert variant(cfg, "dual_mga").fusion == "mga"
    with pytest.raises(ConfigError, match="dual_mga"):
        variant(cfg, "dual_mgaa")


def test_compose_cli_help():
    out = subprocess.run([sys.executable, "-m", "pipeline.compose", "--help"], capture_output=True, text=True,
                         cwd=REPO, check=True).stdout
    assert "experiment=smoke" in out


def test_dvc_hydra_composition_enabled():
    text = (REPO / ".dvc" / "config").read_text()
    assert "[hydra]" in text and "enabled = true" in text
