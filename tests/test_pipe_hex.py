"""The hexahedral pipe against the tetrahedral pipe (same geometry, flow, solver, settings).

The hex pipe is ``foam_cases/pipe/Allrun -mesh hex`` (a blockMesh O-grid) at its CI
setting, ``-res ci``: 4 320 hexahedra (51 840 tets once decomposed), solved by icoFoam in
a temporary copy (~15 s).  The tet pipe is the bundled coarse one (37 277 tets).  Both are
measured with ``pipe_figures`` (its docstring gives the references): the Poiseuille error
of the vertex field (``test_flow.poiseuille_errors``), gravitational settling against the
per-particle analytic prediction, and diffusional deposition against Gormley & Kennedy.
The README's table has these figures at -res coarse too (37 400 hexahedra).
"""

from __future__ import annotations

import math
import shutil
import subprocess

import pytest
from conftest import CASES
from pipe_figures import diffusion_figures, settling_figures
from test_flow import poiseuille_errors

from cfpd_foam.foam import load_case, read_case

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def hex_pipe(tmp_path_factory):
    root = tmp_path_factory.mktemp("pipehex")
    shutil.copytree(CASES / "bin", root / "bin")
    case = root / "pipe"
    shutil.copytree(CASES / "pipe", case, ignore=shutil.ignore_patterns(
        "processor*", "[1-9]*", "0.[0-9]*", "log.*", "*.msh", "polyMesh", "postProcessing",
        ".cfpd_cache", "*.csv"))
    res = subprocess.run(["bash", str(case / "Allrun"), "-mesh", "hex", "-res", "ci"],
                         capture_output=True, text=True)
    if res.returncode != 0:
        pytest.fail(f"pipe/Allrun -mesh hex failed:\n{res.stdout[-3000:]}\n{res.stderr[-2000:]}")
    return case


def test_hex_pipe_is_hexahedral_and_converged(hex_pipe):
    fc = read_case(hex_pipe)
    assert fc.cell_kinds == "4320 hexahedra"
    summary = dict(line.split("=", 1) for line in
                   (hex_pipe / "log.summary").read_text().splitlines())
    assert summary["mesh"] == "hex" and summary["cells"] == "4320"


def test_poiseuille_error_at_least_as_good_as_the_tet_pipe(hex_pipe, pipe_loaded):
    """Measured: u_rms 1.9 % (tet 2.6 %), u_max 3.4 % (5.7 %), grad U rms 1.3 % (1.5 %),
    max 4.1 % (7.9 %), on 20 000 seeded points each (rms known to ~1 %)."""
    h = poiseuille_errors(load_case(hex_pipe, use_cache=False))
    t = poiseuille_errors(pipe_loaded)
    print("hex", h, "\ntet", t)
    for k in ("u_rms", "u_max", "g_rms", "g_max"):
        assert h[k] <= t[k], k


def test_settling_as_good_as_the_tet_pipe(hex_pipe, pipe_case):
    """3991 particles, each particle's fate against its own analytic prediction: the
    fraction that disagree (those within a velocity error of the criterion's boundary) is
    below 2.5 % on either mesh (measured: tet 1.63 %, hex ci 1.40 %, hex coarse 0.23 %)
    and no larger on the hex pipe than on the tet pipe + 0.5 % (the binomial spread of a
    1.5 % count of 4000: 0.2 %); the deposited fraction within 3 % (absolute) of the
    analytic 43.9 % (measured: tet 45.6 %, hex ci 45.4 %, hex coarse 44.2 %).  The runs
    are seeded, so the figures are deterministic: the margins are for another CPU."""
    h = settling_figures(hex_pipe)
    t = settling_figures(pipe_case)
    print("hex", h, "\ntet", t)
    for f in (h, t):
        assert f["active"] == 0 and f["rejected_steps"] == 0
        assert f["mismatch"] < 0.025
        assert f["deposited"] == pytest.approx(f["analytic"], abs=0.03)
    assert h["mismatch"] <= t["mismatch"] + 0.005


def test_diffusional_deposition_as_good_as_the_tet_pipe(hex_pipe, pipe_case):
    """1993 Brownian particles: the deposited fraction against Gormley & Kennedy's 6.95 %
    within 4 binomial standard deviations (4 sqrt(f (1 - f) / N) = 2.3 %) on both meshes
    (measured: tet 7.33 %, hex ci 7.28 %, hex coarse 7.18 %: the same seeded injection
    points and noise on each mesh), and the hex pipe's deviation no larger than the tet
    pipe's + 2 sigma."""
    h = diffusion_figures(hex_pipe)
    t = diffusion_figures(pipe_case)
    print("hex", h, "\ntet", t)
    for f in (h, t):
        sig = math.sqrt(f["analytic"] * (1 - f["analytic"]) / f["n"])
        assert f["active"] == 0 and f["rejected_steps"] == 0
        assert abs(f["deposited"] - f["analytic"]) < 4 * sig
    assert abs(h["deposited"] - h["analytic"]) <= abs(t["deposited"] - t["analytic"]) + 2 * sig
