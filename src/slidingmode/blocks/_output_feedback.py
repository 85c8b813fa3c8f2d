"""Output-feedback r-sliding control: a quasi-continuous controller fed by Levant's differentiator.

The pair of eqs. (18.19)–(18.20): the order-(r-1) robust exact differentiator
estimates σ, σ̇, …, σ^(r-1) from samples of σ, and the quasi-continuous
controller (18.15) uses the estimates in place of the true derivatives.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from slidingmode.algorithms._levant import default_lam
from slidingmode.algorithms._quasi_continuous import LEVANT_QC_BETA
from slidingmode.blocks._controllers import QuasiContinuous, QuasiContinuousParams
from slidingmode.blocks._differentiators import Levant, LevantParams
from slidingmode.subsystem import Subsystem

__all__ = ["OutputFeedback", "output_feedback"]


class OutputFeedback(Subsystem):
    """The output-feedback loop as a subsystem: input port ``sigma``, output port ``u``.

    Inner blocks ``diff`` (a :class:`~slidingmode.blocks.Levant` of order
    r - 1, fed by ``sigma``) and ``ctrl`` (a
    :class:`~slidingmode.blocks.QuasiContinuous` of order r reading
    ``diff.z``, its ``u`` the port ``u``). In a diagram they are
    ``"<name>.diff"`` and ``"<name>.ctrl"``: ``"<name>.diff.L"``,
    ``"<name>.ctrl.alpha"``, ``"<name>.ctrl.u"``, ``"<name>.diff.x.z0"``.
    Built by :func:`output_feedback`.
    """

    def __init__(self, name: str, diff: Levant, ctrl: QuasiContinuous) -> None:
        if (diff.name, ctrl.name) != ("diff", "ctrl"):
            raise ValueError(f"OutputFeedback '{name}': the inner blocks must be named 'diff' and 'ctrl', "
                             f"got {diff.name!r} and {ctrl.name!r}")
        super().__init__(name, [diff, ctrl], {"ctrl.sigma": "diff.z"},
                         inputs={"sigma": "diff.f"}, outputs={"u": "ctrl.u"})

    @property
    def diff(self) -> Levant:
        """The differentiator (the block as built, named ``diff``)."""
        return self.block("diff")

    @property
    def ctrl(self) -> QuasiContinuous:
        """The controller (the block as built, named ``ctrl``)."""
        return self.block("ctrl")

    def x0(self, sigma0: float | np.ndarray, *, within: str | None = None) -> dict:
        """Initial differentiator state ``z = (σ(0), 0, …, 0)`` keyed by its path (batched if ``sigma0`` is).

        ``within`` is the path of the subsystem holding this one, if any
        (``within="g2"`` gives the key ``"g2.<name>.diff"``).

        Examples
        --------
        >>> output_feedback("exc", 3, alpha=20.0, L=200.0, sample_period=1e-3).x0(0.2, within="g2")
        {'g2.exc.diff': array([0.2, 0. , 0. ])}
        """
        s = np.asarray(sigma0, dtype=float)
        z = np.zeros(s.shape + (self.diff.order + 1,))
        z[..., 0] = s
        path = self.name if within is None else f"{within}.{self.name}"
        return {f"{path}.diff": z}


def output_feedback(name: str, r: int, *, alpha: float, L: float, sample_period: float,
                    direction: float = 1.0, u_ff: float = 0.0, lam: Sequence[float] | None = None,
                    beta: Sequence[float] | None = None, discretization: str = "euler") -> OutputFeedback:
    """Build the differentiator + quasi-continuous controller pair for relative degree ``r``.

    Parameters
    ----------
    name : str
        Name of the subsystem (the prefix of its blocks' paths ``<name>.diff``,
        ``<name>.ctrl``).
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

    Returns
    -------
    OutputFeedback
        A :class:`~slidingmode.subsystem.Subsystem` with input port ``sigma``
        and output port ``u``; wire it as ``"<name>.sigma"`` and ``"<name>.u"``.

    Examples
    --------
    >>> of = output_feedback("exc", 3, alpha=20.0, L=200.0, sample_period=1e-3, direction=-1.0)
    >>> of.paths, of.inputs, of.outputs, of.input_map, of.output_map
    (['diff', 'ctrl'], {'sigma': 1}, {'u': 1}, {'sigma': ['diff.f']}, {'u': 'ctrl.u'})
    """
    if not isinstance(r, int) or isinstance(r, bool) or r < 2:
        raise ValueError(f"output_feedback: r={r!r} must be an integer >= 2 (the relative degree)")
    if beta is None and r not in LEVANT_QC_BETA:
        raise ValueError(f"output_feedback: no standard beta for r={r} (r <= 5); pass beta with r - 1 entries")
    diff = Levant("diff", r - 1, LevantParams(L=L, lam=default_lam(r - 1) if lam is None else lam),
                  sample_period=sample_period, discretization=discretization)
    qcp = QuasiContinuousParams(alpha=alpha, direction=direction, u_ff=u_ff,
                                beta=LEVANT_QC_BETA[r] if beta is None else beta)
    ctrl = QuasiContinuous("ctrl", r, qcp, sample_period=sample_period)
    return OutputFeedback(name, diff, ctrl)
