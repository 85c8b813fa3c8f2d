"""Reference backend: a plain Python/NumPy interpreter of a :class:`Plan`.

It runs the blocks' kernels as Python functions (``kernel.py_func`` for Numba
kernels) in the same order as the compiled loop (see
:mod:`slidingmode.engine._codegen`), written for reading rather than speed.
It does not prune: every plant and static output is evaluated at every step
and every Runge–Kutta stage, so the compiled loop's pruning (``Slot.live``,
``Slot.when``) is checked by comparing the two backends.
"""

from __future__ import annotations

import math

import numpy as np

from slidingmode.blocks._base import BlockKind
from slidingmode.blocks._contract import python_of
from slidingmode.engine._plan import Plan
from slidingmode.engine._prepare import RunArrays

__all__ = ["run_reference"]


def _finite(a: np.ndarray) -> bool:
    return all(math.isfinite(v) for v in a)


def run_reference(plan: Plan, arrays: RunArrays) -> None:
    """The compiled loops' arguments and outputs (``arrays.REC``, ``arrays.STAT``); runs the batch sequentially."""
    kern = {s.index: tuple(python_of(k) for k in s.kernels) for s in plan.slots}
    for i in range(arrays.P.shape[0]):
        _run_one(plan, kern, i, arrays)


def _run_one(plan: Plan, kern: dict, i: int, a: RunArrays) -> None:
    EVSTEP, EVOFF, EVLEN, EVVOFF, EVV, MS, TAU = a.EVSTEP, a.EVOFF, a.EVLEN, a.EVVOFF, a.EVV, a.MS, a.TAU
    n, dt, dec, REC, STAT = a.n, a.dt, a.dec, a.REC, a.STAT
    tab = plan.tableau
    cont = [s for s in plan.slots if s.kind == BlockKind.CONTINUOUS]
    p, xc, xd = a.P[i].copy(), a.X0C[i].copy(), a.X0D[i].copy()
    sig = np.zeros(plan.nsig)
    pt = {s.index: s.ktype(*s.kernel_args(p)) for s in plan.slots}  # named kernel parameters

    def view(arr, rng):
        return arr[rng[0]:rng[1]]

    def inputs(s):
        return sig[list(s.u)] if s.u else np.zeros(0)

    def stage_outputs(t, x):
        """Every plant and static output at a stage state (discrete outputs held)."""
        for s in plan.slots:
            if s.kind == BlockKind.CONTINUOUS:
                kern[s.index][0](t, view(x, s.x), inputs(s), pt[s.index], view(sig, s.y))
            elif s.kind == BlockKind.STATIC:
                kern[s.index][0](t, inputs(s), pt[s.index], view(sig, s.y))

    def derivatives(t, x, out):
        for s in cont:
            kern[s.index][1](t, view(x, s.x), inputs(s), pt[s.index], view(out, s.x))

    for k in range(n + 1):
        t = k * dt
        for j in range(EVSTEP.shape[1]):  # 1. events
            if EVSTEP[i, j] == k:
                p[EVOFF[j]:EVOFF[j] + EVLEN[j]] = EVV[i, EVVOFF[j]:EVVOFF[j] + EVLEN[j]]
                pt = {s.index: s.ktype(*s.kernel_args(p)) for s in plan.slots}
        for s in plan.slots:  # 2. evaluation pass
            if s.kind != BlockKind.DISCRETE:
                args = (t, view(xc, s.x)) if s.kind == BlockKind.CONTINUOUS else (t,)
                kern[s.index][0](*args, inputs(s), pt[s.index], view(sig, s.y))
            elif k % MS[s.index] == 0:
                if s.feedthrough:
                    kern[s.index][0](view(xd, s.x), inputs(s), pt[s.index], TAU[s.index], view(sig, s.y))
                else:
                    kern[s.index][0](view(xd, s.x), pt[s.index], view(sig, s.y))
        for s in plan.slots:
            if s.kind == BlockKind.DISCRETE and not s.feedthrough and k % MS[s.index] == 0:
                kern[s.index][1](view(xd, s.x), inputs(s), pt[s.index], TAU[s.index])
        bad = -1  # 3. divergence check
        for s in plan.slots:
            arr = xc if s.kind == BlockKind.CONTINUOUS else xd
            if (s.watched and not _finite(view(arr, s.x))) or not _finite(view(sig, s.y)):
                bad = s.index
                break
        oob, value = -1, 0.0  # 3b. declared bounds (SimConfig.bounds)
        for j in range(len(a.BLO)):
            v = (sig, xc, xd)[a.BARR[j]][a.BIDX[j]]
            if not (a.BLO[j] <= v <= a.BHI[j]):
                oob, value = j, v
                break
        r = REC.shape[1] - 1 if (k == n and k % dec) else k // dec  # the last row written
        if k % dec == 0 or k == n:  # 4. record (t = T always)
            REC[i, r] = np.concatenate([sig[a.RSIG], xc[a.RXC], xd[a.RXD]])
            STAT[i, 1] = k  # progress, as the compiled loop reports it
        if bad >= 0 or oob >= 0:
            STAT[i] = (1.0, k, bad, 0.0) if bad >= 0 else (2.0, k, oob, value)
            REC[i, r + 1:] = np.nan
            return
        if k == n:
            STAT[i, 0] = 0.0
            return
        if plan.nxc:  # 5. Runge-Kutta step, discrete outputs held
            ks = [np.zeros(plan.nxc) for _ in range(tab.stages)]
            derivatives(t, xc, ks[0])
            for st in range(1, tab.stages):
                xs = xc + dt * sum(a * ks[j] for j, a in enumerate(tab.a[st]))
                stage_outputs(t + tab.c[st] * dt, xs)
                derivatives(t + tab.c[st] * dt, xs, ks[st])
            xc = xc + dt * sum(b * ks[j] for j, b in enumerate(tab.b))
