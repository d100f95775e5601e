"""cfpd_foam.physics.pairs.cells.candidate_pairs against brute force.

Every case compares the exact set and order of pairs with an O(N^2) numpy search
(float64, the same strict inequality |r_i - r_j| < a_i + a_j + reach); seeded.
"""

from __future__ import annotations

import numpy as np
import pytest

from cfpd_foam.physics.pairs.cells import candidate_pairs


def brute(pos, a, active, reach):
    """(I, J) of all active pairs i < j within a_i + a_j + reach, in (I, J) order."""
    idx = np.flatnonzero(active)
    Is, Js = [], []
    for s in range(0, idx.size, 250):
        rows = idx[s:s + 250]
        r2 = np.zeros((rows.size, idx.size))
        for k in range(3):
            r2 += (pos[rows, None, k] - pos[None, idx, k]) ** 2
        c = a[rows, None] + a[None, idx] + reach
        ok = (r2 < c * c) & (rows[:, None] < idx[None, :])
        ii, jj = np.nonzero(ok)
        Is.append(rows[ii])
        Js.append(idx[jj])
    if not Is:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    I = np.concatenate(Is)
    J = np.concatenate(Js)
    o = np.lexsort((J, I))
    return I[o], J[o]


def check(pos, a, active, reach):
    I, J = candidate_pairs(pos, a, active, reach)
    bi, bj = brute(pos, a, active, reach)
    assert I.dtype == np.int64 and J.dtype == np.int64
    np.testing.assert_array_equal(I, bi)
    np.testing.assert_array_equal(J, bj)
    return I.size


def spread(rng, n, box):
    return rng.uniform(0.0, box, (n, 3))


def clustered(rng, n, box, k=5):
    centres = rng.uniform(0.0, box, (k, 3))
    return centres[rng.integers(0, k, n)] + rng.normal(0.0, box / 30.0, (n, 3))


@pytest.mark.parametrize("n", [2, 10, 300, 10_000])
@pytest.mark.parametrize("layout", [spread, clustered])
@pytest.mark.parametrize("reach", [0.0, 3e-6])
def test_matches_brute_force(n, layout, reach):
    rng = np.random.default_rng(n + int(reach * 1e7) + (layout is spread))
    a = 1e-6 * 10.0 ** rng.uniform(0.0, 1.0, n)  # radii over a decade
    box = 4e-5 * max(n, 8) ** (1.0 / 3.0)
    pos = layout(rng, n, box)
    active = rng.random(n) < 0.9
    found = check(pos, a, active, reach)
    if n >= 300:
        assert found > 0  # the case tests something


def test_empty_single_and_inactive():
    e = np.empty((0, 3))
    I, J = candidate_pairs(e, np.empty(0), np.empty(0, bool), 1e-6)
    assert I.size == 0 and J.size == 0
    I, J = candidate_pairs(np.zeros((1, 3)), np.ones(1), np.ones(1, bool), 1.0)
    assert I.size == 0
    pos = np.zeros((3, 3))
    I, J = candidate_pairs(pos, np.ones(3), np.array([True, False, True]), 0.0)
    assert I.tolist() == [0] and J.tolist() == [2]
    # point particles, no reach: nothing can be closer than 0
    I, J = candidate_pairs(pos, np.zeros(3), np.ones(3, bool), 0.0)
    assert I.size == 0


def test_huge_domain():
    """Nanometre spheres spread over a kilometre (more than 2^21 cubes per axis): memory
    stays O(N) and close pairs are still found."""
    rng = np.random.default_rng(7)
    n = 2000
    pos = rng.uniform(-500.0, 500.0, (n, 3))
    a = np.full(n, 1e-9)
    # 50 touching pairs, at the far corners too
    pos[1::40] = pos[0::40][: pos[1::40].shape[0]] + np.array([1.5e-9, 0.0, 0.0])
    assert check(pos, a, np.ones(n, bool), 0.0) == 50


def test_lattice_exact_contacts():
    """Spheres on a cubic lattice of spacing 2a(1 + 1e-9): only the 3 N (minus the
    faces) nearest neighbours are within 2a + reach for reach just above the gap."""
    k = 12
    g = np.arange(k) * 2.0 * (1.0 + 1e-9)
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    a = np.ones(pos.shape[0])
    n = check(pos, a, np.ones(pos.shape[0], bool), 1e-8)
    assert n == 3 * k * k * (k - 1)


def test_bad_input():
    with pytest.raises(ValueError, match="non-finite position"):
        candidate_pairs(np.array([[0.0, np.nan, 0.0], [0, 0, 0]]), np.ones(2),
                        np.ones(2, bool), 0.0)
    with pytest.raises(ValueError, match="reach"):
        candidate_pairs(np.zeros((2, 3)), np.ones(2), np.ones(2, bool), -1.0)
    with pytest.raises(ValueError, match="radii"):
        candidate_pairs(np.zeros((2, 3)), np.array([1.0, -1.0]), np.ones(2, bool), 0.0)
    with pytest.raises(ValueError, match="pos must be"):
        candidate_pairs(np.zeros((2, 3)), np.ones(3), np.ones(2, bool), 0.0)
