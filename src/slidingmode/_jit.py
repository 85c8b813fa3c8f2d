"""Numba compilation with an on-disk cache that cannot serve stale code.

Numba's own cache (``numba.njit(cache=True)``) checks a cached function
against the timestamp of *its own* source file and the bytecode of *its own*
body. Whatever it calls or inlines from another module (``sgn`` and ``spow``
from :mod:`slidingmode.algorithms._util`, Levant's step inlined into the
offline differentiator, a block kernel inlined into the fused loop) is baked
into the cached machine code but not checked, so after an edit of that other
module the stale code keeps running.

:func:`njit` is a drop-in for :func:`numba.njit`: with ``cache=True`` its
dispatcher uses :class:`DependencyCache`, whose index key also holds a
:func:`fingerprint` of everything the function reaches: the bytecode,
constants, defaults and closure values of the function and, transitively, of
every jitted function, plain function, module attribute, constant, array and
named-tuple class it names. Any edit anywhere in that graph changes the key,
so the entry is recompiled instead of loaded. The same fingerprint names the
engine's cached loop files (:mod:`slidingmode.engine._cache`), so one rule
covers both. NumPy, Numba, llvmlite and the standard library are covered by
their versions (in the key of the loop files; Numba's own index holds its
version and the CPU), not walked.

A value the fingerprint cannot describe reproducibly (an object with only an
identity) makes the function uncacheable: it is compiled in the process,
never loaded. An unreadable cache entry is ignored with a
:class:`CacheWarning` and recompiled.
"""

from __future__ import annotations

import builtins
import collections
import ctypes
import enum
import hashlib
import keyword
import os
import sys
import types
import warnings
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
from numba.core.caching import FunctionCache
from numba.extending import is_jitted

__all__ = ["njit", "DependencyCache", "CacheWarning", "Unfingerprintable", "fingerprint", "protect",
           "kernel_tuple_type", "is_field_name"]

#: Top-level packages not walked: their code is pinned by their version (``versions()``).
EXTERNAL = frozenset({"numpy", "numba", "llvmlite"}) | frozenset(sys.stdlib_module_names)

#: ctypes' foreign function type: a loaded C function is known by its address only
_C_FUNCTION = ctypes.CFUNCTYPE(None).__mro__[1]

#: Bumped when the fingerprint's token format changes (invalidates every entry).
SCHEMA = 1


class CacheWarning(UserWarning):
    """A cache could not be read or written; the code is compiled instead (correct, only slower)."""


class Unfingerprintable(Exception):
    """A value reachable from a function has no reproducible description (only an identity)."""


def versions() -> tuple[tuple[str, str], ...]:
    """Versions of everything the fingerprint takes as given rather than walking."""
    import llvmlite

    return (("schema", str(SCHEMA)), ("python", sys.version), ("cache_tag", str(sys.implementation.cache_tag)),
            ("numba", numba.__version__), ("llvmlite", llvmlite.__version__), ("numpy", np.__version__))


def _external(module: str | None) -> bool:
    return module is None or module.partition(".")[0] in EXTERNAL


def _names(code: types.CodeType, out: set[str]) -> set[str]:
    """Every global or attribute name the code (and the code nested in it) mentions."""
    out.update(code.co_names)
    for c in code.co_consts:
        if isinstance(c, types.CodeType):
            _names(c, out)
    return out


class _Walker:
    """One fingerprint computation: memo for shared dependencies, guard for cycles."""

    def __init__(self, protect: bool) -> None:
        self.memo: dict[int, tuple[Any, str]] = {}  # id -> (object kept alive, digest)
        self.active: set[int] = set()
        self.protect = protect

    def digest(self, token: Any) -> str:
        return hashlib.sha256(repr(token).encode()).hexdigest()

    def code(self, code: types.CodeType) -> tuple:
        consts = []
        for c in code.co_consts:
            if isinstance(c, types.CodeType):
                consts.append(self.code(c))
            elif isinstance(c, frozenset):  # repr order would follow the string hash seed
                consts.append(("frozenset", sorted(repr(x) for x in c)))
            else:
                consts.append((type(c).__name__, repr(c)))
        return ("code", code.co_qualname if hasattr(code, "co_qualname") else code.co_name,
                hashlib.sha256(code.co_code).hexdigest(), tuple(consts), code.co_names, code.co_varnames,
                code.co_freevars, code.co_cellvars, code.co_argcount, code.co_posonlyargcount,
                code.co_kwonlyargcount, code.co_flags)

    def function(self, f: types.FunctionType) -> Any:
        key = id(f)
        if key in self.memo:
            return self.memo[key][1]
        if key in self.active:  # recursion: the outer walk already covers f
            return ("recursive", f.__module__, f.__qualname__)
        self.active.add(key)
        try:
            names = _names(f.__code__, set())
            glob = f.__globals__
            deps = []
            for n in sorted(names):
                if n in glob:
                    deps.append((n, self.value(glob[n], names)))
                elif not hasattr(builtins, n):
                    continue  # an attribute name, resolved through the module or object that holds it
            cells = []
            for c in f.__closure__ or ():
                try:
                    cells.append(self.value(c.cell_contents, names))
                except ValueError:  # empty cell
                    cells.append("empty")
            token = ("fn", f.__module__, f.__qualname__, self.code(f.__code__),
                     self.value(f.__defaults__, names), self.value(f.__kwdefaults__, names), tuple(cells),
                     tuple(deps))
        finally:
            self.active.discard(key)
        d = self.digest(token)
        self.memo[key] = (f, d)
        return d

    def jitted(self, d: Any) -> Any:
        if self.protect and type(getattr(d, "_cache", None)) is FunctionCache:
            d._cache = DependencyCache(d.py_func)  # a plain Numba cache would not see what d calls
        opts = tuple(sorted((k, repr(v)) for k, v in getattr(d, "targetoptions", {}).items()))
        return ("jit", type(d).__name__, opts, self.function(d.py_func))

    def value(self, v: Any, names: set[str]) -> Any:
        if v is None or isinstance(v, (bool, int, float, complex, str, bytes)):
            return (type(v).__name__, repr(v))
        if isinstance(v, np.ndarray):
            return ("ndarray", v.dtype.str, v.shape, hashlib.sha256(np.ascontiguousarray(v).tobytes()).hexdigest())
        if isinstance(v, np.generic):
            return ("npscalar", v.dtype.str, v.tobytes().hex())
        if isinstance(v, enum.Enum):
            return ("enum", self.value(type(v), names), v.name, self.value(v.value, names))
        if isinstance(v, (tuple, list)):
            kind = self.value(type(v), names) if type(v) not in (tuple, list) else type(v).__name__
            return (kind, tuple(self.value(x, names) for x in v))
        if isinstance(v, (set, frozenset)):
            return ("set", tuple(sorted(repr(self.value(x, names)) for x in v)))
        if isinstance(v, dict):
            return ("dict", tuple(sorted((repr(self.value(k, names)), repr(self.value(x, names)))
                                         for k, x in v.items())))
        if isinstance(v, types.ModuleType):
            if _external(v.__name__):
                return ("module", v.__name__)
            key = id(v)
            if key in self.active:
                return ("module", v.__name__)
            self.active.add(key)
            try:  # the module's attributes the referring code names (``_util.sgn``)
                return ("module", v.__name__, tuple((n, self.value(getattr(v, n), names))
                                                    for n in sorted(names) if hasattr(v, n)))
            finally:
                self.active.discard(key)
        if is_jitted(v):
            return self.jitted(v)
        if isinstance(v, types.FunctionType):
            if _external(v.__module__):
                return ("extfn", v.__module__, v.__qualname__)
            return self.function(v)
        if isinstance(v, type):
            return self.cls(v, names)
        mod = type(v).__module__
        if mod.partition(".")[0] == "numba":
            inner = getattr(v, "_defn", None) or getattr(v, "_dispatcher", None) or getattr(v, "_pyfunc", None)
            if inner is not None:  # @intrinsic, @vectorize, @cfunc: walk their Python definition
                return ("numba", type(v).__qualname__, self.value(inner, names))
        if isinstance(v, _C_FUNCTION):  # an address in this process (software in the loop): never a cache key
            raise Unfingerprintable(f"the C function {getattr(v, '__name__', v)!r} is an address in this process")
        if _external(mod) or isinstance(v, numba.core.types.Type):
            r = repr(v)
            if " at 0x" in r:  # an identity, not a description: keep the name, if any
                r = getattr(v, "__qualname__", None) or getattr(v, "__name__", None)
            return ("ext", mod, type(v).__qualname__, r)
        raise Unfingerprintable(f"{type(v).__qualname__} object {v!r} has no reproducible description")

    def cls(self, c: type, names: set[str]) -> Any:
        if _external(c.__module__):
            return ("extcls", c.__module__, c.__qualname__)
        key = id(c)
        if key in self.active:
            return ("cls", c.__module__, c.__qualname__)
        self.active.add(key)
        try:
            attrs = []
            for n, a in sorted(vars(c).items()):
                if n.startswith("__") and n not in ("__init__", "__call__"):
                    continue
                if isinstance(a, (staticmethod, classmethod)):
                    a = a.__func__
                if isinstance(a, property):
                    a = a.fget
                try:
                    attrs.append((n, self.value(a, names)))
                except Unfingerprintable:  # a descriptor Numba cannot use anyway (the namedtuple's field getters)
                    attrs.append((n, type(a).__qualname__))
            return ("cls", c.__module__, c.__qualname__, tuple(b.__qualname__ for b in c.__mro__), tuple(attrs))
        finally:
            self.active.discard(key)


def fingerprint(*objs: Any, protect: bool = False) -> str:
    """Hex digest of ``objs`` and everything they reach (see the module docstring).

    Parameters
    ----------
    *objs
        Functions, Numba dispatchers, classes or constants.
    protect
        Also give every reached Numba dispatcher that has a plain Numba cache
        a :class:`DependencyCache` (a user kernel built with ``numba.njit(cache=True)``).

    Raises
    ------
    Unfingerprintable
        If some reachable value is known only by its identity.
    """
    w = _Walker(protect)
    return w.digest(tuple(w.value(o, set()) for o in objs))


def protect(*objs: Any) -> None:
    """Give every Numba dispatcher reachable from ``objs`` a :class:`DependencyCache` (where it has Numba's)."""
    try:
        fingerprint(*objs, protect=True)
    except Unfingerprintable:
        pass


def _importable(cls: type) -> bool:
    obj: Any = sys.modules.get(cls.__module__)
    for part in cls.__qualname__.split("."):
        obj = getattr(obj, part, None)
    return obj is cls


def _portable(sig: Any) -> bool:
    """Whether every class in the Numba types of ``sig`` is found again by name in another process.

    A named tuple made at run time and reachable by no module attribute is
    pickled by value: the copy read back in the next process is another
    class, so the entry would never match, and each process would add one.
    """
    todo = list(sig.args if hasattr(sig, "args") else sig if isinstance(sig, (tuple, list)) else (sig,))
    while todo:
        t = todo.pop()
        cls = getattr(t, "instance_class", None)
        if isinstance(cls, type) and cls is not tuple and not _importable(cls):
            return False
        todo.extend(getattr(t, "types", ()) or ())
        if getattr(t, "dtype", None) is not None and not isinstance(t.dtype, np.dtype):
            todo.append(t.dtype)
    return True


class DependencyCache(FunctionCache):
    """Numba's function cache with the :func:`fingerprint` of the function in its index key.

    A signature holding a class that another process cannot find by name (a
    named tuple made at run time) is compiled, not cached (see ``_portable``).
    Loading or saving never fails the compilation: an unreadable entry or an
    unwritable directory gives a :class:`CacheWarning` and the function is
    compiled (and not saved); a function with an unfingerprintable dependency
    is never loaded or saved.
    """

    def _index_key(self, sig, codegen):
        return super()._index_key(sig, codegen) + (fingerprint(self._py_func),)

    def load_overload(self, sig, target_context):
        if not _portable(sig):
            return None
        try:
            return super().load_overload(sig, target_context)
        except Unfingerprintable:
            return None
        except Exception as exc:  # noqa: BLE001 - a corrupt entry must not stop the compilation
            warnings.warn(f"slidingmode: removed an unreadable Numba cache index of "
                          f"{self._py_func.__qualname__} in {self._cache_path} ({type(exc).__name__}: {exc}); "
                          "compiling it", CacheWarning, stacklevel=2)
            try:  # the next save writes a fresh index
                os.remove(self._cache_file._index_path)
            except OSError:
                pass
            return None

    def save_overload(self, sig, data):
        if not _portable(sig):
            return
        try:
            super().save_overload(sig, data)
        except Unfingerprintable:
            pass
        except Exception as exc:  # noqa: BLE001 - the compiled code is good, only not kept
            warnings.warn(f"slidingmode: could not save the Numba cache of {self._py_func.__qualname__} in "
                          f"{self._cache_path} ({type(exc).__name__}: {exc})", CacheWarning, stacklevel=2)


def njit(*args: Any, cache: bool = False, **flags: Any) -> Any:
    """:func:`numba.njit` whose ``cache=True`` uses :class:`DependencyCache` (same arguments otherwise).

    A function without a source file (typed at a prompt) is compiled without
    an on-disk cache, with a :class:`CacheWarning` (Numba would raise).

    Examples
    --------
    >>> from slidingmode.algorithms._util import spow  # spow calls upow, inlined: both are in its key
    >>> type(spow._cache).__name__, spow(-4.0, 0.5)
    ('DependencyCache', -2.0)
    """
    sigs = None
    if args and not callable(args[0]):
        sigs, args = args[0], args[1:]
        sigs = sigs if isinstance(sigs, list) else [sigs]

    def wrap(fn: Callable) -> Any:
        disp = numba.njit(**flags)(fn)
        if not is_jitted(disp):  # NUMBA_DISABLE_JIT
            return disp
        if cache:
            try:
                disp._cache = DependencyCache(disp.py_func)
            except Exception as exc:  # noqa: BLE001 - e.g. no writable cache location
                warnings.warn(f"slidingmode: {fn.__qualname__} is compiled without an on-disk cache "
                              f"({type(exc).__name__}: {exc})", CacheWarning, stacklevel=3)
        for sig in sigs or ():
            disp.compile(sig)
        return disp

    if args:
        return wrap(args[0])
    return wrap


# -- the named tuples kernels read ---------------------------------------------------------------------------------

_KERNEL_TYPES: dict[tuple[str, tuple[str, ...]], type] = {}
_KT_PREFIX = "_KT_"


def is_field_name(name: Any) -> bool:
    """Whether ``name`` can name a field of a kernel tuple: an identifier, no keyword, no leading underscore.

    >>> is_field_name("K_v"), is_field_name("_k"), is_field_name("lambda")
    (True, False, False)
    """
    return isinstance(name, str) and name.isidentifier() and not name.startswith("_") and not keyword.iskeyword(name)


def kernel_tuple_type(owner: str, names: tuple[str, ...]) -> type:
    """The named-tuple class ``<owner>Kernel`` with fields ``names`` (one class per key, so Numba types agree).

    The class is findable by name in any process (``slidingmode._jit.<qualname>`` rebuilds it), so pickle and
    Numba's on-disk cache recognise signatures that contain it.

    >>> T = kernel_tuple_type("Gain", ("k",))
    >>> T.__name__, T(k=2.0).k, kernel_tuple_type("Gain", ("k",)) is T
    ('GainKernel', 2.0, True)
    >>> import pickle; pickle.loads(pickle.dumps(T)) is T
    True
    """
    key = (owner, tuple(names))
    if key not in _KERNEL_TYPES:
        cls = collections.namedtuple(f"{owner}Kernel", names)
        cls.__qualname__ = _KT_PREFIX + "_".join(f"{len(t)}{t}" for t in (owner, *names))
        cls.__module__ = __name__
        _KERNEL_TYPES[key] = cls
    return _KERNEL_TYPES[key]


def kernel_type_of(name: str) -> type:
    """The class :func:`kernel_tuple_type` qualified ``name`` (``_KT_<len><owner>_<len><field>...``), or
    AttributeError."""
    if name.startswith(_KT_PREFIX):
        rest, tokens = name[len(_KT_PREFIX):], []
        while rest:
            digits = len(rest) - len(rest.lstrip("0123456789"))
            if not digits:
                break
            length = int(rest[:digits])
            tokens.append(rest[digits:digits + length])
            rest = rest[digits + length + 1:]
        if tokens and not rest:
            try:
                cls = kernel_tuple_type(tokens[0], tuple(tokens[1:]))
            except (TypeError, ValueError):  # not field names a named tuple takes
                cls = None
            if cls is not None and cls.__qualname__ == name:
                return cls
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __getattr__(name: str) -> type:
    """A kernel tuple class by its qualified name (how pickle and Numba's cache find it)."""
    return kernel_type_of(name)
