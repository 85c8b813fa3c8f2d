"""Measurement noise with a seeded, per-run reproducible generator."""

from __future__ import annotations

import zlib

import numpy as np

from slidingmode._jit import njit
from slidingmode.algorithms._rng import key_halves, standard_normal, uniform01
from slidingmode.blocks._base import DiscreteBlock
from slidingmode.params import param, paramclass

__all__ = ["Noise"]


@paramclass
class NoiseParams:
    amplitude: float = param(0.0, unit="signal unit",
                             doc="bound of uniform noise (|n| <= a) or standard deviation (gaussian)", ge=0)


@njit(cache=True, error_model="numpy")
def noise_uniform(x, u, p, tau, y):
    w = y.shape[0]
    for j in range(w):
        y[j] = u[j] + p.amplitude * (2.0 * uniform01(x[0], x[1], x[2] * w + j) - 1.0)
    x[2] = x[2] + 1.0


@njit(cache=True, error_model="numpy")
def noise_gaussian(x, u, p, tau, y):
    w = y.shape[0]
    for j in range(w):
        y[j] = u[j] + p.amplitude * standard_normal(x[0], x[1], x[2] * w + j)
    x[2] = x[2] + 1.0


class Noise(DiscreteBlock):
    """Additive sampled noise ``y_k = u_k + n_k``, held between samples.

    ``n_k`` is i.i.d. uniform on ``[-amplitude, amplitude]`` (``distribution="uniform"``)
    or Gaussian with standard deviation ``amplitude`` (``"gaussian"``). The
    distribution is the block's :attr:`law` (a noise has no discretization:
    ``discretization`` is ``None``). The generator is counter-based: its key
    (from the run's seed and the block name) and the sample counter are the
    block's state, so every run is reproducible and a batch run equals the
    single run.

    Ports: in ``u``; out ``y`` (both of width ``width``, the unit of ``u``).
    States ``key_hi``, ``key_lo`` (the key) and ``count`` (the sample counter),
    recorded only when named (``"meas.x.count"``).

    Examples
    --------
    >>> n = Noise("meas", NoiseParams(amplitude=1e-3), sample_period=1e-3, distribution="gaussian")
    >>> n.states, n.law, n.discretization
    (('key_hi', 'key_lo', 'count'), 'gaussian', None)
    >>> Noise("meas", sample_period=1e-3, distribution="cauchy")
    Traceback (most recent call last):
    ...
    ValueError: Noise 'meas': distribution='cauchy'; expected one of ['uniform', 'gaussian']
    """

    Params = NoiseParams
    kernels = {("uniform", None): noise_uniform, ("gaussian", None): noise_gaussian}
    feedthrough = True
    uses_seed = True
    internal_states = True  # key and counter: recorded only when named ("meas.x.count")

    def __init__(self, name: str, params: NoiseParams | None = None, *, sample_period: float,
                 distribution: str = "uniform", width: int = 1) -> None:
        if not isinstance(width, int) or width < 1:
            raise ValueError(f"Noise '{name}': width={width!r} must be an integer >= 1")
        laws = [law for law, _ in self.variants]
        if distribution not in laws:
            raise ValueError(f"Noise '{name}': distribution={distribution!r}; expected one of {laws}")
        self.inputs, self.outputs = {"u": width}, {"y": width}
        self.states = ("key_hi", "key_lo", "count")
        super().__init__(name, params, sample_period=sample_period, law=distribution)

    def label(self) -> str:
        return f"Noise({self.law})"

    def seeded_state(self, seed: int) -> np.ndarray:
        """Initial state for a run with ``seed`` (key from seed and block name, counter 0)."""
        hi, lo = key_halves(seed, zlib.crc32(self.name.encode()))
        return np.array([hi, lo, 0.0])

    @classmethod
    def example(cls) -> Noise:
        return cls("noise", NoiseParams(amplitude=0.1), sample_period=2e-3, width=2)
