"""Outputs of real runs on the bundled pipe: written as the run goes, exactly at the write
times, atomic, restartable bit-identically after Ctrl-C, SIGTERM or kill -9, readable from
any working directory (pyvista and ParaView's pvpython), and an interrupted or failed run
never destroys an earlier result."""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest

from cfpd_foam.track import main

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]

# a Brownian run long enough to be stopped after its first checkpoint (t = 1 s of 12)
R_PIPE, U_MEAN = 0.5e-3, 1e-3  # pipe radius [m], mean inlet velocity [m/s]
LONG = ["--n", "1500", "--checkpoint-interval", "1", "--no-progress", "-q"]


def _runs(case: Path) -> Path:
    return case / "postProcessing" / "cfpd"


def _cli(case: Path, *args: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "cfpd_foam.track", str(case), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _wait_for(path: Path, proc: subprocess.Popen, timeout: float = 300.0) -> None:
    t0 = time.monotonic()
    while not path.exists():
        if proc.poll() is not None:
            pytest.fail(f"the run ended (rc {proc.returncode}) before {path.name} appeared:\n"
                        f"{proc.stderr.read()}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            pytest.fail(f"{path} did not appear within {timeout} s")
        time.sleep(0.05)


def _vtp_arrays(path: Path) -> dict[str, np.ndarray]:
    import pyvista as pv

    m = pv.read(path)
    out = {"points": np.asarray(m.points)}
    if m.n_cells and m.lines.size:
        out["lines"] = np.asarray(m.lines)
    for k in m.point_data:
        out[f"pd:{k}"] = np.asarray(m.point_data[k])
    for k in m.cell_data:
        out[f"cd:{k}"] = np.asarray(m.cell_data[k])
    return out


def assert_same_outputs(a: Path, b: Path) -> None:
    """Every array of two run folders is identical (H5MD, position frames, tracks,
    summary counts); only timings and run names may differ."""
    with h5py.File(a / "trajectories.h5") as fa, h5py.File(b / "trajectories.h5") as fb:
        names: list[str] = []
        fa.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
        assert "particles/final/rng" in names and "particles/tracked/position/value" in names
        for n in names:
            np.testing.assert_array_equal(fa[n][()], fb[n][()], err_msg=n)
    frames = sorted(p.name for p in (a / "positions").glob("*.vtp"))
    assert frames == sorted(p.name for p in (b / "positions").glob("*.vtp"))
    for name in [*(f"positions/{f}" for f in frames), "tracks.vtp"]:
        x, y = _vtp_arrays(a / name), _vtp_arrays(b / name)
        assert x.keys() == y.keys()
        for k in x:
            np.testing.assert_array_equal(x[k], y[k], err_msg=f"{name} {k}")
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    for key in ("injected", "active", "deposited", "escaped", "transit_time",
                "deposition_time", "end_time_s", "engine"):
        assert sa[key] == sb[key], key
    assert sa["finished"] and sb["finished"]


@pytest.fixture(scope="module")
def reference(pipe_case) -> Path:
    """The uninterrupted run that stopped-and-continued runs must reproduce."""
    assert main([str(pipe_case), *LONG, "--name", "ck_ref", "--overwrite"]) == 0
    run = _runs(pipe_case) / "ck_ref"
    assert not (run / "UNFINISHED").exists() and not (run / "checkpoint.npz").exists()
    return run


def test_kill_9_after_a_checkpoint_then_restart_is_bit_identical(pipe_case, reference):
    """kill -9 at a random moment after the first checkpoint; --restart continues it."""
    run = _runs(pipe_case) / "ck_kill"
    shutil.rmtree(run, ignore_errors=True)
    proc = _cli(pipe_case, *LONG, "--name", "ck_kill")
    _wait_for(run / "checkpoint.npz", proc)
    time.sleep(random.Random(os.getpid()).uniform(0.0, 0.2))
    if proc.poll() is not None:
        pytest.fail("the run finished before it could be killed; make LONG longer")
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    # the killed run is marked unfinished and its files so far are readable
    assert (run / "UNFINISHED").is_file()
    assert main([str(pipe_case), "--restart", "ck_kill", "--no-progress", "-q"]) == 0
    assert not (run / "UNFINISHED").exists()
    assert_same_outputs(reference, run)


@pytest.mark.parametrize("sig, rc", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_ctrl_c_and_sigterm_checkpoint_and_continue(pipe_case, reference, sig, rc):
    name = f"ck_{sig.name.lower()}"
    run = _runs(pipe_case) / name
    shutil.rmtree(run, ignore_errors=True)
    proc = _cli(pipe_case, *LONG, "--name", name)
    _wait_for(run / "checkpoint.npz", proc)
    first = (run / "checkpoint.npz").stat().st_mtime_ns
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == rc, err
    assert "Traceback" not in err
    assert f"--restart {name}" in err
    assert (run / "checkpoint.npz").stat().st_mtime_ns >= first
    summary = json.loads((run / "summary.json").read_text())
    assert summary["finished"] is False and summary["interrupted"] == sig.name
    assert summary["injected"] == (summary["active"] + summary["deposited"]["total"]
                                   + summary["escaped"]["total"])
    assert f"--restart {name}" in (run / "UNFINISHED").read_text()
    # a restart that changes a setting is refused
    assert main([str(pipe_case), "--restart", name, "--seed", "5", "-q"]) == 2
    assert main([str(pipe_case), "--restart", name, "--no-progress", "-q"]) == 0
    assert_same_outputs(reference, run)
    # nothing left to continue
    assert main([str(pipe_case), "--restart", name, "-q"]) == 2


# --------------------------------------------------------------------------- defect 1

SHORT = ["--model", "tracer", "--n", "40", "--no-progress", "-q", "--overwrite"]


@pytest.mark.parametrize("dt, w, n_out", [
    ("3e-3", "0.01", 101),
    ("7e-3", "0.01", 101),
    ("1e-2", "0.014", 73),
    ("0.4", "0.4", 4),
    ("0.6", "0.6", 3),
])
def test_any_dt_and_write_interval_end_at_end_time(pipe_case, dt, w, n_out):
    """Defect 1: these crashed after the tracking (IndexError) or ended at 0.8 / 1.2 s."""
    from cfpd_foam.schedule import make_schedule

    assert main([str(pipe_case), *SHORT, "--end-time", "1", "--dt", dt, "--write-interval",
                 w, "--name", "sched"]) == 0
    run = _runs(pipe_case) / "sched"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["end_time_s"] == 1.0 and summary["finished"]
    sch = make_schedule(0.0, 1.0, float(dt), float(w))
    with h5py.File(run / "trajectories.h5") as f:
        np.testing.assert_array_equal(f["particles/tracked/position/time"][()], sch.times)
        np.testing.assert_array_equal(f["particles/tracked/position/step"][()],
                                      sch.steps_done)
    ds = ET.parse(run / "positions.pvd").getroot().findall("./Collection/DataSet")
    assert len(ds) == n_out == len(sch.times)


def test_shortened_last_step_has_its_length(pipe_case):
    """endTime 1 s with deltaT 0.4 s: 0.4 + 0.4 + a shortened 0.2 s step.  Tracers in the
    Poiseuille pipe keep their radius, so the axial displacement is u(r) t with
    u = 2 U (1 - r^2 / R^2): t = 1 s, where the old rounding stopped at 0.8 s (-20 %) and a
    ceiling would go to 1.2 s (+20 %).  Tolerance 6 %: the coarse mesh's interpolated
    velocity is 1-3 % slow, and up to 8 % at r = 0.8 R (test_track), so radii <= 0.6 R."""
    assert main([str(pipe_case), *SHORT, "--end-time", "1", "--dt", "0.4",
                 "--write-interval", "0.4", "--injection",
                 "box", "--set", "injection.min=(1e-3 -3e-4 -3e-4)", "--set",
                 "injection.max=(2e-3 3e-4 3e-4)", "--name", "short"]) == 0
    run = _runs(pipe_case) / "short"
    with h5py.File(run / "trajectories.h5") as f:
        assert f["particles/tracked/position/time"][()].tolist() == [0.0, 0.4, 0.8, 1.0]
        r = f["particles/tracked/position/value"][()].astype(np.float64)
    rad = np.hypot(r[0, :, 1], r[0, :, 2])
    sel = rad <= 0.6 * R_PIPE
    assert sel.sum() >= 10
    u = 2 * U_MEAN * (1 - (rad[sel] / R_PIPE) ** 2)
    np.testing.assert_allclose(r[-1, sel, 0] - r[0, sel, 0], u * 1.0, rtol=0.06)
    np.testing.assert_allclose(r[2, sel, 0] - r[0, sel, 0], u * 0.8, rtol=0.06)


# --------------------------------------------------------------------------- defect 3


def test_overwrite_keeps_the_old_result_until_the_new_one_finished(pipe_case, monkeypatch,
                                                                   capsys):
    import cfpd_foam.io.vtk as vtk

    args = [str(pipe_case), *SHORT, "--end-time", "0.2", "--name", "keep"]
    assert main(args) == 0
    run = _runs(pipe_case) / "keep"
    before = (run / "summary.json").read_text()

    def full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(vtk, "write_tracks", full)
    assert main([*args, "--seed", "9"]) == 1
    err = capsys.readouterr().err
    assert "No space left on device" in err and "tracks.vtp" in err
    assert "Traceback" not in err
    # the earlier result is untouched; the new one waits, unfinished, in its partial folder
    assert (run / "summary.json").read_text() == before
    part = _runs(pipe_case) / ".keep.partial"
    s = json.loads((part / "summary.json").read_text())
    assert s["finished"] is False and "No space left" in s["error"]
    assert (part / "UNFINISHED").is_file() and (part / "checkpoint.npz").is_file()
    # once the disk has room again, the restart finishes it and only then swaps it in
    monkeypatch.undo()
    assert main([str(pipe_case), "--restart", "keep", "--no-progress", "-q"]) == 0
    assert not part.exists()
    after = json.loads((run / "summary.json").read_text())
    assert after["finished"] and after["settings"]["seed"] == 9
    assert (run / "tracks.vtp").is_file()


# --------------------------------------------------------------------------- defect 6

PVPYTHON = shutil.which("pvpython")

PV_SCRIPT = """
import sys
from paraview.simple import OpenDataFile
counts = []
for name in sys.argv[1:]:
    r = OpenDataFile(name)
    times = list(getattr(r, "TimestepValues", []) or [])
    r.UpdatePipeline(times[-1] if times else 0.0)
    counts.append((name, len(times), r.GetDataInformation().GetNumberOfPoints()))
for c in counts:
    print(*c)
"""


def test_outputs_open_from_another_directory(pipe_case, tmp_path, monkeypatch):
    """Defect 6: a run given a relative case path (as in the README) wrote positions.pvd
    entries relative to the cwd; every file must open from anywhere, with its points."""
    import pyvista as pv

    monkeypatch.chdir(pipe_case.parent)
    assert main([pipe_case.name, *SHORT, "--end-time", "0.5", "--write-interval", "0.005",
                 "--name", "relpath"]) == 0
    run = (_runs(pipe_case) / "relpath").resolve()
    monkeypatch.chdir(tmp_path)
    reader = pv.get_reader(str(run / "positions.pvd"))
    assert len(reader.time_values) == 101
    reader.set_active_time_value(reader.time_values[-1])
    assert reader.read()[0].n_points == 40
    assert pv.read(run / "tracks.vtp").n_cells == 40
    with h5py.File(run / "trajectories.h5") as f:
        assert f["particles/tracked/position/value"].shape == (101, 40, 3)
    if PVPYTHON is None:
        pytest.skip("ParaView's pvpython is not installed")
    script = tmp_path / "count.py"
    script.write_text(PV_SCRIPT)
    res = subprocess.run([PVPYTHON, "--force-offscreen-rendering", str(script),
                          str(run / "positions.pvd"), str(run / "tracks.vtp"),
                          str(run / "positions" / "positions_0050.vtp")],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    got = {ln.split()[0]: (int(ln.split()[1]), int(ln.split()[2]))
           for ln in res.stdout.splitlines() if ln.startswith("/")}
    assert got[str(run / "positions.pvd")] == (101, 40)
    n_track_points = pv.read(run / "tracks.vtp").n_points
    assert got[str(run / "tracks.vtp")][1] == n_track_points > 40
    assert got[str(run / "positions" / "positions_0050.vtp")][1] == 40


def test_tracks_too_large_for_memory_are_skipped_with_a_note(pipe_case, monkeypatch):
    import cfpd_foam.io.recorder as recorder

    monkeypatch.setattr(recorder, "TRACKS_MAX_POINTS", 100)
    assert main([str(pipe_case), *SHORT, "--end-time", "0.2", "--name", "bigtracks"]) == 0
    run = _runs(pipe_case) / "bigtracks"
    summary = json.loads((run / "summary.json").read_text())
    assert not (run / "tracks.vtp").exists()
    assert "tracks.vtp not written" in summary["outputs_skipped"][0]
    with h5py.File(run / "trajectories.h5") as f:  # the tracks are there
        assert f["particles/tracked/position/value"].shape[1] == 40
