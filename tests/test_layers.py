"""The house's layers import only downward (STYLE §1): a test fails on any upward import."""

from __future__ import annotations

import ast
from pathlib import Path

import slidingmode

ROOT = Path(slidingmode.__file__).parent

# rank of each layer; a module may import modules of its own rank or lower. A layer is a package or module of
# slidingmode; a module belongs to the most specific layer that names it (blocks' foundation, _base and
# _contract, sits below subsystem, and the rest of blocks above it: output_feedback builds a Subsystem)
RANKS = {
    "slidingmode._jit": 0,  # Numba decorator with the dependency-aware cache, used by every kernel module
    "slidingmode._version": 0, "slidingmode.params": 0, "slidingmode.algorithms": 0, "slidingmode.results": 0,
    "slidingmode._paths": 0, "slidingmode._store": 0,  # opening a resumable store (sweeps, screenings)
    "slidingmode._plain": 0,  # NumPy values as plain Python (JSON, reports, recorded parameters), one rule
    "slidingmode._c99": 0,  # kernel source to C99 with Numba's semantics (the engine's C loop, the C export)
    "slidingmode.metrics": 0,  # metrics on sampled signals (plain NumPy): the scenarios' checks and analysis share them
    "slidingmode.power": 0,  # network data, PYPOWER power flow, faults and Kron reduction (plain NumPy/SciPy)
    "slidingmode.blocks._base": 1, "slidingmode.blocks._contract": 1,  # the block classes and the kernel contract
    "slidingmode.subsystem": 2,  # named groups of blocks
    "slidingmode.blocks": 3, "slidingmode.plants": 3, "slidingmode._differentiate": 3,  # the library's blocks
    "slidingmode.diagram": 4,
    "slidingmode.engine": 5,
    "slidingmode.scenarios": 6,
    "slidingmode.analysis": 7, "slidingmode.plotting": 7, "slidingmode.design": 7,
    "slidingmode.codegen": 7,  # C99 export of the sampled blocks, host builds and software in the loop
    "slidingmode.report": 8,  # scenario outputs and the index.html report (slidingmode run / reproduce)
    "slidingmode.sweep": 8,  # sweeps in chunks, locally or on Dask, into a store (slidingmode sweep)
    "slidingmode.cli": 9, "slidingmode.__main__": 9,  # all command-line syntax; nothing below imports it
}
_BLOCKS = {"slidingmode.blocks", "slidingmode.blocks._base", "slidingmode.blocks._contract"}
FORBIDDEN = {"slidingmode.plotting": {"slidingmode.engine", "slidingmode.scenarios"},
             "slidingmode.results": {*_BLOCKS, "slidingmode.diagram", "slidingmode.engine"}}


def _layer(module: str) -> str:
    parts = module.split(".")
    for k in [".".join(parts[:n]) for n in range(len(parts), 1, -1)]:  # the most specific first
        if k in RANKS:
            return k
    raise KeyError(f"{module} belongs to no layer: add it to RANKS")


def _modules():
    for path in ROOT.rglob("*.py"):
        rel = path.relative_to(ROOT.parent).with_suffix("")
        name = ".".join(rel.parts).removesuffix(".__init__")
        if name != "slidingmode":
            yield name, path


def test_every_import_points_down():
    bad = []
    for name, path in _modules():
        mine = _layer(name)
        for node in ast.walk(ast.parse(path.read_text())):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets = [node.module]
            for t in targets:
                if t == "slidingmode":  # the front door pulls in every layer
                    t = "slidingmode.cli"
                if not t.startswith("slidingmode."):
                    continue
                theirs = _layer(t)
                if RANKS[theirs] > RANKS[mine] or theirs in FORBIDDEN.get(mine, ()):
                    bad.append(f"{name} imports {t} ({mine} rank {RANKS[mine]} -> {theirs} rank {RANKS[theirs]})")
    assert not bad, "\n".join(bad)


def _imports() -> dict[str, set[str]]:
    """Each module's imports of other slidingmode modules (``from pkg import submodule`` included)."""
    names = {name for name, _ in _modules()} | {"slidingmode"}
    graph: dict[str, set[str]] = {}
    for name, path in _modules():
        deps = set()
        for n in ast.walk(ast.parse(path.read_text())):
            if isinstance(n, ast.ImportFrom) and n.module and n.level == 0 and n.module.startswith("slidingmode."):
                deps |= {n.module} & names | {f"{n.module}.{a.name}" for a in n.names} & names
            elif isinstance(n, ast.Import):
                deps |= {a.name for a in n.names} & names
        graph[name] = deps - {name, "slidingmode"}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles_between_modules_or_layers():
    """Neither two modules nor two layers import each other, directly or around a loop."""
    modules = _imports()
    assert not _cycles(modules), _cycles(modules)
    layers: dict[str, set[str]] = {}
    for name, deps in modules.items():
        layers.setdefault(_layer(name), set()).update(_layer(d) for d in deps)
    for k in layers:
        layers[k].discard(k)
    assert not _cycles(layers), _cycles(layers)


#: private attributes of third-party objects the engine must use, each with its reason
THIRD_PARTY_PRIVATE = {
    ("_codegen.py", "self.fn._cache"): "Numba's dispatcher cache: load a cached loop without compiling (no public API)",
    ("_stack.py", "ary._getvalue"): "Numba's array model in an @intrinsic (stack arrays): the documented codegen idiom",
}


def test_the_engine_reads_no_private_field_of_another_package():
    """engine/ uses the public seams of diagram, params and blocks (DiagramParams.batch_view, field_meta)."""
    root = ROOT / "engine"
    own = set()
    for path in root.glob("*.py"):
        for n in ast.walk(ast.parse(path.read_text())):
            if isinstance(n, (ast.FunctionDef, ast.ClassDef)):
                own.add(n.name)
            elif isinstance(n, ast.Attribute) and isinstance(n.ctx, ast.Store):
                own.add(n.attr)
    bad = []
    for path in sorted(root.glob("*.py")):
        for n in ast.walk(ast.parse(path.read_text())):
            if not (isinstance(n, ast.Attribute) and n.attr.startswith("_") and not n.attr.startswith("__")):
                continue
            if isinstance(n.value, ast.Name) and n.value.id in ("self", "cls"):
                continue
            text = ast.unparse(n)
            if (path.name, text) in THIRD_PARTY_PRIVATE or (n.attr in own and "params." not in text):
                continue
            bad.append(f"engine/{path.name}:{n.lineno}: {text}")
    assert not bad, "\n".join(bad)


#: private names of third-party objects that modules outside the engine use, each with its reason
OTHER_THIRD_PARTY = {
    ("_jit.py", "self._cache_file._index_path"): "Numba's cache index file: the dependency-aware cache key",
    ("_function.py", "p._fields"): "a named tuple's field names (public API of namedtuple)",
}


def _package(path: Path) -> str:
    rel = path.relative_to(ROOT)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def test_no_module_reads_or_imports_a_private_name_of_another_package():
    """Across a package boundary only public names: no ``obj._name`` read of a name the reading package does not
    define itself (a name it also defines is taken as its own), no ``from slidingmode.other import _name`` (a seam
    a package needs from another is public there)."""
    files: dict[str, list[Path]] = {}
    for path in ROOT.rglob("*.py"):
        files.setdefault(_package(path), []).append(path)
    bad = []
    for pkg, paths in sorted(files.items()):
        trees = {path: ast.parse(path.read_text()) for path in paths}
        own = set()
        for tree in trees.values():
            for n in ast.walk(tree):
                if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    own.add(n.name)
                elif isinstance(n, ast.Attribute) and isinstance(n.ctx, ast.Store):
                    own.add(n.attr)
                elif isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store):
                    own.add(n.id)
                elif isinstance(n, ast.arg):
                    own.add(n.arg)
        for path, tree in sorted(trees.items()):
            for n in ast.walk(tree):
                if isinstance(n, ast.ImportFrom) and n.level == 0 and (n.module or "").startswith("slidingmode"):
                    theirs = n.module.split(".")[1] if "." in n.module else "slidingmode"
                    bad += [f"{path.relative_to(ROOT)}:{n.lineno}: from {n.module} import {a.name}" for a in n.names
                            if theirs != pkg and a.name.startswith("_") and not a.name.startswith("__")]
                elif isinstance(n, ast.Attribute) and n.attr.startswith("_") and not n.attr.startswith("__"):
                    if isinstance(n.value, ast.Name) and n.value.id in ("self", "cls") or n.attr in own:
                        continue
                    text = ast.unparse(n)
                    if (path.name, text) not in OTHER_THIRD_PARTY and (path.name, text) not in THIRD_PARTY_PRIVATE:
                        bad.append(f"{path.relative_to(ROOT)}:{n.lineno}: {text}")
    assert not bad, "\n".join(bad)


def test_the_engine_keeps_its_caches_in_one_place():
    """Every in-process cache of the engine is in ``engine/_memo.py`` with its key: nothing is stashed in the
    ``__dict__`` of a diagram, plan or parameter set, and no other module keeps a module-level dict of loops."""
    stashes = []
    for path in sorted((ROOT / "engine").glob("*.py")):
        text = path.read_text()
        if ".__dict__.setdefault(" in text or ".__dict__[" in text:
            stashes.append(path.name)
        if path.name != "_memo.py" and "_CACHE: dict" in text:
            stashes.append(f"{path.name} (a loop cache of its own)")
    assert not stashes, stashes
