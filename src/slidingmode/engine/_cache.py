"""On-disk cache of the generated fused loops: compiled once per machine, not once per process.

The fused loop is Python source generated per diagram structure
(:func:`slidingmode.engine._codegen.generate_source`). Executed from a
string, Numba could not cache it, so every new process paid the full
compile. Here the source is written to a real file whose name is a hash of

- the generated source,
- the :func:`~slidingmode._jit.fingerprint` of every object the loop's
  namespace holds (the block kernels ``K<i>_<j>``, the parameter tuple
  classes ``KT<i>``, the engine helpers) and so, transitively, of every
  kernel and helper they call or inline, and
- the Python, NumPy, Numba and llvmlite versions;

it is imported as a module whose namespace holds those objects, and its run
functions are compiled with ``cache=True`` (a
:class:`~slidingmode._jit.DependencyCache`). An edit of any kernel gives
another file name, hence a fresh compile; an unchanged structure in a new
process loads the machine code Numba saved next to the file. The file is a
real module, so tracebacks show the generated lines.

Where: ``$SLIDINGMODE_CACHE_DIR``, else ``$XDG_CACHE_HOME/slidingmode``, else
``~/.cache/slidingmode`` (loops in ``loops/``, Numba's data in
``loops/__pycache__`` unless ``NUMBA_CACHE_DIR`` is set). Off:
``SLIDINGMODE_NO_CACHE=1`` or :func:`set_cache`. An unwritable directory,
an unreadable or foreign file, or a namespace object without a reproducible
description falls back to compiling in memory (with a
:class:`~slidingmode._jit.CacheWarning` for the first two).
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
import types
import warnings
from pathlib import Path

from slidingmode._jit import CacheWarning, Unfingerprintable, fingerprint, protect, versions

__all__ = ["cache_dir", "set_cache", "load_loop", "STATS"]

#: What :func:`load_loop` did in this process: loop files written, files reused, loops kept in memory only;
#: C loops (:mod:`._cloop`) built and taken from the cache.
STATS = {"written": 0, "reused": 0, "memory": 0, "c_built": 0, "c_reused": 0}

_HEADER = "# Fused slidingmode loop, generated; named by a hash of its source and of every kernel it calls.\n" \
          "# Safe to delete (the cache is rebuilt on demand).\n"

_SETTING: dict[str, object] = {"enabled": None, "directory": None}


def set_cache(enabled: bool | None = True, directory: str | os.PathLike | None = None) -> None:
    """Switch the on-disk loop cache for this process.

    Parameters
    ----------
    enabled
        ``False`` compiles every loop in memory; ``True`` uses the cache even
        if ``SLIDINGMODE_NO_CACHE`` is set; ``None`` follows the environment.
    directory
        Cache root instead of the environment's (``None``: the environment's).

    Examples
    --------
    >>> from slidingmode.engine import cache_dir, set_cache
    >>> set_cache(False); cache_dir() is None
    True
    >>> set_cache(None)
    """
    _SETTING["enabled"] = enabled
    _SETTING["directory"] = None if directory is None else Path(directory)


def cache_dir() -> Path | None:
    """Root directory of the on-disk loop cache, or ``None`` when the cache is off (see the module docstring)."""
    enabled = _SETTING["enabled"]
    if enabled is None:
        enabled = os.environ.get("SLIDINGMODE_NO_CACHE", "").strip().lower() in ("", "0", "false", "no")
    if not enabled:
        return None
    if _SETTING["directory"] is not None:
        return _SETTING["directory"]
    if os.environ.get("SLIDINGMODE_CACHE_DIR"):
        return Path(os.environ["SLIDINGMODE_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "slidingmode"


def _key(source: str, namespace: dict) -> str:
    h = hashlib.sha256()
    h.update(repr(versions()).encode())
    h.update(source.encode())
    names = sorted(namespace)
    h.update(repr(names).encode())
    h.update(fingerprint(*(namespace[n] for n in names)).encode())
    return h.hexdigest()[:32]


def _write(path: Path, text: str) -> None:
    """Write atomically (another process may read or write the same file at the same time)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def _in_memory(source: str, namespace: dict) -> tuple[dict, bool]:
    STATS["memory"] += 1
    ns = dict(namespace)
    name = hashlib.sha256(source.encode()).hexdigest()[:12]
    exec(compile(source, f"<slidingmode fused loop {name}>", "exec"), ns)  # noqa: S102 - our generated code
    return ns, False


def load_loop(source: str, namespace: dict) -> tuple[dict, bool]:
    """Execute the generated loop ``source`` with ``namespace`` as its globals.

    Returns
    -------
    ns : dict
        The module namespace: ``namespace`` plus the functions ``source`` defines.
    cached : bool
        Whether ``ns`` is a file in the cache (then its functions may be
        compiled with ``cache=True``); ``False``: executed in memory.
    """
    protect(*namespace.values())  # kernels built with numba.njit(cache=True) must not load stale code either
    root = cache_dir()
    if root is None:
        return _in_memory(source, namespace)
    try:
        key = _key(source, namespace)
    except Unfingerprintable:  # some namespace object is known by identity only: nothing to name a file by
        return _in_memory(source, namespace)
    text = _HEADER + source
    path = root / "loops" / f"loop_{key}.py"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            current = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            current = None
        except (OSError, UnicodeDecodeError):
            current = ""
        if current != text:
            if current is not None:
                warnings.warn(f"slidingmode: replaced the damaged cached loop {path}", CacheWarning, stacklevel=3)
            _write(path, text)
            STATS["written"] += 1
        else:
            STATS["reused"] += 1
        modname = f"slidingmode_loop_{key}"
        mod = types.ModuleType(modname)
        mod.__file__ = str(path)
        mod.__dict__.update(namespace)
        # compiled from the text just compared with the file (no .pyc that could lag behind it)
        exec(compile(text, str(path), "exec"), mod.__dict__)  # noqa: S102 - our generated code
    except Exception as exc:  # noqa: BLE001 - any cache trouble: compile in memory, correct and only slower
        warnings.warn(f"slidingmode: the loop cache in {root} is unusable ({type(exc).__name__}: {exc}); "
                      "compiling in memory", CacheWarning, stacklevel=3)
        return _in_memory(source, namespace)
    sys.modules[modname] = mod  # Numba rebuilds cached code against the module of the functions
    return mod.__dict__, True
