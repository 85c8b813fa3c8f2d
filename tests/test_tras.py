"""The TRAS plant (MODELS.md §3.6): equilibria, hover, conservation laws, curves, and the two integrations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slidingmode import Diagram, Grid, SimConfig, simulate
from slidingmode.blocks import Constant, ConstantParams, Sine, SineParams
from slidingmode.plants import (
    TRAS,
    TRAS_CURVES,
    TRAS_SETS,
    TRASParams,
    TRASSemiImplicit,
    tras_hover,
    tras_params,
    tras_rest_pitch,
    tras_rk4_stability_limit,
)
from slidingmode.plants._tras import RK4_REAL_LIMIT, tras_deriv, tras_semi_implicit_update

SETS = sorted(TRAS_SETS)
ORIGIN = {"H_v": [0, 0, 0, 0, 1.0, 0], "H_h": [0, 0, 0, 0, 1.0, 0], "F_v": np.zeros(6), "F_h": np.zeros(6)}


def _deriv(params: TRASParams, x, u) -> np.ndarray:
    dx = np.zeros(6)
    tras_deriv(0.0, np.asarray(x, float), np.asarray(u, float), TRAS("p", params).kernel_params(), dx)
    return dx


def _open_loop(plant, uv, uh, x0, T, dt, integrator="rk4"):
    """The plant fed by two sources (constants or sines), recorded every step."""
    src = [uv if not isinstance(uv, float) else Constant("cv", ConstantParams(value=[uv])),
           uh if not isinstance(uh, float) else Constant("ch", ConstantParams(value=[uh]))]
    src[0].name, src[1].name = "cv", "ch"
    d = Diagram([plant, *src], connect={"plant.uv": "cv.y", "plant.uh": "ch.y"})
    return simulate(d, {"plant": np.asarray(x0, float)}, grid=Grid(dt=dt, T=T),
                    config=SimConfig(integrator=integrator, record=["plant"]))


# -- parameter sets and curves ---------------------------------------------------------------------------------

def test_named_sets_carry_models_values_and_signs():
    seed, inteco = tras_params("seed"), tras_params("inteco")
    assert seed.gAB == pytest.approx(-3.92686) and seed.gC == pytest.approx(0.04312)
    assert seed.H_c == pytest.approx(2.5393) and (seed.k_hv, seed.k_vh) == (18.0, 20.0)  # signs fixed: +18, +20
    assert (seed.f_v, seed.f_h, seed.a1, seed.a2, seed.c_theta, seed.m_J) == (45.0, 90.0, 0.1, 0.1, 0.0, 0.0)
    assert inteco == TRASParams() and (inteco.c_theta, inteco.m_J, inteco.a1) == (1.0, 1.0, 0.0)
    # Inteco's mdl writes J_h = (0.0268 − 0.0030096) cos²θ + 0.0030096, i.e. E + F and D + F (F = 0.0021)
    assert inteco.E + inteco.F == pytest.approx(0.0268, abs=1e-10)
    assert inteco.D + inteco.F == pytest.approx(0.00300962066650, abs=1e-7)  # MODELS.md rounds D to 7 digits
    for name in SETS:
        p = tras_params(name)
        for c in ("H_v", "H_h", "F_v", "F_h"):
            np.testing.assert_array_equal(getattr(p, c), TRAS_CURVES[c])


@pytest.mark.parametrize("curve", ["H_v", "H_h"])
def test_rpm_curves_are_monotone_on_the_pwm_range(curve):
    u = np.linspace(-1.0, 1.0, 20001)
    w = np.polyval(TRAS_CURVES[curve], u)
    assert np.all(np.diff(w) > 0)
    assert np.polyval(np.polyder(TRAS_CURVES[curve]), u).min() > 1000.0  # rpm per unit PWM
    # the thrust curves are increasing over the speeds the rotors reach, so the actuator is monotone end to end
    f = np.polyval(TRAS_CURVES["F" + curve[1:]], w)
    assert np.all(np.diff(f) > 0)


def test_a_curve_that_turns_back_is_refused_naming_it():
    bad = np.array(TRAS_CURVES["H_v"]) * np.array([1, 1, 1, 1, -1, 1])  # slope −6792 rpm at 0
    with pytest.raises(ValueError, match=r"TRASParams.H_v: the rpm curve must be increasing on \[−1, 1\]"):
        TRASParams(H_v=bad)
    with pytest.raises(ValueError, match=r"J_h\(θ\).*must be > 0"):
        TRASParams(D=0.0, F=0.0)
    with pytest.raises(ValueError, match=r"TRASParams.c_theta=2.0 \[-\] must be >= 0 and <= 1"):
        TRASParams(c_theta=2.0)
    with pytest.raises(ValueError, match="expected one of"):
        tras_params("chapter")


# -- equilibria ----------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", SETS)
def test_rest_equilibrium_with_rotors_off(name):
    """Curves through the origin (no thrust at zero speed): the beam hangs at atan2(g(A−B), gC), at rest."""
    p = tras_params(name, **ORIGIN)
    theta = math.atan2(p.gAB, p.gC)
    assert tras_rest_pitch(p) == pytest.approx(theta, abs=1e-12)
    x = [theta, 0.0, 0.7, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(_deriv(p, x, [0.0, 0.0]), 0.0, atol=1e-12)  # round-off of g(A−B)/J_v
    # and it is stable: started 0.1 rad off, the pitch returns (gravity restoring, friction damping)
    res = _open_loop(TRAS("plant", p), 0.0, 0.0, [theta + 0.1, 0, 0.7, 0, 0, 0], T=20.0, dt=1e-3)
    assert abs(res["plant.x.theta"][-1] - theta) < 0.02 and res["plant.x.psi"][-1] == pytest.approx(0.7, abs=1e-12)


def test_rest_with_the_refits_offsets():
    """MODELS.md's refits leave F_v(H_v(0)) = −0.0145 N and F_h(H_h(0)) = +0.0089 N: with both inputs 0 the
    pitch balances at :func:`tras_rest_pitch`, but the tail thrust offset turns the beam (inteco: towards
    Ω_h = l_t F_h(H_h(0)) cos θ / f_h ≈ 0.28 rad/s, the rotors-off state is not at rest)."""
    p = tras_params("inteco")
    theta = tras_rest_pitch(p)
    assert -0.53 < theta < -0.51
    fh0 = np.polyval(p.F_h, np.polyval(p.H_h, 0.0))
    jh = p.D * math.sin(theta) ** 2 + p.E * math.cos(theta) ** 2 + p.F
    dx = _deriv(p, [theta, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0])
    np.testing.assert_allclose(dx, [0.0, 0.0, 0.0, p.l_t * fh0 * math.cos(theta) / jh, 0.0, 0.0], atol=1e-15)
    res = _open_loop(TRAS("plant", p), 0.0, 0.0, [theta, 0, 0, 0, 0, 0], T=60.0, dt=1e-3)
    drift = p.l_t * fh0 * math.cos(theta) / p.f_h
    assert 0.25 < drift < 0.32
    assert res["plant.x.Omega_h"][-1] == pytest.approx(drift, rel=0.1)  # the centrifugal term lifts θ a little


@pytest.mark.parametrize("theta", [0.0, 0.2, -0.3])
def test_hover_input_agrees_with_the_thrust_curve(theta):
    p = tras_params("inteco")
    u, w, f = tras_hover(p, theta=theta)
    assert w == pytest.approx(np.polyval(p.H_v, u), rel=1e-14) and f == pytest.approx(np.polyval(p.F_v, w), rel=1e-14)
    assert p.l_m * f == pytest.approx(-(p.gAB * math.cos(theta) - p.gC * math.sin(theta)), abs=1e-13)
    # at rest with ū_v = u_v = u* the pitch row of the plant is in balance, and the rotor holds its speed
    dx = _deriv(p, [theta, 0.0, 0.0, 0.0, u, 0.0], [u, 0.0])
    assert abs(dx[1]) < 1e-12 and dx[4] == 0.0 and dx[0] == 0.0


def test_hover_check_of_models():
    """MODELS.md §3.6: Inteco hover at θ = 0 needs F_v = 0.248 N, ω_v ≈ 1890 rpm, u_v ≈ 0.29 (refit: 0.304)."""
    u, w, f = tras_hover()
    assert f == pytest.approx(0.248, abs=5e-4) and w == pytest.approx(1890.0, abs=15.0) and 0.28 < u < 0.31


# -- conservation laws ---------------------------------------------------------------------------------------------

def _free(**kw) -> TRASParams:
    """No thrust, no friction, no cross inputs: the beam as a free two-axis rigid body under gravity."""
    return tras_params("inteco", **{**ORIGIN, "f_v": 0.0, "f_h": 0.0, "a1": 0.0, "a2": 0.0, "k_hv": 0.0,
                                    "k_vh": 0.0, **kw})


def _energy(p: TRASParams, x) -> np.ndarray:
    th, wv, wh = x[..., 0], x[..., 1], x[..., 3]
    jh = p.D * np.sin(th) ** 2 + p.E * np.cos(th) ** 2 + p.F
    return 0.5 * p.J_v * wv**2 + 0.5 * jh * wh**2 - p.gAB * np.sin(th) - p.gC * np.cos(th)


def _states(res) -> np.ndarray:
    return np.stack([res[f"plant.x.{s}"] for s in TRAS("p").states], axis=-1)


def test_energy_is_conserved_when_the_centrifugal_term_is_lagranges():
    """With H_c = E − D and the dJ_h/dt term kept (m_J = 1) eq. (18.22) is Lagrange's equations of
    T = ½ J_v Ω_v² + ½ J_h(θ) Ω_h², V = −g(A−B) sin θ − gC cos θ: T + V is constant (RK4 error ∝ h⁴)."""
    p0 = tras_params("inteco")
    p = _free(H_c=p0.E - p0.D)
    x0 = [0.4, 0.8, 0.0, 3.0, 0.0, 0.0]
    drift = []
    for dt in (4e-3, 2e-3):
        res = _open_loop(TRAS("plant", p), 0.0, 0.0, x0, T=10.0, dt=dt)
        e = _energy(p, _states(res))
        drift.append(np.max(np.abs(e - e[0])) / abs(e[0]))
        # the angular momentum about the vertical axis, J_h(θ) Ω_h, is constant too
        xs = _states(res)
        jh = p.D * np.sin(xs[:, 0]) ** 2 + p.E * np.cos(xs[:, 0]) ** 2 + p.F
        assert np.ptp(jh * xs[:, 3]) < 1e-7 * abs(jh[0] * xs[0, 3])
    assert drift[1] < 1e-7
    assert 2.0**3.5 < drift[0] / drift[1] < 2.0**4.5  # fourth order: the drift is the integrator's


def test_the_inteco_centrifugal_coefficient_breaks_energy_but_not_momentum():
    """Inteco's H_c = 0.021248 ≠ E − D = 0.02379: T + V changes (the identified model is not Lagrangian);
    without the dJ_h/dt term (the seed form, m_J = 0) Ω_h itself is constant instead of J_h Ω_h."""
    x0 = [0.4, 0.8, 0.0, 3.0, 0.0, 0.0]
    p = _free()
    xs = _states(_open_loop(TRAS("plant", p), 0.0, 0.0, x0, T=10.0, dt=2e-3))
    e = _energy(p, xs)
    assert np.ptp(e) > 1e-3 * abs(e[0])
    jh = p.D * np.sin(xs[:, 0]) ** 2 + p.E * np.cos(xs[:, 0]) ** 2 + p.F
    assert np.ptp(jh * xs[:, 3]) < 1e-7
    q = _free(m_J=0.0)
    xs = _states(_open_loop(TRAS("plant", q), 0.0, 0.0, x0, T=10.0, dt=2e-3))
    assert np.ptp(xs[:, 3]) == 0.0 and np.ptp(xs[:, 0]) > 0.1


# -- structure of the equations -----------------------------------------------------------------------------------

def test_symbolic_input_gains_are_the_models():
    sp = pytest.importorskip("sympy")
    from slidingmode.design import symbolic_model

    m = symbolic_model(TRAS("heli"))
    theta, om_v, psi, om_h, ubv, ubh = m.x
    uv, uh = m.u
    P = m.p
    assert sp.simplify(sp.diff(m.f[1], uh) - P.k_hv / P.J_v) == 0
    assert sp.simplify(sp.diff(m.f[1], uv)) == 0  # the main rotor acts on the pitch only through ū_v
    jh = P.D * sp.sin(theta) ** 2 + P.E * sp.cos(theta) ** 2 + P.F
    assert sp.simplify(sp.diff(m.f[3], uv) - P.k_vh * (1 - P.c_theta + P.c_theta * sp.cos(theta)) / jh) == 0
    hv = sum(P.H_v[i] * ubv ** (5 - i) for i in range(6))
    assert sp.simplify(sp.diff(m.f[4], uv) - P.K_v / sp.diff(hv, ubv)) == 0
    # relative degree: the angles see u_v, u_h only through ū (three integrations), except the cross torques
    assert sp.diff(m.f[0], uv) == 0 and sp.diff(m.f[2], uh) == 0 and sp.diff(m.f[3], uh) == 0


def test_rotor_state_stays_in_the_pwm_range():
    """dū/dt = K(u − ū)/H′(ū) with H′ > 0: ū never leaves [−1, 1] for inputs in [−1, 1] (MODELS.md's clip)."""
    p = tras_params("inteco")
    sq = Sine("cv", SineParams(amplitude=1.0, frequency=2.0))
    sh = Sine("ch", SineParams(amplitude=1.0, frequency=5.0, phase=1.0))
    res = _open_loop(TRAS("plant", p), sq, sh, [0, 0, 0, 0, 0.999, -0.999], T=4.0, dt=1e-4)
    for s in ("ubar_v", "ubar_h"):
        assert np.max(np.abs(res[f"plant.x.{s}"])) <= 1.0


# -- the two integrations -------------------------------------------------------------------------------------------

def test_semi_implicit_step_is_a_consistent_first_order_scheme():
    """One step: x⁺ − x = h f(x) + O(h²) (the same equations as the continuous plant, one text)."""
    p = tras_params("seed")
    blk = TRASSemiImplicit("p", p, sample_period=1e-4)
    kp = blk.kernel_params()
    x = np.array([0.3, 0.2, 0.1, -0.4, 0.2, -0.3])
    u = np.array([0.5, -0.2])
    f = _deriv(p, x, u)
    err = []
    for h in (1e-6, 5e-7):
        xn = x.copy()
        tras_semi_implicit_update(xn, u, kp, h)
        err.append(np.max(np.abs((xn - x) / h - f) / (1 + np.abs(f))))
    assert err[0] < 1e-2 and 1.8 < err[0] / err[1] < 2.2


def test_rk4_and_semi_implicit_agree_at_their_orders():
    """Open loop on smooth inputs (seed set, the stiff one): against RK4 at 1e-5 s, the semi-implicit plant's
    error halves with h (first order) and RK4's falls about 16x (fourth order), all states."""
    p = tras_params("seed")
    uv = Sine("cv", SineParams(amplitude=0.3, frequency=0.5, offset=0.2))
    uh = Sine("ch", SineParams(amplitude=0.2, frequency=0.3))
    x0 = [0.05, 0.0, 0.0, 0.0, 0.0, 0.0]
    T = 2.0

    def every_ms(res, step):  # the states at t = 0, 1 ms, ..., T
        return _states(res)[:: int(round(1e-3 / step))]

    ref = every_ms(_open_loop(TRAS("plant", p), uv, uh, x0, T=T, dt=1e-5), 1e-5)
    slow = [0, 2, 4, 5]  # θ, ψ, ū_v, ū_h (the rates also carry the 0.5 ms damping transient of the start)
    e_si, e_rk = [], []
    for h in (1e-4, 5e-5):
        si = _open_loop(TRASSemiImplicit("plant", p, sample_period=h), uv, uh, x0, T=T, dt=h)
        rk = _open_loop(TRAS("plant", p), uv, uh, x0, T=T, dt=h)
        e_si.append(np.max(np.abs(every_ms(si, h) - ref)[:, slow]))
        e_rk.append(np.max(np.abs(every_ms(rk, h) - ref)))
    assert 1.9 < e_si[0] / e_si[1] < 2.1, e_si
    assert e_si[0] < 3e-5, e_si  # at the scenarios' h = 1e-4 s the two plants agree to 3e-5 rad
    assert e_rk[0] < 1e-6 and 2.0**3.3 < e_rk[0] / e_rk[1] < 2.0**4.7, e_rk


def test_rk4_stability_limit_matches_the_jacobian():
    """tras_rk4_stability_limit is where h·|λ_max| of the plant's Jacobian crosses RK4's real-axis limit."""
    p = tras_params("seed")
    h = 1e-4
    th_lim = tras_rk4_stability_limit(p, h=h)
    assert 1.16 < th_lim < 1.18

    def lam_max(theta):
        # tail rotor held at full speed (ū_h = 1 with u_h = 1): ω_h = H_h(1)
        x = np.array([theta, 0.0, 0.0, 0.0, 0.3, 1.0])
        u = np.array([0.3, 1.0])
        J = np.zeros((6, 6))
        for j in range(6):
            d = np.zeros(6)
            d[j] = 1e-7
            J[:, j] = (_deriv(p, x + d, u) - _deriv(p, x - d, u)) / 2e-7
        return np.max(np.abs(np.linalg.eigvals(J)))

    w = abs(np.polyval(p.H_h, 1.0))
    th_w = tras_rk4_stability_limit(p, h=h, omega_h=w)
    assert h * lam_max(0.1) < 0.3 * RK4_REAL_LIMIT  # the scenarios' range |θ| <= 0.1: far inside
    assert h * lam_max(th_w - 0.02) < RK4_REAL_LIMIT < h * lam_max(th_w + 0.02)
    assert tras_rk4_stability_limit(tras_params("inteco"), h=h) == math.pi / 2  # the rig's damping: never
