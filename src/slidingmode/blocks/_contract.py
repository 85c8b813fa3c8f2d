"""Checks of a block's kernels against the contract, with errors that show the expected form.

Two levels, both cheap where nothing is wrong:

* :func:`check_kernels` runs when a block is built and when a diagram is
  planned: every kernel is callable, is a static function (not a method that
  would receive the block as its first argument), takes the contract's
  arguments, and does not ``return`` a value (kernels write into ``dx``/``y``;
  a returned derivative would be dropped and the plant frozen). The source is
  parsed once per function.
* :func:`diagnose` runs only after the fused loop failed to compile: it
  compiles each kernel of each block on its own, with the argument types the
  loop gives it, and returns the first failure as a :class:`KernelError`
  naming the block, the kernel, the line and the contract.
"""

from __future__ import annotations

import ast
import inspect
import re
import textwrap
import types
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["KernelError", "check_kernels", "compile_failure", "diagnose", "kernel_roles", "SIGNATURES"]

#: the contract's signature of each kernel role, as the error messages show it
SIGNATURES = {
    ("continuous", "output"): ("output", "(t, x, u, p, y)", "y[0] = x[0]"),
    ("continuous", "deriv"): ("deriv", "(t, x, u, p, dx)", "dx[0] = x[1]\n        dx[1] = -p.k * x[0] + u[0]"),
    ("static", "output"): ("output", "(t, u, p, y)", "y[0] = p.k * u[0]"),
    ("discrete", "update"): ("update", "(x, u, p, tau, y)", "x[0] += tau * u[0]\n        y[0] = x[0]"),
    ("discrete", "output_kernel"): ("output", "(x, p, y)", "y[0] = x[0]"),
    ("discrete", "update_nofeed"): ("update", "(x, u, p, tau)", "x[0] = u[0]"),
}
_DOC = {"continuous": "ContinuousBlock", "static": "StaticBlock", "discrete": "DiscreteBlock"}


class KernelError(TypeError):
    """A block's kernel does not follow the contract (or does not compile); the message says what is expected."""


def _expected(kind: str, role: str) -> str:
    name, sig, body = SIGNATURES[(kind, role)]
    return (f"expected form (it writes into the output array and returns nothing):\n"
            f"    @staticmethod\n    def {name}{sig}:\n        {body}\n"
            f"(see help(slidingmode.blocks.{_DOC[kind]}); slidingmode.check_block(block) runs a block through "
            "both backends, the NumPy one with bounds checks)")


def kernel_roles(block: Any) -> list[tuple[str, str, Any]]:
    """``(attribute, role, kernel)`` of every kernel the engine calls for ``block``."""
    kind = str(getattr(block.kind, "value", block.kind))
    if kind == "continuous":
        return [("output", "output", block.output), ("deriv", "deriv", block.deriv)]
    if kind == "static":
        return [("output", "output", block.output)]
    if kind == "discrete":
        if block.feedthrough:
            return [("update", "update", block.update)]
        return [("output_kernel", "output_kernel", block.output_kernel), ("update", "update_nofeed", block.update)]
    return []


def python_of(fn: Any) -> Any:
    """The Python function behind a Numba dispatcher (``fn`` itself when it is plain Python)."""
    return getattr(fn, "py_func", fn)


def _who(block: Any) -> str:
    return f"{type(block).__name__} '{block.name}'"


_RETURNS: dict[Any, tuple[int, str] | None] = {}


def _returned_value(fn: Callable) -> tuple[int, str] | None:
    """``(line, source)`` of a ``return <value>`` in ``fn``'s own body (not nested functions), else None."""
    if fn in _RETURNS:
        return _RETURNS[fn]
    found = None
    try:
        lines, first = inspect.getsourcelines(fn)
        tree = ast.parse(textwrap.dedent("".join(lines)))
    except (OSError, TypeError, SyntaxError, IndentationError):
        tree = None
    if tree is not None:
        node = next((n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.Lambda))), None)
        if isinstance(node, ast.FunctionDef):
            stack = list(node.body)
            while stack and found is None:
                n = stack.pop(0)
                if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
                    continue
                if isinstance(n, ast.Return) and n.value is not None and not (
                        isinstance(n.value, ast.Constant) and n.value.value is None):
                    found = (first + n.lineno - 1, ast.unparse(n))
                stack.extend(ast.iter_child_nodes(n))
    try:
        _RETURNS[fn] = found
    except TypeError:  # unhashable callable
        pass
    return found


def _arity(fn: Callable) -> int | None:
    """Number of positional parameters (None if the signature is not a plain one: *args, or unknown)."""
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return None
    n = 0
    for prm in sig.parameters.values():
        if prm.kind == prm.VAR_POSITIONAL:
            return None
        if prm.kind in (prm.POSITIONAL_ONLY, prm.POSITIONAL_OR_KEYWORD):
            n += 1
    return n


def check_kernels(block: Any) -> None:
    """Raise :class:`KernelError` if a kernel of ``block`` breaks the contract in a way visible without compiling."""
    kind = str(getattr(block.kind, "value", block.kind))
    for attr, role, k in kernel_roles(block):
        name, sig, _ = SIGNATURES[(kind, role)]
        where = f"{_who(block)}: kernel {attr}"
        if k is None or not callable(k):
            raise KernelError(f"{where} is {k!r}, not a function; {_expected(kind, role)}")
        if isinstance(k, types.MethodType) and k.__self__ is block:
            raise KernelError(f"{where} is a method, so Python passes the block as its first argument; declare "
                              f"it with @staticmethod (or {attr} = staticmethod(fn)); {_expected(kind, role)}")
        fn = python_of(k)
        want = len(sig.strip("()").split(","))
        got = _arity(fn)
        if got is not None and got != want:
            raise KernelError(f"{where} takes {got} argument{'s' if got != 1 else ''}; the contract calls it as "
                              f"{name}{sig} ({want} arguments); {_expected(kind, role)}")
        ret = _returned_value(fn)
        if ret is not None:
            line, text = ret
            raise KernelError(f"{where} returns a value (line {line}: `{text}`); the engine ignores return "
                              f"values, so the result would be lost; {_expected(kind, role)}")


def _arg_values(block: Any, role: str) -> tuple:
    """Arguments of the types the fused loop passes to kernel ``role`` of ``block``."""
    x = np.zeros(len(block.states))
    u = np.zeros(sum(block.inputs.values()))
    y = np.zeros(sum(block.outputs.values()))
    p = block.kernel_params()
    tau = float(getattr(block, "sample_period", 1.0))
    return {"output": (0.0, x, u, p, y) if block.kind == "continuous" else (0.0, u, p, y),
            "deriv": (0.0, x, u, p, np.zeros(len(block.states))),
            "update": (x, u, p, tau, y), "output_kernel": (x, p, y), "update_nofeed": (x, u, p, tau)}[role]


_LINE = re.compile(r'File "([^"]+)", line (\d+)')
_AT = re.compile(r" at (\S+) \((\d+)\)")
_ANSI = re.compile(r"\x1b\[[0-9;]*m")


def _source_line(file: str | None, line: int) -> str:
    import linecache

    return linecache.getline(file or "", line).strip()


def _name_line(fn: Callable, msg: str) -> int | None:
    """The line of the first use of the undefined name a NameError message reports (Numba gives no line)."""
    m = re.search(r"name '(\w+)' is not defined", msg)
    if m is None:
        return None
    try:
        lines, first = inspect.getsourcelines(fn)
        tree = ast.parse(textwrap.dedent("".join(lines)))
    except (OSError, TypeError, SyntaxError, IndentationError):
        return None
    uses = [n.lineno for n in ast.walk(tree) if isinstance(n, ast.Name) and n.id == m.group(1)]
    return first + min(uses) - 1 if uses else None


def compile_failure(fn: Callable, err: Exception) -> str:
    """`` (line N of FILE: `source`):`` and the first lines of Numba's message, for ``fn`` that failed to compile."""
    msg = _ANSI.sub("", str(err))
    file = getattr(getattr(fn, "__code__", None), "co_filename", None)
    hits = [(f, int(n)) for f, n in _LINE.findall(msg) + _AT.findall(msg)]
    line = next((n for f, n in reversed(hits) if f == file), None) or _name_line(fn, msg)
    rows = [r for r in msg.strip().splitlines() if r.strip()]
    head = "\n".join(rows[:5] + [r for r in rows[5:] if r.strip().startswith("During: typing")][:1])
    at = f" (line {line} of {file}: `{_source_line(file, line)}`)" if line else ""
    return f"{at}:\n{textwrap.indent(head, '    ')}"


def diagnose(blocks: Any) -> KernelError | None:
    """Compile each kernel of each block on its own with the loop's argument types; the first failure, or None.

    A block may diagnose itself first: a ``diagnose()`` method returning a :class:`KernelError` or None (a
    :class:`~slidingmode.blocks.FunctionPlant` compiles the user's ``f`` and ``h``, which its kernels call).
    """
    import numba

    for block in blocks:
        own = getattr(block, "diagnose", None)
        found = own() if callable(own) else None
        if found is not None:
            return found
        kind = str(getattr(block.kind, "value", block.kind))
        for attr, role, k in kernel_roles(block):
            fn = python_of(k)
            try:
                args = _arg_values(block, role)
                types_ = tuple(numba.typeof(a) for a in args)
                disp = numba.njit(error_model="numpy")(fn)
                disp.compile(types_)
                rtype = disp.overloads[types_].signature.return_type
            except Exception as err:  # noqa: BLE001 - any failure is reported with the block and the kernel
                return KernelError(f"{_who(block)}: kernel {attr} does not compile{compile_failure(fn, err)}"
                                   f"\nKernels are compiled by Numba in nopython mode (numbers, NumPy arrays, math; "
                                   f"no Python objects); {_expected(kind, role)}")
            if rtype != numba.types.none:
                return KernelError(f"{_who(block)}: kernel {attr} returns a value of type {rtype}; the engine "
                                   f"ignores return values; {_expected(kind, role)}")
    return None
