"""The layering rules of the package, checked on its source (AST, lazy imports included):

- no stage module imports another stage module (stages talk only through files: pipeline/contracts.py);
- pipeline/motion/ is pure: it imports no other part of the project but itself;
- only pipeline/yolo/ imports torch or ultralytics (other modules stay light to import and test);
- every dvc.yaml stage lists as deps exactly its own module plus the project modules it really imports
  (transitively), so that editing a shared helper reruns exactly the stages that use it.
"""
from __future__ import annotations

import ast
from pathlib import Path

import yaml

from conftest import REPO

PKG = REPO / "pipeline"


def index() -> dict[str, list[str]]:
    """pipeline/__init__.py's index: heading (Stages, Tools, Libraries) -> the module names listed under it."""
    import re

    import pipeline

    out: dict[str, list[str]] = {}
    heading = None
    for line in (pipeline.__doc__ or "").splitlines():
        if line in ("Stages:", "Tools:", "Libraries:"):
            heading = line[:-1]
            out[heading] = []
        elif heading and (m := re.match(r"- ``(\w+)``: ", line)):
            out[heading].append(m.group(1))
    return out


# entry points (stages and tools): none may import another
STAGES = set(index().get("Stages", [])) | set(index().get("Tools", []))
HEAVY = ("torch", "ultralytics", "torchvision")


def module_file(name: str) -> Path | None:
    """The source file of project module ``name`` (``pipeline.x.y``), or None when it is not one."""
    parts = name.split(".")
    if parts[0] != "pipeline":
        return None
    base = REPO.joinpath(*parts)
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    return None


def imports_of(path: Path) -> set[str]:
    """Every module name imported anywhere in ``path`` (top level and inside functions)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            for a in node.names:  # `from pipeline import contracts` imports the module pipeline.contracts
                if module_file(f"{node.module}.{a.name}") is not None:
                    out.add(f"{node.module}.{a.name}")
    return out


def closure(path: Path) -> set[Path]:
    """The project source files ``path`` imports, transitively (itself included)."""
    seen, todo = set(), [path]
    while todo:
        p = todo.pop()
        if p in seen:
            continue
        seen.add(p)
        for name in imports_of(p):
            f = module_file(name)
            if f is not None and f != PKG / "__init__.py":
                todo.append(f)
    return seen


def dep_entry(f: Path) -> str:
    """How dvc.yaml names a source file: a sub-package as its folder, a top-level module as its file."""
    rel = f.relative_to(REPO)
    return rel.parent.as_posix() if rel.parts[1] in ("yolo", "motion", "bench") else rel.as_posix()


def test_index_lists_every_module_once_and_the_stages_are_dvcs():
    """pipeline/__init__.py's index is complete (every module and sub-package, under one heading) and its stages are
    exactly the modules dvc.yaml runs."""
    ix = index()
    listed = [n for names in ix.values() for n in names]
    assert set(ix) == {"Stages", "Tools", "Libraries"} and len(listed) == len(set(listed)), ix
    present = {p.stem for p in PKG.glob("*.py") if p.name != "__init__.py"} | \
        {p.parent.name for p in PKG.glob("*/__init__.py")}
    assert set(listed) == present, (sorted(present - set(listed)), sorted(set(listed) - present))
    stages = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    run = {st.get("do", st)["cmd"].split("python -m pipeline.", 1)[1].split()[0] for st in stages.values()}
    assert set(ix["Stages"]) == run


def test_no_stage_module_imports_another():
    bad = []
    for f in sorted(PKG.rglob("*.py")):
        for name in imports_of(f):
            parts = name.split(".")
            if parts[0] == "pipeline" and len(parts) > 1 and parts[1] in STAGES and module_file(name):
                own = f.relative_to(PKG).parts[0].removesuffix(".py")
                if own != parts[1]:
                    bad.append(f"{f.relative_to(REPO)} imports {name}")
    assert not bad, bad


def test_motion_core_is_pure():
    for f in sorted((PKG / "motion").glob("*.py")):
        for name in imports_of(f):
            assert not name.startswith("pipeline.") or name.startswith("pipeline.motion"), (f.name, name)
            assert name.split(".")[0] not in HEAVY + ("omegaconf", "hydra"), (f.name, name)


def test_only_yolo_imports_torch_or_ultralytics():
    bad = [f"{f.relative_to(REPO)}: {n}" for f in sorted(PKG.rglob("*.py")) if f.parent.name != "yolo"
           for n in imports_of(f) if n.split(".")[0] in HEAVY]
    # the probes ask torch for CUDA devices and threads (lazily, inside functions): the one exception
    assert [b for b in bad if not b.startswith("pipeline/env.py")] == []


def test_dvc_deps_are_the_modules_each_stage_imports():
    stages = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    assert stages, "no stages"
    problems = []
    for name, st in stages.items():
        body = st.get("do", st)
        cmd = body["cmd"]
        mod = cmd.split("python -m ", 1)[1].split()[0]
        want = {dep_entry(f) for f in closure(module_file(mod))}
        have = {d for d in body.get("deps", []) if isinstance(d, str) and d.startswith("pipeline")}
        if want != have:
            problems.append(f"{name}: missing {sorted(want - have)}, not imported {sorted(have - want)}")
    assert not problems, "\n".join(problems)


def test_train_stage_lists_every_train_key_but_where_it_runs():
    """train@<run> lists train.* key by key (so that a queued job's `train.device` leaves the stage's run-cache key
    alone): every key of the schema but device and cpu_threads, and a new key cannot be forgotten."""
    from dataclasses import fields

    from pipeline.schema import TrainConf

    params = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]["train"]["do"]["params"]
    listed = {p.split(".", 1)[1] for p in params if isinstance(p, str) and p.startswith("train.")}
    assert "train" not in params
    assert listed == {f.name for f in fields(TrainConf)} - {"device", "cpu_threads"}
