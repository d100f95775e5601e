"""The DHD engine (engine.advance) against theory, on structured tet boxes.

Every test runs the full kernel: barycentric interpolation, the walk, the integrator
and the wall handling.  Statistical tolerances are 5 standard errors of the estimator
(stated per test), so a seeded run fails only when the physics is wrong.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cfpd_foam.drivers import advance_particles
from cfpd_foam.drivers.kernels import STAT_REBOUNDS, order_by_cell
from cfpd_foam.flow import build_flow
from cfpd_foam.integrators import SCHEME_EXACT, SCHEME_OVERDAMPED, quat_rotate_vector
from cfpd_foam.mesh import locate, wall_candidates, wall_distance
from cfpd_foam.meshgen import box_mesh
from cfpd_foam.particles import ACTIVE, DEPOSIT, DEPOSITED, REBOUND, make_particles

KB = 1.380649e-23
T = 300.0
KT = KB * T
MU = 1e-3
A = 0.5e-6
RHO = 1000.0
BETA = 6 * math.pi * MU * A
D = KT / BETA
MASS = RHO * 4 / 3 * math.pi * A**3
TAU = MASS / BETA
DR = KT / (8 * math.pi * MU * A**3)
SIDE = 40e-6
G_VEC = (0.0, 0.0, -9.81)


def quiescent_box(n=(4, 4, 4), side=SIDE, U=None, G=None):
    mesh = box_mesh(n, (0, 0, 0), (side, side, side))
    P = mesh.points.shape[0]
    Uv = np.zeros((P, 3)) if U is None else U(mesh.points)
    Gv = np.zeros((P, 3, 3)) if G is None else np.broadcast_to(G, (P, 3, 3)).copy()
    return mesh, build_flow(mesh, Uv, Gv, 1000.0, MU)


def centre_particles(mesh, n, seed, spread=0.0, side=SIDE):
    rng = np.random.default_rng(seed)
    r = np.full((n, 3), side / 2) + spread * (rng.random((n, 3)) - 0.5)
    p = make_particles(r, A, RHO, locate(mesh, r), seed=seed)
    return p


def thermalise(p, seed):
    rng = np.random.default_rng(seed + 1)
    p.v[:] = rng.normal(size=(p.n, 3)) * np.sqrt(KT / p.m)[:, None]
    p.omega[:] = rng.normal(size=(p.n, 3)) * np.sqrt(KT / p.inertia)[:, None]


@pytest.mark.parametrize("dt_over_tau", [0.01, 1.0, 100.0, 1e4])
def test_free_diffusion_msd(dt_over_tau):
    """MSD(t) = 6 D [t - tau (1 - exp(-t/tau))] with equilibrium initial velocities.

    N = 4000 particles: |dr|^2 of one particle has relative std sqrt(2/3), so the mean has
    sqrt(2/(3N)) = 1.3 %; tolerance 5 sigma = 6.5 % at each of 4 checkpoints.
    """
    n = 4000
    mesh, flow = quiescent_box()
    p = centre_particles(mesh, n, seed=11)
    thermalise(p, 11)
    r0 = p.r.copy()
    dt = dt_over_tau * TAU
    scheme = np.full(n, SCHEME_EXACT, np.int8)
    steps = {0.01: [50, 100, 300, 1000], 1.0: [1, 2, 5, 20], 100.0: [1, 2, 5, 10],
             1e4: [1, 2, 5, 10]}[dt_over_tau]
    done = 0
    for s in steps:
        advance_particles(mesh, flow, p, dt=dt, n_steps=s - done, kT=KT, scheme=scheme,
                          rotation=False)
        done = s
        t = s * dt
        msd = np.mean(np.sum((p.r - r0) ** 2, axis=1))
        exact = 6 * D * (t - TAU * (1 - math.exp(-t / TAU)))
        assert msd == pytest.approx(exact, rel=5 * math.sqrt(2 / (3 * n))), (s, msd / exact)
    assert np.all(p.fate == ACTIVE)


def test_overdamped_scheme_diffuses_with_D():
    """Ermak-McCammon limit: MSD = 6 D t exactly in distribution (N = 4000, 5 sigma)."""
    n = 4000
    mesh, flow = quiescent_box()
    p = centre_particles(mesh, n, seed=12)
    r0 = p.r.copy()
    dt = 1e4 * TAU
    advance_particles(mesh, flow, p, dt=dt, n_steps=10, kT=KT,
                      scheme=np.full(n, SCHEME_OVERDAMPED, np.int8), rotation=False)
    msd = np.mean(np.sum((p.r - r0) ** 2, axis=1))
    assert msd == pytest.approx(6 * D * 10 * dt, rel=5 * math.sqrt(2 / (3 * n)))


def test_equipartition_and_velocity_autocorrelation():
    """<v_x^2> = kT/m and C(t)/C(0) = exp(-t/tau) with inertia resolved (dt = tau/10).

    N = 4000 x 3 components: the variance has relative std sqrt(2/12000) = 1.3 %, 5 sigma
    6.5 %; the normalised correlation at lag tau has std (1 - rho^2)/sqrt(12000) = 0.008,
    5 sigma = 0.04.
    """
    n = 4000
    mesh, flow = quiescent_box()
    p = centre_particles(mesh, n, seed=13)   # start at rest: equilibrate for 10 tau
    dt = 0.1 * TAU
    scheme = np.full(n, SCHEME_EXACT, np.int8)
    advance_particles(mesh, flow, p, dt=dt, n_steps=100, kT=KT, scheme=scheme, rotation=False)
    v2 = np.mean(p.v**2)
    assert v2 == pytest.approx(KT / MASS, rel=5 * math.sqrt(2 / (3 * n)))
    v0 = p.v.copy()
    done = 0
    for lag_steps in (5, 10, 20):
        advance_particles(mesh, flow, p, dt=dt, n_steps=lag_steps - done, kT=KT,
                          scheme=scheme, rotation=False)
        done = lag_steps
        rho = np.sum(v0 * p.v) / np.sqrt(np.sum(v0**2) * np.sum(p.v**2))
        assert rho == pytest.approx(math.exp(-lag_steps * dt / TAU), abs=0.04), lag_steps


def test_rotational_diffusion():
    """<cos theta(t)> = exp(-2 D_r t) for a body axis (overdamped rotation, D_r dt = 1.3e-3).

    N = 20000: cos theta has variance <= 1/2, so the mean has std <= 0.005; 5 sigma = 0.025.
    """
    n = 20000
    mesh, flow = quiescent_box()
    p = centre_particles(mesh, n, seed=14)
    dt = 1e-3
    scheme = np.full(n, SCHEME_OVERDAMPED, np.int8)
    done = 0
    for steps in (100, 250, 500):
        # translation would leave the box in 0.5 s (sqrt(6 D t) = 1.1 um << 20 um: it does not)
        advance_particles(mesh, flow, p, dt=dt, n_steps=steps - done, kT=KT, scheme=scheme)
        done = steps
        axis = np.array([quat_rotate_vector(*q, 0.0, 0.0, 1.0) for q in p.q])
        mean_cos = axis[:, 2].mean()
        assert mean_cos == pytest.approx(math.exp(-2 * DR * steps * dt), abs=0.025), steps
    assert np.allclose(np.linalg.norm(p.q, axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize("scheme_id,dt", [(SCHEME_EXACT, 0.2 * TAU), (SCHEME_OVERDAMPED, 1e-4)])
def test_terminal_settling_speed(scheme_id, dt):
    """v_s = 2 (rho_p - rho_f) g a^2 / (9 mu), deterministic (kT = 0): exact to 1e-9."""
    n = 50
    mesh, flow = quiescent_box()
    rho_p = 2500.0
    r = np.full((n, 3), SIDE / 2)
    p = make_particles(r, A, rho_p, locate(mesh, r))
    # 1000 steps: > 80 tau_p for the exact scheme, so exp(-t/tau_p) is below rounding
    advance_particles(mesh, flow, p, dt=dt, n_steps=1000, gravity=G_VEC,
                      scheme=np.full(n, scheme_id, np.int8))
    vs = 2 * (rho_p - 1000.0) * 9.81 * A**2 / (9 * MU)
    np.testing.assert_allclose(p.v[:, 2], -vs, rtol=1e-9)
    np.testing.assert_allclose(p.v[:, :2], 0.0, atol=1e-12 * vs)


def test_settling_with_brownian_noise():
    """Mean drift of 4000 Brownian particles = -v_s t; std of the mean sqrt(2 D t / N)."""
    n = 4000
    mesh, flow = quiescent_box(side=200e-6)
    rho_p = 2500.0
    r = np.full((n, 3), 100e-6)
    p = make_particles(r, A, rho_p, locate(mesh, r), seed=5)
    dt, steps = 1e-3, 200
    advance_particles(mesh, flow, p, dt=dt, n_steps=steps, kT=KT, gravity=G_VEC,
                      scheme=np.full(n, SCHEME_OVERDAMPED, np.int8), rotation=False)
    t = dt * steps
    vs = 2 * (rho_p - 1000.0) * 9.81 * A**2 / (9 * MU)
    dz = p.r[:, 2] - r[:, 2]
    assert dz.mean() == pytest.approx(-vs * t, abs=5 * math.sqrt(2 * D * t / n))


def test_shear_spin_and_flow_following():
    """Simple shear U = (gamma z, 0, 0): a torque-free sphere spins at Omega_y = gamma/2 (half
    the vorticity); a force-free sphere moves with the local flow (deterministic, exact)."""
    gamma = 10.0
    G = np.zeros((3, 3))
    G[0, 2] = gamma
    mesh, flow = quiescent_box(U=lambda x: np.column_stack([gamma * x[:, 2], 0 * x[:, 0],
                                                            0 * x[:, 0]]), G=G)
    n = 20
    rng = np.random.default_rng(3)
    r = SIDE * (0.3 + 0.4 * rng.random((n, 3)))
    p = make_particles(r, A, RHO, locate(mesh, r))
    dt = 0.05 * TAU
    advance_particles(mesh, flow, p, dt=dt, n_steps=400)
    np.testing.assert_allclose(p.omega[:, 1], gamma / 2, rtol=1e-6)
    np.testing.assert_allclose(p.omega[:, [0, 2]], 0.0, atol=1e-9 * gamma)
    np.testing.assert_allclose(p.v[:, 0], gamma * p.r[:, 2], rtol=1e-6)


def test_heavy_sphere_relaxes_over_tau():
    """Released at rest in a uniform stream U0: v(t) = U0 (1 - exp(-t/tau)) exactly."""
    U0 = 1e-3
    mesh, flow = quiescent_box(U=lambda x: np.column_stack([np.full(len(x), U0),
                                                            np.zeros(len(x)), np.zeros(len(x))]),
                               side=1e-3)
    r = np.full((10, 3), 0.2e-3)
    rho_p = 8000.0
    p = make_particles(r, 20e-6, rho_p, locate(mesh, r))
    tau = p.m[0] / (6 * math.pi * MU * 20e-6)
    dt = tau / 7
    done = 0
    for k in (1, 3, 7, 21):
        advance_particles(mesh, flow, p, dt=dt, n_steps=k - done)
        done = k
        np.testing.assert_allclose(p.v[:, 0], U0 * (1 - math.exp(-k * dt / tau)), rtol=1e-10)


def test_wall_rebound_keeps_particles_inside_and_off_the_wall():
    """Brownian spheres (a = 2 um) in a small box with rebounding walls for many steps: none
    ends outside the mesh or closer than a to a wall, and none is lost."""
    mesh, flow = quiescent_box(n=(3, 3, 3), side=20e-6)
    n = 2000
    a = 2e-6
    rng = np.random.default_rng(9)
    r = a + (20e-6 - 2 * a) * rng.random((n, 3))
    p = make_particles(r, a, RHO, locate(mesh, r), seed=9)
    kind = np.full(6, REBOUND, np.int8)
    ptr, idx = wall_candidates(mesh, np.ones(6, bool), a)
    setup = advance_particles(mesh, flow, p, dt=1e-3, n_steps=300, kT=KT * 1e4,
                              scheme=np.full(n, SCHEME_OVERDAMPED, np.int8), patch_action=kind,
                              wall_ptr=ptr, wall_idx=idx)
    assert np.all(p.fate == ACTIVE)
    assert setup.stats[:, STAT_REBOUNDS].sum() > 1000          # the walls were hit often
    assert np.all(locate(mesh, p.r) >= 0)
    exact = np.minimum(p.r, 20e-6 - p.r).min(axis=1)
    assert np.all(exact >= a * (1 - 1e-9))
    d, _, _, _ = wall_distance(mesh, ptr, idx, p.cell, p.r)
    near = np.isfinite(d)             # tets farther than a from every wall list no faces
    assert near.sum() > n / 2
    np.testing.assert_allclose(d[near], exact[near], rtol=1e-9)
    assert np.all(exact[~near] > a)


def test_elastic_wall_rebound_reverses_normal_velocity():
    """A heavy sphere thrown at a wall with e_n = 1 comes back with the opposite normal
    velocity; with e_n = 0.5, half of it (Eq. 51)."""
    mesh, flow = quiescent_box(side=1e-3)
    for en in (1.0, 0.5):
        r = np.array([[0.5e-3, 0.5e-3, 0.1e-3]])
        p = make_particles(r, 20e-6, 1e6, locate(mesh, r))     # tau ~ 0.09 s
        p.v[:] = [0.0, 0.0, -1.0]
        kind = np.full(6, REBOUND, np.int8)
        en_arr = np.full(6, en)
        advance_particles(mesh, flow, p, dt=1e-6, n_steps=200, patch_action=kind, patch_en=en_arr)
        tau = p.m[0] / (6 * math.pi * MU * 20e-6)
        # drag decays the speed before and after the impact: v = e_n exp(-t / tau)
        assert p.v[0, 2] == pytest.approx(en * math.exp(-200e-6 / tau), rel=1e-9)
        assert p.r[0, 2] >= 20e-6


def test_interception_deposits_on_contact():
    """A sphere settling onto the floor deposits when its surface touches (d <= a)."""
    mesh, flow = quiescent_box(side=200e-6)
    a = 5e-6
    r = np.array([[100e-6, 100e-6, 30e-6]])
    p = make_particles(r, a, 2500.0, locate(mesh, r))
    kind = np.full(6, DEPOSIT, np.int8)
    advance_particles(mesh, flow, p, dt=1e-3, n_steps=2000, gravity=G_VEC, patch_action=kind,
                      scheme=np.full(1, SCHEME_OVERDAMPED, np.int8))
    vs = 2 * 1500.0 * 9.81 * a**2 / (9 * MU)
    assert p.fate[0] == DEPOSITED and p.patch[0] == 4          # zmin
    assert p.t_fate[0] == pytest.approx((30e-6 - a) / vs, abs=1.5e-3)
    assert p.r[0, 2] == pytest.approx(a, abs=vs * 1e-3 + 1e-12)


def _linear_flow_box(A_mat, side=SIDE, n=(6, 6, 6)):
    """Box with U = A (x - centre): linear, so the tet interpolant is exact everywhere."""
    ctr = np.full(3, side / 2)
    return quiescent_box(n=n, side=side, U=lambda x: (x - ctr) @ A_mat.T, G=A_mat), ctr


def test_tracer_follows_linear_flow_across_many_tets():
    """Solid-body rotation U = Omega e_z x (r - c): RK4 tracers stay on their circles and
    turn by Omega t.  The flow is linear, so interpolation is exact and the only error is
    RK4's: steps * (Omega dt)^5 / 120 * r = 150 * 8.5e-10 * 15 um ~ 2e-12 m; the tolerance
    is 20x that.  The particles cross 8-50 tets each; a step that used barycentrics from
    the previous tet is off by O(h |grad U| dt) (4e-7 m here)."""
    om = 2000.0                                     # [rad/s]
    A_mat = np.array([[0.0, -om, 0.0], [om, 0.0, 0.0], [0.0, 0.0, 0.0]])
    (mesh, flow), ctr = _linear_flow_box(A_mat)
    rng = np.random.default_rng(7)
    n = 50
    rad = SIDE * (0.12 + 0.25 * rng.random(n))
    phi = 2 * np.pi * rng.random(n)
    r0 = ctr + np.column_stack([rad * np.cos(phi), rad * np.sin(phi),
                                SIDE * (0.2 + 0.6 * rng.random(n)) - ctr[2]])
    p = make_particles(r0, 0.0, RHO, locate(mesh, r0))
    dt, steps = 2e-5, 150                           # Omega dt = 0.04, Omega t = 6 rad
    st = advance_particles(mesh, flow, p, dt=dt, n_steps=steps,
                           scheme=np.full(n, 2, np.int8))
    assert st.stats[:, 0].min() >= 8 and st.stats[:, 0].mean() > 20    # crossings per particle
    ang = phi + om * dt * steps
    expect = ctr + np.column_stack([rad * np.cos(ang), rad * np.sin(ang), r0[:, 2] - ctr[2]])
    np.testing.assert_allclose(p.r, expect, rtol=0, atol=1e-6 * SIDE)
    assert np.all(p.cell == locate(mesh, p.r))


def test_overdamped_step_is_euler_map_of_linear_flow():
    """Force-free, noise-free overdamped particles: r_{n+1} = r_n + U(r_n) dt exactly, i.e.
    (r - c) is multiplied by (I + A dt) each step, for a linear U = A (r - c) (extensional
    plus rotational part) across many tets; rounding is the only error."""
    A_mat = np.array([[-300.0, -800.0, 0.0], [800.0, 100.0, 0.0], [0.0, 0.0, 200.0]])
    (mesh, flow), ctr = _linear_flow_box(A_mat)
    rng = np.random.default_rng(11)
    n = 40
    r0 = ctr + SIDE * 0.12 * (rng.random((n, 3)) - 0.5)
    p = make_particles(r0, A, RHO, locate(mesh, r0))
    dt, steps = 5e-5, 40
    st = advance_particles(mesh, flow, p, dt=dt, n_steps=steps, faxen=False, rotation=False,
                           scheme=np.full(n, SCHEME_OVERDAMPED, np.int8))
    assert st.stats[:, 0].sum() > 2 * n
    step = np.linalg.matrix_power(np.eye(3) + A_mat * dt, steps)
    np.testing.assert_allclose(p.r, ctr + (r0 - ctr) @ step.T, atol=1e-10 * SIDE)


def test_order_by_cell_is_the_stable_argsort():
    rng = np.random.default_rng(2)
    for n, c in ((0, 5), (1, 1), (1000, 7), (5000, 20000)):
        cell = rng.integers(0, c, n).astype(np.int64)
        np.testing.assert_array_equal(order_by_cell(cell, c), np.argsort(cell, kind="stable"))
