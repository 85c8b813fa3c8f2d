"""FunctionPlant (issue 7): a plant from plain functions f(t, x, u, p) and h(t, x, u, p) runs as a hand-written one.

The hand-written ContinuousBlock twins below are the reference: same equations, same loop, so the
trajectories agree to round-off. The mathematics asserted: the closed loop settles on its reference, the
small-angle pendulum swings at sqrt(g/l), the spring follows 1 - cos(2 t).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from slidingmode import Diagram, Grid, KernelError, check_block, simulate
from slidingmode.blocks import PID, Constant, ConstantParams, ContinuousBlock, FunctionPlant, PIDParams, Sum
from slidingmode.params import param, paramclass

# --------------------------------------------------------------------------- the plants, twice


def pend_f(t, x, u, p):
    return (x[1], -p.g / p.l * math.sin(x[0]) - p.b * x[1] + u[0] / (p.m * p.l**2))


def pend_h(t, x, u, p):
    return x[0]


PEND = {"g": (9.81, "m/s^2"), "l": (1.0, "m"), "m": (1.0, "kg"), "b": (0.2, "1/s")}


def pendulum(**kw):
    opts = {"h": pend_h, "states": ("theta", "omega"), "inputs": {"tau": 1}, "outputs": {"theta": 1},
            "params": PEND, **kw}
    return FunctionPlant("pend", pend_f, **opts)


@paramclass
class PendParams:
    g: float = param(9.81, unit="m/s^2", doc="gravity")
    l: float = param(1.0, unit="m", doc="length")
    m: float = param(1.0, unit="kg", doc="mass")
    b: float = param(0.2, unit="1/s", doc="damping")


class Pend(ContinuousBlock):
    """The same pendulum, hand-written."""

    Params = PendParams
    states = ("theta", "omega")

    def __init__(self, name, params=None):
        self.inputs, self.outputs = {"tau": 1}, {"theta": 1}
        super().__init__(name, params)

    @staticmethod
    def output(t, x, u, p, y):
        y[0] = x[0]

    @staticmethod
    def deriv(t, x, u, p, dx):
        dx[0] = x[1]
        dx[1] = -p.g / p.l * math.sin(x[0]) - p.b * x[1] + u[0] / (p.m * p.l**2)


def pid_loop(plant, ref=0.5):
    """theta follows ``ref`` under a sampled PID (1 ms) through e = ref - theta."""
    return Diagram([plant, PID("pid", PIDParams(kp=30.0, ki=60.0, kd=6.0, i_limit=20.0), sample_period=1e-3),
                    Constant("ref", ConstantParams(value=[ref])), Sum("e", signs="+-")],
                   connect={"e.u0": "ref.y", "e.u1": "pend.theta", "pid.e": "e.y", "pend.tau": "pid.u"})


def open_loop(plant):
    return Diagram([plant, Constant("tau", ConstantParams(value=[0.0]))], connect={"pend.tau": "tau.y"})


# --------------------------------------------------------------------------- the same trajectories


def test_pendulum_in_closed_loop_agrees_with_the_hand_written_plant():
    grid = Grid(dt=1e-4, T=6.0)
    fun = simulate(pid_loop(pendulum()), grid=grid)
    hand = simulate(pid_loop(Pend("pend")), grid=grid)
    assert fun.ok and hand.ok
    for key in ("pend.theta", "pend.x.omega", "pid.u"):
        np.testing.assert_allclose(fun[key], hand[key], rtol=0, atol=1e-12, err_msg=key)
    assert np.abs(fun["pend.theta"][-10000:] - 0.5).max() < 1e-4  # the integral removes the gravity offset
    assert fun.meta["blocks"]["pend"] == "FunctionPlant(f=pend_f, h=pend_h)"


def test_batch_over_a_parameter_field():
    grid = Grid(dt=1e-3, T=3.0)
    lengths = [0.5, 1.0, 2.0]
    loop = open_loop(pendulum(x0=(0.01, 0.0), params={**PEND, "b": 0.0}))
    res = simulate(loop, grid=grid, params=loop.params.with_values({"pend.l": lengths}))
    hand = open_loop(Pend("pend", PendParams(b=0.0)))
    ref = simulate(hand, {"pend": [0.01, 0.0]}, grid=grid, params=hand.params.with_values({"pend.l": lengths}))
    np.testing.assert_allclose(res["pend.theta"], ref["pend.theta"], rtol=0, atol=1e-12)
    t = res.time
    for i, ell in enumerate(lengths):  # small angle: theta0 cos(sqrt(g/l) t), to O(theta0^3)
        np.testing.assert_allclose(res["pend.theta"][i], 0.01 * np.cos(np.sqrt(9.81 / ell) * t), atol=2e-6)
        single = simulate(open_loop(pendulum(x0=(0.01, 0.0), params={**PEND, "b": 0.0, "l": ell})), grid=grid)
        np.testing.assert_array_equal(single["pend.theta"], res["pend.theta"][i])


def test_units_are_declared_like_any_block_s():
    plant = pendulum(units={"theta": "rad", "x.omega": "rad/s"})
    assert open_loop(plant).signal_units() == {"pend.theta": "rad", "pend.x.omega": "rad/s"}
    with pytest.raises(ValueError, match=r"FunctionPlant 'pend': units key 'omega' is not a port or state"):
        pendulum(units={"omega": "rad/s"})


def test_x0_is_the_default_initial_state_and_simulate_overrides_it():
    plant = pendulum(x0=(0.3, -0.1))
    assert plant.initial_state(plant.params).tolist() == [0.3, -0.1]
    grid = Grid(dt=1e-3, T=0.5)
    own = simulate(open_loop(plant), grid=grid)
    assert own["pend.x.theta"][0] == 0.3 and own["pend.x.omega"][0] == -0.1
    over = simulate(open_loop(plant), {"pend": [0.0, 0.0]}, grid=grid)
    np.testing.assert_array_equal(over["pend.theta"], 0.0)  # at rest at the bottom, no torque


def spring_f(t, x, u, p):
    return (x[1], (-p.k * x[0] + u[0]) / p.m)


def test_spring_without_h_outputs_its_states_and_matches_the_closed_form():
    spring = FunctionPlant("spring", spring_f, states=("pos", "vel"), inputs=("F",),
                           params={"m": (1.0, "kg"), "k": param(4.0, unit="N/m", doc="stiffness", gt=0)})
    assert spring.outputs == {"pos": 1, "vel": 1} and spring.feedthrough is False
    assert spring.params.k == 4.0 and type(spring.params).__name__ == "SpringParams"
    with pytest.raises(ValueError, match=r"SpringParams\.k=-1\.0 \[N/m\] must be > 0"):
        type(spring.params)(k=-1.0)
    loop = Diagram([spring, Constant("F", ConstantParams(value=[4.0]))], connect={"spring.F": "F.y"})
    res = simulate(loop, grid=Grid(dt=1e-3, T=2.0))
    np.testing.assert_allclose(res["spring.pos"], 1.0 - np.cos(2.0 * res.time), atol=1e-10)
    np.testing.assert_allclose(res["spring.vel"], 2.0 * np.sin(2.0 * res.time), atol=1e-10)


# --------------------------------------------------------------------------- feedthrough


def meter_h(t, x, u, p):
    return (x[0] + p.d * u[0], u[0])


@paramclass
class MeterParams:
    a: float = param(2.0, unit="1/s", doc="rate")
    d: float = param(0.5, unit="-", doc="feedthrough gain")


class Meter(ContinuousBlock):
    """A first-order lag whose output also reads its input (y = x + d u), hand-written."""

    Params = MeterParams
    states = ("x",)
    feedthrough = True

    def __init__(self, name, params=None):
        self.inputs, self.outputs = {"u": 1}, {"y": 1, "u_seen": 1}
        super().__init__(name, params)

    @staticmethod
    def output(t, x, u, p, y):
        y[0] = x[0] + p.d * u[0]
        y[1] = u[0]

    @staticmethod
    def deriv(t, x, u, p, dx):
        dx[0] = -p.a * x[0] + u[0]


def meter(**kw):
    return FunctionPlant("m", lambda t, x, u, p: -p.a * x[0] + u[0], meter_h, states=("x",),
                         outputs={"y": 1, "u_seen": 1}, params={"a": 2.0, "d": 0.5}, **kw)


def test_feedthrough_is_found_from_h_and_false_is_refused_where_h_reads_u():
    assert meter().feedthrough is True
    assert pendulum().feedthrough is False  # pend_h reads only x
    assert pendulum(feedthrough=True).feedthrough is True  # allowed: only conservative
    with pytest.raises(ValueError, match=r"FunctionPlant 'm': feedthrough=False, but h reads its input argument "
                                         r"'u'.*stale input"):
        meter(feedthrough=False)

    def captures_u(t, x, u, p):
        return (lambda: x[0] + u[0])()

    assert FunctionPlant("c", lambda t, x, u, p: -x[0], captures_u, states=1).feedthrough is True


def test_a_feedthrough_plant_runs_as_the_hand_written_one():
    from slidingmode.blocks import Sine, SineParams

    def loop(plant):
        return Diagram([plant, Sine("s", SineParams(amplitude=1.0, frequency=2.0))], connect={"m.u": "s.y"})

    grid = Grid(dt=1e-3, T=1.0)
    fun, hand = simulate(loop(meter()), grid=grid), simulate(loop(Meter("m")), grid=grid)
    for key in ("m.y", "m.u_seen", "m.x.x"):
        np.testing.assert_allclose(fun[key], hand[key], rtol=0, atol=1e-12, err_msg=key)
    np.testing.assert_allclose(fun["m.u_seen"], np.sin(4.0 * np.pi * fun.time), atol=1e-12)  # u at the same instant


def test_check_block_passes():
    check_block(pendulum(x0=(0.2, 0.0)))
    check_block(meter())


# --------------------------------------------------------------------------- mistakes, named


def _plant(f, h=None, **kw):
    return FunctionPlant("pend", f, h, **{"states": ("theta", "omega"), **kw})


@pytest.mark.parametrize("kw, match", [
    ({"f": lambda t, x, u, p: (x[1], -x[0], 0.0)},
     r"FunctionPlant 'pend': f\(t, x, u, p\) at t = 0, x = \(0\.0, 0\.0\), u = \(0\.0,\) returned 3 values; "
     r"plant 'pend' has 2 states \('theta', 'omega'\)"),
    ({"f": lambda t, x, u, p: -x[0]}, r"f\(t, x, u, p\) .* returned 1 value; plant 'pend' has 2 states"),
    ({"f": lambda t, x, u, p: (x[1], "fast")}, r"value 1 is 'fast' \(str\); f must return one real number per "
                                               r"value"),
    ({"f": lambda t, x, u, p: (x[1], x)}, r"value 1 is array\(\[0\., 0\.\]\) \(ndarray\)"),
    ({"f": lambda t, x, u, p: (x[1], 1.0 / x[0])}, r"value 1 is inf; f must give finite values at the initial "
                                                   r"state \(give x0"),
    ({"f": lambda t, x, u, p: None}, r"f\(t, x, u, p\) .* returned None; f returns dx/dt"),
    ({"f": lambda t, x, u, p: (x[1], -p.k * x[0])}, r"raised AttributeError: .*'k'.* \(p has g\)"),
    ({"f": lambda t, x, u, p: (x[1], -x[2])}, r"raised IndexError: .* \(x has 2 entries, u 1;"),
    ({"f": lambda t, x: (x[1], -x[0])}, r"f takes \(t, x\); it is called as f\(t, x, u, p\).*autonomous plant "
                                        r"still takes u"),
    ({"f": "x'' = -x"}, r"f must be a Python function f\(t, x, u, p\)"),
    ({"h": lambda t, x, u, p: (x[0], x[1])}, r"h\(t, x, u, p\) .* returned 2 values; plant 'pend' has outputs "
                                             r"\{'theta': 1\} \(total width 1\)"),
])
def test_wrong_functions_are_refused_with_what_was_expected(kw, match):
    opts = {"f": lambda t, x, u, p: (x[1], -p.g * x[0]), "outputs": {"theta": 1}, "params": {"g": 9.81}, **kw}
    with pytest.raises((KernelError, TypeError), match=match):
        _plant(**opts)


@pytest.mark.parametrize("kw, err, match", [
    ({"params": {"_g": 1.0}}, ValueError, r"parameter name '_g' must be an identifier not starting with '_'"),
    ({"params": {"g": "big"}}, TypeError, r"params\['g'\] = 'big'; expected a number, an array of numbers, "
                                          r"\(value, unit\)"),
    ({"params": {"g": (float("nan"), "m/s^2")}}, ValueError, r"PendParams\.g=nan \[m/s\^2\] must be finite"),
    ({"params": [1.0]}, TypeError, r"params must be a dict"),
    ({"x0": (1.0,)}, ValueError, r"x0=\[1\.0\] must be 2 finite numbers, one per state \('theta', 'omega'\)"),
    ({"states": ()}, ValueError, r"states=\(\) must be a non-empty tuple"),
    ({"inputs": {"tau": 0}}, ValueError, r"inputs port 'tau' has width 0; expected an integer >= 1"),
    ({"outputs": {"y": 1}}, ValueError, r"outputs \{'y': 1\} have total width 1; without h the outputs are the 2 "
                                        r"states \(give h\)"),
    ({"feedthrough": "yes"}, TypeError, r"feedthrough='yes' must be True, False or None"),
])
def test_malformed_declarations_are_refused(kw, err, match):
    with pytest.raises(err, match=match):
        _plant(lambda t, x, u, p: (x[1], -x[0]), **kw)


def test_a_paramclass_instance_is_accepted_and_batched_like_any_block():
    plant = FunctionPlant("pend", pend_f, pend_h, states=("theta", "omega"), inputs={"tau": 1},
                          outputs={"theta": 1}, params=PendParams(l=2.0))
    assert plant.Params is PendParams and plant.params.l == 2.0
    with pytest.raises(TypeError, match=r"not a slidingmode.params.paramclass"):
        import dataclasses

        FunctionPlant("p", pend_f, states=2, params=dataclasses.make_dataclass("Plain", [("g", float, 1.0)])())


def test_a_function_numba_cannot_compile_is_named_with_its_line():
    import fractions

    def stiff(t, x, u, p):
        k = fractions.Fraction(1, 2)  # a Python object: fine in Python, not in nopython mode
        return (x[1], -float(k) * x[0])

    plant = FunctionPlant("osc", stiff, states=("q", "v"), inputs={})
    with pytest.raises(KernelError, match=r"(?s)FunctionPlant 'osc': f\(t, x, u, p\) does not compile \(line \d+ "
                                          r"of .*test_function_plant.py: `k = fractions.Fraction\(1, 2\).*`\).*"
                                          r"f is compiled by Numba in nopython mode"):
        simulate(Diagram([plant], connect={}), grid=Grid(dt=1e-3, T=0.01))
    with pytest.raises(KernelError, match=r"FunctionPlant 'osc': f\(t, x, u, p\) does not compile"):
        check_block(plant)


# --------------------------------------------------------------------------- caches


def test_two_plants_with_the_same_names_and_other_functions_never_share_a_loop():
    grid = Grid(dt=1e-3, T=1.0)

    def osc(rate):
        return FunctionPlant("pend", lambda t, x, u, p: (x[1], -rate * x[0] + u[0]), states=("theta", "omega"),
                             inputs={"tau": 1}, outputs={"theta": 1, "omega": 1}, x0=(1.0, 0.0))

    a = simulate(open_loop(osc(1.0)), grid=grid)
    b = simulate(open_loop(osc(4.0)), grid=grid)  # same names, layout and code; another closure value
    np.testing.assert_allclose(a["pend.theta"], np.cos(grid_t(grid)), atol=1e-9)
    np.testing.assert_allclose(b["pend.theta"], np.cos(2.0 * grid_t(grid)), atol=1e-9)


def grid_t(grid):
    return np.arange(grid.n + 1) * grid.dt


def test_the_same_functions_reuse_the_compiled_loop():
    from slidingmode.engine._memo import LOOPS

    grid = Grid(dt=1e-3, T=0.1)
    first = pendulum(x0=(0.1, 0.0))
    a = simulate(pid_loop(first), grid=grid)
    n = len(LOOPS)
    again = pendulum(x0=(0.1, 0.0))  # rebuilt from the same functions: the same kernels
    assert again.deriv is first.deriv and again.output is first.output and type(again) is not type(first)
    b = simulate(pid_loop(again), grid=grid)
    c = simulate(pid_loop(first), grid=grid)
    assert len(LOOPS) == n
    np.testing.assert_array_equal(a["pend.theta"], b["pend.theta"])
    np.testing.assert_array_equal(a["pend.theta"], c["pend.theta"])


USER = '''
def f(t, x, u, p):
    return (x[1], -RATE * x[0])
'''

RUN = '''
import json, math
from slidingmode import Diagram, Grid, simulate
from slidingmode.blocks import FunctionPlant
from slidingmode.engine import _cache
import userplant
plant = FunctionPlant("osc", userplant.f, states=("q", "v"), inputs={}, x0=(1.0, 0.0))
res = simulate(Diagram([plant], connect={}), grid=Grid(dt=1e-3, T=1.0))
print(json.dumps({"q": float(res["osc.q"][-1]), "stats": _cache.STATS}))
'''


def _python(tmp_path: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "SLIDINGMODE_NO_CACHE"}
    env.update(NUMBA_CACHE_DIR=str(tmp_path / "numba"), SLIDINGMODE_CACHE_DIR=str(tmp_path / "sm"),
               PYTHONPATH=os.pathsep.join([str(tmp_path), *sys.path]))
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(RUN)], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-4000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_on_disk_loop_cache_serves_an_unchanged_f_and_never_a_stale_one(tmp_path):
    (tmp_path / "userplant.py").write_text("RATE = 1.0\n" + USER)
    cold = _python(tmp_path)
    assert cold["stats"]["written"] == 1 and abs(cold["q"] - math.cos(1.0)) < 1e-9
    warm = _python(tmp_path)
    assert warm["stats"]["reused"] == 1 and warm["stats"]["written"] == 0 and warm["q"] == cold["q"]
    (tmp_path / "userplant.py").write_text("RATE = 4.0\n" + USER)  # a global that f reads
    edited = _python(tmp_path)
    assert edited["stats"]["written"] == 1 and abs(edited["q"] - math.cos(2.0)) < 1e-9


# --------------------------------------------------------------------------- symbolic


def test_symbolic_model_traces_f_and_h():
    sp = pytest.importorskip("sympy")
    from slidingmode.design import symbolic_model

    m = symbolic_model(pendulum())
    theta, omega = m.x
    (tau,) = m.u
    g, ell, mass, b = m.p
    expected = sp.Matrix([omega, -g / ell * sp.sin(theta) - b * omega + tau / (mass * ell**2)])
    assert sp.simplify(m.f - expected) == sp.zeros(2, 1)
    assert m.h == sp.Matrix([theta]) and m.outputs == {"theta": [0]}
    spring = symbolic_model(FunctionPlant("spring", spring_f, states=("pos", "vel"), params={"m": 1.0, "k": 4.0}))
    assert spring.h == sp.Matrix(list(spring.x))  # no h: y = x
