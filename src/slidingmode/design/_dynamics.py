"""Relative degree, Lie derivatives and the sliding dynamics σ^(r) = h + m u (eqs. 18.6–18.7).

For the input-affine model ``x' = f(x) + g(x) u`` and a sliding variable ``σ(t, x)``
(eq. 18.6) the total derivatives along the uncontrolled flow are the Lie derivatives
``L_f^k σ``; the control first appears in the r-th one (eq. 18.7)::

    σ^(k) = L_f^k σ                   (k < r, because L_g L_f^(k-1) σ ≡ 0)
    σ^(r) = L_f^r σ + (L_g L_f^(r-1) σ) u = h(t, x) + m(t, x) u

The gain conditions (18.8) bound ``|h| <= C`` and ``0 < K_m <= m <= K_M`` over a region
(:func:`slidingmode.design.bounds`).
"""

from __future__ import annotations

import dataclasses
import math
import random
import warnings
from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Any

import numpy as np

from slidingmode.design._parse import parse_expression
from slidingmode.design._symbolic import SymbolicModel, _sympy, symbolic_model

__all__ = ["DesignWarning", "lie_derivative", "relative_degree", "SlidingDynamics", "SlidingFunctions",
           "sliding_dynamics", "from_plant"]


class DesignWarning(UserWarning):
    """A design result that holds only with a caveat (m changes sign, an input reaches σ early, ...)."""


# -- zero tests ---------------------------------------------------------------------------------------------------

_ZERO_POINTS = 6  # random points at which an expression must vanish to count as identically zero
_ZERO_DIGITS = 40  # working precision of those evaluations


def _is_zero(sp, expr) -> bool:
    """Whether ``expr`` vanishes identically in all its free symbols.

    Exact zeros are recognised structurally. Otherwise the expression is evaluated
    in 40-digit arithmetic at random real points (each symbol drawn from [0.3, 1.7]
    and a random sign); an analytic function that vanishes at random points of an
    open set vanishes identically (with probability one), and a single clearly nonzero
    value proves it is not zero. Float constants of the traced kernels (``2.0*H``)
    make purely symbolic simplification unreliable, hence the numbers.
    """
    expr = sp.sympify(expr)
    if expr == 0 or expr.is_zero is True:
        return True
    syms = sorted(expr.free_symbols, key=lambda s: s.name)
    rng = random.Random(12345)
    found = 0
    for _ in range(8 * _ZERO_POINTS):
        point = {s: sp.Float(rng.choice((-1, 1)) * rng.uniform(0.3, 1.7), _ZERO_DIGITS) for s in syms}
        try:
            v = complex(expr.evalf(_ZERO_DIGITS, subs=point))
        except (TypeError, ValueError, ZeroDivisionError):
            continue
        if not (math.isfinite(v.real) and math.isfinite(v.imag)):
            continue
        if abs(v) > 1e-25:
            return False
        found += 1
        if found >= _ZERO_POINTS:
            return True
    raise ValueError(f"cannot decide whether {expr} vanishes identically: it is not finite at random points")


# -- Lie derivatives and relative degree --------------------------------------------------------------------------

def _as_column(sp, v, name: str, n: int):
    M = sp.Matrix(v)
    if M.shape[0] != n and M.shape[1] == n and M.shape[0] == 1:
        M = M.T
    if M.shape[0] != n:
        raise ValueError(f"{name}: expected {n} rows (one per state), got shape {M.shape}")
    return M


def _states(sp, x) -> tuple:
    xs = tuple(x)
    if not xs or not all(isinstance(s, sp.Symbol) for s in xs):
        raise TypeError(f"x: expected a non-empty sequence of SymPy symbols, got {x!r}")
    if len(set(xs)) != len(xs):
        raise ValueError(f"x: repeated state symbols in {xs}")
    return xs


def _scalar(sp, h, name: str):
    if isinstance(h, sp.MatrixBase):
        if h.shape != (1, 1):
            raise ValueError(f"{name}: expected a scalar expression, got a matrix of shape {h.shape}")
        h = h[0, 0]
    if isinstance(h, str):
        raise TypeError(f"{name}: expected a SymPy expression or a number, got the text {h!r} (texts are parsed "
                        "only where the names are known: from_plant(plant, sigma='...'))")
    return sp.sympify(h, strict=True)


def lie_derivative(h: Any, f: Any, x: Sequence[Any], k: int = 1, *, t: Any = None) -> Any:
    """The k-th Lie derivative ``L_f^k h = ∇(L_f^(k-1) h)·f`` (plus ``∂/∂t`` when ``t`` is given).

    Parameters
    ----------
    h : sympy.Expr
        Scalar function of the states ``x`` (and of ``t``, parameters).
    f : sympy.Matrix
        Vector field, one row per state.
    x : sequence of sympy.Symbol
        The states.
    k : int
        Order, ``k >= 0`` (``L_f^0 h = h``).
    t : sympy.Symbol, optional
        Time: with it, each step is the total derivative ``∂h/∂t + ∇h·f`` (eq. 18.7 for σ(t, x)).

    Examples
    --------
    >>> import sympy as sp
    >>> x1, x2 = sp.symbols("x1 x2")
    >>> lie_derivative(x1, sp.Matrix([x2, -sp.sin(x1)]), [x1, x2], 2)
    -sin(x1)
    """
    sp = _sympy()
    xs = _states(sp, x)
    F = _as_column(sp, f, "f", len(xs))
    if isinstance(k, bool) or not isinstance(k, int) or k < 0:
        raise ValueError(f"lie_derivative: k={k!r} must be an integer >= 0")
    out = _scalar(sp, h, "h")
    for _ in range(k):
        out = _step(sp, out, F, xs, t)
    return out


def _step(sp, e, F, xs, t):
    d = sum((sp.diff(e, xi) * F[i] for i, xi in enumerate(xs)), sp.Integer(0))
    if t is not None:
        d += sp.diff(e, t)
    return d


def _split_at(at: Mapping | None, xs: tuple, t, symbols: set) -> tuple[dict, dict]:
    """``at`` -> (state values, parameter values); keys are symbols or their names."""
    if at is None:
        return {}, {}
    if not isinstance(at, Mapping):
        raise TypeError(f"at: expected a mapping {{symbol: value}}, got {type(at).__name__}")
    names = {s.name: s for s in symbols | set(xs)}
    states, params = {}, {}
    for key, value in at.items():
        sym = names.get(key) if isinstance(key, str) else key
        if sym is None:
            raise KeyError(f"at: {key!r} names no symbol of the model (states {[s.name for s in xs]}, "
                           f"parameters {sorted(n for n in names if n not in {s.name for s in xs})})")
        (states if sym in xs or sym == t else params)[sym] = value
    return states, params


def _psi(sp, e, G, j, xs):
    """``L_(g_j) e = ∇e·g_j``."""
    return sum((sp.diff(e, xi) * G[i, j] for i, xi in enumerate(xs)), sp.Integer(0))


def _fmt_point(point: Mapping) -> str:
    return "{" + ", ".join(f"{getattr(k, 'name', k)}: {v:g}" if isinstance(v, (int, float)) else
                           f"{getattr(k, 'name', k)}: {v}" for k, v in point.items()) + "}"


def relative_degree(f: Any, g: Any, h: Any, x: Sequence[Any], *, at: Mapping | None = None,
                    t: Any = None) -> int | tuple[int | None, ...]:
    """Relative degree of ``y = h(x)`` for ``x' = f(x) + g(x) u`` (eq. 18.6).

    The generic relative degree is the first k with ``L_g L_f^(k-1) h`` not identically
    zero [Isidori, *Nonlinear Control Systems*, 1995, §1.2]. At a point ``x0`` it is r when
    ``L_g L_f^(k-1) h ≡ 0`` near ``x0`` for k < r and ``L_g L_f^(r-1) h(x0) ≠ 0``; it does
    not exist where ``L_g L_f^(r-1) h`` vanishes at ``x0`` but not identically.

    Parameters
    ----------
    f : sympy.Matrix (n, 1)
        Drift; symbols other than ``x`` (and ``t``) are parameters.
    g : sympy.Matrix (n, m)
        Input vector field(s), one column per input.
    h : sympy.Expr
        Output (the sliding variable σ).
    x : sequence of sympy.Symbol
        The n states.
    at : mapping, optional
        ``{symbol: value}``: states (the point ``x0``) and/or parameters. Parameter values fix
        the system, whose relative degree can differ from the generic one (a coupling that
        vanishes); state values ask for the relative degree at that state.
    t : sympy.Symbol, optional
        Time, for a time-varying ``h`` (total derivatives).

    Returns
    -------
    int or tuple
        r for a single input; for several columns of ``g`` the vector relative degree, one entry
        per input (``None`` for an input that does not reach ``h`` within n derivatives).

    Raises
    ------
    ValueError
        Where the relative degree is not defined: no input reaches ``h`` within n derivatives
        (then it never does), or ``L_g L_f^(r-1) h`` vanishes at the point ``at``.

    Examples
    --------
    >>> import sympy as sp
    >>> x1, x2, x3, eps = sp.symbols("x1 x2 x3 eps")
    >>> f, g = sp.Matrix([x2, x3, 0]), sp.Matrix([eps, 0, 1])
    >>> relative_degree(f, g, x1, [x1, x2, x3]), relative_degree(f, g, x1, [x1, x2, x3], at={eps: 0})
    (1, 3)
    """
    sp = _sympy()
    xs = _states(sp, x)
    n = len(xs)
    F = _as_column(sp, f, "f", n)
    G = sp.Matrix(g)
    if G.shape[0] != n and G.shape == (1, n):
        G = G.T
    if G.shape[0] != n:
        raise ValueError(f"g: expected {n} rows (one per state), got shape {G.shape}")
    degrees, _, _ = _relative_degree(sp, F, G, _scalar(sp, h, "h"), xs, t, at)
    return degrees[0] if G.shape[1] == 1 else tuple(degrees)


def _relative_degree(sp, F, G, H, xs, t, at):
    """Degrees per column of G, with the Lie derivatives L_f^k H (k <= n) and ψ_jk = L_(g_j) L_f^(k-1) H."""
    n = len(xs)
    symbols = set().union(F.free_symbols, G.free_symbols, H.free_symbols)
    state_at, param_at = _split_at(at, xs, t, symbols)
    ncol = G.shape[1]
    degrees: list[int | None] = [None] * ncol
    lf, psi = [H], [[None] for _ in range(ncol)]
    for k in range(1, n + 1):  # lazily: stop once every input has appeared (L_f^n of a big model is huge)
        for j in range(ncol):
            psi[j].append(_psi(sp, lf[k - 1], G, j, xs) if degrees[j] is None else None)
            if degrees[j] is None:
                e = psi[j][k].subs(param_at) if param_at else psi[j][k]
                if not _is_zero(sp, e):
                    degrees[j] = k
        if all(d is not None for d in degrees) or k == n:
            break
        lf.append(_step(sp, lf[-1], F, xs, t))
    for j, r in enumerate(degrees):
        if r is not None and state_at:
            val = psi[j][r].subs(param_at).subs(state_at)
            if _is_zero(sp, val):
                raise ValueError(
                    f"relative_degree: not defined at {_fmt_point(at)}" +
                    (f" for input {j}" if ncol > 1 else "") +
                    f": L_g L_f^{r - 1} h vanishes there but not identically nearby (generic r = {r})")
    if all(r is None for r in degrees):
        where = f" at {_fmt_point(param_at)}" if param_at else ""
        raise ValueError(f"relative_degree: not defined{where}: L_g L_f^(k-1) h ≡ 0 for k = 1..{n} (n = {n} "
                         "states), so the input never reaches h")
    return degrees, lf, psi


# -- the sliding dynamics -----------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True, eq=False)
class SlidingDynamics:
    """σ, its derivatives and ``σ^(r) = h + m u`` (eq. 18.7) of an input-affine model.

    Attributes
    ----------
    r : int
        Relative degree of σ with respect to ``u``.
    lie : tuple of sympy.Expr
        ``(σ, σ', ..., σ^(r-1))`` as functions of (t, x): the Lie derivatives ``L_f^k σ``.
    h, m : sympy.Expr
        ``h = σ^(r)|_(u=0) = L_f^r σ`` and ``m = ∂σ^(r)/∂u = L_g L_f^(r-1) σ`` (eq. 18.7).
    sigma : sympy.Expr
    x : tuple of sympy.Symbol
        States.
    u : sympy.Symbol
        The input (``from_plant``: the deviation from ``u_ff``).
    t : sympy.Symbol or None
        Time, if σ or f may depend on it.
    f, g : sympy.Matrix
        Drift and input column of the model ``x' = f + g u``.
    params : tuple of sympy.Symbol
        Every other symbol of ``lie``, ``h``, ``m`` (parameters, and other inputs held constant),
        sorted by name: the order of :class:`SlidingFunctions`' parameter vector.
    values : Mapping
        Default values ``{symbol: float}`` of (some of) ``params`` (a plant's own parameters).
    input_degrees : Mapping
        ``{input name: relative degree or None}`` of every input of the model (``from_plant``).
    u_ff : float
        Feed-forward about which ``u`` is counted: the plant input is ``u_ff + u``.
    """

    r: int
    lie: tuple
    h: Any
    m: Any
    sigma: Any
    x: tuple
    u: Any
    t: Any
    f: Any
    g: Any
    params: tuple
    values: Mapping
    input_degrees: Mapping = dataclasses.field(default_factory=lambda: MappingProxyType({}))
    u_ff: float = 0.0

    def sigma_r(self) -> Any:
        """``σ^(r) = h + m u`` as one expression."""
        return self.h + self.m * self.u

    def param_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.params)

    def lambdify(self, backend: str = "numpy") -> SlidingFunctions:
        """Fast numerical ``σ..σ^(r-1)``, ``h`` and ``m`` (see :class:`SlidingFunctions`).

        Parameters
        ----------
        backend : {"numpy", "numba"}
            ``"numpy"``: vectorised NumPy expressions; ``"numba"``: the same expressions
            compiled scalar by Numba and run in a parallel loop (worth it for large batches).

        Examples
        --------
        >>> import sympy as sp
        >>> x1, x2 = sp.symbols("x1 x2")
        >>> dyn = sliding_dynamics(sp.Matrix([x2, -sp.sin(x1)]), sp.Matrix([0, 2]), x1, [x1, x2])
        >>> fn = dyn.lambdify()
        >>> fn.h([[0.5, 0.0]]).round(6).tolist(), fn.m([[0.5, 0.0]]).tolist()
        ([-0.479426], [2.0])
        """
        return SlidingFunctions(self, backend)


def _free_params(sp, exprs, xs, t, u) -> tuple:
    syms = set()
    for e in exprs:
        syms |= sp.sympify(e).free_symbols
    syms -= set(xs) | {u}
    if t is not None:
        syms.discard(t)
    return tuple(sorted(syms, key=lambda s: s.name))


def sliding_dynamics(f: Any, g: Any, sigma: Any, x: Sequence[Any], *, t: Any = None, u: Any = None,
                     at: Mapping | None = None, values: Mapping | None = None) -> SlidingDynamics:
    """``σ, σ', ..., σ^(r-1)`` and ``σ^(r) = h + m u`` (eq. 18.7) for ``x' = f + g u``, ``σ = σ(t, x)``.

    Parameters
    ----------
    f : sympy.Matrix (n, 1)
        Drift.
    g : sympy.Matrix (n, 1)
        Input column (one input; hold other inputs in ``f`` as symbols).
    sigma : sympy.Expr
        Sliding variable (eq. 18.10), a function of ``x`` (and ``t``).
    x : sequence of sympy.Symbol
    t : sympy.Symbol, optional
        Time, when σ or f depend on it.
    u : sympy.Symbol, optional
        The input's symbol in :meth:`SlidingDynamics.sigma_r` (default ``u``).
    at : mapping, optional
        Parameter values at which the relative degree is determined (as :func:`relative_degree`);
        the expressions keep their symbols.
    values : mapping, optional
        Default numerical values of parameters ``{symbol or name: value}``.

    Returns
    -------
    SlidingDynamics

    Examples
    --------
    >>> import sympy as sp
    >>> x1, x2, x3, a = sp.symbols("x1 x2 x3 a")
    >>> dyn = sliding_dynamics(sp.Matrix([x2, x3, -a * x3]), sp.Matrix([0, 0, 1 + x1**2]), x1, [x1, x2, x3])
    >>> dyn.r, dyn.lie, dyn.h, dyn.m
    (3, (x1, x2, x3), -a*x3, x1**2 + 1)
    """
    sp = _sympy()
    xs = _states(sp, x)
    n = len(xs)
    F = _as_column(sp, f, "f", n)
    G = sp.Matrix(g)
    if G.shape == (1, n) and n != 1:
        G = G.T
    if G.shape != (n, 1):
        raise ValueError(f"sliding_dynamics: g must be one column of {n} rows (one input), got shape {G.shape}; "
                         "pick a column and hold the other inputs in f as symbols")
    S = _scalar(sp, sigma, "sigma")
    u = sp.Symbol("u", real=True) if u is None else u
    (r,), lf, psi = _relative_degree(sp, F, G, S, xs, t, at)
    lf.append(_step(sp, lf[r - 1], F, xs, t))  # L_f^r σ (the chain stopped at L_f^(r-1))
    h, m = lf[r], psi[0][r]
    params = _free_params(sp, lf[: r + 1] + [m], xs, t, u)
    vals = {}
    model_syms = (F.free_symbols | G.free_symbols | S.free_symbols) - set(xs) - {t, u}
    known = {s.name: s for s in model_syms}
    for k, v in dict(values or {}).items():
        sym = known.get(k) if isinstance(k, str) else k
        if sym not in model_syms:
            raise KeyError(f"sliding_dynamics: values names {k!r}, which is no parameter of f, g or sigma; "
                           f"parameters: {sorted(known)}")
        if sym in params:  # the others do not appear in h or m
            vals[sym] = float(v)
    return SlidingDynamics(r=r, lie=tuple(lf[:r]), h=h, m=m, sigma=S, x=xs, u=u, t=t, f=F, g=G, params=params,
                           values=MappingProxyType(vals))


# -- from a library plant -----------------------------------------------------------------------------------------

def _namespace(model: SymbolicModel) -> dict:
    """Names a σ text may use: states, parameters, ``t`` and output ports (``port`` or ``port_j``)."""
    ns: dict = {}
    for p in model.p:
        for s in (np.ravel(p).tolist() if isinstance(p, np.ndarray) else [p]):
            ns[s.name] = s
    for port, rows in model.outputs.items():
        for j, row in enumerate(rows):
            ns[port if len(rows) == 1 else f"{port}_{j}"] = model.h[row]
    for s in model.u:
        ns[s.name] = s
    ns["t"] = model.t
    for s in model.x:  # states win over an output port of the same name (δ is both)
        ns[s.name] = s
    return ns


def _sigma_of(sp, model: SymbolicModel, sigma: Any):
    ns = _namespace(model)
    if callable(sigma) and not isinstance(sigma, sp.Basic):
        sigma = sigma(model)
    if isinstance(sigma, str):  # parsed, never evaluated: only the plant's names, numbers and functions
        expr = parse_expression(sp, sigma, {k: v for k, v in ns.items() if isinstance(v, sp.Basic)},
                                what="from_plant: sigma")
    else:
        expr = _scalar(sp, sigma, "sigma")
        expr = expr.xreplace({s: ns[s.name] for s in expr.free_symbols if s.name in ns})
    unknown = sorted(s.name for s in expr.free_symbols if s.name not in ns)
    if unknown:
        outs = [k for k in ns if k not in {s.name for s in model.x} and isinstance(ns[k], sp.Basic)
                and not isinstance(ns[k], sp.Symbol)]
        raise ValueError(f"from_plant: sigma uses unknown names {unknown}; states {[s.name for s in model.x]}, "
                         f"outputs {outs}, parameters and t")
    if expr.free_symbols & set(model.u):
        raise ValueError(f"from_plant: sigma={expr} depends on the input directly (relative degree 0); "
                         "sliding-mode design needs r >= 1")
    return expr


def from_plant(plant: Any, sigma: Any, input: str | None = None, *, u_ff: float = 0.0,
               values: Mapping[str, float] | None = None) -> SlidingDynamics:
    """:func:`sliding_dynamics` of a library plant, from its own kernels (:func:`symbolic_model`).

    Parameters
    ----------
    plant : ContinuousBlock or SymbolicModel
        The plant (any block whose kernels trace on SymPy: SMIB3, MultiMachine, IntegratorChain, ...).
    sigma : str, sympy.Expr or callable
        The sliding variable: a text in the plant's names (``"delta - 0.744"``; states,
        parameters, ``t`` and output ports ``port`` / ``port_j``), an expression in symbols of
        those names, or ``callable(model) -> expr``.
    input : str, optional
        The control input: a port of width 1 or ``port_j`` (0-based) of a wider one; default the
        plant's only input. The other inputs stay as symbols (constant parameters; give their
        values or ranges to :func:`bounds`).
    u_ff : float
        Feed-forward: the plant input is ``u_ff + u``, so ``h = σ^(r)`` at ``u = u_ff`` (the
        controller's ``u_ff``, e.g. the equilibrium field voltage).
    values : mapping, optional
        Default values by name for other symbols (other inputs), added to the plant's parameters.

    Returns
    -------
    SlidingDynamics
        ``.values`` holds the plant's parameter values; the relative degree is the one at those
        values (which can differ from the generic one, e.g. during a bolted fault).

    Warns
    -----
    DesignWarning
        When another input reaches σ in fewer derivatives than ``input``: it is held constant
        here, but its derivatives would enter σ^(r).

    Examples
    --------
    >>> from slidingmode.plants import SMIB3
    >>> dyn = from_plant(SMIB3("g"), sigma="delta - 0.744", input="Efd")
    >>> dyn.r, dyn.lie[1]
    (3, omega - omega_s)
    """
    sp = _sympy()
    model = plant if isinstance(plant, SymbolicModel) else symbolic_model(plant)
    names = [s.name for s in model.u]
    if not names:
        raise ValueError(f"from_plant: {type(model.block).__name__} '{model.block.name}' has no input")
    if input is None:
        if len(names) != 1:
            raise ValueError(f"from_plant: {type(model.block).__name__} has inputs {names}; pass input=")
        input = names[0]
    if input not in names:
        raise ValueError(f"from_plant: input={input!r} is not an input of {type(model.block).__name__}; "
                         f"inputs: {names}")
    if not isinstance(u_ff, (int, float)) or isinstance(u_ff, bool) or not math.isfinite(u_ff):
        raise ValueError(f"from_plant: u_ff={u_ff!r} must be a finite number")
    S = _sigma_of(sp, model, sigma)
    uj = model.u[names.index(input)]
    v = sp.Symbol(f"{input}_dev", real=True) if u_ff else uj  # the plant input is u_ff + v
    full = model.f.xreplace({uj: u_ff + v}) if u_ff else model.f
    G = full.diff(v)
    if any(not _is_zero(sp, e) for e in G.diff(v)):
        raise ValueError(f"from_plant: {type(model.block).__name__} is not input-affine in {input} "
                         "(∂²f/∂u² ≠ 0); eq. 18.6 needs x' = f(x) + g(x) u")
    F = full.xreplace({v: 0})
    vals = dict(model.param_values())
    by_name = {s.name: s for s in model.u}
    for k, val in dict(values or {}).items():
        if k not in by_name:
            raise KeyError(f"from_plant: values names {k!r}; it takes the other inputs {names}")
        vals[by_name[k]] = float(val)
    params_at = {s: val for s, val in vals.items() if s not in model.u}
    dyn = sliding_dynamics(F, G, S, model.x, t=model.t, u=v, at=params_at, values=vals)
    degrees = {input: dyn.r}
    others = [s for s in model.u if s is not uj]
    if others:
        full0 = model.f
        Gall = sp.Matrix.hstack(*[full0.diff(s) for s in others])
        F0 = full0.xreplace({s: 0 for s in model.u})
        try:
            rs = relative_degree(F0, Gall, S, model.x, at=params_at, t=model.t)
        except ValueError:
            rs = (None,) * len(others)
        rs = rs if isinstance(rs, tuple) else (rs,)
        for s, r_s in zip(others, rs):
            degrees[s.name] = r_s
            if r_s is not None and r_s < dyn.r:
                warnings.warn(f"from_plant: input {s.name} reaches σ after {r_s} derivatives, before {input} "
                              f"({dyn.r}); it is held constant here, but its derivatives would enter "
                              f"σ^({dyn.r})", DesignWarning, stacklevel=2)
    return dataclasses.replace(dyn, input_degrees=MappingProxyType(degrees), u_ff=float(u_ff))


# -- numerical functions ------------------------------------------------------------------------------------------

class SlidingFunctions:
    """``σ..σ^(r-1)``, ``h`` and ``m`` of a :class:`SlidingDynamics` as fast numerical functions.

    Every method takes states ``x`` of shape ``(..., n)`` (the order of ``dyn.x``) and returns
    arrays over the leading axes; ``params`` overrides or supplies parameter values by name
    (scalars, or arrays broadcasting against the leading axes), ``t`` the time.

    Attributes
    ----------
    names : tuple of str
        Parameter names (``dyn.params``).
    backend : str
    source : str
        The generated Python source (common subexpressions eliminated once for all outputs).
    """

    def __init__(self, dyn: SlidingDynamics, backend: str = "numpy") -> None:
        if backend not in ("numpy", "numba"):
            raise ValueError(f"lambdify: backend={backend!r}; expected 'numpy' or 'numba'")
        sp = _sympy()
        self.dyn, self.backend = dyn, backend
        self.names = dyn.param_names()
        self.r, self.n = dyn.r, len(dyn.x)
        exprs = [*dyn.lie, dyn.h, dyn.m]
        rename = {s: sp.Symbol(f"_x{i}", real=True) for i, s in enumerate(dyn.x)}
        rename.update({s: sp.Symbol(f"_p{i}", real=True) for i, s in enumerate(dyn.params)})
        if dyn.t is not None:
            rename[dyn.t] = sp.Symbol("_t", real=True)
        exprs = [sp.sympify(e).xreplace(rename) for e in exprs]
        subs, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("_c"))
        if backend == "numpy":
            from sympy.printing.numpy import NumPyPrinter
            printer = NumPyPrinter({"fully_qualified_modules": True})
        else:
            from sympy.printing.pycode import PythonCodePrinter
            printer = PythonCodePrinter({"fully_qualified_modules": True})
        lines = ["def _fn(_t, _x, _p):"]
        lines += [f"    _x{i} = _x[{i}]" for i in range(self.n)]
        lines += [f"    _p{i} = _p[{i}]" for i in range(len(dyn.params))]
        lines += [f"    {c} = {printer.doprint(e)}" for c, e in subs]
        lines.append("    return (" + ", ".join(printer.doprint(e) for e in reduced) + ",)")
        self.source = "\n".join(lines)
        ns = {"numpy": np, "math": math}
        exec(compile(self.source, f"<sliding functions r={dyn.r}>", "exec"), ns)
        fn = ns["_fn"]
        if backend == "numba":
            import numba

            scalar = numba.njit(fn)
            k = len(exprs)
            body = "\n".join(f"        out[i, {j}] = v[{j}]" for j in range(k))
            src = ("def _batch(t, X, P, out):\n    for i in numba.prange(X.shape[0]):\n"
                   "        v = _fn(t[i], X[i], P[i])\n" + body + "\n")
            ns2 = {"numba": numba, "_fn": scalar}
            exec(compile(src, "<sliding functions batch>", "exec"), ns2)
            self._batch = numba.njit(parallel=True)(ns2["_batch"])
        self._fn = fn

    def _params(self, params: Mapping | None) -> list:
        given = dict(params or {})
        unknown = sorted(set(map(str, given)) - set(self.names))
        if unknown:
            raise KeyError(f"params: unknown names {unknown}; this σ^(r) depends on {list(self.names)}")
        out = []
        for sym, name in zip(self.dyn.params, self.names):
            if name in given:
                out.append(np.asarray(given[name], dtype=float))
            elif sym in self.dyn.values:
                out.append(np.asarray(self.dyn.values[sym], dtype=float))
            else:
                missing = [nm for s, nm in zip(self.dyn.params, self.names)
                           if nm not in given and s not in self.dyn.values]
                raise ValueError(f"params: no value for {missing} (pass params={{name: value}})")
        return out

    def evaluate(self, x: Any, *, t: Any = 0.0, params: Mapping | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(lie, h, m)``: ``lie[..., k] = σ^(k)`` (k < r), ``h[...]``, ``m[...]``."""
        X = np.asarray(x, dtype=float)
        if X.ndim == 0 or X.shape[-1] != self.n:
            raise ValueError(f"x: expected shape (..., {self.n}) (states {[s.name for s in self.dyn.x]}), "
                             f"got {X.shape}")
        P = self._params(params)
        T = np.asarray(t, dtype=float)
        shape = np.broadcast_shapes(X.shape[:-1], T.shape, *(p.shape for p in P))
        N = int(np.prod(shape))
        Xb = np.broadcast_to(X, shape + (self.n,)).reshape(N, self.n)
        Tb = np.broadcast_to(T, shape).reshape(N)
        k = self.r + 2
        if self.backend == "numpy":
            with np.errstate(all="ignore"):
                vals = self._fn(Tb, [Xb[:, i] for i in range(self.n)],
                                [np.broadcast_to(p, shape).reshape(N) for p in P])
            out = np.stack([np.broadcast_to(np.asarray(v, dtype=float), (N,)) for v in vals], axis=-1)
        else:
            Pb = np.empty((N, len(P)))
            for j, p in enumerate(P):
                Pb[:, j] = np.broadcast_to(p, shape).reshape(N)
            out = np.empty((N, k))
            self._batch(np.ascontiguousarray(Tb), np.ascontiguousarray(Xb), Pb, out)
        out = out.reshape(shape + (k,))
        return out[..., : self.r], out[..., self.r], out[..., self.r + 1]

    def lie(self, x: Any, *, t: Any = 0.0, params: Mapping | None = None) -> np.ndarray:
        """``(σ, σ', ..., σ^(r-1))`` along the last axis."""
        return self.evaluate(x, t=t, params=params)[0]

    def h(self, x: Any, *, t: Any = 0.0, params: Mapping | None = None) -> np.ndarray:
        """``h = σ^(r)`` at ``u = 0`` (eq. 18.7)."""
        return self.evaluate(x, t=t, params=params)[1]

    def m(self, x: Any, *, t: Any = 0.0, params: Mapping | None = None) -> np.ndarray:
        """``m = ∂σ^(r)/∂u`` (eq. 18.7)."""
        return self.evaluate(x, t=t, params=params)[2]

    def sigma_r(self, x: Any, u: Any, *, t: Any = 0.0, params: Mapping | None = None) -> np.ndarray:
        """``σ^(r) = h + m u``."""
        _, h, m = self.evaluate(x, t=t, params=params)
        return h + m * np.asarray(u, dtype=float)

