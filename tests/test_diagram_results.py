"""Wiring errors, parameter addressing, grid/config validation and result files."""

from __future__ import annotations

import numpy as np
import pytest

from slidingmode import Diagram, Event, Grid, SimConfig, SimResult, simulate
from slidingmode.blocks import Constant, ConstantParams, Gain, GainParams, Integrator, Saturation, Sum


def _loop():
    return Diagram([Constant("c", ConstantParams(value=[1.0, 2.0])), Gain("g", width=2), Integrator("x", width=2)],
                   connect={"g.u": "c.y", "x.u": "g.y"})


@pytest.mark.parametrize("connect, message", [
    ({"g.u": "nope.y"}, "names unknown block 'nope'"),
    ({"g.u": "c.z"}, "block 'c' has no output 'z'"),
    ({"g.v": "c.y"}, "block 'g' has no input 'v'"),
    ({"g.u": "c.y[0]"}, "width mismatch: input 'g.u' has width 2, source 'c.y\\[0\\]' has width 1"),
    ({"g.u": "c.y[3]"}, "index 3 out of range for width 2"),
    ({"g.u": "c.y"}, "input 'x.u' is not connected"),
    ({"g.u": "c y"}, "is not of the form"),
])
def test_wiring_errors_name_the_signals(connect, message):
    with pytest.raises(ValueError, match=message):
        Diagram([Constant("c", ConstantParams(value=[1.0, 2.0])), Gain("g", width=2), Integrator("x", width=2)],
                connect=connect)


def test_duplicate_names_and_algebraic_loop():
    with pytest.raises(ValueError, match="duplicate block name 'g'"):
        Diagram([Gain("g"), Gain("g")], connect={})
    with pytest.raises(ValueError, match=r"algebraic loop through feedthrough blocks: .*a\.u <- b\.y.*b\.u <- a\.y"
                                          r"|algebraic loop through feedthrough blocks: .*b\.u <- a\.y.*a\.u <- b\.y"):
        Diagram([Gain("a"), Saturation("b")], connect={"a.u": "b.y", "b.u": "a.y"})


def test_component_selection_and_parameter_addressing():
    loop = Diagram([Constant("c", ConstantParams(value=[1.0, 2.0])), Gain("g"), Integrator("x")],
                   connect={"g.u": "c.y[1]", "x.u": "g.y"})
    res = simulate(loop, grid=Grid(dt=0.1, T=1.0))
    assert abs(res["x.y"][-1] - 2.0) < 1e-12
    P = loop.params.with_values({"g.k": [1.0, -1.0], "c.value": [3.0, 4.0]})
    res = simulate(loop, grid=Grid(dt=0.1, T=1.0), params=P)
    np.testing.assert_allclose(res["x.y"][:, -1], [4.0, -4.0])
    with pytest.raises(KeyError, match="block 'g' \\(GainParams\\) has no parameter 'kk'"):
        P.with_values({"g.kk": 1.0})
    with pytest.raises(ValueError, match="batched parameters have different lengths"):
        loop.params.with_values({"g.k": [1.0, 2.0], "c.value": [[1.0, 2.0]] * 3})
    with pytest.raises(ValueError, match="batch lengths differ"):
        simulate(loop, {"x": [[0.0]] * 3}, grid=Grid(dt=0.1, T=1.0), params=P)


def test_grid_config_and_simulate_argument_errors():
    with pytest.raises(ValueError, match="Grid: dt=-0.1 \\[s\\] must be a finite number > 0"):
        Grid(dt=-0.1, T=1.0)
    with pytest.raises(ValueError, match="decimation=0 must be an integer >= 1"):
        SimConfig(decimation=0)
    loop = _loop()
    with pytest.raises(TypeError, match="unexpected keyword argument 'sed'"):
        simulate(loop, grid=Grid(dt=0.1, T=1.0), sed=1)
    with pytest.raises(ValueError, match="backend='jax'"):
        simulate(loop, grid=Grid(dt=0.1, T=1.0), backend="jax")
    with pytest.raises(ValueError, match=r"x0\['x'\] has shape \(3,\); block 'x' has 2 states"):
        simulate(loop, {"x": [0.0, 0.0, 0.0]}, grid=Grid(dt=0.1, T=1.0))
    with pytest.raises(KeyError, match="x0 names unknown"):
        simulate(loop, {"y": [0.0]}, grid=Grid(dt=0.1, T=1.0))
    with pytest.raises(ValueError, match="after the end of the grid"):
        simulate(Diagram([Gain("g"), Constant("c")], connect={"g.u": "c.y"},
                         events=[Event("e", at=2.0, set={"g.k": 0.0})]), grid=Grid(dt=0.1, T=1.0))


def test_state_by_name_and_metadata():
    loop = _loop()
    res = simulate(loop, {"x.x.x1": 5.0}, grid=Grid(dt=0.1, T=1.0))
    assert res["x.x.x1"][0] == 5.0 and res["x.x.x0"][0] == 0.0
    assert res.meta["integrator"] == "rk4" and res.meta["dt"] == 0.1 and res.meta["n"] == 10
    assert res["x.y"].shape == (11, 2)


def test_result_files_round_trip(tmp_path):
    loop = _loop()
    res = simulate(loop, grid=Grid(dt=0.1, T=1.0), params=loop.params.with_values({"g.k": [1.0, 2.0]}))
    back = SimResult.from_npz(res.to_npz(tmp_path / "r.npz"))
    for k in res.signals:
        np.testing.assert_array_equal(back[k], res[k])
    assert back.meta == res.meta and back.params == res.params
    assert list(back.status) == ["ok", "ok"]
    csv_path = res.run(1).to_csv(tmp_path / "r.csv")
    data = np.genfromtxt(csv_path, delimiter=",", names=True)
    np.testing.assert_allclose(data["xy1"], res["x.y"][1, :, 1])
    with pytest.raises(ValueError, match="one run at a time"):
        res.to_csv(tmp_path / "all.csv")


def test_xarray_and_netcdf(tmp_path):
    xr = pytest.importorskip("xarray")
    res = simulate(_loop(), grid=Grid(dt=0.1, T=1.0))
    ds = res.to_xarray()
    assert ds["x.y"].dims == ("time", "x.y.component")
    path = res.to_netcdf(tmp_path / "r.nc")
    back = xr.open_dataset(path, engine="scipy")
    np.testing.assert_array_equal(back["x.y"].values, res["x.y"])
    back.close()


def test_sum_signs():
    loop = Diagram([Constant("a", ConstantParams(value=[3.0])), Constant("b", ConstantParams(value=[1.0])),
                    Sum("s", signs="+-"), Gain("g", GainParams(k=2.0))],
                   connect={"s.u0": "a.y", "s.u1": "b.y", "g.u": "s.y"})
    assert simulate(loop, grid=Grid(dt=0.1, T=0.1))["g.y"][0] == 4.0


def test_xarray_variables_carry_their_declared_units(tmp_path):
    """Issue 19: units sat only in a JSON string; now each variable has its ``units`` attribute, in NetCDF too."""
    xr = pytest.importorskip("xarray")
    from slidingmode.plants import SMIB3, smib3_equilibrium

    plant = SMIB3("p")
    x_eq, efd = smib3_equilibrium(plant.params, delta=0.744)
    d = Diagram([plant, Constant("e", ConstantParams(value=[efd]))], connect={"p.Efd": "e.y"})
    res = simulate(d, {"p": x_eq}, grid=Grid(dt=1e-3, T=0.01))
    ds = res.to_xarray()
    assert ds["p.delta"].attrs["units"] == "rad" and ds["p.x.omega"].attrs["units"] == "rad/s"
    assert "units" not in ds["e.y"].attrs and ds["time"].attrs["units"] == "s"  # a constant's unit is what it feeds
    with xr.open_dataset(res.to_netcdf(tmp_path / "r.nc"), engine="scipy") as back:
        assert back["p.delta"].attrs["units"] == "rad"


def test_per_machine_signals_share_one_named_xarray_dimension():
    """The machines of a network are one axis in the Dataset (issue 19): delta, omega and Pe all on `machine`."""
    pytest.importorskip("xarray")
    from slidingmode.plants import classical_model
    from slidingmode.power import load_case

    plant, x = classical_model(load_case("wscc9"))
    gain = Gain("k")  # a 1-wide signal keeps no component axis; a block that names none keeps its own
    d = Diagram([plant, Integrator("i"), gain], connect={"i.u": "k.y", "k.u": "plant.delta[0]"})
    res = simulate(d, {"plant": x}, grid=Grid(dt=1e-3, T=0.01))
    assert res.meta["dims"] == {"plant.delta": "machine", "plant.omega": "machine", "plant.Pe": "machine"}
    ds = res.to_xarray()
    for name in ("plant.delta", "plant.omega", "plant.Pe"):
        assert ds[name].dims == ("time", "machine")
    assert ds.coords["machine"].values.tolist() == [1, 2, 3]
    assert np.array_equal(ds["plant.delta"].sel(machine=2).values, res["plant.delta"][:, 1])
