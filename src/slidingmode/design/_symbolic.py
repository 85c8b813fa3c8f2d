"""A plant's kernels run on SymPy symbols: f(t, x, u, p) and h(t, x, u, p) without retyping the equations."""

from __future__ import annotations

import builtins
import dataclasses
import math
import types
from typing import Any

import numpy as np

from slidingmode.blocks._base import ContinuousBlock

__all__ = ["SymbolicModel", "symbolic_model"]


def _sympy():
    try:
        import sympy
    except ImportError:  # pragma: no cover - exercised only without the extra
        raise ImportError("slidingmode.design needs SymPy: pip install 'slidingmode[design]'") from None
    return sympy


def _math_shim(sp) -> types.SimpleNamespace:
    """``math`` and ``numpy`` functions a kernel may call, mapped to their SymPy counterparts."""
    names = {"sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "exp": sp.exp, "log": sp.log, "sqrt": sp.sqrt,
             "atan": sp.atan, "atan2": sp.atan2, "asin": sp.asin, "acos": sp.acos, "sinh": sp.sinh,
             "cosh": sp.cosh, "tanh": sp.tanh, "fabs": sp.Abs, "abs": sp.Abs, "sign": sp.sign,
             "copysign": lambda a, b: sp.Abs(a) * sp.sign(b), "pow": sp.Pow, "power": sp.Pow,
             "pi": sp.pi, "e": sp.E, "hypot": lambda a, b: sp.sqrt(a * a + b * b)}
    return types.SimpleNamespace(**names)


def _symbolic(fn: Any, sp, shim, seen: dict) -> Any:
    """``fn``'s Python source with ``math``/``numpy`` and the jitted helpers it calls swapped for symbolic ones."""
    py = getattr(fn, "py_func", fn)
    if py in seen:
        return seen[py]
    if not isinstance(py, types.FunctionType):
        return fn
    g = dict(py.__globals__)
    by_value = {getattr(math, k): getattr(shim, k) for k in vars(shim) if callable(getattr(math, k, None))}
    for name in py.__code__.co_names:
        v = g.get(name, getattr(builtins, name, None))
        if v is math or v is np:
            g[name] = shim
        elif name == "abs":
            g[name] = sp.Abs
        elif callable(v) and _hashable(v) and v in by_value:
            g[name] = by_value[v]
        elif hasattr(v, "py_func") or (isinstance(v, types.FunctionType) and v.__module__.startswith("slidingmode")):
            g[name] = _symbolic(v, sp, shim, seen)
    out = types.FunctionType(py.__code__, g, py.__name__, py.__defaults__, py.__closure__)
    seen[py] = out
    return out


def _hashable(v: Any) -> bool:
    try:
        hash(v)
    except TypeError:
        return False
    return True


@dataclasses.dataclass(frozen=True)
class SymbolicModel:
    """A plant's equations as SymPy expressions, traced from its kernels (the equations of the docs' model pages,
    written once).

    Attributes
    ----------
    t : sympy.Symbol
    x, u : tuple of sympy.Symbol
        States (named after the block's states) and inputs (``<port>`` or ``<port>_<j>``).
    p : named tuple
        The kernel parameters as symbols (scalars) or object arrays of symbols (arrays), the same
        names the kernels read (``p.X_q``).
    f : sympy.Matrix
        ``dx/dt = f(t, x, u, p)`` (the ``deriv`` kernel).
    h : sympy.Matrix
        The outputs ``y = h(t, x, u, p)`` (the ``output`` kernel), in port order.
    outputs : dict
        Output port name -> the rows of ``h`` it occupies.
    """

    t: Any
    x: tuple
    u: tuple
    p: Any
    f: Any
    h: Any
    outputs: dict
    block: ContinuousBlock

    def param_values(self, params: Any = None) -> dict:
        """``{symbol: value}`` of the block's kernel parameters (default: its own)."""
        kp = self.block.kernel_params(params)
        out = {}
        for sym, val in zip(self.p, kp):
            if isinstance(sym, np.ndarray):
                out.update(zip(sym.ravel().tolist(), np.ravel(val).tolist()))
            else:
                out[sym] = float(val)
        return out


def symbolic_model(plant: ContinuousBlock) -> SymbolicModel:
    """Trace ``plant.deriv`` and ``plant.output`` on SymPy symbols.

    The kernels' own Python source runs with symbols for t, x, u and p
    (``math``/NumPy calls mapped to SymPy), so the symbolic and the compiled
    forms are one text. A kernel that branches on a state or parameter value
    cannot be traced and raises a ``TypeError`` saying so.

    Examples
    --------
    >>> from slidingmode.plants import IntegratorChain
    >>> m = symbolic_model(IntegratorChain("chain", 2))
    >>> m.f.T, m.h.T
    (Matrix([[s1, u]]), Matrix([[s0, s1]]))
    """
    sp = _sympy()
    if not isinstance(plant, ContinuousBlock):
        raise TypeError(f"symbolic_model: expected a plant (ContinuousBlock), got {type(plant).__name__}")
    shim, seen = _math_shim(sp), {}
    t = sp.Symbol("t", real=True)
    x = np.array([sp.Symbol(s, real=True) for s in plant.states] or [], dtype=object)
    u_names = [port if w == 1 else f"{port}_{j}" for port, w in plant.inputs.items() for j in range(w)]
    u = np.array([sp.Symbol(n, real=True) for n in u_names] or [], dtype=object)
    p_syms = []
    for name, shape in plant.layout:
        if not shape:
            p_syms.append(sp.Symbol(name, real=True))
        else:
            flat = [sp.Symbol(f"{name}_{'_'.join(map(str, idx))}", real=True) for idx in np.ndindex(*shape)]
            p_syms.append(np.array(flat, dtype=object).reshape(shape))
    p = plant.kernel_type(*p_syms)
    dx = np.zeros(len(plant.states), dtype=object)
    y = np.zeros(sum(plant.outputs.values()), dtype=object)
    try:
        _symbolic(plant.deriv, sp, shim, seen)(t, x, u, p, dx)
        _symbolic(plant.output, sp, shim, seen)(t, x, u, p, y)
    except TypeError as err:
        if "truth value" in str(err) or "relational" in str(err).lower():
            raise TypeError(f"symbolic_model: a kernel of {type(plant).__name__} '{plant.name}' branches on a "
                            f"symbolic value ({err}); write the branch with a smooth expression or give the "
                            "plant a symbolic form") from None
        raise
    rows, at = {}, 0
    for port, w in plant.outputs.items():
        rows[port] = list(range(at, at + w))
        at += w
    return SymbolicModel(t, tuple(x), tuple(u), p, sp.Matrix(list(dx)), sp.Matrix(list(y)), rows, plant)
