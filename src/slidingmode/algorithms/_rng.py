"""Counter-based random numbers (SplitMix64): pure functions of (key, counter).

A noise block keeps its key and a sample counter in its engine-owned state, so
a run is reproducible from its seed, a batch run equals the single run, and no
global generator is touched. Reference: Steele, Lea & Flood, "Fast splittable
pseudorandom number generators", OOPSLA 2014 (the SplitMix64 finaliser).
"""

from __future__ import annotations

import math

import numpy as np

from slidingmode._jit import njit

__all__ = ["mix64", "uniform01", "key_halves"]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


@njit(cache=True, error_model="numpy")
def mix64(z):
    """SplitMix64 finaliser of a uint64 (wrapping arithmetic)."""
    z = np.uint64(z)
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


@njit(cache=True, error_model="numpy")
def uniform01(hi, lo, counter):
    """Uniform number in [0, 1) for key ``(hi << 32) | lo`` and a sample counter.

    ``hi``, ``lo`` and ``counter`` are non-negative integers stored as floats
    (exact below 2**53).

    >>> u = uniform01(12.0, 34.0, 0.0); 0.0 <= u < 1.0
    True
    """
    key = (np.uint64(hi) << np.uint64(32)) | np.uint64(lo)
    z = mix64(key + np.uint64(counter) * _GOLDEN)
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, error_model="numpy")
def standard_normal(hi, lo, counter):
    """Standard normal number (Box–Muller on two counter-based uniforms)."""
    u1 = uniform01(hi, lo, 2.0 * counter)
    u2 = uniform01(hi, lo, 2.0 * counter + 1.0)
    return math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(2.0 * math.pi * u2)


def key_halves(seed: int, stream: int) -> tuple[float, float]:
    """Split the 64-bit key of ``(seed, stream)`` into two exact float halves."""
    key = int(mix64(np.uint64((int(seed) * 0x9E3779B97F4A7C15 + int(stream)) % 2**64)))
    return float(key >> 32), float(key & 0xFFFFFFFF)
