"""The Butcher tableaux satisfy their structure and the order conditions of their declared order (issue 20 §6).

As SciPy's ``test_rk`` checks its tables: strictly lower-triangular ``a``, nodes equal to the row sums
(``c_i = sum_j a_ij``), and the rooted-tree order conditions up to ``order`` (Butcher 2016, §31), with the
first condition of ``order + 1`` violated where the table declares less than 4, so the declared order is
the table's order. The engine's convergence tests (``test_engine.py``) read the orders from the table.
"""

from __future__ import annotations

import numpy as np
import pytest

from slidingmode.engine import TABLEAUX


def _arrays(tab):
    s = tab.stages
    A = np.zeros((s, s))
    for i, row in enumerate(tab.a):
        A[i, :len(row)] = row
    return A, np.array(tab.b), np.array(tab.c)


def _conditions(A, b, c):
    """Order -> [(sum, expected)] for the rooted trees of that order (up to 4)."""
    return {1: [(b.sum(), 1.0)],
            2: [(b @ c, 1 / 2)],
            3: [(b @ c**2, 1 / 3), (b @ A @ c, 1 / 6)],
            4: [(b @ c**3, 1 / 4), (b @ (c * (A @ c)), 1 / 8), (b @ A @ c**2, 1 / 12), (b @ A @ A @ c, 1 / 24)]}


@pytest.mark.parametrize("name", sorted(TABLEAUX))
def test_tableau_structure_and_order_conditions(name):
    tab = TABLEAUX[name]
    assert tab.name == name and len(tab.a) == len(tab.c) == tab.stages >= 1
    assert all(len(row) == i for i, row in enumerate(tab.a)), "a must be strictly lower triangular (explicit)"
    A, b, c = _arrays(tab)
    np.testing.assert_allclose(A.sum(axis=1), c, atol=1e-15, err_msg="c_i = sum_j a_ij")
    conds = _conditions(A, b, c)
    for order in range(1, tab.order + 1):
        for got, want in conds[order]:
            assert got == pytest.approx(want, abs=1e-14), (name, order)
    if tab.order < 4:  # not of a higher order than it says
        assert any(abs(got - want) > 1e-3 for got, want in conds[tab.order + 1]), name
