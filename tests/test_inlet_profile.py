"""The fully developed inlet: ``foam_cases/pipe/Allrun -inlet parabolic``.

The Allrun writes u = 2 U (1 - r^2/R^2) at the inlet face centres (nonuniform fixedValue,
``foam_cases/bin/parabolic_inlet.py``), so the flow is Poiseuille from x = 0: no entrance
region.  Checked on the vertex field the tracker uses (``LoadedCase.U_vert``), against the
interpolation error measured for the pipe in its developed region (tests/test_flow.py:
u_rms 2.6 %, u_max 5.7 % of the centre speed on this mesh, bounds 3.5 % and 8 %):

* the inlet vertices (wall vertices excluded: U = 0 there): measured rms 1.3 %, max 2.3 %
  (88 vertices, coarse mesh) - the face-centre values carried to the vertices;
* 20000 seeded points of the entrance region 0 < x < 2 mm: rms 2.0 %, max 4.9 %.

With the default plug inlet the same figures are 24 % and 49 % (inlet vertices) and
6.8 % and 49 % (entrance region): the bounds fail, so they detect the profile.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from cfpd_foam.flow import sample
from cfpd_foam.mesh import locate

R = 0.5e-3
UC = 2e-3  # centre-line speed 2 U, U = 1 mm/s


def inlet_errors(lc, n=20000, seed=1):
    """rms and max of |U - U_Poiseuille| / u_c at the inlet vertices and in 0 < x < 2 mm."""
    m = lc.mesh
    inlet = np.unique(m.bfaces[m.bface_patch == m.patch_index("inlet")])
    walls = np.unique(m.bfaces[m.bface_patch == m.patch_index("walls")])
    iv = np.setdiff1d(inlet, walls)
    p = m.points[iv]
    ue = UC * (1 - (p[:, 1] ** 2 + p[:, 2] ** 2) / R**2)
    e_in = np.linalg.norm(lc.U_vert[iv] - np.column_stack([ue, 0 * ue, 0 * ue]), axis=1) / UC
    rng = np.random.default_rng(seed)
    rr = R * np.sqrt(rng.random(n))
    th = rng.uniform(0, 2 * np.pi, n)
    q = np.column_stack([rng.uniform(0.0, 2e-3, n), rr * np.cos(th), rr * np.sin(th)])
    c = locate(m, q)
    ok = c >= 0
    U, _ = sample(m, lc.flow(1000.0, 1e-3), c[ok], q[ok])
    q = q[ok]
    ue = UC * (1 - (q[:, 1] ** 2 + q[:, 2] ** 2) / R**2)
    e = np.linalg.norm(U - np.column_stack([ue, 0 * ue, 0 * ue]), axis=1) / UC
    return {"n_inlet": iv.size, "inlet_rms": float(np.sqrt(np.mean(e_in**2))),
            "inlet_max": float(e_in.max()), "entrance_rms": float(np.sqrt(np.mean(e**2))),
            "entrance_max": float(e.max()), "wall_inlet_max": float(
                np.abs(lc.U_vert[np.intersect1d(inlet, walls)]).max())}


@pytest.mark.slow
def test_parabolic_inlet_gives_poiseuille_from_the_inlet(pipe_loaded, tmp_path):
    from conftest import CASES, solve

    from cfpd_foam.foam import load_case

    root = tmp_path / "foam_cases"
    shutil.copytree(CASES / "bin", root / "bin")
    shutil.copytree(CASES / "pipe", root / "pipe", ignore=shutil.ignore_patterns(
        ".cfpd_cache", "postProcessing", "[1-9]*", "0.[0-9]*", "log.*", "*.msh", "polyMesh"))
    # developed from the start: the start-up from rest decays with R^2/(26.4 nu) = 9.5 ms
    case = solve(root / "pipe", "-inlet", "parabolic", "-T", "0.15")
    assert "inlet=parabolic" in (case / "log.summary").read_text()
    e = inlet_errors(load_case(case, use_cache=False))
    print("parabolic", e)
    assert e["n_inlet"] > 50
    assert e["wall_inlet_max"] == 0.0
    for k in ("inlet", "entrance"):
        assert e[f"{k}_rms"] < 0.035
        assert e[f"{k}_max"] < 0.08
    plug = inlet_errors(pipe_loaded)
    print("plug", plug)
    assert plug["inlet_rms"] > 0.1 and plug["entrance_max"] > 0.2
