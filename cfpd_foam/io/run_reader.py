"""Read a finished run back from its folder: the summary, the per-particle results, the tracks.

Everything that reads the trajectory file is in ``read_particles`` and ``read_tracks``, so
a change of that file's layout is adapted here only.  Today's layout is ``write_hdf5``'s
(``/particles/*``, ``/state/*``, ``/time``, ``/r``, ``/fate``, ``/track_final_*``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .rundir import MARKER
from .trajectory import Trajectory, all_track_points

TRAJECTORY_FILE = "trajectories.h5"
SUMMARY_FILE = "summary.json"


class RunReadError(ValueError):
    """A run folder or one of its files cannot be read (the message names the file)."""


@dataclass
class ParticleTable:
    """Per-particle results of a run (N particles, SI units).

    Attributes:
        id: (N,) int64 particle ids.
        a: (N,) radius [m]; rho: (N,) density [kg/m^3].
        fate: (N,) int8 ACTIVE / DEPOSITED / ESCAPED; patch: (N,) int32 patch index of the
            fate (-1 while active).
        t_inject: (N,) injection time [s]; t_fate: (N,) fate time [s] (NaN while active).
        r: (N, 3) final position [m] (the fate point of a particle with a fate).
        v: (N, 3) final velocity [m/s].
        cell: (N,) int64 tet holding the final position (-1 if not recorded).
        patch_names: patch names, index = ``patch``.
    """

    id: np.ndarray
    a: np.ndarray
    rho: np.ndarray
    fate: np.ndarray
    patch: np.ndarray
    t_inject: np.ndarray
    t_fate: np.ndarray
    r: np.ndarray
    v: np.ndarray
    cell: np.ndarray
    patch_names: list

    @property
    def n(self) -> int:
        """Number of particles N."""
        return int(self.id.shape[0])


@dataclass
class TrackLines:
    """Recorded tracks as consecutive point blocks (M tracks, P points in all).

    Attributes:
        counts: (M,) int64 points per track; points: (P, 3) [m]; times: (P,) [s];
        fate: (M,) int8 final fate of each track's particle; ids: (M,) int64 its id.
    """

    counts: np.ndarray
    points: np.ndarray
    times: np.ndarray
    fate: np.ndarray
    ids: np.ndarray


def check_run_dir(run_dir: str | Path) -> Path:
    """The run folder as a Path, after checking that it is one (it holds summary.json).

    Raises RunReadError naming the folder and what to pass instead.
    """
    run = Path(run_dir)
    if not run.is_dir():
        raise RunReadError(f"{run}: no such folder. Give a run folder, e.g. "
                           "CASE/postProcessing/cfpd/run_001.")
    if not (run / SUMMARY_FILE).is_file():
        what = "a cfpd_foam run folder that did not finish" if (run / MARKER).is_file() else \
            "not a cfpd_foam run folder"
        raise RunReadError(f"{run}: no {SUMMARY_FILE} ({what}). Give the folder of a "
                           "finished run, e.g. CASE/postProcessing/cfpd/run_001.")
    return run


def read_summary(run_dir: str | Path) -> dict[str, Any]:
    """The run's ``summary.json`` as a dict (RunReadError if missing or not JSON)."""
    path = check_run_dir(run_dir) / SUMMARY_FILE
    try:
        out = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunReadError(f"{path}: cannot be read as JSON ({exc}). The run's summary is "
                           "damaged; run the case again.") from None
    for key in ("injected", "active", "deposited", "escaped", "patch_names"):
        if key not in out:
            raise RunReadError(f"{path}: entry '{key}' missing; not a cfpd_foam summary.")
    return out


def trajectory_path(run_dir: str | Path) -> Path | None:
    """The run's trajectory file, or None when the run wrote none (output.hdf5 off)."""
    p = Path(run_dir) / TRAJECTORY_FILE
    return p if p.is_file() else None


def _open(path: Path):
    import h5py

    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise RunReadError(f"{path}: cannot be opened as HDF5 ({exc}). The file is damaged "
                           "or incomplete; run the case again.") from None


def read_particles(run_dir: str | Path) -> ParticleTable | None:
    """Per-particle results of the run from its trajectory file (None if it has none).

    Raises RunReadError if the file exists but lacks a dataset (naming it).
    """
    path = trajectory_path(run_dir)
    if path is None:
        return None
    with _open(path) as f:
        try:
            g, s = f["particles"], f["state"]
            names = [x.decode() if isinstance(x, bytes) else str(x) for x in f["patch_names"][()]]
            return ParticleTable(
                id=g["id"][()].astype(np.int64), a=g["a"][()], rho=g["rho"][()],
                fate=g["fate"][()].astype(np.int8), patch=g["patch"][()].astype(np.int32),
                t_inject=g["t_inject"][()], t_fate=g["t_fate"][()],
                r=s["r"][()], v=s["v"][()], cell=s["cell"][()].astype(np.int64),
                patch_names=names)
        except KeyError as exc:
            raise RunReadError(f"{path}: dataset missing ({exc}); not a complete cfpd_foam "
                               "trajectory file.") from None


def read_tracks(run_dir: str | Path) -> TrackLines | None:
    """The recorded tracks of the run from its trajectory file (None if it has none):
    each track's positions while active, then its fate point."""
    path = trajectory_path(run_dir)
    if path is None:
        return None
    with _open(path) as f:
        try:
            times, r, fate = f["time"][()], f["r"][()], f["fate"][()]
            index = f["index"][()]
            final_t, final_r = f["track_final_t"][()], f["track_final_r"][()]
            pfate, pid = f["particles/fate"][()], f["particles/id"][()]
        except KeyError as exc:
            raise RunReadError(f"{path}: dataset missing ({exc}); not a complete cfpd_foam "
                               "trajectory file.") from None
    m = index.shape[0]
    traj = Trajectory(index=index, ids=index, times=times, r=r, v=np.zeros_like(r),
                      fate=fate, final_r=final_r, final_v=np.zeros((m, 3)), final_t=final_t,
                      k=int(times.shape[0]))
    counts, t, pts, _ = all_track_points(traj)
    return TrackLines(counts=counts, points=pts, times=t, fate=pfate[index].astype(np.int8),
                      ids=pid[index].astype(np.int64))

