"""The simplest plant: a vector of integrators ``dx/dt = u``, ``y = x``."""

from __future__ import annotations

from slidingmode._jit import njit
from slidingmode.blocks._base import ContinuousBlock

__all__ = ["Integrator"]


@njit(cache=True, error_model="numpy")
def integrator_deriv(t, x, u, p, dx):
    for j in range(x.shape[0]):
        dx[j] = u[j]


@njit(cache=True, error_model="numpy")
def integrator_output(t, x, u, p, y):
    for j in range(x.shape[0]):
        y[j] = x[j]


class Integrator(ContinuousBlock):
    """``dx/dt = u``, ``y = x`` (width ``width``), e.g. the chain σ^(r) = u of Levant's laws.

    Ports: in ``u``; out ``y`` (both of width ``width``). States ``x<j>``, j = 0..width-1.

    Examples
    --------
    >>> Integrator("x", width=2).states
    ('x0', 'x1')
    """

    deriv = staticmethod(integrator_deriv)
    output = staticmethod(integrator_output)

    def __init__(self, name: str, *, width: int = 1) -> None:
        if not isinstance(width, int) or width < 1:
            raise ValueError(f"Integrator '{name}': width={width!r} must be an integer >= 1")
        self.inputs, self.outputs = {"u": width}, {"y": width}
        self.states = tuple(f"x{j}" for j in range(width))
        super().__init__(name)

    @classmethod
    def example(cls) -> Integrator:
        return cls("integ", width=2)
