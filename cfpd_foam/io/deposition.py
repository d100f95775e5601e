"""Deposition maps: where on the walls the particles landed.

The engine records, for a deposited particle, its patch, its final centre (on the face for
a centre crossing, within one radius of the wall for a surface contact) and the tet
holding it, not the face.  ``deposition_faces`` assigns the nearest boundary face *of
that patch* with the mesh's own wall search (``mesh.wall_candidates`` +
``mesh.wall_distance``, Eqs. 37-40 to the closest point of the triangle); a particle the
per-tet lists miss (none in the bundled cases) is matched against every face of its patch
by the same search.

``deposition_map`` counts the particles per face and gives the flux per area and time,
``write_deposition_vtp`` writes the wall patches for ParaView, and ``flow_axis`` +
``axial_profile`` + ``write_axial_csv`` give deposition against the main flow axis.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..mesh import TetMesh, wall_candidates, wall_distance
from ..particles import DEPOSITED
from ..patches import ZERO_FLUX_TOL, inflow_patches, patch_fluxes
from .run_reader import ParticleTable

log = logging.getLogger(__name__)

AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


@dataclass
class DepositionMap:
    """Deposited particles per wall face (F faces of the mapped patches).

    Attributes:
        faces: (F,) boundary-face indices into the TetMesh (``bfaces``, ``bface_xyz``).
        patch: (F,) int32 patch index of each face.
        area: (F,) face area [m^2]; centroid: (F, 3) [m].
        count: (F,) int64 particles deposited on the face.
        flux: (F,) count / area / duration [particles m^-2 s^-1].
        fraction_per_area: (F,) count / injected / area [m^-2].
        duration: time over which the particles were released and tracked [s].
        n_injected: particles injected; n_unmatched: deposited particles the per-tet wall
            lists missed (matched against their whole patch instead).
        patch_names: the mesh's patch names.
    """

    faces: np.ndarray
    patch: np.ndarray
    area: np.ndarray
    centroid: np.ndarray
    count: np.ndarray
    flux: np.ndarray
    fraction_per_area: np.ndarray
    duration: float
    n_injected: int
    n_unmatched: int
    patch_names: list

    def patch_counts(self) -> dict[str, int]:
        """Deposited particles per mapped patch (every mapped patch listed)."""
        tot = np.bincount(self.patch, weights=self.count, minlength=len(self.patch_names))
        return {self.patch_names[p]: int(tot[p]) for p in np.unique(self.patch)}


def face_areas(mesh: TetMesh, faces: np.ndarray) -> np.ndarray:
    """(F,) areas [m^2] of boundary faces ``faces`` of ``mesh``."""
    x = mesh.bface_xyz[faces].reshape(-1, 3, 3)
    return 0.5 * np.linalg.norm(np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), axis=1)


def deposition_faces(mesh: TetMesh, patch: np.ndarray, cell: np.ndarray, r: np.ndarray,
                     a: np.ndarray) -> tuple[np.ndarray, int]:
    """The boundary face each deposited particle landed on.

    Args:
        mesh: the run's TetMesh.
        patch: (N,) patch index of each deposited particle; cell: (N,) its final tet;
        r: (N, 3) its final centre [m]; a: (N,) its radius [m].
    Returns:
        (faces (N,) int64 boundary-face index, the nearest face of the particle's patch;
        number of particles the per-tet wall lists missed, matched over their whole patch).
    """
    n = patch.shape[0]
    out = np.full(n, -1, dtype=np.int64)
    n_miss = 0
    if n == 0:
        return out, 0
    h = float(np.cbrt(mesh.volume.mean()))
    cell = np.asarray(cell, np.int64)
    r = np.ascontiguousarray(r, np.float64)
    for p in np.unique(patch):
        sel = np.flatnonzero(patch == p)
        mask = np.zeros(len(mesh.patch_names), dtype=bool)
        mask[p] = True
        reach = float(a[sel].max()) + 1e-3 * h
        ok = (cell[sel] >= 0) & (cell[sel] < mesh.n_tets)
        d = np.full(sel.size, np.inf)
        f = np.full(sel.size, -1, dtype=np.int64)
        if ok.any():
            ptr, idx = wall_candidates(mesh, mask, reach)
            d[ok], f[ok], _, _ = wall_distance(mesh, ptr, idx, cell[sel][ok], r[sel][ok])
        miss = (f < 0) | (d > a[sel] + 1e-3 * h)
        if miss.any():
            # one pseudo-tet listing every face of the patch: the same exact search
            pf = np.flatnonzero(mesh.bface_patch == p).astype(np.int64)
            ptr1 = np.array([0, pf.size], dtype=np.int64)
            k = np.flatnonzero(miss)
            _, f[k], _, _ = wall_distance(mesh, ptr1, pf, np.zeros(k.size, np.int64),
                                          r[sel][k])
            n_miss += int(k.size)
        out[sel] = f
    if n_miss:
        log.info("%d deposited particles were matched to their face over the whole patch",
                 n_miss)
    return out, n_miss


def map_patches(mesh: TetMesh, particles: ParticleTable) -> list[int]:
    """Patches of the map: every patch of polyMesh type ``wall`` and every patch that
    collected particles, in patch order."""
    dep = np.unique(particles.patch[particles.fate == DEPOSITED])
    return sorted({i for i, t in enumerate(mesh.patch_types) if t == "wall"}
                  | {int(p) for p in dep})


def deposition_map(mesh: TetMesh, particles: ParticleTable, duration: float,
                   patches: Sequence[int] | None = None) -> DepositionMap:
    """Count the deposited particles per wall face.

    Args:
        mesh: the run's TetMesh (the same mesh the run used: face indices refer to it).
        particles: the run's per-particle results.
        duration: release-to-end time of the run [s] (> 0), for the flux per time.
        patches: patch indices to map (default ``map_patches``); every patch holding a
            deposit must be among them.
    """
    if len(particles.patch_names) != len(mesh.patch_names) or \
            list(particles.patch_names) != list(mesh.patch_names):
        raise ValueError(f"the run's patches {particles.patch_names} are not the mesh's "
                         f"{mesh.patch_names}: the case's mesh changed after the run")
    pl = list(map_patches(mesh, particles) if patches is None else patches)
    faces = np.flatnonzero(np.isin(mesh.bface_patch, pl)).astype(np.int64)
    dep = np.flatnonzero(particles.fate == DEPOSITED)
    if not set(np.unique(particles.patch[dep]).tolist()) <= set(pl):
        raise ValueError("some particles deposited on patches outside the map")
    f_dep, n_miss = deposition_faces(mesh, particles.patch[dep], particles.cell[dep],
                                     particles.r[dep], particles.a[dep])
    pos = np.full(mesh.bface_patch.shape[0], -1, dtype=np.int64)
    pos[faces] = np.arange(faces.size)
    count = np.bincount(pos[f_dep], minlength=faces.size).astype(np.int64)
    area = face_areas(mesh, faces)
    duration = float(duration)
    n_inj = particles.n
    return DepositionMap(
        faces=faces, patch=mesh.bface_patch[faces].astype(np.int32), area=area,
        centroid=mesh.bface_xyz[faces].reshape(-1, 3, 3).mean(axis=1), count=count,
        flux=count / area / duration if duration > 0 else np.full(faces.size, np.nan),
        fraction_per_area=count / area / n_inj if n_inj else np.zeros(faces.size),
        duration=duration, n_injected=n_inj, n_unmatched=n_miss,
        patch_names=list(mesh.patch_names))


def write_deposition_vtp(path: str | Path, mesh: TetMesh, dmap: DepositionMap) -> Path:
    """Write the mapped wall faces as triangles (VTK XML PolyData).

    Cell data: ``patch`` (index), ``count``, ``area`` [m^2], ``flux`` [m^-2 s^-1],
    ``fraction_per_area`` [m^-2]; field data ``patch_names``, ``duration_s``,
    ``injected``.  Colour by ``flux`` in ParaView to see where the particles landed.
    """
    import pyvista as pv

    from .atomic import atomic_path

    path = Path(path)
    tri = mesh.bfaces[dmap.faces]
    used, inv = np.unique(tri, return_inverse=True)
    cells = np.hstack([np.full((tri.shape[0], 1), 3), inv.reshape(-1, 3)]).astype(np.int64)
    surf = pv.PolyData(mesh.points[used], faces=cells.ravel()) if tri.size else pv.PolyData()
    if tri.size:
        surf.cell_data["patch"] = dmap.patch
        surf.cell_data["count"] = dmap.count
        surf.cell_data["area"] = dmap.area
        surf.cell_data["flux"] = dmap.flux
        surf.cell_data["fraction_per_area"] = dmap.fraction_per_area
    surf.field_data["patch_names"] = np.array(dmap.patch_names or [""], dtype=str)
    surf.field_data["duration_s"] = np.array([dmap.duration])
    surf.field_data["injected"] = np.array([dmap.n_injected])
    with atomic_path(path) as tmp:   # pyvista's writer: the map has polygons
        surf.save(tmp, binary=True)
    return path


def _patch_centroid(mesh: TetMesh, patches: np.ndarray) -> np.ndarray:
    faces = np.flatnonzero(np.isin(mesh.bface_patch, patches))
    w = face_areas(mesh, faces)
    c = mesh.bface_xyz[faces].reshape(-1, 3, 3).mean(axis=1)
    return (w[:, None] * c).sum(axis=0) / w.sum()


def parse_axis(text: str) -> np.ndarray:
    """An axis from the command line: ``x``, ``y``, ``z`` or three numbers ``"ax ay az"``
    (commas or brackets allowed).  Returns the (3,) unit vector; ValueError otherwise."""
    t = text.strip().lower()
    if t in AXES:
        return np.array(AXES[t])
    try:
        v = np.array([float(s) for s in t.strip("()[]").replace(",", " ").split()])
    except ValueError:
        v = np.zeros(0)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or np.linalg.norm(v) == 0:
        raise ValueError(f"axis {text!r}: expected x, y, z or three numbers 'ax ay az' "
                         "(not all zero), e.g. --axis x or --axis '1 0 0'")
    return v / np.linalg.norm(v)


def _unit(v: np.ndarray) -> np.ndarray:
    """v / |v| with components below 1e-12 set to zero (an axis along x reads (1, 0, 0))."""
    u = np.asarray(v, dtype=np.float64) / np.linalg.norm(v)
    u[np.abs(u) < 1e-12] = 0.0
    return u / np.linalg.norm(u)


def flow_axis(mesh: TetMesh, U_vert: np.ndarray | None, axis: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, str]:
    """The main flow axis of a case.

    Default: from the area-weighted centroid of the inflow patches to that of the outflow
    patches (net flux through the patch, ``patches.patch_fluxes``); if the case has no
    inflow or no outflow, the longest side of the bounding box.  A given ``axis`` (3,)
    sets the direction; the origin is then the inflow centroid (or the box's corner).

    Returns:
        (origin (3,) [m], unit direction (3,), a sentence saying how it was chosen).
    """
    q = patch_fluxes(mesh, U_vert) if U_vert is not None else np.zeros(len(mesh.patch_names))
    lo = mesh.points.min(axis=0)
    names = mesh.patch_names
    o, e, how = _flow_axis(mesh, q, axis, lo, names)
    o[np.abs(o) < 1e-12 * float(np.ptp(mesh.points, axis=0).max())] = 0.0  # round-off
    return o, e, how


def _flow_axis(mesh: TetMesh, q: np.ndarray, axis: np.ndarray | None, lo: np.ndarray,
               names: list) -> tuple[np.ndarray, np.ndarray, str]:
    inflow = np.flatnonzero(inflow_patches(q))
    thr = 0.5 * float(np.abs(q).sum())
    outflow = np.flatnonzero(q > ZERO_FLUX_TOL * thr) if thr > 0 else np.zeros(0, int)
    if inflow.size and outflow.size:
        c_in, c_out = _patch_centroid(mesh, inflow), _patch_centroid(mesh, outflow)
        span = c_out - c_in
        if axis is None and np.linalg.norm(span) > 0:
            how = (f"from the inflow patch centroid ({', '.join(names[i] for i in inflow)}) "
                   f"to the outflow one ({', '.join(names[i] for i in outflow)})")
            return c_in, _unit(span), how
        origin = c_in
    else:
        origin = lo.copy()
    if axis is not None:
        return origin, _unit(axis), "as given"
    k = int(np.argmax(mesh.points.max(axis=0) - lo))
    e = np.zeros(3)
    e[k] = 1.0
    return lo.copy(), e, (f"the longest side of the bounding box ({'xyz'[k]}; no "
                          "inflow/outflow pair)")


@dataclass
class AxialProfile:
    """Deposition against the axial coordinate s = (x - origin) . e, binned by face centroid.

    Attributes:
        edges: (B+1,) bin edges of s [m]; patches: the names of the rows (mapped patches,
            then ``all``); count, area: (len(patches), B) particles and wall area [m^2] per
            bin; flux: count / area / duration [m^-2 s^-1]; fraction: count / injected;
        fraction_per_area: fraction / area [m^-2]; origin, direction: the axis.
    """

    edges: np.ndarray
    patches: list
    count: np.ndarray
    area: np.ndarray
    flux: np.ndarray
    fraction: np.ndarray
    fraction_per_area: np.ndarray
    origin: np.ndarray
    direction: np.ndarray


def axial_profile(mesh: TetMesh, dmap: DepositionMap, origin: np.ndarray,
                  direction: np.ndarray, bins: int = 40) -> AxialProfile:
    """Bin a deposition map along an axis: each face counts in the bin of its centroid.

    Args:
        origin: (3,) [m] and direction (3,) unit vector of the axis (``flow_axis``).
        bins: number of equal bins spanning the mapped faces' vertices along the axis.
    """
    if bins < 1:
        raise ValueError(f"bins {bins}: expected at least 1")
    e = np.asarray(direction, dtype=np.float64)
    o = np.asarray(origin, dtype=np.float64)
    sv = (mesh.bface_xyz[dmap.faces].reshape(-1, 3) - o) @ e
    lo, hi = (float(sv.min()), float(sv.max())) if sv.size else (0.0, 1.0)
    if hi <= lo:
        hi = lo + 1.0
    edges = np.linspace(lo, hi, bins + 1)
    s = (dmap.centroid - o) @ e
    b = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, bins - 1)
    pids = sorted(set(dmap.patch.tolist()))
    rows = [dmap.patch == p for p in pids] + [np.ones(dmap.patch.shape, bool)]
    count = np.array([np.bincount(b[m], weights=dmap.count[m], minlength=bins) for m in rows])
    area = np.array([np.bincount(b[m], weights=dmap.area[m], minlength=bins) for m in rows])
    with np.errstate(invalid="ignore", divide="ignore"):
        per_area = np.where(area > 0, count / area, np.nan)
    n = max(dmap.n_injected, 1)
    dur = dmap.duration if dmap.duration > 0 else np.nan
    return AxialProfile(edges=edges, patches=[dmap.patch_names[p] for p in pids] + ["all"],
                        count=count.astype(np.int64), area=area, flux=per_area / dur,
                        fraction=count / n, fraction_per_area=per_area / n, origin=o,
                        direction=e)


def write_axial_csv(path: str | Path, prof: AxialProfile, how: str = "") -> Path:
    """Write an ``AxialProfile`` as CSV, one row per patch and bin (``all`` = every mapped
    patch), after one ``#`` comment line naming the axis.

    Columns: patch, bin, s_lo_m, s_hi_m, s_mid_m, count, area_m2, flux_per_m2_s,
    fraction_of_injected, fraction_per_m2 (empty where a bin has no wall area).
    """
    path = Path(path)
    o, e = prof.origin, prof.direction
    lines = [f"# s = (x - origin) . e; origin ({o[0]:.6g} {o[1]:.6g} {o[2]:.6g}) m, "
             f"e ({e[0]:.6g} {e[1]:.6g} {e[2]:.6g}){'; ' + how if how else ''}",
             "patch,bin,s_lo_m,s_hi_m,s_mid_m,count,area_m2,flux_per_m2_s,"
             "fraction_of_injected,fraction_per_m2"]

    def num(x: float) -> str:
        return "" if not np.isfinite(x) else f"{x:.9g}"

    for i, name in enumerate(prof.patches):
        for j in range(prof.edges.size - 1):
            lo, hi = prof.edges[j], prof.edges[j + 1]
            lines.append(",".join([
                name, str(j), num(lo), num(hi), num(0.5 * (lo + hi)), str(prof.count[i, j]),
                num(prof.area[i, j]), num(prof.flux[i, j]), num(prof.fraction[i, j]),
                num(prof.fraction_per_area[i, j])]))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path
