"""cfpd_foam.physics.pairs.random.pair_normal: symmetric, N(0, 1), uncorrelated.

400 000 numbers (2000 pairs x 200 steps): the mean has standard error 1/sqrt(n) =
1.6e-3 and the variance 2^0.5/sqrt(n) = 2.2e-3; the tests allow 5 standard errors.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from cfpd_foam.physics.pairs.random import pair_normal


@nb.njit(cache=True)
def _table(seed, steps, I, J):
    out = np.empty((steps, I.shape[0]))
    for s in range(steps):
        for p in range(I.shape[0]):
            out[s, p] = pair_normal(seed, s, I[p], J[p])
    return out


def _pairs(n, seed=0):
    rng = np.random.default_rng(seed)
    I = rng.integers(0, 10**6, n)
    J = I + rng.integers(1, 10**6, n)
    return I, J


def test_symmetric_and_deterministic():
    I, J = _pairs(2000)
    a = _table(7, 5, I, J)
    b = _table(7, 5, J, I)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, _table(7, 5, I, J))
    assert not np.array_equal(a, _table(8, 5, I, J))  # another seed, other numbers


def test_moments():
    I, J = _pairs(2000)
    x = _table(12345, 200, I, J).ravel()
    n = x.size
    se = 1.0 / np.sqrt(n)
    assert abs(x.mean()) < 5 * se
    assert abs(x.var() - 1.0) < 5 * np.sqrt(2.0) * se
    # fourth moment of a normal: 3 (standard error sqrt(96 / n))
    assert abs((x**4).mean() - 3.0) < 5 * np.sqrt(96.0 / n)
    # tails: P(|x| > 3) = 2.70e-3 (binomial error)
    p = 2.6998e-3
    assert abs((np.abs(x) > 3).mean() - p) < 5 * np.sqrt(p / n)


def test_uncorrelated_between_steps_and_neighbouring_pairs():
    """Consecutive steps, and pairs that differ by one index, are uncorrelated:
    |corr| < 5 / sqrt(n) with n = 2000 x 199."""
    I, J = _pairs(2000, seed=1)
    x = _table(3, 200, I, J)
    n = x[1:].size
    assert abs(np.corrcoef(x[1:].ravel(), x[:-1].ravel())[0, 1]) < 5 / np.sqrt(n)
    y = _table(3, 200, I, J + 1)
    assert abs(np.corrcoef(x.ravel(), y.ravel())[0, 1]) < 5 / np.sqrt(x.size)
    z = _table(3, 200, I + 1, J)
    assert abs(np.corrcoef(x.ravel(), z.ravel())[0, 1]) < 5 / np.sqrt(x.size)
