"""Offline differentiation of sampled signals with Levant's robust exact differentiator.

:func:`differentiate` runs the same kernels as the :class:`~slidingmode.blocks.Levant`
block (:mod:`slidingmode.algorithms._levant`) over stored samples, in one
compiled loop, and returns a :class:`Derivatives` result.
"""

from __future__ import annotations

import collections
import dataclasses
from typing import Any

import numpy as np

from slidingmode._jit import njit
from slidingmode.algorithms._levant import (
    default_lam,
    nonrecursive_coefficients,
    recursive_coefficients,
    red_implicit,
    red_nonrecursive_euler,
    red_nonrecursive_taylor,
    red_recursive_euler,
    red_recursive_taylor,
)
from slidingmode.params import positive

__all__ = ["Derivatives", "differentiate", "METHODS", "FORMS"]

METHODS: tuple[str, ...] = ("euler", "taylor", "implicit")
"""Discretizations accepted by :func:`differentiate` (docs: models/discretizations)."""

FORMS: tuple[str, ...] = ("recursive", "nonrecursive")
"""Forms of the RED (docs: models/differentiators#red); identical right-hand sides up to round-off."""

# the kernels' named parameter ``p.k`` (the coefficients Levant.kernel_values computes); a module-level
# class, so Numba's on-disk cache of the compiled loop recognises it in the next process
_REDParams = collections.namedtuple("_REDParams", ("k",))

# scheme codes of the compiled loop; "implicit" is one scheme for both forms
_SCHEME = {("recursive", "euler"): 0, ("recursive", "taylor"): 1, ("nonrecursive", "euler"): 2,
           ("nonrecursive", "taylor"): 3, ("recursive", "implicit"): 4, ("nonrecursive", "implicit"): 4}


@dataclasses.dataclass(frozen=True, eq=False)
class Derivatives:
    """Estimates of an offline :func:`differentiate` call.

    Attributes
    ----------
    z : numpy.ndarray, shape (*batch, N, order + 1)
        ``z[..., k, i]`` estimates f^(i) at ``time[k]``; it is the state right
        after reading sample k.
    time : numpy.ndarray, shape (N,)
        Label times [s] (docs: models/conventions#time-alignment): explicit schemes (``euler``,
        ``taylor``) label the state produced by reading sample k (taken at
        ``k dt``) with t_(k+1) = ``(k + 1) dt``, the implicit scheme with
        t_k = ``k dt``.
    order : int
        Differentiator order n.
    method : str
        Discretization used.
    form : str
        ``"recursive"`` or ``"nonrecursive"``.
    L : float
        Bound on |f^(n+1)| used [signal units / s^(n+1)].
    lam : numpy.ndarray, shape (order + 1,)
        Recursive gains used (``lam[0]`` on the z_0 term, ``lam[n]`` on sign).
    """

    z: np.ndarray
    time: np.ndarray
    order: int
    method: str
    form: str
    L: float
    lam: np.ndarray

    def derivative(self, i: int) -> np.ndarray:
        """Estimate of f^(i), shape (*batch, N): ``z[..., i]``."""
        return self.z[..., i]


@njit(cache=True, error_model="numpy", inline="always")
def _rows(scheme, samples, p, tau, x0, out):
    """Drive one kernel over ``samples`` (B, N); ``out`` (B, N, n+1) receives every output."""
    u = np.empty(1)
    for b in range(samples.shape[0]):
        x = x0[b].copy()  # one state per row: LLVM optimises this better than a refilled buffer
        row = samples[b]
        rows_out = out[b]
        for k in range(row.shape[0]):
            u[0] = row[k]
            y = rows_out[k]
            if scheme == 0:
                red_recursive_euler(x, u, p, tau, y)
            elif scheme == 1:
                red_recursive_taylor(x, u, p, tau, y)
            elif scheme == 2:
                red_nonrecursive_euler(x, u, p, tau, y)
            elif scheme == 3:
                red_nonrecursive_taylor(x, u, p, tau, y)
            else:
                red_implicit(x, u, p, tau, y)


@njit(cache=True, error_model="numpy")
def _run(scheme, samples, p, tau, x0, out):
    """:func:`_rows`; the cheap implicit scheme gets its own copy with a constant ``scheme``.

    LLVM then drops the dispatch from that loop (n = 1: 9.5 instead of 15 ns per
    sample); the explicit kernels are dominated by ``pow`` and share one copy
    (one copy per scheme would triple the compile time for no measurable gain).
    """
    if scheme == 4:
        _rows(4, samples, p, tau, x0, out)
    else:
        _rows(scheme, samples, p, tau, x0, out)


def _real_samples(samples: Any) -> np.ndarray:
    """``samples`` as a float array, or the error saying what was given (strings, complex numbers, masks)."""
    if np.ma.isMaskedArray(samples):
        mask = np.ma.getmaskarray(samples)
        if mask.any():  # the mask would be dropped and the hidden values differentiated as if they were data
            raise ValueError(f"differentiate: samples is a masked array with {int(mask.sum())} masked sample(s) "
                             f"(first at flat index {int(np.flatnonzero(mask)[0])}); the differentiator needs every "
                             "sample of a uniform grid: fill or interpolate them (samples.filled(...))")
        samples = np.ma.getdata(samples)
    raw = samples if isinstance(samples, np.ndarray) else np.asarray(samples)
    if raw.dtype.kind == "c":
        raise TypeError("differentiate: samples are complex; differentiate samples.real and samples.imag "
                        "separately")
    if raw.dtype.kind in "USO":
        try:
            return np.asarray(raw, dtype=float)
        except (TypeError, ValueError):
            first = next((v for v in raw.ravel() if not isinstance(v, (int, float, np.number))), raw.ravel()[:1])
            first = first.item() if isinstance(first, np.generic) else first
            raise TypeError(f"differentiate: samples must be real numbers, got {type(first).__name__} "
                            f"{first!r}") from None
    if raw.dtype.kind not in "biuf":
        raise TypeError(f"differentiate: samples must be real numbers, got dtype {raw.dtype}")
    return np.asarray(raw, dtype=float)


def _series(samples: Any, axis: int) -> tuple[np.ndarray, tuple[int, ...]]:
    """The samples as contiguous series ``(runs, N)`` with the time axis last, and the batch shape."""
    x = _real_samples(samples)
    if isinstance(axis, bool) or not isinstance(axis, (int, np.integer)):
        raise TypeError(f"differentiate: axis must be an integer, got {axis!r}")
    if x.ndim < 1:
        raise ValueError("differentiate: samples must have shape (*batch, N) with N >= 2 samples along axis, "
                         "got a scalar")
    if not -x.ndim <= axis < x.ndim:
        raise ValueError(f"differentiate: axis={axis} is out of range for samples of shape {x.shape} "
                         f"(ndim {x.ndim})")
    if x.shape[axis] < 2:
        other = 1 - axis % 2 if x.ndim == 2 else None
        hint = (f"; for a {'column' if other == 0 else 'row'} of {x.shape[other]} samples pass axis={other}"
                if other is not None and x.shape[other] >= 2 else "")
        raise ValueError(f"differentiate: samples of shape {x.shape} have {x.shape[axis]} sample(s) along "
                         f"axis={axis}; the time axis needs N >= 2{hint}")
    x = np.moveaxis(x, axis, -1)
    if not np.all(np.isfinite(x)):
        raise ValueError("differentiate: samples must be finite (found NaN or inf at flat index "
                         f"{int(np.flatnonzero(~np.isfinite(x))[0])})")
    return np.ascontiguousarray(x.reshape(-1, x.shape[-1])), x.shape[:-1]


def _lam(lam: Any, n: int) -> np.ndarray:
    """The differentiator's ``lam`` (n + 1 positive gains), Levant's tabulated ones by default."""
    if lam is None:
        try:
            return default_lam(n)
        except ValueError as err:
            raise ValueError(f"differentiate: {err}") from None
    lam_arr = np.array(lam, dtype=float)
    if lam_arr.shape != (n + 1,):
        raise ValueError(f"differentiate: lam must have shape (order + 1,) = ({n + 1},) for "
                         f"order={n}, got shape {lam_arr.shape}")
    if not np.all(np.isfinite(lam_arr) & (lam_arr > 0)):
        raise ValueError(f"differentiate: lam={lam_arr.tolist()} must be > 0 and finite")
    return lam_arr


def _initial(z0: Any, x2: np.ndarray, batch: tuple[int, ...], n: int) -> np.ndarray:
    """The initial estimates ``(runs, n + 1)``: ``z0`` for every series or per series, else the first sample."""
    nb, batched = x2.shape[0], bool(batch)
    if z0 is None:
        x0 = np.zeros((nb, n + 1))
        x0[:, 0] = x2[:, 0]
    else:
        x0 = np.array(z0, dtype=float)
        if x0.shape == (n + 1,):
            x0 = np.broadcast_to(x0, (nb, n + 1))
        elif batched and x0.shape == (*batch, n + 1):
            x0 = x0.reshape(nb, n + 1)
        else:
            want = f"({n + 1},)" + (f" or {(*batch, n + 1)}" if batched else "")
            raise ValueError(f"differentiate: z0 must have shape {want}, got shape {x0.shape}")
        if not np.all(np.isfinite(x0)):
            raise ValueError("differentiate: z0 must be finite")
        x0 = np.ascontiguousarray(x0)
    return x0


def differentiate(
    samples: Any,
    dt: float,
    *,
    order: int,
    L: float,
    method: str = "taylor",
    lam: Any = None,
    form: str = "recursive",
    z0: Any = None,
    axis: int = -1,
) -> Derivatives:
    """Estimate f, f', ..., f^(order) from uniform samples with Levant's RED.

    Parameters
    ----------
    samples : array_like, shape (*batch, N)
        Samples f(k dt), k = 0..N-1, along ``axis`` (N >= 2); the other axes
        are a batch of independent signals (each row equals the single call on
        that row, bit for bit). Real numbers only.
    dt : float
        Sample period [s], > 0.
    order : int
        Differentiator order n >= 1 (n = 1 is the super-twisting differentiator).
    L : float
        Bound on |f^(n+1)| [signal units / s^(n+1)], > 0. Choose with margin:
        docs: models/limitations#item-7 recommends L >= 2 sup|f^(n+1)|.
    method : {"taylor", "euler", "implicit"}
        Discretization (docs: models/discretizations). ``"taylor"`` (Livne & Levant 2014)
        attains Levant's accuracy ``mu_i L dt^(n-i+1)``; ``"euler"`` (the
        chapter's) lags intermediate derivatives by ≈ (dt/2)|f^(i+1)|;
        ``"implicit"`` is chattering-free and insensitive to an overestimated
        L but only O(dt) accurate for i >= 1.
    lam : array_like, shape (order + 1,), optional
        Recursive gains, all > 0; ``lam[0]`` multiplies the z_0 term and
        ``lam[n]`` the sign term. Default :func:`~slidingmode.algorithms.default_lam`
        (available for order <= 7).
    form : {"recursive", "nonrecursive"}
        Recursive (eq. (18.16)) or non-recursive form; the same right-hand
        side up to round-off. ``"implicit"`` solves the same equation for both.
    z0 : array_like, shape (order + 1,) or (*batch, order + 1), optional
        Initial state; default ``(samples[..., 0], 0, ..., 0)``.
    axis : int
        The time axis of ``samples`` (default -1, as in SciPy); a column
        vector of shape (N, 1) needs ``axis=0``. The other axes, in their
        order, are the batch axes of the result.

    Returns
    -------
    Derivatives
        ``z`` of shape (*batch, N, order + 1) and label ``time``
        of shape (N,): t_(k+1) for the explicit methods, t_k for ``implicit``
        (docs: models/conventions). Compare ``z[..., k, i]`` with f^(i)(time[k]).

    Raises
    ------
    ValueError, TypeError
        Naming the parameter and its allowed range.

    Notes
    -----
    The compiled loop calls the kernels of :mod:`slidingmode.algorithms._levant`
    (``red_recursive_taylor`` etc.), the ones the engine block runs. After the
    transient, without noise,
    :math:`|z_i - f^{(i)}| \\le \\mu_i L\\,dt^{n-i+1}`; with noise
    :math:`|\\eta| \\le \\varepsilon`,
    :math:`|z_i - f^{(i)}| \\le \\mu_i L^{i/(n+1)} \\varepsilon^{(n-i+1)/(n+1)}`
    (Levant 2003; docs: models/differentiators#accuracy).

    Examples
    --------
    >>> t = np.arange(20001) * 1e-3
    >>> d = differentiate(np.sin(t), 1e-3, order=2, L=1.0)
    >>> d.z.shape, float(d.time[-1])
    ((20001, 3), 20.001)
    >>> err = np.abs(d.z[-5000:, 1] - np.cos(d.time[-5000:])).max()
    >>> bool(err < 15 * 1e-3**2)
    True
    """
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)):
        raise TypeError(f"differentiate: order must be an integer >= 1, got {order!r}")
    if order < 1:
        raise ValueError(f"differentiate: order={order!r} must be an integer >= 1")
    n = int(order)
    dt = positive("dt", dt, "s", owner="differentiate")
    L = positive("L", L, f"signal/s^{n + 1}", owner="differentiate")
    if method not in METHODS:
        raise ValueError(f"differentiate: method={method!r}; expected one of {list(METHODS)}")
    if form not in FORMS:
        raise ValueError(f"differentiate: form={form!r}; expected one of {list(FORMS)}")

    x2, batch = _series(samples, axis)
    batched = bool(batch)
    nb, ns = x2.shape
    lam_arr = _lam(lam, n)
    x0 = _initial(z0, x2, batch, n)
    if form == "recursive" and method != "implicit":
        k = recursive_coefficients(lam_arr, L)
    else:
        k = nonrecursive_coefficients(lam_arr, L)
    out = np.empty((nb, ns, n + 1))
    _run(_SCHEME[form, method], x2, _REDParams(k=np.ascontiguousarray(k)), dt, x0, out)
    shift = 0.0 if method == "implicit" else 1.0
    time = np.arange(shift, ns + shift, dtype=float)
    time *= dt
    if not np.all(np.isfinite(out)):  # finite inputs, non-finite estimates: float64 overflowed on the way
        j, i, _ = np.unravel_index(int(np.flatnonzero(~np.isfinite(out))[0]), out.shape)
        where = f"sample {i}" + (f" of series {j}" if batched else "")
        raise OverflowError(f"differentiate: the estimates overflowed float64 at {where} (label time t = "
                            f"{time[i]:.6g} s) with dt={dt!r} s, L={L!r} and max |samples| = "
                            f"{float(np.max(np.abs(x2))):.3g}; rescale the signal or the time unit so that the "
                            "samples, L and the derivatives stay well inside ±1e154")

    lam_arr.setflags(write=False)
    return Derivatives(z=out.reshape(*batch, ns, n + 1), time=time, order=n, method=method, form=form,
                       L=L, lam=lam_arr)
