"""FrozenFlow interpolation against Hagen-Poiseuille on the bundled pipe case.

The pipe (R = 0.5 mm, L = 10 mm, mean speed 1 mm/s, Re_D = 1) is solved by icoFoam on a
coarse tet mesh (h = 0.1 mm, ~5 cells per radius).  Exact solution away from the inlet:
u_x = 2 U (1 - r^2/R^2), dUx/dy = -4 U y / R^2, lap Ux = -8 U / R^2 = -4 U_max / R^2.
The pipe axis is x.  "Developed region": 2 mm < x < 9 mm (the entrance length is ~0.6 mm).

Measured (this machine, Debian gmsh 4.8.4 / OpenFOAM v1912), old = OpenFOAM's grad(U)
fitted linearly to the vertices, new = ``foam.vertex_values.vertex_gradients``:

| coarse (h = R/5) / medium (h = R/8)     | old           | new           |
|-----------------------------------------|---------------|---------------|
| grad U rms error / (4 U / R)            | 8.7 % / 6.9 % | 1.5 % / 1.1 % |
| grad U max error / (4 U / R)            | 34 % / 34 %   | 7.9 % / 6.1 % |
| mean wall shear rate / (4 U / R)        | 1.20 / 1.19   | 0.983 / 0.989 |
| lap Ux, r < 0.7 R: mean / exact         | 1.012 / 1.012 | 0.987 / 1.001 |
| lap Ux, r < 0.7 R: rms of (lap - exact) | 9.0 % / 14 %  | 2.3 % / 2.2 % |
| lap (y, z), r < 0.7 R: rms / exact      | 6.0 % / 8.6 % | 1.0 % / 1.4 % |
| lap Ux, whole section: mean / exact     | 1.20 / 1.19   | 0.983 / 0.989 |

The remaining grad U error is the solver's own: the fit is exact for quadratic data, and
the vertex and cell values of U scatter by ~1 % of u_max about Poiseuille on the coarse
mesh.  (icoFoam's pressure gradient here is 14 % above Poiseuille's on both meshes, and
OpenFOAM's own grad(U) at the wall is as steep; the velocity field is not.)
"""

from __future__ import annotations

import numpy as np
import pytest

from cfpd_foam.flow import sample, strain_components, vorticity_half
from cfpd_foam.mesh import locate

R = 0.5e-3
L = 10e-3
UMEAN = 1e-3
UC = 2 * UMEAN


def test_omega_and_strain_of_an_analytic_gradient():
    rng = np.random.default_rng(0)
    G = rng.normal(size=(5, 3, 3))
    om = vorticity_half(G)
    # Omega x r reproduces the antisymmetric part of G acting on r
    W = 0.5 * (G - np.swapaxes(G, 1, 2))
    r = rng.normal(size=(5, 3))
    np.testing.assert_allclose(np.cross(om, r), np.einsum("nij,nj->ni", W, r), atol=1e-12)
    E = 0.5 * (G + np.swapaxes(G, 1, 2))     # E_ij (Eq. 17)
    np.testing.assert_allclose(E, np.swapaxes(E, 1, 2))
    e5 = strain_components(G)
    np.testing.assert_allclose(e5[:, 0], E[:, 0, 0] - E[:, 2, 2])
    np.testing.assert_allclose(e5[:, 1], 2 * E[:, 0, 1])
    np.testing.assert_allclose(e5[:, 3], 2 * E[:, 1, 2])


def poiseuille_errors(lc, n=20000, seed=1):
    """Errors of the interpolated U and grad U at n seeded random points, x in [2, 9] mm,
    r < R (uniform in volume; points outside the faceted wall are dropped).

    u_rms, u_max: rms and max of |U - U_exact| / u_max (the centre speed 2 U).
    g_rms, g_max: rms and max of the Frobenius norm |G - G_exact| (all nine components) /
    (4 U / R), the wall shear rate: "rms of its scale".
    """
    rng = np.random.default_rng(seed)
    x = rng.uniform(2e-3, 9e-3, n)
    rr = R * np.sqrt(rng.random(n))
    th = rng.uniform(0, 2 * np.pi, n)
    p = np.column_stack([x, rr * np.cos(th), rr * np.sin(th)])
    cells = locate(lc.mesh, p)
    ok = cells >= 0           # the faceted wall lies inside the nominal circle
    flow = lc.flow(1000.0, 1e-3)
    U, G = sample(lc.mesh, flow, cells[ok], p[ok])
    p = p[ok]
    r2 = p[:, 1] ** 2 + p[:, 2] ** 2
    ue = np.zeros_like(U)
    ue[:, 0] = UC * (1 - r2 / R**2)
    err = np.linalg.norm(U - ue, axis=1) / UC
    Ge = np.zeros_like(G)
    Ge[:, 0, 1] = -4 * UMEAN * p[:, 1] / R**2
    Ge[:, 0, 2] = -4 * UMEAN * p[:, 2] / R**2
    gerr = np.linalg.norm((G - Ge).reshape(-1, 9), axis=1) / (4 * UMEAN / R)
    return {"n": int(ok.sum()), "outside": int((~ok).sum()), "u_rms": np.sqrt(np.mean(err**2)),
            "u_max": err.max(), "g_rms": np.sqrt(np.mean(gerr**2)), "g_max": gerr.max()}


@pytest.mark.slow
def test_velocity_and_gradient_against_poiseuille(pipe_loaded):
    e = poiseuille_errors(pipe_loaded)
    print(e)
    # coarse mesh (h = R/5, 37k tets), measured: u_rms 2.6 %, u_max 5.7 % of the centre
    # speed.  The cell-centre solution itself is 1.4 % rms off Poiseuille on this mesh; the
    # rest is linear interpolation (h^2 u''/8).  grad U: rms 1.50 %, max 7.9 % of the wall
    # shear rate (OpenFOAM's grad(U) fitted to the vertices: 8.7 % and 34 %).  20000
    # points, so the rms is known to ~1 %: the U bounds leave ~35 % margin; the grad U rms
    # bound is the 2 % required of the reconstruction (33 % margin).
    assert e["outside"] < 0.02 * 20000
    assert e["u_rms"] < 0.035
    assert e["u_max"] < 0.08
    assert e["g_rms"] < 0.02
    assert e["g_max"] < 0.12


@pytest.mark.slow
def test_wall_shear_rate_at_the_wall_vertices(pipe_loaded):
    """At the wall, where Poiseuille's gradient is largest and the stencil one-sided: the
    mean of -dUx/dn over the wall vertices of the developed region against 4 U / R.

    Measured 0.983 (std 0.020 over the 2517 vertices; medium mesh 0.989).  OpenFOAM's
    grad(U) fitted to the vertices gave 1.20 (std 0.053), the volume-weighted mean of the
    per-tet gradients of the vertex U 0.85.  Bounds: within 5 %, std < 5 %; tangential
    derivatives (0 on a no-slip wall) measured 0.2 % rms, old 10 %, bound 2 %.
    """
    m = pipe_loaded.mesh
    p = m.points
    wv = np.unique(m.bfaces[m.bface_patch == m.patch_index("walls")])
    wv = wv[(p[wv, 0] > 2e-3) & (p[wv, 0] < 9e-3)]
    n = p[wv].copy()
    n[:, 0] = 0.0
    n /= np.linalg.norm(n, axis=1)[:, None]          # outward radial normal
    shear = -np.einsum("vj,vj->v", pipe_loaded.G_vert[wv, 0, :], n) / (4 * UMEAN / R)
    print(wv.size, shear.mean(), shear.std())
    assert wv.size > 1000
    assert shear.mean() == pytest.approx(1.0, abs=0.05)
    assert shear.std() < 0.05
    # no-slip: the tangential derivatives vanish at a wall vertex (U = 0 along the wall)
    G = pipe_loaded.G_vert[wv]
    tang = G - np.einsum("vij,vj,vk->vik", G, n, n)
    assert np.sqrt(np.mean(np.sum(tang**2, axis=(1, 2)))) < 0.02 * 4 * UMEAN / R


@pytest.mark.slow
def test_error_falls_with_refinement(pipe_loaded, tmp_path):
    """Solve the pipe again with h = 0.8e-4 m (2x the tets) and compare the errors.

    Second-order convergence predicts a ratio (1e-4 / 0.8e-4)^2 = 1.56 in the rms error;
    we require at least 1.25.
    """
    import shutil

    from conftest import CASES, solve

    from cfpd_foam.foam import load_case

    root = tmp_path / "foam_cases"
    shutil.copytree(CASES / "bin", root / "bin")
    shutil.copytree(CASES / "pipe", root / "pipe", ignore=shutil.ignore_patterns(
        ".cfpd_cache", "postProcessing", "[1-9]*", "log.*", "*.msh", "polyMesh"))
    # the flow is steady after ~0.1 s (residuals < 1e-5, see log.summary): 0.15 s suffices
    fine = solve(root / "pipe", "-h", "0.8e-4", "-T", "0.15")
    e_c = poiseuille_errors(pipe_loaded)
    e_f = poiseuille_errors(load_case(fine, use_cache=False))
    print("coarse", e_c, "fine", e_f)
    assert e_f["u_rms"] < e_c["u_rms"] / 1.25
    assert e_f["g_rms"] < e_c["g_rms"]


@pytest.mark.slow
def test_wall_vertices_have_zero_velocity(pipe_loaded):
    m = pipe_loaded.mesh
    wv = np.unique(m.bfaces[m.bface_patch == m.patch_index("walls")])
    assert wv.size > 100
    assert np.all(pipe_loaded.U_vert[wv] == 0.0)
    # the interior reconstruction is not an average: near-wall vertices are not
    # contaminated by the wall, centre vertices reach the centre speed
    r = np.hypot(m.points[:, 1], m.points[:, 2])
    centre = (r < 0.1 * R) & (m.points[:, 0] > 3e-3) & (m.points[:, 0] < 8e-3)
    assert np.abs(pipe_loaded.U_vert[centre, 0] / UC - 1).max() < 0.05


@pytest.mark.slow
def test_laplacian_for_faxen(pipe_loaded):
    """lap U per tet (``FrozenFlow.lapU``, the divergence of the interpolated vertex grad U)
    against Poiseuille's constant -4 u_max / R^2 e_x in the tets of the developed region.

    Volume-weighted over r < 0.7 R, measured (coarse): axial mean 0.987 of the exact
    value, rms of the per-tet deviation 2.3 %, transverse components 1.0 % rms (OpenFOAM's
    grad(U): 1.012, 9.0 %, 6.0 %).  Over the whole section, wall tets included, the mean is
    the mean wall shear rate in disguise (Gauss): measured 0.983 (old 1.20), rms 3.8 %
    (old 38 %), transverse 2.8 % (old 13 %).  The bounds are about twice the measured
    deviations.  The per-tet scatter does not fall with h (2.2 % on the medium mesh):
    lapU differentiates the vertex gradients once more.
    """
    flow = pipe_loaded.flow(1000.0, 1e-3)
    m = pipe_loaded.mesh
    c = m.centroids
    exact = -4 * UC / R**2
    dev = np.hypot(c[:, 1], c[:, 2]) < 0.7 * R
    for sel, mean_tol, rms_tol, tr_tol in (
            (dev, 0.03, 0.05, 0.03),                      # away from the wall
            (np.ones(len(c), dtype=bool), 0.04, 0.08, 0.05)):  # the whole section
        sel = sel & (c[:, 0] > 2e-3) & (c[:, 0] < 9e-3)
        lap = flow.lapU[sel] / exact
        w = m.volume[sel]
        mean = np.average(lap[:, 0], weights=w)
        rms = np.sqrt(np.average((lap[:, 0] - 1) ** 2, weights=w))
        trans = np.sqrt(np.average(np.sum(lap[:, 1:] ** 2, axis=1), weights=w))
        print(sel.sum(), mean, rms, trans)
        assert mean == pytest.approx(1.0, abs=mean_tol)
        assert rms < rms_tol
        assert trans < tr_tol
