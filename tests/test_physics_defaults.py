"""Tests that vary what the rest of the suite leaves at its defaults (issue 18).

Each test asserts the mathematics (a defining equation, an invariance, or the agreement of two independent
computations) at a value the code treats as a default elsewhere, so that the plausible mistake named here fails:

- ``test_af_trip_keeps_tapped_charging_as_the_pi_model``: ``power/_reduce.py`` A&F trip dividing the from-end
  charging of a tapped branch by |tap| instead of |tap|² (the pi model of a tapped line, built by hand).
- ``test_smib_fault_position_is_measured_from_the_hv_bus``: ``power/_reduce.py`` SMIB Thevenin measuring
  ``fault_at`` from the infinite-bus end (a fault at 0.2 of line 2, by hand, and distinct from 0.8).
- ``test_rotor_angle_separation_of_a_negative_swing``: ``power/_reduce.py`` taking one machine's δ instead of
  |δ| (a negative swing; invariance under δ -> −δ and a common shift).
- ``test_damping_acts_on_the_speed_deviation``: ``plants/_multimachine.py`` damping on ω instead of ω − ω_s
  (the power-flow equilibrium must stay put with D > 0; ∂ω̇/∂ω = −ω_s D / 2H).
- ``test_pss_of_each_machine_is_its_own_lead_lag``: ``plants/_excitation.py`` using machine 0's lead-lag for
  every machine (the block's frequency response per machine against the PSS1A transfer function).
- ``test_cct_horizon_counts_from_the_fault``: ``analysis/_cct.py`` counting ``horizon`` from t = 0 instead of
  from the fault (the CCT is invariant under a shift of the fault instant).
- ``test_pd_slave_tracks_the_scaled_master``: ``algorithms/_impedance.py`` PD slave not scaling the velocity
  reference by K_p (the law against its equation at K_p != 1; zero PD action on x_s = K_p x_m^d, v_s = K_p v_m^d).
- ``test_channel_honours_a_backward_delay_longer_than_the_forward``: ``blocks/_teleop.py`` sizing the default
  buffers by the forward delay only (T2 > T1 without ``max_delay``: every delay exact to the sample).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from slidingmode import Diagram, Grid, SimConfig, simulate
from slidingmode.algorithms import slave_pd_update
from slidingmode.analysis import critical_clearing_time
from slidingmode.blocks import Sine, SineParams, SlavePD, SlavePDParams, channel
from slidingmode.plants._excitation import AVRPSS, AVRPSSParams, avr_pss_deriv, avr_pss_output
from slidingmode.plants._multimachine import (
    classical_deriv,
    classical_model,
    multimachine_deriv,
    one_axis_model,
)
from slidingmode.power import (
    load_admittances,
    load_case,
    power_flow,
    reduced_admittance,
    rotor_angle_separation,
    smib_thevenin,
)

RNG = np.random.default_rng(18)
F_BUS, T_BUS, BR_R, BR_X, BR_B, TAP, SHIFT = 0, 1, 2, 3, 4, 8, 9  # MATPOWER branch columns


# -- power/_reduce.py: the A&F trip of a tapped branch with charging ---------------------------------------------

def _pi_model_reduced(case, pf, *, af_trip_row=None):
    """Y_red from the textbook pi model with off-nominal taps, built from the raw branch list (no PYPOWER).

    A branch from f to t with series y_s, charging B and complex ratio a = tap e^{j shift} stamps
    Y_ff += (y_s + jB/2)/|a|², Y_ft −= y_s/a*, Y_tf −= y_s/a, Y_tt += y_s + jB/2. The row ``af_trip_row`` is
    tripped as A&F do: its series part removed, its charging kept (jB/2/|a|² at the from end, jB/2 at the other).
    """
    nb, ng = case.n_bus, case.n_machines
    Y = np.zeros((nb + ng, nb + ng), dtype=complex)
    for k, br in enumerate(case.branch):
        f, t = case.bus_position(br[F_BUS]), case.bus_position(br[T_BUS])
        a = (br[TAP] if br[TAP] != 0 else 1.0) * np.exp(1j * math.radians(br[SHIFT]))
        ys, yc = 1.0 / (br[BR_R] + 1j * br[BR_X]), 0.5j * br[BR_B]
        if k == af_trip_row:
            ys = 0.0
        Y[f, f] += (ys + yc) / abs(a) ** 2
        Y[t, t] += ys + yc
        Y[f, t] -= ys / np.conj(a)
        Y[t, f] -= ys / a
    Y[:nb, :nb] += np.diag(load_admittances(pf))
    for g, b in enumerate(case.machine_buses()):
        y = 1.0 / (1j * case.machines.X_dp[g])
        Y[nb + g, nb + g] += y
        Y[b, b] += y
        Y[nb + g, b] -= y
        Y[b, nb + g] -= y
    gg, bb = slice(nb, None), slice(0, nb)
    return Y[gg, gg] - Y[gg, bb] @ np.linalg.solve(Y[bb, bb], Y[bb, gg])


def test_af_trip_keeps_tapped_charging_as_the_pi_model():
    base = load_case("wscc9")
    branch = np.array(base.branch)
    row = base.branch_position("5-7")  # a line with charging, B = 0.306 pu
    branch[row, TAP] = 1.1  # give it an off-nominal tap at its from end (bus 5)
    case = dataclasses.replace(base, branch=branch)
    pf = power_flow(case)
    assert branch[row, BR_B] > 0.1 and pf.mismatch < 1e-9
    # the hand-built pi model reproduces the library's prefault network (PYPOWER's makeYbus) with the tap
    np.testing.assert_allclose(_pi_model_reduced(case, pf), reduced_admittance(pf), atol=1e-10)
    af = reduced_admittance(pf, trip="5-7", trip_mode="AF")
    np.testing.assert_allclose(af, _pi_model_reduced(case, pf, af_trip_row=row), atol=1e-10,
                               err_msg="A&F trip: from-end charging of a tapped branch must be jB/2/|tap|^2")
    # the tap matters here: the same trip of the untapped line differs by more than the tolerance above
    pf0 = power_flow(base)
    assert np.max(np.abs(af - reduced_admittance(pf0, trip="5-7", trip_mode="AF"))) > 1e-3


# -- power/_reduce.py: the SMIB fault position -------------------------------------------------------------------

def test_smib_fault_position_is_measured_from_the_hv_bus():
    X_t, X_l1, X_l2 = 0.47, 0.45, 0.30
    a, b = 0.2 * X_l2, 0.8 * X_l2  # HV bus -> fault point, fault point -> infinite bus
    th = smib_thevenin("fault", fault_at=0.2)
    # bolted: the HV bus sees j a to ground and j X_l1 to the infinite bus (the fault shorts the rest of line 2)
    assert abs(th.V_th - a / (a + X_l1)) < 1e-12 and th.R_th == 0.0
    assert abs(th.X_th - (X_t + a * X_l1 / (a + X_l1))) < 1e-12
    far = smib_thevenin("fault", fault_at=0.8)
    assert abs(far.V_th - b / (b + X_l1)) < 1e-12 and abs(far.X_th - (X_t + b * X_l1 / (b + X_l1))) < 1e-12
    assert abs(th.V_th - far.V_th) > 0.2  # the two ends are really different
    # through an impedance: two-node nodal analysis (HV bus h, fault point f) with the infinite bus at 1∠0
    zf = 0.05 + 0.02j
    Yn = np.array([[1 / (1j * X_l1) + 1 / (1j * a), -1 / (1j * a)],
                   [-1 / (1j * a), 1 / (1j * a) + 1 / (1j * b) + 1 / zf]])
    v_h = np.linalg.solve(Yn, np.array([1 / (1j * X_l1), 1 / (1j * b)]))[0]
    z_h = 1 / (1 / (1j * X_l1) + 1 / (1j * a + 1 / (1 / (1j * b) + 1 / zf)))
    th = smib_thevenin("fault", fault_at=0.2, fault_impedance=zf)
    assert abs(th.V_th * np.exp(1j * th.theta_th) - v_h) < 1e-12
    assert abs(th.R_th + 1j * th.X_th - (1j * X_t + z_h)) < 1e-12


# -- power/_reduce.py: the separation criterion ------------------------------------------------------------------

def test_rotor_angle_separation_of_a_negative_swing():
    one = np.array([[0.4], [-0.7], [-3.5], [0.0]])  # one machine against the infinite bus, swinging backwards
    np.testing.assert_allclose(rotor_angle_separation(one), [0.4, 0.7, 3.5, 0.0], atol=0,
                               err_msg="one machine: the separation is |δ|")
    np.testing.assert_array_equal(rotor_angle_separation(-one), rotor_angle_separation(one))
    many = RNG.uniform(-4.0, 4.0, size=(5, 3))
    sep = rotor_angle_separation(many)
    assert np.all(sep >= 0)
    np.testing.assert_allclose(rotor_angle_separation(-many), sep, atol=1e-15)
    np.testing.assert_allclose(rotor_angle_separation(many - 2.0), sep, atol=1e-14)  # a common shift is nothing


# -- plants/_multimachine.py: damping on the speed deviation -----------------------------------------------------

def test_damping_acts_on_the_speed_deviation():
    case = load_case("wscc9")
    pf = power_flow(case)
    D = np.array([2.0, 1.0, 0.5])
    ws = case.omega_s
    plant, x = classical_model(case, D=D, pf=pf)
    p = plant.kernel_params()
    dx = np.zeros(6)
    classical_deriv(0.0, x, np.zeros(0), p, dx)
    np.testing.assert_allclose(dx, 0.0, atol=1e-9, err_msg="classical: the equilibrium must stay put with D > 0")
    dw = 0.01
    x1 = x.copy()
    x1[3] += dw  # machine 1 faster than synchronism by dw; P_e does not depend on ω
    classical_deriv(0.0, x1, np.zeros(0), p, dx)
    assert abs(dx[0] - dw) < 1e-12
    assert abs(dx[3] - (-ws / (2 * case.machines.H[0]) * D[0] * dw)) < 1e-9
    # the one-axis model at its equilibrium with E_fd = E_fd*
    plant, x, efd = one_axis_model(case, D=D, pf=pf)
    dx = np.zeros(9)
    multimachine_deriv(0.0, x, efd, plant.kernel_params(), dx)
    np.testing.assert_allclose(dx, 0.0, atol=1e-9, err_msg="one-axis: the equilibrium must stay put with D > 0")


# -- plants/_excitation.py: a PSS per machine --------------------------------------------------------------------

def _pss_tf(s, p, i):
    """K_s/ω_s · sT_w/(1 + sT_w) · (1 + sT_1)/(1 + sT_2) · (1 + sT_3)/(1 + sT_4) of machine i (PSS1A)."""
    return (p.K_s[i] / p.omega_s * s * p.T_w[i] / (1 + s * p.T_w[i]) * (1 + s * p.T_1[i]) / (1 + s * p.T_2[i])
            * (1 + s * p.T_3[i]) / (1 + s * p.T_4[i]))


def test_pss_of_each_machine_is_its_own_lead_lag():
    n = 2
    params = AVRPSSParams(omega_s=377.0, K_A=[200.0, 50.0], T_R=[0.02, 0.05], V_ref=[1.02, 1.0], E_fd0=[1.8, 1.3],
                          K_s=[20.0, 7.0], T_w=[1.4, 10.0], T_1=[0.15, 0.5], T_2=[0.03, 0.08], T_3=[0.2, 0.04],
                          T_4=[0.02, 0.3])
    avr = AVRPSS("avr", params)
    p = avr.kernel_params()
    x0 = avr.initial_state(params)
    u0 = np.concatenate([params.V_ref, np.full(n, params.omega_s)])

    def f(x, u):
        dx, y = np.zeros(4 * n), np.zeros(2 * n)
        avr_pss_deriv(0.0, x, u, p, dx)
        avr_pss_output(0.0, x, u, p, y)
        return dx, y[n:]  # the stabilizer signals V_s

    # the block is affine in (x, u): unit differences give its state-space matrices exactly (to round-off)
    dx0, vs0 = f(x0, u0)
    np.testing.assert_allclose(dx0, 0.0, atol=1e-14)
    np.testing.assert_allclose(vs0, 0.0, atol=1e-14)
    A = np.column_stack([f(x0 + e, u0)[0] - dx0 for e in np.eye(4 * n)])
    C = np.column_stack([f(x0 + e, u0)[1] - vs0 for e in np.eye(4 * n)])
    B = np.column_stack([f(x0, u0 + e)[0] - dx0 for e in np.eye(2 * n)[n:]])  # input: the speeds
    Dm = np.column_stack([f(x0, u0 + e)[1] - vs0 for e in np.eye(2 * n)[n:]])
    for w in (0.1, 1.0, 3.0, 10.0, 60.0):  # rad/s: washout, the electromechanical band, the lead-lags' corners
        s = 1j * w
        H = C @ np.linalg.solve(s * np.eye(4 * n) - A, B) + Dm
        for i in range(n):
            assert abs(H[i, i] - _pss_tf(s, p, i)) < 1e-9 * max(1.0, abs(_pss_tf(s, p, i))), (w, i, H[i, i])
        assert abs(H[0, 1]) < 1e-12 and abs(H[1, 0]) < 1e-12  # no machine reads another's speed


# -- analysis/_cct.py: the horizon counts from the fault ---------------------------------------------------------

def test_cct_horizon_counts_from_the_fault():
    # the network is autonomous: moving the fault from t = 0 to t = 0.5 s must not change the search. The horizon
    # (1 s) is shorter than t_fault + the swing, so a horizon counted from t = 0 would watch only 0.5 s of it
    # (too short for the slow separations just above the CCT: they are judged stable, the bracket moves up).
    kw = dict(tol=1e-2, horizon=1.0, hi=0.4)
    at0 = critical_clearing_time("wscc9-classical", params={"t_fault": 0.0}, **kw)
    at1 = critical_clearing_time("wscc9-classical", params={"t_fault": 0.5}, **kw)
    assert math.isfinite(at0.bracket[1]) and 0.15 < at0.cct < 0.17, at0
    assert at1.bracket == pytest.approx(at0.bracket, abs=1e-12), (at0, at1)
    np.testing.assert_allclose(at1.durations, at0.durations, atol=1e-12)
    np.testing.assert_array_equal(at1.stable, at0.stable)
    np.testing.assert_allclose(at1.separation_deg, at0.separation_deg, rtol=1e-6, atol=1e-6)


# -- algorithms/_impedance.py: the PD slave with a position scale ------------------------------------------------

def test_pd_slave_tracks_the_scaled_master():
    pars = SlavePDParams(k_p=150.0, k_d=30.0, K_p=2.5, C_s=0.7)
    p = SlavePD("pd", pars, sample_period=1e-4).kernel_params()
    y = np.zeros(1)
    for xs, vs, xmd, vmd in RNG.normal(size=(6, 4)):
        slave_pd_update(np.zeros(0), np.array([xs, vs, xmd, vmd]), p, 1e-4, y)
        expected = pars.k_p * (pars.K_p * xmd - xs) + pars.k_d * (pars.K_p * vmd - vs) + pars.C_s * vs
        assert abs(y[0] - expected) < 1e-12, (y[0], expected)
        # on the scaled trajectory (x_s = K_p x_m^d, v_s = K_p v_m^d) only the friction compensation is left
        slave_pd_update(np.zeros(0), np.array([pars.K_p * xmd, pars.K_p * vmd, xmd, vmd]), p, 1e-4, y)
        assert abs(y[0] - pars.C_s * pars.K_p * vmd) < 1e-12, (y[0], pars.C_s * pars.K_p * vmd)


# -- blocks/_teleop.py: a backward delay longer than the forward one ---------------------------------------------

def test_channel_honours_a_backward_delay_longer_than_the_forward():
    Ts, n1, n2 = 1e-3, 3, 8  # T2 > T1, no max_delay
    ch = channel(forward=("q",), backward=("f",), echo=("f",), T1=n1 * Ts, T2=n2 * Ts, sample_period=Ts)
    assert ch.max_delay == pytest.approx(n2 * Ts)
    srcs = [Sine("s_q", SineParams(amplitude=1.0, frequency=7.0, offset=0.3)),
            Sine("s_f", SineParams(amplitude=2.0, frequency=11.0, phase=0.4, offset=-0.5))]
    d = Diagram([ch, *srcs], connect={"channel.q": "s_q.y", "channel.f": "s_f.y"})
    res = simulate(d, grid=Grid(dt=Ts, T=0.05), config=SimConfig(record=(
        "s_q.y", "s_f.y", "channel.q_d", "channel.f_d", "channel.f_dd")))

    def delayed(v, k):
        return np.concatenate([np.zeros(k), v[:-k]])

    np.testing.assert_array_equal(res["channel.q_d"], delayed(res["s_q.y"], n1))
    np.testing.assert_array_equal(res["channel.f_d"], delayed(res["s_f.y"], n2))
    np.testing.assert_array_equal(res["channel.f_dd"], delayed(res["s_f.y"], n1 + n2))
