"""Twisting and nested 2-sliding controllers, MODELS.md §2.5.

Both act on ``σ̈ = h + g u`` with ``|h| <= C``, ``0 < K_m <= g <= K_M`` (eqs. (18.8)-(18.9), r = 2)
and read ``u = (σ, σ̇)`` (measured or from a differentiator). They are stateless.

Twisting [Levant, IJC 58(6), 1993; Automatica 43, 2007]:
    ``u = u_ff - direction·(r1 sign σ + r2 sign σ̇)``, ``0 < r2 < r1``, with
    ``(r1 + r2) K_m - C > (r1 - r2) K_M + C`` and ``(r1 - r2) K_m > C``
    (checked by :func:`slidingmode.algorithms.check_twisting_gains`).
    Kernel layout: ``p = (r1, r2, direction, u_ff)``.

Nested 2-sliding [Levant, IEEE TAC 50(11), 2005], the switching curve of the r = 2
quasi-continuous law (the chapter's eq. (18.24) read as ``sign``):
    ``u = u_ff - direction·alpha·sign(σ̇ + beta ⌈σ⌋^(1/2))``.
    Kernel layout: ``p = (alpha, beta, direction, u_ff)``.
"""

from __future__ import annotations

from numba import njit

from slidingmode.algorithms._util import sgn, spow

__all__ = ["twisting_update", "nested_update"]


@njit(cache=True, error_model="numpy")
def twisting_update(x, u, p, tau, y):
    """Engine kernel: twisting controller ``u_ff - direction·(r1 sign σ + r2 sign σ̇)``.

    ``x`` empty, ``u = (σ, σ̇)``, ``p = (r1, r2, direction, u_ff)``, ``y = (u,)``.

    Examples
    --------
    >>> import numpy as np
    >>> y = np.zeros(1)
    >>> twisting_update(np.zeros(0), np.array([1.0, -1.0]), np.array([2.0, 1.0, 1.0, 0.0]), 1e-3, y)
    >>> float(y[0])
    -1.0
    """
    y[0] = p[3] - p[2] * (p[0] * sgn(u[0]) + p[1] * sgn(u[1]))


@njit(cache=True, error_model="numpy")
def nested_update(x, u, p, tau, y):
    """Engine kernel: nested 2-sliding ``u_ff - direction·alpha·sign(σ̇ + beta ⌈σ⌋^(1/2))``.

    ``x`` empty, ``u = (σ, σ̇)``, ``p = (alpha, beta, direction, u_ff)``, ``y = (u,)``.

    Examples
    --------
    >>> import numpy as np
    >>> y = np.zeros(1)
    >>> nested_update(np.zeros(0), np.array([4.0, -1.0]), np.array([2.0, 1.0, 1.0, 0.0]), 1e-3, y)
    >>> float(y[0])
    -2.0
    """
    y[0] = p[3] - p[2] * p[0] * sgn(u[1] + p[1] * spow(u[0], 0.5))
