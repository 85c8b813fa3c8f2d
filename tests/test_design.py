"""Relative degree, Lie derivatives and σ^(r) = h + m u (eqs. 18.6-18.7) against hand-derived results."""

from __future__ import annotations

import math
import sys
import warnings

import numpy as np
import pytest

sp = pytest.importorskip("sympy")

from slidingmode.design import (  # noqa: E402
    DesignWarning,
    from_plant,
    lie_derivative,
    relative_degree,
    sliding_dynamics,
    symbolic_model,
)
from slidingmode.plants import SMIB3, IntegratorChain, MultiMachine, SMIB3Params, smib3_equilibrium  # noqa: E402

x1, x2, x3, t = sp.symbols("x1 x2 x3 t", real=True)


def _same(a, b, syms, n=12, seed=3):
    """Two expressions agree at random points (float constants of traced kernels defeat simplify)."""
    rng = np.random.default_rng(seed)
    d = sp.lambdify(list(syms), a - b, "numpy")
    for _ in range(n):
        v = rng.uniform(0.2, 1.5, len(syms))
        assert abs(d(*v)) <= 1e-10 * (1.0 + abs(sp.lambdify(list(syms), a, "numpy")(*v)))


# -- textbook systems ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_integrator_chain_has_relative_degree_n(n):
    xs = sp.symbols(f"s0:{n}", real=True)
    f = sp.Matrix([*xs[1:], 0])
    g = sp.Matrix([0] * (n - 1) + [1])
    assert relative_degree(f, g, xs[0], xs) == n
    dyn = sliding_dynamics(f, g, xs[0], xs)
    assert dyn.lie == xs and dyn.h == 0 and dyn.m == 1
    # σ = s_k has relative degree n - k
    for k in range(n):
        assert relative_degree(f, g, xs[k], xs) == n - k


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_library_integrator_chain_from_its_kernels(n):
    dyn = from_plant(IntegratorChain("c", n), sigma="s0")
    assert dyn.r == n and dyn.h == 0 and dyn.m == 1
    assert [str(e) for e in dyn.lie] == [f"s{i}" for i in range(n)]


def test_pendulum_lie_derivatives_by_hand():
    g0, l, k, M = sp.symbols("g l k M", positive=True)
    f = sp.Matrix([x2, -(g0 / l) * sp.sin(x1) - k * x2])
    g = sp.Matrix([0, 1 / (M * l**2)])
    dyn = sliding_dynamics(f, g, x1, [x1, x2])
    assert dyn.r == 2
    assert sp.simplify(dyn.h - (-(g0 / l) * sp.sin(x1) - k * x2)) == 0
    assert sp.simplify(dyn.m - 1 / (M * l**2)) == 0
    assert relative_degree(f, g, x2, [x1, x2]) == 1
    # the velocity surface σ = x2 + c x1 (relative degree 1): h = c x2 + f_2, m = g_2
    c = sp.Symbol("c")
    d1 = sliding_dynamics(f, g, x2 + c * x1, [x1, x2])
    assert d1.r == 1 and sp.simplify(d1.h - (c * x2 - (g0 / l) * sp.sin(x1) - k * x2)) == 0


def test_lie_derivative_of_van_der_pol():
    eps = sp.Symbol("eps")
    f = sp.Matrix([x2, -x1 + eps * (1 - x1**2) * x2])
    assert lie_derivative(x1, f, [x1, x2], 0) == x1
    assert lie_derivative(x1, f, [x1, x2], 1) == x2
    assert sp.expand(lie_derivative(x1, f, [x1, x2], 2) - (-x1 + eps * (1 - x1**2) * x2)) == 0
    # L_f^3 x1 = d/dt(-x1 + eps (1 - x1^2) x2) along f, by hand
    by_hand = -x2 - 2 * eps * x1 * x2**2 + eps * (1 - x1**2) * (-x1 + eps * (1 - x1**2) * x2)
    assert sp.expand(lie_derivative(x1, f, [x1, x2], 3) - by_hand) == 0
    with pytest.raises(ValueError, match="k=-1"):
        lie_derivative(x1, f, [x1, x2], -1)


def test_field_controlled_dc_motor_relative_degree_changes_at_a_point():
    # Khalil, Nonlinear Systems (3rd ed.), Example 13.3: y = x3 has relative degree 2 where x2 != 0
    a, b, c, k, th = sp.symbols("a b c k theta", positive=True)
    f = sp.Matrix([-a * x1, -b * x2 + k - c * x1 * x3, th * x1 * x2])
    g = sp.Matrix([1, 0, 0])
    dyn = sliding_dynamics(f, g, x3, [x1, x2, x3])
    assert dyn.r == 2
    assert sp.expand(dyn.lie[1] - th * x1 * x2) == 0
    assert sp.expand(dyn.m - th * x2) == 0
    assert sp.expand(dyn.h - (th * x2 * (-a * x1) + th * x1 * (-b * x2 + k - c * x1 * x3))) == 0
    assert relative_degree(f, g, x3, [x1, x2, x3], at={x2: 0.5, x1: 1.0}) == 2
    with pytest.raises(ValueError, match="not defined at .*x2: 0"):
        relative_degree(f, g, x3, [x1, x2, x3], at={x2: 0.0})
    with pytest.raises(ValueError, match="not defined"):
        relative_degree(f, g, x3, [x1, x2, x3], at={"x2": 0})  # by name


def test_relative_degree_differs_where_a_coupling_vanishes():
    eps = sp.Symbol("eps")
    f, g = sp.Matrix([x2, x3, -x1]), sp.Matrix([eps, 0, 1])
    assert relative_degree(f, g, x1, [x1, x2, x3]) == 1
    assert relative_degree(f, g, x1, [x1, x2, x3], at={eps: 0}) == 3
    assert relative_degree(f, g, x1, [x1, x2, x3], at={"eps": 0.0, x1: 2.0}) == 3
    dyn = sliding_dynamics(f, g, x1, [x1, x2, x3], at={eps: 0})
    assert dyn.r == 3 and dyn.h == -x1 and dyn.m == 1


def test_vector_relative_degree_per_input_column():
    f = sp.Matrix([x2, 0, 0])
    g = sp.Matrix([[0, 1, 0], [1, 0, 0], [0, 0, 1]])  # u1 -> x2, u2 -> x1 directly, u3 -> x3 only
    assert relative_degree(f, g, x1, [x1, x2, x3]) == (2, 1, None)
    with pytest.raises(ValueError, match="never reaches"):
        relative_degree(sp.Matrix([x2, 0, 0]), sp.Matrix([0, 0, 1]), x1, [x1, x2, x3])


def test_time_varying_sliding_variable():
    f, g = sp.Matrix([x2, 0]), sp.Matrix([0, 2 + sp.cos(x1)])
    dyn = sliding_dynamics(f, g, x1 - sp.sin(t), [x1, x2], t=t)
    assert dyn.r == 2 and dyn.lie[1] == x2 - sp.cos(t)
    assert dyn.h == sp.sin(t) and dyn.m == 2 + sp.cos(x1)
    fn = dyn.lambdify()
    lie, h, m = fn.evaluate(np.array([[0.3, 0.7]]), t=np.array([1.1]))
    np.testing.assert_allclose(lie[0], [0.3 - math.sin(1.1), 0.7 - math.cos(1.1)], rtol=1e-14)
    np.testing.assert_allclose([h[0], m[0]], [math.sin(1.1), 2 + math.cos(0.3)], rtol=1e-14)


# -- lambdify ---------------------------------------------------------------------------------------------------

def test_lambdify_numpy_and_numba_agree_with_sympy():
    a, b = sp.symbols("a b")
    f = sp.Matrix([x2, x3, -a * sp.sin(x1) * x3 + sp.sqrt(1 + x2**2)])
    g = sp.Matrix([0, 0, b + sp.cos(x1) ** 2])
    dyn = sliding_dynamics(f, g, x1 + 0.5 * x2, [x1, x2, x3], values={"a": 2.0, "b": 3.0})
    assert dyn.r == 2 and dyn.param_names() == ("a", "b")
    rng = np.random.default_rng(0)
    X = rng.uniform(-2, 2, (5, 7, 3))
    fn_np, fn_nb = dyn.lambdify(), dyn.lambdify("numba")
    for fn in (fn_np, fn_nb):
        lie, h, m = fn.evaluate(X)
        assert lie.shape == (5, 7, 2) and h.shape == (5, 7) and m.shape == (5, 7)
        for idx in [(0, 0), (3, 6), (4, 2)]:
            pt = {x1: X[idx][0], x2: X[idx][1], x3: X[idx][2], a: 2.0, b: 3.0}
            assert h[idx] == pytest.approx(float(dyn.h.subs(pt)), rel=1e-13)
            assert m[idx] == pytest.approx(float(dyn.m.subs(pt)), rel=1e-13)
            assert lie[idx][1] == pytest.approx(float(dyn.lie[1].subs(pt)), rel=1e-13)
    # parameter overrides, also batched against the state axes
    m2 = fn_np.m(X, params={"b": np.full((5, 7), 5.0)})
    np.testing.assert_allclose(m2 - fn_np.m(X), 0.5 * 2.0, rtol=1e-13)  # m = 0.5 (b + cos^2 x1)
    np.testing.assert_allclose(fn_nb.sigma_r(X, 2.0), fn_np.h(X) + 2.0 * fn_np.m(X), rtol=1e-12)
    with pytest.raises(KeyError, match="unknown names"):
        fn_np.h(X, params={"c": 1.0})
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        fn_np.h(X[..., :2])
    with pytest.raises(ValueError, match="backend"):
        dyn.lambdify("jax")
    bare = sliding_dynamics(f, g, x1, [x1, x2, x3])
    with pytest.raises(ValueError, match=r"no value for \['a', 'b'\]"):
        bare.lambdify().h(X)


# -- SMIB3 (MODELS.md §3.2) ---------------------------------------------------------------------------------------

def _kernel_derivatives(plant, x, u):
    kp = plant.kernel_params()
    dx = np.zeros(3)
    plant.deriv(0.0, np.asarray(x, float), np.array([u]), kp, dx)
    return dx


def test_smib3_rotor_angle_has_relative_degree_3_as_the_chapter_states():
    plant = SMIB3("g")
    dyn = from_plant(plant, sigma="delta - 0.744", input="Efd")
    assert dyn.r == 3 and dyn.input_degrees == {"Efd": 3}
    m = symbolic_model(plant)
    delta, omega, eq = m.x
    p = m.p
    assert sp.simplify(dyn.lie[1] - (omega - p.omega_s)) == 0
    assert dyn.lie[0] == delta - sp.Float(0.744)
    # σ'' = (ω_s/2H)(T_M - D σ' - T_e): the swing equation (MODELS.md §3.2 "controller facts")
    r, x = p.R_s + p.R_th, p.X_th
    s, c = p.V_th * sp.sin(delta - p.theta_th), p.V_th * sp.cos(delta - p.theta_th)
    det = r**2 + (p.X_q + x) * (p.X_dp + x)
    i_d = (-r * s + (p.X_q + x) * (eq - c)) / det
    i_q = (r * (eq - c) + (p.X_dp + x) * s) / det
    te = eq * i_q + (p.X_q - p.X_dp) * i_d * i_q
    by_hand = p.omega_s / (2 * p.H) * (p.T_M - p.D * (omega - p.omega_s) - te)
    syms = [delta, omega, eq, *[getattr(p, k) for k in p._fields]]
    _same(dyn.lie[2], by_hand, syms)
    # ∂σ'''/∂E_fd = -(ω_s/(2 H T'_do)) I_q (X_q + X)/(X'_d + X) for R = 0 (MODELS.md §3.2)
    m_hand = -(p.omega_s / (2 * p.H * p.T_do)) * i_q * (p.X_q + x) / (p.X_dp + x)
    zero_r = {p.R_s: 0, p.R_th: 0}
    _same(dyn.m.subs(zero_r), m_hand.subs(zero_r), [s_ for s_ in syms if s_ not in zero_r])


def test_smib3_h_and_m_agree_with_the_compiled_kernels():
    """σ''' = ∇σ''·f by central differences of the plant's own compiled kernel (an independent route)."""
    plant = SMIB3("g", SMIB3Params(R_th=0.02, D=0.5))
    dyn = from_plant(plant, sigma="delta - 0.744")
    fn = dyn.lambdify()
    rng = np.random.default_rng(1)
    x_eq, efd = smib3_equilibrium(plant.params, delta=0.744)
    for _ in range(10):
        x = x_eq + rng.uniform(-0.3, 0.3, 3) * np.array([1.0, 3.0, 1.0])
        u = rng.uniform(0.0, 4.0)
        f = _kernel_derivatives(plant, x, u)
        hstep = 1e-6
        grad = np.array([(_kernel_derivatives(plant, x + hstep * e, u)[1] -
                          _kernel_derivatives(plant, x - hstep * e, u)[1]) / (2 * hstep) for e in np.eye(3)])
        lie, h, m = fn.evaluate(x)
        assert lie[2] == pytest.approx(f[1], rel=1e-12, abs=1e-12)
        assert h + m * u == pytest.approx(grad @ f, rel=1e-6, abs=1e-6)
    # at the operating point: m ≈ -5.0 rad/s³ per pu (MODELS.md §3.2), and h = -m E_fd* (σ''' = 0 there)
    _, h0, m0 = from_plant(SMIB3("g"), sigma="delta").lambdify().evaluate(
        smib3_equilibrium(SMIB3Params(), delta=0.744)[0])
    assert m0 == pytest.approx(-5.036, abs=1e-3)
    assert h0 + m0 * smib3_equilibrium(SMIB3Params(), delta=0.744)[1] == pytest.approx(0.0, abs=1e-9)


def test_smib3_feed_forward_shifts_h_only():
    x_eq, efd = smib3_equilibrium(SMIB3Params(), delta=0.744)
    d0 = from_plant(SMIB3("g"), sigma="delta - 0.744")
    d1 = from_plant(SMIB3("g"), sigma="delta - 0.744", u_ff=efd)
    _, h0, m0 = d0.lambdify().evaluate(x_eq)
    _, h1, m1 = d1.lambdify().evaluate(x_eq)
    assert m1 == pytest.approx(m0, rel=1e-14) and h1 == pytest.approx(0.0, abs=1e-9)
    assert h1 == pytest.approx(h0 + m0 * efd, abs=1e-12)
    assert d1.u_ff == efd and d1.u.name == "Efd_dev"


def test_smib3_relative_degree_is_not_defined_where_the_coupling_vanishes():
    m = symbolic_model(SMIB3("g"))
    f0, g = m.f.subs(m.u[0], 0), m.f.diff(m.u[0])
    delta = m.x[0]
    lossless = {m.p.R_s: 0, m.p.R_th: 0, m.p.theta_th: 0}
    assert relative_degree(f0, g, delta, m.x, at=lossless) == 3
    # I_q = 0 at δ = θ_th on a lossless line: E_fd no longer reaches σ''' there
    with pytest.raises(ValueError, match="not defined at"):
        relative_degree(f0, g, delta, m.x, at={**lossless, delta: 0.0})
    # bolted fault (V_th = 0) on a lossless line: T_e ≡ 0, the field never reaches the rotor
    with pytest.raises(ValueError, match="never reaches"):
        from_plant(SMIB3("g", SMIB3Params(V_th=0.0)), sigma="delta")
    # with line resistance the field acts on the rotor even during the fault
    assert from_plant(SMIB3("g", SMIB3Params(V_th=0.0, R_th=0.05)), sigma="delta").r == 3


def test_smib3_sigma_forms_and_errors():
    plant = SMIB3("g")
    by_text = from_plant(plant, sigma="delta - 0.744")
    by_expr = from_plant(plant, sigma=sp.Symbol("delta") - 0.744)  # symbols matched by name
    by_fn = from_plant(plant, sigma=lambda mod: mod.x[0] - 0.744)
    assert by_text.lie[0] == by_expr.lie[0] == by_fn.lie[0]
    assert from_plant(plant, sigma="omega - omega_s").r == 2
    assert from_plant(plant, sigma="Te").r == 1  # an output port: T_e depends on E'_q directly
    with pytest.raises(ValueError, match="unknown name 'theta'"):
        from_plant(plant, sigma="theta")
    with pytest.raises(ValueError, match="depends on the input"):
        from_plant(plant, sigma="delta + Efd")
    with pytest.raises(ValueError, match="input='u' is not an input"):
        from_plant(plant, sigma="delta", input="u")


def test_non_affine_plant_is_refused():
    from slidingmode.blocks import ContinuousBlock

    def deriv(t, x, u, p, dx):
        dx[0] = u[0] * u[0]

    def output(t, x, u, p, y):
        y[0] = x[0]

    class Square(ContinuousBlock):
        def __init__(self, name):
            self.inputs, self.outputs, self.states = {"u": 1}, {"y": 1}, ("x",)
            super().__init__(name)

    Square.deriv, Square.output = staticmethod(deriv), staticmethod(output)
    with pytest.raises(ValueError, match="not input-affine"):
        from_plant(Square("q"), sigma="x")


# -- multi-machine (MODELS.md §3.4) -------------------------------------------------------------------------------

def test_multimachine_machine_i_has_relative_degree_3_from_its_field():
    plant = MultiMachine("mm")
    kp = plant.kernel_params()
    x = plant.initial_state(plant.params)
    n = plant.n
    y = np.zeros(6 * n)
    plant.output(0.0, x, np.zeros(n), kp, y)
    i_q = y[4 * n:5 * n]
    expected_per_pu = ((-1.40, 0.005), (-9.78, 0.005), (-11.9, 0.05))  # MODELS.md §3.4 at EP1, per pu of E_fd
    for i in range(n):
        with warnings.catch_warnings():
            warnings.simplefilter("error", DesignWarning)  # every field reaches σ_i after 3 derivatives
            dyn = from_plant(plant, sigma=f"delta{i + 1} - {x[i]}", input=f"Efd_{i}")
        assert dyn.r == 3 and set(dyn.input_degrees.values()) == {3}
        others = {f"Efd_{j}": 1.0 for j in range(n) if j != i}
        _, _, m = dyn.lambdify().evaluate(x, params=others)
        d_i = plant.params.omega_s / (2 * plant.params.H[i])
        by_hand = -d_i * (i_q[i] + plant.params.G[i, i] * x[2 * n + i]) / plant.params.T_do[i]
        assert m == pytest.approx(by_hand, rel=1e-12)
        assert m == pytest.approx(expected_per_pu[i][0], abs=expected_per_pu[i][1])  # as printed, rounded
    # the other fields are parameters: values= gives them defaults, lambdify then needs nothing else
    bare = from_plant(plant, sigma="delta1", input="Efd_0")
    fixed = from_plant(plant, sigma="delta1", input="Efd_0", values={"Efd_1": 1.3236, "Efd_2": 1.0371})
    np.testing.assert_allclose(fixed.lambdify().h(x), bare.lambdify().h(x, params={"Efd_1": 1.3236,
                                                                                   "Efd_2": 1.0371}), rtol=1e-14)
    with pytest.raises(ValueError, match=r"no value for \['Efd_1', 'Efd_2'\]"):
        bare.lambdify().h(x)
    with pytest.raises(KeyError, match="other inputs"):
        from_plant(plant, sigma="delta1", input="Efd_0", values={"Efd_7": 1.0})


def test_missing_sympy_gives_a_helpful_error(monkeypatch):
    from slidingmode.design._symbolic import _sympy

    monkeypatch.setitem(sys.modules, "sympy", None)
    with pytest.raises(ImportError, match=r"pip install 'slidingmode\[design\]'"):
        _sympy()


# -- twin-rotor (MODELS.md §3.6, §5 item 6) -----------------------------------------------------------------------

def _tras():
    plants = pytest.importorskip("slidingmode.plants")
    if not hasattr(plants, "TRAS"):
        pytest.skip("the TRAS plant has not landed")
    return plants


def test_tras_pitch_relative_degree_3_with_rotor_lag_2_without():
    plants = _tras()
    tras = plants.TRAS("heli")
    # physical pairing: the main rotor drives pitch through its lag ū_v -> ω_v -> F_v: r = 3; the tail rotor's
    # direct cross torque k_hv u_h reaches σ'' first
    with pytest.warns(DesignWarning, match="uh reaches σ after 2 derivatives, before uv"):
        dyn = from_plant(tras, sigma="theta", input="uv")
    assert dyn.r == 3 and dict(dyn.input_degrees) == {"uv": 3, "uh": 2}
    p = tras.params
    ubv = sp.Symbol("ubar_v", real=True)
    hv = sum(c * ubv ** (5 - i) for i, c in enumerate(p.H_v))
    fv_prime = sp.diff(sum(c * sp.Symbol("w") ** (5 - i) for i, c in enumerate(p.F_v)), "w")
    # m = [l_m K_v F_v'(H_v(ū_v)) - 2 H_c Ω_h sin θ cos θ · k_vh c_θ/J_h(θ)]/J_v: the lag path, plus u_v's
    # azimuth torque k_vh u_v cos θ acting on pitch through the centrifugal term H_c Ω_h² sin θ cos θ
    fn = dyn.lambdify()
    for th, om_h, u in ((0.1, -0.1, 0.3), (0.4, 0.8, 0.1), (-0.3, 0.5, 0.6)):
        s_, c_ = math.sin(th), math.cos(th)
        J_h = p.D * s_**2 + p.E * c_**2 + p.F
        m_hand = (p.l_m * p.K_v * float(fv_prime.subs("w", hv.subs(ubv, u)))
                  - 2 * p.H_c * om_h * s_ * c_ * p.k_vh * c_ / J_h) / p.J_v
        x = np.array([th, 0.2, 0.0, om_h, u, 0.05])
        assert float(fn.m(x, params={"uh": 0.0})) == pytest.approx(m_hand, rel=1e-10)
    # the chapter's pairing u_h -> pitch: r = 2 through k_hv, m = k_hv/J_v
    seed = from_plant(tras, sigma="theta", input="uh")
    assert seed.r == 2 and float(seed.m.subs(dict(seed.values))) == pytest.approx(p.k_hv / p.J_v, rel=1e-14)
    # without the lag (ū_v itself the input) pitch has r = 2: why the chapter's r = 2 gains fail on the rig
    m = symbolic_model(tras)
    keep = [0, 1, 2, 3, 5]  # drop ū_v's own equation; ū_v becomes the input
    F = sp.Matrix([m.f[i] for i in keep])
    xs = [m.x[i] for i in keep]
    assert relative_degree(F, F.diff(m.x[4]), m.x[0], xs, at=dict(m.param_values())) == 2
