"""Quasi-continuous r-sliding controller, eqs. (18.12)-(18.15) [Levant, IEEE TAC 50(11), 2005].

The law is evaluated by the recursion of docs: models/controllers#quasi-continuous (the chapter's eq. (18.12)
exponent corrected to (r-i)/(r-i+1)); the closed forms for r = 2 and r = 3
(eq. (18.18)) are kept for tests and documentation only, because their negative
powers blow up at the origin.

Kernel contract (engine ABI, see :mod:`slidingmode.blocks._base`):
``qc_update(x, u, p, tau, y)`` with ``x`` empty (stateless), ``u = (σ, σ̇, …, σ^(r-1))``
(or the differentiator's ``z``), named parameters ``p.alpha``, ``p.direction``, ``p.u_ff``
and ``p.beta`` (the array beta_1..beta_(r-1)), and ``y = (u,)``; ``r = len(u)``.

Examples
--------
For r = 3 (Levant's gains beta = (1, 2)) the generic kernel, the kernel compiled for r = 3 and the
closed form of eq. (18.18) give the same control: bit for bit between the kernels, to rounding
with the closed form:

>>> import numpy as np
>>> from slidingmode.algorithms import kernel_params
>>> p = kernel_params(alpha=2.0, direction=1.0, u_ff=0.0, beta=LEVANT_QC_BETA[3])
>>> x, y, y3 = np.zeros(0), np.zeros(1), np.zeros(1)
>>> for s in ([1.0, 0.0, 0.0], [0.5, -0.2, 0.1], [-0.3, 1.0, 0.2]):
...     qc_update(x, np.array(s), p, 1e-3, y)
...     qc_kernel(3)(x, np.array(s), p, 1e-3, y3)
...     print(round(float(y[0]), 6), bool(y3[0] == y[0]), round(qc_closed_form_r3(*s, alpha=2.0), 6))
-2.0 True -2.0
-1.086249 True -1.086249
-0.857134 True -0.857134
"""

from __future__ import annotations

import functools
import math

import numpy as np

from slidingmode._jit import njit
from slidingmode.algorithms._util import sgn, upow
from slidingmode.params import positive

__all__ = [
    "LEVANT_QC_BETA",
    "qc_psi",
    "qc_update",
    "qc_kernel",
    "qc_closed_form_r2",
    "qc_closed_form_r3",
    "quasi_continuous_control",
]

#: Levant's standard quasi-continuous gains ``beta_1..beta_(r-1)`` per relative degree r.
#: r = 1..4: Levant, "Quasi-continuous high-order sliding-mode controllers", IEEE TAC 50(11),
#: 2005 (r = 2 is also eq. (18.24), r = 3 is eq. (18.18)); r = 5: public repository
#: bucleator/Singular-LQ (stated tested to r = 6). docs: models/controllers#beta.
LEVANT_QC_BETA: dict[int, tuple[float, ...]] = {
    1: (),
    2: (1.0,),
    3: (1.0, 2.0),
    4: (0.5, 1.0, 3.0),
    5: (0.4, 1.0, 1.8, 4.0),
}


@njit(cache=True, error_model="numpy")
def qc_psi(sigma, beta):
    """Quasi-continuous function ``Ψ_(r-1,r)(σ, …, σ^(r-1))``, eqs. (18.12)-(18.14).

    Parameters
    ----------
    sigma : float64[:], shape (r,)
        ``(σ, σ̇, …, σ^(r-1))``.
    beta : float64[:], shape (r-1,)
        Positive gains ``beta_1..beta_(r-1)``.

    Returns
    -------
    float
        ``Ψ_(r-1)`` in ``[-1, 1]``; ``Ψ_i := 0`` where ``N_i = 0`` (docs: models/controllers#quasi-continuous).

    Notes
    -----
    .. math::

        \\varphi_0 = \\sigma,\\; N_0 = |\\sigma|,\\; \\Psi_0 = \\operatorname{sign}\\sigma,\\quad
        \\varphi_i = \\sigma^{(i)} + \\beta_i N_{i-1}^{(r-i)/(r-i+1)} \\Psi_{i-1},\\quad
        N_i = |\\sigma^{(i)}| + \\beta_i N_{i-1}^{(r-i)/(r-i+1)},\\quad
        \\Psi_i = \\varphi_i / N_i .

    Examples
    --------
    >>> import numpy as np
    >>> round(qc_psi(np.array([1.0, 0.0, 0.0]), np.array([1.0, 2.0])), 6)
    1.0
    >>> qc_psi(np.array([0.0, 0.0, -3.0]), np.array([1.0, 2.0]))
    -1.0
    """
    return _psi(sigma, beta, sigma.shape[0])


@njit(cache=True, error_model="numpy", inline="always")
def _psi(sigma, beta, r):
    """Recursion of :func:`qc_psi` with ``beta_i = beta[i - 1]`` and order ``r``."""
    n_prev = abs(sigma[0])
    psi = sgn(sigma[0])
    for i in range(1, r):
        ex = (r - i) / (r - i + 1.0)
        t = beta[i - 1] * upow(n_prev, ex)
        phi = sigma[i] + t * psi
        n_prev = abs(sigma[i]) + t
        psi = phi / n_prev if n_prev > 0.0 else 0.0
    return psi


@njit(cache=True, error_model="numpy")
def qc_update(x, u, p, tau, y):
    """Engine kernel of the quasi-continuous controller (stateless), eq. (18.15).

    ``y[0] = u_ff - direction * alpha * Ψ_(r-1)(u)`` with ``p.alpha``, ``p.direction``,
    ``p.u_ff``, ``p.beta`` (beta_1..beta_(r-1)) and ``r = len(u)``. The module example checks it
    against :func:`qc_kernel` and the closed form.
    """
    y[0] = p.u_ff - p.direction * p.alpha * _psi(u, p.beta, u.shape[0])


@functools.cache
def qc_kernel(r: int):
    """:func:`qc_update` compiled for one relative degree ``r`` (unrolled recursion, constant exponents).

    Same results bit for bit (the module example); the blocks use it.
    """
    r = int(r)

    @njit(error_model="numpy", inline="always")
    def qc_update_order_r(x, u, p, tau, y):
        y[0] = p.u_ff - p.direction * p.alpha * _psi(u, p.beta, r)

    return qc_update_order_r


def qc_closed_form_r2(s: float, ds: float, alpha: float = 1.0) -> float:
    """Closed form of the r = 2 law (beta_1 = 1), docs: models/controllers#closed-forms / eq. (18.24) read as QC.

    ``u = -alpha (σ̇ + ⌈σ⌋^(1/2)) / (|σ̇| + |σ|^(1/2))``; undefined at ``σ = σ̇ = 0``
    (tests and documentation only; use :func:`qc_psi`).

    Examples
    --------
    >>> round(qc_closed_form_r2(4.0, -1.0, alpha=3.0), 6)
    -1.0
    """
    return -alpha * (ds + math.copysign(math.sqrt(abs(s)), s)) / (abs(ds) + math.sqrt(abs(s)))


def qc_closed_form_r3(s: float, ds: float, dds: float, alpha: float = 1.0) -> float:
    """Closed form of the r = 3 law (beta = (1, 2)), eq. (18.18).

    ``u = -alpha [σ̈ + 2 (|σ̇| + |σ|^(2/3))^(-1/2) (σ̇ + ⌈σ⌋^(2/3))]
    / [|σ̈| + 2 (|σ̇| + |σ|^(2/3))^(1/2)]``; undefined where ``σ = σ̇ = 0``.

    Examples
    --------
    >>> round(qc_closed_form_r3(1.0, 0.0, 0.0, alpha=10.0), 6)
    -10.0
    """
    a = abs(s) ** (2.0 / 3.0)
    n1 = abs(ds) + a
    num = dds + 2.0 * n1 ** -0.5 * (ds + math.copysign(a, s))
    return -alpha * num / (abs(dds) + 2.0 * n1**0.5)


@njit(cache=True, error_model="numpy")
def _qc_many(sig, beta, out):
    for k in range(sig.shape[0]):
        out[k] = qc_psi(sig[k], beta)


def quasi_continuous_control(
    sigma: np.ndarray,
    *,
    alpha: float,
    beta: np.ndarray | None = None,
    direction: float = 1.0,
    u_ff: float = 0.0,
) -> np.ndarray:
    """Offline, vectorized quasi-continuous control ``u = u_ff - direction·alpha·Ψ_(r-1)``.

    Parameters
    ----------
    sigma : array_like, shape (..., r)
        Points ``(σ, σ̇, …, σ^(r-1))``; the last axis fixes r.
    alpha : float
        Magnitude ``alpha > 0`` [control unit].
    beta : array_like, shape (r-1,), optional
        Gains; default :data:`LEVANT_QC_BETA` ``[r]`` (r <= 5).
    direction : {1, -1}
        ``sign(∂σ^(r)/∂u)`` (docs: models/conventions).
    u_ff : float
        Feed-forward (equilibrium) control.

    Returns
    -------
    ndarray, shape (...)
        The control at every point.

    Examples
    --------
    >>> quasi_continuous_control([[1.0, 0.0], [-1.0, 0.0], [0.0, 0.0]], alpha=2.0).tolist()
    [-2.0, 2.0, 0.0]
    """
    sig = np.asarray(sigma, dtype=float)
    if sig.ndim < 1 or sig.shape[-1] < 1:
        raise ValueError(f"sigma: expected shape (..., r) with r >= 1, got {sig.shape}")
    r = sig.shape[-1]
    if beta is None:
        if r not in LEVANT_QC_BETA:
            raise ValueError(f"beta: no standard table for r={r}; pass beta of length {r - 1}")
        beta = LEVANT_QC_BETA[r]
    b = np.asarray(beta, dtype=float).reshape(-1)
    if b.shape[0] != r - 1:
        raise ValueError(f"beta: expected length r-1={r - 1}, got {b.shape[0]}")
    alpha = positive("alpha", alpha, "control unit", owner="quasi_continuous_control")
    if direction not in (1.0, -1.0):
        raise ValueError(f"direction={direction!r} must be 1 or -1")
    flat = np.ascontiguousarray(sig.reshape(-1, r))
    psi = np.empty(flat.shape[0])
    _qc_many(flat, b, psi)
    return (u_ff - direction * alpha * psi).reshape(sig.shape[:-1])
