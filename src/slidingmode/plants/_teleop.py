"""Bilateral teleoperation: master and slave mass-dampers, the human operator and the environment.

docs: models/teleoperation#plants (eqs. (18.25)-(18.29)). The master is pushed by the operator and the slave pushed
back by its environment::

    M_m ẍ_m + C_m ẋ_m = u_m + f_h          (18.25)
    M_s ẍ_s + C_s ẋ_s = u_s − f_e          (18.26)

The operator and the environment are modelling assumptions (docs: models/teleoperation#operator; the chapter names
neither): a spring-damper pulling the master towards an intended trajectory, and free space or a
unilateral spring-damper wall. Units SI (kg, N·s/m, N/m, N, m).
"""

from __future__ import annotations

import math

from slidingmode._jit import njit
from slidingmode.blocks._base import Block, ContinuousBlock, DiscreteBlock, StaticBlock
from slidingmode.params import param, paramclass

__all__ = ["MassDamper", "MassDamperParams", "MassDamperSemiImplicit", "HumanOperator", "HumanOperatorParams",
           "Environment", "EnvironmentParams", "FORCES", "ENVIRONMENTS"]

FORCES = ("applied", "reaction")
"""How the external force enters a :class:`MassDamper`: ``+f`` (an operator's push) or ``−f`` (a contact)."""

ENVIRONMENTS = ("free", "wall")
"""The environment models of docs: models/teleoperation#operator."""


@paramclass
class MassDamperParams:
    """Mass and viscous friction of a 1-DOF manipulator (the chapter's master: 1.9, 0.9; slave: 7, 0.9).

    Examples
    --------
    >>> MassDamperParams(M=0.0)
    Traceback (most recent call last):
    ...
    ValueError: MassDamperParams.M=0.0 [kg] must be > 0
    """

    M: float = param(1.9, unit="kg", doc="mass (the chapter's M_m = 1.9, M_s = 7)", gt=0)
    C: float = param(0.9, unit="N·s/m", doc="viscous friction coefficient (C_m = C_s = 0.9)", ge=0)


@njit(cache=True, error_model="numpy", inline="always")
def _acceleration(v, u, p):
    """``v̇ = (u + s f − C v)/M`` with ``s = p.f_sign``: the one text of eqs. (18.28)/(18.29)."""
    return (u[0] + p.f_sign * u[1] - p.C * v) / p.M


@njit(cache=True, error_model="numpy")
def mass_damper_deriv(t, x, u, p, dx):
    """``ẋ = v``, ``M v̇ = u + s f − C v`` with ``s = p.f_sign`` (eqs. (18.28), (18.29))."""
    dx[0] = x[1]
    dx[1] = _acceleration(x[1], u, p)


@njit(cache=True, error_model="numpy")
def mass_damper_output(t, x, u, p, y):
    """Outputs (position, velocity): the true state (an observer sees only the position)."""
    y[0] = x[0]
    y[1] = x[1]


class _MassDamperBlock(Block):
    """What :class:`MassDamper` and :class:`MassDamperSemiImplicit` share (one text): the parameters, the
    ``force`` argument, the ports and states, the kernel values and the label."""

    Params = MassDamperParams
    units = {"u": "N", "f": "N", "pos": "m", "vel": "m/s", "x.x": "m", "x.v": "m/s"}

    def _set_ports(self, name: str, force: str) -> None:
        if force not in FORCES:
            raise ValueError(f"{type(self).__name__} '{name}': force={force!r}; expected one of {list(FORCES)}")
        self.force = force
        self.inputs = {"u": 1, "f": 1}
        self.outputs = {"pos": 1, "vel": 1}
        self.states = ("x", "v")

    def kernel_values(self, params: MassDamperParams) -> dict[str, float]:
        """The fields ``M``, ``C`` and the sign ``f_sign`` (+1 applied, −1 reaction) of the external force."""
        return {**super().kernel_values(params), "f_sign": 1.0 if self.force == "applied" else -1.0}

    def label(self) -> str:
        return f"{type(self).__name__}({self.force})"


class MassDamper(_MassDamperBlock, ContinuousBlock):
    """1-DOF master or slave manipulator ``M ẍ + C ẋ = u ± f``, eqs. (18.25)-(18.29).

    Ports: inputs ``u`` (control force [N]) and ``f`` (external force [N]); outputs ``pos`` [m]
    and ``vel`` [m/s] (the true state; the controllers use the position and the observers'
    estimates, docs: models/teleoperation#plants). States ``x`` [m], ``v`` [m/s].

    Parameters
    ----------
    name : str
    params : MassDamperParams, optional
    force : {"applied", "reaction"}
        ``"applied"``: ``M ẍ + C ẋ = u + f`` (the master, pushed by the operator, 18.25);
        ``"reaction"``: ``M ẍ + C ẋ = u − f`` (the slave, pushed back by the environment, 18.26).
        The kernels read the sign as ``p.f_sign`` (:meth:`kernel_values`).

    Notes
    -----
    .. math:: \\dot x = v,\\qquad M\\dot v = u \\pm f - C v

    Examples
    --------
    >>> slave = MassDamper("slave", MassDamperParams(M=7.0, C=0.9), force="reaction")
    >>> slave.inputs, slave.outputs, slave.states, slave.kernel_params().f_sign
    ({'u': 1, 'f': 1}, {'pos': 1, 'vel': 1}, ('x', 'v'), -1.0)
    """

    deriv = staticmethod(mass_damper_deriv)
    output = staticmethod(mass_damper_output)

    def __init__(self, name: str, params: MassDamperParams | None = None, *, force: str = "applied") -> None:
        self._set_ports(name, force)
        super().__init__(name, params)

    @classmethod
    def example(cls) -> MassDamper:
        """The chapter's slave (M_s = 7 kg, C_s = 0.9 N·s/m, pushed back by its environment)."""
        return cls("slave", MassDamperParams(M=7.0, C=0.9), force="reaction")


@njit(cache=True, error_model="numpy")
def mass_damper_semi_implicit_output(x, p, y):
    """Outputs (position, velocity) read from x_k."""
    y[0] = x[0]
    y[1] = x[1]


@njit(cache=True, error_model="numpy")
def mass_damper_semi_implicit_update(x, u, p, tau):
    """One semi-implicit (symplectic) Euler step with u_k held: ``v += τ v̇(v_k, u_k)``, then ``x += τ v``."""
    x[1] = x[1] + tau * _acceleration(x[1], u, p)
    x[0] = x[0] + tau * x[1]


class MassDamperSemiImplicit(_MassDamperBlock, DiscreteBlock):
    """:class:`MassDamper` stepped by semi-implicit Euler at its sample period (docs: models/scenarios#teleop-free).

    The same equation (one text), ports, states, parameters and ``force`` argument as
    :class:`MassDamper` (inputs ``u``, ``f`` [N]; outputs ``pos`` [m], ``vel`` [m/s]; states ``x`` [m],
    ``v`` [m/s]), as a discrete block: at each sample instant t_k its outputs are read from
    ``x_k``, and after the engine's pass it takes one step ``v += τ v̇``, ``x += τ v`` with the inputs
    of t_k held (the chapter's simulations: every block at dt = 1e-4 s). Set ``sample_period`` to the
    grid's ``dt``. First order, like explicit Euler, and symplectic for the undamped oscillator.

    Examples
    --------
    >>> import numpy as np
    >>> plant = MassDamperSemiImplicit("m", MassDamperParams(M=2.0, C=0.0), sample_period=0.1)
    >>> x = np.array([0.0, 0.0])
    >>> plant.update(x, np.array([1.0, 1.0]), plant.kernel_params(), 0.1)
    >>> np.round(x, 12).tolist()   # v = 0.1 (u + f)/M = 0.1, then x = 0.1 v
    [0.01, 0.1]
    """

    kernels = {"semi_implicit": mass_damper_semi_implicit_update}
    output_kernel = staticmethod(mass_damper_semi_implicit_output)
    feedthrough = False

    def __init__(self, name: str, params: MassDamperParams | None = None, *, sample_period: float,
                 force: str = "applied") -> None:
        self._set_ports(name, force)
        super().__init__(name, params, sample_period=sample_period)

    @classmethod
    def example(cls) -> MassDamperSemiImplicit:
        return cls("slave_si", MassDamperParams(M=7.0, C=0.9), sample_period=1e-4, force="reaction")


# --------------------------------------------------------------------------- human operator
@paramclass
class HumanOperatorParams:
    """The operator as a spring-damper towards an intended trajectory [assumed, docs: models/teleoperation#operator].

    ``x_d(t) = amplitude · sin(2π frequency t)``; the usual intention-PD model of pHRI
    (cf. EmanueleFeola/phri).
    """

    K_h: float = param(200.0, unit="N/m", doc="operator stiffness towards the intended position", ge=0)
    B_h: float = param(20.0, unit="N·s/m", doc="operator damping towards the intended velocity", ge=0)
    amplitude: float = param(0.5, unit="m", doc="amplitude of the intended trajectory x_d")
    frequency: float = param(0.2, unit="Hz", doc="frequency of the intended trajectory x_d", ge=0)


@njit(cache=True, error_model="numpy")
def human_output(t, u, p, y):
    """``f_h = K_h (x_d − x_m) + B_h (ẋ_d − ẋ_m)`` on the true master state; also ``x_d``, ``ẋ_d``."""
    w = 2.0 * math.pi * p.frequency
    xd = p.amplitude * math.sin(w * t)
    vd = p.amplitude * w * math.cos(w * t)
    y[0] = p.K_h * (xd - u[0]) + p.B_h * (vd - u[1])
    y[1] = xd
    y[2] = vd


class HumanOperator(StaticBlock):
    """Human operator: ``f_h = K_h (x_d − x_m) + B_h (ẋ_d − ẋ_m)``, ``x_d = A sin(2π f t)`` [assumed].

    A modelling assumption (docs: models/teleoperation#operator: the chapter gives no operator model): the operator's
    arm is a spring-damper pulling the master handle towards the position they intend, on the
    true master state (the hand feels the handle, it does not estimate it).

    Ports: inputs ``pos`` [m] and ``vel`` [m/s] (the master's true state); outputs ``f`` (the
    force on the master, f_h [N]), ``x_d`` [m] and ``v_d`` [m/s] (the intended trajectory).

    Examples
    --------
    >>> import numpy as np
    >>> h = HumanOperator("human")
    >>> y = np.zeros(3)
    >>> h.output(0.0, np.array([0.0, 0.0]), h.kernel_params(), y)
    >>> np.round(y, 4).tolist()   # f_h(0) = B_h ẋ_d(0) = 20 · 0.5 · 2π · 0.2
    [12.5664, 0.0, 0.6283]
    """

    Params = HumanOperatorParams
    units = {"pos": "m", "vel": "m/s", "f": "N", "x_d": "m", "v_d": "m/s"}
    output = staticmethod(human_output)
    time_dependent = True

    def __init__(self, name: str, params: HumanOperatorParams | None = None) -> None:
        self.inputs = {"pos": 1, "vel": 1}
        self.outputs = {"f": 1, "x_d": 1, "v_d": 1}
        super().__init__(name, params)

    @classmethod
    def example(cls) -> HumanOperator:
        return cls("human")


# --------------------------------------------------------------------------- environment
@paramclass
class EnvironmentParams:
    """A unilateral spring-damper wall at ``x_w`` [assumed, docs: models/teleoperation#operator; stiff variant 1e4,
    20]."""

    x_w: float = param(0.3, unit="m", doc="wall position (contact for x_s > x_w)")
    K_e: float = param(1000.0, unit="N/m", doc="wall stiffness", ge=0)
    B_e: float = param(5.0, unit="N·s/m", doc="wall damping", ge=0)


@njit(cache=True, error_model="numpy")
def environment_output(t, u, p, y):
    """``f_e = max(0, K_e (x_s − x_w) + B_e ẋ_s)`` for ``x_s > x_w``, else 0 (``p.wall = 0``: free space)."""
    xs, vs = u[0], u[1]
    f = 0.0
    if p.wall > 0.5 and xs > p.x_w:
        f = max(0.0, p.K_e * (xs - p.x_w) + p.B_e * vs)
    y[0] = f


class Environment(StaticBlock):
    """The slave's environment: free space (``f_e = 0``) or a unilateral wall [assumed,
    docs: models/teleoperation#operator].

    ``wall``: ``f_e = max(0, K_e (x_s − x_w) + B_e ẋ_s)`` while ``x_s > x_w``, else 0 — a
    spring-damper that pushes and never pulls (the ``max``: a damper leaving the wall faster than
    the spring relaxes would otherwise glue the slave to it). The force sensor at the slave reads
    ``f_e`` exactly (docs: models/teleoperation).

    Ports: inputs ``pos`` [m], ``vel`` [m/s] (the slave's true state); output ``f`` (f_e [N],
    the force the environment exerts on the slave, entering its plant with a minus sign).

    Parameters
    ----------
    name : str
    params : EnvironmentParams, optional
    model : {"free", "wall"}
        Free space ignores the parameters. The kernel reads it as ``p.wall`` (0 or 1).

    Examples
    --------
    >>> import numpy as np
    >>> env = Environment("env", model="wall")
    >>> y = np.zeros(1)
    >>> env.output(0.0, np.array([0.31, 0.0]), env.kernel_params(), y)
    >>> round(float(y[0]), 9)   # 1000 N/m · 0.01 m
    10.0
    >>> env.output(0.0, np.array([0.31, -3.0]), env.kernel_params(), y)
    >>> float(y[0])   # leaving faster than the spring relaxes: no pull
    0.0
    """

    Params = EnvironmentParams
    units = {"pos": "m", "vel": "m/s", "f": "N"}
    output = staticmethod(environment_output)

    def __init__(self, name: str, params: EnvironmentParams | None = None, *, model: str = "wall") -> None:
        if model not in ENVIRONMENTS:
            raise ValueError(f"Environment '{name}': model={model!r}; expected one of {list(ENVIRONMENTS)}")
        self.model = model
        self.inputs = {"pos": 1, "vel": 1}
        self.outputs = {"f": 1}
        super().__init__(name, params)

    def kernel_values(self, params: EnvironmentParams) -> dict[str, float]:
        """The fields and the flag ``wall`` (1 for the wall model, 0 for free space)."""
        return {**super().kernel_values(params), "wall": 1.0 if self.model == "wall" else 0.0}

    def label(self) -> str:
        return f"Environment({self.model})"

    @classmethod
    def example(cls) -> Environment:
        return cls("env", model="wall")
