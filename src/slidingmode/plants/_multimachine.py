"""Multi-machine power systems on a reduced network: one-axis (eq. 18.17, corrected) and classical,
docs: models/multimachine#one-axis.

n machines on the network reduced to their internal nodes (loads constant
impedances), Y_red = G + jB held as matrix parameters ``p.G[i, j]``,
``p.B[i, j]`` of declared shape ``("n", "n")``: a fault and its clearing are
:class:`~slidingmode.Event` s that switch ``G`` and ``B``
(:func:`slidingmode.power.fault_sequence` computes the three networks).
Equilibria come from the power flow of the plant's own case
(:func:`one_axis_model`, :func:`classical_model`); the mechanical powers are set
to the electrical powers there (P_m := P_e(x*)), so an undisturbed run does not
drift. A plant built from parameters alone needs its equilibrium ``x_eq`` (it is
checked); only the class defaults (the WSCC 9-bus system at EP1) come with
their own. No plant falls back on another system's state.

The machine fields (``H``, ``D``, ``X_d``, ``X_dp``, ``T_do``) take their unit,
doc and bound from the one machine schema,
:data:`slidingmode.power.MACHINE_FIELDS`, that the case files and
:class:`~slidingmode.power.MachineTable` read.

The network currents are accumulated over machine pairs (one sine and cosine
per pair, n(n−1)/2 per evaluation) directly in the output arrays, so the
kernels allocate nothing for any n.
"""

from __future__ import annotations

import math

import numpy as np

from slidingmode._jit import njit
from slidingmode.blocks._base import ContinuousBlock
from slidingmode.params import check_order, param, paramclass
from slidingmode.plants._excitation import PerMachine
from slidingmode.power import (
    MACHINE_FIELDS,
    PowerCase,
    PowerFlow,
    classical_equilibrium,
    electrical_power,
    internal_emfs,
    one_axis_equilibrium,
    power_flow,
)
from slidingmode.power import reduced_admittance as _reduced_admittance

__all__ = ["MultiMachine", "MultiMachineParams", "Classical", "ClassicalParams", "one_axis_model",
           "classical_model", "WSCC9_EP1", "EQUILIBRIUM_TOL"]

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
_SCHEMA = {f.name: f for f in MACHINE_FIELDS}

#: |P_m − P_e(x_eq)| [pu] and |ω − ω_s| [rad/s] up to which a given ``x_eq`` counts as an equilibrium (the
#: power-flow equilibria hold to about 1e-14)
EQUILIBRIUM_TOL = 1e-8


def _machine(name: str, default, *, note: str = ""):
    """A per-machine parameter field with the unit, doc and bound of :data:`MACHINE_FIELDS` entry ``name``."""
    f = _SCHEMA[name]
    return param(default, unit=f.unit, doc=f.doc + note, shape=("n",), **f.bound)


@paramclass
class MultiMachineParams:
    """Parameters of the n-machine one-axis model (defaults: WSCC 9-bus at EP1, docs: models/multimachine#wscc9).

    ``H``, ``D``, ``T_do``, ``X_d`` and ``X_dp`` follow the machine schema
    :data:`slidingmode.power.MACHINE_FIELDS` (unit, doc, bound).
    """

    omega_s: float = param(OMEGA_60HZ, unit="rad/s", doc="synchronous electrical speed 2π f", gt=0)
    H: np.ndarray = _machine("H", _WSCC9["H"])
    D: np.ndarray = _machine("D", _WSCC9["D"])
    P_m: np.ndarray = param(_PM9, unit="pu", doc="mechanical power per machine", shape=("n",))
    T_do: np.ndarray = _machine("T_do", _WSCC9["T_do"])
    X_d: np.ndarray = _machine("X_d", _WSCC9["X_d"])
    X_dp: np.ndarray = _machine("X_dp", _WSCC9["X_dp"], note=" (= X_q, eq. 18.17)")
    G: np.ndarray = param(_G9, unit="pu", doc="reduced network conductance between internal nodes",
                          shape=("n", "n"))
    B: np.ndarray = param(_B9, unit="pu", doc="reduced network susceptance between internal nodes",
                          shape=("n", "n"))

    def _check(self) -> None:
        check_order("MultiMachineParams", self, ("X_dp", "X_d"), "pu")


@paramclass
class ClassicalParams:
    """Parameters of the n-machine classical (constant-EMF) model (defaults: WSCC 9-bus at EP1).

    ``H`` and ``D`` follow the machine schema :data:`slidingmode.power.MACHINE_FIELDS`.
    """

    omega_s: float = param(OMEGA_60HZ, unit="rad/s", doc="synchronous electrical speed 2π f", gt=0)
    H: np.ndarray = _machine("H", _WSCC9["H"])
    D: np.ndarray = _machine("D", _WSCC9["D"])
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
    """Common part: n from the parameters' shapes and the equilibrium ``x_eq`` that ``initial_state`` returns.

    ``x_eq`` is required unless the parameters are the class defaults (whose equilibrium, the chapter's EP1,
    comes with them), and it must be an equilibrium of the parameters: ω_i = ω_s and P_m,i = P_e,i(x_eq) within
    :data:`EQUILIBRIUM_TOL`. A state to start from elsewhere is an initial state of ``simulate``, not ``x_eq``.
    """

    _per_machine: dict[str, str] = {}  # state stem -> unit (states <stem>1..n)
    _port_units: dict[str, str] = {}

    def __init__(self, name: str, params, x_eq=None) -> None:
        self.n = n = self.machines(params)
        self.states = tuple(f"{v}{i + 1}" for v in self._per_machine for i in range(n))
        self.units = self.per_machine_units(self._port_units, self._per_machine)
        super().__init__(name, params)
        who = f"{type(self).__name__} '{name}'"
        if x_eq is None:
            if self.params != self.Params():
                layout = ", ".join(f"{stem}1..{n} [{unit}]" for stem, unit in self._per_machine.items())
                raise ValueError(f"{who}: no equilibrium for these parameters: pass x_eq= (the state at rest, "
                                 f"{layout}) or build the plant from its network with {self._builder}(case), "
                                 "which starts it from the case's power-flow equilibrium (only the class defaults, "
                                 "the WSCC 9-bus system at EP1, come with their own)")
            x_eq = self._default_equilibrium()
        x_eq = np.array(x_eq, dtype=float)
        if x_eq.shape != (len(self.states),):
            raise ValueError(f"{who}: x_eq has shape {x_eq.shape}; the block has "
                             f"{len(self.states)} states {self.states[:3]}...")
        self._check_equilibrium(who, x_eq)
        x_eq.setflags(write=False)
        self.x_eq = x_eq

    def _default_equilibrium(self) -> np.ndarray:
        raise NotImplementedError

    def _electrical_power(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _check_equilibrium(self, who: str, x: np.ndarray) -> None:
        n, P = self.n, self.params
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{who}: x_eq must be finite, got {x.tolist()}")
        dw = np.abs(x[n:2 * n] - P.omega_s)
        if np.max(dw) > EQUILIBRIUM_TOL:
            k = int(np.argmax(dw))
            raise ValueError(f"{who}: x_eq is no equilibrium: omega{k + 1}={float(x[n + k])!r} [rad/s] must equal "
                             f"omega_s={P.omega_s!r} [rad/s] (start elsewhere through simulate's initial state)")
        miss = np.abs(P.P_m - self._electrical_power(x))
        if np.max(miss) > EQUILIBRIUM_TOL:
            k = int(np.argmax(miss))
            raise ValueError(f"{who}: x_eq is no equilibrium of the parameters: |P_m - P_e| = {float(miss[k]):.3g} "
                             f"[pu] at machine {k + 1} (tolerance {EQUILIBRIUM_TOL:g} pu); G, B and P_m must be the "
                             f"network and powers x_eq was solved on ({self._builder}(case) computes both)")

    def initial_state(self, params) -> np.ndarray:
        """The equilibrium ``x_eq`` (also for other parameter values of a batch: they start from it)."""
        return self.x_eq.copy()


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
        The equilibrium (δ*, ω_s, E'_q*) :meth:`initial_state` returns, checked against ``params``
        (ω = ω_s, P_m = P_e within :data:`EQUILIBRIUM_TOL`). Required unless ``params`` are the class
        defaults (the WSCC 9-bus system, whose equilibrium is the chapter's EP1); :func:`one_axis_model`
        builds a case's plant at its power-flow equilibrium.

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

    _builder = "one_axis_model"

    def _default_equilibrium(self) -> np.ndarray:
        return np.concatenate([WSCC9_EP1["delta"], np.full(3, self.params.omega_s), WSCC9_EP1["Eq"]])

    def _electrical_power(self, x: np.ndarray) -> np.ndarray:
        n, P = self.n, self.params
        return electrical_power(P.G + 1j * P.B, x[:n], x[2 * n:3 * n])  # E'_q I_q, the kernels' P_e

    @classmethod
    def example(cls) -> MultiMachine:
        return cls("mm")


class Classical(_OnNetwork):
    """n machines, classical constant-EMF model on a reduced network (docs: models/multimachine#classical,
    cross-validation).

    Ports: no input; outputs ``delta`` (n) [rad], ``omega`` (n) [rad/s], ``Pe``
    (n) [pu]. States ``delta1..n``, ``omega1..n``.

    Parameters
    ----------
    name : str
    params : ClassicalParams
        The number of machines n is the length of ``H``.
    x_eq : array_like, optional
        The equilibrium (δ*, ω_s) :meth:`initial_state` returns, checked against ``params`` (ω = ω_s,
        P_m = P_e within :data:`EQUILIBRIUM_TOL`). Required unless ``params`` are the class defaults (the
        WSCC 9-bus system at EP1); :func:`classical_model` builds a case's plant at its power-flow equilibrium.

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
    >>> two = ClassicalParams(H=[5.0, 5.0], D=[0, 0], P_m=[0.5, -0.5], E=[1.0, 1.0], G=np.zeros((2, 2)),
    ...                       B=np.array([[-2.0, 2.0], [2.0, -2.0]]))
    >>> Classical("net", two)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: Classical 'net': no equilibrium for these parameters: pass x_eq= (the state at rest, ...
    >>> w = 2 * np.pi * 60  # at rest: P_e,1 = 2 sin(δ_1 − δ_2) = 0.5
    >>> Classical("net", two, x_eq=[np.arcsin(0.25), 0.0, w, w]).x_eq[:2].round(6).tolist()
    [0.25268, 0.0]
    >>> Classical("net", two, x_eq=[0.3, 0.0, w, w])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: Classical 'net': x_eq is no equilibrium of the parameters: |P_m - P_e| = 0.091 [pu] at machine 1 ...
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

    _builder = "classical_model"

    def _default_equilibrium(self) -> np.ndarray:
        return np.concatenate([WSCC9_EP1["delta"], np.full(3, self.params.omega_s)])

    def _electrical_power(self, x: np.ndarray) -> np.ndarray:
        P = self.params
        return electrical_power(P.G + 1j * P.B, x[:self.n], P.E)

    @classmethod
    def example(cls) -> Classical:
        return cls("classical")


# -- equilibria from the power flow -----------------------------------------------------------------------------------

def _network_of(who: str, case: PowerCase, pf: PowerFlow | None, needed: bool) -> PowerFlow | None:
    """The power flow the plant of ``case`` starts from: ``pf`` if it is ``case``'s, else solved (when needed)."""
    if not isinstance(case, PowerCase):
        raise TypeError(f"{who}: case must be a PowerCase (slidingmode.power.load_case or case_from_ppc), "
                        f"got {type(case).__name__}")
    if pf is None:
        return power_flow(case) if needed else None
    if not isinstance(pf, PowerFlow):
        raise TypeError(f"{who}: pf must be a PowerFlow (slidingmode.power.power_flow(case)), got {type(pf).__name__}")
    c = pf.case
    same = c is case or (c.base_MVA == case.base_MVA and all(
        getattr(c, k).shape == getattr(case, k).shape and np.array_equal(getattr(c, k), getattr(case, k))
        for k in ("bus", "branch", "gen")) and c.machines.to_dict() == case.machines.to_dict())
    if not same:
        raise ValueError(f"{who}: pf is the power flow of {c!r}, not of case {case!r}; pass the case's own "
                         "power flow (or none, and it is solved)")
    return pf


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
    pf = _network_of("one_axis_model", case, pf, Y is None or delta is None or Eq is None)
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
    pf = _network_of("classical_model", case, pf, True)
    Y = _reduced_admittance(pf) if Y is None else np.asarray(Y, dtype=complex)
    delta, E, Pm = classical_equilibrium(pf, Y)
    m = case.machines
    params = ClassicalParams(omega_s=case.omega_s, H=m.H, D=m.D if D is None else D, P_m=Pm, E=E, G=Y.real,
                             B=Y.imag)
    x = np.concatenate([delta, np.full(delta.size, case.omega_s)])
    return Classical(name, params, x_eq=x), x
