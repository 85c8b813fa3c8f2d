"""Gain tables of Levant's differentiator (MODELS.md §2.1): cited values vs the exact conversion."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from slidingmode.algorithms._levant import (
    LEVANT_2003_SEQUENCE,
    MAX_TABULATED_ORDER,
    NONRECURSIVE_GAINS,
    RECURSIVE_SEQUENCE,
    default_lam,
    k_to_lam,
    lam_to_k,
    nonrecursive_coefficients,
    recursive_coefficients,
)


def test_default_lam_is_reversed_sequence_and_chapter_values():
    assert RECURSIVE_SEQUENCE == (1.1, 1.5, 2.0, 3.0, 5.0, 7.0, 10.0, 12.0)
    assert MAX_TABULATED_ORDER == 7
    assert_array_equal(default_lam(2), [2.0, 1.5, 1.1])  # eq. (18.20): λ3, λ2, λ1
    assert_array_equal(default_lam(1), [1.5, 1.1])  # standard STD
    for n in range(1, 8):
        lam = default_lam(n)
        assert lam.shape == (n + 1,) and lam[-1] == 1.1  # sign gain last


@pytest.mark.parametrize("n", range(1, 8))
def test_published_nonrecursive_table_equals_conversion(n):
    k = lam_to_k(default_lam(n))
    table = np.array(NONRECURSIVE_GAINS[n])
    assert table.shape == (n + 1,)
    assert_allclose(k, table, rtol=0, atol=0.005 + 1e-12)  # the table prints 2 decimals
    assert k[0] == default_lam(n)[0] and k[-1] == 1.1  # k[0] = lam[0], k[n] = lam[n] exactly


def test_n6_public_rounding_discrepancy():
    k3 = lam_to_k(default_lam(6))[3]
    assert round(k3, 2) == NONRECURSIVE_GAINS[6][3] == 101.95
    assert abs(k3 - 101.96) > 0.005  # the public table's 101.96 is a rounding slip


def test_levant_2003_sequence_n5():
    k = lam_to_k(default_lam(5, LEVANT_2003_SEQUENCE))
    assert_allclose(k, [8, 26.39, 34.93, 21.37, 6.93, 1.1], atol=0.005)


def test_k_to_lam_inverts_lam_to_k_and_batches():
    lam = np.array([default_lam(3), [4.0, 3.0, 2.0, 1.2]])
    assert_allclose(k_to_lam(lam_to_k(lam)), lam, rtol=1e-14)
    assert_allclose(lam_to_k(lam)[0], lam_to_k(default_lam(3)), rtol=0)


def test_chapter_absolute_coefficients():
    # MODELS.md §2.1: chapter gains as absolute coefficients k[j] L^((j+1)/(n+1))
    assert_allclose(nonrecursive_coefficients(default_lam(2), 200.0), [11.70, 72.55, 220.0], atol=0.005)
    assert_allclose(nonrecursive_coefficients(default_lam(2), 500.0), [15.87, 133.63, 550.0], atol=0.005)
    assert_allclose(recursive_coefficients(default_lam(2), 8.0), [4.0, 1.5 * 8**0.5, 8.8], rtol=1e-15)


def test_default_lam_rejects_untabulated_order():
    with pytest.raises(ValueError, match="order=8"):
        default_lam(8)
    with pytest.raises(ValueError, match="order=0"):
        default_lam(0)
