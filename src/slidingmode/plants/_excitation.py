"""Excitation equipment as explicit blocks: field ceiling, exciter lag, static AVR with a PSS
(docs: models/limitations#item-2).

The chapter's excitation laws are bang-bang in E_fd (±20 pu about E_fd* on
the SMIB), which no exciter follows. These blocks put the physical limits in
the diagram, between the controller and the machine, where they are seen
and recorded (every effect is a block, never a clip inside a plant), and give the baseline a power engineer compares
against:

- :class:`FieldCeiling`: E_fd clipped to [E_min, E_max] per machine (the
  exciter's ceiling voltages, V_RMIN/V_RMAX of an IEEE ST1A);
- :class:`ExciterLag`: T_E dE_fd/dt = u − E_fd per machine (an exciter time
  constant; raises the relative degree from E_fd command to δ to 4);
- :class:`AVRPSS`: a static (thyristor) exciter of IEEE ST1A structure,
  E_fd = E_fd0 + K_A (V_ref − V_m + V_s), with a voltage transducer
  T_R and a PSS1A-style stabilizer on the speed deviation (gain, washout,
  two lead-lags). Without transient gain reduction, T_A = 0 (add an
  :class:`ExciterLag` for one) and without the PSS output limit (the
  ceiling block bounds E_fd) [lit: IEEE Std 421.5-2016 §7.8 (ST1A) and
  §9.2 (PSS1A); the structure and typical values K_A = 200, T_R = 0.02 s,
  T_w = 1.4 s are Kundur, *Power System Stability and Control*, 1994,
  Examples 12.4 and 13.2]. Its tuning at an operating point is in
  :mod:`slidingmode.scenarios._power` (phase compensation by the
  linearized model, documented there).
"""

from __future__ import annotations

import numpy as np

from slidingmode._jit import njit
from slidingmode.blocks._base import ContinuousBlock, StaticBlock
from slidingmode.params import check_order, dims_of, param, paramclass

__all__ = ["FieldCeiling", "FieldCeilingParams", "ExciterLag", "ExciterLagParams", "AVRPSS", "AVRPSSParams"]


class PerMachine:
    """Blocks with one entry per machine: n from the parameters' shapes (dimension ``"n"``), fixed when built."""

    def machines(self, params) -> int:
        """The number of machines the parameters (or the class defaults) describe."""
        return dims_of(params if params is not None else self.Params())["n"]

    @property
    def dims(self) -> dict[str, str]:
        """Every output with one entry per machine shares the ``machine`` axis (1..n) in results."""
        return {port: "machine" for port, w in self.outputs.items() if w == self.n}

    def per_machine_units(self, ports: dict[str, str], states: dict[str, str]) -> dict[str, str]:
        """``units`` of the block: ``ports`` and, for each ``{stem: unit}`` of ``states``, ``x.<stem><i>``, i = 1..n."""
        return {**ports, **{f"x.{stem}{i + 1}": unit for stem, unit in states.items() for i in range(self.n)}}

    def check_params(self, params) -> None:
        n = dims_of(params)["n"]
        if n != self.n:
            raise ValueError(f"{type(self).__name__} '{self.name}': parameters for {n} machines; the block was "
                             f"built for {self.n} (build a new block to change the number of machines)")


@paramclass
class FieldCeilingParams:
    """Ceiling voltages per machine (defaults: one machine, ±6 pu)."""

    E_min: np.ndarray = param([-6.0], unit="pu", doc="lowest field voltage (V_RMIN)", shape=("n",))
    E_max: np.ndarray = param([6.0], unit="pu", doc="highest field voltage (V_RMAX)", shape=("n",))

    def _check(self) -> None:
        check_order("FieldCeilingParams", self, ("E_min", "E_max"), "pu")


@njit(cache=True, error_model="numpy")
def field_ceiling_output(t, u, p, y):
    for j in range(y.shape[0]):
        y[j] = min(p.E_max[j], max(p.E_min[j], u[j]))


class FieldCeiling(PerMachine, StaticBlock):
    """E_fd,i = min(E_max,i, max(E_min,i, u_i)): the exciters' ceiling, one entry per machine.

    Ports: input ``u`` (n) [pu], output ``Efd`` (n) [pu].

    Examples
    --------
    >>> ceil = FieldCeiling("ceil", FieldCeilingParams(E_min=[-3.9, 0.0], E_max=[6.3, 5.0]))
    >>> y = np.zeros(2)
    >>> field_ceiling_output(0.0, np.array([9.0, -1.0]), ceil.kernel_params(), y); y.tolist()
    [6.3, 0.0]
    """

    Params = FieldCeilingParams
    output = staticmethod(field_ceiling_output)

    def __init__(self, name: str, params: FieldCeilingParams | None = None) -> None:
        self.n = self.machines(params)
        self.inputs, self.outputs = {"u": self.n}, {"Efd": self.n}
        self.units = {"u": "pu", "Efd": "pu"}
        super().__init__(name, params)

    @classmethod
    def example(cls) -> FieldCeiling:
        return cls("ceil", FieldCeilingParams(E_min=[-0.2, 0.0], E_max=[0.2, 0.1]))


@paramclass
class ExciterLagParams:
    """Exciter time constants (default: one machine, 50 ms)."""

    T_E: np.ndarray = param([0.05], unit="s", doc="exciter time constant", shape=("n",), gt=0)


@njit(cache=True, error_model="numpy")
def exciter_lag_deriv(t, x, u, p, dx):
    for j in range(x.shape[0]):
        dx[j] = (u[j] - x[j]) / p.T_E[j]


@njit(cache=True, error_model="numpy")
def exciter_lag_output(t, x, u, p, y):
    for j in range(x.shape[0]):
        y[j] = x[j]


class ExciterLag(PerMachine, ContinuousBlock):
    """First-order exciter T_E,i dE_fd,i/dt = u_i − E_fd,i per machine (docs: models/limitations#item-2).

    Ports: input ``u`` (n) [pu] (the commanded field voltage), output ``Efd`` (n) [pu].
    States ``Efd1..n``; :meth:`initial_state` is ``x_eq`` (the equilibrium field voltages) if given.

    Examples
    --------
    >>> ExciterLag("lag", ExciterLagParams(T_E=[0.05, 0.05]), x_eq=[1.08, 1.32]).states
    ('Efd1', 'Efd2')
    """

    Params = ExciterLagParams
    deriv = staticmethod(exciter_lag_deriv)
    output = staticmethod(exciter_lag_output)

    def __init__(self, name: str, params: ExciterLagParams | None = None, *, x_eq=None) -> None:
        self.n = self.machines(params)
        self.inputs, self.outputs = {"u": self.n}, {"Efd": self.n}
        self.states = tuple(f"Efd{i + 1}" for i in range(self.n))
        self.units = self.per_machine_units({"u": "pu", "Efd": "pu"}, {"Efd": "pu"})
        self.x_eq = None if x_eq is None else np.array(x_eq, dtype=float).reshape(self.n)
        super().__init__(name, params)

    def initial_state(self, params: ExciterLagParams) -> np.ndarray:
        return np.zeros(self.n) if self.x_eq is None else self.x_eq.copy()

    @classmethod
    def example(cls) -> ExciterLag:
        return cls("lag", ExciterLagParams(T_E=[0.05, 0.1]), x_eq=[1.0, 1.2])


@paramclass
class AVRPSSParams:
    """Static exciter (ST1A structure) with a PSS1A-style stabilizer, per machine (defaults: one machine).

    Defaults are Kundur's Example 12.4/13.2 structure values (K_A = 200, T_R = 0.02 s, T_w = 1.4 s); the
    stabilizer gain and lead-lags must be tuned at the operating point (:mod:`slidingmode.scenarios._power`).
    """

    omega_s: float = param(377.0, unit="rad/s", doc="synchronous speed (the PSS reads (ω − ω_s)/ω_s)", gt=0)
    K_A: np.ndarray = param([200.0], unit="pu/pu", doc="exciter gain", shape=("n",), ge=0)
    T_R: np.ndarray = param([0.02], unit="s", doc="terminal-voltage transducer time constant", shape=("n",), gt=0)
    V_ref: np.ndarray = param([1.0], unit="pu", doc="voltage reference (the operating point's V_t)", shape=("n",))
    E_fd0: np.ndarray = param([1.0], unit="pu", doc="field voltage at V_m = V_ref, V_s = 0 (E_fd*)", shape=("n",))
    K_s: np.ndarray = param([0.0], unit="pu/pu", doc="stabilizer gain on the speed deviation in pu", shape=("n",),
                            ge=0)
    T_w: np.ndarray = param([1.4], unit="s", doc="stabilizer washout time constant", shape=("n",), gt=0)
    T_1: np.ndarray = param([0.15], unit="s", doc="first lead time constant", shape=("n",), gt=0)
    T_2: np.ndarray = param([0.03], unit="s", doc="first lag time constant", shape=("n",), gt=0)
    T_3: np.ndarray = param([0.15], unit="s", doc="second lead time constant", shape=("n",), gt=0)
    T_4: np.ndarray = param([0.03], unit="s", doc="second lag time constant", shape=("n",), gt=0)


@njit(cache=True, error_model="numpy", inline="always")
def _pss(x, u, p, n, i):
    """(y_w, y_1, V_s) of machine i: washout of K_s Δω_pu, then the two lead-lags."""
    yw = p.K_s[i] * (u[n + i] - p.omega_s) / p.omega_s - x[n + i]
    y1 = x[2 * n + i] + p.T_1[i] / p.T_2[i] * (yw - x[2 * n + i])
    vs = x[3 * n + i] + p.T_3[i] / p.T_4[i] * (y1 - x[3 * n + i])
    return yw, y1, vs


@njit(cache=True, error_model="numpy")
def avr_pss_deriv(t, x, u, p, dx):
    """T_R dV_m/dt = V_t − V_m; T_w dx_w/dt = y_w; T_2 dx_1/dt = y_w − x_1; T_4 dx_2/dt = y_1 − x_2."""
    n = p.K_A.shape[0]
    for i in range(n):
        yw, y1, vs = _pss(x, u, p, n, i)
        dx[i] = (u[i] - x[i]) / p.T_R[i]
        dx[n + i] = yw / p.T_w[i]
        dx[2 * n + i] = (yw - x[2 * n + i]) / p.T_2[i]
        dx[3 * n + i] = (y1 - x[3 * n + i]) / p.T_4[i]


@njit(cache=True, error_model="numpy")
def avr_pss_output(t, x, u, p, y):
    """E_fd = E_fd0 + K_A (V_ref − V_m + V_s) and V_s."""
    n = p.K_A.shape[0]
    for i in range(n):
        vs = _pss(x, u, p, n, i)[2]
        y[i] = p.E_fd0[i] + p.K_A[i] * (p.V_ref[i] - x[i] + vs)
        y[n + i] = vs


class AVRPSS(PerMachine, ContinuousBlock):
    """Static exciter with voltage transducer and a speed-input lead-lag stabilizer, one per machine.

    Ports: inputs ``Vt`` (n) [pu] and ``omega`` (n) [rad/s, absolute]; outputs
    ``Efd`` (n) [pu] (unlimited: put a :class:`FieldCeiling` after it) and
    ``Vs`` (n) [pu] (the stabilizer signal). States ``Vm1..n`` (measured
    voltage), ``w1..n`` (washout), ``l1_1..n``, ``l2_1..n`` (lead-lags).

    Notes
    -----
    .. math::
        E_{fd} = E_{fd0} + K_A (V_{ref} - V_m + V_s),\\quad T_R\\dot V_m = V_t - V_m,\\quad
        V_s = K_s \\frac{sT_w}{1 + sT_w}\\frac{1 + sT_1}{1 + sT_2}\\frac{1 + sT_3}{1 + sT_4}
            \\frac{\\omega - \\omega_s}{\\omega_s}

    The output reads the speed input directly (the lead-lags' high-frequency gain), so the block has
    feedthrough; the machine's outputs depend on its state only, so no algebraic loop arises.

    Examples
    --------
    >>> avr = AVRPSS("avr", AVRPSSParams(V_ref=[1.198], E_fd0=[2.0758]))
    >>> avr.states, avr.initial_state(avr.params).tolist()
    (('Vm1', 'w1', 'l1_1', 'l2_1'), [1.198, 0.0, 0.0, 0.0])
    """

    Params = AVRPSSParams
    deriv = staticmethod(avr_pss_deriv)
    output = staticmethod(avr_pss_output)
    feedthrough = True

    def __init__(self, name: str, params: AVRPSSParams | None = None) -> None:
        self.n = self.machines(params)
        n = self.n
        self.inputs = {"Vt": n, "omega": n}
        self.outputs = {"Efd": n, "Vs": n}
        self.states = tuple(f"{v}{i + 1}" for v in ("Vm", "w", "l1_", "l2_") for i in range(n))
        self.units = self.per_machine_units({"Vt": "pu", "omega": "rad/s", "Efd": "pu", "Vs": "pu"},
                                            {"Vm": "pu", "w": "pu", "l1_": "pu", "l2_": "pu"})
        super().__init__(name, params)

    def initial_state(self, params: AVRPSSParams) -> np.ndarray:
        """The equilibrium: V_m = V_ref, washout and lead-lags at rest."""
        return np.concatenate([params.V_ref, np.zeros(3 * self.n)])

    @classmethod
    def example(cls) -> AVRPSS:
        return cls("avr", AVRPSSParams(V_ref=[1.0, 1.02], E_fd0=[1.1, 1.3], K_A=[200.0, 100.0], K_s=[10.0, 5.0],
                                       T_R=[0.02, 0.02], T_w=[1.4, 10.0], T_1=[0.15, 0.2], T_2=[0.03, 0.05],
                                       T_3=[0.15, 0.2], T_4=[0.03, 0.05], omega_s=377.0))
