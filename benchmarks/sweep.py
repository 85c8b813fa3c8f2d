"""Sweep benchmark (not a test): a 10^4-run sweep of smib3-cl locally and on a 2-worker Dask LocalCluster.

The sweep: case ``hosm`` of ``smib3-cl`` (one-axis SMIB, output-feedback QC r = 3 + RED n = 2, Euler at
Ts = 1 ms in a 0.1 ms RK4 engine), ``exc.ctrl.alpha`` on a grid of ``A`` values from 5 to 40 times ``S``
Monte-Carlo samples of ``exc.diff.L`` within +-10 % of 200 (``A * S`` runs, default 100 x 100), ``T``
seconds each (default 1 s = 10^4 steps), recording ``plant.delta``, ``sigma.y`` and ``exc.ctrl.u`` every
10th step; per run the scenario's checks (peak-to-peak E_fd, ...) and ``rms:sigma.y`` as metrics.

Rows (wall clock, ``time.perf_counter``; the machine may be shared, so each row is the best of
``--repeat`` tries):

- ``engine batch``: the same runs as ONE ``simulate`` call (batched alpha, L and seeds), the engine's
  single-batch rate, and the same plus the per-run checks (the Python work every sweep path does);
- ``local sweep``: ``slidingmode.sweep.sweep`` in chunks of ``--chunk`` runs, in memory; Python
  overhead per run = (sweep - engine batch) / runs;
- ``dask 2 workers``: the same sweep as Dask tasks on a LocalCluster of 2 worker processes, 1 thread
  each (each chunk runs its batch on 1 Numba thread), cluster already started and warm;
- worker start-up: a fresh 1-worker cluster imports slidingmode (timed), then runs its first chunk
  (submit to result) with empty compile caches (NUMBA_CACHE_DIR and SLIDINGMODE_CACHE_DIR pointing to
  new folders: the worker compiles) and with the warm caches (it loads), beside a later chunk.

Target (issue 11): the Dask path within 1.3x of one local batch of the same runs.

Usage::

    .venv/bin/python benchmarks/sweep.py                 # 10^4 runs x 1 s
    .venv/bin/python benchmarks/sweep.py --quick         # 10^3 runs x 0.5 s (a smoke run)
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time

import numpy as np
from engine import LoopClock  # benchmarks/engine.py: times the compiled call inside simulate

from slidingmode.engine import Grid
from slidingmode.scenarios import case_checks, prepare_scenario
from slidingmode.sweep import plan_sweep, run_chunk, sweep

RECORD = ["plant.delta", "sigma.y", "exc.ctrl.u"]
METRICS = None  # every check, plus the signal metric below
EXTRA = ["rms:sigma.y"]


def best(f, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--alphas", type=int, default=100)
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--chunk", type=int, default=500)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--quick", action="store_true", help="10 x 100 runs x 0.5 s")
    args = ap.parse_args()
    if args.quick:
        args.alphas, args.samples, args.duration, args.chunk = 10, 100, 0.5, 250
    n = args.alphas * args.samples
    grid = {"exc.ctrl.alpha": np.linspace(5.0, 40.0, args.alphas).tolist()}
    kw = dict(monte_carlo=args.samples, perturb={"exc.diff.L": "10%"}, duration=args.duration, chunk=args.chunk,
              record=RECORD)
    steps = round(args.duration / 1e-4)
    print(f"smib3-cl hosm: {args.alphas} alphas x {args.samples} samples = {n} runs x {steps} steps "
          f"({n * steps:.3g} steps), chunks of {args.chunk}; {os.cpu_count()} cores")

    # warm-up: compile the batch loop once (cached on disk for the workers too)
    sweep("smib3-cl", {"exc.ctrl.alpha": [10.0, 20.0]}, **{**kw, "monte_carlo": 2})

    # (a) one engine batch of the same runs
    plan = plan_sweep("smib3-cl", grid, metrics=None, **kw)
    prep = prepare_scenario("smib3-cl", cases=["hosm"], grid=Grid(dt=1e-4, T=args.duration))
    diagram, x0, dparams = prep.diagrams["hosm"]
    spec = prep.spec
    P = dparams.with_values({k: np.asarray(plan.values[k], dtype=float) for k in ("exc.ctrl.alpha", "exc.diff.L")})
    config = dataclasses.replace(spec.config, record=tuple(RECORD))
    from slidingmode.engine import simulate

    with LoopClock(time.perf_counter) as clk:
        t_batch, res = best(lambda: simulate(diagram, x0, grid=prep.grid, params=P, config=config,
                                             seed=plan.seeds), args.repeat)
    loop_batch = clk.total / args.repeat
    res.meta["scenario_params"] = dict(prep.params["hosm"])

    def checks_all():
        for i in range(n):
            case_checks(spec, res.run(i))

    t_checks, _ = best(checks_all, args.repeat)

    # (b) the local sweep
    with LoopClock(time.perf_counter) as clk:
        t_local, ds_local = best(lambda: sweep("smib3-cl", grid, metrics=None, **kw), args.repeat)
    loop_local = clk.total / args.repeat

    # (c) Dask, 2 worker processes
    from dask.distributed import Client, LocalCluster

    t0 = time.perf_counter()
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(cluster)
    t_cluster = time.perf_counter() - t0
    sweep("smib3-cl", {"exc.ctrl.alpha": [10.0, 20.0]}, client=client, **{**kw, "monte_carlo": 4, "chunk": 2})
    t_dask, ds_dask = best(lambda: sweep("smib3-cl", grid, metrics=None, client=client, **kw), args.repeat)
    client.close()
    cluster.close()
    same = all(np.array_equal(ds_local[k].values, ds_dask[k].values, equal_nan=True) for k in ds_local.data_vars)

    # (d) worker start-up, cold vs warm caches
    small = plan_sweep("smib3-cl", {"exc.ctrl.alpha": [10.0, 20.0, 30.0, 40.0]}, duration=args.duration, chunk=1,
                       record=RECORD)

    def startup(env: dict[str, str]) -> tuple[float, float, float]:
        saved = {k: os.environ.get(k) for k in env}
        os.environ.update(env)
        try:
            with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
                    Client(cl) as c:
                t = time.perf_counter()
                c.run(lambda: __import__("slidingmode.sweep"))  # worker up, the library imported
                out = [time.perf_counter() - t]
                for i in range(2):
                    t = time.perf_counter()
                    c.submit(run_chunk, small.task(i, threads=1), pure=False).result()
                    out.append(time.perf_counter() - t)
                return out[0], out[1], out[2]
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v

    with tempfile.TemporaryDirectory() as cold:
        empty = {"NUMBA_CACHE_DIR": f"{cold}/numba", "SLIDINGMODE_CACHE_DIR": f"{cold}/sm"}
        cold_import, cold_first, cold_later = startup(empty)
    warm_import, warm_first, warm_later = startup({})

    rate_batch = n / t_batch
    print()
    print(f"{'path':36s} {'wall [s]':>9s} {'runs/s':>9s} {'vs batch':>9s}")
    print(f"{'engine batch (1 simulate call)':36s} {t_batch:9.2f} {rate_batch:9.0f} {1.0:9.2f}")
    print(f"{'engine batch + per-run checks':36s} {t_batch + t_checks:9.2f} {n / (t_batch + t_checks):9.0f} "
          f"{(t_batch + t_checks) / t_batch:9.2f}")
    local = f"local sweep (chunks of {args.chunk})"
    print(f"{local:36s} {t_local:9.2f} {n / t_local:9.0f} {t_local / t_batch:9.2f}")
    print(f"{'dask, 2 workers x 1 thread':36s} {t_dask:9.2f} {n / t_dask:9.0f} {t_dask / t_batch:9.2f}")
    print()
    print(f"compiled loop: {loop_batch:.2f} s in the one batch, {loop_local:.2f} s over the local sweep's chunks")
    print(f"Python overhead per run (wall - compiled loop): one batch {(t_batch - loop_batch) / n * 1e6:.0f} us, "
          f"local sweep {(t_local - loop_local) / n * 1e6:.0f} us (its checks alone {t_checks / n * 1e6:.0f} us); "
          f"dask vs the batch's loop {(t_dask - loop_batch) / n * 1e6:.0f} us")
    print(f"dask / batch = {t_dask / t_batch:.2f} (target <= 1.3); dask results equal the local sweep's: {same}")
    print(f"LocalCluster start (2 workers): {t_cluster:.2f} s")
    print(f"worker start-up: import of slidingmode {min(cold_import, warm_import):.2f} s, then the first chunk "
          f"(1 run): cold caches {cold_first:.2f} s, warm caches {warm_first:.2f} s; a later chunk "
          f"{min(cold_later, warm_later):.2f} s")


if __name__ == "__main__":
    main()
