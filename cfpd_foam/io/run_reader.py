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
from .trajectory import all_track_points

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
    """Per-particle results of the run from its H5MD trajectory file, ``/particles/final``
    (None if the run has no trajectory file).

    Raises RunReadError if the file exists but cannot be read or lacks a dataset (naming
    it), e.g. a run that did not finish.
    """
    from .h5md import read_state

    path = trajectory_path(run_dir)
    if path is None:
        return None
    _open(path).close()   # a clear error if it is not HDF5 at all
    try:
        p = read_state(path)
        with _open(path) as f:
            names = [x.decode() if isinstance(x, bytes) else str(x)
                     for x in f["parameters/cfpd/patch_names"][()]]
    except (OSError, KeyError) as exc:
        raise RunReadError(f"{path}: {exc}; not a complete cfpd_foam trajectory file."
                           ) from None
    return ParticleTable(
        id=p.id.astype(np.int64), a=p.a, rho=p.rho, fate=p.fate.astype(np.int8),
        patch=p.patch.astype(np.int32), t_inject=p.t_inject, t_fate=p.t_fate, r=p.r, v=p.v,
        cell=p.cell.astype(np.int64), patch_names=names)


def read_tracks(run_dir: str | Path) -> TrackLines | None:
    """The recorded tracks of the run from its H5MD trajectory file (None if it has none):
    each track's positions while active, then its fate point."""
    from .h5md import read_state, read_trajectory

    path = trajectory_path(run_dir)
    if path is None:
        return None
    _open(path).close()
    try:
        p = read_state(path)
        traj = read_trajectory(path, p)
    except (OSError, KeyError) as exc:
        raise RunReadError(f"{path}: {exc}; not a complete cfpd_foam trajectory file."
                           ) from None
    counts, t, pts, _ = all_track_points(traj)
    return TrackLines(counts=counts, points=pts, times=t,
                      fate=p.fate[traj.index].astype(np.int8),
                      ids=p.id[traj.index].astype(np.int64))

