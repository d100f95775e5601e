"""Axisymmetric wedge cases: a particle crossing a wedge patch is rotated onto the other.

The case (``blockmesh_cases.wedge_pipe``): a 5-degree wedge of a periodic pipe, R = 1 mm,
L = 2 mm, 20 x 4 cells one cell thick (80 cells, prisms at the axis), air-like fluid
(nu = 1.5e-5 m^2/s, rho = 1.2 kg/m^3), driven axially by ``meanVelocityForce`` (mean
speed 10 mm/s) and swirled by a wall turning at Omega = 50 rad/s, solved by simpleFoam.
Its steady solution is the exact Navier-Stokes one, Poiseuille plus a rigid swirl:
u_x = 2 Ubar (1 - r^2/R^2), u_phi = Omega r.  The swirl carries every particle across the
wedge planes again and again (a 5-degree wedge is crossed every 1.7 ms at Omega = 50).

- Tracers: a rotation about the axis keeps r exactly, so r stays what it was at
  injection up to the interpolated field's radial velocity (the vertex values' radial
  component is <= 0.11 % of Omega r).
- Centrifugal settling of heavy particles (Stokes drag only, rho_p / rho = 833):
  with w = y + i z, the swirl U = Omega e_x x r gives tau w'' + w' = i Omega w, so
  w(t) = A e^{s1 t} + B e^{s2 t} with s = (-1 +- sqrt(1 + 4 i Omega tau)) / (2 tau) and
  A + B = w0, A s1 + B s2 = i Omega w0 (injected with the fluid's velocity); |w(t)| is
  the exact radius.  Re(s1) ~ Omega^2 tau = 3.1 /s here (d = 20 um, tau = 1.23 ms,
  Omega tau = 0.062): the particles spiral out from 0.15-0.3 R to 0.3-0.65 R in 0.25 s.
  A mirror at the wedge planes in place of the rotation turns the swirl of the particle
  back at every crossing, and makes the planes walls to a finite sphere.
"""

from __future__ import annotations

import numpy as np
import pytest
from blockmesh_cases import BASHRC, wedge_pipe
from test_track import _final_state, check_every_fate

from cfpd_foam.cyclic import CyclicError, coupled_mask, cyclic_table
from cfpd_foam.foam import load_case
from cfpd_foam.particles import ACTIVE, CYCLIC
from cfpd_foam.patches import patch_fluxes, patch_interactions
from cfpd_foam.track import run_case

R, LW, UBAR, OMEGA, WEDGE = 1e-3, 2e-3, 0.01, 50.0, np.deg2rad(5.0)
RHO, NU = 1.2, 1.5e-5


@pytest.fixture(scope="module")
def wedge(tmp_path_factory):
    if not BASHRC.exists():
        pytest.fail("OpenFOAM is not installed: apt-get install openfoam (scripts/setup.sh)")
    return wedge_pipe(tmp_path_factory.mktemp("wedge") / "wedge", R=R, L=LW, Ubar=UBAR,
                      omega=OMEGA, nu=NU)


@pytest.fixture(scope="module")
def wedge_loaded(wedge):
    return load_case(wedge, use_cache=False)


def _quiet(**kw):
    base = {"output.positions": "false", "output.hdf5": "true", "output.tracks": "false",
            "fluid.rho": str(RHO), "gravity": "(0 0 0)", "rotation": "false",
            "injection.type": "file", "injection.file": '"wedge_positions.csv"',
            "injection.velocity": "fluid"}
    base.update({k: str(v) for k, v in kw.items()})
    return base


def _inject(case, r0, seed):
    """Positions at radii r0 (N,), random x and angle inside the wedge; written to the
    case's injection file; returns them (N, 3)."""
    rng = np.random.default_rng(seed)
    phi = rng.uniform(-0.4, 0.4, r0.size) * WEDGE
    x = rng.uniform(0.1, 0.9, r0.size) * LW
    pts = np.column_stack([x, r0 * np.cos(phi), r0 * np.sin(phi)])
    np.savetxt(case / "wedge_positions.csv", pts, delimiter=",", header="x,y,z",
               comments="")
    return pts


def test_wedge_pair_and_vertex_values(wedge_loaded):
    """The two wedge patches are a pair rotated by the wedge angle about x (through the
    axis), both ways; the summary's dimension says so; the vertex field is the swirl:
    its radial component within 0.2 % of Omega r (measured 0.11 %), u_phi within 1.5 %
    of Omega R (measured 0.73 %, at the axis prisms), u_x within 0.5 % of 2 Ubar."""
    lc = wedge_loaded
    m = lc.mesh
    assert lc.dimension.startswith("axisymmetric (wedge patches: a particle crossing one "
                                   "is rotated about the axis")
    tab = lc.cyclic_table()
    f, b = m.patch_names.index("front"), m.patch_names.index("back")
    assert tab.partner[f] == b and tab.partner[b] == f
    for i in (f, b):
        Rm = tab.xform[i, :9].reshape(3, 3)
        ang = np.arccos(0.5 * (np.trace(Rm) - 1))
        assert ang == pytest.approx(WEDGE, rel=1e-9)
        np.testing.assert_allclose(Rm[0], [1, 0, 0], atol=1e-12)   # about x
        np.testing.assert_allclose(tab.xform[i, 9:12], 0, atol=1e-11 * R)  # through the axis
    act, _, _ = patch_interactions((), m.patch_names, m.patch_types,
                                   patch_fluxes(m, lc.U_vert))
    assert act[f] == CYCLIC and act[b] == CYCLIC
    P, U = m.points, lc.U_vert
    r = np.hypot(P[:, 1], P[:, 2])
    far = r > 1e-9
    er = np.zeros_like(P)
    er[far, 1:] = P[far, 1:] / r[far, None]
    ephi = np.column_stack([np.zeros_like(r), -er[:, 2], er[:, 1]])
    ur = np.einsum("ij,ij->i", U, er)
    assert np.all(np.abs(ur[far]) < 2e-3 * OMEGA * r[far])
    uphi = np.einsum("ij,ij->i", U, ephi)
    assert np.all(np.abs(uphi - OMEGA * r) < 0.015 * OMEGA * R)
    assert np.all(np.abs(U[:, 0] - 2 * UBAR * (1 - r**2 / R**2)) < 0.005 * 2 * UBAR)


def test_a_single_wedge_patch_stays_a_mirror():
    """Only a pair of wedge patches is coupled; a lone one keeps the mirror."""
    assert coupled_mask(["wall", "wedge", "wedge", "empty"]).tolist() == [
        False, True, True, False]
    assert not coupled_mask(["wall", "wedge", "patch"]).any()


def test_a_wedge_pair_that_does_not_match_is_refused(wedge_loaded):
    """Faces of one wedge patch that do not land on the other are refused by name."""
    import copy

    m = copy.copy(wedge_loaded.mesh)
    f = m.patch_names.index("front")
    xyz = m.bface_xyz.copy().reshape(-1, 3, 3)
    sel = m.bface_patch == f
    xyz[sel, :, 0] += 0.5 * LW            # shift the front plane's triangles along x
    m.bface_xyz = xyz.reshape(m.bface_xyz.shape)
    with pytest.raises(CyclicError, match="patch 'front' \\(wedge\\).*does not take"):
        cyclic_table(m, {"inlet": {"neighbourPatch": "outlet"},
                         "outlet": {"neighbourPatch": "inlet"}}, "constant/polyMesh/boundary")


@pytest.mark.slow
def test_tracers_keep_their_radius_in_the_swirl(wedge, wedge_loaded):
    """40 tracers at 0.15-0.85 R for 0.5 s (4 turns, ~290 crossings of the wedge planes
    each): all active, 0 rejected steps, r unchanged to 0.3 % of R (measured 0.14 %: the
    solver's field; tracers alone do not tell a rotation from a mirror, which also keeps
    r), and still inside the wedge."""
    r0 = np.linspace(0.15, 0.85, 40) * R
    _inject(wedge, r0, seed=1)
    run, s = run_case(wedge, _quiet(model="tracer", endTime="0.5", deltaT="2e-4",
                                    writeInterval="0.1", name="tracers"), overwrite=True)
    p = _final_state(run)
    check_every_fate(wedge_loaded, p, s)
    assert s["active"] == 40 and s["engine"]["rejected_steps"] == 0
    assert s["dimension"].startswith("axisymmetric")
    o = np.argsort(p.id)
    r = np.hypot(p.r[o, 1], p.r[o, 2])
    dr = np.abs(r - r0)
    print("max |dr| / R", dr.max() / R)
    assert dr.max() < 3e-3 * R
    # still inside the wedge
    assert np.all(np.abs(np.arctan2(p.r[:, 2], p.r[:, 1])) <= 0.5 * WEDGE + 1e-9)


def _spiral(r0, t, tau):
    s1 = (-1 + np.sqrt(1 + 4j * OMEGA * tau)) / (2 * tau)
    s2 = (-1 - np.sqrt(1 + 4j * OMEGA * tau)) / (2 * tau)
    A = r0 * (1j * OMEGA - s2) / (s1 - s2)
    return np.abs(A * np.exp(s1 * t) + (r0 - A) * np.exp(s2 * t))


@pytest.mark.slow
def test_centrifugal_settling_against_the_exact_spiral(wedge, wedge_loaded):
    """20 heavy particles (d = 20 um, rho_p = 1000) from r0 = 0.15-0.3 R for 0.25 s (2 turns,
    ~140 crossings each): r(t) the exact spiral (module docstring) within 3 % (measured
    below; the field's u_phi is 0.7 % slow near the axis, which slows the drift by
    twice that, and the explicit flow sampling adds ~(Omega dt)^2 / (2 tau Omega^2) ~ 0.1 %),
    none lost, 0 rejected steps.  Measured: 0.17-0.32 % above the spiral.  With mirrors in
    place of the rotation (the wedge pairing removed) this test fails: 19 of the 20 end on
    the wall within the 0.25 s (the wedge planes are then walls to a finite sphere, and
    near the axis the 5-degree wedge is narrower than its diameter)."""
    d, rho_p = 20e-6, 1000.0
    tau = rho_p * d**2 / (18 * RHO * NU)
    r0 = np.linspace(0.15, 0.3, 20) * R
    _inject(wedge, r0, seed=2)
    T = 0.25
    run, s = run_case(wedge, _quiet(model="inertial", endTime=str(T), deltaT="1e-5",
                                    writeInterval="0.05", name="spiral",
                                    **{"particle.diameter": str(d),
                                       "particle.density": str(rho_p)}), overwrite=True)
    p = _final_state(run)
    check_every_fate(wedge_loaded, p, s)
    assert s["active"] == 20 and s["engine"]["rejected_steps"] == 0
    o = np.argsort(p.id)
    r = np.hypot(p.r[o, 1], p.r[o, 2])
    exact = _spiral(r0, T, tau)
    rel = r / exact - 1
    print("r/R", r / R, "exact", exact / R, "rel", rel)
    assert np.all(exact / r0 > 1.9)          # the drift is large: the test can see it
    assert np.abs(rel).max() < 0.03
    assert np.all(p.fate == ACTIVE)
