"""Gain-selection helpers for the quasi-continuous, super-twisting and twisting laws.

The uncertain system is written as the differential inclusion (18.9),
``σ^(r) ∈ [-C, C] + [K_m, K_M] u`` with ``0 < K_m <= ∂σ^(r)/∂u <= K_M`` and
``|σ^(r)|_(u=0)| <= C`` (18.8). Every returned value carries the condition it comes from
as text, so that a design report can quote it (docs: models/controllers#quasi-continuous,
docs: models/controllers#super-twisting).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from types import MappingProxyType

from slidingmode.algorithms._quasi_continuous import LEVANT_QC_BETA
from slidingmode.params import positive

__all__ = [
    "QC_ALPHA_FACTOR",
    "GainSuggestion",
    "suggest_gains",
    "SuperTwistingGains",
    "super_twisting_gains",
    "TwistingCheck",
    "check_twisting_gains",
]

#: Starting values ``alpha = factor·C/K_m`` per relative degree r [ref: docs: models/controllers#gain-selection, closed
#: loops on σ^(r) = 0.5 sin t + u from σ(0) = 1: r = 2 converges with alpha = 2, r = 3 with 10
#: (not 3), r = 4 with 10 (not 5), r = 5 with 50 (not <= 20); r = 1 [assumed]]. Simulation-tested
#: values, not guarantees: check the closed loop.
QC_ALPHA_FACTOR: dict[int, float] = {1: 2.0, 2: 4.0, 3: 20.0, 4: 20.0, 5: 100.0}


def _bounds(C: float, K_m: float, K_M: float) -> tuple[float, float, float]:
    C, K_m, K_M = positive("C", C), positive("K_m", K_m), positive("K_M", K_M)
    if K_M < K_m:
        raise ValueError(f"K_M={K_M!r} must be >= K_m={K_m!r} (0 < K_m <= dσ^(r)/du <= K_M, eq. (18.8))")
    return C, K_m, K_M


@dataclasses.dataclass(frozen=True)
class GainSuggestion:
    """Quasi-continuous controller and differentiator gains with their justification.

    Attributes
    ----------
    r : int
        Relative degree.
    alpha : float
        Control magnitude [control unit].
    L : float
        Differentiator constant, a bound on ``|σ^(r)|`` [σ unit / s^r].
    beta : tuple of float
        Quasi-continuous gains ``beta_1..beta_(r-1)``.
    conditions : Mapping[str, str]
        For ``"alpha"``, ``"L"`` and ``"beta"``: the inequality or source behind the value.
    """

    r: int
    alpha: float
    L: float
    beta: tuple[float, ...]
    conditions: Mapping[str, str]


def suggest_gains(
    r: int,
    C: float,
    K_m: float,
    K_M: float,
    *,
    alpha: float | None = None,
    beta: tuple[float, ...] | None = None,
) -> GainSuggestion:
    """Suggest ``alpha`` and the differentiator's ``L`` for the r-sliding QC law.

    Parameters
    ----------
    r : int
        Relative degree, ``r >= 1`` (``r <= 5`` unless ``beta`` and ``alpha`` are given).
    C : float
        Bound ``|σ^(r)|_(u=0)| <= C`` (18.8).
    K_m, K_M : float
        Bounds ``0 < K_m <= ∂σ^(r)/∂u <= K_M`` (18.8).
    alpha : float, optional
        Use this magnitude instead of ``QC_ALPHA_FACTOR[r]·C/K_m``; must satisfy
        ``alpha·K_m > C``.
    beta : tuple of float, optional
        QC gains; default :data:`~slidingmode.algorithms.LEVANT_QC_BETA` ``[r]``.

    Returns
    -------
    GainSuggestion
        ``alpha`` with ``alpha·K_m > C`` (18.8-18.9) and ``L = C + alpha·K_M`` (18.20).

    Raises
    ------
    ValueError
        Naming the offending parameter.

    Examples
    --------
    >>> g = suggest_gains(3, 0.5, 1.0, 1.0)
    >>> g.alpha, g.L, g.beta
    (10.0, 10.5, (1.0, 2.0))
    >>> print(g.conditions["L"])
    L >= C + alpha*K_M (18.20): 0.5 + 10*1 = 10.5 bounds |σ^(r)| for the differentiator
    """
    if not isinstance(r, int) or isinstance(r, bool) or r < 1:
        raise ValueError(f"r={r!r} must be an integer >= 1 (relative degree)")
    C, K_m, K_M = _bounds(C, K_m, K_M)
    if beta is None:
        if r not in LEVANT_QC_BETA:
            raise ValueError(f"r={r}: no standard beta table (r <= 5); pass beta of length {r - 1}")
        beta_t = LEVANT_QC_BETA[r]
        beta_txt = f"Levant's standard table for r = {r} (IEEE TAC 50(11), 2005; docs: models/controllers#beta)"
    else:
        beta_t = tuple(positive(f"beta[{i}]", b) for i, b in enumerate(beta))
        if len(beta_t) != r - 1:
            raise ValueError(f"beta: expected r-1={r - 1} values, got {len(beta_t)}")
        beta_txt = "given by the caller (must be chosen sufficiently large in the list order, 18.12-18.15)"
    if alpha is None:
        if r not in QC_ALPHA_FACTOR:
            raise ValueError(f"r={r}: no tested alpha factor (r <= 5); pass alpha")
        fac = QC_ALPHA_FACTOR[r]
        alpha_v = fac * C / K_m
        how = (f"alpha = {fac:g}*C/K_m, a simulation-tested starting value for r = {r} "
               "(docs: models/controllers#gain-selection), not a guarantee")
    else:
        alpha_v = positive("alpha", alpha)
        how = "given by the caller"
    if not alpha_v * K_m > C:
        raise ValueError(f"alpha={alpha_v!r} violates alpha*K_m > C (18.8-18.9): "
                         f"{alpha_v:g}*{K_m:g} <= {C:g}; increase alpha")
    L = C + alpha_v * K_M
    conditions = {
        "alpha": (f"alpha*K_m > C (18.8-18.9): {alpha_v:g}*{K_m:g} = {alpha_v * K_m:g} > {C:g}; {how}"),
        "L": (f"L >= C + alpha*K_M (18.20): {C:g} + {alpha_v:g}*{K_M:g} = {L:g} bounds |σ^(r)| "
              "for the differentiator"),
        "beta": beta_txt,
    }
    return GainSuggestion(r=r, alpha=alpha_v, L=L, beta=beta_t, conditions=MappingProxyType(conditions))


@dataclasses.dataclass(frozen=True)
class SuperTwistingGains:
    """Standard super-twisting gains with their justification.

    Attributes
    ----------
    k1 : float
        Gain of ``⌈σ⌋^(1/2)``.
    k2 : float
        Gain of ``sign σ`` in ``v̇``.
    conditions : Mapping[str, str]
        Source of each value.
    """

    k1: float
    k2: float
    conditions: Mapping[str, str]


def super_twisting_gains(C: float) -> SuperTwistingGains:
    """Levant's standard super-twisting gains ``k1 = 1.5 √C``, ``k2 = 1.1 C``.

    For ``σ̇ = h + u`` with ``|ḣ| <= C`` (g = 1) [Levant, Automatica 34(3), 1998; IJC 76(9/10),
    2003; docs: models/controllers#super-twisting]. The same pair, with C = f⁺, is the super-twisting observer's rule of
    thumb ``λ = 1.5 √f⁺``, ``α = 1.1 f⁺`` (docs: models/observers#super-twisting).

    Examples
    --------
    >>> g = super_twisting_gains(4.0)
    >>> round(g.k1, 6), round(g.k2, 6)
    (3.0, 4.4)
    """
    C = positive("C", C)
    k1, k2 = 1.5 * math.sqrt(C), 1.1 * C
    conditions = {
        "k1": f"k1 = 1.5*sqrt(C) = {k1:g} (Levant 1998/2003, standard for g = 1, |dh/dt| <= C = {C:g})",
        "k2": f"k2 = 1.1*C = {k2:g} > C (Levant 1998/2003; 10 % margin on the sign gain)",
    }
    return SuperTwistingGains(k1=k1, k2=k2, conditions=MappingProxyType(conditions))


@dataclasses.dataclass(frozen=True)
class TwistingCheck:
    """Outcome of :func:`check_twisting_gains`.

    Attributes
    ----------
    ok : bool
        All conditions hold.
    holds : Mapping[str, bool]
        Each named condition.
    conditions : Mapping[str, str]
        Each condition as text with the numbers inserted.
    """

    ok: bool
    holds: Mapping[str, bool]
    conditions: Mapping[str, str]


def check_twisting_gains(r1: float, r2: float, C: float, K_m: float, K_M: float) -> TwistingCheck:
    """Check the twisting convergence conditions on ``σ̈ ∈ [-C, C] + [K_m, K_M] u``.

    ``0 < r2 < r1``, ``(r1 + r2) K_m - C > (r1 - r2) K_M + C`` and ``(r1 - r2) K_m > C``
    [Levant, IJC 58(6), 1993; Automatica 43, 2007; docs: models/controllers#twisting].

    Examples
    --------
    >>> check_twisting_gains(2.0, 1.0, 0.5, 1.0, 1.0).ok
    True
    >>> c = check_twisting_gains(1.0, 0.2, 0.5, 1.0, 1.0)
    >>> c.ok, dict(c.holds)
    (False, {'order': True, 'majorant': False, 'reaching': True})
    """
    r1, r2 = positive("r1", r1), positive("r2", r2)
    C, K_m, K_M = _bounds(C, K_m, K_M)
    lhs, rhs = (r1 + r2) * K_m - C, (r1 - r2) * K_M + C
    holds = {"order": r2 < r1, "majorant": lhs > rhs, "reaching": (r1 - r2) * K_m > C}
    conditions = {
        "order": f"0 < r2 < r1: {r2:g} < {r1:g}",
        "majorant": f"(r1 + r2)*K_m - C > (r1 - r2)*K_M + C: {lhs:g} > {rhs:g}",
        "reaching": f"(r1 - r2)*K_m > C: {(r1 - r2) * K_m:g} > {C:g}",
    }
    return TwistingCheck(ok=all(holds.values()), holds=MappingProxyType(holds),
                         conditions=MappingProxyType(conditions))
