"""VTK output for ParaView: tracks as polylines, positions as a time series of point clouds.

Files are VTK XML PolyData (``.vtp``), raw binary appended (``vtkxml``: written with numpy,
no VTK objects), with 64-bit headers; the series is indexed by a ParaView ``.pvd``
collection (timestep = time [s]).  Tracks store float32 points, velocities and speeds
(the precision of the recorded frames), float64 times.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ..particles import ACTIVE, FATE_NAMES, ParticleSet
from .trajectory import Trajectory, all_track_points, positions_at
from .vtkxml import write_polydata


def _lines_connectivity(counts: np.ndarray) -> np.ndarray:
    """VTK legacy line array [n0, 0, 1, .., n0-1, n1, ...] for consecutive point blocks."""
    counts = np.asarray(counts, dtype=np.int64)
    total = int(counts.sum())
    out = np.empty(total + counts.size, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]) if counts.size else counts
    head = starts + np.arange(counts.size)  # position of each count in `out`
    out[head] = counts
    body = np.ones(out.size, dtype=bool)
    body[head] = False
    out[body] = np.arange(total)
    return out


def write_tracks(path: str | Path, traj: Trajectory, particles: ParticleSet,
                 patch_names: Sequence[str]) -> Path:
    """Write the tracks as one ``.vtp`` with one PolyLine per tracked particle.

    A line's points are the particle's positions [m] at each output time while it was
    active, then its fate point (on the wall or outlet).

    Point data: ``time`` [s], ``velocity`` (3) [m/s], ``speed`` [m/s].
    Cell data (per line): ``id``, ``fate`` (0 active, 1 deposited, 2 escaped), ``patch``
    (patch index of the fate, -1 while active), ``diameter`` [m], ``t_fate`` [s] (NaN active).
    Field data: ``patch_names`` (string array, index = ``patch``), ``fate_names``.

    Args:
        path: output file (``.vtp``).
        traj: the recorded tracks (M particles, ``traj.k`` >= 1 outputs).
        particles: the final ParticleSet (N particles) ``traj`` was recorded from.
        patch_names: (P,) patch names of the mesh, in patch-index order.
    Returns:
        the path written.
    """
    path = Path(path)
    if traj.k == 0:
        raise ValueError("the trajectory holds no output yet: record() at least once")
    counts, times, r, v = all_track_points(traj)
    p = traj.index
    v32 = v.astype(np.float32)
    write_polydata(
        path, r.astype(np.float32), line_counts=counts,
        point_data={"time": times, "velocity": v32, "speed": np.linalg.norm(v32, axis=1)},
        cell_data={"id": particles.id[p].astype(np.int64),
                   "fate": particles.fate[p].astype(np.int32),
                   "patch": particles.patch[p].astype(np.int32),
                   "diameter": 2.0 * particles.a[p],
                   "t_fate": particles.t_fate[p].astype(np.float64)},
        field_strings={"patch_names": list(patch_names) or [""],
                       "fate_names": [FATE_NAMES[i] for i in sorted(FATE_NAMES)]})
    return path


def write_positions_frame(path: str | Path, r: np.ndarray, ids: np.ndarray, v: np.ndarray,
                          diameter: np.ndarray, fate: np.ndarray) -> Path:
    """Write one point cloud ``.vtp`` (one vertex per particle), atomically; uncompressed:
    one is written at every output time.  Points float64; velocity, speed, diameter
    float32; fate int8.

    Args:
        path: output file.
        r: (M, 3) positions [m]; v: (M, 3) velocities [m/s]; ids: (M,) particle ids;
        diameter: (M,) [m]; fate: (M,) ACTIVE / DEPOSITED / ESCAPED.
    Point data: ``id``, ``velocity`` (3), ``speed``, ``diameter``, ``fate``.
    """
    r = np.asarray(r, dtype=np.float64).reshape(-1, 3)
    v = np.nan_to_num(np.asarray(v, dtype=np.float32).reshape(-1, 3))
    return write_polydata(path, r, verts=True, point_data={
        "id": np.asarray(ids, dtype=np.int64), "velocity": v,
        "speed": np.linalg.norm(v, axis=1), "diameter": np.asarray(diameter, np.float32),
        "fate": np.asarray(fate, dtype=np.int8)})


def write_pvd(path: str | Path, entries: Sequence[tuple[float, str | Path]]) -> Path:
    """Write a ParaView collection ``.pvd`` of (time [s], file) pairs, atomically.

    Each file is written relative to the ``.pvd``'s folder (whatever the current working
    directory is and whether the paths given are absolute or relative to it), so the
    collection opens from anywhere and moves with its folder.
    """
    from .atomic import write_text

    path = Path(path)
    base = path.parent.resolve()
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    for t, f in entries:
        f = Path(os.path.relpath(Path(f).resolve(), base))
        lines.append(f'    <DataSet timestep="{float(t):.17g}" group="" part="0" '
                     f"file={quoteattr(f.as_posix())}/>")
    lines += ["  </Collection>", "</VTKFile>", ""]
    return write_text(path, "\n".join(lines))


def write_positions_series(dir: str | Path, traj: Trajectory, particles: ParticleSet
                           ) -> Path:
    """Write the tracked particles' positions at every recorded output time.

    Writes ``dir/positions/positions_NNNN.vtp`` (one point cloud per output time: active
    particles where they were, the others at rest at their fate point; point data ``id``,
    ``velocity`` [m/s], ``speed``, ``diameter`` [m], ``fate``) and ``dir/positions.pvd``
    (timestep = time [s]) to animate in ParaView.  Returns the ``.pvd`` path.
    """
    dir = Path(dir)
    frames = dir / "positions"
    p = traj.index
    diameter = 2.0 * particles.a[p]
    entries = []
    for k in range(traj.k):
        v = traj.v[k].astype(np.float64)
        v[traj.fate[k] != ACTIVE] = 0.0  # deposited / escaped: at rest at the fate point
        f = write_positions_frame(frames / f"positions_{k:04d}.vtp", positions_at(traj, k),
                                  traj.ids, v, diameter, traj.fate[k])
        entries.append((float(traj.times[k]), f))
    return write_pvd(dir / "positions.pvd", entries)
