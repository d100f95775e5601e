"""Tangential friction of the soft contact (``physics.pairs.friction``) through the engine
(``drivers.advance``, velocity Verlet, rotation on) in the bundled channel (real OpenFOAM
mesh, fluid at rest, no gravity): validation test 1 of issue 10 for frictional spheres.

A binary collision of unequal spheres (glass a = 50 um, steel a = 30 um) and a sphere
hitting the channel floor, each in Walton's two regimes: sticking (|g_t| / |g_n| small:
g_t' = e_t0 g_t) and sliding (large: the Coulomb branch).  The engine's post-collision
velocities and spins are compared with the impulse rule of the same rough-sphere model
(``collide.pair_collision`` / ``wall_rebound`` with Walton's e_t); linear momentum is
conserved to round-off and the pair's angular momentum about the contact point too.

Tolerances: the contact lasts ~200 steps (dt = t_c / 200, k = 2e6 N/m, t_c ~ 5e-8 s),
so the first-order error of switching the dashpot on and off between steps is
<= 2 zeta omega dt ~ 1e-3 of g; the line of centres turns by v_t t_c / (a_i + a_j)
<= 2e-4 rad during the contact (Walton's model is the limit of an instantaneous one),
which moves up to 2e-4 |g_t| between the normal and the tangential parts.  Measured:
<= 5e-4 |g| (velocities and lever-arm x spins), e_n within 0.2 %; the test allows
3e-3 |g| and 0.5 %.  Momentum is kept to 1e-15 and angular momentum to 4e-13 (relative);
the test allows 1e-13 and 1e-11.  With friction 0 the tangential velocity is unchanged
(e_t = +1), which misses the sticking prediction by 1 - e_t0 = 1.4 |g_t|: deleting the
friction fails the test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cfpd_foam.collide import pair_collision, wall_rebound
from cfpd_foam.drivers import PairSetup, WallForceSetup, advance, setup_run
from cfpd_foam.flow import build_flow
from cfpd_foam.integrators import SCHEME_VERLET
from cfpd_foam.mesh import locate, wall_candidates
from cfpd_foam.particles import REFLECT, SOLID_SPHERE_J, make_particles
from cfpd_foam.physics.pairs.springdashpot import (
    SpringDashpot,
    SpringDashpotWall,
    contact_time,
)

J = SOLID_SPHERE_J
K, EN, ET0, MU = 2e6, 0.8, -0.4, 0.3


def walton_et(gn: float, gt: float, meff: float, mt: float, en: float, mu: float,
              et0: float) -> float:
    """Walton's tangential restitution (our sign: +1 smooth): the larger of the Coulomb
    branch 1 - mu (1 + e_n) (m_eff / m_t) |g_n| / |g_t| and the sticking e_t0."""
    return max(1.0 - mu * (1.0 + en) * (meff / mt) * abs(gn) / gt, et0)


def _run(channel_loaded, r, v, w, a, rho, mu, *, pairs: bool, n_steps: int, dt: float):
    mesh = channel_loaded.mesh
    npt = mesh.points.shape[0]
    flow = build_flow(mesh, np.zeros((npt, 3)), np.zeros((npt, 3, 3)), 1.0, 1e-5)
    p = make_particles(r, a, rho, locate(mesh, r), seed=3)
    p.v[:] = v
    p.omega[:] = w
    vals = {"stiffness": K, "restitution": EN, "friction": mu, "tangentialRestitution": ET0}
    npatch = len(mesh.patch_names)
    ps = ws = None
    if pairs:
        ps = PairSetup(("springDashpot",), (SpringDashpot.pack(vals, None, dt),), 0.0, 1)
    else:
        wp, wi = wall_candidates(mesh, np.ones(npatch, bool), 1.5 * float(a.max()))
        ws = WallForceSetup(("springDashpot",), (SpringDashpotWall.pack(vals, None, dt),),
                            0.0, wp, wi)
    s = setup_run(mesh, p, dt=dt, mu=flow.mu, rho_f=flow.rho, rotation=True, faxen=False,
                  scheme=np.full(p.n, SCHEME_VERLET, np.int8), driver="lockstep", pairs=ps,
                  walls=ws, patch_action=np.full(npatch, REFLECT, np.int8),
                  patch_en=np.ones(npatch), patch_et=np.ones(npatch))
    advance(mesh, flow, p, s, n_steps)
    return p


def _unit(x):
    x = np.asarray(x, float)
    return x / np.linalg.norm(x)


@pytest.mark.parametrize("ratio", [0.2, 3.0])
@pytest.mark.parametrize("mu", [MU, 0.0])
def test_binary_collision_against_walton(channel_loaded, ratio, mu):
    """Unequal spheres collide obliquely, with spins; |g_t| / |g_n| = ratio x mu (1 + e_n)
    (m_eff / m_t) / (1 - e_t0) puts the collision in the sticking (0.2) or the sliding
    (6) branch of Walton's model.  The engine's post-collision velocities and spins equal
    the rough-sphere impulse rule with Walton's e_t (and the measured e_n), momentum is
    conserved to round-off, and the angular momentum about the contact point (the total:
    no external torque) too.  Without friction the tangential velocity is unchanged."""
    a = np.array([50e-6, 30e-6])
    rho = np.array([2500.0, 8000.0])
    m = rho * 4.0 / 3.0 * math.pi * a**3
    meff = m[0] * m[1] / m.sum()
    mt = 1.0 / (1.0 / m[0] + 1.0 / m[1] + 1.0 / (J * m[0]) + 1.0 / (J * m[1]))
    n = _unit([1.0, 0.3, -0.2])                       # from j to i at the touch
    t = _unit(np.cross(n, [0.0, 0.0, 1.0]))
    b = np.cross(n, t)
    gn = 0.05
    gt = (ratio * MU * (1.0 + EN) * (meff / mt) * gn / (1.0 - ET0))
    # spins of both; the tangential surface velocity made up to gt along t
    w = np.array([2e3 * b + 1e3 * n, -3e3 * t + 5e2 * b])
    spin = np.cross(a[0] * w[0] + a[1] * w[1], n)     # (a_i w_i + a_j w_j) x n
    vrel = -gn * n + gt * t + spin
    v = np.array([m[1] / m.sum() * vrel, -m[0] / m.sum() * vrel])
    c = np.array([5e-3, 0.5e-3, 0.5e-3])
    tc = contact_time(K, EN, meff)
    dt = tc / 200.0
    t_touch = 20 * dt
    r = np.array([c + a[0] * n - v[0] * t_touch, c - a[1] * n - v[1] * t_touch])
    p = _run(channel_loaded, r, v, w, a, rho, mu, pairs=True, dt=dt, n_steps=20 + 300)
    d = p.r[0] - p.r[1]
    assert np.linalg.norm(d) > a.sum()                 # separated
    # linear momentum to round-off; angular momentum about the contact point c
    P0, P1 = (m[:, None] * v).sum(0), (m[:, None] * p.v).sum(0)
    np.testing.assert_allclose(P1, P0, rtol=0, atol=1e-13 * np.abs(m[:, None] * v).sum())
    inertia = J * m * a**2

    def L(r_, v_, w_):
        return (inertia[:, None] * w_ + m[:, None] * np.cross(r_ - c, v_)).sum(0)

    scale = (m * a * np.linalg.norm(v, axis=1)).sum()
    np.testing.assert_allclose(L(p.r, p.v, p.omega), L(r, v, w), rtol=0, atol=1e-11 * scale)
    # the rough-sphere rule with Walton's e_t and the engine's e_n
    g1 = p.v[0] - p.v[1] - np.cross(a[0] * p.omega[0] + a[1] * p.omega[1], n)
    en = -(g1 @ n) / (-gn)
    assert en == pytest.approx(EN, rel=0.005)
    et = walton_et(gn, gt, meff, mt, en, mu, ET0) if mu > 0 else 1.0
    expect = np.array(pair_collision(*v[0], *w[0], *v[1], *w[1], *n, a[0], a[1], m[0], m[1],
                                     J, J, en, et)).reshape(4, 3)
    got = np.array([p.v[0], p.omega[0] * a[0], p.v[1], p.omega[1] * a[1]])
    expect[1] *= a[0]
    expect[3] *= a[1]
    g0 = math.hypot(gn, gt)
    np.testing.assert_allclose(got, expect, rtol=0, atol=3e-3 * g0)
    # the tangential restitution itself
    et_got = (g1 - (g1 @ n) * n) @ t / gt
    assert et_got == pytest.approx(et, abs=3e-3 * g0 / gt)


@pytest.mark.parametrize("ratio", [0.2, 3.0])
def test_wall_collision_against_walton(channel_loaded, ratio):
    """A spinning glass sphere hits the channel floor obliquely: its rebound velocity and
    spin are the wall rule (Eqs. 51-56) with Walton's e_t, in both branches."""
    a = np.array([50e-6])
    rho = np.array([2500.0])
    m = float(rho[0] * 4.0 / 3.0 * math.pi * a[0] ** 3)
    mt = m * J / (1.0 + J)
    n = np.array([0.0, 0.0, 1.0])
    gn = 0.05
    gt = ratio * MU * (1.0 + EN) * (m / mt) * gn / (1.0 - ET0)
    t = _unit([1.0, 1.0, 0.0])
    w = np.array([[1e3, -4e3, 2e3]])
    vel = -gn * n + gt * t + a[0] * np.cross(w[0], n)
    tc = contact_time(K, EN, m)
    dt = tc / 200.0
    r = (np.array([5e-3, 0.5e-3, a[0]]) - vel * 20 * dt)[None, :]
    p = _run(channel_loaded, r, vel[None, :], w, a, rho, MU, pairs=False, dt=dt,
             n_steps=320)
    assert p.r[0, 2] > a[0]
    g1 = p.v[0] - a[0] * np.cross(p.omega[0], n)
    en = (g1 @ n) / gn
    assert en == pytest.approx(EN, rel=0.005)
    et = walton_et(gn, gt, m, mt, en, MU, ET0)
    expect = np.array(wall_rebound(*vel, *w[0], *n, a[0], en, et, J)).reshape(2, 3)
    got = np.array([p.v[0], p.omega[0] * a[0]])
    expect[1] *= a[0]
    np.testing.assert_allclose(got, expect, rtol=0, atol=3e-3 * math.hypot(gn, gt))


def test_friction_needs_rotation(channel_case):
    """Contact friction with rotation off is refused at set-up, naming both entries; bad
    friction parameters name the entry."""
    from cfpd_foam import config as cfgmod
    from cfpd_foam.simulate import check_contact_friction

    over = {"pairForces.springDashpot.enabled": "true", "model": "inertial",
            "pairForces.springDashpot.stiffness": "1", "pairForces.springDashpot.restitution":
            "0.5", "pairForces.springDashpot.friction": "0.3", "rotation": "false"}
    with pytest.raises(cfgmod.ConfigError, match=r"'pairForces\.springDashpot\.friction' and "
                       r"'rotation'.*rotation true"):
        check_contact_friction(cfgmod.load_config(channel_case, over))
    check_contact_friction(cfgmod.load_config(channel_case, {**over, "rotation": "true"}))
    vals = {"stiffness": 1.0, "restitution": 0.5, "friction": 0.3}
    with pytest.raises(ValueError, match=r"wallForces\.springDashpot\.tangentialRestitution"):
        SpringDashpotWall.pack({**vals, "tangentialRestitution": 0.0}, None, 1e-6)
    with pytest.raises(ValueError, match=r"pairForces\.springDashpot\.friction"):
        SpringDashpot.pack({**vals, "friction": -1.0, "tangentialRestitution": -0.5}, None,
                           1e-6)
