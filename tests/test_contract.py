"""The block contract written down (issue 6 §4): law variants apart from discretizations, delay length a parameter."""

from __future__ import annotations

import numpy as np
import pytest

import slidingmode.engine._simulate as simulate_module
from slidingmode import Diagram, Event, Grid, SimResult, simulate
from slidingmode.algorithms import smc_boundary_layer_update, smc_implicit_update, smc_sign_update
from slidingmode.blocks import (
    Delay,
    DelayParams,
    DiscreteBlock,
    FirstOrderSMC,
    FirstOrderSMCParams,
    Gain,
    GainParams,
    Levant,
    LevantParams,
    Mux,
    Noise,
    NoiseParams,
    Sine,
    SineParams,
    StaticBlock,
    Sum,
    SuperTwistingController,
)
from slidingmode.blocks._base import BlockKind
from slidingmode.engine import make_plan

# --------------------------------------------------------------------------- law vs discretization


@pytest.mark.parametrize("make, law, discretization, kernel", [
    (lambda: FirstOrderSMC("c", sample_period=1e-3), "sign", "euler", smc_sign_update),
    (lambda: FirstOrderSMC("c", sample_period=1e-3, discretization="implicit"), "sign", "implicit",
     smc_implicit_update),
    (lambda: FirstOrderSMC("c", sample_period=1e-3, law="boundary_layer"), "boundary_layer", "euler",
     smc_boundary_layer_update),
    # the spelling from before law had its own argument selects the same kernels
    (lambda: FirstOrderSMC("c", sample_period=1e-3, discretization="sign"), "sign", "euler", smc_sign_update),
    (lambda: FirstOrderSMC("c", sample_period=1e-3, discretization="boundary_layer"), "boundary_layer", "euler",
     smc_boundary_layer_update),
], ids=["default", "implicit", "law=boundary_layer", "old-sign", "old-boundary_layer"])
def test_first_order_smc_selects_its_kernel_by_law_and_discretization(make, law, discretization, kernel):
    b = make()
    assert (b.law, b.discretization) == (law, discretization)
    assert b.update is kernel
    assert b.label() == f"FirstOrderSMC({law}, {discretization})"


def test_noise_and_delay_have_no_discretization():
    n = Noise("n", sample_period=1e-3, distribution="gaussian")
    d = Delay("d", delay=2e-3, sample_period=1e-3)
    assert (n.law, n.discretization) == ("gaussian", None) and n.label() == "Noise(gaussian)"
    assert (d.law, d.discretization) == (None, None)
    lev = Levant("z", 1, sample_period=1e-3, discretization="implicit")
    assert (lev.law, lev.discretization) == (None, "implicit")


def _meta_diagram(distribution: str = "gaussian") -> Diagram:
    return Diagram([Sine("s", SineParams(amplitude=0.1, frequency=1.0)),
                    Noise("n", NoiseParams(amplitude=0.01), sample_period=1e-3, distribution=distribution),
                    Levant("diff", 2, LevantParams(L=2.0), sample_period=1e-3, discretization="taylor"),
                    SuperTwistingController("st", sample_period=1e-3, discretization="implicit"),
                    FirstOrderSMC("fo", FirstOrderSMCParams(k=1.0), sample_period=2e-3, law="boundary_layer"),
                    Delay("d", delay=3e-3, sample_period=1e-3)],
                   connect={"n.u": "s.y", "diff.f": "n.y", "st.sigma": "s.y", "fo.sigma": "s.y", "d.u": "s.y"})


def test_results_record_discretizations_and_laws_apart():
    res = simulate(_meta_diagram(), grid=Grid(dt=1e-3, T=0.01), seed=1)
    assert res.meta["discretizations"] == {"diff": "taylor", "st": "implicit", "fo": "euler"}
    assert res.meta["laws"] == {"n": "gaussian", "fo": "boundary_layer"}
    assert res.meta["label_offsets"] == {"diff": 1e-3}  # Taylor predicts t_(k+1); the others label t_k
    assert res.meta["blocks"]["fo"] == "FirstOrderSMC(boundary_layer, euler)"
    assert res.meta["sample_periods"] == {"n": 1e-3, "diff": 1e-3, "st": 1e-3, "fo": 2e-3, "d": 1e-3}


def test_concat_refuses_results_of_another_law():
    grid = Grid(dt=1e-3, T=0.01)
    a = simulate(_meta_diagram("gaussian"), grid=grid, seed=1)
    b = simulate(_meta_diagram("uniform"), grid=grid, seed=1)
    assert list(a.signals) == list(b.signals)
    assert SimResult.concat([a, a]).batch_shape == (2,)
    with pytest.raises(ValueError, match=r"meta\['laws'\]"):
        SimResult.concat([a, b])


def test_variant_errors_list_what_is_valid():
    with pytest.raises(ValueError, match=r"FirstOrderSMC 'c': \(law='boundary_layer', discretization='implicit'\) "
                                         r"is not a variant of the block; valid \(law, discretization\) pairs: "
                                         r"\(law='sign', discretization='euler'\), \(law='boundary_layer', "
                                         r"discretization='euler'\), \(law='sign', discretization='implicit'\)"):
        FirstOrderSMC("c", sample_period=1e-3, law="boundary_layer", discretization="implicit")
    with pytest.raises(ValueError, match=r"law='twisting'.*valid \(law, discretization\) pairs"):
        FirstOrderSMC("c", sample_period=1e-3, law="twisting")
    with pytest.raises(ValueError, match=r"Levant 'z': discretization='rk4'; expected one of "
                                         r"\['euler', 'implicit', 'taylor'\]"):
        Levant("z", 1, sample_period=1e-3, discretization="rk4")
    with pytest.raises(ValueError, match=r"Noise 'n': distribution='cauchy'; expected one of \['uniform', "
                                         r"'gaussian'\]"):
        Noise("n", sample_period=1e-3, distribution="cauchy")


# a user block with law variants and discretizations of its own

def _scaled_euler(x, u, p, tau, y):
    y[0] = 2.0 * u[0]


def _scaled_exact(x, u, p, tau, y):
    y[0] = 3.0 * u[0]


def _offset_euler(x, u, p, tau, y):
    y[0] = u[0] + 1.0


class Shaper(DiscreteBlock):
    kernels = {("scale", "euler"): _scaled_euler, ("scale", "exact"): _scaled_exact, ("offset", "euler"): _offset_euler}

    def __init__(self, name, *, sample_period, law=None, discretization=None):
        self.inputs, self.outputs = {"u": 1}, {"y": 1}
        super().__init__(name, sample_period=sample_period, law=law, discretization=discretization)


class OneKernel(DiscreteBlock):
    kernels = {None: _offset_euler}

    def __init__(self, name, *, sample_period, law=None, discretization=None):
        self.inputs, self.outputs = {"u": 1}, {"y": 1}
        super().__init__(name, sample_period=sample_period, law=law, discretization=discretization)


def test_user_block_variants_run_the_selected_kernel():
    blocks = [Sine("s", SineParams(amplitude=1.0, frequency=2.0, phase=0.4)),
              Shaper("a", sample_period=1e-3), Shaper("b", sample_period=1e-3, discretization="exact"),
              Shaper("c", sample_period=1e-3, law="offset"), OneKernel("d", sample_period=1e-3)]
    res = simulate(Diagram(blocks, connect={f"{n}.u": "s.y" for n in "abcd"}), grid=Grid(dt=1e-3, T=0.05),
                   backend="numpy")
    u = res["s.y"]
    np.testing.assert_array_equal(res["a.y"], 2.0 * u)
    np.testing.assert_array_equal(res["b.y"], 3.0 * u)
    np.testing.assert_array_equal(res["c.y"], u + 1.0)
    assert res.meta["laws"] == {"a": "scale", "b": "scale", "c": "offset"}
    assert res.meta["discretizations"] == {"a": "euler", "b": "exact", "c": "euler"}
    with pytest.raises(ValueError, match=r"OneKernel 'd': discretization='euler'; the block has no discretization"):
        OneKernel("d", sample_period=1e-3, discretization="euler")
    with pytest.raises(ValueError, match=r"OneKernel 'd': law='sign'; the block has no law variants"):
        OneKernel("d", sample_period=1e-3, law="sign")
    with pytest.raises(ValueError, match=r"\(law='offset', discretization='exact'\) is not a variant"):
        Shaper("c", sample_period=1e-3, law="offset", discretization="exact")


def test_malformed_kernel_tables_are_refused():
    class Bad(OneKernel):
        kernels = {("a", "b", "c"): _offset_euler}

    class Empty(OneKernel):
        kernels = {}

    with pytest.raises(TypeError, match=r"Bad.kernels key \('a', 'b', 'c'\): expected a discretization name"):
        Bad("x", sample_period=1e-3)
    with pytest.raises(TypeError, match="Empty 'x': the class declares no update kernels"):
        Empty("x", sample_period=1e-3)


# --------------------------------------------------------------------------- delay length as a parameter

TS = 1e-3


def _delay_loop(width: int = 2, sample_period: float = TS, events=(), **delay_kwargs) -> Diagram:
    """A sine and -2 x the sine, delayed together by ``d`` (width 2)."""
    src = Sine("s", SineParams(amplitude=1.0, frequency=3.7, phase=0.3))
    return Diagram([src, Gain("g", GainParams(k=-2.0)), Mux("m", widths=(1, 1)),
                    Delay("d", sample_period=sample_period, width=width, **delay_kwargs)],
                   connect={"g.u": "s.y", "m.u0": "s.y", "m.u1": "g.y", "d.u": "m.y"}, events=list(events))


def _shifted(u: np.ndarray, n: int, initial: float) -> np.ndarray:
    """``u`` delayed by exactly n steps along axis 0, ``initial`` before it arrives."""
    out = np.full_like(u, initial)
    out[n:] = u[:len(u) - n]
    return out


def test_delay_sweep_is_one_batch_with_one_loop_and_exact_shifts(monkeypatch):
    calls = []
    for name in ("compiled_runner", "c_runner"):  # whichever backend runs it
        real = getattr(simulate_module, name)
        monkeypatch.setattr(simulate_module, name, lambda *a, real=real, **k: calls.append(1) or real(*a, **k))
    loop = _delay_loop(max_delay=0.02, params=DelayParams(delay=0.02, initial=0.25))
    grid = Grid(dt=TS, T=0.2)
    ks = [1, 2, 5, 13, 20]
    batch = simulate(loop, params=loop.params.with_values({"d.delay": [k * TS for k in ks]}), grid=grid)
    u = np.stack([batch["s.y"][0], batch["g.y"][0]], axis=-1)
    for i, k in enumerate(ks):
        np.testing.assert_array_equal(batch["d.y"][i], _shifted(u, k, 0.25), err_msg=f"k={k}")
        single = simulate(loop, params=loop.params.with_values({"d.delay": k * TS}), grid=grid)
        np.testing.assert_array_equal(single["d.y"], batch["d.y"][i])
    assert len(calls) == 1  # the batch and every single run share one compiled loop
    assert [p["d.delay"] for p in batch.params] == pytest.approx([k * TS for k in ks])
    ref = simulate(loop, params=loop.params.with_values({"d.delay": [k * TS for k in ks]}),
                   grid=Grid(dt=TS, T=0.03), backend="numpy")
    np.testing.assert_array_equal(ref["d.y"], batch["d.y"][:, :31])


def test_delay_structure_does_not_depend_on_the_delay():
    a = Delay("d", delay=2e-3, max_delay=0.05, sample_period=TS)
    b = Delay("d", delay=0.05, sample_period=TS)
    assert a.states == b.states and a.layout == b.layout == (("samples", ()),)
    assert a.samples() == 2 and b.samples() == 50 and a.max_samples == b.max_samples == 50
    pa, pb = make_plan(_delay_loop(delay=2e-3, max_delay=0.05), "rk4"), make_plan(_delay_loop(delay=0.05), "rk4")
    assert pa.structure_key() == pb.structure_key()


def test_zero_delay_passes_the_sample_through_and_keeps_exact_shifts():
    loop = _delay_loop(max_delay=0.01, allow_zero=True)
    assert loop.blocks["d"].feedthrough and len(loop.blocks["d"].states) == 11 * 2 + 1
    grid = Grid(dt=TS, T=0.1)
    res = simulate(loop, params=loop.params.with_values({"d.delay": [0.0, TS, 4 * TS, 0.01]}), grid=grid)
    u = np.stack([res["s.y"][0], res["g.y"][0]], axis=-1)
    for i, k in enumerate([0, 1, 4, 10]):
        np.testing.assert_array_equal(res["d.y"][i], _shifted(u, k, 0.0), err_msg=f"k={k}")
    # the same shifts as the default (no-feedthrough) delay for k >= 1
    plain = _delay_loop(max_delay=0.01)
    ref = simulate(plain, params=plain.params.with_values({"d.delay": [TS, 4 * TS, 0.01]}), grid=grid)
    np.testing.assert_array_equal(ref["d.y"], res["d.y"][1:])


def test_zero_delay_has_feedthrough_so_it_closes_algebraic_loops():
    def loop(**kw):
        return Diagram([Sum("s", signs="++"), Gain("g", GainParams(k=0.5)), Delay("d", sample_period=TS, **kw),
                        Sine("one")], connect={"s.u0": "one.y", "s.u1": "d.y", "g.u": "s.y", "d.u": "g.y"})

    loop(delay=TS, max_delay=0.01)  # breaks the loop
    with pytest.raises(ValueError, match="algebraic loop"):
        loop(delay=TS, max_delay=0.01, allow_zero=True)


def test_delay_sampled_slower_than_the_step_shifts_whole_samples_and_holds():
    m, k = 4, 3  # sample period 4 dt, delay 3 samples
    loop = _delay_loop(width=2, sample_period=m * TS, delay=k * m * TS, max_delay=5 * m * TS)
    res = simulate(loop, grid=Grid(dt=TS, T=0.2), backend="numpy")
    u = np.stack([res["s.y"], res["g.y"]], axis=-1)
    step = np.arange(len(u))
    sample = step // m - k  # index of the sample instant the output comes from
    expect = np.where((sample >= 0)[:, None], u[np.maximum(sample, 0) * m], 0.0)
    np.testing.assert_array_equal(res["d.y"], expect)


def test_event_switches_the_delay_exactly():
    loop = _delay_loop(delay=8 * TS, max_delay=0.01, events=[Event("shorten", at=0.05, set={"d.delay": 2 * TS})])
    for backend in ("c", "numba", "numpy"):
        res = simulate(loop, grid=Grid(dt=TS, T=0.1), backend=backend)
        u = np.stack([res["s.y"], res["g.y"]], axis=-1)
        np.testing.assert_array_equal(res["d.y"][:50], _shifted(u, 8, 0.0)[:50])
        np.testing.assert_array_equal(res["d.y"][50:], u[48:-2])


def test_delay_values_are_checked_against_the_buffer_for_every_run():
    loop = _delay_loop(delay=5 * TS, max_delay=0.01)
    grid = Grid(dt=TS, T=0.02)
    with pytest.raises(ValueError, match=r"Delay 'd': delay=0.02 s \(20 samples\) exceeds max_delay=0.01 s "
                                         r"\(10 samples\), the buffer's length"):
        simulate(loop, params=loop.params.with_values({"d.delay": [TS, 0.02, 2 * TS]}), grid=grid)
    with pytest.raises(ValueError, match=r"Delay 'd': delay=0.0015 s is not a whole number of sample periods"):
        simulate(loop, params=loop.params.with_values({"d.delay": [TS, 1.5 * TS]}), grid=grid)
    with pytest.raises(ValueError, match=r"delay=0.0 s is 0 samples; this Delay has no feedthrough.*allow_zero=True"):
        simulate(loop, params=loop.params.with_values({"d.delay": [0.0, TS]}), grid=grid)
    with pytest.raises(ValueError, match=r"DelayParams.delay=-0.001"):
        loop.params.with_values({"d.delay": -TS})
    with pytest.raises(ValueError, match=r"exceeds max_delay"):
        Delay("d", delay=0.02, max_delay=0.01, sample_period=TS)
    with pytest.raises(TypeError, match=r"either as delay= or in params"):
        Delay("d", DelayParams(delay=TS), delay=TS, sample_period=TS)
    with pytest.raises(TypeError, match=r"give delay="):
        Delay("d", sample_period=TS)
    with pytest.raises(ValueError, match=r"max_delay=0.0025 s is not a whole number"):
        Delay("d", delay=TS, max_delay=2.5 * TS, sample_period=TS)


def test_max_delay_is_the_default_delay():
    d = Delay("d", sample_period=TS, max_delay=0.5)
    assert d.samples() == d.max_samples == 500 and d.params.delay == 0.5


# --------------------------------------------------------------------------- kinds resolved by the plan


def test_plan_slots_carry_the_kind_enum():
    plan = make_plan(_delay_loop(delay=TS), "rk4")
    assert {s.name: s.kind for s in plan.slots} == {"s": BlockKind.STATIC, "g": BlockKind.STATIC,
                                                    "m": BlockKind.STATIC, "d": BlockKind.DISCRETE}
    assert all(type(s.kind) is BlockKind for s in plan.slots)


def test_a_block_of_unknown_kind_is_refused_by_name():
    class Odd(StaticBlock):
        kind = "continous"  # misspelt
        output = staticmethod(lambda t, u, p, y: None)

        def __init__(self, name):
            self.inputs, self.outputs = {}, {"y": 1}
            super().__init__(name)

    with pytest.raises(ValueError, match=r"block 'o' \(Odd\): kind='continous'; expected one of "
                                         r"\['continuous', 'discrete', 'static'\]"):
        make_plan(Diagram([Odd("o"), Gain("g")], connect={"g.u": "o.y"}), "rk4")
