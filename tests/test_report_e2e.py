"""The report of a real run: the channel's settling beads, tracked by the CLI, which writes
the report at its end; then ``python -m cfpd_foam report`` and ``export`` on that run from
another working directory, and ParaView opening the deposition map."""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cfpd_foam.io.run_reader import read_particles
from cfpd_foam.particles import DEPOSITED
from cfpd_foam.track import main

pytestmark = pytest.mark.slow
N_BEADS = 2000
ROOT = Path(__file__).resolve().parents[1]
PV_OPEN = """
import sys
from paraview.simple import OpenDataFile
r = OpenDataFile(sys.argv[1])
r.UpdatePipeline()
i = r.GetDataInformation()
print(i.GetNumberOfCells(), i.GetNumberOfPoints())
"""


@pytest.fixture(scope="module")
def channel_run(channel_case):
    # the case's own settings: 10 um glass beads (2500 kg/m^3) settling, 2000 of them
    rc = main([str(channel_case), "--n", str(N_BEADS), "--end-time", "15",
               "--write-interval", "0.5", "--name", "report_test", "--overwrite",
               "--no-progress", "-q", "--set", "output.positions=false"])
    assert rc == 0
    return channel_case / "postProcessing" / "cfpd" / "report_test"


def test_run_writes_report(channel_run, channel_loaded):
    """The run's own report: the deposition map's counts add up to the summary's per
    patch; every bead on the floor (z = 0) is on the floor triangle below its centre; the
    axial bins hold every deposited bead and the whole wall area (4 x 10 mm x 1 mm)."""
    import pyvista as pv

    run = channel_run
    summary = json.loads((run / "summary.json").read_text())
    for f in ("report.md", "capture_efficiency.png", "residence_time.png",
              "deposition_axial.png", "tracks.png", "deposition_map.png"):
        assert (run / f).stat().st_size > 1000, f
    n_dep = summary["deposited"]["total"]
    assert n_dep > 0.5 * N_BEADS             # beads settle: most of them land
    dmap = pv.read(run / "deposition.vtp")
    names = list(dmap.field_data["patch_names"])
    for patch, c in summary["deposited"]["per_patch"].items():
        assert int(dmap.cell_data["count"][dmap.cell_data["patch"] == names.index(patch)]
                   .sum()) == c
    assert int(dmap.cell_data["count"].sum()) == n_dep
    dur = summary["end_time_s"]
    np.testing.assert_allclose(dmap.cell_data["flux"],
                               dmap.cell_data["count"] / dmap.cell_data["area"] / dur)
    # the floor: a bead resting on it lies over its triangle (barycentric test in x-y)
    mesh = channel_loaded.mesh
    t = read_particles(run)
    dep = np.flatnonzero(t.fate == DEPOSITED)
    from cfpd_foam.io.deposition import deposition_faces

    faces, n_miss = deposition_faces(mesh, t.patch[dep], t.cell[dep], t.r[dep], t.a[dep])
    assert n_miss == 0
    tri = mesh.bface_xyz[faces].reshape(-1, 3, 3)
    floor = np.all(np.abs(tri[:, :, 2]) < 1e-9, axis=1)
    assert floor.sum() > 0.5 * dep.size
    p = t.r[dep][floor, :2]
    a, b, c = tri[floor, 0, :2], tri[floor, 1, :2], tri[floor, 2, :2]

    def cross(u, v):
        return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]

    area2 = cross(b - a, c - a)
    lam = np.stack([cross(b - p, c - p), cross(c - p, a - p), cross(a - p, b - p)]) / area2
    assert lam.min() > -1e-9
    # the centre is within the last step's settling (w dt = 82 um/s x 1 ms) of contact
    w_dt = summary["particles"]["terminal_slip_m_s"]["max"] * summary["settings"]["delta_t"]
    z, a_dep = t.r[dep][floor, 2], t.a[dep][floor]
    assert np.all(z <= a_dep * (1 + 1e-9)) and np.all(z >= a_dep - 1.5 * w_dt)
    # the axial CSV
    lines = (run / "deposition_axial.csv").read_text().splitlines()
    assert lines[0].startswith("# s = (x - origin) . e; origin (0 0.0005 0.0005) m, e (1 0 0)")
    rows = [r for r in csv.DictReader(lines[1:]) if r["patch"] == "all"]
    assert len(rows) == 40
    assert sum(int(r["count"]) for r in rows) == n_dep
    assert sum(float(r["area_m2"]) for r in rows) == pytest.approx(40e-6, rel=1e-9)
    text = (run / "report.md").read_text()
    assert "— ok." in text and "![tracks](tracks.png)" in text


def test_report_and_export_commands(channel_run, tmp_path):
    """The commands on the finished run, from another working directory, with a relative
    path; the report is the same as the run's own (apart from the pictures)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    rel = os.path.relpath(channel_run, tmp_path)
    before = (channel_run / "report.md").read_text()
    res = subprocess.run([sys.executable, "-m", "cfpd_foam", "report", rel, "--no-render",
                          "-q"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    after = (channel_run / "report.md").read_text()

    def body(text):
        return text.split("## Pictures")[0].split("## Files")[0]

    assert body(after) == body(before) and "## Deposition map" in after
    res = subprocess.run([sys.executable, "-m", "cfpd_foam", "export", rel, "-o", "p.csv"],
                         cwd=tmp_path, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    rows = list(csv.DictReader((tmp_path / "p.csv").open()))
    summary = json.loads((channel_run / "summary.json").read_text())
    assert len(rows) == summary["injected"]
    assert sum(r["fate"] == "deposited" for r in rows) == summary["deposited"]["total"]
    res = subprocess.run([sys.executable, "-m", "cfpd_foam", "report", "nowhere"],
                         cwd=tmp_path, env=env, capture_output=True, text=True)
    assert res.returncode == 2 and "nowhere: no such folder" in res.stderr


@pytest.mark.skipif(shutil.which("pvpython") is None, reason="ParaView's pvpython not found")
def test_paraview_opens_deposition_map(channel_run, tmp_path):
    script = tmp_path / "open.py"
    script.write_text(PV_OPEN)
    import pyvista as pv

    n_cells = pv.read(channel_run / "deposition.vtp").n_cells
    res = subprocess.run(["pvpython", "--force-offscreen-rendering", str(script),
                          str(channel_run / "deposition.vtp")], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split()[-2] == str(n_cells)


def duct_flux_per_width(y: np.ndarray, H: float, W: float, U: float) -> np.ndarray:
    """Q(y) = int_0^H u dz [m^2/s] of fully developed flow in an H x W duct of mean speed U
    (Fourier series, White, Viscous Fluid Flow, Eq. 3-48)."""
    Q = np.zeros_like(y)
    for n in range(1, 80, 2):
        shape_y = 1 - np.cosh(n * np.pi * (y - W / 2) / H) / np.cosh(n * np.pi * W / (2 * H))
        Q += shape_y / n**3 * (2 * H / (n * np.pi))
    return Q * U * H * W / np.trapezoid(Q, y)


def test_axial_deposition_against_settling_theory(channel_run):
    """The axial profile of the settling beads against the exact laminar result.

    A bead entering at (y, z0) falls at v_s while the flux below it, q = int_0^z u dz, stays
    the same, so it lands at x = q / v_s; with flux-weighted injection q is uniform on
    [0, Q(y)], and the fraction deposited before x is F(x) = int min(v_s x, Q(y)) dy /
    int Q dy (Q from the square-duct series at the mean speed 1 mm/s; v_s = 2 (rho_p -
    rho_f) g a^2 / (9 mu)).  Compared at the 40 bin edges of deposition_axial.csv summed
    from the inlet.  N = 2000: binomial std sqrt(F (1 - F) / N) <= 0.011, tolerance 5 sigma
    plus 0.01 for the coarse mesh's velocity near the floor (as the total deposition test
    in test_track) plus 0.005 for binning by face centroid (faces ~0.1 mm: half a face of
    dF/dx = v_s / (U H) = 0.08 per mm)."""
    H = W = 1e-3
    U = 1e-3
    a, rho_p = 5e-6, 2500.0
    v_s = 2 * (rho_p - 1000.0) * 9.81 * a**2 / (9 * 1e-3)
    y = np.linspace(0, W, 2001)
    Q = duct_flux_per_width(y, H, W, U)
    lines = (channel_run / "deposition_axial.csv").read_text().splitlines()
    rows = [r for r in csv.DictReader(lines[1:]) if r["patch"] == "all"]
    x = np.array([float(r["s_hi_m"]) for r in rows])
    f_emp = np.cumsum([float(r["fraction_of_injected"]) for r in rows])
    f_ref = np.array([np.trapezoid(np.minimum(v_s * xi, Q), y) for xi in x]) / \
        np.trapezoid(Q, y)
    tol = 5 * np.sqrt(f_ref * (1 - f_ref) / N_BEADS) + 0.015
    print("F(x) run", np.round(f_emp[::5], 3), "theory", np.round(f_ref[::5], 3))
    assert 0.5 < f_ref[-1] < 0.9
    assert np.all(np.abs(f_emp - f_ref) <= tol), np.max(np.abs(f_emp - f_ref) - tol)
