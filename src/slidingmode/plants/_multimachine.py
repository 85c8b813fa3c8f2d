"""Multi-machine power systems on a reduced network: one-axis (eq. 18.17, corrected) and classical,
docs: models/multimachine#one-axis.

n machines on the network reduced to their internal nodes (loads constant
impedances), Y_red = G + jB held as matrix parameters ``p.G[i, j]``,
``p.B[i, j]`` of declared shape ``("n", "n")``: a fault and its clearing are
:class:`~slidingmode.Event` s that switch ``G`` and ``B``
(:func:`slidingmode.power.fault_sequence` computes the three networks).
Equilibria come from the power flow; the mechanical powers are set to the
electrical powers there (P_m := P_e(x*)), so an undisturbed run does not drift.

The network currents are accumulated over machine pairs (one sine and cosine
per pair, n(n−1)/2 per evaluation) directly in the output arrays, so the
kernels allocate nothing for any n.
"""

from __future__ import annotations

import math

import numpy as np

from slidingmode._jit import njit
from slidingmode.blocks._base import ContinuousBlock
from slidingmode.params import param, paramclass
from slidingmode.plants._excitation import PerMachine
from slidingmode.power import (
    PowerCase,
    PowerFlow,
    classical_equilibrium,
    internal_emfs,
    one_axis_equilibrium,
    power_flow,
)
from slidingmode.power import reduced_admittance as _reduced_admittance

__all__ = ["MultiMachine", "MultiMachineParams", "Classical", "ClassicalParams", "one_axis_model",
           "classical_model", "WSCC9_EP1"]

OMEGA_60HZ = 2.0 * math.pi * 60.0

#: The chapter's equilibrium EP1 (δ*, E'_q*) of the WSCC system as printed [ch] (A&F's internal EMFs, rounded)
WSCC9_EP1 = {"delta": (0.0396, 0.3444, 0.2300), "Eq": (1.0566, 1.0502, 1.017)}

# Defaults of the parameter classes: WSCC 9-bus machines (docs: models/multimachine#wscc9) on A&F's prefault network to
# the
# 4 decimals of the table in docs: models/multimachine#reduction; P_m makes EP1 exact on that matrix. Library paths
# (scenarios, one_axis_model)
# always compute the network from the power flow instead.
_WSCC9 = {"H": (23.64, 6.40, 3.01), "D": (0.0, 0.0, 0.0), "T_do": (8.96, 6.00, 5.89),
          "X_d": (0.1460, 0.8958, 1.3125), "X_dp": (0.0608, 0.1198, 0.1813)}
_G9 = np.array([[0.8455, 0.2871, 0.2096], [0.2871, 0.4200, 0.2133], [0.2096, 0.2133, 0.2770]])
_B9 = np.array([[-2.9883, 1.5129, 1.2256], [1.5129, -2.7239, 1.0879], [1.2256, 1.0879, -2.3681]])


def _pe(G: np.ndarray, B: np.ndarray, delta, E) -> np.ndarray:
    V = np.asarray(E) * np.exp(1j * np.asarray(delta))
    return (V * np.conj((G + 1j * B) @ V)).real


_PM9 = _pe(_G9, _B9, WSCC9_EP1["delta"], WSCC9_EP1["Eq"])


@paramclass
class MultiMachineParams:
    """Parameters of the n-machine one-axis model (defaults: WSCC 9-bus at EP1, docs: models/multimachine#wscc9)."""

    omega_s: float = param(OMEGA_60HZ, unit="rad/s", doc="synchronous electrical speed 2π f", gt=0)
    H: np.ndarray = param(_WSCC9["H"], unit="s", doc="inertia constant per machine", shape=("n",), gt=0)
    D: np.ndarray = param(_WSCC9["D"], unit="pu/(rad/s)", doc="damping on ω_i − ω_s", shape=("n",), ge=0)
    P_m: np.ndarray = param(_PM9, unit="pu", doc="mechanical power per machine", shape=("n",))
    T_do: np.ndarray = param(_WSCC9["T_do"], unit="s", doc="d-axis transient open-circuit time constant T'_do",
                             shape=("n",), gt=0)
    X_d: np.ndarray = param(_WSCC9["X_d"], unit="pu", doc="d-axis synchronous reactance", shape=("n",), gt=0)
    X_dp: np.ndarray = param(_WSCC9["X_dp"], unit="pu", doc="d-axis transient reactance X'_d (= X_q, eq. 18.17)",
                             shape=("n",), gt=0)
    G: np.ndarray = param(_G9, unit="pu", doc="reduced network conductance between internal nodes",
                          shape=("n", "n"))
    B: np.ndarray = param(_B9, unit="pu", doc="reduced network susceptance between internal nodes",
                          shape=("n", "n"))

    def _check(self) -> None:
        bad = np.flatnonzero(self.X_dp >= self.X_d)
        if bad.size:
            k = int(bad[0])
            raise ValueError(f"MultiMachineParams: X_dp[{k}]={float(self.X_dp[k])!r} [pu] must be < "
                             f"X_d[{k}]={float(self.X_d[k])!r} [pu]")


@paramclass
class ClassicalParams:
    """Parameters of the n-machine classical (constant-EMF) model (defaults: WSCC 9-bus at EP1)."""

    omega_s: float = param(OMEGA_60HZ, unit="rad/s", doc="synchronous electrical speed 2π f", gt=0)
    H: np.ndarray = param(_WSCC9["H"], unit="s", doc="inertia constant per machine", shape=("n",), gt=0)
    D: np.ndarray = param(_WSCC9["D"], unit="pu/(rad/s)", doc="damping on ω_i − ω_s", shape=("n",), ge=0)
    P_m: np.ndarray = param(_PM9, unit="pu", doc="mechanical power per machine", shape=("n",))
    E: np.ndarray = param(WSCC9_EP1["Eq"], unit="pu", doc="constant internal EMF |E'_i| behind X'_d",
                          shape=("n",), gt=0)
    G: np.ndarray = param(_G9, unit="pu", doc="reduced network conductance between internal nodes",
                          shape=("n", "n"))
    B: np.ndarray = param(_B9, unit="pu", doc="reduced network susceptance between internal nodes",
                          shape=("n", "n"))


# -- kernels -------------------------------------------------------------------------------------------------------

@njit(cache=True, error_model="numpy", inline="always")
def _currents_into(x, p, out, oq, od):
    """I_q,i -> out[oq + i], I_d,i -> out[od + i] for EMFs x[2n + i]∠x[i] (docs: models/multimachine#one-axis).

    I_q,i = G_ii E_i + Σ_(j≠i) E_j [G_ij cos(δ_j − δ_i) − B_ij sin(δ_j − δ_i)],
    I_d,i = −B_ii E_i − Σ_(j≠i) E_j [G_ij sin(δ_j − δ_i) + B_ij cos(δ_j − δ_i)]; one sin/cos per pair i < j.
    """
    n = p.H.shape[0]
    for i in range(n):
        e = x[2 * n + i]
        out[oq + i] = p.G[i, i] * e
        out[od + i] = -p.B[i, i] * e
    for i in range(n):
        e_i = x[2 * n + i]
        for j in range(i + 1, n):
            e_j = x[2 * n + j]
            a = x[j] - x[i]
            c = math.cos(a)
            s = math.sin(a)
            out[oq + i] += e_j * (p.G[i, j] * c - p.B[i, j] * s)
            out[od + i] -= e_j * (p.G[i, j] * s + p.B[i, j] * c)
            out[oq + j] += e_i * (p.G[j, i] * c + p.B[j, i] * s)
            out[od + j] -= e_i * (p.B[j, i] * c - p.G[j, i] * s)


@njit(cache=True, error_model="numpy")
def multimachine_deriv(t, x, u, p, dx):
    """Eq. (18.17), corrected: swing equations and E'_q flux decay of every machine."""
    n = p.H.shape[0]
    _currents_into(x, p, dx, n, 2 * n)  # dx[n:2n] = I_q, dx[2n:3n] = I_d, consumed below
    for i in range(n):
        i_q = dx[n + i]
        i_d = dx[2 * n + i]
        e = x[2 * n + i]
        w = x[n + i] - p.omega_s
        dx[i] = w
        dx[n + i] = p.omega_s / (2.0 * p.H[i]) * (p.P_m[i] - p.D[i] * w - e * i_q)
        dx[2 * n + i] = (u[i] - e - (p.X_d[i] - p.X_dp[i]) * i_d) / p.T_do[i]


@njit(cache=True, error_model="numpy")
def multimachine_output(t, x, u, p, y):
    """Outputs δ, ω, P_e = E'_q I_q, I_d, I_q and V_t = |E'_q − X'_d I_d + j X'_d I_q| (X_q = X'_d)."""
    n = p.H.shape[0]
    _currents_into(x, p, y, 4 * n, 3 * n)
    for i in range(n):
        e = x[2 * n + i]
        i_d = y[3 * n + i]
        i_q = y[4 * n + i]
        vq = e - p.X_dp[i] * i_d
        vd = p.X_dp[i] * i_q
        y[i] = x[i]
        y[n + i] = x[n + i]
        y[2 * n + i] = e * i_q
        y[5 * n + i] = math.sqrt(vq * vq + vd * vd)


@njit(cache=True, error_model="numpy", inline="always")
def _classical_power_into(x, p, out, o):
    """P_e,i = E_i² G_ii + Σ_(j≠i) E_i E_j [G_ij cos(δ_i − δ_j) + B_ij sin(δ_i − δ_j)] -> out[o + i]."""
    n = p.H.shape[0]
    for i in range(n):
        out[o + i] = p.E[i] * p.E[i] * p.G[i, i]
    for i in range(n):
        for j in range(i + 1, n):
            a = x[i] - x[j]
            c = math.cos(a)
            s = math.sin(a)
            ee = p.E[i] * p.E[j]
            out[o + i] += ee * (p.G[i, j] * c + p.B[i, j] * s)
            out[o + j] += ee * (p.G[j, i] * c - p.B[j, i] * s)


@njit(cache=True, error_model="numpy")
def classical_deriv(t, x, u, p, dx):
    """Classical swing equations M_i dω_i/dt = P_m,i − D_i(ω_i − ω_s) − P_e,i (docs: models/multimachine#classical)."""
    n = p.H.shape[0]
    _classical_power_into(x, p, dx, n)
    for i in range(n):
        w = x[n + i] - p.omega_s
        dx[i] = w
        dx[n + i] = p.omega_s / (2.0 * p.H[i]) * (p.P_m[i] - p.D[i] * w - dx[n + i])


@njit(cache=True, error_model="numpy")
def classical_output(t, x, u, p, y):
    """Outputs δ, ω and P_e."""
    n = p.H.shape[0]
    _classical_power_into(x, p, y, 2 * n)
    for i in range(n):
        y[i] = x[i]
        y[n + i] = x[n + i]


# -- blocks --------------------------------------------------------------------------------------------------------

class _OnNetwork(PerMachine, ContinuousBlock):
    """Common part: n from the parameters' shapes, an optional equilibrium state for ``initial_state``."""

    _per_machine: dict[str, str] = {}  # state stem -> unit (states <stem>1..n)
    _port_units: dict[str, str] = {}

    def __init__(self, name: str, params, x_eq=None) -> None:
        self.n = n = self.machines(params)
        self.states = tuple(f"{v}{i + 1}" for v in self._per_machine for i in range(n))
        self.units = self.per_machine_units(self._port_units, self._per_machine)
        if x_eq is not None:
            x_eq = np.array(x_eq, dtype=float)
            if x_eq.shape != (len(self.states),):
                raise ValueError(f"{type(self).__name__} '{name}': x_eq has shape {x_eq.shape}; the block has "
                                 f"{len(self.states)} states {self.states[:3]}...")
        self.x_eq = x_eq
        super().__init__(name, params)


class MultiMachine(_OnNetwork):
    """n machines, one-axis model (eq. 18.17, corrected; X_q = X'_d) on a reduced network G + jB.

    Ports: input ``Efd`` (n) [pu]; outputs ``delta`` (n) [rad], ``omega`` (n)
    [rad/s, absolute], ``Pe`` (n) [pu], ``Id``, ``Iq`` (n) [pu] and ``Vt`` (n)
    [pu]. States ``delta1..n``, ``omega1..n``, ``Eq1..n`` (E'_q,i).

    Parameters
    ----------
    name : str
    params : MultiMachineParams
        The number of machines n is the length of ``H`` (structural: fixed when built).
    x_eq : array_like, optional
        The state :meth:`initial_state` returns (default: the chapter's EP1 for the default 3 machines,
        else δ = 0, ω = ω_s, E'_q = 1).

    Notes
    -----
    .. math::
        \\dot\\delta_i = \\omega_i - \\omega_s,\\quad
        \\dot\\omega_i = \\frac{\\omega_s}{2H_i}\\bigl(P_{mi} - D_i(\\omega_i - \\omega_s) - E'_{qi}I_{qi}\\bigr),\\quad
        T'_{doi}\\dot E'_{qi} = E_{fd,i} - E'_{qi} - (X_{di} - X'_{di})I_{di}

    with :math:`I_{qi} + \\ldots` of docs: models/multimachine#one-axis, i.e. :math:`I = Y_{red}(E'_q e^{j\\delta})`,
    :math:`I_{qi} = \\mathrm{Re}(I_i e^{-j\\delta_i})`, :math:`I_{di} = -\\mathrm{Im}(I_i e^{-j\\delta_i})`.

    Examples
    --------
    >>> plant = MultiMachine("plant")
    >>> plant.n, plant.states[:4], plant.outputs["delta"]
    (3, ('delta1', 'delta2', 'delta3', 'omega1'), 3)
    """

    Params = MultiMachineParams
    deriv = staticmethod(multimachine_deriv)
    output = staticmethod(multimachine_output)
    _per_machine = {"delta": "rad", "omega": "rad/s", "Eq": "pu"}
    _port_units = {"Efd": "pu", "delta": "rad", "omega": "rad/s", "Pe": "pu", "Id": "pu", "Iq": "pu", "Vt": "pu"}

    def __init__(self, name: str, params: MultiMachineParams | None = None, *, x_eq=None) -> None:
        n = self.machines(params)
        self.inputs = {"Efd": n}
        self.outputs = {"delta": n, "omega": n, "Pe": n, "Id": n, "Iq": n, "Vt": n}
        super().__init__(name, params, x_eq)

    def initial_state(self, params: MultiMachineParams) -> np.ndarray:
        if self.x_eq is not None:
            return self.x_eq.copy()
        if self.n == 3:
            return np.concatenate([WSCC9_EP1["delta"], np.full(3, params.omega_s), WSCC9_EP1["Eq"]])
        return np.concatenate([np.zeros(self.n), np.full(self.n, params.omega_s), np.ones(self.n)])

    @classmethod
    def example(cls) -> MultiMachine:
        return cls("mm")


class Classical(_OnNetwork):
    """n machines, classical constant-EMF model on a reduced network (docs: models/multimachine#classical,
    cross-validation).

    Ports: no input; outputs ``delta`` (n) [rad], ``omega`` (n) [rad/s], ``Pe``
    (n) [pu]. States ``delta1..n``, ``omega1..n``.

    Notes
    -----
    .. math::
        \\dot\\delta_i = \\omega_i - \\omega_s,\\quad
        \\frac{2H_i}{\\omega_s}\\dot\\omega_i = P_{mi} - D_i(\\omega_i - \\omega_s)
            - E_i^2 G_{ii} - \\sum_{j\\ne i} E_iE_j\\bigl[G_{ij}\\cos(\\delta_i-\\delta_j)
            + B_{ij}\\sin(\\delta_i-\\delta_j)\\bigr]

    Examples
    --------
    >>> Classical("net").states
    ('delta1', 'delta2', 'delta3', 'omega1', 'omega2', 'omega3')
    """

    Params = ClassicalParams
    deriv = staticmethod(classical_deriv)
    output = staticmethod(classical_output)
    _per_machine = {"delta": "rad", "omega": "rad/s"}
    _port_units = {"delta": "rad", "omega": "rad/s", "Pe": "pu"}

    def __init__(self, name: str, params: ClassicalParams | None = None, *, x_eq=None) -> None:
        n = self.machines(params)
        self.inputs = {}
        self.outputs = {"delta": n, "omega": n, "Pe": n}
        super().__init__(name, params, x_eq)

    def initial_state(self, params: ClassicalParams) -> np.ndarray:
        if self.x_eq is not None:
            return self.x_eq.copy()
        delta = WSCC9_EP1["delta"] if self.n == 3 else np.zeros(self.n)
        return np.concatenate([delta, np.full(self.n, params.omega_s)])

    @classmethod
    def example(cls) -> Classical:
        return cls("classical")


# -- equilibria from the power flow -----------------------------------------------------------------------------------

def one_axis_model(case: PowerCase, Y: np.ndarray | None = None, *, name: str = "plant", delta=None, Eq=None,
                   D=None, pf: PowerFlow | None = None) -> tuple[MultiMachine, np.ndarray, np.ndarray]:
    """The one-axis plant of ``case`` at an exact equilibrium on the network ``Y``: ``(plant, x*, E_fd*)``.

    Parameters
    ----------
    case : PowerCase
        Network and machines (``H``, ``D``, ``X_d``, ``X'_d``, ``T'_do`` are read).
    Y : complex ndarray (n, n), optional
        The reduced network the equilibrium holds on (default: the prefault network of the power flow).
    delta, Eq : array_like, optional
        The equilibrium (δ*, E'_q*) (default: the power flow's internal EMFs, full precision; the
        chapter's rounded EP1 is :data:`WSCC9_EP1`).
    D : array_like, optional
        Damping replacing the machine table's.
    pf : PowerFlow, optional
        The power flow of ``case`` if already solved.

    Returns
    -------
    (MultiMachine, ndarray, ndarray)
        The plant (its ``P_m`` := P_e(x*), docs: models/multimachine#equilibrium), the state x* and E_fd* = E'_q + (X_d
        − X'_d) I_d(x*).

    Examples
    --------
    >>> from slidingmode.power import load_case
    >>> plant, x, efd = one_axis_model(load_case("wscc9"))
    >>> plant.params.P_m.round(5).tolist(), efd.round(4).tolist()
    ([0.71641, 1.63, 0.85], [1.0811, 1.3236, 1.0371])
    """
    pf = power_flow(case) if pf is None and (Y is None or delta is None or Eq is None) else pf
    Y = _reduced_admittance(pf) if Y is None else np.asarray(Y, dtype=complex)
    m = case.machines
    if delta is None or Eq is None:
        E = internal_emfs(pf)
        delta = np.angle(E) if delta is None else delta
        Eq = np.abs(E) if Eq is None else Eq
    delta, Eq = np.asarray(delta, dtype=float), np.asarray(Eq, dtype=float)
    eq = one_axis_equilibrium(Y, delta, Eq, m.X_d, m.X_dp)
    params = MultiMachineParams(omega_s=case.omega_s, H=m.H, D=m.D if D is None else D, P_m=eq["P_m"], T_do=m.T_do,
                                X_d=m.X_d, X_dp=m.X_dp, G=Y.real, B=Y.imag)
    x = np.concatenate([delta, np.full(delta.size, case.omega_s), Eq])
    return MultiMachine(name, params, x_eq=x), x, eq["E_fd"]


def classical_model(case: PowerCase, Y: np.ndarray | None = None, *, name: str = "plant", D=None,
                    pf: PowerFlow | None = None) -> tuple[Classical, np.ndarray]:
    """The classical plant of ``case`` at the power flow's equilibrium on ``Y``: ``(plant, x*)``, P_m := P_e(x*).

    ``pf`` is the power flow of ``case`` if already solved.

    Examples
    --------
    >>> from slidingmode.power import load_case
    >>> plant, x = classical_model(load_case("wscc9"))
    >>> x[:3].round(6).tolist(), plant.params.E.round(6).tolist()
    ([0.039648, 0.344381, 0.229797], [1.056642, 1.050201, 1.016966])
    """
    pf = power_flow(case) if pf is None else pf
    Y = _reduced_admittance(pf) if Y is None else np.asarray(Y, dtype=complex)
    delta, E, Pm = classical_equilibrium(pf, Y)
    m = case.machines
    params = ClassicalParams(omega_s=case.omega_s, H=m.H, D=m.D if D is None else D, P_m=Pm, E=E, G=Y.real,
                             B=Y.imag)
    x = np.concatenate([delta, np.full(delta.size, case.omega_s)])
    return Classical(name, params, x_eq=x), x
