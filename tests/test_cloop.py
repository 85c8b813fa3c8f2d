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
    return p.arrays.REC, p.arrays.STAT, p.loop.backend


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

    monkeypatch.setattr(cloop, "c_command", lambda: None)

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


def test_work_arrays_over_the_stack_budget_are_allocated_once_per_call():
    """A delay line of 20,000 samples (a discrete state) and a 20,000-wide signal: over the 128 KiB stack budget,
    the loop's buffers come from malloc, and the delay is exact (the output is the input 20,000 steps back)."""
    from slidingmode.blocks import Constant, ConstantParams, Delay, DelayParams, Sine, SineParams

    n, dt = 20_000, 1e-6
    loop = Diagram([Sine("s", SineParams(amplitude=1.0, frequency=40.0)),
                    Delay("d", DelayParams(delay=n * dt, initial=0.5), sample_period=dt),
                    Constant("wide", ConstantParams(value=np.linspace(0.0, 1.0, n)))], connect={"d.u": "s.y"})
    res = simulate(loop, grid=Grid(dt=dt, T=0.03), config=SimConfig(record=["s.y", "d.y"]), backend="c")
    assert res.meta["backend"] == "c" and res.ok
    u, y = res["s.y"], res["d.y"]
    np.testing.assert_array_equal(y[:n], 0.5)
    np.testing.assert_array_equal(y[n:], u[:len(u) - n])
    src = generate_c(make_plan(loop, "rk4"), record=(("sig", 0),))
    assert "free(sig);" in src and "free(x1);" in src  # the wide signal and the delay line: on the heap


def test_auto_takes_numba_when_the_c_compiler_fails_and_c_says_so(monkeypatch):
    import slidingmode.engine._cloop as cloop

    monkeypatch.setattr(cloop, "c_command", lambda: ["/bin/false"])  # runs, prints nothing, fails every build

    def chain(n: int) -> Diagram:
        gains = [Gain(f"h{j}", GainParams(k=-1.0)) for j in range(n)]
        connect = {"h0.u": "z.y", "z.u": f"h{n - 1}.y", **{f"h{j}.u": f"h{j - 1}.y" for j in range(1, n)}}
        return Diagram([Integrator("z"), *gains], connect=connect)

    res = simulate(chain(7), {"z": [1.0]}, grid=Grid(dt=0.01, T=1.0))
    assert res.meta["backend"] == "numba" and "did not build" in res.meta["backend_note"]
    assert abs(res["z.y"][-1] - math.exp(-1.0)) < 1e-9
    with pytest.raises(CompilerError, match="failed on the generated loop"):
        simulate(chain(9), {"z": [1.0]}, grid=Grid(dt=0.01, T=1.0), backend="c")


def test_a_cc_with_arguments_is_split_and_its_words_key_the_library(monkeypatch):
    """``CC="ccache gcc"`` or ``CC="gcc -m64"``: the program and its words run the build, and the words are part
    of the library's key (they may change the code)."""
    import slidingmode.engine._cloop as cloop
    from slidingmode._c99 import c_command

    cc = c_command()
    if cc is None:
        pytest.skip("no C compiler")
    src = generate_c(make_plan(_growth(-1.0), "rk4"))
    monkeypatch.setenv("CC", f"{cc[0]} -DSM_UNUSED_WORD=1")
    assert c_command() == [cc[0], "-DSM_UNUSED_WORD=1"]
    key_words = cloop._library(src)[1]
    monkeypatch.setenv("CC", cc[0])
    assert cloop._library(src)[1] != key_words
    monkeypatch.setenv("CC", f"{cc[0]} -DSM_UNUSED_WORD=1")
    gains = [Gain(f"w{j}", GainParams(k=-0.5 if j == 0 else 1.0)) for j in range(4)]  # a structure of its own
    connect = {"w0.u": "v.y", "v.u": "w3.y", **{f"w{j}.u": f"w{j - 1}.y" for j in range(1, 4)}}
    res = simulate(Diagram([Integrator("v"), *gains], connect=connect), {"v": [1.0]}, grid=Grid(dt=0.01, T=1.0),
                   backend="c")
    assert res.meta["backend"] == "c" and abs(res["v.y"][-1] - math.exp(-0.5)) < 1e-9


def test_a_cc_path_with_spaces_is_one_program_and_an_unusable_cc_is_passed_over_with_a_warning(monkeypatch,
                                                                                              tmp_path):
    from slidingmode._c99 import c_command

    monkeypatch.delenv("CC", raising=False)
    default = c_command()
    if default is None:
        pytest.skip("no C compiler")
    link = tmp_path / "my cc" / "gcc"
    link.parent.mkdir()
    link.symlink_to(default[0])
    monkeypatch.setenv("CC", str(link))
    assert c_command() == [str(link)]
    for bad in ('gcc "', "no-such-compiler -O1"):
        monkeypatch.setenv("CC", bad)
        with pytest.warns(RuntimeWarning, match="names no program on the PATH"):
            assert c_command() == default


def finite(v):  # a kernel helper named like the loop's own helpers (sm_finite, sm_square): no clash in C
    return v if math.isfinite(v) else 0.0


def square(v):
    return v * v


def helper_output(t, u, p, y):
    y[0] = finite(u[0]) + square(u[0])


def test_kernel_helpers_named_like_the_loop_s_own_do_not_clash():
    from slidingmode.blocks import StaticBlock

    class Helpers(StaticBlock):
        output = staticmethod(helper_output)

        def __init__(self, name):
            self.inputs, self.outputs = {"u": 1}, {"y": 1}
            super().__init__(name)

    loop = Diagram([Integrator("x"), Helpers("h"), Gain("k", GainParams(k=-0.5))],
                   connect={"h.u": "x.y", "k.u": "h.y", "x.u": "k.y"})
    res = simulate(loop, {"x": [0.5]}, grid=Grid(dt=0.01, T=0.5), backend="c")
    ref = simulate(loop, {"x": [0.5]}, grid=Grid(dt=0.01, T=0.5), backend="numpy")
    np.testing.assert_array_equal(res["h.y"], ref["h.y"])


_BIG = (-7, -3, -2, 2, 3, 7)  # divisors of INT64_MIN: b * (a // b) leaves int64 for b = 3, 7


def floor_table(t, u, p, y):
    """``a // b`` and ``a % b`` for a in -7..7, b in -3..3 (0 included), then for a = INT64_MIN (from u)."""
    i = 0
    lo = int(u[0])
    for a in range(lo, 1 - lo):
        for b in range(-3, 4):
            y[i] = a // b
            y[i + 1] = a % b
            i += 2
    big = int(u[1])
    for b in _BIG:
        y[i] = big // b
        y[i + 1] = big % b
        i += 2


def test_integer_floordiv_and_mod_keep_python_s_signs_in_c():
    from slidingmode.blocks import Constant, ConstantParams, StaticBlock

    pairs = [(a, b) for a in range(-7, 8) for b in range(-3, 4)] + [(-2**63, b) for b in _BIG]

    class Table(StaticBlock):
        output = staticmethod(floor_table)

        def __init__(self, name):
            self.inputs, self.outputs = {"u": 2}, {"y": 2 * len(pairs)}
            super().__init__(name)

    loop = Diagram([Constant("c", ConstantParams(value=[-7.0, -2.0**63])), Table("t")], connect={"t.u": "c.y"})
    want = [float(v) for a, b in pairs for v in ((a // b, a % b) if b else (0, 0))]  # 0 for b == 0, as Numba
    for backend in ("c", "numba"):  # the Python kernel itself would raise for b == 0
        res = simulate(loop, {}, grid=Grid(dt=0.01, T=0.02), backend=backend)
        assert np.asarray(res["t.y"])[-1].tolist() == want, backend


def mod_only(a, b):
    return a % b


def test_a_helper_brings_the_helpers_it_calls_first():
    from slidingmode._c99 import INT, Unit

    unit = Unit("t")
    unit.translate(mod_only, (INT, INT))
    code = unit.code()
    assert unit.helpers == {"mod"} and code.index("sm_floordiv(int64_t") < code.index("sm_mod(int64_t")


def u64_compare(z):
    return 1.0 if np.uint64(z) > -1 else 0.0  # Numba compares uint64 with int64 as float64


def u64_min(z):
    return float(min(np.uint64(z), np.uint64(1)))


def writes_and_reads(y):
    return y[0] + _bump(y)  # C evaluates the operands in either order; Python left to right


def _bump(y):
    y[0] += 1.0
    return 0.0


@pytest.mark.parametrize("fn, args, what", [
    (u64_compare, "real", "comparison of np.uint64 with another kind"),
    (u64_min, "real", r"min\(\) of np.uint64"),
    (writes_and_reads, "array", "_bump writes an array it is given"),
])
def test_translator_refuses_what_c_would_compute_otherwise(fn, args, what):
    from slidingmode._c99 import REAL, Array, Unit

    spec = (REAL,) if args == "real" else (Array((1,), True),)
    with pytest.raises(TranslationError, match=what):
        Unit("t").translate(fn, spec)


def test_source_check_tells_minus_zero_and_integer_constants_apart():
    from slidingmode._c99 import _source_matches

    def kern(x):
        return x * 0.0 + sum((3, 5))

    text = "def kern(x):\n    return x * 0.0 + sum((3, 5))\n"
    assert _source_matches(kern, text)
    assert not _source_matches(kern, text.replace("0.0", "-0.0"))
    assert not _source_matches(kern, text.replace("(3, 5)", "(3.0, 5.0)"))
