"""On-disk compile caches: a fresh process reuses compiled code, and no edit is ever hidden by a stale cache.

Every process here is a fresh interpreter with its own cache directories (``tmp_path``), so what it
compiles or loads is known: the fused loop's Numba dispatcher counts cache hits and misses, and the
block kernels it calls have no compiled overloads when the loop was loaded from the cache. The numbers
asserted are mathematics (the exact solution of x' = -a x), never timings.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import pkgutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from numba.core.caching import NullCache
from numba.extending import is_jitted

import slidingmode
from slidingmode._jit import DependencyCache, Unfingerprintable, fingerprint, njit
from slidingmode.engine import cache_dir, set_cache

UTIL = Path(slidingmode.__file__).parent / "algorithms" / "_util.py"


def _python(code: str, tmp_path: Path, **env: str) -> dict:
    """Run ``code`` in a fresh interpreter (cwd ``tmp_path``, on its path); the JSON of its last stdout line."""
    full = {k: v for k, v in os.environ.items() if k not in ("SLIDINGMODE_NO_CACHE",)}
    full.update(NUMBA_CACHE_DIR=str(tmp_path / "numba"), SLIDINGMODE_CACHE_DIR=str(tmp_path / "sm"),
                PYTHONPATH=os.pathsep.join([str(tmp_path), *sys.path]))
    full.update(env)
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=tmp_path, env=full,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-4000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


# --------------------------------------------------------------------------- the fused loop

BLOCK = '''
from slidingmode.blocks import ContinuousBlock
from slidingmode.params import param, paramclass
from userhelp import rate


@paramclass
class DecayParams:
    a: float = param(1.0, unit="1/s", doc="decay rate", gt=0)


def decay_deriv(t, x, u, p, dx):
    dx[0] = -rate(p.a) * x[0]


def decay_output(t, x, u, p, y):
    y[0] = x[0]


class Decay(ContinuousBlock):
    """dx/dt = -rate(a) x, written by a user in plain Python (the engine jits it)."""

    Params = DecayParams
    deriv = staticmethod(decay_deriv)
    output = staticmethod(decay_output)

    def __init__(self, name, params=None):
        self.inputs, self.outputs, self.states = {}, {"y": 1}, ("x",)
        super().__init__(name, params)
'''

# the user's helper in another module, with Numba's own cache (which alone would not see edits elsewhere)
HELPER = '''
from numba import njit


@njit(cache=True)
def rate(a):
    return a
'''

RUN_LOOP = '''
import json, warnings
warnings.simplefilter("always")
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    from slidingmode import Diagram, Grid, simulate
    from slidingmode._jit import CacheWarning
    from slidingmode.engine import _cache
    from slidingmode.engine._memo import LOOPS
    import userblock
    res = simulate(Diagram([userblock.Decay("d")], connect={}), {"d": [1.0]}, grid=Grid(dt=1e-3, T=1.0),
                   backend="numba")
(loop,) = [v for k, v in LOOPS.items() if k.backend == "numba"]
kernels = [v for k, v in loop.fn.py_func.__globals__.items() if k.startswith("K") and "_" in k]
path = loop.fn.py_func.__code__.co_filename
print(json.dumps({
    "x1": float(res["d.y"][-1]), "status": res.status,
    "hits": sum(loop.fn.stats.cache_hits.values()), "misses": sum(loop.fn.stats.cache_misses.values()),
    "kernel_overloads": sum(len(k.overloads) for k in kernels), "stats": _cache.STATS, "file": path,
    "source_in_file": loop.source in open(path).read() if path.endswith(".py") else False,
    "warnings": [str(w.message) for w in caught if issubclass(w.category, CacheWarning)]}))
'''


def _write_user(tmp_path: Path, rate_body: str = "a", deriv: str = "-rate(p.a) * x[0]") -> None:
    (tmp_path / "userhelp.py").write_text(HELPER.replace("return a", f"return {rate_body}"))
    (tmp_path / "userblock.py").write_text(BLOCK.replace("-rate(p.a) * x[0]", deriv))


def _check(r: dict, rate: float) -> None:
    assert r["status"] == "ok"
    assert abs(r["x1"] - math.exp(-rate)) < 1e-10, (r["x1"], math.exp(-rate))  # RK4, dt = 1e-3


def test_second_process_loads_the_loop_and_an_edit_compiles_afresh(tmp_path):
    _write_user(tmp_path)
    cold = _python(RUN_LOOP, tmp_path)
    _check(cold, 1.0)
    assert cold["misses"] == 1 and cold["hits"] == 0 and cold["stats"]["written"] == 1
    assert cold["source_in_file"] and Path(cold["file"]).parent == tmp_path / "sm" / "loops"  # a real file

    warm = _python(RUN_LOOP, tmp_path)
    _check(warm, 1.0)
    assert warm["hits"] == 1 and warm["misses"] == 0, warm  # loaded, not compiled
    assert warm["kernel_overloads"] == 0 and warm["stats"]["reused"] == 1, warm  # no kernel was compiled either
    assert warm["file"] == cold["file"] and not warm["warnings"]

    _write_user(tmp_path, rate_body="2.0 * a")  # edit the helper module the kernel calls
    helper = _python(RUN_LOOP, tmp_path)
    _check(helper, 2.0)
    assert helper["misses"] == 1 and helper["hits"] == 0 and helper["file"] != cold["file"]

    _write_user(tmp_path, rate_body="2.0 * a", deriv="-1.5 * rate(p.a) * x[0]")  # edit the kernel itself
    kernel = _python(RUN_LOOP, tmp_path)
    _check(kernel, 3.0)
    assert kernel["misses"] == 1 and kernel["file"] not in (cold["file"], helper["file"])

    _write_user(tmp_path)  # reverted: the original loop comes back from the cache, never a mutant
    back = _python(RUN_LOOP, tmp_path)
    _check(back, 1.0)
    assert back["hits"] == 1 and back["file"] == cold["file"]


def test_damaged_or_unwritable_cache_falls_back_to_compiling_with_a_warning(tmp_path):
    _write_user(tmp_path)
    first = _python(RUN_LOOP, tmp_path)
    _check(first, 1.0)

    Path(first["file"]).write_text("this is not the loop")  # a damaged loop file is replaced
    damaged = _python(RUN_LOOP, tmp_path)
    _check(damaged, 1.0)
    assert any("damaged" in w for w in damaged["warnings"]) and damaged["stats"]["written"] == 1

    stem = Path(first["file"]).stem
    indexes = [p for p in (tmp_path / "numba").rglob("*.nbi") if p.name.startswith(stem)]
    assert indexes
    for p in indexes:  # Numba's own index unreadable: removed, compiled, and saved again
        p.write_bytes(b"\x00garbage")
    garbled = _python(RUN_LOOP, tmp_path)
    _check(garbled, 1.0)
    assert garbled["misses"] == 1 and any("unreadable" in w for w in garbled["warnings"]), garbled
    healed = _python(RUN_LOOP, tmp_path)
    assert healed["hits"] == 1 and not healed["warnings"]

    (tmp_path / "blocker").write_text("a file where the cache directory should be")
    blocked = _python(RUN_LOOP, tmp_path, SLIDINGMODE_CACHE_DIR=str(tmp_path / "blocker" / "cache"))
    _check(blocked, 1.0)
    assert blocked["stats"]["memory"] == 1 and any("unusable" in w for w in blocked["warnings"]), blocked


def test_cache_switched_off_compiles_in_memory(tmp_path):
    _write_user(tmp_path)
    off = _python(RUN_LOOP, tmp_path, SLIDINGMODE_NO_CACHE="1")
    _check(off, 1.0)
    assert off["stats"] == {"written": 0, "reused": 0, "memory": 1, "c_built": 0, "c_reused": 0}
    assert not (tmp_path / "sm").exists()


# --------------------------------------------------------------------------- the C loop (backend "c")

RUN_C_LOOP = '''
import json, warnings
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    from slidingmode import Diagram, Grid, simulate
    from slidingmode._jit import CacheWarning
    from slidingmode.engine import _cache
    from slidingmode.engine._memo import LOOPS
    import userblock
    res = simulate(Diagram([userblock.Decay("d")], connect={}), {"d": [1.0]}, grid=Grid(dt=1e-3, T=1.0),
                   backend="c")
(loop,) = [v for k, v in LOOPS.items() if k.backend == "c"]
print(json.dumps({
    "x1": float(res["d.y"][-1]), "status": res.status, "backend": res.meta["backend"], "stats": _cache.STATS,
    "file": str(loop.library), "source_in_file": loop.source == open(str(loop.library)[:-3] + ".c").read()
    if loop.library else False, "warnings": [str(w.message) for w in caught if issubclass(w.category, CacheWarning)]}))
'''


def test_c_loop_is_built_once_and_an_edit_anywhere_builds_afresh(tmp_path):
    """The C library is named by its whole text (every kernel and helper translated into it)."""
    _write_user(tmp_path)
    cold = _python(RUN_C_LOOP, tmp_path)
    _check(cold, 1.0)
    assert cold["backend"] == "c" and cold["stats"]["c_built"] == 1 and cold["source_in_file"]
    assert Path(cold["file"]).parent == tmp_path / "sm" / "loops"
    assert cold["stats"]["written"] == 0  # no Numba loop was generated
    warm = _python(RUN_C_LOOP, tmp_path)
    _check(warm, 1.0)
    assert warm["stats"]["c_reused"] == 1 and warm["stats"]["c_built"] == 0 and warm["file"] == cold["file"]

    _write_user(tmp_path, rate_body="2.0 * a")  # the helper module the kernel calls
    helper = _python(RUN_C_LOOP, tmp_path)
    _check(helper, 2.0)
    assert helper["stats"]["c_built"] == 1 and helper["file"] != cold["file"]
    _write_user(tmp_path, rate_body="2.0 * a", deriv="-1.5 * rate(p.a) * x[0]")  # the kernel itself
    kernel = _python(RUN_C_LOOP, tmp_path)
    _check(kernel, 3.0)
    assert kernel["file"] not in (cold["file"], helper["file"])
    _write_user(tmp_path)
    back = _python(RUN_C_LOOP, tmp_path)
    assert back["stats"]["c_reused"] == 1 and back["file"] == cold["file"]


def test_c_loop_without_a_usable_cache_builds_in_a_temporary_directory(tmp_path):
    _write_user(tmp_path)
    off = _python(RUN_C_LOOP, tmp_path, SLIDINGMODE_NO_CACHE="1")
    _check(off, 1.0)
    assert off["stats"]["c_built"] == 1 and off["file"] == "None" and not (tmp_path / "sm").exists()
    (tmp_path / "blocker").write_text("a file where the cache directory should be")
    blocked = _python(RUN_C_LOOP, tmp_path, SLIDINGMODE_CACHE_DIR=str(tmp_path / "blocker" / "cache"))
    _check(blocked, 1.0)
    assert blocked["stats"]["c_built"] == 1 and any("unusable" in w for w in blocked["warnings"]), blocked


def test_cache_dir_follows_the_switch_and_the_environment(monkeypatch, tmp_path):
    monkeypatch.delenv("SLIDINGMODE_NO_CACHE", raising=False)
    monkeypatch.setenv("SLIDINGMODE_CACHE_DIR", str(tmp_path / "a"))
    assert cache_dir() == tmp_path / "a"
    monkeypatch.setenv("SLIDINGMODE_NO_CACHE", "1")
    assert cache_dir() is None
    try:
        set_cache(True, tmp_path / "b")  # the API wins over the environment
        assert cache_dir() == tmp_path / "b"
        set_cache(False)
        monkeypatch.delenv("SLIDINGMODE_NO_CACHE")
        assert cache_dir() is None
    finally:
        set_cache(None)
    monkeypatch.delenv("SLIDINGMODE_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "slidingmode"


# --------------------------------------------------------------------------- issue 13: cross-module staleness

LAW = '''
from {njit_from} import njit
from kpkg._util import sgn, spow


@njit(cache=True, error_model="numpy")
def law(x):
    return spow(x, 0.5) + sgn(x)  # both inlined from the other module; spow calls upow
'''

RUN_LAW = '''
import json
from kpkg.law import law
from kpkg.plain import law as plain
print(json.dumps({"law": law(4.0), "plain": plain(4.0), "hits": sum(law.stats.cache_hits.values()),
                  "plain_hits": sum(plain.stats.cache_hits.values())}))
'''


def test_editing_an_inlined_kernel_module_changes_the_dependent_function(tmp_path):
    pkg = tmp_path / "kpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "_util.py").write_text(UTIL.read_text())  # a copy of the library's kernel helpers
    (pkg / "law.py").write_text(LAW.format(njit_from="slidingmode._jit"))
    (pkg / "plain.py").write_text(LAW.format(njit_from="numba"))  # Numba's own cache: the trap of issue 13
    before = _python(RUN_LAW, tmp_path)
    assert before["law"] == before["plain"] == 3.0  # sqrt(4) + 1
    assert _python(RUN_LAW, tmp_path)["hits"] == 1  # cached across processes when nothing changed

    # a plausible mistake two calls deep (law -> spow -> upow): sqrt halved
    with (pkg / "_util.py").open("a") as f:
        f.write(textwrap.dedent('''

            @njit(cache=True, error_model="numpy", inline="always")
            def upow(x: float, p: float) -> float:
                return 0.5 * math.sqrt(x) if p == 0.5 else math.pow(x, p)
            '''))
    after = _python(RUN_LAW, tmp_path)
    assert after["law"] == 2.0 and after["hits"] == 0  # fresh: the edit is seen
    assert after["plain"] == 3.0 and after["plain_hits"] == 1  # the setting reproduces the trap it guards against
    assert _python(RUN_LAW, tmp_path)["law"] == 2.0


TUPLES = '''
import collections
from slidingmode._jit import njit

Named = collections.namedtuple("Named", ["a", "b"])  # found by name in every process


def made():
    return collections.namedtuple("Made", ["a", "b"])  # made at run time, like a block's kernel tuple


@njit(cache=True)
def total(p):
    return p.a + 2.0 * p.b
'''

RUN_TUPLES = '''
import json, pathlib
from tuples import Named, made, total
v = total(Named(1.0, 2.0)), total(made()(1.0, 2.0))
print(json.dumps({"values": v, "hits": sum(total.stats.cache_hits.values()),
                  "entries": len(list(pathlib.Path("numba").rglob("tuples.total*.nbc")))}))
'''


def test_named_tuple_arguments_cached_only_when_their_class_is_found_again(tmp_path):
    (tmp_path / "tuples.py").write_text(TUPLES)
    first = _python(RUN_TUPLES, tmp_path)
    second = _python(RUN_TUPLES, tmp_path)
    assert first["values"] == second["values"] == [5.0, 5.0]
    assert second["hits"] == 1  # the module's class: loaded
    assert first["entries"] == second["entries"] == 1  # the run-time class: compiled, never a new entry per process


def _library_dispatchers():
    for info in pkgutil.walk_packages(slidingmode.__path__, "slidingmode."):
        mod = importlib.import_module(info.name)
        for name, obj in vars(mod).items():
            if is_jitted(obj) and getattr(obj.py_func, "__module__", None) == info.name:
                yield f"{info.name}.{name}", obj


def test_every_cached_library_function_checks_what_it_calls():
    found = dict(_library_dispatchers())
    assert "slidingmode._differentiate._run" in found and "slidingmode.algorithms._util.sgn" in found
    plain = [n for n, d in found.items() if not isinstance(d._cache, (NullCache, DependencyCache))]
    assert not plain, f"cached with Numba's own cache (stale after edits of what they call): {plain}"
    for name, d in found.items():
        if isinstance(d._cache, DependencyCache):
            assert len(fingerprint(d)) == 64, name  # describable: never silently left uncached


def test_fingerprint_sees_transitive_edits_and_constants():
    def build(c, scale):
        @njit
        def inner(x):
            return c * x

        @njit
        def outer(x):
            return inner(x) * scale

        return outer

    base = fingerprint(build(1.0, 2.0))
    assert fingerprint(build(1.0, 2.0)) == base  # a description, not an identity
    assert fingerprint(build(1.5, 2.0)) != base  # a closure value two calls down
    assert fingerprint(build(1.0, 3.0)) != base

    class Opaque:
        pass

    thing = Opaque()

    @njit
    def uses():
        return thing

    with pytest.raises(Unfingerprintable):
        fingerprint(uses)


def test_fingerprint_is_the_same_in_every_process(tmp_path):
    code = '''
        import json
        from slidingmode._jit import fingerprint
        from slidingmode._differentiate import _run
        from slidingmode.blocks._base import kernel_tuple_type
        print(json.dumps([fingerprint(_run), fingerprint(kernel_tuple_type("Demo", ("a", "b")))]))
        '''
    one = _python(code, tmp_path, PYTHONHASHSEED="1")
    two = _python(code, tmp_path, PYTHONHASHSEED="2")
    assert one == two
