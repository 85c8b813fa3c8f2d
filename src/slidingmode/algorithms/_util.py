"""Helpers shared by the kernels: sign with ``sign(0) = 0``, signed powers, and their parameter tuples.

The scalar helpers are Numba-compiled and also callable from Python; :func:`kernel_params` builds
the named parameter tuple ``p`` a kernel reads, to call one directly.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from slidingmode._jit import is_field_name, kernel_tuple_type, njit

__all__ = ["sgn", "spow", "upow", "sat", "kernel_params"]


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


def kernel_params(**values: Any) -> tuple:
    """``p`` as the engine hands it to a kernel: a named tuple of ``values``, fields in the order given.

    Numbers become floats and arrays float64 arrays (copies), as a block packs its parameters
    (:meth:`Block.kernel_params <slidingmode.blocks.Block.kernel_params>`), so a kernel called
    directly with it sees the values it sees in a loop. One class per field list, importable by
    name, so Numba's on-disk cache finds a kernel compiled for it again in the next process.

    >>> p = kernel_params(k=3, beta=[1.0, 2.0])
    >>> p, type(p) is type(kernel_params(k=0.5, beta=(0, 0)))
    (Kernel(k=3.0, beta=array([1., 2.])), True)
    >>> import pickle
    >>> q = kernel_params(k1=1.0, M_s=7.0)
    >>> type(pickle.loads(pickle.dumps(q))) is type(q)
    True
    >>> kernel_params(k=None)
    Traceback (most recent call last):
    ...
    ValueError: kernel_params: k=None must be a number or an array of numbers
    """
    packed = []
    for name, v in values.items():
        if not is_field_name(name):
            raise ValueError(f"kernel_params: {name!r} is no field name (an identifier without a leading _)")
        try:
            a = np.asarray(v, dtype=float) if v is not None else None
        except (TypeError, ValueError):
            a = None
        if a is None:
            raise ValueError(f"kernel_params: {name}={v!r} must be a number or an array of numbers")
        packed.append(float(a) if a.ndim == 0 else a.copy())
    return kernel_tuple_type("", tuple(values))(*packed)
