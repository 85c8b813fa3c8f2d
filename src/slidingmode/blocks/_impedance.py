"""Impedance controllers of bilateral teleoperation: master (18.30), slave 2-SMC (18.33-18.36), PD baseline.

Sampled blocks with feedthrough (docs: models/conventions#sampled-data): at t_k each reads its measurements, the
observers'
estimates produced from the same samples and the channel's delayed messages, and writes ``u``
(held until the next instant). Kernels: :mod:`slidingmode.algorithms._impedance`.

Each controller carries the model it needs as its own parameters (a law sees only its input signals,
never a plant object): the slave law knows
the slave's nominal ``M_s``, ``C_s`` and the master's *target* impedance ``M̄_m, C̄_m, K̄_m, K_f``
(docs: models/limitations#item-8: delay independence rests on that and on receiving ``f_h^d``), never the plants.
"""

from __future__ import annotations

from slidingmode.algorithms._impedance import (
    master_impedance_update,
    slave_impedance_acc_update,
    slave_impedance_update,
    slave_pd_update,
)
from slidingmode.blocks._base import DiscreteBlock
from slidingmode.params import param, param_like, paramclass

__all__ = ["MasterImpedance", "MasterImpedanceParams", "SlaveImpedanceSMC", "SlaveImpedanceSMCParams",
           "SlavePD", "SlavePDParams"]


# --------------------------------------------------------------------------- master
@paramclass
class MasterImpedanceParams:
    """Master model and target impedance of eq. (18.30) (the chapter's values, docs: models/teleoperation#master)."""

    M_m: float = param(1.9, unit="kg", doc="master mass (the controller's model)", gt=0)
    C_m: float = param(0.9, unit="N·s/m", doc="master viscous friction (the controller's model)", ge=0)
    Mbar_m: float = param(1.8641, unit="kg", doc="target inertia M̄_m", gt=0)
    Cbar_m: float = param(1.5, unit="N·s/m", doc="target damping C̄_m", ge=0)
    Kbar_m: float = param(0.01, unit="N/m", doc="target stiffness K̄_m", ge=0)
    K_f: float = param(0.9, unit="-", doc="force scale K_f on the reflected force f_e^d", ge=0)


class MasterImpedance(DiscreteBlock):
    """Master impedance control, eq. (18.30): ``M̄_m ẍ_m + C̄_m ẋ_m + K̄_m x_m = f_h − K_f f_e^d`` (18.31).

    ``u_m = −f_h + C_m v̂_m + (M_m/M̄_m)(f_h − K_f f_e^d − C̄_m v̂_m − K̄_m x_m)``.

    Ports: inputs ``x`` (measured x_m [m]), ``v`` (v̂_m [m/s], the master observer's velocity),
    ``f_h`` (the measured operator force [N]), ``f_e_d`` (the environment force received from the
    slave, f_e(t − T_2) [N]); output ``u`` (u_m [N]). No state. Kernel parameters: the fields of
    :class:`MasterImpedanceParams` (``p.M_m``, ``p.Mbar_m``, ...).

    Examples
    --------
    >>> MasterImpedance("ctrl", sample_period=1e-4).inputs
    {'x': 1, 'v': 1, 'f_h': 1, 'f_e_d': 1}
    """

    Params = MasterImpedanceParams
    units = {"x": "m", "v": "m/s", "f_h": "N", "f_e_d": "N", "u": "N"}
    kernels = {None: master_impedance_update}
    feedthrough = True

    def __init__(self, name: str, params: MasterImpedanceParams | None = None, *, sample_period: float) -> None:
        self.inputs = {"x": 1, "v": 1, "f_h": 1, "f_e_d": 1}
        self.outputs = {"u": 1}
        self.states = ()
        super().__init__(name, params, sample_period=sample_period)

    @classmethod
    def example(cls) -> MasterImpedance:
        return cls("master_ctrl", sample_period=1e-4)


# --------------------------------------------------------------------------- slave 2-SMC
@paramclass
class SlaveImpedanceSMCParams:
    """Parameters of the slave's second-order sliding-mode impedance control (docs: models/teleoperation#slave [ch]).

    ``Cbar_s = 0.5`` (the chapter prints "0.1 0.5"; 0.1 is a variant). The last four fields are the
    master's target impedance, which the slave must know (they are the master controller's values).

    Examples
    --------
    >>> SlaveImpedanceSMCParams(K_g=-1.0)
    Traceback (most recent call last):
    ...
    ValueError: SlaveImpedanceSMCParams.K_g=-1.0 [N·s/m] must be > 0
    """

    M_s: float = param(7.0, unit="kg", doc="slave mass (the controller's model)", gt=0)
    C_s: float = param(0.9, unit="N·s/m", doc="slave viscous friction (the controller's model)", ge=0)
    Mbar_s: float = param(0.3, unit="kg", doc="slave target inertia M̄_s", gt=0)
    Cbar_s: float = param(0.5, unit="N·s/m", doc="slave target damping C̄_s", ge=0)
    Kbar_s: float = param(15.0, unit="N/m", doc="slave target stiffness K̄_s", ge=0)
    K_p: float = param(1.0, unit="-", doc="position scale K_p (the slave tracks K_p x_m^d)")
    K_g: float = param(500.0, unit="N·s/m", doc="gain K_g on the extended error Ω (M_s Ω̇ = −K_g Ω)", gt=0)
    K_i: float = param(0.1, unit="N/s", doc="sliding gain K_i on ∫sign I_e (I_e → 0 at rate K_i)", gt=0)
    # the master's target impedance, as the master controller declares it
    Mbar_m: float = param_like(MasterImpedanceParams, "Mbar_m", doc="the master's target inertia M̄_m")
    Cbar_m: float = param_like(MasterImpedanceParams, "Cbar_m", doc="the master's target damping C̄_m")
    Kbar_m: float = param_like(MasterImpedanceParams, "Kbar_m", doc="the master's target stiffness K̄_m")
    K_f: float = param_like(MasterImpedanceParams, "K_f", doc="the master's force scale K_f")


class SlaveImpedanceSMC(DiscreteBlock):
    """Slave second-order sliding-mode impedance control, eqs. (18.32)-(18.36) as corrected
    (docs: models/teleoperation#slave).

    With ``x̃ = x_s − K_p x_m^d`` (and its estimated derivatives), the law (18.36) makes
    ``M_s Ω̇ = −K_g Ω`` for the extended error Ω (18.35); on Ω ≡ 0 the impedance error
    ``I_e`` (18.33) reaches zero in finite time through ``K_i ∫sign I_e``, so the slave realises
    the target impedance ``M̄_s x̃̈ + C̄_s x̃̇ + K̄_s x̃ = −f_e`` (18.32) whatever the delay: the
    delayed master acceleration is rebuilt from the delayed 18.31 with the received ``f_h^d`` and
    the echoed ``f_e^dd = f_e(t − T_1 − T_2)``.

    Ports (inputs, width 1 each): ``x`` (measured x_s [m]), ``v``, ``a`` (the slave observer's v̂_s
    [m/s], â_s [m/s²]), ``f_e`` (measured environment force [N]); from the channel ``x_m_d``,
    ``v_m_d``, ``a_m_d``, ``f_h_d``, ``f_e_dd``. Outputs ``u`` (u_s [N]), ``I_e`` [N] and
    ``Omega`` [m/s] (for inspection). States ``S1`` [N·s], ``S2`` [s], ``S3`` [s²], the integrals
    of (18.35), advanced after ``u`` (docs: models/teleoperation#slave).

    Parameters
    ----------
    name : str
    params : SlaveImpedanceSMCParams, optional
    sample_period : float
        Sample period [s] (the chapter's simulations: 1e-4 s, every block at the same rate).
    law : {"model", "acceleration"}
        The feed-forward of the delayed master acceleration: from the delayed target impedance
        (18.31) (default), or the variant ``M_s K_p â_m^d`` (the master observer's estimate).
    discretization : {"euler"}
        The integrals S1, S2, S3 advance by explicit Euler.

    Examples
    --------
    >>> c = SlaveImpedanceSMC("ctrl", sample_period=1e-4)
    >>> list(c.inputs), list(c.outputs), c.states
    (['x', 'v', 'a', 'f_e', 'x_m_d', 'v_m_d', 'a_m_d', 'f_h_d', 'f_e_dd'], ['u', 'I_e', 'Omega'], ('S1', 'S2', 'S3'))
    """

    Params = SlaveImpedanceSMCParams
    units = {"x": "m", "v": "m/s", "a": "m/s²", "f_e": "N", "x_m_d": "m", "v_m_d": "m/s", "a_m_d": "m/s²",
             "f_h_d": "N", "f_e_dd": "N", "u": "N", "I_e": "N", "Omega": "m/s", "x.S1": "N·s", "x.S2": "s",
             "x.S3": "s²"}
    kernels = {("model", "euler"): slave_impedance_update, ("acceleration", "euler"): slave_impedance_acc_update}
    feedthrough = True

    def __init__(self, name: str, params: SlaveImpedanceSMCParams | None = None, *, sample_period: float,
                 law: str | None = None, discretization: str | None = None) -> None:
        self.inputs = {k: 1 for k in ("x", "v", "a", "f_e", "x_m_d", "v_m_d", "a_m_d", "f_h_d", "f_e_dd")}
        self.outputs = {"u": 1, "I_e": 1, "Omega": 1}
        self.states = ("S1", "S2", "S3")
        super().__init__(name, params, sample_period=sample_period, law=law, discretization=discretization)

    def label(self) -> str:
        return f"SlaveImpedanceSMC({self.law} feed-forward)"

    @classmethod
    def example(cls) -> SlaveImpedanceSMC:
        return cls("slave_ctrl", sample_period=1e-4)


# --------------------------------------------------------------------------- PD baseline
@paramclass
class SlavePDParams:
    """The delayed-position PD slave of docs: models/teleoperation#pd (the ``teleop-pd`` baseline)."""

    k_p: float = param(200.0, unit="N/m", doc="position gain", ge=0)
    k_d: float = param(40.0, unit="N·s/m", doc="velocity gain", ge=0)
    K_p: float = param(1.0, unit="-", doc="position scale K_p (the slave tracks K_p x_m^d)")
    C_s: float = param(0.9, unit="N·s/m", doc="slave viscous friction (compensated)", ge=0)


class SlavePD(DiscreteBlock):
    """Baseline slave: ``u_s = k_p (K_p x_m^d − x_s) + k_d (K_p v̂_m^d − v̂_s) + C_s v̂_s``
    (docs: models/teleoperation#pd).

    Ports: inputs ``x`` (measured x_s [m]), ``v`` (v̂_s [m/s]), ``x_m_d`` [m], ``v_m_d`` [m/s]
    (from the channel); output ``u`` (u_s [N]). No state.

    Examples
    --------
    >>> SlavePD("ctrl", sample_period=1e-4).inputs
    {'x': 1, 'v': 1, 'x_m_d': 1, 'v_m_d': 1}
    """

    Params = SlavePDParams
    units = {"x": "m", "v": "m/s", "x_m_d": "m", "v_m_d": "m/s", "u": "N"}
    kernels = {None: slave_pd_update}
    feedthrough = True

    def __init__(self, name: str, params: SlavePDParams | None = None, *, sample_period: float) -> None:
        self.inputs = {"x": 1, "v": 1, "x_m_d": 1, "v_m_d": 1}
        self.outputs = {"u": 1}
        self.states = ()
        super().__init__(name, params, sample_period=sample_period)

    @classmethod
    def example(cls) -> SlavePD:
        return cls("slave_pd", sample_period=1e-4)
