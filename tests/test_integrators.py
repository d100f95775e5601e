"""Tests of cfpd_foam.integrators against the theory of the Langevin equation.

The coefficients and quaternion helpers are tested directly; every statistical and
dynamical test drives the engine itself (``cfpd_foam.drivers``) through ``engine_free``:
particles far from the walls of a 2 mm box whose vertex fields are a uniform or linear
flow (interpolated exactly), so that the update that runs is the update that is tested.

Units SI.  Reference particle: a = 0.5 um, rho = 1000 kg/m^3 in water
(mu = 1e-3 Pa s) at T = 300 K: D = kT/(6 pi mu a) = 4.4e-13 m^2/s,
tau = 2 rho a^2 / (9 mu) = 5.6e-8 s, D_r = kT/(8 pi mu a^3) = 1.3 rad^2/s.

Statistical checks use 5 standard errors of the estimator (derived in each
test; seeded, so deterministic); deterministic checks use 1e-12 relative.
"""

from __future__ import annotations

import math
from decimal import Decimal, getcontext

import numba
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cfpd_foam.drivers import advance, pack_terms, setup_run
from cfpd_foam.drivers.kernels import N_COEF, step_coefficients
from cfpd_foam.flow import build_flow
from cfpd_foam.integrators import (
    AUTO_OVERDAMPED_X,
    SCHEME_EXACT,
    SCHEME_OVERDAMPED,
    SCHEME_TRACER,
    choose_scheme,
    ou_coefficients,
    overdamped_coefficients,
    quat_from_rotvec,
    quat_mul,
    quat_rotate_vector,
    rotate_quat,
)
from cfpd_foam.mesh import locate
from cfpd_foam.meshgen import box_mesh
from cfpd_foam.particles import ACTIVE, make_particles
from cfpd_foam.physics.parts import RunContext

KT = 1.380649e-23 * 300.0
MU = 1.0e-3
A = 0.5e-6
RHO = 1000.0
G_ACC = 9.81


def sphere(a=A, rho=RHO, mu=MU):
    """m, I, tau, tau_r, D, D_r of a solid sphere."""
    m = rho * 4.0 / 3.0 * math.pi * a**3
    inertia = 0.4 * m * a * a
    beta = 6.0 * math.pi * mu * a
    beta_r = 8.0 * math.pi * mu * a**3
    return m, inertia, m / beta, inertia / beta_r, KT / beta, KT / beta_r


def msd_theory(t, D, tau):
    """3-D MSD of the stationary OU process, 6D [t - tau (1 - e^-t/tau)]."""
    return 6.0 * D * (t + tau * np.expm1(-t / tau))


def g_exact(x):
    """2x - 3 + 4e^-x - e^-2x, accurately (reference for the tests)."""
    x = np.asarray(x, dtype=float)
    em1 = -np.expm1(-x)
    small = 2.0 / 3.0 * x**3 * (1 - 0.75 * x + 0.35 * x**2 - x**3 / 8 + 31 / 840 * x**4)
    return np.where(x < 1e-3, small, 2.0 * (x - em1) - em1**2)


# ----------------------------------------------------------------------------------------------
# coefficients
# ----------------------------------------------------------------------------------------------


def _reference_moments(x: float):
    """<dv^2>, <dr dv>, <dr^2> in units kT/m = tau = 1, and e^-x, 1 - e^-x, to 50 digits."""
    getcontext().prec = 50
    X = Decimal(repr(x))
    e = (-X).exp()
    e2 = (-2 * X).exp()
    return (1 - e2), (1 - e) ** 2, 2 * X - 3 + 4 * e - e2, e, 1 - e


@pytest.mark.parametrize("x", np.logspace(-8, 8, 33).tolist() + [0.4999, 0.5, 0.5001, 700, 800])
def test_ou_coefficients_match_high_precision(x):
    """Cholesky factors reproduce the exact covariances to a few ulp for 1e-8 <= x <= 1e8."""
    tau, kTm = 2.0e-7, 3.0e-6
    e1, f1, s_rr, s_vr, s_vv = ou_coefficients(x * tau, tau, kTm)
    vv, rv, rr, e, em1 = (float(q) for q in _reference_moments(x))
    rel = 1e-14
    assert e1 == pytest.approx(e, rel=rel, abs=1e-300)
    assert f1 == pytest.approx(tau * em1, rel=rel)
    assert s_rr**2 == pytest.approx(kTm * tau**2 * rr, rel=rel)
    assert s_rr * s_vr == pytest.approx(kTm * tau * rv, rel=rel)
    assert s_vr**2 + s_vv**2 == pytest.approx(kTm * vv, rel=rel)
    assert s_vv >= 0.0


def test_coefficients_limits_and_schemes():
    tau, kTm = 1.0e-7, 2.0e-6
    # kT = 0: exact zeros, no NaN (no 0/0)
    for x in (1e-8, 1.0, 1e8):
        c = ou_coefficients(x * tau, tau, 0.0)
        assert c[2:] == (0.0, 0.0, 0.0)
        assert np.all(np.isfinite(c))
    # dt = 0: identity
    assert ou_coefficients(0.0, tau, kTm) == (1.0, 0.0, 0.0, 0.0, 0.0)
    # x -> inf: the overdamped limit, s_rr^2 = 2 D dt (1 - 3/(2x)), v thermalised
    dt = 1e8 * tau
    e1, f1, s_rr, s_vr, s_vv = ou_coefficients(dt, tau, kTm)
    s_r = overdamped_coefficients(dt, tau, kTm)
    assert s_r == pytest.approx(math.sqrt(2.0 * kTm * tau * dt), rel=1e-15)
    assert s_rr**2 / s_r**2 == pytest.approx(1.0 - 1.5e-8, rel=1e-14)
    assert e1 == 0.0 and s_vv == pytest.approx(math.sqrt(kTm * (1 - 1 / (2e8 - 3))), rel=1e-15)
    e1, f1, s_rr, s_vr, s_vv = ou_coefficients(1.0, 0.0, kTm)  # tau = 0: x = inf
    assert (e1, f1, s_rr, s_vr) == (0.0, 0.0, 0.0, 0.0)
    # the engine's per-particle table holds exactly these coefficients
    m = 1e-15
    a = (m / (RHO * 4.0 / 3.0 * math.pi)) ** (1 / 3)
    beta = 6.0 * math.pi * MU * a
    out = np.empty((3, N_COEF))
    step_coefficients(np.array([0, 1, 2], np.int8), np.full(3, a), np.full(3, m),
                      np.full(3, 0.4 * m * a * a), np.ones(3), MU, kTm * m, dt, True, True, out)
    assert tuple(out[0, 1:6]) == ou_coefficients(dt, m / beta, kTm)
    assert out[1, 6] == overdamped_coefficients(dt, m / beta, kTm)
    assert np.all(out[2] == 0.0)                     # tracer: no resistance, no noise


def test_choose_scheme_and_validation():
    tau = np.array([1.0, 1e-2, 1e-3, 1e-4])
    s = choose_scheme(1.0, tau, "auto")
    assert s.dtype == np.int8
    x = 1.0 / tau
    assert np.array_equal(s == SCHEME_EXACT, x <= AUTO_OVERDAMPED_X)
    assert np.all(choose_scheme(1.0, tau, "exact") == SCHEME_EXACT)
    assert np.all(choose_scheme(1.0, tau, "overdamped") == SCHEME_OVERDAMPED)
    assert np.all(choose_scheme(1.0, tau, "tracer") == SCHEME_TRACER)
    assert choose_scheme(1.0, 2.0).shape == (1,)
    with pytest.raises(ValueError, match="one of"):
        choose_scheme(1.0, tau, "leapfrog")
    for bad_dt in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="dt"):
            choose_scheme(bad_dt, tau)
    with pytest.raises(ValueError, match="tau"):
        choose_scheme(1.0, np.array([1.0, -1.0]))
    with pytest.raises(ValueError, match="scalar"):
        choose_scheme(np.array([1.0, 2.0]), tau)


# ----------------------------------------------------------------------------------------------
# quaternions
# ----------------------------------------------------------------------------------------------


def _scipy_quat(rv):
    x, y, z, w = Rotation.from_rotvec(rv).as_quat()
    return np.array([w, x, y, z])


def test_quaternion_helpers_against_scipy():
    rng = np.random.default_rng(1)
    for scale in (1e-12, 1e-4, 0.05, 0.0999, 0.1001, 1.0, 3.0, 10.0):
        for _ in range(20):
            rv = rng.normal(size=3)
            rv *= scale / np.linalg.norm(rv)
            q = np.array(quat_from_rotvec(*rv))
            ref = _scipy_quat(rv)
            if ref[0] * q[0] < 0:  # same rotation, opposite sign
                ref = -ref
            assert np.allclose(q, ref, rtol=0, atol=2e-16)
            assert abs(np.dot(q, q) - 1.0) < 1e-15
            v = rng.normal(size=3)
            assert np.allclose(quat_rotate_vector(*q, *v), Rotation.from_rotvec(rv).apply(v),
                               rtol=0, atol=1e-15 * np.linalg.norm(v))
    assert quat_from_rotvec(0.0, 0.0, 0.0) == (1.0, 0.0, 0.0, 0.0)
    # composition: rotate_quat(q, th) = dq(th) q, i.e. first q then th (lab frame)
    q0 = _scipy_quat([0.3, -0.2, 0.9])
    th = np.array([1.1, 0.4, -2.0])
    q1 = np.array(rotate_quat(*q0, *th))
    ref = Rotation.from_rotvec(th) * Rotation.from_rotvec([0.3, -0.2, 0.9])
    x, y, z, w = ref.as_quat()
    assert np.allclose(q1 * np.sign(q1[0] * w), [w, x, y, z], atol=1e-15)
    assert np.allclose(quat_mul(*q0, 1.0, 0.0, 0.0, 0.0), q0, atol=0)
    # back and forth returns the orientation; the norm does not drift
    q2 = np.array(rotate_quat(*q1, *(-th)))
    assert np.allclose(q2, q0, atol=1e-15)
    q = np.array([1.0, 0.0, 0.0, 0.0])
    for _ in range(20000):
        q = np.array(rotate_quat(*q, *rng.normal(scale=0.5, size=3)))
    assert abs(np.dot(q, q) - 1.0) < 1e-15


# ----------------------------------------------------------------------------------------------
# the engine in free space
# ----------------------------------------------------------------------------------------------

_BOX = {}


def _box(U0, G):
    key = (tuple(np.ravel(U0)), tuple(np.ravel(G)))
    if key not in _BOX:
        # 2 mm, far beyond every displacement here, small enough that the linear vertex
        # field interpolates to 1e-14 of U at the particles; the origin (where most tests
        # start) lies inside a tet, not on the edges the 6-tet split shares
        mesh = box_mesh((3, 3, 3), (-1.1e-3, -0.97e-3, -1.03e-3), (0.93e-3, 1.07e-3, 1.01e-3))
        P = mesh.points.shape[0]
        U = np.asarray(U0, float)[None, :] + mesh.points @ np.asarray(G, float).T
        _BOX[key] = mesh, build_flow(mesh, U, np.broadcast_to(G, (P, 3, 3)).copy(), RHO, MU)
    return _BOX[key]


def engine_free(r0, a, m, inertia, mu, kT, dt, n_steps, v0=None, omega0=None,
                U0=(0.0, 0.0, 0.0), G=None, F=None, scheme="exact", seed=0,
                record_every=None, driver="fused", rotation=True):
    """Spheres of radius a [m] and mass m [kg] (solid: inertia = 0.4 m a^2) at r0 (N, 3)
    [m], moved by the engine for n_steps of dt [s] in the flow U = U0 + G x of a 2 mm box
    (walls never reached; mu must be MU).  F (3,) [N]: a constant force on each, applied
    as the gravity term with g = F / (m (1 - rho_f / rho_p)).  Returns the records
    {t, r, v, omega, q} every ``record_every`` steps (first and last always)."""
    assert mu == MU and inertia == pytest.approx(0.4 * m * a * a, rel=1e-12)
    mesh, flow = _box(U0, np.zeros((3, 3)) if G is None else G)
    r0 = np.atleast_2d(np.asarray(r0, float))
    rho_p = m / (4.0 / 3.0 * math.pi * a**3)
    p = make_particles(r0, a, rho_p, locate(mesh, r0), seed=seed)
    if v0 is not None:
        p.v[:] = v0
    if omega0 is not None:
        p.omega[:] = omega0
    tau = p.m / (6.0 * math.pi * MU * p.a)
    sch = (np.full(p.n, SCHEME_TRACER, np.int8) if scheme == "tracer"
           else choose_scheme(dt, tau, scheme))
    terms = {}
    if F is not None:
        g = np.asarray(F, float) / (p.m[0] * (1.0 - RHO / rho_p))
        terms = pack_terms({"gravity": {}}, RunContext(RHO, MU, tuple(g), 300.0))
    setup = setup_run(mesh, p, dt=dt, mu=MU, rho_f=RHO, kT=kT, scheme=sch, terms=terms,
                      driver=driver, rotation=rotation)
    every = record_every or n_steps
    rec = {k: [getattr(p, k).copy()] for k in ("r", "v", "omega", "q")}
    t = [0.0]
    done = 0
    while done < n_steps:
        k = min(every, n_steps - done)
        advance(mesh, flow, p, setup, k, done * dt)
        done += k
        t.append(done * dt)
        for key in rec:
            rec[key].append(getattr(p, key).copy())
    assert np.all(p.fate == ACTIVE)
    out = {k: np.array(v) for k, v in rec.items()}
    out["t"] = np.array(t)
    out["scheme"] = sch
    out["stats"] = setup.stats
    return out


# ----------------------------------------------------------------------------------------------
# (a) free diffusion MSD at any dt / tau
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "x, scheme, n_steps, every",
    [
        (0.01, "exact", 2000, 100),
        (1.0, "exact", 300, 15),
        (100.0, "exact", 100, 5),
        (1e4, "exact", 40, 2),
        (1e4, "auto", 40, 2),  # -> overdamped
    ],
)
def test_free_diffusion_msd(x, scheme, n_steps, every):
    """MSD(t) = 6D[t - tau(1 - e^-t/tau)] of the engine's translation at any dt / tau.

    N = 10^4 particles, initial v and omega Maxwellian (stationary process).
    |dr|^2 is sigma^2 chi^2_3 at each t, so the sample MSD has relative
    standard error sqrt(2/(3N)) = 0.82 %; tolerance 5 sigma = 4.1 % at each of
    the 20 recorded times.  (Rotation: ``test_rotational_diffusion_cos_theta`` and
    ``test_equipartition_from_rest``.)
    """
    n = 10_000
    m, inertia, tau, tau_r, D, D_r = sphere()
    rng = np.random.default_rng(12)
    v0 = rng.normal(scale=math.sqrt(KT / m), size=(n, 3))
    w0 = rng.normal(scale=math.sqrt(KT / inertia), size=(n, 3))
    dt = x * tau
    out = engine_free(np.zeros((n, 3)), A, m, inertia, MU, KT, dt, n_steps, v0=v0, omega0=w0,
                        scheme=scheme, seed=int(x * 10) + len(scheme), record_every=every)
    expect_t = SCHEME_EXACT if (scheme == "exact" or x <= AUTO_OVERDAMPED_X) else SCHEME_OVERDAMPED
    assert np.all(out["scheme"] == expect_t)
    t = out["t"][1:]
    tol = 5.0 * math.sqrt(2.0 / (3.0 * n))
    msd = np.mean(np.sum(out["r"][1:] ** 2, axis=2), axis=1)
    assert np.max(np.abs(msd / msd_theory(t, D, tau) - 1.0)) < tol


def test_single_step_joint_covariance():
    """One exact step from v = w: sample covariance of (dr, dv) vs the theory.

    N = 10^5 particles x 3 components.  Sample variance of a Gaussian has
    relative standard error sqrt(2/n_s); a sample covariance c of (a, b) has
    standard error sqrt((s_a^2 s_b^2 + c^2)/n_s); n_s = 3 N; 5 sigma.
    """
    n = 100_000
    m, inertia, tau, tau_r, D, D_r = sphere()
    kTm = KT / m
    for x in (0.01, 1.0, 100.0):
        out = engine_free(np.zeros((n, 3)), A, m, inertia, MU, KT, x * tau, 1,
                            scheme="exact", seed=3)
        dr = out["r"][1].ravel()
        dv = out["v"][1].ravel()
        ns = dr.size
        vv = kTm * -math.expm1(-2 * x)
        rr = kTm * tau**2 * float(g_exact(x))
        rv = kTm * tau * math.expm1(-x) ** 2
        assert abs(np.mean(dv * dv) / vv - 1) < 5 * math.sqrt(2 / ns)
        assert abs(np.mean(dr * dr) / rr - 1) < 5 * math.sqrt(2 / ns)
        assert abs(np.mean(dr * dv) - rv) < 5 * math.sqrt((rr * vv + rv * rv) / ns)


# ----------------------------------------------------------------------------------------------
# (b) equipartition and velocity autocorrelation
# ----------------------------------------------------------------------------------------------


def test_equipartition_from_rest():
    """<v_x^2>(t) = (kT/m)(1 - e^-2t/tau) from v = 0, and the same for omega with kT/I, tau_r.

    dt/tau = 0.1, N = 10^4; 3N Gaussian components per time: relative
    standard error sqrt(2/(3N)) = 0.82 %, tolerance 5 sigma at 20 times.
    """
    n = 10_000
    m, inertia, tau, tau_r, D, D_r = sphere()
    out = engine_free(np.zeros((n, 3)), A, m, inertia, MU, KT, 0.1 * tau, 200,
                        scheme="exact", seed=21, record_every=10)
    t = out["t"][1:]
    tol = 5.0 * math.sqrt(2.0 / (3.0 * n))
    v2 = np.mean(out["v"][1:] ** 2, axis=(1, 2))
    assert np.max(np.abs(v2 / (KT / m * -np.expm1(-2 * t / tau)) - 1)) < tol
    w2 = np.mean(out["omega"][1:] ** 2, axis=(1, 2))
    assert np.max(np.abs(w2 / (KT / inertia * -np.expm1(-2 * t / tau_r)) - 1)) < tol
    # late times: equilibrium
    assert abs(v2[-1] / (KT / m) - 1) < tol


def test_velocity_autocorrelation():
    """C(t) = <v(0).v(t)> / (3 kT/m) = e^-t/tau from a Maxwellian start (and e^-t/tau_r for omega).

    For unit-variance Gaussians with correlation rho the product has variance
    1 + rho^2, so C has standard error sqrt((1 + rho^2)/(3N)); N = 2 10^4,
    tolerance 5 sigma (absolute) at 20 times.
    """
    n = 20_000
    m, inertia, tau, tau_r, D, D_r = sphere()
    rng = np.random.default_rng(5)
    v0 = rng.normal(scale=math.sqrt(KT / m), size=(n, 3))
    w0 = rng.normal(scale=math.sqrt(KT / inertia), size=(n, 3))
    out = engine_free(np.zeros((n, 3)), A, m, inertia, MU, KT, 0.2 * tau, 100, v0=v0,
                        omega0=w0, scheme="exact", seed=22, record_every=5)
    t = out["t"]
    for key, kTm, tt in (("v", KT / m, tau), ("omega", KT / inertia, tau_r)):
        c = np.mean(np.sum(out[key] * out[key][0], axis=2), axis=1) / (3 * kTm)
        rho = np.exp(-t / tt)
        assert np.all(np.abs(c - rho) < 5.0 * np.sqrt((1 + rho**2) / (3 * n)))


# ----------------------------------------------------------------------------------------------
# (c) rotational diffusion of a body axis
# ----------------------------------------------------------------------------------------------


def _body_z_cos(q):
    """z-component of the body z axis, R(q) e_z, for (..., 4) quaternions = cos(theta) from e_z."""
    return 1.0 - 2.0 * (q[..., 1] ** 2 + q[..., 2] ** 2)


@pytest.mark.parametrize("scheme", ["overdamped", "exact"])
def test_rotational_diffusion_cos_theta(scheme):
    """<cos theta(t)> = exp(-2 D_r t) for a body axis, tracked through the quaternion.

    D_r dt = 1e-3 (dt/tau_r ~ 5e4; 'exact' is forced at that ratio too), t up to
    D_r t = 0.5.  Var(cos theta) = (1 + 2 e^-6D_r t)/3 - e^-4D_r t; standard error
    sqrt(Var/N), N = 2 10^4, tolerance 5 sigma at 20 times.  The rotation-vector
    update's bias (decay rate low by D_r dt / 6 = 1.7e-4) is far below that.
    """
    n = 20_000
    m, inertia, tau, tau_r, D, D_r = sphere()
    dt = 1e-3 / D_r
    out = engine_free(np.zeros((n, 3)), A, m, inertia, MU, KT, dt, 500, scheme=scheme,
                        seed=31, record_every=25)
    t = out["t"]
    c = _body_z_cos(out["q"])
    # the formula agrees with quat_rotate_vector
    q = out["q"][-1, 0]
    assert _body_z_cos(q) == pytest.approx(quat_rotate_vector(*q, 0.0, 0.0, 1.0)[2], abs=1e-15)
    mean = c.mean(axis=1)
    var = (1 + 2 * np.exp(-6 * D_r * t)) / 3 - np.exp(-4 * D_r * t)
    assert np.all(np.abs(mean - np.exp(-2 * D_r * t)) <= 5.0 * np.sqrt(var / n) + 1e-15)
    assert np.allclose(np.sum(out["q"] ** 2, axis=2), 1.0, atol=1e-14)


def test_rotation_vector_step_bias_large_steps():
    """Documents the large-step bias: one Gaussian rotation vector per step.

    With theta ~ N(0, s^2 I), s^2 = 2 D_r dt, <cos> per step is
    lambda = (1 + 2(1 - s^2) e^{-s^2/2}) / 3 (the exact process: e^{-s^2}).  At
    D_r dt = 0.25 and n = 3 steps lambda^3 = 0.208 vs exp(-1.5) = 0.223.
    N = 10^5, standard error from the sample variance; 5 sigma agreement with
    lambda^n, and the exact value is > 5 sigma away (the bias is real).
    """
    n = 100_000
    m, inertia, tau, tau_r, D, D_r = sphere()
    dt = 0.25 / D_r
    out = engine_free(np.zeros((n, 3)), A, m, inertia, MU, KT, dt, 3, scheme="overdamped",
                        seed=32)
    c = _body_z_cos(out["q"][-1])
    se = c.std() / math.sqrt(n)
    s2 = 2 * D_r * dt
    lam = (1 + 2 * (1 - s2) * math.exp(-s2 / 2)) / 3
    assert abs(c.mean() - lam**3) < 5 * se
    assert abs(c.mean() - math.exp(-3 * s2)) > 5 * se


# ----------------------------------------------------------------------------------------------
# (d) terminal settling
# ----------------------------------------------------------------------------------------------


def _settling(a, rho_p):
    m, inertia, tau, tau_r, D, D_r = sphere(a, rho_p)
    F = -(rho_p - RHO) * 4.0 / 3.0 * math.pi * a**3 * G_ACC
    w = 2.0 * (rho_p - RHO) * G_ACC * a * a / (9.0 * MU)
    return m, inertia, tau, D, np.array([0.0, 0.0, F]), w


def test_settling_deterministic():
    """kT = 0: v_z = -w_s (1 - e^-t/tau), z = -w_s [t - tau(1 - e^-t/tau)] (exact, dt/tau = 0.1),
    and v_z = -w_s, z = -w_s t (overdamped), to 1e-12; w_s = 2 (rho_p - rho_f) g a^2 / (9 mu)."""
    m, inertia, tau, D, F, w = _settling(A, 2000.0)
    out = engine_free(np.zeros((2, 3)), A, m, inertia, MU, 0.0, 0.1 * tau, 200, F=F,
                        scheme="exact", record_every=10)
    t = out["t"][:, None]
    assert np.allclose(out["v"][:, :, 2], w * np.expm1(-t / tau), rtol=1e-12, atol=0)
    assert np.allclose(out["r"][:, :, 2], -w * (t + tau * np.expm1(-t / tau)), rtol=1e-12, atol=0)
    assert np.all(out["r"][:, :, :2] == 0.0)
    out = engine_free(np.zeros((2, 3)), A, m, inertia, MU, 0.0, 1e4 * tau, 50, F=F,
                        scheme="overdamped")
    assert np.allclose(out["v"][1:, :, 2], -w, rtol=1e-14, atol=0)
    assert np.allclose(out["r"][:, :, 2], -w * out["t"][:, None], rtol=1e-12, atol=0)


@pytest.mark.parametrize("scheme", ["auto", "exact"])
def test_settling_brownian_large_dt(scheme):
    """With noise, dt = 1e-4 s (dt/tau = 1800: 'auto' is overdamped; 'exact' forced).

    N = 10^4, 200 steps: mean z(t) = -w_s [t - tau(1 - e^-t/tau)]; the mean of N
    has standard error sqrt(<dz^2>/N), <dz^2> = (kT/m) tau^2 g(t/tau) (exact) or
    2 D t (overdamped); tolerance 5 sigma (~6 % of the drift at the end).
    """
    n = 10_000
    m, inertia, tau, D, F, w = _settling(A, 2000.0)
    out = engine_free(np.zeros((n, 3)), A, m, inertia, MU, KT, 1e-4, 200, F=F, scheme=scheme,
                        seed=41, record_every=20)
    t = out["t"][1:]
    var = KT / m * tau**2 * g_exact(t / tau) if scheme == "exact" else 2 * D * t
    z = out["r"][1:, :, 2].mean(axis=1)
    assert np.all(np.abs(z + w * (t + tau * np.expm1(-t / tau))) < 5 * np.sqrt(var / n))
    xy = out["r"][1:, :, :2].mean(axis=1)
    assert np.all(np.abs(xy) < 5 * np.sqrt(var / n)[:, None])


def test_settling_brownian_inertia_resolved():
    """With noise and inertia (dt/tau = 0.1), a = 5 um, rho_p = 2000: from rest, N = 10^4.

    mean v_z = -w_s (1 - e^-t/tau), standard error sqrt((kT/m)(1 - e^-2t/tau)/N);
    mean z with standard error sqrt((kT/m) tau^2 g(t/tau) / N); 5 sigma (~6 % of
    w_s for the velocity).
    """
    n = 10_000
    a = 5e-6
    m, inertia, tau, D, F, w = _settling(a, 2000.0)
    out = engine_free(np.zeros((n, 3)), a, m, inertia, MU, KT, 0.1 * tau, 100, F=F,
                        scheme="exact", seed=42, record_every=5)
    t = out["t"][1:]
    kTm = KT / m
    vz = out["v"][1:, :, 2].mean(axis=1)
    se_v = np.sqrt(kTm * -np.expm1(-2 * t / tau) / n)
    assert np.all(np.abs(vz - w * np.expm1(-t / tau)) < 5 * se_v)
    z = out["r"][1:, :, 2].mean(axis=1)
    se = np.sqrt(kTm * tau**2 * g_exact(t / tau) / n)
    assert np.all(np.abs(z + w * (t + tau * np.expm1(-t / tau))) < 5 * se)


# ----------------------------------------------------------------------------------------------
# (e) linear flows
# ----------------------------------------------------------------------------------------------


def _shear(gdot):
    G = np.zeros((3, 3))
    G[0, 1] = gdot  # u_x = gdot y, Omega_z = -gdot / 2
    return G


def test_torque_free_sphere_spins_at_half_vorticity():
    """Simple shear u = (gdot y, 0, 0): omega_z(t) = -(gdot/2)(1 - e^-t/tau_r) from rest (kT = 0,
    exact, dt/tau_r = 0.1), to 1e-12; the overdamped scheme gives omega = Omega at once."""
    gdot = 10.0
    m, inertia, tau, tau_r, D, D_r = sphere()
    out = engine_free(np.array([[0.0, 1e-5, 0.0]]), A, m, inertia, MU, 0.0, 0.1 * tau_r, 500,
                        G=_shear(gdot), scheme="exact", record_every=10)
    t = out["t"]
    om = out["omega"][:, 0]
    assert np.allclose(om[:, 2], 0.5 * gdot * np.expm1(-t / tau_r), rtol=1e-12, atol=0)
    assert np.all(om[:, :2] == 0.0)
    assert om[-1, 2] == pytest.approx(-0.5 * gdot, rel=1e-12)
    # quaternion: rotation about z by the integral of omega_z
    ang = -0.5 * gdot * (t + tau_r * np.expm1(-t / tau_r))
    q = out["q"][:, 0]
    # 500 composed steps: rounding ~ 500 eps at most
    assert np.allclose(q[:, 0], np.cos(ang / 2), rtol=0, atol=1e-13)
    assert np.allclose(q[:, 3], np.sin(ang / 2), rtol=0, atol=1e-13)
    out = engine_free(np.zeros((3, 3)), A, m, inertia, MU, KT, 1e-3, 10, G=_shear(gdot),
                        scheme="overdamped", seed=1)
    assert np.all(out["omega"][1:, :, 2] == -0.5 * gdot)
    assert np.all(out["omega"][1:, :, :2] == 0.0)


def test_force_free_sphere_moves_with_the_flow():
    """In shear, a sphere at y0 with v0 = u(y0) keeps v = (gdot y0, 0, 0) and x = gdot y0 t (kT = 0,
    exact at dt/tau = 0.5; overdamped and tracer at dt = 1e-3 s), to 1e-12."""
    gdot = 10.0
    y0 = np.array([-2e-5, 1e-6, 3e-5])
    r0 = np.stack([np.zeros(3), y0, np.zeros(3)], axis=1)
    v0 = np.stack([gdot * y0, np.zeros(3), np.zeros(3)], axis=1)
    m, inertia, tau, tau_r, D, D_r = sphere()
    for scheme, dt in (("exact", 0.5 * tau), ("overdamped", 1e-3), ("tracer", 1e-3)):
        out = engine_free(r0, A, m, inertia, MU, 0.0, dt, 100, v0=v0, G=_shear(gdot),
                            scheme=scheme, record_every=10)
        t = out["t"][:, None]
        assert np.allclose(out["v"][:, :, 0], gdot * y0, rtol=1e-12, atol=0)
        assert np.all(out["v"][:, :, 1:] == 0.0)
        assert np.allclose(out["r"][:, :, 0], gdot * y0 * t, rtol=1e-12, atol=0)
        assert np.all(out["r"][:, :, 1] == y0)


def test_heavy_sphere_relaxes_to_uniform_flow():
    """Released at rest in u = U0: v(t) = U0 (1 - e^-t/tau), r = U0 [t - tau(1 - e^-t/tau)]
    (kT = 0, exact, dt/tau = 0.3, rho_p = 8000), to 1e-12."""
    U0 = np.array([1e-3, -2e-4, 5e-4])
    m, inertia, tau, tau_r, D, D_r = sphere(rho=8000.0)
    out = engine_free(np.zeros((1, 3)), A, m, inertia, MU, 0.0, 0.3 * tau, 100, U0=U0,
                        scheme="exact", record_every=5)
    t = out["t"][:, None]
    assert np.allclose(out["v"][:, 0], -U0 * np.expm1(-t / tau), rtol=1e-12, atol=0)
    assert np.allclose(out["r"][:, 0], U0 * (t + tau * np.expm1(-t / tau)), rtol=1e-12, atol=0)


def test_brownian_sphere_in_shear():
    """Overdamped Brownian sphere in shear: <x> = gdot y0 t and the shear-enhanced dispersion

        Var x_n = n s^2 + gdot^2 dt^2 s^2 (n-1) n (2n-1) / 6,  s^2 = 2 D dt
    (-> 2Dt (1 + gdot^2 t^2 / 3) for small dt), Var y = Var z = n s^2.  N = 10^4:
    a sample variance has relative standard error sqrt(2/N) = 1.4 %, a mean
    sqrt(Var/N); 5 sigma.  gdot t = 10 at the end (shear term 33x the plain one).
    """
    n_p, gdot, dt, y0 = 10_000, 100.0, 1e-3, 2e-6
    m, inertia, tau, tau_r, D, D_r = sphere()
    r0 = np.tile([0.0, y0, 0.0], (n_p, 1))
    out = engine_free(r0, A, m, inertia, MU, KT, dt, 100, G=_shear(gdot), scheme="auto",
                        seed=51, record_every=10)
    assert np.all(out["scheme"] == SCHEME_OVERDAMPED)
    s2 = 2 * D * dt
    ns = np.arange(0, 101, 10)[1:]
    var_x = ns * s2 + gdot**2 * dt**2 * s2 * (ns - 1) * ns * (2 * ns - 1) / 6
    x = out["r"][1:, :, 0]
    assert np.all(np.abs(x.mean(axis=1) - gdot * y0 * ns * dt) < 5 * np.sqrt(var_x / n_p))
    assert np.all(np.abs(x.var(axis=1) / var_x - 1) < 5 * math.sqrt(2 / n_p))
    for k in (1, 2):
        var = (out["r"][1:, :, k] - r0[:, k]).var(axis=1)
        assert np.all(np.abs(var / (ns * s2) - 1) < 5 * math.sqrt(2 / n_p))


# ----------------------------------------------------------------------------------------------
# (f) kT = 0: deterministic and exact for constant drift
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("x", [1e-8, 1e-3, 1.0, 1e3, 1e8])
def test_deterministic_limit_is_exact(x):
    """kT = 0, constant U, F and Omega: r - r0 = w t + (v0 - w) tau (1 - e^-t/tau),
    v = w + (v0 - w) e^-t/tau, omega = Omega + (w0 - Omega) e^-t/tau_r after 200 steps of the
    engine, to 1e-12 relative; no random draws (the streams are untouched)."""
    rng = np.random.default_rng(int(-math.log10(x) + 10))
    n = 4
    m, inertia, tau, tau_r, D, D_r = sphere(rho=3000.0)
    beta = 6 * math.pi * MU * A
    # drift scaled so that the 200 steps stay well inside the box (|w| t <= 1e-6 m)
    scale = 1.0 / max(1.0, x * tau * 200 * 1e-4 / 1e-6)
    U0 = rng.normal(size=3) * 1e-4 * scale
    F = rng.normal(size=3) * 1e-13 * scale
    v0 = rng.normal(size=(n, 3)) * 1e-3
    w0 = rng.normal(size=(n, 3)) * 10.0
    r0 = np.zeros((n, 3))
    out = engine_free(r0, A, m, inertia, MU, 0.0, x * tau, 200, v0=v0, omega0=w0, U0=U0, F=F,
                      scheme="exact", record_every=20, seed=3)
    t = out["t"][:, None, None]
    w = U0 + F / beta
    v_ref = w + (v0 - w) * np.exp(-t / tau)
    r_ref = r0 + w * t - (v0 - w) * tau * np.expm1(-t / tau)
    # (rounding relative to the velocity scale: the interpolated U0 is U0 sum(xi) = U0 +- ulp)
    assert np.allclose(out["v"], v_ref, rtol=1e-12, atol=1e-12 * np.abs(v_ref).max())
    assert np.allclose(out["r"] - r0, r_ref - r0, rtol=1e-12,
                       atol=1e-12 * np.abs(r_ref - r0).max())
    om_ref = w0 * np.exp(-t / tau_r)
    assert np.allclose(out["omega"], om_ref, rtol=1e-12, atol=1e-300)
    # a rigid-body rotation flow: Omega = (0, 0, 3) from G, constant.  The centre stays at
    # the axis only while the explicit drift step is stable, Omega dt < 1 (dt <= 10 ms);
    # beyond, the rounding of U at the axis grows by sqrt(1 + (Omega dt)^2) per step
    G = np.array([[0, -3.0, 0], [3.0, 0, 0], [0, 0, 0]])
    out = engine_free(r0, A, m, inertia, MU, 0.0, min(x * tau, 1e-2), 50, omega0=w0, G=G,
                      scheme="exact")
    t = out["t"][:, None, None]
    om_ref = np.array([0, 0, 3.0]) + (w0 - [0, 0, 3.0]) * np.exp(-t / tau_r)
    assert np.allclose(out["omega"], om_ref, rtol=1e-12, atol=1e-12 * 10)


# ----------------------------------------------------------------------------------------------
# consistency of the drivers
# ----------------------------------------------------------------------------------------------


def test_engine_is_bit_identical_for_any_thread_count_and_driver():
    """The seeded Brownian run in shear with gravity gives the same bits with 1 and all
    threads, with the fused and the lockstep driver (per-particle random streams)."""
    m, inertia, tau, tau_r, D, D_r = sphere(rho=2500.0)
    n, steps, dt = 64, 30, 2.0 * tau
    kw = dict(G=_shear(50.0), F=np.array([0.0, 0.0, -1e-15]), scheme="exact", seed=77,
              record_every=steps)
    r0 = np.random.default_rng(2).normal(size=(n, 3)) * 1e-6
    base = engine_free(r0, A, m, inertia, MU, KT, dt, steps, **kw)
    old = numba.get_num_threads()
    try:
        for nt in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(nt)
            for driver in ("fused", "lockstep"):
                again = engine_free(r0, A, m, inertia, MU, KT, dt, steps, driver=driver, **kw)
                for key in ("r", "v", "omega", "q"):
                    assert np.array_equal(again[key], base[key]), (nt, driver, key)
    finally:
        numba.set_num_threads(old)
