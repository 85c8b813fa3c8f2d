"""Issue 7: the mistakes a new user makes first get errors that name the block, the kernel and the fix."""

from __future__ import annotations

import numpy as np
import pytest

from slidingmode import Diagram, Grid, simulate
from slidingmode.blocks import ContinuousBlock, DiscreteBlock, Gain, GainParams, StaticBlock
from slidingmode.blocks._contract import KernelError


def _osc_class(deriv, output=None, *, static=True):
    """A two-state plant class with the given ``deriv`` (and ``output``) kernels."""

    def out(t, x, u, p, y):
        y[0] = x[0]

    ns = {"states": ("x1", "x2"),
          "output": staticmethod(output or out),
          "deriv": staticmethod(deriv) if static else deriv}

    def __init__(self, name):
        self.inputs, self.outputs = {"u": 1}, {"y": 1}
        ContinuousBlock.__init__(self, name)

    ns["__init__"] = __init__
    return type("Osc", (ContinuousBlock,), ns)


def _loop(plant):
    return Diagram([plant, Gain("k", GainParams(k=-1.0))], connect={"k.u": "plant.y", "plant.u": "k.y"})


def good_deriv(t, x, u, p, dx):
    dx[0] = x[1]
    dx[1] = -x[0] + u[0]


def test_a_correct_plant_still_runs():
    res = simulate(_loop(_osc_class(good_deriv)("plant")), {"plant": [1.0, 0.0]}, grid=Grid(dt=0.01, T=1.0))
    # x'' = -2 x: x(t) = cos(sqrt(2) t)
    np.testing.assert_allclose(res["plant.x.x1"][-1], np.cos(np.sqrt(2.0)), atol=1e-8)


def returning_deriv(t, x, u, p, dx):
    return np.array([x[1], -x[0] + u[0]])


def test_a_returning_deriv_is_refused_when_the_block_is_built():
    with pytest.raises(KernelError, match=r"(?s)Osc 'plant': kernel deriv returns a value \(line \d+: "
                                          r"`return np.array.*`\).*def deriv\(t, x, u, p, dx\):"):
        _osc_class(returning_deriv)("plant")


def test_return_none_and_nested_returns_are_allowed():
    def deriv(t, x, u, p, dx):
        def helper(v):
            return 2.0 * v
        dx[0] = x[1]
        dx[1] = -x[0]
        if x[0] > 10.0:
            return
        return None

    _osc_class(deriv)("plant")  # builds


def test_wrong_arity_names_the_kernel_and_the_contract():
    def deriv(t, x, p, dx):
        dx[0] = x[1]

    with pytest.raises(KernelError, match=r"kernel deriv takes 4 arguments; the contract calls it as "
                                          r"deriv\(t, x, u, p, dx\) \(5 arguments\)"):
        _osc_class(deriv)("plant")


def test_missing_staticmethod_is_named():
    with pytest.raises(KernelError, match=r"(?s)kernel deriv is a method.*@staticmethod"):
        _osc_class(good_deriv, static=False)("plant")


def test_discrete_and_static_kernels_are_checked_too():
    def update(x, u, p, tau, y):
        return x[0] + tau * u[0]

    class Acc(DiscreteBlock):
        kernels = {None: update}
        states = ("s",)

        def __init__(self, name):
            self.inputs, self.outputs = {"u": 1}, {"y": 1}
            super().__init__(name, sample_period=0.01)

    with pytest.raises(KernelError, match=r"(?s)Acc 'acc': kernel update returns a value.*"
                                          r"def update\(x, u, p, tau, y\)"):
        Acc("acc")

    def three(u, p, y):
        y[0] = u[0]

    class Pass(StaticBlock):
        output = staticmethod(three)

        def __init__(self, name):
            self.inputs, self.outputs = {"u": 1}, {"y": 1}
            super().__init__(name)

    with pytest.raises(KernelError, match=r"(?s)kernel output takes 3 arguments.*output\(t, u, p, y\)"):
        Pass("pass")


def undefined_deriv(t, x, u, p, dx):
    dx[0] = x[1]
    dx[1] = -x[0] + undefined_gain * u[0]  # noqa: F821 - the mistake under test


def typing_deriv(t, x, u, p, dx):
    dx[0] = x[1]
    dx[1] = x  # an array into a float slot


@pytest.mark.parametrize("deriv, what", [(undefined_deriv, r"undefined_gain"), (typing_deriv, r"setitem")])
def test_a_kernel_that_does_not_compile_is_named_with_its_line(deriv, what):
    plant = _osc_class(deriv)("plant")
    with pytest.raises(KernelError) as info:
        simulate(_loop(plant), {"plant": [1.0, 0.0]}, grid=Grid(dt=0.01, T=0.1))
    msg = str(info.value)
    line = deriv.__code__.co_firstlineno + 2
    assert msg.startswith(f"Osc 'plant': kernel deriv does not compile (line {line} of {__file__}")
    assert "<source missing>" not in msg and "fused loop" not in msg
    assert what in msg and "def deriv(t, x, u, p, dx):" in msg and "check_block" in msg


# -- big batches and long runs -------------------------------------------------------------------------------

def _growth(k=1.0):
    from slidingmode.blocks import Integrator

    return Diagram([Integrator("x"), Gain("k", GainParams(k=k))], connect={"k.u": "x.y", "x.u": "k.y"})


def test_a_huge_batch_is_refused_before_any_per_run_work(monkeypatch):
    import time

    import slidingmode.engine._simulate as sim
    from slidingmode import SimConfig

    def never(*args, **kwargs):
        raise AssertionError("prepare_arrays ran before the memory check")

    monkeypatch.setattr(sim, "prepare_arrays", never)
    t0 = time.perf_counter()
    with pytest.raises(MemoryError, match=r"recording 10000000 runs x 101 samples x 3 values needs 22.6 GiB, more "
                                          r"than the limit of 1 GiB .*SimConfig\(record=.*decimation=23"):
        simulate(_growth(), {"x": [1.0]}, grid=Grid(dt=0.01, T=1.0), seed=np.arange(10**7),
                 config=SimConfig(memory_limit=2**30))
    assert time.perf_counter() - t0 < 5.0  # well under a second on an idle machine


def test_memory_limit_is_validated():
    from slidingmode import SimConfig

    with pytest.raises(ValueError, match=r"SimConfig: memory_limit=-1 must be a number of bytes > 0"):
        SimConfig(memory_limit=-1)


def test_noise_generator_states_are_not_recorded_by_default_but_on_request():
    from slidingmode import SimConfig
    from slidingmode.blocks import Integrator, Noise, NoiseParams

    loop = Diagram([Integrator("x"), Noise("n", NoiseParams(amplitude=0.1), sample_period=0.01)],
                   connect={"n.u": "x.y", "x.u": "n.y"})
    grid = Grid(dt=0.01, T=0.1)
    assert sorted(simulate(loop, grid=grid).signals) == ["n.y", "x.x.x0", "x.y"]
    res = simulate(loop, grid=grid, config=SimConfig(record=["n.x.count"]))
    np.testing.assert_array_equal(res["n.x.count"], np.arange(1, 12))  # one sample per step, t = 0 included


@pytest.mark.parametrize("backend", ["c", "numba", "numpy"])
def test_decimation_that_does_not_divide_the_steps_still_records_t_equal_T(backend):
    from slidingmode import SimConfig

    grid = Grid(dt=0.01, T=1.0)
    full = simulate(_growth(), {"x": [1.0]}, grid=grid, backend=backend)
    dec = simulate(_growth(), {"x": [1.0]}, grid=grid, config=SimConfig(decimation=7), backend=backend)
    k = np.append(np.arange(0, 101, 7), 100)
    np.testing.assert_allclose(dec.time, full.time[k], rtol=0, atol=1e-12)
    assert dec.time[-1] == 1.0
    np.testing.assert_array_equal(dec["x.y"], full["x.y"][k])
    np.testing.assert_allclose(dec["x.y"][-1], np.e, rtol=1e-9)  # x' = x from 1: RK4 at dt = 0.01


@pytest.mark.parametrize("backend", ["c", "numba", "numpy"])
def test_bounds_stop_a_run_that_leaves_them_naming_signal_value_and_time(backend):
    from slidingmode import SimConfig

    grid = Grid(dt=0.01, T=2.0)
    cfg = SimConfig(bounds={"x.x.x0": (-10.0, 2.0)})
    res = simulate(_growth(), {"x": [[1.0], [0.1], [-1.0]]}, grid=grid, config=cfg, backend=backend)
    # x = x0 e^t leaves 2 at t = ln(2 / x0): run 0 at the first step past ln 2; run 1 only at ln 20 = 3.0 s > T;
    # run 2 falls to -e^2 = -7.39 > -10: runs 1 and 2 stay in
    assert list(res.status) == ["out_of_bounds", "ok", "ok"]
    k = int(np.ceil(np.log(2.0) / 0.01))
    assert res.messages[0] == (f"out_of_bounds: x.x.x0 = {np.exp(k * 0.01):.6g} left [-10, 2] at "
                               f"t = {k * 0.01:.10g} s (step {k})")
    assert np.isnan(res["x.y"][0, k + 1:]).all() and np.isfinite(res["x.y"][0, :k + 1]).all()
    free = simulate(_growth(), {"x": [[0.1]]}, grid=grid, backend=backend)
    np.testing.assert_array_equal(res["x.y"][1], free["x.y"][0])  # a bound that holds changes nothing


def test_bounds_errors_name_the_signal_and_the_range():
    from slidingmode import SimConfig

    with pytest.raises(ValueError, match=r"SimConfig: bounds\['x.y'\]=\(1.0, -1.0\) needs lo < hi"):
        SimConfig(bounds={"x.y": (1, -1)})
    with pytest.raises(ValueError, match=r"bounds\['x.y'\]=3 must be a pair"):
        SimConfig(bounds={"x.y": 3})
    with pytest.raises(KeyError, match=r"SimConfig.bounds: unknown signal 'plant.delta'"):
        simulate(_growth(), grid=Grid(dt=0.01, T=0.1), config=SimConfig(bounds={"plant.delta": (-1, 1)}))


# -- offline differentiation ---------------------------------------------------------------------------------

def test_differentiate_takes_the_time_axis_and_refuses_a_column_without_it():
    from slidingmode import differentiate

    t = np.arange(4001) * 1e-3
    f = np.sin(t)
    with pytest.raises(ValueError, match=r"samples of shape \(4001, 1\) have 1 sample\(s\) along axis=-1; the time "
                                         r"axis needs N >= 2; for a column of 4001 samples pass axis=0"):
        differentiate(f[:, None], 1e-3, order=2, L=1.0)
    col = differentiate(f[:, None], 1e-3, order=2, L=1.0, axis=0, z0=[0.0, 1.0, 0.0])
    row = differentiate(f, 1e-3, order=2, L=1.0, z0=[0.0, 1.0, 0.0])
    np.testing.assert_array_equal(col.z[0], row.z)
    assert np.abs(row.z[-1000:, 1] - np.cos(row.time[-1000:])).max() < 1e-3  # and it differentiates
    both = differentiate(np.stack([f, 2 * f], axis=1), 1e-3, order=2, L=2.0, axis=0)  # (N, 2): two signals
    assert both.z.shape == (2, 4001, 3)
    np.testing.assert_array_equal(both.z[1], differentiate(2 * f, 1e-3, order=2, L=2.0).z)
    with pytest.raises(ValueError, match=r"axis=2 is out of range for samples of shape \(4001,\)"):
        differentiate(f, 1e-3, order=2, L=1.0, axis=2)


@pytest.mark.parametrize("bad, match", [(["a", "b", "c"], r"samples must be real numbers, got str 'a'"),
                                        (np.ones(5) * (1 + 1j), r"samples are complex; differentiate samples.real")])
def test_differentiate_refuses_strings_and_complex_numbers(bad, match):
    from slidingmode import differentiate

    with pytest.raises(TypeError, match=match):
        differentiate(bad, 1e-3, order=1, L=1.0)


# -- check_block: the conformance harness for users ---------------------------------------------------------

def test_check_block_passes_library_blocks_and_catches_a_write_past_the_end():
    from slidingmode import check_block
    from slidingmode.blocks import Saturation

    check_block(_osc_class(good_deriv)("plant"))
    check_block(Saturation.example())

    def past_the_end(t, x, u, p, y):
        y[0] = x[0]
        y[1] = x[1]  # the block declares one output

    with pytest.raises(AssertionError, match=r"check_block: Osc 'plant': kernel output indexes outside its arrays"):
        check_block(_osc_class(good_deriv, output=past_the_end)("plant"))


def test_check_block_catches_a_kernel_that_changes_its_inputs():
    from slidingmode import check_block

    def sneaky(t, u, p, y):
        y[0] = u[0]
        u[0] = 0.0

    class Pass(StaticBlock):
        output = staticmethod(sneaky)

        def __init__(self, name):
            self.inputs, self.outputs = {"u": 1}, {"y": 1}
            super().__init__(name)

    with pytest.raises(AssertionError, match=r"kernel output changes its argument 'u'; it may write only \['y'\]"):
        check_block(Pass("pass"))


@pytest.mark.parametrize("deriv", [undefined_deriv, typing_deriv])
def test_check_block_names_a_kernel_that_does_not_compile(deriv):
    from slidingmode import check_block

    line = deriv.__code__.co_firstlineno + 2
    with pytest.raises(KernelError, match=rf"Osc 'plant': kernel deriv does not compile \(line {line} "):
        check_block(_osc_class(deriv)("plant"))


# -- the blocks users reach for -------------------------------------------------------------------------------

def test_demux_undoes_mux_and_selector_picks_components_in_a_diagram():
    from slidingmode.blocks import Constant, ConstantParams, Demux, Mux, Selector

    src = Constant("c", ConstantParams(value=[1.0, 2.0, 3.0]))
    loop = Diagram([src, Demux("d", widths=(2, 1)), Mux("m", widths=(1, 2)), Selector("s", width=3, indices=(2, 0))],
                   connect={"d.u": "c.y", "m.u0": "d.y1", "m.u1": "d.y0", "s.u": "m.y"})
    res = simulate(loop, grid=Grid(dt=0.1, T=0.2))
    np.testing.assert_array_equal(res["d.y0"][-1], [1.0, 2.0])
    np.testing.assert_array_equal(res["m.y"][-1], [3.0, 1.0, 2.0])
    np.testing.assert_array_equal(res["s.y"][-1], [2.0, 3.0])
    with pytest.raises(ValueError, match=r"Selector 's': indices=\(3,\) must be integers in \[0, 2\] \(width=3\)"):
        Selector("s", width=3, indices=(3,))


def test_linear_surface_equals_the_polynomial():
    from slidingmode.blocks import LinearSurface, LinearSurfaceParams

    rng = np.random.default_rng(0)
    c = np.array([6.0, 5.0])
    surf = LinearSurface("s", LinearSurfaceParams(c=c), reference=True)
    for _ in range(5):
        x, r = rng.standard_normal(3), rng.standard_normal(3)
        y = np.zeros(1)
        surf.output(0.0, np.concatenate([x, r]), surf.kernel_params(), y)
        e = x - r
        assert y[0] == pytest.approx(e[2] + 5.0 * e[1] + 6.0 * e[0], rel=1e-14)


def test_linear_surface_in_closed_loop_drives_the_error_to_zero():
    from slidingmode.blocks import (
        Constant,
        ConstantParams,
        Gain,
        GainParams,
        Integrator,
        LinearSurface,
        LinearSurfaceParams,
        Mux,
    )

    # x' = v, v' = -20 sigma, sigma = v + 2 (x - 1): e'' + 20 e' + 40 e = 0, roots -10 +- sqrt(60)
    loop = Diagram([Integrator("x"), Integrator("v"), Mux("xv", widths=(1, 1)),
                    Constant("ref", ConstantParams(value=[1.0, 0.0])),
                    LinearSurface("s", LinearSurfaceParams(c=np.array([2.0])), reference=True),
                    Gain("k", GainParams(k=-20.0))],
                   connect={"x.u": "v.y", "xv.u0": "x.y", "xv.u1": "v.y", "s.x": "xv.y", "s.r": "ref.y",
                            "k.u": "s.sigma", "v.u": "k.y"})
    res = simulate(loop, grid=Grid(dt=1e-3, T=5.0))
    e = res["x.y"] - 1.0
    assert abs(e[-1]) < 2e-4 and abs(res["s.sigma"][-1]) < 1e-5
    slow = -10.0 + np.sqrt(60.0)  # once the fast mode (e^(-17.7 t)) has gone, e decays at the slow root
    assert e[3000] / e[2000] == pytest.approx(np.exp(slow * 1.0), rel=1e-6)


# -- progress of long runs and batches -------------------------------------------------------------------------

def test_progress_bar_counts_every_step_and_changes_nothing(capsys):
    grid = Grid(dt=0.01, T=1.0)
    x0 = {"x": [[1.0], [0.5], [0.25]]}
    plain = simulate(_growth(), x0, grid=grid)
    shown = simulate(_growth(), x0, grid=grid, progress=True)
    err = capsys.readouterr().err
    assert "100%" in err and "300/300" in err and "3 runs" in err
    np.testing.assert_array_equal(shown["x.y"], plain["x.y"])
    with pytest.raises(TypeError, match="progress='yes' must be True or False"):
        simulate(_growth(), x0, grid=grid, progress="yes")


def test_progress_counts_finished_runs_whole_and_running_ones_by_their_last_recorded_step():
    from slidingmode.engine._progress import Progress

    STAT = np.array([[0.0, 100, 0, 0], [1.0, 40, 0, 0], [-1.0, 70, 0, 0], [-1.0, 0, 0, 0]])
    assert Progress(STAT, 100).steps_done() == 100 + 100 + 70  # the diverged run is done too


def test_the_compiled_loop_lets_a_watcher_thread_see_its_progress():
    """The loop releases the GIL and writes its step as it goes: without either, no intermediate step is seen."""
    import threading

    from slidingmode import SimConfig
    from slidingmode.engine._simulate import execute, prepare

    grid = Grid(dt=1e-7, T=4.0)
    prep = prepare(_growth(), {"x": [1e-9]}, grid=grid, config=SimConfig(decimation=1000))
    execute(prepare(_growth(), {"x": [1e-9]}, grid=Grid(dt=0.1, T=0.2), config=SimConfig(decimation=1000)))
    worker = threading.Thread(target=execute, args=(prep,))
    seen = set()
    worker.start()
    while worker.is_alive():
        seen.add(float(prep.arrays.STAT[0, 1]))
    worker.join()
    assert prep.arrays.STAT[0, 0] == 0.0 and prep.arrays.STAT[0, 1] == grid.n
    assert any(0 < s < grid.n for s in seen), sorted(seen)[:5]


# -- messages for the wrong container ---------------------------------------------------------------------------

def test_run_index_out_of_range_names_the_batch_size():
    res = simulate(_growth(), {"x": [[1.0], [2.0], [3.0]]}, grid=Grid(dt=0.1, T=0.2))
    assert res.run(-1)["x.y"][0] == 3.0
    with pytest.raises(IndexError, match=r"run 3 out of range for a batch of 3 runs \(0..2\)"):
        res.run(3)
    with pytest.raises(TypeError, match=r"i=1.5 must be an integer run index in 0..2"):
        res.run(1.5)


def test_a_single_block_where_a_list_is_expected_says_so():
    from slidingmode import Subsystem
    from slidingmode.blocks import Integrator

    with pytest.raises(TypeError, match=r"Diagram: blocks must be a list .* got a single Integrator 'x'; "
                                        r"pass a list: \[x, ...\]"):
        Diagram(Integrator("x"), connect={})
    with pytest.raises(TypeError, match=r"Subsystem 's': blocks must be a list .* got a single Gain 'g'"):
        Subsystem("s", Gain("g"), connect={})


def test_params_of_another_diagram_are_refused_and_a_twin_diagram_s_accepted():
    grid = Grid(dt=0.1, T=0.2)
    twin = _growth()
    P = twin.params.with_values({"k.k": 2.0})
    np.testing.assert_allclose(simulate(_growth(), {"x": [1.0]}, grid=grid, params=P)["x.y"],
                               simulate(twin, {"x": [1.0]}, grid=grid, params=P)["x.y"])
    other = Diagram([Gain("h", GainParams(k=1.0))], connect={"h.u": "h.y"}, check=False)
    with pytest.raises(ValueError, match=r"simulate: params were made for another diagram: blocks \['h'\] "
                                         r"\(this diagram has \['k', 'x'\]\); use diagram.params"):
        simulate(_growth(), grid=grid, params=other.params)


def test_x0_given_as_a_list_says_what_was_expected():
    with pytest.raises(TypeError, match=r"x0 must be a mapping \{'block': state vector\} or "
                                        r"\{'block.x.state': value\}, got list \[1.0\]"):
        simulate(_growth(), [1.0], grid=Grid(dt=0.1, T=0.2))


# -- units of signals ---------------------------------------------------------------------------------------------

def test_units_name_a_port_or_state_of_the_block_and_a_string():
    Osc = _osc_class(good_deriv)
    with pytest.raises(ValueError, match=r"Bad 'plant': units key 'x.x3' is not a port or state of the block; "
                                         r"valid keys are \['u', 'y', 'x.x1', 'x.x2'\]"):
        type("Bad", (Osc,), {"units": {"y": "m", "x.x3": "m"}})("plant")
    with pytest.raises(ValueError, match=r"units key 'x1' is not a port"):  # a state needs its 'x.' prefix
        type("Bad", (Osc,), {"units": {"x1": "m"}})("plant")
    with pytest.raises(TypeError, match=r"Bad 'plant': units\['y'\]=1.0 must be a non-empty string"):
        type("Bad", (Osc,), {"units": {"y": 1.0}})("plant")
    assert Osc("plant").units == {}


def test_signal_units_use_the_names_results_use_and_follow_subsystem_ports():
    from slidingmode import Subsystem

    Osc = type("Osc", (_osc_class(good_deriv),), {"units": {"u": "N", "y": "m", "x.x1": "m", "x.x2": "m/s"}})
    loop = Subsystem("loop", [Osc("plant"), Gain("k", GainParams(k=-1.0))],
                     connect={"k.u": "plant.y", "plant.u": "k.y"}, outputs={"pos": "plant.y", "force": "k.y"})
    d = Diagram([loop], connect={})
    units = d.signal_units()
    # the input 'u' is not a signal; the gain's output has no unit of its own, nor has the port aliasing it
    assert units == {"loop.plant.y": "m", "loop.plant.x.x1": "m", "loop.plant.x.x2": "m/s", "loop.pos": "m"}
    res = simulate(d, {"loop.plant": [1.0, 0.0]}, grid=Grid(dt=0.01, T=0.05), backend="numpy")
    for key in units:
        np.testing.assert_array_equal(res[key][:1], [1.0] if key != "loop.plant.x.x2" else [0.0])


def test_results_carry_the_units_the_blocks_declare():
    from slidingmode.blocks import Constant, ConstantParams
    from slidingmode.plants import SMIB3

    d = Diagram([SMIB3("m"), Constant("efd", ConstantParams(value=[2.0]))], connect={"m.Efd": "efd.y"})
    units = simulate(d, grid=Grid(dt=1e-3, T=0.01)).meta["units"]
    assert units["m.delta"] == units["m.x.delta"] == "rad" and units["m.x.omega"] == "rad/s"
    assert "efd.y" not in units  # a constant's unit is whatever it feeds: not declared, not guessed


# -- scenario bounds ---------------------------------------------------------------------------------------------

def test_every_scenario_declares_bounds_that_name_signals_of_each_of_its_cases():
    from slidingmode.engine._simulate import _cached_bounds, _cached_plan
    from slidingmode.scenarios import list_scenarios

    for spec in list_scenarios():
        assert spec.bounds, f"{spec.id} declares no bounds"
        assert dict((n, (lo, hi)) for n, lo, hi in spec.config.bounds) == spec.bounds
        for case in spec.cases:
            diagram, _ = spec.build(**spec.case_params(case))
            _cached_bounds(_cached_plan(diagram, spec.config.integrator), spec.config.bounds, diagram)  # KeyError


def test_a_scenario_run_that_leaves_its_bounds_fails_naming_the_signal():
    from slidingmode.scenarios import Check, ScenarioSpec, run_scenario

    def build(k: float = 1.0):
        return _growth(k), {"x": [1.0]}

    spec = ScenarioSpec(id="growth-test@v1", title="x' = k x", figure="-", equations=(), build=build,
                        cases={"slow": {"k": 0.1}, "fast": {}}, draw=lambda results: len(results),  # the earlier form
                        checks=lambda res: [Check("final x", float(res["x.y"][-1]), hi=1e9, unit="-")],
                        grid=Grid(dt=0.01, T=3.0), quick_grid=Grid(dt=0.01, T=3.0), bounds={"x.y": (-5.0, 5.0)},
                        references=lambda res: {"x.y": 1.0})
    sres = run_scenario(spec)
    slow, fast = sres.results["slow"], sres.results["fast"]
    assert slow.status == "ok" and slow.meta["references"] == {"x.y": 1.0}
    assert fast.status == "out_of_bounds" and fast.messages.startswith("out_of_bounds: x.y = 5.0")
    assert not sres.passed
    assert sres.figure() == 2  # a figure function of the results alone is called with them alone


def test_a_boolean_where_a_number_is_expected_is_refused_naming_the_field():
    """Issue 19 §2: ``--set exc.ctrl.alpha=true`` ran with alpha = 1 and ``--set Ts=true`` with a 1 s period."""
    from slidingmode.scenarios import prepare_scenario

    with pytest.raises(TypeError, match=r"parameter Ts=True must be a number like its default 0\.001"):
        prepare_scenario("smib3-cl", {"Ts": True})
    with pytest.raises(TypeError, match=r"QuasiContinuousParams\.alpha: .*got True \(a boolean"):
        prepare_scenario("smib3-cl", {"exc.ctrl.alpha": True})
    with pytest.raises(TypeError, match="GainParams.k: .*a boolean"):
        GainParams(k=np.True_)
    with pytest.raises(TypeError, match="a boolean"):  # a batch holding one is refused too
        prepare_scenario("smib3-cl", {"exc.ctrl.alpha": [10.0, True]})


def test_seeds_have_one_range_checked_at_the_boundary(tmp_path):
    """Issue 19 §2: np.uint64(2**64 - 1) was stored as -1 and seeds >= 2**63 raised OverflowError."""
    from slidingmode.blocks import Gain, GainParams, Integrator

    loop = Diagram([Integrator("x"), Gain("k", GainParams(k=-1.0))], connect={"k.u": "x.y", "x.u": "k.y"})
    grid = Grid(dt=0.1, T=0.2)
    for bad in (np.uint64(2**64 - 1), 2**63, [1, 2**63], -1, True, 1.5, [[1, 2]]):
        with pytest.raises(ValueError, match=r"seed=.* must be an integer in \[0, 2\*\*63 - 1\]"):
            simulate(loop, {"x": [1.0]}, grid=grid, seed=bad)
    ok = simulate(loop, {"x": [1.0]}, grid=grid, seed=np.array([0, 2**63 - 1], dtype=np.uint64))
    assert ok.meta["seeds"] == [0, 2**63 - 1]
    path = ok.to_npz(tmp_path / "result")  # NumPy appends .npz: the returned path is the file written
    assert path == tmp_path / "result.npz" and path.exists()


def test_a_sigma_text_is_parsed_never_evaluated(tmp_path, monkeypatch):
    """Issue 19 §2: from_plant(..., sigma="__import__('os').system(...)") ran a shell command through sympify."""
    pytest.importorskip("sympy")
    from slidingmode.design import from_plant
    from slidingmode.plants import SMIB3

    monkeypatch.chdir(tmp_path)
    plant = SMIB3("p")
    with pytest.raises(ValueError, match=r"the call .*system.* is not allowed"):
        from_plant(plant, "__import__('os').system('touch PWNED') + delta")
    assert not (tmp_path / "PWNED").exists()
    for text, refused in [("delta ^ 2", r"'\^' \(write powers as \*\*\)"), ("foo + delta", "the unknown name 'foo'"),
                          ("delta.real", "Attribute"), ("(lambda: 1)()", "the call"), ("'a' + delta", "constant")]:
        with pytest.raises(ValueError, match=refused):
            from_plant(plant, text)
    assert from_plant(plant, "delta - 0.744").r == from_plant(plant, "sqrt((delta - 0.744)**2) * sign(delta)").r


def test_a_case_with_two_slack_buses_is_refused_naming_them():
    """Issue 19 §2: a second slack bus was accepted and its scheduled 163 MW became 102 MW."""
    import dataclasses

    from slidingmode.power import load_case

    case = load_case("wscc9")
    bus = case.bus.copy()
    bus[1, 1] = 3  # bus 2 (a PV generator bus) as a second slack
    with pytest.raises(ValueError, match=r"2 reference \(slack\) buses, 1, 2"):
        dataclasses.replace(case, bus=bus)


def test_differentiate_refuses_masked_samples_and_reports_an_overflow():
    """Issue 19 §2: dt=1e300 or ±1e308 samples returned NaN without an error; a mask was ignored."""
    from slidingmode import differentiate

    t = np.linspace(0.0, 1.0, 101)
    with pytest.raises(OverflowError, match=r"overflowed float64 at sample 0 .* dt=1e\+300"):
        differentiate(np.sin(t), 1e300, order=2, L=1.0)
    with pytest.raises(OverflowError, match=r"max \|samples\| = 1e\+308"):
        differentiate(np.array([1e308, -1e308] * 50), 0.01, order=1, L=1.0)
    with pytest.raises(ValueError, match="masked array with 50 masked sample"):
        differentiate(np.ma.masked_array(np.sin(t), mask=t > 0.5), 0.01, order=1, L=1.0)
    plain = differentiate(np.sin(t), 0.01, order=1, L=1.0)  # a mask that hides nothing is the data itself
    np.testing.assert_array_equal(differentiate(np.ma.masked_array(np.sin(t)), 0.01, order=1, L=1.0).z, plain.z)


def test_a_trip_that_islands_a_machine_is_refused_and_a_lost_machine_fails_its_run():
    """Issue 19 §3: trip_line=1-4 islanded generator 1, its rotor drifted 4283° and the run passed."""
    from slidingmode.power import fault_sequence, load_case
    from slidingmode.scenarios import prepare_scenario, run_scenario

    case = load_case("wscc9")
    assert case.islands(["1-4"]) == [[1.0], [2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]]
    assert len(case.islands(["5-7"])) == 1
    with pytest.raises(ValueError, match=r"trip_line='1-4' islands the network: parts \{1\}, \{2, 3, 4"):
        fault_sequence(case, fault_bus=7, trip_line="1-4")
    with pytest.raises(ValueError, match="islands the network"):
        prepare_scenario("wscc9-classical", {"trip_line": "1-4"}, quick=True)
    lost = run_scenario("wscc9-classical", {"clear_after": 0.3}, quick=True)  # far beyond the CCT (0.16-0.17 s)
    check = lost.checks["open-loop"]["max rotor-angle separation"]
    assert not check and check.value > 180.0 and "lost at t = " in check.note and "leads machine" in check.note
    assert not lost.passed


def test_engine_owned_states_are_refused_in_x0_and_a_checked_loop_catches_a_stray_index():
    """Issue 19 §1: x0 {"d.x.index": 7} on a 6-slot Delay segfaulted; a FunctionPlant reading x[50] after t = 0
    returned garbage with status ok."""
    from slidingmode import SimConfig
    from slidingmode.blocks import Constant, ConstantParams, Delay, FunctionPlant

    d = Diagram([Constant("c", ConstantParams(value=[1.0])), Delay("d", delay=6e-3, sample_period=1e-3)],
                connect={"d.u": "c.y"})
    grid = Grid(dt=1e-3, T=0.02)
    for bad in (7, 1e9, -3):
        with pytest.raises(ValueError, match=r"x0 sets 'd.x.index' of Delay 'd', a state the engine owns"):
            simulate(d, {"d.x.index": bad}, grid=grid)
    filled = simulate(d, {"d.x.buf0": 2.0}, grid=grid)  # the buffer itself is the user's
    assert filled["d.y"][0] == 2.0 and filled["d.y"][6] == 1.0
    stray = FunctionPlant("pl", f=lambda t, x, u, p: (-x[0] + (x[50] if t > 0.0 else 0.0),),
                          h=lambda t, x, u, p: x[0], states=("x",), inputs={}, outputs={"y": 1}, x0=(1.0,))
    loop = Diagram([stray], connect={})
    with pytest.raises(IndexError, match=r"simulate \(checked\): .* blocks \['pl'\]; slidingmode.check_block"):
        simulate(loop, grid=Grid(dt=0.1, T=0.3), config=SimConfig(checked=True))
    with pytest.raises(TypeError, match="checked='yes' must be True or False"):
        SimConfig(checked="yes")


def test_a_variant_builder_called_directly_uses_the_defaults_its_signature_shows():
    """Issue 20 §2: build_wscc9_fault_noise() ran with noise = 0.0 while its signature said 1e-3."""
    import inspect

    from slidingmode.scenarios import build_wscc9_fault, build_wscc9_fault_noise

    assert inspect.signature(build_wscc9_fault_noise).parameters["noise"].default == 1e-3
    noisy, _ = build_wscc9_fault_noise()
    quiet, _ = build_wscc9_fault()
    assert "meas" in noisy.blocks and "meas" not in quiet.blocks
    assert float(noisy.params["meas.amplitude"]) == 1e-3
