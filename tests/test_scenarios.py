"""Every registered scenario runs (quick grid), and the compiled and reference backends agree."""

from __future__ import annotations

import numpy as np
import pytest

from slidingmode.cli import main
from slidingmode.scenarios import get_scenario, list_scenarios, run_scenario

SPECS = list_scenarios()


def test_registry_lookup():
    assert SPECS, "no scenario registered"
    for spec in SPECS:
        assert get_scenario(spec.name).id.startswith(spec.name + "@v")
        assert get_scenario(spec.id) is spec
    with pytest.raises(KeyError, match="unknown scenario 'nope'"):
        get_scenario("nope")


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s.id)
def test_compiled_equals_reference(spec):
    a = run_scenario(spec, quick=True)
    b = run_scenario(spec, quick=True, backend="numpy")
    assert a.ok and b.ok, (a.messages, b.messages)
    if spec.reference_atol:
        for key, atol in spec.reference_atol.items():
            np.testing.assert_allclose(a[key], b[key], rtol=0, atol=atol, err_msg=key)
    else:
        for key in a.signals:
            np.testing.assert_allclose(a[key], b[key], rtol=1e-10, err_msg=key)


def test_smib3_cl_claims_on_the_full_grid():
    spec = get_scenario("smib3-cl")
    res = run_scenario(spec)
    assert all(spec.checks(res).values()), spec.checks(res)
    e = np.abs(res["plant.delta"] - 0.744)
    t_min = res.time[np.argmin(res["plant.delta"])]
    assert 0.5 < t_min < 1.0 and e.max() <= 0.2 + 1e-12  # one undershoot, then sliding


def test_cli_list_run_and_version(tmp_path, capsys):
    assert main(["list"]) == 0
    assert "smib3-cl@v1" in capsys.readouterr().out
    assert main(["run", "smib3-cl", "--quick", "--out", str(tmp_path)]) == 0
    assert {p.suffix for p in tmp_path.iterdir()} == {".npz", ".png", ".json"}
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    with pytest.raises(SystemExit):
        main(["run"])
    assert main(["run", "nope"]) == 2
    assert "error: unknown scenario 'nope'" in capsys.readouterr().err


def test_smib3_cl_accuracy_follows_the_tau_cubed_law():
    """Output-feedback QC r = 3 on the SMIB: last-2-s |δ - δ*| ≈ μ Ts³ (Levant 2005; MODELS §4 smib-cl:
    about 10³ between Ts = 1 ms and 0.1 ms). Measured μ ≈ 1.7e4 for Ts = 2 ms … 0.25 ms."""
    from slidingmode import Grid, SimConfig, simulate
    from slidingmode.analysis import loglog_fit
    from slidingmode.scenarios import build_smib3_cl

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
