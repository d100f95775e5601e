"""Off-screen pictures of a run with pyvista: the tracks in the geometry and the deposition
map.  No display is needed: without ``DISPLAY`` VTK renders through EGL (Mesa's llvmpipe
on a server), chosen here before the first window is made."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..io.deposition import DepositionMap
from ..io.run_reader import TrackLines
from ..io.vtk import _lines_connectivity
from ..mesh import TetMesh
from ..particles import ACTIVE, DEPOSITED, ESCAPED, FATE_NAMES

FATE_RGB = {ACTIVE: (0.5, 0.55, 0.55), DEPOSITED: (0.75, 0.22, 0.17),
            ESCAPED: (0.18, 0.53, 0.76)}
MAX_RENDERED_TRACKS = 400


def _headless() -> None:
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


def _plotter(size: tuple[int, int]):
    _headless()
    import pyvista as pv

    pv.OFF_SCREEN = True
    return pv, pv.Plotter(off_screen=True, window_size=list(size))


def _walls(pv, mesh: TetMesh, faces: np.ndarray):
    tri = mesh.bfaces[faces]
    used, inv = np.unique(tri, return_inverse=True)
    cells = np.hstack([np.full((tri.shape[0], 1), 3), inv.reshape(-1, 3)]).ravel()
    return pv.PolyData(mesh.points[used], faces=cells)


def _camera(pl, mesh: TetMesh, direction: np.ndarray) -> None:
    e = np.asarray(direction, float)
    up = np.eye(3)[int(np.argmin(np.abs(e)))]
    up = up - (up @ e) * e
    up /= np.linalg.norm(up)
    side = np.cross(e, up)
    centre = 0.5 * (mesh.points.min(axis=0) + mesh.points.max(axis=0))
    dist = float(np.linalg.norm(mesh.points.max(axis=0) - mesh.points.min(axis=0)))
    pl.camera_position = [tuple(centre + dist * (0.8 * side + 0.45 * up - 0.25 * e)),
                          tuple(centre), tuple(up)]
    pl.reset_camera()
    pl.camera.zoom(1.3)


def render_tracks(path: str | Path, mesh: TetMesh, wall_faces: np.ndarray,
                  tracks: TrackLines, direction: np.ndarray,
                  size: tuple[int, int] = (1200, 700)) -> tuple[Path, int]:
    """PNG of up to ``MAX_RENDERED_TRACKS`` tracks (evenly spaced) coloured by fate inside
    the translucent walls.  Returns (path, number of tracks drawn)."""
    pv, pl = _plotter(size)
    pl.set_background("white")
    pl.add_mesh(_walls(pv, mesh, wall_faces), color="lightgrey", opacity=0.18)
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
        pl.add_mesh(lines, color=rgb, line_width=1.5, label=f"{FATE_NAMES[code]} ({sel.size})")
    if pick.size:
        pl.add_legend(bcolor="white", face="line", size=(0.2, 0.15))
    _camera(pl, mesh, direction)
    path = Path(path)
    pl.screenshot(str(path))
    pl.close()
    return path, int(pick.size)


def render_deposition(path: str | Path, mesh: TetMesh, dmap: DepositionMap,
                      direction: np.ndarray, size: tuple[int, int] = (1200, 700)) -> Path:
    """PNG of the mapped walls coloured by deposited particles per area (fraction of the
    injected particles per mm^2)."""
    pv, pl = _plotter(size)
    pl.set_background("white")
    surf = _walls(pv, mesh, dmap.faces)
    surf.cell_data["fraction per mm^2"] = dmap.fraction_per_area * 1e-6
    pl.add_mesh(surf, scalars="fraction per mm^2", cmap="viridis",
                scalar_bar_args={"color": "black", "title": "deposited fraction per mm^2"})
    _camera(pl, mesh, direction)
    path = Path(path)
    pl.screenshot(str(path))
    pl.close()
    return path
