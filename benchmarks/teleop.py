"""Teleoperation benchmark (not a test, issue 10): the engine against a hand-fused loop of the same arithmetic.

A. ``teleop-free`` (MODELS.md §4): 30 s at dt = 1e-4 s (3·10^5 steps), the 2-SMC slave, T = 0.5 s, the
   scenario's recording (16 columns at every step). B. The delay sweep: 64 delays T1 = T2 = T in [0, 1.5] s
   as ONE batch (``build_delay_sweep``, the sweep recording: 4 signals every 1 ms), parallel over the runs.

The hand loop (B) is the true floor of the same arithmetic: scalar locals, the parameters read once from
the blocks' own parameter objects, the library kernels' operations in their order (``human_output``,
``sbs_update_euler`` with ``sqrt`` for ⌈·⌋^(1/2) and ``sgn(0) = 0``, ``master_impedance_update``,
``_slave_impedance``, the semi-implicit ``mass_damper_semi_implicit_update``), the channel as two ring
buffers that store u_k and read u_(k−n) (``delay_through_update``), the engine's ``t = k dt``, its compiler
settings (``njit(error_model="numpy")``, no fastmath) and the same recorded samples. Before timing, every
recorded column of every run must be bit-identical to the engine's (else the benchmark stops, naming the
first differing sample).

Timing: ``time.thread_time`` for the single run (CPU time of this thread; the machine may be shared), engine
and hand loop alternated, medians of 5 (3 with ``--quick``); wall clock (``perf_counter``) for the parallel
sweep, both on all Numba threads. The engine is timed on its compiled call inside ``simulate``
(``CompiledLoop.__call__`` wrapped) and on the whole ``simulate`` call. "Compiles once": the number of
compiled loops the engine holds before and after sweeping a second, different set of 64 delays.

Target (issue 10): engine <= 1.5x the hand loop on both.

Run: python benchmarks/teleop.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numba
import numpy as np
from engine import LoopClock  # benchmarks/engine.py: times the compiled call inside simulate
from numba import njit, prange

from slidingmode import Grid, simulate
from slidingmode.engine._memo import LOOPS
from slidingmode.scenarios import build_delay_sweep, build_teleop, get_scenario
from slidingmode.scenarios._teleop_sweeps import DELAYS, SWEEP_CONFIG

clock = time.thread_time
FREE = get_scenario("teleop-free")
FULL_COLS = ("human.x_d", "human.f", "master.plant.pos", "master.plant.vel", "master.obs.v", "master.ctrl.u",
             "slave.plant.pos", "slave.plant.vel", "slave.obs.v", "slave.ctrl.u", "channel.m2s.y", "env.f")
SWEEP_COLS = ("human.x_d", "master.plant.pos", "slave.plant.pos", "slave.ctrl.u")


# ------------------------------------------------------------------ the hand-fused loop
@njit(error_model="numpy", inline="always")
def _sqrt_s(x):
    if x > 0.0:
        return math.sqrt(x)
    if x < 0.0:
        return -math.sqrt(-x)
    return 0.0


@njit(error_model="numpy", inline="always")
def _sgn(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit(error_model="numpy")
def hand_one(i, n, dec, dt, tau, h, N1, N2, size, full, HU, OB, MC, SC, MP, SP, REC):
    """One 30 s run of the teleoperator (free space, 2-SMC slave); writes REC[i]."""
    Kh, Bh, A, freq = HU
    a1, l1, a2, l2, E1, E2 = OB
    Mm, Cm, Mbm, Cbm, Kbm, Kf = MC
    Ms, Cs, Mbs, Cbs, Kbs, Kp, Kg, Ki, sMbm, sCbm, sKbm, sKf = SC
    pMm, pCm = MP
    pMs, pCs = SP
    n1, n2 = N1[i], N2[i]
    fwd = np.zeros((size, 5))
    bwd = np.zeros(size)
    xm = vm = xs = vs = 0.0
    m1 = m2 = m3 = m4 = 0.0  # master observer x̂1, x̃2, x̂2, Θ̃
    s1 = s2 = s3 = s4 = 0.0  # slave observer
    S1 = S2 = S3 = 0.0
    wi = 0  # the ring buffers' write slot (both lines advance together)
    rc = 0
    r = 0
    for k in range(n + 1):
        t = k * dt
        # operator (human_output) and environment (free space)
        w = 2.0 * math.pi * freq
        xd = A * math.sin(w * t)
        vd = A * w * math.cos(w * t)
        fh = Kh * (xd - xm) + Bh * (vd - vm)
        fe = 0.0
        # master observer (sbs_update_euler, fixed flags), outputs from the pre-update state
        e1 = xm - m1
        e2 = m2 - m3
        d1 = m2 + l1 * _sqrt_s(e1)
        d2 = a1 * _sgn(e1)
        d3 = E1 * (m4 + l2 * _sqrt_s(e2))
        d4 = E2 * a2 * _sgn(e2)
        vmh, amh = m2, d3
        m1, m2, m3, m4 = m1 + tau * d1, m2 + tau * d2, m3 + tau * d3, m4 + tau * d4
        # slave -> master line: store f_e(k), read f_e(k - n2)
        bwd[wi] = fe
        j = wi - n2
        if j < 0:
            j += size
        fed = bwd[j]
        # master impedance control (18.30)
        um = -fh + Cm * vmh + (Mm / Mbm) * (fh - Kf * fed - Cbm * vmh - Kbm * xm)
        # master -> slave line: (x_m, v̂_m, â_m, f_h, f_e^d echoed)
        fwd[wi, 0] = xm
        fwd[wi, 1] = vmh
        fwd[wi, 2] = amh
        fwd[wi, 3] = fh
        fwd[wi, 4] = fed
        j = wi - n1
        if j < 0:
            j += size
        xmd, vmd, amd, fhd, fedd = fwd[j, 0], fwd[j, 1], fwd[j, 2], fwd[j, 3], fwd[j, 4]
        wi += 1
        if wi == size:
            wi = 0
        # slave observer
        e1 = xs - s1
        e2 = s2 - s3
        d1 = s2 + l1 * _sqrt_s(e1)
        d2 = a1 * _sgn(e1)
        d3 = E1 * (s4 + l2 * _sqrt_s(e2))
        d4 = E2 * a2 * _sgn(e2)
        vsh, ash = s2, d3
        s1, s2, s3, s4 = s1 + tau * d1, s2 + tau * d2, s3 + tau * d3, s4 + tau * d4
        # slave 2-SMC impedance control (_slave_impedance, model feed-forward)
        xt = xs - Kp * xmd
        xtd = vsh - Kp * vmd
        xtdd = ash - Kp * amd
        ie = Mbs * xtdd + Cbs * xtd + Kbs * xt + fe
        om = xtd + (Cbs / Mbs) * xt + S1 / Mbs + (Ki / Mbs) * S3
        aff = (fhd - sKf * fedd - sCbm * vmd - sKbm * xmd) / sMbm
        us = -(Ms / Mbs) * (Cbs * xtd + Kbs * xt + fe + Ki * S2) + Ms * Kp * aff + fe + Cs * vsh - Kg * om
        S1 = S1 + tau * (Kbs * xt + fe)
        S3 = S3 + tau * S2
        S2 = S2 + tau * _sgn(ie)
        if rc == 0:
            if full:
                row = REC[i, r]
                row[0], row[1], row[2], row[3], row[4], row[5] = xd, fh, xm, vm, vmh, um
                row[6], row[7], row[8], row[9] = xs, vs, vsh, us
                row[10], row[11], row[12], row[13], row[14], row[15] = xmd, vmd, amd, fhd, fedd, fe
            else:
                REC[i, r, 0] = xd
                REC[i, r, 1] = xm
                REC[i, r, 2] = xs
                REC[i, r, 3] = us
            r += 1
        rc += 1
        if rc == dec:
            rc = 0
        if k == n:
            break
        # plants: semi-implicit Euler with the inputs of t_k held
        vm = vm + h * ((um + 1.0 * fh - pCm * vm) / pMm)
        xm = xm + h * vm
        vs = vs + h * ((us + -1.0 * fe - pCs * vs) / pMs)
        xs = xs + h * vs


@njit(error_model="numpy", parallel=True)
def hand_batch(n, dec, dt, tau, h, N1, N2, size, full, HU, OB, MC, SC, MP, SP, REC):
    for i in prange(N1.shape[0]):
        hand_one(i, n, dec, dt, tau, h, N1, N2, size, full, HU, OB, MC, SC, MP, SP, REC)


@njit(error_model="numpy")
def hand_serial(n, dec, dt, tau, h, N1, N2, size, full, HU, OB, MC, SC, MP, SP, REC):
    for i in range(N1.shape[0]):
        hand_one(i, n, dec, dt, tau, h, N1, N2, size, full, HU, OB, MC, SC, MP, SP, REC)


def hand_args(d, delays, grid, dec, full):
    """The hand loop's arguments, read from the diagram's blocks (the values the engine packs)."""
    b = d.blocks
    hu, ob = b["human"].params, b["master.obs"].params
    mc, sc = b["master.ctrl"].params, b["slave.ctrl"].params
    mp, sp = b["master.plant"].params, b["slave.plant"].params
    line = b["channel.m2s"]
    tau, h = b["master.obs"].sample_period, b["master.plant"].sample_period
    N = np.array([round(T / tau) for T in delays], dtype=np.int64)
    HU = (hu.K_h, hu.B_h, hu.amplitude, hu.frequency)
    OB = (ob.alpha1, ob.lam1, ob.alpha2, ob.lam2, ob.E1, ob.E2)
    MC = (mc.M_m, mc.C_m, mc.Mbar_m, mc.Cbar_m, mc.Kbar_m, mc.K_f)
    SC = (sc.M_s, sc.C_s, sc.Mbar_s, sc.Cbar_s, sc.Kbar_s, sc.K_p, sc.K_g, sc.K_i, sc.Mbar_m, sc.Cbar_m, sc.Kbar_m,
          sc.K_f)
    REC = np.zeros((len(delays), grid.n // dec + 1, 16 if full else 4))
    return (grid.n, dec, grid.dt, tau, h, N, N.copy(), line.max_samples + 1, full, HU, OB, MC, SC, (mp.M, mp.C),
            (sp.M, sp.C), REC)


# ------------------------------------------------------------------ helpers


def engine(d, x0, grid, cfg, params=None, clock_fn=clock):
    """(result, whole simulate call [s], compiled call [s])."""
    with LoopClock(clock_fn) as lc:
        t0 = clock_fn()
        res = simulate(d, x0, grid=grid, config=cfg, params=params)
        t1 = clock_fn()
    return res, t1 - t0, lc.last()


def check_identical(what, res, cols, REC, batched):
    j = 0
    for name in cols:
        a = np.asarray(res[name])
        a = a if batched else a[None]
        a = a[..., None] if a.ndim == 2 else a
        b = REC[..., j:j + a.shape[-1]]
        j += a.shape[-1]
        if not np.array_equal(a, b):
            run, k, col = (int(v[0]) for v in np.nonzero(a != b))
            raise AssertionError(f"{what}: {name} differs first in run {run} at sample {k} (column {col}): engine "
                                 f"{a[run, k, col]!r}, hand {b[run, k, col]!r}; the floor no longer matches")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 repeats, a 5 s horizon")
    args = ap.parse_args(argv)
    reps = 3 if args.quick else 5
    grid = Grid(dt=1e-4, T=5.0 if args.quick else 30.0)
    threads = numba.config.NUMBA_NUM_THREADS
    print(f"teleoperation benchmark: {grid.n} steps of {grid.dt:g} s, {threads} Numba threads, "
          f"numba {numba.__version__}")

    # A. one run
    d, x0 = build_teleop()
    t0 = time.perf_counter()
    res, _, _ = engine(d, x0, grid, FREE.config)
    first = time.perf_counter() - t0
    ha = hand_args(d, [0.5], grid, 1, True)
    t0 = time.perf_counter()
    hand_serial(*ha)
    hand_first = time.perf_counter() - t0
    check_identical("single run", res, FULL_COLS, ha[-1], False)
    print(f"A. teleop-free, one run: first call {first:.2f} s (compile or cache load), hand loop first call "
          f"{hand_first:.2f} s; bit-identical over {len(FULL_COLS)} signals x {grid.n + 1} samples")

    def eng_a():
        return engine(d, x0, grid, FREE.config)[1:]

    def hand_a():
        t = clock()
        hand_serial(*ha)
        return clock() - t

    rows: dict[str, list] = {"engine simulate": [], "engine loop": [], "hand": []}
    for _ in range(reps):
        whole, call = eng_a()
        rows["engine simulate"].append(whole)
        rows["engine loop"].append(call)
        rows["hand"].append(hand_a())
    med = {k: statistics.median(v) for k, v in rows.items()}
    print(f"   engine simulate {med['engine simulate'] * 1e3:8.1f} ms   engine loop {med['engine loop'] * 1e3:8.1f} ms"
          f"   hand {med['hand'] * 1e3:8.1f} ms   ratio loop/hand {med['engine loop'] / med['hand']:.2f}"
          f"   simulate/hand {med['engine simulate'] / med['hand']:.2f}   (thread time, median of {reps})")

    # B. the delay sweep: one batch
    ds, x0s = build_delay_sweep()
    before = len(LOOPS)
    t0 = time.perf_counter()
    rs, _, _ = engine(ds, x0s, grid, SWEEP_CONFIG, clock_fn=time.perf_counter)
    first = time.perf_counter() - t0
    hb = hand_args(ds, DELAYS, grid, 10, False)
    hand_batch(*hb)
    check_identical("delay sweep", rs, SWEEP_COLS, hb[-1], True)
    shifted = np.round(np.asarray(DELAYS) * 0.5 + 0.25, 3)  # a second, different set of 64 delays
    rs2, _, _ = engine(ds, x0s, grid, SWEEP_CONFIG, params=ds.params.with_values(
        {"channel.m2s.delay": shifted, "channel.s2m.delay": shifted}), clock_fn=time.perf_counter)
    loops = len(LOOPS) - before
    print(f"B. delay sweep, {len(DELAYS)} delays in [0, 1.5] s as one batch: first call {first:.2f} s; "
          f"bit-identical to the hand loop run by run; compiled loops added by two sweeps: {loops} "
          f"({'compiles once' if loops <= 1 else 'RECOMPILES'}); status {set(rs2.status.tolist())}")
    rows = {"engine simulate": [], "engine loop": [], "hand": []}
    for _ in range(reps):
        _, whole, call = engine(ds, x0s, grid, SWEEP_CONFIG, clock_fn=time.perf_counter)
        rows["engine simulate"].append(whole)
        rows["engine loop"].append(call)
        t = time.perf_counter()
        hand_batch(*hb)
        rows["hand"].append(time.perf_counter() - t)
    med = {k: statistics.median(v) for k, v in rows.items()}
    per_run = med["engine loop"] / len(DELAYS)
    print(f"   engine simulate {med['engine simulate']:8.2f} s    engine loop {med['engine loop']:8.2f} s   "
          f"hand {med['hand']:8.2f} s    ratio loop/hand {med['engine loop'] / med['hand']:.2f}   simulate/hand "
          f"{med['engine simulate'] / med['hand']:.2f}   ({per_run * 1e3:.0f} ms per run, wall clock, median of "
          f"{reps})")


if __name__ == "__main__":
    main()
