"""Observers for ẋ1 = x2, ẋ2 = F (eq. (18.37)): super-twisting (Davila-Fridman-Levant 2005) and the
step-by-step observer of eq. (18.38) as corrected in MODELS.md §2.6.

Assertions are orders in tau, theory-scaled bounds and chattering ratios (STYLE P11).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from slidingmode import Diagram, Grid, SimConfig, simulate
from slidingmode.algorithms import sbs_observe, sbs_update_euler, sto_observe
from slidingmode.analysis import loglog_fit, max_error, rms_error, settling_time, total_variation
from slidingmode.blocks import ContinuousBlock, Gain, GainParams, Sine, SineParams
from slidingmode.blocks._observers import (
    StepByStepObserver,
    StepByStepObserverParams,
    SuperTwistingObserver,
    SuperTwistingObserverParams,
)
from slidingmode.params import paramclass

TAUS = 1e-2 / 2.0 ** np.arange(4)


def _sin_samples(tau: float, T: float):
    t = tau * np.arange(int(round(T / tau)) + 1)
    return t, np.sin(t)


# ----------------------------------------------------------------------------- test plant
@paramclass
class _NoParams:
    pass


@njit(cache=True)
def _osc_deriv(t, x, u, p, dx):
    dx[0] = x[1]
    dx[1] = -x[0] + 0.5 * math.sin(2.0 * t)


@njit(cache=True)
def _osc_output(t, x, u, p, y):
    y[0] = x[0]


class Oscillator(ContinuousBlock):
    """ẍ = -x + 0.5 sin 2t (the observer knows only F̂ = -x); output y = x."""

    Params = _NoParams
    deriv = staticmethod(_osc_deriv)
    output = staticmethod(_osc_output)

    def __init__(self, name: str) -> None:
        self.inputs, self.outputs, self.states = {}, {"y": 1}, ("x", "v")
        super().__init__(name)


# ----------------------------------------------------------------------------- STO
def test_sto_in_engine_with_nominal_model():
    """STO with F̂ = -y on a forced oscillator: finite-time convergence to the velocity, then
    |x̂2 - x2| = O(tau) (|F - F̂| = 0.5 |sin 2t|, gains for f+ = 1)."""
    tau = 1e-3
    sto = SuperTwistingObserver("sto", SuperTwistingObserverParams.from_bound(1.0), sample_period=tau,
                                nominal=True)
    loop = Diagram([Oscillator("plant"), Gain("model", GainParams(k=-1.0)), sto],
                   connect={"model.u": "plant.y", "sto.y": "plant.y", "sto.F_hat": "model.y"})
    res = simulate(loop, {"plant": [1.0, 0.0]}, grid=Grid(dt=tau, T=20.0), config=SimConfig(integrator="rk4"))
    assert res.status == "ok"
    # euler: the state produced at t_k is the estimate for t_(k+1) (MODELS.md §1)
    err = res["sto.x_hat"][:-1, 1] - res["plant.x.v"][1:]
    t = res.time[1:]
    t_settle = float(settling_time(t, err, band=6 * tau))
    assert 0.5 < t_settle < 10.0
    assert float(max_error(t, err, window=(10.0, None))) <= 6 * tau


def test_sto_euler_order():
    """Sampled STO: |x̂1 - x1| = O(tau²), |x̂2 - x2| = O(tau) (Levant 2003, n = 1)."""
    errs = []
    for tau in TAUS:
        t, y = _sin_samples(tau, 20.0)
        tl, xh = sto_observe(y, tau, alpha=1.1, lam=1.5)
        errs.append([float(max_error(tl, xh[:, 0], np.sin, window=(10.0, None))),
                     float(max_error(tl, xh[:, 1], np.cos, window=(10.0, None)))])
    errs = np.array(errs).T
    np.testing.assert_allclose(loglog_fit(TAUS, errs).slope, [2.0, 1.0], atol=0.3)
    mu = errs / TAUS ** np.array([2.0, 1.0])[:, None]
    assert np.all(mu < 8.0)  # measured (4.6-5.9, 3.3-3.6)


@pytest.mark.parametrize("factor", [1.0, 100.0])
def test_sto_implicit_chattering_free(factor):
    """Implicit STO: error = half-step lag 0.5 h max|f''| and TV(x̂2) = TV(f') for any gains;
    the explicit one with 100x gains chatters."""
    h = 1e-2
    t, y = _sin_samples(h, 20.0)
    alpha, lam = 1.1 * factor, 1.5 * math.sqrt(factor)
    tl, xh = sto_observe(y, h, alpha=alpha, lam=lam, discretization="implicit")
    np.testing.assert_array_equal(tl, t)
    err = float(max_error(tl, xh[:, 1], np.cos, window=(10.0, None)))
    assert 0.45 * h <= err <= 0.55 * h
    tv = float(total_variation(tl, xh[:, 1], window=(10.0, None)))
    tv_ref = float(total_variation(tl, np.cos(tl), window=(10.0, None)))
    assert tv == pytest.approx(tv_ref, rel=0.03)
    if factor == 100.0:
        tle, xe = sto_observe(y, h, alpha=alpha, lam=lam)
        assert float(total_variation(tle, xe[:, 1], window=(10.0, None))) > 10 * tv


def test_sto_nominal_input_allows_small_gains():
    tau = 1e-3
    t, y = _sin_samples(tau, 20.0)
    # alpha = 0.5 < max|F| = 1: only the nominal model F̂ = -sin t makes the STO converge
    tl, with_model = sto_observe(y, tau, alpha=0.5, lam=1.0, F_hat=-np.sin(t))
    _, without = sto_observe(y, tau, alpha=0.5, lam=1.0)
    assert float(max_error(tl, with_model[:, 1], np.cos, window=(10.0, None))) < 2 * tau
    assert float(max_error(tl, without[:, 1], np.cos, window=(10.0, None))) > 0.5


def test_sto_batch_axes_and_errors():
    tau = 1e-2
    t, y = _sin_samples(tau, 5.0)
    yb = np.stack([y, 2 * y, 3 * y]).reshape(3, 1, -1)
    tl, xh = sto_observe(yb, tau, alpha=3.3, lam=2.6)
    assert xh.shape == (3, 1, t.size, 2)
    _, x1 = sto_observe(2 * y, tau, alpha=3.3, lam=2.6)
    np.testing.assert_array_equal(xh[1, 0], x1)
    with pytest.raises(ValueError, match="discretization"):
        sto_observe(y, tau, alpha=1.0, lam=1.0, discretization="taylor")
    with pytest.raises(ValueError, match="alpha"):
        sto_observe(y, tau, alpha=-1.0, lam=1.0)


# ----------------------------------------------------------------------------- step-by-step
def _sbs_errors(E, gains, taus, T=20.0):
    out = []
    for tau in taus:
        t, y = _sin_samples(tau, T)
        tl, v, a = sbs_observe(y, tau, alpha1=gains[0], lam1=gains[1], alpha2=gains[2], lam2=gains[3], E=E)
        w = (T / 2, None)
        out.append([float(max_error(tl, v, np.cos, window=w)),
                    float(max_error(tl, a, lambda s: -np.sin(s), window=w)),
                    float(rms_error(tl, a, lambda s: -np.sin(s), window=w))])
    return np.array(out).T  # (3, n_tau): v max, a max, a rms


SBS_TAUS = 1e-3 / 2.0 ** np.arange(4)


def test_step_by_step_fixed_chapter_flags():
    """E1 = 1, E2 = 0 (the chapter's choice): x̃2 is an STO velocity, O(tau); the acceleration
    lam2 ⌈e2⌋^(1/2) of the first-order sliding filter improves as tau shrinks."""
    err = _sbs_errors((1, 0), (2.2, 2.1, 2.2, 10.0), SBS_TAUS)
    assert abs(loglog_fit(SBS_TAUS, err[0]).slope - 1.0) <= 0.3
    assert np.all(err[0] <= 8.0 * SBS_TAUS)  # measured 5.7-5.75 tau
    assert np.all(np.diff(err[2]) < 0) and loglog_fit(SBS_TAUS, err[2]).slope > 0.4
    assert err[2, -1] < 0.06


def test_step_by_step_fixed_both_stages():
    """E1 = E2 = 1: second stage is an STD fed by x̃2 whose ripple ~ alpha1 tau acts as noise, so
    the acceleration error follows the noise law ~ sqrt(alpha1 alpha2 tau) (MODELS.md §2.2)."""
    g = (2.2, 2.1, 3.0, 3.0)
    err = _sbs_errors((1, 1), g, SBS_TAUS)
    assert abs(loglog_fit(SBS_TAUS, err[0]).slope - 1.0) <= 0.3
    assert abs(loglog_fit(SBS_TAUS, err[1]).slope - 0.5) <= 0.2
    assert np.all(err[1] <= 1.5 * np.sqrt(g[0] * g[2] * SBS_TAUS))  # measured 0.77-0.87


def test_step_by_step_automatic_switching():
    err = _sbs_errors("auto", (2.2, 2.1, 3.0, 3.0), SBS_TAUS)
    assert np.all(err[0] <= 8.0 * SBS_TAUS)
    assert err[1, -1] < 0.5 * err[1, 0] and err[2, -1] < 0.5 * err[2, 0]
    assert err[2, -1] < 0.03  # measured 0.011


def test_step_by_step_kernel_conventions():
    """Outputs come from the pre-update state; x̂2 frozen while E1 = 0 (automatic flags);
    acceleration = Θ̃ while E2 = 1."""
    gains = StepByStepObserverParams(alpha1=2.0, lam1=2.0, alpha2=3.0, lam2=3.0, eps1=1e-3, eps2=1e-3)
    p = StepByStepObserver("obs", gains, sample_period=1e-2, switching="auto").kernel_params()
    assert p.auto == 1.0 and p.velocity_hat == 0.0
    x = np.array([0.0, 0.7, 0.2, 0.4])
    y = np.zeros(2)
    sbs_update_euler(x, np.array([0.5]), p, 1e-2, y)  # |e1| = 0.5 > eps1: E1 = 0
    assert y[0] == 0.7 and y[1] == 0.0
    assert x[2] == 0.2 and x[3] == 0.4
    x = np.array([0.5, 0.7, 0.7, 0.4])
    sbs_update_euler(x, np.array([0.5]), p, 1e-2, y)  # e1 = e2 = 0: E1 = E2 = 1, a = Θ̃
    assert y[1] == 0.4 and x[2] == pytest.approx(0.7 + 1e-2 * 0.4)
    p = p._replace(velocity_hat=1.0)  # velocity output x̂2
    x = np.array([0.0, 0.7, 0.2, 0.4])
    sbs_update_euler(x, np.array([0.0]), p, 1e-2, y)
    assert y[0] == 0.2


def test_step_by_step_block_in_engine_matches_offline():
    tau = 1e-3
    params = StepByStepObserverParams(alpha1=2.2, lam1=2.1, alpha2=3.0, lam2=3.0, E2=1.0)
    obs = StepByStepObserver("obs", params, sample_period=tau)
    loop = Diagram([Sine("src", SineParams(frequency=1 / (2 * np.pi))), obs], connect={"obs.y": "src.y"})
    res = simulate(loop, grid=Grid(dt=tau / 2, T=20.0))
    t = res.time[::2]
    v, a = res["obs.v"][::2], res["obs.a"][::2]
    tl, v_off, a_off = sbs_observe(np.sin(t), tau, alpha1=2.2, lam1=2.1, alpha2=3.0, lam2=3.0, E=(1, 1))
    w = (10.0, None)
    for est, off, ref in ((v, v_off, np.cos), (a, a_off, lambda s: -np.sin(s))):
        assert float(max_error(t, est, ref, window=w)) == pytest.approx(
            float(max_error(tl, off, ref, window=w)), rel=1e-6)
    assert float(max_error(t, v, np.cos, window=w)) < 8 * tau


def test_step_by_step_errors():
    y = np.zeros(10)
    with pytest.raises(ValueError, match="E="):
        sbs_observe(y, 1e-3, alpha1=1, lam1=1, alpha2=1, lam2=1, E=(1, 0.5))
    with pytest.raises(ValueError, match="velocity"):
        sbs_observe(y, 1e-3, alpha1=1, lam1=1, alpha2=1, lam2=1, velocity="bar")
    with pytest.raises(ValueError, match="switching"):
        StepByStepObserver("obs", sample_period=1e-3, switching="manual")
    with pytest.raises(ValueError, match="lam2"):
        sbs_observe(y, 1e-3, alpha1=1, lam1=1, alpha2=1, lam2=0)


# ----------------------------------------------------------------------------- blocks and params
def test_observer_block_layouts():
    sto = SuperTwistingObserver.example()
    assert sto.inputs == {"y": 1} and sto.outputs == {"x_hat": 2} and sto.states == ("x1_hat", "x2_hat")
    assert list(sto.kernels) == ["euler", "implicit"]
    sbs = StepByStepObserver.example()
    p = sbs.pack(sbs.params)
    np.testing.assert_array_equal(p, [100.0, 10.0, 200.0, 750.0, 1.0, 0.0, 1e-3, 1e-3, 0.0, 0.0])
    hat = StepByStepObserver("o", sample_period=1e-4, velocity="hat", switching="auto")
    assert hat.pack(hat.params)[-2:].tolist() == [1.0, 1.0]
    assert (hat.kernel_params().auto, hat.kernel_params().velocity_hat) == (1.0, 1.0)
    for b in (sto, sbs):
        x, y = np.zeros(len(b.states)), np.zeros(sum(b.outputs.values()))
        for kernel in b.kernels.values():
            kernel(x, np.ones(sum(b.inputs.values())), b.kernel_params(), b.sample_period, y)
            assert np.isfinite(y).all() and np.isfinite(x).all()


# (out-of-range values for every field are covered by tests/test_conformance.py over the registry)
@settings(max_examples=20, deadline=None)
@given(name=st.sampled_from(["E1", "E2"]), v=st.floats(1e-6, 1.0 - 1e-6))
def test_step_by_step_flags_binary(name, v):
    with pytest.raises(ValueError, match=rf"StepByStepObserverParams\.{name}"):
        StepByStepObserverParams(**{name: v})


def test_sto_from_bound():
    p = SuperTwistingObserverParams.from_bound(2.0)
    assert p.alpha == pytest.approx(2.2) and p.lam == pytest.approx(1.5 * math.sqrt(2.0))
    with pytest.raises(ValueError, match="f_plus"):
        SuperTwistingObserverParams.from_bound(-1.0)


def test_offline_observers_validate_inputs_by_name():
    t = 1e-3 * np.arange(100)
    y = np.sin(t)
    with pytest.raises(ValueError, match=r"eps=\(0\.001,\): expected 2 finite numbers"):
        sbs_observe(y, 1e-3, alpha1=1.0, lam1=1.0, alpha2=1.0, lam2=1.0, E="auto", eps=(1e-3,))
    with pytest.raises(ValueError, match="x0=.*expected 2 finite numbers"):
        sto_observe(y, 1e-3, alpha=1.0, lam=1.0, x0=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="F_hat: shape \\(3,\\) does not broadcast"):
        sto_observe(y, 1e-3, alpha=1.0, lam=1.0, F_hat=[1.0, 2.0, 3.0])
    y_bad = y.copy()
    y_bad[40] = np.nan
    with pytest.raises(ValueError, match="first non-finite sample at index 40"):
        sbs_observe(y_bad, 1e-3, alpha1=1.0, lam1=1.0, alpha2=1.0, lam2=1.0)
