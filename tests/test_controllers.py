"""Controllers: quasi-continuous (18.12-18.15, 18.18), super-twisting, twisting, nested, first order.

Closed loops run in the engine on the chain of integrators σ^(r) = d(t) + u with
d = 0.5 sin t (MODELS.md §2.4), exact derivatives fed to the controller, ZOH between samples.
Assertions are orders, theory-scaled constants and ratios, never traces (STYLE P11).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slidingmode import Diagram, Grid, SimConfig, simulate
from slidingmode.algorithms import (
    LEVANT_QC_BETA,
    QC_ALPHA_FACTOR,
    check_twisting_gains,
    qc_closed_form_r2,
    qc_closed_form_r3,
    qc_psi,
    quasi_continuous_control,
    sta_update_euler,
    suggest_gains,
    super_twisting_gains,
)
from slidingmode.analysis import loglog_fit, max_error, total_variation
from slidingmode.blocks import (
    FirstOrderSMC,
    FirstOrderSMCParams,
    Gain,
    GainParams,
    NestedTwoSliding,
    NestedTwoSlidingParams,
    QuasiContinuous,
    QuasiContinuousParams,
    Sine,
    SineParams,
    Sum,
    SuperTwistingController,
    SuperTwistingControllerParams,
    Twisting,
    TwistingParams,
)
from slidingmode.params import fields_of
from slidingmode.plants import IntegratorChain

AMP = 0.5  # disturbance d = AMP sin t, so |d| <= 0.5 and |d'| <= 0.5


# ----------------------------------------------------------------------------- test plant
def run_loop(ctrl, r: int, *, T: float, sub: int = 4, x0=None):
    """σ^(r) = AMP sin t + u (IntegratorChain plus a summed disturbance), controller at its sample period."""
    blocks = [IntegratorChain("plant", r), Sine("d", SineParams(amplitude=AMP, frequency=1 / (2 * math.pi))),
              Sum("rhs", signs="++"), ctrl]
    loop = Diagram(blocks, connect={"ctrl.sigma": "plant.y", "rhs.u0": "d.y", "rhs.u1": "ctrl.u", "plant.u": "rhs.y"})
    if x0 is None:
        x0 = np.zeros(r)
        x0[0] = 1.0
    dt = ctrl.sample_period / sub
    return simulate(loop, {"plant": np.asarray(x0, float)}, grid=Grid(dt=dt, T=T),
                    config=SimConfig(integrator="rk4"))


def tail_sup(res, r: int, t0: float) -> np.ndarray:
    y = res["plant.y"]
    y = y[:, None] if r == 1 else y
    return max_error(res.time, y, window=(t0, None))


TAUS = 1e-2 / 2.0 ** np.arange(4)


# ----------------------------------------------------------------------------- QC kernel
finite = st.floats(-10.0, 10.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(s=finite, ds=finite, alpha=st.floats(0.1, 50.0))
def test_qc_recursion_equals_closed_form_r2(s, ds, alpha):
    if abs(s) + abs(ds) < 1e-3:
        return
    u = quasi_continuous_control([s, ds], alpha=alpha)
    assert u == pytest.approx(qc_closed_form_r2(s, ds, alpha), rel=1e-12, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(s=finite, ds=finite, dds=finite, alpha=st.floats(0.1, 50.0))
def test_qc_recursion_equals_closed_form_r3(s, ds, dds, alpha):
    """Eq. (18.18) is the recursion (18.12)-(18.15) with beta = (1, 2)."""
    if abs(s) + abs(ds) < 1e-3:
        return
    u = quasi_continuous_control([s, ds, dds], alpha=alpha)
    assert u == pytest.approx(qc_closed_form_r3(s, ds, dds, alpha), rel=1e-11, abs=1e-12)


@pytest.mark.parametrize("r", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("top", [-2.5, 0.0, 3.0])
def test_qc_guard_at_origin(r, top):
    """Lower derivatives zero: Ψ_i := 0 guard gives u = -alpha sign σ^(r-1) (u = 0 at the origin)."""
    sig = np.zeros(r)
    sig[-1] = top
    u = quasi_continuous_control(sig, alpha=7.0)
    assert u == -7.0 * np.sign(top)
    assert np.isfinite(u)


def test_qc_r1_is_relay_and_direction_feedforward():
    u = quasi_continuous_control([[0.3], [-0.2], [0.0]], alpha=2.0, direction=-1.0, u_ff=1.5)
    np.testing.assert_array_equal(u, [3.5, -0.5, 1.5])


@settings(max_examples=60, deadline=None)
@given(r=st.integers(1, 5), kappa=st.floats(0.05, 20.0), sig=st.lists(
    st.one_of(st.just(0.0), st.floats(1e-6, 5.0), st.floats(-5.0, -1e-6)), min_size=5, max_size=5))
def test_qc_homogeneous_degree_zero(r, kappa, sig):
    """Ψ(κ^r σ, κ^(r-1) σ̇, …, κ σ^(r-1)) = Ψ(σ, …, σ^(r-1)) (r-sliding homogeneity)."""
    s = np.array(sig[:r])
    beta = np.array(LEVANT_QC_BETA[r])
    scaled = s * kappa ** (r - np.arange(r))
    assert qc_psi(scaled, beta) == pytest.approx(qc_psi(s, beta), abs=1e-9)
    assert abs(qc_psi(s, beta)) <= 1.0 + 1e-12


def test_qc_beta_table_is_levant():
    assert LEVANT_QC_BETA == {1: (), 2: (1.0,), 3: (1.0, 2.0), 4: (0.5, 1.0, 3.0),
                              5: (0.4, 1.0, 1.8, 4.0)}


def test_quasi_continuous_control_vectorized():
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(4, 5, 3))
    u = quasi_continuous_control(pts, alpha=3.0)
    assert u.shape == (4, 5)
    beta = np.array(LEVANT_QC_BETA[3])
    for idx in np.ndindex(4, 5):
        assert u[idx] == -3.0 * qc_psi(pts[idx], beta)
    with pytest.raises(ValueError, match="beta"):
        quasi_continuous_control(pts, alpha=3.0, beta=[1.0])


# ----------------------------------------------------------------------------- QC closed loop
@pytest.mark.parametrize("r, alpha, mu_ref", [(2, 2.0, (3.2, 2.5)), (3, 10.0, (14.0, 9.7, 10.0))])
def test_qc_sampled_accuracy(r, alpha, mu_ref):
    """sup|σ^(i)| <= μ_i tau^(r-i) on the tail (Levant 2005; MODELS.md §2.4 constants)."""
    sups = []
    for tau in TAUS:
        ctrl = QuasiContinuous("ctrl", r, QuasiContinuousParams(alpha=alpha, beta=LEVANT_QC_BETA[r]),
                               sample_period=tau)
        res = run_loop(ctrl, r, T=20.0)
        assert res.status == "ok"
        sups.append(tail_sup(res, r, 10.0))
    sups = np.array(sups).T  # (r, n_tau)
    fit = loglog_fit(TAUS, sups)
    np.testing.assert_allclose(fit.slope, r - np.arange(r), atol=0.3)
    mu = sups / TAUS ** (r - np.arange(r))[:, None]
    assert np.all(mu <= 1.5 * np.array(mu_ref)[:, None])
    assert np.all(mu >= 0.3 * np.array(mu_ref)[:, None])


def test_qc_block_layout_and_validation():
    ctrl = QuasiContinuous("qc", 4, sample_period=1e-3)
    assert ctrl.inputs == {"sigma": 4} and ctrl.outputs == {"u": 1} and ctrl.states == ()
    np.testing.assert_array_equal(ctrl.params.beta, LEVANT_QC_BETA[4])
    np.testing.assert_array_equal(ctrl.pack(ctrl.params), [1.0, 1.0, 0.0, 0.5, 1.0, 3.0])
    with pytest.raises(ValueError, match="beta"):
        QuasiContinuous("qc", 2, QuasiContinuousParams(beta=[1.0, 2.0]), sample_period=1e-3)
    with pytest.raises(ValueError, match="r=0"):
        QuasiContinuous("qc", 0, sample_period=1e-3)
    with pytest.raises(ValueError, match="r=6"):
        QuasiContinuous("qc", 6, sample_period=1e-3)
    QuasiContinuous("qc", 6, QuasiContinuousParams(beta=[1, 1, 1, 1, 1]), sample_period=1e-3)
    QuasiContinuous("qc", 1, QuasiContinuousParams(beta=[]), sample_period=1e-3)


# ----------------------------------------------------------------------------- super-twisting
@settings(max_examples=50, deadline=None)
@given(s=st.floats(-10, 10), v=st.floats(-10, 10), c=st.floats(0.01, 100.0))
def test_super_twisting_homogeneity(s, v, c):
    """u(c² s, c v) = c u(s, v) for the super-twisting law (STYLE P11)."""
    p = SuperTwistingController("st", SuperTwistingControllerParams(k1=1.3, k2=2.0),
                                sample_period=1e-3).kernel_params()
    y1, y2 = np.zeros(1), np.zeros(1)
    sta_update_euler(np.array([v]), np.array([s]), p, 1e-3, y1)
    sta_update_euler(np.array([c * v]), np.array([c * c * s]), p, 1e-3, y2)
    assert y2[0] == pytest.approx(c * y1[0], rel=1e-9, abs=1e-9)


def test_super_twisting_sampled_accuracy():
    """Explicit super-twisting with standard gains: sup|σ| = O(tau²) on σ̇ = d + u, |ḋ| <= 0.5."""
    params = SuperTwistingControllerParams.standard(AMP)
    sups = []
    for tau in TAUS:
        res = run_loop(SuperTwistingController("ctrl", params, sample_period=tau), 1, T=40.0)
        sups.append(tail_sup(res, 1, 20.0)[0])
    sups = np.array(sups)
    assert abs(loglog_fit(TAUS, sups).slope - 2.0) <= 0.3
    assert np.all(sups / TAUS**2 < 6.0)  # measured 2.3-3.0


def _tv_d(res, t0):
    return float(total_variation(res.time, AMP * np.sin(res.time), window=(t0, None), per_second=True))


@pytest.mark.parametrize("factor", [1.0, 100.0])
def test_super_twisting_implicit_chattering_free(factor):
    """Implicit ST: TV(u) = TV(d) and |σ| <= 0.5 h for gains 1x and 100x the standard; explicit
    with 100x gains chatters (TV ratio > 100)."""
    h = 1e-2
    params = SuperTwistingControllerParams.standard(AMP * factor)
    res = run_loop(SuperTwistingController("ctrl", params, sample_period=h, discretization="implicit"),
                   1, T=20.0)
    tv_u = float(total_variation(res, "ctrl.u", window=(5.0, None), per_second=True))
    tv_d = _tv_d(res, 5.0)
    assert tv_u == pytest.approx(tv_d, rel=0.03)
    assert float(tail_sup(res, 1, 5.0)[0]) <= 0.5 * h * 1.01
    if factor == 100.0:
        res_e = run_loop(SuperTwistingController("ctrl", params, sample_period=h), 1, T=20.0)
        tv_e = float(total_variation(res_e, "ctrl.u", window=(5.0, None), per_second=True))
        assert tv_e > 100.0 * tv_u


# ----------------------------------------------------------------------------- first order
@pytest.mark.parametrize("k", [10.0, 1000.0])
def test_first_order_implicit_vs_sign(k):
    """MODELS.md §2.3 table: implicit max|x| = 0.5h, TV(u) = TV(d) = 1/π per s, u = -d on the
    sliding set whatever k; explicit sign max|x| ≈ k h, TV(u) ≈ 2k/h."""
    h = 1e-2
    p = FirstOrderSMCParams(k=k)
    res_i = run_loop(FirstOrderSMC("ctrl", p, sample_period=h, discretization="implicit"), 1, T=20.0)
    res_s = run_loop(FirstOrderSMC("ctrl", p, sample_period=h, law="sign", discretization="euler"), 1, T=20.0)
    t0 = 2.0
    xmax_i = float(tail_sup(res_i, 1, t0)[0])
    assert 0.45 * h <= xmax_i <= 0.5 * h * 1.01
    tv_i = float(total_variation(res_i, "ctrl.u", window=(t0, None), per_second=True))
    assert tv_i == pytest.approx(_tv_d(res_i, t0), rel=0.03)
    assert 1 / np.pi * 0.97 <= _tv_d(res_i, t0) <= 1 / np.pi * 1.1
    tv_s = float(total_variation(res_s, "ctrl.u", window=(t0, None), per_second=True))
    assert tv_s >= 100.0 * tv_i
    assert tv_s == pytest.approx(2 * k / h, rel=0.05)  # 1.94e3 /s for k = 10 (MODELS)
    assert 0.5 * k * h <= float(tail_sup(res_s, 1, t0)[0]) <= 1.05 * k * h  # 0.105 for k = 10
    # on the sliding set u_k = -d(t_k - h/2) + O(h²) at the sample instants, whatever k
    tk, uk = res_i.time[::4], res_i["ctrl.u"][::4]
    err = max_error(tk, uk, lambda t: -AMP * np.sin(t - h / 2), window=(t0, None))
    assert float(err) <= 0.05 * h * AMP
    assert float(max_error(tk, uk, lambda t: -AMP * np.sin(t), window=(t0, None))) <= 0.51 * h * AMP


def test_first_order_boundary_layer_and_validation():
    h = 1e-3
    res = run_loop(FirstOrderSMC("ctrl", FirstOrderSMCParams(k=2.0, phi=0.05), sample_period=h,
                                 law="boundary_layer"), 1, T=10.0)
    assert res.meta["laws"]["ctrl"] == "boundary_layer" and res.meta["discretizations"]["ctrl"] == "euler"
    # inside the layer u ≈ -d, so |σ| ≈ phi |d| / k
    assert float(tail_sup(res, 1, 5.0)[0]) <= 0.05 * AMP / 2.0 * 1.1
    with pytest.raises(ValueError, match=r"law='boundary_layer', discretization='implicit'.* valid \(law, "
                                         r"discretization\) pairs: .*\(law='sign', discretization='implicit'\)"):
        FirstOrderSMC("ctrl", sample_period=h, law="boundary_layer", discretization="implicit")
    with pytest.raises(ValueError, match="discretization='taylor'"):
        FirstOrderSMC("ctrl", sample_period=h, discretization="taylor")


# ----------------------------------------------------------------------------- twisting, nested
def _second_order_sups(make, taus):
    sups = []
    for tau in taus:
        res = run_loop(make(tau), 2, T=20.0)
        sups.append(tail_sup(res, 2, 10.0))
    return np.array(sups).T


def test_twisting_converges_under_conditions():
    ok = check_twisting_gains(2.0, 1.0, AMP, 1.0, 1.0)
    assert ok.ok
    taus = TAUS[1:]
    sups = _second_order_sups(lambda tau: Twisting("ctrl", TwistingParams(r1=2.0, r2=1.0),
                                                   sample_period=tau), taus)
    np.testing.assert_allclose(loglog_fit(taus, sups).slope, [2.0, 1.0], atol=0.3)
    mu = sups / taus ** np.array([2.0, 1.0])[:, None]
    assert np.all(mu < 20.0)  # measured (11, 5.7)
    bad = check_twisting_gains(1.0, 0.2, AMP, 1.0, 1.0)
    assert not bad.ok and not bad.holds["majorant"]
    assert "(r1 + r2)*K_m - C > (r1 - r2)*K_M + C" in bad.conditions["majorant"]
    sup_bad = _second_order_sups(lambda tau: Twisting("ctrl", TwistingParams(r1=1.0, r2=0.2),
                                                      sample_period=tau), taus[1:2])
    assert sup_bad[0, 0] > 10.0 * sups[0, 1]  # no tau² accuracy with violating gains


def test_twisting_condition_helper():
    c = check_twisting_gains(2.0, 1.0, 0.5, 1.0, 1.5)
    assert set(c.holds) == {"order", "majorant", "reaching"}
    assert c.ok == all(c.holds.values())
    assert not check_twisting_gains(1.0, 1.0, 0.1, 1.0, 1.0).holds["order"]
    assert not check_twisting_gains(3.0, 2.0, 1.5, 1.0, 1.0).holds["reaching"]
    with pytest.raises(ValueError, match="K_M"):
        check_twisting_gains(2.0, 1.0, 0.5, 1.0, 0.5)
    with pytest.raises(ValueError, match="r2"):
        check_twisting_gains(2.0, -1.0, 0.5, 1.0, 1.0)


def test_nested_two_sliding_converges():
    taus = TAUS[1:]
    sups = _second_order_sups(lambda tau: NestedTwoSliding("ctrl", NestedTwoSlidingParams(alpha=2.0),
                                                           sample_period=tau), taus)
    np.testing.assert_allclose(loglog_fit(taus, sups).slope, [2.0, 1.0], atol=0.3)
    assert np.all(sups / taus ** np.array([2.0, 1.0])[:, None] < 10.0)  # measured (4.6, 3.6)


# ----------------------------------------------------------------------------- gain helpers
@settings(max_examples=40, deadline=None)
@given(r=st.integers(1, 5), C=st.floats(1e-3, 1e3), K_m=st.floats(1e-2, 1e2), ratio=st.floats(1.0, 10.0))
def test_suggest_gains_inequalities(r, C, K_m, ratio):
    K_M = K_m * ratio
    g = suggest_gains(r, C, K_m, K_M)
    assert g.alpha * K_m > C
    assert g.L >= C + g.alpha * K_M - 1e-9 * g.L
    assert g.beta == LEVANT_QC_BETA[r]
    assert g.alpha == pytest.approx(QC_ALPHA_FACTOR[r] * C / K_m)
    assert "18.9" in g.conditions["alpha"] and "18.20" in g.conditions["L"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.alpha = 1.0  # type: ignore[misc]


def test_suggest_gains_errors_name_parameter():
    for kwargs, name in [(dict(r=0, C=1, K_m=1, K_M=1), "r="), (dict(r=3, C=-1, K_m=1, K_M=1), "C="),
                         (dict(r=3, C=1, K_m=0, K_M=1), "K_m="), (dict(r=3, C=1, K_m=2, K_M=1), "K_M="),
                         (dict(r=3, C=1, K_m=1, K_M=1, alpha=0.5), "alpha="),
                         (dict(r=3, C=1, K_m=1, K_M=1, beta=(1.0,)), "beta"),
                         (dict(r=7, C=1, K_m=1, K_M=1), "r=7")]:
        with pytest.raises(ValueError, match=name):
            suggest_gains(**kwargs)
    g = suggest_gains(3, 0.5, 1.0, 2.0, alpha=4.0)
    assert g.L == 0.5 + 4.0 * 2.0


def test_super_twisting_gains():
    g = super_twisting_gains(2.0)
    assert g.k1 == pytest.approx(1.5 * math.sqrt(2.0)) and g.k2 == pytest.approx(2.2)
    assert "1.5*sqrt(C)" in g.conditions["k1"]
    p = SuperTwistingControllerParams.standard(2.0, direction=-1.0)
    assert (p.k1, p.k2, p.direction) == (g.k1, g.k2, -1.0)
    with pytest.raises(ValueError, match="C="):
        super_twisting_gains(0.0)


# ----------------------------------------------------------------------------- parameter validation
# (out-of-range values for every field are covered by tests/test_conformance.py over the registry)
PARAM_CLASSES = [QuasiContinuousParams, SuperTwistingControllerParams, TwistingParams,
                 NestedTwoSlidingParams, FirstOrderSMCParams]


@pytest.mark.parametrize("cls", [c for c in PARAM_CLASSES if "direction" in {f.name for f in fields_of(c)}],
                         ids=lambda c: c.__name__)
@settings(max_examples=15, deadline=None)
@given(d=st.floats(-0.999, 0.999))
def test_params_direction_must_be_unit(cls, d):
    with pytest.raises(ValueError, match=rf"{cls.__name__}\.direction"):
        cls(direction=d)


def test_twisting_params_order():
    with pytest.raises(ValueError, match="TwistingParams.r2"):
        TwistingParams(r1=1.0, r2=1.0)


@pytest.mark.parametrize("block", [QuasiContinuous, SuperTwistingController, Twisting, NestedTwoSliding,
                                   FirstOrderSMC])
def test_examples_are_consistent(block):
    b = block.example()
    assert isinstance(b, block)
    p = b.kernel_params()
    x, y = np.zeros(len(b.states)), np.zeros(b.outputs["u"])
    for name, kernel in b.kernels.items():
        u = np.linspace(0.3, -0.2, sum(b.inputs.values()))
        kernel(x.copy(), u, p, b.sample_period, y)
        assert np.isfinite(y).all(), name


@pytest.mark.parametrize("r", [1, 2, 3, 4, 5])
def test_order_specialised_qc_kernel_equals_generic(r):
    """The block's kernel (r fixed at compile time) gives the generic qc_update's bits."""
    from slidingmode.algorithms import qc_kernel, qc_update

    rng = np.random.default_rng(r)
    block = QuasiContinuous("qc", r, QuasiContinuousParams(beta=np.ones(r - 1)), sample_period=1e-3)
    for _ in range(25):
        u = rng.standard_normal(r) * rng.choice([1e-6, 1.0, 1e3])
        p = block.kernel_params(QuasiContinuousParams(alpha=3.0, direction=-1.0, u_ff=0.5,
                                                      beta=rng.uniform(0.3, 4.0, r - 1)))
        y1, y2 = np.zeros(1), np.zeros(1)
        qc_kernel(r)(np.zeros(0), u, p, 1e-3, y1)
        qc_update(np.zeros(0), u, p, 1e-3, y2)
        assert y1[0] == y2[0]


# ----------------------------------------------------------------------------- implicit twisting
@settings(max_examples=300, deadline=None)
@given(x1=st.floats(-10, 10), x2=st.floats(-10, 10), tau=st.sampled_from([1e-3, 1e-2, 1e-1]),
       g=st.floats(0.5, 2.0), r2=st.floats(0.1, 5.0), ratio=st.floats(1.01, 5.0))
def test_implicit_twisting_solves_the_inclusion(x1, x2, tau, g, r2, ratio):
    """0 ∈ w + R1 Sign(x1 + τ x2 + τ w) + R2 Sign(x2 + w), R_i = τ g r_i (the unique root)."""
    from slidingmode.algorithms import twisting_implicit_solve

    r1 = ratio * r2
    w = twisting_implicit_solve(x1, x2, tau, g, r1, r2)
    R1, R2 = tau * g * r1, tau * g * r2
    scale = 1.0 + abs(x1) / tau + abs(x2)
    e1, e2 = x1 + tau * x2 + tau * w, x2 + w

    def interval(e, R, tol):
        return (-R, R) if abs(e) <= tol else (R * np.sign(e),) * 2

    (l1, h1), (l2, h2) = interval(e1, R1, 1e-12 * scale * tau), interval(e2, R2, 1e-12 * scale)
    assert w + l1 + l2 <= 1e-12 * scale and w + h1 + h2 >= -1e-12 * scale


@pytest.mark.parametrize("factor", [1.0, 100.0])
def test_twisting_implicit_chattering_free_and_gain_independent(factor):
    """σ̈ = 0.5 sin t + u, h = 1e-2: implicit TV(u) = TV(d), |σ| ≈ h² max|d| for gains 1x and 100x;
    the explicit law chatters (TV 168 /s, and 1.6e4 /s with the 100x gains)."""
    h = 1e-2
    p = TwistingParams(r1=2.0 * factor, r2=1.0 * factor)
    res = run_loop(Twisting("ctrl", p, sample_period=h, discretization="implicit"), 2, T=20.0)
    tv_i = float(total_variation(res, "ctrl.u", window=(5.0, None), per_second=True))
    assert tv_i == pytest.approx(_tv_d(res, 5.0), rel=0.03)
    assert float(tail_sup(res, 2, 5.0)[0]) <= 1.02 * h * h * AMP
    res_e = run_loop(Twisting("ctrl", p, sample_period=h), 2, T=20.0)
    tv_e = float(total_variation(res_e, "ctrl.u", window=(5.0, None), per_second=True))
    assert tv_e > 100.0 * tv_i * factor ** 0.5


@pytest.mark.parametrize("g", [1.0, 5.0])
def test_super_twisting_implicit_with_input_gain(g):
    """σ̇ = 0.5 sin t + g u: with the nominal gain g in the implicit law, TV(u) = TV(d)/g (chattering-free)."""
    h = 1e-2
    params = dataclasses.replace(SuperTwistingControllerParams.standard(2 * AMP), g=g)
    ctrl = SuperTwistingController("ctrl", params, sample_period=h, discretization="implicit")
    blocks = [IntegratorChain("plant", 1), Sine("d", SineParams(amplitude=AMP, frequency=1 / (2 * math.pi))),
              Sum("rhs", signs="++"), Gain("g", GainParams(k=g)), ctrl]
    loop = Diagram(blocks, connect={"ctrl.sigma": "plant.y", "g.u": "ctrl.u", "rhs.u0": "d.y", "rhs.u1": "g.y",
                                    "plant.u": "rhs.y"})
    res = simulate(loop, {"plant": [1.0]}, grid=Grid(dt=h / 4, T=20.0))
    tv_u = float(total_variation(res, "ctrl.u", window=(5.0, None), per_second=True))
    assert tv_u == pytest.approx(_tv_d(res, 5.0) / g, rel=0.03)
    assert float(tail_sup(res, 1, 5.0)[0]) <= 0.5 * h * AMP * 2.02
