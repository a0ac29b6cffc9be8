"""Adding a mask kind is one function, one registry entry and its config: a toy kind, added in a throw-away copy of
the repository by editing only pipeline/motion/kinds.py and conf/masks, flows through the smoke DAG (masks, pack,
the online front end's val sets) with no other file touched."""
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
    sh([sys.executable, "-m", "pipeline.compose", "experiment=smoke"], repo)
    stages = sh(["dvc", "stage", "list"], repo)
    assert "pack@toy" in stages
    sh(["dvc", "repro", "pack@toy", "online_masks@cascade"], repo, timeout=800)
    for split in ("train", "val"):
        assert any((repo / "data/masks/toy" / split).rglob("*.png")), split
        n_masks = len(list((repo / "data/masks/toy" / split).rglob("*.png")))
        assert n_masks == len(list((repo / "data/masks/dual" / split).rglob("*.png"))) > 0
        assert len(list((repo / "data/packed/toy/images" / split).glob("*.png"))) == n_masks
    assert (repo / "data/packed/toy/dataset.yaml").is_file()
    assert any((repo / "data/packed_online/cascade/toy/images/val").glob("*.png"))
    # a run depends on its own packed set only: the new kind is not upstream of train@dual_mga
    dag = subprocess.run(["dvc", "dag", "train@dual_mga"], cwd=repo, capture_output=True, text=True, timeout=120)
    assert "pack@dual" in dag.stdout and "pack@toy" not in dag.stdout
