"""Sliding-mode controller blocks: quasi-continuous, super-twisting, twisting, nested, first order.

Every controller is a sampled block with feedthrough (``DiscreteBlock``): at its sample
instant t_k it reads its ``sigma`` input (measured or the differentiator's ``z`` just
produced, docs: models/conventions) and writes ``u``; the engine holds ``u`` until the next instant.
The control direction and an equilibrium feed-forward are parameters of every law:
``u = u_ff - direction·(…)`` with ``direction = sign(∂σ^(r)/∂u)`` (docs: models/conventions#control-direction).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from slidingmode.algorithms._first_order import (
    smc_boundary_layer_update,
    smc_implicit_update,
    smc_sign_update,
)
from slidingmode.algorithms._gains import super_twisting_gains
from slidingmode.algorithms._quasi_continuous import LEVANT_QC_BETA, qc_kernel, qc_update
from slidingmode.algorithms._super_twisting import sta_update_euler, sta_update_implicit
from slidingmode.algorithms._twisting import nested_update, twisting_implicit_update, twisting_update
from slidingmode.blocks._base import DiscreteBlock
from slidingmode.params import param, paramclass

__all__ = [
    "QuasiContinuous", "QuasiContinuousParams",
    "SuperTwistingController", "SuperTwistingControllerParams",
    "Twisting", "TwistingParams",
    "NestedTwoSliding", "NestedTwoSlidingParams",
    "FirstOrderSMC", "FirstOrderSMCParams",
]

_DIRECTION_DOC = "control direction sign(dσ^(r)/du): +1 or -1 (docs: models/conventions#control-direction)"


# The fields of every law's parameters, u = u_ff - direction·(…). Each class places them among its own fields
# (that order is the positional and packing order; a dataclass base class would put them first).
def _direction() -> Any:
    """The ``direction`` field of a sliding law's parameters (±1, checked by :func:`_law_params`)."""
    return param(1.0, unit="-", doc=_DIRECTION_DOC, ge=-1, le=1)


def _u_ff() -> Any:
    """The ``u_ff`` field of a sliding law's parameters."""
    return param(0.0, unit="[u]", doc="equilibrium feed-forward added to the law")


def _law_params(cls: type) -> type:
    """:func:`~slidingmode.params.paramclass` for a sliding law's parameters: the class's own ``_check``
    (if any), then ``direction`` must be 1 or -1."""
    if not {"direction", "u_ff"} <= set(cls.__annotations__):
        raise TypeError(f"{cls.__name__}: a sliding law's parameters declare direction and u_ff")
    own_check = cls.__dict__.get("_check")

    def _check(self: Any) -> None:
        if own_check is not None:
            own_check(self)
        d = np.asarray(self.direction)
        if not np.all(np.abs(d) == 1.0):
            raise ValueError(f"{type(self).__name__}.direction={float(np.ravel(d)[0])!r} [-] must be 1 or -1")

    cls._check = _check
    return paramclass(cls)


# --------------------------------------------------------------------------- quasi-continuous
@_law_params
class QuasiContinuousParams:
    """Parameters of :class:`QuasiContinuous` (eqs. (18.12)-(18.15)).

    ``beta`` must have ``r - 1`` entries (checked by the block); the default is the r = 3
    set of eq. (18.18) and :class:`QuasiContinuous` uses
    :data:`~slidingmode.algorithms.LEVANT_QC_BETA` ``[r]`` when no parameters are given.

    Examples
    --------
    >>> QuasiContinuousParams(alpha=20.0, direction=-1.0).beta.tolist()
    [1.0, 2.0]
    >>> QuasiContinuousParams(direction=0.5)
    Traceback (most recent call last):
    ...
    ValueError: QuasiContinuousParams.direction=0.5 [-] must be 1 or -1
    """

    alpha: float = param(1.0, unit="[u]", doc="control magnitude alpha > 0", gt=0)
    direction: float = _direction()
    u_ff: float = _u_ff()
    beta: np.ndarray = param(LEVANT_QC_BETA[3], unit="-", ndim=1, gt=0,
                             doc="quasi-continuous gains beta_1..beta_(r-1) (Levant 2005)")


class QuasiContinuous(DiscreteBlock):
    """Quasi-continuous r-sliding controller, eqs. (18.12)-(18.15) [Levant, IEEE TAC 50(11), 2005].

    Input ``sigma`` (width r) = (σ, σ̇, …, σ^(r-1)) or the differentiator's ``z``; output
    ``u`` (width 1); no state. ``u = u_ff - direction·alpha·Ψ_(r-1)`` by the recursion of
    docs: models/controllers#quasi-continuous (``Ψ_i := 0`` where ``N_i = 0``).

    Parameters
    ----------
    name : str
        Block name.
    r : int
        Relative degree r >= 1 (structural; r = 1 is ``-alpha sign σ``).
    params : QuasiContinuousParams, optional
        Default: ``alpha = 1`` and Levant's ``beta`` for r (r <= 5).
    sample_period : float
        Sample period [s].
    discretization : {"euler"}
        The only (stateless) law.

    Notes
    -----
    The kernel reads ``p.alpha``, ``p.direction``, ``p.u_ff`` and the array ``p.beta``
    (beta_1..beta_(r-1)).

    .. math::

        \\varphi_i = \\sigma^{(i)} + \\beta_i N_{i-1}^{(r-i)/(r-i+1)} \\Psi_{i-1},\\quad
        N_i = |\\sigma^{(i)}| + \\beta_i N_{i-1}^{(r-i)/(r-i+1)},\\quad
        u = u_{ff} - d\\,\\alpha\\,\\Psi_{r-1}.

    Examples
    --------
    >>> ctrl = QuasiContinuous("ctrl", 3, QuasiContinuousParams(alpha=20.0, direction=-1.0),
    ...                        sample_period=1e-3)
    >>> ctrl.inputs, ctrl.outputs, ctrl.states
    ({'sigma': 3}, {'u': 1}, ())
    >>> y = np.zeros(1)
    >>> ctrl.update(np.zeros(0), np.array([0.1, 0.0, 0.0]), ctrl.kernel_params(), 1e-3, y)
    >>> float(y[0])
    20.0
    """

    Params = QuasiContinuousParams
    kernels = {"euler": qc_update}
    feedthrough = True

    def __init__(self, name: str, r: int, params: QuasiContinuousParams | None = None, *,
                 sample_period: float, discretization: str | None = None) -> None:
        if isinstance(r, bool) or not isinstance(r, (int, np.integer)) or r < 1:
            raise ValueError(f"QuasiContinuous '{name}': r={r!r} must be an integer >= 1 (relative degree)")
        self.r = int(r)
        if params is None:
            if self.r not in LEVANT_QC_BETA:
                raise ValueError(f"QuasiContinuous '{name}': no standard beta for r={self.r} (r <= 5); "
                                 f"pass QuasiContinuousParams(beta=...) with {self.r - 1} entries")
            params = QuasiContinuousParams(beta=LEVANT_QC_BETA[self.r])
        self.inputs = {"sigma": self.r}
        self.outputs = {"u": 1}
        self.states = ()
        self.kernels = {"euler": qc_kernel(self.r)}  # qc_update compiled for this r
        super().__init__(name, params, sample_period=sample_period, discretization=discretization)

    def check_params(self, params: QuasiContinuousParams) -> None:
        nb = np.asarray(params.beta).shape[-1] if np.ndim(params.beta) else 0
        if nb != self.r - 1:
            raise ValueError(f"QuasiContinuous '{self.name}': beta has {nb} entries; r={self.r} needs "
                             f"r - 1 = {self.r - 1} (beta_1..beta_(r-1))")

    def label(self) -> str:
        return f"QuasiContinuous(r={self.r})"

    @classmethod
    def example(cls) -> QuasiContinuous:
        """The chapter's SMIB law: r = 3, beta = (1, 2), alpha = 20, direction -1, Ts = 1 ms."""
        return cls("qc", 3, QuasiContinuousParams(alpha=20.0, direction=-1.0), sample_period=1e-3)


class _SlidingLaw(DiscreteBlock):
    """A sampled law ``u = law(σ, …)`` with input ``sigma`` (width ``sigma_width``) and output ``u``."""

    sigma_width: int = 1
    law_states: tuple[str, ...] = ()
    feedthrough = True

    def __init__(self, name: str, params=None, *, sample_period: float, discretization: str | None = None,
                 law: str | None = None) -> None:
        self.inputs = {"sigma": self.sigma_width}
        self.outputs = {"u": 1}
        self.states = self.law_states
        super().__init__(name, params, sample_period=sample_period, discretization=discretization, law=law)


# --------------------------------------------------------------------------- super-twisting
@_law_params
class SuperTwistingControllerParams:
    """Parameters of :class:`SuperTwistingController` (docs: models/controllers#twisting).

    Examples
    --------
    >>> p = SuperTwistingControllerParams.standard(4.0)
    >>> round(p.k1, 6), round(p.k2, 6)
    (3.0, 4.4)
    """

    k1: float = param(1.5, unit="[u]/[σ]^(1/2)", doc="gain on ⌈σ⌋^(1/2) (standard 1.5 sqrt(C))", gt=0)
    k2: float = param(1.1, unit="[u]/s", doc="gain on sign σ in dv/dt (standard 1.1 C)", gt=0)
    direction: float = _direction()
    u_ff: float = _u_ff()
    g: float = param(1.0, unit="[σ]/(s [u])", doc="nominal |dσ̇/du| used by the implicit law", gt=0)

    @classmethod
    def standard(cls, C: float, *, direction: float = 1.0,
                 u_ff: float = 0.0) -> SuperTwistingControllerParams:
        """Levant's standard gains ``k1 = 1.5 √C``, ``k2 = 1.1 C`` for ``|ḣ| <= C`` (g = 1)."""
        g = super_twisting_gains(C)
        return cls(k1=g.k1, k2=g.k2, direction=direction, u_ff=u_ff)


class SuperTwistingController(_SlidingLaw):
    """Super-twisting controller [Levant 1998/2003; implicit: Acary & Brogliato 2010].

    Input ``sigma`` (width 1); output ``u`` (width 1); state ``v`` (the integral term).
    ``u = u_ff + direction·(-k1 ⌈σ⌋^(1/2) + v)``, ``v̇ = -k2 sign σ``, advanced at the sample
    instants by the block's discretization (docs: models/controllers#super-twisting).

    Parameters
    ----------
    name : str
        Block name.
    params : SuperTwistingControllerParams, optional
    sample_period : float
        Sample period tau [s].
    discretization : {"euler", "implicit"}
        ``euler``: explicit, ``|σ| = O(tau^2)``; ``implicit``: closed-form implicit Euler
        (chattering-free, gain-independent on the sliding set).

    Notes
    -----
    The kernels read ``p.k1``, ``p.k2``, ``p.direction``, ``p.u_ff`` and ``p.g`` (nominal input
    gain of the implicit law); state ``x = (v,)`` in the law's frame (``u - u_ff = direction·(…)``).

    Examples
    --------
    >>> st = SuperTwistingController("st", SuperTwistingControllerParams.standard(1.0),
    ...                              sample_period=1e-3, discretization="implicit")
    >>> st.inputs, st.outputs, st.states, st.discretization
    ({'sigma': 1}, {'u': 1}, ('v',), 'implicit')
    """

    Params = SuperTwistingControllerParams
    kernels = {"euler": sta_update_euler, "implicit": sta_update_implicit}

    sigma_width = 1
    law_states = ("v",)

    def label(self) -> str:
        return f"SuperTwistingController({self.discretization})"

    @classmethod
    def example(cls) -> SuperTwistingController:
        """Standard gains for C = 0.5 at 1 ms."""
        return cls("st", SuperTwistingControllerParams.standard(0.5), sample_period=1e-3)


# --------------------------------------------------------------------------- twisting
@_law_params
class TwistingParams:
    """Parameters of :class:`Twisting`; ``0 < r2 < r1`` (docs: models/controllers#twisting).

    Examples
    --------
    >>> TwistingParams(r1=1.0, r2=2.0)
    Traceback (most recent call last):
    ...
    ValueError: TwistingParams.r2=2.0 [u] must be < r1=1.0
    """

    r1: float = param(2.0, unit="[u]", doc="gain on sign σ", gt=0)
    r2: float = param(1.0, unit="[u]", doc="gain on sign dσ/dt, 0 < r2 < r1", gt=0)
    direction: float = _direction()
    u_ff: float = _u_ff()
    g: float = param(1.0, unit="[σ]/(s^2 [u])", doc="nominal |d²σ/dt² / du| used by the implicit law", gt=0)

    def _check(self) -> None:
        if not np.all(np.asarray(self.r2) < np.asarray(self.r1)):
            raise ValueError(f"TwistingParams.r2={float(np.ravel(self.r2)[0])!r} [u] must be < "
                             f"r1={float(np.ravel(self.r1)[0])!r}")


class Twisting(_SlidingLaw):
    """Twisting controller ``u = u_ff - direction·(r1 sign σ + r2 sign σ̇)`` [Levant 1993/2007].

    Input ``sigma`` (width 2) = (σ, σ̇); output ``u``; no state. Convergence conditions:
    :func:`~slidingmode.algorithms.check_twisting_gains`. Kernel parameters ``p.r1``, ``p.r2``,
    ``p.direction``, ``p.u_ff``, ``p.g``.
    Discretizations: ``euler`` (the sampled law) and ``implicit`` (the set-valued law solved
    against the nominal one-step prediction with gain ``g``, after Huber, Acary, Brogliato &
    Plestan 2016: chattering-free, gain-independent on the sliding set; see
    :mod:`slidingmode.algorithms._twisting`).

    Examples
    --------
    >>> tw = Twisting("tw", sample_period=1e-3)
    >>> y = np.zeros(1)
    >>> tw.update(np.zeros(0), np.array([1.0, 1.0]), tw.kernel_params(), 1e-3, y)
    >>> float(y[0])
    -3.0
    """

    Params = TwistingParams
    kernels = {"euler": twisting_update, "implicit": twisting_implicit_update}

    sigma_width = 2
    law_states = ()

    @classmethod
    def example(cls) -> Twisting:
        """r1 = 2, r2 = 1 (valid for C = 0.5, K_m = K_M = 1) at 1 ms."""
        return cls("tw", TwistingParams(r1=2.0, r2=1.0), sample_period=1e-3)


# --------------------------------------------------------------------------- nested 2-sliding
@_law_params
class NestedTwoSlidingParams:
    """Parameters of :class:`NestedTwoSliding`.

    Examples
    --------
    >>> NestedTwoSlidingParams(alpha=18.02).beta
    1.0
    """

    alpha: float = param(1.0, unit="[u]", doc="control magnitude alpha > 0", gt=0)
    beta: float = param(1.0, unit="[σ]^(1/2)/s", doc="gain on ⌈σ⌋^(1/2) in the switching curve", gt=0)
    direction: float = _direction()
    u_ff: float = _u_ff()


class NestedTwoSliding(_SlidingLaw):
    """Nested 2-sliding controller ``u = u_ff - direction·alpha·sign(σ̇ + beta ⌈σ⌋^(1/2))``.

    [Levant, IEEE TAC 50(11), 2005]; the chapter's eq. (18.24) read with ``sign`` (the
    switching curve of the r = 2 quasi-continuous law). Input ``sigma`` (width 2) = (σ, σ̇);
    output ``u``; no state. Kernel parameters ``p.alpha``, ``p.beta``, ``p.direction``, ``p.u_ff``.

    Examples
    --------
    >>> nb = NestedTwoSliding("nest", NestedTwoSlidingParams(alpha=2.0), sample_period=1e-3)
    >>> y = np.zeros(1)
    >>> nb.update(np.zeros(0), np.array([4.0, -3.0]), nb.kernel_params(), 1e-3, y)
    >>> float(y[0])
    2.0
    """

    Params = NestedTwoSlidingParams
    kernels = {"euler": nested_update}

    sigma_width = 2
    law_states = ()

    @classmethod
    def example(cls) -> NestedTwoSliding:
        """alpha = 2 at 1 ms."""
        return cls("nest", NestedTwoSlidingParams(alpha=2.0), sample_period=1e-3)


# --------------------------------------------------------------------------- first order
@_law_params
class FirstOrderSMCParams:
    """Parameters of :class:`FirstOrderSMC` (docs: models/controllers#first-order).

    Examples
    --------
    >>> FirstOrderSMCParams(k=10.0).phi
    0.01
    """

    k: float = param(1.0, unit="[u]", doc="switching gain k > 0", gt=0)
    phi: float = param(0.01, unit="[σ]", doc="boundary-layer width (boundary_layer law only)", gt=0)
    g: float = param(1.0, unit="[σ]/(s [u])", doc="nominal |dσ̇/du| used by the implicit discretization", gt=0)
    direction: float = _direction()
    u_ff: float = _u_ff()


class FirstOrderSMC(_SlidingLaw):
    """First-order sliding-mode control: the sign law or its boundary layer, sampled or implicit.

    Input ``sigma`` (width 1); output ``u``; no state (docs: models/controllers#first-order). The ``law``:

    ``sign``
        ``u = u_ff - direction·k·sign σ``;
    ``boundary_layer``
        ``u = u_ff - direction·k·sat(σ/phi)``;

    and its ``discretization``:

    ``euler``
        the law evaluated at the sample σ_k (either law);
    ``implicit`` [Acary & Brogliato, SCL 59, 2010], sign law only
        ``u = u_ff - direction·k·sat(σ_k/(tau g k))``: the set-valued sign law solved
        against the one-step prediction ``σ_(k+1) = σ_k + tau g·direction·(u - u_ff)``; on
        the sliding set ``u`` reproduces minus the disturbance, whatever k and tau.

    Parameters
    ----------
    name : str
        Block name.
    params : FirstOrderSMCParams, optional
    sample_period : float
        Sample period tau [s].
    law : {"sign", "boundary_layer"}, optional
        Default ``"sign"``.
    discretization : {"euler", "implicit"}, optional
        Default ``"euler"``. A law name given here (``discretization="sign"`` or
        ``"boundary_layer"``, the spelling from before ``law`` had its own argument)
        selects that law, sampled with ``"euler"``.

    Notes
    -----
    Kernel parameters ``p.k``, ``p.phi``, ``p.g``, ``p.direction``, ``p.u_ff``.

    Examples
    --------
    >>> smc = FirstOrderSMC("smc", FirstOrderSMCParams(k=1000.0), sample_period=1e-2,
    ...                     discretization="implicit")
    >>> smc.law, smc.discretization
    ('sign', 'implicit')
    >>> y = np.zeros(1)
    >>> smc.update(np.zeros(0), np.array([2e-3]), smc.kernel_params(), 1e-2, y)
    >>> round(float(y[0]), 6)
    -0.2
    >>> FirstOrderSMC("smc", sample_period=1e-2, law="boundary_layer", discretization="implicit")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: FirstOrderSMC 'smc': (law='boundary_layer', discretization='implicit') is not a variant of the ...
    """

    Params = FirstOrderSMCParams
    kernels = {("sign", "euler"): smc_sign_update, ("boundary_layer", "euler"): smc_boundary_layer_update,
               ("sign", "implicit"): smc_implicit_update}

    sigma_width = 1
    law_states = ()

    def __init__(self, name: str, params: FirstOrderSMCParams | None = None, *, sample_period: float,
                 law: str | None = None, discretization: str | None = None) -> None:
        if law is None and discretization in {lw for lw, _ in self.variants}:
            law, discretization = discretization, "euler"
        super().__init__(name, params, sample_period=sample_period, discretization=discretization, law=law)

    def label(self) -> str:
        return f"FirstOrderSMC({self.law}, {self.discretization})"

    @classmethod
    def example(cls) -> FirstOrderSMC:
        """Implicit first-order SMC with k = 10 at 10 ms (docs: models/discretizations#ratios table)."""
        return cls("smc", FirstOrderSMCParams(k=10.0), sample_period=1e-2, discretization="implicit")
