"""Wall-hindered self mobility (cfpd_foam.physics.hydro.wall) and the Brownian step near
a wall through overdamped_step: hindered MSDs, drift, and a uniform equilibrium density."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cfpd_foam.physics.hydro import HydroOptions, overdamped_step, wall

A, MU, KT = 1.0e-6, 1.0e-3, 4.11e-21
D0 = KT / (6 * math.pi * MU * A)
HS = (1.001, 1.01, 1.05, 1.1, 1.2, 1.5, 2.0, 3.0, 5.0, 10.0)


@pytest.mark.parametrize("ha", HS)
def test_normal_against_brenner(ha):
    """Bevan & Prieve's formula within 0.75 % of Brenner's exact series (summed until a
    term is below 1e-14 of the sum; largest deviation measured 0.70 % at h/a = 1.05-1.1)."""
    exact = wall.normal_brenner(ha * A, A)
    f, _ = wall.normal_mobility(ha * A, A)
    assert abs(f / exact - 1) < 7.5e-3


def test_brenner_series_limits():
    """Far from the wall Brenner's series tends to the reflection result
    1 - 9/8 x + 1/2 x^3 (x = a/h; Lorentz 1907, next term O(x^4) ~ 1e-5 at h/a = 20), and
    near contact to the lubrication limit gap/a (Cox & Brenner 1967: 1/lambda -> eps)."""
    x = 1 / 20
    assert abs(wall.normal_brenner(20 * A, A) - (1 - 9 / 8 * x + 0.5 * x**3)) < 2e-5
    eps = 1e-4
    assert abs(wall.normal_brenner((1 + eps) * A, A) / eps - 1) < 0.01


@pytest.mark.parametrize("ha", (2.0, 3.0, 5.0, 10.0))
def test_parallel_far_is_faxen(ha):
    """Far from the wall the parallel mobility is Faxen's series and the rotation
    1 - 5/16 x^3 (Goldman, Cox & Brenner 1967); rotation about the normal tends to
    Jeffery's 1 - x^3/8 (next term O(x^6)).  Above gap 3 eps_c (0.05, 0.2 a) the
    far forms are used alone: equal to round-off."""
    x = 1 / ha
    faxen = 1 - 9 / 16 * x + x**3 / 8 - 45 / 256 * x**4 - x**5 / 16
    assert abs(wall.parallel_mobility(ha * A, A)[0] - faxen) < 1e-15
    assert abs(wall.rotation_parallel(ha * A, A)[0] - (1 - 5 / 16 * x**3)) < 1e-15
    assert abs(wall.rotation_normal(ha * A, A)[0] - (1 - x**3 / 8)) < 0.3 * x**6 + 1e-12


@pytest.mark.parametrize("ha", (1.0 + 1e-4, 1.001, 1.1, 1.5, 2.0, 5.0, 20.0, 1e3))
def test_rotation_normal_is_jefferys_series(ha):
    """The Chebyshev recurrence of ``rotation_normal`` sums Jeffery's series
    1/f = sum_k (sinh alpha / sinh k alpha)^3, cosh alpha = h/a, evaluated here term by
    term with hyperbolic functions to 1e-16 (the k-th term falls as e^(-3(k-1) alpha),
    or as k^-3 near contact, where 10^5 terms leave 5e-11): equal to 1e-10 relative."""
    al = math.acosh(ha)
    k = np.arange(1, 100_001, dtype=float)
    k = k[k * al < 300]
    s = float(np.sum((math.sinh(al) / np.sinh(k * al)) ** 3))
    assert abs(wall.rotation_normal(ha * A, A)[0] * s - 1) < 1e-10


def test_near_contact_limits():
    """At eps = gap/a = 1e-5 the parallel and rotational mobilities are the torque-free
    (force-free) inversions of Goldman, Cox & Brenner's lubrication resistances, and the
    rotation about the normal tends to 1/zeta(3) = 0.8319 (Jeffery 1915)."""
    eps = 1e-5
    lg = math.log(1 / eps)
    ftt, ftr, frr = 8 / 15 * lg + 0.9588, 2 / 15 * lg + 0.2526, 2 / 5 * lg + 0.3817
    h = (1 + eps) * A
    assert abs(wall.parallel_mobility(h, A)[0] * (ftt - 0.75 * ftr**2 / frr) - 1) < 1e-9
    assert abs(wall.rotation_parallel(h, A)[0] * (frr - 0.75 * ftr**2 / ftt) - 1) < 1e-9
    assert abs(wall.rotation_normal(h, A)[0] - 1 / 1.2020569031595942) < 2e-3


@pytest.mark.parametrize(
    "fn", [wall.normal_mobility, wall.parallel_mobility, wall.rotation_parallel,
           wall.rotation_normal],
)
def test_derivatives(fn):
    """df/dh against central differences (step 1e-7 a: error ~1e-7 relative) at gaps
    across the blend and far away; f in (0, 1], increasing in h."""
    for ha in (1.001, 1.006, 1.01, 1.016, 1.03, 1.07, 1.1, 1.2, 2.0, 5.0):
        h, dh = ha * A, 1e-7 * A
        f, d = fn(h, A)
        fd = (fn(h + dh, A)[0] - fn(h - dh, A)[0]) / (2 * dh)
        assert 0 < f <= 1 and d > 0
        assert abs(d - fd) < 1e-6 * abs(fd) + 1e-9 / A
    assert fn(math.inf, A) == (1.0, 0.0)


def _walkers(z, kT, dt, seed, wall_on=True):
    n = z.shape[0]
    pos = np.zeros((n, 3))
    pos[:, 2] = z
    z3 = np.zeros((n, 3))
    normals = np.zeros((n, 3))
    normals[:, 2] = 1.0
    return overdamped_step(
        pos, np.full(n, A), z3, z3, z3, z3, np.zeros((n, 3, 3)), mu=MU, kT=kT, dt=dt,
        normals=normals, wall_gap=z.copy(),
        options=HydroOptions(interactions=False, wall_hindrance=wall_on),
        rng=np.random.default_rng(seed),
    )


@pytest.mark.parametrize("ha", (1.1, 1.5, 3.0))
def test_hindered_msd_and_drift(ha):
    """One step of 40 000 independent spheres at height h: <dx^2>, <dy^2> = 2 D0 f_par dt,
    <dz'^2> = 2 D0 f_n dt (dz' = dz - <dz>), <dz> = D0 df_n/dh dt (the drift kT dmu/dh).
    Variance estimates have relative error sqrt(2/n) = 0.7 %: asserted within 3 %; the
    mean drift within 4 standard errors."""
    n, dt = 40000, 1e-4
    z = np.full(n, ha * A)
    s = _walkers(z, KT, dt, seed=int(ha * 10))
    fn, dfn = wall.normal_mobility(ha * A, A)
    fp, _ = wall.parallel_mobility(ha * A, A)
    d = s.displacement
    for k in (0, 1):
        assert abs(np.mean(d[:, k] ** 2) / (2 * D0 * fp * dt) - 1) < 0.03
    assert abs(np.var(d[:, 2]) / (2 * D0 * fn * dt) - 1) < 0.03
    se = math.sqrt(2 * D0 * fn * dt / n)
    assert abs(np.mean(d[:, 2]) - D0 * dfn * dt) < 4 * se
    assert s.method == "self" and s.n_wall_contacts == 0


def _density(drift: bool):
    """10 000 spheres uniform in a <= z <= 2 a above a wall, reflected at both ends, 400
    steps with rms free step 0.03 a: histogram of z in 20 bins."""
    n, lo, hi = 10000, A, 2 * A
    dt = (0.03 * A) ** 2 / (2 * D0)
    rng = np.random.default_rng(11)
    z = rng.uniform(lo, hi, n)
    for k in range(400):
        s = _walkers(z, KT, dt, seed=1000 + k)
        dz = s.displacement[:, 2]
        if not drift:
            dz = dz - s.velocity[:, 2] * dt
        z = z + dz
        z = np.where(z < lo, 2 * lo - z, z)
        z = np.where(z > hi, 2 * hi - z, z)
    counts, _ = np.histogram(z, bins=20, range=(lo, hi))
    return counts, n / 20


def test_uniform_density_near_wall():
    """With the drift kT dmu_n/dh n the equilibrium density stays uniform: chi^2 of 20
    bins (19 degrees of freedom, p = 1e-3 at 43.8) below 43.8.  Without it (the same steps
    minus the drift), particles pile up at the wall (Ito's spurious accumulation) and
    chi^2 is far above (the test can tell the difference).  400 steps cover 4 relaxation
    times (0.1 a)^2 / D_n of the first bins (D_n = 0.09 D0 at h/a = 1.1)."""
    counts, want = _density(drift=True)
    chi2 = float(np.sum((counts - want) ** 2 / want))
    assert chi2 < 43.8, (chi2, counts)
    bad, _ = _density(drift=False)
    chi2_bad = float(np.sum((bad - want) ** 2 / want))
    assert chi2_bad > 200.0 and bad[0] > 1.2 * want, (chi2_bad, bad)


@pytest.mark.parametrize("interactions", [False, True])
def test_settling_toward_wall_slows_as_brenner(interactions):
    """A sphere pulled toward the wall (force -F n) moves at F/(6 pi mu a) / lambda(h),
    within the formula's 0.75 % of Brenner's series; with interactions on (partners
    10^5 a apart, adding < 3/4 x 10^-5 x sqrt(f_j / f_i) x 1.8 < 1e-4), the self blocks
    of the scaled grand mobility are the hindered ones."""
    hs = np.array([1.05, 1.2, 2.0, 4.0]) * A
    n = hs.shape[0]
    pos = np.zeros((n, 3))
    pos[:, 0] = np.arange(n) * 1e5 * A
    pos[:, 2] = hs
    normals = np.zeros((n, 3))
    normals[:, 2] = 1.0
    force = np.zeros((n, 3))
    force[:, 2] = -1e-13
    z3 = np.zeros((n, 3))
    s = overdamped_step(
        pos, np.full(n, A), force, z3, z3, z3, np.zeros((n, 3, 3)), mu=MU, kT=0.0, dt=1e-3,
        normals=normals, wall_gap=hs,
        options=HydroOptions(interactions=interactions, wall_hindrance=True),
        rng=np.random.default_rng(0),
    )
    u0 = 1e-13 / (6 * math.pi * MU * A)
    for i, h in enumerate(hs):
        exact = wall.normal_brenner(h, A)
        tol = 7.5e-3 + (1e-4 if interactions else 0.0)
        assert abs(-s.velocity[i, 2] / u0 / exact - 1) < tol


def test_translation_rotation_coupling_limits_and_positive_definite():
    """The wall's coupling mobility g = 6 pi mu a^2 mu_rt: beyond the blending band it is
    the method-of-reflections term 3/32 (a/h)^4 (Goldman, Cox & Brenner 1967; Swan &
    Brady 2007) at h/a = 1.1, 2, 5, 10 (to 1e-15), below it the inverted lubrication
    resistances of Goldman, Cox & Brenner, 3/4 f_tr / (f_tt f_rr - 3/4 f_tr^2), at gaps
    1e-5, 1e-4, 1e-3 a, which vanishes at contact like 1 / (2 ln(1/eps)) (within 20 % at
    eps = 1e-5, where the O(1) constants still matter); continuous with its derivative
    (central differences of step 1e-4 of the gap, 1e-5 relative); and the 2 x 2 block of
    translation parallel to the wall and rotation about the axis parallel to it stays
    positive definite at every gap (g^2 < 3/4 f_par f_rot at 2000 gaps from 1e-6 a to 1e3 a)."""
    for ha in (1.1, 2.0, 5.0, 10.0):
        assert abs(wall.coupling_mobility(ha * A, A)[0] - 3 / 32 / ha**4) < 1e-15
    for eps in (1e-5, 1e-4, 1e-3):
        lg = math.log(1 / eps)
        ftt, ftr, frr = 8 / 15 * lg + 0.9588, 2 / 15 * lg + 0.2526, 2 / 5 * lg + 0.3817
        want = 0.75 * ftr / (ftt * frr - 0.75 * ftr**2)
        assert abs(wall.coupling_mobility((1 + eps) * A, A)[0] - want) < 1e-12
    assert abs(wall.coupling_mobility((1 + 1e-5) * A, A)[0] * 2 * math.log(1e5) - 1) < 0.2
    for eps in np.geomspace(1e-6, 1e3, 2000):
        h = (1 + eps) * A
        g = wall.coupling_mobility(h, A)[0]
        fp = wall.parallel_mobility(h, A)[0]
        fr = wall.rotation_parallel(h, A)[0]
        assert g > 0.0 and g * g < 0.75 * fp * fr
        if eps > 1e-5:
            d = 1e-4 * eps * A
            num = (wall.coupling_mobility(h + d, A)[0] - wall.coupling_mobility(h - d, A)[0])
            assert abs(num / (2 * d) - wall.coupling_mobility(h, A)[1]) < 1e-5 * (
                abs(wall.coupling_mobility(h, A)[1]) + g / A)


def test_sphere_pushed_along_the_wall_rotates_in_the_step():
    """overdamped_step, one sphere at a gap of 0.05 a above a wall (normal +z),
    interactions off: a force along x turns it about +y (rolling) at g F / (6 pi mu a^2)
    and a torque about y moves it along +x at g T / (6 pi mu a^2), g the coupling
    mobility; 6000 Brownian steps have the covariance <dx dphi_y> = 2 kT dt mu_rt within
    5 standard errors (and it is > 10 errors from zero: without the coupling it fails)."""
    from cfpd_foam.physics.hydro import HydroOptions, overdamped_step

    mu, kT, dt = 1e-3, 4.11e-21, 1e-3
    h = 1.05 * A
    g = wall.coupling_mobility(h, A)[0]
    c = g / (6 * math.pi * mu * A**2)
    pos = np.array([[0.0, 0.0, h]])
    nrm = np.array([[0.0, 0.0, 1.0]])
    opts = HydroOptions(wall_hindrance=True, interactions=False)
    z3 = np.zeros((1, 3))

    def step(f, t, kT_=0.0, rng=None):
        return overdamped_step(pos, np.array([A]), f, t, z3, z3, np.zeros((1, 3, 3)), mu=mu,
                               kT=kT_, dt=dt, normals=nrm, wall_gap=np.array([h]),
                               options=opts, rng=rng)

    base = step(z3, z3)
    s = step(np.array([[1e-13, 0.0, 0.0]]), z3)
    np.testing.assert_allclose(s.angular_velocity[0] - base.angular_velocity[0],
                               [0.0, c * 1e-13, 0.0], rtol=1e-12, atol=1e-30)
    s = step(z3, np.array([[0.0, 1e-19, 0.0]]))
    np.testing.assert_allclose(s.velocity[0] - base.velocity[0], [c * 1e-19, 0.0, 0.0],
                               rtol=1e-12, atol=1e-30)
    rng = np.random.default_rng(8)
    n = 6000
    xs = np.empty(n)
    ps = np.empty(n)
    for k in range(n):
        s = step(z3, z3, kT, rng)
        xs[k] = s.displacement[0, 0] - base.velocity[0, 0] * dt
        ps[k] = s.rotation[0, 1]
    prod = xs * ps
    err = prod.std() / math.sqrt(n)
    want = 2 * kT * dt * c
    assert abs(prod.mean() - want) < 5 * err
    assert want > 10 * err
