"""VTK output for ParaView: tracks as polylines, positions as a time series of point clouds.

Files are VTK XML PolyData (``.vtp``), binary, appended, with 64-bit headers (tracks
zlib-compressed, the per-output position frames not); the series is indexed by a
ParaView ``.pvd`` collection (timestep = time [s]).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ..particles import ACTIVE, FATE_NAMES, ParticleSet
from .trajectory import Trajectory, all_track_points, positions_at


def _write_vtp(path: Path, mesh, compress: bool = True) -> None:
    """Write a pyvista/VTK PolyData as binary appended XML (zlib level 1 if ``compress``),
    atomically."""
    import vtk

    from .atomic import atomic_path

    with atomic_path(path) as tmp:
        w = vtk.vtkXMLPolyDataWriter()
        w.SetFileName(str(tmp))
        w.SetInputData(mesh)
        w.SetDataModeToAppended()
        w.EncodeAppendedDataOff()
        if compress:
            w.SetCompressorTypeToZLib()
            w.SetCompressionLevel(1)
        else:
            w.SetCompressorTypeToNone()
        w.SetHeaderTypeToUInt64()
        if w.Write() != 1 or not tmp.is_file():
            raise OSError(f"{path}: VTK could not write this file (disk full or not "
                          "writable?)")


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
    import pyvista as pv

    path = Path(path)
    if traj.k == 0:
        raise ValueError("the trajectory holds no output yet: record() at least once")
    counts, times, r, v = all_track_points(traj)
    mesh = pv.PolyData(r, lines=_lines_connectivity(counts)) if r.size else pv.PolyData()
    p = traj.index
    if r.size:
        mesh.point_data["time"] = times
        mesh.point_data["velocity"] = v
        mesh.point_data["speed"] = np.linalg.norm(v, axis=1)
        mesh.cell_data["id"] = particles.id[p].astype(np.int64)
        mesh.cell_data["fate"] = particles.fate[p].astype(np.int32)
        mesh.cell_data["patch"] = particles.patch[p].astype(np.int32)
        mesh.cell_data["diameter"] = 2.0 * particles.a[p]
        mesh.cell_data["t_fate"] = particles.t_fate[p].astype(np.float64)
    mesh.field_data["patch_names"] = np.array(list(patch_names) or [""], dtype=str)
    mesh.field_data["fate_names"] = np.array([FATE_NAMES[i] for i in sorted(FATE_NAMES)])
    path.parent.mkdir(parents=True, exist_ok=True)
    _write_vtp(path, mesh)
    return path


def write_positions_frame(path: str | Path, r: np.ndarray, ids: np.ndarray, v: np.ndarray,
                          diameter: np.ndarray, fate: np.ndarray) -> Path:
    """Write one point cloud ``.vtp`` (one vertex per particle), uncompressed: one is
    written at every output time, and zlib would make it ten times slower.

    Args:
        path: output file.
        r: (M, 3) positions [m]; v: (M, 3) velocities [m/s]; ids: (M,) particle ids;
        diameter: (M,) [m]; fate: (M,) ACTIVE / DEPOSITED / ESCAPED.
    Point data: ``id``, ``velocity`` (3), ``speed``, ``diameter``, ``fate``.
    """
    import pyvista as pv

    path = Path(path)
    r = np.asarray(r, dtype=np.float64).reshape(-1, 3)
    mesh = pv.PolyData(r) if r.size else pv.PolyData()
    if r.size:
        v = np.nan_to_num(np.asarray(v, dtype=np.float64).reshape(-1, 3))
        mesh.point_data["id"] = np.asarray(ids, dtype=np.int64)
        mesh.point_data["velocity"] = v
        mesh.point_data["speed"] = np.linalg.norm(v, axis=1)
        mesh.point_data["diameter"] = np.asarray(diameter, dtype=np.float64)
        mesh.point_data["fate"] = np.asarray(fate, dtype=np.int32)
    path.parent.mkdir(parents=True, exist_ok=True)
    _write_vtp(path, mesh, compress=False)
    return path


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
