"""Tests of cfpd_foam.rng: SplitMix64 streams and ziggurat normals.

Statistical tolerances are 5 standard errors of the estimator (stated at each
check); all tests are seeded, so they are deterministic.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from scipy import stats

from cfpd_foam.rng import _ZIG_R, normal_pair_s, normal_s, seed_streams, uniform_s

M64 = 2**64
GAMMA = 0x9E3779B97F4A7C15


def splitmix64_reference(x: int, n: int) -> list[int]:
    """Vigna's splitmix64.c, in Python integers."""
    out = []
    for _ in range(n):
        x = (x + GAMMA) % M64
        z = x
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) % M64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) % M64
        out.append(z ^ (z >> 31))
    return out


@numba.njit(cache=True)
def _normals_parallel(states, n_per):
    """n_per normals of each stream (advances ``states``), as the kernels draw them."""
    out = np.empty((states.size, n_per))
    for i in numba.prange(states.size):
        s = states[i]
        for k in range(n_per):
            out[i, k], s = normal_s(s)
        states[i] = s
    return out


@numba.njit(cache=True, parallel=True)
def _normals_parallel_p(states, n_per):
    out = np.empty((states.size, n_per))
    for i in numba.prange(states.size):
        s = states[i]
        for k in range(n_per):
            out[i, k], s = normal_s(s)
        states[i] = s
    return out


@numba.njit(cache=True)
def _uniform_stream(s0, n):
    """(n uniforms from state s0, the state after them)."""
    out = np.empty(n)
    s = np.uint64(s0)
    for k in range(n):
        out[k], s = uniform_s(s)
    return out, s


@numba.njit(cache=True)
def _pair_stream(s0, n):
    """(n, 2) normal pairs from state s0."""
    out = np.empty((n, 2))
    s = np.uint64(s0)
    for k in range(n):
        out[k, 0], out[k, 1], s = normal_pair_s(s)
    return out


def test_splitmix64_matches_reference():
    # published first outputs for seed 1234567 (Rosetta Code "Splitmix64" task)
    known = [
        6457827717110365317,
        3203168211198807973,
        9817491932198370423,
        4593380528125082431,
        16408922859458223821,
    ]
    assert splitmix64_reference(1234567, 5) == known
    u, s = _uniform_stream(np.uint64(1234567), 5)
    expect = [((z >> 11) + 0.5) * 2.0**-53 for z in known]
    assert u.tolist() == expect
    assert int(s) == (1234567 + 5 * GAMMA) % M64


def test_uniforms_open_interval_and_moments():
    st = seed_streams(7, np.arange(1))
    n = 1_000_000
    u, _ = _uniform_stream(st[0], n)
    assert u.min() > 0.0 and u.max() < 1.0
    # mean: std 1/sqrt(12 n) = 2.9e-4; 5 sigma
    assert abs(u.mean() - 0.5) < 5.0 / math.sqrt(12.0 * n)
    # variance 1/12: std of the sample variance sqrt((1/80 - 1/144)/n) = 7.5e-5; 5 sigma
    assert abs(u.var() - 1.0 / 12.0) < 5.0 * math.sqrt((1.0 / 80 - 1.0 / 144) / n)
    # extreme words map inside (0, 1)
    for s in (2**64 - GAMMA, 0):
        v, _ = uniform_s(np.uint64(s))
        assert 0.0 < v < 1.0


def test_seed_streams_shape_dtype_determinism():
    ids = np.arange(1000, dtype=np.int64)
    s1 = seed_streams(42, ids)
    s2 = seed_streams(42, ids)
    assert s1.dtype == np.uint64 and s1.shape == (1000,)
    assert np.array_equal(s1, s2)
    assert np.unique(s1).size == s1.size
    # a particle's stream does not depend on the other ids in the call
    assert np.array_equal(seed_streams(42, ids[500:510]), s1[500:510])
    assert np.array_equal(seed_streams(42, ids.astype(np.uint64)), s1)
    assert not np.array_equal(seed_streams(43, ids), s1)
    # negative and huge seeds are reduced modulo 2^64
    assert np.array_equal(seed_streams(-1, ids[:3]), seed_streams(2**64 - 1, ids[:3]))


def test_seed_streams_validation():
    with pytest.raises(ValueError, match="1-D"):
        seed_streams(0, np.zeros((2, 2), dtype=np.int64))
    with pytest.raises(ValueError, match="integers"):
        seed_streams(0, np.array([0.5, 1.5]))
    assert seed_streams(0, np.array([], dtype=np.int64)).shape == (0,)


def test_stream_offsets_far_apart():
    """Streams are lagged copies of one Weyl sequence: check their starting points.

    The position of state s on the cycle is s * GAMMA^-1 mod 2^64.  For 1000
    random points the smallest gap exceeds 2^36 (6.9e10 draws) except with
    probability ~N^2 2^36 / 2^64 = 4e-3; neighbouring ids and seeds must not
    start near each other.
    """
    inv = pow(GAMMA, -1, M64)
    for seed in (0, 1):
        pos = sorted((int(s) * inv) % M64 for s in seed_streams(seed, np.arange(1000)))
        gaps = [pos[k + 1] - pos[k] for k in range(len(pos) - 1)] + [pos[0] + M64 - pos[-1]]
        assert min(gaps) > 2**36
    a = (int(seed_streams(0, np.arange(1))[0]) * inv) % M64
    b = (int(seed_streams(1, np.arange(1))[0]) * inv) % M64
    assert min((a - b) % M64, (b - a) % M64) > 2**40


def test_normal_moments_1e6():
    """Mean, variance, skewness and fourth moment of 1e6 normals (1000 streams x 1000).

    Standard errors for N(0, 1), n = 1e6: mean 1/sqrt(n) = 1e-3; variance
    sqrt(2/n) = 1.4e-3; third moment sqrt(15/n) = 3.9e-3; fourth moment
    sqrt((105 - 9)/n) = 9.8e-3.  Tolerance 5 sigma each.
    """
    st = seed_streams(2024, np.arange(1000))
    z = _normals_parallel(st, 1000).ravel()
    n = z.size
    assert abs(z.mean()) < 5.0 / math.sqrt(n)
    assert abs(z.var() - 1.0) < 5.0 * math.sqrt(2.0 / n)
    assert abs(np.mean(z**3)) < 5.0 * math.sqrt(15.0 / n)
    assert abs(np.mean(z**4) - 3.0) < 5.0 * math.sqrt(96.0 / n)
    # excess kurtosis estimate, for the record: |k| < 5 sqrt(24 / n) = 0.024
    assert abs(stats.kurtosis(z)) < 5.0 * math.sqrt(24.0 / n)


def test_normal_distribution_shape():
    """Chi-square of 1e6 single-stream normals in 100 equiprobable bins (99 dof).

    Fails if the p-value < 1e-6 (about 5 sigma); checks the ziggurat's
    layers and wedges.  The tail beyond R = 3.654 (own branch) is checked by
    its probability 2 Phi(-R) = 2.58e-4: in 1e7 draws 2580 +- 51, tolerance 5
    sigma, and by a chi-square of the tail in 10 equiprobable bins.
    """
    st = seed_streams(99, np.arange(1))
    z, s = _normal_stream(st[0], 1_000_000)
    edges = stats.norm.ppf(np.linspace(0.0, 1.0, 101))
    h, _ = np.histogram(z, bins=edges)
    chi2 = np.sum((h - z.size / 100) ** 2 / (z.size / 100))
    assert stats.chi2.sf(chi2, 99) > 1e-6

    z, _ = _normal_stream(s, 10_000_000)
    t = np.abs(z[np.abs(z) > _ZIG_R])
    p = 2.0 * stats.norm.sf(_ZIG_R)
    expect = p * z.size
    assert abs(t.size - expect) < 5.0 * math.sqrt(expect)
    q = stats.norm.isf(stats.norm.sf(_ZIG_R) * np.linspace(1.0, 0.0, 11))
    h, _ = np.histogram(t, bins=q)
    chi2 = np.sum((h - t.size / 10) ** 2 / (t.size / 10))
    assert stats.chi2.sf(chi2, 9) > 1e-6
    assert np.all(np.isfinite(z))


def test_normal_pair_members_independent():
    st = seed_streams(6, np.arange(1))
    pairs = _pair_stream(st[0], 100_000)
    # correlation std 1/sqrt(1e5) = 3.2e-3; 5 sigma
    assert abs(np.corrcoef(pairs[:, 0], pairs[:, 1])[0, 1]) < 5.0 / math.sqrt(pairs.shape[0])


def test_neighbouring_streams_uncorrelated():
    """Correlation between streams of neighbouring ids, and of neighbouring seeds.

    1000 ids x L = 1000 normals.  Each neighbour-pair correlation has standard
    error 1/sqrt(L) = 0.032: every one of the 999 must be below 5 sigma = 0.16
    (expected max ~3.3 sigma).  Pooled over all pairs (999 000 products) the
    mean product has standard error 1e-3: tolerance 5e-3.  Lag-1 (k vs k+1
    within a neighbour) products test that streams are not shifted copies.
    """
    L = 1000
    z = _normals_parallel(seed_streams(11, np.arange(1000)), L)
    c = np.sum(z[:-1] * z[1:], axis=1) / L
    assert np.max(np.abs(c)) < 5.0 / math.sqrt(L)
    assert abs(np.mean(c)) < 5.0 / math.sqrt(L * 999)
    lag = np.sum(z[:-1, :-1] * z[1:, 1:], axis=1) / (L - 1)
    lag_back = np.sum(z[:-1, 1:] * z[1:, :-1], axis=1) / (L - 1)
    assert abs(np.mean(lag)) < 5.0 / math.sqrt((L - 1) * 999)
    assert abs(np.mean(lag_back)) < 5.0 / math.sqrt((L - 1) * 999)
    # the same id under neighbouring seeds
    zs = np.stack([_normals_parallel(seed_streams(s, np.arange(1)), L)[0] for s in range(200)])
    cs = np.sum(zs[:-1] * zs[1:], axis=1) / L
    assert np.max(np.abs(cs)) < 5.0 / math.sqrt(L)
    assert abs(np.mean(cs)) < 5.0 / math.sqrt(L * 199)


def test_bit_reproducible_and_thread_independent():
    ids = np.arange(64)
    base = _normals_parallel(seed_streams(3, ids), 200)
    again = _normals_parallel(seed_streams(3, ids), 200)
    assert np.array_equal(base, again)
    old = numba.get_num_threads()
    try:
        for nt in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(nt)
            par = _normals_parallel_p(seed_streams(3, ids), 200)
            assert np.array_equal(par, base)
    finally:
        numba.set_num_threads(old)
    # a subset of particles draws exactly the same numbers
    sub = _normals_parallel(seed_streams(3, ids[10:20]), 200)
    assert np.array_equal(sub, base[10:20])


@numba.njit(cache=True)
def _normal_stream(s0, n):
    """(n normals from state s0, the state after them)."""
    out = np.empty(n)
    s = np.uint64(s0)
    for i in range(n):
        z, s = normal_s(s)
        out[i] = z
    return out, s


def test_normal_stream_golden_values():
    """The scalar ziggurat stream from state 12345 is pinned (2e6 draws, 503 of them in the
    tail): values recorded before the slow path was split off ``normal_s``, so any change
    of the stream (and of every seeded Brownian path) shows here."""
    z, _ = _normal_stream(12345, 2_000_000)
    assert z[:4].tolist() == [-0.17574913260643563, 0.13814878291656976, 0.29200969411943484,
                              0.17951101927779026]
    assert int(np.sum(np.abs(z) > _ZIG_R)) == 503
    assert float(z.sum()) == pytest.approx(141.39659530756774, rel=1e-12)
    assert float((z * z).sum()) == pytest.approx(1997863.5880879632, rel=1e-12)
