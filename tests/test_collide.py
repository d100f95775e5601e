"""Tests of cfpd_foam.collide: conservation laws and the chapter's Eqs. 42-56.

1000 seeded random collisions per test (masses, radii over 3 decades, J in
[0.1, 1], random unit normals, approaching contacts); algebraic identities
are checked to 1e-12 relative to the magnitude of the terms involved.
"""

from __future__ import annotations

import numpy as np
import pytest

from cfpd_foam.collide import contact_velocity, pair_collision, wall_rebound

N = 1000
REL = 1e-12


def _unit(v):
    return v / np.linalg.norm(v)


def _g(vi, wi, vj, wj, n, ai, aj):
    """Eq. 48: g = v_ij - (a_i w_i + a_j w_j) x n."""
    return vi - vj - np.cross(ai * wi + aj * wj, n)


def _cases(seed, equal_J=False, eps=None):
    """Random approaching pair collisions (SI-like scales, log-uniform over 3 decades)."""
    rng = np.random.default_rng(seed)
    for _ in range(N):
        ai, aj = 1e-6 * 10 ** rng.uniform(-1.5, 1.5, 2)
        mi, mj = 1e-15 * 10 ** rng.uniform(-1.5, 1.5, 2)
        Ji, Jj = rng.uniform(0.1, 1.0, 2)
        if equal_J:
            Jj = Ji
        vi, vj = rng.normal(size=(2, 3)) * 1e-3
        wi, wj = rng.normal(size=(2, 3)) * 1e-3 / np.array([[ai], [aj]])
        n = _unit(rng.normal(size=3))
        if np.dot(_g(vi, wi, vj, wj, n, ai, aj), n) > 0:
            n = -n  # approaching: g . n < 0
        en, et = (rng.uniform(0, 1), rng.uniform(-1, 1)) if eps is None else eps
        yield dict(vi=vi, wi=wi, vj=vj, wj=wj, n=n, ai=ai, aj=aj, mi=mi, mj=mj, Ji=Ji, Jj=Jj,
                   en=en, et=et, rj=rng.normal(size=3) * 1e-5)


def _collide(c):
    out = pair_collision(*c["vi"], *c["wi"], *c["vj"], *c["wj"], *c["n"], c["ai"], c["aj"],
                         c["mi"], c["mj"], c["Ji"], c["Jj"], c["en"], c["et"])
    o = np.array(out)
    return o[0:3], o[3:6], o[6:9], o[9:12]


def _chapter_pair(c):
    """Eqs. 43-46 as printed (valid for J_i = J_j = J)."""
    vi, wi, vj, wj, n = c["vi"], c["wi"], c["vj"], c["wj"], c["n"]
    ai, aj, mi, mj, J, en, et = c["ai"], c["aj"], c["mi"], c["mj"], c["Ji"], c["en"], c["et"]
    mu = mi * mj / (mi + mj)
    g = _g(vi, wi, vj, wj, n, ai, aj)
    gn = np.dot(g, n) * n
    gt = -np.cross(n, np.cross(n, g))
    imp = (1 + en) * gn + (1 - et) / (1 + 1 / J) * gt
    rot = (1 - et) / (1 + J) * np.cross(n, gt)
    return (vi - mu / mi * imp, wi + mu / (mi * ai) * rot,
            vj + mu / mj * imp, wj + mu / (mj * aj) * rot)


def _close(a, b, scale):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) <= REL * scale


def test_pair_conserves_momentum_and_angular_momentum():
    for c in _cases(1):
        vi2, wi2, vj2, wj2 = _collide(c)
        mi, mj, Ii, Ij = c["mi"], c["mj"], c["Ji"] * c["mi"] * c["ai"] ** 2, \
            c["Jj"] * c["mj"] * c["aj"] ** 2
        # linear momentum
        p0 = mi * c["vi"] + mj * c["vj"]
        p1 = mi * vi2 + mj * vj2
        scale = mi * (np.abs(c["vi"]).max() + np.abs(vi2).max()) + \
            mj * (np.abs(c["vj"]).max() + np.abs(vj2).max())
        assert _close(p0, p1, scale)
        # total angular momentum about the origin, r_i = r_j + (a_i + a_j) n
        rj = c["rj"]
        ri = rj + (c["ai"] + c["aj"]) * c["n"]

        def L(vi, wi, vj, wj, ri=ri, rj=rj, Ii=Ii, Ij=Ij, mi=mi, mj=mj):
            return Ii * wi + Ij * wj + mi * np.cross(ri, vi) + mj * np.cross(rj, vj)

        def Lscale(vi, wi, vj, wj, ri=ri, rj=rj, Ii=Ii, Ij=Ij, mi=mi, mj=mj):
            return (Ii * np.abs(wi).max() + Ij * np.abs(wj).max()
                    + mi * np.linalg.norm(ri) * np.abs(vi).max()
                    + mj * np.linalg.norm(rj) * np.abs(vj).max())

        s = Lscale(c["vi"], c["wi"], c["vj"], c["wj"]) + Lscale(vi2, wi2, vj2, wj2)
        assert _close(L(c["vi"], c["wi"], c["vj"], c["wj"]), L(vi2, wi2, vj2, wj2), 3 * s)
        # each sphere's angular momentum about the contact point
        for v0, w0, v1, w1, m, inertia, arm in (
            (c["vi"], c["wi"], vi2, wi2, mi, Ii, c["ai"] * c["n"]),
            (c["vj"], c["wj"], vj2, wj2, mj, Ij, -c["aj"] * c["n"]),
        ):
            l0 = inertia * w0 + m * np.cross(arm, v0)
            l1 = inertia * w1 + m * np.cross(arm, v1)
            sc = inertia * (np.abs(w0).max() + np.abs(w1).max()) + \
                m * np.linalg.norm(arm) * (np.abs(v0).max() + np.abs(v1).max())
            assert _close(l0, l1, 3 * sc)


def test_pair_restitution_and_energy():
    """g_n' = -e_n g_n, g_t' = +e_t g_t, and dE = -mu(1-e_n^2)|g_n|^2/2 - mu_t(1-e_t^2)|g_t|^2/2."""
    for c in _cases(2):
        vi2, wi2, vj2, wj2 = _collide(c)
        n = c["n"]
        g0 = _g(c["vi"], c["wi"], c["vj"], c["wj"], n, c["ai"], c["aj"])
        g1 = _g(vi2, wi2, vj2, wj2, n, c["ai"], c["aj"])
        gn0, gn1 = np.dot(g0, n), np.dot(g1, n)
        gt0, gt1 = g0 - gn0 * n, g1 - gn1 * n
        sg = np.linalg.norm(g0)
        assert abs(gn1 + c["en"] * gn0) <= 10 * REL * sg
        assert _close(gt1, c["et"] * gt0, 10 * sg)
        mi, mj, Ji, Jj = c["mi"], c["mj"], c["Ji"], c["Jj"]
        Ii, Ij = Ji * mi * c["ai"] ** 2, Jj * mj * c["aj"] ** 2

        def E(vi, wi, vj, wj, mi=mi, mj=mj, Ii=Ii, Ij=Ij):
            return 0.5 * (mi * vi @ vi + mj * vj @ vj + Ii * wi @ wi + Ij * wj @ wj)

        mu = 1 / (1 / mi + 1 / mj)
        mut = 1 / (1 / mu + 1 / (Ji * mi) + 1 / (Jj * mj))
        e0 = E(c["vi"], c["wi"], c["vj"], c["wj"])
        dE = -0.5 * mu * (1 - c["en"] ** 2) * gn0**2 - 0.5 * mut * (1 - c["et"] ** 2) * gt0 @ gt0
        assert E(vi2, wi2, vj2, wj2) - e0 == pytest.approx(dE, abs=10 * REL * e0)
        assert E(vi2, wi2, vj2, wj2) <= e0 * (1 + REL)


@pytest.mark.parametrize("et", [1.0, -1.0])
def test_pair_elastic_conserves_energy(et):
    for c in _cases(3, eps=(1.0, et)):
        vi2, wi2, vj2, wj2 = _collide(c)
        mi, mj = c["mi"], c["mj"]
        Ii, Ij = c["Ji"] * mi * c["ai"] ** 2, c["Jj"] * mj * c["aj"] ** 2

        def E(vi, wi, vj, wj, mi=mi, mj=mj, Ii=Ii, Ij=Ij):
            return 0.5 * (mi * vi @ vi + mj * vj @ vj + Ii * wi @ wi + Ij * wj @ wj)

        e0 = E(c["vi"], c["wi"], c["vj"], c["wj"])
        assert E(vi2, wi2, vj2, wj2) == pytest.approx(e0, rel=10 * REL)
        if et == 1.0:  # smooth: no tangential impulse, spins untouched
            assert np.array_equal(wi2, c["wi"]) and np.array_equal(wj2, c["wj"])


def test_pair_reduces_to_chapter_for_equal_J():
    for c in _cases(4, equal_J=True):
        ours = _collide(c)
        ref = _chapter_pair(c)
        for a, b in zip(ours, ref, strict=True):
            assert _close(a, b, 10 * np.abs(b).max() + 1e-300)


def test_pair_symmetry_swap_i_j():
    """Swapping the spheres and reversing n swaps the results."""
    for c in list(_cases(5))[:200]:
        vi2, wi2, vj2, wj2 = _collide(c)
        out = np.array(pair_collision(*c["vj"], *c["wj"], *c["vi"], *c["wi"], *(-c["n"]),
                                      c["aj"], c["ai"], c["mj"], c["mi"], c["Jj"], c["Ji"],
                                      c["en"], c["et"]))
        for a, b in zip((out[0:3], out[3:6], out[6:9], out[9:12]), (vj2, wj2, vi2, wi2),
                        strict=True):
            assert _close(a, b, 10 * np.abs(b).max())


# ----------------------------------------------------------------------------------------------
# wall
# ----------------------------------------------------------------------------------------------


def _wall(c):
    o = np.array(wall_rebound(*c["vi"], *c["wi"], *c["n"], c["ai"], c["en"], c["et"], c["Ji"]))
    return o[:3], o[3:]


def _chapter_wall(c):
    """Eqs. 51-52 (with 1 + J^-1 in Eq. 51) and 55."""
    v, w, n, a, J, en, et = c["vi"], c["wi"], c["n"], c["ai"], c["Ji"], c["en"], c["et"]
    g = v - a * np.cross(w, n)
    gn = np.dot(g, n) * n
    gt = -np.cross(n, np.cross(n, g))
    return (v - ((1 + en) * gn + (1 - et) / (1 + 1 / J) * gt),
            w + (1 - et) / (1 + J) * np.cross(n, gt) / a)


def test_wall_equals_chapter_and_infinite_mass_pair():
    for c in _cases(6):
        v2, w2 = _wall(c)
        rv, rw = _chapter_wall(c)
        assert _close(v2, rv, 10 * np.abs(rv).max())
        assert _close(w2, rw, 10 * np.abs(rw).max())
        # pair rule with m_j = inf, v_j = w_j = 0 (any a_j): the same
        p = dict(c, mj=np.inf, vj=np.zeros(3), wj=np.zeros(3))
        pv, pw, pvj, pwj = _collide(p)
        assert _close(pv, v2, 10 * np.abs(v2).max())
        assert _close(pw, w2, 10 * np.abs(w2).max())
        assert np.all(pvj == 0.0) and np.all(pwj == 0.0)
        # and the limit of a very heavy, very large sphere converges to it
        p = dict(c, mj=1e15 * c["mi"], aj=1e15 * c["ai"], vj=np.zeros(3), wj=np.zeros(3))
        pv, pw, _, _ = _collide(p)
        assert _close(pv, v2, 1e3 * np.abs(v2).max())
        assert _close(pw, w2, 1e3 * np.abs(w2).max())


def test_wall_conservation_restitution_energy():
    """About the contact point (r - r_c = a n) the angular momentum is conserved; v'.n = -e_n v.n;
    g_t' = e_t g_t; dE = -m(1-e_n^2) v_n^2/2 - m J/(1+J) (1-e_t^2)|g_t|^2/2."""
    for c in _cases(7):
        v, w, n, a, J, m = c["vi"], c["wi"], c["n"], c["ai"], c["Ji"], c["mi"]
        inertia = J * m * a * a
        v2, w2 = _wall(c)
        l0 = inertia * w + m * a * np.cross(n, v)
        l1 = inertia * w2 + m * a * np.cross(n, v2)
        sc = inertia * (np.abs(w).max() + np.abs(w2).max()) + \
            m * a * (np.abs(v).max() + np.abs(v2).max())
        assert _close(l0, l1, 3 * sc)
        assert abs(np.dot(v2, n) + c["en"] * np.dot(v, n)) <= 10 * REL * np.linalg.norm(v)
        g0 = np.array(contact_velocity(*v, *w, *n, a))
        g1 = np.array(contact_velocity(*v2, *w2, *n, a))
        gt0 = g0 - np.dot(g0, n) * n
        gt1 = g1 - np.dot(g1, n) * n
        assert _close(gt1, c["et"] * gt0, 10 * np.linalg.norm(g0))

        def E(v, w, m=m, inertia=inertia):
            return 0.5 * (m * v @ v + inertia * w @ w)

        dE = -0.5 * m * (1 - c["en"] ** 2) * np.dot(v, n) ** 2 \
            - 0.5 * m * J / (1 + J) * (1 - c["et"] ** 2) * gt0 @ gt0
        assert E(v2, w2) - E(v, w) == pytest.approx(dE, abs=10 * REL * E(v, w))


@pytest.mark.parametrize("et", [1.0, -1.0])
def test_wall_elastic_conserves_energy(et):
    for c in _cases(8, eps=(1.0, et)):
        v, w, a, m = c["vi"], c["wi"], c["ai"], c["mi"]
        inertia = c["Ji"] * m * a * a
        v2, w2 = _wall(c)
        e0 = 0.5 * (m * v @ v + inertia * w @ w)
        assert 0.5 * (m * v2 @ v2 + inertia * w2 @ w2) == pytest.approx(e0, rel=10 * REL)


def test_wall_special_cases():
    n = np.array([0.0, 0.0, 1.0])
    v = np.array([0.3, -0.2, -1.0])
    w = np.array([1.0, 2.0, 3.0])
    # smooth elastic: mirror the normal velocity, spin untouched
    out = wall_rebound(*v, *w, *n, 0.5, 1.0, 1.0, 0.4)
    assert out == (0.3, -0.2, 1.0, 1.0, 2.0, 3.0)
    # fully inelastic, no-slip (e_t = 0): the contact point ends at rest
    out = np.array(wall_rebound(*v, *w, *n, 0.5, 0.0, 0.0, 0.4))
    assert np.allclose(contact_velocity(*out[:3], *out[3:], *n, 0.5), 0.0, atol=1e-15)
    # rolling without slip is left alone by a no-slip wall (g = 0)
    wr = np.array([0.0, 2.0, 0.0])
    vr = np.array(contact_velocity(0.0, 0.0, 0.0, *(-wr), *n, 0.5))  # v = a w x n, so g = 0
    out = np.array(wall_rebound(*vr, *wr, *n, 0.5, 0.5, 0.0, 0.4))
    assert np.allclose(out, np.concatenate([vr, wr]), atol=1e-15)
    # point particle: no spin change, finite
    out = wall_rebound(*v, *w, *n, 0.0, 0.5, 0.0, 0.4)
    assert np.all(np.isfinite(out)) and out[3:] == (1.0, 2.0, 3.0)
