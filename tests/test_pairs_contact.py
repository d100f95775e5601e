"""cfpd_foam.physics.pairs.contact: contacts during a step and their resolution.

Analytic references: the contact time of two straight paths (a quadratic), conservation
of linear momentum (exact up to round-off, checked to 1e-12 of the momentum scale), the
kinetic energy after a smooth collision KE' = KE - (1 - e_n^2) mu g_n^2 / 2 (1e-12
relative), Newton's cradle (e_n = 1: the momentum passes to the last sphere).
"""

from __future__ import annotations

import numpy as np
import pytest

from cfpd_foam.physics.pairs.cells import candidate_pairs
from cfpd_foam.physics.pairs.contact import first_contact, resolve_pair_collisions


def state(pos, disp, dt, a, m, J=0.4):
    n = len(pos)
    pos = np.asarray(pos, float)
    disp = np.asarray(disp, float)
    return dict(pos0=pos, disp=disp.copy(), vel=disp / dt, omega=np.zeros((n, 3)),
                a=np.broadcast_to(np.asarray(a, float), (n,)).copy(),
                m=np.broadcast_to(np.asarray(m, float), (n,)).copy(),
                J=np.full(n, J), active=np.ones(n, bool))


def run(s, e_n=1.0, e_t=1.0, dt=1.0):
    return resolve_pair_collisions(s["pos0"], s["disp"], s["vel"], s["omega"], s["a"],
                                   s["m"], s["J"], e_n, e_t, s["active"], dt)


def test_first_contact_analytic():
    z = np.zeros(3)
    # gap 1.8 closed at a relative speed 10 per step: t = 0.18
    t = first_contact(np.array([-1.0, 0, 0]), np.array([1.0, 0, 0]),
                      np.array([5.0, 0, 0]), np.array([-5.0, 0, 0]), 0.1, 0.1)
    assert t == pytest.approx(0.18, rel=1e-14)
    # oblique: offset b = 0.1 across the line of motion, a_i + a_j = 0.2:
    # contact when the along-path separation is sqrt(0.04 - 0.01)
    t = first_contact(np.array([0.0, 0.1, 0]), np.array([1.0, 0, 0]),
                      np.array([2.0, 0, 0]), z, 0.05, 0.15)
    assert t == pytest.approx((1.0 - np.sqrt(0.03)) / 2.0, rel=1e-14)
    # missing, too slow, moving apart, already overlapping and approaching / separating
    assert first_contact(np.array([0.0, 0.3, 0]), np.array([1.0, 0, 0]),
                         np.array([2.0, 0, 0]), z, 0.1, 0.1) == np.inf
    assert first_contact(np.array([0.0, 0, 0]), np.array([1.0, 0, 0]),
                         np.array([0.5, 0, 0]), z, 0.1, 0.1) == np.inf
    assert first_contact(np.array([0.0, 0, 0]), np.array([1.0, 0, 0]),
                         np.array([-1.0, 0, 0]), z, 0.1, 0.1) == np.inf
    assert first_contact(np.array([0.0, 0, 0]), np.array([0.1, 0, 0]),
                         np.array([0.1, 0, 0]), z, 0.1, 0.1) == 0.0
    assert first_contact(np.array([0.0, 0, 0]), np.array([0.1, 0, 0]),
                         np.array([-0.1, 0, 0]), z, 0.1, 0.1) == np.inf


def test_fast_head_on_pair_does_not_pass_through():
    """Displacements of 5 diameters each in one step: they collide at t = 0.18 and end
    on their own sides, with the velocities exchanged (equal masses, e_n = 1)."""
    s = state([[-1.0, 0, 0], [1.0, 0, 0]], [[5.0, 0, 0], [-5.0, 0, 0]], 1.0, 0.1, 1.0)
    n, ov = run(s)
    assert n == 1 and ov == 0.0
    end = s["pos0"] + s["disp"]
    # i: -1 + 0.18*5 = -0.1 at contact, then -5 for 0.82 of the step
    np.testing.assert_allclose(end[:, 0], [-0.1 - 4.1, 0.1 + 4.1], rtol=1e-13)
    np.testing.assert_allclose(s["vel"][:, 0], [-5.0, 5.0], rtol=1e-14)


@pytest.mark.parametrize("e_n", [1.0, 0.7, 0.0])
def test_smooth_collision_energy(e_n):
    """Unequal radii and masses, oblique contacts: KE' = KE - (1 - e_n^2) mu g_n^2 / 2."""
    rng = np.random.default_rng(int(e_n * 10))
    for _ in range(50):
        ai, aj = 10.0 ** rng.uniform(-1, 0, 2)
        mi, mj = 10.0 ** rng.uniform(-1, 1, 2)
        off = rng.uniform(-0.9, 0.9) * (ai + aj)
        pos = [[0.0, 0, 0], [3.0, off, 0]]
        disp = [[4.0, 0, 0], [-rng.uniform(0, 2), 0, 0]]
        s = state(pos, disp, 1.0, [ai, aj], [mi, mj])
        v0 = s["vel"].copy()
        # the normal at contact, from the analytic contact time
        t = first_contact(s["pos0"][0], s["pos0"][1], s["disp"][0], s["disp"][1], ai, aj)
        nvec = (s["pos0"][0] + t * s["disp"][0]) - (s["pos0"][1] + t * s["disp"][1])
        nvec /= np.linalg.norm(nvec)
        n, _ = run(s, e_n=e_n)
        assert n == 1
        mu = mi * mj / (mi + mj)
        gn = np.dot(v0[0] - v0[1], nvec)
        ke0 = 0.5 * (mi * v0[0] @ v0[0] + mj * v0[1] @ v0[1])
        ke1 = 0.5 * (mi * s["vel"][0] @ s["vel"][0] + mj * s["vel"][1] @ s["vel"][1])
        expected = ke0 - 0.5 * (1 - e_n**2) * mu * gn**2
        assert ke1 == pytest.approx(expected, rel=1e-12, abs=1e-12 * ke0)
        p0 = mi * v0[0] + mj * v0[1]
        p1 = mi * s["vel"][0] + mj * s["vel"][1]
        np.testing.assert_allclose(p1, p0, atol=1e-12 * np.abs(p0).max())


def test_newtons_cradle():
    """Three equal spheres in a line, touching (gaps 1e-9 a), the first moving: with
    e_n = 1 the contacts are processed in order and the momentum passes to the last."""
    a = 0.5
    g = 1e-9
    pos = [[0.0, 0, 0], [1.0 + g, 0, 0], [2.0 + 2 * g, 0, 0]]
    s = state(pos, [[0.3, 0, 0], [0, 0, 0], [0, 0, 0]], 1.0, a, 1.0)
    n, ov = run(s, e_n=1.0, e_t=1.0)
    assert n == 2
    np.testing.assert_allclose(s["vel"][:, 0], [0.0, 0.0, 0.3], atol=1e-15)
    end = s["pos0"] + s["disp"]
    assert np.all(np.diff(end[:, 0]) >= 2 * a)


@pytest.mark.parametrize("e_n,e_t", [(1.0, 1.0), (0.8, 0.3), (0.0, -1.0)])
def test_many_particle_step(e_n, e_t):
    """2000 spheres (radii over a decade, masses ~ a^3) in a box, random velocities
    and spins, one step with many collisions: momentum conserved to round-off, every
    contact processed, no overlap left, kinetic energy does not grow (and is kept for
    e_n = 1, e_t = 1), angular momentum conserved."""
    rng = np.random.default_rng(3)
    n = 2000
    a = 0.01 * 10.0 ** rng.uniform(0, 1, n)
    pos = rng.uniform(0, 2.0, (n, 3))
    # start without overlaps (removed by the same projection the step uses)
    s0 = state(pos, np.zeros((n, 3)), 1.0, a, 1.0)
    run(s0)
    pos = s0["pos0"] + s0["disp"]
    m = a**3 * 1e3
    vel = rng.normal(0, 0.05, (n, 3))
    s = state(pos, vel, 1.0, a, m)
    s["omega"] = rng.normal(0, 1.0, (n, 3))
    I0 = s["J"] * s["m"] * s["a"] ** 2
    p0 = (m[:, None] * s["vel"]).sum(0)
    L0 = (m[:, None] * np.cross(s["pos0"], s["vel"])).sum(0) + (I0[:, None] * s["omega"]).sum(0)
    ke0 = 0.5 * (m * (s["vel"] ** 2).sum(1)).sum() + 0.5 * (I0 * (s["omega"] ** 2).sum(1)).sum()
    ncoll, ov = run(s, e_n=e_n, e_t=e_t)
    assert ncoll > 50
    p1 = (m[:, None] * s["vel"]).sum(0)
    scale = (m[:, None] * np.abs(vel)).sum()
    np.testing.assert_allclose(p1, p0, atol=1e-13 * scale)
    ke1 = 0.5 * (m * (s["vel"] ** 2).sum(1)).sum() + 0.5 * (I0 * (s["omega"] ** 2).sum(1)).sum()
    assert ke1 <= ke0 * (1 + 1e-12)
    if e_n == 1.0 and e_t == 1.0:
        assert ke1 == pytest.approx(ke0, rel=1e-12)
    end = s["pos0"] + s["disp"]
    I, J = candidate_pairs(end, a, np.ones(n, bool), 0.0)
    assert I.size == 0
    assert ov == 0.0  # no overlap at the start, none left by the contacts
    # angular momentum about the origin: free flight keeps r x v, every impulse acts at
    # the contact point, so L(end) = L(start) when nothing had to be projected apart
    L1 = (m[:, None] * np.cross(end, s["vel"])).sum(0) + (I0[:, None] * s["omega"]).sum(0)
    lscale = (m * np.linalg.norm(pos, axis=1) * np.linalg.norm(vel, axis=1)).sum()
    np.testing.assert_allclose(L1, L0, atol=1e-12 * lscale)


def test_overlap_removed_in_inverse_mass():
    """Overlapping, not approaching: moved apart along the line of centres, the heavy one
    (m = 3) by a quarter of the overlap; the centre of mass stays."""
    s = state([[0.0, 0, 0], [1.5, 0, 0]], np.zeros((2, 3)), 1.0, 1.0, [1.0, 3.0])
    n, ov = run(s)
    assert n == 0 and ov == pytest.approx(0.25)
    end = s["pos0"] + s["disp"]
    np.testing.assert_allclose(end[:, 0], [-0.375, 1.625], atol=1e-9)
    assert end[1, 0] - end[0, 0] >= 2.0


def test_overdamped_paths_do_not_cross():
    """Displacements that are not v dt (v = 0, as in an overdamped step): the paths stop
    approaching at contact, velocities untouched."""
    s = state([[-1.0, 0, 0], [1.0, 0, 0]], [[3.0, 0, 0], [-1.0, 0, 0]], 1.0, 0.5, 1.0)
    s["vel"][:] = 0.0
    n, ov = run(s)
    assert n == 1
    end = s["pos0"] + s["disp"]
    assert end[1, 0] - end[0, 0] >= 1.0 - 1e-12
    # contact at t = 0.25 at x = -0.25, 0.75; the common motion after it is +1 per step
    np.testing.assert_allclose(end[:, 0], [-0.25 + 0.75, 0.75 + 0.75], rtol=1e-12)
    assert not s["vel"].any()


def test_collision_chain_beyond_the_first_candidates():
    """Newton's cradle with a fourth sphere 0.2 beyond the third: at the start only the
    first sphere moves (path 0.3, mean path 0.075), so the pair (3, 4) is no candidate;
    after the third sphere is set moving its path is longer than its inflation, the
    candidates are rebuilt and it hits the fourth at t = 0.2 / 0.3."""
    a, g = 0.5, 1e-9
    pos = [[0.0, 0, 0], [1.0 + g, 0, 0], [2.0 + 2 * g, 0, 0], [3.2 + 2 * g, 0, 0]]
    s = state(pos, [[0.3, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]], 1.0, a, 1.0)
    n, ov = run(s, e_n=1.0, e_t=1.0)
    assert n == 3 and ov == 0.0
    np.testing.assert_allclose(s["vel"][:, 0], [0.0, 0.0, 0.0, 0.3], atol=1e-15)
    end = s["pos0"] + s["disp"]
    # the fourth moves for 1 - 0.2/0.3 of the step (the first contacts at t ~ 3e-9)
    assert end[3, 0] == pytest.approx(pos[3][0] + 0.3 * (1 - 0.2 / 0.3), abs=1e-8)


def test_bad_arguments():
    s = state([[0.0, 0, 0], [1.0, 0, 0]], np.zeros((2, 3)), 1.0, 0.1, 1.0)
    with pytest.raises(ValueError, match="e_n must be in"):
        run(s, e_n=1.5)
    with pytest.raises(ValueError, match="dt must be"):
        run(s, dt=0.0)
    with pytest.raises(ValueError, match="N rows"):
        resolve_pair_collisions(s["pos0"], s["disp"][:1], s["vel"], s["omega"], s["a"],
                                s["m"], s["J"], 1.0, 1.0, s["active"], 1.0)


def test_rough_oblique_collision_uses_the_rule_at_the_contact():
    """Unequal radii, masses and J, spins, e_n = 0.6, e_t = -0.4: the velocities after the
    step are those of collide.pair_collision with the normal at the analytic contact
    time (to 1e-14), and the remaining displacements turn by dv (1 - t) dt."""
    from cfpd_foam.collide import pair_collision

    rng = np.random.default_rng(9)
    for _ in range(20):
        ai, aj = rng.uniform(0.1, 0.5, 2)
        dt = 0.01
        pos = np.array([[0.0, 0, 0], [2.0, rng.uniform(-0.5, 0.5) * (ai + aj), 0.1]])
        vel = np.array([[150.0, rng.normal(), 0], [-rng.uniform(0, 50), 0, rng.normal()]])
        s = state(pos, vel * dt, dt, [ai, aj], rng.uniform(0.5, 2.0, 2))
        s["J"] = rng.uniform(0.2, 0.6, 2)
        s["omega"] = rng.normal(0, 30.0, (2, 3))
        v0, w0 = s["vel"].copy(), s["omega"].copy()
        t = first_contact(pos[0], pos[1], s["disp"][0], s["disp"][1], ai, aj)
        assert 0 < t < 1
        nvec = (pos[0] + t * s["disp"][0]) - (pos[1] + t * s["disp"][1])
        nvec /= np.linalg.norm(nvec)
        out = pair_collision(*v0[0], *w0[0], *v0[1], *w0[1], *nvec, ai, aj, s["m"][0],
                             s["m"][1], s["J"][0], s["J"][1], 0.6, -0.4)
        n, _ = run(s, e_n=0.6, e_t=-0.4, dt=dt)
        assert n == 1
        scale = np.abs(v0).max()
        np.testing.assert_allclose(s["vel"][0], out[0:3], atol=1e-14 * scale)
        np.testing.assert_allclose(s["omega"][0], out[3:6], atol=1e-14 * np.abs(out).max())
        np.testing.assert_allclose(s["vel"][1], out[6:9], atol=1e-14 * scale)
        np.testing.assert_allclose(s["omega"][1], out[9:12], atol=1e-14 * np.abs(out).max())
        np.testing.assert_allclose(s["disp"], vel * dt + (s["vel"] - v0) * (1 - t) * dt,
                                   atol=1e-13 * scale * dt)
