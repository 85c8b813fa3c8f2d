"""Super-twisting controller, docs: models/controllers#super-twisting [Levant, Automatica 34(3), 1998; IJC 76(9/10),
2003].

On ``σ̇ = h + g u`` with ``|ḣ| <= C`` the law is

    u = u_ff + direction·w,   w = -k1 ⌈σ⌋^(1/2) + v,   v̇ = -k2 sign σ,

standard gains (g = 1) ``k1 = 1.5 √C``, ``k2 = 1.1 C``.

Discretizations (the integrator state ``v`` advances at the sample instants with step τ):

``euler``
    ``w_k = -k1 ⌈σ_k⌋^(1/2) + v_k``, ``v_(k+1) = v_k - τ k2 sign σ_k``.
``implicit`` [Acary & Brogliato, SCL 59, 2010]
    the implicit-Euler super-twisting step solved in closed form by the implicit STD
    solver of docs: models/discretizations#implicit-std (``algorithms._levant.std_implicit_solve``) with ``y_k = 0``,
    ``z_0 = σ_k``, ``z_1 = v_k``:
    ``w_k = (e⁺ - σ_k)/τ`` where ``e⁺`` is the predicted next σ, and ``v_(k+1) = z_1⁺``.
    Chattering-free and gain-independent on the sliding set. With a nominal input gain
    ``g`` (``σ̇ = h + g u``; docs: models/controllers#super-twisting has g = 1, this is the library's extension) the
    same solver runs on ``z_1 = g v`` with gains ``g k1``, ``g k2``, and
    ``w_k = (e⁺ - σ_k)/(τ g)``, ``v_(k+1) = z_1⁺/g``.

Kernel layout: ``x = (v,)``, ``u = (σ,)``, ``y = (u,)``; named parameters ``p.k1``, ``p.k2``,
``p.direction``, ``p.u_ff``, ``p.g`` (:class:`~slidingmode.blocks.SuperTwistingControllerParams`).

Examples
--------
Both steps from the same state near the sliding set (σ = 10⁻⁶, v = 0; k1 = 1, k2 = 1.1, τ = 10 ms).
The Euler step answers ``-k1 ⌈σ⌋^(1/2)``, ten times the control that zeroes σ, and moves v by the
full ``τ k2``; the implicit step answers ``-σ/τ``, which brings σ to zero, and moves v by as much:

>>> import numpy as np
>>> from slidingmode.algorithms import kernel_params
>>> p = kernel_params(k1=1.0, k2=1.1, direction=1.0, u_ff=0.0, g=1.0)
>>> for step in (sta_update_euler, sta_update_implicit):
...     x, y = np.zeros(1), np.zeros(1)
...     step(x, np.array([1e-6]), p, 1e-2, y)
...     print(step.__name__, "u =", round(float(y[0]), 6), "v+ =", round(float(x[0]), 6))
sta_update_euler u = -0.001 v+ = -0.011
sta_update_implicit u = -0.0001 v+ = -0.0001
"""

from __future__ import annotations

import math

from slidingmode._jit import njit
from slidingmode.algorithms._util import sgn, spow

__all__ = ["sta_update_euler", "sta_update_implicit", "sta_implicit_step"]


@njit(cache=True, error_model="numpy")
def sta_implicit_step(sigma, v, k1, k2, h, g=1.0):
    """One implicit super-twisting step: returns ``(w_k, v_(k+1))``.

    Solves ``σ⁺ = σ + h g(-k1 ⌈σ⁺⌋^(1/2) + v⁺)``, ``v⁺ = v - h k2 s``, ``s ∈ Sign(σ⁺)`` and
    returns ``w_k = (σ⁺ - σ)/(h g)`` (docs: models/controllers#super-twisting, docs: models/discretizations; ``g`` is
    the nominal input gain).

    Examples
    --------
    >>> w, v1 = sta_implicit_step(1e-6, 0.0, 1.0, 1.1, 1e-2)
    >>> round(w, 6), round(v1, 6)
    (-0.0001, -0.0001)
    """
    # w = (e⁺ - σ)/(h g) without the cancellation of e⁺ - σ: off the sliding set e⁺ = s ρ² with
    # ρ² + h g k1 ρ = |b| - h² g k2 and b = σ + h g v, so e⁺ - σ = h g (v - s (h k2 + k1 ρ)) exactly;
    # the subtraction lost ~|σ|/|w| of the precision (float32: 2e-3 against 1.5e-7 rewritten)
    b = sigma + h * (g * v)
    a = h * h * (g * k2)
    ab = abs(b)
    if ab <= a:
        return -sigma / (h * g), v - b / (h * g)
    d = ab - a
    hk = h * (g * k1)
    rho = 2.0 * d / (hk + math.sqrt(hk * hk + 4.0 * d))
    s = sgn(b)
    return v - s * (h * k2 + k1 * rho), v - h * k2 * s


@njit(cache=True, error_model="numpy")
def sta_update_euler(x, u, p, tau, y):
    """Engine kernel: explicit (Euler) super-twisting controller.

    ``y[0] = u_ff + direction·(-k1 ⌈σ⌋^(1/2) + v)``, then ``v <- v - τ k2 sign σ``;
    ``x = (v,)``, ``u = (σ,)``, ``p.k1``, ``p.k2``, ``p.direction``, ``p.u_ff`` (``p.g`` unused here).
    Compared with :func:`sta_update_implicit` in the module example.
    """
    s = u[0]
    v = x[0]
    y[0] = p.u_ff + p.direction * (-p.k1 * spow(s, 0.5) + v)
    x[0] = v - tau * p.k2 * sgn(s)


@njit(cache=True, error_model="numpy")
def sta_update_implicit(x, u, p, tau, y):
    """Engine kernel: implicit super-twisting controller (Acary-Brogliato), docs: models/controllers#super-twisting.

    Same layout as :func:`sta_update_euler`, with which the module example compares it.
    """
    w, v_next = sta_implicit_step(u[0], x[0], p.k1, p.k2, tau, p.g)
    y[0] = p.u_ff + p.direction * w
    x[0] = v_next
