"""Particle-wall collisions against a mesh's wall faces, edges and corners (Eqs. 51-56, the
``rebound`` action) on a real OpenFOAM mesh: ``blockmesh_cases.octant_box``, a closed box
whose solid octant has a convex corner and convex edges (blockMesh, split into tets).

A sphere aimed at the corner, at an edge and at a face rebounds from the contact point's
normal — from the nearest point of the wall (the vertex, the edge, the face's interior) to
the centre at the touch — with the wall rule (``collide.wall_rebound``: the normal
velocity times -e_n, the spin change), and then flies straight on from the touch point.
The contact is an event during the step (``boundaries.first_wall_touch``), so the result
does not depend on where in a step the sphere touches: with a step of a / 10 the velocity
and spin match to 1e-9 of the speed and the path to 1e-9 of a step (round-off of the
touch bisection, 2^-50 of a step).  The former end-of-step rule (the normal at the end of
the step) missed by O(v dt / a): 7 % of the speed at the corner for dt = a / (10 v).
The kinetic energy of the normal motion falls by e_n^2 and, for a smooth wall (e_t = 1),
nothing else changes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from blockmesh_cases import octant_box

from cfpd_foam.collide import wall_rebound
from cfpd_foam.drivers import advance, setup_run
from cfpd_foam.flow import build_flow
from cfpd_foam.mesh import locate
from cfpd_foam.particles import ACTIVE, REBOUND, SOLID_SPHERE_J, make_particles

L = 1e-3


@pytest.fixture(scope="module")
def octant(tmp_path_factory):
    from cfpd_foam.foam import load_case

    return load_case(octant_box(tmp_path_factory.mktemp("octant") / "box", L=L))


def _throw(loaded, q, n, vdir, w, e_n, e_t, *, a=1e-4, V=0.1, nsub=10.0, n_steps=30,
           before=10.3):
    """A glass sphere (radius a) flying at speed V along vdir touches the wall at the
    point q with the contact normal n, ``before`` steps of a / (nsub V) after the start
    (fluid at rest, drag negligible: mu = 1e-14 Pa s).  Returns (state after n_steps,
    expected velocity and spin, expected centre)."""
    mesh = loaded.mesh
    npt = mesh.points.shape[0]
    flow = build_flow(mesh, np.zeros((npt, 3)), np.zeros((npt, 3, 3)), 1.0, 1e-14)
    n = np.asarray(n, float) / np.linalg.norm(n)
    v = V * np.asarray(vdir, float) / np.linalg.norm(vdir)
    assert v @ n < 0.0
    touch = np.asarray(q, float) + a * n
    dt = a / (V * nsub)
    t_touch = before * dt
    r0 = (touch - v * t_touch)[None, :]
    p = make_particles(r0, np.array([a]), np.array([2500.0]), locate(mesh, r0), seed=1)
    p.v[:] = v
    p.omega[:] = w
    npatch = len(mesh.patch_names)
    s = setup_run(mesh, p, dt=dt, mu=flow.mu, rho_f=flow.rho, faxen=False, rotation=True,
                  patch_action=np.full(npatch, REBOUND, np.int8),
                  patch_en=np.full(npatch, e_n), patch_et=np.full(npatch, e_t))
    advance(mesh, flow, p, s, n_steps)
    after = np.array(wall_rebound(*v, *w, *n, a, e_n, e_t, SOLID_SPHERE_J))
    r_exp = touch + after[:3] * (n_steps * dt - t_touch)
    assert p.fate[0] == ACTIVE
    return p, v, after, r_exp, dt


CASES = {
    # the convex corner (L, L, L): the centre at the touch is in the corner's region
    "corner": ((L, L, L), (-1.0, -2.0, -3.0), (1.0, 0.5, 0.2)),
    # the convex edge x = y = L, z in [L, 2L]
    "edge": ((L, L, 1.5 * L), (-1.0, -2.0, 0.0), (1.0, 0.7, -0.3)),
    # the face x = L of the solid octant
    "face": ((L, 1.5 * L, 1.5 * L), (-1.0, 0.0, 0.0), (1.0, 0.7, -0.3)),
}


@pytest.mark.parametrize("where", list(CASES))
@pytest.mark.parametrize("e_n, e_t", [(0.7, 1.0), (0.7, -0.5)])
def test_rebound_from_the_contact_normal(octant, where, e_n, e_t):
    """The velocity, spin and path after the touch are the wall rule's with the normal
    from the nearest point of the wall (module docstring), to round-off."""
    q, n, vdir = CASES[where]
    w = np.array([100.0, -300.0, 50.0])
    p, v, after, r_exp, dt = _throw(octant, q, n, vdir, w, e_n, e_t)
    V = float(np.linalg.norm(v))
    a = float(p.a[0])
    np.testing.assert_allclose(p.v[0], after[:3], rtol=0, atol=1e-9 * V)
    np.testing.assert_allclose(p.omega[0] * a, after[3:] * a, rtol=0, atol=1e-9 * V)
    np.testing.assert_allclose(p.r[0], r_exp, rtol=0, atol=1e-9 * V * dt)
    if e_t == 1.0:
        # energy: the normal part by e_n^2, the tangential part and the spin unchanged
        nn = np.asarray(n) / np.linalg.norm(n)
        m = float(p.m[0])
        ke0 = 0.5 * m * v @ v
        ke1 = 0.5 * m * p.v[0] @ p.v[0]
        assert ke1 == pytest.approx(ke0 - (1 - e_n**2) * 0.5 * m * (v @ nn) ** 2, rel=1e-9)
        # (the fluid's rotational drag, mu = 1e-14 Pa s, takes 2e-8 of the spin)
        np.testing.assert_allclose(p.omega[0], w, rtol=1e-7)


def test_a_grazing_pass_over_an_edge_is_a_contact(octant):
    """A sphere whose path passes 0.9 a from the edge enters and leaves its reach within
    one step (a step of 2 a, the chord 0.87 a, touching 0.3 of a step after its start):
    neither end of the step overlaps the wall, and it still collides."""
    a, V = 1e-4, 0.1
    n = np.array([-1.0, -1.0, 0.0]) / math.sqrt(2.0)     # the normal at the touch
    t = np.array([1.0, -1.0, 0.0]) / math.sqrt(2.0)
    s = 0.9                                              # impact parameter / a
    vdir = -math.sqrt(1.0 - s * s) * n + s * t
    p, v, after, r_exp, dt = _throw(octant, (L, L, 1.5 * L), n, vdir, np.zeros(3), 1.0,
                                    1.0, a=a, V=V, nsub=0.5, n_steps=3, before=0.3)
    assert np.linalg.norm(p.v[0] - v) > 0.5 * V        # it did rebound
    np.testing.assert_allclose(p.v[0], after[:3], rtol=0, atol=1e-9 * V)
    np.testing.assert_allclose(p.r[0], r_exp, rtol=0, atol=1e-9 * V * dt)


def test_soft_sphere_fluid_keeps_its_energy_with_rebound_walls():
    """Velocity Verlet, a soft-sphere fluid (Groot-Warren's DPD repulsion, no thermostat:
    conservative, 648 spheres of radius 0.01 r_c at density 3, reduced units written as
    SI) in a closed box whose walls rebound elastically (e = et = 1): over 10 time units at
    dt = 0.01 the energy stays within 5 % (measured +2.2 %; with specular point walls,
    `reflect`, +1.0 %).  A step here is 0.04, four radii, so centres cross the wall
    faces: their path was mirrored in the face plane instead of the plane a inside it,
    putting the sphere up to 2a too near the wall, and the fluid lost 14 % of its
    energy."""
    from cfpd_foam.drivers import PairSetup
    from cfpd_foam.integrators import SCHEME_VERLET
    from cfpd_foam.meshgen import box_mesh
    from cfpd_foam.physics.pairs.accumulate import sum_pair_energy
    from cfpd_foam.physics.pairs.cells import candidate_pairs
    from cfpd_foam.physics.pairs.forces import DPDRepulsion

    side, a, dt = 6.0, 0.01, 0.01
    mesh = box_mesh((3, 3, 3), (0, 0, 0), (side, side, side))
    npt = mesh.points.shape[0]
    flow = build_flow(mesh, np.zeros((npt, 3)), np.zeros((npt, 3, 3)), 1.0, 1e-5)
    n = int(3 * side**3)
    r = np.random.default_rng(2).uniform(0.05 + a, side - 0.05 - a, (n, 3))
    p = make_particles(r, np.full(n, a), np.full(n, 1.0 / (4 / 3 * np.pi * a**3)),
                       locate(mesh, r), seed=2)
    p.v[:] = np.random.default_rng(3).normal(size=(n, 3))
    par = DPDRepulsion.pack({"a": 25.0, "rc": 1.0}, None, dt)
    npatch = len(mesh.patch_names)
    s = setup_run(mesh, p, dt=dt, mu=1e-5, rho_f=1.0, rotation=False, faxen=False,
                  scheme=np.full(n, SCHEME_VERLET, np.int8), driver="lockstep",
                  pairs=PairSetup(("dpdRepulsion",), (par,), 1.0, 7),
                  patch_action=np.full(npatch, REBOUND, np.int8), patch_en=np.ones(npatch),
                  patch_et=np.ones(npatch))

    def energy():
        I, J = candidate_pairs(p.r, p.a, np.ones(n, bool), 1.0)
        return (0.5 * (p.m[:, None] * p.v**2).sum()
                + sum_pair_energy(DPDRepulsion.energy, par, p.r, p.a, I, J))

    e0 = energy()
    advance(mesh, flow, p, s, int(round(10.0 / dt)))
    assert np.all(p.fate == ACTIVE)
    assert s.stats.sum() > 0
    assert abs(energy() / e0 - 1.0) < 0.05
