"""Levant's arbitrary-order robust exact differentiator (RED): gain tables and kernels.

The order-n RED estimates z_0..z_n of f, f', ..., f^(n) from samples of f with
``|f^(n+1)| <= L`` (docs: models/differentiators#gains; chapter eq. (18.16) with n = r - 1, (18.20)
for n = 2, (18.23) for n = 1; Levant, *Int. J. Control* 76(9/10), 2003). For
n = 1 it is the super-twisting differentiator (STD).

Gains are named by the term they multiply (docs: models/conventions#gain-names): ``lam[0]`` multiplies
the z_0 term ``⌈z_0 - f⌋^(n/(n+1))`` and ``lam[n]`` the pure sign term. The
chapter's λ_k is ``lam[n+1-k]`` (chapter λ_1 = 1.1 is ``lam[n]``).

Kernels (engine ABI, :mod:`slidingmode.blocks._base`): ``update(x, u, p, tau, y)``
with the state ``x = (z_0, ..., z_n)`` (x_k on entry, x_(k+1) on return), the
sample ``u[0] = f(t_k)``, the named parameter ``p.k``: the absolute coefficients,
one per equation (length n + 1, see :func:`recursive_coefficients` and
:func:`nonrecursive_coefficients`), the sample period ``tau`` [s] and the output ``y`` (the new state). The order is
``len(x) - 1``. No kernel allocates, raises or reads globals.

=================================  =============  ======================================
kernel                             ``p.k``        scheme (docs: models/discretizations)
=================================  =============  ======================================
:func:`red_recursive_euler`        recursive      explicit Euler (the chapter's)
:func:`red_recursive_taylor`       recursive      Livne & Levant (2014) matching Taylor
:func:`red_nonrecursive_euler`     non-recursive  explicit Euler
:func:`red_nonrecursive_taylor`    non-recursive  Livne & Levant (2014) matching Taylor
:func:`red_implicit`               non-recursive  implicit Euler (Acary & Brogliato)
=================================  =============  ======================================

The implicit kernel serves both forms (their right-hand sides are the same
function). :func:`std_implicit_solve` is the closed-form implicit STD step,
shared with the implicit super-twisting controller.

Examples
--------
One step of each explicit kernel (n = 2, τ = 0.1, the default gains with L = 1) from the exact state
``(f, f', f'') = (0, 0, 1)`` of ``f = t²/2`` at t = 0, reading ``f(0) = 0``. Both forms give the same
step; the Taylor propagation lands on ``f(τ) = τ²/2`` exactly, the Euler one leaves z_0 behind:

>>> from slidingmode.algorithms import kernel_params
>>> lam = default_lam(2)
>>> rec, non = (kernel_params(k=c(lam, 1.0)) for c in (recursive_coefficients, nonrecursive_coefficients))
>>> for kernel, p in ((red_recursive_euler, rec), (red_recursive_taylor, rec),
...                   (red_nonrecursive_euler, non), (red_nonrecursive_taylor, non)):
...     x, y = np.array([0.0, 0.0, 1.0]), np.zeros(3)
...     kernel(x, np.array([0.0]), p, 0.1, y)
...     print(f"{kernel.__name__:23}", np.round(y, 6).tolist())
red_recursive_euler     [0.0, 0.1, 1.0]
red_recursive_taylor    [0.005, 0.1, 1.0]
red_nonrecursive_euler  [0.0, 0.1, 1.0]
red_nonrecursive_taylor [0.005, 0.1, 1.0]
"""

from __future__ import annotations

import functools
import math

import numpy as np

from slidingmode._jit import njit
from slidingmode.algorithms._util import sgn, spow, upow

__all__ = [
    "RECURSIVE_SEQUENCE",
    "LEVANT_2003_SEQUENCE",
    "NONRECURSIVE_GAINS",
    "MAX_TABULATED_ORDER",
    "default_lam",
    "lam_to_k",
    "k_to_lam",
    "recursive_coefficients",
    "nonrecursive_coefficients",
    "red_recursive_euler",
    "red_recursive_taylor",
    "red_nonrecursive_euler",
    "red_nonrecursive_taylor",
    "red_implicit",
    "std_implicit_solve",
]

# ---------------------------------------------------------------------------------------------
# Gain tables (docs: models/differentiators#gains)
# ---------------------------------------------------------------------------------------------

RECURSIVE_SEQUENCE: tuple[float, ...] = (1.1, 1.5, 2.0, 3.0, 5.0, 7.0, 10.0, 12.0)
"""Recursive gain sequence S_0..S_7; the order-n RED uses ``lam = (S_n, ..., S_0)``.

n = 2 gives the chapter's (18.20) values (2, 1.5, 1.1). Source: docs: models/differentiators#gains
[verified against Mojallizadeh/DifferentiationToolbox ``E_AO_STD.m``]; the
attribution "valid for n <= 7" to Levant & Livne is literature, unverified.
"""

LEVANT_2003_SEQUENCE: tuple[float, ...] = (1.1, 1.5, 2.0, 3.0, 5.0, 8.0)
"""Older sequence for n <= 5 (Levant, Int. J. Control 76, 2003; docs: models/differentiators#gains, unverified).

n = 5 gives ``k = (8, 26.39, 34.93, 21.37, 6.93, 1.1)``.
"""

NONRECURSIVE_GAINS: dict[int, tuple[float, ...]] = {
    1: (1.5, 1.1),
    2: (2.0, 2.12, 1.1),
    3: (3.0, 4.16, 3.06, 1.1),
    4: (5.0, 10.03, 9.30, 4.57, 1.1),
    5: (7.0, 23.72, 32.24, 20.26, 6.75, 1.1),
    6: (10.0, 47.69, 110.08, 101.95, 43.65, 9.91, 1.1),
    7: (12.0, 84.14, 281.37, 455.40, 295.74, 88.78, 14.13, 1.1),
}
"""Published non-recursive gains ``k[0..n]`` (equation order, sign gain last), 2 decimals.

Table of docs: models/differentiators#gains [verified: Mojallizadeh/DifferentiationToolbox
``E_AO_STD.m``, recomputed by :func:`lam_to_k` from :data:`RECURSIVE_SEQUENCE`].
The public table prints 101.96 for n = 6, k[3]; the exact conversion gives
101.9548, so 101.95 is stored. For computation use :func:`lam_to_k` (exact);
this table is a documented check value.
"""

MAX_TABULATED_ORDER: int = len(RECURSIVE_SEQUENCE) - 1
"""Highest order with default gains (7)."""


def default_lam(order: int, sequence: tuple[float, ...] = RECURSIVE_SEQUENCE) -> np.ndarray:
    """Default recursive gains ``lam = (S_n, ..., S_0)`` for an order-n RED.

    Parameters
    ----------
    order : int
        Differentiator order n >= 1 (at most ``len(sequence) - 1``).
    sequence : tuple of float
        Gain sequence S_0, S_1, ... (:data:`RECURSIVE_SEQUENCE` or
        :data:`LEVANT_2003_SEQUENCE`).

    Returns
    -------
    numpy.ndarray, shape (n + 1,)
        ``lam[0]`` multiplies the z_0 term, ``lam[n]`` the sign term.

    Examples
    --------
    >>> default_lam(2).tolist()
    [2.0, 1.5, 1.1]
    """
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 1:
        raise ValueError(f"order={order!r} must be an integer >= 1")
    if order >= len(sequence):
        raise ValueError(f"order={order} has no default gains (tabulated for 1 <= order <= "
                         f"{len(sequence) - 1}); pass lam explicitly")
    return np.array(sequence[order::-1], dtype=float)


def lam_to_k(lam: np.ndarray) -> np.ndarray:
    """Exact conversion of recursive gains ``lam`` to non-recursive gains ``k``.

    ``k[0] = lam[0]``, ``k[j] = lam[j] k[j-1]^((n-j)/(n-j+1))`` (docs: models/differentiators#nonrecursive),
    so that ``z_(j+1) - v_j = k[j] L^((j+1)/(n+1)) ⌈e⌋^((n-j)/(n+1))`` and both
    forms have the same right-hand side. Leading axes are batch axes.

    Examples
    --------
    >>> np.round(lam_to_k(default_lam(2)), 4).tolist()
    [2.0, 2.1213, 1.1]
    """
    lam = np.asarray(lam, dtype=float)
    n = lam.shape[-1] - 1
    k = np.empty_like(lam)
    k[..., 0] = lam[..., 0]
    for j in range(1, n + 1):
        k[..., j] = lam[..., j] * k[..., j - 1] ** ((n - j) / (n - j + 1))
    return k


def k_to_lam(k: np.ndarray) -> np.ndarray:
    """Inverse of :func:`lam_to_k`: ``lam[j] = k[j] / k[j-1]^((n-j)/(n-j+1))``.

    Examples
    --------
    >>> np.round(k_to_lam(lam_to_k([3.0, 1.5, 1.1])), 12).tolist()
    [3.0, 1.5, 1.1]
    """
    k = np.asarray(k, dtype=float)
    n = k.shape[-1] - 1
    lam = np.empty_like(k)
    lam[..., 0] = k[..., 0]
    for j in range(1, n + 1):
        lam[..., j] = k[..., j] / k[..., j - 1] ** ((n - j) / (n - j + 1))
    return lam


def recursive_coefficients(lam: np.ndarray, L: float) -> np.ndarray:
    """Coefficients ``p.k`` of the recursive kernels: ``k[j] = lam[j] L^(1/(n+1-j))``.

    Broadcasts over leading (batch) axes of ``lam`` and ``L``.

    Examples
    --------
    >>> np.round(recursive_coefficients([2.0, 1.5, 1.1], 8.0), 4).tolist()
    [4.0, 4.2426, 8.8]
    """
    lam = np.asarray(lam, dtype=float)
    n = lam.shape[-1] - 1
    expo = 1.0 / (n + 1 - np.arange(n + 1))
    return lam * np.asarray(L, dtype=float)[..., None] ** expo


def nonrecursive_coefficients(lam: np.ndarray, L: float) -> np.ndarray:
    """Coefficients ``p.k`` of the non-recursive and implicit kernels: ``kappa[j] L^((j+1)/(n+1))``.

    ``kappa = lam_to_k(lam)`` (the non-recursive gains). Broadcasts over leading (batch) axes.

    Examples
    --------
    >>> np.round(nonrecursive_coefficients([2.0, 1.5, 1.1], 200.0), 2).tolist()
    [11.7, 72.55, 220.0]
    """
    k = lam_to_k(lam)
    n = k.shape[-1] - 1
    expo = np.arange(1, n + 2) / (n + 1)
    return k * np.asarray(L, dtype=float)[..., None] ** expo


# ---------------------------------------------------------------------------------------------
# Explicit kernels
# ---------------------------------------------------------------------------------------------


@njit(cache=True, error_model="numpy", inline="always")
def _explicit_step(x, u, k, tau, y, n, recursive, taylor):
    """Shared body of the explicit kernels (``k`` the coefficients ``p.k``; ``recursive``/``taylor``
    are compile-time flags, ``n`` the order).

    The rates ``zdot_j`` are evaluated at the old state, in increasing j, and
    z_j is overwritten right after its rate: the rate of z_(j+1) needs the old
    z_(j+1), z_(j+2) and v_j only, and the Taylor terms of z_j need the old
    z_(j+2..n) only, so no scratch is needed.
    """
    f = u[0]
    s = 0.0
    r = 0.0
    if not recursive:
        # ⌈e⌋^((n-j)/(n+1)) = sign(e) r^(n-j) with r = |e|^(1/(n+1)): one pow per sample
        e = x[0] - f
        s = sgn(e)
        if s != 0.0:
            r = upow(abs(e), 1.0 / (n + 1))
    vprev = f
    for j in range(n + 1):
        zj = x[j]
        if recursive:
            if j < n:
                v = -k[j] * spow(zj - vprev, (n - j) / (n + 1 - j)) + x[j + 1]
            else:
                v = -k[j] * sgn(zj - vprev)
        else:
            v = -k[j] * s * r ** (n - j)
            if j < n:
                v += x[j + 1]
        if taylor:
            acc = 0.0
            c = tau
            for m in range(2, n - j + 1):
                c *= tau / m
                acc += c * x[j + m]
            x[j] = zj + tau * v + acc
        else:
            x[j] = zj + tau * v
        y[j] = x[j]
        vprev = v


@njit(cache=True, error_model="numpy", inline="always")
def red_recursive_euler(x, u, p, tau, y):
    """Recursive RED (eq. (18.16)), explicit Euler: ``z_j <- z_j + tau v_j`` (old state).

    Parameters
    ----------
    x : float64[n+1]
        State ``(z_0, ..., z_n)``; x_k on entry, x_(k+1) on return.
    u : float64[1]
        ``u[0] = f(t_k)``, the sample read at t_k.
    p : named tuple
        ``p.k`` (float64[n+1]): ``k[j] = lam[j] L^(1/(n+1-j))`` (:func:`recursive_coefficients`).
    tau : float
        Sample period [s].
    y : float64[n+1]
        Output: the new state, labelled t_(k+1) (docs: models/conventions#time-alignment).

    Notes
    -----
    .. math::

        v_{-1} = f_k,\\quad v_j = -k_j \\lceil z_j - v_{j-1} \\rfloor^{(n-j)/(n+1-j)} + z_{j+1},
        \\quad v_n = -k_n\\,\\mathrm{sign}(z_n - v_{n-1}),\\quad z_j^+ = z_j + \\tau v_j.

    The intermediate derivatives 0 < i < n are biased, O(τ) instead of
    O(τ^(n-i+1)) (docs: models/discretizations#euler): z_i lags i half-steps, error
    ≈ (iτ/2)|f^(i+1)| (measured; for i = 1 half a step,
    e.g. n = 2, sin t, τ = 1e-4: 5.004e-5). For n = 1 it equals the Taylor
    scheme bit for bit. The module example compares the four explicit kernels.
    """
    _explicit_step(x, u, p.k, tau, y, x.shape[0] - 1, True, False)


@njit(cache=True, error_model="numpy", inline="always")
def red_recursive_taylor(x, u, p, tau, y):
    """Recursive RED (eq. (18.16)) with the matching Taylor propagation of Livne & Levant (2014).

    ``z_j <- z_j + tau v_j + sum_(m=2..n-j) tau^m/m! z_(j+m)`` (old state on the
    right). This is the scheme for which Levant's accuracy
    ``|z_i - f^(i)| <= mu_i L tau^(n-i+1)`` holds (docs: models/differentiators#accuracy). Arguments as
    :func:`red_recursive_euler`; output labelled t_(k+1) (the module example: exact on ``t²/2`` for n = 2).
    """
    _explicit_step(x, u, p.k, tau, y, x.shape[0] - 1, True, True)


@njit(cache=True, error_model="numpy", inline="always")
def red_nonrecursive_euler(x, u, p, tau, y):
    """Non-recursive RED, explicit Euler: ``zdot_j = -k_j ⌈e⌋^((n-j)/(n+1)) + z_(j+1)``.

    ``e = z_0 - f_k``, ``z_(n+1) := 0``, coefficients ``p.k[j] = kappa[j] L^((j+1)/(n+1))``
    (:func:`nonrecursive_coefficients`). The same right-hand side as the
    recursive form up to round-off (docs: models/differentiators#red). For n = 1 with
    ``p.k = (k_sqrt, k_sign)`` this is the explicit STD (eq. (18.23)). See the module example.
    """
    _explicit_step(x, u, p.k, tau, y, x.shape[0] - 1, False, False)


@njit(cache=True, error_model="numpy", inline="always")
def red_nonrecursive_taylor(x, u, p, tau, y):
    """Non-recursive RED with the Livne & Levant (2014) matching propagation.

    Arguments as :func:`red_nonrecursive_euler`; output labelled t_(k+1). See the module example.
    """
    _explicit_step(x, u, p.k, tau, y, x.shape[0] - 1, False, True)


@functools.cache
def explicit_kernel(n: int, recursive: bool, taylor: bool):
    """The explicit kernel (recursive/non-recursive, euler/taylor) compiled for one order ``n``.

    Same arithmetic as :func:`red_recursive_euler` and its siblings, with the
    order a compile-time constant: the loop over the n + 1 equations unrolls
    and the exponents ``(n-j)/(n+1-j)`` fold to constants. The blocks use
    these; the generic kernels serve any order from the array sizes.

    Examples
    --------
    The same step as the generic kernel, bit for bit (n = 3, L = 10, from a state off the signal):

    >>> from slidingmode.algorithms import kernel_params
    >>> p, f = kernel_params(k=recursive_coefficients(default_lam(3), 10.0)), np.array([0.5])
    >>> x1, y1, y2 = np.array([0.1, -0.2, 0.3, 1.0]), np.zeros(4), np.zeros(4)
    >>> x2 = x1.copy()
    >>> red_recursive_taylor(x1, f, p, 1e-3, y1); explicit_kernel(3, True, True)(x2, f, p, 1e-3, y2)
    >>> bool(np.array_equal(y1, y2) and np.array_equal(x1, x2))
    True
    """
    n, recursive, taylor = int(n), bool(recursive), bool(taylor)

    @njit(error_model="numpy", inline="always")
    def red_explicit_order_n(x, u, p, tau, y):
        _explicit_step(x, u, p.k, tau, y, n, recursive, taylor)

    return red_explicit_order_n


# ---------------------------------------------------------------------------------------------
# Implicit kernels
# ---------------------------------------------------------------------------------------------


@njit(cache=True, error_model="numpy", inline="always")
def std_implicit_solve(z0, z1, y, h, k_sqrt, k_sign):
    """Closed-form implicit Euler step of the super-twisting differentiator.

    Solves ``z0+ = z0 + h(-k_sqrt ⌈e+⌋^(1/2) + z1+)``, ``z1+ = z1 - h k_sign s``,
    ``s ∈ Sign(e+)``, ``e+ = z0+ - y`` (docs: models/discretizations#implicit-std; Acary & Brogliato,
    *Syst. Control Lett.* 59, 2010; same structure as
    Mojallizadeh/DifferentiationToolbox ``I_STD.m``). Also the implicit
    super-twisting controller step (docs: models/controllers#super-twisting) with ``y = 0``,
    ``z0 = sigma_k``, ``z1 = v_k``, ``u_k = (e+ - sigma_k)/h``.

    Parameters
    ----------
    z0, z1 : float
        Old state.
    y : float
        Sample y_k.
    h : float
        Step [s], > 0.
    k_sqrt, k_sign : float
        Absolute gains on ``⌈e⌋^(1/2)`` and on ``sign e`` (``k_sign > 0``).

    Returns
    -------
    e_plus, z0_new, z1_new : float
        ``e+ = z0+ - y`` and the new state (``z0+ = y + e+``).

    Notes
    -----
    With :math:`b = z_0 + h z_1 - y`: if :math:`|b| \\le h^2 k_{sign}` then
    :math:`e^+ = 0,\\ z_1^+ = z_1 - b/h`; otherwise
    :math:`\\rho = 2(|b| - h^2 k_{sign}) / (h k_{sqrt} + \\sqrt{h^2 k_{sqrt}^2 + 4(|b| - h^2 k_{sign})})`
    (the cancellation-free form of the root, docs: models/discretizations#implicit-std), :math:`e^+ =
    \\mathrm{sign}(b)\\rho^2`,
    :math:`z_1^+ = z_1 - h k_{sign}\\mathrm{sign}(b)`.

    Examples
    --------
    >>> [round(v, 6) for v in std_implicit_solve(0.0, 0.0, 1.0, 0.1, 1.5, 1.1)]
    [-0.850654, 0.149346, 0.11]
    """
    b = z0 + h * z1 - y
    a = h * h * k_sign
    ab = abs(b)
    if ab <= a:
        return 0.0, y, z1 - b / h
    d = ab - a
    hk = h * k_sqrt
    rho = 2.0 * d / (hk + math.sqrt(hk * hk + 4.0 * d))
    s = sgn(b)
    e = s * rho * rho
    return e, y + e, z1 - h * k_sign * s


@njit(cache=True, error_model="numpy", inline="always")
def _implicit_root(k, n, h, d):
    """Unique positive root x of ``x^(n+1) + sum_(j<n) a_j x^(n-j) - d`` with ``a_j = h^(j+1) k_j``.

    ``d > 0``. Newton's method started at an upper bound (the polynomial is
    increasing and convex on x > 0, so the iterates decrease monotonically to
    the root); at most 60 iterations, stops at relative step 1e-15.
    """
    xr = math.pow(d, 1.0 / (n + 1))
    hp = h
    for j in range(n):
        a = hp * k[j]
        hp *= h
        if a > 0.0:
            cand = math.pow(d / a, 1.0 / (n - j))
            if cand < xr:
                xr = cand
    for _ in range(60):
        poly = 1.0
        dpoly = 0.0
        hp = h
        for j in range(n):
            dpoly = dpoly * xr + poly
            poly = poly * xr + hp * k[j]
            hp *= h
        dpoly = dpoly * xr + poly
        poly = poly * xr - d
        if poly <= 0.0:
            break
        xn = xr - poly / dpoly
        if xn >= xr:
            break
        if xn <= 0.0:  # cannot happen in exact arithmetic; keep the bracket [0, xr]
            xn = 0.5 * xr
        done = xr - xn <= 1e-15 * xr
        xr = xn
        if done:
            break
    return xr


@njit(cache=True, error_model="numpy", inline="always")
def red_implicit(x, u, p, tau, y):
    """Implicit Euler RED: closed-form STD for n = 1, scalar root + back-substitution for n >= 2.

    Naive implicit Euler of the non-recursive form (docs: models/discretizations#implicit-red). With
    ``a_j = h^(j+1) k_j`` (``k = p.k``) and ``b = sum_m h^m z_m - y_k``, ``e+`` solves
    ``e+ + sum_j a_j ⌈e+⌋^((n-j)/(n+1)) = b`` (the j = n term set-valued): if
    ``|b| <= a_n`` then ``e+ = 0``; otherwise ``|e+| = x^(n+1)`` with x the
    unique positive root of a polynomial (:func:`_implicit_root`). Then
    ``z_n+ = z_n - h k_n s`` and upwards ``z_j+ = z_j + h(-k_j ⌈e+⌋^((n-j)/(n+1)) + z_(j+1)+)``;
    ``z_0+ = y_k + e+``.

    Parameters
    ----------
    x : float64[n+1]
        State ``(z_0, ..., z_n)``; x_k on entry, x_(k+1) on return.
    u : float64[1]
        ``u[0] = f(t_k)``.
    p : named tuple
        ``p.k`` (float64[n+1]): non-recursive coefficients ``kappa[j] L^((j+1)/(n+1))``
        (:func:`nonrecursive_coefficients`); for n = 1 ``(k_sqrt, k_sign)``.
    tau : float
        Sample period h [s].
    y : float64[n+1]
        Output: the new state, labelled t_k (docs: models/conventions#time-alignment).

    Notes
    -----
    The recursive and non-recursive forms have the same right-hand side, so
    this kernel is the implicit Euler scheme of both. It keeps chattering
    freedom (TV(z_i)/TV(f^(i)) ≈ 1) and independence of an overestimated L,
    but loses Levant's order: on sin t the z_1 error is ≈ 0.5 h and the z_2
    error ≈ 1.0 h (docs: models/discretizations#implicit-red, Seeber arXiv:2404.02770), in general
    ≈ (i h/2)|f^(i+1)| (z_i lags i half-steps), i.e. O(h) for every i >= 1
    instead of O(h^(n-i+1)). The output is labelled t_k, so the lag shows
    as this error.

    Round-off floor: on the sliding set z_n absorbs ``b / h^n``, so rounding
    of the other z_j (≈ 1e-16 relative) is amplified by ≈ h^(1-n) in z_n.
    Measured on sin t (TV(z_n)/TV(f^(n)), L = 1 / L = 100): clean (1.00) for
    n <= 5 at h = 1e-2 and n <= 3 at h = 1e-3; n = 5, h = 1e-3: 1.6 / 166;
    n = 3, h = 1e-4: 1.6 / 20. Prefer n <= 3 with the implicit scheme.

    Examples
    --------
    From rest reading ``f = 1`` (n = 2, τ = 0.1): off the sliding set, z_2 moves by ``τ k_2``:

    >>> from slidingmode.algorithms import kernel_params
    >>> x, y = np.zeros(3), np.zeros(3)
    >>> red_implicit(x, np.array([1.0]), kernel_params(k=[2.0, 2.12, 1.1]), 0.1, y)
    >>> np.round(y, 4).tolist()
    [0.194, 0.2083, 0.11]
    """
    k = p.k
    n = x.shape[0] - 1
    f = u[0]
    h = tau
    if n == 1:
        _, z0, z1 = std_implicit_solve(x[0], x[1], f, h, k[0], k[1])
        x[0] = z0
        x[1] = z1
        y[0] = z0
        y[1] = z1
        return
    # b = (z_0 - y) + h (z_1 + h (z_2 + ...)): z_0 - y first (exact when close), so the rounding
    # of b is relative to |b|, not to |z_0|; z_n absorbs b / h^n on the sliding set
    b = x[n]
    for m in range(n - 1, 0, -1):
        b = x[m] + h * b
    b = (x[0] - f) + h * b
    an = h ** (n + 1) * k[n]
    ab = abs(b)
    if ab <= an:
        s_set = b / an  # element of Sign(0)
        s = 0.0
        r = 0.0
    else:
        s = sgn(b)
        s_set = s
        r = _implicit_root(k, n, h, ab - an)
    x[n] = x[n] - h * k[n] * s_set
    y[n] = x[n]
    for j in range(n - 1, 0, -1):
        x[j] = x[j] + h * (-k[j] * s * r ** (n - j) + x[j + 1])
        y[j] = x[j]
    x[0] = f + s * r ** (n + 1)
    y[0] = x[0]
