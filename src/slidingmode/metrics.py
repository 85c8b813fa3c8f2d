"""Metrics on sampled signals: chattering, accuracy, settling, effort, theory-scaled ratios.

Plain NumPy functions of signals, at the foundation of the package (they import only NumPy), so
the scenarios' checks and :mod:`slidingmode.analysis` (which re-exports every name here) share one
definition of each metric.

Every metric takes ``(t, x)``: a time vector ``t`` of shape (n,) and samples ``x`` of shape
``(*batch, n)`` (time last), and returns one value per leading index, shape ``(*batch,)``.
A :class:`~slidingmode.SimResult` (or any object with ``.time`` and ``[name]``) can be
passed instead, as ``metric(result, "block.port")``. A wide signal of shape
``(*batch, n, width)`` (the engine's layout for ports wider than 1) is accepted too and gives
``(*batch, width)``.

``window=(t0, t1)`` restricts a metric to the samples with ``t0 <= t <= t1`` (either end may
be ``None``); integrals use the trapezoidal rule on the given (possibly non-uniform) grid.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "total_variation",
    "high_frequency_amplitude",
    "rms_error",
    "max_error",
    "settling_time",
    "reaching_time",
    "control_effort",
    "theory_ratio",
    "loglog_fit",
    "LogLogFit",
]


def _series(t: Any, x: Any) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(x, str):
        if not hasattr(t, "time"):
            raise TypeError(f"a signal name ({x!r}) needs a result with .time as first argument, "
                            f"got {type(t).__name__}")
        t, x = t.time, t[x]
    tt = np.asarray(t, dtype=float)
    xx = np.asarray(x, dtype=float)
    if tt.ndim != 1 or tt.size < 2:
        raise ValueError(f"t: expected a 1-D time vector with at least 2 samples, got shape {tt.shape}")
    if not np.all(np.diff(tt) > 0):
        raise ValueError("t: times must be strictly increasing")
    n = tt.size
    if xx.ndim >= 1 and xx.shape[-1] == n:
        return tt, xx
    if xx.ndim >= 2 and xx.shape[-2] == n:
        return tt, np.moveaxis(xx, -2, -1)
    raise ValueError(f"x: expected shape (*batch, {n}) or (*batch, {n}, width) to match t, got {xx.shape}")


def _window(t: np.ndarray, x: np.ndarray, window) -> tuple[np.ndarray, np.ndarray]:
    if window is None:
        return t, x
    try:
        t0, t1 = window
    except (TypeError, ValueError):
        raise TypeError(f"window: expected (t0, t1) with None for an open end, got {window!r}") from None
    tol = 1e-9 * float(np.max(np.abs(t))) + 1e-12
    mask = np.ones(t.size, dtype=bool)
    if t0 is not None:
        mask &= t >= float(t0) - tol
    if t1 is not None:
        mask &= t <= float(t1) + tol
    if mask.sum() < 2:
        raise ValueError(f"window={window!r} holds {int(mask.sum())} samples of t in "
                         f"[{t[0]:g}, {t[-1]:g}]; need at least 2")
    return t[mask], x[..., mask]


def _trapz(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    dt = np.diff(t)
    return np.sum(0.5 * (y[..., 1:] + y[..., :-1]) * dt, axis=-1)


def _reference(t: np.ndarray, x: np.ndarray, reference) -> np.ndarray:
    ref = np.asarray(reference(t) if callable(reference) else reference, dtype=float)
    if ref.ndim >= 2 and ref.shape[-2] == t.size and ref.shape[-1] != t.size:
        ref = np.moveaxis(ref, -2, -1)  # (*batch, n, width), the engine's layout of wide signals
    return x - ref


def total_variation(t: Any, x: Any, *, window=None, per_second: bool = False) -> np.ndarray:
    """Total variation ``Σ_k |x_(k+1) - x_k|`` of a sampled signal (optionally per second).

    Parameters
    ----------
    t : array_like, shape (n,), or a result
        Sample times [s].
    x : array_like, shape (*batch, n), or a signal name
        Samples.
    window : (t0, t1), optional
        Time window.
    per_second : bool
        Divide by the window's duration ``t_last - t_first`` (a chattering measure:
        the explicit sign law gives ``≈ 2k/tau``, a chattering-free law ``≈ TV`` of the
        disturbance, docs: models/discretizations).

    Returns
    -------
    ndarray, shape (*batch,)

    Examples
    --------
    On the sliding set the explicit sign law ``u = -k sign σ`` switches every sample, so
    ``TV(u)`` per second is ``2k/τ``; a smooth control of the same size, ``-k sin 2πt``, gives
    ``4k`` per period:

    >>> import numpy as np
    >>> tau, k = 1e-3, 3.0
    >>> t = tau * np.arange(1001)                  # one second at the sample period
    >>> u_sign = -k * (-1.0) ** np.arange(1001)    # σ changes sign every sample
    >>> u_smooth = -k * np.sin(2 * np.pi * t)
    >>> total_variation(t, np.stack([u_sign, u_smooth]), per_second=True).round(6).tolist()
    [6000.0, 12.0]
    """
    t, x = _series(t, x)
    t, x = _window(t, x, window)
    tv = np.sum(np.abs(np.diff(x, axis=-1)), axis=-1)
    return tv / (t[-1] - t[0]) if per_second else tv


def high_frequency_amplitude(t: Any, x: Any, *, width: float, window=None, measure: str = "ptp") -> np.ndarray:
    """Amplitude of the high-frequency part ``x - MA_width(x)`` of a signal (chattering).

    The low-frequency part is the centred moving average over ``width`` seconds (a box of
    ``m = 2·round(width/(2 dt)) + 1`` samples on the uniform grid ``dt``), evaluated only where
    the whole box lies inside the record; the residual is measured on the window.

    Parameters
    ----------
    t, x : see :func:`total_variation`
    width : float
        Averaging width [s]; choose several chattering periods and well below the time scale
        of the useful signal.
    window : (t0, t1), optional
    measure : {"ptp", "rms", "max"}
        Peak-to-peak ``max - min`` of the residual, its RMS (trapezoidal), or ``max |·|``.

    Returns
    -------
    ndarray, shape (*batch,)

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 10.0, 1e-3)
    >>> x = np.sin(t) + 0.01 * np.sign(np.sin(2 * np.pi * 50 * t + 0.1))
    >>> round(float(high_frequency_amplitude(t, x, width=0.1, window=(1.0, 9.0))), 2)
    0.02
    """
    t, x = _series(t, x)
    dt = np.diff(t)
    if not np.allclose(dt, dt[0], rtol=1e-6, atol=0.0):
        raise ValueError("high_frequency_amplitude: t must be uniformly spaced")
    if measure not in ("ptp", "rms", "max"):
        raise ValueError(f"measure={measure!r}; expected one of ['max', 'ptp', 'rms']")
    if not (np.isfinite(width) and width > 0):
        raise ValueError(f"width={width!r} [s] must be > 0 and finite")
    half = int(round(float(width) / (2.0 * dt[0])))
    if half < 1:
        raise ValueError(f"width={width!r} [s] must be >= 2 samples (dt={dt[0]:g} s)")
    m = 2 * half + 1
    if m > t.size:
        raise ValueError(f"width={width!r} [s] is longer than the record ({t[-1] - t[0]:g} s)")
    c = np.cumsum(np.concatenate([np.zeros(x.shape[:-1] + (1,)), x], axis=-1), axis=-1)
    ma = (c[..., m:] - c[..., :-m]) / m
    tc = t[half:t.size - half]
    res = x[..., half:t.size - half] - ma
    tc, res = _window(tc, res, window)
    if measure == "ptp":
        return np.max(res, axis=-1) - np.min(res, axis=-1)
    if measure == "max":
        return np.max(np.abs(res), axis=-1)
    return np.sqrt(_trapz(tc, res * res) / (tc[-1] - tc[0]))


def rms_error(t: Any, x: Any, reference: float | np.ndarray | Callable = 0.0, *, window=None,
              rule: str = "trapezoid") -> np.ndarray:
    """Root-mean-square of ``x - reference`` over the window, ``sqrt(∫ e² dt / T)`` (trapezoidal).

    Parameters
    ----------
    t, x : see :func:`total_variation`
    reference : float, array_like or callable
        A number, an array broadcastable to ``x`` (full record), or a function of ``t``. With the
        default 0 it is the RMS of ``x``.
    window : (t0, t1), optional
    rule : {"trapezoid", "samples"}
        ``"trapezoid"``: ``sqrt(∫ e² dt / T)`` by the trapezoidal rule on the (possibly non-uniform)
        grid. ``"samples"``: ``sqrt(mean_k e_k²)``, every sample of the window weighted alike (the
        scenarios' tracking errors on their uniform grids; it differs from the trapezoid by O(1/n),
        the end samples weighing a whole sample instead of half).

    Returns
    -------
    ndarray, shape (*batch,)

    Examples
    --------
    Tracking a reference with a 50 Hz ripple of amplitude 0.02: the error's RMS is ``0.02/√2``.

    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 1001)
    >>> x = np.cos(2 * np.pi * t) + 0.02 * np.sin(2 * np.pi * 50 * t)
    >>> round(float(rms_error(t, x, lambda s: np.cos(2 * np.pi * s))), 6)
    0.014142

    The two rules on three samples: the trapezoid weighs the end samples half, ``sqrt(4.5 / 2)``;
    ``"samples"`` weighs each alike, ``sqrt(9 / 3)``:

    >>> [float(rms_error([0.0, 1.0, 2.0], [3.0, 0.0, 0.0], rule=r)) for r in ("trapezoid", "samples")]
    [1.5, 1.7320508075688772]
    """
    if rule not in ("trapezoid", "samples"):
        raise ValueError(f"rule={rule!r}; expected 'samples' or 'trapezoid'")
    t, x = _series(t, x)
    e = _reference(t, x, reference)
    t, e = _window(t, e, window)
    if rule == "samples":
        return np.sqrt(np.mean(e * e, axis=-1))
    return np.sqrt(_trapz(t, e * e) / (t[-1] - t[0]))


def max_error(t: Any, x: Any, reference: float | np.ndarray | Callable = 0.0, *, window=None) -> np.ndarray:
    """Maximum of ``|x - reference|`` over the window's samples.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> max_error(t, np.stack([t, -2 * t]), window=(0.0, 0.5)).tolist()
    [0.5, 1.0]
    """
    t, x = _series(t, x)
    e = _reference(t, x, reference)
    t, e = _window(t, e, window)
    return np.max(np.abs(e), axis=-1)


def settling_time(t: Any, e: Any, *, band: float, hold: float | None = None, window=None) -> np.ndarray:
    """First time after which ``|e| <= band`` holds (to the end, or for ``hold`` seconds).

    Parameters
    ----------
    t, e : see :func:`total_variation`
    band : float
        Tolerance band, ``> 0``.
    hold : float, optional
        If given, the first sample time ``t_s`` with ``|e| <= band`` on all samples of
        ``[t_s, t_s + hold]`` (``t_s + hold`` must lie in the record); otherwise the first
        time after which ``|e|`` stays in the band until the end of the record.
    window : (t0, t1), optional
        Search only in this window.

    Returns
    -------
    ndarray, shape (*batch,)
        Settling times [s]; NaN where the signal does not settle.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 10.0, 100001)
    >>> round(float(settling_time(t, np.exp(-t), band=1e-2)), 3)   # ln 100
    4.605
    >>> float(settling_time(t, np.exp(-t) * np.cos(20 * t), band=1e-2, hold=8.0))
    nan
    """
    t, e = _series(t, e)
    t, e = _window(t, e, window)
    band = float(band)
    if not (np.isfinite(band) and band > 0):
        raise ValueError(f"band={band!r} must be > 0")
    outside = np.abs(e) > band
    n = t.size
    idx = np.arange(n)
    # next_out[..., i]: index of the first outside sample at or after i (n if none)
    cand = np.where(outside, idx, n)
    next_out = np.flip(np.minimum.accumulate(np.flip(cand, axis=-1), axis=-1), axis=-1)
    tol = 1e-9 * float(np.max(np.abs(t))) + 1e-12
    if hold is None:
        ok = next_out == n
    else:
        hold = float(hold)
        if not (np.isfinite(hold) and hold > 0):
            raise ValueError(f"hold={hold!r} [s] must be > 0")
        t_ext = np.append(t, np.inf)
        ok = (~outside) & (t_ext[next_out] > t + hold + tol) & (t + hold <= t[-1] + tol)
    first = np.argmax(ok, axis=-1)
    found = np.any(ok, axis=-1)
    return np.where(found, t[first], np.nan)


def reaching_time(t: Any, s: Any, *, band: float, window=None) -> np.ndarray:
    """First sample time with ``|s| <= band`` (reaching of the sliding set); NaN if never.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 2.0, 2001)
    >>> float(reaching_time(t, np.maximum(1.0 - t, 0.0), band=1e-9))
    1.0
    """
    t, s = _series(t, s)
    t, s = _window(t, s, window)
    band = float(band)
    if not (np.isfinite(band) and band >= 0):
        raise ValueError(f"band={band!r} must be >= 0")
    inside = np.abs(s) <= band
    return np.where(np.any(inside, axis=-1), t[np.argmax(inside, axis=-1)], np.nan)


def control_effort(t: Any, u: Any, *, window=None, norm: str = "l2") -> np.ndarray:
    """Control effort ``∫ u² dt`` (``norm="l2"``) or ``∫ |u| dt`` (``norm="l1"``), trapezoidal.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 2.0, 2001)
    >>> round(float(control_effort(t, 3.0 * np.ones_like(t))), 6), round(float(
    ...     control_effort(t, -3.0 * np.ones_like(t), norm="l1")), 6)
    (18.0, 6.0)
    """
    t, u = _series(t, u)
    t, u = _window(t, u, window)
    if norm == "l2":
        return _trapz(t, u * u)
    if norm == "l1":
        return _trapz(t, np.abs(u))
    raise ValueError(f"norm={norm!r}; expected 'l1' or 'l2'")


def theory_ratio(error: Any, L: Any, tau: Any, p: Any) -> np.ndarray:
    """Theory-scaled error ``error / (L tau^p)`` (broadcast), e.g. Levant's constants μ_i.

    For an order-n differentiator ``|z_i - f^(i)| <= μ_i L tau^(n-i+1)`` (docs: models/differentiators#accuracy); for
    the r-sliding QC loop ``sup|σ^(i)| <= μ_i tau^(r-i)`` (L = 1, docs: models/controllers#sampling-accuracy).

    Examples
    --------
    >>> round(float(theory_ratio(1.4e-5, 1.0, 1e-2, 3)), 6)
    14.0
    """
    return np.asarray(error, dtype=float) / (np.asarray(L, dtype=float)
                                             * np.asarray(tau, dtype=float) ** np.asarray(p, dtype=float))


class LogLogFit(NamedTuple):
    """Least-squares fit ``y ≈ constant · x^slope`` (fields of shape (*batch,))."""

    slope: np.ndarray
    constant: np.ndarray


def loglog_fit(x: Any, y: Any) -> LogLogFit:
    """Fit ``log y = slope · log x + log constant`` by least squares (order-of-accuracy check).

    Parameters
    ----------
    x : array_like, shape (m,)
        Positive abscissae, e.g. sample periods.
    y : array_like, shape (*batch, m)
        Positive values, e.g. errors.

    Examples
    --------
    >>> import numpy as np
    >>> taus = 1e-2 / 2.0 ** np.arange(4)
    >>> fit = loglog_fit(taus, np.stack([3.0 * taus**2, 0.5 * taus]))
    >>> np.round(fit.slope, 6).tolist(), np.round(fit.constant, 6).tolist()
    ([2.0, 1.0], [3.0, 0.5])
    """
    xx = np.asarray(x, dtype=float)
    yy = np.asarray(y, dtype=float)
    if xx.ndim != 1 or xx.size < 2:
        raise ValueError(f"x: expected a 1-D array with at least 2 values, got shape {xx.shape}")
    if yy.shape[-1:] != xx.shape:
        raise ValueError(f"y: expected shape (*batch, {xx.size}), got {yy.shape}")
    if np.any(xx <= 0) or np.any(yy <= 0):
        raise ValueError("loglog_fit: x and y must be > 0")
    lx, ly = np.log(xx), np.log(yy)
    lxc = lx - lx.mean()
    slope = np.sum(lxc * (ly - ly.mean(axis=-1, keepdims=True)), axis=-1) / np.sum(lxc * lxc)
    const = np.exp(ly.mean(axis=-1) - slope * lx.mean())
    return LogLogFit(slope=slope, constant=const)
