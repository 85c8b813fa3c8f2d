"""The constants of the gain conditions (18.8) over a box, and gains from them (18.8–18.9, 18.20).

``σ^(r) = h + m u`` with ``|h| <= C`` and ``0 < K_m <= m <= K_M`` (after the control
direction ``sign m`` is taken out) turns the plant into the differential inclusion
``σ^(r) ∈ [-C, C] + [K_m, K_M] u`` (18.9), which is all the r-sliding controller needs.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Any

import numpy as np

from slidingmode.algorithms import suggest_gains
from slidingmode.algorithms._levant import default_lam
from slidingmode.design._dynamics import DesignWarning, SlidingDynamics, SlidingFunctions
from slidingmode.params import check_interval

__all__ = ["Bounds", "bounds", "Recommendation", "recommend"]

_STARTS = 3  # local optimisations per objective, started from the best samples
_MAX_CORNERS = 1024  # box corners added to the samples when there are at most this many


@dataclasses.dataclass(frozen=True, eq=False)
class Bounds:
    """``C``, ``K_m``, ``K_M`` of eq. (18.8) over a box, each with the point where it occurs.

    Attributes
    ----------
    C : float
        ``sup |h|`` over the box.
    K_m, K_M : float
        ``inf`` and ``sup`` of ``direction·m`` over the box (``K_m = 0`` when m changes sign).
    direction : float
        ``sign m`` (+1 or -1): the controllers' ``direction`` parameter.
    where : Mapping
        ``{"C" | "K_m" | "K_M": {name: value}}``: the state (and parameter) values of each extremum.
    h_range, m_range : tuple of float
        ``(inf, sup)`` of h and of m (signed).
    sign_change : bool
        m takes both signs (or vanishes) in the box: the relative degree is not defined everywhere there.
    r : int
        Relative degree of the dynamics.
    box : Mapping
        ``{name: (lo, hi)}`` of every ranged variable (states, time, parameters).
    fixed : Mapping
        ``{name: value}`` of the parameters held fixed.
    samples : int
        Points sampled (random, corners and centre) before the local optimisation.
    u_ff : float
        The dynamics' feed-forward (h is σ^(r) at u = u_ff).
    """

    C: float
    K_m: float
    K_M: float
    direction: float
    where: Mapping
    h_range: tuple
    m_range: tuple
    sign_change: bool
    r: int
    box: Mapping
    fixed: Mapping
    samples: int
    u_ff: float = 0.0

    def summary(self) -> str:
        """One line per constant with the point it occurs at.

        Examples
        --------
        >>> import sympy as sp
        >>> from slidingmode.design import sliding_dynamics
        >>> x1, x2 = sp.symbols("x1 x2")
        >>> dyn = sliding_dynamics(sp.Matrix([x2, -sp.sin(x1)]), sp.Matrix([0, 2 + sp.cos(x1)]), x1, [x1, x2])
        >>> print(bounds(dyn, {"x1": (0.5, 1.5)}).summary())
        r = 2, direction = +1
        C   = sup|h| = 0.997495 at x1 = 1.5
        K_m = inf m  = 2.07074 at x1 = 1.5
        K_M = sup m  = 2.87758 at x1 = 0.5
        """
        def at(key):
            return ", ".join(f"{k} = {v:.6g}" for k, v in self.where[key].items())
        sgn = "-m" if self.direction < 0 else "m"
        return "\n".join([f"r = {self.r}, direction = {self.direction:+g}",
                          f"C   = sup|h| = {self.C:.6g} at {at('C')}",
                          f"K_m = inf {sgn}{' ' if sgn == 'm' else ''} = {self.K_m:.6g} at {at('K_m')}",
                          f"K_M = sup {sgn}{' ' if sgn == 'm' else ''} = {self.K_M:.6g} at {at('K_M')}"])


def _interval(name: str, v: Any) -> tuple[float, float]:
    return check_interval(f"box: {name}", v)


def _name(k: Any) -> str:
    return k if isinstance(k, str) else getattr(k, "name", str(k))


def bounds(dyn: SlidingDynamics, box: Mapping[Any, Sequence[float]], *, params: Mapping[str, Any] | None = None,
           samples: int = 4096, seed: int = 0, optimize: bool = True,
           functions: SlidingFunctions | None = None) -> Bounds:
    """Estimate ``C = sup|h|``, ``K_m = inf m``, ``K_M = sup m`` (eq. 18.8) over a box.

    Random samples (uniform in the box), the box's corners (up to 1024) and its centre are
    evaluated; from the best points of each objective a bounded local optimisation (SciPy
    L-BFGS-B) climbs to the extremum. The values are attained at the reported points, so they
    are lower estimates of the true suprema (exact where the optimiser finds the global one).

    Parameters
    ----------
    dyn : SlidingDynamics
    box : mapping
        ``{state name or symbol: (lo, hi)}`` for every state h and m depend on (also ``"t"``).
        A state missing from the box that h, m do not depend on is set to 0.
    params : mapping, optional
        ``{parameter name: value or (lo, hi)}``: values replace the dynamics' defaults, pairs are
        ranged over like states (parameter uncertainty).
    samples : int
        Random samples, >= 1.
    seed : int
        Seed of the sampling.
    optimize : bool
        Refine the sampled extrema by local optimisation (default).
    functions : SlidingFunctions, optional
        ``dyn.lambdify()`` made once by the caller (default: made here).

    Returns
    -------
    Bounds

    Warns
    -----
    DesignWarning
        When m changes sign (or vanishes) in the box: the relative degree is not defined
        everywhere there, K_m is reported as 0 and no gains satisfy (18.8); shrink the box.

    Examples
    --------
    >>> import sympy as sp
    >>> from slidingmode.design import sliding_dynamics
    >>> x1, x2, c = sp.symbols("x1 x2 c")
    >>> dyn = sliding_dynamics(sp.Matrix([x2, -sp.sin(x1)]), sp.Matrix([0, c]), x1, [x1, x2])
    >>> b = bounds(dyn, {"x1": (0.0, 2.0), "x2": (-1.0, 1.0)}, params={"c": (1.0, 3.0)})
    >>> round(b.C, 9), round(b.where["C"]["x1"], 6), b.K_m, b.K_M
    (1.0, 1.570796, 1.0, 3.0)
    """
    if not isinstance(dyn, SlidingDynamics):
        raise TypeError(f"bounds: expected SlidingDynamics, got {type(dyn).__name__}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ValueError(f"bounds: samples={samples!r} must be an integer >= 1")
    if not isinstance(box, Mapping):
        raise TypeError(f"bounds: box must be a mapping {{state: (lo, hi)}}, got {type(box).__name__}")
    fn = dyn.lambdify() if functions is None else functions
    ranged, fixed = _ranges(dyn, fn, box, params)
    var = list(ranged)
    lo = np.array([ranged[k][0] for k in var])
    hi = np.array([ranged[k][1] for k in var])
    d = len(var)
    state_names = [s.name for s in dyn.x]
    col = {s: i for i, s in enumerate(state_names)}

    def evaluate(Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        V = lo + Z * (hi - lo)
        X = np.zeros(Z.shape[:-1] + (len(state_names),))
        P = dict(fixed)
        t = 0.0
        for j, nm in enumerate(var):
            if nm in col:
                X[..., col[nm]] = V[..., j]
            elif nm == "t":
                t = V[..., j]
            else:
                P[nm] = V[..., j]
        _, h, m = fn.evaluate(X, t=t, params=P)
        return h, m

    rng = np.random.default_rng(seed)
    Z = [rng.random((samples, d)), np.full((1, d), 0.5)]
    if 0 < d and 2**d <= _MAX_CORNERS:
        Z.append(np.array(np.meshgrid(*[[0.0, 1.0]] * d, indexing="ij")).reshape(d, -1).T)
    Z = np.concatenate(Z)
    h, m = evaluate(Z)
    good = np.isfinite(h) & np.isfinite(m)
    if not np.any(good):
        raise ValueError("bounds: h or m is not finite anywhere in the box")
    if not np.all(good):
        warnings.warn(f"bounds: h or m is not finite at {int(np.sum(~good))} of {good.size} samples (ignored)",
                      DesignWarning, stacklevel=2)
    Z, h, m = Z[good], h[good], m[good]

    def extremum(values: np.ndarray, sign: float, which: int) -> tuple[float, np.ndarray]:
        return _extremum(lambda z: evaluate(z)[which], Z, values, sign, optimize)

    h_hi, z_hhi = extremum(h, 1.0, 0)
    h_lo, z_hlo = extremum(h, -1.0, 0)
    m_hi, z_mhi = extremum(m, 1.0, 1)
    m_lo, z_mlo = extremum(m, -1.0, 1)

    def point(z: np.ndarray) -> dict:
        return {nm: float(lo[j] + z[j] * (hi[j] - lo[j])) for j, nm in enumerate(var)}

    C, z_C = (h_hi, z_hhi) if abs(h_hi) >= abs(h_lo) else (-h_lo, z_hlo)
    C = abs(C)
    sign_change = not (m_lo > 0.0 or m_hi < 0.0)
    if not sign_change:
        direction = 1.0 if m_lo > 0.0 else -1.0
        if direction > 0:
            K_m, z_m, K_M, z_M = m_lo, z_mlo, m_hi, z_mhi
        else:
            K_m, z_m, K_M, z_M = -m_hi, z_mhi, -m_lo, z_mlo
    else:
        m_c = float(evaluate(np.full((1, d), 0.5))[1][0])
        direction = -1.0 if m_c < 0.0 else 1.0
        i0 = int(np.argmin(np.abs(m)))
        K_m, z_m = 0.0, Z[i0]
        K_M, z_M = (m_hi, z_mhi) if abs(m_hi) >= abs(m_lo) else (-m_lo, z_mlo)
        K_M = abs(K_M)
        warnings.warn(f"bounds: m = ∂σ^({dyn.r})/∂u changes sign in the box (m from {m_lo:.4g} at "
                      f"{_fmt(point(z_mlo))} to {m_hi:.4g} at {_fmt(point(z_mhi))}): the relative degree is not "
                      f"defined everywhere there and no gains satisfy 0 < K_m (18.8); shrink the box",
                      DesignWarning, stacklevel=2)
    return Bounds(C=float(C), K_m=float(K_m), K_M=float(K_M), direction=direction,
                  where=MappingProxyType({"C": point(z_C), "K_m": point(z_m), "K_M": point(z_M)}),
                  h_range=(float(h_lo), float(h_hi)), m_range=(float(m_lo), float(m_hi)),
                  sign_change=sign_change, r=dyn.r, box=MappingProxyType(dict(ranged)),
                  fixed=MappingProxyType(fixed), samples=int(Z.shape[0]), u_ff=dyn.u_ff)


def _ranges(dyn: SlidingDynamics, fn: SlidingFunctions, box: Mapping, params: Mapping | None
            ) -> tuple[dict[str, tuple[float, float]], dict[str, float]]:
    """The box's and the parameters' ranges ``{name: (lo, hi)}`` (states first) and the fixed parameters."""
    state_names = [s.name for s in dyn.x]
    need = {s.name for s in (dyn.h.free_symbols | dyn.m.free_symbols)}
    ranged: dict[str, tuple[float, float]] = {}
    for k, v in box.items():
        nm = _name(k)
        if nm not in state_names and not (dyn.t is not None and nm == dyn.t.name) and nm != "t":
            raise KeyError(f"box: {nm!r} is not a state; states: {state_names} (parameters go in params=)")
        ranged[nm] = _interval(nm, v)
    missing = [s for s in state_names if s in need and s not in ranged]
    if missing:
        raise ValueError(f"box: h or m depend on the states {missing}; give their ranges")
    fixed: dict[str, float] = {}
    pnames = set(fn.names)
    for k, v in dict(params or {}).items():
        nm = _name(k)
        if nm not in pnames:
            raise KeyError(f"params: {nm!r} is not a parameter of this σ^(r); parameters: {sorted(pnames)}")
        if np.ndim(v) == 0:
            fixed[nm] = float(v)
        else:
            ranged[nm] = _interval(nm, v)
    return ranged, fixed


def _extremum(evaluate, Z: np.ndarray, values: np.ndarray, sign: float, optimize: bool) -> tuple[float, np.ndarray]:
    """max of sign·values over the samples ``Z`` (unit-box coordinates): the best sample, refined by L-BFGS-B
    from the best few; ``evaluate`` maps points ``(k, d)`` to the objective's values."""
    order = np.argsort(-sign * values)
    best_v, best_z = float(values[order[0]]), Z[order[0]]
    d = Z.shape[1]
    if not optimize or d == 0:
        return best_v, best_z
    from scipy.optimize import minimize

    def obj(z):
        v = evaluate(np.asarray(z)[None, :])[0]
        return -sign * v if np.isfinite(v) else np.inf

    for i in order[:_STARTS]:
        res = minimize(obj, Z[i], method="L-BFGS-B", bounds=[(0.0, 1.0)] * d)
        z = np.clip(res.x, 0.0, 1.0)
        v = float(evaluate(z[None, :])[0])
        if np.isfinite(v) and sign * v > sign * best_v:
            best_v, best_z = v, z
    return best_v, best_z


def _fmt(point: Mapping) -> str:
    return "{" + ", ".join(f"{k}: {v:.4g}" for k, v in point.items()) + "}"


@dataclasses.dataclass(frozen=True, eq=False)
class Recommendation:
    """Controller and differentiator gains for the bounds, each with the inequality behind it.

    Attributes
    ----------
    r : int
    alpha : float
        QC controller magnitude (18.15): ``alpha·K_m > C`` (18.8–18.9).
    L : float
        Differentiator constant: ``L >= C + alpha·K_M`` (18.20), a bound on ``|σ^(r)|``.
    beta : tuple of float
        QC gains β_1..β_(r-1).
    lam : tuple of float
        Differentiator gains (order r - 1; empty for r = 1).
    direction : float
        ``sign m``: the controllers' ``direction``.
    u_ff : float
        The feed-forward the bounds were computed about.
    C, K_m, K_M : float
        The constants used (after ``margin``).
    conditions : Mapping
        ``{"C", "K_m", "K_M", "direction", "alpha", "L", "beta", "lam": text}``.
    """

    r: int
    alpha: float
    L: float
    beta: tuple
    lam: tuple
    direction: float
    u_ff: float
    C: float
    K_m: float
    K_M: float
    conditions: Mapping

    def summary(self) -> str:
        """The gains and the conditions behind them, one per line."""
        return "\n".join(f"{k}: {v}" for k, v in self.conditions.items())


def recommend(b: Bounds, r: int | None = None, *, alpha: float | None = None, beta: Sequence[float] | None = None,
              lam: Sequence[float] | None = None, margin: float = 0.0) -> Recommendation:
    """``alpha`` and ``L`` from :func:`~slidingmode.algorithms.suggest_gains` for the bounds.

    Parameters
    ----------
    b : Bounds
        From :func:`bounds`.
    r : int, optional
        Relative degree (default ``b.r``).
    alpha, beta : optional
        As :func:`~slidingmode.algorithms.suggest_gains` (default: its tested factor ``alpha = k_r C/K_m``
        and Levant's β table).
    lam : sequence of float, optional
        Differentiator gains (default Levant's table for order r - 1).
    margin : float
        Relative safety margin on the sampled constants: ``C(1 + margin)``, ``K_m/(1 + margin)``,
        ``K_M(1 + margin)`` (the sampled values are attained, i.e. lower estimates of the suprema).

    Returns
    -------
    Recommendation

    Raises
    ------
    ValueError
        When m changes sign in the box (``K_m = 0``: no gains satisfy 18.8), or for bad arguments.

    Examples
    --------
    >>> import sympy as sp
    >>> from slidingmode.design import sliding_dynamics
    >>> x1, x2, x3 = sp.symbols("x1 x2 x3")
    >>> dyn = sliding_dynamics(sp.Matrix([x2, x3, sp.sin(x1)]), sp.Matrix([0, 0, 1]), x1, [x1, x2, x3])
    >>> rec = recommend(bounds(dyn, {"x1": (-2.0, 2.0)}))
    >>> rec.alpha, rec.L
    (20.0, 21.0)
    >>> print(rec.conditions["L"])
    L >= C + alpha*K_M (18.20): 1 + 20*1 = 21 bounds |σ^(r)| for the differentiator
    """
    if not isinstance(b, Bounds):
        raise TypeError(f"recommend: expected Bounds, got {type(b).__name__}")
    if r is not None and (isinstance(r, bool) or r != b.r):
        raise ValueError(f"recommend: r={r!r} differs from the relative degree of the bounds, r = {b.r} (the "
                         f"bounds C, K_m, K_M are those of sigma^({b.r})); leave r out or compute bounds for r = {r}")
    r = b.r
    if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not (0.0 <= margin < math.inf):
        raise ValueError(f"recommend: margin={margin!r} must be a finite number >= 0")
    if b.sign_change or b.K_m <= 0.0:
        raise ValueError(f"recommend: K_m = {b.K_m:g}: m changes sign or vanishes in the box, so no alpha satisfies "
                         "alpha*K_m > C (18.8-18.9); shrink the box")
    C, K_m, K_M = b.C * (1.0 + margin), b.K_m / (1.0 + margin), b.K_M * (1.0 + margin)
    if C == 0.0:
        if alpha is None:
            raise ValueError("recommend: C = 0 (h vanishes on the box): any alpha > 0 satisfies alpha*K_m > C; "
                             "pass alpha=")
        C_used = 1e-300
    else:
        C_used = C
    g = suggest_gains(r, C_used, K_m, K_M, alpha=alpha, beta=None if beta is None else tuple(beta))
    if lam is None:
        lam_t = tuple(default_lam(r - 1).tolist()) if r >= 2 else ()
        lam_txt = (f"Levant's recursive gains for order {r - 1} (docs: models/differentiators#gains)" if r >= 2 else
                   "r = 1: no differentiator")
    else:
        lam_t = tuple(float(v) for v in lam)
        if len(lam_t) != r:
            raise ValueError(f"recommend: lam has {len(lam_t)} values; the order-{r - 1} differentiator needs {r}")
        lam_txt = "given by the caller"
    pct = f" (sampled value x{1 + margin:g}: margin {margin:g})" if margin else ""

    def at(key):
        return _fmt(b.where[key])

    sgn = "-m" if b.direction < 0 else "m"
    cond = {
        "C": f"C = sup|h| = {C:g} over the box{pct}, at {at('C')} (h = σ^({r}) at u = u_ff = {b.u_ff:g}, 18.7-18.8)",
        "K_m": f"K_m = inf {sgn} = {K_m:g}{pct}, at {at('K_m')} (18.8)",
        "K_M": f"K_M = sup {sgn} = {K_M:g}{pct}, at {at('K_M')} (18.8)",
        "direction": f"direction = sign m = {b.direction:+g} (m in [{b.m_range[0]:g}, {b.m_range[1]:g}])",
        **dict(g.conditions),
        "lam": lam_txt,
    }
    return Recommendation(r=r, alpha=g.alpha, L=g.L, beta=tuple(g.beta), lam=lam_t, direction=b.direction,
                          u_ff=b.u_ff, C=C, K_m=K_m, K_M=K_M, conditions=MappingProxyType(cond))
