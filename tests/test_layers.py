"""The house's layers import only downward (STYLE §1): a test fails on any upward import."""

from __future__ import annotations

import ast
from pathlib import Path

import slidingmode

ROOT = Path(slidingmode.__file__).parent

# rank of each layer; a module may import modules of its own rank or lower
RANKS = {
    "slidingmode._jit": 0,  # Numba decorator with the dependency-aware cache, used by every kernel module
    "slidingmode._version": 0, "slidingmode.params": 0, "slidingmode.algorithms": 0, "slidingmode.results": 0,
    "slidingmode._paths": 0, "slidingmode._store": 0,  # opening a resumable store (sweeps, screenings)
    "slidingmode._plain": 0,  # NumPy values as plain Python (JSON, reports, recorded parameters), one rule
    "slidingmode._c99": 0,  # kernel source to C99 with Numba's semantics (the engine's C loop, the C export)
    "slidingmode.metrics": 0,  # metrics on sampled signals (plain NumPy): the scenarios' checks and analysis share them
    "slidingmode.power": 0,  # network data, PYPOWER power flow, faults and Kron reduction (plain NumPy/SciPy)
    "slidingmode.blocks": 1, "slidingmode.plants": 1, "slidingmode._differentiate": 1, "slidingmode.subsystem": 1,
    "slidingmode.diagram": 2,
    "slidingmode.engine": 3,
    "slidingmode.scenarios": 4,
    "slidingmode.analysis": 5, "slidingmode.plotting": 5, "slidingmode.design": 5,
    "slidingmode.codegen": 5,  # C99 export of the sampled blocks, host builds and software in the loop
    "slidingmode.report": 6,  # scenario outputs and the index.html report (slidingmode run / reproduce)
    "slidingmode.sweep": 6,  # sweeps in chunks, locally or on Dask, into a store (slidingmode sweep)
    "slidingmode.cli": 7, "slidingmode.__main__": 7,  # all command-line syntax; nothing below imports it
}
FORBIDDEN = {"slidingmode.plotting": {"slidingmode.engine", "slidingmode.scenarios"},
             "slidingmode.results": {"slidingmode.blocks", "slidingmode.diagram", "slidingmode.engine"}}


def _layer(module: str) -> str:
    parts = module.split(".")
    for k in (".".join(parts[:2]), module):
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
