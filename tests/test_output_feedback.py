"""Output feedback (eqs. 18.19-18.20): QC r-sliding controller fed by Levant's differentiator in one diagram."""

from __future__ import annotations

import numpy as np
import pytest

from slidingmode import Diagram, Grid, SimConfig, simulate
from slidingmode.analysis import loglog_fit
from slidingmode.blocks import Sine, SineParams, Sum, output_feedback
from slidingmode.plants import IntegratorChain


def chain_loop(r, tau, *, alpha, L, discretization="taylor"):
    """σ^(r) = 0.5 sin t + u with only σ measured, closed by the differentiator + QC pair."""
    of = output_feedback("of", r, alpha=alpha, L=L, sample_period=tau, discretization=discretization)
    blocks = [IntegratorChain("chain", r), Sine("d", SineParams(amplitude=0.5, frequency=1 / (2 * np.pi))),
              Sum("rhs", signs="++"), of]
    connect = {"rhs.u0": "d.y", "rhs.u1": "of.u", "chain.u": "rhs.y", "of.sigma": "chain.y[0]"}
    return Diagram(blocks, connect=connect), of


@pytest.mark.parametrize("r, alpha, L", [(2, 4.0, 10.0), (3, 10.0, 30.0)])
def test_output_feedback_accuracy_scales_with_tau_to_the_r(r, alpha, L):
    taus = np.array([4e-3, 2e-3, 1e-3])
    sup = []
    for tau in taus:
        loop, of = chain_loop(r, float(tau), alpha=alpha, L=L)
        x0 = np.zeros(r)
        x0[0] = 1.0
        res = simulate(loop, {"chain": x0, **of.x0(1.0)}, grid=Grid(dt=float(tau) / 4, T=20.0),
                       config=SimConfig(record=["chain.y"], decimation=4))
        assert res.ok
        tail = res.time >= 12.0
        sup.append(np.max(np.abs(res["chain.y"][tail, 0])))
    fit = loglog_fit(taus, np.array(sup))
    # Levant 2005: sup|σ| <= μ τ^r for output feedback with an exact-order differentiator
    assert abs(fit.slope - r) < 0.4, (fit, sup)


def test_output_feedback_rejects_bad_relative_degree():
    with pytest.raises(ValueError, match="r=1 must be an integer >= 2"):
        output_feedback("x", 1, alpha=1.0, L=1.0, sample_period=1e-3)
