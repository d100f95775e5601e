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

import numpy as np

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


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (N, 3) arrays (faster than np.cross for large N)."""
    out = np.empty_like(u)
    out[:, 0] = u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1]
    out[:, 1] = u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2]
    out[:, 2] = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    return out


def _segment_sum(values: np.ndarray, seg: np.ndarray, n: int) -> np.ndarray:
    """Sum of rows of ``values`` (N, ...) per segment id ``seg`` (N,) -> (n, ...)."""
    flat = values.reshape(values.shape[0], -1)
    out = np.empty((n, flat.shape[1]))
    for j in range(flat.shape[1]):
        out[:, j] = np.bincount(seg, weights=flat[:, j], minlength=n)
    return out.reshape((n, *values.shape[1:]))


def face_centres_areas(points: np.ndarray, offsets: np.ndarray, flat: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """OpenFOAM's face centres (F, 3) [m] and area vectors (F, 3) [m^2] of polygon faces.

    Triangles: centroid and half the cross product.  Larger faces: the triangles from
    the mean of the face points, centroid weighted by their area magnitudes, area vector
    their sum (``primitiveMeshFaceCentresAndAreas``).
    """
    sizes = np.diff(offsets)
    n_f = sizes.size
    face_of = np.repeat(np.arange(n_f), sizes)
    p = points[flat]
    nxt = np.arange(flat.size) + 1
    last = offsets[1:] - 1
    nxt[last] = offsets[:-1]
    q = points[flat[nxt]]
    mean = _segment_sum(p, face_of, n_f) / sizes[:, None]
    m = mean[face_of]
    n = _cross(q - p, m - p)
    a = np.linalg.norm(n, axis=1)
    ctr = _segment_sum(a[:, None] * (p + q + m), face_of, n_f)
    asum = np.bincount(face_of, weights=a, minlength=n_f)
    ok = asum > 1e-300
    ctr[ok] /= 3.0 * asum[ok, None]
    ctr[~ok] = mean[~ok]
    area = 0.5 * _segment_sum(n, face_of, n_f)
    tri = sizes == 3
    if tri.any():
        o = offsets[:-1][tri]
        p0, p1, p2 = points[flat[o]], points[flat[o + 1]], points[flat[o + 2]]
        ctr[tri] = (p0 + p1 + p2) / 3.0
        area[tri] = 0.5 * _cross(p1 - p0, p2 - p0)
    return ctr, area


def cell_centres_volumes(fctr: np.ndarray, farea: np.ndarray, owner: np.ndarray,
                         neighbour: np.ndarray, n_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """OpenFOAM's cell centres (C, 3) [m] and volumes (C,) [m^3]
    (``primitiveMeshCellCentresAndVols``)."""
    n_int = neighbour.size
    cells = np.concatenate([owner, neighbour])
    fidx = np.concatenate([np.arange(owner.size), np.arange(n_int)])
    cnt = np.bincount(cells, minlength=n_cells)
    est = _segment_sum(fctr[fidx], cells, n_cells) / np.maximum(cnt, 1)[:, None]
    sign = np.concatenate([np.ones(owner.size), -np.ones(n_int)])
    pyr3 = sign * np.einsum("ij,ij->i", farea[fidx], fctr[fidx] - est[cells])
    pc = 0.75 * fctr[fidx] + 0.25 * est[cells]
    ctr = _segment_sum(pyr3[:, None] * pc, cells, n_cells)
    vol = np.bincount(cells, weights=pyr3, minlength=n_cells)
    ok = np.abs(vol) > 1e-300
    ctr[ok] /= vol[ok, None]
    ctr[~ok] = est[~ok]
    return ctr, vol / 3.0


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


def _six_vol(x: np.ndarray, a, b, c, apex) -> np.ndarray:
    """6 x signed volume of (a, b, c, apex): positive when apex is on the side of the
    triangle's normal (b - a) x (c - a)."""
    xa = x[a]
    return np.einsum("ij,ij->i", _cross(x[b] - xa, x[c] - xa), x[apex] - xa)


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

    def bad_faces(f, a, b, c):
        """Faces (unique) of which a triangle gives a too small tet on either side."""
        own = owner[f]
        v_own = -_six_vol(x, a, b, c, n_pts + own)
        bad = v_own <= 6.0 * MIN_TET_FRACTION * cvol[own]
        inner = nbr[f] >= 0
        nb = np.where(inner, nbr[f], 0)
        v_nb = _six_vol(x, a, b, c, n_pts + nb)
        bad |= inner & (v_nb <= 6.0 * MIN_TET_FRACTION * cvol[nb])
        return np.unique(f[bad])

    all_faces = np.arange(n_faces)
    tri = _triangles(offsets, flat, all_faces, centre=False)
    split = bad_faces(*tri)
    split = split[np.diff(offsets)[split] > 3]      # a triangle cannot be split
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
    f, a, b, c = tri
    n_tri = f.size

    # tets: owner side of every triangle, then the neighbour side of internal ones
    inner = np.flatnonzero(nbr[f] >= 0)
    own_c = owner[f]
    tets = np.empty((n_tri + inner.size, 4), dtype=np.int64)
    tets[:n_tri] = np.column_stack([a, c, b, n_pts + own_c])
    tets[n_tri:] = np.column_stack([a[inner], b[inner], c[inner], n_pts + nbr[f[inner]]])
    tet_cell = np.concatenate([own_c, nbr[f[inner]]])
    x0 = x[tets[:, 0]]
    det = np.einsum("ij,ij->i", _cross(x[tets[:, 1]] - x0, x[tets[:, 2]] - x0),
                    x[tets[:, 3]] - x0)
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
    edge_of_face = ((1, 2), (0, 2), (0, 1))
    n_t = tets.shape[0]
    lo = np.concatenate([np.minimum(tets[:, i], tets[:, j]) for i, j in edge_of_face])
    hi = np.concatenate([np.maximum(tets[:, i], tets[:, j]) for i, j in edge_of_face])
    cell3 = np.tile(tet_cell, 3)
    n_x = x.shape[0]
    if n_cells * float(n_x) ** 2 < 2.0**62:
        order = np.argsort((cell3 * n_x + lo) * n_x + hi)
    else:
        order = np.lexsort((hi, lo, cell3))
    p, q = order[0::2], order[1::2]
    same = (cell3[p] == cell3[q]) & (lo[p] == lo[q]) & (hi[p] == hi[q])
    if order.size % 2 or not np.all(same):
        bad = cell3[p[~same]] if order.size % 2 == 0 else cell3
        raise DecompositionError(np.unique(bad))
    flat_nb = np.empty(3 * n_t, dtype=np.int64)
    flat_nb[p] = q % n_t
    flat_nb[q] = p % n_t
    neighbours[:, :3] = flat_nb.reshape(3, n_t).T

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
