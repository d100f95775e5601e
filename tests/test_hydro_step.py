"""overdamped_step (cfpd_foam.physics.hydro.step): one sphere is Stokes, two spheres
sedimenting against the exact two-sphere results, a settling cloud against point-force
theory, and the errors a caller can make."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hydro_reference import stimson_jeffery

from cfpd_foam.physics.hydro import HydroOptions, overdamped_step

A, MU, KT, DT = 1.0e-6, 1.0e-3, 4.11e-21, 1.0e-3


def _step(pos, a, force, *, torque=None, u=None, omega=None, kT=0.0, options=None, seed=0,
          normals=None, gap=None):
    n = pos.shape[0]
    z3 = np.zeros((n, 3))
    return overdamped_step(
        pos, a, force, z3 if torque is None else torque, z3 if u is None else u,
        z3 if omega is None else omega, np.zeros((n, 3, 3)), mu=MU, kT=kT, dt=DT,
        normals=z3 if normals is None else normals,
        wall_gap=np.full(n, np.inf) if gap is None else gap,
        options=options or HydroOptions(), rng=np.random.default_rng(seed),
    )


def test_one_sphere_reproduces_stokes_and_the_self_path():
    """U + F/(6 pi mu a), Omega + T/(8 pi mu a^3) exactly; with Brownian motion on, the
    same draw as the non-interacting path (same seed, bit-identical)."""
    pos, a = np.array([[1e-5, 2e-5, 3e-5]]), np.array([1.7 * A])
    f, t = np.array([[1e-13, -2e-13, 3e-13]]), np.array([[2e-19, 1e-19, -1e-19]])
    u, w = np.array([[1e-4, 2e-4, -1e-4]]), np.array([[3.0, -1.0, 0.5]])
    s = _step(pos, a, f, torque=t, u=u, omega=w)
    np.testing.assert_allclose(s.velocity, u + f / (6 * math.pi * MU * a[0]), rtol=1e-14)
    np.testing.assert_allclose(s.angular_velocity, w + t / (8 * math.pi * MU * a[0] ** 3),
                               rtol=1e-14)
    np.testing.assert_allclose(s.displacement, s.velocity * DT, rtol=1e-14)
    on = _step(pos, a, f, torque=t, u=u, omega=w, kT=KT, seed=5)
    off = _step(pos, a, f, torque=t, u=u, omega=w, kT=KT, seed=5,
                options=HydroOptions(interactions=False))
    np.testing.assert_array_equal(on.displacement, off.displacement)
    np.testing.assert_array_equal(on.rotation, off.rotation)


@pytest.mark.parametrize("rho", [2.5, 3.0, 4.0, 6.0, 10.0])
def test_two_spheres_sedimenting(rho):
    """Two equal spheres with equal forces.  Along the line of centres the exact speed is
    U0 / lambda (Stimson & Jeffery 1926; 1.486 U0 at r/a = 2.5); RPY gives
    U0 (1 + 3/(2 rho) - 1/rho^3) and misses the exact series' -15/4 rho^-4 + 11/2 rho^-6
    (Batchelor 1976): asserted |U_RPY - U_exact| / U0 <= 1.1 x 15/4 rho^-4 (0.077 at 2.5,
    3.7e-4 at 10).  Across the line of centres the exact far-field speed is
    U0 (1 + 3/(4 rho) + 1/(2 rho^3) - 17/16 rho^-6 + ...) (Batchelor 1976); RPY keeps the
    first three terms exactly and misses 17/16 rho^-6 (0.0044 at 2.5)."""
    pos = np.array([[0.0, 0, 0], [rho * A, 0, 0]])
    a = np.full(2, A)
    u0 = 1e-13 / (6 * math.pi * MU * A)
    along = _step(pos, a, np.array([[1e-13, 0, 0]] * 2))
    across = _step(pos, a, np.array([[0, 0, 1e-13]] * 2))
    ua = along.velocity[:, 0] / u0
    uc = across.velocity[:, 2] / u0
    np.testing.assert_allclose(ua, 1 + 1.5 / rho - 1 / rho**3, rtol=1e-13)
    np.testing.assert_allclose(uc, 1 + 0.75 / rho + 0.5 / rho**3, rtol=1e-13)
    exact = 1 / stimson_jeffery(rho)
    assert np.all(np.abs(ua - exact) <= 1.1 * 15 / 4 / rho**4)
    assert np.all(np.abs(uc - (1 + 0.75 / rho + 0.5 / rho**3 - 17 / 16 / rho**6))
                  <= 17 / 16 / rho**6 + 1e-13)
    # a pair falling across its line of centres turns (the other's Stokeslet vorticity,
    # F x (x_1 - x_2) / (8 pi mu r^3): -y for sphere 1, +y for sphere 2)
    np.testing.assert_allclose(across.angular_velocity[:, 1] * A / u0,
                               [-0.75 / rho**2, 0.75 / rho**2], rtol=1e-12)
    assert along.n_overlaps == 0 and abs(along.min_gap - (rho - 2)) < 1e-12


def test_settling_cloud_falls_faster_by_point_force_theory():
    """N spheres uniform in a ball of radius R, each pulled by F: the mean speed is
    U0 (1 + (6/5)(N - 1) a / R) at leading order in a/R, the Hadamard-Rybczynski speed of a
    drop of the suspension's viscosity (Nitsche & Batchelor, J. Fluid Mech. 340, 161,
    1997).  N = 400, R = 40 a (N a / R = 10, volume fraction 0.6 %), 4 clouds: measured
    0.987-0.997 of the prediction (scatter 0.4 % between clouds, and the neglected
    O(a/R, phi) terms); asserted within 2.5 %."""
    n, r = 400, 40 * A
    rng = np.random.default_rng(1997)
    u0 = 1e-13 / (6 * math.pi * MU * A)
    means = []
    for _ in range(4):
        p = rng.normal(size=(n, 3))
        p *= (r * rng.uniform(0, 1, n) ** (1 / 3) / np.linalg.norm(p, axis=1))[:, None]
        f = np.zeros((n, 3))
        f[:, 2] = 1e-13
        s = _step(p, np.full(n, A), f, options=HydroOptions(sqrt_method="lanczos"))
        means.append(s.velocity[:, 2].mean() / u0 - 1)
    want = 1.2 * (n - 1) * A / r
    assert abs(np.mean(means) / want - 1) < 0.025, (means, want)


def test_overlaps_are_counted_not_fatal():
    """Coincident and overlapping spheres of equal and unequal radii: finite results (two
    coincident equal spheres make M singular; the factor is then the symmetric root)."""
    pos = np.array([[0.0, 0, 0], [0.0, 0, 0], [0.5 * A, 0, 0], [0.2 * A, 0.1 * A, 0]])
    a = np.array([A, A, 0.5 * A, 2 * A])
    for method in ("cholesky", "lanczos"):
        s = _step(pos, a, np.ones((4, 3)) * 1e-13, kT=KT,
                  options=HydroOptions(sqrt_method=method))
        assert np.all(np.isfinite(s.displacement)) and np.all(np.isfinite(s.rotation))
        assert s.n_overlaps == 6 and s.min_gap < -1 and s.method == method


def test_bad_input_is_a_clear_error():
    pos, a = np.zeros((2, 3)), np.full(2, A)
    with pytest.raises(ValueError, match="force must have shape"):
        _step(pos, a, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="radii"):
        _step(pos, -a, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="level 'FTX': expected one of"):
        HydroOptions(level="FTX")
    with pytest.raises(ValueError, match="sqrtMethod"):
        HydroOptions(sqrt_method="svd")
    with pytest.raises(ValueError, match="normals must be unit"):
        _step(pos, a, np.zeros((2, 3)), options=HydroOptions(wall_hindrance=True),
              gap=np.full(2, 2 * A))


def _near_wall(n, seed):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 4 * A, (n, 3))
    gap = A * rng.uniform(1.02, 2.5, n)
    pos[:, 2] = gap
    normals = np.zeros((n, 3))
    normals[:, 2] = 1.0
    return pos, gap, normals


def _response(pos, gap, normals, opts):
    """The mobility the step uses, column by column: velocities for unit forces/torques."""
    n = pos.shape[0]
    m = np.empty((6 * n, 6 * n))
    for k in range(6 * n):
        ft = np.zeros(6 * n)
        ft[k] = 1.0
        ft = ft.reshape(n, 6)
        s = _step(pos, np.full(n, A), ft[:, :3], torque=ft[:, 3:], options=opts,
                  normals=normals, gap=gap)
        drift = _step(pos, np.full(n, A), np.zeros((n, 3)), options=opts, normals=normals,
                      gap=gap)
        m[:, k] = np.concatenate([s.velocity - drift.velocity,
                                  s.angular_velocity - drift.angular_velocity], 1).reshape(-1)
    return m


def test_walls_with_interactions_dense_and_matrix_free_agree():
    """Near a wall with interactions on, the dense and the matrix-free (Lanczos) paths give
    the same deterministic velocities (to round-off), the mobility they apply is
    symmetric with the hindered self blocks, and the drift is kT dmu_n/dh n."""
    pos, gap, normals = _near_wall(5, 1)
    dense = HydroOptions(wall_hindrance=True, sqrt_method="cholesky")
    free = HydroOptions(wall_hindrance=True, sqrt_method="lanczos", dense_max_n=1)
    m = _response(pos, gap, normals, dense)
    np.testing.assert_allclose(m, _response(pos, gap, normals, free), rtol=1e-10,
                               atol=1e-12 * np.abs(m).max())
    np.testing.assert_allclose(m, m.T, rtol=1e-10, atol=1e-12 * np.abs(m).max())
    from cfpd_foam.physics.hydro.wall import normal_mobility, parallel_mobility
    mt0 = 1 / (6 * math.pi * MU * A)
    for i in range(5):
        assert abs(m[6 * i + 2, 6 * i + 2] / mt0 - normal_mobility(gap[i], A)[0]) < 1e-12
        assert abs(m[6 * i, 6 * i] / mt0 - parallel_mobility(gap[i], A)[0]) < 1e-12
    # the drift kT dmu_n/dh n, the only non-zero part of kT div M (module docstring)
    s = _step(pos, np.full(5, A), np.zeros((5, 3)), kT=KT, options=dense, normals=normals,
              gap=gap)
    want = [KT * mt0 * normal_mobility(g, A)[1] for g in gap]
    np.testing.assert_allclose(s.velocity[:, 2], want, rtol=1e-12)
    np.testing.assert_array_equal(s.velocity[:, :2], 0.0)


@pytest.mark.parametrize("method", ["cholesky", "lanczos"])
def test_walls_with_interactions_fluctuation_dissipation(method):
    """The Brownian part of the step near a wall (displacement minus velocity dt) has the
    covariance 2 kT M' dt of the mobility M' the same step applies to forces (measured
    column by column): 3 spheres, 2000 samples, each entry within 5 sigma (see
    test_hydro_brownian for the variance of a sample covariance)."""
    n, samples = 3, 2000
    pos, gap, normals = _near_wall(n, 2)
    opts = HydroOptions(wall_hindrance=True, sqrt_method=method)
    want = 2 * KT * DT * _response(pos, gap, normals, opts)
    rng = np.random.default_rng(9)
    z3 = np.zeros((n, 3))
    out = np.empty((samples, 6 * n))
    for k in range(samples):
        s = overdamped_step(pos, np.full(n, A), z3, z3, z3, z3, np.zeros((n, 3, 3)), mu=MU,
                            kT=KT, dt=DT, normals=normals, wall_gap=gap, options=opts, rng=rng)
        out[k] = np.concatenate([s.displacement - s.velocity * DT,
                                 s.rotation - s.angular_velocity * DT], 1).reshape(-1)
    got = out.T @ out / samples
    d = np.sqrt(np.diag(want))
    z = (got - want) / np.sqrt((np.outer(d**2, d**2) + want**2) / samples)
    assert np.max(np.abs(z)) < 5.0


def test_one_sphere_matches_the_engines_overdamped_integrator():
    """The engine's overdamped update (integrators.ou: d = w dt + s_od z, s_od from
    overdamped_coefficients with tau = m / (6 pi mu a)) and overdamped_step for one sphere
    with interactions on: the same deterministic displacement and the same noise
    amplitude for the same normals (drawn here from the step's own generator)."""
    from cfpd_foam.integrators.ou import ou_step, overdamped_coefficients
    from cfpd_foam.rng import seed_streams

    a, m = 1.3 * A, 1e-14
    pos, f = np.array([[0.0, 0, 0]]), np.array([[1e-13, -2e-13, 5e-14]])
    u = np.array([[1e-5, 0.0, -2e-5]])
    s = _step(pos, np.array([a]), f, u=u)
    beta = 6 * math.pi * MU * a
    g = u[0] + f[0] / beta
    d = ou_step(*g, 0.0, 0.0, 0.0, DT, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, True, False,
                seed_streams(1, np.arange(1))[0])
    np.testing.assert_allclose(s.displacement[0], d[:3], rtol=1e-14)
    noisy = _step(pos, np.array([a]), f, u=u, kT=KT, seed=3)
    xi = np.random.default_rng(3).standard_normal((1, 6))
    s_od = overdamped_coefficients(DT, m / beta, KT / m)
    np.testing.assert_allclose(noisy.displacement[0] - noisy.velocity[0] * DT, s_od * xi[0, :3],
                               rtol=1e-12)


def test_caller_supplied_normals():
    """xi (N, 6) given by the caller gives the same step as the generator that drew it."""
    rng = np.random.default_rng(4)
    pos, a = rng.uniform(0, 5 * A, (6, 3)), np.full(6, A)
    xi = np.random.default_rng(8).standard_normal((6, 6))
    z3 = np.zeros((6, 3))
    kw = dict(mu=MU, kT=KT, dt=DT, normals=z3, wall_gap=np.full(6, np.inf),
              options=HydroOptions())
    one = overdamped_step(pos, a, z3, z3, z3, z3, np.zeros((6, 3, 3)), rng=None, xi=xi, **kw)
    two = overdamped_step(pos, a, z3, z3, z3, z3, np.zeros((6, 3, 3)),
                          rng=np.random.default_rng(8), **kw)
    np.testing.assert_array_equal(one.displacement, two.displacement)
    with pytest.raises(ValueError, match="needs rng or xi"):
        overdamped_step(pos, a, z3, z3, z3, z3, np.zeros((6, 3, 3)), rng=None, **kw)
