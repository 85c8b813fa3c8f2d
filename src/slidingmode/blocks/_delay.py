"""Constant transport delay of whole samples (a ring buffer in engine-owned state)."""

from __future__ import annotations

import numpy as np

from slidingmode._jit import njit
from slidingmode.blocks._base import DiscreteBlock
from slidingmode.params import param, paramclass

__all__ = ["Delay"]


@paramclass
class DelayParams:
    initial: float = param(0.0, unit="signal unit", doc="output before the first sample arrives")


@njit(cache=True, error_model="numpy")
def delay_output(x, p, y):
    w = y.shape[0]
    i = int(x[x.shape[0] - 1])
    for j in range(w):
        y[j] = x[i * w + j]


@njit(cache=True, error_model="numpy")
def delay_update(x, u, p, tau):
    w = u.shape[0]
    nbuf = (x.shape[0] - 1) // w
    i = int(x[x.shape[0] - 1])
    for j in range(w):
        x[i * w + j] = u[j]
    i += 1
    if i == nbuf:
        i = 0
    x[x.shape[0] - 1] = float(i)


class Delay(DiscreteBlock):
    """Delay of ``N = delay / sample_period`` samples: ``y_k = u_(k-N)`` (``initial`` for k < N).

    The buffer and its write index are the block's state (no hidden memory).
    The output does not depend on the current input (no feedthrough), so a
    delay breaks algebraic loops, e.g. the two channels of a teleoperator.

    Examples
    --------
    >>> d = Delay("link", delay=0.5, sample_period=1e-3)
    >>> d.n_samples, len(d.states)
    (500, 501)
    >>> Delay("link", delay=0.0105, sample_period=1e-3)
    Traceback (most recent call last):
    ...
    ValueError: Delay 'link': delay=0.0105 s is not a whole number (>= 1) of sample periods 0.001 s
    """

    Params = DelayParams
    kernels = {"exact": delay_update}
    output_kernel = staticmethod(delay_output)
    feedthrough = False
    record_states = False

    def __init__(self, name: str, params: DelayParams | None = None, *, delay: float,
                 sample_period: float, width: int = 1) -> None:
        if not isinstance(width, int) or width < 1:
            raise ValueError(f"Delay '{name}': width={width!r} must be an integer >= 1")
        delay = float(delay)
        n = round(delay / float(sample_period))
        if n < 1 or abs(n * sample_period - delay) > 1e-9 * max(delay, sample_period):
            raise ValueError(f"Delay '{name}': delay={delay!r} s is not a whole number (>= 1) of "
                             f"sample periods {sample_period!r} s")
        self.delay, self.n_samples, self.width = delay, n, width
        self.inputs, self.outputs = {"u": width}, {"y": width}
        self.states = tuple(f"buf{i}" for i in range(n * width)) + ("index",)
        super().__init__(name, params, sample_period=sample_period)

    def initial_state(self, params: DelayParams) -> np.ndarray:
        x = np.full(len(self.states), params.initial)
        x[-1] = 0.0
        return x

    @classmethod
    def example(cls) -> Delay:
        return cls("delay", delay=3e-3, sample_period=1e-3, width=2)
