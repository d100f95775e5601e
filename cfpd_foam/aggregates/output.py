"""Output of an aggregate run: tracks with orientation in VTK and HDF5, members as spheres.

Files (in the run folder):

- ``aggregate_tracks.vtp``: one PolyLine per aggregate (its centre of mobility); point
  data ``time`` [s] and ``orientation`` (w, x, y, z) unit quaternion (body -> lab); cell
  data ``id``, ``fate`` (0 active, 1 deposited, 2 escaped, 3 invalid), ``patch`` (-1
  none), ``members``, ``t_fate`` [s];
- ``members.pvd`` + ``members/members_NNNN.vtp``: the members (of every aggregate, or of
  at most ``output.maxTrackParticles`` evenly spaced ones) at every output time as
  points with point data ``radius`` and ``diameter`` [m] and ``aggregate`` (its id):
  in ParaView, Glyph filter, glyph type Sphere, scale array ``diameter``, scale factor
  1 (the sphere source has radius 0.5) -- or ``radius`` with factor 2;
- ``aggregates.h5``: H5MD 1.1 layout: ``/h5md`` (creator), ``/particles/aggregates/
  {position,orientation}/{step,time,value}`` (float64, (T, A, 3) and (T, A, 4)),
  ``/particles/aggregates/{id,fate,patch,t_fate,members}``, ``/particles/members/
  position/{step,time,value}`` ((T, M, 3)), ``/particles/members/{radius,aggregate,
  offset}`` (body-frame offsets (M, 3) [m] from the centre of mobility), and
  ``/parameters/cfpd_aggregates`` (patch names, settings as JSON).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..io.atomic import atomic_path
from ..io.vtk import write_pvd
from ..io.vtkxml import write_polydata


class Frames:
    """The output frames of a run, kept in memory: times (T,), centres (T, A, 3),
    orientations (T, A, 4), members (T, M, 3)."""

    def __init__(self) -> None:
        self.steps: list[int] = []
        self.times: list[float] = []
        self.x: list[np.ndarray] = []
        self.q: list[np.ndarray] = []
        self.members: list[np.ndarray] = []

    def add(self, step: int, t: float, x: np.ndarray, q: np.ndarray, members: np.ndarray
            ) -> None:
        """Record one output (copies)."""
        self.steps.append(int(step))
        self.times.append(float(t))
        self.x.append(x.copy())
        self.q.append(q.copy())
        self.members.append(members.copy())


def _track_arrays(frames: Frames, fate_step: np.ndarray) -> tuple[np.ndarray, ...]:
    """Polylines up to each aggregate's fate: points, counts, time, orientation."""
    x = np.stack(frames.x)
    q = np.stack(frames.q)
    t = np.asarray(frames.times)
    na = x.shape[1]
    pts, qq, tt, counts = [], [], [], []
    for k in range(na):
        last = int(fate_step[k])
        pts.append(x[: last + 1, k])
        qq.append(q[: last + 1, k])
        tt.append(t[: last + 1])
        counts.append(last + 1)
    return (np.concatenate(pts), np.asarray(counts), np.concatenate(tt), np.concatenate(qq))


def write_outputs(folder: Path, frames: Frames, *, ids: np.ndarray, fate: np.ndarray,
                  patch: np.ndarray, t_fate: np.ndarray, ptr: np.ndarray, radii: np.ndarray,
                  offsets: np.ndarray, member_index: np.ndarray, patch_names: list[str],
                  settings: dict[str, Any]) -> list[Path]:
    """Write the files of the module docstring into ``folder``; returns their paths.
    member_index (K,): the member rows recorded in ``frames.members`` (all members, or
    those of the tracked aggregates)."""
    folder = Path(folder)
    t = np.asarray(frames.times)
    # the last frame at or before each aggregate's fate (all frames for active ones)
    fate_step = np.where(fate == 0, len(t) - 1,
                         np.clip(np.searchsorted(t, t_fate, side="left"), 0, len(t) - 1))
    pts, counts, tt, qq = _track_arrays(frames, fate_step)
    sizes = np.diff(ptr)
    out = [write_polydata(folder / "aggregate_tracks.vtp", pts, line_counts=counts,
                          point_data={"time": tt, "orientation": qq},
                          cell_data={"id": ids.astype(np.int64), "fate": fate.astype(np.int32),
                                     "patch": patch.astype(np.int32),
                                     "members": sizes.astype(np.int32), "t_fate": t_fate},
                          field_strings={"patch_names": patch_names})]
    mdir = folder / "members"
    mdir.mkdir(exist_ok=True)
    agg_of = np.repeat(ids.astype(np.int64), sizes)[member_index]
    radii = radii[member_index]
    offsets = offsets[member_index]
    entries = []
    for k, (tk, mem) in enumerate(zip(frames.times, frames.members, strict=True)):
        p = write_polydata(mdir / f"members_{k:04d}.vtp", mem, verts=True,
                           point_data={"radius": radii, "diameter": 2.0 * radii,
                                       "aggregate": agg_of})
        entries.append((tk, p))
    out.append(write_pvd(folder / "members.pvd", entries))
    out.append(_write_h5(folder / "aggregates.h5", frames, ids, fate, patch, t_fate, ptr,
                         radii, offsets, agg_of, patch_names, settings))
    return out


def _write_h5(path: Path, frames: Frames, ids, fate, patch, t_fate, ptr, radii, offsets,
              agg_of, patch_names, settings) -> Path:
    import h5py

    from .. import __version__ as version

    steps = np.asarray(frames.steps, np.int64)
    times = np.asarray(frames.times)
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        h = f.create_group("h5md")
        h.attrs["version"] = np.array([1, 1])
        h.create_group("creator").attrs.update({"name": "cfpd_foam.aggregates",
                                                "version": str(version)})
        h.create_group("author").attrs["name"] = "cfpd_foam"
        agg = f.create_group("particles/aggregates")
        for name, data in (("position", np.stack(frames.x)),
                           ("orientation", np.stack(frames.q))):
            g = agg.create_group(name)
            g.create_dataset("step", data=steps)
            g.create_dataset("time", data=times)
            g.create_dataset("value", data=data, compression="gzip", compression_opts=1)
        agg.create_dataset("id", data=ids.astype(np.int64))
        agg.create_dataset("fate", data=fate.astype(np.int8))
        agg.create_dataset("patch", data=patch.astype(np.int32))
        agg.create_dataset("t_fate", data=t_fate)
        agg.create_dataset("members", data=np.diff(ptr).astype(np.int64))
        mem = f.create_group("particles/members")
        g = mem.create_group("position")
        g.create_dataset("step", data=steps)
        g.create_dataset("time", data=times)
        g.create_dataset("value", data=np.stack(frames.members), compression="gzip",
                         compression_opts=1)
        mem.create_dataset("radius", data=radii)
        mem.create_dataset("aggregate", data=agg_of)
        mem.create_dataset("offset", data=offsets)
        par = f.create_group("parameters/cfpd_aggregates")
        par.attrs["patch_names"] = json.dumps(list(patch_names))
        par.attrs["settings"] = json.dumps(settings, default=str)
    return path


def write_summary(path: Path, summary: dict[str, Any]) -> Path:
    """summary.json, atomically."""
    from ..io.atomic import write_text

    return write_text(path, json.dumps(summary, indent=2, default=float) + "\n")
