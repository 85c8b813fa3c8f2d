"""The chain of integrators σ^(r) = u: the normal form behind Levant's r-sliding laws (eq. 18.8)."""

from __future__ import annotations

from slidingmode._jit import njit
from slidingmode.blocks._base import ContinuousBlock

__all__ = ["IntegratorChain"]


@njit(cache=True, error_model="numpy")
def chain_deriv(t, x, u, p, dx):
    r = x.shape[0]
    for i in range(r - 1):
        dx[i] = x[i + 1]
    dx[r - 1] = u[0]


@njit(cache=True, error_model="numpy")
def chain_output(t, x, u, p, y):
    for i in range(x.shape[0]):
        y[i] = x[i]


class IntegratorChain(ContinuousBlock):
    """``σ^(r) = u`` with output ``y = (σ, σ̇, …, σ^(r-1))`` (width r), states ``s0..s(r-1)``.

    Ports: in ``u`` (width 1); out ``y`` (width r). States ``s<i>`` = σ^(i), i = 0..r-1.

    With ``u = d(t) + u_c`` (a disturbance summed in the diagram) this is the
    uncertain system of eq. (18.8) with ``K_m = K_M = 1`` and ``C = sup|d|``.

    Examples
    --------
    >>> IntegratorChain("plant", 3).outputs
    {'y': 3}
    """

    deriv = staticmethod(chain_deriv)
    output = staticmethod(chain_output)

    def __init__(self, name: str, r: int) -> None:
        if isinstance(r, bool) or not isinstance(r, int) or r < 1:
            raise ValueError(f"IntegratorChain '{name}': r={r!r} must be an integer >= 1")
        self.r = r
        self.inputs, self.outputs = {"u": 1}, {"y": r}
        self.states = tuple(f"s{i}" for i in range(r))
        super().__init__(name)

    @classmethod
    def example(cls) -> IntegratorChain:
        return cls("chain", 3)
