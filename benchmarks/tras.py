"""Twin-rotor benchmark (not a test, issue 9): the 140 s ``tras-inteco-r3`` run, engine against a hand-fused loop.

The run: ``tras-inteco-r3``'s ``hosm`` case (MODELS.md §3.6, §4): the Inteco TRAS (``plants/_tras.py``, the
``inteco`` set) integrated by classical RK4 at dt = 1e-4 s, two channels (pitch, azimuth), each a reference
source, σ = angle − reference, Levant's RED n = 2 (recursive, ``euler``, L = 20, lam = (3, 1.5, 1.1)) and the
quasi-continuous r = 3 law (α = 1, β = (1, 2)) sampled at Ts = 1 ms, a PWM saturation |u| <= 1, physical
pairing; 140 s = 1.4·10^6 plant steps, 1.4·10^5 controller samples per channel.

The hand loop is the true floor of the same arithmetic: scalar locals (no arrays inside a step; the curve
coefficients as scalars, Horner's rule unrolled), the parameters read once from the diagram's blocks, the
kernels' operations in their order (``_tras_terms``/``tras_deriv``; ``_explicit_step`` recursive Euler with
``sqrt`` for the exponent 1/2 and ``sgn(0) = 0``; ``_psi`` of r = 3; ``sine_output``, ``square_output``,
``sum_output``, ``saturation_output``), the engine's RK4 operation order (stage states ``x + dt (a k)``,
update ``x + dt (b0 k0 + b1 k1 + b2 k2 + b3 k3)``), the sampling counter, ``t = k dt`` and its compiler
settings (``njit(error_model="numpy")``, no fastmath). Before timing, θ, ψ, u_v and u_h recorded every 1 ms
over the whole horizon must be bit-identical to the engine's (else it stops and names the first differing
sample).

Timing: ``time.thread_time`` (CPU time of this thread; the machine may be shared), engine and hand loop
alternated, medians of 5 (3 with ``--quick``, which also shortens the horizon to 20 s). The engine is timed
on its compiled call inside ``simulate`` (``LoopClock``: the loop's call wrapped) and on the whole ``simulate``
call; a third row runs the scenario's own recording (every signal and state every 1 ms).

Target (issue 9): engine <= 1.5x the hand loop.

Run: python benchmarks/tras.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np
from engine import LoopClock  # benchmarks/engine.py: times the compiled call inside simulate
from numba import njit

from slidingmode import Grid, SimConfig, simulate
from slidingmode.algorithms import recursive_coefficients
from slidingmode.plants._tras import RPM_TO_RAD_S
from slidingmode.scenarios import build_tras_inteco_r3, get_scenario

clock = time.thread_time
SPEC = get_scenario("tras-inteco-r3")
COLS = ("plant.theta", "plant.psi", "pitch.sat.y", "azimuth.sat.y")
DEC = 10


# ------------------------------------------------------------------ the hand-fused loop
@njit(error_model="numpy", inline="always")
def _sgn(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit(error_model="numpy", inline="always")
def _poly(c, x):
    """Horner's rule on the 6 coefficients (``_poly``'s loop unrolled; the same operations)."""
    c0, c1, c2, c3, c4, c5 = c
    acc = 0.0 * x
    acc = acc * x + c0
    acc = acc * x + c1
    acc = acc * x + c2
    acc = acc * x + c3
    acc = acc * x + c4
    return acc * x + c5


@njit(error_model="numpy", inline="always")
def _dpoly(c, x):
    """The derivative's Horner rule (``_dpoly``: (n − i) c_i with n = 5, unrolled)."""
    c0, c1, c2, c3, c4, _ = c
    acc = 0.0 * x
    acc = acc * x + 5 * c0
    acc = acc * x + 4 * c1
    acc = acc * x + 3 * c2
    acc = acc * x + 2 * c3
    return acc * x + 1 * c4


@njit(error_model="numpy", inline="always")
def _f(th, wv, wh, ubv, ubh, uv, uh, P, HV, HH, FV, FH):
    """dΩ_v/dt, dΩ_h/dt, dū_v/dt, dū_h/dt of eq. (18.22) (``_tras_terms`` + ``tras_deriv``, same operations)."""
    J_v, l_m, l_t, gAB, gC, H_c, D, E, F, f_v, f_h, a1, a2, k_hv, k_vh, K_v, K_h, c_th, m_J = P
    s = math.sin(th)
    c = math.cos(th)
    omv = _poly(HV, ubv)
    omh = _poly(HH, ubh)
    tv = (l_m * _poly(FV, omv) + gAB * c - gC * s - H_c * wh * wh * s * c + k_hv * uh)
    bv = f_v + a1 * abs(omv) * RPM_TO_RAD_S
    J_h = D * s * s + E * c * c + F
    tq = (l_t * _poly(FH, omh) * c + k_vh * uv * (1.0 - c_th + c_th * c) - m_J * 2.0 * (D - E) * s * c * wv * wh)
    bh = f_h + a2 * abs(omh) * RPM_TO_RAD_S
    duv = K_v * (uv - ubv) / _dpoly(HV, ubv)
    duh = K_h * (uh - ubh) / _dpoly(HH, ubh)
    return (tv - bv * wv) / J_v, (tq - bh * wh) / J_h, duv, duh


@njit(error_model="numpy", inline="always")
def _red2(z0, z1, z2, f, k0, k1, k2, tau):
    """Levant n = 2, recursive, explicit Euler (``_explicit_step``): exponents 2/3 and 1/2."""
    e = z0 - f
    sp = math.pow(e, 2.0 / 3.0) if e > 0.0 else (-math.pow(-e, 2.0 / 3.0) if e < 0.0 else 0.0)
    v0 = -k0 * sp + z1
    e = z1 - v0
    sp = math.sqrt(e) if e > 0.0 else (-math.sqrt(-e) if e < 0.0 else 0.0)
    v1 = -k1 * sp + z2
    v2 = -k2 * _sgn(z2 - v1)
    return z0 + tau * v0, z1 + tau * v1, z2 + tau * v2


@njit(error_model="numpy", inline="always")
def _qc3(s0, s1, s2, alpha, direction, uff, b1, b2):
    """Quasi-continuous r = 3 (``_psi``), then the PWM saturation."""
    n_prev = abs(s0)
    psi = _sgn(s0)
    t = b1 * math.pow(n_prev, 2.0 / 3.0)
    phi = s1 + t * psi
    n_prev = abs(s1) + t
    psi = phi / n_prev if n_prev > 0.0 else 0.0
    t = b2 * math.sqrt(n_prev)
    phi = s2 + t * psi
    n_prev = abs(s2) + t
    psi = phi / n_prev if n_prev > 0.0 else 0.0
    u = uff - direction * alpha * psi
    return min(1.0, max(-1.0, u))


@njit(error_model="numpy")
def hand_loop(x0, zp, za, n, m, dec, dt, tau, P, HV, HH, FV, FH, REF, KP, KA, QP, QA, REC):
    th, wv, ps, wh, ubv, ubh = x0[0], x0[1], x0[2], x0[3], x0[4], x0[5]
    p0, p1, p2 = zp[0], zp[1], zp[2]
    a0, a1, a2 = za[0], za[1], za[2]
    amp_p, f_p, ph_p, off_p, amp_a, f_a, ph_a, off_a = REF
    uv = 0.0
    uh = 0.0
    cnt = 0
    rc = 0
    row = 0
    h2 = 0.5
    b0, b1 = 0.16666666666666666, 0.3333333333333333
    for k in range(n + 1):
        t = k * dt
        if cnt == 0:
            # references, errors (Sum "+-": 0 + 1 angle + (−1) reference), the two differentiators and laws
            r_p = off_p + amp_p * math.sin(2.0 * math.pi * f_p * t + ph_p)
            sq = math.sin(2.0 * math.pi * f_a * t + ph_a)
            r_a = off_a + (amp_a if sq >= 0.0 else -amp_a)
            acc = 0.0
            acc += 1.0 * th
            acc += -1.0 * r_p
            p0, p1, p2 = _red2(p0, p1, p2, acc, KP[0], KP[1], KP[2], tau)
            acc = 0.0
            acc += 1.0 * ps
            acc += -1.0 * r_a
            a0, a1, a2 = _red2(a0, a1, a2, acc, KA[0], KA[1], KA[2], tau)
            uv = _qc3(p0, p1, p2, QP[0], QP[1], QP[2], QP[3], QP[4])
            uh = _qc3(a0, a1, a2, QA[0], QA[1], QA[2], QA[3], QA[4])
        cnt += 1
        if cnt == m:
            cnt = 0
        if rc == 0:
            REC[row, 0] = th
            REC[row, 1] = ps
            REC[row, 2] = uv
            REC[row, 3] = uh
            row += 1
        rc += 1
        if rc == dec:
            rc = 0
        if k == n:
            break
        # RK4 with the inputs held, the engine's operation order (ψ enters no derivative: its stages are not needed)
        d1, d3, d4, d5 = _f(th, wv, wh, ubv, ubh, uv, uh, P, HV, HH, FV, FH)
        k0 = (wv, d1, wh, d3, d4, d5)
        s0, s1, s3 = th + dt * (h2 * k0[0]), wv + dt * (h2 * k0[1]), wh + dt * (h2 * k0[3])
        s4, s5 = ubv + dt * (h2 * k0[4]), ubh + dt * (h2 * k0[5])
        d1, d3, d4, d5 = _f(s0, s1, s3, s4, s5, uv, uh, P, HV, HH, FV, FH)
        k1 = (s1, d1, s3, d3, d4, d5)
        s0, s1, s3 = th + dt * (h2 * k1[0]), wv + dt * (h2 * k1[1]), wh + dt * (h2 * k1[3])
        s4, s5 = ubv + dt * (h2 * k1[4]), ubh + dt * (h2 * k1[5])
        d1, d3, d4, d5 = _f(s0, s1, s3, s4, s5, uv, uh, P, HV, HH, FV, FH)
        k2 = (s1, d1, s3, d3, d4, d5)
        s0, s1, s3 = th + dt * (1.0 * k2[0]), wv + dt * (1.0 * k2[1]), wh + dt * (1.0 * k2[3])
        s4, s5 = ubv + dt * (1.0 * k2[4]), ubh + dt * (1.0 * k2[5])
        d1, d3, d4, d5 = _f(s0, s1, s3, s4, s5, uv, uh, P, HV, HH, FV, FH)
        k3 = (s1, d1, s3, d3, d4, d5)
        th = th + dt * (b0 * k0[0] + b1 * k1[0] + b1 * k2[0] + b0 * k3[0])
        wv = wv + dt * (b0 * k0[1] + b1 * k1[1] + b1 * k2[1] + b0 * k3[1])
        ps = ps + dt * (b0 * k0[2] + b1 * k1[2] + b1 * k2[2] + b0 * k3[2])
        wh = wh + dt * (b0 * k0[3] + b1 * k1[3] + b1 * k2[3] + b0 * k3[3])
        ubv = ubv + dt * (b0 * k0[4] + b1 * k1[4] + b1 * k2[4] + b0 * k3[4])
        ubh = ubh + dt * (b0 * k0[5] + b1 * k1[5] + b1 * k2[5] + b0 * k3[5])
    return row


def hand_args(diagram):
    """The hand loop's parameters, read from the diagram's blocks (the values the engine packs)."""
    b = diagram.blocks
    pp = b["plant"].params
    P = tuple(float(getattr(pp, f)) for f in ("J_v", "l_m", "l_t", "gAB", "gC", "H_c", "D", "E", "F", "f_v", "f_h",
                                              "a1", "a2", "k_hv", "k_vh", "K_v", "K_h", "c_theta", "m_J"))
    curves = tuple(tuple(float(v) for v in getattr(pp, c)) for c in ("H_v", "H_h", "F_v", "F_h"))
    assert all(len(c) == 6 for c in curves)
    ref = []
    for ch in ("pitch", "azimuth"):
        rp = b[f"{ch}.ref"].params
        ref += [rp.amplitude, rp.frequency, rp.phase, rp.offset]
    ks = []
    for ch in ("pitch", "azimuth"):
        dp = b[f"{ch}.diff"].params
        ks.append(tuple(float(c) for c in recursive_coefficients(np.asarray(dp.lam), dp.L)))
    qs = []
    for ch in ("pitch", "azimuth"):
        cp = b[f"{ch}.ctrl"].params
        qs.append((float(cp.alpha), float(cp.direction), float(cp.u_ff), float(cp.beta[0]), float(cp.beta[1])))
        assert b[f"{ch}.sat"].params.limit == 1.0
    assert diagram.connections[("plant", "uv")].block == "pitch.sat"  # physical pairing
    return P, curves, tuple(float(v) for v in ref), ks[0], ks[1], qs[0], qs[1], b["pitch.diff"].sample_period


# ------------------------------------------------------------------ measurement helpers
def engine_call(diagram, x0, grid, cfg):
    """One ``simulate`` call: (result, whole call [s], compiled call [s])."""
    with LoopClock() as lc:
        t0 = clock()
        res = simulate(diagram, x0, grid=grid, config=cfg)
        t1 = clock()
    (a, b), = lc.calls
    return res, t1 - t0, b - a


def timed(fn, *args) -> float:
    t0 = clock()
    fn(*args)
    return clock() - t0


def alternate(fns: dict, repeats: int) -> dict[str, float]:
    """Run each timing function in turn (A B A B ...), ``repeats`` rounds; median seconds per name."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            times[k].append(fn())
    return {k: statistics.median(v) for k, v in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20 s horizon and 3 repeats")
    args = ap.parse_args()
    reps = 3 if args.quick else 5
    T = 20.0 if args.quick else SPEC.grid.T
    dt = SPEC.grid.dt
    grid = Grid(dt=dt, T=T)
    n = grid.n
    diagram, x0 = build_tras_inteco_r3()
    P, (HV, HH, FV, FH), REF, KP, KA, QP, QA, tau = hand_args(diagram)
    m = int(round(tau / dt))
    xp = np.asarray(x0["plant"], float)
    zp, za = np.asarray(x0["pitch.diff"], float), np.asarray(x0["azimuth.diff"], float)
    cfg = SimConfig(integrator="rk4", record=list(COLS), decimation=DEC)
    rec = np.zeros((n // DEC + 1, len(COLS)))

    def hand():
        return timed(hand_loop, xp, zp, za, n, m, DEC, dt, tau, P, HV, HH, FV, FH, REF, KP, KA, QP, QA, rec)

    # ---- bit-identity over the whole horizon (also compiles both)
    res = simulate(diagram, x0, grid=grid, config=cfg)
    hand()
    for j, name in enumerate(COLS):
        a, b = np.asarray(res[name]), rec[:, j]
        if not np.array_equal(a, b):
            k = int(np.flatnonzero(a != b)[0])
            raise AssertionError(f"{name} differs first at sample {k} (t = {k * DEC * dt:g} s): engine {a[k]!r}, "
                                 f"hand {b[k]!r}; the floor no longer matches the kernels")
    simulate(diagram, x0, grid=grid, config=SPEC.config)  # compile the scenario-recording loop too

    # ---- engine / hand, alternated, thread time
    t = alternate({
        "engine": lambda: engine_call(diagram, x0, grid, cfg)[2],
        "simulate": lambda: engine_call(diagram, x0, grid, cfg)[1],
        "hand": hand,
        "scenario": lambda: engine_call(diagram, x0, grid, SPEC.config)[2],
    }, reps)
    ns = {k: v / n * 1e9 for k, v in t.items()}
    print(f"tras-inteco-r3 hosm, {T:g} s at dt = {dt:g} s ({n} RK4 steps, Ts = {tau * 1e3:g} ms); "
          f"bit-identical {', '.join(COLS)} every {DEC * dt * 1e3:g} ms over the horizon")
    print(f"{'':38s} {'s':>9s} {'ns/step':>9s} {'/ hand':>7s}")
    rows = [("hand-fused loop (floor)", "hand"), ("engine, compiled call", "engine"),
            ("engine, whole simulate()", "simulate"), ("engine, scenario recording (all, 1 ms)", "scenario")]
    for label, key in rows:
        print(f"{label:38s} {t[key]:9.3f} {ns[key]:9.1f} {t[key] / t['hand']:7.2f}")
    ratio = t["engine"] / t["hand"]
    print(f"target engine <= 1.5x hand: {'met' if ratio <= 1.5 else 'NOT met'} ({ratio:.2f}x)")


if __name__ == "__main__":
    main()
