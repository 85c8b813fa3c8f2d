"""C, K_m, K_M over a box (eq. 18.8) against closed forms; recommended gains make sampled closed loops converge."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

sp = pytest.importorskip("sympy")

from slidingmode import Diagram, Grid  # noqa: E402
from slidingmode.blocks import Constant, ConstantParams, ContinuousBlock, Sum, output_feedback  # noqa: E402
from slidingmode.design import DesignWarning, bounds, from_plant, recommend, sliding_dynamics, verify  # noqa: E402
from slidingmode.params import param, paramclass  # noqa: E402
from slidingmode.plants import SMIB3, SMIB3Params, smib3_equilibrium  # noqa: E402

x1, x2, x3 = sp.symbols("x1 x2 x3", real=True)
a, b, c = sp.symbols("a b c", real=True)


def _pendulum():
    """x1'' = -a sin x1 - b x2 + c (1 + cos(x1)/2) u: h = -a sin x1 - b x2, m = c (1 + cos(x1)/2)."""
    f = sp.Matrix([x2, -a * sp.sin(x1) - b * x2])
    g = sp.Matrix([0, c * (1 + sp.cos(x1) / 2)])
    return sliding_dynamics(f, g, x1, [x1, x2], values={"a": 2.0, "b": 0.5, "c": 1.0})


def test_bounds_match_closed_forms_with_interior_and_corner_extrema():
    dyn = _pendulum()
    # x1 in [-1, 2]: sup|h| = a + b at x1 = π/2 (interior), x2 = 1 ... or -(a sin(-1) - b) = 2.18 < 2.5
    bd = bounds(dyn, {"x1": (-1.0, 2.0), "x2": (-1.0, 1.0)}, samples=256)
    assert bd.r == 2 and bd.direction == 1.0 and not bd.sign_change
    assert bd.C == pytest.approx(2.5, abs=1e-9)
    assert bd.where["C"]["x1"] == pytest.approx(math.pi / 2, abs=1e-4) and abs(bd.where["C"]["x2"]) == 1.0
    assert bd.h_range == pytest.approx((-2.5, 2.0 * math.sin(1.0) + 0.5), abs=1e-9)
    # m = c (1 + cos x1 / 2): inf at x1 = 2 (corner), sup at x1 = 0 (interior)
    assert bd.K_m == pytest.approx(1.0 + 0.5 * math.cos(2.0), abs=1e-12)
    assert bd.where["K_m"]["x1"] == pytest.approx(2.0)
    assert bd.K_M == pytest.approx(1.5, abs=1e-9)
    assert bd.where["K_M"]["x1"] == pytest.approx(0.0, abs=1e-4)


def test_local_optimization_reaches_what_sampling_misses():
    dyn = _pendulum()
    box = {"x1": (-1.0, 2.0), "x2": (-1.0, 1.0)}
    coarse = bounds(dyn, box, samples=8, seed=4, optimize=False)
    fine = bounds(dyn, box, samples=8, seed=4)
    assert coarse.C < 2.5 - 1e-3 and coarse.K_M < 1.5 - 1e-4
    assert fine.C == pytest.approx(2.5, abs=1e-9) and fine.K_M == pytest.approx(1.5, abs=1e-9)
    # the reported values are attained at the reported points
    fn = dyn.lambdify()
    for key, value in (("C", fine.C), ("K_m", fine.K_m), ("K_M", fine.K_M)):
        pt = fine.where[key]
        _, h, m = fn.evaluate(np.array([pt["x1"], pt["x2"]]))
        assert (abs(h) if key == "C" else m) == pytest.approx(value, rel=1e-12)


def test_parameter_ranges_widen_the_bounds():
    dyn = _pendulum()
    bd = bounds(dyn, {"x1": (-1.0, 2.0), "x2": (-1.0, 1.0)}, params={"a": (1.0, 3.0), "c": (0.5, 2.0), "b": 0.0})
    assert bd.C == pytest.approx(3.0, abs=1e-9)  # a = 3, b fixed at 0
    assert bd.K_m == pytest.approx(0.5 * (1 + 0.5 * math.cos(2.0)), abs=1e-12)
    assert bd.K_M == pytest.approx(2.0 * 1.5, abs=1e-9)
    assert bd.where["K_M"]["c"] == 2.0 and bd.fixed == {"b": 0.0}
    with pytest.raises(KeyError, match="not a parameter"):
        bounds(dyn, {"x1": (0, 1), "x2": (0, 1)}, params={"d": 1.0})
    with pytest.raises(ValueError, match=r"depend on the states \['x2'\]"):
        bounds(dyn, {"x1": (0, 1)})
    with pytest.raises(ValueError, match="lo <= hi"):
        bounds(dyn, {"x1": (1, 0), "x2": (0, 1)})


def test_negative_m_gives_direction_minus_one():
    f, g = sp.Matrix([x2, x3, 0]), sp.Matrix([0, 0, -(2 + sp.sin(x1))])
    bd = bounds(sliding_dynamics(f, g, x1, [x1, x2, x3]), {"x1": (0.0, math.pi)})
    assert bd.r == 3 and bd.direction == -1.0 and bd.C == 0.0
    assert bd.K_m == pytest.approx(2.0) and bd.K_M == pytest.approx(3.0, abs=1e-9)
    assert bd.where["K_M"]["x1"] == pytest.approx(math.pi / 2, abs=1e-4)
    rec = recommend(bd, alpha=1.0)
    assert rec.direction == -1.0 and rec.L == pytest.approx(3.0, abs=1e-9)
    with pytest.raises(ValueError, match="pass alpha"):
        recommend(bd)


def test_sign_change_of_m_warns_and_blocks_the_recommendation():
    f, g = sp.Matrix([x2, 0]), sp.Matrix([0, x1])
    dyn = sliding_dynamics(f, g, x2, [x1, x2])
    with pytest.warns(DesignWarning, match="changes sign"):
        bd = bounds(dyn, {"x1": (-1.0, 1.0), "x2": (-1.0, 1.0)})
    assert bd.sign_change and bd.K_m == 0.0 and bd.K_M == pytest.approx(1.0)
    assert bd.m_range == pytest.approx((-1.0, 1.0))
    with pytest.raises(ValueError, match="changes sign or vanishes"):
        recommend(bd)
    # away from x1 = 0 the same system is fine
    assert bounds(dyn, {"x1": (0.5, 1.0), "x2": (-1.0, 1.0)}).K_m == pytest.approx(0.5)


def test_recommend_satisfies_the_inequalities_it_quotes():
    dyn = _pendulum()
    bd = bounds(dyn, {"x1": (-1.0, 2.0), "x2": (-1.0, 1.0)})
    rec = recommend(bd)
    assert rec.r == 2 and rec.beta == (1.0,) and rec.lam == (1.5, 1.1)
    assert rec.alpha == pytest.approx(4.0 * bd.C / bd.K_m)  # QC_ALPHA_FACTOR[2]
    assert rec.alpha * rec.K_m > rec.C
    assert rec.L == pytest.approx(rec.C + rec.alpha * rec.K_M)
    assert f"{rec.L:g}" in rec.conditions["L"] and "18.20" in rec.conditions["L"]
    assert "x1: 1.571" in rec.conditions["C"]
    safe = recommend(bd, margin=0.1)
    assert safe.C == pytest.approx(1.1 * bd.C) and safe.K_m == pytest.approx(bd.K_m / 1.1)
    assert safe.L > rec.L
    with pytest.raises(ValueError, match="violates alpha"):
        recommend(bd, alpha=0.5 * bd.C / bd.K_m)
    # issue 19: r = 5 gains from r = 2 bounds were returned; a wrong r is refused, the right one accepted
    with pytest.raises(ValueError, match=r"r=5 differs from the relative degree of the bounds, r = 2"):
        recommend(bd, r=5)
    assert (recommend(bd, r=2).alpha, recommend(bd, r=2).L) == (rec.alpha, rec.L)


def test_design_inputs_that_mean_nothing_are_refused():
    """Issue 19: verify(gains="fast please") was ignored, a Bounds as gains applied only its direction, and unknown
    names in sliding_dynamics(values=...) were dropped."""
    dyn = _pendulum()
    bd = bounds(dyn, {"x1": (-1.0, 2.0), "x2": (-1.0, 1.0)})
    for bad, what in [("fast please", "str"), (bd, "pass recommend\\(bounds\\)"), ({"exc": 3.0}, "float")]:
        with pytest.raises((TypeError, KeyError), match=what):
            verify("smib3-cl", BOX, gains=bad, n=2)
    x1, x2 = sp.symbols("x1 x2")
    with pytest.raises(KeyError, match="values names 'nosuch', which is no parameter"):
        sliding_dynamics(sp.Matrix([x2, 0]), sp.Matrix([0, 1]), x1, [x1, x2], values={"nosuch": 1.0})


# -- SMIB3: the chapter's design model (MODELS.md §3.2) -----------------------------------------------------------

X_EQ, EFD = smib3_equilibrium(SMIB3Params(), delta=0.744)
BOX = {"delta": (0.744 - 0.3, 0.744 + 0.3), "omega": (376.5, 377.5), "Eq": (X_EQ[2] - 0.1, X_EQ[2] + 0.1)}


@pytest.fixture(scope="module")
def smib_bounds():
    dyn = from_plant(SMIB3("plant"), sigma="delta - 0.744", u_ff=EFD)
    return dyn, bounds(dyn, BOX)


def test_smib3_bounds_against_the_closed_form_of_m(smib_bounds):
    _, bd = smib_bounds
    p = SMIB3Params()
    # R = 0: m = -(ω_s/(2 H T'_do)) V sin δ/(X'_d + X), monotone in δ on the box
    k = p.omega_s / (2 * p.H * p.T_do) * p.V_th / (p.X_dp + p.X_th)
    assert bd.direction == -1.0
    assert bd.K_m == pytest.approx(k * math.sin(BOX["delta"][0]), rel=1e-12)
    assert bd.K_M == pytest.approx(k * math.sin(BOX["delta"][1]), rel=1e-12)
    assert bd.where["K_m"]["delta"] == BOX["delta"][0] and bd.where["K_M"]["delta"] == BOX["delta"][1]
    assert 3.0 < bd.K_m < bd.K_M < 7.0 and bd.C > 0  # m ≈ -5 at δ* (MODELS.md §3.2)


def test_smib3_chapter_gains_meet_the_conditions_on_the_box(smib_bounds):
    _, bd = smib_bounds
    rec = recommend(bd, alpha=20.0)  # the chapter's α
    assert rec.alpha * rec.K_m > rec.C
    assert rec.L < 200.0  # the chapter's L = 200 bounds |σ'''| on this box (18.20)


def test_smib3_recommended_gains_stabilise_the_sampled_loop_across_the_box(smib_bounds):
    _, bd = smib_bounds
    rec = recommend(bd, alpha=20.0)
    ver = verify("smib3-cl", BOX, gains=rec, n=12, tol=1e-4)
    assert ver.fraction == 1.0 and ver.worst_sigma < 1e-4  # the τ³ law: ≈ 2e-5 rad at Ts = 1 ms
    assert ver.gains["exc.diff.L"] == rec.L and ver.gains["exc.ctrl.direction"] == -1.0
    d0 = ver.x0["plant.x.delta"]
    assert d0.shape == (12,) and np.all((d0 >= BOX["delta"][0]) & (d0 <= BOX["delta"][1]))
    # the check can fail: the wrong control direction does not converge
    wrong = verify("smib3-cl", BOX, gains=dataclasses.replace(rec, direction=1.0), n=4, tol=1e-2)
    assert wrong.fraction == 0.0


# -- a user's plant in a diagram ----------------------------------------------------------------------------------

@paramclass
class ShakyParams:
    d: float = param(0.5, unit="-", doc="amplitude of the state-dependent drift", ge=0)
    b: float = param(1.0, unit="-", doc="input gain scale", gt=0)


def shaky_deriv(t, x, u, p, dx):
    dx[0] = x[1]
    dx[1] = p.d * math.sin(3.0 * x[0]) * math.cos(x[1]) + p.b * (1.0 + 0.5 * math.sin(x[0])) * u[0]


def shaky_output(t, x, u, p, y):
    y[0] = x[0]


class Shaky(ContinuousBlock):
    """x'' = d sin(3x) cos(x') + b (1 + sin(x)/2) u: r = 2, C = d, K_m = b/2, K_M = 3b/2 on a wide box."""

    Params = ShakyParams
    deriv = staticmethod(shaky_deriv)
    output = staticmethod(shaky_output)

    def __init__(self, name, params=None):
        self.inputs, self.outputs, self.states = {"u": 1}, {"y": 1}, ("x", "v")
        super().__init__(name, params)


def test_user_plant_design_and_verify_in_a_diagram():
    plant = Shaky("plant")
    dyn = from_plant(plant, sigma="x - 0.2")
    box = {"x": (-3.0, 3.0), "v": (-3.0, 3.0)}
    bd = bounds(dyn, box)
    assert bd.C == pytest.approx(0.5, abs=1e-9) and bd.K_m == pytest.approx(0.5, abs=1e-9)
    assert bd.K_M == pytest.approx(1.5, abs=1e-9)
    rec = recommend(bd)
    assert rec.alpha == pytest.approx(4.0) and rec.L == pytest.approx(0.5 + 4.0 * 1.5)
    of = output_feedback("ctl", 2, alpha=1.0, L=1.0, sample_period=1e-3)
    loop = Diagram([plant, Constant("ref", ConstantParams(value=[0.2])), Sum("s", signs="+-"), of],
                   connect={"s.u0": "plant.y", "s.u1": "ref.y", "ctl.sigma": "s.y", "plant.u": "ctl.u"})
    box_x0 = {"x": (-1.0, 1.0), "plant.x.v": (-1.0, 1.0)}
    ver = verify(loop, box_x0, gains=rec, n=16, grid=Grid(dt=1e-4, T=8.0), tol=1e-3)
    assert ver.fraction == 1.0, ver
    assert ver.sigma == ("s.y",) and ver.controllers == ("ctl",) and ver.worst_sigma < 1e-3
    with pytest.raises(ValueError, match="grid= is required"):
        verify(loop, box_x0, gains=rec)
    with pytest.raises(KeyError, match="no block"):
        verify(loop, {"w": (0, 1)}, gains=rec, grid=Grid(dt=1e-4, T=1.0))


# -- machine i of the multi-machine model, local measurement σ_i = δ_i - δ_i* (MODELS.md §3.4) ----------------

def test_multimachine_local_design_counts_the_other_fields_in_C():
    from slidingmode.plants import MultiMachine

    plant = MultiMachine("mm")
    P = plant.params
    x = plant.initial_state(P)
    n, i = plant.n, 1
    kp = plant.kernel_params()
    y, dx = np.zeros(6 * n), np.zeros(3 * n)
    plant.output(0.0, x, np.zeros(n), kp, y)
    efd = x[2 * n:] + (P.X_d - P.X_dp) * y[3 * n:4 * n]  # E_fd* = E'_q + (X_d - X'_d) I_d
    plant.deriv(0.0, x, efd, kp, dx)
    assert np.max(np.abs(dx)) < 1e-12  # the default parameters hold EP1 exactly
    dyn = from_plant(plant, sigma=f"delta{i + 1} - {float(x[i])!r}", input=f"Efd_{i}", u_ff=float(efd[i]))
    at_eq = {s.name: (float(v), float(v)) for s, v in zip(dyn.x, x)}  # the box shrunk to x*
    # σ_i''' = m_ii (E_fd,i - E_fd,i*) + Σ_j m_ij (E_fd,j - E_fd,j*) at x*, with the cross coefficients
    # m_ij = -(ω_s/2H_i) E'_qi (G_ij cos(δ_j - δ_i) - B_ij sin(δ_j - δ_i))/T'_do,j (∂I_qi/∂E'_qj, by hand)
    d_i = P.omega_s / (2 * P.H[i])
    others = [j for j in range(n) if j != i]
    m_ij = {j: -d_i * x[2 * n + i] * (P.G[i, j] * math.cos(x[j] - x[i]) - P.B[i, j] * math.sin(x[j] - x[i]))
            / P.T_do[j] for j in others}
    fixed = bounds(dyn, at_eq, params={f"Efd_{j}": float(efd[j]) for j in others})
    assert fixed.C == pytest.approx(0.0, abs=1e-9) and fixed.direction == -1.0
    assert fixed.K_m == pytest.approx(fixed.K_M) and fixed.K_m == pytest.approx(9.78, abs=0.005)
    swing = bounds(dyn, at_eq, params={f"Efd_{j}": (efd[j] - 1.0, efd[j] + 1.0) for j in others})
    assert swing.C == pytest.approx(sum(abs(v) for v in m_ij.values()), rel=1e-9)
    assert swing.K_m == pytest.approx(fixed.K_m, rel=1e-12)  # m_ii does not depend on the other fields
