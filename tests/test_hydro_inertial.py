"""The inertial step with the full many-body resistance (cfpd_foam.physics.hydro.
inertial): the deterministic decay exp(-Mm^-1 R t), equipartition for a pair and a
cluster of 10 interacting spheres, and the velocity autocorrelation of a pair."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from cfpd_foam.physics.hydro import rpy
from cfpd_foam.physics.hydro.inertial import InertialPropagator, inertial_step

MU, KT, A, RHO = 1.0e-3, 4.11e-21, 1.0e-6, 2000.0


def _system(pos, a):
    """(mass (N,), inertia (N,), R (6N, 6N), Mm (6N,)) for solid spheres at pos with the
    RPY FT resistance R = M^-1."""
    m = RHO * 4.0 / 3.0 * math.pi * a**3
    inertia = 0.4 * m * a**2
    r = np.linalg.inv(rpy.rpy_mobility(pos, a, MU))
    r = 0.5 * (r + r.T)
    m6 = np.repeat(np.stack([m, inertia], axis=1), 3, axis=1).reshape(-1)
    return m, inertia, r, m6


def _pair():
    a = np.array([A, 0.7 * A])
    pos = np.array([[0.0, 0.0, 0.0], [2.2 * A, 0.5 * A, 0.0]])
    return pos, a


def test_deterministic_decay_is_the_matrix_exponential():
    """kT = 0, a force and an ambient flow: V(t) = W + exp(-Mm^-1 R t)(V0 - W) and
    X(t) - X0 = W t + (Mm^-1 R)^-1 (I - exp(-Mm^-1 R t))(V0 - W), W = U + R^-1 F,
    against scipy's expm for a coupled pair at t = 0.3, 1, 10 tau (to 1e-9): one step of
    any length is exact."""
    pos, a = _pair()
    m, inertia, r, m6 = _system(pos, a)
    rng = np.random.default_rng(4)
    v0 = rng.normal(size=(2, 6)) * 1e-4
    f = rng.normal(size=(2, 6)) * 1e-12
    f[:, 3:] *= 1e-6
    u = rng.normal(size=(2, 6)) * 1e-5
    w = u.reshape(-1) + np.linalg.solve(r, f.reshape(-1))
    amat = r / m6[:, None]
    tau = m[0] / (6 * math.pi * MU * a[0])
    for t in (0.3 * tau, tau, 10 * tau):
        disp, v = inertial_step(v0, m, inertia, r, f, u, kT=0.0, dt=t)
        e = expm(-amat * t)
        want_v = w + e @ (v0.reshape(-1) - w)
        want_x = w * t + np.linalg.solve(amat, (np.eye(12) - e) @ (v0.reshape(-1) - w))
        np.testing.assert_allclose(v.reshape(-1), want_v, rtol=0,
                                   atol=1e-9 * np.abs(want_v).max())
        np.testing.assert_allclose(disp.reshape(-1), want_x, rtol=0,
                                   atol=1e-9 * np.abs(want_x).max())


@pytest.mark.parametrize("n", [2, 10])
def test_equipartition_with_interactions(n):
    """A pair (r = 2.2 a) and a cluster of 10 spheres (radii 0.6-1 a, gaps down to
    0.1 a) with the RPY resistance, from rest, 6000 steps of dt = 3 / lambda_min (every
    mode decorrelates by e^-3 or more per step; 100 steps of burn-in): <m v^2> / kT = 1
    for each of the 6N degrees of freedom (translation and rotation).  Each mean has
    relative standard error sqrt(2 / 6000) (1 + 2 e^-6) = 1.8 %: each within 5 of them,
    and their average within 5 / sqrt(6N)."""
    rng = np.random.default_rng(100 + n)
    if n == 2:
        pos, a = _pair()
    else:
        a = A * rng.uniform(0.6, 1.0, n)
        pos = np.zeros((n, 3))
        k = 1
        while k < n:  # random non-overlapping cluster
            p = rng.uniform(0.0, 5.0 * A, 3)
            d = np.linalg.norm(pos[:k] - p, axis=1) - a[:k] - a[k]
            if d.min() > 0.1 * A:
                pos[k] = p
                k += 1
    m, inertia, r, m6 = _system(pos, a)
    lam = np.linalg.eigvalsh(r / np.sqrt(m6[:, None] * m6[None, :]))
    dt = 3.0 / lam[0]
    steps, burn = 6000, 100
    v = np.zeros((n, 6))
    zero = np.zeros((n, 6))
    acc = np.zeros(6 * n)
    # the configuration is held, so the step's decomposition is built once
    prop = InertialPropagator(m, inertia, r, kT=KT, dt=dt)
    for s in range(steps + burn):
        _d, v = prop.step(v, zero, zero, rng.standard_normal((2, 6 * n)))
        if s >= burn:
            acc += m6 * v.reshape(-1) ** 2
    ratio = acc / steps / KT
    se = math.sqrt(2.0 / steps) * (1 + 2 * math.exp(-6))
    assert np.all(np.abs(ratio - 1.0) < 5 * se), ratio
    assert abs(ratio.mean() - 1.0) < 5 * se / math.sqrt(6 * n)


def test_velocity_autocorrelation_of_a_pair():
    """<V(t) V(0)^T> = exp(-Mm^-1 R t) kT Mm^-1 for a coupled pair: 8000 independent
    equilibrium starts V(0) ~ N(0, kT Mm^-1) (one batch), one exact step of t = 0.5, 1 and 2 tau.
    In mass-weighted form C = Mm^1/2 <V(t) V(0)^T> Mm^1/2 / kT every entry has standard
    error <= sqrt(2 / 8000) = 0.016; each within 5 of them of the matrix exponential,
    whose pair (hydrodynamic) entries reach 0.07-0.18 here, above 5 errors (0.08): the coupling is
    resolved (with R's pair blocks dropped the test fails)."""
    pos, a = _pair()
    m, inertia, r, m6 = _system(pos, a)
    msq = np.sqrt(m6)
    rng = np.random.default_rng(77)
    samples = 8000
    tau = m[0] / (6 * math.pi * MU * a[0])
    zero = np.zeros((2, 6))
    off = 0.0
    for t in (0.5 * tau, tau, 2 * tau):
        want = msq[:, None] * expm(-(r / m6[:, None]) * t) / msq[None, :]
        v0 = rng.standard_normal((samples, 12)) * np.sqrt(KT / m6)
        prop = InertialPropagator(m, inertia, r, kT=KT, dt=t)
        _d, v = prop.step(v0.reshape(samples, 2, 6), zero, zero,
                          rng.standard_normal((2, samples, 12)))
        got = (msq * v.reshape(samples, 12)).T @ (msq * v0) / KT / samples
        assert np.abs(got - want).max() < 5 * math.sqrt(2.0 / samples), (t, got - want)
        off = max(off, np.abs(want[:6, 6:]).max())
    assert off > 0.15


def test_bad_input_is_a_clear_error():
    pos, a = _pair()
    m, inertia, r, _m6 = _system(pos, a)
    z = np.zeros((2, 6))
    with pytest.raises(ValueError, match="resistance must be"):
        inertial_step(z, m, inertia, r[:6, :6], z, z, kT=KT, dt=1e-6)
    with pytest.raises(ValueError, match="not positive definite"):
        inertial_step(z, m, inertia, -r, z, z, kT=KT, dt=1e-6)
    with pytest.raises(ValueError, match="needs z"):
        inertial_step(z, m, inertia, r, z, z, kT=KT, dt=1e-6)
