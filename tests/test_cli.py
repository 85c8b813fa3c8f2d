"""The CLI in subprocesses against the real smib3-cl scenario (quick grids): outputs, overrides, exit codes.

User mistakes are one line on stderr and exit code 2, raised before any simulation (checked in-process with
``simulate`` replaced by a function that fails the test); a failed check is exit 1; an internal error exit 3.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from slidingmode import SimResult
from slidingmode.cli import main, parse_assignments, parse_value
from slidingmode.scenarios import get_scenario, list_scenarios

SMIB = get_scenario("smib3-cl")


def cli(*args: str, cwd: Path | None = None, env: dict | None = None) -> subprocess.CompletedProcess:
    full = {**os.environ, "MPLBACKEND": "Agg", **(env or {})}
    return subprocess.run([sys.executable, "-m", "slidingmode.cli", *args], capture_output=True, text=True,
                          cwd=cwd, env=full, timeout=600)


# -- values --------------------------------------------------------------------------------------------------------

def test_set_values_parse_as_numbers_lists_and_words():
    assert parse_assignments(["Ts=1e-4", "exc.diff.lam=2,1.5,1.1", "exc.ctrl.beta=[1, 2]", "discretization=taylor",
                              "kick=0"]) == {"Ts": 1e-4, "exc.diff.lam": [2, 1.5, 1.1], "exc.ctrl.beta": [1, 2],
                                             "discretization": "taylor", "kick": 0}
    assert parse_value(" -3.5 ") == -3.5 and parse_value("False") is False and np.isnan(parse_value("nan"))


# -- list and run --------------------------------------------------------------------------------------------------

def test_list_names_every_scenario_with_its_figure_and_cases():
    out = cli("list")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) == len(list_scenarios()) + 1 and lines[-1].startswith("* a variant of the chapter's figure")
    for spec in list_scenarios():
        (line,) = [ln for ln in lines if ln.split()[0] == spec.id]
        assert f"Fig. {spec.figure}" in line and ", ".join(spec.cases) in line and spec.title in line


def test_run_with_overrides_writes_figure_metrics_and_signals(tmp_path):
    out = cli("run", "smib3-cl", "--quick", "--case", "hosm", "--case", "open-loop", "--set", "exc.ctrl.alpha=8",
              "--set", "kick=0.1", "--save", "npz", "--save", "csv", "--format", "svg", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    q = tmp_path / "quick"  # quick results never land beside full ones
    stem = "smib3-cl_v1_cases=hosm+open-loop_exc.ctrl.alpha=8_kick=0.1"  # named by what the run changed
    assert sorted(p.name for p in q.iterdir()) == [f"{stem}.json", f"{stem}.svg", f"{stem}_hosm.csv",
                                                   f"{stem}_hosm.npz", f"{stem}_open-loop.csv",
                                                   f"{stem}_open-loop.npz"]
    assert (q / f"{stem}.svg").read_text().lstrip().startswith("<?xml")
    assert "changed: cases=hosm+open-loop, exc.ctrl.alpha=8, kick=0.1" in (q / f"{stem}.svg").read_text()
    summary = json.loads((q / f"{stem}.json").read_text())
    assert summary["changes"] == ["cases=hosm+open-loop", "exc.ctrl.alpha=8", "kick=0.1"]
    hosm = summary["cases"]["hosm"]
    # the build parameter and the diagram parameter both reached the run; the open loop has no exc.ctrl
    assert hosm["params"]["kick"] == 0.1 and hosm["overrides"] == {"exc.ctrl.alpha": 8.0}
    assert summary["cases"]["open-loop"]["overrides"] == {}
    # the band follows the parameter it comes from: E_fd within E_fd* +- alpha, so peak-to-peak <= 2 alpha = 16
    chk = hosm["checks"]["peak-to-peak E_fd"]
    assert chk["hi"] == pytest.approx(16.0) and chk["passed"]
    res = SimResult.from_npz(q / f"{stem}_hosm.npz")
    u, u_ff = res["exc.ctrl.u"], res.params[0]["exc.ctrl.u_ff"]
    assert res.params[0]["exc.ctrl.alpha"] == 8.0 and np.max(np.abs(u - u_ff)) <= 8.0 + 1e-9
    assert res["plant.delta"][0] == pytest.approx(0.744 + 0.1)
    csv = np.genfromtxt(q / f"{stem}_hosm.csv", delimiter=",", names=True)
    np.testing.assert_allclose(csv["plantdelta"], res["plant.delta"], rtol=1e-12)
    # the printed table: each check with its band and pass/fail, one line per check
    assert "changed from the registered run: cases=hosm+open-loop, exc.ctrl.alpha=8, kick=0.1" in out.stdout
    table = [ln for ln in out.stdout.splitlines() if ln.startswith("hosm ")]
    assert any("peak-to-peak E_fd" in ln and "<= 16" in ln and ln.endswith("pass") for ln in table)


def test_run_grid_options_and_quick_does_not_overwrite_full(tmp_path):
    full = cli("run", "smib3-cl", "--case", "hosm-fast", "--duration", "0.5", "--dt", "5e-5", "--seed", "7",
               "--save", "npz", "--out", str(tmp_path))
    assert full.returncode == 0, full.stderr
    stem = "smib3-cl_v1_cases=hosm-fast_dt=5e-05_T=0.5_seed=7"
    res = SimResult.from_npz(tmp_path / f"{stem}_hosm-fast.npz")
    assert res.meta["dt"] == 5e-5 and res.time[-1] == pytest.approx(0.5) and res.meta["seeds"] == [7]
    before = (tmp_path / f"{stem}.json").read_text()
    quick = cli("run", "smib3-cl", "--case", "hosm-fast", "--quick", "--out", str(tmp_path))
    assert quick.returncode == 0, quick.stderr
    assert (tmp_path / f"{stem}.json").read_text() == before
    assert json.loads((tmp_path / "quick" / "smib3-cl_v1_cases=hosm-fast.json").read_text())["grid"]["T"] == \
        SMIB.quick_grid.T
    # issue 19 §5: a shorter run and a one-case run into the same folder keep the whole run's files
    whole = cli("run", "smib3-cl", "--quick", "--out", str(tmp_path))
    short = cli("run", "smib3-cl", "--quick", "--duration", "0.1", "--out", str(tmp_path))
    assert whole.returncode == 0 and short.returncode == 0, (whole.stderr, short.stderr)
    kept = json.loads((tmp_path / "quick" / "smib3-cl_v1.json").read_text())
    assert list(kept["cases"]) == list(SMIB.cases) and kept["grid"]["T"] == SMIB.quick_grid.T
    assert (tmp_path / "quick" / "smib3-cl_v1_T=0.1.json").exists()


def test_a_failed_check_is_exit_1(tmp_path):
    # alpha = 1: the r = 3 loop is too weak to settle by 1.5 s, so the settling check fails (the run itself is ok)
    out = cli("run", "smib3-cl", "--quick", "--case", "hosm", "--set", "exc.ctrl.alpha=1", "--out", str(tmp_path))
    assert out.returncode == 1, out.stderr
    assert "FAILED" in out.stdout.splitlines()[0]
    assert any("FAIL" in ln and "max |δ − δ*|" in ln for ln in out.stdout.splitlines())


BAD = [
    (["run", "nope"], "unknown scenario 'nope'"),
    (["run", "smib3-cl", "--case", "x"], "has no case 'x'"),
    (["run", "smib3-cl", "--set", "alpha"], "--set expects KEY=VALUE"),
    (["run", "smib3-cl", "--set", "Tss=1"], "unknown parameter 'Tss'"),
    (["run", "smib3-cl", "--set", "exx.ctrl.alpha=1"], "unknown block 'exx.ctrl'"),
    (["run", "smib3-cl", "--set", "exc.ctrl.alfa=1"], "has no parameter 'alfa'"),
    (["run", "smib3-cl", "--set", "exc.ctrl.alpha=-1"], "alpha=-1.0 [u] must be > 0"),
    (["run", "smib3-cl", "--set", "exc.ctrl.alpha=fast"], "expected a number"),
    (["run", "smib3-cl", "--set", "controller=pid"], "controller='pid' must be one of"),
    (["run", "smib3-cl", "--dt", "3e-4"], "not an integer multiple"),
    (["run", "smib3-cl", "--duration", "-1"], "argument --duration"),
    (["run", "smib3-cl", "--format", "gif"], "invalid choice: 'gif'"),
    (["run", "smib3-cl", "--out", "/proc/forbidden/dir"], "cannot write to the output folder '/proc/forbidden/dir'"),
    (["reproduce", "smib3-cl", "nope"], "unknown scenario 'nope'"),
    (["reproduce", "--out", "/proc/forbidden/dir"], "cannot write to the output folder"),
    (["sweep", "smib3-cl", "--grid", "exc.ctrl.alpha=1:2", "--out", "S"], "expected START:STOP:NUM"),
    (["sweep", "smib3-cl", "--grid", "exc.ctrl.alpha", "--out", "S"], "--grid expects KEY=START:STOP:NUM"),
    (["sweep", "smib3-cl", "--grid", "exc.ctrl.alpha=-1:2:3", "--out", "S"], "must be > 0"),
    (["sweep", "smib3-cl", "--monte-carlo", "3", "--perturb", "exc.diff.L=ten", "--out", "S"], "--perturb expects"),
    (["sweep", "smib3-cl", "--perturb", "exc.diff.L=10%", "--out", "S"], "needs --monte-carlo"),
    (["sweep", "smib3-cl", "--grid", "Ts=1e-3:2e-3:2", "--metrics", "avg:plant.delta", "--out", "S"],
     "expected FUNC:SIGNAL"),
    (["sweep", "smib3-cl", "--out", "S"], "needs at least one --grid"),
    (["bogus"], "invalid choice: 'bogus'"),
    (["run"], "the following arguments are required: scenario"),
]


@pytest.mark.parametrize("argv, message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_user_mistakes_are_one_line_and_exit_2_before_any_simulation(argv, message, monkeypatch, capsys, tmp_path):
    import slidingmode.scenarios._registry as registry
    import slidingmode.sweep as sw

    def no_simulation(*a, **k):
        raise AssertionError("simulated before reporting the mistake")

    monkeypatch.setattr(registry, "simulate", no_simulation)
    monkeypatch.setattr(sw, "simulate", no_simulation)
    monkeypatch.chdir(tmp_path)
    assert main(argv + ["--quick"] if argv[0] in ("run", "reproduce") else argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("slidingmode: error: ") and "Traceback" not in err, err
    assert message in err, err
    assert not (tmp_path / "S").exists()


def test_an_internal_error_is_exit_3_and_one_line_or_the_traceback_with_debug(monkeypatch, capsys, tmp_path):
    import slidingmode.report as report

    def broken(*a, **k):
        raise RuntimeError("figure backend exploded")

    monkeypatch.setattr(report, "save_outputs", broken)
    assert main(["run", "smib3-cl", "--quick", "--case", "open-loop", "--out", str(tmp_path)]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error: RuntimeError: figure backend exploded" in err
    assert main(["run", "smib3-cl", "--quick", "--case", "open-loop", "--out", str(tmp_path), "--debug"]) == 3
    err = capsys.readouterr().err
    assert err.startswith("Traceback") and "figure backend exploded" in err


def test_save_nc_round_trips_through_xarray(tmp_path):
    xr = pytest.importorskip("xarray")
    assert main(["run", "smib3-cl", "--quick", "--case", "hosm", "--save", "nc", "--save", "npz",
                 "--out", str(tmp_path)]) == 0
    stem = tmp_path / "quick" / "smib3-cl_v1_cases=hosm_hosm"
    with xr.open_dataset(f"{stem}.nc", engine="scipy") as ds:
        delta = ds["plant.delta"].values
    np.testing.assert_array_equal(delta, SimResult.from_npz(f"{stem}.npz")["plant.delta"])


def test_reproduce_without_jinja2_says_which_extra(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "jinja2", None)  # import jinja2 -> ImportError
    assert main(["reproduce", "--quick", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'slidingmode[report]'" in err


def test_warmup_compiles_each_distinct_loop_once_and_later_processes_load_it(tmp_path):
    """teleop-free's two cases are one structure: one loop, compiled once; a second warmup and a run load it."""
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "nb"), "SLIDINGMODE_CACHE_DIR": str(tmp_path / "sm")}
    first = cli("warmup", "teleop-free", "--quick", "--workers", "2", cwd=tmp_path, env=env)
    assert first.returncode == 0, first.stderr
    lines = [x for x in first.stdout.splitlines() if x.startswith("  ")]
    assert len(lines) == 1 and "compiled in" in lines[0], first.stdout
    assert "teleop-free@v1: smc," in lines[0] and "smc-Kg50" in lines[0]
    assert "1 distinct loops, 1 compiled" in first.stdout
    again = cli("warmup", "teleop-free", "--quick", cwd=tmp_path, env=env)
    assert again.returncode == 0 and "1 distinct loops, 0 compiled" in again.stdout, again.stdout
    assert [x.split()[:3] for x in again.stdout.splitlines() if x.startswith("  ")] == [["from", "the", "cache"]]
    via_main = subprocess.run([sys.executable, "-m", "slidingmode", "warmup", "nosuch"], capture_output=True,
                              text=True, cwd=tmp_path, env={**os.environ, **env})
    assert via_main.returncode == 2 and "nosuch" in via_main.stderr  # python -m slidingmode is the same CLI


def test_show_lists_what_set_can_change(tmp_path):
    out = cli("show", "smib3-cl", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert "hosm-fast: Ts=0.0001" in text and "  alpha = 20.0" in text
    assert "exc.ctrl.alpha = 20 [u]  (> 0)" in text and "plant.H = 3.542 [s]  (> 0)  inertia constant" in text
    assert "* a variant of the chapter's figure" in text  # Fig. 18.2*: the star is explained where it appears
    assert cli("show", "nosuch", cwd=tmp_path).returncode == 2


def test_an_output_file_that_cannot_be_replaced_is_found_before_any_run(tmp_path):
    """Issue 19 §4: an unwritable output file was found only after the whole simulation."""
    (tmp_path / "quick" / "smib3-cl_v1_cases=hosm.json").mkdir(parents=True)
    out = cli("run", "smib3-cl", "--quick", "--case", "hosm", "--out", str(tmp_path))
    assert out.returncode == 2 and "cannot write the output file" in out.stderr and "it is a folder" in out.stderr
    assert "passed" not in out.stdout and "FAILED" not in out.stdout  # nothing ran


def test_a_diverging_run_draws_its_figure_and_fails(tmp_path):
    """Issue 19 §4: exc.ctrl.alpha=1e300 diverged, then matplotlib's log ticks overflowed (exit 3)."""
    out = cli("run", "smib3-cl", "--quick", "--case", "hosm", "--set", "exc.ctrl.alpha=1e300", "--out", str(tmp_path))
    assert out.returncode == 1, out.stderr
    assert "diverged" in out.stdout
    assert (tmp_path / "quick" / "smib3-cl_v1_cases=hosm_exc.ctrl.alpha=1e+300.png").exists()
