"""Levant's RED and the super-twisting differentiator: accuracy laws, schemes, blocks, offline API.

Reference numbers are MODELS.md §2.2-2.3. Chattering traces are never compared
bit for bit; the tests assert theory-scaled error ratios, fitted slopes, total
variation ratios and exact identities (batch == single, block == offline).
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from slidingmode._differentiate import Derivatives, differentiate
from slidingmode.algorithms._levant import (
    default_lam,
    explicit_kernel,
    nonrecursive_coefficients,
    recursive_coefficients,
    red_implicit,
    red_nonrecursive_euler,
    red_nonrecursive_taylor,
    red_recursive_euler,
    red_recursive_taylor,
    std_implicit_solve,
)
from slidingmode.blocks._differentiators import (
    Levant,
    LevantParams,
    SuperTwistingDifferentiator,
    SuperTwistingDifferentiatorParams,
)

# f = sum_m a_m sin(w_m t), f^(i) = sum_m a_m w_m^i sin(w_m t + i pi/2)
SIN = ((1.0, 1.0),)
TWO_SINES = ((1.0, 1.0), (0.5, 2.1))


def signal(comps, t, i=0):
    return sum(a * w**i * np.sin(w * t + i * np.pi / 2) for a, w in comps)


def sup_derivative(comps, i):
    return sum(abs(a) * w**i for a, w in comps)


def grid(tau, T):
    return np.arange(int(round(T / tau)) + 1) * tau


def tail_errors(d, comps, t_from):
    """max_k |z_i - f^(i)(label time)| over label times >= t_from, per i (and over the batch)."""
    m = d.time >= t_from
    return np.array([np.abs(d.z[..., m, i] - signal(comps, d.time[m], i)).max()
                     for i in range(d.order + 1)])


def tv(x):
    return np.abs(np.diff(x)).sum()


def rel_dev(a, b):
    """Largest per-component deviation max_k |a_i - b_i| / max_k |b_i| of two (N, n+1) traces."""
    return (np.abs(a - b).max(axis=0) / np.abs(b).max(axis=0)).max()


# ---------------------------------------------------------------------------------------------
# forms and discretizations
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["euler", "taylor", "implicit"])
@pytest.mark.parametrize("n", [1, 2])
def test_recursive_equals_nonrecursive_to_roundoff(n, method):
    tau = 1e-3
    t = grid(tau, 20.0)
    L = 2 * sup_derivative(TWO_SINES, n + 1)
    a = differentiate(signal(TWO_SINES, t), tau, order=n, L=L, method=method)
    b = differentiate(signal(TWO_SINES, t), tau, order=n, L=L, method=method, form="nonrecursive")
    assert_allclose(a.z, b.z, rtol=0, atol=1e-9 * np.abs(a.z).max())


@pytest.mark.parametrize("method", ["euler", "taylor"])
def test_recursive_equals_nonrecursive_n3_before_decorrelation(method):
    # For n >= 3 the sampled chattering attractor is sensitive: two round-off-different runs stay
    # within ~1e-7 for ~10 s, then decorrelate at the size of the accuracy envelope. Compare 5 s.
    tau = 1e-3
    t = grid(tau, 5.0)
    L = 2 * sup_derivative(TWO_SINES, 4)
    a = differentiate(signal(TWO_SINES, t), tau, order=3, L=L, method=method)
    b = differentiate(signal(TWO_SINES, t), tau, order=3, L=L, method=method, form="nonrecursive")
    assert_allclose(a.z, b.z, rtol=0, atol=1e-6 * np.abs(a.z).max())


def test_euler_equals_taylor_for_n1():
    t = grid(1e-3, 10.0)
    a = differentiate(np.sin(t), 1e-3, order=1, L=1.0, method="euler")
    b = differentiate(np.sin(t), 1e-3, order=1, L=1.0, method="taylor")
    assert_array_equal(a.z, b.z)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_taylor_accuracy_law_noise_free(n):
    # MODELS.md §2.2: |z_i - f^(i)| <= mu_i L tau^(n-i+1), mu_i <= 15 for n <= 3 (n=2: 9.7, 7.3, 4.3),
    # slopes n-i+1. f = sin t, L = 1, labels t_(k+1).
    taus = 1e-2 / 2.0 ** np.arange(4)
    err = np.array([tail_errors(differentiate(np.sin(grid(tau, 20.0)), tau, order=n, L=1.0), SIN, 10.0)
                    for tau in taus])
    expo = n + 1 - np.arange(n + 1)
    mu = err / taus[:, None] ** expo
    assert mu.max() <= 16.0, mu  # measured max 14.8 (n = 3, i = 1)
    slopes = np.polyfit(np.log(taus), np.log(err), 1)[0]
    assert_allclose(slopes, expo, atol=0.25)


@pytest.mark.parametrize("n", [1, 2])
def test_noise_scaling_law(n):
    # |z_i - f^(i)| <= mu_i L^(i/(n+1)) eps^((n-i+1)/(n+1)), tau small so that noise dominates
    tau = 1e-4
    t = grid(tau, 20.0)
    epss = np.array([1e-2, 1e-3, 1e-4])
    rng = np.random.default_rng(20240611)
    err = []
    for eps in epss:
        noisy = np.sin(t) + rng.uniform(-eps, eps, size=(3, t.size))
        err.append(tail_errors(differentiate(noisy, tau, order=n, L=1.0), SIN, 10.0))
    err = np.array(err)
    expo = (n + 1 - np.arange(n + 1)) / (n + 1)
    slopes = np.polyfit(np.log(epss), np.log(err), 1)[0]
    assert_allclose(slopes, expo, atol=0.1)
    assert (err / epss[:, None] ** expo).max() <= 3.3  # MODELS: noise constants <= 3.3 for n <= 2


def test_std_noise_reference_case():
    # MODELS.md §2.2: sin t + U(±1e-3), tau = 1e-3, n = 1: max|z_1 - f'| ≈ 0.047 (<= 2 sqrt(eps L) = 0.063)
    t = grid(1e-3, 20.0)
    noisy = np.sin(t) + np.random.default_rng(0).uniform(-1e-3, 1e-3, t.size)
    e1 = tail_errors(differentiate(noisy, 1e-3, order=1, L=1.0), SIN, 10.0)[1]
    assert 0.03 < e1 < 0.063


@pytest.mark.parametrize("n", [2, 3])
def test_euler_lag_bias_on_intermediate_derivatives(n):
    # MODELS.md §2.3: Euler lags 0 < i < n; n = 2, tau = 1e-4: |z_1 - f'| = 5.004e-5 = 0.5 tau max|f''|.
    # Measured: z_i lags i half-steps, error ≈ (i/2) tau max|f^(i+1)| (MODELS states i = 1).
    taus = np.array([4e-4, 2e-4, 1e-4])
    err = np.array([tail_errors(differentiate(np.sin(grid(tau, 20.0)), tau, order=n, L=1.0,
                                              method="euler"), SIN, 10.0) for tau in taus])
    for i in range(1, n):
        assert_allclose(err[:, i] / taus, i / 2 * sup_derivative(SIN, i + 1), rtol=0.02)
        assert_allclose(np.polyfit(np.log(taus), np.log(err[:, i]), 1)[0], 1.0, atol=0.05)
    taylor = tail_errors(differentiate(np.sin(grid(1e-4, 20.0)), 1e-4, order=n, L=1.0), SIN, 10.0)
    assert taylor[1] < 1e-2 * err[-1, 1]  # MODELS: 7.3e-8 instead of 5.0e-5 for n = 2


# ---------------------------------------------------------------------------------------------
# implicit schemes
# ---------------------------------------------------------------------------------------------


def test_implicit_std_chattering_free_and_gain_independent():
    # MODELS.md §2.3 table: STD on sin t, L = 100 (100x too large), h = 1e-2
    h = 1e-2
    t = grid(h, 20.0)
    res = {}
    for method in ("taylor", "implicit"):
        for L in (1.0, 100.0):
            d = differentiate(np.sin(t), h, order=1, L=L, method=method)
            m = d.time >= 10.0
            res[method, L] = (tail_errors(d, SIN, 10.0)[1], tv(d.z[m, 1]) / tv(np.cos(d.time[m])))
    err_ex, tv_ex = res["taylor", 100.0]
    assert 1.2 < err_ex / (100.0 * h) < 2.5  # ≈ 1.7 L h = 1.73
    assert 100 < tv_ex < 300  # ≈ 171
    for L in (1.0, 100.0):
        err_im, tv_im = res["implicit", L]
        assert abs(tv_im - 1.0) < 0.03  # 1.00
        assert_allclose(err_im, h / 2, rtol=0.05)  # the half-step lag, whatever L
        assert tv_ex > 10 * tv_im
    assert_allclose(res["implicit", 100.0][0], res["implicit", 1.0][0], rtol=0.05)


@pytest.mark.parametrize("n", [2, 3])
def test_implicit_high_order_chattering_free_gain_independent_but_first_order(n):
    # Naive implicit Euler of the non-recursive form: TV ratio 1.00 and L-independent, but z_i error
    # ≈ (i/2) h |f^(i+1)| (MODELS: z_1 0.5h, z_2 1.0h), i.e. O(h): Levant's order is lost.
    errs = {}
    for h in (1e-2, 5e-3):
        t = grid(h, 20.0)
        for L in (1.0, 100.0):
            d = differentiate(np.sin(t), h, order=n, L=L, method="implicit")
            m = d.time >= 10.0
            errs[h, L] = tail_errors(d, SIN, 10.0)
            for i in range(1, n + 1):
                assert abs(tv(d.z[m, i]) / tv(signal(SIN, d.time[m], i)) - 1.0) < 0.03
            assert_allclose(errs[h, L][1:] / h, np.arange(1, n + 1) / 2, rtol=0.05)
    explicit = differentiate(np.sin(grid(1e-2, 20.0)), 1e-2, order=n, L=100.0)
    m = explicit.time >= 10.0
    assert tv(explicit.z[m, n]) / tv(signal(SIN, explicit.time[m], n)) > 10.0
    assert_allclose(errs[1e-2, 1.0][1:] / errs[5e-3, 1.0][1:], 2.0, rtol=0.05)  # first order only


def _std_residual(z0, z1, y, h, k1, k2, e, z0n, z1n):
    s = (z1 - z1n) / (h * k2)  # must lie in Sign(e)
    r0 = z0n - (z0 + h * (-k1 * math.copysign(math.sqrt(abs(e)), e) + z1n))
    sign_ok = abs(s - np.sign(e)) < 1e-9 if e != 0.0 else abs(s) <= 1 + 1e-12
    return abs(r0), abs(z0n - y - e), sign_ok


@settings(max_examples=40, deadline=None)
@given(st.floats(-10, 10), st.floats(-10, 10), st.floats(-10, 10), st.floats(1e-4, 0.1),
       st.floats(0.1, 50), st.floats(0.1, 500))
def test_std_implicit_solve_satisfies_implicit_euler(z0, z1, y, h, k1, k2):
    e, z0n, z1n = std_implicit_solve(z0, z1, y, h, k1, k2)
    r0, r1, sign_ok = _std_residual(z0, z1, y, h, k1, k2, e, z0n, z1n)
    scale = 1.0 + abs(z0) + abs(y) + h * abs(z1)
    assert r0 <= 1e-12 * scale and r1 <= 1e-12 * scale and sign_ok


@pytest.mark.parametrize("n", [2, 3, 5])
def test_implicit_kernel_satisfies_implicit_euler(n):
    rng = np.random.default_rng(n)
    lam = default_lam(n)
    for _ in range(200):
        L, h = 10.0 ** rng.uniform(-1, 3), 10.0 ** rng.uniform(-4, -1)
        p = Levant("d", n, LevantParams(L=L, lam=lam), sample_period=h, discretization="implicit").kernel_params()
        k = p.k
        assert_array_equal(k, nonrecursive_coefficients(lam, L))
        x = rng.normal(size=n + 1) * 10.0 ** rng.uniform(-6, 1)
        f = rng.normal() * 10.0 ** rng.uniform(-6, 1)
        old, xn, y = x.copy(), x.copy(), np.empty(n + 1)
        red_implicit(xn, np.array([f]), p, h, y)
        assert_array_equal(xn, y)
        e = xn[0] - f
        s = (old[n] - xn[n]) / (h * k[n])
        if e != 0.0:
            assert abs(s - np.sign(e)) < 1e-9
        else:
            assert abs(s) <= 1 + 1e-12
        for j in range(n):
            term = math.copysign(abs(e) ** ((n - j) / (n + 1)), e)
            want = old[j] + h * (-k[j] * term + xn[j + 1])
            assert abs(xn[j] - want) <= 1e-9 * (np.abs(old).max() + abs(f) + np.abs(xn).max())


# ---------------------------------------------------------------------------------------------
# homogeneity (property tests)
# ---------------------------------------------------------------------------------------------

_T_HOM = grid(1e-3, 10.0)
_F_HOM = signal(TWO_SINES, _T_HOM)


def _rtol(n):
    return 1e-9 if n <= 2 else 1e-5  # n = 3: sensitive chattering attractor (see above)


@settings(max_examples=10, deadline=None)
@given(c=st.floats(0.1, 10.0), n=st.sampled_from([1, 2, 3]),
       method=st.sampled_from(["euler", "taylor", "implicit"]),
       form=st.sampled_from(["recursive", "nonrecursive"]))
def test_amplitude_homogeneity(c, n, method, form):
    # f -> c f, L -> c L  =>  z_i -> c z_i
    L = 2 * sup_derivative(TWO_SINES, n + 1)
    a = differentiate(_F_HOM, 1e-3, order=n, L=L, method=method, form=form)
    b = differentiate(c * _F_HOM, 1e-3, order=n, L=c * L, method=method, form=form)
    assert rel_dev(b.z / c, a.z) <= _rtol(n)


@settings(max_examples=10, deadline=None)
@given(kappa=st.floats(0.25, 4.0), n=st.sampled_from([1, 2, 3]),
       method=st.sampled_from(["euler", "taylor", "implicit"]))
def test_time_scaling_homogeneity(kappa, n, method):
    # g(t) = f(t / kappa) sampled at kappa tau, L -> L / kappa^(n+1)  =>  z_i -> kappa^(-i) z_i
    L = 2 * sup_derivative(TWO_SINES, n + 1)
    a = differentiate(_F_HOM, 1e-3, order=n, L=L, method=method)
    b = differentiate(_F_HOM, kappa * 1e-3, order=n, L=L / kappa ** (n + 1), method=method)
    assert rel_dev(b.z * kappa ** np.arange(n + 1), a.z) <= _rtol(n)
    assert_allclose(b.time, kappa * a.time, rtol=1e-14)


# ---------------------------------------------------------------------------------------------
# offline API
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["euler", "taylor", "implicit"])
def test_differentiate_shapes_batch_and_labels(method):
    t = grid(1e-3, 2.0)
    rows = np.stack([np.sin(t), np.cos(2 * t), t**2])
    batch = differentiate(rows, 1e-3, order=2, L=10.0, method=method)
    assert isinstance(batch, Derivatives)
    assert batch.z.shape == (3, t.size, 3) and batch.time.shape == (t.size,)
    for b in range(3):
        one = differentiate(rows[b], 1e-3, order=2, L=10.0, method=method)
        assert one.z.shape == (t.size, 3)
        assert_array_equal(batch.z[b], one.z)
        assert_array_equal(batch.derivative(1)[b], one.z[:, 1])
    shift = 0 if method == "implicit" else 1
    assert_allclose(batch.time, (np.arange(t.size) + shift) * 1e-3, rtol=0, atol=1e-15)
    assert batch.method == method and batch.order == 2 and batch.form == "recursive"
    assert_array_equal(batch.lam, default_lam(2))


def test_differentiate_initial_state():
    t = grid(1e-3, 1.0)
    d = differentiate(3.0 + t, 1e-3, order=1, L=1.0, method="implicit")
    assert_array_equal(d.z[0], [3.0, 0.0])  # default z0 = (f_0, 0) is consistent with sample 0
    z0 = np.array([[3.0, 1.0], [0.0, 0.0]])
    d = differentiate(np.stack([3.0 + t, 3.0 + t]), 1e-3, order=1, L=1.0, z0=z0)
    # exact initial state on a ramp: only the sampled sign chattering, |z_1 - 1| <= tau k_sign
    assert np.abs(d.z[0, :, 1] - 1.0).max() <= 1.1e-3 * (1 + 1e-9)
    assert abs(d.z[1, 0, 1]) < 0.01  # row 1 starts from its own z0 = (0, 0)
    with pytest.raises(ValueError, match="z0 must have shape"):
        differentiate(t, 1e-3, order=1, L=1.0, z0=[0.0, 0.0, 0.0])


@pytest.mark.parametrize("kwargs, match", [
    ({"order": 0}, "order=0 must be an integer >= 1"),
    ({"order": -2}, "order=-2"),
    ({"L": 0.0}, r"L=0.0 \[signal/s\^3\] must be > 0"),
    ({"L": -1.0}, "L=-1.0"),
    ({"L": float("nan")}, "L=nan"),
    ({"dt": 0.0}, r"dt=0.0 \[s\] must be > 0 and finite"),
    ({"dt": float("inf")}, "dt=inf"),
    ({"method": "rk4"}, "method='rk4'; expected one of"),
    ({"form": "nested"}, "form='nested'"),
    ({"lam": [2.0, 1.5]}, r"lam must have shape \(order \+ 1,\) = \(3,\)"),
    ({"lam": [2.0, -1.5, 1.1]}, "lam=.* must be > 0"),
    ({"order": 8}, "order=8 has no default gains"),
])
def test_differentiate_validation_names_parameter(kwargs, match):
    args = {"dt": 1e-3, "order": 2, "L": 1.0} | kwargs
    dt = args.pop("dt")
    with pytest.raises(ValueError, match=match):
        differentiate(np.zeros(10), dt, **args)


def test_differentiate_validation_types_and_samples():
    with pytest.raises(TypeError, match="order must be an integer"):
        differentiate(np.zeros(10), 1e-3, order=2.0, L=1.0)
    with pytest.raises(TypeError, match="order must be an integer"):
        differentiate(np.zeros(10), 1e-3, order=True, L=1.0)
    with pytest.raises(TypeError, match="dt must be a number"):
        differentiate(np.zeros(10), "fast", order=2, L=1.0)
    with pytest.raises(ValueError, match="samples must be finite"):
        differentiate(np.array([0.0, np.nan]), 1e-3, order=2, L=1.0)
    with pytest.raises(ValueError, match="samples must have shape"):
        differentiate(np.zeros(()), 1e-3, order=2, L=1.0)
    with pytest.raises(TypeError, match="sed"):
        differentiate(np.zeros(10), 1e-3, order=2, L=1.0, sed=1)
    d = differentiate(np.zeros(10), 1e-3, order=9, L=1.0, lam=np.ones(10))  # explicit lam: any order
    assert d.z.shape == (10, 10)


@settings(max_examples=15, deadline=None)
@given(bad=st.one_of(st.floats(max_value=0.0), st.just(float("inf")), st.just(float("nan"))),
       which=st.sampled_from(["L", "dt"]))
def test_differentiate_rejects_nonpositive_or_nonfinite(bad, which):
    args = {"dt": 1e-3, "L": 1.0} | {which: bad}
    with pytest.raises(ValueError, match=f"{which}="):
        differentiate(np.zeros(5), args["dt"], order=1, L=args["L"])


# ---------------------------------------------------------------------------------------------
# blocks
# ---------------------------------------------------------------------------------------------


def _step_block(block, samples, x0):
    x, y = np.array(x0, dtype=float), np.empty(len(x0))
    p, u, out = block.kernel_params(), np.empty(1), []
    for f in samples:
        u[0] = f
        block.update(x, u, p, block.sample_period, y)
        out.append(y.copy())
        assert_array_equal(x, y)  # output = new state
    return np.array(out)


@pytest.mark.parametrize("form", ["recursive", "nonrecursive"])
@pytest.mark.parametrize("method", ["euler", "taylor", "implicit"])
def test_levant_block_equals_offline(form, method):
    block = Levant("diff", 3, LevantParams(L=50.0, lam=default_lam(3)), sample_period=1e-3,
                   discretization=method, form=form)
    assert block.inputs == {"f": 1} and block.outputs == {"z": 4}
    assert block.states == ("z0", "z1", "z2", "z3") and block.feedthrough
    samples = np.sin(3 * grid(1e-3, 0.3))
    d = differentiate(samples, 1e-3, order=3, L=50.0, method=method, form=form, z0=np.zeros(4))
    assert_array_equal(_step_block(block, samples, np.zeros(4)), d.z)


def test_levant_block_kernels_and_packing():
    rec = Levant("a", 2, sample_period=1e-3)
    non = Levant("b", 2, sample_period=1e-3, form="nonrecursive", discretization="euler")
    imp = Levant("c", 2, sample_period=1e-3, discretization="implicit")
    assert rec.discretization == "taylor" and rec.update is explicit_kernel(2, True, True)
    assert non.update is explicit_kernel(2, False, False) and imp.update is red_implicit
    assert set(rec.kernels) == set(non.kernels) == {"euler", "taylor", "implicit"}
    assert_array_equal(rec.params.lam, default_lam(2))
    P = LevantParams(L=200.0)
    assert_allclose(rec.pack(P), recursive_coefficients(default_lam(2), 200.0))
    assert_allclose(imp.pack(P), [11.70, 72.55, 220.0], atol=0.005)
    assert rec.packed_size() == 3 and "recursive" in rec.label()
    assert isinstance(Levant.example(), Levant) and Levant.example().order == 2


@pytest.mark.parametrize("n", [1, 2, 3, 5])
@pytest.mark.parametrize("recursive, taylor, generic", [
    (True, False, red_recursive_euler), (True, True, red_recursive_taylor),
    (False, False, red_nonrecursive_euler), (False, True, red_nonrecursive_taylor)])
def test_order_specialised_kernels_equal_the_generic_ones(n, recursive, taylor, generic):
    """The blocks' kernels (order fixed at compile time) give the generic kernels' bits."""
    rng = np.random.default_rng(n)
    special = explicit_kernel(n, recursive, taylor)
    P = Levant("d", n, sample_period=1e-2, form="recursive" if recursive else "nonrecursive").kernel_type
    for _ in range(20):
        x = rng.standard_normal(n + 1)
        u = rng.standard_normal(1)
        p = P(k=rng.uniform(0.5, 5.0, n + 1))
        x1, x2, y1, y2 = x.copy(), x.copy(), np.zeros(n + 1), np.zeros(n + 1)
        special(x1, u, p, 1e-2, y1)
        generic(x2, u, p, 1e-2, y2)
        assert_array_equal(x1, x2)
        assert_array_equal(y1, y2)


def test_levant_block_validation():
    with pytest.raises(ValueError, match="lam has 3 entries; order=3 needs order \\+ 1 = 4"):
        Levant("d", 3, LevantParams(), sample_period=1e-3)
    with pytest.raises(ValueError, match="order=0"):
        Levant("d", 0, sample_period=1e-3)
    with pytest.raises(ValueError, match="form='nested'"):
        Levant("d", 2, sample_period=1e-3, form="nested")
    with pytest.raises(ValueError, match="discretization='rk4'"):
        Levant("d", 2, sample_period=1e-3, discretization="rk4")
    with pytest.raises(ValueError, match="sample_period"):
        Levant("d", 2, sample_period=0.0)
    with pytest.raises(ValueError, match=r"LevantParams.L=-1.0 \[\[f\]/s\^\(n\+1\)\] must be > 0"):
        LevantParams(L=-1.0)
    with pytest.raises(ValueError, match="LevantParams.lam"):
        LevantParams(lam=[2.0, 0.0, 1.1])


@pytest.mark.parametrize("method", ["euler", "implicit"])
def test_std_block_equals_order1_levant(method):
    std = SuperTwistingDifferentiator.from_lipschitz("std", 4.0, sample_period=1e-2, discretization=method)
    assert std.outputs == {"z": 2} and std.states == ("z0", "z1")
    assert_allclose([std.params.k_sqrt, std.params.k_sign], [3.0, 4.4], rtol=1e-15)
    samples = np.sin(grid(1e-2, 5.0))
    d = differentiate(samples, 1e-2, order=1, L=4.0, method=method, z0=np.zeros(2))
    assert_allclose(_step_block(std, samples, np.zeros(2)), d.z, rtol=0, atol=1e-12)
    assert isinstance(SuperTwistingDifferentiator.example(), SuperTwistingDifferentiator)
    with pytest.raises(ValueError, match="k_sign"):
        SuperTwistingDifferentiatorParams(k_sign=0.0)
    with pytest.raises(ValueError, match="L=-1.0"):
        SuperTwistingDifferentiatorParams.from_lipschitz(-1.0)
    with pytest.raises(ValueError, match="discretization='taylor'"):
        SuperTwistingDifferentiator("s", sample_period=1e-3, discretization="taylor")


@pytest.mark.parametrize("n", [4, 5, 6, 7])
def test_taylor_accuracy_order_holds_up_to_order_7(n):
    """f = sin t, L = 1: error_i / tau^(n-i+1) is constant in tau, for every i (slope within 0.25)."""
    taus = np.array([2e-2, 1e-2, 5e-3])
    errs = []
    for tau in taus:
        t = np.arange(0.0, 60.0, tau)
        est = differentiate(np.sin(t), float(tau), order=n, L=1.0, method="taylor")
        late = est.time > 40.0
        errs.append([np.max(np.abs(est.z[late, i] - np.sin(est.time[late] + i * np.pi / 2)))
                     for i in range(n + 1)])
    slopes = np.polyfit(np.log(taus), np.log(np.array(errs)), 1)[0]
    assert_allclose(slopes, n + 1 - np.arange(n + 1), atol=0.25)


@pytest.mark.parametrize("method, offset", [("taylor", 1e-3), ("euler", 1e-3), ("implicit", 0.0)])
def test_engine_result_labels_estimates_at_their_times(method, offset):
    """In a simulation, an explicit RED's output read at t_k estimates f at t_(k+1) (MODELS.md §1)."""
    from slidingmode import Diagram, Grid, simulate
    from slidingmode.blocks import Sine, SineParams

    src = Sine("f", SineParams(amplitude=1.0, frequency=1 / (2 * np.pi)))
    diff = Levant("diff", 2, LevantParams(L=2.0), sample_period=1e-3, discretization=method)
    res = simulate(Diagram([src, diff], connect={"diff.f": "f.y"}), {"diff": [0.0, 1.0, 0.0]},
                   grid=Grid(dt=1e-3, T=20.0))
    assert res.meta["label_offsets"].get("diff", 0.0) == offset
    t = res.label_time("diff.z")
    assert_allclose(t - res.time, offset)
    late = res.time > 10.0
    err_label = np.max(np.abs(res["diff.z"][late, 0] - np.sin(t[late])))
    err_naive = np.max(np.abs(res["diff.z"][late, 0] - np.sin(res.time[late])))
    if method == "taylor":
        assert err_label < 1e-5 < 0.9e-3 < err_naive  # the naive comparison shows a one-step lag


def test_differentiate_accepts_any_leading_batch_axes():
    t = 1e-2 * np.arange(300)
    f = np.stack([np.stack([np.sin(t), np.cos(t), t * t]), np.stack([t, -t, np.sin(2 * t)])])  # (2, 3, N)
    est = differentiate(f, 1e-2, order=2, L=5.0)
    assert est.z.shape == (2, 3, 300, 3)
    assert_array_equal(est.z[1, 2], differentiate(f[1, 2], 1e-2, order=2, L=5.0).z)
