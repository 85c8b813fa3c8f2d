"""Observer blocks for ``ẋ1 = x2, ẋ2 = F`` (eq. (18.37)): super-twisting and step-by-step.

Both are sampled blocks with feedthrough: at t_k they read the measured ``y = x1(t_k)``
and advance their estimates with step tau (docs: models/conventions#sampled-data, docs: models/observers).
"""

from __future__ import annotations

import numpy as np

from slidingmode.algorithms._observers import sbs_update_euler, sto_update_euler, sto_update_implicit
from slidingmode.blocks._base import DiscreteBlock
from slidingmode.params import param, paramclass, positive

__all__ = [
    "SuperTwistingObserver", "SuperTwistingObserverParams",
    "StepByStepObserver", "StepByStepObserverParams",
]


@paramclass
class SuperTwistingObserverParams:
    """Parameters of :class:`SuperTwistingObserver` [Davila, Fridman & Levant, TAC 50(11), 2005].

    The names follow docs: models/observers#super-twisting and the paper: here ``lam`` is the *absolute* gain on
    the square-root term and ``alpha`` the gain on the sign term (in
    :class:`~slidingmode.blocks.LevantParams` ``lam`` are normalised gains scaled by ``L``,
    and in :class:`~slidingmode.blocks.QuasiContinuousParams` ``alpha`` is the control
    magnitude).

    Examples
    --------
    >>> p = SuperTwistingObserverParams.from_bound(4.0)
    >>> round(p.alpha, 6), round(p.lam, 6)
    (4.4, 3.0)
    """

    alpha: float = param(1.1, unit="[x1]/s^2", doc="gain on sign(x1 - x̂1) in dx̂2/dt (≈ 1.1 f+)", gt=0)
    lam: float = param(1.5, unit="[x1]^(1/2)/s", doc="gain on ⌈x1 - x̂1⌋^(1/2) in dx̂1/dt (≈ 1.5 sqrt(f+))",
                       gt=0)

    @classmethod
    def from_bound(cls, f_plus: float) -> SuperTwistingObserverParams:
        """Rule of thumb ``alpha = 1.1 f⁺``, ``lam = 1.5 √f⁺`` for ``|F - F̂| <= f⁺``
        (docs: models/observers#super-twisting)."""
        f_plus = positive("f_plus", f_plus, "[x1]/s^2", owner=f"{cls.__name__}.from_bound")
        return cls(alpha=1.1 * f_plus, lam=1.5 * np.sqrt(f_plus))


class SuperTwistingObserver(DiscreteBlock):
    """Super-twisting observer [Davila, Fridman & Levant, IEEE TAC 50(11), 2005], docs: models/observers#super-twisting.

    ``x̂̇1 = x̂2 + lam ⌈x1 - x̂1⌋^(1/2)``, ``x̂̇2 = F̂ + alpha sign(x1 - x̂1)``.

    Inputs ``y`` (width 1, the measured x1) and, with ``nominal=True``, ``F_hat`` (width 1,
    the nominal F; otherwise F̂ = 0). Output ``x_hat`` (width 2) = (x̂1, x̂2) from the state just
    produced (``euler``: labelled t_(k+1); ``implicit``: labelled t_k, docs: models/conventions#time-alignment).
    States ``x1_hat``, ``x2_hat``. Kernel parameters ``p.alpha``, ``p.lam``.

    Parameters
    ----------
    name : str
        Block name.
    params : SuperTwistingObserverParams, optional
    sample_period : float
        Sample period [s].
    discretization : {"euler", "implicit"}
        Explicit Euler, or the closed-form implicit Euler step of docs: models/discretizations#implicit-std.
    nominal : bool
        Add the ``F_hat`` input.

    Examples
    --------
    >>> sto = SuperTwistingObserver("sto", sample_period=1e-3, nominal=True)
    >>> sto.inputs, sto.outputs, sto.states
    ({'y': 1, 'F_hat': 1}, {'x_hat': 2}, ('x1_hat', 'x2_hat'))
    """

    Params = SuperTwistingObserverParams
    kernels = {"euler": sto_update_euler, "implicit": sto_update_implicit}
    predicting = frozenset({"euler"})
    feedthrough = True

    def __init__(self, name: str, params: SuperTwistingObserverParams | None = None, *,
                 sample_period: float, discretization: str | None = None, nominal: bool = False) -> None:
        if not isinstance(nominal, bool):
            raise TypeError(f"SuperTwistingObserver '{name}': nominal={nominal!r} must be a bool")
        self.nominal = nominal
        self.inputs = {"y": 1, "F_hat": 1} if nominal else {"y": 1}
        self.outputs = {"x_hat": 2}
        self.states = ("x1_hat", "x2_hat")
        super().__init__(name, params, sample_period=sample_period, discretization=discretization)

    def label(self) -> str:
        return f"SuperTwistingObserver({self.discretization}{', nominal' if self.nominal else ''})"

    @classmethod
    def example(cls) -> SuperTwistingObserver:
        """STO for |F| <= 1 at 1 ms (F̂ = 0)."""
        return cls("sto", SuperTwistingObserverParams.from_bound(1.0), sample_period=1e-3)


@paramclass
class StepByStepObserverParams:
    """Parameters of :class:`StepByStepObserver`; defaults are the chapter's (eq. (18.38);
    docs: models/teleoperation#observer).

    ``E1``, ``E2`` are used with ``switching="fixed"``, ``eps1``, ``eps2`` with ``"auto"``.

    Examples
    --------
    >>> StepByStepObserverParams(E2=0.5)
    Traceback (most recent call last):
    ...
    ValueError: StepByStepObserverParams.E2=0.5 [-] must be 0 or 1
    """

    alpha1: float = param(100.0, unit="[x1]/s^2", doc="gain on sign e1 in dx̃2/dt", gt=0)
    lam1: float = param(10.0, unit="[x1]^(1/2)/s", doc="gain on ⌈e1⌋^(1/2) in dx̂1/dt", gt=0)
    alpha2: float = param(200.0, unit="[x1]/s^3", doc="gain on sign e2 in dΘ̃/dt", gt=0)
    lam2: float = param(750.0, unit="[x1]^(1/2)/s^(3/2)", doc="gain on ⌈e2⌋^(1/2) in dx̂2/dt", gt=0)
    E1: float = param(1.0, unit="-", doc="fixed flag E1 in {0, 1} (switching='fixed')", ge=0, le=1)
    E2: float = param(0.0, unit="-", doc="fixed flag E2 in {0, 1} (switching='fixed')", ge=0, le=1)
    eps1: float = param(1e-3, unit="[x1]", doc="threshold: E1 = 1 iff |e1| <= eps1 (switching='auto')",
                        gt=0)
    eps2: float = param(1e-3, unit="[x1]/s", doc="threshold: E2 = 1 iff |e2| <= eps2 (switching='auto')",
                        gt=0)

    def _check(self) -> None:
        for name in ("E1", "E2"):
            v = np.asarray(getattr(self, name))
            if not np.all((v == 0.0) | (v == 1.0)):
                raise ValueError(f"StepByStepObserverParams.{name}={float(np.ravel(v)[0])!r} [-] must be 0 or 1")


class StepByStepObserver(DiscreteBlock):
    """Step-by-step observer, eq. (18.38) as corrected in docs: models/observers#step-by-step [Floquet & Barbot 2007].

    With ``e1 = x1 - x̂1``, ``e2 = x̃2 - x̂2``:
    ``x̂̇1 = x̃2 + lam1 ⌈e1⌋^(1/2)``, ``x̃̇2 = alpha1 sign e1``,
    ``x̂̇2 = E1 [Θ̃ + lam2 ⌈e2⌋^(1/2)]``, ``Θ̃̇ = E2 alpha2 sign e2``.

    Input ``y`` (width 1, measured x1). Outputs, from the pre-update state (labelled t_k):
    ``v`` (velocity: x̃2, or x̂2 with ``velocity="hat"``) and ``a`` (acceleration: x̂̇2, or Θ̃
    while E2 = 1). States ``x1_hat``, ``x2_tilde``, ``x2_hat``, ``theta`` (Θ̃).

    Parameters
    ----------
    name : str
        Block name.
    params : StepByStepObserverParams, optional
        Default: the chapter's gains, E1 = 1, E2 = 0.
    sample_period : float
        Sample period [s].
    discretization : {"euler"}
    switching : {"fixed", "auto"}
        Flags fixed by ``E1``, ``E2`` or automatic ``E_i = 1`` iff ``|e_i| <= eps_i``.
    velocity : {"tilde", "hat"}
        Velocity output x̃2 (default) or the smoother x̂2.

    Notes
    -----
    The kernel reads the fields of :class:`StepByStepObserverParams` by name (``p.alpha1``,
    ``p.lam1``, ``p.alpha2``, ``p.lam2``, ``p.E1``, ``p.E2``, ``p.eps1``, ``p.eps2``) and two
    0/1 flags from the structure (:meth:`kernel_values`): ``p.auto`` (``switching="auto"``)
    and ``p.velocity_hat`` (``velocity="hat"``).

    Examples
    --------
    >>> obs = StepByStepObserver("obs", sample_period=1e-4, switching="auto")
    >>> obs.outputs, obs.states
    ({'v': 1, 'a': 1}, ('x1_hat', 'x2_tilde', 'x2_hat', 'theta'))
    >>> p = obs.kernel_params()
    >>> p.auto, p.velocity_hat
    (1.0, 0.0)
    """

    Params = StepByStepObserverParams
    kernels = {"euler": sbs_update_euler}
    feedthrough = True

    def __init__(self, name: str, params: StepByStepObserverParams | None = None, *,
                 sample_period: float, discretization: str | None = None, switching: str = "fixed",
                 velocity: str = "tilde") -> None:
        if switching not in ("fixed", "auto"):
            raise ValueError(f"StepByStepObserver '{name}': switching={switching!r}; expected 'auto' or 'fixed'")
        if velocity not in ("tilde", "hat"):
            raise ValueError(f"StepByStepObserver '{name}': velocity={velocity!r}; expected 'hat' or 'tilde'")
        self.switching = switching
        self.velocity = velocity
        self.inputs = {"y": 1}
        self.outputs = {"v": 1, "a": 1}
        self.states = ("x1_hat", "x2_tilde", "x2_hat", "theta")
        super().__init__(name, params, sample_period=sample_period, discretization=discretization)

    def kernel_values(self, params: StepByStepObserverParams) -> dict[str, float]:
        """The parameter fields, then the flags ``auto`` and ``velocity_hat`` from ``switching``/``velocity``."""
        return {**super().kernel_values(params), "auto": 1.0 if self.switching == "auto" else 0.0,
                "velocity_hat": 1.0 if self.velocity == "hat" else 0.0}

    def label(self) -> str:
        return f"StepByStepObserver({self.switching}, velocity={self.velocity})"

    @classmethod
    def example(cls) -> StepByStepObserver:
        """The chapter's observer (E1 = 1, E2 = 0) at 0.1 ms."""
        return cls("sbs", sample_period=1e-4)
