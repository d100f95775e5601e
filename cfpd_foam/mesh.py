"""TetMesh: a tetrahedral mesh with face neighbours, barycentric inverses, walk and wall distance.

Chapter section 3.1.  For tet c with vertices x_0..x_3 the barycentric coordinates of a
point x solve Eq. 36; we store the inverse in the equivalent, better-conditioned form

    (xi_1, xi_2, xi_3) = M_c^{-1} (x - x_0),    xi_0 = 1 - xi_1 - xi_2 - xi_3,

with M_c = [x_1 - x_0, x_2 - x_0, x_3 - x_0] (absolute coordinates in Eq. 36 lose
log10(|x| / h) digits).  Row ``geo[c]`` = (x_0, M_c^{-1} row-major), 12 float64.
A point is inside c iff all xi >= -tol; the most negative xi names the face to
cross.  Face k of a tet is the face opposite vertex k.

Walk (``walk``): from a point in tet c towards r1 along the straight segment;
in each tet the exit face is the one whose xi reaches zero first along the
segment, O(cells crossed).  Crossing a boundary face stops the walk and returns
the face and the exact crossing point.  Points on faces, edges or vertices are
handled by the tolerance and by a bound on the number of steps; a walk that
exceeds it is reported (status WALK_FAILED) and resolved by the global locator.

Wall distance (Eqs. 37-40, extended from the face plane to the closest point of the
triangle): per tet a list of the wall faces that a sphere of radius <= a_max centred
in the tet can touch, so faces of neighbouring tets count.
"""

from __future__ import annotations

import hashlib
import logging
import math
from dataclasses import dataclass, fields
from pathlib import Path

import numba as nb
import numpy as np
from scipy.spatial import cKDTree

from .chunks import run_chunks
from .tetgeo import (
    gather_rows,
    morton_keys,
    renumber_neighbours,
    tet_centroids,
    tet_geometry,
    tet_reach,
)

log = logging.getLogger(__name__)

WALK_INSIDE = 0
WALK_BOUNDARY = 1
WALK_FAILED = 2

BARY_TOL = 1e-10
CACHE_VERSION = 2


@dataclass
class TetMesh:
    """A tetrahedral mesh ready for particle tracking (all arrays SI).

    Attributes:
        points: (P, 3) vertex positions [m].
        tets: (C, 4) int64 vertex indices, positively oriented.
        neighbours: (C, 4) int64 tet across face k (opposite vertex k), or -(b+1) for
            boundary face b.
        geo: (C, 12) float64 barycentric data: x_0 then M^{-1} row-major (module docstring).
        volume: (C,) tet volumes [m^3].
        bfaces: (B, 3) int64 boundary triangles.
        bface_patch: (B,) int32 patch index.
        bface_tet: (B,) int64 owner tet.
        bface_normal: (B, 3) unit normal pointing into the fluid.
        bface_xyz: (B, 9) float64 triangle vertex coordinates (x_a, x_b, x_c).
        patch_names: list of patch names; patch_types: their polyMesh types.
        centroids: (C, 3) tet centroids [m].
        tet_cell: (C,) int64 index of each tet's cell in the source mesh (OpenFOAM's cell
            order; tets are renumbered along a space-filling curve for memory locality).
    """

    points: np.ndarray
    tets: np.ndarray
    neighbours: np.ndarray
    geo: np.ndarray
    volume: np.ndarray
    bfaces: np.ndarray
    bface_patch: np.ndarray
    bface_tet: np.ndarray
    bface_normal: np.ndarray
    bface_xyz: np.ndarray
    centroids: np.ndarray
    patch_names: list
    patch_types: list
    tet_cell: np.ndarray

    @property
    def n_tets(self) -> int:
        """Number of tetrahedra."""
        return int(self.tets.shape[0])

    def patch_index(self, name: str) -> int:
        """Index of the patch called ``name`` (ValueError listing the patches otherwise)."""
        try:
            return self.patch_names.index(name)
        except ValueError:
            raise ValueError(
                f"no patch '{name}'; the mesh has patches {self.patch_names}"
            ) from None


def build_tetmesh(
    points: np.ndarray,
    tets: np.ndarray,
    neighbours: np.ndarray,
    bfaces: np.ndarray,
    bface_patch: np.ndarray,
    bface_tet: np.ndarray,
    patch_names: list,
    patch_types: list,
    tet_cell: np.ndarray | None = None,
    kernel_geometry: bool = False,
) -> TetMesh:
    """Precompute barycentric inverses, volumes, centroids and boundary-face geometry.

    Args: see TetMesh; ``tets`` must be positively oriented and ``neighbours`` follow
    the face-k-opposite-vertex-k convention (as ``foam.tets.tets_from_polymesh`` returns).
    kernel_geometry: compute the per-tet data with the one-pass numba kernel
    ``tetgeo.tet_geometry`` (adjugate inverse; decomposed polyMeshes, 10^7 tets and
    more) instead of numpy's batched LU ``det``/``inv`` (equal to round-off; tet
    polyMeshes keep the numpy path, so their results stay bit for bit what they were).
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    if kernel_geometry:
        tets = np.ascontiguousarray(tets, dtype=np.int64)
        geo, volume, cent, n_bad = tet_geometry(points, tets)
        if n_bad:
            raise ValueError(f"{n_bad} tetrahedra have zero or negative volume; check the mesh")
    else:
        x = points[tets]
        m = np.stack([x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]], axis=2)
        det = np.linalg.det(m)
        if np.any(det <= 0):
            bad = int(np.sum(det <= 0))
            raise ValueError(f"{bad} tetrahedra have zero or negative volume; check the mesh")
        minv = np.linalg.inv(m)
        geo = np.empty((tets.shape[0], 12))
        geo[:, :3] = x[:, 0]
        geo[:, 3:] = minv.reshape(-1, 9)
        volume = det / 6.0
        cent = x.mean(axis=1)
    bx = points[bfaces]
    nrm = np.cross(bx[:, 1] - bx[:, 0], bx[:, 2] - bx[:, 0])
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    # inward: towards the owner tet's centroid
    sign = np.sign(np.einsum("ij,ij->i", cent[bface_tet] - bx[:, 0], nrm))
    nrm *= sign[:, None]
    return TetMesh(
        points=points,
        tets=np.ascontiguousarray(tets, dtype=np.int64),
        neighbours=np.ascontiguousarray(neighbours, dtype=np.int64),
        geo=geo,
        volume=volume,
        bfaces=np.ascontiguousarray(bfaces, dtype=np.int64),
        bface_patch=np.ascontiguousarray(bface_patch, dtype=np.int32),
        bface_tet=np.ascontiguousarray(bface_tet, dtype=np.int64),
        bface_normal=np.ascontiguousarray(nrm),
        bface_xyz=np.ascontiguousarray(bx.reshape(-1, 9)),
        centroids=cent,
        patch_names=list(patch_names),
        patch_types=list(patch_types),
        tet_cell=(np.arange(tets.shape[0], dtype=np.int64) if tet_cell is None
                  else np.asarray(tet_cell, dtype=np.int64)),
    )


def build_decomposed_tetmesh(
    points: np.ndarray,
    tets: np.ndarray,
    neighbours: np.ndarray,
    bfaces: np.ndarray,
    bface_patch: np.ndarray,
    bface_tet: np.ndarray,
    patch_names: list,
    patch_types: list,
    tet_cell: np.ndarray,
) -> TetMesh:
    """The TetMesh of a decomposed polyMesh, built in its final (Morton) order.

    Bit for bit ``renumber_for_locality(build_tetmesh(..., tet_cell=tet_cell,
    kernel_geometry=True))``, at a fraction of its peak memory: the Morton order comes from
    the tet centroids alone; ``tets``, ``neighbours`` and ``tet_cell`` are renumbered **in
    place** when they are writeable C-contiguous int64 arrays (as ``foam.polytets`` makes
    them: the caller's arrays then become the mesh's; others are copied first); and the
    barycentric data, volumes and centroids (128 B per tet) are computed once, already in
    order, instead of being computed and then copied into a second mesh.

    Args: as ``build_tetmesh`` (arrays (T, 4), (T, 4), (B, 3), (B,), (B,), (T,)).
    Raises: ValueError when a tet has a non-positive volume.
    """
    tets, neighbours, tet_cell = (_int64_work(a) for a in (tets, neighbours, tet_cell))
    points = np.ascontiguousarray(points, dtype=np.float64)
    perm = morton_order(tet_centroids(points, tets))
    inv = np.empty_like(perm)
    inv[perm] = np.arange(perm.size)
    # each gathered into a scratch copy (parallel) and copied back: the scratch (32 B per
    # tet) is freed before the geometry (136 B per tet) is allocated
    tets[:] = gather_rows(tets, perm)
    neighbours[:] = renumber_neighbours(neighbours, perm, inv)
    tet_cell[:] = tet_cell[perm]
    del perm
    mesh = build_tetmesh(points, tets, neighbours, bfaces, bface_patch,
                         inv[np.asarray(bface_tet, dtype=np.int64)], patch_names, patch_types,
                         tet_cell=tet_cell, kernel_geometry=True)
    return mesh


def _int64_work(a: np.ndarray) -> np.ndarray:
    """``a`` itself if it can be renumbered in place (writeable C-contiguous int64), else a
    copy that can."""
    if a.dtype == np.int64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.int64, order="C")


def morton_order(x: np.ndarray) -> np.ndarray:
    """Permutation sorting points (N, 3) along a Morton (Z-order) curve, 21 bits per axis."""
    lo = x.min(axis=0)
    span = np.maximum(x.max(axis=0) - lo, 1e-300)
    q = ((x - lo) / span * (2**21 - 1)).astype(np.uint64)
    return np.argsort(morton_keys(q), kind="stable")


def renumber_for_locality(mesh: TetMesh) -> TetMesh:
    """The same mesh with its tets in Morton order of their centroids.

    Tets that are close in space become close in memory, so a particle's walk (and the
    particles of one thread, which are processed in tet order) mostly hit the cache.
    ``tet_cell`` keeps the map to the source mesh's cells.
    """
    perm = morton_order(mesh.centroids)
    inv = np.empty_like(perm)
    inv[perm] = np.arange(perm.size)
    return TetMesh(
        points=mesh.points, tets=gather_rows(np.ascontiguousarray(mesh.tets), perm),
        neighbours=renumber_neighbours(np.ascontiguousarray(mesh.neighbours), perm, inv),
        geo=gather_rows(np.ascontiguousarray(mesh.geo), perm),
        volume=mesh.volume[perm], bfaces=mesh.bfaces, bface_patch=mesh.bface_patch,
        bface_tet=inv[mesh.bface_tet], bface_normal=mesh.bface_normal,
        bface_xyz=mesh.bface_xyz,
        centroids=gather_rows(np.ascontiguousarray(mesh.centroids), perm),
        patch_names=mesh.patch_names, patch_types=mesh.patch_types,
        tet_cell=mesh.tet_cell[perm],
    )


# --------------------------------------------------------------------- kernels
@nb.njit(cache=True, inline="always")
def bary(geo, c, x, y, z):
    """Barycentric coordinates (xi_0..xi_3) of point (x, y, z) [m] in tet c."""
    g = geo[c]
    dx = x - g[0]
    dy = y - g[1]
    dz = z - g[2]
    l1 = g[3] * dx + g[4] * dy + g[5] * dz
    l2 = g[6] * dx + g[7] * dy + g[8] * dz
    l3 = g[9] * dx + g[10] * dy + g[11] * dz
    return 1.0 - l1 - l2 - l3, l1, l2, l3


# the step bound of a particle's walk; an np.int64, not an int: numba types a global int as
# a literal and compiled ``walk`` / ``walk_from`` once more for that literal
MAX_WALK = np.int64(10000)


@nb.njit(cache=True)
def walk(geo, neighbours, c, x0, y0, z0, x1, y1, z1, max_steps):
    """Walk from (x0,y0,z0) in tet c along the segment to (x1,y1,z1) [m].

    Returns (status, tet, bface, t, n): status WALK_INSIDE with the tet holding the end
    point; WALK_BOUNDARY with the boundary face crossed first and the segment parameter
    t in [0, 1] of the crossing (crossing point = r0 + t (r1 - r0)), tet = its owner;
    WALK_FAILED after max_steps tets (degenerate geometry), tet = last tet visited.
    n is the number of internal faces crossed.
    """
    e0, e1, e2, e3 = bary(geo, c, x1, y1, z1)
    if min(min(e0, e1), min(e2, e3)) >= -BARY_TOL:
        return WALK_INSIDE, c, -1, 1.0, 0
    s0, s1, s2, s3 = bary(geo, c, x0, y0, z0)
    return walk_from(geo, neighbours, c, x0, y0, z0, x1, y1, z1, s0, s1, s2, s3,
                     e0, e1, e2, e3, max_steps)


@nb.njit(cache=True)
def walk_from(geo, neighbours, c, x0, y0, z0, x1, y1, z1, s0, s1, s2, s3, e0, e1, e2, e3,
              max_steps):
    """``walk`` given the barycentrics in tet c of the start (s0..s3) and of the end
    (e0..e3), which the caller often has already (same results as ``walk``)."""
    t_prev = 0.0
    for n in range(max_steps):
        if n > 0:
            e0, e1, e2, e3 = bary(geo, c, x1, y1, z1)
        mn = min(min(e0, e1), min(e2, e3))
        if mn >= -BARY_TOL:
            return WALK_INSIDE, c, -1, 1.0, n
        if n > 0:
            s0, s1, s2, s3 = bary(geo, c, x0, y0, z0)
        # parameter at which each decreasing xi reaches 0
        best_t = 2.0
        best_k = -1
        for k in range(4):
            if k == 0:
                a, b = s0, e0
            elif k == 1:
                a, b = s1, e1
            elif k == 2:
                a, b = s2, e2
            else:
                a, b = s3, e3
            if b < -BARY_TOL and b < a:
                tk = a / (a - b) if a > 0.0 else 0.0
                if tk < best_t:
                    best_t = tk
                    best_k = k
        if best_k < 0:  # numerically inside after all
            return WALK_INSIDE, c, -1, 1.0, n
        if best_t < t_prev:
            best_t = t_prev
        t_prev = best_t
        nbr = neighbours[c, best_k]
        if nbr < 0:
            return WALK_BOUNDARY, c, -nbr - 1, min(max(best_t, 0.0), 1.0), n
        c = nbr
    return WALK_FAILED, c, -1, t_prev, max_steps


@nb.njit(cache=True, inline="always")
def closest_point_triangle(px, py, pz, t):
    """Closest point to p on triangle t = (a, b, c) flattened (9,); Ericson 2005, 5.1.5."""
    x, y, z, _interior = closest_point_triangle_where(px, py, pz, t)
    return x, y, z


@nb.njit(cache=True, inline="always")
def closest_point_triangle_where(px, py, pz, t):
    """``closest_point_triangle`` and whether the point is inside the triangle (p's
    projection on its plane, not a vertex or an edge point): (x, y, z, interior)."""
    ax, ay, az = t[0], t[1], t[2]
    abx, aby, abz = t[3] - ax, t[4] - ay, t[5] - az
    acx, acy, acz = t[6] - ax, t[7] - ay, t[8] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, False
    bpx, bpy, bpz = px - t[3], py - t[4], pz - t[5]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return t[3], t[4], t[5], False
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz, False
    cpx, cpy, cpz = px - t[6], py - t[7], pz - t[8]
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return t[6], t[7], t[8], False
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz, False
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return (t[3] + w * (t[6] - t[3]), t[4] + w * (t[7] - t[4]), t[5] + w * (t[8] - t[5]),
                False)
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w, True


# faces whose unit normals and plane offsets agree to this (relative to the mesh's size
# for the offsets) share a plane id in ``wall_face_bounds``
PLANE_TOL = 1e-10


def wall_face_bounds(mesh: TetMesh) -> np.ndarray:
    """(B, 6) per boundary face: centroid (3) [m], radius of the sphere about the centroid
    holding the face [m], plane offset n . centroid [m] (n = bface_normal), and a plane id
    (a float holding an integer): faces in one plane, normals and offsets equal to
    ``PLANE_TOL``, share it (faces that straddle a rounding step may get two ids, which
    only costs ``nearest_wall_kept`` a search).

    Used by ``wall_gap_bound`` for cheap lower bounds of point-face distances.
    """
    x = mesh.bface_xyz.reshape(-1, 3, 3)
    c = x.mean(axis=1)
    out = np.empty((x.shape[0], 6))
    out[:, :3] = c
    out[:, 3] = np.linalg.norm(x - c[:, None], axis=2).max(axis=1) * (1.0 + 1e-12)
    out[:, 4] = np.einsum("ij,ij->i", mesh.bface_normal, c)
    if x.shape[0]:
        size = float(np.ptp(mesh.points, axis=0).max()) or 1.0
        key = np.empty((x.shape[0], 4), np.int64)
        key[:, :3] = np.round(mesh.bface_normal / PLANE_TOL)
        key[:, 3] = np.round(out[:, 4] / (PLANE_TOL * size))
        out[:, 5] = np.unique(key, axis=0, return_inverse=True)[1].ravel()
    return out


@nb.njit(cache=True, inline="always")
def wall_gap_bound(wall_ptr, wall_idx, bface_normal, wall_bounds, c, px, py, pz):
    """Lower bound [m] of the distance from p to the nearest candidate wall face of tet c
    (+inf when the tet lists none): per face the larger of the distance to its plane and
    the distance to its bounding sphere (``wall_face_bounds``), both <= the true one."""
    lb = np.inf
    for j in range(wall_ptr[c], wall_ptr[c + 1]):
        f = wall_idx[j]
        dp = abs(bface_normal[f, 0] * px + bface_normal[f, 1] * py + bface_normal[f, 2] * pz
                 - wall_bounds[f, 4])
        if dp >= lb:
            continue
        ds = math.sqrt((px - wall_bounds[f, 0]) ** 2 + (py - wall_bounds[f, 1]) ** 2
                       + (pz - wall_bounds[f, 2]) ** 2) - wall_bounds[f, 3]
        lb = min(lb, max(dp, ds))
    return lb


@nb.njit(cache=True)
def nearest_wall(wall_ptr, wall_idx, bface_xyz, c, px, py, pz):
    """Nearest candidate wall face of tet c to point p [m].

    Returns (distance [m], face index or -1, nearest point x, y, z).  Distance is
    +inf when tet c has no wall candidates.
    """
    best = np.inf
    bf = -1
    qx = qy = qz = 0.0
    for j in range(wall_ptr[c], wall_ptr[c + 1]):
        f = wall_idx[j]
        cx, cy, cz = closest_point_triangle(px, py, pz, bface_xyz[f])
        d2 = (px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2
        if d2 < best:
            best = d2
            bf = f
            qx, qy, qz = cx, cy, cz
    return np.sqrt(best), bf, qx, qy, qz


# safety of a kept nearest face (``nearest_wall_kept``): its margin over the runner-up is
# shortened by this fraction of the runner-up's distance, far above the rounding of the
# distances (~1e-15 relative), so that a kept face is the one the full search would find
KEEP_TOL = 1e-9


@nb.njit(cache=True, inline="always")
def nearest_wall_kept(wall_ptr, wall_idx, bface_xyz, wall_bounds, c, px, py, pz, kept):
    """``nearest_wall`` (distance [m], face or -1) of point p in tet c, reusing a kept
    answer: kept = (face, tet, margin [m]) from the previous call, margin a lower bound of
    (distance to the nearest listed face *not in the face's plane*) - (distance to the
    face), which the caller reduces by twice each displacement of p (both distances change
    by at most it).  While p stays in that tet, the margin is positive and p's projection
    on the face's plane is inside the face, the face is still the nearest: no face of
    another plane is nearer (the margin), and none of its own plane (their distance is at
    least that to the plane, which the face attains).  Then only its distance is computed
    (one closest-point test instead of one per listed face); otherwise the full search,
    which also finds the margin (plane ids: column 5 of ``wall_face_bounds``).  The
    distance is the full search's, bit for bit; so is the face, unless a face of the same
    plane is within rounding of it.  Returns (distance, face, kept'); kept = (-1, -1,
    0.0): none yet."""
    f0, c0, margin = kept
    if c0 == c:
        if f0 < 0:
            return np.inf, -1, kept
        if margin > 0.0:
            cx, cy, cz, inside = closest_point_triangle_where(px, py, pz, bface_xyz[f0])
            if inside:
                return (np.sqrt((px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2), f0, kept)
    best = np.inf
    other = np.inf     # the nearest face not in the plane of the nearest so far
    bf = -1
    plane = -1.0
    inside_best = False
    for j in range(wall_ptr[c], wall_ptr[c + 1]):
        f = wall_idx[j]
        cx, cy, cz, inside = closest_point_triangle_where(px, py, pz, bface_xyz[f])
        d2 = (px - cx) ** 2 + (py - cy) ** 2 + (pz - cz) ** 2
        pf = wall_bounds[f, 5]
        if d2 < best:
            if pf != plane:
                other = best
            best = d2
            bf = f
            plane = pf
            inside_best = inside
        elif pf != plane and d2 < other:
            other = d2
    d = np.sqrt(best)
    if not inside_best:
        margin = -1.0    # nearest at an edge or a vertex: search again next time
    elif other < np.inf:
        d_other = np.sqrt(other)
        margin = d_other - d - KEEP_TOL * d_other
    else:
        margin = np.inf
    return d, bf, (bf, c, margin)


# The set-up loops over points, tets and faces below are serial kernels run on chunks
# from threads (``chunks.run_chunks``, nogil): as prange loops each cost 1.5-6 s of
# parallel compilation on a first run, more than they take on a 10^6-tet mesh.
@nb.njit(cache=True, nogil=True)
def _locate_many(geo, neighbours, centroids, start, pts, max_steps, out, status, k0, k1):
    for i in range(k0, k1):
        c = start[i]
        g = centroids[c]
        st, cc, _, _, _ = walk(geo, neighbours, c, g[0], g[1], g[2], pts[i, 0], pts[i, 1],
                               pts[i, 2], max_steps)
        if st == WALK_INSIDE:
            e0, e1, e2, e3 = bary(geo, cc, pts[i, 0], pts[i, 1], pts[i, 2])
            if min(min(e0, e1), min(e2, e3)) >= -BARY_TOL:
                out[i] = cc
                status[i] = 0
                continue
        out[i] = cc
        status[i] = 1


@nb.njit(cache=True, nogil=True)
def _test_candidates(geo, cand, pts, out, k0, k1):
    k = cand.shape[1]
    for i in range(k0, k1):
        out[i] = -1
        best = -np.inf
        for j in range(k):
            c = cand[i, j]
            e0, e1, e2, e3 = bary(geo, c, pts[i, 0], pts[i, 1], pts[i, 2])
            mn = min(min(e0, e1), min(e2, e3))
            if mn > best:
                best = mn
                if mn >= -BARY_TOL:
                    out[i] = c
                    break


# ------------------------------------------------------------------- locate
def centroid_tree(mesh: TetMesh) -> cKDTree:
    """KD-tree of the tet centroids (built once per mesh)."""
    return cKDTree(mesh.centroids)


def locate(mesh: TetMesh, pts: np.ndarray, tree: cKDTree | None = None,
           k_candidates: int = 16) -> np.ndarray:
    """Tet index holding each point, or -1 for points outside the mesh.

    Args:
        mesh: the TetMesh.
        pts: (N, 3) positions [m].
        tree: optional prebuilt ``centroid_tree(mesh)``.
        k_candidates: nearest centroids tried before walking.

    Returns:
        (N,) int64 tet indices (-1 outside).  Uses the KD-tree of centroids to pick
        candidates, tests them with barycentric coordinates, and walks from the nearest
        centroid for the rest; points still not found are outside (a walk that reaches
        the boundary) .
    """
    pts = np.ascontiguousarray(pts, dtype=np.float64).reshape(-1, 3)
    if pts.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    tree = tree or centroid_tree(mesh)
    k = min(k_candidates, mesh.n_tets)
    _, cand = tree.query(pts, k=k)
    cand = np.asarray(cand, dtype=np.int64).reshape(pts.shape[0], k)
    out = np.empty(pts.shape[0], dtype=np.int64)
    run_chunks(_test_candidates, pts.shape[0], mesh.geo, cand, pts, out)
    miss = np.flatnonzero(out < 0)
    if miss.size:
        cells = np.empty(miss.size, dtype=np.int64)
        status = np.empty(miss.size, dtype=np.int64)
        run_chunks(_locate_many, miss.size, mesh.geo, mesh.neighbours, mesh.centroids,
                   np.ascontiguousarray(cand[miss, 0]), np.ascontiguousarray(pts[miss]),
                   100 * int(mesh.n_tets ** (1 / 3) + 10), cells, status)
        out[miss] = np.where(status == 0, cells, -1)
    return out


# -------------------------------------------------------------- wall lists
MAX_WALL_PAIRS = 200_000_000        # 1.6 GB of int64 face indices


class WallListError(ValueError):
    """The wall candidate lists would be too large (particles too big for the mesh)."""


def wall_candidates(mesh: TetMesh, wall_patch_mask: np.ndarray, a_max: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Per tet, the wall faces a sphere of radius <= a_max centred in the tet can touch.

    Args:
        mesh: the TetMesh.
        wall_patch_mask: (n_patches,) bool, which patches are walls (deposit or rebound).
        a_max: largest particle radius [m].

    Returns:
        (wall_ptr (C+1,), wall_idx) CSR arrays of boundary-face indices, ascending per tet.
        Face f is listed for tet c when its distance to c's centroid is <= R_c + a_max,
        R_c the largest centroid-to-vertex distance; this contains every face within
        a_max of any point of the tet.  Faces are binned on a uniform grid of their
        centroids (cell >= the largest search radius), so the search is O(C + pairs).
    """
    n = mesh.n_tets
    wf = np.flatnonzero(wall_patch_mask[mesh.bface_patch])
    if wf.size == 0 or n == 0:
        return np.zeros(n + 1, dtype=np.int64), np.zeros(0, dtype=np.int64)
    fx = mesh.bface_xyz[wf]                                   # (F, 9)
    bounds = wall_face_bounds(mesh)[wf]
    fc, rf = bounds[:, :3], bounds[:, 3]
    rc = tet_reach(mesh.points, mesh.tets, mesh.centroids)   # (T,) [m], no (T, 4, 3) temporary
    h = float(rc.max() + a_max + rf.max()) * (1.0 + 1e-9)     # largest centre-centre reach
    lo = fc.min(axis=0)
    span = fc.max(axis=0) - lo
    # at most ~4M grid cells: coarser cells only lengthen the scan, never miss a face
    h = max(h, float(np.cbrt(np.prod(span + h) / 4.0e6)))
    dims = np.maximum((span // h).astype(np.int64) + 1, 1)
    ijk = np.minimum(((fc - lo) // h).astype(np.int64), dims - 1)
    key = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]
    order = np.argsort(key, kind="stable")
    start = np.zeros(int(np.prod(dims)) + 1, dtype=np.int64)
    np.cumsum(np.bincount(key, minlength=int(np.prod(dims))), out=start[1:])
    args = (mesh.centroids, rc, float(a_max), fc[order], rf[order],
            np.ascontiguousarray(fx[order]), start, lo, float(h), dims,
            np.ascontiguousarray(wf[order]))
    counts = np.zeros(n, dtype=np.int64)
    run_chunks(_grid_pairs, n, *args, counts, counts, False)
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=ptr[1:])
    if ptr[-1] > MAX_WALL_PAIRS:
        raise WallListError(
            f"the wall lists for particle radius {a_max:.4g} m would hold {int(ptr[-1]):,} "
            f"(tet, face) pairs ({ptr[-1] / n:.0f} wall faces per tet, more than "
            f"{MAX_WALL_PAIRS:,} in all): the particles are not small against the mesh's "
            "cells and walls")
    idx = np.empty(int(ptr[-1]), dtype=np.int64)
    run_chunks(_grid_pairs, n, *args, ptr, idx, True)
    return ptr, idx


@nb.njit(cache=True, nogil=True)
def _grid_pairs(cc, rc, a_max, fc, rf, fx, start, lo, h, dims, face_of, ptr_or_count, out,
                fill, c0, c1):
    """Count (fill=False: ptr_or_count is the (C,) count array) or list (fill=True:
    ptr_or_count is wall_ptr, out receives the boundary-face indices face_of[f] of the
    local face numbers f, ascending per tet) the wall faces within rc + a_max of the
    centroids of tets c0 <= c < c1."""
    for c in range(c0, c1):
        px, py, pz = cc[c, 0], cc[c, 1], cc[c, 2]
        r_test = rc[c] + a_max
        ci = np.int64(math.floor((px - lo[0]) / h))
        cj = np.int64(math.floor((py - lo[1]) / h))
        ck = np.int64(math.floor((pz - lo[2]) / h))
        k = ptr_or_count[c] if fill else 0
        for i in range(max(ci - 1, 0), min(ci + 2, dims[0])):
            for j in range(max(cj - 1, 0), min(cj + 2, dims[1])):
                for m in range(max(ck - 1, 0), min(ck + 2, dims[2])):
                    g = (i * dims[1] + j) * dims[2] + m
                    for f in range(start[g], start[g + 1]):
                        dc = math.sqrt((px - fc[f, 0]) ** 2 + (py - fc[f, 1]) ** 2
                                       + (pz - fc[f, 2]) ** 2)
                        if dc > r_test + rf[f]:
                            continue
                        qx, qy, qz = closest_point_triangle(px, py, pz, fx[f])
                        d = math.sqrt((px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2)
                        if d <= r_test:
                            if fill:
                                out[k] = face_of[f]
                            k += 1
        if not fill:
            ptr_or_count[c] = k
        else:
            # ascending face indices (an insertion sort: a tet lists a few faces)
            for j in range(ptr_or_count[c] + 1, k):
                x = out[j]
                m = j - 1
                while m >= ptr_or_count[c] and out[m] > x:
                    out[m + 1] = out[m]
                    m -= 1
                out[m + 1] = x


def wall_distance(mesh: TetMesh, wall_ptr: np.ndarray, wall_idx: np.ndarray,
                  cells: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, ...]:
    """Distance from each point to the nearest wall face listed for its tet.

    Args:
        cells: (N,) tet of each point; pts: (N, 3) [m].

    Returns:
        (distance (N,) [m] (inf where the tet lists no wall face), face (N,) boundary-face
        index or -1, nearest point (N, 3) [m], inward unit normal of that face (N, 3)).
    """
    n = pts.shape[0]
    d = np.empty(n)
    f = np.empty(n, dtype=np.int64)
    q = np.zeros((n, 3))
    run_chunks(_wall_distance_many, n, wall_ptr, wall_idx, mesh.bface_xyz,
               np.ascontiguousarray(cells, np.int64), np.ascontiguousarray(pts, np.float64),
               d, f, q)
    nrm = np.where(f[:, None] >= 0, mesh.bface_normal[np.maximum(f, 0)], 0.0)
    return d, f, q, nrm


@nb.njit(cache=True, nogil=True)
def _wall_distance_many(wall_ptr, wall_idx, bface_xyz, cells, pts, d, f, q, k0, k1):
    for i in range(k0, k1):
        dd, ff, qx, qy, qz = nearest_wall(wall_ptr, wall_idx, bface_xyz, cells[i],
                                          pts[i, 0], pts[i, 1], pts[i, 2])
        d[i] = dd
        f[i] = ff
        q[i, 0] = qx
        q[i, 1] = qy
        q[i, 2] = qz


# -------------------------------------------------------------------- cache
def mesh_hash(files: list[Path]) -> str:
    """SHA-1 of the mesh files' contents (and the cache format version)."""
    h = hashlib.sha1(f"cfpd-tetmesh-v{CACHE_VERSION}".encode())
    for p in sorted(files):
        h.update(p.name.encode())
        with open(p, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 22), b""):
                h.update(block)
    return h.hexdigest()[:16]


def save_tetmesh(mesh: TetMesh, path: Path) -> None:
    """Write a TetMesh to ``path`` (.npz, uncompressed, so loading is a memory copy)."""
    from .io.atomic import atomic_path

    arrays = {f.name: getattr(mesh, f.name) for f in fields(mesh)
              if f.name not in ("patch_names", "patch_types")}
    arrays["patch_names"] = np.array(mesh.patch_names)
    arrays["patch_types"] = np.array(mesh.patch_types)
    with atomic_path(path) as tmp:  # never a partial entry
        np.savez(tmp, **arrays)


def load_tetmesh(path: Path) -> TetMesh:
    """Read a TetMesh written by ``save_tetmesh``."""
    with np.load(path) as z:
        kw = {k: z[k] for k in z.files}
    kw["patch_names"] = [str(s) for s in kw["patch_names"]]
    kw["patch_types"] = [str(s) for s in kw["patch_types"]]
    return TetMesh(**kw)


def tetmesh_from_tets(points: np.ndarray, tets: np.ndarray, patch_of_face=None,
                      patch_names: list | None = None,
                      patch_types: list | None = None) -> TetMesh:
    """A TetMesh from bare points (P, 3) [m] and tets (C, 4), e.g. a hand-made mesh.

    Face neighbours are found by matching sorted face keys.  ``patch_of_face`` maps the
    (B, 3, 3) boundary-triangle coordinates to (B,) patch indices; by default every
    boundary face is on patch 0 ``walls`` of type ``wall``.
    """
    points = np.asarray(points, dtype=np.float64)
    tets = np.array(tets, dtype=np.int64)
    x = points[tets]
    det = np.einsum("ij,ij->i", np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), x[:, 3] - x[:, 0])
    flip = det < 0
    tets[flip, 1], tets[flip, 2] = tets[flip, 2].copy(), tets[flip, 1].copy()
    n = tets.shape[0]
    opp = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])
    fv = tets[:, opp].reshape(-1, 3)                   # face k of tet c at row 4c + k
    key = np.sort(fv, axis=1)
    order = np.lexsort(key.T[::-1])
    ks = key[order]
    same = np.all(ks[1:] == ks[:-1], axis=1)
    neighbours = np.full(4 * n, -1, dtype=np.int64)
    i = np.flatnonzero(same)
    a, b = order[i], order[i + 1]
    neighbours[a] = b // 4
    neighbours[b] = a // 4
    bnd = np.flatnonzero(neighbours < 0)
    bfaces = fv[bnd]
    bface_tet = bnd // 4
    neighbours[bnd] = -(np.arange(bnd.size) + 1)
    bx = points[bfaces]
    if patch_of_face is None:
        bpatch = np.zeros(bnd.size, dtype=np.int32)
        patch_names = patch_names or ["walls"]
        patch_types = patch_types or ["wall"]
    else:
        bpatch = np.asarray(patch_of_face(bx), dtype=np.int32)
    return build_tetmesh(points, tets, neighbours.reshape(n, 4), bfaces, bpatch, bface_tet,
                         patch_names, patch_types)
