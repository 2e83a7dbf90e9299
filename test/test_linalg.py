"""Dense linear algebra on covariances (sins_ukf_core.linalg): symmetrising, the Cholesky factor
and its repair, the nearest positive-semidefinite matrix a message publishes, the positive
definite solve; each against its closed form or numpy's general routine."""

import math

import numpy as np
import pytest

from sins_ukf_core.linalg import (
    cholesky_or_none,
    nearest_positive_semidefinite,
    robust_cholesky,
    solve_positive_definite,
    symmetrize,
)


def random_spd(rng, n):
    a = rng.normal(size=(n, n))
    return a @ a.T + n * np.eye(n)


def test_symmetrize_is_exactly_symmetric_and_does_not_overflow():
    rng = np.random.default_rng(1)
    m = rng.normal(size=(3, 5, 5))
    out = symmetrize(m)
    np.testing.assert_array_equal(out, np.swapaxes(out, -1, -2))
    np.testing.assert_array_equal(out, 0.5 * (m + np.swapaxes(m, -1, -2)))  # halving is exact here
    big = np.array([[1e308, 1.5e308], [1.7e308, 1e308]])
    assert np.isfinite(symmetrize(big)).all() and symmetrize(big)[0, 1] == 1.6e308


def test_cholesky_or_none_for_one_matrix_and_for_a_stack():
    rng = np.random.default_rng(3)
    good = random_spd(rng, 6)
    factor = cholesky_or_none(good)
    np.testing.assert_allclose(factor @ factor.T, good, rtol=1e-12)
    np.testing.assert_array_equal(np.triu(factor, 1), 0.0)  # lower, the upper triangle cleaned
    stack = np.stack((good, 2.0 * good))
    np.testing.assert_allclose(cholesky_or_none(stack)[1], math.sqrt(2.0) * factor, rtol=1e-12)
    indefinite = good.copy()
    indefinite[0, 0] = -1.0
    assert cholesky_or_none(indefinite) is None
    assert cholesky_or_none(np.stack((good, indefinite))) is None


def test_cholesky_repair_is_counted_and_leaves_pd_matrices_alone():
    rng = np.random.default_rng(2)
    good = random_spd(rng, 6)
    chol, repairs = robust_cholesky(good)
    assert repairs == 0
    np.testing.assert_allclose(chol @ chol.T, good, rtol=1e-12)
    bad = good.copy()
    bad[0, 0] = -1.0  # indefinite
    chol, repairs = robust_cholesky(np.stack([good, bad]))
    assert repairs == 1
    assert np.isfinite(chol).all()
    np.testing.assert_allclose(chol[0] @ chol[0].T, good, rtol=1e-9)
    assert np.all(np.linalg.eigvalsh(chol[1] @ chol[1].T) > 0)


def test_solve_positive_definite_equals_the_general_solver():
    rng = np.random.default_rng(4)
    s, b = random_spd(rng, 6), rng.normal(size=(6, 4))
    np.testing.assert_allclose(solve_positive_definite(s, b), np.linalg.solve(s, b), rtol=1e-12)
    stack, bs = np.stack((s, 3.0 * s)), np.stack((b, b))
    np.testing.assert_allclose(solve_positive_definite(stack, bs)[1], np.linalg.solve(s, b) / 3.0,
                               rtol=1e-12)
    singular_looking = s.copy()
    singular_looking[0, 0] = -s[0, 0]  # not positive definite: the general solver still answers
    np.testing.assert_allclose(solve_positive_definite(singular_looking, b),
                               np.linalg.solve(singular_looking, b), rtol=1e-10)


def test_nearest_positive_semidefinite_repairs_and_refuses_nan():
    m = np.array([[1.0, 2.0], [2.0 + 1e-9, 1.0]])  # eigenvalues 3 and -1
    repaired = nearest_positive_semidefinite(m)
    np.testing.assert_array_equal(repaired, repaired.T)
    assert np.linalg.eigvalsh(repaired).min() >= -1e-12
    np.testing.assert_allclose(repaired, [[1.5, 1.5], [1.5, 1.5]], atol=1e-8)
    with pytest.raises(ValueError):
        nearest_positive_semidefinite(np.array([[math.nan]]))


def test_nearest_positive_semidefinite_keeps_a_positive_definite_matrix_and_repairs_each_of_a_stack_alone():
    pd = np.array([[4.0, 1.0], [1.0 + 2e-16, 3.0]])
    out = nearest_positive_semidefinite(pd)
    np.testing.assert_array_equal(out, out.T)
    np.testing.assert_allclose(out, [[4.0, 1.0], [1.0, 3.0]], rtol=0, atol=1e-15)  # only symmetrised
    indefinite = np.array([[1.0, 2.0], [2.0, 1.0]])
    stack = nearest_positive_semidefinite(np.stack((pd, indefinite)))
    np.testing.assert_array_equal(stack[0], out)  # the PD member untouched by its neighbour's repair
    np.testing.assert_allclose(stack[1], [[1.5, 1.5], [1.5, 1.5]], atol=1e-12)
    # regression (nightly fuzz): the Cholesky of this indefinite matrix overflowed without raising, so it
    # was returned as positive definite
    wide = nearest_positive_semidefinite(np.array([[1e-300, 0.0, 3.6e158], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]))
    assert np.isfinite(wide).all() and np.linalg.eigvalsh(wide / np.abs(wide).max()).min() >= -1e-12
    # regression: m + m.T overflowed to inf near the float maximum
    big = nearest_positive_semidefinite(np.diag([1e308, 1e308]))
    assert np.isfinite(big).all() and big[0, 0] == 1e308
