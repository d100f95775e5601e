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
    rc = main([str(channel_case), "--n", "400", "--end-time", "6", "--write-interval", "0.5",
               "--name", "report_test", "--overwrite", "--no-progress", "-q",
               "--set", "output.positions=false"])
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
    assert n_dep > 50                        # beads settle: most of them land in 6 s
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
