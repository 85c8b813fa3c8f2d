"""Generator internal nodes, constant-impedance loads, faults, line trips and Kron reduction (docs: models/smib#fault,
docs: models/multimachine#reduction).

What the library adds to the power flow: the network the machine models see.

1. Each machine is an EMF E'_i∠δ_i behind its transient reactance X'_d,i, an
   extra (internal) node tied to its terminal bus by 1/(jX'_d,i), with
   E'_i = V_t,i + jX'_d,i (S_g,i / V_t,i)* from the power flow.
2. Loads become constant admittances y_L = (P_L − jQ_L) / |V_L|².
3. A three-phase fault at bus k: bolted (the bus is at zero voltage, i.e.
   deleted before reducing) or through an impedance Z_f (1/Z_f added to
   Y_kk). Clearing trips a line: ``"full"`` removes the series branch and
   both charging halves (a breaker, as ANDES does), ``"AF"`` the series
   branch only (reproduces Anderson & Fouad's printed post-fault table).
4. Kron reduction to the internal nodes, Y_red = Y_gg − Y_gb Y_bb⁻¹ Y_bg,
   for each network state (prefault, fault, postfault): G + jB of eq. (18.17).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from slidingmode.power._case import BR_B, BUS_I, F_BUS, SHIFT, T_BUS, TAP, PowerCase
from slidingmode.power._flow import PowerFlow, bus_admittance, power_flow

__all__ = ["internal_emfs", "load_admittances", "kron_reduce", "reduced_admittance", "FaultSequence",
           "fault_sequence", "machine_currents", "electrical_power", "classical_equilibrium",
           "one_axis_equilibrium", "Thevenin", "smib_thevenin", "TRIP_MODES", "rotor_angle_separation",
           "relative_angles", "angle_references"]

TRIP_MODES = ("full", "AF")


def internal_emfs(pf: PowerFlow) -> np.ndarray:
    """Internal EMFs E'_i∠δ_i = V_t + jX'_d (S_g / V_t)* [pu] of every machine (docs: models/multimachine#reduction step
    3).

    Examples
    --------
    >>> from slidingmode.power import load_case, power_flow
    >>> E = internal_emfs(power_flow(load_case("wscc9")))
    >>> np.abs(E).round(6).tolist(), np.angle(E).round(6).tolist()
    ([1.056642, 1.050201, 1.016966], [0.039648, 0.344381, 0.229797])
    """
    case = pf.case
    vt = pf.V[case.machine_buses()]
    return vt + 1j * case.machines.X_dp * np.conj(pf.S_gen / vt)


def load_admittances(pf: PowerFlow) -> np.ndarray:
    """Constant-impedance load of every bus, y_L = (P_L − jQ_L) / |V|² [pu] (docs: models/multimachine#reduction step
    4).

    Examples
    --------
    >>> from slidingmode.power import load_case, power_flow
    >>> y = load_admittances(power_flow(load_case("wscc9")))
    >>> y[[4, 5, 7]].round(4).tolist()
    [(1.261-0.5044j), (0.8776-0.2925j), (0.969-0.3391j)]
    """
    return np.conj(pf.S_load) / np.abs(pf.V) ** 2


def kron_reduce(Y: np.ndarray, keep: np.ndarray | list[int]) -> np.ndarray:
    """Kron reduction of a nodal admittance matrix onto the nodes ``keep``: Y_kk − Y_ke Y_ee⁻¹ Y_ek.

    The eliminated nodes carry no injected current. Raises a ``ValueError`` if
    Y_ee is singular (an eliminated part of the network floats).

    Examples
    --------
    >>> Y = np.array([[2.0, -1.0, -1.0], [-1.0, 2.0, -1.0], [-1.0, -1.0, 2.0]]) * -1j  # a triangle of 1/(j1)
    >>> kron_reduce(Y, [0, 1]).imag.round(6).tolist()
    [[-1.5, 1.5], [1.5, -1.5]]
    """
    Y = np.asarray(Y, dtype=complex)
    keep = np.asarray(keep, dtype=int)
    elim = np.setdiff1d(np.arange(Y.shape[0]), keep)
    if elim.size == 0:
        return Y[np.ix_(keep, keep)].copy()
    Yee = Y[np.ix_(elim, elim)]
    try:
        X = np.linalg.solve(Yee, Y[np.ix_(elim, keep)])
    except np.linalg.LinAlgError:
        raise ValueError("kron_reduce: the eliminated nodes form a singular Y_ee (a part of the network floats "
                         "without a path to ground or to a kept node)") from None
    if not np.all(np.isfinite(X)) or np.linalg.cond(Yee) > 1e14:
        raise ValueError("kron_reduce: Y_ee is singular to working precision (a floating part of the network)")
    return Y[np.ix_(keep, keep)] - Y[np.ix_(keep, elim)] @ X


def _check_mode(trip_mode: str) -> None:
    if trip_mode not in TRIP_MODES:
        raise ValueError(f"trip_mode={trip_mode!r} must be one of {list(TRIP_MODES)} ('full': series branch and "
                         "both charging halves; 'AF': series branch only, charging kept)")


def _fault_admittance(fault_impedance: Any) -> complex | None:
    """None for a bolted fault (Z_f = 0), else 1/Z_f."""
    try:
        z = complex(fault_impedance)
    except (TypeError, ValueError):
        raise TypeError(f"fault_impedance={fault_impedance!r} [pu] must be a complex number (0: bolted)") from None
    if not (math.isfinite(z.real) and math.isfinite(z.imag)) or z.real < 0:
        raise ValueError(f"fault_impedance={fault_impedance!r} [pu] must be finite with a real part >= 0")
    return None if z == 0 else 1.0 / z


def reduced_admittance(pf: PowerFlow, *, fault_bus: Any = None, fault_impedance: Any = 0.0,
                       trip: Any = (), trip_mode: str = "full") -> np.ndarray:
    """G + jB between the machines' internal nodes for one network state [pu] (docs: models/multimachine#reduction steps
    1-6).

    Parameters
    ----------
    pf : PowerFlow
        The solved operating point (loads become admittances at its voltages).
    fault_bus : bus number, optional
        A three-phase fault at this bus (external numbering); None: no fault.
    fault_impedance : complex
        Fault impedance Z_f [pu]; 0 is a bolted fault (the bus deleted before reducing).
    trip : line or sequence of lines
        Branches out of service: row indices, ``(from, to)`` pairs or ``"5-7"`` strings.
    trip_mode : {"full", "AF"}
        What a trip removes (module docstring).

    Returns
    -------
    ndarray of complex, shape (n_machines, n_machines)
        Symmetric for networks without phase shifters.

    Examples
    --------
    >>> from slidingmode.power import load_case, power_flow
    >>> pf = power_flow(load_case("wscc9"))
    >>> Y = reduced_admittance(pf)
    >>> round(float(Y[0, 0].real), 4), round(float(Y[0, 0].imag), 4)    # A&F Table 2.7: 0.846 - j2.988
    (0.8455, -2.9883)
    >>> abs(reduced_admittance(pf, fault_bus=7)[1]).round(4).tolist()   # G2 decoupled by the fault at bus 7
    [0.0, 5.4855, 0.0]
    """
    _check_mode(trip_mode)
    case = pf.case
    lines = [trip] if isinstance(trip, (str, int, np.integer)) or (
        isinstance(trip, tuple) and len(trip) == 2 and not isinstance(trip[0], (tuple, list, str))) else list(trip)
    rows = tuple(sorted({case.branch_position(t) for t in lines}))
    Ybus = bus_admittance(case, out_of_service=rows)
    if trip_mode == "AF":
        for k in rows:  # put the charging halves back (as makeYbus models them: 1/|tap|^2 at the from end)
            br = case.branch[k]
            tap = br[TAP] if br[TAP] != 0 else 1.0
            f, t = case.bus_position(br[F_BUS]), case.bus_position(br[T_BUS])
            Ybus[f, f] += 1j * br[BR_B] / 2.0 / abs(tap * np.exp(1j * np.pi / 180 * br[SHIFT])) ** 2
            Ybus[t, t] += 1j * br[BR_B] / 2.0
    Ybus = Ybus + np.diag(load_admittances(pf))
    nb, ng = case.n_bus, case.n_machines
    Y = np.zeros((nb + ng, nb + ng), dtype=complex)
    Y[:nb, :nb] = Ybus
    y = 1.0 / (1j * case.machines.X_dp)
    for i, b in enumerate(case.machine_buses()):
        g = nb + i
        Y[g, g] += y[i]
        Y[b, b] += y[i]
        Y[g, b] -= y[i]
        Y[b, g] -= y[i]
    nodes = np.arange(nb + ng)
    if fault_bus is not None:
        k = case.bus_position(fault_bus)
        yf = _fault_admittance(fault_impedance)
        if yf is None:
            nodes = nodes[nodes != k]  # bolted: V_k = 0
        else:
            Y[k, k] += yf
    Y = Y[np.ix_(nodes, nodes)]
    keep = np.flatnonzero(nodes >= nb)
    return kron_reduce(Y, keep)


@dataclasses.dataclass(frozen=True, eq=False)
class FaultSequence:
    """The reduced network of each stage of a fault: prefault, fault, postfault (complex ``(n, n)`` each).

    Attributes
    ----------
    prefault, fault, postfault : ndarray of complex
        G + jB between the internal nodes [pu].
    fault_bus : number
    trip : tuple of int
        Branch rows tripped at clearing.
    trip_mode : str
    fault_impedance : complex
    pf : PowerFlow
        The operating point.
    """

    prefault: np.ndarray
    fault: np.ndarray
    postfault: np.ndarray
    fault_bus: Any
    trip: tuple[int, ...]
    trip_mode: str
    fault_impedance: complex
    pf: PowerFlow

    def stage(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """``(G, B)`` of stage ``name`` ("prefault", "fault" or "postfault") as float arrays."""
        if name not in ("prefault", "fault", "postfault"):
            raise ValueError(f"FaultSequence.stage: name={name!r} must be 'prefault', 'fault' or 'postfault'")
        Y = getattr(self, name)
        return np.ascontiguousarray(Y.real), np.ascontiguousarray(Y.imag)


def fault_sequence(case_or_pf: PowerCase | PowerFlow, *, fault_bus: Any, trip_line: Any = None,
                   fault_impedance: Any = 0.0, trip_mode: str = "full") -> FaultSequence:
    """Prefault, fault and postfault reduced networks of a fault at ``fault_bus`` cleared by tripping ``trip_line``.

    ``trip_line=None`` clears the fault without tripping (postfault = prefault).

    Examples
    --------
    >>> from slidingmode.power import load_case
    >>> seq = fault_sequence(load_case("wscc9"), fault_bus=7, trip_line="5-7")
    >>> G, B = seq.stage("postfault")
    >>> round(float(G[0, 0]), 4), round(float(B[0, 0]), 4)    # docs: models/multimachine#reduction, postfault 'full'
    (1.1386, -2.2966)
    """
    pf = case_or_pf if isinstance(case_or_pf, PowerFlow) else power_flow(case_or_pf)
    trip = () if trip_line is None else (trip_line,)
    rows = tuple(pf.case.branch_position(t) for t in trip)
    pf.case.bus_position(fault_bus)
    parts = pf.case.islands(rows)
    if len(parts) > 1:  # a reduced network of one island per machine group would let a lost machine drift unseen
        gen_buses = {float(pf.case.bus[j, BUS_I]) for j in pf.case.machine_buses()}
        cut = [[b for b in p if b in gen_buses] for p in parts]
        raise ValueError(f"trip_line={trip_line!r} islands the network: parts {', '.join(map(_buses, parts))} "
                         f"(generators at buses {', '.join(_buses(c) for c in cut if c)}); a multi-machine model "
                         "of one network cannot run islands apart: trip a line whose loss keeps the network connected")
    pre = reduced_admittance(pf)
    return FaultSequence(pre, reduced_admittance(pf, fault_bus=fault_bus, fault_impedance=fault_impedance),
                         reduced_admittance(pf, trip=rows, trip_mode=trip_mode) if rows else pre.copy(),
                         fault_bus, rows, trip_mode, complex(fault_impedance), pf)


def _buses(numbers: list[float]) -> str:
    return "{" + ", ".join(f"{b:g}" for b in numbers) + "}"


# -- the machines on the reduced network (plain NumPy; the plants' kernels compute the same in loops) ------------

def machine_currents(Y: np.ndarray, delta: np.ndarray, E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(I_d, I_q)`` of each machine for internal EMFs E_i∠δ_i on the reduced network Y
    (docs: models/multimachine#one-axis).

    I = Y (E e^{jδ}); I_q,i = Re(I_i e^{−jδ_i}), I_d,i = −Im(I_i e^{−jδ_i}) (Sauer–Pai frame at δ − π/2).
    """
    delta, E = np.asarray(delta, dtype=float), np.asarray(E, dtype=float)
    rot = np.asarray(Y) @ (E * np.exp(1j * delta)) * np.exp(-1j * delta)
    return -rot.imag, rot.real


def electrical_power(Y: np.ndarray, delta: np.ndarray, E: np.ndarray) -> np.ndarray:
    """P_e,i = E_i I_q,i = Re(V_i I_i*) [pu] of each machine on the reduced network."""
    return np.asarray(E, dtype=float) * machine_currents(Y, delta, E)[1]


def classical_equilibrium(pf: PowerFlow, Y: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(δ*, E', P_m)`` of the classical model: the power flow's EMFs and P_m := P_e(x*) on ``Y``.

    ``Y`` defaults to the prefault reduced network; P_m so computed makes the
    equilibrium exact (it equals the power flow's P_g to round-off).
    """
    Y = reduced_admittance(pf) if Y is None else np.asarray(Y)
    E = internal_emfs(pf)
    delta, mag = np.angle(E), np.abs(E)
    return delta, mag, electrical_power(Y, delta, mag)


def one_axis_equilibrium(Y: np.ndarray, delta: np.ndarray, Eq: np.ndarray, X_d: np.ndarray,
                         X_dp: np.ndarray) -> dict[str, np.ndarray]:
    """P_m, E_fd* and the currents that make (δ*, ω_s, E'_q*) an equilibrium of eq. (18.17) on ``Y``.

    P_m,i := E'_q,i I_q,i(x*) and E_fd,i* := E'_q,i + (X_d,i − X'_d,i) I_d,i(x*)
    (docs: models/multimachine#equilibrium).

    Examples
    --------
    >>> from slidingmode.power import load_case, power_flow
    >>> case = load_case("wscc9")
    >>> Y = reduced_admittance(power_flow(case))
    >>> eq = one_axis_equilibrium(Y, [0.0396, 0.3444, 0.2300], [1.0566, 1.0502, 1.017], case.machines.X_d,
    ...                           case.machines.X_dp)
    >>> eq["P_m"].round(5).tolist(), eq["E_fd"].round(4).tolist()
    ([0.7159, 1.62987, 0.85055], [1.0811, 1.3236, 1.0374])
    """
    delta, Eq = np.asarray(delta, dtype=float), np.asarray(Eq, dtype=float)
    i_d, i_q = machine_currents(Y, delta, Eq)
    return {"P_m": Eq * i_q, "E_fd": Eq + (np.asarray(X_d) - np.asarray(X_dp)) * i_d, "I_d": i_d, "I_q": i_q}


def rotor_angle_separation(delta: np.ndarray) -> np.ndarray:
    """max_i δ_i − min_i δ_i over the machine axis (the last), or |δ| for one machine (against the infinite bus).

    >>> rotor_angle_separation(np.array([[0.1, 0.5, -0.2], [0.0, 0.0, 0.0]])).tolist()
    [0.7, 0.0]
    """
    d = np.asarray(delta, dtype=float)
    if d.shape[-1] == 1:
        return np.abs(d[..., 0])
    return d.max(axis=-1) - d.min(axis=-1)


def angle_references(n: int) -> tuple[str, ...]:
    """The angle references of an n-machine system: ``"absolute"``, ``"coi"`` and ``"G1"`` .. ``"G<n>"``.

    >>> angle_references(3)
    ('absolute', 'coi', 'G1', 'G2', 'G3')
    """
    return ("absolute", "coi", *(f"G{i + 1}" for i in range(n)))


def relative_angles(delta: np.ndarray, reference: str, *, H: np.ndarray | None = None) -> np.ndarray:
    """Rotor angles relative to a reference [rad], machine axis last, same shape as ``delta``.

    Parameters
    ----------
    delta : array_like, shape (..., n)
        Rotor angles [rad] (any leading axes: time, batch).
    reference : str
        ``"absolute"`` (unchanged, the synchronous frame), ``"coi"`` (the centre of inertia,
        δ_COI = Σ H_i δ_i / Σ H_i, which a uniform frequency change moves with the machines) or
        ``"G<k>"``, machine k (1-based, as the figures name the machines).
    H : array_like, shape (n,), optional
        Inertia constants [s] on one base; required for ``"coi"``.

    Examples
    --------
    >>> d = np.array([[0.1, 0.5, -0.2], [1.1, 1.5, 0.8]])    # the second row: everything advanced by 1 rad
    >>> relative_angles(d, "G1").round(12).tolist()
    [[0.0, 0.4, -0.3], [0.0, 0.4, -0.3]]
    >>> relative_angles(d, "coi", H=[2.0, 1.0, 1.0]).round(12).tolist()
    [[-0.025, 0.375, -0.325], [-0.025, 0.375, -0.325]]
    >>> relative_angles(d, "G4")
    Traceback (most recent call last):
    ...
    ValueError: relative_angles: reference='G4' must be one of ['absolute', 'coi', 'G1', 'G2', 'G3']
    """
    d = np.asarray(delta, dtype=float)
    n = d.shape[-1]
    allowed = angle_references(n)
    if not isinstance(reference, str) or reference not in allowed:
        raise ValueError(f"relative_angles: reference={reference!r} must be one of {list(allowed)}")
    if reference == "absolute":
        return d.copy()
    if reference == "coi":
        if H is None:
            raise ValueError("relative_angles: reference='coi' needs the inertia constants H [s] (one per machine)")
        h = np.asarray(H, dtype=float).ravel()
        if h.shape != (n,) or not np.all(np.isfinite(h) & (h > 0)):
            raise ValueError(f"relative_angles: H={np.asarray(H).tolist()!r} [s] must hold {n} finite values > 0")
        return d - (d @ h / h.sum())[..., None]
    return d - d[..., int(reference[1:]) - 1][..., None]


# -- single machine, infinite bus (docs: models/smib#fault)
# ----------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Thevenin:
    """The network seen from a generator terminal: V_th∠θ_th behind R_th + jX_th [pu, rad]."""

    V_th: float
    theta_th: float
    R_th: float
    X_th: float

    def as_params(self) -> dict[str, float]:
        """``{"V_th": …, "theta_th": …, "R_th": …, "X_th": …}``, the SMIB plants' field names."""
        return dataclasses.asdict(self)


def smib_thevenin(stage: str, *, X_t: float = 0.47, X_l1: float = 0.45, X_l2: float = 0.30, V_inf: float = 1.0,
                  fault_at: float = 0.0, fault_impedance: Any = 0.0, trip: str = "line2") -> Thevenin:
    """Thevenin equivalent of the SMIB network of docs: models/smib#fault for one stage, by nodal reduction.

    Topology: generator terminal — X_t — HV bus — two parallel lines X_l1, X_l2 —
    infinite bus V_inf∠0. The fault sits on line 2 at the fraction ``fault_at``
    of its length from the HV bus (0: at the HV bus, the sending end).

    Parameters
    ----------
    stage : {"prefault", "fault", "postfault"}
    X_t, X_l1, X_l2 : float
        Reactances [pu] of the step-up path (transformer and local system) and the two lines.
    V_inf : float
        Infinite-bus voltage [pu].
    fault_at : float
        Fault position along line 2, in [0, 1).
    fault_impedance : complex
        Z_f [pu]; 0: bolted.
    trip : {"line1", "line2"}
        The line tripped at clearing.

    Examples
    --------
    >>> for s in ("prefault", "fault", "postfault"):
    ...     th = smib_thevenin(s)
    ...     print(s, round(th.V_th, 12), th.theta_th, th.R_th, round(th.X_th, 12))
    prefault 1.0 0.0 0.0 0.65
    fault 0.0 0.0 0.0 0.47
    postfault 1.0 0.0 0.0 0.92
    """
    if stage not in ("prefault", "fault", "postfault"):
        raise ValueError(f"smib_thevenin: stage={stage!r} must be 'prefault', 'fault' or 'postfault'")
    for name, v in (("X_t", X_t), ("X_l1", X_l1), ("X_l2", X_l2), ("V_inf", V_inf)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"smib_thevenin: {name}={v!r} [pu] must be > 0 and finite")
    if not (isinstance(fault_at, (int, float)) and 0.0 <= fault_at < 1.0):
        raise ValueError(f"smib_thevenin: fault_at={fault_at!r} must be in [0, 1) (fraction of line 2 from the HV bus)")
    if trip not in ("line1", "line2"):
        raise ValueError(f"smib_thevenin: trip={trip!r} must be 'line1' or 'line2'")
    # nodes: 0 terminal, 1 HV bus, 2 point on line 2 (the fault), 3 infinite bus
    Y = np.zeros((4, 4), dtype=complex)

    def branch(a: int, b: int, x: float) -> None:
        y = 1.0 / (1j * x)
        Y[a, a] += y
        Y[b, b] += y
        Y[a, b] -= y
        Y[b, a] -= y

    branch(0, 1, X_t)
    tripped = stage == "postfault"
    if not (tripped and trip == "line1"):
        branch(1, 3, X_l1)
    fault_node = 1 if fault_at == 0.0 else 2
    if not (tripped and trip == "line2"):
        if fault_at == 0.0:
            branch(1, 3, X_l2)
        else:
            branch(1, 2, fault_at * X_l2)
            branch(2, 3, (1.0 - fault_at) * X_l2)
    nodes = [0, 1, 3] if fault_at == 0.0 else [0, 1, 2, 3]
    if stage == "fault":
        yf = _fault_admittance(fault_impedance)
        if yf is None:
            nodes = [k for k in nodes if k != fault_node]
        else:
            Y[fault_node, fault_node] += yf
    Y = Y[np.ix_(nodes, nodes)]
    keep = [0, len(nodes) - 1]  # the terminal and the infinite bus
    Yr = kron_reduce(Y, keep)
    if abs(Yr[0, 0]) < 1e-12:
        raise ValueError(f"smib_thevenin: the terminal is open-circuited in stage {stage!r}")
    Z = 1.0 / Yr[0, 0]
    Voc = -Yr[0, 1] * V_inf / Yr[0, 0]
    clean = lambda v: 0.0 if abs(v) < 1e-14 else float(v)  # noqa: E731 - exact zeros for the bolted fault
    return Thevenin(clean(abs(Voc)), clean(np.angle(Voc)) if abs(Voc) > 1e-14 else 0.0, clean(Z.real),
                    clean(Z.imag))
