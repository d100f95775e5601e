"""Conforming tetrahedral decomposition of any OpenFOAM polyMesh (hex, prism, polyhedra).

Scheme (the one OpenFOAM's own tracker walks through, with the cell centre as apex):

- every face is triangulated once, so both of its cells see the same triangles: a fan
  from the face's first point (``n - 2`` triangles), or, for a face where a fan tet would
  have a volume <= ``MIN_TET_FRACTION`` times its cell's volume (warped or concave faces),
  a fan from the face centre, which becomes an extra vertex (``n`` triangles);
- every triangle is joined to the centre of each cell of the face: tet
  ``(a, c, b, centre_owner)`` on the owner side, ``(a, b, c, centre_neighbour)`` on the
  neighbour side (OpenFOAM's face normal points out of the owner);
- the cell centres are OpenFOAM's (``primitiveMeshCellCentresAndVols``: the
  pyramid-volume-weighted centroid about the mean of the face centres, the face centres
  being the area-weighted triangle centroids about the mean of the face points), so the
  cell-centre vertices sit where the solver's cell values live.

Vertex k of a tet is opposite its face k: face 3 is the polyMesh triangle (the tet across
it is in the other cell, or it is a boundary triangle), faces 0-2 hold the cell centre and
are shared with the tet of the same cell across that triangle edge.

Vertices: the polyMesh points ``[0, P)``, the cell centres ``[P, P + C)``, then the centres
of the faces split from their centre.  A cell whose decomposition still has a tet of
non-positive volume is refused, naming the cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .polytets_kernels import (
    cell_geometry,
    edge_neighbours,
    face_geometry,
    fan_too_small,
    six_volumes,
)
from .tets import TetTopology

# a fan tet smaller than this fraction of its cell's volume sends its face to the
# face-centre triangulation
MIN_TET_FRACTION = 1e-6


class DecompositionError(ValueError):
    """A polyMesh cell has no tetrahedral decomposition with positive volumes."""

    def __init__(self, cells: np.ndarray):
        self.cells = np.asarray(cells, dtype=np.int64)
        shown = ", ".join(str(int(c)) for c in self.cells[:10])
        more = f" and {self.cells.size - 10} more" if self.cells.size > 10 else ""
        super().__init__(
            f"{self.cells.size} cells cannot be split into tetrahedra of positive volume "
            f"about their centre (cells {shown}{more}): they are concave or badly warped")


@dataclass
class PolyTets:
    """A decomposed polyMesh.

    Attributes:
        topo: the tets (vertex 3 of each is its cell's centre), neighbours, boundary
            triangles (see ``TetTopology``).
        points: (P + C + Fc, 3) [m]: polyMesh points, cell centres, split-face centres.
        tet_cell: (T,) the polyMesh cell of each tet.
        bface_face: (Bt,) the polyMesh boundary face (0 = first boundary face) of each
            boundary triangle.
        n_poly_points: P; cell c's centre is vertex P + c.
        centre_faces: (Fc,) polyMesh faces triangulated from their centre (vertex
            P + C + k for the k-th).
        cell_centres: (C, 3) [m]; cell_volumes: (C,) [m^3].
    """

    topo: TetTopology
    points: np.ndarray
    tet_cell: np.ndarray
    bface_face: np.ndarray
    n_poly_points: int
    centre_faces: np.ndarray
    cell_centres: np.ndarray
    cell_volumes: np.ndarray


def face_centres_areas(points: np.ndarray, offsets: np.ndarray, flat: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """OpenFOAM's face centres (F, 3) [m] and area vectors (F, 3) [m^2] of polygon faces.

    Triangles: centroid and half the cross product.  Larger faces: the triangles from
    the mean of the face points, centroid weighted by their area magnitudes, area vector
    their sum (``primitiveMeshFaceCentresAndAreas``).  A numba kernel
    (``polytets_kernels.face_geometry``).
    """
    return face_geometry(np.ascontiguousarray(points, dtype=np.float64),
                         np.asarray(offsets, dtype=np.int64), np.asarray(flat, dtype=np.int64))


def cell_centres_volumes(fctr: np.ndarray, farea: np.ndarray, owner: np.ndarray,
                         neighbour: np.ndarray, n_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """OpenFOAM's cell centres (C, 3) [m] and volumes (C,) [m^3]
    (``primitiveMeshCellCentresAndVols``): the pyramid-volume-weighted centroid about the
    mean of the face centres.  A numba kernel (``polytets_kernels.cell_geometry``)."""
    return cell_geometry(np.ascontiguousarray(fctr, dtype=np.float64),
                         np.ascontiguousarray(farea, dtype=np.float64),
                         np.asarray(owner, dtype=np.int64), np.asarray(neighbour, dtype=np.int64),
                         int(n_cells))


def _triangles(offsets: np.ndarray, flat: np.ndarray, faces: np.ndarray, centre: bool,
               centre_vertex: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Triangles (face, a, b, c) of ``faces``: fans from point 0, or (centre=True) from
    the face-centre vertex ``centre_vertex[k]`` of faces[k]; in the face's orientation."""
    sizes = np.diff(offsets)[faces]
    n_t = sizes - 2 if not centre else sizes
    f = np.repeat(faces, n_t)
    start = offsets[f]
    first = np.repeat(np.cumsum(n_t) - n_t, n_t)
    i = np.arange(f.size) - first                   # triangle index within its face
    if not centre:
        a = flat[start]
        b = flat[start + 1 + i]
        c = flat[start + 2 + i]
    else:
        sz = np.repeat(sizes, n_t)
        a = np.repeat(centre_vertex, n_t)
        b = flat[start + i]
        c = flat[start + (i + 1) % sz]
    return f, a, b, c


def decompose_polymesh(points: np.ndarray, offsets: np.ndarray, flat: np.ndarray,
                       owner: np.ndarray, neighbour: np.ndarray, n_cells: int,
                       patch_starts: np.ndarray, patch_sizes: np.ndarray) -> PolyTets:
    """Decompose a polyMesh into conforming tetrahedra (module docstring).

    Args:
        points: (P, 3) [m]; offsets (F+1,) and flat: the faces' point lists (CSR).
        owner: (F,), neighbour: (Fi,) OpenFOAM's face cells (internal faces first).
        n_cells: C; patch_starts, patch_sizes: face ranges of the patches.

    Returns:
        PolyTets (tets positively oriented, vertex k opposite face k).

    Raises:
        DecompositionError naming the cells with a non-positive tet.
    """
    points = np.asarray(points, dtype=np.float64)
    n_pts = points.shape[0]
    n_faces = offsets.size - 1
    n_int = neighbour.size
    fctr, farea = face_centres_areas(points, offsets, flat)
    cctr, cvol = cell_centres_volumes(fctr, farea, owner, neighbour, n_cells)
    x = np.concatenate([points, cctr])
    nbr = np.concatenate([neighbour, np.full(n_faces - n_int, -1)])

    sizes = np.diff(offsets)
    split = np.flatnonzero(fan_too_small(x, offsets, flat, owner, nbr, cvol, n_pts,
                                         MIN_TET_FRACTION) & (sizes > 3))
    all_faces = np.arange(n_faces)
    if split.size:
        keep = np.ones(n_faces, dtype=bool)
        keep[split] = False
        fan = _triangles(offsets, flat, all_faces[keep], centre=False)
        cv = n_pts + n_cells + np.arange(split.size)
        ctri = _triangles(offsets, flat, split, centre=True, centre_vertex=cv)
        x = np.concatenate([x, fctr[split]])
        tri = tuple(np.concatenate([u, v]) for u, v in zip(fan, ctri, strict=True))
        order = np.argsort(tri[0], kind="stable")    # triangles in face order
        tri = tuple(t[order] for t in tri)
    else:
        tri = _triangles(offsets, flat, all_faces, centre=False)
    f, a, b, c = tri
    n_tri = f.size

    # tets: owner side of every triangle, then the neighbour side of internal ones
    inner = np.flatnonzero(nbr[f] >= 0)
    own_c = owner[f]
    tets = np.empty((n_tri + inner.size, 4), dtype=np.int64)
    tets[:n_tri] = np.column_stack([a, c, b, n_pts + own_c])
    tets[n_tri:] = np.column_stack([a[inner], b[inner], c[inner], n_pts + nbr[f[inner]]])
    tet_cell = np.concatenate([own_c, nbr[f[inner]]])
    det = six_volumes(x, tets)
    if np.any(det <= 0):
        raise DecompositionError(np.unique(tet_cell[det <= 0]))

    neighbours = np.empty((tets.shape[0], 4), dtype=np.int64)
    # face 3: the triangle itself
    neighbours[:, 3] = 0
    bmask = nbr[f] < 0
    btri = np.flatnonzero(bmask)
    neighbours[btri, 3] = -(np.arange(btri.size) + 1)
    neighbours[inner, 3] = n_tri + np.arange(inner.size)
    neighbours[n_tri + np.arange(inner.size), 3] = inner
    # faces 0-2: (centre, edge), shared with the tet of the same cell across the edge
    # (one sort of the 3 (centre, edge) faces of each cell's tets: polytets_kernels)
    unpaired = edge_neighbours(tets, tet_cell, n_cells, x.shape[0], neighbours,
                               numba.get_num_threads())
    if unpaired.any():
        raise DecompositionError(np.flatnonzero(unpaired))

    bface_patch_of_face = np.empty(n_faces - n_int, dtype=np.int32)
    for i, (s, n) in enumerate(zip(patch_starts, patch_sizes, strict=True)):
        bface_patch_of_face[s - n_int: s - n_int + n] = i
    bface_face = f[btri] - n_int
    topo = TetTopology(
        tets=tets, neighbours=neighbours,
        bfaces=np.column_stack([a[btri], b[btri], c[btri]]).astype(np.int64),
        bface_patch=bface_patch_of_face[bface_face], bface_tet=btri.astype(np.int64))
    return PolyTets(topo=topo, points=x, tet_cell=tet_cell, bface_face=bface_face,
                    n_poly_points=n_pts, centre_faces=split, cell_centres=cctr,
                    cell_volumes=cvol)
