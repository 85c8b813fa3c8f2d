"""Sweeps: grids and Monte Carlo of smib3-cl in chunks, the store (round trip, resume) and Dask fault tolerance.

The sweep's metrics are checked against single runs of the same parameters through run_scenario (two paths:
one batch per chunk vs one diagram per run), and against the law behind the band (peak-to-peak E_fd = 2 alpha).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from slidingmode.cli import parse_grid, parse_perturb
from slidingmode.engine import Grid
from slidingmode.scenarios import run_scenario
from slidingmode.sweep import (
    SweepError,
    SweepStore,
    SweepWarning,
    describe,
    metric_key,
    plan_sweep,
    run_chunks,
    sweep,
)

xr = pytest.importorskip("xarray")

T = 2.0  # s: by then the chattering E_fd has spanned E_fd* +- alpha (the quick grid)
GRID = {"exc.ctrl.alpha": [8.0, 16.0, 24.0]}
PTP = "peak_to_peak_e_fd"


def test_grid_and_perturb_syntax():
    assert parse_grid(["a.b.c=0:1:3", "Ts=1e-3,5e-4", "discretization=taylor"]) == {
        "a.b.c": [0.0, 0.5, 1.0], "Ts": [1e-3, 5e-4], "discretization": ["taylor"]}
    assert parse_perturb(["x.y.z=2.5%", "kick=0.01"]) == {"x.y.z": ("rel", 0.025), "kick": ("abs", 0.01)}
    for bad in (["k=1:2"], ["k=a:b:3"], ["k=0:1:0"], ["=1"], ["k=1:2:3", "k=4:5:6"]):
        with pytest.raises(SweepError):
            parse_grid(bad)
    for bad in (["k=-5%"], ["k"], ["k=x%"]):
        with pytest.raises(SweepError):
            parse_perturb(bad)


def test_grid_and_monte_carlo_sweep_agrees_with_single_runs():
    ds = sweep("smib3-cl", GRID, monte_carlo=2, perturb={"exc.diff.L": "10%"}, duration=T, chunk=4,
               metrics=[PTP, "maxabs:sigma.y@0.3"])
    assert dict(ds.sizes) == {"exc.ctrl.alpha": 3, "sample": 2}
    assert ds["exc.ctrl.alpha"].values.tolist() == GRID["exc.ctrl.alpha"]
    assert (ds["status"] == 0).all() and set(ds.data_vars) >= {PTP, "maxabs:sigma.y@0.3", "perturbed:exc.diff.L"}
    L = ds["perturbed:exc.diff.L"].values
    assert np.all(np.abs(L / 200.0 - 1.0) <= 0.1) and np.unique(L).size == L.size  # uniform +-10 %, all drawn
    # E_fd is bang-bang between E_fd* +- alpha: its peak-to-peak is 2 alpha for every run
    np.testing.assert_allclose(ds[PTP].values, np.repeat(2.0 * ds["exc.ctrl.alpha"].values[:, None], 2, axis=1),
                               rtol=1e-9)
    assert ds[PTP].attrs["long_name"] == "peak-to-peak E_fd" and ds[PTP].attrs["units"] == "pu"
    # each run equals the single run of its parameters (one diagram, no batch): same engine, same numbers
    for i, alpha in enumerate(GRID["exc.ctrl.alpha"]):
        for s in range(2):
            one = run_scenario("smib3-cl", {"exc.ctrl.alpha": alpha, "exc.diff.L": float(L[i, s])}, cases=["hosm"],
                               grid=Grid(dt=1e-4, T=T), seed=int(ds["seed"][i, s]))
            e = one["hosm"]
            sigma = np.abs(e["sigma.y"][e.time >= 0.3]).max()
            assert ds["maxabs:sigma.y@0.3"].values[i, s] == sigma
            assert ds[PTP].values[i, s] == one.checks["hosm"]["peak-to-peak E_fd"].value


def test_build_parameters_split_the_runs_into_chunks_and_plans_are_reproducible():
    kw = dict(grid={"Ts": [1e-3, 5e-4], "exc.ctrl.alpha": [10.0, 20.0, 30.0]}, duration=T, chunk=2)
    plan = plan_sweep("smib3-cl", **kw)
    assert plan.shape == (2, 3) and plan.n_runs == 6
    for c in plan.chunks:  # a chunk never mixes two builds (Ts is a build parameter)
        assert len({plan.values["Ts"][r] for r in c}) == 1 and len(c) <= 2
    assert sorted(np.concatenate(plan.chunks).tolist()) == list(range(6))
    again = plan_sweep("smib3-cl", **kw)
    assert again.fingerprint() == plan.fingerprint() and again.digest() == plan.digest()
    ds = sweep("smib3-cl", **kw)
    np.testing.assert_allclose(ds[PTP].values, 2.0 * np.array([[10.0, 20.0, 30.0]] * 2), rtol=1e-9)


def test_a_build_parameter_on_an_inner_axis_still_labels_every_run():
    """Chunks group runs by build (Ts, the inner axis here), so they come back out of run order and must be
    put back in it: peak-to-peak E_fd = 2 alpha along the outer axis, for both sample periods."""
    kw = dict(grid={"exc.ctrl.alpha": [10.0, 20.0, 30.0], "Ts": [1e-3, 5e-4]}, duration=T, chunk=2)
    plan = plan_sweep("smib3-cl", **kw)
    assert [c.tolist() for c in plan.chunks][:2] == [[0, 2], [4]]  # the first build's runs, out of run order
    ds = sweep("smib3-cl", **kw)
    assert ds[PTP].dims == ("exc.ctrl.alpha", "Ts")
    np.testing.assert_allclose(ds[PTP].values, 2.0 * np.array([[10.0] * 2, [20.0] * 2, [30.0] * 2]), rtol=1e-9)
    assert ds["run"].values.tolist() == [[0, 1], [2, 3], [4, 5]]


def test_sweep_mistakes_are_found_before_any_run(monkeypatch):
    import slidingmode.sweep as sw

    monkeypatch.setattr(sw, "simulate", lambda *a, **k: pytest.fail("simulated"))
    with pytest.raises(KeyError, match="unknown block 'exx.ctrl'"):
        plan_sweep("smib3-cl", {"exx.ctrl.alpha": [1.0]})
    with pytest.raises(ValueError, match="alpha=-1.0 .* must be > 0"):
        plan_sweep("smib3-cl", {"exc.ctrl.alpha": [5.0, -1.0]})
    with pytest.raises(ValueError, match="sample_period"):
        plan_sweep("smib3-cl", {"Ts": [1e-3, 2.5e-4]}, dt=2e-4)
    with pytest.raises(ValueError, match=r"LevantParams.L=-.* must be > 0"):  # a -150 % draw leaves L > 0
        plan_sweep("smib3-cl", monte_carlo=8, perturb={"exc.diff.L": ("rel", 1.5)})
    with pytest.raises(KeyError, match="has no case"):
        plan_sweep("smib3-cl", GRID, case="nope")
    # issue 19: a list in a fixed value was paired off with the grid's runs; too many runs ran out of memory
    with pytest.raises(SweepError, match=r"fixed values \['exc.ctrl.alpha'\] hold 2 values"):
        plan_sweep("smib3-cl", {"exc.diff.L": [100.0, 200.0]}, params={"exc.ctrl.alpha": [10.0, 20.0]})
    with pytest.raises(SweepError, match="16,000,000 runs"):
        plan_sweep("smib3-cl", {"exc.diff.L": list(range(1, 4001)), "exc.ctrl.alpha": list(range(1, 4001))})
    with pytest.raises(SweepError, match=r"NUM=1000000000 must be in 1..1,000,000"):
        parse_grid(["exc.ctrl.alpha=1:2:1000000000"])
    with pytest.raises(SweepError, match=r"window starts at 5 s, at or after the end of the run \(T = 2 s\)"):
        plan_sweep("smib3-cl", GRID, metrics=["maxabs:sigma.y@5"], duration=T)
    with pytest.raises(SweepError, match="no signal 'nosuch.sig' in case 'hosm'"):
        plan_sweep("smib3-cl", GRID, metrics=["max:nosuch.sig"], duration=T)
    with pytest.raises(SweepError, match="--perturb names 'kick' twice"):
        parse_perturb(["kick=1%", "kick=2%"])
    from slidingmode.sweep import connect

    with pytest.raises(ValueError, match="--workers 1000: must be in 1.."):
        connect(workers=1000)


def test_a_metric_that_is_no_check_is_refused_naming_the_checks(tmp_path, capsys):
    from slidingmode.cli import main

    with pytest.raises(SweepError, match=r"metric 'peak_to_peak' is not a check .*'peak_to_peak_e_fd'"):
        sweep("smib3-cl", {"exc.ctrl.alpha": [8.0]}, duration=T, metrics=["peak_to_peak"])
    store = tmp_path / "s"
    assert main(["sweep", "smib3-cl", "--grid", "exc.ctrl.alpha=8:9:2", "--duration", "0.5", "--metrics", "ptp",
                 "--out", str(store)]) == 2
    assert "metric 'ptp' is not a check" in capsys.readouterr().err
    assert not store.exists()  # refused at its first chunk: no store left to block a corrected rerun


def _same(a, b):
    xr.testing.assert_identical(a.drop_attrs(), b.drop_attrs()) if hasattr(a, "drop_attrs") else \
        xr.testing.assert_equal(a, b)


def test_store_round_trip_and_resume_runs_only_the_missing_chunks(tmp_path):
    kw = dict(grid=GRID, monte_carlo=2, perturb={"exc.diff.L": ("rel", 0.1)}, duration=T, chunk=1)
    whole = sweep("smib3-cl", **kw)
    plan = plan_sweep("smib3-cl", **kw)
    n = len(plan.chunks)
    assert n == 6
    store = tmp_path / "store"

    class Interrupt(Exception):
        pass

    def stop_after_two(i):
        if i == 1:
            raise Interrupt

    with pytest.raises(Interrupt):
        sweep("smib3-cl", store=store, on_chunk=stop_after_two, **kw)
    assert sorted(p.name for p in (store / "chunks").iterdir()) == ["chunk-000000.nc", "chunk-000001.nc"]
    with pytest.raises(SweepError, match="already holds a sweep"):
        sweep("smib3-cl", store=store, **kw)
    with pytest.raises(SweepError, match=r"different sweep \(differs in \['seed'\]\)"):
        sweep("smib3-cl", store=store, resume=True, **{**kw, "seed": 3})
    # issue 19: an empty chunk file and a chunk copied from elsewhere are set aside and redone, named
    chunks = store / "chunks"
    (chunks / "chunk-000002.nc").write_bytes((chunks / "chunk-000000.nc").read_bytes())  # another chunk's file
    (chunks / "chunk-000001.nc").write_bytes(b"")  # truncated by a crash
    ran = []
    with pytest.warns(SweepWarning) as caught:
        resumed = sweep("smib3-cl", store=store, resume=True, on_chunk=ran.append, **kw)
    messages = sorted(str(w.message) for w in caught)
    assert "chunk 1 (chunk-000001.nc) cannot be read" in messages[0]
    assert "chunk 2 (chunk-000002.nc) belongs to another sweep" in messages[1]
    assert ran == [1, 2, 3, 4, 5] and (chunks / "chunk-000001.nc.bad").exists()
    _same(resumed, whole)
    # the store alone gives the same Dataset again (NetCDF round trip), and nothing is left to run
    st = SweepStore.open(store, plan, resume=True)
    assert st.missing() == [] and run_chunks(plan, st) == []
    _same(st.load(), whole)
    with xr.open_dataset(store / "result.nc", engine="scipy") as one_file:  # the joined Dataset as one file
        _same(one_file.load(), whole)
    index = json.loads((store / "index.json").read_text())
    assert index["plan"] == plan.fingerprint() and index["format"] == "slidingmode-sweep/1"


def test_signals_are_kept_when_asked():
    ds = sweep("smib3-cl", {"exc.ctrl.alpha": [8.0, 16.0]}, duration=T, signals=["exc.ctrl.u"],
               metrics=[PTP])
    u = ds["signal:exc.ctrl.u"]
    assert u.dims == ("exc.ctrl.alpha", "time") and u.sizes["time"] == ds["time"].size
    np.testing.assert_allclose(np.ptp(u.values, axis=1), ds[PTP].values, rtol=0)
    assert metric_key("max |δ − δ*| for t >= 1.5 s") == "max_delta_delta_for_t_1_5_s"


def _cli(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "slidingmode.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "MPLBACKEND": "Agg"}, **kw)


def test_cli_sweep_killed_then_resumed_equals_an_uninterrupted_sweep(tmp_path):
    store = tmp_path / "store"
    args = ["sweep", "smib3-cl", "--grid", "exc.ctrl.alpha=8:30:12", "--duration", str(T), "--chunk", "1",
            "--metrics", f"{PTP},rms:sigma.y", "--out", str(store)]
    proc = _cli(*args)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        done = list((store / "chunks").glob("chunk-*.nc")) if (store / "chunks").exists() else []
        if len(done) >= 2:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the sweep finished before it could be interrupted"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    left = len(list((store / "chunks").glob("chunk-*.nc")))
    assert 2 <= left < 12  # a chunk cut short by the kill is only a temporary file, never counted
    again = _cli(*args)
    out, err = again.communicate(timeout=600)
    assert again.returncode == 2 and "already holds a sweep; pass --resume" in err
    resumed = _cli(*args, "--resume")
    out, err = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, err
    assert f"12 runs in 12 chunks ({12 - left} computed now), 12 ok" in out
    assert not list((store / "chunks").glob(".*tmp"))  # the resumed sweep cleared what the kill left
    plan = plan_sweep("smib3-cl", parse_grid(["exc.ctrl.alpha=8:30:12"]), duration=T, chunk=1,
                      metrics=[PTP, "rms:sigma.y"])
    _same(SweepStore.open(store, plan, resume=True).load(),
          sweep("smib3-cl", parse_grid(["exc.ctrl.alpha=8:30:12"]), duration=T, chunk=4, metrics=[PTP, "rms:sigma.y"]))


def test_dask_local_cluster_survives_a_killed_worker_without_losing_or_duplicating_runs(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    kw = dict(grid={"exc.ctrl.alpha": list(np.linspace(8.0, 30.0, 8))}, monte_carlo=2,
              perturb={"exc.diff.L": "10%"}, duration=T, chunk=2, metrics=[PTP, "rms:sigma.y"])
    reference = sweep("smib3-cl", **kw)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        pids = client.run(os.getpid)
        killed = []

        def kill_one(i):
            if not killed:  # the first chunk is in: kill a worker while the others run
                victim = next(iter(pids.values()))
                os.kill(victim, signal.SIGKILL)
                killed.append(victim)

        stored = []
        ds = sweep("smib3-cl", store=tmp_path / "store", client=client, on_chunk=lambda i: (kill_one(i),
                                                                                            stored.append(i)), **kw)
        assert killed
        with pytest.raises(ProcessLookupError):
            os.kill(killed[0], 0)  # it is really gone
    assert sorted(stored) == list(range(8))  # each chunk stored once
    _same(ds, reference)  # and every run is there exactly once, with the numbers of the local sweep
    assert sorted(ds["run"].values.ravel().tolist()) == list(range(16))


def test_the_store_keeps_each_checks_verdict_and_the_summary_names_the_failed_ones():
    """Issue 19: a sweep's summary said only how many runs passed; now it names the checks that failed."""
    ds = sweep("smib3-cl", {"exc.ctrl.alpha": [0.5, 20.0]}, quick=True)  # alpha = 0.5 is too weak to settle
    key = "max_delta_delta_for_t_1_5_s"
    assert ds[f"passed:{key}"].values.tolist() == [0.0, 1.0] and ds[key].values[0] > 0.01 >= ds[key].values[1]
    assert ds["passed:peak_to_peak_e_fd"].values.tolist() == [1.0, 1.0]
    text = describe(ds)
    assert f"failed: {key} in 1 of 2 runs" in text and "passed: 1 of 2 runs" in text
    assert "peak_to_peak_e_fd" not in [ln.split(":")[1].strip() for ln in text.splitlines() if ln.startswith("failed")]
