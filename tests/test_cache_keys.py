"""Every cache the engine keeps gives the answer a fresh computation gives (issue 18).

The engine caches, in one process, the plan of a diagram, the compiled loop of a structure
(:func:`slidingmode.engine._codegen.compiled_runner`, keyed by ``Plan.structure_key``, the
every-step sampling, the recording and the bounds), the packed parameters of a ``DiagramParams``
(per plan and grid), the recording and bounds layouts, and on disk the loop files (named by a
hash of the source, the namespace and the library versions). Each test runs two settings that
must differ through the same caches in one process and checks each answer against an
independent one (an exact value, or a new diagram and parameters on the NumPy reference
backend, which shares none of the compiled caches). The mistakes each test catches:

* the structure key ignoring the input wiring (two wirings of the same blocks share a loop);
* the prepared-parameter cache ignoring ``dt`` or ``T`` (one parameter set with events on two grids);
* events applied in declaration order instead of time order (two events on two fields of one block);
* bounds treated as open intervals (a value exactly on a bound);
* two recording selections or two bounds settings sharing one recording or bounds layout;
* a discrete block sampled at every step and one that is not sharing one loop;
* the loop-file key leaving out the library versions;
* a batch on threads running other code than the single run (run i of the batch == run i alone).
"""

from __future__ import annotations

import numpy as np
import pytest

from slidingmode import Diagram, Event, Grid, SimConfig, simulate
from slidingmode.blocks import Constant, ConstantParams, FunctionPlant, Gain, GainParams, Integrator, Sum
from slidingmode.engine import _cache


def _two_sources(feed: str) -> Diagram:
    """Integrator x' = u with u wired to source ``a`` (1) or ``b`` (2): same blocks, another wiring."""
    return Diagram([Constant("a", ConstantParams(value=[1.0])), Constant("b", ConstantParams(value=[2.0])),
                    Integrator("x")], connect={"x.u": f"{feed}.y"})


def _difference(first: str, second: str) -> Diagram:
    """x' = first - second of the sources a (1) and b (2): both read in either wiring, only the order differs."""
    return Diagram([Constant("a", ConstantParams(value=[1.0])), Constant("b", ConstantParams(value=[2.0])),
                    Sum("d", signs="+-"), Integrator("x")],
                   connect={"d.u0": f"{first}.y", "d.u1": f"{second}.y", "x.u": "d.y"})


def test_two_wirings_of_the_same_blocks_are_two_loops():
    grid = Grid(dt=0.1, T=1.0)
    xa = simulate(_two_sources("a"), grid=grid)["x.y"][-1]
    xb = simulate(_two_sources("b"), grid=grid)["x.y"][-1]
    assert xa == pytest.approx(1.0, abs=1e-12) and xb == pytest.approx(2.0, abs=1e-12)
    ab = simulate(_difference("a", "b"), grid=grid)["x.y"][-1]
    ba = simulate(_difference("b", "a"), grid=grid)["x.y"][-1]
    assert ab == pytest.approx(-1.0, abs=1e-12) and ba == pytest.approx(1.0, abs=1e-12)


def _switched() -> Diagram:
    """x' = a + 10 b, a and b switched 0 -> 1 by two events declared late-first: x(T) = (T - 0.3) + 10 (T - 0.6)."""
    plant = FunctionPlant("pl", f=lambda t, x, u, p: (p.a + 10.0 * p.b,), h=lambda t, x, u, p: x[0],
                          states=("x",), inputs={}, outputs={"y": 1}, params={"a": 0.0, "b": 0.0}, x0=(0.0,))
    return Diagram([plant], connect={}, events=[Event("late", at=0.6, set={"pl.b": 1.0}),
                                                Event("early", at=0.3, set={"pl.a": 1.0})])


def test_events_apply_in_time_order_and_one_params_object_serves_every_grid():
    d = _switched()
    P = d.params  # one object: its prepared arrays are cached per plan and grid
    for dt, T in [(0.1, 1.0), (0.05, 1.0), (0.1, 2.0), (0.025, 2.0)]:
        x = simulate(d, grid=Grid(dt=dt, T=T), params=P)["pl.y"][-1]
        assert x == pytest.approx((T - 0.3) + 10.0 * (T - 0.6), abs=1e-9), (dt, T)
    # a batch over the event times through the same caches: each run its own times
    Pb = P.with_values({"early.at": [0.2, 0.4], "late.at": [0.5, 0.8]})
    x = simulate(d, grid=Grid(dt=0.1, T=1.0), params=Pb)["pl.y"][:, -1]
    np.testing.assert_allclose(x, [0.8 + 10 * 0.5, 0.6 + 10 * 0.2], atol=1e-9)


def _hold(value: float) -> Diagram:
    """x' = 0 * x from x0 = value: x stays exactly ``value``."""
    return Diagram([Integrator("x"), Gain("k", GainParams(k=0.0))], connect={"k.u": "x.y", "x.u": "k.y"})


def test_bounds_are_closed_and_each_setting_is_its_own():
    d, grid = _hold(1.0), Grid(dt=0.1, T=1.0)
    on_bound = simulate(d, {"x": [1.0]}, grid=grid, config=SimConfig(bounds={"x.y": (-1.0, 1.0)}))
    assert on_bound.status == "ok", on_bound.messages  # |x| <= 1 holds with x = 1 exactly
    low = simulate(d, {"x": [-1.0]}, grid=grid, config=SimConfig(bounds={"x.y": (-1.0, 1.0)}))
    assert low.status == "ok", low.messages
    tighter = simulate(d, {"x": [1.0]}, grid=grid, config=SimConfig(bounds={"x.y": (-1.0, 0.5)}))
    assert tighter.status == "out_of_bounds" and "left [-1, 0.5] at t = 0 s" in tighter.messages
    other = simulate(d, {"x": [1.0]}, grid=grid, config=SimConfig(bounds={"x.x.x0": (2.0, 3.0)}))
    assert other.status == "out_of_bounds" and other.messages.startswith("out_of_bounds: x.x.x0 = 1")
    again = simulate(d, {"x": [1.0]}, grid=grid, config=SimConfig(bounds={"x.y": (-1.0, 1.0)}))
    assert again.status == "ok"


def test_each_recording_selection_records_its_own_signals():
    d = _two_sources("b")
    grid = Grid(dt=0.1, T=1.0)
    full = simulate(d, grid=grid)
    only_x = simulate(d, grid=grid, config=SimConfig(record=["x.y"]))
    only_b = simulate(d, grid=grid, config=SimConfig(record=["b.y", "x.x.x0"]))
    assert set(only_x.signals) == {"x.y"} and set(only_b.signals) == {"b.y", "x.x.x0"}
    np.testing.assert_array_equal(only_x["x.y"], full["x.y"])
    np.testing.assert_array_equal(only_b["b.y"], np.full(11, 2.0))
    np.testing.assert_array_equal(only_b["x.x.x0"], full["x.x.x0"])


def test_sampling_at_every_step_or_not_each_equals_the_reference():
    from slidingmode.blocks import SuperTwistingController, SuperTwistingControllerParams
    from slidingmode.plants import IntegratorChain

    def loop(Ts):
        return Diagram([IntegratorChain("p", 2), Gain("s", GainParams(k=1.0)),
                        SuperTwistingController("c", SuperTwistingControllerParams(k1=3.0, k2=2.0), sample_period=Ts)],
                       connect={"s.u": "p.y[0]", "c.sigma": "s.y", "p.u": "c.u"})

    d = loop(2e-3)  # one diagram: sampled at every step on the 2 ms grid, every second step on the 1 ms grid
    for dt in (2e-3, 1e-3, 2e-3):
        grid = Grid(dt=dt, T=0.2)
        got = simulate(d, {"p": [0.5, 0.0]}, grid=grid)
        ref = simulate(loop(2e-3), {"p": [0.5, 0.0]}, grid=grid, backend="numpy")
        np.testing.assert_array_equal(got["c.u"], ref["c.u"])
        np.testing.assert_array_equal(got["p.x.s0"], ref["p.x.s0"])


def test_a_batch_on_threads_gives_each_run_the_bits_of_the_run_alone():
    d = _switched()
    grid = Grid(dt=0.05, T=1.0)
    times = np.linspace(0.0, 0.5, 11)
    batch = simulate(d, grid=grid, params=d.params.with_values({"early.at": times}),
                     config=SimConfig(threads=2))
    for i in (0, 3, 10):
        one = simulate(d, grid=grid, params=d.params.with_values({"early.at": float(times[i])}))
        np.testing.assert_array_equal(batch["pl.y"][i], one["pl.y"])


def test_the_loop_file_name_holds_every_library_version(monkeypatch):
    src, ns = "def f():\n    return 1\n", {"np": np}
    base = _cache._key(src, ns)
    assert _cache._key(src, ns) == base
    real = _cache.versions()
    for j, (name, value) in enumerate(real):
        changed = real[:j] + ((name, value + ".1"),) + real[j + 1:]
        monkeypatch.setattr(_cache, "versions", lambda changed=changed: changed)
        assert _cache._key(src, ns) != base, name
    monkeypatch.setattr(_cache, "versions", lambda: real)
    assert _cache._key(src + " ", ns) != base and _cache._key(src, {"np": np, "x": 1.0}) != base
