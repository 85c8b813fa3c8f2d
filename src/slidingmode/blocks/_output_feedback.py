"""Output-feedback r-sliding control: a quasi-continuous controller fed by Levant's differentiator.

The pair of eqs. (18.19)–(18.20): the order-(r-1) robust exact differentiator
estimates σ, σ̇, …, σ^(r-1) from samples of σ, and the quasi-continuous
controller (18.15) uses the estimates in place of the true derivatives.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from slidingmode.algorithms._levant import default_lam
from slidingmode.algorithms._quasi_continuous import LEVANT_QC_BETA
from slidingmode.blocks._controllers import QuasiContinuous, QuasiContinuousParams
from slidingmode.blocks._differentiators import Levant, LevantParams

__all__ = ["OutputFeedback", "output_feedback"]


@dataclasses.dataclass(frozen=True)
class OutputFeedback:
    """The two blocks of an output-feedback loop and their internal connection.

    Attributes
    ----------
    diff : Levant
        Differentiator of order r - 1 (named ``<name>_diff``), input port ``f``.
    ctrl : QuasiContinuous
        Controller of order r (named ``<name>_ctrl``), output port ``u``.
    connect : dict
        The internal wire ``{"<name>_ctrl.sigma": "<name>_diff.z"}``.
    """

    diff: Levant
    ctrl: QuasiContinuous
    connect: dict

    @property
    def blocks(self) -> list:
        return [self.diff, self.ctrl]

    @property
    def input(self) -> str:
        """The port to connect σ to."""
        return f"{self.diff.name}.f"

    @property
    def output(self) -> str:
        """The control signal."""
        return f"{self.ctrl.name}.u"

    def x0(self, sigma0: float | np.ndarray) -> dict:
        """Initial differentiator state ``z = (σ(0), 0, …, 0)`` (batched if ``sigma0`` is an array)."""
        s = np.asarray(sigma0, dtype=float)
        z = np.zeros(s.shape + (self.diff.order + 1,))
        z[..., 0] = s
        return {self.diff.name: z}


def output_feedback(name: str, r: int, *, alpha: float, L: float, sample_period: float,
                    direction: float = 1.0, u_ff: float = 0.0, lam: Sequence[float] | None = None,
                    beta: Sequence[float] | None = None, discretization: str = "euler") -> OutputFeedback:
    """Build the differentiator + quasi-continuous controller pair for relative degree ``r``.

    Parameters
    ----------
    name : str
        Prefix of the two block names.
    r : int
        Relative degree of σ (>= 2; r = 1 needs no differentiator).
    alpha : float
        Controller magnitude (> 0); ``u = u_ff − direction·alpha·Ψ_(r−1)``.
    L : float
        Differentiator bound, L >= sup|σ^(r)| (eq. 18.20: L >= C + alpha K_M);
        see :func:`~slidingmode.algorithms.suggest_gains`.
    sample_period : float
        Sample period of both blocks [s].
    direction, u_ff : float
        Control direction sign(∂σ^(r)/∂u) and feed-forward.
    lam, beta : sequence of float, optional
        Differentiator gains (default Levant's table) and controller gains
        (default Levant's standard betas for r).
    discretization : str
        The differentiator's scheme: ``"euler"`` (the chapter's), ``"taylor"``
        or ``"implicit"``.

    Examples
    --------
    >>> of = output_feedback("exc", 3, alpha=20.0, L=200.0, sample_period=1e-3, direction=-1.0)
    >>> [b.name for b in of.blocks], of.input, of.output, of.connect
    (['exc_diff', 'exc_ctrl'], 'exc_diff.f', 'exc_ctrl.u', {'exc_ctrl.sigma': 'exc_diff.z'})
    """
    if not isinstance(r, int) or isinstance(r, bool) or r < 2:
        raise ValueError(f"output_feedback: r={r!r} must be an integer >= 2 (the relative degree)")
    if beta is None and r not in LEVANT_QC_BETA:
        raise ValueError(f"output_feedback: no standard beta for r={r} (r <= 5); pass beta with r - 1 entries")
    diff = Levant(f"{name}_diff", r - 1, LevantParams(L=L, lam=default_lam(r - 1) if lam is None else lam),
                  sample_period=sample_period, discretization=discretization)
    qcp = QuasiContinuousParams(alpha=alpha, direction=direction, u_ff=u_ff,
                                beta=LEVANT_QC_BETA[r] if beta is None else beta)
    ctrl = QuasiContinuous(f"{name}_ctrl", r, qcp, sample_period=sample_period)
    return OutputFeedback(diff, ctrl, {f"{ctrl.name}.sigma": f"{diff.name}.z"})
