"""Scalar helpers shared by the kernels: sign with ``sign(0) = 0`` and signed powers.

All helpers are Numba-compiled and also callable from Python.
"""

from __future__ import annotations

import math

from slidingmode._jit import njit

__all__ = ["sgn", "spow", "upow", "sat"]


@njit(cache=True, error_model="numpy", inline="always")
def sgn(x: float) -> float:
    """Sign with ``sgn(0) = 0`` (docs: models/conventions#signs).

    >>> sgn(-2.0), sgn(0.0), sgn(3.0)
    (-1.0, 0.0, 1.0)
    """
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit(cache=True, error_model="numpy", inline="always")
def spow(x: float, p: float) -> float:
    """Signed power ``⌈x⌋^p = |x|^p sign(x)``; ``⌈x⌋^0 = sign(x)``.

    >>> spow(-4.0, 0.5), spow(0.0, 0.0), spow(2.0, 0.0)
    (-2.0, 0.0, 1.0)
    """
    if x > 0.0:
        return upow(x, p)
    if x < 0.0:
        return -upow(-x, p)
    return 0.0


@njit(cache=True, error_model="numpy", inline="always")
def upow(x: float, p: float) -> float:
    """``x**p`` for ``x >= 0``, with ``p = 1/2`` taken as ``sqrt(x)`` (exact, and several times faster).

    The exponents of the homogeneous laws are run-time data (they depend on
    the order), so the compiler cannot specialise ``pow(x, 0.5)`` by itself.

    >>> upow(9.0, 0.5), upow(8.0, 1.0 / 3.0) == 8.0 ** (1.0 / 3.0)
    (3.0, True)
    """
    if p == 0.5:
        return math.sqrt(x)
    return math.pow(x, p)


@njit(cache=True, error_model="numpy", inline="always")
def sat(x: float) -> float:
    """Unit saturation ``max(-1, min(1, x))``.

    >>> sat(2.5), sat(-0.25)
    (1.0, -0.25)
    """
    if x > 1.0:
        return 1.0
    if x < -1.0:
        return -1.0
    return x
