"""The FTS level of the hydrodynamics (cfpd_foam.physics.hydro.rpy_fts and the FTS path
of overdamped_step): the grand mobility's symmetry, its FT part, positive definiteness
with overlaps, the exact one-sphere disturbance of a straining flow, a pair in pure
strain against Batchelor & Green (1972), x11a against the exact two-sphere value, and
the drift of the stresslet-eliminated mobility."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hydro_reference import x_functions

from cfpd_foam.drivers import HydroSetup, advance, pack_terms, setup_run
from cfpd_foam.drivers.interactions import sample_for_step
from cfpd_foam.integrators import SCHEME_OVERDAMPED
from cfpd_foam.mesh import locate
from cfpd_foam.particles import ACTIVE, make_particles
from cfpd_foam.physics.hydro import HydroOptions, overdamped_step, rpy, rpy_fts
from cfpd_foam.physics.parts import RunContext

MU, A, KT, DT = 1.0e-3, 1.0e-6, 4.11e-21, 1.0e-3


def _step(pos, a, strain=None, *, u=None, force=None, level="FTS", kT=0.0, rng=None):
    n = pos.shape[0]
    z3 = np.zeros((n, 3))
    strain = np.zeros((n, 3, 3)) if strain is None else strain
    return overdamped_step(
        pos, a, z3 if force is None else force, z3, z3 if u is None else u, z3, strain,
        mu=MU, kT=kT, dt=DT, normals=z3, wall_gap=np.full(n, np.inf),
        options=HydroOptions(level=level), rng=rng)


def test_symmetric_and_its_ft_part_is_the_ft_mobility():
    """With the stresslets free (S = 0) the FTS grand mobility acts as the FT one: its F, T
    rows and columns are rpy_mobility exactly, and the whole matrix is exactly symmetric
    (Lorentz reciprocity), for separated and overlapping unequal spheres."""
    rng = np.random.default_rng(5)
    for box in (8.0, 1.5):
        pos = rng.uniform(0.0, box, (6, 3))
        a = rng.uniform(0.3, 1.0, 6)
        m = rpy_fts.fts_mobility(pos, a, MU)
        np.testing.assert_array_equal(m, m.T)
        f = np.arange(66).reshape(6, 11)[:, :6].reshape(-1)
        np.testing.assert_array_equal(m[np.ix_(f, f)], rpy.rpy_mobility(pos, a, MU))


def test_positive_definite_random_overlapping_configurations():
    """300 random clusters of 2-8 spheres of radii 0.2-1 in a box of side 2 (most with
    overlapping pairs, some with a sphere inside another): the smallest eigenvalue of the
    11N matrix is positive.  (The stresslet blocks of overlapping pairs evaluated at
    the contact distance instead fail this in 4 % of such clusters.)"""
    rng = np.random.default_rng(2013)
    n_overlap = n_inside = 0
    worst = np.inf
    for _ in range(300):
        n = int(rng.integers(2, 9))
        pos = rng.uniform(0.0, 2.0, (n, 3))
        a = rng.uniform(0.2, 1.0, n)
        lam = np.linalg.eigvalsh(rpy_fts.fts_mobility(pos, a, 1.0))
        worst = min(worst, lam[0] / lam[-1])
        iu = np.triu_indices(n, 1)
        r = np.linalg.norm(pos[:, None] - pos[None], axis=2)[iu]
        n_overlap += int(np.count_nonzero(r < (a[:, None] + a[None])[iu]))
        n_inside += int(np.count_nonzero(r <= np.abs(a[:, None] - a[None])[iu]))
    assert n_overlap > 900 and n_inside > 30
    assert worst > 0.0


@pytest.mark.parametrize("ai, aj", [(1.0, 1.0), (0.4, 1.0), (1.0, 0.3)])
def test_overlap_quadrature_is_the_far_field_form_where_both_apply(ai, aj):
    """The overlapping pairs' blocks (averages of the regularised kernel by quadrature)
    equal the analytic far-field blocks for separated spheres (to 1e-6: central
    differences of step 1e-3 a, error ~ h^2), and both sides of contact agree (the
    blocks are continuous at r = a_i + a_j, relative jump < 1e-5 across 1e-7 r)."""
    e = np.array([0.3, 0.5, math.sqrt(1 - 0.34)])
    for r in (1.2 * (ai + aj), 2.5 * (ai + aj)):
        far = [np.zeros((3, 5)), np.zeros((3, 5)), np.zeros((5, 5))]
        near = [np.zeros((3, 5)), np.zeros((3, 5)), np.zeros((5, 5)), np.zeros((3, 5))]
        rev = [np.zeros((3, 5)), np.zeros((3, 5)), np.zeros((5, 5))]
        rpy_fts._dipole_rows(r * e, np.zeros(3), ai, aj, 1.0, rpy_fts.BASIS, *far)
        rpy_fts._dipole_rows(np.zeros(3), r * e, aj, ai, 1.0, rpy_fts.BASIS, *rev)
        rpy_fts._overlap_dipole_rows(r * e, np.zeros(3), ai, aj, 1.0, rpy_fts.BASIS,
                                     rpy_fts._GX, rpy_fts._GW, *near)
        for x, y in zip(far + [rev[0]], near, strict=True):
            assert np.abs(x - y).max() < 1e-6 * np.abs(x).max()
    s = ai + aj
    pos_in = np.array([[0.0, 0.0, 0.0], (1 - 1e-7) * s * e])
    pos_out = np.array([[0.0, 0.0, 0.0], (1 + 1e-7) * s * e])
    m_in = rpy_fts.fts_mobility(pos_in, np.array([ai, aj]), 1.0)
    m_out = rpy_fts.fts_mobility(pos_out, np.array([ai, aj]), 1.0)
    assert np.abs(m_in - m_out).max() < 1e-5 * np.abs(m_out).max()


def test_one_sphere_in_strain_disturbs_a_tracer_as_the_exact_solution():
    """A sphere of radius a held in a pure straining flow E x: the velocity of a point
    tracer (radius 1e-7 a) at x is E x + the exact disturbance (Batchelor 1967,
    Eq. 4.11.15) u' = -a^5 E.x / r^5 - 5/2 x (x.E.x)(a^3/r^5 - a^5/r^7), to 1e-10
    relative at three distances (the RPY form is exact here; 1e-7 a tracer radius gives
    1e-14).  The tracer's angular velocity is half the vorticity of that field, by
    central differences of u' (error 1e-9 relative)."""
    rng = np.random.default_rng(7)
    e_inf = rng.normal(size=(3, 3))
    e_inf = 0.5 * (e_inf + e_inf.T) - np.trace(e_inf) / 3 * np.eye(3)

    def exact(x):
        r = np.linalg.norm(x)
        return (-A**5 * e_inf @ x / r**5
                - 2.5 * x * (x @ e_inf @ x) * (A**3 / r**5 - A**5 / r**7))

    a = np.array([A, 1e-7 * A])
    strain = np.repeat(e_inf[None], 2, 0)
    for d in (1.3, 2.0, 5.0):
        x = d * A * np.array([0.6, -0.48, 0.64])
        pos = np.array([[0.0, 0.0, 0.0], x])
        s = _step(pos, a, strain, u=np.einsum("ab,nb->na", e_inf, pos))
        want = e_inf @ x + exact(x)
        np.testing.assert_allclose(s.velocity[1], want, rtol=1e-10,
                                   atol=1e-10 * np.abs(want).max())
        h = 1e-5 * A
        jac = np.empty((3, 3))
        for c in range(3):
            dx = np.zeros(3)
            dx[c] = h
            jac[:, c] = (exact(x + dx) - exact(x - dx)) / (2 * h)
        half_curl = 0.5 * np.array([jac[2, 1] - jac[1, 2], jac[0, 2] - jac[2, 0],
                                    jac[1, 0] - jac[0, 1]])
        np.testing.assert_allclose(s.angular_velocity[1], half_curl, rtol=1e-7,
                                   atol=1e-9 * np.abs(half_curl).max())


@pytest.mark.parametrize("rho", [3.0, 4.0, 6.0, 10.0])
def test_pair_in_pure_strain_batchelor_green(rho):
    """Two equal force- and torque-free spheres in the pure straining flow U = E x (the
    engine's strain E at each centre), line of centres at 30 deg to the extensional axis:
    their relative velocity is E.r - [A e e + B (I - e e)] . E.r (Batchelor & Green, J.
    Fluid Mech. 56, 375, 1972), with the far-field series A = 5/rho^3 - 8/rho^5 +
    25/rho^6 + O(rho^-8), B = 16/(3 rho^5) + O(rho^-8).  RPY at the FTS level has every
    term shown (the stresslets, their Faxen terms and the stresslet-stresslet
    reflection); its deviation was measured at 67-94 rho^-8 (A) and 6-13 rho^-8 (B) for
    rho = 2.5-20, so the bound is 110 and 15 rho^-8.  At the FT level there is no
    disturbance (A = B = 0): that is what the FTS level adds."""
    th = math.radians(30.0)
    e = np.array([math.cos(th), math.sin(th), 0.0])
    e_inf = np.diag([1.0, -1.0, 0.0])
    r = rho * A * e
    pos = np.array([-0.5 * r, 0.5 * r])
    a = np.array([A, A])
    u = np.einsum("ab,nb->na", e_inf, pos)
    strain = np.repeat(e_inf[None], 2, 0)
    er = e_inf @ r
    perp = er - (e @ er) * e
    got = {}
    for level in ("FT", "FTS"):
        s = _step(pos, a, strain, u=u, level=level)
        du = s.velocity[1] - s.velocity[0]
        got[level] = (1.0 - (du @ e) / (e @ er),
                      1.0 - ((du - (du @ e) * e) @ perp) / (perp @ perp))
    assert abs(got["FT"][0]) < 1e-12 and abs(got["FT"][1]) < 1e-12
    a_bg = 5 / rho**3 - 8 / rho**5 + 25 / rho**6
    b_bg = 16 / (3 * rho**5)
    assert abs(got["FTS"][0] - a_bg) < 110 / rho**8, (got["FTS"][0], a_bg)
    assert abs(got["FTS"][1] - b_bg) < 15 / rho**8, (got["FTS"][1], b_bg)


@pytest.mark.parametrize("rho", [2.5, 3.0, 4.0, 6.0, 10.0])
def test_x11a_moves_to_the_exact_value(rho):
    """The self mobility of one of two equal spheres along their line of centres, x11a,
    from the stresslet-eliminated FTS mobility: the exact series (Batchelor 1976) is
    1 - 15/4 rho^-4 + 11/2 rho^-6 + ...; FT RPY misses the rho^-4 term (error 15/4
    rho^-4), the FTS level captures it (the stresslet the first sphere's flow induces on
    the second), so its error is O(rho^-6): measured 5.2-6.5 rho^-6, bound 7 rho^-6,
    against the exact bispherical value; at least 3.5 times below FT's (measured 3.6 at
    rho = 2.5, 60 at 10)."""
    pos = np.array([[0.0, 0.0, 0.0], [rho, 0.0, 0.0]])
    m_eff, _ = rpy_fts.fts_reduce(rpy_fts.fts_mobility(pos, np.ones(2), 1.0))
    exact = x_functions(rho)["x11a"]
    ft = rpy.rpy_mobility(pos, np.ones(2), 1.0)[0, 0] * 6 * math.pi
    fts = m_eff[0, 0] * 6 * math.pi
    assert abs(fts - exact) < 7.0 / rho**6, (fts, exact)
    assert abs(fts - exact) < abs(ft - exact) / 3.5


def test_one_sphere_fts_is_ft():
    """One sphere in a straining flow with a force: the FTS level gives the same step as
    the FT level (its stresslet moves no other sphere), bit for bit, with noise too."""
    pos = np.array([[1e-6, 2e-6, 3e-6]])
    a = np.array([A])
    strain = np.array([[[1.0, 2.0, 0.0], [2.0, -1.0, 0.5], [0.0, 0.5, 0.0]]])
    f = np.array([[1e-13, 0.0, -3e-14]])
    u = np.array([[1e-5, 0.0, 0.0]])
    s1 = _step(pos, a, strain, u=u, force=f, level="FT", kT=KT, rng=np.random.default_rng(1))
    s2 = _step(pos, a, strain, u=u, force=f, level="FTS", kT=KT, rng=np.random.default_rng(1))
    np.testing.assert_array_equal(s1.displacement, s2.displacement)
    np.testing.assert_array_equal(s1.rotation, s2.rotation)


def test_fts_drift_is_the_divergence_of_the_mobility():
    """M_eff = M_FF - M_FS M_SS^-1 M_SF is not divergence-free (unlike the FT RPY
    blocks), so the step adds kT div M_eff by a random finite difference,
    kT/delta [M_eff(x + delta W/2) - M_eff(x - delta W/2)] W.  Its mean over W is the
    divergence; the spread of a single draw is set by the gradient of the divergence-free
    FT part (~100 x the mean here), so instead of sampling, W runs over the 6 coordinate
    directions of the two centres, whose sum of drifts is exactly the RFD's mean.  Two
    unequal spheres at r = 1.1 (a_1 + a_2): that sum against kT sum_j dM_eff,ij/dx_j by
    central differences of step 1e-5 a, to 5e-3 of its largest entry (the divergence is
    only ~4e-7 of the gradient of M, whose truncation error (delta / r)^2 at the RFD's
    +-delta/2 = 5e-5 a is 2.5e-3 of it: measured on the rotational entries, whose exact
    divergence is zero); and it is not small (above 1e-3 of kT / (6 pi mu a^2))."""
    a = np.array([A, 0.6 * A])
    r = 1.1 * a.sum()
    pos = np.array([[0.0, 0.0, 0.0], [r, 0.3 * A, 0.0]])
    h = 1e-5 * a.min()

    def m_eff(p):
        return rpy_fts.fts_reduce(rpy_fts.fts_mobility(p, a, MU))[0]

    div = np.zeros(12)
    for j in range(2):
        for k in range(3):
            dp = np.zeros((2, 3))
            dp[j, k] = h
            col = 6 * j + k
            div += (m_eff(pos + dp)[:, col] - m_eff(pos - dp)[:, col]) / (2 * h)
    want = KT * div
    det = _step(pos, a)
    got = np.zeros(12)
    for j in range(2):
        for k in range(3):
            w = np.zeros((2, 3))
            w[j, k] = 1.0
            s = overdamped_step(
                pos, a, np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)),
                np.zeros((2, 3)), np.zeros((2, 3, 3)), mu=MU, kT=KT, dt=DT,
                normals=np.zeros((2, 3)), wall_gap=np.full(2, np.inf),
                options=HydroOptions(level="FTS"), rng=None, xi=np.zeros((2, 6)),
                xi_drift=w)
            got += np.concatenate([s.velocity - det.velocity,
                                   s.angular_velocity - det.angular_velocity], 1).reshape(-1)
    scale = np.abs(want).max()
    np.testing.assert_allclose(got, want, rtol=0, atol=5e-3 * scale)
    grad_scale = KT / (6 * math.pi * MU * A * A)
    assert scale > 1e-3 * grad_scale


def test_fts_settings_and_limits(tmp_path):
    """``hydrodynamics { level FTS; }`` reaches the step's options; another word is a
    settings error, more than fts_max_n spheres at FTS an error naming the entry, in the
    settings and in the step."""
    from cfpd_foam import config as cfgmod
    from cfpd_foam.simulate import run_hydro

    (tmp_path / "constant").mkdir()
    (tmp_path / "system").mkdir()
    (tmp_path / "constant" / "transportProperties").write_text(
        "transportModel Newtonian;\nnu [0 2 -1 0 0 0 0] 1e-06;\n")
    on = {"hydrodynamics.enabled": "true", "hydrodynamics.level": "FTS"}
    cfg = cfgmod.load_config(tmp_path, on)
    assert run_hydro(cfg, np.full(10, SCHEME_OVERDAMPED), 0.0, {}).options.level == "FTS"
    with pytest.raises(cfgmod.ConfigError, match="'hydrodynamics.level': 301 particles"):
        run_hydro(cfg, np.full(301, SCHEME_OVERDAMPED), 0.0, {})
    with pytest.raises(cfgmod.ConfigError, match="hydrodynamics.level"):
        cfgmod.load_config(tmp_path, {**on, "hydrodynamics.level": "FTX"})
    with pytest.raises(ValueError, match="expected one of"):
        HydroOptions(level="FTX")
    n = HydroOptions().fts_max_n + 1
    pos = np.arange(3 * n, dtype=float).reshape(n, 3) * 10 * A
    with pytest.raises(ValueError, match="limited to"):
        _step(pos, np.full(n, A))


@pytest.mark.slow
def test_fts_in_the_engine(pipe_loaded):
    """Through ``drivers.advance`` on the bundled pipe (Poiseuille flow, radius 0.5 mm):
    two force-free 20 um spheres 3 radii apart, half-way to the wall, their line of
    centres at 45 deg between the axis and the radius (so that the shear's strain
    stretches it).  With level FTS each moves in one overdamped step as
    ``overdamped_step`` says for the flow and strain the engine samples at the centres
    (E from the interpolated grad(U); to 1e-9 of the relative motion), and their
    relative velocity differs from the FT level's (which is that of the fluid alone) by
    more than 1e-3 of the shear rate times their distance: the strain disturbance."""
    from cfpd_foam.flow import sample

    mesh, flow = pipe_loaded.mesh, pipe_loaded.flow(1000.0, 1e-3)
    a = np.array([20e-6, 20e-6])
    centre = np.array([5e-3, 0.0, 0.25e-3])
    e = np.array([1.0, 0.0, 1.0]) / math.sqrt(2.0)
    r = np.array([centre - 1.5 * a[0] * e, centre + 1.5 * a[0] * e])
    dt = 1e-3
    rel = {}
    for level in ("FT", "FTS"):
        p = make_particles(r, a, np.full(2, 1000.0), locate(mesh, r), seed=3)
        ctx = RunContext(rho_f=flow.rho, mu=flow.mu, gravity=(0.0, 0.0, 0.0),
                         temperature=0.0)
        s = setup_run(mesh, p, dt=dt, mu=flow.mu, rho_f=flow.rho, driver="lockstep",
                      scheme=np.full(2, SCHEME_OVERDAMPED, np.int8),
                      terms=pack_terms({}, ctx), faxen=False, rotation=False,
                      hydro=HydroSetup(HydroOptions(level=level), 0.0))
        r0 = p.r.copy()
        advance(mesh, flow, p, s, 1)
        assert np.all(p.fate == ACTIVE)
        v = (p.r - r0) / dt
        rel[level] = v[1] - v[0]
    u, om = np.zeros((2, 3)), np.zeros((2, 3))
    cell = locate(mesh, r)
    sample_for_step(mesh.geo, flow.uvt, flow.ovt, flow.lapU, cell, r, a, False, u, om)
    _u, grad = sample(mesh, flow, cell, r)
    strain = 0.5 * (grad + np.swapaxes(grad, 1, 2))
    z3 = np.zeros((2, 3))
    direct = overdamped_step(r, a, z3, z3, u, om, strain, mu=flow.mu, kT=0.0, dt=dt,
                             normals=z3, wall_gap=np.full(2, np.inf),
                             options=HydroOptions(level="FTS"), rng=None)
    want = direct.velocity[1] - direct.velocity[0]
    np.testing.assert_allclose(rel["FTS"], want, rtol=0, atol=1e-9 * np.abs(want).max())
    np.testing.assert_allclose(rel["FT"], u[1] - u[0], rtol=0,
                               atol=1e-9 * np.abs(want).max())
    shear = np.abs(grad[0]).max()
    assert np.abs(rel["FTS"] - rel["FT"]).max() > 1e-3 * shear * 3 * a[0]


def test_fts_with_walls_and_lubrication():
    """FTS with wall hindrance (congruence diag(S, I)), without and with lubrication: the
    mobility the step applies (its response to unit forces and torques) is symmetric
    positive definite, a Brownian step is finite, and the strain separates the pair
    along the extensional axis more slowly than the fluid does (0 < du < E r)."""
    a = np.array([A, A])
    pos = np.array([[0.0, 0.0, 1.5 * A], [3.0 * A, 0.0, 1.5 * A]])
    normals = np.tile([0.0, 0.0, 1.0], (2, 1))
    gap = np.full(2, 1.5 * A)
    e_inf = np.diag([1.0, -1.0, 0.0])
    strain = np.repeat(e_inf[None], 2, 0)
    u = np.einsum("ab,nb->na", e_inf, pos)
    z3 = np.zeros((2, 3))
    for opts in (HydroOptions(level="FTS", wall_hindrance=True),
                 HydroOptions(level="FTS", wall_hindrance=True, lubrication=True,
                              lubrication_cutoff=2.0)):
        cols = []
        base = overdamped_step(pos, a, z3, z3, z3, z3, np.zeros((2, 3, 3)), mu=MU, kT=0.0,
                               dt=DT, normals=normals, wall_gap=gap, options=opts, rng=None)
        for k in range(12):
            ft = np.zeros(12)
            ft[k] = 1e-12
            ft = ft.reshape(2, 6)
            s = overdamped_step(pos, a, ft[:, :3], ft[:, 3:], z3, z3, np.zeros((2, 3, 3)),
                                mu=MU, kT=0.0, dt=DT, normals=normals, wall_gap=gap,
                                options=opts, rng=None)
            cols.append(np.concatenate([s.velocity - base.velocity,
                                        s.angular_velocity - base.angular_velocity],
                                       1).reshape(-1) / 1e-12)
        m = np.array(cols).T
        np.testing.assert_allclose(m, m.T, rtol=0, atol=1e-9 * np.abs(m).max())
        assert np.linalg.eigvalsh(0.5 * (m + m.T))[0] > 0.0
        s = overdamped_step(pos, a, z3, z3, u, z3, strain, mu=MU, kT=KT, dt=DT,
                            normals=normals, wall_gap=gap, options=opts,
                            rng=np.random.default_rng(3))
        assert np.all(np.isfinite(s.displacement))
        det = overdamped_step(pos, a, z3, z3, u, z3, strain, mu=MU, kT=0.0, dt=DT,
                              normals=normals, wall_gap=gap, options=opts, rng=None)
        du = det.velocity[1, 0] - det.velocity[0, 0]
        assert 0.0 < du < 3.0 * A
