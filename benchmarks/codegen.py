"""Codegen benchmark (not a test): the exported C step against the same kernel in a Numba loop, and the
software-in-the-loop engine (exported C kernels called from the compiled loop) against the pure Numba loop.

(1) Per block: 10^6 steps of the block's update on the golden inputs (``slidingmode.codegen.golden_inputs``,
    repeated), (A) a Numba loop calling the block's kernel (the code the engine inlines), (B) the exported
    C (``NAME_step`` in a C loop, ``gcc -O2 -std=c99 -ffp-contract=off``, called once through ctypes).
    Both produce the same bits (asserted before timing). Ratio B/A.
(2) The SMIB HOSM loop of the README (SMIB3, sigma, order-2 Levant + QC r = 3, dt = Ts = 1e-5 s, T = 2 s,
    2*10^5 steps) simulated (A) as is and (B) with the differentiator and the controller replaced by
    ``SILBlock``s; trajectories asserted bit-identical. Ratio B/A of the whole simulate() call, compiled.

Timing: ``time.thread_time``, A B A B alternated, medians of 5 (3 with ``--quick``).

Run: ``python benchmarks/codegen.py [--quick]``.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import time

import numpy as np
from numba import njit

from slidingmode import Diagram, Grid, simulate
from slidingmode import blocks as B
from slidingmode.blocks import Constant, ConstantParams, Sum, output_feedback
from slidingmode.codegen import SILBlock, golden_inputs, model_of, reference
from slidingmode.codegen._host import HostBuild
from slidingmode.plants import SMIB3, smib3_equilibrium
from slidingmode.subsystem import Subsystem


def _driver(kernel):
    @njit(error_model="numpy")
    def drive(x, U, p, tau, Y):
        for k in range(U.shape[0]):
            kernel(x, U[k], p, tau, Y[k])

    return drive


def _run_from(drive, x0, U, p, tau, Y):
    drive(x0.copy(), U, p, tau, Y)


def _alternate(a, b, rounds):
    ta, tb = [], []
    for _ in range(rounds):
        for f, out in ((a, ta), (b, tb)):
            t0 = time.thread_time()
            f()
            out.append(time.thread_time() - t0)
    return statistics.median(ta), statistics.median(tb)


def step_times(rounds: int, steps: int) -> None:
    cases = [B.Levant("red2", 2, sample_period=1e-3, discretization="taylor"),
             B.Levant("red2i", 2, sample_period=1e-3, discretization="implicit"),
             B.QuasiContinuous("qc3", 3, sample_period=1e-3),
             B.SuperTwistingController("sta", sample_period=1e-3, discretization="implicit"),
             B.Twisting("tw", sample_period=1e-3, discretization="implicit"),
             B.StepByStepObserver.example()]
    print(f"(1) {steps:.0e} steps of each kernel; ns per step, C / Numba")
    for b in cases:
        model = model_of(b)
        U0 = golden_inputs(model.nu, 20_000)
        U = np.ascontiguousarray(np.tile(U0, (steps // U0.shape[0], 1)))
        host = HostBuild(model, "double")
        drive = _driver(b.update)
        p = b.kernel_params()
        Yn = np.empty((U.shape[0], model.ny))
        x = model.parts[0].x0.copy()
        drive(x, U, p, b.sample_period, Yn)
        Yc, _ = host.run(U)
        assert np.array_equal(Yc.view(np.int64), Yn.view(np.int64)), f"{b.name}: C differs from Numba"
        Yr, _ = reference(model, U0)
        assert np.array_equal(Yr, Yn[:U0.shape[0]])

        numba_run = functools.partial(_run_from, drive, model.parts[0].x0, U, p, b.sample_period, Yn)
        Yc2, Xc2 = np.zeros((U.shape[0], max(model.ny, 1))), np.zeros(max(model.nx, 1))
        tn, tc = _alternate(numba_run, functools.partial(host.run_into, U, Yc2, Xc2), rounds)
        print(f"    {b.label():42s} Numba {1e9 * tn / U.shape[0]:6.1f}  C {1e9 * tc / U.shape[0]:6.1f}  "
              f"ratio {tc / tn:.2f}")


def sil_loop(rounds: int, T: float) -> None:
    plant = SMIB3("plant")
    x_eq, efd = smib3_equilibrium(plant.params, delta=0.744)
    exc = output_feedback("exc", 3, alpha=20.0, L=200.0, sample_period=1e-5, direction=-1.0, u_ff=efd)
    sil = Subsystem("exc", [SILBlock(exc.block("diff")), SILBlock(exc.block("ctrl"))],
                    connect={"ctrl.sigma": "diff.z"}, inputs={"sigma": "diff.f"}, outputs={"u": "ctrl.u"})
    x0 = {"plant": x_eq + [0.2, 0, 0], **exc.x0(0.2)}
    grid = Grid(dt=1e-5, T=T)
    loops = [Diagram([plant, Constant("ref", ConstantParams(value=[0.744])), Sum("sigma", signs="+-"), e],
                     connect={"sigma.u0": "plant.delta", "sigma.u1": "ref.y", "exc.sigma": "sigma.y",
                              "plant.Efd": "exc.u"}) for e in (exc, sil)]
    ra, rb = (simulate(d, x0, grid=grid) for d in loops)  # compiles both
    for name in ("plant.delta", "exc.u", "exc.diff.z"):
        assert np.array_equal(np.asarray(ra[name]), np.asarray(rb[name])), name
    ta, tb = _alternate(lambda: simulate(loops[0], x0, grid=grid), lambda: simulate(loops[1], x0, grid=grid), rounds)
    n = int(round(T / 1e-5))
    print(f"(2) SMIB HOSM loop, {n} steps: Numba {1e9 * ta / n:.1f} ns/step, SIL {1e9 * tb / n:.1f} ns/step, "
          f"ratio {tb / ta:.2f} (bit-identical trajectories)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    rounds = 3 if args.quick else 5
    step_times(rounds, 200_000 if args.quick else 1_000_000)
    sil_loop(rounds, 0.5 if args.quick else 2.0)


if __name__ == "__main__":
    main()
