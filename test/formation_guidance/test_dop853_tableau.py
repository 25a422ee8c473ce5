"""The package's DOP853 tableau against scipy's copy, and its order conditions."""

from __future__ import annotations

import numpy as np

from formation_guidance.dop853_tableau import N_STAGES, C, tableau


def test_tableau_equals_scipys() -> None:
    from scipy.integrate._ivp import dop853_coefficients as dop  # the test may read it

    A, B, E5, E3 = tableau()
    n = dop.N_STAGES
    assert n == N_STAGES
    np.testing.assert_array_equal(A, dop.A[:n, :n])
    np.testing.assert_array_equal(B, dop.B)
    np.testing.assert_array_equal(E5, dop.E5)
    np.testing.assert_array_equal(E3, dop.E3)
    np.testing.assert_array_equal(np.array(C), dop.C[:n])


def test_tableau_order_conditions() -> None:
    """Row sums give the nodes; B integrates t^k exactly for k < 8 (quadrature order)."""
    A, B, E5, E3 = tableau()
    c = np.array(C)
    np.testing.assert_allclose(A.sum(axis=1), c, atol=1e-14)
    for k in range(8):
        assert abs(B @ c**k - 1.0 / (k + 1)) < 1e-13, k
    # The error weightings are differences of weights: they sum to zero.
    assert abs(E5.sum()) < 1e-14 and abs(E3.sum()) < 1e-14
    assert not A.flags.writeable
