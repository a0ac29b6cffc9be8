"""Adding a mask kind is one function, one registry entry and its config: a toy kind, added in a throw-away copy of
the repository by editing only pipeline/motion/kinds.py and conf/masks, flows through the smoke DAG (masks, pack,
and the online front end's val sets once a run scored online reads it) with no other file touched; and
``masks.kinds: [dual]`` runs the DAG for the paper's variants that read dual."""
from __future__ import annotations

import subprocess
import sys

import pytest

from repo_helpers import copy_repo, sh

TOY = '''

def _toy(x: KindInputs, c: Mapping[str, Any]) -> np.ndarray:
    """A toy kind: D_s OR D_l, dilated."""
    k = int(c["grow"])
    return cv2.dilate(cv2.bitwise_or(x.d_s, x.d_l), np.ones((k, k), np.uint8))


register(MaskKind("toy", _toy, "toy: D_s OR D_l, dilated", defaults={"grow": 3}))

'''
ANCHOR = "\n\nKINDS: tuple[str, ...] = tuple(REGISTRY)"


@pytest.mark.timeout(900)
def test_a_toy_kind_through_the_smoke_dag(tmp_path):
    repo = copy_repo(tmp_path / "repo")
    reg = repo / "pipeline/motion/kinds.py"
    src = reg.read_text()
    assert ANCHOR in src
    reg.write_text(src.replace(ANCHOR, TOY + ANCHOR, 1))
    conf = repo / "conf/masks/default.yaml"
    text = conf.read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("kinds: ["))
    new = line.replace("]", ", toy]", 1)
    text = text.replace(line, new, 1).replace("kind_params:", "kind_params:\n  toy:                         # (dict) the toy kind\n"
                                              "    grow: 3                    # (int) dilation kernel", 1)
    conf.write_text(text)
    changed = sh(["git", "status", "--porcelain"], repo).split("\n")
    assert sorted(ln[3:] for ln in changed if ln.strip()) == ["conf/masks/default.yaml", "pipeline/motion/kinds.py"]
    # a run of a variant on the toy kind, scored online: the online front end's val sets then hold the toy kind too
    sh([sys.executable, "-m", "pipeline.compose", "experiment=smoke",
        "+ablation.variants.toy_mga={arch: yolov8n, mask: toy, channels: 4, fusion: mga, pad: channel_aware}",
        "+ablation.runs.toy_mga={variant: toy_mga, seed: 0, mask: toy}", "evaluate.online_variants=[dual_mga,toy_mga]"], repo)
    stages = sh(["dvc", "stage", "list"], repo)
    assert "pack@toy" in stages and "train@toy_mga" in stages
    sh(["dvc", "repro", "pack@toy", "online_masks@cascade"], repo, timeout=800)
    for split in ("train", "val"):
        assert any((repo / "data/masks/toy" / split).rglob("*.png")), split
        n_masks = len(list((repo / "data/masks/toy" / split).rglob("*.png")))
        assert n_masks == len(list((repo / "data/masks/dual" / split).rglob("*.png"))) > 0
        assert len(list((repo / "data/packed/toy/images" / split).glob("*.png"))) == n_masks
    assert (repo / "data/packed/toy/dataset.yaml").is_file()
    assert any((repo / "data/packed_online/cascade/toy/images/val").glob("*.png"))
    # only the kinds the online variants read: dual and toy, no other
    assert sorted(p.name for p in (repo / "data/packed_online/cascade").iterdir()) == ["dual", "toy"]
    # a run depends on its own packed set only: the new kind is not upstream of train@dual_mga
    dag = subprocess.run(["dvc", "dag", "train@dual_mga"], cwd=repo, capture_output=True, text=True, timeout=120)
    assert "pack@dual" in dag.stdout and "pack@toy" not in dag.stdout


PAPER_DUAL_RUNS = ("rgb", "dual_concat", "dual_mga", "dual_mga_uniform_pad")  # Tables II/III rows that read dual


@pytest.mark.slow
@pytest.mark.timeout(2400)  # a whole DAG in a copy (4 runs): minutes on 2 cores, more on a busy machine
def test_one_kind_runs_the_dag_for_the_paper_variants_that_read_it(tmp_path):
    """masks.kinds: [dual] with the paper's variants that read dual: the whole smoke DAG runs, and no stage computes
    another kind (one mask folder, one packed set, the online sets of dual only)."""
    import json

    import yaml

    from conftest import composed

    repo = copy_repo(tmp_path / "repo")
    base = composed("experiment=smoke")
    drop_runs = [f"~ablation.runs.{r}" for r in base.ablation.runs if r not in PAPER_DUAL_RUNS]  # one seed each
    # the variants of another kind are not run; removed too, so that no list names them
    drop_variants = [f"~ablation.variants.{v}" for v, spec in base.ablation.variants.items()
                     if str(spec.mask) != "dual"]
    sh([sys.executable, "-m", "pipeline.compose", "experiment=smoke", "masks.kinds=[dual]", *drop_runs,
        *drop_variants], repo)
    params = yaml.safe_load((repo / "params.yaml").read_text())
    assert params["masks"]["kinds"] == ["dual"]
    assert sorted(params["ablation"]["runs"]) == sorted(PAPER_DUAL_RUNS)
    stages = sh(["dvc", "stage", "list"], repo)
    assert "pack@dual" in stages and not any(f"pack@{k} " in stages for k in ("short", "long", "dual_hull"))
    proc = subprocess.run(["dvc", "repro"], cwd=repo, capture_output=True, text=True, timeout=2200)
    assert proc.returncode == 0, f"dvc repro failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-6000:]}"
    assert sorted(p.name for p in (repo / "data/masks").iterdir() if p.is_dir()) == ["dual", "stats"]
    packed = (repo / "data/packed").iterdir()
    assert sorted(p.name for p in packed if p.is_dir() and not p.name.startswith(".")) == ["dual", "oracle"]
    for mode in params["evaluate"]["online_modes"]:
        assert [p.name for p in (repo / "data/packed_online" / mode).iterdir()] == ["dual"], mode
    for run in PAPER_DUAL_RUNS:
        metrics = json.loads((repo / "reports/metrics" / f"{run}.json").read_text())
        assert "map50" in metrics, run
    quality = json.loads((repo / "reports/metrics/mask_quality.json").read_text())["kinds"]
    assert set(quality) == {"dual", "oracle", *(f"online_{m}_dual" for m in params["evaluate"]["online_modes"])}
    assert "## Table II" in (repo / "reports/tables.md").read_text()
