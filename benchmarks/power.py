"""Power benchmark (not a test): the wscc9-fault HOSM loop against a hand-fused floor, and the CCT searches.

A. ``wscc9-fault`` (MODELS.md §4), HOSM case: the one-axis WSCC 9-bus plant (``plants/_multimachine.py``,
   3 machines, reduced network as matrix parameters), per machine an order-2 Levant differentiator
   (recursive, ``euler``, L = 500) and a quasi-continuous r = 3 controller (alpha = 5, direction -1,
   u_ff = E_fd,i*) sampled every Ts = 1 ms, bolted fault at bus 7 at t = 1 s cleared at 1.083 s by
   tripping line 5-7 (two events switching G and B), classical RK4 at dt = 1e-4 s, 20 s (200,000 steps),
   recording the nine plant states, the three controls and the rotor angles every 10 steps.

   (engine) ``simulate`` of the scenario's own diagram; the compiled call is timed (its Python
   set-up is reported beside it).
   (floor) a hand-fused Numba loop of the same arithmetic, written at the scalar level: the plant
   network of ``multimachine_deriv`` (one sin/cos per machine pair, the kernel's accumulation order,
   ω_s/(2H_i) and X_d − X'_d hoisted as the same expressions), the Levant n = 2 recursive Euler step and
   the QC r = 3 recursion of the library kernels operation by operation (as ``benchmarks/engine.py``),
   σ_i = δ_i − δ_i* as the Sum block computes it, the three networks as rows of one array switched at the
   event steps, RK4 in the engine's operation order (stage states x + dt·(a·k), update
   x + dt·(b0 k0 + b1 k1 + b2 k2 + b3 k3)), recording every 10th step. It computes only what is needed
   (the differentiators read δ, a state, so no plant output kernel runs); nothing the engine does for
   generality (signal arrays, event tables, finiteness checks, the recording index arrays) is in it.
   Before timing, the recorded trajectories of (engine) and (floor) must be bit-identical
   (``np.array_equal``); else the script stops and names the first differing sample.

B. The critical clearing time of ``wscc9-classical`` (classical model, fault at bus 7 at t = 0,
   trip of 5-7) to 1e-4 s: rounds of 2 x threads durations, each round one batched compiled call;
   wall time (first call, then warm: median of 3) and CPU time, runs, rounds.

C. The CCT table of the report: ``smib-fault`` and ``wscc9-fault`` for the open loop, the tuned
   AVR + PSS and the chapter's HOSM, and ``wscc9-classical``, each to 1e-4 s.

D. Contingency screening of the 39-bus system (``slidingmode.analysis.screen``, issue 21 part 6):
   ``ieee39-classical`` (classical model, D = 0, open loop, t_fault = 0), a bolted fault at each end of every
   line cleared by opening it (92 contingencies, 22 of which island a machine and are listed, not
   bisected: 70 bisected), CCT to 1e-4 s on dt = 1e-4 s, unstable: separation > 180 deg within 5 s.
   (local) every contingency of a round in one batch: plain bisection from [0, 1] s, and with a coarse
   first bracket on dt = 1 ms (``coarse_dt=1e-3``; the final bracket's ends always simulated at 1e-4 s);
   (dask) the coarse-then-fine screening on a local 2-worker cluster (one thread each);
   (one at a time) the estimate runs x seconds per run: the plain screening's runs, each a single
   unbatched ``simulate`` of one contingency (median of 3 measured single runs);
   (HOSM, ``--hosm``) ``ieee39-fault``'s HOSM case (one-axis, t_fault = 1 s, horizon 5 s), coarse then fine.
   Warm caches: each configuration first screens one contingency to tol 1e-2 (compiles both grids).

Timing: ``time.thread_time`` for single-threaded parts (the machine may be shared); wall clock for
the CCT (parallel); engine and floor alternated A B A B, medians of 5 (3 with ``--quick``).

Run: python benchmarks/power.py [--quick] [--no-table] [--screen-only] [--no-dask] [--hosm] [--backend auto|numba]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numba
import numpy as np
from engine import LoopClock  # benchmarks/engine.py: times the compiled call inside simulate (either backend)
from numba import njit

from slidingmode import Grid, SimConfig
from slidingmode import simulate as _simulate
from slidingmode.analysis import critical_clearing_time
from slidingmode.scenarios import build_wscc9_fault

clock = time.thread_time
BACKEND = "auto"  # simulate's backend for the engine runs here (--backend)


def simulate(*args, **kw):
    """:func:`slidingmode.simulate` on :data:`BACKEND`."""
    return _simulate(*args, backend=BACKEND, **kw)
DT, T, DEC = 1e-4, 20.0, 10
B0, B1 = 1.0 / 6.0, 1.0 / 3.0  # the RK4 weights as the engine's tableau holds them
RECORD = ["plant.x.delta1", "plant.x.delta2", "plant.x.delta3", "plant.x.omega1", "plant.x.omega2",
          "plant.x.omega3", "plant.x.Eq1", "plant.x.Eq2", "plant.x.Eq3", "exc1.ctrl.u", "exc2.ctrl.u", "exc3.ctrl.u"]


def floor_args(diagram):
    """The floor's arguments, read from the scenario's diagram (the values the engine packs)."""
    plant = diagram.blocks["plant"]
    pp = plant.params
    ev = {e.name: e for e in diagram.events}
    nets = [(pp.G, pp.B), (ev["fault"].set["plant.G"], ev["fault"].set["plant.B"]),
            (ev["clear"].set["plant.G"], ev["clear"].set["plant.B"])]
    NET = np.array([np.concatenate([np.ravel(G), np.ravel(B)]) for G, B in nets])  # (3 stages, 18)
    M = np.array([pp.omega_s / (2.0 * h) for h in pp.H])  # the kernel's ω_s / (2 H_i), the same expression
    PL = np.array([[float(pp.P_m[i]), float(pp.D[i]), float(pp.X_d[i] - pp.X_dp[i]), float(pp.T_do[i]), M[i]]
                   for i in range(3)])
    diff = diagram.blocks["exc1.diff"]
    C = np.asarray(diff.kernel_params().k, dtype=float)  # recursive coefficients lam[j] L^(1/(n+1-j))
    Q = np.array([[float(diagram.blocks[f"exc{i}.ctrl"].params.direction * diagram.blocks[f"exc{i}.ctrl"].params.alpha),
                   float(diagram.blocks[f"exc{i}.ctrl"].params.u_ff)] for i in (1, 2, 3)])
    beta = np.asarray(diagram.blocks["exc1.ctrl"].params.beta, dtype=float)
    dstar = np.asarray(diagram.blocks["ref"].params.value, dtype=float)
    steps = np.array([round(float(ev["fault"].at) / DT), round(float(ev["clear"].at) / DT)])
    m = round(diff.sample_period / DT)
    return NET, PL, C, Q, beta, dstar, steps, m, diff.sample_period, float(pp.omega_s)


@njit(error_model="numpy", inline="always")
def _net(d1, d2, d3, e1, e2, e3, g, b):
    """(I_q, I_d) of the three machines: multimachine_output/deriv's pairwise accumulation, in its order."""
    iq1, iq2, iq3 = g[0] * e1, g[4] * e2, g[8] * e3
    id1, id2, id3 = -b[0] * e1, -b[4] * e2, -b[8] * e3
    a = d2 - d1  # pair (1, 2)
    c, s = math.cos(a), math.sin(a)
    iq1 += e2 * (g[1] * c - b[1] * s)
    id1 -= e2 * (g[1] * s + b[1] * c)
    iq2 += e1 * (g[3] * c + b[3] * s)
    id2 -= e1 * (b[3] * c - g[3] * s)
    a = d3 - d1  # pair (1, 3)
    c, s = math.cos(a), math.sin(a)
    iq1 += e3 * (g[2] * c - b[2] * s)
    id1 -= e3 * (g[2] * s + b[2] * c)
    iq3 += e1 * (g[6] * c + b[6] * s)
    id3 -= e1 * (b[6] * c - g[6] * s)
    a = d3 - d2  # pair (2, 3)
    c, s = math.cos(a), math.sin(a)
    iq2 += e3 * (g[5] * c - b[5] * s)
    id2 -= e3 * (g[5] * s + b[5] * c)
    iq3 += e2 * (g[7] * c + b[7] * s)
    id3 -= e2 * (b[7] * c - g[7] * s)
    return iq1, iq2, iq3, id1, id2, id3


@njit(error_model="numpy", inline="always")
def _f(x, u, g, b, PL, ws, k):
    """multimachine_deriv into k (9 entries), from the scalars of x."""
    iq1, iq2, iq3, id1, id2, id3 = _net(x[0], x[1], x[2], x[6], x[7], x[8], g, b)
    iqs = (iq1, iq2, iq3)
    ids = (id1, id2, id3)
    for i in range(3):
        w = x[3 + i] - ws
        e = x[6 + i]
        k[i] = w
        k[3 + i] = PL[i, 4] * (PL[i, 0] - PL[i, 1] * w - e * iqs[i])
        k[6 + i] = (u[i] - e - PL[i, 2] * ids[i]) / PL[i, 3]


@njit(error_model="numpy", inline="always")
def _spow23(e):
    return math.pow(e, 2.0 / 3.0) if e > 0.0 else (-math.pow(-e, 2.0 / 3.0) if e < 0.0 else 0.0)


@njit(error_model="numpy", inline="always")
def _ssqrt(e):
    return math.sqrt(e) if e > 0.0 else (-math.sqrt(-e) if e < 0.0 else 0.0)


@njit(error_model="numpy")
def floor(x0, z0, n, dec, dt, m, tau, NET, PL, C, Q, beta, dstar, steps, ws, REC):
    """The true floor: scalar-level plant network, Levant n = 2 (recursive, euler) and QC r = 3 per machine."""
    x = x0.copy()
    z = z0.copy()
    u = np.zeros(3)
    xs = np.zeros(9)
    k0, k1, k2, k3 = np.zeros(9), np.zeros(9), np.zeros(9), np.zeros(9)
    nc0, nc1, nc2 = -C[0], -C[1], -C[2]
    b1, b2 = beta[0], beta[1]
    stage = 0
    g = NET[0, :9]
    b = NET[0, 9:]
    rc = 0
    row = 0
    for k in range(n + 1):
        if k == steps[0] or k == steps[1]:
            stage += 1
            g = NET[stage, :9]
            b = NET[stage, 9:]
        if k % m == 0:  # sample: σ_i = δ_i − δ_i*, differentiator, controller (the plant outputs δ = x)
            for i in range(3):
                f = 0.0 + 1.0 * x[i] + (-1.0) * dstar[i]
                z0i, z1i, z2i = z[i, 0], z[i, 1], z[i, 2]
                v0 = nc0 * _spow23(z0i - f) + z1i
                v1 = nc1 * _ssqrt(z1i - v0) + z2i
                e = z2i - v1
                v2 = nc2 * (1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0))
                z0i = z0i + tau * v0
                z1i = z1i + tau * v1
                z2i = z2i + tau * v2
                z[i, 0], z[i, 1], z[i, 2] = z0i, z1i, z2i
                nprev = abs(z0i)
                psi = 1.0 if z0i > 0.0 else (-1.0 if z0i < 0.0 else 0.0)
                t1 = b1 * math.pow(nprev, 2.0 / 3.0)
                phi = z1i + t1 * psi
                nprev = abs(z1i) + t1
                psi = phi / nprev if nprev > 0.0 else 0.0
                t2 = b2 * math.sqrt(nprev)
                phi = z2i + t2 * psi
                nprev = abs(z2i) + t2
                psi = phi / nprev if nprev > 0.0 else 0.0
                u[i] = Q[i, 1] - Q[i, 0] * psi
        if rc == 0:
            for j in range(9):
                REC[row, j] = x[j]
            for i in range(3):
                REC[row, 9 + i] = u[i]
            row += 1
        rc += 1
        if rc == dec:
            rc = 0
        if k == n:
            break
        _f(x, u, g, b, PL, ws, k0)
        for j in range(9):
            xs[j] = x[j] + dt * (0.5 * k0[j])
        _f(xs, u, g, b, PL, ws, k1)
        for j in range(9):
            xs[j] = x[j] + dt * (0.5 * k1[j])
        _f(xs, u, g, b, PL, ws, k2)
        for j in range(9):
            xs[j] = x[j] + dt * k2[j]
        _f(xs, u, g, b, PL, ws, k3)
        for j in range(9):
            x[j] = x[j] + dt * (B0 * k0[j] + B1 * k1[j] + B1 * k2[j] + B0 * k3[j])
    return 0.0


def bench_engine(repeats: int) -> dict:
    diagram, x0 = build_wscc9_fault()
    grid = Grid(dt=DT, T=T)
    cfg = SimConfig(record=RECORD, decimation=DEC, threads=1)
    NET, PL, C, Q, beta, dstar, steps, m, tau, ws = floor_args(diagram)
    z0 = np.array([x0[f"exc{i}.diff"] for i in (1, 2, 3)], dtype=float)
    xp = np.asarray(x0["plant"], dtype=float)
    n = grid.n
    REC = np.zeros((n // DEC + 1, 12))
    fargs = (xp, z0, n, DEC, DT, m, tau, NET, PL, C, Q, beta, dstar, steps, ws, REC)
    floor(*fargs)  # compile
    res = simulate(diagram, x0, grid=grid, config=cfg)  # compile / load
    eng = np.column_stack([res[k] for k in RECORD])
    if not np.array_equal(eng, REC):
        bad = np.argwhere(eng != REC)[0]
        raise SystemExit(f"engine and floor differ first at sample {bad[0]} (t = {res.time[bad[0]]:.4f} s), column "
                         f"{RECORD[bad[1]]}: {eng[tuple(bad)]!r} vs {REC[tuple(bad)]!r}")
    t_eng, t_floor, t_sim = [], [], []
    with LoopClock(clock) as lc:  # the compiled call's thread time, apart from simulate's Python set-up
        for _ in range(repeats):
            t0 = clock()
            simulate(diagram, x0, grid=grid, config=cfg)
            t_sim.append(clock() - t0)
            t_eng.append(lc.last())
            t0 = clock()
            floor(*fargs)
            t_floor.append(clock() - t0)
    med = statistics.median
    return {"steps": n, "engine_ns": med(t_eng) / n * 1e9, "floor_ns": med(t_floor) / n * 1e9,
            "simulate_ms": med(t_sim) * 1e3, "ratio": med(t_eng) / med(t_floor)}


def bench_cct(repeats: int) -> dict:
    t0 = time.perf_counter()
    first = critical_clearing_time("wscc9-classical", tol=1e-4)
    first_wall = time.perf_counter() - t0
    walls, cpus, r = [], [], first
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        r = critical_clearing_time("wscc9-classical", tol=1e-4)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return {"cct": r.cct, "bracket": r.bracket, "runs": r.runs, "rounds": r.rounds, "first_wall_s": first_wall,
            "warm_wall_s": statistics.median(walls), "warm_cpu_s": statistics.median(cpus)}


def cct_table() -> list[tuple[str, str, object]]:
    rows = []
    for scen in ("smib-fault", "wscc9-fault"):
        for case in ("open-loop", "avr-pss", "hosm"):
            rows.append((scen, case, critical_clearing_time(scen, case=case, tol=1e-4)))
    rows.append(("wscc9-classical", "open-loop", critical_clearing_time("wscc9-classical", tol=1e-4)))
    return rows


def _timed_screen(name: str, **kw) -> tuple[float, object]:
    from slidingmode.analysis import screen

    screen(name, ["16-17@16"], tol=1e-2, **{k: v for k, v in kw.items() if k != "contingencies"})  # compile / load
    t0 = time.perf_counter()
    ds = screen(name, tol=1e-4, **kw)
    return time.perf_counter() - t0, ds


def bench_screen(dask: bool, hosm: bool) -> dict:
    from slidingmode.scenarios import build_ieee39_classical

    out = {}
    out["plain_s"], plain = _timed_screen("ieee39-classical")
    out["coarse_s"], coarse = _timed_screen("ieee39-classical", coarse_dt=1e-3)
    out["plain_runs"], out["coarse_fine_runs"] = int(plain["runs"].sum()), int(coarse["runs"].sum())
    out["coarse_all_runs"], out["plain_rounds"], out["coarse_rounds"] = (coarse.attrs["runs_now"],
                                                                         plain.attrs["rounds"], coarse.attrs["rounds"])
    out["bisected"] = int((plain["runs"].values > 0).sum())
    out["same_cct"] = int(np.sum(np.isclose(plain["cct"].values, coarse["cct"].values, atol=1e-4 + 1e-12)
                                 | np.isnan(plain["cct"].values)))
    d, x0 = build_ieee39_classical(clear_after=0.2)
    cfg = SimConfig(integrator="rk4", record=[f"plant.x.delta{i}" for i in range(1, 11)], decimation=10)  # as screen
    grid = Grid(dt=1e-4, T=5.0)
    simulate(d, x0, grid=grid, config=cfg)
    singles = []
    for _ in range(3):
        t0 = time.perf_counter()
        simulate(d, x0, grid=grid, config=cfg)
        singles.append(time.perf_counter() - t0)
    out["single_s"] = statistics.median(singles)
    out["one_at_a_time_s"] = out["plain_runs"] * out["single_s"]
    if dask:
        from dask.distributed import Client, LocalCluster

        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
                Client(cl) as client:
            out["dask_s"], dds = _timed_screen("ieee39-classical", coarse_dt=1e-3, client=client)
            out["dask_equal"] = bool(np.array_equal(dds["cct"].values, coarse["cct"].values, equal_nan=True))
    if hosm:
        out["hosm_s"], hds = _timed_screen("ieee39-fault", control="hosm", coarse_dt=1e-3)
        out["hosm_fine_runs"], out["hosm_all_runs"] = int(hds["runs"].sum()), hds.attrs["runs_now"]
        out["hosm_ds"] = hds
    out["coarse_ds"], out["plain_ds"] = coarse, plain
    return out


def print_screen(s: dict) -> None:
    print(f"D. 39-bus classical screening, {s['bisected']} contingencies bisected to 1e-4 s (dt = 1e-4 s, 5 s horizon)")
    print(f"   local, plain bisection:        {s['plain_s']:7.1f} s wall  ({s['plain_runs']} runs, "
          f"{s['plain_rounds']} batched rounds)")
    print(f"   local, 1 ms bracket first:     {s['coarse_s']:7.1f} s wall  ({s['coarse_fine_runs']} runs at 1e-4 s + "
          f"{s['coarse_all_runs'] - s['coarse_fine_runs']} at 1e-3 s, {s['coarse_rounds']} rounds; CCT equal to the "
          f"plain one within 1e-4 s for {s['same_cct']} of {len(s['plain_ds']['cct'])})")
    if "dask_s" in s:
        print(f"   Dask, 2 workers, 1 ms first:   {s['dask_s']:7.1f} s wall  (CCTs equal to the local: "
              f"{s['dask_equal']})")
    print(f"   one at a time (estimate):      {s['one_at_a_time_s']:7.1f} s = {s['plain_runs']} runs x "
          f"{s['single_s']:.3f} s per single run")
    print("   target: <= 30 s warm on 2 cores")
    if "hosm_s" in s:
        print(f"   HOSM (ieee39-fault), 1 ms first: {s['hosm_s']:7.1f} s wall ({s['hosm_fine_runs']} runs at 1e-4 s + "
              f"{s['hosm_all_runs'] - s['hosm_fine_runs']} at 1e-3 s); target <= 120 s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-table", action="store_true", help="skip the CCT table (C)")
    ap.add_argument("--screen-only", action="store_true", help="only the 39-bus screening (D)")
    ap.add_argument("--backend", default="auto", help="the engine's backend for A: auto (the C loop) or numba")
    ap.add_argument("--no-dask", action="store_true", help="D without the 2-worker Dask cluster")
    ap.add_argument("--hosm", action="store_true", help="D also for ieee39-fault's HOSM case (minutes)")
    args = ap.parse_args()
    global BACKEND
    BACKEND = args.backend
    reps = 3 if args.quick else 5
    print(f"threads: {numba.config.NUMBA_NUM_THREADS}")
    if args.screen_only:
        s = bench_screen(not args.no_dask, args.hosm)
        print_screen(s)
        return
    e = bench_engine(reps)
    print(f"A. wscc9-fault HOSM, RK4 dt = 1e-4 s, {e['steps']} steps (engine and floor bit-identical)")
    print(f"   engine  {e['engine_ns']:8.1f} ns/step   (whole simulate {e['simulate_ms']:.1f} ms)")
    print(f"   floor   {e['floor_ns']:8.1f} ns/step")
    print(f"   engine / floor = {e['ratio']:.3f}   (target <= 1.3)")
    c = bench_cct(reps)
    print(f"B. CCT wscc9-classical to 1e-4 s: {c['cct']:.4f} s, bracket {c['bracket']}, {c['runs']} runs in "
          f"{c['rounds']} rounds")
    print(f"   first call {c['first_wall_s']:.2f} s; warm {c['warm_wall_s']:.3f} s wall, {c['warm_cpu_s']:.3f} s CPU "
          "(target < 1 s warm on 2 cores)")
    if not args.no_table:
        print("C. CCT table (tol 1e-4 s; limit 180 deg within 5 s after the fault)")
        print(f"   {'scenario':18s} {'case':10s} {'CCT [s]':>9s}  bracket              runs  wall [s]")
        for scen, case, r in cct_table():
            print(f"   {scen:18s} {case:10s} {r.cct:9.4f}  ({r.bracket[0]:.4f}, {r.bracket[1]:.4f})  {r.runs:4d}  "
                  f"{r.wall_s:7.2f}")
    print_screen(bench_screen(not args.no_dask, args.hosm))


if __name__ == "__main__":
    main()
