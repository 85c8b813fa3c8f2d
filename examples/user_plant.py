"""A user-defined plant and discrete controller in plain Python, run by the compiled engine.

A pendulum  m l^2 θ'' = -m g l sin θ - b θ' + τ  regulated to θ* = 0.5 rad by a
super-twisting controller on σ = θ' + c (θ - θ*), with a motor saturation.
The kernels follow the block contract of ``slidingmode.blocks._base``: plain
functions of (t, x, u, p, ...) that write into the arrays they are given.
Numba compiles them into the fused loop; no decorator is needed.

Run: python examples/user_plant.py
"""

from __future__ import annotations

import math

import numpy as np

from slidingmode import Diagram, Grid, simulate
from slidingmode.blocks import (
    Constant,
    ConstantParams,
    ContinuousBlock,
    Saturation,
    SaturationParams,
    StaticBlock,
    SuperTwistingController,
    SuperTwistingControllerParams,
)
from slidingmode.params import param, paramclass


@paramclass
class PendulumParams:
    m: float = param(1.0, unit="kg", doc="mass", gt=0)
    l: float = param(0.5, unit="m", doc="length", gt=0)
    b: float = param(0.05, unit="N m s/rad", doc="viscous friction", ge=0)
    g: float = param(9.81, unit="m/s^2", doc="gravity", gt=0)


def pendulum_deriv(t, x, u, p, dx):
    """m l^2 θ'' = -m g l sin θ - b θ' + τ; ``p`` holds the PendulumParams fields by name."""
    theta, omega, tau = x[0], x[1], u[0]
    dx[0] = omega
    dx[1] = (-p.m * p.g * p.l * math.sin(theta) - p.b * omega + tau) / (p.m * p.l * p.l)


def pendulum_output(t, x, u, p, y):
    y[0] = x[0]
    y[1] = x[1]


class Pendulum(ContinuousBlock):
    """Input torque ``tau`` [N m]; output ``q = (θ, θ')``."""

    Params = PendulumParams
    deriv = staticmethod(pendulum_deriv)
    output = staticmethod(pendulum_output)

    def __init__(self, name: str, params: PendulumParams | None = None) -> None:
        self.inputs, self.outputs, self.states = {"tau": 1}, {"q": 2}, ("theta", "omega")
        super().__init__(name, params)


def surface_output(t, u, p, y):
    """σ = θ' + c (θ − θ*), with u = (θ, θ', θ*)."""
    y[0] = u[1] + p.c * (u[0] - u[2])


@paramclass
class SurfaceParams:
    c: float = param(5.0, unit="1/s", doc="sliding-surface slope", gt=0)


class Surface(StaticBlock):
    Params = SurfaceParams
    output = staticmethod(surface_output)

    def __init__(self, name: str, params: SurfaceParams | None = None) -> None:
        self.inputs, self.outputs = {"q": 2, "ref": 1}, {"s": 1}
        super().__init__(name, params)


def main() -> None:
    loop = Diagram(
        [Pendulum("pend"), Constant("ref", ConstantParams(value=[0.5])), Surface("surf"),
         SuperTwistingController("sta", SuperTwistingControllerParams(k1=6.0, k2=20.0, direction=1.0),
                                 sample_period=1e-3),
         Saturation("motor", SaturationParams(limit=5.0))],
        connect={"surf.q": "pend.q", "surf.ref": "ref.y", "sta.sigma": "surf.s", "motor.u": "sta.u",
                 "pend.tau": "motor.y"})
    res = simulate(loop, {"pend": [0.0, 0.0]}, grid=Grid(dt=1e-4, T=5.0))
    theta = res["pend.q"][:, 0]
    print(f"status {res.status}; theta(5 s) = {theta[-1]:.5f} rad, max |theta - 0.5| over the last second = "
          f"{np.max(np.abs(theta[res.time >= 4.0] - 0.5)):.2e} rad")


if __name__ == "__main__":
    main()
