"""The C loop (backend "c") against the Numba loop: the same trajectory to the last bit, and who runs what.

The two loops are independent implementations of one step order (a C emitter with kernels translated from
their Python source, and Numba compiling that source), so bit equality over every kind of block checks both.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from slidingmode import Diagram, Grid, SimConfig, simulate
from slidingmode._c99 import TranslationError
from slidingmode.blocks import ContinuousBlock, Gain, GainParams, Integrator
from slidingmode.engine import CompilerError, generate_c, make_plan
from slidingmode.scenarios import prepare_scenario
from slidingmode.scenarios._registry import PreparedScenario

# one case per kind of structure: SMIB3 + RED + QC; SMIB6 + exciter; the 9-bus network with its fault events and
# counter-based noise (uint64 arithmetic); TRAS with sources, saturation and a super-twisting differentiator;
# teleoperation with delay lines, observers and impedance laws, as a 64-run batch on threads
CASES = [("smib3-cl", "hosm"), ("smib-cl", "avr-pss"), ("wscc9-fault-noise", "hosm"), ("tras-inteco-r3", "hosm"),
         ("teleop-delay", "smc")]


def _run(prep: PreparedScenario, case: str) -> tuple[np.ndarray, np.ndarray, str]:
    from slidingmode.engine._simulate import execute

    p = prep.engine_prepared(case)
    execute(p)
    return p.arrays.REC, p.arrays.STAT, p.backend


@pytest.mark.parametrize("scenario, case", CASES)
def test_c_loop_equals_the_numba_loop_bit_for_bit(scenario, case):
    rec_c, stat_c, ran_c = _run(prepare_scenario(scenario, cases=[case], quick=True, backend="c"), case)
    rec_n, stat_n, ran_n = _run(prepare_scenario(scenario, cases=[case], quick=True, backend="numba"), case)
    assert (ran_c, ran_n) == ("c", "numba")
    assert np.isfinite(rec_c).all() and (stat_c[:, 0] == 0).all()
    np.testing.assert_array_equal(rec_c, rec_n)  # every recorded value of every run and step
    np.testing.assert_array_equal(stat_c, stat_n)


def _growth(k: float = 1.0) -> Diagram:
    return Diagram([Integrator("x"), Gain("k", GainParams(k=k))], connect={"k.u": "x.y", "x.u": "k.y"})


def test_auto_runs_the_c_loop_and_its_batch_on_threads_equals_the_single_runs():
    loop = _growth(-1.0)
    one = simulate(loop, {"x": [1.0]}, grid=Grid(dt=0.01, T=1.0))
    assert one.meta["backend"] == "c" and "backend_note" not in one.meta
    assert abs(one["x.y"][-1] - math.exp(-1.0)) < 1e-9  # RK4 at dt = 0.01
    x0 = np.linspace(-1.0, 2.0, 7)[:, None]
    batch = simulate(loop, {"x": x0}, grid=Grid(dt=0.01, T=1.0), config=SimConfig(threads=2))
    for i, v in enumerate(x0[:, 0]):
        np.testing.assert_array_equal(batch["x.y"][i], simulate(loop, {"x": [v]}, grid=Grid(dt=0.01, T=1.0))["x.y"])


@pytest.mark.parametrize("backend", ["c", "numba"])
def test_divergence_and_bounds_stop_the_same_step_in_both_loops(backend):
    grid = Grid(dt=0.1, T=100.0)
    blown = simulate(_growth(10.0), {"x": [[1.0], [0.0]]}, grid=grid, backend=backend)
    assert blown.meta["backend"] == backend
    assert list(blown.status) == ["diverged", "ok"] and "block 'x'" in blown.messages[0]
    assert np.isnan(blown["x.y"][0][-1]) and np.isfinite(blown["x.y"][1]).all()
    cfg = SimConfig(bounds={"x.y": (-5.0, 5.0), "x.x.x0": (-9.0, 9.0)})
    out = simulate(_growth(1.0), {"x": [1.0]}, grid=Grid(dt=0.01, T=5.0), config=cfg, backend=backend)
    assert out.status == "out_of_bounds" and "x.y = 5.0" in str(out.messages) and "t = 1.61 s" in str(out.messages)
    ref = simulate(_growth(10.0), {"x": [[1.0], [0.0]]}, grid=grid, backend="numba")
    np.testing.assert_array_equal(blown["x.y"], ref["x.y"])
    assert list(blown.messages) == list(ref.messages)


def sin_deriv(t, x, u, p, dx):
    dx[0] = np.sin(u[0])  # NumPy's sin: Numba compiles it, the C translator does not take it


def sin_output(t, x, u, p, y):
    y[0] = x[0]


class NpSin(ContinuousBlock):
    states = ("x",)
    deriv = staticmethod(sin_deriv)
    output = staticmethod(sin_output)

    def __init__(self, name):
        self.inputs, self.outputs = {"u": 1}, {"y": 1}
        super().__init__(name)


def test_auto_takes_numba_for_a_kernel_outside_the_subset_and_says_why():
    loop = Diagram([NpSin("s"), Gain("k", GainParams(k=-1.0))], connect={"k.u": "s.y", "s.u": "k.y"})
    res = simulate(loop, {"s": [0.5]}, grid=Grid(dt=0.01, T=0.5))
    assert res.meta["backend"] == "numba"
    assert "sin_deriv" in res.meta["backend_note"] and "NpSin 's'" in res.meta["backend_note"]
    with pytest.raises(TranslationError, match=r"backend='c'.*sin_deriv.*line \d+.*np.sin"):
        simulate(loop, {"s": [0.5]}, grid=Grid(dt=0.01, T=0.5), backend="c")
    assert simulate(loop, {"s": [0.5]}, grid=Grid(dt=0.01, T=0.5), backend="numba").meta.get("backend_note") is None


def test_checked_runs_are_numba_s_and_no_compiler_is_said(monkeypatch):
    loop = _growth(-1.0)
    chk = simulate(loop, {"x": [1.0]}, grid=Grid(dt=0.01, T=0.1), config=SimConfig(checked=True))
    assert chk.meta["backend"] == "numba" and "checked" in chk.meta["backend_note"]
    with pytest.raises(ValueError, match="checked=True.*backend='numba'"):
        simulate(loop, {"x": [1.0]}, grid=Grid(dt=0.01, T=0.1), config=SimConfig(checked=True), backend="c")
    import slidingmode.engine._cloop as cloop

    monkeypatch.setattr(cloop, "c_compiler", lambda: None)

    def chain(n: int) -> Diagram:  # structures no other test builds, so their loops are looked up afresh
        gains = [Gain(f"g{j}", GainParams(k=-1.0)) for j in range(n)]
        connect = {"g0.u": "y.y", "y.u": f"g{n - 1}.y", **{f"g{j}.u": f"g{j - 1}.y" for j in range(1, n)}}
        return Diagram([Integrator("y"), *gains], connect=connect)

    res = simulate(chain(3), {"y": [1.0]}, grid=Grid(dt=0.01, T=0.1))
    assert res.meta["backend"] == "numba" and "no C compiler" in res.meta["backend_note"]
    with pytest.raises(CompilerError, match="no C compiler"):
        simulate(chain(5), {"y": [1.0]}, grid=Grid(dt=0.01, T=0.1), backend="c")


def test_the_generated_c_is_readable_c99_naming_every_kernel():
    plan = make_plan(_growth(-1.0), "rk4")
    src = generate_c(plan)
    assert src.startswith("/* slidingmode fused loop") and "int run_runs(" in src
    assert "integrator_deriv" in src and "gain_output" in src and "fma" not in src


def test_a_kernel_whose_source_is_not_found_is_not_translated_from_other_text(tmp_path):
    """``inspect`` finds source by file and line: code given to ``exec`` under a file's name finds other text."""
    fake = tmp_path / "notes.py"
    fake.write_text("def decay_deriv(t, x, u, p, dx):\n    dx[0] = +5.0 * x[0]  # not what runs\n")
    ns: dict = {}
    exec(compile("def decay_deriv(t, x, u, p, dx):\n    dx[0] = -x[0]\n", str(fake), "exec"), ns)  # noqa: S102

    class Decay(ContinuousBlock):
        states = ("x",)
        deriv = staticmethod(ns["decay_deriv"])
        output = staticmethod(sin_output)

        def __init__(self, name):
            self.inputs, self.outputs = {}, {"y": 1}
            super().__init__(name)

    res = simulate(Diagram([Decay("d")], connect={}), {"d": [1.0]}, grid=Grid(dt=0.01, T=1.0))
    assert res.meta["backend"] == "numba" and "not the source it was compiled from" in res.meta["backend_note"]
    assert abs(res["d.y"][-1] - math.exp(-1.0)) < 1e-9  # what was compiled ran, not the file's text


def test_work_arrays_too_big_for_the_stack_are_allocated_once_per_call():
    """A 3000-wide signal and parameter vector: the loop's buffers come from malloc, with the same results."""
    from slidingmode.blocks import Constant, ConstantParams

    wide = Constant("wide", ConstantParams(value=np.linspace(0.0, 1.0, 3000)))
    loop = Diagram([Integrator("x"), Gain("k", GainParams(k=-1.0)), wide], connect={"k.u": "x.y", "x.u": "k.y"})
    grid, cfg = Grid(dt=0.01, T=0.5), SimConfig(record=["x.y", "wide.y"])
    res = simulate(loop, {"x": [[1.0], [2.0]]}, grid=grid, config=cfg, backend="c")
    ref = simulate(loop, {"x": [[1.0], [2.0]]}, grid=grid, config=cfg, backend="numpy")
    np.testing.assert_array_equal(res["x.y"], ref["x.y"])
    np.testing.assert_array_equal(res["wide.y"][:, -1], np.linspace(0.0, 1.0, 3000)[None].repeat(2, 0))
    assert res.meta["backend"] == "c" and "malloc(sizeof(real) * 3001)" in generate_c(make_plan(loop, "rk4"))
