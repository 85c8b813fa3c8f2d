"""Sliding-mode observers for ``ẋ1 = x2, ẋ2 = F`` (eq. (18.37)), docs: models/observers.

Super-twisting observer (STO) [Davila, Fridman & Levant, IEEE TAC 50(11), 2005]::

    x̂̇1 = x̂2 + λ ⌈x1 - x̂1⌋^(1/2),     x̂̇2 = F̂ + α sign(x1 - x̂1)

with the nominal F̂ (0 if unknown) and ``|F - F̂| <= f⁺``; rule of thumb α ≈ 1.1 f⁺,
λ ≈ 1.5 √f⁺. Kernel layout: ``x = (x̂1, x̂2)``, ``u = (x1,)`` or ``(x1, F̂)``,
named parameters ``p.alpha`` (α), ``p.lam`` (λ), ``y = (x̂1, x̂2)`` from the *post-update* state
(docs: models/conventions: after
reading y_k the ``euler`` state is labelled t_(k+1), the ``implicit`` one t_k). The
``implicit`` step is the implicit STD of docs: models/discretizations#implicit-std with ``z_1 = x̂2 + τ F̂``.

Step-by-step observer, eq. (18.38) as corrected in docs: models/observers#step-by-step [Floquet & Barbot,
Int. J. Systems Science 38, 2007]; ``e1 = x1 - x̂1``, ``e2 = x̃2 - x̂2``::

    x̂̇1 = x̃2 + λ1 ⌈e1⌋^(1/2)           x̃̇2 = α1 sign e1
    x̂̇2 = E1 [Θ̃ + λ2 ⌈e2⌋^(1/2)]        Θ̃̇ = E2 α2 sign e2
    E_i = 1 if |e_i| <= ε_i else 0  (automatic) or fixed by the user

Kernel layout (``euler`` only): ``x = (x̂1, x̃2, x̂2, Θ̃)``, ``u = (x1,)``, named parameters
``p.alpha1``, ``p.lam1``, ``p.alpha2``, ``p.lam2``, ``p.E1``, ``p.E2``, ``p.eps1``, ``p.eps2``,
``p.auto``, ``p.velocity_hat`` where ``auto = 1`` selects the automatic flags and
``velocity_hat = 1`` outputs x̂2 instead of x̃2; ``y = (velocity, acceleration)`` from the
*pre-update* state: velocity x̃2 (or x̂2) and acceleration x̂̇2, or Θ̃ while E2 = 1 (labelled t_k).

Examples
--------
The two STO steps from ``x̂ = (0, 0)`` reading ``x1 = 1`` (α = 1.1, λ = 1.5, τ = 0.1). The Euler step
corrects with the old error, ``x̂1⁺ = τ λ ⌈1⌋^(1/2)``; the implicit step with the new one, so that
``x̂1⁺ = τ (x̂2⁺ + λ ⌈x1 - x̂1⁺⌋^(1/2))``:

>>> import numpy as np
>>> from slidingmode.algorithms import kernel_params
>>> p = kernel_params(alpha=1.1, lam=1.5)
>>> for step in (sto_update_euler, sto_update_implicit):
...     x, y = np.zeros(2), np.zeros(2)
...     step(x, np.array([1.0]), p, 0.1, y)
...     print(step.__name__, np.round(y, 6).tolist())
sto_update_euler [0.15, 0.11]
sto_update_implicit [0.149346, 0.11]
>>> bool(np.isclose(y[0], 0.1 * (y[1] + 1.5 * np.sqrt(1.0 - y[0]))))
True
"""

from __future__ import annotations

import collections

import numpy as np

from slidingmode._jit import njit
from slidingmode.algorithms._levant import std_implicit_solve
from slidingmode.algorithms._util import sgn, spow
from slidingmode.params import positive

__all__ = [
    "sto_update_euler",
    "sto_update_implicit",
    "sbs_update_euler",
    "sto_observe",
    "sbs_observe",
]

# named parameters of the offline runs (module-level classes, so Numba's on-disk cache finds them again)
_STOParams = collections.namedtuple("_STOParams", ("alpha", "lam"))
_SBSParams = collections.namedtuple("_SBSParams", ("alpha1", "lam1", "alpha2", "lam2", "E1", "E2", "eps1",
                                                   "eps2", "auto", "velocity_hat"))


@njit(cache=True, error_model="numpy")
def sto_update_euler(x, u, p, tau, y):
    """Engine kernel: super-twisting observer, explicit Euler (post-update outputs; see the module example)."""
    e = u[0] - x[0]
    fhat = u[1] if u.shape[0] > 1 else 0.0
    x1, x2 = x[0], x[1]
    x[0] = x1 + tau * (x2 + p.lam * spow(e, 0.5))
    x[1] = x2 + tau * (fhat + p.alpha * sgn(e))
    y[0] = x[0]
    y[1] = x[1]


@njit(cache=True, error_model="numpy")
def sto_update_implicit(x, u, p, tau, y):
    """Engine kernel: super-twisting observer, implicit Euler in closed form
    (docs: models/discretizations#implicit-std); compared with :func:`sto_update_euler` in the module example.
    """
    fhat = u[1] if u.shape[0] > 1 else 0.0
    _, z0, z1 = std_implicit_solve(x[0], x[1] + tau * fhat, u[0], tau, p.lam, p.alpha)
    x[0] = z0
    x[1] = z1
    y[0] = x[0]
    y[1] = x[1]


@njit(cache=True, error_model="numpy")
def sbs_update_euler(x, u, p, tau, y):
    """Engine kernel: step-by-step observer, eq. (18.38) corrected, explicit Euler.

    Outputs ``(velocity, acceleration)`` from the pre-update state.

    Examples
    --------
    With the chapter's gains and fixed flags (1, 0), from rest reading ``x1 = 0.01``: ``x̂1`` moves by
    ``τ λ1 ⌈e1⌋^(1/2) = 0.001`` and ``x̃2`` by ``τ α1 = 0.1``; the outputs are the old state's:

    >>> import numpy as np
    >>> from slidingmode.algorithms import kernel_params
    >>> p = kernel_params(alpha1=100.0, lam1=10.0, alpha2=200.0, lam2=750.0, E1=1.0, E2=0.0, eps1=1e-3,
    ...                   eps2=1e-3, auto=0.0, velocity_hat=0.0)
    >>> x, y = np.zeros(4), np.zeros(2)
    >>> sbs_update_euler(x, np.array([0.01]), p, 1e-3, y)
    >>> np.round(x, 6).tolist(), np.round(y, 6).tolist()
    ([0.001, 0.1, 0.0, 0.0], [0.0, 0.0])
    """
    x1h, x2t, x2h, th = x[0], x[1], x[2], x[3]
    e1 = u[0] - x1h
    e2 = x2t - x2h
    if p.auto > 0.5:
        E1 = 1.0 if abs(e1) <= p.eps1 else 0.0
        E2 = 1.0 if abs(e2) <= p.eps2 else 0.0
    else:
        E1 = p.E1
        E2 = p.E2
    d1 = x2t + p.lam1 * spow(e1, 0.5)
    d2 = p.alpha1 * sgn(e1)
    d3 = E1 * (th + p.lam2 * spow(e2, 0.5))
    d4 = E2 * p.alpha2 * sgn(e2)
    y[0] = x2h if p.velocity_hat > 0.5 else x2t
    y[1] = th if E2 > 0.5 else d3
    x[0] = x1h + tau * d1
    x[1] = x2t + tau * d2
    x[2] = x2h + tau * d3
    x[3] = th + tau * d4


@njit(cache=True, error_model="numpy")
def _run_sto(implicit, X, U, p, tau, Y):
    # X: (B, nx) initial states (overwritten), U: (B, n, nu), Y: (B, n, ny)
    for b in range(U.shape[0]):
        x = X[b]
        for k in range(U.shape[1]):
            if implicit:
                sto_update_implicit(x, U[b, k], p, tau, Y[b, k])
            else:
                sto_update_euler(x, U[b, k], p, tau, Y[b, k])


@njit(cache=True, error_model="numpy")
def _run_sbs(X, U, p, tau, Y):
    # as _run_sto; the step-by-step observer has its own parameter tuple
    for b in range(U.shape[0]):
        x = X[b]
        for k in range(U.shape[1]):
            sbs_update_euler(x, U[b, k], p, tau, Y[b, k])


def _samples(name: str, y: np.ndarray) -> np.ndarray:
    arr = np.asarray(y, dtype=float)
    if arr.ndim < 1 or arr.shape[-1] < 1:
        raise ValueError(f"{name}: expected shape (*batch, n) with n >= 1, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        k = int(np.argwhere(~np.isfinite(arr))[0][-1])
        raise ValueError(f"{name}: samples must be finite (first non-finite sample at index {k})")
    return arr


def _vector(name: str, value, size: int) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.shape != (size,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}={value!r}: expected {size} finite numbers")
    return v


def sto_observe(
    y: np.ndarray,
    dt: float,
    *,
    alpha: float,
    lam: float,
    F_hat: np.ndarray | None = None,
    discretization: str = "euler",
    x0: tuple[float, float] = (0.0, 0.0),
) -> tuple[np.ndarray, np.ndarray]:
    """Run the super-twisting observer offline on samples of x1.

    Parameters
    ----------
    y : array_like, shape (*batch, n)
        Samples ``x1(k dt)`` [x1 unit].
    dt : float
        Sample period [s].
    alpha, lam : float
        Gains of ``sign(e)`` [x1/s²] and ``⌈e⌋^(1/2)`` [x1^(1/2)/s].
    F_hat : array_like, shape broadcastable to y, optional
        Nominal ``F`` at the samples (default 0).
    discretization : {"euler", "implicit"}
    x0 : (float, float)
        Initial ``(x̂1, x̂2)``.

    Returns
    -------
    t : ndarray, shape (n,)
        Label times: ``(k+1) dt`` for ``euler``, ``k dt`` for ``implicit`` (docs: models/conventions#time-alignment).
    x_hat : ndarray, shape (*batch, n, 2)
        ``(x̂1, x̂2)`` available right after reading sample k.

    Examples
    --------
    >>> import numpy as np
    >>> dt = 1e-3
    >>> t = dt * np.arange(20001)
    >>> tl, xh = sto_observe(np.sin(t), dt, alpha=1.1, lam=1.5)
    >>> bool(np.max(np.abs(xh[-5000:, 1] - np.cos(tl[-5000:]))) < 5e-3)
    True
    """
    arr = _samples("y", y)
    dt = positive("dt", dt)
    alpha = positive("alpha", alpha)
    lam = positive("lam", lam)
    kinds = ("euler", "implicit")
    if discretization not in kinds:
        raise ValueError(f"discretization={discretization!r}; expected one of {sorted(kinds)}")
    batch, n = arr.shape[:-1], arr.shape[-1]
    flat = arr.reshape(-1, n)
    if F_hat is None:
        fh = np.zeros_like(flat)
    else:
        try:
            fh = np.broadcast_to(np.asarray(F_hat, dtype=float), arr.shape).reshape(-1, n)
        except ValueError:
            raise ValueError(f"F_hat: shape {np.shape(F_hat)} does not broadcast to the samples' "
                             f"shape {arr.shape}") from None
    U = np.ascontiguousarray(np.stack([flat, fh], axis=-1))
    X = np.tile(_vector("x0", x0, 2), (flat.shape[0], 1))
    Y = np.empty((flat.shape[0], n, 2))
    _run_sto(discretization == "implicit", X, U, _STOParams(alpha=alpha, lam=lam), dt, Y)
    shift = 1 if discretization == "euler" else 0
    return dt * (np.arange(n) + shift), Y.reshape(*batch, n, 2)


def sbs_observe(
    y: np.ndarray,
    dt: float,
    *,
    alpha1: float,
    lam1: float,
    alpha2: float,
    lam2: float,
    E: tuple[float, float] | str = (1.0, 0.0),
    eps: tuple[float, float] = (1e-3, 1e-3),
    velocity: str = "tilde",
    x0: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run the step-by-step observer (eq. (18.38) corrected) offline on samples of x1.

    Parameters
    ----------
    y : array_like, shape (*batch, n)
        Samples ``x1(k dt)``.
    dt : float
        Sample period [s].
    alpha1, lam1, alpha2, lam2 : float
        Gains of eq. (18.38) (chapter: 100, 10, 200, 750).
    E : (float, float) or "auto"
        Fixed flags ``(E1, E2)`` in {0, 1} (chapter: (1, 0)), or ``"auto"`` for
        ``E_i = 1`` iff ``|e_i| <= eps_i``.
    eps : (float, float)
        Thresholds ``(ε1, ε2)`` of the automatic flags.
    velocity : {"tilde", "hat"}
        Velocity output x̃2 (default) or the smoother x̂2.
    x0 : 4 floats
        Initial ``(x̂1, x̃2, x̂2, Θ̃)``.

    Returns
    -------
    t : ndarray, shape (n,)
        Label times ``k dt`` (pre-update state).
    v, a : ndarray, shape (*batch, n)
        Velocity and acceleration estimates.

    Examples
    --------
    >>> import numpy as np
    >>> dt = 1e-4
    >>> t = dt * np.arange(100001)
    >>> tl, v, a = sbs_observe(np.sin(t), dt, alpha1=2.0, lam1=2.0, alpha2=2.0, lam2=3.0, E=(1, 1))
    >>> bool(np.max(np.abs(v[-20000:] - np.cos(tl[-20000:]))) < 1e-2)
    True
    """
    arr = _samples("y", y)
    dt = positive("dt", dt)
    gains = [positive(nm, val) for nm, val in
             (("alpha1", alpha1), ("lam1", lam1), ("alpha2", alpha2), ("lam2", lam2))]
    if isinstance(E, str):
        if E != "auto":
            raise ValueError(f"E={E!r}; expected 'auto' or a pair of flags in {{0, 1}}")
        flags, auto = (0.0, 0.0), 1.0
    else:
        flags = tuple(float(e) for e in E)
        if len(flags) != 2 or any(e not in (0.0, 1.0) for e in flags):
            raise ValueError(f"E={E!r}; expected 'auto' or a pair of flags in {{0, 1}}")
        auto = 0.0
    eps_v = [positive(nm, val) for nm, val in zip(("eps1", "eps2"), _vector("eps", eps, 2))]
    if velocity not in ("tilde", "hat"):
        raise ValueError(f"velocity={velocity!r}; expected 'tilde' or 'hat'")
    p = _SBSParams(*gains, *flags, *eps_v, auto=auto, velocity_hat=1.0 if velocity == "hat" else 0.0)
    batch, n = arr.shape[:-1], arr.shape[-1]
    U = np.ascontiguousarray(arr.reshape(-1, n, 1))
    X = np.tile(_vector("x0", x0, 4), (U.shape[0], 1))
    Y = np.empty((U.shape[0], n, 2))
    _run_sbs(X, U, p, dt, Y)
    return dt * np.arange(n), Y[..., 0].reshape(*batch, n), Y[..., 1].reshape(*batch, n)
