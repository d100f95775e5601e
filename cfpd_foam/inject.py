"""Injection positions: flux-weighted on a patch, uniform in a box, or from a file.

Every requested position is located in the mesh.  Random positions that fall outside
the mesh or closer than the particle radius to a wall are redrawn, and how many were
redrawn is reported; positions from a file are never moved or redrawn: those outside
or too close to a wall are rejected and reported (count and list), never silently
dropped.
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .config import TRACK_PROPERTIES, TrackConfig
from .mesh import TetMesh, locate, wall_distance
from .patches import face_inflow
from .settings_types import ConfigError


class InjectionError(Exception):
    """Injection cannot produce the requested particles; the message says why."""


@dataclass
class InjectionResult:
    """Positions and their tets, with the bookkeeping of what was redrawn or rejected.

    Attributes:
        r: (N, 3) positions [m]; cell: (N,) tets; a: (N,) radii [m] of the accepted ones.
        index: (N,) index of each accepted position in the request (file order).
        requested: positions asked for.
        redrawn_outside / redrawn_near_wall: random draws replaced (patch, box).
        rejected_outside / rejected_near_wall: file positions not injected, and
        ``rejected_positions`` (M, 3) [m] with ``rejected_reason`` (M,) strings.
    """

    r: np.ndarray
    cell: np.ndarray
    a: np.ndarray
    index: np.ndarray
    requested: int
    redrawn_outside: int = 0
    redrawn_near_wall: int = 0
    rejected_outside: int = 0
    rejected_near_wall: int = 0
    rejected_positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    rejected_reason: list = field(default_factory=list)

    def report(self) -> dict:
        """JSON-able counts for the run summary."""
        return {
            "requested": self.requested,
            "injected": int(self.r.shape[0]),
            "redrawn_outside_mesh": self.redrawn_outside,
            "redrawn_closer_than_radius_to_wall": self.redrawn_near_wall,
            "rejected_outside_mesh": self.rejected_outside,
            "rejected_closer_than_radius_to_wall": self.rejected_near_wall,
        }


def _check(mesh, pts, a, wall_ptr, wall_idx, tree):
    cells = locate(mesh, pts, tree)
    inside = cells >= 0
    ok_wall = np.ones(len(pts), dtype=bool)
    if wall_ptr is not None and np.any(a > 0):
        idx = np.flatnonzero(inside)
        d, _, _, _ = wall_distance(mesh, wall_ptr, wall_idx, cells[idx], pts[idx])
        ok_wall[idx] = d > a[idx]
    return cells, inside, ok_wall


def patch_faces_flux(mesh: TetMesh, U_vert: np.ndarray, patch: int
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Faces of a patch and the volume flux into the domain through each [m^3/s].

    With U linear over each triangle, the flux is area * (mean vertex U) . n_in
    (``patches.face_inflow``); outflow faces get zero weight.
    """
    faces = np.flatnonzero(mesh.bface_patch == patch)
    return faces, np.maximum(face_inflow(mesh, U_vert, faces), 0.0)


def check_injection_patch(cfg: TrackConfig, patch_names: Sequence[str]) -> None:
    """Raise ConfigError if ``injection.type`` is patch and ``injection.patch`` is not one of
    the mesh's ``patch_names`` (naming the settings file and the closest patch name)."""
    if cfg.injection.type != "patch" or cfg.injection.patch in patch_names:
        return
    close = difflib.get_close_matches(cfg.injection.patch, list(patch_names), n=1)
    mean = f" (did you mean '{close[0]}'?)" if close else ""
    where = cfg.source if cfg.source != "defaults" else f"{cfg.case / TRACK_PROPERTIES} (absent)"
    raise ConfigError(
        f"{where}: entry 'injection.patch': expected one of the mesh's patches "
        f"({', '.join(patch_names)}), got {cfg.injection.patch!r}{mean}. Set "
        "`injection { patch <name>; }` in constant/trackProperties."
    )


def _sample_on_patch(mesh, U_vert, faces, flux, n, rng):
    p = flux / flux.sum()
    f = rng.choice(faces.size, size=n, p=p)
    out = np.empty((n, 3))
    todo = np.arange(n)
    un_all = np.einsum("fkj,fj->fk", U_vert[mesh.bfaces[faces]], mesh.bface_normal[faces])
    un_all = np.maximum(un_all, 0.0)
    for _ in range(200):
        if todo.size == 0:
            break
        ff = f[todo]
        u1, u2 = rng.random(todo.size), rng.random(todo.size)
        flip = u1 + u2 > 1
        u1[flip], u2[flip] = 1 - u1[flip], 1 - u2[flip]
        w = np.column_stack([1 - u1 - u2, u1, u2])
        # rejection against the linear normal velocity: density proportional to U.n
        un = un_all[ff]
        local = np.einsum("nk,nk->n", w, un)
        accept = rng.random(todo.size) * np.maximum(un.max(axis=1), 1e-300) <= local
        x = mesh.bface_xyz[faces[ff]].reshape(-1, 3, 3)
        pts = np.einsum("nk,nkj->nj", w, x)
        out[todo[accept]] = pts[accept]
        todo = todo[~accept]
    if todo.size:
        x = mesh.bface_xyz[faces[f[todo]]].reshape(-1, 3, 3)
        out[todo] = x.mean(axis=1)
    # just inside the face, along its inward normal
    x = mesh.bface_xyz[faces[f]].reshape(-1, 3, 3)
    h = np.sqrt(np.linalg.norm(np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), axis=1))
    return out + 1e-6 * h[:, None] * mesh.bface_normal[faces[f]], f


def inject_random(mesh: TetMesh, draw, n: int, a_of, rng: np.random.Generator,
                  wall_ptr=None, wall_idx=None, tree=None, max_rounds: int = 100
                  ) -> InjectionResult:
    """Draw n valid positions with ``draw(k) -> (k, 3)``; redraw invalid ones.

    Args:
        draw: callable giving k candidate positions [m].
        a_of: callable giving k radii [m] for k new particles (drawn with the positions).
        wall_ptr, wall_idx: wall candidate lists (``mesh.wall_candidates``) for the
            closer-than-radius check (skipped when None).
    """
    pts = np.empty((n, 3))
    cells = np.empty(n, dtype=np.int64)
    a = np.empty(n)
    todo = np.arange(n)
    red_out = red_wall = 0
    for _ in range(max_rounds):
        if todo.size == 0:
            break
        p = draw(todo.size)
        aa = a_of(todo.size)
        c, inside, okw = _check(mesh, p, aa, wall_ptr, wall_idx, tree)
        good = inside & okw
        red_out += int(np.sum(~inside))
        red_wall += int(np.sum(inside & ~okw))
        pts[todo[good]] = p[good]
        cells[todo[good]] = c[good]
        a[todo[good]] = aa[good]
        todo = todo[~good]
    if todo.size:
        raise InjectionError(
            f"could not place {todo.size} of {n} particles inside the mesh and clear of the "
            f"walls after {max_rounds} rounds ({red_out} draws outside, {red_wall} too close "
            "to a wall). Check the injection region and the particle size."
        )
    return InjectionResult(pts, cells, a, np.arange(n), n, red_out, red_wall)


def inject_patch(mesh: TetMesh, U_vert: np.ndarray, patch_name: str, n: int, a_of,
                 rng: np.random.Generator, **kw) -> InjectionResult:
    """n positions on patch ``patch_name``, flux-weighted (more where U.n is larger).

    The density on each face is proportional to the linearly interpolated inflow velocity,
    so the positions sample the volume flux through the patch.
    """
    try:
        p = mesh.patch_index(patch_name)
    except ValueError as exc:
        raise InjectionError(f"injection patch: {exc}") from None
    faces, flux = patch_faces_flux(mesh, U_vert, p)
    if faces.size == 0 or flux.sum() <= 0:
        raise InjectionError(
            f"patch '{patch_name}' has no inflow (the flux into the domain through it is "
            f"{flux.sum():.3g} m^3/s); choose an inlet patch or another injection type."
        )
    return inject_random(mesh, lambda k: _sample_on_patch(mesh, U_vert, faces, flux, k, rng)[0],
                         n, a_of, rng, **kw)


def inject_box(mesh: TetMesh, lo, hi, n: int, a_of, rng: np.random.Generator, **kw
               ) -> InjectionResult:
    """n positions uniform in the box [lo, hi] (each (3,) [m]) intersected with the mesh."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    if np.any(hi <= lo):
        raise InjectionError(f"injection box: max {hi.tolist()} must exceed min {lo.tolist()}")
    bb_lo, bb_hi = mesh.points.min(axis=0), mesh.points.max(axis=0)
    if np.any(hi < bb_lo) or np.any(lo > bb_hi):
        raise InjectionError(
            f"injection box {lo.tolist()}..{hi.tolist()} does not overlap the mesh "
            f"({bb_lo.tolist()}..{bb_hi.tolist()})."
        )
    return inject_random(mesh, lambda k: lo + (hi - lo) * rng.random((k, 3)), n, a_of, rng, **kw)


def read_positions(path: Path) -> np.ndarray:
    """(N, 3) positions [m] from a CSV/TXT file (x, y, z per line, optional header) or .npy."""
    path = Path(path)
    if not path.is_file():
        raise InjectionError(f"{path}: positions file not found.")
    try:
        if path.suffix == ".npy":
            arr = np.load(path)
        else:
            with open(path) as fh:
                first = fh.readline()
            skip = 0 if _is_numeric_row(first) else 1
            arr = np.loadtxt(path, delimiter="," if "," in first else None, skiprows=skip,
                             ndmin=2)
    except (ValueError, OSError, EOFError) as exc:
        expected = ("a .npy file of an (N, 3) float array [m] (numpy.save)"
                    if path.suffix == ".npy" else "x,y,z per line [m]")
        why = ("not a numeric .npy array" if "pickle" in str(exc) else str(exc))
        raise InjectionError(f"{path}: cannot read positions ({why}). Expected {expected}.")\
            from None
    arr = np.asarray(arr, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InjectionError(f"{path}: expected N rows of 3 numbers (x y z), got {arr.shape}.")
    if not np.all(np.isfinite(arr)):
        raise InjectionError(f"{path}: positions contain NaN or inf.")
    return arr


def _is_numeric_row(line: str) -> bool:
    try:
        [float(t) for t in line.replace(",", " ").split()]
        return bool(line.split())
    except ValueError:
        return False


def inject_positions(mesh: TetMesh, pts: np.ndarray, a: np.ndarray, wall_ptr=None,
                     wall_idx=None, tree=None) -> InjectionResult:
    """Locate given positions (N, 3) [m] with radii a (N,) [m]; reject (and report) the
    ones outside the mesh or closer than a to a wall."""
    cells, inside, okw = _check(mesh, pts, a, wall_ptr, wall_idx, tree)
    good = inside & okw
    bad = ~good
    reasons = np.where(~inside, "outside mesh", "closer than radius to wall")[bad]
    return InjectionResult(
        r=pts[good], cell=cells[good], a=a[good], index=np.flatnonzero(good),
        requested=len(pts), rejected_outside=int(np.sum(~inside)),
        rejected_near_wall=int(np.sum(inside & ~okw)), rejected_positions=pts[bad],
        rejected_reason=list(reasons),
    )
