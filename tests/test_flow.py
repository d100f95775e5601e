"""FrozenFlow interpolation against Hagen-Poiseuille on the bundled pipe case.

The pipe (R = 0.5 mm, L = 10 mm, mean speed 1 mm/s, Re_D = 1) is solved by icoFoam on a
coarse tet mesh (h = 0.1 mm, ~5 cells per radius).  Exact solution away from the inlet:
u_x = 2 U (1 - r^2/R^2), dUx/dy = -4 U y / R^2, lap Ux = -8 U / R^2.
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
    """RMS and max |U - U_exact| / U_centre at n random points, x in [2, 9] mm, r < R."""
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
    # speed; grad U rms 8.6 % of the wall shear rate.  The cell-centre solution itself is
    # 1.4 % rms off Poiseuille on this mesh; the rest is linear interpolation (h^2 u''/8).
    # 20000 points, so the rms is known to ~1 %: the bounds leave ~35 % margin.
    assert e["outside"] < 0.02 * 20000
    assert e["u_rms"] < 0.035
    assert e["u_max"] < 0.08
    assert e["g_rms"] < 0.12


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
    # the flow is steady after ~0.1 s (residuals < 1e-5, see log.summary): 0.3 s suffices
    fine = solve(root / "pipe", "-h", "0.8e-4", "-T", "0.3")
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
    flow = pipe_loaded.flow(1000.0, 1e-3)
    m = pipe_loaded.mesh
    c = m.centroids
    sel = (c[:, 0] > 2e-3) & (c[:, 0] < 9e-3) & (np.hypot(c[:, 1], c[:, 2]) < 0.7 * R)
    lap = flow.lapU[sel, 0]
    # per tet noisy (second derivative of interpolated first derivatives); volume-weighted
    # mean within 10 % of -8 U / R^2
    mean = np.average(lap, weights=m.volume[sel])
    assert mean == pytest.approx(-8 * UMEAN / R**2, rel=0.10)
