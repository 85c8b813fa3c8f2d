"""The teleoperation scenarios against MODELS.md §4's bands (issue 10): 30 s runs, bands not traces.

Chattering moves the slave error by about ±10 % for a 1e-12 change of any input (measured), so the
bands are MODELS.md's values with that spread; the claims that do not chatter (delay independence,
the pure delay, the PD/2-SMC ratio, chattering ∝ K_g) are checked tighter.
"""

from __future__ import annotations

import numpy as np
import pytest

from slidingmode import simulate
from slidingmode.scenarios import build_delay_sweep, get_scenario, run_scenario, teleop_metrics

FREE = get_scenario("teleop-free")


@pytest.fixture(scope="module")
def free():
    return run_scenario(FREE)


def test_teleop_free_reproduces_the_models_bands(free):
    assert free.passed, {c: {n: (k.value, k.band) for n, k in ch.items() if not k} for c, ch in free.checks.items()}
    m = teleop_metrics(free["smc"])
    assert 0.45e-3 <= m["slave_rms"] <= 0.9e-3 and m["slave_max"] <= 2.2e-3  # [ref] 0.67 / 1.55 mm
    assert 5.5e-3 <= m["master_rms"] <= 7.0e-3  # [ref] 6.2 mm
    assert m["undelayed_rms"] == pytest.approx(m["pure_delay_rms"], rel=0.01)  # [ref] 0.222 m: the pure delay
    assert m["undelayed_rms"] == pytest.approx(0.222, rel=0.02)


def test_chattering_of_u_s_scales_with_K_g(free):
    """K_g amplifies the observers' velocity quantum α1 τ: mean |Δu_s| ∝ K_g, and K_g = 50 tracks as well."""
    big, small = teleop_metrics(free["smc"]), teleop_metrics(free["smc-Kg50"])
    assert big["du_s_mean"] / small["du_s_mean"] == pytest.approx(10.0, rel=0.25)  # measured 8.4
    assert big["u_s_rms"] / small["u_s_rms"] > 1.8  # [ref] 8.9 vs 4.1 N
    assert small["slave_rms"] <= 0.9e-3  # [ref] 0.59 mm: as good a tracker with ~9x less chattering


def test_observers_track_the_true_velocities_in_the_loop(free):
    r = free["smc"]
    k = r.time >= 2.0
    quantum = 100.0 * 1e-4  # α1 τ
    for est, true in (("master.obs.v", "master.plant.vel"), ("slave.obs.v", "slave.plant.vel")):
        assert np.max(np.abs(r[est] - r[true])[k]) < 2.5 * quantum, est  # measured 2.2 α1 τ


def test_delay_sweep_is_one_batch_delay_independent_and_its_runs_equal_single_runs(free):
    """T = 0.1, 0.5, 1.0 s in one batch (one compiled loop): every run in the band, and run 1 is the single run."""
    d, x0 = build_delay_sweep(delays=(0.1, 0.5, 1.0))
    res = simulate(d, x0, grid=FREE.grid, config=FREE.config)
    assert res.batch_shape == (3,) and res.ok
    m = teleop_metrics(res)
    rms, mx = np.asarray(m["slave_rms"]), np.asarray(m["slave_max"])
    assert np.all((0.45e-3 <= rms) & (rms <= 0.9e-3)) and np.all(mx <= 2.2e-3), (rms, mx)
    assert rms.max() / rms.min() < 1.1  # delay independence (measured 1.013 over 64 delays in [0, 1.5] s)
    assert np.all((7.5 <= m["u_s_rms"]) & (m["u_s_rms"] <= 10.0))
    single = free["smc"]
    for key in single.signals:
        np.testing.assert_array_equal(res[key][1], single[key], err_msg=key)


def test_teleop_wall_realises_the_target_impedance_in_contact():
    sr = run_scenario("teleop-wall")
    assert sr.passed, {c: {n: (k.value, k.band) for n, k in ch.items() if not k} for c, ch in sr.checks.items()}
    for case, ke in (("smc", 1000.0), ("smc-stiff", 1e4)):
        r, m = sr[case], teleop_metrics(sr[case])
        # the slave stops at the wall: it enters only as deep as the contact force allows
        assert np.max(r["slave.plant.pos"]) - 0.3 <= 1.2 * m["f_e_max"] / ke, case
        assert m["residual_rms"] <= 0.03 * m["f_e_max"], case  # [ref] 0.068 N of 7.9 N
        assert m["residual_rms"] < m["residual_step_rms"] / 3  # the per-step residual is u_s chattering


def test_pd_baseline_is_measurably_worse(free):
    pd = run_scenario("teleop-pd")
    assert pd.passed, {c: {n: (k.value, k.band) for n, k in ch.items() if not k} for c, ch in pd.checks.items()}
    ratio = teleop_metrics(pd["pd-free"])["slave_rms"] / teleop_metrics(free["smc"])["slave_rms"]
    assert ratio > 15.0, ratio  # [ref] 30x; measured 30.1
    wall = teleop_metrics(pd["pd-wall"])
    assert wall["f_e_max"] > 40.0 and wall["master_rms"] > 50e-3  # [ref] 46.6 N, 68 mm
