"""First-order sliding-mode control (baselines), docs: models/controllers#first-order.

On ``σ̇ = f + g u`` (``g > 0`` after the control direction is taken out):

``sign``
    ``u = u_ff - direction·k·sign σ`` (explicit sampled law; chatters with
    ``|σ| ≈ k g τ`` and ``TV(u) ≈ 2k/τ`` per second).
``boundary_layer``
    ``u = u_ff - direction·k·sat(σ/φ)``.
``implicit`` [Acary & Brogliato, Syst. Control Lett. 59, 2010]
    implicit Euler of ``σ_(k+1) = σ_k + τ(f̂_k + g u_k)`` with ``f̂ = 0``:
    ``u = u_ff - direction·k·sat(σ_k/(τ g k))``. On the sliding set it reproduces
    minus the disturbance, whatever k and τ (chattering-free, gain-independent).

All three kernels are stateless and read the named parameters ``p.k``, ``p.phi``,
``p.g``, ``p.direction``, ``p.u_ff`` (:class:`~slidingmode.blocks.FirstOrderSMCParams`);
``u = (σ,)``, ``y = (u,)``.

Examples
--------
The three laws on the same samples (k = 3, φ = 0.1, g = 1, τ = 10 ms). Far from the surface all
give ``-k``; near it the sign law still switches fully, the boundary layer is linear, ``-k σ/φ``,
and the implicit law is ``-σ/(τ g)``, the control that brings σ to zero in one step:

>>> import numpy as np
>>> from slidingmode.algorithms import kernel_params
>>> p = kernel_params(k=3.0, phi=0.1, g=1.0, direction=1.0, u_ff=0.0)
>>> y = np.zeros(1)
>>> for law in (smc_sign_update, smc_boundary_layer_update, smc_implicit_update):
...     u = []
...     for sigma in (1.0, 1e-3):
...         law(np.zeros(0), np.array([sigma]), p, 1e-2, y)
...         u.append(round(float(y[0]), 9))
...     print(law.__name__, u)
smc_sign_update [-3.0, -3.0]
smc_boundary_layer_update [-3.0, -0.03]
smc_implicit_update [-3.0, -0.1]
"""

from __future__ import annotations

from slidingmode._jit import njit
from slidingmode.algorithms._util import sat, sgn

__all__ = ["smc_sign_update", "smc_boundary_layer_update", "smc_implicit_update"]


@njit(cache=True, error_model="numpy")
def smc_sign_update(x, u, p, tau, y):
    """Engine kernel: ``u_ff - direction·k·sign σ`` (compared with the other two laws in the module example)."""
    y[0] = p.u_ff - p.direction * p.k * sgn(u[0])


@njit(cache=True, error_model="numpy")
def smc_boundary_layer_update(x, u, p, tau, y):
    """Engine kernel: ``u_ff - direction·k·sat(σ/φ)`` (see the module example)."""
    y[0] = p.u_ff - p.direction * p.k * sat(u[0] / p.phi)


@njit(cache=True, error_model="numpy")
def smc_implicit_update(x, u, p, tau, y):
    """Engine kernel: implicit first-order SMC ``u_ff - direction·k·sat(σ_k/(τ g k))`` (see the module example)."""
    y[0] = p.u_ff - p.direction * p.k * sat(u[0] / (tau * p.g * p.k))
