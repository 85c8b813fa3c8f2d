"""Bus admittance matrix and Newton power flow, by PYPOWER (MATPOWER's Python port).

The library does not re-implement them: :func:`bus_admittance` is PYPOWER's
``makeYbus`` on the case renumbered to consecutive rows, and
:func:`power_flow` runs PYPOWER's full Newton method (``newtonpf``) and its
``pfsoln`` (slack P and generator Q), as ``runpf`` does without Q limits.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from slidingmode.power._case import (
    BR_STATUS,
    BUS_I,
    F_BUS,
    GEN_BUS,
    GEN_STATUS,
    PD,
    PG,
    QD,
    QG,
    T_BUS,
    VA,
    VM,
    PowerCase,
)

__all__ = ["PowerFlow", "power_flow", "bus_admittance", "internal_arrays"]


def internal_arrays(case: PowerCase, *, out_of_service: tuple[int, ...] = ()) -> tuple[np.ndarray, ...]:
    """``(bus, branch, gen)`` copies renumbered to consecutive bus rows 0..n-1 (PYPOWER's internal numbering).

    Branch rows in ``out_of_service`` get status 0. Out-of-service generators are kept (PYPOWER ignores them).
    """
    pos = {b: k for k, b in enumerate(case.bus[:, BUS_I].tolist())}
    bus, branch, gen = np.array(case.bus), np.array(case.branch), np.array(case.gen)
    bus[:, BUS_I] = np.arange(case.n_bus)
    for c in (F_BUS, T_BUS):
        branch[:, c] = [pos[b] for b in branch[:, c].tolist()]
    gen[:, GEN_BUS] = [pos[b] for b in gen[:, GEN_BUS].tolist()]
    for k in out_of_service:
        branch[k, BR_STATUS] = 0.0
    return bus, branch, gen


def bus_admittance(case: PowerCase, *, out_of_service: tuple[int, ...] = ()) -> np.ndarray:
    """The bus admittance matrix Ybus [pu], dense complex ``(n_bus, n_bus)`` in :attr:`PowerCase.bus` order.

    Series branches 1/(R + jX) with their tap ratios and phase shifts, jB/2
    charging at each end, bus shunts G_S + jB_S (PYPOWER ``makeYbus``).
    Branch rows in ``out_of_service`` are left out (series and charging).

    Examples
    --------
    >>> from slidingmode.power import load_case
    >>> Y = bus_admittance(load_case("wscc9"))
    >>> Y.shape, round(float(abs(Y[0, 3])), 4)   # 1/(j 0.0576)
    ((9, 9), 17.3611)
    """
    from pypower.makeYbus import makeYbus

    bus, branch, _ = internal_arrays(case, out_of_service=out_of_service)
    Ybus, _, _ = makeYbus(case.base_MVA, bus, branch)
    return np.asarray(Ybus.todense())


@dataclasses.dataclass(frozen=True, eq=False)
class PowerFlow:
    """A converged power-flow solution.

    Attributes
    ----------
    case : PowerCase
    V : ndarray of complex, shape (n_bus,)
        Bus voltage phasors [pu], in :attr:`PowerCase.bus` order.
    S_gen : ndarray of complex, shape (n_machines,)
        Complex power of each in-service generator [pu on the system base].
    iterations : int
        Newton iterations used.
    mismatch : float
        Largest |ΔP|, |ΔQ| [pu] of the solution at the buses where they are specified.
    """

    case: PowerCase
    V: np.ndarray
    S_gen: np.ndarray
    iterations: int
    mismatch: float

    @property
    def vm(self) -> np.ndarray:
        """Voltage magnitudes [pu]."""
        return np.abs(self.V)

    @property
    def va(self) -> np.ndarray:
        """Voltage angles [rad]."""
        return np.angle(self.V)

    @property
    def S_load(self) -> np.ndarray:
        """Constant-power load (P_D + jQ_D) of every bus [pu]."""
        return (self.case.bus[:, PD] + 1j * self.case.bus[:, QD]) / self.case.base_MVA


def power_flow(case: PowerCase, *, tol: float = 1e-12, max_iter: int = 30) -> PowerFlow:
    """Newton power flow of ``case`` by PYPOWER (no generator Q limits).

    Parameters
    ----------
    case : PowerCase
    tol : float
        Termination tolerance on the largest power mismatch [pu] (PYPOWER ``PF_TOL``).
    max_iter : int
        Newton iterations allowed (``PF_MAX_IT``).

    Returns
    -------
    PowerFlow

    Raises
    ------
    RuntimeError
        If Newton's method does not converge in ``max_iter`` iterations.

    Examples
    --------
    >>> from slidingmode.power import load_case
    >>> pf = power_flow(load_case("wscc9"))
    >>> pf.vm.round(4).tolist()
    [1.04, 1.025, 1.025, 1.0258, 0.9956, 1.0127, 1.0258, 1.0159, 1.0324]
    >>> round(float(pf.S_gen[0].real), 5)   # the slack machine's P_g1 (docs: models/multimachine#reduction)
    0.71641
    """
    from pypower.bustypes import bustypes
    from pypower.makeSbus import makeSbus
    from pypower.makeYbus import makeYbus
    from pypower.newtonpf import newtonpf
    from pypower.pfsoln import pfsoln
    from pypower.ppoption import ppoption

    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0):
        raise ValueError(f"power_flow: tol={tol!r} [pu] must be > 0 and finite")
    if not isinstance(max_iter, int) or isinstance(max_iter, bool) or max_iter < 1:
        raise ValueError(f"power_flow: max_iter={max_iter!r} must be an integer >= 1")
    bus, branch, gen = internal_arrays(case)
    if branch.shape[1] < 17:  # pfsoln writes the branch flows PF, QF, PT, QT (columns 13-16)
        branch = np.hstack([branch, np.zeros((branch.shape[0], 17 - branch.shape[1]))])
    ref, pv, pq = bustypes(bus, gen)
    on = np.flatnonzero(gen[:, GEN_STATUS] > 0)
    gbus = gen[on, GEN_BUS].astype(int)
    V0 = bus[:, VM] * np.exp(1j * np.pi / 180.0 * bus[:, VA])
    vcb = np.ones(V0.shape)
    vcb[pq] = 0
    k = np.flatnonzero(vcb[gbus])
    V0[gbus[k]] = gen[on[k], 5] / np.abs(V0[gbus[k]]) * V0[gbus[k]]  # VG at voltage-controlled buses
    Ybus, Yf, Yt = makeYbus(case.base_MVA, bus, branch)
    Sbus = makeSbus(case.base_MVA, bus, gen)
    opt = ppoption(VERBOSE=0, OUT_ALL=0, PF_TOL=float(tol), PF_MAX_IT=int(max_iter))
    V, success, iterations = newtonpf(Ybus, Sbus, V0, ref, pv, pq, opt)
    if not success:
        raise RuntimeError(f"power_flow: Newton's method did not converge for case {case.name!r} in "
                           f"{max_iter} iterations (tol={tol:g} pu)")
    bus, gen, branch = pfsoln(case.base_MVA, bus, gen, branch, Ybus, Yf, Yt, V, ref, pv, pq)
    S_calc = V * np.conj(Ybus @ V)
    miss = S_calc - Sbus
    mismatch = float(max(np.max(np.abs(miss[np.r_[pv, pq]].real), initial=0.0),
                         np.max(np.abs(miss[pq].imag), initial=0.0)))
    S_gen = (gen[on, PG] + 1j * gen[on, QG]) / case.base_MVA
    return PowerFlow(case, np.asarray(V, dtype=complex), S_gen, int(iterations), mismatch)
