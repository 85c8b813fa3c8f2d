"""Teleoperation pieces (issue 10, MODELS.md §3.7): the channel, the plants, the impedance laws, the observers.

Each law is checked against the equation it must realise (18.31 for the master, M_s Ω̇ = −K_g Ω and
I_e = −K_i S2 + M̄_s Ω̇ for the slave) at random operating points, not against a trace (STYLE P11).
"""

from __future__ import annotations

import numpy as np
import pytest

from slidingmode import Diagram, Grid, SimConfig, simulate
from slidingmode.algorithms import sbs_observe
from slidingmode.analysis import settling_time
from slidingmode.blocks import (
    Constant,
    ConstantParams,
    MasterImpedance,
    MasterImpedanceParams,
    Sine,
    SineParams,
    SlaveImpedanceSMC,
    SlaveImpedanceSMCParams,
    SlavePD,
    channel,
)
from slidingmode.plants import Environment, EnvironmentParams, MassDamper, MassDamperParams, MassDamperSemiImplicit

RNG = np.random.default_rng(10)


# ----------------------------------------------------------------------------- channel
def _channel_loop(T1: float, T2: float, Ts: float, **kw):
    ch = channel(T1=T1, T2=T2, sample_period=Ts, **kw)
    freqs = {"x_m": 3.0, "v_m": 5.0, "a_m": 7.0, "f_h": 11.0, "f_e": 13.0}
    srcs = [Sine(f"s_{k}", SineParams(amplitude=1.0 + i, frequency=f, phase=0.3 * i, offset=0.5))
            for i, (k, f) in enumerate(freqs.items())]
    return Diagram([ch, *srcs], connect={f"channel.{k}": f"s_{k}.y" for k in freqs}), freqs


def test_channel_delays_every_named_signal_by_its_direction_and_echoes_f_e_by_the_round_trip():
    Ts, n1, n2 = 1e-3, 7, 4
    d, freqs = _channel_loop(n1 * Ts, n2 * Ts, Ts)
    res = simulate(d, grid=Grid(dt=Ts, T=0.2), config=SimConfig(record=(
        *[f"s_{k}.y" for k in freqs], "channel.x_m_d", "channel.v_m_d", "channel.a_m_d", "channel.f_h_d",
        "channel.f_e_d", "channel.f_e_dd")))

    def delayed(v, n):
        return np.concatenate([np.zeros(n), v[:-n]])

    for k in ("x_m", "v_m", "a_m", "f_h"):
        np.testing.assert_array_equal(res[f"channel.{k}_d"], delayed(res[f"s_{k}.y"], n1), err_msg=k)
    np.testing.assert_array_equal(res["channel.f_e_d"], delayed(res["s_f_e.y"], n2))
    np.testing.assert_array_equal(res["channel.f_e_dd"], delayed(res["s_f_e.y"], n1 + n2))


def test_channel_delays_are_parameters_so_a_sweep_from_zero_is_one_batch():
    Ts = 1e-3
    d, freqs = _channel_loop(0.0, 0.0, Ts, max_delay=10 * Ts, allow_zero=True)
    n1, n2 = np.array([0, 3, 10]), np.array([5, 0, 10])
    P = d.params.with_values({"channel.m2s.delay": n1 * Ts, "channel.s2m.delay": n2 * Ts})
    res = simulate(d, grid=Grid(dt=Ts, T=0.1), params=P, config=SimConfig(record=(
        "s_x_m.y", "s_f_e.y", "channel.x_m_d", "channel.f_e_d", "channel.f_e_dd")))
    assert res.batch_shape == (3,)
    for i in range(3):
        def delayed(v, n):
            return np.concatenate([np.zeros(n), v[:len(v) - n]])

        np.testing.assert_array_equal(res["channel.x_m_d"][i], delayed(res["s_x_m.y"][i], n1[i]))
        np.testing.assert_array_equal(res["channel.f_e_d"][i], delayed(res["s_f_e.y"][i], n2[i]))
        np.testing.assert_array_equal(res["channel.f_e_dd"][i], delayed(res["s_f_e.y"][i], n1[i] + n2[i]))
    with pytest.raises(ValueError, match="exceeds max_delay"):
        simulate(d, grid=Grid(dt=Ts, T=0.01), params=d.params.with_values({"channel.m2s.delay": 11 * Ts}))


def test_channel_names_its_ports_and_refuses_bad_signals_and_delays():
    ch = channel("link", forward=("q", "tau"), backward=("f",), echo=(), T1=2e-3, sample_period=1e-3)
    assert list(ch.inputs) == ["q", "tau", "f"] and list(ch.outputs) == ["q_d", "tau_d", "f_d"]
    assert ch.T2 == ch.T1 == 2e-3 and ch.paths == ["m2s", "m2s_tx", "s2m"]
    with pytest.raises(ValueError, match="echo signal 'g' is not a backward signal"):
        channel(forward=("q",), backward=("f",), echo=("g",), T1=1e-3, sample_period=1e-3)
    with pytest.raises(ValueError, match="names a signal twice"):
        channel(forward=("q", "q"), T1=1e-3, sample_period=1e-3)
    with pytest.raises(ValueError, match=r"port names \['q', 'q_d'\] would stand for two signals"):
        channel(forward=("q",), backward=("q",), echo=(), T1=1e-3, sample_period=1e-3)
    with pytest.raises(ValueError, match="must be an identifier other than"):
        channel(forward=("m2s",), T1=1e-3, sample_period=1e-3)
    with pytest.raises(TypeError, match="not a single string"):
        channel(forward="x_m", T1=1e-3, sample_period=1e-3)
    with pytest.raises(ValueError, match="delay=0.0015 s is not a whole number"):
        channel(T1=1.5e-3, sample_period=1e-3)


# ----------------------------------------------------------------------------- plants
def _plant_loop(plant, u: float, f: float):
    return Diagram([plant, Constant("u", ConstantParams(value=[u])), Constant("f", ConstantParams(value=[f]))],
                   connect={"m.u": "u.y", "m.f": "f.y"})


@pytest.mark.parametrize("force, sign", [("applied", 1.0), ("reaction", -1.0)])
def test_mass_damper_integrations_converge_at_first_order_to_the_exact_response(force, sign):
    """M v̇ = u ± f − C v from rest: v = v∞ (1 − e^(−Ct/M)); semi-implicit Euler error O(h), RK4 exact to 1e-9."""
    M, C, u, f, T = 2.0, 0.9, 1.5, 0.7, 2.0
    v_inf = (u + sign * f) / C
    exact = v_inf * (1.0 - np.exp(-C * T / M))
    x_exact = v_inf * (T - M / C * (1.0 - np.exp(-C * T / M)))
    errs = []
    for h in (4e-3, 2e-3, 1e-3):
        plant = MassDamperSemiImplicit("m", MassDamperParams(M=M, C=C), sample_period=h, force=force)
        r = simulate(_plant_loop(plant, u, f), grid=Grid(dt=h, T=T))
        errs.append([abs(r["m.vel"][-1] - exact), abs(r["m.pos"][-1] - x_exact)])
    errs = np.array(errs)
    assert np.all(np.abs(np.log2(errs[:-1] / errs[1:]) - 1.0) < 0.1), errs  # halving h halves both errors
    r = simulate(_plant_loop(MassDamper("m", MassDamperParams(M=M, C=C), force=force), u, f),
                 grid=Grid(dt=1e-2, T=T), config=SimConfig(integrator="rk4"))
    assert abs(r["m.vel"][-1] - exact) < 1e-9 and abs(r["m.pos"][-1] - x_exact) < 1e-9


def test_environment_is_unilateral_and_free_space_exerts_nothing():
    wall = Environment("env", EnvironmentParams(x_w=0.3, K_e=1000.0, B_e=5.0), model="wall")
    free = Environment("env", model="free")
    pw, pf, y = wall.kernel_params(), free.kernel_params(), np.zeros(1)
    for x, v in RNG.uniform([-1.0, -5.0], [1.0, 5.0], (200, 2)):
        wall.output(0.0, np.array([x, v]), pw, y)
        expect = max(0.0, 1000.0 * (x - 0.3) + 5.0 * v) if x > 0.3 else 0.0
        assert y[0] == expect and y[0] >= 0.0
        free.output(0.0, np.array([x, v]), pf, y)
        assert y[0] == 0.0


# ----------------------------------------------------------------------------- control laws
def _random_point():
    """Random measurements and messages of the slave law (SI), and its integrator states."""
    xs, vs, fe, xmd, vmd, fhd, fedd = RNG.normal(0.0, [0.3, 0.5, 5.0, 0.3, 0.5, 10.0, 5.0])
    return xs, vs, abs(fe), xmd, vmd, fhd, abs(fedd), RNG.normal(0.0, [0.5, 0.2, 0.1])


def test_master_impedance_makes_the_master_the_target_impedance_18_31():
    pp = MasterImpedanceParams()
    ctrl = MasterImpedance("ctrl", pp, sample_period=1e-4)
    p, y = ctrl.kernel_params(), np.zeros(1)
    for _ in range(100):
        xm, vm, fh, fed = RNG.normal(0.0, [0.3, 0.5, 10.0, 5.0])
        ctrl.update(np.zeros(0), np.array([xm, vm, fh, fed]), p, 1e-4, y)
        acc = (y[0] + fh - pp.C_m * vm) / pp.M_m  # the master plant (18.25) with the model's M_m, C_m
        lhs = pp.Mbar_m * acc + pp.Cbar_m * vm + pp.Kbar_m * xm
        assert lhs == pytest.approx(fh - pp.K_f * fed, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("law", ["model", "acceleration"])
def test_slave_law_gives_Ms_dOmega_equal_minus_Kg_Omega_and_the_impedance_error_on_the_surface(law):
    """With true states: M_s Ω̇ = −K_g Ω (18.35-18.36), and I_e + K_i S2 = M̄_s Ω̇, so Ω ≡ 0 gives I_e = −K_i S2."""
    pp = SlaveImpedanceSMCParams(K_p=1.3, K_i=0.4)
    ctrl = SlaveImpedanceSMC("ctrl", pp, sample_period=1e-4, law=law)
    p, y, tau = ctrl.kernel_params(), np.zeros(3), 1e-4
    for _ in range(100):
        xs, vs, fe, xmd, vmd, fhd, fedd, S = _random_point()
        amd = (fhd - pp.K_f * fedd - pp.Cbar_m * vmd - pp.Kbar_m * xmd) / pp.Mbar_m  # the delayed 18.31
        x = S.copy()
        u = np.array([xs, vs, 0.0, fe, xmd, vmd, amd, fhd, fedd])  # â_s enters only I_e: set below
        ctrl.update(x, u, p, tau, y)
        a_s = (y[0] - fe - pp.C_s * vs) / pp.M_s  # the slave plant (18.26) with the model's M_s, C_s
        xt, xtd, xtdd = xs - pp.K_p * xmd, vs - pp.K_p * vmd, a_s - pp.K_p * amd
        omega = xtd + pp.Cbar_s / pp.Mbar_s * xt + S[0] / pp.Mbar_s + pp.K_i / pp.Mbar_s * S[2]
        assert y[2] == pytest.approx(omega, rel=1e-12, abs=1e-12)
        d_omega = xtdd + pp.Cbar_s / pp.Mbar_s * xtd + (pp.Kbar_s * xt + fe + pp.K_i * S[1]) / pp.Mbar_s
        assert pp.M_s * d_omega == pytest.approx(-pp.K_g * omega, rel=1e-9, abs=1e-9)
        ie = pp.Mbar_s * xtdd + pp.Cbar_s * xtd + pp.Kbar_s * xt + fe
        assert ie + pp.K_i * S[1] == pytest.approx(pp.Mbar_s * d_omega, rel=1e-9, abs=1e-9)
        # the integrals advance after u (S1 += τ(K̄_s x̃ + f_e), S3 += τ S2, S2 += τ sign I_e)
        assert x[0] == pytest.approx(S[0] + tau * (pp.Kbar_s * xt + fe), rel=1e-14)
        assert x[2] == pytest.approx(S[2] + tau * S[1], rel=1e-14)
        assert abs(x[1] - S[1]) == pytest.approx(tau, rel=1e-9) or y[1] == 0.0


def test_slave_law_sees_the_target_impedance_through_I_e_and_the_pd_law_its_formula():
    pp = SlaveImpedanceSMCParams()
    ctrl = SlaveImpedanceSMC("ctrl", pp, sample_period=1e-4)
    y = np.zeros(3)
    xs, vs, fe, xmd, vmd, fhd, fedd, S = _random_point()
    a_s, amd = RNG.normal(0.0, 2.0, 2)
    ctrl.update(S.copy(), np.array([xs, vs, a_s, fe, xmd, vmd, amd, fhd, fedd]), ctrl.kernel_params(), 1e-4, y)
    ie = pp.Mbar_s * (a_s - amd) + pp.Cbar_s * (vs - vmd) + pp.Kbar_s * (xs - xmd) + fe  # eq. (18.33)
    assert y[1] == pytest.approx(ie, rel=1e-12)
    pd = SlavePD("pd", sample_period=1e-4)
    y1 = np.zeros(1)
    pd.update(np.zeros(0), np.array([xs, vs, xmd, vmd]), pd.kernel_params(), 1e-4, y1)
    assert y1[0] == pytest.approx(200.0 * (xmd - xs) + 40.0 * (vmd - vs) + 0.9 * vs, rel=1e-12)


def test_slave_law_knows_the_master_target_impedance_by_the_master_controller_defaults():
    """SlaveImpedanceSMCParams declares the master's target impedance again (the slave must know it; its last
    four fields): the same defaults, units and bounds as MasterImpedanceParams."""
    from slidingmode.params import fields_of

    master = {f.name: f for f in fields_of(MasterImpedanceParams)}
    slave = {f.name: f for f in fields_of(SlaveImpedanceSMCParams)}
    for name in ("Mbar_m", "Cbar_m", "Kbar_m", "K_f"):
        f, g = master[name], slave[name]
        assert (g.default, g.metadata["unit"], g.metadata["bounds"]) == \
            (f.default, f.metadata["unit"], f.metadata["bounds"]), name


def test_slave_law_refuses_bad_gains_and_unknown_variants():
    with pytest.raises(ValueError, match=r"SlaveImpedanceSMCParams.K_i=0.0 \[N/s\] must be > 0"):
        SlaveImpedanceSMCParams(K_i=0.0)
    with pytest.raises(ValueError, match="law='nope'"):
        SlaveImpedanceSMC("ctrl", sample_period=1e-4, law="nope")
    with pytest.raises(ValueError, match="force='pushed'"):
        MassDamper("m", force="pushed")
    with pytest.raises(ValueError, match="model='glass'"):
        Environment("env", model="glass")


# ----------------------------------------------------------------------------- observers
def test_step_by_step_observer_converges_in_finite_time_on_the_operator_trajectory():
    """The chapter's gains (E1 = 1, E2 = 0) at 1e-4 s on x = 0.5 sin(2π 0.2 t), from a zero state.

    Velocity: inside 5 α1 τ within 20 ms and inside 2.5 α1 τ (the discrete sliding ripple) after 1 s.
    Acceleration: the first-order sliding filter λ2⌈x̃2 − x̂2⌋^(1/2) chatters (≈ ±90 m/s²), but its integral
    is x̂2, which tracks the velocity: the mean over any window w is exact up to ≈ 2·ripple/w.
    """
    tau, w = 1e-4, 2.0 * np.pi * 0.2
    t = tau * np.arange(int(10.0 / tau) + 1)
    x, v = 0.5 * np.sin(w * t), 0.5 * w * np.cos(w * t)
    _, vh, ah = sbs_observe(x, tau, alpha1=100.0, lam1=10.0, alpha2=200.0, lam2=750.0, E=(1.0, 0.0))
    quantum = 100.0 * tau  # α1 τ: the velocity estimate's step
    assert settling_time(t, vh - v, band=5.0 * quantum) < 0.02
    assert np.max(np.abs(vh - v)[t > 1.0]) < 2.5 * quantum
    c = np.concatenate([[0.0], np.cumsum(ah)])
    for win in (0.01, 0.05, 0.1):
        n = int(round(win / tau))
        mean_a = (c[n:-1] - c[:-n - 1]) / n  # mean of â over samples k .. k + n - 1
        k = t[:len(mean_a)] > 1.0
        exact = (v[n:] - v[:-n]) / (n * tau)  # the mean of the true acceleration over the same window
        assert np.max(np.abs(mean_a - exact)[k]) * win < 0.05, win
