"""Off-screen pictures of a run with pyvista: the tracks in the geometry and the deposition
map.  No display is needed: without ``DISPLAY`` VTK renders through EGL (Mesa's llvmpipe
on a server), chosen here before the first window is made.

The walls are drawn as a cut-away: their triangles wind about the inward normal and back
faces are culled, so the walls between the camera and the inside vanish and the camera
looks at the inner side of the walls where most particles landed.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..io.deposition import DepositionMap
from ..io.run_reader import TrackLines
from ..io.vtk import _lines_connectivity
from ..mesh import TetMesh
from ..particles import ACTIVE, DEPOSITED, ESCAPED, FATE_NAMES

# drawn in this order: the deposited tracks on top
FATE_RGB = {ACTIVE: (0.5, 0.55, 0.55), ESCAPED: (0.18, 0.53, 0.76),
            DEPOSITED: (0.75, 0.22, 0.17)}
MAX_RENDERED_TRACKS = 400


def _headless() -> None:
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


def _plotter(size: tuple[int, int]):
    _headless()
    import pyvista as pv

    pv.OFF_SCREEN = True
    pl = pv.Plotter(off_screen=True, window_size=list(size))
    pl.set_background("white")
    return pv, pl


def _walls(pv, mesh: TetMesh, faces: np.ndarray):
    """The boundary faces ``faces`` as a PolyData wound about their inward normal."""
    tri = mesh.bfaces[faces].copy()
    x = mesh.points[tri]
    flip = np.einsum("ij,ij->i", np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]),
                     mesh.bface_normal[faces]) < 0
    tri[flip, 1], tri[flip, 2] = tri[flip, 2].copy(), tri[flip, 1].copy()
    used, inv = np.unique(tri, return_inverse=True)
    cells = np.hstack([np.full((tri.shape[0], 1), 3), inv.reshape(-1, 3)]).ravel()
    return pv.PolyData(mesh.points[used], faces=cells)


def view_direction(mesh: TetMesh, faces: np.ndarray, weight: np.ndarray | None,
                   axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera direction (unit vector from the scene's centre to the camera) and picture-up
    vector.  The camera looks along the ``weight``-weighted inward normal n of ``faces``
    taken across the axis (towards where most particles landed; the first direction
    across the axis without weights), tilted to one side and upstream; the axis runs
    across the picture, and up is the side away from the camera's tilt."""
    e = np.asarray(axis, float)
    w = np.zeros(3)
    if weight is not None and np.sum(weight) > 0:
        w = (np.asarray(weight, float)[:, None] * mesh.bface_normal[faces]).sum(axis=0)
    w = w - (w @ e) * e
    if np.linalg.norm(w) < 1e-6 * max(float(np.sum(weight)) if weight is not None else 1, 1):
        w = np.eye(3)[int(np.argmin(np.abs(e)))]
        w = w - (w @ e) * e
    w /= np.linalg.norm(w)
    side = np.cross(e, w)
    view = w + 0.3 * side - 0.25 * e
    up = 0.3 * w - side
    return view / np.linalg.norm(view), up / np.linalg.norm(up)


def _camera(pl, mesh: TetMesh, view: tuple[np.ndarray, np.ndarray], axis: np.ndarray
            ) -> None:
    """Camera along ``view`` = (direction, up); a slender geometry (cross extent < 0.3 of
    its length along the axis) is zoomed so that its length spans the 12:7 picture."""
    direction, up = view
    lo, hi = mesh.points.min(axis=0), mesh.points.max(axis=0)
    centre, dist = 0.5 * (lo + hi), float(np.linalg.norm(hi - lo))
    s = mesh.points @ np.asarray(axis, float)
    across = float(np.ptp(mesh.points - np.outer(s, axis), axis=0).max())
    pl.camera_position = [tuple(centre + dist * direction), tuple(centre), tuple(up)]
    pl.reset_camera()
    pl.camera.zoom(1.6 if across < 0.3 * float(np.ptp(s)) else 1.05)


def render_tracks(path: str | Path, mesh: TetMesh, dmap: DepositionMap, tracks: TrackLines,
                  axis: np.ndarray, size: tuple[int, int] = (1200, 700)) -> tuple[Path, int]:
    """PNG of up to ``MAX_RENDERED_TRACKS`` tracks (evenly spaced) coloured by fate inside
    the cut-away walls of the deposition map.  Returns (path, number of tracks drawn)."""
    pv, pl = _plotter(size)
    pl.add_mesh(_walls(pv, mesh, dmap.faces), color="lightgrey", opacity=0.35,
                culling="back")
    m = tracks.counts.size
    pick = np.unique(np.linspace(0, m - 1, min(m, MAX_RENDERED_TRACKS)).round().astype(int)) \
        if m else np.zeros(0, int)
    starts = np.concatenate([[0], np.cumsum(tracks.counts)[:-1]]) if m else np.zeros(0, int)
    for code, rgb in FATE_RGB.items():
        sel = pick[(tracks.fate[pick] == code) & (tracks.counts[pick] >= 2)]
        if sel.size == 0:
            continue
        idx = np.concatenate([np.arange(starts[j], starts[j] + tracks.counts[j]) for j in sel])
        lines = pv.PolyData(tracks.points[idx], lines=_lines_connectivity(tracks.counts[sel]))
        pl.add_mesh(lines, color=rgb, line_width=1.2, label=f"{FATE_NAMES[code]} ({sel.size})")
    if pick.size:
        pl.add_legend(bcolor="white", face="line", size=(0.2, 0.15))
    _camera(pl, mesh, view_direction(mesh, dmap.faces, dmap.count, axis), axis)
    path = Path(path)
    pl.screenshot(str(path))
    pl.close()
    return path, int(pick.size)


def render_deposition(path: str | Path, mesh: TetMesh, dmap: DepositionMap,
                      axis: np.ndarray, size: tuple[int, int] = (1200, 700)) -> Path:
    """PNG of the cut-away walls coloured by deposited particles per area (fraction of
    the injected particles per mm^2); the colour scale ends at the 99th percentile of the
    faces that collected any (brighter faces beyond it are drawn in its top colour)."""
    pv, pl = _plotter(size)
    surf = _walls(pv, mesh, dmap.faces)
    val = dmap.fraction_per_area * 1e-6
    surf.cell_data["fraction per mm^2"] = val
    top = float(np.percentile(val[val > 0], 99)) if np.any(val > 0) else 1.0
    pl.add_mesh(surf, scalars="fraction per mm^2", cmap="viridis", clim=(0.0, top),
                culling="back",
                scalar_bar_args={"color": "black", "title": "deposited fraction per mm^2"})
    _camera(pl, mesh, view_direction(mesh, dmap.faces, dmap.count, axis), axis)
    path = Path(path)
    pl.screenshot(str(path))
    pl.close()
    return path
