"""Scalar helpers shared by the kernels: sign with ``sign(0) = 0`` and signed powers.

All helpers are Numba-compiled and also callable from Python.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["sgn", "spow", "sat"]


@njit(cache=True, error_model="numpy", inline="always")
def sgn(x: float) -> float:
    """Sign with ``sgn(0) = 0`` (MODELS.md §1).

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
        return math.pow(x, p)
    if x < 0.0:
        return -math.pow(-x, p)
    return 0.0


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
