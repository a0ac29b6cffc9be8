"""The layering rules of the package, checked on its source (AST, lazy imports included):

- no stage module imports another stage module (stages talk only through files: pipeline/contracts.py);
- pipeline/motion/ is pure: it imports no other part of the project but itself;
- only pipeline/yolo/ imports torch or ultralytics (other modules stay light to import and test);
- every dvc.yaml stage lists as deps exactly its own module plus the project files it really imports
  (transitively, file by file), so that editing a shared helper reruns exactly the stages that use it;
- every dvc.yaml stage lists as params exactly the params.yaml keys it can read (static analysis of the
  ``cfg.a.b`` reads in the functions it can reach), so that a key only another stage reads does not rerun it.
"""
from __future__ import annotations

import ast
import functools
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


@functools.lru_cache(maxsize=None)
def _parse(path: Path) -> ast.Module:
    """The syntax tree of a source file (parsed once per test session)."""
    return ast.parse(path.read_text())


@functools.lru_cache(maxsize=None)
def imports_of(path: Path) -> set[str]:
    """Every module name imported anywhere in ``path`` (top level and inside functions)."""
    out: set[str] = set()
    for node in ast.walk(_parse(path)):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            for a in node.names:  # `from pipeline import contracts` imports the module pipeline.contracts
                if module_file(f"{node.module}.{a.name}") is not None:
                    out.add(f"{node.module}.{a.name}")
    return out


def closure(path: Path) -> set[Path]:
    """The project source files ``path`` imports, transitively (itself included), and the data files of the
    sub-packages among them (``pipeline/yolo/yolov8n-mga.yaml``). Importing ``pipeline.yolo.x``
    runs ``pipeline/yolo/__init__.py`` first, so a sub-package's ``__init__.py`` comes with each of its modules
    (``pipeline/__init__.py`` holds only the package's index docstring and imports nothing)."""
    seen, todo = set(), [path]
    while todo:
        p = todo.pop()
        if p in seen:
            continue
        seen.add(p)
        if p.parent != PKG and p.name != "__init__.py" and (p.parent / "__init__.py").is_file():
            todo.append(p.parent / "__init__.py")
        for name in imports_of(p):
            f = module_file(name)
            if f is not None and f != PKG / "__init__.py":
                todo.append(f)
    # a sub-package's data files (pipeline/yolo/yolov8n-mga.yaml) are read by its modules
    return seen | {f for p in seen if p.parent != PKG for f in p.parent.iterdir() if f.is_file() and f.suffix != ".py"}


def dep_entry(f: Path) -> str:
    """How dvc.yaml names a source file: every file by its own path (a folder dep would rerun a stage on an edit
    of a module it never imports, e.g. ``pipeline/yolo/track.py`` for ``train``)."""
    return f.relative_to(REPO).as_posix()


# ------------------------------------------------------------------------------------ params a stage reads
# The stages read params only through a DictConfig named ``cfg`` (a project convention the analysis relies on:
# every function that takes the params names the argument ``cfg``). A read is the longest attribute chain from
# ``cfg`` (or from a local bound to such a chain, ``e = cfg.export``) that names a key of params.yaml; a chain that
# goes on into a method (``.items()``), a subscript or a call argument stands for the whole subtree it names.
# Only the functions a stage can reach (by name, from its module's top level) count, so that ``config.variant``
# (ablation.variants) is not charged to a stage that never calls it.
PARAMS = yaml.safe_load((REPO / "params.yaml").read_text())
# where a run executes or records its seconds, not what it computes: a queued job's device leaves the run-cache key
# alone (README); the timing records are read for display only (report lists them: it shows them)
NOT_LISTED = {"train": {"train.device", "train.timing_dir"}, "evaluate": {"train.timing_dir"},
              "evaluate_online": {"train.timing_dir"}, "figures": {"train.timing_dir"}, "report": {"train.timing_dir"},
              "online_masks": {"train.timing_dir"}, "track": {"train.timing_dir"}}


def _key_prefix(parts: list[str]) -> str:
    """The longest prefix of ``parts`` that is a key path of params.yaml ('' when the first is none)."""
    node, out = PARAMS, []
    for p in parts:
        if not isinstance(node, dict) or p not in node:
            break
        node, out = node[p], out + [p]
    return ".".join(out)


def _chain(node: ast.AST) -> tuple[str, list[str]] | None:
    """``(root name, [attr, ...])`` of ``a.b.c``, ``a.get("b")``, ``a["b"]`` and ``OmegaConf.select(a, "b.c")``."""
    parts: list[str] = []
    while True:
        if isinstance(node, ast.Attribute):
            parts.append(node.attr)
            node = node.value
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "get"
              and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            parts.append(node.args[0].value)
            node = node.func.value
        elif (isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Constant)
              and isinstance(node.slice.value, str)):
            parts.append(node.slice.value)
            node = node.value
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "select"
              and len(node.args) >= 2 and isinstance(node.args[1], ast.Constant)):
            parts.extend(reversed(str(node.args[1].value).split(".")))
            node = node.args[0]
        elif isinstance(node, ast.Name):
            return node.id, parts[::-1]
        else:
            return None


def _reads_of(fn: ast.AST) -> set[str]:
    """The params keys one function (or a module's top level) reads through ``cfg`` and its local aliases."""
    body = fn.body if isinstance(fn.body, list) else [fn.body]
    nodes = [n for stmt in body for n in ast.walk(stmt)]
    alias: dict[str, str] = {"cfg": ""}
    changed = True
    while changed:  # `m = cfg.masks`, then `o = m.online`: aliases of aliases
        changed = False
        for n in nodes:
            if isinstance(n, ast.Assign) and len(n.targets) == 1 and isinstance(n.targets[0], ast.Name):
                c = _chain(n.value)
                if c and c[0] in alias and n.targets[0].id not in alias:
                    key = _key_prefix((alias[c[0]].split(".") if alias[c[0]] else []) + c[1])
                    if key or not c[1]:  # `x = cfg` makes x a second name of the whole params
                        alias[n.targets[0].id] = key
                        changed = True
    inner = {id(n.value) for n in nodes if isinstance(n, (ast.Attribute, ast.Subscript))}
    inner |= {id(n.value) for n in nodes if isinstance(n, ast.Assign) and len(n.targets) == 1
              and isinstance(n.targets[0], ast.Name) and n.targets[0].id in alias}  # read where the alias is used
    inner |= {i for n in nodes if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)
              and n.func.attr in ("get", "select") and _chain(n) is not None  # `.get(name)`: the whole subtree
              for i in (id(n.func), id(n.func.value))}
    inner |= {id(n.args[0]) for n in nodes if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)
              and n.func.attr == "select" and n.args}
    stores = {id(n) for n in nodes if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
    reads: set[str] = set()
    for n in nodes:
        if id(n) in inner or id(n) in stores:
            continue
        c = _chain(n)
        if c is None or c[0] not in alias:
            continue
        base = alias[c[0]].split(".") if alias[c[0]] else []
        key = _key_prefix(base + c[1])
        if key:
            reads.add(key)
    return reads


def _functions(files: set[Path]) -> tuple[dict[str, list[ast.AST]], dict[str, list[ast.AST]], set[str]]:
    """The functions of ``files`` by name (module level; a class's name stands for all of its methods), the methods
    by name, and the names the files bind to project modules (``from pipeline import contracts``)."""
    funcs: dict[str, list[ast.AST]] = {}
    methods: dict[str, list[ast.AST]] = {}
    modules: set[str] = set()
    renamed: dict[str, set[str]] = {}
    for f in files:
        tree = _parse(f)
        for node in tree.body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                funcs.setdefault(node.name, []).append(node)
            elif isinstance(node, ast.ClassDef):
                body = [m for m in ast.walk(node) if isinstance(m, (ast.FunctionDef, ast.AsyncFunctionDef))]
                funcs.setdefault(node.name, []).extend(body)
                for m in body:
                    methods.setdefault(m.name, []).append(m)
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("pipeline"):
                modules |= {a.asname or a.name for a in node.names if module_file(f"{node.module}.{a.name}")}
                for a in node.names:  # `from pipeline.config import variant as get_variant`
                    if a.asname:
                        renamed.setdefault(a.asname, set()).add(a.name)
            elif isinstance(node, ast.Import):
                modules |= {a.asname for a in node.names if a.asname and a.name.startswith("pipeline")}
    for new_name, olds in renamed.items():
        for old in olds:
            funcs.setdefault(new_name, []).extend(funcs.get(old, []))
    return funcs, methods, modules


def _called(fn: ast.AST, funcs: dict, methods: dict, modules: set[str]) -> list[ast.AST]:
    """The functions ``fn`` refers to: a name to a module-level function or class, ``module.name`` to a module-level
    function, any other ``obj.name`` to the methods of that name. Nested functions are part of ``fn``."""
    out: list[ast.AST] = []
    local = {n.id for n in ast.walk(fn) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
    local |= {a.arg for n in ast.walk(fn) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
              for a in n.args.args + n.args.kwonlyargs + n.args.posonlyargs}
    for n in ast.walk(fn):
        if isinstance(n, ast.Name) and n.id not in local:
            out += funcs.get(n.id, [])
        elif isinstance(n, ast.Attribute):
            if isinstance(n.value, ast.Name) and n.value.id in modules:
                out += funcs.get(n.attr, [])
            else:
                out += methods.get(n.attr, [])
    return out


def params_read(module: Path) -> set[str]:
    """The params keys the stage module ``module`` can read: through every function reachable from the top level
    of the files it imports (calls resolved by name, which over-approximates; lambdas are part of their function)."""
    files = {f for f in closure(module) if f.suffix == ".py"}
    funcs, methods, modules = _functions(files)
    tops = []
    for f in files:
        tree = _parse(f)
        tops.append(ast.Module(body=[s for s in tree.body if not isinstance(
            s, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))], type_ignores=[]))
        # class bodies run at import; their methods are reached by name like functions
        tops += [ast.Module(body=[s for s in c.body if not isinstance(s, (ast.FunctionDef, ast.AsyncFunctionDef))],
                            type_ignores=[]) for c in tree.body if isinstance(c, ast.ClassDef)]
    seen: set[int] = set()
    todo = list(tops)
    reads: set[str] = set()
    while todo:
        fn = todo.pop()
        if id(fn) in seen:
            continue
        seen.add(id(fn))
        reads |= _reads_of(fn)
        todo.extend(_called(fn, funcs, methods, modules))
    return reads


def _leaves(key: str) -> set[str]:
    """Every leaf key path under ``key`` in params.yaml (``key`` itself when it is a leaf)."""
    node = PARAMS
    for p in key.split("."):
        node = node[p]
    if not isinstance(node, dict) or not node:
        return {key}
    return {leaf for k in node for leaf in _leaves(f"{key}.{k}")}


def _minimal(keys: set[str]) -> list[str]:
    """``keys`` without those under another listed key, sorted."""
    return sorted(k for k in keys if not any(k.startswith(o + ".") for o in keys if o != k))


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


def import_cycles() -> list[set[str]]:
    """The project modules that import each other in a circle (lazy imports included), one set per circle
    (Tarjan's strongly connected components of more than one module)."""
    files = sorted(PKG.rglob("*.py"))
    name = {f: f.relative_to(REPO).with_suffix("").as_posix() for f in files}
    edges = {f: {g for n in imports_of(f) if (g := module_file(n)) is not None and g != f and g != PKG / "__init__.py"}
             for f in files}
    index_of: dict[Path, int] = {}
    low: dict[Path, int] = {}
    stack: list[Path] = []
    out: list[set[str]] = []

    def visit(v: Path) -> None:
        index_of[v] = low[v] = len(index_of)
        stack.append(v)
        for w in edges[v]:
            if w not in index_of:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index_of[w])
        if low[v] == index_of[v]:
            comp = set()
            while True:
                w = stack.pop()
                comp.add(name[w])
                if w == v:
                    break
            if len(comp) > 1:
                out.append(comp)

    for f in files:
        if f not in index_of:
            visit(f)
    return out


# the one circle left, in the motion core (the front end builds the cascade and offline front ends, which import
# its shared types): a known one, so that any new circle fails here
KNOWN_CYCLES = [{"pipeline/motion/frontend", "pipeline/motion/cascade", "pipeline/motion/offline"}]


def test_no_new_import_circles():
    new = [sorted(c) for c in import_cycles() if not any(c <= k for k in KNOWN_CYCLES)]
    assert not new, new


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


def _stage_module(body: dict) -> Path:
    return module_file(body["cmd"].split("python -m ", 1)[1].split()[0])


def test_dvc_deps_are_the_modules_each_stage_imports():
    """Each stage lists exactly the project files it imports (transitively, lazy imports included), file by file."""
    stages = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    assert stages, "no stages"
    problems = []
    for name, st in stages.items():
        body = st.get("do", st)
        want = sorted(dep_entry(f) for f in closure(_stage_module(body)))
        have = {d for d in body.get("deps", []) if isinstance(d, str) and d.startswith("pipeline")}
        if set(want) != have:
            problems.append(f"{name}: missing {sorted(set(want) - have)}, not imported {sorted(have - set(want))}; "
                            "the source deps to list:\n" + "".join(f"  - {w}\n" for w in want))
    assert not problems, "\n".join(problems)


def _compress(leaves: set[str], node: dict = PARAMS, prefix: str = "") -> list[str]:
    """The fewest keys of params.yaml whose leaves are exactly ``leaves`` (a group whole when all of it is read)."""
    out: list[str] = []
    for k, v in node.items():
        key = f"{prefix}{k}"
        if key in leaves:
            out.append(key)
        elif isinstance(v, dict) and v:
            if _leaves(key) <= leaves:
                out.append(key)
            else:
                out += _compress(leaves, v, key + ".")
    return out


def test_dvc_params_are_the_keys_each_stage_reads():
    """Each stage lists the params keys it reads (see ``params_read``), key by key, so that a key only another stage
    reads (a figures-only ``evaluate.qualitative_match_iou``) does not rerun it. A foreach stage narrows a keyed read
    to its own entry with a template (``ablation.runs.${key}``: train@rgb reads the run rgb only); ``NOT_LISTED``
    are read but left out on purpose."""
    stages = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    problems = []
    for name, st in stages.items():
        body = st.get("do", st)
        listed = [p for p in body.get("params", []) if isinstance(p, str)]
        templates = {p.split(".${", 1)[0]: p for p in listed if "${" in p}
        read = params_read(_stage_module(body))
        narrowed = {t for t in templates if any(k == t or k.startswith(t + ".") for k in read)}
        read = {k for k in read if not any(k == t or k.startswith(t + ".") for t in templates)}
        want = set().union(*(_leaves(k) for k in read)) - NOT_LISTED.get(name, set()) if read else set()
        plain = [p for p in listed if "${" not in p]
        bad = [p for p in plain if not _key_prefix(p.split(".")) == p]
        have = set().union(*(_leaves(p) for p in plain if p not in bad)) if plain else set()
        if want != have or bad or narrowed != set(templates):
            suggestion = sorted(_compress(want)) + sorted(templates[t] for t in narrowed)
            problems.append(
                f"{name}: not listed {sorted(_compress(want - have))}, not read {sorted(_compress(have - want))}"
                f"{', unknown ' + str(bad) if bad else ''}"
                f"{', unused templates ' + str(sorted(set(templates) - narrowed)) if narrowed != set(templates) else ''}"
                "; the params to list:\n" + "".join(f"  - {k}\n" for k in suggestion))
    assert not problems, "\n".join(problems)


def test_train_stage_lists_every_train_key_but_where_it_runs():
    """train@<run> lists train.* key by key (so that a queued job's `train.device` leaves the stage's run-cache key
    alone): every key of the schema but device and timing_dir, and a new key cannot be forgotten. cpu_threads is
    listed: the torch thread count changes the floating-point sums, so the weights."""
    from dataclasses import fields

    from pipeline.schema import TrainConf

    params = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]["train"]["do"]["params"]
    listed = {p.split(".", 1)[1] for p in params if isinstance(p, str) and p.startswith("train.")}
    assert "train" not in params
    assert listed == {f.name for f in fields(TrainConf)} - {"device", "timing_dir"}
