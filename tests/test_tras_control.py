"""TRAS control pieces: the sampled PID against its difference equations, the channel subsystems, the loop builder."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slidingmode import Diagram, Grid, SimConfig, simulate
from slidingmode.blocks import PID, Constant, ConstantParams, PIDParams, Sum
from slidingmode.plants import IntegratorChain
from slidingmode.scenarios import build_tras
from slidingmode.scenarios._tras import (
    AZIMUTH_REF,
    PITCH_REF,
    STD_LAM,
    TRAS_PID_SHIPPED,
    TRAS_PID_TUNED,
    X0_PLANT,
    _edges,
    _settle,
    tras_channel,
)


def _step(pid: PID, x, e: float) -> float:
    y = np.zeros(1)
    pid.update(x, np.array([e]), pid.kernel_params(), pid.sample_period, y)
    return float(y[0])


# -- PID ---------------------------------------------------------------------------------------------------------

def test_pid_integral_is_forward_euler_and_clamped():
    pid = PID("pid", PIDParams(kp=0.0, ki=10.0, i_limit=0.35), sample_period=0.01)
    x = np.zeros(3)
    ys = [_step(pid, x, 1.0) for _ in range(6)]
    np.testing.assert_allclose(ys, [0.0, 0.1, 0.2, 0.3, 0.35, 0.35], atol=1e-15)  # I_k before the update
    ys = [_step(pid, x, -1.0) for _ in range(3)]
    np.testing.assert_allclose(ys, [0.35, 0.25, 0.15], atol=1e-15)  # clamped state: no windup to unwind


def test_pid_derivative_of_a_ramp():
    """e_k = a k τ: the plain difference gives kd a from the first sample; the filter converges geometrically
    with ratio t_f/(t_f + τ)."""
    a, tau, kd = 0.7, 0.01, 2.0
    plain = PID("p", PIDParams(kp=0.0, kd=kd), sample_period=tau)
    x = np.array([0.0, 0.0, 0.0])
    ys = [_step(plain, x, a * k * tau) for k in range(5)]
    np.testing.assert_allclose(ys, [0.0] + [kd * a] * 4, rtol=1e-12)
    tf = 0.03
    filt = PID("f", PIDParams(kp=0.0, kd=kd, tf=tf), sample_period=tau)
    x = np.zeros(3)
    ys = np.array([_step(filt, x, a * k * tau) for k in range(40)])
    r = tf / (tf + tau)
    np.testing.assert_allclose(ys[1:], kd * a * (1 - r ** np.arange(1, 40)), rtol=1e-10)


def test_pid_integral_action_rejects_a_constant_disturbance():
    """ẋ = u + d with d = 0.5: PI control drives x to the set point and its integral term to −d."""
    d = 0.5
    blocks = [IntegratorChain("plant", 1), Constant("dist", ConstantParams(value=[d])),
              Constant("ref", ConstantParams(value=[1.0])), Sum("err", signs="+-"), Sum("u", signs="++"),
              PID("pid", PIDParams(kp=2.0, ki=1.5, i_limit=10.0), sample_period=1e-2)]
    connect = {"err.u0": "ref.y", "err.u1": "plant.y", "pid.e": "err.y", "u.u0": "pid.u", "u.u1": "dist.y",
               "plant.u": "u.y"}
    res = simulate(Diagram(blocks, connect=connect), {"pid.x.e_prev": 1.0}, grid=Grid(dt=1e-3, T=30.0),
                   config=SimConfig(record=["plant.y", "pid.x.I"]))
    assert abs(res["plant.y"][-1] - 1.0) < 1e-6
    assert res["pid.x.I"][-1] == pytest.approx(-d, abs=1e-6)


# -- channels and the loop ---------------------------------------------------------------------------------------

def test_channels_hold_the_chapters_gains():
    pitch = tras_channel("pitch", "qc2", Ts=1e-3, alpha=18.02, L=20.0)
    az = tras_channel("azimuth", "qc2", Ts=1e-3, alpha=450.02, L=20.0)
    for ch, lam in ((pitch, STD_LAM["pitch"]), (az, STD_LAM["azimuth"])):
        diff = ch.block("diff")
        assert diff.params.k_sqrt == pytest.approx(lam[0] * math.sqrt(20.0)) and diff.params.k_sign == lam[1] * 20.0
        assert diff.discretization == "euler" and ch.block("ctrl").r == 2
    # the pitch pair reverses Levant's standard: 1.1 on the root term, 1.5 on the sign term (MODELS.md §3.6)
    assert STD_LAM["pitch"] == (1.1, 1.5) and STD_LAM["azimuth"] == (1.81, 1.85)
    r3 = tras_channel("pitch", "qc3", Ts=1e-2, alpha=1.0, L=20.0)
    assert r3.block("diff").order == 2 and list(r3.block("diff").params.lam) == [3.0, 1.5, 1.1]
    assert list(r3.block("ctrl").params.beta) == [1.0, 2.0] and r3.block("sat").params.limit == 1.0
    pid = tras_channel("azimuth", "pid", Ts=1e-2, pid=TRAS_PID_SHIPPED["azimuth"])
    assert pid.inputs == {"y": 1, "e_other": 1} and pid.block("pid").params.kd == pytest.approx(4.304)
    with pytest.raises(ValueError, match=r"channel='yaw' must be one of \['pitch', 'azimuth'\]"):
        tras_channel("yaw", "qc2", Ts=1e-3)
    with pytest.raises(ValueError, match=r"controller='smc' must be one of"):
        tras_channel("pitch", "smc", Ts=1e-3)


@pytest.mark.parametrize("pairing, main", [("seed", "azimuth"), ("physical", "pitch")])
def test_pairing_wires_the_rotors(pairing, main):
    d, x0 = build_tras(pairing=pairing)
    other = "pitch" if main == "azimuth" else "azimuth"
    assert d.connections[("plant", "uv")].block == f"{main}.sat"
    assert d.connections[("plant", "uh")].block == f"{other}.sat"
    np.testing.assert_array_equal(x0["plant"], X0_PLANT)
    # the differentiators start at z = (σ(0), 0): θ(0) − 0 and ψ(0) − 0.4 (sq(0) = +1)
    np.testing.assert_allclose(x0["pitch.diff"], [0.01, 0.0])
    np.testing.assert_allclose(x0["azimuth.diff"], [0.01 - 0.4, 0.0])


def test_pid_loop_starts_without_derivative_kick_and_reads_the_other_error():
    d, x0 = build_tras(parameters="inteco", pairing="physical", controller="pid", Ts=1e-2)
    assert x0["pitch.pid.x.e_prev"] == pytest.approx(-0.01) and x0["azimuth.pid.x.e_prev"] == pytest.approx(0.39)
    assert x0["pitch.xpd.x.e_prev"] == pytest.approx(0.39)
    assert d.connections[("pitch.xpd", "e")].block == "azimuth.err"
    assert d.params["pitch.pid.u_ff"] == 0.3 and d.params["azimuth.pid.kp"] == pytest.approx(3 * 3.246)
    assert TRAS_PID_TUNED["pitch"]["cross"] == TRAS_PID_SHIPPED["pitch"]["cross"]


@pytest.mark.parametrize("kw, msg", [
    ({"pairing": "chapter"}, r"pairing='chapter' must be one of \['seed', 'physical'\]"),
    ({"controller": "st"}, r"controller='st' must be one of"),
    ({"Ts": -1e-3}, r"Ts=-0.001 \[s\] must be a finite number > 0"),
    ({"plant_model": "rk4"}, r"plant_model='rk4' must be one of \['continuous', 'semi_implicit'\]"),
    ({"K_v": 0.0}, r"K_v=0.0 \[rpm/s\] must be a finite number > 0"),
    ({"parameters": "nope"}, r"tras_params: name='nope'"),
    ({"pid_gains": "best"}, r"pid_gains='best' must be one of \['tuned', 'shipped'\]"),
])
def test_build_refuses_bad_arguments_naming_them(kw, msg):
    with pytest.raises(ValueError, match=msg):
        build_tras(**kw)


# -- metric helpers ----------------------------------------------------------------------------------------------

def test_square_reference_edges():
    np.testing.assert_allclose(_edges(AZIMUTH_REF, 140.0), [100 / 3, 200 / 3, 100.0, 400 / 3])
    assert _edges(PITCH_REF, 10.0) == []  # 1/60 Hz: the first half period ends at 30 s


def test_settling_time_of_an_exponential():
    t = np.arange(0, 20.0, 1e-3)
    e = 0.4 * np.exp(-(t - 5.0)) * (t >= 5.0) + 0.4 * (t < 5.0)
    assert _settle(t, e, 5.0, 20.0, 0.04, 2.0) == pytest.approx(math.log(10.0), abs=2e-3)
    bump = e + 0.05 * ((t > 9.0) & (t < 9.1))  # a violation 1.6 s after entering the band restarts the hold
    assert _settle(t, bump, 5.0, 20.0, 0.04, 2.0) == pytest.approx(4.1, abs=2e-3)
    assert math.isnan(_settle(t, e, 5.0, 7.0, 0.04, 2.0))  # the segment ends before the hold is seen
