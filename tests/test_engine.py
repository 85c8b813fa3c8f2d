"""Engine contracts: integrator orders, ZOH and update order, delays, events, batches, backends."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slidingmode import Diagram, Event, Grid, SimConfig, simulate
from slidingmode.blocks import (
    Constant,
    ConstantParams,
    ContinuousBlock,
    Delay,
    DiscreteBlock,
    FunctionSource,
    Gain,
    GainParams,
    Integrator,
    Mux,
    Noise,
    NoiseParams,
    Saturation,
    SaturationParams,
    Sine,
    SineParams,
    Sum,
)
from slidingmode.engine import TABLEAUX, generate_source, make_plan
from slidingmode.params import param, paramclass
from slidingmode.plants import SMIB3, smib3_equilibrium

# --------------------------------------------------------------------------- user-defined blocks
# Written in plain Python/NumPy syntax: the engine compiles them with Numba.


@paramclass
class ForcedParams:
    a: float = param(1.0, unit="1/s", doc="decay rate", gt=0)


def forced_deriv(t, x, u, p, dx):
    dx[0] = -p.a * x[0] + math.sin(t)


def forced_output(t, x, u, p, y):
    y[0] = x[0]


class Forced(ContinuousBlock):
    """dx/dt = -a x + sin t; exact solution known (user-defined plant)."""

    Params = ForcedParams
    deriv = staticmethod(forced_deriv)
    output = staticmethod(forced_output)

    def __init__(self, name, params=None):
        self.inputs, self.outputs, self.states = {}, {"y": 1}, ("x",)
        super().__init__(name, params)


def forced_exact(t, a, x0):
    c = x0 + 1.0 / (1.0 + a * a)
    return c * np.exp(-a * t) + (a * np.sin(t) - np.cos(t)) / (1.0 + a * a)


def sampler_update(x, u, p, tau, y):
    """Holds its input and counts its own samples (state 0) and keeps the sample time (state 1)."""
    y[0] = u[0]
    x[0] = x[0] + 1.0
    x[1] = x[1] + tau


class Sampler(DiscreteBlock):
    kernels = {"exact": sampler_update}

    def __init__(self, name, *, sample_period):
        self.inputs, self.outputs, self.states = {"u": 1}, {"y": 1}, ("count", "clock")
        super().__init__(name, sample_period=sample_period)


def plus_one_update(x, u, p, tau, y):
    y[0] = u[0] + 1.0


class PlusOne(DiscreteBlock):
    kernels = {"exact": plus_one_update}

    def __init__(self, name, *, sample_period):
        self.inputs, self.outputs = {"u": 1}, {"y": 1}
        super().__init__(name, sample_period=sample_period)


@paramclass
class BlowupParams:
    c: float = param(1.0, unit="1/s", doc="growth coefficient", ge=0)


def blowup_deriv(t, x, u, p, dx):
    dx[0] = p.c * x[0] * x[0]


class Blowup(ContinuousBlock):
    """dx/dt = c x^2: finite escape at t = 1/(c x0)."""

    Params = BlowupParams
    deriv = staticmethod(blowup_deriv)
    output = staticmethod(forced_output)

    def __init__(self, name, params=None):
        self.inputs, self.outputs, self.states = {}, {"y": 1}, ("x",)
        super().__init__(name, params)


# --------------------------------------------------------------------------- integrators


@pytest.mark.parametrize("method, order", [(name, tab.order) for name, tab in sorted(TABLEAUX.items())])
def test_integrator_convergence_order(method, order):
    loop = Diagram([Forced("f")], connect={})
    dts = np.array([0.1, 0.05, 0.025, 0.0125])
    errs = []
    for dt in dts:
        res = simulate(loop, {"f": [0.5]}, grid=Grid(dt=float(dt), T=2.0), config=SimConfig(integrator=method))
        errs.append(np.max(np.abs(res["f.y"] - forced_exact(res.time, 1.0, 0.5))))
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert abs(slope - order) < 0.15, (method, slope, errs)


def test_user_defined_plant_runs_compiled_and_matches_exact():
    loop = Diagram([Forced("f", ForcedParams(a=2.0))], connect={})
    res = simulate(loop, {"f": [1.0]}, grid=Grid(dt=1e-3, T=3.0))
    assert res.status == "ok"
    np.testing.assert_allclose(res["f.y"], forced_exact(res.time, 2.0, 1.0), atol=1e-12)
    assert "K0_1(" in generate_source(make_plan(loop, "rk4"))  # one fused loop calls the kernel


# --------------------------------------------------------------------------- sampling


def test_zoh_controller_at_1ms_sees_exactly_its_samples():
    dt, Ts = 1e-4, 1e-3
    clock = FunctionSource("clock", _identity)
    loop = Diagram([clock, Sampler("s", sample_period=Ts)], connect={"s.u": "clock.y"})
    res = simulate(loop, grid=Grid(dt=dt, T=0.05))
    k = np.arange(res.time.size)
    held = (k // 10) * 10 * dt  # the value at the last sample instant t_j = j Ts
    np.testing.assert_allclose(res["s.y"], held, rtol=0, atol=1e-15)
    # the block ran exactly once per sample instant, t = 0 included
    np.testing.assert_array_equal(res["s.x.count"], k // 10 + 1)
    np.testing.assert_allclose(res["s.x.clock"], (k // 10 + 1) * Ts, rtol=1e-12)


def _identity(t):
    return t


def test_update_order_within_a_sample_instant():
    """Feedthrough discrete blocks run source-first: B sees A's output of the same instant."""
    clock = FunctionSource("clock", _identity)
    a, b = PlusOne("a", sample_period=2e-3), PlusOne("b", sample_period=1e-3)
    # declared in reverse order on purpose: the engine orders by data dependence
    loop = Diagram([b, a, clock], connect={"b.u": "a.y", "a.u": "clock.y"})
    res = simulate(loop, grid=Grid(dt=1e-3, T=0.01))
    k = np.arange(res.time.size)
    np.testing.assert_allclose(res["a.y"], (k // 2) * 2e-3 + 1.0, atol=1e-15)
    np.testing.assert_allclose(res["b.y"], res["a.y"] + 1.0, atol=1e-15)
    assert make_plan(loop, "rk4").slots[-1].name == "b"


def test_sample_period_must_be_a_multiple_of_dt():
    loop = Diagram([Constant("c"), PlusOne("a", sample_period=2.5e-4)], connect={"a.u": "c.y"})
    with pytest.raises(ValueError, match="sample_period of block 'a'=0.00025 is not an integer multiple"):
        simulate(loop, grid=Grid(dt=1e-4, T=0.01))


# --------------------------------------------------------------------------- delay


def test_delay_output_is_input_shifted():
    src = Sine("s", SineParams(amplitude=1.0, frequency=3.0, phase=0.3))
    loop = Diagram([src, Gain("g", GainParams(k=2.0)), Mux("m", widths=(1, 1)),
                    Delay("d", delay=0.05, sample_period=1e-3, width=2), Delay("d1", delay=0.002, sample_period=1e-3)],
                   connect={"g.u": "s.y", "m.u0": "s.y", "m.u1": "g.y", "d.u": "m.y", "d1.u": "s.y"})
    res = simulate(loop, grid=Grid(dt=1e-3, T=0.5))
    u = np.stack([res["s.y"], res["g.y"]], axis=-1)
    np.testing.assert_array_equal(res["d.y"][:50], 0.0)
    np.testing.assert_array_equal(res["d.y"][50:], u[:-50])
    np.testing.assert_array_equal(res["d1.y"][2:], res["s.y"][:-2])


def test_delay_breaks_algebraic_loops_and_plain_loops_raise():
    with pytest.raises(ValueError, match=r"algebraic loop.*g\.u <- s\.y.*s\.u0 <- g\.y|algebraic loop"):
        Diagram([Sum("s", signs="+"), Gain("g")], connect={"s.u0": "g.y", "g.u": "s.y"})
    loop = Diagram([Sum("s", signs="++"), Gain("g", GainParams(k=0.5)), Delay("d", delay=1e-3, sample_period=1e-3),
                    Constant("one", ConstantParams(value=[1.0]))],
                   connect={"s.u0": "one.y", "s.u1": "d.y", "g.u": "s.y", "d.u": "g.y"})
    res = simulate(loop, grid=Grid(dt=1e-3, T=0.1))
    # y_k = 0.5 (1 + y_(k-1)) -> 1
    assert abs(res["g.y"][-1] - 1.0) < 1e-12


# --------------------------------------------------------------------------- events


def test_event_switches_parameters_at_its_step():
    loop = Diagram([Constant("c", ConstantParams(value=[1.0])), Gain("g", GainParams(k=1.0)), Integrator("x")],
                   connect={"g.u": "c.y", "x.u": "g.y"},
                   events=[Event("up", at=0.3, set={"g.k": 3.0}), Event("down", at=0.7, set={"g.k": -1.0})])
    res = simulate(loop, {"x": [0.0]}, grid=Grid(dt=0.01, T=1.0))
    k = np.arange(res.time.size)
    expect_k = np.where(k < 30, 1.0, np.where(k < 70, 3.0, -1.0))
    np.testing.assert_array_equal(res["g.y"], expect_k)
    # integral of the piecewise-constant input: 0.3 + 3*0.4 - 0.3 = 1.2 (exact for any RK method)
    assert abs(res["x.y"][-1] - 1.2) < 1e-12


def test_event_times_batch_and_order_independent_of_declaration():
    loop = Diagram([Constant("c", ConstantParams(value=[1.0])), Gain("g"), Integrator("x")],
                   connect={"g.u": "c.y", "x.u": "g.y"},
                   events=[Event("off", at=[0.5, 0.2], set={"g.k": 0.0}),
                           Event("on", at=0.4, set={"g.k": 2.0})])
    res = simulate(loop, {"x": [0.0]}, grid=Grid(dt=0.01, T=1.0))
    # run 0: k=1 until 0.4, 2 until 0.5, then 0 -> 0.4 + 0.2 = 0.6
    # run 1: off at 0.2 then on at 0.4 -> 0.2 + 2*0.6 = 1.4
    np.testing.assert_allclose(res["x.y"][:, -1], [0.6, 1.4], atol=1e-12)


def test_event_validation():
    with pytest.raises(ValueError, match="event 'e' sets 'g.kk'"):
        Diagram([Gain("g"), Constant("c")], connect={"g.u": "c.y"}, events=[Event("e", at=0.1, set={"g.kk": 1})])
    loop = Diagram([Gain("g"), Constant("c")], connect={"g.u": "c.y"}, events=[Event("e", at=0.105, set={"g.k": 1})])
    with pytest.raises(ValueError, match="Event 'e' time at=0.105 is not an integer multiple of dt=0.01"):
        simulate(loop, grid=Grid(dt=0.01, T=1.0))
    with pytest.raises(ValueError, match=r"Event 'e': SaturationParams.limit=-1.0 \[input unit\] must be > 0"):
        Diagram([Saturation("s"), Constant("c")], connect={"s.u": "c.y"},
                events=[Event("e", at=0.1, set={"s.limit": -1.0})])


def test_smib_fault_event_changes_network_and_keeps_state_continuous():
    plant = SMIB3("plant")
    efd = smib3_equilibrium(plant.params, delta=0.744)[1]
    loop = Diagram([plant, Constant("efd", ConstantParams(value=[efd]))], connect={"plant.Efd": "efd.y"},
                   events=[Event("fault", at=0.1, set={"plant.V_th": 0.0, "plant.X_th": 0.47}),
                           Event("clear", at=0.2, set={"plant.V_th": 1.0, "plant.X_th": 0.92})])
    res = simulate(loop, grid=Grid(dt=1e-3, T=0.3))
    te = res["plant.Te"]
    assert abs(te[99] - 0.6) < 1e-9 and abs(te[100]) < 1e-12  # bolted fault: no power transfer
    assert np.max(np.abs(np.diff(res["plant.x.delta"]))) < 1e-2  # states do not jump


# --------------------------------------------------------------------------- batches and backends


def _smib_loop():
    plant = SMIB3("plant")
    x_eq, efd = smib3_equilibrium(plant.params, delta=0.744)
    blocks = [plant, Constant("ref", ConstantParams(value=[0.744])), Sum("err", signs="+-"),
              Gain("k", GainParams(k=-2.0)), Constant("ff", ConstantParams(value=[efd])), Sum("u", signs="++"),
              Sampler("zoh", sample_period=1e-3), Saturation("amp", SaturationParams(limit=6.0))]
    connect = {"err.u0": "plant.delta", "err.u1": "ref.y", "k.u": "err.y", "zoh.u": "k.y",
               "u.u0": "zoh.y", "u.u1": "ff.y", "amp.u": "u.y", "plant.Efd": "amp.y"}
    return Diagram(blocks, connect=connect), x_eq


def test_equilibrium_stays_put():
    loop, x_eq = _smib_loop()
    res = simulate(loop, {"plant": x_eq}, grid=Grid(dt=1e-3, T=2.0))
    assert np.max(np.abs(res["plant.x.delta"] - 0.744)) < 1e-12
    assert np.max(np.abs(res["plant.x.omega"] - 377.0)) < 1e-10


def test_batch_equals_single_bit_for_bit():
    loop, x_eq = _smib_loop()
    grid = Grid(dt=1e-3, T=1.0)
    H = np.array([2.5, 3.542, 5.0])
    deltas = np.array([0.9, 0.8, 0.6])
    x0 = np.tile(x_eq, (3, 1))
    x0[:, 0] = deltas
    P = loop.params.with_values({"plant.H": H})
    batch = simulate(loop, {"plant": x0}, grid=grid, params=P)
    for i in range(3):
        x0i = x_eq.copy()
        x0i[0] = deltas[i]
        one = simulate(loop, {"plant": x0i}, grid=grid, params=loop.params.with_values({"plant.H": H[i]}))
        for key in ("plant.delta", "plant.x.Eq", "amp.y"):
            np.testing.assert_array_equal(batch[key][i], one[key])
        assert batch.params[i]["plant.H"] == H[i]


def test_compiled_equals_reference_on_a_smooth_loop():
    loop, x_eq = _smib_loop()
    x0 = x_eq.copy()
    x0[0] = 0.9
    grid = Grid(dt=1e-3, T=0.5)
    for method in ("euler", "heun", "rk4"):
        cfg = SimConfig(integrator=method)
        a = simulate(loop, {"plant": x0}, grid=grid, config=cfg)
        b = simulate(loop, {"plant": x0}, grid=grid, config=cfg, backend="numpy")
        for key in a.signals:
            np.testing.assert_allclose(a[key], b[key], rtol=1e-10, atol=1e-12 * np.max(np.abs(b[key]) + 1))


def test_diverging_run_reports_block_and_time_while_others_complete():
    loop = Diagram([Blowup("b")], connect={})
    res = simulate(loop, {"b": [[1.0], [-1.0]]}, grid=Grid(dt=1e-3, T=2.0), config=SimConfig(integrator="euler"))
    assert list(res.status) == ["diverged", "ok"]
    assert "block 'b'" in res.messages[0] and "t = " in res.messages[0]
    t_fail = float(res.messages[0].split("t = ")[1].split(" s")[0])
    assert 1.0 < t_fail < 2.0  # finite escape time 1/x0 = 1 s (Euler escapes a bit later)
    assert np.isnan(res["b.y"][0, -1]) and np.isfinite(res["b.y"][1]).all()
    assert abs(res["b.y"][1, -1] - (-1.0 / 3.0)) < 1e-3  # x(t) = -1/(1+t)


def test_decimation_and_record_subset():
    loop, x_eq = _smib_loop()
    full = simulate(loop, {"plant": x_eq + [0.1, 0, 0]}, grid=Grid(dt=1e-3, T=1.0))
    dec = simulate(loop, {"plant": x_eq + [0.1, 0, 0]}, grid=Grid(dt=1e-3, T=1.0),
                   config=SimConfig(record=["plant.delta", "amp"], decimation=10))
    assert set(dec.signals) == {"plant.delta", "amp.y"}
    np.testing.assert_array_equal(dec.time, full.time[::10])
    np.testing.assert_array_equal(dec["plant.delta"], full["plant.delta"][::10])
    with pytest.raises(KeyError, match="unknown signal 'plant.nope'"):
        simulate(loop, grid=Grid(dt=1e-3, T=1.0), config=SimConfig(record=["plant.nope"]))


def test_noise_is_seeded_bounded_and_batch_consistent():
    loop = Diagram([Constant("c"), Noise("n", NoiseParams(amplitude=0.5), sample_period=1e-3)], connect={"n.u": "c.y"})
    grid = Grid(dt=1e-3, T=2.0)
    a = simulate(loop, grid=grid, seed=7)["n.y"]
    b = simulate(loop, grid=grid, seed=7)["n.y"]
    c = simulate(loop, grid=grid, seed=8)["n.y"]
    batch = simulate(loop, grid=grid, seed=[8, 7])["n.y"]
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(batch[1], a)
    np.testing.assert_array_equal(batch[0], c)
    assert not np.array_equal(a, c)
    assert np.max(np.abs(a)) <= 0.5 and abs(np.mean(a)) < 0.03 and abs(np.std(a) - 0.5 / math.sqrt(3)) < 0.02
    ref = simulate(loop, grid=Grid(dt=1e-3, T=0.1), seed=7, backend="numpy")["n.y"]
    np.testing.assert_array_equal(ref, a[:101])
    with pytest.raises(ValueError, match="starts from the run's seed; pass seed"):
        simulate(loop, {"n.x.count": 5.0}, grid=grid)


@pytest.mark.parametrize("backend", ["c", "numba"])
def test_compiled_loop_is_reused_across_parameter_values(backend):
    from slidingmode.engine._memo import LOOPS as _CACHE
    loop, x_eq = _smib_loop()
    simulate(loop, {"plant": x_eq}, grid=Grid(dt=1e-4, T=0.01), backend=backend)
    n = len(_CACHE)
    simulate(loop, {"plant": x_eq}, grid=Grid(dt=1e-4, T=0.02), params=loop.params.with_values({"plant.H": 4.0}),
             backend=backend)
    loop2, _ = _smib_loop()  # a new but structurally identical diagram
    simulate(loop2, {"plant": x_eq}, grid=Grid(dt=2e-4, T=0.01), seed=3, backend=backend)
    assert len(_CACHE) == n
    # a discrete block sampled at every step is a specialised loop (its sample flag a constant), and so is
    # another selection of recorded signals (written with literal indices)
    def loop_of(grid, config=SimConfig()):
        before = set(_CACHE)
        simulate(loop, {"plant": x_eq}, grid=grid, config=config, backend=backend)
        return set(_CACHE) - before

    mine = make_plan(loop, "rk4").structure_key()
    every_step = {key.every for key in set(_CACHE) | loop_of(Grid(dt=1e-3, T=0.01))
                  if key.structure == mine and key.backend == backend}
    assert len(every_step) == 2  # the sampler's flag: counted (dt = 1e-4) or constant (dt = Ts = 1e-3)
    assert len(loop_of(Grid(dt=1e-4, T=0.01), SimConfig(record=["plant.delta", "zoh.y"]))) == 1


# --------------------------------------------------------------------------- array parameters


@paramclass
class LinearParams:
    A: np.ndarray = param([[0.0, 1.0], [-1.0, 0.0]], unit="1/s", doc="state matrix", ndim=2)


def linear_deriv(t, x, u, p, dx):
    n = x.shape[0]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += p.A[i, j] * x[j]
        dx[i] = acc


def linear_output(t, x, u, p, y):
    for i in range(x.shape[0]):
        y[i] = x[i]


class Linear(ContinuousBlock):
    """dx/dt = A x; the state size follows from the matrix parameter (like an n-machine plant)."""

    Params = LinearParams
    deriv = staticmethod(linear_deriv)
    output = staticmethod(linear_output)

    def __init__(self, name, params=None):
        params = params if params is not None else LinearParams()
        n = params.A.shape[0]
        self.inputs, self.outputs, self.states = {}, {"y": n}, tuple(f"x{i}" for i in range(n))
        super().__init__(name, params)

    def check_params(self, params):
        if params.A.shape[-2:] != (len(self.states),) * 2:
            raise ValueError(f"Linear '{self.name}': A has shape {params.A.shape}, expected {(len(self.states),) * 2}")


def test_matrix_parameters_batch_and_switch_by_event():
    from scipy.linalg import expm

    A1 = np.array([[0.0, 1.0, 0.0], [-2.0, -0.3, 1.0], [0.0, 0.0, -1.0]])
    A2 = 0.5 * A1.T
    loop = Diagram([Linear("lin", LinearParams(A=A1))], connect={},
                   events=[Event("switch", at=0.5, set={"lin.A": A2})])
    x0 = np.array([1.0, 0.0, 0.5])
    grid = Grid(dt=1e-3, T=1.0)
    res = simulate(loop, {"lin": x0}, grid=grid)
    exact = expm(0.5 * A2) @ expm(0.5 * A1) @ x0
    np.testing.assert_allclose(res["lin.y"][-1], exact, rtol=1e-10)
    # a batch of matrices: run i equals the single run with A_i
    As = np.stack([A1, 2.0 * A1])
    batch = simulate(loop, {"lin": x0}, grid=grid, params=loop.params.with_values({"lin.A": As}))
    one = simulate(loop, {"lin": x0}, grid=grid, params=loop.params.with_values({"lin.A": 2.0 * A1}))
    np.testing.assert_array_equal(batch["lin.y"][1], one["lin.y"])
    with pytest.raises(ValueError, match=r"Linear 'lin': A has shape \(2, 2\), expected \(3, 3\)"):
        simulate(loop, {"lin": x0}, grid=grid, params=loop.params.with_values({"lin.A": np.eye(2)}))


def test_batched_event_values_count_in_the_batch_and_are_recorded():
    loop = Diagram([Constant("c", ConstantParams(value=[1.0])), Gain("g"), Integrator("x")],
                   connect={"g.u": "c.y", "x.u": "g.y"},
                   events=[Event("kick", at=0.5, set={"g.k": [2.0, 3.0, 4.0]})])
    res = simulate(loop, {"x": [0.0]}, grid=Grid(dt=0.01, T=1.0))
    np.testing.assert_allclose(res["x.y"][:, -1], [1.5, 2.0, 2.5], atol=1e-12)
    assert [p["kick.set.g.k"] for p in res.params] == [2.0, 3.0, 4.0]
    with pytest.raises(ValueError, match=r"batch lengths differ|different lengths"):
        simulate(loop, {"x": [[0.0]] * 2}, grid=Grid(dt=0.01, T=1.0))
    with pytest.raises(ValueError, match=r"different lengths: .*Event 'bad'\.set\['g\.k'\] has 3"):
        Diagram([Constant("c"), Gain("g")], connect={"g.u": "c.y"},
                events=[Event("bad", at=[0.1, 0.2], set={"g.k": [1.0, 2.0, 3.0]})])
    with pytest.raises(ValueError, match=r"Event 'e': SaturationParams\.limit=-1\.0"):
        Diagram([Saturation("s"), Constant("c")], connect={"s.u": "c.y"},
                events=[Event("e", at=0.1, set={"s.limit": -1.0})])


def test_with_values_replaces_what_an_event_sets_batched_or_not():
    """``"event.set.block.field"``: the same runs as a diagram built with those event values (issue 21 part 5)."""
    def loop(k):
        return Diagram([Constant("c", ConstantParams(value=[1.0])), Gain("g"), Integrator("x")],
                       connect={"g.u": "c.y", "x.u": "g.y"}, events=[Event("kick", at=0.5, set={"g.k": k})])

    grid = Grid(dt=0.01, T=1.0)
    base = loop(2.0)
    moved = simulate(base, {"x": [0.0]}, grid=grid,
                     params=base.params.with_values({"kick.set.g.k": [3.0, 4.0], "kick.at": [0.3, 0.6]}))
    built = simulate(loop([3.0, 4.0]), {"x": [0.0]}, grid=grid,
                     params=loop([3.0, 4.0]).params.with_values({"kick.at": [0.3, 0.6]}))
    np.testing.assert_array_equal(moved["x.y"], built["x.y"])
    np.testing.assert_allclose(moved["x.y"][:, -1], [0.3 + 0.7 * 3.0, 0.6 + 0.4 * 4.0], atol=1e-12)
    assert [p["kick.set.g.k"] for p in moved.params] == [3.0, 4.0]
    with pytest.raises(KeyError, match=r"event 'kick' sets \['g.k'\], not 'c.value': with_values replaces what an "
                                       r"event sets"):
        base.params.with_values({"kick.set.c.value": [2.0]})
    with pytest.raises(ValueError, match=r"Event 'kick': GainParams.*parameter 'kick.set.g.k'"):
        base.params.with_values({"kick.set.g.k": [[1.0, 2.0]]})


@pytest.mark.parametrize("method, order", [(name, tab.order) for name, tab in sorted(TABLEAUX.items())
                                           if tab.stages > 1])
def test_stage_order_holds_through_static_feedback(method, order):
    """x' = -x + sin t closed through a Gain and a Sum: the stages re-evaluate that static path."""
    loop = Diagram([Integrator("x"), Gain("k", GainParams(k=-1.0)), Sine("s", SineParams(frequency=1 / (2 * np.pi))),
                    Sum("u", signs="++")], connect={"k.u": "x.y", "u.u0": "k.y", "u.u1": "s.y", "x.u": "u.y"})
    dts = np.array([0.1, 0.05, 0.025])
    errs = []
    for dt in dts:
        res = simulate(loop, {"x": [0.5]}, grid=Grid(dt=float(dt), T=2.0), config=SimConfig(integrator=method))
        errs.append(np.max(np.abs(res["x.y"] - forced_exact(res.time, 1.0, 0.5))))
    assert abs(np.polyfit(np.log(dts), np.log(errs), 1)[0] - order) < 0.2


def test_stages_skip_outputs_that_feed_no_plant():
    """In the SMIB loop only discrete blocks read the plant: the RK stages evaluate no output at all."""
    loop, _ = _smib_loop()
    plan = make_plan(loop, "rk4")
    assert not any(s.live for s in plan.slots)
    src = generate_source(plan)
    assert src.count("K0_0(") == 1  # the plant's output: once per step, in the evaluation pass


def test_outputs_read_only_at_sample_instants_are_refreshed_then_and_when_recording():
    """The plant output feeds only a 1 ms sampler (dt = 0.1 ms): the compiled loop refreshes it at the
    sampler's instants and at recording steps (decimation 3), and still equals the unpruned reference."""
    loop, x_eq = _smib_loop()
    plan = make_plan(loop, "rk4")
    plant = next(s for s in plan.slots if s.name == "plant")
    zoh = next(s for s in plan.slots if s.name == "zoh")
    assert plant.when == (zoh.index,)
    assert f"if rec or s{zoh.index}:" in generate_source(plan)
    x0 = x_eq + [0.15, 0.0, 0.0]
    cfg = SimConfig(decimation=3)
    a = simulate(loop, {"plant": x0}, grid=Grid(dt=1e-4, T=0.3), config=cfg)
    b = simulate(loop, {"plant": x0}, grid=Grid(dt=1e-4, T=0.3), config=cfg, backend="numpy")
    for key in a.signals:
        np.testing.assert_allclose(a[key], b[key], rtol=1e-12, atol=1e-14, err_msg=key)
