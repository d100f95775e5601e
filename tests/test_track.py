"""End-to-end tracking on the bundled OpenFOAM cases (python -m cfpd_foam.track)."""

from __future__ import annotations

import json
import math

import h5py
import numpy as np
import pytest

from cfpd_foam.mesh import bary, locate, wall_candidates, wall_distance
from cfpd_foam.particles import ACTIVE, DEPOSITED, ESCAPED
from cfpd_foam.track import main, run_case

R = 0.5e-3
L = 10e-3
UMEAN = 1e-3

pytestmark = pytest.mark.slow


def _quiet(**kw):
    base = {"output.positions": "false", "output.hdf5": "true", "output.tracks": "false"}
    base.update(kw)
    return base


def _final_state(run_dir):
    from cfpd_foam.io.h5md import read_state

    return read_state(run_dir / "trajectories.h5")


def check_every_fate(lc, p, summary):
    """Every particle has a fate; active ones are inside the mesh and clear of the walls,
    escaped ones on an open patch, deposited ones touching a wall."""
    m = lc.mesh
    assert summary["injected"] == p.n
    assert summary["active"] + summary["deposited"]["total"] + summary["escaped"]["total"] == p.n
    assert set(np.unique(p.fate)) <= {ACTIVE, DEPOSITED, ESCAPED}
    act = p.fate == ACTIVE
    assert np.all(p.patch[act] == -1) and np.all(p.patch[~act] >= 0)
    # active: inside their own tet
    xi = np.array([bary(m.geo, c, *x) for c, x in zip(p.cell[act], p.r[act], strict=True)])
    assert xi.size == 0 or xi.min() >= -1e-8
    assert np.all(locate(m, p.r[act]) >= 0)
    wall = np.array([t == "wall" for t in m.patch_types])
    a_max = float(p.a.max())
    ptr, idx = wall_candidates(m, wall, a_max)
    if a_max > 0 and act.any():
        d, _, _, _ = wall_distance(m, ptr, idx, p.cell[act], p.r[act])
        assert np.all(d >= p.a[act] * (1 - 1e-6))
    esc = p.fate == ESCAPED
    for pi in np.unique(p.patch[esc]):
        assert m.patch_types[pi] != "wall"
    dep = p.fate == DEPOSITED
    if dep.any():
        assert all(m.patch_types[pi] == "wall" for pi in np.unique(p.patch[dep]))
    assert summary["engine"]["rejected_steps"] == 0


def test_cli_outputs_and_no_overwrite(pipe_case, capsys):
    rc = main([str(pipe_case), "--n", "300", "--end-time", "3", "--write-interval", "0.5",
               "--name", "cli_test", "--overwrite", "--no-progress", "-q", "--no-report"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "injected" in out and "cli_test" in out
    run = pipe_case / "postProcessing" / "cfpd" / "cli_test"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["injected"] == 300
    import pyvista as pv

    tracks = pv.read(run / "tracks.vtp")
    assert tracks.n_cells == 300
    for name in ("time", "velocity", "speed"):
        assert name in tracks.point_data
    for name in ("id", "fate", "patch"):
        assert name in tracks.cell_data
    pvd = (run / "positions.pvd").read_text()
    assert pvd.count("<DataSet") == 7          # t = 0, 0.5, ..., 3
    with h5py.File(run / "trajectories.h5") as f:
        assert f["particles/tracked/position/value"].shape == (7, 300, 3)
    # a second run with the same name is refused, with a clear message
    rc = main([str(pipe_case), "--n", "10", "--end-time", "0.1", "--name", "cli_test", "-q",
               "--no-report"])
    assert rc == 2
    assert "cli_test" in capsys.readouterr().err
    # unnamed runs are numbered, never overwritten
    rc1 = main([str(pipe_case), "--n", "5", "--end-time", "0.01", "-q", "--no-progress",
                "--no-report"])
    rc2 = main([str(pipe_case), "--n", "5", "--end-time", "0.01", "-q", "--no-progress",
                "--no-report"])
    assert rc1 == rc2 == 0
    runs = sorted(d.name for d in (pipe_case / "postProcessing" / "cfpd").glob("run_*"))
    assert len(runs) >= 2 and len(set(runs)) == len(runs)


def test_cli_bad_input_is_a_clear_error(pipe_case, tmp_path, capsys):
    rc = main([str(pipe_case), "--set", "deltaT=-1", "-q"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "deltaT" in err
    rc = main([str(tmp_path), "-q"])
    assert rc == 2
    assert "not an OpenFOAM case" in capsys.readouterr().err
    rc = main([str(pipe_case), "--patch", "nope", "-q"])
    assert rc == 2
    assert "nope" in capsys.readouterr().err
    # a diameter in mm instead of m: wall lists of every face for every tet
    rc = main([str(pipe_case), "--set", "particle.diameter=2", "-q", "--no-cache"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "particle.diameter" in err and "units" in err


def test_tracer_transit_time_against_poiseuille(pipe_case):
    """Tracers from x0 = 2 mm at radius r reach the outlet after (L - x0) / u(r),
    u = 2 U (1 - r^2/R^2).  Coarse mesh (h = R/5): the interpolated field is ~1-2 % slow
    (discretisation, see test_flow), so transit times are 2-3 % long near the axis and up
    to 8 % at r = 0.8 R where the relative velocity error is larger."""
    rr = np.linspace(0, 0.8, 9) * R
    x0 = 2e-3
    pts = np.column_stack([np.full(rr.size, x0), rr * np.cos(0.3), rr * np.sin(0.3)])
    np.savetxt(pipe_case / "transit_positions.csv", pts, delimiter=",", header="x,y,z",
               comments="")
    run, s = run_case(pipe_case, _quiet(**{"model": "tracer", "injection.type": "file",
                                           "injection.file": '"transit_positions.csv"',
                                           "endTime": "30", "writeInterval": "1",
                                           "deltaT": "0.01", "name": "transit"}),
                      overwrite=True)
    p = _final_state(run)
    assert np.all(p.fate == ESCAPED)
    order = np.argsort(p.id)
    t = (p.t_fate - p.t_inject)[order]
    exact = (L - x0) / (2 * UMEAN * (1 - (rr / R) ** 2))
    rel = t / exact - 1
    print(np.column_stack([rr / R, t, exact, rel]))
    assert np.all(np.abs(rel[rr <= 0.5 * R]) < 0.04)
    assert np.all(np.abs(rel) < 0.10)
    # escape at the outlet, exactly on the patch plane
    assert np.allclose(p.r[:, 0], L, atol=1e-9)


@pytest.mark.parametrize("case_name", ["pipe", "channel"])
@pytest.mark.parametrize("model", ["tracer", "inertial"])
def test_no_particle_is_lost(case_name, model, request):
    """10^4 tracers and 10^4 heavy inertial particles (d = 10 um, rho = 2500, settling under
    gravity) through the pipe and the channel: every one ends with a fate."""
    case = request.getfixturevalue(f"{case_name}_case")
    lc = request.getfixturevalue(f"{case_name}_loaded")
    kw = {"model": model, "nParticles": "10000", "endTime": "15", "writeInterval": "5",
          "deltaT": "0.01", "name": f"lost_{model}", "seed": "7"}
    if model == "inertial":
        kw.update({"particle.diameter": "10e-6", "particle.density": "2500",
                   "gravity": "(0 0 -9.81)"})
    run, s = run_case(case, _quiet(**kw), overwrite=True)
    p = _final_state(run)
    check_every_fate(lc, p, s)
    assert s["escaped"]["total"] > 1000
    if model == "inertial":
        assert s["deposited"]["total"] > 100


def test_channel_gravitational_deposition(channel_case, channel_loaded):
    """Sedimentation in the horizontal channel (no diffusion, no inertia): a particle entering
    at (y, z) deposits on the floor within L iff q(y, z) = int_0^z u dz' <= v_s L, so with
    flux-weighted injection the deposited fraction is f = int min(v_s L, Q(y)) dy / int Q dy,
    Q(y) = int_0^H u dz.  Reference: the analytic square-duct profile (Fourier series,
    White, Viscous Fluid Flow, Eq. 3-48) at the channel's mean speed.
    N = 10^4: binomial std sqrt(f (1 - f) / N) = 0.005, tolerance 5 sigma = 0.025, plus 0.01
    for the coarse mesh's velocity error near the floor (~2 %, test_flow)."""
    H = W = 1e-3
    Lc = 10e-3
    U = 1e-3
    d = 9.6e-6
    rho_p = 2000.0
    a = d / 2
    vs = 2 * (rho_p - 1000.0) * 9.81 * a**2 / (9 * 1e-3)
    # analytic duct: u(y, z) ~ sum_odd n (1/n^3)(1 - cosh(n pi (y - W/2)/H)/cosh(n pi W/2H))
    #                           sin(n pi z / H)
    ny = 2001
    y = np.linspace(0, W, ny)
    Q = np.zeros(ny)
    for n in range(1, 80, 2):
        shape_y = 1 - np.cosh(n * np.pi * (y - W / 2) / H) / np.cosh(n * np.pi * W / (2 * H))
        Q += shape_y / n**3 * (2 * H / (n * np.pi))      # int_0^H sin(n pi z/H) dz = 2H/(n pi)
    Q *= U * H / np.trapezoid(Q, y) * W                  # mean speed U: int Q dy = U H W
    f_ref = np.trapezoid(np.minimum(vs * Lc, Q), y) / np.trapezoid(Q, y)
    run, s = run_case(channel_case, _quiet(**{
        "model": "inertial", "nParticles": "10000", "endTime": "60", "writeInterval": "10",
        "deltaT": "0.01", "particle.diameter": str(d), "particle.density": str(rho_p),
        "gravity": "(0 0 -9.81)", "injection.velocity": "fluid", "name": "deposition",
        "seed": "3", "rotation": "false"}), overwrite=True)
    p = _final_state(run)
    check_every_fate(channel_loaded, p, s)
    dep = p.fate == DEPOSITED
    on_floor = dep & (p.r[:, 2] < 2 * a)
    f = on_floor.sum() / p.n
    print("deposited fraction", f, "reference", f_ref, "v_s", vs, "all deposits", dep.sum())
    assert 0.2 < f_ref < 0.8
    assert f == pytest.approx(f_ref, abs=5 * math.sqrt(f_ref * (1 - f_ref) / p.n) + 0.01)
    assert s["active"] == 0 or s["active"] < 0.01 * p.n


@pytest.mark.parametrize("argv, words", [
    (["--threads", "-1"], "--threads -1: expected a number of threads from 1 to"),
    (["--threads", "0"], "--threads 0: expected a number of threads from 1 to"),
    (["--dt", "1e-320"], "more than 1e308 steps exceed 'maxSteps'"),
    (["--end-time", "1e308"], "more than 1e308 steps exceed 'maxSteps'"),
    (["--n", "1000000000"], "this machine has"),
    (["--set", "nParticles=nan"], "entry 'nParticles': expected an integer >= 1"),
    (["--set", "seed=1e30"], "entry 'seed': expected an integer in [0, 9223372036854775807]"),
    (["--set", "nParticles=50; endTime 0.01"], "Give each entry its own --set"),
])
def test_cli_absurd_values_are_clear_errors(pipe_case, capsys, argv, words):
    """Issue 11, defect 8: each of these was a raw traceback (OverflowError, MemoryError,
    ValueError) or silently dropped a value; now exit code 2 and one clear line, before the
    case is read."""
    rc = main([str(pipe_case), *argv, "-q", "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("error: ") and words in err
    assert "Traceback" not in err


def test_more_threads_than_cores_is_capped_with_a_warning(caplog):
    import numba

    from cfpd_foam.simulate import check_threads

    most = numba.config.NUMBA_NUM_THREADS
    assert check_threads(most + 98) == most and "using" in caplog.text
    assert check_threads(1) == 1 and check_threads(None) is None


def test_memory_estimate_refuses_with_the_figures():
    from cfpd_foam.config import ConfigError
    from cfpd_foam.memory import BYTES_PER_PARTICLE, check_run_memory

    need = check_run_memory(10**5, 10**4, 101, "here", available=16 * 10**9)
    assert need == BYTES_PER_PARTICLE * 10**5 + 90 * 10**4 * 101
    with pytest.raises(ConfigError) as e:
        check_run_memory(10**9, 10**4, 101, "constant/trackProperties", available=16 * 10**9)
    msg = str(e.value)
    assert "constant/trackProperties: entry 'nParticles' (1,000,000,000)" in msg
    assert "needs about 1 TB" in msg and "16 GB available" in msg
    assert "at most about 15,000,000 particles" in msg


def test_read_only_case_is_a_clear_error(pipe_case, monkeypatch, capsys):
    """A case the user may not write to (root ignores permissions, so the refusal of the
    run folder is simulated where the operating system would raise it)."""
    from cfpd_foam.io import rundir

    def refuse(case, name=None, overwrite=False):
        target = rundir.runs_root(case)
        raise PermissionError(13, "Permission denied", str(target))

    monkeypatch.setattr(rundir, "new_run_dir", refuse)
    rc = main([str(pipe_case), "--n", "10", "--end-time", "0.002", "-q", "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "permission denied" in err and "copy the case" in err
    assert "postProcessing/cfpd" in err and "Traceback" not in err


def test_file_in_the_way_and_injection_on_a_wall(pipe_case, tmp_path, capsys):
    """A file where the run folders go, and injecting on a patch made a wall: one clear
    line each (were: '[Errno 17] File exists', and 'could not place 5 of 5 particles')."""
    import shutil

    case = tmp_path / "pipe"
    case.mkdir()
    for d in ("system", "constant", "0.5"):
        shutil.copytree(pipe_case / d, case / d)
    (case / "postProcessing").mkdir()
    (case / "postProcessing" / "cfpd").write_text("not a folder")
    short = ["--n", "5", "--end-time", "0.002", "-q", "--no-progress"]
    assert main([str(case), *short]) == 2
    err = capsys.readouterr().err
    assert "postProcessing/cfpd: File exists: a file is in the way" in err
    (case / "postProcessing" / "cfpd").unlink()
    assert main([str(case), "--set", "patches.inlet.type=deposit", *short]) == 2
    err = capsys.readouterr().err
    assert "entry 'injection.patch' (inlet)" in err and "acts as a wall (deposit" in err
