"""Deposition maps, the run report and the export, on a hand-built run whose answers are
known: a 4 x 2 x 2 mm box of 1 mm cubes (6 tets each), inlet x = 0, outlet x = 4 mm, the
other four sides walls, and ten particles placed by hand (deposited on chosen faces,
escaped, active), written to a run folder by the tracker's own writers."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from cfpd_foam.io.deposition import (
    axial_profile,
    deposition_faces,
    deposition_map,
    flow_axis,
    parse_axis,
    write_axial_csv,
    write_deposition_vtp,
)
from cfpd_foam.io.h5md import H5MDWriter
from cfpd_foam.io.run_reader import RunReadError, read_particles, read_summary, read_tracks
from cfpd_foam.io.rundir import new_run_dir
from cfpd_foam.io.summary import summarize, write_summary
from cfpd_foam.mesh import locate
from cfpd_foam.meshgen import box_mesh
from cfpd_foam.particles import ACTIVE, DEPOSITED, ESCAPED, make_particles
from cfpd_foam.report.stats import dimensionless, residence_times, time_stats, wilson_interval

H = 1e-3                       # cube side [m]
LO, HI = (0.0, 0.0, 0.0), (4 * H, 2 * H, 2 * H)
A = 5e-6                       # particle radius [m]
T_END = 2.0                    # end of the run [s]; injection at t = 0
XMIN, XMAX, YMIN, YMAX, ZMIN, ZMAX = range(6)


@pytest.fixture(scope="module")
def box():
    mesh = box_mesh((4, 2, 2), LO, HI, patch_types=("patch", "patch", "wall", "wall", "wall",
                                                       "wall"))
    U = np.zeros((mesh.points.shape[0], 3))
    U[:, 0] = 1e-3                          # plug flow along +x
    return mesh, U


def _face_in_cube(mesh, patch, i, j, k, which=0):
    """The boundary face of ``patch`` whose centroid lies in cube (i, j, k) (which: the
    first or second of its two triangles, in face order)."""
    c = mesh.bface_xyz.reshape(-1, 3, 3).mean(axis=1) / H
    cube = np.floor(c).astype(int)
    cube = np.minimum(cube, [3, 1, 1])
    f = np.flatnonzero((mesh.bface_patch == patch) & np.all(cube == [i, j, k], axis=1))
    assert f.size == 2
    return int(f[which])


def _touching(mesh, f, a=A):
    """A centre one radius from face f, above its centroid (the particle touches it)."""
    return mesh.bface_xyz[f].reshape(3, 3).mean(axis=0) + a * mesh.bface_normal[f]


# the ten particles: (fate, patch, face or None, t_fate)
def _plan(mesh):
    f1 = _face_in_cube(mesh, ZMIN, 1, 0, 0, 0)
    f2 = _face_in_cube(mesh, ZMIN, 1, 1, 0, 1)
    f3 = _face_in_cube(mesh, ZMIN, 3, 0, 0, 0)
    f4 = _face_in_cube(mesh, YMAX, 2, 1, 1, 0)
    return [
        (DEPOSITED, ZMIN, f1, 0.5), (DEPOSITED, ZMIN, f1, 0.7), (DEPOSITED, ZMIN, f2, 0.9),
        (DEPOSITED, ZMIN, f3, 1.1), (DEPOSITED, YMAX, f4, 0.3),
        (ESCAPED, XMAX, None, 1.0), (ESCAPED, XMAX, None, 1.2), (ESCAPED, XMAX, None, 1.4),
        (ACTIVE, -1, None, np.nan), (ACTIVE, -1, None, np.nan),
    ], (f1, f2, f3, f4)


def make_run(tmp_path, mesh, name="hand"):
    """Write the hand-made run folder with the tracker's writers; returns (run, faces)."""
    plan, faces = _plan(mesh)
    r = np.empty((len(plan), 3))
    for i, (fate, _patch, f, _) in enumerate(plan):
        if f is not None:
            r[i] = _touching(mesh, f)
        elif fate == ESCAPED:
            r[i] = (4 * H, 0.5 * H + 0.1 * H * i, 1.0 * H)   # on the outlet
        else:
            r[i] = (2.5 * H, 0.7 * H, 0.9 * H + 0.01 * H * i)
    cell = locate(mesh, r)
    assert np.all(cell >= 0)
    p = make_particles(r, A, 1050.0, cell, t_inject=0.0)
    case = tmp_path / "case"
    case.mkdir()
    run = new_run_dir(case, name)
    h5 = H5MDWriter(run / "trajectories.h5", p, np.arange(p.n), mesh.patch_names, {},
                    rotation=False, bounds=np.array([mesh.points.min(0), mesh.points.max(0)]))
    h5.append(0, 0.0, p)
    p.fate[:] = [x[0] for x in plan]
    p.patch[:] = [x[1] for x in plan]
    p.t_fate[:] = [x[3] for x in plan]
    h5.append(1, T_END, p)
    diag = {"model": "brownian", "tau_p_s": {"min": 5.8e-9, "median": 5.8e-9, "max": 5.8e-9},
            "dt_over_tau_p": {"min": 1.7e5, "max": 1.7e5},
            "terminal_slip_m_s": {"median": 2.9e-9, "max": 2.9e-9},
            "Re_p": {"median": 1e-5, "max": 2e-5},
            "Stokes": {"median": 2.9e-9, "max": 2.9e-9, "U_ref_m_s": 2e-3, "L_ref_m": 2e-3},
            "diffusivity_m2_s": 4.0e-14}
    extra = {"case": str(case), "flow_time": "1", "run": name, "end_time_s": T_END,
             "n_tets": mesh.n_tets, "particles": diag,
             "settings": {"model": "brownian", "delta_t": 1e-3, "end_time": T_END}}
    summary = summarize(p, mesh.patch_names, extra)
    h5.finish(p)
    h5.close()
    write_summary(run / "summary.json", summary)
    return run, faces


def test_wilson_against_newcombe():
    """Newcombe (1998), Stat. Med. 17:857, Table I, method 3 (score interval without
    continuity correction), quoted there to 4 decimals: hence the 5e-5 tolerance."""
    for (k, n), (lo, hi) in {(81, 263): (0.2553, 0.3662), (15, 148): (0.0624, 0.1605),
                             (0, 20): (0.0, 0.1611), (1, 29): (0.0061, 0.1718)}.items():
        got = wilson_interval(k, n)
        assert got == pytest.approx((lo, hi), abs=5e-5), (k, n)
    assert math.isnan(wilson_interval(0, 0)[0])
    assert wilson_interval(10, 10)[1] == 1.0
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_deposition_faces_and_map(tmp_path, box):
    """Every deposited particle lands on the face it was placed on; the counts add up to
    the deposited count per patch; flux = count / area / duration exactly."""
    mesh, _ = box
    run, (f1, f2, f3, f4) = make_run(tmp_path, mesh)
    t = read_particles(run)
    dep = t.fate == DEPOSITED
    faces, n_miss = deposition_faces(mesh, t.patch[dep], t.cell[dep], t.r[dep], t.a[dep])
    assert faces.tolist() == [f1, f1, f2, f3, f4] and n_miss == 0
    # a wrong tet (far from the wall) is matched over the whole patch: same face
    cell = t.cell[dep].copy()
    cell[0] = int(locate(mesh, np.array([[3.5 * H, 1.5 * H, 1.5 * H]]))[0])
    faces2, n_miss2 = deposition_faces(mesh, t.patch[dep], cell, t.r[dep], t.a[dep])
    assert faces2.tolist() == faces.tolist() and n_miss2 == 1

    dmap = deposition_map(mesh, t, T_END)
    assert dmap.patch_counts() == {"ymin": 0, "ymax": 1, "zmin": 4, "zmax": 0}
    summary = read_summary(run)
    for name, c in summary["deposited"]["per_patch"].items():
        assert dmap.patch_counts()[name] == c
    assert dmap.count.sum() == summary["deposited"]["total"] == 5
    area = 0.5 * H * H                      # every wall triangle is half a 1 mm square
    np.testing.assert_allclose(dmap.area, area, rtol=1e-12)
    pos = {f: i for i, f in enumerate(dmap.faces)}
    assert [dmap.count[pos[f]] for f in (f1, f2, f3, f4)] == [2, 1, 1, 1]
    np.testing.assert_allclose(dmap.flux[pos[f1]], 2 / area / T_END, rtol=1e-12)
    np.testing.assert_allclose(dmap.fraction_per_area[pos[f1]], 2 / 10 / area, rtol=1e-12)
    assert dmap.flux.sum() * area * T_END == pytest.approx(5)
    # the inlet and the outlet are not walls and collected nothing: not mapped
    assert set(np.unique(dmap.patch)) == {YMIN, YMAX, ZMIN, ZMAX}

    import pyvista as pv

    v = pv.read(write_deposition_vtp(tmp_path / "d.vtp", mesh, dmap))
    assert v.n_cells == dmap.faces.size == 4 * 16
    assert int(v.cell_data["count"].sum()) == 5
    np.testing.assert_allclose(v.cell_data["flux"], dmap.flux)
    np.testing.assert_allclose(v.compute_cell_sizes()["Area"], dmap.area, rtol=1e-12)
    assert list(v.field_data["patch_names"]) == mesh.patch_names


def test_axial_profile_and_csv(tmp_path, box):
    """Axis from inlet to outlet centroid = +x from (0, 1, 1) mm; 4 bins of 1 mm; the zmin
    floor holds 2 + 1 particles in bin 1 and 1 in bin 3 over 2 mm^2 per bin."""
    mesh, U = box
    run, _ = make_run(tmp_path, mesh)
    t = read_particles(run)
    origin, e, how = flow_axis(mesh, U)
    np.testing.assert_allclose(origin, (0, H, H), atol=1e-15)
    np.testing.assert_allclose(e, (1, 0, 0), atol=1e-15)
    assert "xmin" in how and "xmax" in how
    prof = axial_profile(mesh, deposition_map(mesh, t, T_END), origin, e, bins=4)
    np.testing.assert_allclose(prof.edges, np.arange(5) * H, atol=1e-15)
    assert prof.patches == ["ymin", "ymax", "zmin", "zmax", "all"]
    iz, iy = prof.patches.index("zmin"), prof.patches.index("ymax")
    assert prof.count[iz].tolist() == [0, 3, 0, 1]
    assert prof.count[iy].tolist() == [0, 0, 1, 0]
    assert prof.count[-1].tolist() == [0, 3, 1, 1]
    np.testing.assert_allclose(prof.area[iz], 2 * H * H, rtol=1e-12)
    np.testing.assert_allclose(prof.area[-1], 8 * H * H, rtol=1e-12)
    np.testing.assert_allclose(prof.flux[iz, 1], 3 / (2 * H * H) / T_END, rtol=1e-12)
    np.testing.assert_allclose(prof.fraction[-1], [0, 0.3, 0.1, 0.1])
    path = write_axial_csv(tmp_path / "ax.csv", prof, how)
    lines = path.read_text().splitlines()
    assert lines[0].startswith("# s = (x - origin) . e")
    rows = list(csv.DictReader(lines[1:]))
    assert len(rows) == 5 * 4
    zrow = [r for r in rows if r["patch"] == "zmin" and r["bin"] == "1"][0]
    assert int(zrow["count"]) == 3 and float(zrow["s_mid_m"]) == pytest.approx(1.5 * H)
    assert float(zrow["fraction_per_m2"]) == pytest.approx(0.3 / (2 * H * H))
    # a given axis; the longest box side without an inflow/outflow pair
    o2, e2, how2 = flow_axis(mesh, U, parse_axis("0 0 -2"))
    np.testing.assert_allclose(e2, (0, 0, -1)) and np.testing.assert_allclose(o2, origin)
    assert how2 == "as given"
    _, e3, how3 = flow_axis(mesh, None)
    np.testing.assert_allclose(e3, (1, 0, 0))
    assert "bounding box" in how3


def test_parse_axis_errors():
    assert parse_axis("y").tolist() == [0, 1, 0]
    np.testing.assert_allclose(parse_axis("(3, 4, 0)"), (0.6, 0.8, 0))
    for bad in ("w", "1 2", "0 0 0", "a b c", "nan 0 1"):
        with pytest.raises(ValueError, match="expected x, y, z"):
            parse_axis(bad)


def test_residence_and_dimensionless(tmp_path, box):
    mesh, _ = box
    run, _ = make_run(tmp_path, mesh)
    t = read_particles(run)
    times = residence_times(t, T_END)
    np.testing.assert_allclose(np.sort(times["deposited"]), [0.3, 0.5, 0.7, 0.9, 1.1])
    np.testing.assert_allclose(times["escaped"], [1.0, 1.2, 1.4])
    np.testing.assert_allclose(times["active"], [T_END, T_END])
    s = time_stats(times["deposited"])
    assert s["count"] == 5 and s["mean"] == pytest.approx(0.7) and s["median"] == 0.7
    assert s["p10"] == pytest.approx(0.38) and s["max"] == pytest.approx(1.1)
    rows = {r[0]: r[1] for r in dimensionless(read_summary(run)["particles"])}
    # Pe = U_ref L_ref / D = 2e-3 * 2e-3 / 4e-14 = 1e8
    assert rows["Peclet Pe"] == "1e+08"
    assert rows["Stokes St"] == "2.9e-09 / 2.9e-09"
    assert "massless" in dimensionless({"model": "tracer"})[0][2]


def test_report_numbers(tmp_path, box):
    """report.md of the hand-built run: the fate table with the Wilson intervals computed
    by hand (k of n = 10: 5 -> 23.66-76.34 %, 4 -> 16.82-68.73 %, 3 -> 10.78-60.32 %,
    1 -> 1.79-40.42 %, 2 -> 5.67-50.98 %), the deposition table, the files."""
    from cfpd_foam.report import write_report

    mesh, U = box
    run, _ = make_run(tmp_path, mesh)
    rep = write_report(run, mesh=mesh, U_vert=U, bins=4, render=False)
    text = (run / "report.md").read_text()
    assert "| deposited | zmin | 4 | 40.00 % | 16.82 – 68.73 % |" in text
    assert "| deposited | ymax | 1 | 10.00 % | 1.79 – 40.42 % |" in text
    assert "| escaped | xmax | 3 | 30.00 % | 10.78 – 60.32 % |" in text
    assert "| active | - | 2 | 20.00 % | 5.67 – 50.98 % |" in text
    assert "injected 10 = active 2 + deposited 5 + escaped 3 — ok." in text
    # deposition table: zmin 4 particles on 8 mm^2; mean flux 4 / 8e-6 / 2 s = 2.5e5
    assert "| zmin | 4 | 8 | 2.5e+05 | 0.05 | 2 |" in text
    assert "| all | 5 | 32 | 7.812e+04 | 0.01562 | 2 |" in text
    assert "| Peclet Pe | 1e+08 |" in text
    # residence: deposited mean 0.7, median 0.7; escaped mean 1.2
    assert "| deposited | 5 | 0.7 | 0.7 | 0.38 | 1.02 | 1.1 |" in text
    assert "| escaped | 3 | 1.2 | 1.2 | 1.04 | 1.36 | 1.4 |" in text
    for f in ("capture_efficiency.png", "residence_time.png", "deposition_axial.png",
              "deposition.vtp", "deposition_axial.csv"):
        assert (run / f).stat().st_size > 0, f
        assert f"`{f}`" in text
    assert rep.fate_rows[0][:3] == ("deposited", "ymax", 1) or \
        rep.fate_rows[0][:3] == ("deposited", "zmin", 4)


def test_report_without_trajectories(tmp_path, box):
    """A run without the trajectory file: fates and numbers only, and it says so."""
    from cfpd_foam.report import write_report

    mesh, U = box
    run, _ = make_run(tmp_path, mesh)
    (run / "trajectories.h5").unlink()
    rep = write_report(run, mesh=mesh, U_vert=U, render=False)
    text = rep.path.read_text()
    assert "## Fates" in text and "## Deposition map" not in text
    assert "no trajectory file" in text
    assert not (run / "deposition.vtp").exists()


def test_read_errors(tmp_path, box):
    with pytest.raises(RunReadError, match="no such folder"):
        read_summary(tmp_path / "nope")
    with pytest.raises(RunReadError, match="not a cfpd_foam run folder"):
        read_summary(tmp_path)
    mesh, _ = box
    run, _ = make_run(tmp_path, mesh)
    (run / "summary.json").write_text("{broken")
    with pytest.raises(RunReadError, match="summary.json: cannot be read as JSON"):
        read_summary(run)
    (run / "trajectories.h5").write_bytes(b"not hdf5")
    with pytest.raises(RunReadError, match="cannot be opened as HDF5"):
        read_particles(run)


def test_tracks_reader(tmp_path, box):
    mesh, _ = box
    run, _ = make_run(tmp_path, mesh)
    tr = read_tracks(run)
    t = read_particles(run)
    # active particles: 2 records; the others: the start, then their fate point
    assert tr.counts.tolist() == [2] * 10
    assert tr.ids.tolist() == t.id.tolist()
    last = np.cumsum(tr.counts) - 1
    np.testing.assert_allclose(tr.points[last], t.r)
    done = t.fate != ACTIVE
    np.testing.assert_allclose(tr.times[last][done], t.t_fate[done])


def test_export_csv(tmp_path, box, capsys):
    from cfpd_foam.__main__ import main

    mesh, _ = box
    run, _ = make_run(tmp_path, mesh)
    assert main(["export", str(run), "--tracks"]) == 0
    t = read_particles(run)
    rows = list(csv.DictReader((run / "particles.csv").open()))
    assert len(rows) == 10
    assert [r["fate"] for r in rows].count("deposited") == 5
    assert rows[4]["patch"] == "ymax" and rows[8]["patch"] == "" and rows[8]["t_fate_s"] == ""
    # exact round trip of the floats
    np.testing.assert_array_equal([[float(r[c]) for c in ("x_m", "y_m", "z_m")]
                                   for r in rows], t.r)
    assert float(rows[0]["residence_s"]) == 0.5 and float(rows[0]["diameter_m"]) == 2 * A
    trows = list(csv.DictReader((run / "tracks.csv").open()))
    assert len(trows) == 20
    out = tmp_path / "sub" / "p.csv"
    assert main(["export", str(run), "-o", str(out), "--format", "csv"]) == 0
    assert out.read_text() == (run / "particles.csv").read_text()
    assert main(["export", str(tmp_path / "nope")]) == 2
    assert "no such folder" in capsys.readouterr().err
    assert main(["export", str(run), "--format", "xlsx"]) == 2


def test_dispatcher_usage(tmp_path, box, capsys):
    from cfpd_foam.__main__ import main

    assert main(["--help"]) == 0
    assert "track" in capsys.readouterr().out
    assert main([]) == 2
    assert main(["frobnicate"]) == 2
    assert "unknown command 'frobnicate'" in capsys.readouterr().err
    for cmd in ("track", "report", "export"):
        assert main([cmd, "--help"]) == 0
        assert "usage:" in capsys.readouterr().out
    assert main(["report"]) == 2            # RUN_DIR missing
    assert main(["report", str(tmp_path)]) == 2
    assert "not a cfpd_foam run folder" in capsys.readouterr().err
    mesh, _ = box
    run, _ = make_run(tmp_path, mesh)
    assert main(["report", str(run), "--axis", "q"]) == 2
    assert main(["report", str(run), "--bins", "0"]) == 2
    assert "expected x, y, z" in capsys.readouterr().err
    # the summary names a case folder without a mesh: the report says so, rc 0
    assert main(["report", str(run), "--no-render", "-q"]) == 0
    text = (run / "report.md").read_text()
    assert "no deposition map: the case's mesh could not be read" in text
    json.loads((run / "summary.json").read_text())  # untouched


def test_track_hook_failure_only_warns(tmp_path, box, monkeypatch, caplog):
    """The tracker's end-of-run hook: a report that fails is a warning naming the command
    to retry; the run's files are left as they were."""
    import logging
    import types

    import cfpd_foam.report as report_pkg
    from cfpd_foam.track import _write_report

    mesh, U = box
    run, _ = make_run(tmp_path, mesh)
    loaded = types.SimpleNamespace(mesh=mesh, U_vert=U)

    def broken(*args, **kw):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(report_pkg, "write_report", broken)
    with caplog.at_level(logging.WARNING, logger="cfpd_foam"):
        _write_report(run, loaded)
    assert "could not be written (RuntimeError: disk on fire)" in caplog.text
    assert f"python -m cfpd_foam report {run}" in caplog.text
    assert sorted(p.name for p in run.iterdir()) == [".cfpd_run", "summary.json",
                                                      "trajectories.h5"]
    monkeypatch.undo()
    _write_report(run, loaded)              # the real one: writes the report
    assert (run / "report.md").is_file() and (run / "tracks.png").is_file()


def test_report_mesh_mismatch(tmp_path, box):
    """A run whose patches are not the given mesh's: the report says so and goes on."""
    from cfpd_foam.report import write_report

    mesh, U = box
    run, _ = make_run(tmp_path, mesh)
    other = box_mesh((2, 2, 2), LO, HI)
    other.patch_names = ["a", "b", "c", "d", "e", "f"]
    rep = write_report(run, mesh=other, U_vert=np.zeros((other.points.shape[0], 3)),
                       render=False)
    assert any("not the mesh's" in n for n in rep.notes)
    assert "## Deposition map" not in rep.path.read_text()
