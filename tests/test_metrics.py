"""Metrics: known signals, batch axes, windows, duck-typed results."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slidingmode.analysis import (
    control_effort,
    high_frequency_amplitude,
    loglog_fit,
    max_error,
    reaching_time,
    rms_error,
    settling_time,
    theory_ratio,
    total_variation,
)

T = np.linspace(0.0, 2 * np.pi, 20001)


class FakeResult:
    """Duck type of SimResult: ``.time`` and ``[name]`` with time on the last axis."""

    def __init__(self, time, signals):
        self.time, self._s = time, signals

    def __getitem__(self, name):
        return self._s[name]


@settings(max_examples=25, deadline=None)
@given(a=st.floats(0.01, 100.0), phase=st.floats(0.0, 2 * np.pi))
def test_tv_of_sine_period(a, phase):
    """TV of a sin over one period = 4 amplitude (sampled, so never above)."""
    tv = float(total_variation(T, a * np.sin(T + phase)))
    assert tv == pytest.approx(4 * a, rel=1e-6)
    assert tv <= 4 * a * (1 + 1e-12)


def test_tv_batch_window_and_rate():
    x = np.stack([np.stack([k * np.sin(T) for k in (1.0, 2.0, 3.0)])] * 2)  # (2, 3, n)
    tv = total_variation(T, x)
    assert tv.shape == (2, 3)
    np.testing.assert_allclose(tv, [[4.0, 8.0, 12.0]] * 2, rtol=1e-6)
    half = total_variation(T, np.sin(T), window=(0.0, np.pi))
    assert float(half) == pytest.approx(2.0, rel=1e-6)
    rate = total_variation(T, np.sin(T), per_second=True)
    assert float(rate) == pytest.approx(4 / (2 * np.pi), rel=1e-6)


def test_rms_and_max_of_known_signals():
    assert float(rms_error(T, np.sin(T))) == pytest.approx(1 / math.sqrt(2), rel=1e-6)
    assert float(rms_error(T, 3.0 * np.ones_like(T))) == pytest.approx(3.0)
    assert float(rms_error(T, np.sin(T) + np.cos(T))) == pytest.approx(1.0, rel=1e-6)
    assert float(rms_error(T, np.sin(T) + 0.25, np.sin)) == pytest.approx(0.25)
    assert float(rms_error(T, np.sin(T), np.sin(T))) == 0.0
    x = np.stack([np.sin(T), 2 * np.sin(T)])
    np.testing.assert_allclose(rms_error(T, x), [1 / math.sqrt(2), math.sqrt(2)], rtol=1e-6)
    np.testing.assert_allclose(max_error(T, x), [1.0, 2.0], rtol=1e-6)
    assert float(max_error(T, np.sin(T), window=(0.0, 0.5))) == pytest.approx(math.sin(0.5), abs=4e-4)
    # a square wave on a non-uniform grid: RMS by the trapezoidal rule
    tn = np.sort(np.concatenate([[0.0, 1.0], np.random.default_rng(0).uniform(0, 1, 5000)]))
    assert float(rms_error(tn, np.full_like(tn, -2.0))) == pytest.approx(2.0)


def test_rms_by_samples_weighs_every_sample_alike():
    """rule="samples" is sqrt(mean e_k^2) over the window's samples (what the scenario checks use)."""
    rng = np.random.default_rng(0)
    x = rng.normal(size=(3, T.size))
    np.testing.assert_array_equal(rms_error(T, x, rule="samples"), np.sqrt(np.mean(np.square(x), axis=-1)))
    k = (T >= 1.0) & (T <= 2.0)
    np.testing.assert_array_equal(rms_error(T, x, window=(1.0, 2.0), rule="samples"),
                                  np.sqrt(np.mean(np.square(x[:, k]), axis=-1)))
    with pytest.raises(ValueError, match="rule='simpson'"):
        rms_error(T, x, rule="simpson")


def test_settling_time_exponential():
    t = np.linspace(0.0, 10.0, 100001)
    e = np.exp(-np.stack([t, 2 * t]))
    for band in (1e-1, 1e-2, 1e-3):
        ts = settling_time(t, e, band=band)
        np.testing.assert_allclose(ts, [math.log(1 / band), math.log(1 / band) / 2], atol=2e-4)
    assert math.isnan(float(settling_time(t, np.exp(-t), band=1e-6)))  # not within the record
    assert float(settling_time(t, np.zeros_like(t), band=1e-3)) == 0.0


def test_settling_time_hold():
    t = np.linspace(0.0, 10.0, 10001)
    e = np.where((t > 2.0) & (t < 3.0), 0.0, 1.0)
    e = np.where(t >= 6.0, 0.0, e)
    assert float(settling_time(t, e, band=0.5, hold=0.5)) == pytest.approx(2.001, abs=1e-9)
    assert float(settling_time(t, e, band=0.5, hold=2.0)) == pytest.approx(6.0)
    assert math.isnan(float(settling_time(t, e, band=0.5, hold=5.0)))
    assert float(settling_time(t, e, band=0.5)) == pytest.approx(6.0)
    assert float(settling_time(t, e, band=0.5, window=(0.0, 5.0))) != 6.0  # nan: leaves before 5
    with pytest.raises(ValueError, match="band"):
        settling_time(t, e, band=0.0)


def test_reaching_time():
    t = np.linspace(0.0, 4.0, 4001)
    s = np.stack([np.maximum(1 - t, 0.0), np.maximum(1 - t / 2, 0.0), np.ones_like(t)])
    r = reaching_time(t, s, band=1e-12)
    np.testing.assert_allclose(r[:2], [1.0, 2.0])
    assert math.isnan(r[2])
    assert float(reaching_time(t, s[0], band=0.5)) == pytest.approx(0.5)


def test_control_effort():
    t = np.linspace(0.0, 2 * np.pi, 20001)
    assert float(control_effort(t, np.sin(t))) == pytest.approx(np.pi, rel=1e-6)
    assert float(control_effort(t, np.sin(t), norm="l1")) == pytest.approx(4.0, rel=1e-6)
    with pytest.raises(ValueError, match="norm"):
        control_effort(t, np.sin(t), norm="l3")


def test_high_frequency_amplitude():
    t = np.arange(0.0, 10.0, 1e-4)
    chatter = 0.01 * np.sign(np.sin(2 * np.pi * 100 * t + 0.3))
    x = np.stack([np.sin(t) + chatter, 5.0 * np.sin(t)])
    ptp = high_frequency_amplitude(t, x, width=0.05, window=(1.0, 9.0))
    assert ptp[0] == pytest.approx(0.02, rel=0.05)
    assert ptp[1] < 2e-3  # smooth part removed up to 5 (1 - sinc) ≈ 5 width²/24
    rms = high_frequency_amplitude(t, x[0], width=0.05, window=(1.0, 9.0), measure="rms")
    assert float(rms) == pytest.approx(0.01, rel=0.05)
    mx = high_frequency_amplitude(t, x[0], width=0.05, measure="max")
    assert float(mx) == pytest.approx(0.01, rel=0.05)
    with pytest.raises(ValueError, match="uniformly"):
        high_frequency_amplitude(np.array([0.0, 1.0, 3.0]), np.zeros(3), width=1.0)
    with pytest.raises(ValueError, match="width"):
        high_frequency_amplitude(t, x, width=1e-5)


def test_theory_ratio_and_loglog_fit():
    taus = 1e-2 / 2.0 ** np.arange(5)
    errs = np.stack([14.0 * taus**3, 9.7 * taus**2, 10.0 * taus])
    fit = loglog_fit(taus, errs)
    np.testing.assert_allclose(fit.slope, [3.0, 2.0, 1.0])
    np.testing.assert_allclose(fit.constant, [14.0, 9.7, 10.0])
    mu = theory_ratio(errs, 1.0, taus, np.array([3.0, 2.0, 1.0])[:, None])
    np.testing.assert_allclose(mu, np.array([[14.0], [9.7], [10.0]]) * np.ones(5))
    assert float(theory_ratio(5e-5, 2.0, 1e-2, 2)) == pytest.approx(0.25)
    with pytest.raises(ValueError, match="> 0"):
        loglog_fit(taus, -errs)
    with pytest.raises(ValueError, match="shape"):
        loglog_fit(taus, errs[:, :3])


def test_duck_typed_result_and_wide_signals():
    t = np.linspace(0.0, 2 * np.pi, 2001)
    res = FakeResult(t, {"ctrl.u": np.stack([np.sin(t), 2 * np.sin(t)]),
                         "plant.y": np.stack([np.sin(t), np.cos(t)], axis=-1)})  # (n, 2) wide
    np.testing.assert_allclose(total_variation(res, "ctrl.u"), [4.0, 8.0], rtol=1e-5)
    np.testing.assert_allclose(max_error(res, "plant.y"), [1.0, 1.0], rtol=1e-5)
    assert rms_error(res, "plant.y").shape == (2,)
    with pytest.raises(TypeError, match="result"):
        total_variation(t, "ctrl.u")


def test_input_errors():
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError, match="shape"):
        total_variation(t, np.zeros(12))
    with pytest.raises(ValueError, match="increasing"):
        total_variation(t[::-1], np.zeros(11))
    with pytest.raises(ValueError, match="window"):
        rms_error(t, np.zeros(11), window=(2.0, 3.0))
