"""Contingency screening (issue 21, part 5): the batched search against one-at-a-time CCT searches, Dask, the store.

The reference is :func:`critical_clearing_time` run once per contingency on the scenario's own builder (the fault
bus and the tripped line as build parameters, one diagram each), an independent path: screening builds one
diagram and batches the networks of every contingency as event values.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading

import numpy as np
import pytest

from slidingmode.analysis import ScreenError, contingencies_of, critical_clearing_time, screen
from slidingmode.power import load_case

xr = pytest.importorskip("xarray")

TOL = 1e-4


@pytest.fixture(scope="module")
def wscc9_screen():
    return screen("wscc9-classical", tol=TOL, per_round=4)


def test_screening_the_9_bus_system_equals_critical_clearing_time_per_contingency(wscc9_screen):
    ds = wscc9_screen
    case = load_case("wscc9")
    assert list(ds["contingency"].values) == [c.name for c in contingencies_of(case)]
    assert ds.sizes["contingency"] == 18  # nine branches, a fault at each end
    island = np.array([s.startswith("islands") for s in ds["status"].values])
    # the three generator step-up transformers island their machine: listed, not bisected
    assert sorted(set(ds["line"].values[island])) == ["1-4", "2-7", "3-9"]
    assert np.all(ds["runs"].values[island] == 0) and np.all(np.isnan(ds["cct"].values[island]))
    assert ds["status"].values[list(ds["contingency"].values).index("2-7@7")] == "islands: {2} cut off"
    for j in np.flatnonzero(~island):
        line, bus = str(ds["line"].values[j]), int(ds["fault_bus"].values[j])
        ref = critical_clearing_time("wscc9-classical", tol=TOL, per_round=4,
                                     params={"fault_bus": bus, "trip_line": line})
        s, u = float(ds["stable_max"].values[j]), float(ds["unstable_min"].values[j])
        assert str(ds["status"].values[j]).startswith("ok") and 0 < u - s <= TOL + 1e-12
        assert abs(float(ds["cct"].values[j]) - ref.cct) <= TOL + 1e-12, (line, bus, ds["cct"].values[j], ref)
        # the same durations probed, the same verdicts: the same bracket and runs, one diagram per contingency
        # against one batch for all
        assert (s, u) == pytest.approx(ref.bracket, abs=1e-12) and int(ds["runs"].values[j]) == ref.runs
    # A&F's fault (bus 7, 5-7): the CCT that wscc9-classical's tests know, G2 and G3 swing away from G1
    j = list(ds["contingency"].values).index("5-7@7")
    assert 0.15 < float(ds["cct"].values[j]) < 0.17 and ds["group"].values[j] == "G2,G3"


def test_the_separating_group_is_the_machines_that_slip(wscc9_screen):
    """The group named is the one whose angles pass 180° from the rest at the shortest unstable duration."""
    from slidingmode import simulate
    from slidingmode.engine import Grid, SimConfig
    from slidingmode.scenarios import build_wscc9_classical

    ds = wscc9_screen
    j = list(ds["contingency"].values).index("7-8@7")
    d, x0 = build_wscc9_classical(fault_bus=7, trip_line="7-8", clear_after=float(ds["unstable_min"].values[j]))
    res = simulate(d, x0, grid=Grid(dt=1e-4, T=3.0), config=SimConfig(record=["plant.delta"], decimation=10))
    delta = res["plant.delta"]
    k = int(np.flatnonzero(np.ptp(delta, axis=1) > np.pi)[0])
    lo, span = delta[k].min(), np.ptp(delta[k])
    lead = [f"G{i + 1}" for i in range(3) if delta[k, i] - lo > span / 2]  # nearer the top than the bottom
    assert ds["group"].values[j] == ",".join(lead) == "G2"


def test_screening_on_a_dask_cluster_with_a_killed_worker_equals_the_local_screening(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    conts = ["5-7@7", "4-5@4", "6-9@9", "8-9@8"]
    local = screen("wscc9-classical", conts, tol=TOL)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        pids = list(client.run(os.getpid).values())
        killed = []

        def kill_mid_round(control, k, runs):
            if k == 2 and not killed:  # round 3 is being submitted: kill a worker while it runs
                def kill():
                    os.kill(pids[0], signal.SIGKILL)
                    killed.append(pids[0])
                threading.Timer(0.05, kill).start()

        ds = screen("wscc9-classical", conts, tol=TOL, client=client, store=tmp_path / "store",
                    progress=kill_mid_round)
        assert killed
        with pytest.raises(ProcessLookupError):
            os.kill(killed[0], 0)
    for k in ("cct", "stable_max", "unstable_min", "runs", "sep_deg"):
        np.testing.assert_array_equal(ds[k].values, local[k].values)
    assert list(ds["group"].values) == list(local["group"].values)
    assert (tmp_path / "store" / "result.nc").exists()


class _Stop(Exception):
    pass


def test_an_interrupted_screening_resumes_from_its_store(tmp_path):
    conts = ["5-7@7", "8-9@9"]
    full = screen("wscc9-classical", conts, tol=1e-3)

    def stop(control, k, runs):
        if k == 3:
            raise _Stop

    with pytest.raises(_Stop):
        screen("wscc9-classical", conts, tol=1e-3, store=tmp_path / "s", progress=stop)
    assert len(list((tmp_path / "s" / "rounds").glob("*.json"))) == 3
    with pytest.raises(ScreenError, match="already holds a screening; pass --resume"):
        screen("wscc9-classical", conts, tol=1e-3, store=tmp_path / "s")
    with pytest.raises(ScreenError, match=r"holds a different screening \(differs in \['tol'\]\)"):
        screen("wscc9-classical", conts, tol=2e-3, store=tmp_path / "s", resume=True)
    again = screen("wscc9-classical", conts, tol=1e-3, store=tmp_path / "s", resume=True)
    np.testing.assert_array_equal(again["cct"].values, full["cct"].values)
    assert again.attrs["runs_now"] < full.attrs["runs_now"]  # only the rounds not stored ran
    assert int(again["runs"].sum()) == int(full["runs"].sum())


def test_several_controls_stack_and_the_figure_draws_them_side_by_side():
    import matplotlib.pyplot as plt

    from slidingmode.analysis import screening_figure

    ds = screen("wscc9-fault", ["5-7@7", "1-4@1"], control=["open-loop", "avr-pss"], tol=5e-3, hi=0.6, horizon=3.0)
    assert ds["cct"].dims == ("control", "contingency") and list(ds["control"].values) == ["open-loop", "avr-pss"]
    assert str(ds["status"].values[0, 1]).startswith("islands")
    # the one-axis open loop slips later than the first swing, and the tuned stabilizer buys clearing time
    assert ds["cct"].values[1, 0] > ds["cct"].values[0, 0]
    fig = screening_figure(ds)
    try:
        ax = fig.axes[0]
        assert [t.get_text() for t in ax.get_legend().get_texts()] == ["open-loop", "avr-pss"]
        assert len(ax.patches) == 4 and ax.get_ylabel() == "critical clearing time [ms]"
        assert [t.get_text() for t in ax.get_xticklabels()] == ["5-7@7", "1-4@1"]
    finally:
        plt.close(fig)


def test_screening_refusals_name_the_parameter():
    case = load_case("wscc9")
    with pytest.raises(ScreenError, match=r"bus 9 is no end of line 5-7 \(its ends are 5 and 7\)"):
        contingencies_of(case, ["5-7@9"])
    with pytest.raises(ScreenError, match=r"contingency '5-9': .*no in-service branch 5-9"):
        contingencies_of(case, ["5-9"])
    with pytest.raises(ScreenError, match=r"contingencies='all' must be 'lines' or a list"):
        screen("wscc9-classical", "all")
    with pytest.raises(ScreenError, match=r"is no network fault scenario"):
        screen("smib-fault")
    with pytest.raises(ScreenError, match=r"control='pid' is no case of wscc9-fault@v1"):
        screen("wscc9-fault", control="pid")
    with pytest.raises(ScreenError, match=r"tol=1e-05 s is below the grid step"):
        screen("wscc9-classical", ["5-7@7"], tol=1e-5)
    with pytest.raises(ScreenError, match=r"params \['trip_line'\] are set by the contingencies"):
        screen("wscc9-classical", params={"trip_line": "4-5"})
    with pytest.raises(ScreenError, match=r"horizon=-1 must be a finite number > 0"):
        screen("wscc9-classical", horizon=-1)


def test_cli_screen_writes_the_table_the_store_and_the_figure(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([os.path.join(os.path.dirname(__file__), "..", "src"),
                                                        os.environ.get("PYTHONPATH", "")])}
    out = tmp_path / "scr"
    cmd = [sys.executable, "-m", "slidingmode", "screen", "wscc9-classical", "--contingencies", "5-7@7,1-4",
           "--tol", "1e-3", "--out", str(out)]
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    assert "5-7@7" in p.stdout and "island" in p.stdout
    assert (out / "result.nc").exists() and (out / "screen.png").exists() and (out / "index.json").exists()
    ds = xr.open_dataset(out / "result.nc", engine="scipy")
    assert 0.15 < float(ds["cct"].sel(contingency="5-7@7")) < 0.17
    ds.close()
    again = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert again.returncode == 2 and "--resume" in again.stderr
    resumed = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, env=env, timeout=600)
    assert resumed.returncode == 0 and "0 runs computed now" in resumed.stdout


def test_a_coarse_first_bracket_ends_on_durations_simulated_on_the_fine_grid(wscc9_screen, tmp_path):
    """coarse_dt: the 1 ms bracket only guides; the answer's two ends are single runs at 1e-4 s that say so."""
    from slidingmode import simulate
    from slidingmode.engine import Grid, SimConfig
    from slidingmode.scenarios import build_wscc9_classical

    ds = screen("wscc9-classical", tol=TOL, coarse_dt=1e-3)
    ok = np.array([str(s).startswith("ok") for s in ds["status"].values])
    assert ok.sum() == 12 and ds.attrs["runs_now"] > int(ds["runs"].sum())  # "runs": those on the fine grid
    assert int(ds["runs"].sum()) < 0.5 * int(wscc9_screen["runs"].sum())  # far fewer runs on the fine grid
    for j in np.flatnonzero(ok):
        s, u = float(ds["stable_max"].values[j]), float(ds["unstable_min"].values[j])
        assert 0 < u - s <= TOL + 1e-12
        for dur, want in ((s, True), (u, False)):
            d, x0 = build_wscc9_classical(fault_bus=int(ds["fault_bus"].values[j]),
                                          trip_line=str(ds["line"].values[j]), clear_after=round(dur, 4))
            res = simulate(d, x0, grid=Grid(dt=1e-4, T=5.0), config=SimConfig(record=["plant.delta"], decimation=10))
            assert (np.ptp(res["plant.delta"], axis=1).max() <= np.pi) == want, (ds["contingency"].values[j], dur)
    # through a store (the two stages' rounds kept apart, and replayed on resume) the same numbers
    def stop(control, k, runs):
        if k == 12:  # inside the fine stage
            raise _Stop

    with pytest.raises(_Stop):
        screen("wscc9-classical", tol=TOL, coarse_dt=1e-3, store=tmp_path / "s", progress=stop)
    stored = screen("wscc9-classical", tol=TOL, coarse_dt=1e-3, store=tmp_path / "s", resume=True)
    for k in ("cct", "stable_max", "unstable_min", "runs"):
        np.testing.assert_array_equal(stored[k].values, ds[k].values)
    with pytest.raises(ScreenError, match=r"coarse_dt=0.00015 s must be an integer multiple >= 2 of the grid step"):
        screen("wscc9-classical", ["5-7@7"], coarse_dt=1.5e-4)


def test_a_scan_below_the_cct_finds_the_window_of_instability_that_bisection_steps_over():
    """wscc9 4-6@6 is unstable at 0.4468-0.448 s (a later swing) and stable again at 0.449-0.4494 s."""
    from slidingmode import simulate
    from slidingmode.engine import Grid, SimConfig
    from slidingmode.scenarios import build_wscc9_classical

    def stable(duration):
        d, x0 = build_wscc9_classical(fault_bus=6, trip_line="4-6", clear_after=duration)
        res = simulate(d, x0, grid=Grid(dt=1e-4, T=5.0), config=SimConfig(record=["plant.delta"], decimation=10))
        return bool(np.ptp(res["plant.delta"], axis=1).max() <= np.pi)

    assert [stable(x) for x in (0.4467, 0.4468, 0.448, 0.449, 0.4494, 0.4495)] == [True, False, False, True, True,
                                                                                  False]
    plain = screen("wscc9-classical", ["4-6@6"], tol=TOL)
    assert float(plain["cct"][0]) == pytest.approx(0.4494) and plain["status"].values[0] == "ok"
    scanned = screen("wscc9-classical", ["4-6@6"], tol=TOL, scan=8)
    assert float(scanned["cct"][0]) == pytest.approx(0.4467)
    assert str(scanned["status"].values[0]).startswith("ok (non-monotone: stable again at 0.449")
    with pytest.raises(ScreenError, match=r"scan=-1 must be an integer >= 0"):
        screen("wscc9-classical", ["4-6@6"], scan=-1)
