"""Tests that catch plausible mistakes the rest of the suite let through (issue 13).

Each test states an invariance, a defining equation or the agreement of two independent
implementations (STYLE P11), chosen so that a specific small mistake breaks it; the
mistake each test catches is named in its docstring. Covered:

* the implicit super-twisting step with an input gain ``g != 1`` against its defining
  equations (MODELS.md §2.5, §2.3), also on the set-valued branch ``σ⁺ = 0``;
* every sliding law under ``direction = -1``: negated law output, identical integrator state
  (MODELS.md §1: ``u = u_ff - direction·(…)``);
* the super-twisting observer against its twin, the super-twisting differentiator
  (``differentiate(order=1)``), and the step-by-step observer's two stages against the
  super-twisting observer; automatic flags with ``eps1 != eps2`` (MODELS.md §2.6);
* two ``Noise`` blocks with one seed (independent streams) and a ``Noise`` block of width 3
  (uncorrelated components at every small lag), checked statistically.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slidingmode import Diagram, Grid, differentiate, simulate
from slidingmode.algorithms import sbs_observe, sta_implicit_step, sto_observe
from slidingmode.blocks import (
    Constant,
    ConstantParams,
    FirstOrderSMC,
    FirstOrderSMCParams,
    Mux,
    NestedTwoSliding,
    NestedTwoSlidingParams,
    Noise,
    NoiseParams,
    QuasiContinuous,
    QuasiContinuousParams,
    Sine,
    SineParams,
    StepByStepObserver,
    StepByStepObserverParams,
    SuperTwistingController,
    SuperTwistingControllerParams,
    SuperTwistingDifferentiator,
    SuperTwistingDifferentiatorParams,
    SuperTwistingObserver,
    SuperTwistingObserverParams,
    Twisting,
    TwistingParams,
)


def _spow(x: float, a: float) -> float:
    """⌈x⌋^a = |x|^a sign x."""
    return math.copysign(abs(x) ** a, x) if x != 0.0 else 0.0


# ----------------------------------------------------------------------------- implicit super-twisting step
@settings(max_examples=300, deadline=None)
@given(sigma=st.floats(-10.0, 10.0), v=st.floats(-10.0, 10.0), k1=st.floats(0.05, 20.0),
       k2=st.floats(0.05, 50.0), h=st.floats(1e-4, 0.1), g=st.floats(0.1, 10.0))
def test_sta_implicit_step_solves_its_defining_equations(sigma, v, k1, k2, h, g):
    """One implicit step with input gain g solves (MODELS.md §2.5)
    ``v⁺ = v - h k2 s``, ``σ⁺ = σ + h g(-k1 ⌈σ⁺⌋^(1/2) + v⁺)``, ``s ∈ Sign(σ⁺)``, with ``w = (σ⁺ - σ)/(h g)``.

    Catches: ``g`` dropped from the sign gain (``g*k2 -> k2``) or from the root gain.
    """
    w, v1 = sta_implicit_step(sigma, v, k1, k2, h, g)
    s_plus = sigma + h * g * w
    scale = abs(sigma) + h * g * (abs(v) + abs(w) + h * k2) + 1e-300
    # σ⁺ = σ + h g w defines w; the law is w = -k1 ⌈σ⁺⌋^(1/2) + v⁺. The round-off of σ⁺
    # (a few ulp of σ) is amplified by the square root near σ⁺ = 0.
    resid = h * g * abs(w - (-k1 * _spow(s_plus, 0.5) + v1))
    amplification = h * g * k1 / math.sqrt(max(abs(s_plus), 1e-300))
    assert resid <= 1e-12 * scale + 1e-15 * scale * amplification
    if abs(s_plus) > 1e-13 * scale:
        # single-valued branch: s = sign σ⁺
        assert v1 == pytest.approx(v - h * k2 * math.copysign(1.0, s_plus), rel=1e-12, abs=1e-12 * (1 + abs(v)))
    else:
        # set-valued branch σ⁺ = 0: s = (v - v⁺)/(h k2) must lie in [-1, 1]
        s = (v - v1) / (h * k2)
        assert -1.0 - 1e-9 <= s <= 1.0 + 1e-9


@pytest.mark.parametrize("g", [0.25, 4.0])
def test_sta_implicit_step_set_valued_case_with_input_gain(g):
    """Near the sliding set the step lands on σ⁺ = 0 and v⁺ cancels σ in one step:
    ``v⁺ = -σ/(h g)``, ``s = (v - v⁺)/(h k2) ∈ [-1, 1]``; just outside the threshold
    ``|σ + h g v| <= h² g k2`` it slides only to σ⁺ != 0 with ``s = sign σ⁺``.

    Catches: ``g*k2 -> k2`` (the threshold becomes ``h² k2``: for g = 4 the point inside is
    pushed off the set, for g = 0.25 the point outside lands on it).
    """
    h, k1, k2, v = 1e-2, 0.5, 2.0, 0.3
    thr = h * h * g * k2
    b_in, b_out = 0.6 * thr, 1.6 * thr  # b = σ + h g v
    for b, on_set in ((b_in, True), (-b_in, True), (b_out, False), (-b_out, False)):
        sigma = b - h * g * v
        w, v1 = sta_implicit_step(sigma, v, k1, k2, h, g)
        s_plus = sigma + h * g * w
        if on_set:
            assert abs(s_plus) <= 1e-15
            assert v1 == pytest.approx(-sigma / (h * g), rel=1e-12)
            assert abs((v - v1) / (h * k2)) <= 1.0
        else:
            assert math.copysign(1.0, s_plus) == math.copysign(1.0, b) and abs(s_plus) > 1e-12
            assert v1 == pytest.approx(v - h * k2 * math.copysign(1.0, b), rel=1e-12)
            assert w == pytest.approx(-k1 * _spow(s_plus, 0.5) + v1, rel=1e-10)


# ----------------------------------------------------------------------------- direction = -1 for every law
U_FF = 0.7
TS = 1e-2


def _laws(d: float, tag: str) -> list:
    """One block of every sliding law and discretization, control direction ``d``."""
    ste = SuperTwistingControllerParams(k1=1.3, k2=2.0, direction=d, u_ff=U_FF)
    sti = SuperTwistingControllerParams(k1=1.3, k2=2.0, direction=d, u_ff=U_FF, g=3.0)
    tw = TwistingParams(r1=2.0, r2=1.0, direction=d, u_ff=U_FF, g=2.0)
    fo = FirstOrderSMCParams(k=2.0, phi=0.3, g=2.0, direction=d, u_ff=U_FF)
    return [
        SuperTwistingController(f"ste{tag}", ste, sample_period=TS, discretization="euler"),
        SuperTwistingController(f"sti{tag}", sti, sample_period=TS, discretization="implicit"),
        Twisting(f"twe{tag}", tw, sample_period=TS, discretization="euler"),
        Twisting(f"twi{tag}", tw, sample_period=TS, discretization="implicit"),
        NestedTwoSliding(f"nest{tag}", NestedTwoSlidingParams(alpha=2.0, beta=1.5, direction=d, u_ff=U_FF),
                         sample_period=TS),
        FirstOrderSMC(f"fos{tag}", fo, sample_period=TS, discretization="sign"),
        FirstOrderSMC(f"fob{tag}", fo, sample_period=TS, discretization="boundary_layer"),
        FirstOrderSMC(f"foi{tag}", fo, sample_period=TS, discretization="implicit"),
        QuasiContinuous(f"qc{tag}", 3, QuasiContinuousParams(alpha=2.0, direction=d, u_ff=U_FF), sample_period=TS),
    ]


@pytest.fixture(scope="module")
def direction_run():
    """Every law twice (direction +1 as ``<law>_p``, -1 as ``<law>_m``) fed the same open-loop σ, σ̇, σ̈.

    Run by the reference backend: it calls the same kernels (STYLE P10) without compiling an
    18-block loop (17 s); the compiled loop equals it block by block (tests/test_conformance.py).
    """
    blocks = [Sine("s0", SineParams(amplitude=1.0, frequency=0.7, phase=0.3)),
              Sine("s1", SineParams(amplitude=2.0, frequency=0.4, phase=1.0)),
              Sine("s2", SineParams(amplitude=3.0, frequency=0.9)),
              Mux("m2", widths=(1, 1)), Mux("m3", widths=(1, 1, 1))]
    connect = {"m2.u0": "s0.y", "m2.u1": "s1.y", "m3.u0": "s0.y", "m3.u1": "s1.y", "m3.u2": "s2.y"}
    names = []
    for tag, d in (("_p", 1.0), ("_m", -1.0)):
        for b in _laws(d, tag):
            blocks.append(b)
            connect[f"{b.name}.sigma"] = {1: "s0.y", 2: "m2.y", 3: "m3.y"}[b.inputs["sigma"]]
            if tag == "_p":
                names.append(b.name[:-2])
    return names, simulate(Diagram(blocks, connect=connect), grid=Grid(dt=TS, T=10.0), backend="numpy")


def test_direction_negates_every_law_and_keeps_its_state(direction_run):
    """``direction = -1`` flips the law, not the feed-forward: ``u₋ - u_ff = -(u₊ - u_ff)``; the
    integrator state (super-twisting ``v``) is in the law's frame and identical for both
    (MODELS.md §1, §2.5). Two instances of one block class run side by side in one diagram.

    Catches: ``direction`` applied inside the super-twisting integrator (explicit or implicit),
    ``u_ff`` multiplied by ``direction``, parameter slots of two instances of one class mixed up.
    """
    names, res = direction_run
    for law in names:
        up, um = res[f"{law}_p.u"] - U_FF, res[f"{law}_m.u"] - U_FF
        assert np.max(np.abs(up)) > 0.1, law  # the law acts: the check can fail
        np.testing.assert_allclose(um, -up, rtol=0, atol=1e-12, err_msg=law)
    for law in ("ste", "sti"):
        vp, vm = res[f"{law}_p.x.v"], res[f"{law}_m.x.v"]
        assert np.ptp(vp) > 0.1
        np.testing.assert_array_equal(vm, vp, err_msg=law)


def test_implicit_super_twisting_block_runs_the_scalar_step(direction_run):
    """The engine block with g = 3 advances exactly as :func:`sta_implicit_step` (its twin):
    ``u_k = u_ff + w(σ_k, v_k)``, ``v_(k+1)`` from the same call (recorded state = post-update).

    Catches: the block handing the step a wrong ``g`` (e.g. ``u_ff``) or the gains swapped.
    """
    _, res = direction_run
    s, u, v = res["s0.y"], res["sti_p.u"], res["sti_p.x.v"]
    v_pre = np.concatenate([[0.0], v[:-1]])
    ref = np.array([sta_implicit_step(s[k], v_pre[k], 1.3, 2.0, TS, 3.0) for k in range(s.size)])
    np.testing.assert_allclose(u - U_FF, ref[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(v, ref[:, 1], rtol=1e-12, atol=1e-12)


# ----------------------------------------------------------------------------- observers against their twins
def _signal(dt: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    t = dt * np.arange(n)
    return t, np.sin(t) + 0.3 * np.sin(3.1 * t + 0.4)


@pytest.mark.parametrize("method", ["euler", "implicit"])
def test_sto_equals_super_twisting_differentiator(method):
    """The STO with F̂ = 0 and gains (alpha, lam) is the STD with L = 4, lam = (lam/2, alpha/4)
    (same equations, MODELS.md §2.3, §2.6); both schemes, same label times.

    Catches: the STO's two gains swapped (implicit or explicit), a wrong sign of the error.
    """
    dt, alpha, lam = 1e-2, 3.0, 1.2
    _, y = _signal(dt, 2000)
    x0 = (0.2, -0.5)
    tl, xh = sto_observe(y, dt, alpha=alpha, lam=lam, discretization=method, x0=x0)
    d = differentiate(y, dt, order=1, L=4.0, lam=[lam / 2.0, alpha / 4.0], method=method, z0=x0)
    np.testing.assert_array_equal(tl, d.time)
    np.testing.assert_allclose(xh, d.z, rtol=0, atol=1e-9)
    # the gains matter: swapping them gives a visibly different estimate
    _, swapped = sto_observe(y, dt, alpha=lam, lam=alpha, discretization=method, x0=x0)
    assert np.max(np.abs(swapped[:, 1] - xh[:, 1])) > 1e-2


def test_sto_blocks_equal_offline_and_the_std_block():
    """In one engine run, for both schemes: the observer block with a nominal input F̂ equals
    :func:`sto_observe` fed the same samples, and without F̂ it equals its twin, the
    :class:`~slidingmode.blocks.SuperTwistingDifferentiator` block with ``k_sqrt = lam``,
    ``k_sign = alpha`` (same equations, MODELS.md §2.3, §2.6).

    Catches: block parameters handed to the kernel in the wrong order (either block), F̂ ignored
    by the block, the STO's gains swapped.
    """
    tau = 1e-2
    params = SuperTwistingObserverParams(alpha=3.0, lam=1.2)
    std_params = SuperTwistingDifferentiatorParams(k_sqrt=1.2, k_sign=3.0)
    methods = ("euler", "implicit")
    blocks = [Sine("x", SineParams(amplitude=1.0, frequency=0.3, phase=0.4)),
              Sine("f", SineParams(amplitude=0.5, frequency=0.5))]
    connect = {}
    for m in methods:
        blocks += [SuperTwistingObserver(f"sto_{m}", params, sample_period=tau, discretization=m, nominal=True),
                   SuperTwistingObserver(f"sto0_{m}", params, sample_period=tau, discretization=m),
                   SuperTwistingDifferentiator(f"std_{m}", std_params, sample_period=tau, discretization=m)]
        connect |= {f"sto_{m}.y": "x.y", f"sto_{m}.F_hat": "f.y", f"sto0_{m}.y": "x.y", f"std_{m}.f": "x.y"}
    res = simulate(Diagram(blocks, connect=connect), {f"std_{m}": [0.0, 0.0] for m in methods},
                   grid=Grid(dt=tau, T=10.0))
    for m in methods:
        _, xh = sto_observe(res["x.y"], tau, alpha=3.0, lam=1.2, F_hat=res["f.y"], discretization=m)
        np.testing.assert_allclose(res[f"sto_{m}.x_hat"], xh, rtol=0, atol=1e-12, err_msg=m)
        _, xh0 = sto_observe(res["x.y"], tau, alpha=3.0, lam=1.2, discretization=m)
        assert np.max(np.abs(xh0[:, 1] - xh[:, 1])) > 1e-2  # F̂ matters
        np.testing.assert_allclose(res[f"sto0_{m}.x_hat"], xh0, rtol=0, atol=1e-12, err_msg=m)
        np.testing.assert_allclose(res[f"std_{m}.z"], res[f"sto0_{m}.x_hat"], rtol=0, atol=1e-12, err_msg=m)


def test_step_by_step_stages_are_super_twisting_observers():
    """Eq. (18.38): the first stage (x̂1, x̃2) is an STO on x1 with (alpha1, lam1); with E = (1, 1)
    the second (x̂2, Θ̃) is an STO on the samples of x̃2 with (alpha2, lam2). Outputs are
    pre-update (labelled t_k), the STO's post-update (t_(k+1)), hence the one-sample shift.

    Catches: a gain of either stage swapped or misplaced, the second stage fed x̂1 or the
    post-update x̃2.
    """
    dt = 1e-3
    _, y = _signal(dt, 5000)
    g = dict(alpha1=2.2, lam1=2.1, alpha2=3.0, lam2=1.7)
    x0 = (0.1, 0.4, -0.3, 0.2)
    _, v_t, a = sbs_observe(y, dt, **g, E=(1, 1), x0=x0)
    _, v_h, a_h = sbs_observe(y, dt, **g, E=(1, 1), x0=x0, velocity="hat")
    np.testing.assert_array_equal(a_h, a)
    _, st1 = sto_observe(y, dt, alpha=g["alpha1"], lam=g["lam1"], x0=x0[:2])
    np.testing.assert_allclose(v_t[1:], st1[:-1, 1], rtol=0, atol=1e-12)
    _, st2 = sto_observe(v_t, dt, alpha=g["alpha2"], lam=g["lam2"], x0=x0[2:])
    np.testing.assert_allclose(v_h[1:], st2[:-1, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a[1:], st2[:-1, 1], rtol=0, atol=1e-12)


# (e1, e2, eps1, eps2, E1, E2): in the two mixed rows the flags computed with the other
# threshold would be the opposite ones, so a test on them tells eps1 and eps2 apart.
_FLAG_CASES = [
    (0.5, 0.05, 1.0, 0.01, 1.0, 0.0),
    (0.5, 0.05, 0.01, 0.6, 0.0, 1.0),
    (0.05, 0.5, 0.1, 1.0, 1.0, 1.0),
    (0.5, 0.5, 0.1, 0.1, 0.0, 0.0),
]


@pytest.mark.parametrize(("e1", "e2", "eps1", "eps2", "E1", "E2"), _FLAG_CASES)
def test_step_by_step_automatic_flags_use_their_own_threshold(e1, e2, eps1, eps2, E1, E2):
    """Automatic flags ``E_i = 1`` iff ``|e_i| <= eps_i`` with eps1 != eps2, against eq. (18.38)
    evaluated by hand for one step: ``a_0 = Θ̃`` if E2 else ``E1 (Θ̃ + lam2 ⌈e2⌋^(1/2))`` and
    ``x̂2_1 = x̂2_0 + τ E1 (Θ̃ + lam2 ⌈e2⌋^(1/2))``; the same as the fixed flags (E1, E2).

    Catches: the E1 flag compared with eps2 (or E2 with eps1).
    """
    tau, lam2 = 1e-2, 3.0
    x1h, x2h, th = 0.1, -0.2, 0.4
    x0 = (x1h, x2h + e2, x2h, th)
    y = np.array([x1h + e1, x1h + e1])
    g = dict(alpha1=2.0, lam1=2.0, alpha2=3.0, lam2=lam2)
    d3 = th + lam2 * math.sqrt(e2)
    _, v, a = sbs_observe(y, tau, **g, E="auto", eps=(eps1, eps2), x0=x0, velocity="hat")
    assert a[0] == pytest.approx(th if E2 else E1 * d3, rel=1e-14, abs=1e-15)
    assert v[0] == x2h
    assert v[1] == pytest.approx(x2h + tau * E1 * d3, rel=1e-14)
    _, vf, af = sbs_observe(y, tau, **g, E=(E1, E2), x0=x0, velocity="hat")
    assert (v[1], a[0]) == (vf[1], af[0])


def test_step_by_step_block_with_distinct_thresholds_equals_offline():
    """The automatic-switching block with eps1 != eps2 in the engine, with either velocity
    output, equals :func:`sbs_observe` on the same samples (both flags switch during the run).

    Catches: the block handing eps1/eps2 (or its switching/velocity flags) to the kernel wrongly;
    the kernel's own use of the thresholds is checked by the test above (both paths share it).
    """
    tau = 1e-3
    p = StepByStepObserverParams(alpha1=2.2, lam1=2.1, alpha2=3.0, lam2=3.0, eps1=2e-3, eps2=3e-2)
    velocities = ("tilde", "hat")
    blocks = [Sine("src", SineParams(frequency=1 / (2 * np.pi)))]
    blocks += [StepByStepObserver(f"obs_{v}", p, sample_period=tau, switching="auto", velocity=v) for v in velocities]
    res = simulate(Diagram(blocks, connect={f"obs_{v}.y": "src.y" for v in velocities}), grid=Grid(dt=tau, T=10.0))
    g = dict(alpha1=2.2, lam1=2.1, alpha2=3.0, lam2=3.0)
    for vel in velocities:
        _, v, a = sbs_observe(res["src.y"], tau, **g, E="auto", eps=(2e-3, 3e-2), velocity=vel)
        np.testing.assert_allclose(res[f"obs_{vel}.v"], v, rtol=0, atol=1e-12, err_msg=vel)
        np.testing.assert_allclose(res[f"obs_{vel}.a"], a, rtol=0, atol=1e-12, err_msg=vel)
    assert np.max(np.abs(res["obs_hat.v"] - res["obs_tilde.v"])) > 1e-2  # the velocity outputs differ
    _, _, a_sw = sbs_observe(res["src.y"], tau, **g, E="auto", eps=(3e-2, 2e-3))
    assert np.max(np.abs(a_sw - a)) > 1e-2  # the thresholds matter on this run


# ----------------------------------------------------------------------------- noise: instances and width
N_NOISE = 4000
CORR_BOUND = 5.0 / math.sqrt(N_NOISE)  # 5 sigma of the sample correlation of independent streams
SEEDS = (3, 12345)
DISTRIBUTIONS = ("uniform", "gaussian")


def _noise_diagram(spec) -> Diagram:
    """Zero inputs into noise blocks ``[(name, width, distribution)]``."""
    blocks, connect = [], {}
    for name, width, distribution in spec:
        blocks.append(Constant(f"{name}_in", ConstantParams(value=np.zeros(width))))
        blocks.append(Noise(name, NoiseParams(amplitude=0.5), sample_period=1e-3, distribution=distribution,
                            width=width))
        connect[f"{name}.u"] = f"{name}_in.y"
    return Diagram(blocks, connect=connect)


@pytest.fixture(scope="module")
def noise_run():
    """Per distribution: two width-1 blocks ``a_<d>``, ``b_<d>`` and one width-3 ``w_<d>``, one run per seed."""
    spec = [(f"{k}_{d}", w, d) for d in DISTRIBUTIONS for k, w in (("a", 1), ("b", 1), ("w", 3))]
    res = simulate(_noise_diagram(spec), grid=Grid(dt=1e-3, T=(N_NOISE - 1) * 1e-3), seed=list(SEEDS))
    return {name: res[f"{name}.y"].reshape(len(SEEDS), N_NOISE, -1) for name, _, _ in spec}


def _check_marginal(x: np.ndarray, distribution: str) -> None:
    std = 0.5 / math.sqrt(3.0) if distribution == "uniform" else 0.5
    assert abs(np.mean(x)) < 5 * std / math.sqrt(x.size)
    assert abs(np.std(x) / std - 1.0) < 0.05
    if distribution == "uniform":
        assert np.max(np.abs(x)) <= 0.5


def _corr(x: np.ndarray, y: np.ndarray, lag: int) -> float:
    """Sample correlation of ``x[k + lag]`` with ``y[k]``."""
    x, y = (x[lag:], y[:y.size - lag]) if lag >= 0 else (x[:lag], y[-lag:])
    return float(np.corrcoef(x, y)[0, 1])


@pytest.mark.parametrize("distribution", DISTRIBUTIONS)
def test_two_noise_blocks_with_one_seed_are_independent(noise_run, distribution):
    """Two Noise blocks in one run (one seed, different names) draw independent streams: sample
    correlation within 5σ of 0 at lags -2..2, for two seeds; a block's stream does not depend on
    the other blocks of the diagram (same stream alone, in the reference backend).

    Catches: the key ignoring the block name (identical streams), or built from the block's
    position in the diagram.
    """
    a, b = noise_run[f"a_{distribution}"][..., 0], noise_run[f"b_{distribution}"][..., 0]
    for i, seed in enumerate(SEEDS):
        for x in (a[i], b[i]):
            _check_marginal(x, distribution)
        for lag in range(-2, 3):
            assert abs(_corr(a[i], b[i], lag)) < CORR_BOUND, (seed, lag)
    alone = _noise_diagram([(f"b_{distribution}", 1, distribution)])
    ref = simulate(alone, grid=Grid(dt=1e-3, T=0.2), seed=SEEDS[0], backend="numpy")[f"b_{distribution}.y"]
    np.testing.assert_array_equal(ref, b[0, :ref.size])


@pytest.mark.parametrize("distribution", DISTRIBUTIONS)
def test_noise_components_are_independent_streams(noise_run, distribution):
    """A width-3 Noise block: each component has the right law, and no component repeats another
    (or itself) shifted: every cross-/auto-correlation at lags 0..3 (except a component with
    itself at lag 0) is within 5σ of 0, for two seeds.

    Catches: the per-component counter stride dropped (component 0 at step k+1 repeats
    component 1 at step k), or all components sharing one draw.
    """
    z = noise_run[f"w_{distribution}"]
    for s in range(len(SEEDS)):
        for j in range(3):
            _check_marginal(z[s, :, j], distribution)
        for lag in range(4):
            for i in range(3):
                for j in range(3):
                    if lag == 0 and i == j:
                        continue
                    assert abs(_corr(z[s, :, i], z[s, :, j], lag)) < CORR_BOUND, (SEEDS[s], lag, i, j)
