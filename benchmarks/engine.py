"""Engine benchmark (not a test): the one-axis SMIB loop of MODELS.md §3.2 / `smib-cl`.

Closed loop: SMIB3 plant (explicit Euler, dt = 1e-5 s, 10 s = 1e6 steps),
sigma = delta - delta*, order-2 Levant differentiator (recursive, `euler`,
L = 200, lam = (2, 1.5, 1.1)) and the quasi-continuous r = 3 controller
(alpha = 20, direction = -1, u_ff = E_fd*), all sampled every step.

Times, side by side in one process:
  (a) slidingmode's fused engine loop,
  (b) a hand-fused Numba loop of the same arithmetic written here: the closed loop plus the
      plant's declared outputs (T_e, V_t) that the engine evaluates at every step; (b') the same
      without those outputs (only what the loop itself needs),
  (c) a plain-Python loop of (b) (fewer steps),
  (d) scipy solve_ivp (RK45, max_step = dt) on the continuous-time version of the loop (fewer steps),
  (e) a batch of 1,000 runs (0.1 s each) on 1 thread vs all threads,
plus the cold compile (fresh process) and the warm start (same structure, new diagram).

Run: python benchmarks/engine.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import time

import numba
import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

from slidingmode import Diagram, Grid, SimConfig, simulate
from slidingmode.blocks import Constant, ConstantParams, Levant, LevantParams, QuasiContinuous, Sum
from slidingmode.blocks import QuasiContinuousParams as QCP
from slidingmode.plants import SMIB3, SMIB3Params, smib3_equilibrium

DT = 1e-5
DELTA_STAR = 0.744
L, LAM, ALPHA, BETA = 200.0, (2.0, 1.5, 1.1), 20.0, (1.0, 2.0)


def build_loop():
    plant = SMIB3("plant")
    _, efd = smib3_equilibrium(plant.params, delta=DELTA_STAR)
    blocks = [plant, Constant("ref", ConstantParams(value=[DELTA_STAR])), Sum("err", signs="+-"),
              Levant("diff", 2, LevantParams(L=L, lam=LAM), sample_period=DT, discretization="euler"),
              QuasiContinuous("ctrl", 3, QCP(alpha=ALPHA, direction=-1.0, u_ff=efd, beta=BETA), sample_period=DT)]
    connect = {"err.u0": "plant.delta", "err.u1": "ref.y", "diff.f": "err.y", "ctrl.sigma": "diff.z",
               "plant.Efd": "ctrl.u"}
    return Diagram(blocks, connect=connect), efd


def initial_state():
    """Plant at the equilibrium with delta + 0.2 rad; differentiator z = (sigma(0), 0, 0)."""
    x, _ = smib3_equilibrium(SMIB3Params(), delta=DELTA_STAR)
    x[0] += 0.2
    return {"plant": x, "diff": [0.2, 0.0, 0.0]}


# ------------------------------------------------------------------ (b) hand-fused loop


@njit(inline="always")
def _spow(x, a):
    return math.pow(x, a) if x > 0 else (-math.pow(-x, a) if x < 0 else 0.0)


@njit(inline="always")
def _sgn(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


@njit(inline="always")
def _rhs(x, efd, p):
    ws, H, D, TM, Tdo, Xd, Xq, Xdp = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]
    r, v, th, X = p[8] + p[11], p[9], p[10], p[12]
    s, c = v * math.sin(x[0] - th), v * math.cos(x[0] - th)
    det = r * r + (Xq + X) * (Xdp + X)
    b2 = x[2] - c
    i_d = (-r * s + (Xq + X) * b2) / det
    i_q = (r * b2 + (Xdp + X) * s) / det
    te = x[2] * i_q + (Xq - Xdp) * i_d * i_q
    return x[1] - ws, ws / (2.0 * H) * (TM - D * (x[1] - ws) - te), (efd - x[2] - (Xd - Xdp) * i_d) / Tdo


@njit(inline="always")
def _outputs(x, p):
    """The plant's declared outputs T_e and V_t, which the engine evaluates every step."""
    Xq, Xdp, v, th, rth, xth = p[6], p[7], p[9], p[10], p[11], p[12]
    r = p[8] + rth
    s, c = v * math.sin(x[0] - th), v * math.cos(x[0] - th)
    det = r * r + (Xq + xth) * (Xdp + xth)
    b2 = x[2] - c
    i_d = (-r * s + (Xq + xth) * b2) / det
    i_q = (r * b2 + (Xdp + xth) * s) / det
    vd = s + rth * i_d - xth * i_q
    vq = c + rth * i_q + xth * i_d
    return x[2] * i_q + (Xq - Xdp) * i_d * i_q, math.sqrt(vd * vd + vq * vq)


def hand_loop(x0, p, n, dt, c0, c1, c2, alpha, efd_star, b1, b2, with_outputs):
    x = x0.copy()
    z0, z1, z2 = x[0] - DELTA_STAR, 0.0, 0.0
    out = 0.0
    for _ in range(n):
        if with_outputs:
            te, vt = _outputs(x, p)
            out += te + vt
        f = x[0] - DELTA_STAR
        v0 = -c0 * _spow(z0 - f, 2.0 / 3.0) + z1
        v1 = -c1 * _spow(z1 - v0, 0.5) + z2
        v2 = -c2 * _sgn(z2 - v1)
        z0, z1, z2 = z0 + dt * v0, z1 + dt * v1, z2 + dt * v2
        # quasi-continuous r = 3 by its recursion (eqs. 18.12-18.15)
        n0 = abs(z0)
        t1 = b1 * math.pow(n0, 2.0 / 3.0)
        n1 = abs(z1) + t1
        psi1 = (z1 + t1 * _sgn(z0)) / n1 if n1 > 0 else 0.0
        t2 = b2 * math.pow(n1, 0.5)
        n2 = abs(z2) + t2
        psi2 = (z2 + t2 * psi1) / n2 if n2 > 0 else 0.0
        efd = efd_star + alpha * psi2
        d0, d1, d2 = _rhs(x, efd, p)
        x[0] += dt * d0
        x[1] += dt * d1
        x[2] += dt * d2
        out += x[0]
    return x, out


hand_fused = njit(hand_loop)


def coefficients():
    return [lam * L ** (1.0 / (3 - j)) for j, lam in enumerate(LAM)]


def closed_loop_ode(t, s, p, efd_star):
    """The same loop in continuous time (differentiator and control evaluated continuously)."""
    x, (z0, z1, z2) = s[:3], s[3:]
    c0, c1, c2 = coefficients()
    f = x[0] - DELTA_STAR
    v0 = -c0 * _spow.py_func(z0 - f, 2.0 / 3.0) + z1
    v1 = -c1 * _spow.py_func(z1 - v0, 0.5) + z2
    v2 = -c2 * _sgn.py_func(z2 - v1)
    n0 = abs(z0)
    t1 = BETA[0] * n0 ** (2.0 / 3.0)
    n1 = abs(z1) + t1
    psi1 = (z1 + t1 * _sgn.py_func(z0)) / n1 if n1 > 0 else 0.0
    t2 = BETA[1] * n1 ** 0.5
    n2 = abs(z2) + t2
    psi2 = (z2 + t2 * psi1) / n2 if n2 > 0 else 0.0
    return [*_rhs.py_func(x, efd_star + ALPHA * psi2, p), v0, v1, v2]


def best_of(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


COLD = """
import time; t0 = time.perf_counter()
import sys; sys.path.insert(0, 'benchmarks')
from engine import build_loop, initial_state
from slidingmode import Grid, SimConfig, simulate
t1 = time.perf_counter()
loop, _ = build_loop()
simulate(loop, initial_state(), grid=Grid(dt=1e-5, T=1e-3), config=SimConfig(integrator='euler'))
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="1 s instead of 10 s, fewer batch runs")
    args = ap.parse_args()
    T = 1.0 if args.quick else 10.0
    n = round(T / DT)
    reps = 3
    loop, efd = build_loop()
    x0 = initial_state()
    grid = Grid(dt=DT, T=T)
    cfg = SimConfig(integrator="euler", record=["plant.delta"], decimation=1000)

    cold = subprocess.run([sys.executable, "-c", COLD], capture_output=True, text=True, check=True).stdout.split()
    t_import, t_cold = float(cold[0]), float(cold[1])
    t0 = time.perf_counter()
    simulate(build_loop()[0], x0, grid=Grid(dt=DT, T=1e-3), config=cfg)  # compiles here
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulate(build_loop()[0], x0, grid=Grid(dt=DT, T=1e-3), config=cfg)
    t_warm = time.perf_counter() - t0

    res = {}
    res["engine"] = best_of(lambda: simulate(loop, x0, grid=grid, config=cfg), reps)
    p = SMIB3("p").pack(SMIB3Params())
    xp = x0["plant"]
    c0, c1, c2 = coefficients()
    fused_args = (xp, p, n, DT, c0, c1, c2, ALPHA, efd, BETA[0], BETA[1], True)
    minimal_args = fused_args[:-1] + (False,)
    hand_fused(*fused_args)
    hand_fused(*minimal_args)
    res["hand-fused numba"] = best_of(lambda: hand_fused(*fused_args), reps)
    res["hand-fused minimal"] = best_of(lambda: hand_fused(*minimal_args), reps)
    # agreement of (a) and (b): same arithmetic, same final state
    r = simulate(loop, x0, grid=grid, config=SimConfig(integrator="euler", record=["plant.delta"],
                                                                   decimation=n))
    xf, _ = hand_fused(*fused_args)
    agree = abs(r["plant.delta"][-1] - xf[0])

    n_py = 20_000
    t_py = best_of(lambda: hand_loop(xp, p, n_py, DT, c0, c1, c2, ALPHA, efd, BETA[0], BETA[1], True), 1)
    n_ivp_T = 0.02
    t0 = time.perf_counter()
    sol = solve_ivp(closed_loop_ode, (0.0, n_ivp_T), np.r_[xp, xp[0] - DELTA_STAR, 0.0, 0.0], method="RK45",
                    max_step=DT, args=(p, efd))
    t_ivp = time.perf_counter() - t0

    B, Tb = (200, 0.05) if args.quick else (1000, 0.1)
    xb = np.tile(xp, (B, 1))
    xb[:, 0] = DELTA_STAR + np.linspace(-0.2, 0.2, B)
    xb = {"plant": xb, "diff": np.c_[xb[:, 0] - DELTA_STAR, np.zeros((B, 2))]}
    gb = Grid(dt=DT, T=Tb)
    cb1 = SimConfig(integrator="euler", record=["plant.delta"], decimation=round(Tb / DT), threads=1)
    cbn = SimConfig(integrator="euler", record=["plant.delta"], decimation=round(Tb / DT))
    simulate(loop, {k: v[:2] for k, v in xb.items()}, grid=Grid(dt=DT, T=1e-3), config=cbn)  # compile the parallel loop
    t_b1 = best_of(lambda: simulate(loop, xb, grid=gb, config=cb1), 2)
    t_bn = best_of(lambda: simulate(loop, xb, grid=gb, config=cbn), 2)
    nb = B * round(Tb / DT)

    eng = res["engine"] / n * 1e9
    print(f"SMIB3 + Levant(n=2) + QC(r=3), explicit Euler, dt = {DT:g} s, T = {T:g} s ({n:,} steps)")
    print(f"{'case':34s} {'ns/step':>10s} {'ratio to hand-fused':>20s}")
    hf = res["hand-fused numba"] / n * 1e9
    rows = [("(a) engine (fused loop)", eng), ("(b) hand-fused numba", hf),
            ("(b') hand-fused, no plant outputs", res["hand-fused minimal"] / n * 1e9),
            (f"(c) plain python ({n_py:,} steps)", t_py / n_py * 1e9),
            (f"(d) solve_ivp RK45 max_step=dt ({sol.t.size:,} pts)", t_ivp / (n_ivp_T / DT) * 1e9),
            (f"(e) batch {B} x {round(Tb / DT):,} steps, 1 thread", t_b1 / nb * 1e9),
            (f"(e) batch, {numba.config.NUMBA_NUM_THREADS} threads", t_bn / nb * 1e9)]
    for name, v in rows:
        print(f"{name:34s} {v:10.1f} {v / hf:20.2f}")
    print(f"engine / hand-fused          = {eng / hf:.2f}   (target <= 1.5)")
    nt = numba.config.NUMBA_NUM_THREADS
    print(f"batch speed-up ({nt} threads)   = {t_b1 / t_bn:.2f}   (target >= 1.7 on 2 cores)")
    print(f"cold compile (fresh process) = {t_cold:.2f} s (import {t_import:.2f} s)   (target <= 5 s)")
    print(f"first call in this process   = {t_first:.2f} s")
    print(f"warm start (same structure)  = {t_warm * 1e3:.1f} ms   (target <= 0.5 s)")
    print(f"|delta_engine - delta_hand| at T = {agree:.2e} rad (same arithmetic)")


if __name__ == "__main__":
    main()
