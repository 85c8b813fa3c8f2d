"""Twisting and nested 2-sliding controllers, docs: models/controllers#twisting.

Both act on ``σ̈ = h + g u`` with ``|h| <= C``, ``0 < K_m <= g <= K_M`` (eqs. (18.8)-(18.9), r = 2)
and read ``u = (σ, σ̇)`` (measured or from a differentiator). They are stateless.

Twisting [Levant, IJC 58(6), 1993; Automatica 43, 2007]:
    ``u = u_ff - direction·(r1 sign σ + r2 sign σ̇)``, ``0 < r2 < r1``, with
    ``(r1 + r2) K_m - C > (r1 - r2) K_M + C`` and ``(r1 - r2) K_m > C``
    (checked by :func:`slidingmode.algorithms.check_twisting_gains`).
    Named parameters: ``p.r1``, ``p.r2``, ``p.direction``, ``p.u_ff``, ``p.g``.

Implicit twisting [after Huber, Acary, Brogliato & Plestan, "Implicit discrete-time
twisting controller without numerical chattering", CDC 2014 / Control Eng. Practice
2016; the exact prediction scheme here is this library's, documented below]: the
set-valued law is solved against the nominal (h = 0) one-step prediction
``σ̃̇ = σ̇ + τ g u``, ``σ̃ = σ + τ σ̃̇`` (symplectic Euler), i.e.
``u ∈ -(r1 Sign σ̃ + r2 Sign σ̃̇)``. The solution is found by enumerating
the nine sign cases (closed form in each); on the sliding set the control is
``-σ̇/(τ g)`` or ``-(σ + τ σ̇)/(τ² g)``, whatever the gains, so numerical
chattering disappears.

Nested 2-sliding [Levant, IEEE TAC 50(11), 2005], the switching curve of the r = 2
quasi-continuous law (the chapter's eq. (18.24) read as ``sign``):
    ``u = u_ff - direction·alpha·sign(σ̇ + beta ⌈σ⌋^(1/2))``.
    Named parameters: ``p.alpha``, ``p.beta``, ``p.direction``, ``p.u_ff``.

Examples
--------
Explicit and implicit twisting on the same sample: on σ = 0, moving at σ̇ = 0.3, with τ = 10 ms.
The explicit law applies ``-r2`` and drives σ̇ past zero to ``0.3 - τ·100 = -0.7`` (numerical
chattering); the implicit law returns ``-σ̇/(τ g)`` and stops the motion in one step:

>>> import numpy as np
>>> from slidingmode.algorithms import kernel_params
>>> p = kernel_params(r1=200.0, r2=100.0, direction=1.0, u_ff=0.0, g=1.0)
>>> sigma, y = np.array([0.0, 0.3]), np.zeros(1)
>>> twisting_update(np.zeros(0), sigma, p, 0.01, y); float(y[0])
-100.0
>>> twisting_implicit_update(np.zeros(0), sigma, p, 0.01, y); round(float(y[0]), 9)
-30.0
"""

from __future__ import annotations

from slidingmode._jit import njit
from slidingmode.algorithms._util import sgn, spow

__all__ = ["twisting_update", "twisting_implicit_update", "twisting_implicit_solve", "nested_update"]


@njit(cache=True, error_model="numpy")
def twisting_update(x, u, p, tau, y):
    """Engine kernel: twisting controller ``u_ff - direction·(r1 sign σ + r2 sign σ̇)``.

    ``x`` empty, ``u = (σ, σ̇)``, ``y = (u,)``; ``p.r1``, ``p.r2``, ``p.direction``, ``p.u_ff``
    (``p.g`` unused here). Compared with :func:`twisting_implicit_update` in the module example.
    """
    y[0] = p.u_ff - p.direction * (p.r1 * sgn(u[0]) + p.r2 * sgn(u[1]))


@njit(cache=True, error_model="numpy", inline="always")
def twisting_implicit_solve(x1, x2, tau, g, r1, r2):
    """The velocity increment ``w = τ g v`` with ``v ∈ -(r1 Sign x̃1 + r2 Sign x̃2)``.

    ``x̃2 = x2 + w`` and ``x̃1 = x1 + τ x̃2``. Returns ``w``. Cases in order: both
    predictions zero (needs x1 = 0), x̃2 = 0, x̃1 = 0, then the four strict sign pairs.

    Examples
    --------
    >>> w = twisting_implicit_solve(0.0, 0.3, 0.01, 1.0, 200.0, 100.0)   # gains >> |x2|/τ
    >>> round(w, 12)   # x̃2 = 0, x̃1 = 0: the control stops the motion in one step
    -0.3
    """
    R1 = tau * g * r1
    R2 = tau * g * r2
    a = x1 + tau * x2
    # x̃1 = x̃2 = 0: w = -x2 and x̃1 = x1 = 0; feasible when |x2| <= R1 + R2
    if x1 == 0.0 and abs(x2) <= R1 + R2:
        return -x2
    # x̃2 = 0, x̃1 = x1 != 0: s1 = sign x1, s2 = (x2 - R1 s1)/R2 in [-1, 1]
    if x1 != 0.0:
        s1 = 1.0 if x1 > 0.0 else -1.0
        if abs(x2 - R1 * s1) <= R2:
            return -x2
    # x̃1 = 0: w = -a/τ, x̃2 = -x1/τ != 0, s2 = sign(-x1), s1 = (a/τ - R2 s2)/R1 in [-1, 1]
    if x1 != 0.0:
        s2 = 1.0 if x1 < 0.0 else -1.0
        if abs(a / tau - R2 * s2) <= R1:
            return -a / tau
    # strict signs: w = -(R1 s1 + R2 s2) with sign(x2 + w) = s2, sign(a + τ w) = s1
    best = 0.0
    found = False
    for s1 in (-1.0, 1.0):
        for s2 in (-1.0, 1.0):
            w = -(R1 * s1 + R2 * s2)
            if (x2 + w) * s2 > 0.0 and (a + tau * w) * s1 > 0.0 and not found:
                best = w
                found = True
    if found:
        return best
    return -(R1 * sgn(a) + R2 * sgn(x2))  # not reached for 0 < r2 < r1 (tested)


@njit(cache=True, error_model="numpy")
def twisting_implicit_update(x, u, p, tau, y):
    """Engine kernel: implicit twisting, ``u = u_ff + direction·v`` with ``v = w/(τ g)`` (``v`` the law value).

    ``x`` empty, ``u = (σ, σ̇)``, ``y = (u,)``; ``p.r1``, ``p.r2``, ``p.direction``, ``p.u_ff``, ``p.g``.
    The prediction uses the law's own frame (``direction`` applied to σ), so σ and
    σ̇ enter as measured. Compared with :func:`twisting_update` in the module example.
    """
    w = twisting_implicit_solve(u[0], u[1], tau, p.g, p.r1, p.r2)
    y[0] = p.u_ff - p.direction * (-w / (tau * p.g))


@njit(cache=True, error_model="numpy")
def nested_update(x, u, p, tau, y):
    """Engine kernel: nested 2-sliding ``u_ff - direction·alpha·sign(σ̇ + beta ⌈σ⌋^(1/2))``.

    ``x`` empty, ``u = (σ, σ̇)``, ``y = (u,)``; ``p.alpha``, ``p.beta``, ``p.direction``, ``p.u_ff``.

    Examples
    --------
    Above the switching curve ``σ̇ = -beta ⌈σ⌋^(1/2)`` the law is ``-alpha``:

    >>> import numpy as np
    >>> from slidingmode.algorithms import kernel_params
    >>> p, y = kernel_params(alpha=2.0, beta=1.0, direction=1.0, u_ff=0.0), np.zeros(1)
    >>> nested_update(np.zeros(0), np.array([4.0, -1.0]), p, 1e-3, y); float(y[0])   # σ̇ + 2 = 1 > 0
    -2.0
    """
    y[0] = p.u_ff - p.direction * p.alpha * sgn(u[1] + p.beta * spow(u[0], 0.5))
