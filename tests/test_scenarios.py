"""Scenarios: multi-case specs, validated overrides, checks that follow the parameters, the CLI's `run`."""

from __future__ import annotations

import dataclasses
import functools
import json
import math

import numpy as np
import pytest

from slidingmode import Grid, SimResult
from slidingmode.cli import main
from slidingmode.scenarios import (
    Check,
    ScenarioResult,
    ScenarioSpec,
    build_defaults,
    build_smib3_cl,
    get_scenario,
    list_scenarios,
    run_scenario,
)

SPECS = list_scenarios()
SMIB = get_scenario("smib3-cl")


def test_registry_lookup():
    assert SPECS, "no scenario registered"
    for spec in SPECS:
        assert get_scenario(spec.name).id.startswith(spec.name + "@v")
        assert get_scenario(spec.id) is spec
    with pytest.raises(KeyError, match="unknown scenario 'nope'"):
        get_scenario("nope")


# The reference interpreter runs every step in Python (about 1 min per quick TRAS scenario): the TRAS loops
# have no event and their checks no horizon, so the two backends are compared over the first 0.3 s only
REFERENCE_T = {"tras-seed@v1": 0.3, "tras-inteco@v1": 0.3, "tras-inteco-r3@v1": 0.3,
               # ten machines and ten HOSM loops: through the fault (1 s) and its clearing (1.1 s) only
               "ieee39-fault@v1": 1.2}


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s.id)
def test_compiled_equals_reference(spec):
    q = spec.quick_grid
    grid = Grid(dt=q.dt, T=REFERENCE_T.get(spec.id, q.T))
    a = run_scenario(spec, quick=True, grid=grid)
    b = run_scenario(spec, quick=True, grid=grid, backend="numpy")
    assert a.cases == b.cases == tuple(spec.cases)
    for case in spec.cases:
        ra, rb = a[case], b[case]
        assert ra.ok and rb.ok, (case, ra.messages, rb.messages)
        keys = [k for k in spec.reference_atol if k in ra] if spec.reference_atol else list(ra.signals)
        assert keys, f"case {case!r} records none of the reference signals {sorted(spec.reference_atol)}"
        for key in keys:
            if spec.reference_atol:
                np.testing.assert_allclose(ra[key], rb[key], rtol=0, atol=spec.reference_atol[key],
                                           err_msg=f"{case}: {key}")
            else:
                np.testing.assert_allclose(ra[key], rb[key], rtol=1e-10, err_msg=f"{case}: {key}")


# -- the spec --------------------------------------------------------------------------------------------------

def test_defaults_come_from_the_build_signature():
    assert isinstance(SMIB, ScenarioSpec) and SMIB.defaults == build_defaults(build_smib3_cl)
    assert SMIB.defaults["alpha"] == 20.0 and SMIB.defaults["Ts"] == 1e-3
    assert SMIB.case_params("hosm") == SMIB.defaults
    assert SMIB.case_params("hosm-fast") == {**SMIB.defaults, "Ts": 1e-4}
    assert SMIB.case_params("open-loop", {"alpha": 5.0}) == {**SMIB.defaults, "controller": "open-loop",
                                                             "alpha": 5.0}


def test_spec_refuses_unnamed_or_undefaulted_build_parameters_and_unknown_case_keys():
    def no_default(*, Ts):
        raise AssertionError("never built")

    def var_kw(**kw):
        raise AssertionError("never built")

    with pytest.raises(TypeError, match="parameter 'Ts' needs a default"):
        dataclasses.replace(SMIB, id="t@v1", build=no_default)
    with pytest.raises(TypeError, match=r"\*kw is not allowed"):
        dataclasses.replace(SMIB, id="t@v1", build=var_kw)
    with pytest.raises(ValueError, match=r"case 'x' sets unknown parameters \['Tss'\]"):
        dataclasses.replace(SMIB, id="t@v1", cases={"x": {"Tss": 1e-3}})
    with pytest.raises(ValueError, match="at least one case"):
        dataclasses.replace(SMIB, id="t@v1", cases={})
    with pytest.raises(ValueError, match="must look like 'name@v1'"):
        dataclasses.replace(SMIB, id="smib3-cl")


def test_check_band_and_truth():
    c = Check("ptp", 39.0, hi=40.0, unit="pu")
    assert c and c.band == "<= 40" and c.to_dict()["lo"] is None and c.to_dict()["passed"] is True
    assert not Check("ptp", 41.0, hi=40.0)
    assert not Check("x", math.nan, lo=0.0)
    assert Check("x", 0.5, lo=0.0, hi=1.0).band == "[0, 1]"
    with pytest.raises(ValueError, match="band lo=2.0 > hi=1.0"):
        Check("x", 0.0, lo=2.0, hi=1.0)


# -- overrides ---------------------------------------------------------------------------------------------------

def test_overrides_are_validated_by_name_before_anything_runs(monkeypatch):
    import slidingmode.scenarios._registry as registry

    calls = []
    monkeypatch.setattr(registry, "simulate", lambda *a, **k: calls.append(a))
    with pytest.raises(KeyError, match=r"unknown parameter 'alfa'; known: L, Ts, alpha, controller, "
                                       r"discretization, kick"):
        run_scenario("smib3-cl", {"alfa": 10.0})
    with pytest.raises(KeyError, match=r"has no case 'closed'; cases: \['hosm', 'hosm-fast', 'open-loop'\]"):
        run_scenario("smib3-cl", cases=["hosm", "closed"])
    # a bad value is refused by the block's own parameter metadata, naming the case and the field
    with pytest.raises(ValueError, match=r"case 'hosm'.*alpha=-1.0.*> 0"):
        run_scenario("smib3-cl", {"alpha": -1.0})
    # ... and every case is built before the first one is simulated: the open-loop case has no
    # differentiator to reject the scheme, the hosm-fast case (built second) does, and nothing has run
    with pytest.raises(ValueError, match=r"case 'hosm-fast'.*discretization"):
        run_scenario(SMIB, cases=["open-loop", "hosm-fast"], params={"discretization": "nope"})
    with pytest.raises(ValueError, match=r"case 'hosm'.*sample_period of block 'exc.diff'.*multiple of dt=0.0001"):
        run_scenario(SMIB, cases=["open-loop", "hosm"], params={"Ts": 1.5e-4})
    assert calls == []


def test_cases_and_their_parameters_are_recorded(tmp_path):
    sr = run_scenario("smib3-cl", {"alpha": 10.0}, cases=["open-loop", "hosm"], quick=True)
    assert isinstance(sr, ScenarioResult) and sr.id == "smib3-cl@v1" and sr.quick
    assert sr.cases == ("open-loop", "hosm") and sr.passed, sr.summary()
    assert sr.params["hosm"] == {**SMIB.defaults, "alpha": 10.0}
    assert sr.params["open-loop"] == {**SMIB.defaults, "alpha": 10.0, "controller": "open-loop"}
    for case in sr.cases:
        info = sr[case].scenario  # typed, and kept in meta for result files
        assert (info.id, info.case, info.params, info.overrides) == ("smib3-cl@v1", case, sr.params[case], {})
        assert sr[case].meta["scenario_params"] == sr.params[case]
    path = sr["hosm"].to_npz(tmp_path / "hosm")
    assert SimResult.from_npz(path).scenario == sr["hosm"].scenario
    assert sr["hosm"].params[0]["exc.ctrl.alpha"] == 10.0  # the override reached the block
    assert sr["hosm"].time[-1] == pytest.approx(SMIB.quick_grid.T)
    assert sr.wall_time >= sum(sr.case_wall_times.values()) > 0
    summary = json.loads(json.dumps(sr.summary()))  # JSON-ready
    assert summary["cases"]["hosm"]["params"]["alpha"] == 10.0
    with pytest.raises(KeyError, match=r"no case 'hosm-fast' in this result; ran: \['open-loop', 'hosm'\]"):
        sr["hosm-fast"]


# -- checks -----------------------------------------------------------------------------------------------------

def _ptp(sr, case):
    (chk,) = [c for n, c in sr.checks[case].items() if n.startswith("peak-to-peak E_fd")]
    return chk


def test_checks_follow_a_changed_default():
    """The E_fd band is 2 alpha of the block that ran: a spec whose build defaults to alpha = 10 gets
    the band 20 (and its bang-bang control fills it), with no constant to update."""
    spec10 = dataclasses.replace(SMIB, id="smib3-cl-alpha10@v1", build=functools.partial(build_smib3_cl, alpha=10.0))
    assert spec10.defaults["alpha"] == 10.0
    sr = run_scenario(spec10, cases=["hosm"], quick=True)
    chk = _ptp(sr, "hosm")
    assert chk.hi == pytest.approx(20.0) and chk.passed
    assert 19.0 < chk.value <= 20.0 + 1e-9  # bang-bang between E_fd* +/- alpha
    # the same through an override, and a band that is violated fails
    sr5 = run_scenario(SMIB, {"alpha": 5.0}, cases=["hosm"], quick=True)
    assert _ptp(sr5, "hosm").hi == pytest.approx(10.0)
    assert not Check("peak-to-peak E_fd", chk.value, hi=_ptp(sr5, "hosm").hi)


def test_checks_are_uniquely_named_check_objects():
    bad = dataclasses.replace(SMIB, id="t-bad@v1", checks=lambda r: [True])
    with pytest.raises(TypeError, match="checks must yield Check or Skip objects, got True"):
        run_scenario(bad, cases=["open-loop"], quick=True)
    dup = dataclasses.replace(SMIB, id="t-dup@v1", checks=lambda r: [Check("a", 0.0), Check("a", 1.0)])
    with pytest.raises(ValueError, match="two checks are named 'a'"):
        run_scenario(dup, cases=["open-loop"], quick=True)


def test_quick_leaves_out_the_checks_its_horizon_does_not_cover():
    sr = run_scenario(SMIB, cases=["hosm", "open-loop"], quick=True)
    assert set(sr.checks["hosm"]) == {"peak-to-peak E_fd", "max |δ − δ*| for t >= 1.5 s"}
    assert sr.checks["open-loop"] == {}  # the open-loop claim needs the last 2 s of a long run
    assert sr.passed


@pytest.mark.full  # the registered full grid: `pytest -m 'not full'` leaves it out
def test_smib3_cl_claims_on_the_full_grid():
    sr = run_scenario(SMIB)
    assert sr.passed, sr.summary()
    assert all(len(sr.checks[c]) == 3 for c in ("hosm", "hosm-fast")) and len(sr.checks["open-loop"]) == 1
    res = sr["hosm"]
    e = np.abs(res["plant.delta"] - 0.744)
    t_min = res.time[np.argmin(res["plant.delta"])]
    assert 0.5 < t_min < 1.0 and e.max() <= 0.2 + 1e-12  # one undershoot, then sliding
    # the figure's comparison: the tau^3 law of r = 3 (Ts 1 ms -> 0.1 ms: about 10^3 smaller residual) ...
    last = {c: sr.checks[c]["last 2 s max |δ − δ*|"].value for c in ("hosm", "hosm-fast")}
    assert 10**2.5 < last["hosm"] / last["hosm-fast"] < 10**3.5, last
    # ... and without control the kick is not damped (it is still more than half of itself after 8 s)
    ol = np.abs(sr["open-loop"]["plant.delta"] - 0.744)
    assert ol[sr["open-loop"].time >= 8.0].max() > 0.5 * 0.2


# -- the figure and the CLI ----------------------------------------------------------------------------------------

def test_cli_run_writes_one_figure_the_case_results_and_the_metrics(tmp_path, capsys):
    import matplotlib.image

    assert main(["list"]) == 0
    assert "smib3-cl@v1" in capsys.readouterr().out
    assert main(["run", "smib3-cl", "--quick", "--save", "npz", "--out", str(tmp_path)]) == 0
    quick = tmp_path / "quick"  # quick results in their own folder (tests/test_cli.py has the rest of the CLI)
    names = sorted(p.name for p in quick.iterdir())
    assert names == ["smib3-cl_v1.json", "smib3-cl_v1.png", "smib3-cl_v1_hosm-fast.npz", "smib3-cl_v1_hosm.npz",
                     "smib3-cl_v1_open-loop.npz"]
    summary = json.loads((quick / "smib3-cl_v1.json").read_text())
    assert list(summary["cases"]) == ["hosm", "hosm-fast", "open-loop"] and summary["passed"]
    chk = summary["cases"]["hosm"]["checks"]["peak-to-peak E_fd"]
    assert chk["hi"] == pytest.approx(40.0) and chk["passed"]
    img = matplotlib.image.imread(quick / "smib3-cl_v1.png")
    assert img.shape[0] > 600 and img.shape[1] > 600 and img[..., :3].std() > 0.05  # a drawn figure, not blank

    one = tmp_path / "one"
    assert main(["run", "smib3-cl", "--quick", "--case", "open-loop", "--save", "npz", "--out", str(one)]) == 0
    stem = "smib3-cl_v1_cases=open-loop"  # one case of three: a name of its own, never the whole run's files
    assert sorted(p.name for p in (one / "quick").iterdir()) == [f"{stem}.json", f"{stem}.png",
                                                                 f"{stem}_open-loop.npz"]
    capsys.readouterr()
    assert main(["run", "smib3-cl", "--quick", "--case", "nope", "--out", str(one)]) == 2
    assert "error: scenario smib3-cl@v1 has no case 'nope'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert main(["run"]) == 2
    assert main(["run", "nope"]) == 2
    assert "error: unknown scenario 'nope'" in capsys.readouterr().err


def test_smib3_cl_accuracy_follows_the_tau_cubed_law():
    """Output-feedback QC r = 3 on the SMIB: last-2-s |δ - δ*| ≈ μ Ts³ (Levant 2005; MODELS §4 smib-cl:
    about 10³ between Ts = 1 ms and 0.1 ms). Measured μ ≈ 1.7e4 for Ts = 2 ms … 0.25 ms."""
    from slidingmode import Grid, SimConfig, simulate
    from slidingmode.analysis import loglog_fit

    taus = np.array([2e-3, 1e-3, 5e-4])
    errs = []
    for Ts in taus:
        diagram, x0 = build_smib3_cl(Ts=float(Ts))
        res = simulate(diagram, x0, grid=Grid(dt=float(Ts) / 10, T=10.0),
                       config=SimConfig(record=["plant.delta"], decimation=10))
        errs.append(np.max(np.abs(res["plant.delta"] - 0.744)[res.time >= 8.0]))
    fit = loglog_fit(taus, np.array(errs))
    assert abs(fit.slope - 3.0) < 0.3, (fit, errs)
    assert np.all(np.array(errs) / taus**3 < 3e4)


def test_smib3_legend_names_the_values_the_run_used():
    """A dotted-path override (exc.ctrl.alpha=8) shows in the legend, not the build default α = 20."""
    from slidingmode.scenarios import run_scenario

    res = run_scenario("smib3-cl", {"exc.ctrl.alpha": 8.0}, cases=["hosm"], quick=True)
    from matplotlib.text import Text

    labels = [t.get_text() for t in res.figure().findobj(Text) if "α =" in t.get_text()]
    assert any("α = 8" in t for t in labels) and not any("α = 20" in t for t in labels), labels


def test_a_check_the_run_cannot_make_is_listed_with_why(capsys):
    """Issue 19: the quick grid leaves out the open loop's 'keeps swinging' check and says so (summary, CLI)."""
    from slidingmode.cli import main
    from slidingmode.scenarios import run_scenario

    res = run_scenario("smib3-cl", cases=["open-loop", "hosm"], quick=True)
    skipped = res.summary()["cases"]
    assert list(skipped["open-loop"]["skipped"]) == ["open loop keeps swinging: last 2 s max |δ − δ*|"]
    assert "needs T >= 4 s" in skipped["open-loop"]["skipped"]["open loop keeps swinging: last 2 s max |δ − δ*|"]
    assert "last 2 s max |δ − δ*|" in skipped["hosm"]["skipped"] and skipped["hosm"]["checks"]
    assert not set(skipped["hosm"]["skipped"]) & set(skipped["hosm"]["checks"])
    main(["run", "smib3-cl", "--quick", "--case", "open-loop", "--out", str(__import__("tempfile").mkdtemp())])
    out = capsys.readouterr().out
    assert "left out: needs T >= 4 s" in out
