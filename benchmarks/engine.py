"""Engine benchmark (not a test): the fused loop against true hand-written floors, and the engine's overheads.

Two closed loops, each run (A) by slidingmode's fused engine loop (``simulate``) and (B) by a
hand-fused Numba loop written here, the *true floor* of the same arithmetic.

Loop 1, the ``smib3-cl`` arithmetic (MODELS.md §3.2): SMIB3 plant (one-axis SMIB,
``plants/_smib3.py``), sigma = delta - delta* (Constant + Sum), order-2 Levant differentiator
(recursive, ``euler``, L = 200, lam = (2, 1.5, 1.1)) and the quasi-continuous r = 3 controller
(alpha = 20, direction = -1, u_ff = E_fd*, beta = (1, 2)), both sampled every step; explicit Euler,
dt = Ts = 1e-5 s, T = 10 s (10^6 steps). Start: the equilibrium with delta + 0.2 rad, z = (0.2, 0, 0).

Loop 2, a double integrator x'' = u (``IntegratorChain`` r = 2) with a super-twisting controller
(``euler``, standard gains for C = 100: k1 = 15, k2 = 110) on sigma = e' + 10 e, e = x - x_ref,
x_ref = 1 (library blocks: Constant, Sum "+-", Gain 10, Sum "++"); the controller is sampled at
EVERY step (Ts = dt); classical RK4, dt = 1e-4 s, T = 100 s (10^6 steps). Start: x = x' = v = 0.

How the hand floors (B) are built:

- scalar locals only (no arrays inside a step); parameters read once into locals, from the blocks'
  own parameter objects (and ``recursive_coefficients`` for the differentiator: the numbers the
  engine packs); loop-invariant subexpressions of the kernels hoisted (network determinant
  ``r^2 + (X_q + X_th)(X'_d + X_th)``, ``omega_s / (2H)``, ``X_d - X'_d``, ``tau k2``, ...): each is
  the identical floating-point expression the kernel evaluates, so hoisting changes no bit;
- the library kernels' own arithmetic, operation by operation (``algorithms/_levant.py``
  ``_explicit_step``, ``_quasi_continuous.py`` ``_psi``, ``_super_twisting.py``,
  ``plants/_smib3.py``): ``sqrt`` for the exponent 1/2 (``upow``), ``pow`` for 2/3, ``sgn(0) = 0``,
  ``(-c) x`` for ``-c * x``, sums left to right, ``u_ff - (direction alpha) psi``;
- the engine's RK4 operation order (``engine/_codegen.py`` ``generate_source``,
  ``_integrators.py``): stage states ``x + dt * (a k)`` (``a = 0.5, 0.5, 1``), update
  ``x + dt * (b0 k0 + b1 k1 + b2 k2 + b3 k3)`` left to right with ``b = (1/6, 1/3, 1/3, 1/6)`` as
  doubles; the sample pass at step k before the step, the discrete outputs held over the stages;
- only what the engine must compute: the network trigonometry once per step (the derivative and
  T_e share it), no per-step finiteness check, recording every ``dec``-th step into an array
  (the same recorded samples). The engine evaluates the plant's declared outputs T_e and V_t at
  every step (the differentiator samples every step, so the plant output kernel runs every step):
  (B) omits V_t (nothing reads it), (B+V_t) computes it and accumulates it so that the compiler
  cannot drop it;
- the engine's compiler settings: ``njit(error_model="numpy")``, no ``fastmath`` (fastmath lets
  LLVM reassociate and contract into FMA; the trajectories would no longer be bit-identical).

Before any timing the benchmark asserts bit-identity: the trajectories recorded at every step
over the whole horizon (loop 1: delta, omega, E'_q, z0..z2, u, T_e, V_t; loop 2: x, x', v, u, sigma)
from the engine and from the hand loop must be ``np.array_equal``; otherwise it stops and names
the first differing sample.

Timing: ``time.thread_time`` (CPU time of this thread; the machine may be shared), engine and hand
loops alternated A B A B ..., medians of 5 repeats (3 with ``--quick``). The engine is timed on its
compiled call inside ``simulate`` (``CompiledLoop.__call__`` wrapped); its Python set-up is the
overhead section. Kept references (loop 1): (c) the hand loop run by the interpreter (its
``py_func``, 20,000 steps); (d) scipy ``solve_ivp`` RK45 (``max_step = dt``) on the continuous-time
loop (differentiator and controller evaluated continuously, 0.02 s); (e) a batch of 1,000 runs x
0.1 s on 1 thread vs all threads (wall clock, median of 3).

Overheads: (i) a batch of 10^4 runs of loop 1 on a 10-step grid (``ctrl.alpha`` and the initial
states batched), ``threads = 1``: Python time per run = (whole ``simulate`` call - compiled call) / B,
printed beside the compiled call per run; (ii) a repeated ``simulate()`` of the same diagram
(single run, 10 steps): Python time before the compiled call starts and after it returns,
median of 200 calls (the compiled call includes Numba's dispatch of its 18 arguments);
(iii) a fresh process from empty Numba and slidingmode cache directories (the cold compile),
then a second fresh process with the same directories (the on-disk caches), both import excluded,
and the first / warm call in this process. ``benchmarks/cache.py`` breaks the warm start down.

Run: python benchmarks/engine.py [--quick] [--backend auto|numba]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numba
import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

from slidingmode import Diagram, Grid, SimConfig
from slidingmode import simulate as _simulate
from slidingmode.algorithms import recursive_coefficients
from slidingmode.algorithms._util import sgn, spow
from slidingmode.blocks import (
    Constant,
    ConstantParams,
    Gain,
    GainParams,
    Levant,
    LevantParams,
    QuasiContinuous,
    Sum,
    SuperTwistingController,
    SuperTwistingControllerParams,
)
from slidingmode.blocks import QuasiContinuousParams as QCP
from slidingmode.engine import _cloop, _codegen
from slidingmode.plants import SMIB3, IntegratorChain, smib3_equilibrium

clock = time.thread_time
BACKEND = "auto"  # simulate's backend for every engine run here (--backend)


def simulate(*args, **kw):
    """:func:`slidingmode.simulate` on :data:`BACKEND`."""
    return _simulate(*args, backend=BACKEND, **kw)

# ------------------------------------------------------------------ loop 1: smib3-cl arithmetic
DT = 1e-5
DELTA_STAR = 0.744
L, LAM, ALPHA, BETA = 200.0, (2.0, 1.5, 1.1), 20.0, (1.0, 2.0)
SMIB_COLS = ("plant.x.delta", "plant.x.omega", "plant.x.Eq", "diff.x.z0", "diff.x.z1", "diff.x.z2", "ctrl.u",
             "plant.Te", "plant.Vt")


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
    x, _ = smib3_equilibrium(SMIB3("p").params, delta=DELTA_STAR)
    x[0] += 0.2
    return {"plant": x, "diff": [0.2, 0.0, 0.0]}


def smib_args(loop):
    """The hand loop's parameters, read from the diagram's blocks (the values the engine packs)."""
    b = loop.blocks
    pp, dp, cp = b["plant"].params, b["diff"].params, b["ctrl"].params
    xq = pp.X_q if b["plant"].saliency else pp.X_dp
    P = (pp.omega_s, pp.H, pp.D, pp.T_M, pp.T_do, pp.X_d, xq, pp.X_dp, pp.R_s, pp.V_th, pp.theta_th, pp.R_th,
         pp.X_th)
    C = tuple(float(c) for c in recursive_coefficients(np.asarray(dp.lam), dp.L))
    Q = (float(cp.alpha), float(cp.direction), float(cp.u_ff), float(cp.beta[0]), float(cp.beta[1]))
    dstar = float(b["ref"].params.value[0])
    return P, C, Q, dstar, b["diff"].sample_period


def _make_smib_hand(with_vt: bool):
    """The true floor of loop 1; ``with_vt`` (a compile-time constant) also evaluates V_t every step."""

    def smib_hand(x0, zinit, n, dec, dt, tau, dstar, P, C, Q, REC):
        ws, H, D, TM, Tdo, Xd, Xq, Xdp, Rs, V, th, Rth, Xth = P
        c0, c1, c2 = C
        alpha, direction, uff, b1, b2 = Q
        # loop invariants: the same expressions _currents / smib3_deriv / qc evaluate on every call
        r = Rs + Rth
        xqx = Xq + Xth
        xdx = Xdp + Xth
        det = r * r + xqx * xdx
        nr = -r
        kq = Xq - Xdp
        kd = Xd - Xdp
        wh = ws / (2.0 * H)
        nc0, nc1, nc2 = -c0, -c1, -c2
        da = direction * alpha
        delta, omega, eq = x0[0], x0[1], x0[2]
        z0, z1, z2 = zinit[0], zinit[1], zinit[2]
        chk = 0.0
        rc = 0
        row = 0
        for k in range(n + 1):
            # plant: network currents (eq. 18.5), shared by T_e and the derivative
            s = V * math.sin(delta - th)
            c = V * math.cos(delta - th)
            bq = eq - c
            i_d = (nr * s + xqx * bq) / det
            i_q = (r * bq + xdx * s) / det
            te = eq * i_q + kq * i_d * i_q
            vt = 0.0
            if with_vt:
                vd = s + Rth * i_d - Xth * i_q
                vq = c + Rth * i_q + Xth * i_d
                vt = math.sqrt(vd * vd + vq * vq)
                chk += vt
            # sigma = delta - delta* (Sum "+-": 0 + 1 delta + (-1) delta*, exactly delta - delta*)
            f = delta - dstar
            # Levant order 2, recursive, explicit Euler (_explicit_step, n = 2)
            e = z0 - f
            sp = math.pow(e, 2.0 / 3.0) if e > 0.0 else (-math.pow(-e, 2.0 / 3.0) if e < 0.0 else 0.0)
            v0 = nc0 * sp + z1
            e = z1 - v0
            sp = math.sqrt(e) if e > 0.0 else (-math.sqrt(-e) if e < 0.0 else 0.0)
            v1 = nc1 * sp + z2
            e = z2 - v1
            v2 = nc2 * (1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0))
            z0 = z0 + tau * v0
            z1 = z1 + tau * v1
            z2 = z2 + tau * v2
            # quasi-continuous r = 3 (_psi recursion, exponents 2/3 and 1/2)
            nprev = abs(z0)
            psi = 1.0 if z0 > 0.0 else (-1.0 if z0 < 0.0 else 0.0)
            t = b1 * math.pow(nprev, 2.0 / 3.0)
            phi = z1 + t * psi
            nprev = abs(z1) + t
            psi = phi / nprev if nprev > 0.0 else 0.0
            t = b2 * math.sqrt(nprev)
            phi = z2 + t * psi
            nprev = abs(z2) + t
            psi = phi / nprev if nprev > 0.0 else 0.0
            u = uff - da * psi
            if rc == 0:
                REC[row, 0] = delta
                REC[row, 1] = omega
                REC[row, 2] = eq
                REC[row, 3] = z0
                REC[row, 4] = z1
                REC[row, 5] = z2
                REC[row, 6] = u
                REC[row, 7] = te
                REC[row, 8] = vt
                row += 1
            rc += 1
            if rc == dec:
                rc = 0
            if k == n:
                break
            # explicit Euler (1.0 * k0 is exact)
            d0 = omega - ws
            d1 = wh * (TM - D * (omega - ws) - te)
            d2 = (u - eq - kd * i_d) / Tdo
            delta = delta + dt * d0
            omega = omega + dt * d1
            eq = eq + dt * d2
        return chk

    return njit(error_model="numpy")(smib_hand)


smib_hand = _make_smib_hand(False)
smib_hand_vt = _make_smib_hand(True)


def closed_loop_ode(t, s, P, C, Q, dstar):
    """Loop 1 in continuous time (differentiator and control evaluated continuously), for solve_ivp."""
    ws, H, D, TM, Tdo, Xd, Xq, Xdp, Rs, V, th, Rth, Xth = P
    delta, omega, eq, z0, z1, z2 = s
    alpha, direction, uff, b1, b2 = Q
    r = Rs + Rth
    sn, cs = V * math.sin(delta - th), V * math.cos(delta - th)
    det = r * r + (Xq + Xth) * (Xdp + Xth)
    i_d = (-r * sn + (Xq + Xth) * (eq - cs)) / det
    i_q = (r * (eq - cs) + (Xdp + Xth) * sn) / det
    te = eq * i_q + (Xq - Xdp) * i_d * i_q
    f = delta - dstar
    v0 = -C[0] * spow.py_func(z0 - f, 2.0 / 3.0) + z1
    v1 = -C[1] * spow.py_func(z1 - v0, 0.5) + z2
    v2 = -C[2] * sgn.py_func(z2 - v1)
    t1 = b1 * abs(z0) ** (2.0 / 3.0)
    n1 = abs(z1) + t1
    psi1 = (z1 + t1 * sgn.py_func(z0)) / n1 if n1 > 0 else 0.0
    t2 = b2 * math.sqrt(n1)
    n2 = abs(z2) + t2
    psi2 = (z2 + t2 * psi1) / n2 if n2 > 0 else 0.0
    u = uff - direction * alpha * psi2
    return [omega - ws, ws / (2.0 * H) * (TM - D * (omega - ws) - te), (u - eq - (Xd - Xdp) * i_d) / Tdo,
            v0, v1, v2]


# ------------------------------------------------------------------ loop 2: double integrator + STA
DT2 = 1e-4
X_REF, C_SIGMA, C_STA = 1.0, 10.0, 100.0
DI_COLS = ("plant.x.s0", "plant.x.s1", "ctrl.x.v", "ctrl.u", "sigma.y")
B0, B1 = 1.0 / 6.0, 1.0 / 3.0  # the RK4 weights as the engine's tableau holds them


def build_di():
    blocks = [IntegratorChain("plant", 2), Constant("ref", ConstantParams(value=[X_REF])), Sum("err", signs="+-"),
              Gain("c", GainParams(k=C_SIGMA)), Sum("sigma", signs="++"),
              SuperTwistingController("ctrl", SuperTwistingControllerParams.standard(C_STA), sample_period=DT2,
                                      discretization="euler")]
    connect = {"err.u0": "plant.y[0]", "err.u1": "ref.y", "c.u": "err.y", "sigma.u0": "plant.y[1]",
               "sigma.u1": "c.y", "ctrl.sigma": "sigma.y", "plant.u": "ctrl.u"}
    return Diagram(blocks, connect=connect)


def di_x0():
    return {"plant": [0.0, 0.0], "ctrl": [0.0]}


def di_args(loop):
    b = loop.blocks
    cp = b["ctrl"].params
    S = (float(cp.k1), float(cp.k2), float(cp.direction), float(cp.u_ff))
    return S, float(b["ref"].params.value[0]), float(b["c"].params.k), b["ctrl"].sample_period


@njit(error_model="numpy")
def di_hand(x0, w0, n, dec, dt, tau, xref, csig, S, REC):
    """The true floor of loop 2 (RK4 in the engine's operation order, controller every step)."""
    k1, k2, direction, uff = S
    nk1 = -k1
    tk2 = tau * k2
    x, xd = x0[0], x0[1]
    w = w0
    rc = 0
    row = 0
    for k in range(n + 1):
        # sigma = x' + c (x - x_ref): Sum "+-", Gain, Sum "++" (0 + 1 a + 1 b, exactly a + b)
        sig = xd + csig * (x - xref)
        # super-twisting, explicit (sta_update_euler): u from the old v, then v advances
        sq = math.sqrt(sig) if sig > 0.0 else (-math.sqrt(-sig) if sig < 0.0 else 0.0)
        u = uff + direction * (nk1 * sq + w)
        w = w - tk2 * (1.0 if sig > 0.0 else (-1.0 if sig < 0.0 else 0.0))
        if rc == 0:
            REC[row, 0] = x
            REC[row, 1] = xd
            REC[row, 2] = w
            REC[row, 3] = u
            REC[row, 4] = sig
            row += 1
        rc += 1
        if rc == dec:
            rc = 0
        if k == n:
            break
        # RK4 on (x, x')' = (x', u), u held: k_i = (x' at stage i, u)
        a0 = xd
        a1 = xd + dt * (0.5 * u)
        a2 = xd + dt * (0.5 * u)
        a3 = xd + dt * u
        x = x + dt * (B0 * a0 + B1 * a1 + B1 * a2 + B0 * a3)
        xd = xd + dt * (B0 * u + B1 * u + B1 * u + B0 * u)
    return 0.0


# ------------------------------------------------------------------ measurement helpers
class LoopClock:
    """Times the engine's compiled call inside ``simulate`` by wrapping ``CompiledLoop.__call__``.

    ``clock_fn`` defaults to the thread's CPU time; the other benchmarks import this class.
    """

    def __init__(self, clock_fn=None) -> None:
        self.clock = clock_fn or clock
        self.calls: list[tuple[float, float]] = []

    def __enter__(self) -> LoopClock:
        classes = [getattr(_codegen, "CompiledLoop", None), getattr(_cloop, "CLoop", None)]  # Numba's, C's
        if None in classes:
            raise RuntimeError("benchmarks/engine.py: the engine's loop classes (_codegen.CompiledLoop, "
                               "_cloop.CLoop) are gone; point LoopClock at the engine's compiled call")
        self._saved = [(cls, cls.__call__) for cls in classes]
        calls, c = self.calls, self.clock

        def wrap(orig):
            def timed(obj, *args, **kw):
                t0 = c()
                out = orig(obj, *args, **kw)
                calls.append((t0, c()))
                return out
            return timed

        for cls, orig in self._saved:
            cls.__call__ = wrap(orig)
        return self

    def __exit__(self, *exc) -> None:
        for cls, orig in self._saved:
            cls.__call__ = orig

    def last(self) -> float:
        t0, t1 = self.calls[-1]
        return t1 - t0

    @property
    def total(self) -> float:
        """Time in every compiled call so far."""
        return sum(t1 - t0 for t0, t1 in self.calls)


def engine_call(loop, x0, grid, cfg, params=None):
    """One ``simulate`` call: (result, whole call [s], compiled call [s], before-loop [s], after-loop [s])."""
    with LoopClock() as lc:
        t0 = clock()
        res = simulate(loop, x0, grid=grid, config=cfg, params=params)
        t1 = clock()
    (a, b), = lc.calls
    return res, t1 - t0, b - a, a - t0, t1 - b


def alternate(fns: dict, repeats: int) -> dict[str, float]:
    """Run each timing function in turn (A B A B ...), ``repeats`` rounds; median seconds per name."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            times[k].append(fn())
    return {k: statistics.median(v) for k, v in times.items()}


def timed(fn, *args) -> float:
    t0 = clock()
    fn(*args)
    return clock() - t0


def check_identical(what: str, res, cols: tuple[str, ...], rec: np.ndarray, upto: int | None = None) -> None:
    """Raise unless every recorded column of the engine equals the hand loop's, bit for bit."""
    for j, name in enumerate(cols[:upto]):
        a, b = np.asarray(res[name]), rec[:, j]
        if a.shape != b.shape:
            raise AssertionError(f"{what}: {name}: engine recorded {a.shape}, hand loop {b.shape}")
        if not np.array_equal(a, b):
            k = int(np.flatnonzero(a != b)[0])
            raise AssertionError(f"{what}: {name} differs first at sample {k}: engine {a[k]!r}, hand {b[k]!r} "
                                 f"(|diff| = {abs(a[k] - b[k]):.3e}); the floor no longer matches the kernels")


COLD = """
import sys, time; t0 = time.perf_counter()
sys.path.insert(0, {here!r})
from engine import build_loop, initial_state
from slidingmode import Grid, SimConfig, simulate
t1 = time.perf_counter()
loop, _ = build_loop()
simulate(loop, initial_state(), grid=Grid(dt=1e-5, T=1e-3), config=SimConfig(integrator='euler'),
         backend={backend!r})
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def cold_start(root: str) -> tuple[float, float]:
    """(import, first simulate) [s, wall] of a fresh process whose Numba and slidingmode caches live in ``root``."""
    src = COLD.format(here=os.path.dirname(os.path.abspath(__file__)), backend=BACKEND)
    env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(root, "numba"),
               SLIDINGMODE_CACHE_DIR=os.path.join(root, "slidingmode"))
    env.pop("SLIDINGMODE_NO_CACHE", None)
    out = subprocess.run([sys.executable, "-c", src], env=env, capture_output=True, text=True, check=True)
    t = out.stdout.split()
    return float(t[-2]), float(t[-1])


# ------------------------------------------------------------------ main
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 s / 10 s horizons, fewer repeats and batch runs")
    ap.add_argument("--backend", default="auto", help="simulate's backend: auto (the C loop, default) or numba")
    args = ap.parse_args()
    global BACKEND
    BACKEND = args.backend
    quick = args.quick
    reps = 3 if quick else 5
    T1, T2 = (1.0, 10.0) if quick else (10.0, 100.0)
    n1, n2 = round(T1 / DT), round(T2 / DT2)
    DEC = 1000
    out: list[tuple[str, float | None, str]] = []  # (name, ns/step, note)

    # ---- cold start first (fresh processes, before this one loads anything heavy)
    with tempfile.TemporaryDirectory(prefix="sm-bench-") as root:
        cold = [cold_start(root) for _ in range(2)]  # empty caches, then the same cache directories again

    loop, _ = build_loop()
    x0 = initial_state()
    P, C, Q, dstar, tau = smib_args(loop)
    xp = np.asarray(x0["plant"], dtype=float)
    zi = np.asarray(x0["diff"], dtype=float)
    t0 = time.perf_counter()
    simulate(build_loop()[0], x0, grid=Grid(dt=DT, T=1e-3), config=SimConfig(integrator="euler"))
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulate(build_loop()[0], x0, grid=Grid(dt=DT, T=1e-3), config=SimConfig(integrator="euler"))
    t_warm = time.perf_counter() - t0

    # ---- 1. bit-identity, loop 1 (recorded at every step over the whole horizon)
    full = SimConfig(integrator="euler", record=list(SMIB_COLS), decimation=1)
    res = simulate(loop, x0, grid=Grid(dt=DT, T=T1), config=full)
    rec = np.zeros((n1 + 1, len(SMIB_COLS)))
    smib_hand_vt(xp, zi, n1, 1, DT, tau, dstar, P, C, Q, rec)
    check_identical("loop 1 (B+V_t)", res, SMIB_COLS, rec)
    rec[:] = 0.0
    smib_hand(xp, zi, n1, 1, DT, tau, dstar, P, C, Q, rec)
    check_identical("loop 1 (B)", res, SMIB_COLS, rec, upto=-1)
    ran = res.meta["backend"]
    del res, rec

    # ---- 1. bit-identity, loop 2
    di = build_di()
    S, xref, csig, tau2 = di_args(di)
    xd0 = di_x0()
    res = simulate(di, xd0, grid=Grid(dt=DT2, T=T2), config=SimConfig(integrator="rk4", record=list(DI_COLS)))
    rec = np.zeros((n2 + 1, len(DI_COLS)))
    di_hand(np.asarray(xd0["plant"], float), xd0["ctrl"][0], n2, 1, DT2, tau2, xref, csig, S, rec)
    check_identical("loop 2", res, DI_COLS, rec)
    sig_end = float(res["sigma.y"][-1])
    del res, rec

    # ---- 2. engine / hand, alternated, thread time
    g1, g2 = Grid(dt=DT, T=T1), Grid(dt=DT2, T=T2)
    c1 = SimConfig(integrator="euler", record=["plant.delta"], decimation=DEC)
    c2 = SimConfig(integrator="rk4", record=["plant.y"], decimation=DEC)
    r1 = np.zeros((n1 // DEC + 1, len(SMIB_COLS)))
    r2 = np.zeros((n2 // DEC + 1, len(DI_COLS)))
    x2, w2 = np.asarray(xd0["plant"], float), float(xd0["ctrl"][0])
    m = alternate({
        "eng1": lambda: engine_call(loop, x0, g1, c1)[2],
        "hand1": lambda: timed(smib_hand, xp, zi, n1, DEC, DT, tau, dstar, P, C, Q, r1),
        "hand1vt": lambda: timed(smib_hand_vt, xp, zi, n1, DEC, DT, tau, dstar, P, C, Q, r1),
        "eng2": lambda: engine_call(di, xd0, g2, c2)[2],
        "hand2": lambda: timed(di_hand, x2, w2, n2, DEC, DT2, tau2, xref, csig, S, r2),
    }, reps)
    ns1 = {k: m[k] / n1 * 1e9 for k in ("eng1", "hand1", "hand1vt")}
    ns2 = {k: m[k] / n2 * 1e9 for k in ("eng2", "hand2")}

    # ---- kept references (loop 1): plain Python, solve_ivp, batch threads
    n_py = 20_000
    rpy = np.zeros((n_py // DEC + 1, len(SMIB_COLS)))
    t_py = timed(smib_hand_vt.py_func, xp, zi, n_py, DEC, DT, tau, dstar, P, C, Q, rpy)
    T_ivp = 0.02
    t0 = clock()
    sol = solve_ivp(closed_loop_ode, (0.0, T_ivp), np.r_[xp, zi], method="RK45", max_step=DT,
                    args=(P, C, Q, dstar))
    t_ivp = clock() - t0

    B, Tb = (200, 0.05) if quick else (1000, 0.1)
    xb = np.tile(xp, (B, 1))
    xb[:, 0] = DELTA_STAR + np.linspace(-0.2, 0.2, B)
    xb = {"plant": xb, "diff": np.c_[xb[:, 0] - DELTA_STAR, np.zeros((B, 2))]}
    gb = Grid(dt=DT, T=Tb)
    cb1 = SimConfig(integrator="euler", record=["plant.delta"], decimation=round(Tb / DT), threads=1)
    cbn = SimConfig(integrator="euler", record=["plant.delta"], decimation=round(Tb / DT))
    simulate(loop, {k: v[:2] for k, v in xb.items()}, grid=Grid(dt=DT, T=1e-3), config=cbn)  # compile parallel

    def wall(cfg):
        t0 = time.perf_counter()
        simulate(loop, xb, grid=gb, config=cfg)
        return time.perf_counter() - t0

    mb = alternate({"b1": lambda: wall(cb1), "bn": lambda: wall(cbn)}, 3 if not quick else 2)
    nb = B * round(Tb / DT)

    # ---- 3. overheads
    Bo = 2000 if quick else 10_000
    go = Grid(dt=DT, T=10 * DT)
    co = SimConfig(integrator="euler", record=["plant.delta"], decimation=10, threads=1)
    xo = np.tile(xp, (Bo, 1))
    xo[:, 0] += np.linspace(-0.1, 0.1, Bo)
    xo = {"plant": xo, "diff": np.c_[xo[:, 0] - DELTA_STAR, np.zeros((Bo, 2))]}
    po = loop.params.with_values({"ctrl.alpha": np.linspace(15.0, 25.0, Bo)})
    engine_call(loop, {k: v[:2] for k, v in xo.items()}, go, co, loop.params.with_values(
        {"ctrl.alpha": [15.0, 25.0]}))
    batch = [engine_call(loop, xo, go, co, po)[1:3] for _ in range(3)]
    whole_b = statistics.median(b[0] for b in batch)
    loop_b = statistics.median(b[1] for b in batch)
    single = [engine_call(loop, x0, go, co)[1:] for _ in range(201)][1:]
    pre = statistics.median(s[2] for s in single)
    post = statistics.median(s[3] for s in single)
    whole_s = statistics.median(s[0] for s in single)
    loop_s = statistics.median(s[1] for s in single)

    # ---- table
    print(f"machine: {os.cpu_count()} CPUs seen, numba threads {numba.config.NUMBA_NUM_THREADS}; times are "
          "thread CPU time unless marked wall; medians, A B A B alternation")
    print(f"engine backend: {ran} (asked: {BACKEND})")
    print("bit-identity engine == hand (np.array_equal, every step, whole horizon): loop 1 OK, loop 2 OK")
    print()
    print(f"loop 1  SMIB3 + Levant(n=2, euler) + QC(r=3), explicit Euler, dt = Ts = {DT:g} s, T = {T1:g} s "
          f"({n1:,} steps), {reps} repeats")
    print(f"{'case':52s} {'ns/step':>9s} {'/ floor (B)':>12s}")
    h = ns1["hand1"]
    out = [("(A) engine fused loop (compiled call)", ns1["eng1"]),
           ("(B) hand floor, no V_t (true floor)", h),
           ("(B+V_t) hand floor + V_t every step (as the engine)", ns1["hand1vt"]),
           (f"(c) plain Python hand loop ({n_py:,} steps)", t_py / n_py * 1e9),
           (f"(d) solve_ivp RK45 max_step=dt ({sol.t.size:,} pts, {T_ivp:g} s)", t_ivp / (T_ivp / DT) * 1e9),
           (f"(e) batch {B} x {round(Tb / DT):,} steps, 1 thread (wall)", mb["b1"] / nb * 1e9),
           (f"(e) batch, {numba.config.NUMBA_NUM_THREADS} threads (wall)", mb["bn"] / nb * 1e9)]
    for name, v in out:
        print(f"{name:52s} {v:9.1f} {v / h:12.2f}")
    print(f"engine / true floor = {ns1['eng1'] / h:.2f}   engine / floor with V_t = {ns1['eng1'] / ns1['hand1vt']:.2f}"
          "   (target <= 1.3)")
    print(f"batch speed-up {numba.config.NUMBA_NUM_THREADS} threads vs 1 = {mb['b1'] / mb['bn']:.2f}"
          "   (target >= 1.7 on 2 cores)")
    print()
    print(f"loop 2  double integrator + super-twisting (every step) on sigma = e' + {C_SIGMA:g} e, RK4, "
          f"dt = {DT2:g} s, T = {T2:g} s ({n2:,} steps); sigma(T) = {sig_end:.2e}")
    h2 = ns2["hand2"]
    print(f"{'(A) engine fused loop (compiled call)':52s} {ns2['eng2']:9.1f} {ns2['eng2'] / h2:12.2f}")
    print(f"{'(B) hand floor (true floor)':52s} {h2:9.1f} {1.0:12.2f}")
    print(f"engine / true floor = {ns2['eng2'] / h2:.2f}   (target <= 1.3)")
    print()
    print("overheads of simulate() (loop 1)")
    print(f"  (i)  batch of {Bo:,} runs x 10 steps, threads=1: Python {(whole_b - loop_b) / Bo * 1e6:8.1f} us/run"
          f"   compiled call {loop_b / Bo * 1e6:6.2f} us/run   (target Python <= 10 us/run at 10^4)")
    print(f"  (ii) repeated single call, 10 steps: before the loop {pre * 1e6:8.1f} us, compiled call "
          f"{loop_s * 1e6:.1f} us, after {post * 1e6:.1f} us, whole {whole_s * 1e6:.1f} us   "
          "(target before <= 50 us)")
    print(f"  (iii) fresh process, empty caches (cold compile): {cold[0][1]:.2f} s; again with the same cache "
          f"directories: {cold[1][1]:.2f} s (import excluded, {cold[0][0]:.2f} s; wall; target <= 0.5 s)")
    print(f"        first call in this process {t_first:.2f} s (compiles, or loads what the user cache holds), "
          f"warm start (same structure, new diagram) {t_warm * 1e3:.1f} ms (wall)")


if __name__ == "__main__":
    main()
