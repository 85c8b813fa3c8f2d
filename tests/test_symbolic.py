"""The plants' equations are written once: SymPy traces of the kernels agree with the compiled kernels."""

from __future__ import annotations

import numpy as np
import pytest

sp = pytest.importorskip("sympy")

import slidingmode.plants  # noqa: E402
from slidingmode.blocks import ContinuousBlock  # noqa: E402
from slidingmode.design import symbolic_model  # noqa: E402


def _plants():
    out = []
    for name in slidingmode.plants.__all__:
        obj = getattr(slidingmode.plants, name)
        if isinstance(obj, type) and issubclass(obj, ContinuousBlock) and "example" in vars(obj):
            out.append(obj)
    return out


PLANTS = _plants()


def test_every_plant_is_checked():
    assert {"SMIB3", "IntegratorChain"} <= {c.__name__ for c in PLANTS}


@pytest.mark.parametrize("cls", PLANTS, ids=lambda c: c.__name__)
def test_symbolic_form_agrees_with_the_kernels_at_random_points(cls):
    plant = cls.example()
    model = symbolic_model(plant)
    values = model.param_values()
    f = sp.lambdify((model.t, model.x, model.u), model.f.subs(values), "numpy")
    h = sp.lambdify((model.t, model.x, model.u), model.h.subs(values), "numpy")
    kp = plant.kernel_params()
    rng = np.random.default_rng(7)
    x_ref = np.asarray(plant.initial_state(plant.params), dtype=float)
    nu = sum(plant.inputs.values())
    for _ in range(20):
        t = float(rng.uniform(0.0, 10.0))
        x = x_ref + rng.uniform(-0.5, 0.5, x_ref.shape) * (1.0 + np.abs(x_ref))
        u = rng.uniform(-2.0, 2.0, nu)
        dx, y = np.zeros(len(plant.states)), np.zeros(sum(plant.outputs.values()))
        plant.deriv(t, x, u, kp, dx)
        plant.output(t, x, u, kp, y)
        np.testing.assert_allclose(np.ravel(f(t, x, u)), dx, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(np.ravel(h(t, x, u)), y, rtol=1e-12, atol=1e-12)


def test_symbolic_smib3_is_the_swing_equation():
    from slidingmode.plants import SMIB3

    m = symbolic_model(SMIB3("g"))
    delta, omega, eq = m.x
    assert sp.simplify(m.f[0] - (omega - m.p.omega_s)) == 0
    # dω/dt depends on E'_q only through T_e; d(dδ/dt)/dE_fd = 0 and dE'_q/dt is affine in E_fd with slope 1/T'_do
    (efd,) = m.u
    assert sp.diff(m.f[0], efd) == 0 and sp.diff(m.f[1], efd) == 0
    assert sp.simplify(sp.diff(m.f[2], efd) - 1 / m.p.T_do) == 0


def test_branching_kernel_is_refused_with_a_message():
    from slidingmode.params import param, paramclass

    @paramclass
    class KP:
        k: float = param(1.0, unit="-", doc="gain")

    def deriv(t, x, u, p, dx):
        dx[0] = -p.k if x[0] > 0 else p.k

    def output(t, x, u, p, y):
        y[0] = x[0]

    class Relay(ContinuousBlock):
        Params = KP

        def __init__(self, name):
            self.inputs, self.outputs, self.states = {}, {"y": 1}, ("x",)
            super().__init__(name)

    Relay.deriv = staticmethod(deriv)
    Relay.output = staticmethod(output)
    with pytest.raises(TypeError, match="branches on a symbolic value"):
        symbolic_model(Relay("r"))
