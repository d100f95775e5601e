"""HDF5 output: tracks, per-particle results and the full final state (for a restart).

Layout (units in each dataset's ``units`` attribute)::

    /time               (K,)      output times [s]
    /r, /v              (K, M, 3) float32 positions [m], velocities [m/s] of tracked particles
    /fate               (K, M)    int8 fate at each output time
    /index              (M,)      tracked particles' indices into /particles and /state
    /particles/id, a, rho, m, fate, patch, t_inject, t_fate   (N,)
    /particles/final_r  (N, 3)    final position (the fate point of a particle with a fate) [m]
    /patch_names        (P,)      patch names (index = /particles/patch)
    /state/<field>      every ParticleSet field, exactly (read back with ``read_state``)
    attributes of /: format, format_version, fate_names, meta (JSON) and each scalar of meta

All datasets with data are chunked and gzip-compressed.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from ..particles import FATE_NAMES, ParticleSet
from .summary import json_default
from .trajectory import Trajectory

FORMAT = "cfpd_foam"
FORMAT_VERSION = 1
_RESERVED_ATTRS = ("format", "format_version", "fate_names", "meta")

STATE_UNITS = {
    "id": "1", "r": "m", "v": "m/s", "omega": "rad/s", "q": "1", "a": "m", "rho": "kg/m^3",
    "m": "kg", "inertia": "kg m^2", "cell": "1", "fate": "1", "patch": "1", "t_inject": "s",
    "t_fate": "s", "rng": "1",
}


def _dataset(group, name: str, data: np.ndarray, units: str, doc: str = ""):
    data = np.asarray(data)
    opts: dict[str, Any] = {}
    if data.size and data.ndim:
        opts = {"chunks": True, "compression": "gzip", "compression_opts": 4, "shuffle": True}
    ds = group.create_dataset(name, data=data, **opts)
    ds.attrs["units"] = units
    if doc:
        ds.attrs["description"] = doc
    return ds


def _final_r(traj: Trajectory | None, particles: ParticleSet) -> np.ndarray:
    r = particles.r.copy()
    if traj is not None:
        ok = ~np.isnan(traj.final_t)
        r[traj.index[ok]] = traj.final_r[ok]
    return r


def write_hdf5(path: str | Path, traj: Trajectory, particles: ParticleSet,
               meta: Mapping[str, Any], patch_names: Sequence[str] | None = None) -> Path:
    """Write tracks, per-particle results and the final state to an HDF5 file.

    Args:
        path: output file (``.h5``); overwritten if it exists.
        traj: recorded tracks (K = ``traj.k`` outputs of M tracked particles are written).
        particles: the final ParticleSet (N particles).
        meta: JSON-able run metadata (settings, versions, timings); stored as the JSON
            attribute ``meta`` and, for scalar values, as attributes of the same name.
        patch_names: (P,) the mesh's patch names, index = ``particles.patch``.
    Returns:
        the path written.
    """
    import h5py

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    k = traj.k
    with h5py.File(path, "w") as f:
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["fate_names"] = json.dumps({str(i): n for i, n in FATE_NAMES.items()})
        f.attrs["meta"] = json.dumps(dict(meta), default=json_default)
        for key, val in meta.items():
            if key in _RESERVED_ATTRS:
                continue
            if isinstance(val, (str, bool, int, float, np.integer, np.floating, np.bool_)):
                f.attrs[str(key)] = val
        _dataset(f, "time", traj.times[:k], "s", "output times")
        _dataset(f, "r", traj.r[:k], "m", "positions of the tracked particles (K, M, 3)")
        _dataset(f, "v", traj.v[:k], "m/s", "velocities of the tracked particles (K, M, 3)")
        _dataset(f, "fate", traj.fate[:k], "1", "fate at each output time (K, M)")
        _dataset(f, "index", traj.index, "1", "indices of the tracked particles in /particles")
        _dataset(f, "track_final_t", traj.final_t, "s", "fate time of the tracked particles")
        _dataset(f, "track_final_r", traj.final_r, "m", "fate point of the tracked particles")
        g = f.create_group("particles")
        for name in ("id", "a", "rho", "m", "fate", "patch", "t_inject", "t_fate"):
            _dataset(g, name, getattr(particles, name), STATE_UNITS[name])
        _dataset(g, "final_r", _final_r(traj, particles), "m",
                 "final position; for a particle with a fate, its fate point")
        names = list(patch_names) if patch_names is not None else []
        f.create_dataset("patch_names", data=np.array(names, dtype=h5py.string_dtype()))
        s = f.create_group("state")
        s.attrs["description"] = "the full final ParticleSet, for a restart (read_state)"
        for fld in fields(ParticleSet):
            _dataset(s, fld.name, getattr(particles, fld.name), STATE_UNITS.get(fld.name, ""))
    return path


def read_state(path: str | Path) -> ParticleSet:
    """Read the final ParticleSet stored under ``/state`` by ``write_hdf5`` (bit-exact)."""
    import h5py

    path = Path(path)
    with h5py.File(path, "r") as f:
        if "state" not in f:
            raise ValueError(f"{path}: no /state group; not a cfpd_foam output file")
        s = f["state"]
        missing = [fld.name for fld in fields(ParticleSet) if fld.name not in s]
        if missing:
            raise ValueError(f"{path}: /state lacks {', '.join(missing)}")
        return ParticleSet(**{fld.name: s[fld.name][()] for fld in fields(ParticleSet)})


def read_meta(path: str | Path) -> dict[str, Any]:
    """The ``meta`` dict stored by ``write_hdf5``."""
    import h5py

    with h5py.File(Path(path), "r") as f:
        return json.loads(f.attrs["meta"])
