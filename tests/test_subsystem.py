"""Subsystems: flattening, dotted-path addressing everywhere, nesting, fan-out, independence of repeated uses."""

from __future__ import annotations

import numpy as np
import pytest

from slidingmode import Diagram, Event, Grid, SimConfig, Subsystem, simulate
from slidingmode._paths import split_path
from slidingmode.blocks import Constant, ConstantParams, Gain, GainParams, Integrator, output_feedback
from slidingmode.plants import IntegratorChain

TAU = 1e-3
GRID = Grid(dt=TAU / 2, T=8.0)


def exc(name="exc", **kw):
    """Order-1 differentiator + QC r = 2 controller (eqs. 18.19-18.20) for sigma'' = u."""
    return output_feedback(name, 2, alpha=kw.pop("alpha", 4.0), L=kw.pop("L", 10.0), sample_period=TAU, **kw)


def machine(name, of=None):
    """A machine subsystem: a double integrator closed by its own output-feedback pair; output port y = sigma."""
    of = exc() if of is None else of
    return Subsystem(name, [IntegratorChain("plant", 2), of],
                     connect={"exc.sigma": "plant.y[0]", "plant.u": "exc.u"}, outputs={"y": "plant.y[0]"})


def two_machines():
    return Diagram([machine("g1"), machine("g2")], connect={})


X0 = {"g1.plant": [1.0, 0.0], "g2.plant": [-0.5, 0.5], "g1.exc.diff": [1.0, 0.0], "g2.exc.diff": [-0.5, 0.0]}


def test_n_output_feedback_subsystems_on_n_plants_each_converge():
    n = 3
    s0 = np.array([1.0, -0.5, 0.25])
    items, wires, x0 = [], {}, {}
    for i in range(n):
        items += [IntegratorChain(f"m{i}", 2), exc(f"exc{i}")]
        wires |= {f"exc{i}.sigma": f"m{i}.y[0]", f"m{i}.u": f"exc{i}.u"}
        x0 |= {f"m{i}": [s0[i], 0.0], **exc(f"exc{i}").x0(s0[i])}
    res = simulate(Diagram(items, connect=wires), x0, grid=GRID)
    assert res.ok
    tail = res.time >= 6.0
    for i in range(n):
        sigma = res[f"m{i}.y"][:, 0]
        assert np.max(np.abs(sigma[tail])) < 1e-3, i  # 2-sliding accuracy ~ tau^2 (Levant 2005)
        # the differentiator converges in finite time: z0 tracks sigma, z1 tracks sigma' to O(L tau)
        assert np.max(np.abs(res[f"exc{i}.diff.z"][tail, 0] - sigma[tail])) < 1e-4
        assert np.max(np.abs(res[f"exc{i}.diff.z"][tail, 1] - res[f"m{i}.y"][tail, 1])) < 3 * 10.0 * TAU
        assert abs(sigma[0] - s0[i]) < 1e-12


def test_flattening_names_blocks_by_path_and_copies_them():
    of = exc()
    d = two_machines()
    assert sorted(d.blocks) == ["g1.exc.ctrl", "g1.exc.diff", "g1.plant", "g2.exc.ctrl", "g2.exc.diff", "g2.plant"]
    assert all(b.name == p for p, b in d.blocks.items())  # a block's own messages show its path
    assert d.blocks["g1.exc.diff"] is not d.blocks["g2.exc.diff"]
    assert of.diff.name == "diff"  # the subsystem's blocks are untouched
    assert sorted(d.subsystems) == ["g1", "g1.exc", "g2", "g2.exc"]
    assert str(d.source("g2.exc.u")) == "g2.exc.ctrl.u[0:1]" and str(d.source("g1.y")) == "g1.plant.y[0:1]"
    assert str(d.connections[("g2.exc.diff", "f")]) == "g2.plant.y[0:1]"
    assert "g2.exc.diff.L" in d.params.keys() and d.params["g2.exc.diff.L"] == 10.0


def test_longest_prefix_resolution_never_splits_at_the_first_dot():
    assert split_path("g2.exc.diff.x.z0", {"g2.exc.diff", "g2"}) == ("g2.exc.diff", "x.z0")
    assert split_path("g2.exc.u", {"g2.exc.diff", "g2.exc"}) == ("g2.exc", "u")
    # a subsystem "k" holding a gain "k" whose parameter is "k": "k.k.k" is block "k.k", field "k"
    k = Subsystem("k", [Gain("k", GainParams(k=3.0))], connect={}, inputs={"u": "k.u"}, outputs={"y": "k.y"})
    x = Integrator("x")
    d = Diagram([k, x], connect={"k.u": "x.y", "x.u": "k.y"})
    assert d.params.split("k.k.k") == ("k.k", "k") and d.params["k.k.k"] == 3.0
    res = simulate(d, {"x.x.x0": 1.0}, grid=Grid(dt=1e-3, T=0.1), config=SimConfig(record=["k"]))
    assert sorted(res.signals) == ["k.k.y"]


def test_parameters_batches_and_batch_equals_single_runs():
    d = two_machines()
    Ls = np.array([5.0, 10.0, 40.0])
    P = d.params.with_values({"g2.exc.diff.L": Ls})
    assert P.batch_size == 3
    cfg = SimConfig(record=["g2.exc.diff.z", "g1.plant.y"])
    batch = simulate(d, X0, grid=GRID, params=P, config=cfg)
    assert [p["g2.exc.diff.L"] for p in batch.params] == list(Ls)
    for i, L in enumerate(Ls):
        single = simulate(d, X0, grid=GRID, params=d.params.with_values({"g2.exc.diff.L": float(L)}), config=cfg)
        np.testing.assert_array_equal(batch["g2.exc.diff.z"][i], single["g2.exc.diff.z"])
        # g1 does not see g2's parameter
        np.testing.assert_array_equal(batch["g1.plant.y"][i], batch["g1.plant.y"][0])


def test_x0_by_path_whole_batched_and_single_states():
    d = two_machines()
    short = Grid(dt=TAU / 2, T=0.05)
    whole = simulate(d, {**X0, "g2.exc.diff": [-0.5, 0.25]}, grid=short)
    single = simulate(d, {**X0, "g2.exc.diff.x.z1": 0.25}, grid=short)  # one state by its recorded name
    for k in whole.signals:
        np.testing.assert_array_equal(whole[k], single[k])
    assert single["g1.plant.x.s0"][0] == 1.0 and single["g2.plant.x.s1"][0] == 0.5
    s1 = np.array([0.1, 0.2, 0.3])
    batch = simulate(d, {**X0, "g1.plant.x.s1": s1, "g2.exc.diff": [[-0.5, 0.0]] * 3}, grid=short)
    assert batch.batch_shape == (3,)
    np.testing.assert_array_equal(batch["g1.plant.x.s1"][:, 0], s1)
    for i in range(3):
        one = simulate(d, {**X0, "g1.plant.x.s1": float(s1[i])}, grid=short)
        np.testing.assert_array_equal(batch["g1.exc.diff.z"][i], one["g1.exc.diff.z"])
    of = exc()
    assert list(of.x0(0.3, within="g2")) == ["g2.exc.diff"]
    np.testing.assert_array_equal(of.x0([0.3, 0.4])["exc.diff"], [[0.3, 0.0], [0.4, 0.0]])


def test_events_switch_an_inner_parameter_by_path():
    m = machine("g1")
    d = Diagram([m], connect={}, events=[Event("soft", at=2.0, set={"g1.exc.ctrl.alpha": 1.0})])
    res = simulate(d, {"g1.plant": [1.0, 0.0], "g1.exc.diff": [1.0, 0.0]}, grid=Grid(dt=TAU / 2, T=3.0),
                   config=SimConfig(record=["g1.exc.u", "g1.plant"]))
    u = res["g1.exc.u"]  # the subsystem port resolves to the recorded g1.exc.ctrl.u
    np.testing.assert_array_equal(u, res["g1.exc.ctrl.u"])
    assert "g1.exc.u" in res
    # the QC law is bounded by its magnitude: |u - u_ff| <= alpha (|Psi| <= 1), alpha = 4 then 1
    assert np.max(np.abs(u[res.time < 2.0])) > 1.5 and np.max(np.abs(u)) <= 4.0
    assert np.max(np.abs(u[res.time >= 2.0 + TAU])) <= 1.0
    assert res.params[0]["soft.set.g1.exc.ctrl.alpha"] == 1.0


def test_results_lookups_and_label_times_by_path():
    d = two_machines()
    res = simulate(d, X0, grid=Grid(dt=TAU / 2, T=0.01), config=SimConfig(record=["g2.exc", "g1.y"]))
    assert all(k.startswith("g2.exc.") or k == "g1.plant.y" for k in res.signals)
    np.testing.assert_array_equal(res["g1.y"], res["g1.plant.y"][:, 0])
    # the explicit (euler) differentiator's outputs estimate the next sample instant (MODELS.md §1)
    np.testing.assert_allclose(res.label_time("g2.exc.diff.z"), res.time + TAU)
    np.testing.assert_array_equal(res.label_time("g1.y"), res.time)
    assert res.meta["sample_periods"]["g2.exc.diff"] == TAU
    with pytest.raises(KeyError, match=r"subsystem port 'g2.y' is g2.plant.y\[0:1\], which was not recorded"):
        res["g2.y"]
    with pytest.raises(KeyError, match="unknown signal 'g2.exc.nope'"):
        simulate(d, X0, grid=Grid(dt=TAU / 2, T=0.01), config=SimConfig(record=["g2.exc.nope"]))


def test_errors_name_the_full_path():
    d = two_machines()
    with pytest.raises(KeyError, match=r"unknown block 'g2.exc.dif' in parameter 'g2.exc.dif.L'; "
                                        r"subsystem 'g2.exc' holds \['ctrl', 'diff'\]"):
        d.params.with_values({"g2.exc.dif.L": 1.0})
    with pytest.raises(KeyError, match=r"'g2.exc' is a subsystem, not a block"):
        d.params["g2.exc.L"]
    with pytest.raises(KeyError, match=r"block 'g2.exc.diff' \(LevantParams\) has no parameter 'LL'"):
        d.params["g2.exc.diff.LL"]
    with pytest.raises(ValueError, match=r"LevantParams.L=-1.0 .* must be > 0 \(parameter 'g2.exc.diff.L'\)"):
        d.params.with_values({"g2.exc.diff.L": -1.0})
    with pytest.raises(ValueError, match=r"Levant 'g1.exc.diff': lam has 3"):
        simulate(d, X0, grid=GRID, params=d.params.with_values({"g1.exc.diff.lam": [1.5, 1.1, 1.0]}))
    with pytest.raises(ValueError, match=r"x0\['g2.exc.diff'\] has shape \(3,\); block 'g2.exc.diff' has 2 states"):
        simulate(d, {"g2.exc.diff": [0.0, 0.0, 0.0]}, grid=GRID)
    with pytest.raises(KeyError, match=r"x0 names unknown blocks or states \['g2.exc.diff.x.z7'\]"):
        simulate(d, {"g2.exc.diff.x.z7": 0.0}, grid=GRID)
    with pytest.raises(ValueError, match=r"event 'e' sets 'g1.exc.ctrl.alph'"):
        Diagram([machine("g1")], connect={}, events=[Event("e", at=0.0, set={"g1.exc.ctrl.alph": 1.0})])
    with pytest.raises(ValueError, match=r"Diagram: input 'exc.sigma' is not connected \(it feeds 'exc.diff.f'\)"):
        Diagram([IntegratorChain("m", 2), exc()], connect={"m.u": "exc.u"})
    with pytest.raises(ValueError, match=r"width mismatch: input 'exc.sigma' has width 1, source 'm.y' has width 2"):
        Diagram([IntegratorChain("m", 2), exc()], connect={"m.u": "exc.u", "exc.sigma": "m.y"})
    with pytest.raises(ValueError, match=r"input 'g1.exc.diff.f' is connected twice: by 'g1.exc.sigma' and by "
                                         r"'g1.exc.sigma'"):
        Diagram([machine("g1"), IntegratorChain("m", 2)], connect={"g1.exc.sigma": "m.y[0]", "m.u": "g1.y"})
    with pytest.raises(ValueError, match=r"names unknown block 'g1.ex'; subsystem 'g1' holds \['exc', 'plant'\]"):
        Diagram([machine("g1"), Integrator("x")], connect={"x.u": "g1.ex.u"})
    with pytest.raises(ValueError, match=r"subsystem 'g1.exc' has no output port 'v'; its output ports are \['u'\]"):
        Diagram([machine("g1"), Integrator("x")], connect={"x.u": "g1.exc.v"})


def test_subsystem_construction_errors():
    with pytest.raises(ValueError, match=r"Subsystem 'bad': input port 'e' feeds inputs of different widths"):
        Subsystem("bad", [Gain("a"), Gain("b", width=2)], connect={}, inputs={"e": ["a.u", "b.u"]})
    with pytest.raises(ValueError, match=r"Subsystem 'bad': input 'b.u' is fed twice: by 'b.u' and by input port"):
        Subsystem("bad", [Gain("a"), Gain("b")], connect={"b.u": "a.y"}, inputs={"e": ["a.u", "b.u"]})
    with pytest.raises(ValueError, match=r"port name 'a' is also the name of a member"):
        Subsystem("bad", [Gain("a")], connect={}, inputs={"a": "a.u"})
    with pytest.raises(ValueError, match=r"Subsystem 'bad': output port 'y' 'a.z' : block 'a' has no output 'z'"
                                         r"|Subsystem 'bad': output port 'y' 'a.z': block 'a' has no output 'z'"):
        Subsystem("bad", [Gain("a")], connect={}, outputs={"y": "a.z"})
    with pytest.raises(ValueError, match=r"Subsystem: name='g.1' must be an identifier"):
        Subsystem("g.1", [Gain("a")], connect={})
    with pytest.raises(TypeError, match=r"Subsystem 'bad': 3 is not a Block or a Subsystem"):
        Subsystem("bad", [3], connect={})


def test_fan_out_input_port_feeds_every_listed_input():
    sub = Subsystem("s", [Gain("k", GainParams(k=2.0)), Integrator("x")], connect={},
                    inputs={"e": ["k.u", "x.u"]}, outputs={"ky": "k.y", "xy": "x.y"})
    assert sub.inputs == {"e": 1} and sub.outputs == {"ky": 1, "xy": 1}
    assert sub.input_map == {"e": ["k.u", "x.u"]} and sub.paths == ["k", "x"]
    d = Diagram([Constant("one", ConstantParams(value=[1.0])), Integrator("ramp"), sub],
                connect={"ramp.u": "one.y", "s.e": "ramp.y"})
    assert d.connections[("s.k", "u")] == d.connections[("s.x", "u")]
    res = simulate(d, grid=Grid(dt=1e-3, T=0.5), config=SimConfig(record=["ramp.y", "s.ky", "s.xy"]))
    # e = t: the gain sees it (2t) and the integrator integrates it (t^2/2, exact under RK4)
    np.testing.assert_allclose(res["s.ky"], 2.0 * res.time, atol=1e-12)
    np.testing.assert_allclose(res["s.xy"], res.time ** 2 / 2, atol=1e-12)


def test_nested_subsystem_and_open_nested_port_wired_from_the_top():
    # g holds exc with its sigma port left open; the top diagram wires it by path
    g = Subsystem("g", [IntegratorChain("plant", 2), exc()], connect={"plant.u": "exc.u"},
                  outputs={"s": "plant.y[0]"})
    top = Subsystem("top", [g], connect={"g.exc.sigma": "g.s"}, outputs={"s": "g.s"})
    d = Diagram([top], connect={})
    assert sorted(d.blocks) == ["top.g.exc.ctrl", "top.g.exc.diff", "top.g.plant"]
    res = simulate(d, {"top.g.plant": [1.0, 0.0], **exc().x0(1.0, within="top.g")}, grid=GRID,
                   config=SimConfig(record=["top.s", "top.g.exc.diff"]))
    assert res.ok and np.max(np.abs(res["top.s"][res.time >= 6.0])) < 1e-3
    d2 = Diagram([g, Integrator("x")], connect={"g.exc.sigma": "g.s", "x.u": "g.exc.u"})
    assert str(d2.connections[("g.exc.diff", "f")]) == "g.plant.y[0:1]"


def test_a_subsystem_used_twice_gives_independent_blocks():
    of = exc()
    alone = Diagram([machine("g2", of)], connect={})
    twice = Diagram([machine("g1", of), machine("g2", of)], connect={})
    assert twice.blocks["g1.exc.ctrl"] is not twice.blocks["g2.exc.ctrl"]
    cfg = SimConfig(record=["g2.plant.y", "g1.exc.ctrl.u"])
    x0 = {"g2.plant": [-0.5, 0.5], "g2.exc.diff": [-0.5, 0.0]}
    P = twice.params.with_values({"g1.exc.ctrl.alpha": 0.5})
    res2 = simulate(twice, {**x0, "g1.plant": [1.0, 0.0]}, grid=GRID, params=P, config=cfg)
    res1 = simulate(alone, x0, grid=GRID, config=SimConfig(record=["g2.plant.y"]))
    # g1 runs with its own magnitude (|u| <= alpha); g2 evolves exactly as if it were alone
    assert np.max(np.abs(res2["g1.exc.ctrl.u"])) <= 0.5
    assert twice.params["g2.exc.ctrl.alpha"] == 4.0
    np.testing.assert_array_equal(res2["g2.plant.y"], res1["g2.plant.y"])
    # renamed copies of one subsystem at the top level are independent too
    a, b = of.renamed("a"), of.renamed("b")
    assert (a.name, b.name, of.name) == ("a", "b", "exc")
    d = Diagram([IntegratorChain("m", 2), IntegratorChain("n", 2), a, b],
                connect={"a.sigma": "m.y[0]", "m.u": "a.u", "b.sigma": "n.y[0]", "n.u": "b.u"})
    P = d.params.with_values({"b.diff.L": 20.0})
    assert P["a.diff.L"] == 10.0 and P["b.diff.L"] == 20.0
