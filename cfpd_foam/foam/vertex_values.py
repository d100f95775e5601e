"""Vertex values of a cell-centred OpenFOAM field that honour its boundary values.

Scheme (per vertex v, for each component of the field):

1. *Interior reconstruction.*  A weighted least-squares linear fit
   f(x) = f_v + g . (x - x_v) through the values at the centres of the cells
   that share v, and, for boundary vertices, through the face-centre values of
   the adjacent boundary faces whose patch is not Dirichlet (zeroGradient faces
   carry the owner-cell value, ``calculated`` faces their written value).
   Weights are 1/|x - x_v|^2; the fit is exact for linear fields, so it is
   second-order accurate, unlike the plain averages of VTK or foamToVTK.  A
   small Tikhonov term on g keeps the 4x4 normal equations regular at corner
   vertices that see few samples (it only biases the fit towards the weighted
   mean there).
2. *Dirichlet override.*  A vertex on a face of a Dirichlet patch (fixedValue,
   noSlip, movingWallVelocity, ...) takes the mean of those faces' values: a
   no-slip wall vertex gets U = 0 exactly.  Where a vertex touches Dirichlet
   faces of several patches, the faces of ``wall``-type patches win (the rim
   vertex between a wall and a uniform inlet is a wall vertex, U = 0).
"""

from __future__ import annotations

import numpy as np

# boundary conditions whose face values are imposed (Dirichlet) on U
DIRICHLET_BCS = {
    "fixedValue", "noSlip", "movingWallVelocity", "uniformFixedValue",
    "flowRateInletVelocity", "surfaceNormalFixedValue", "rotatingWallVelocity",
    "codedFixedValue", "timeVaryingMappedFixedValue", "fixedMeanOutletInlet",
    "pressureInletVelocity", "translatingWallVelocity",
}

_TIKHONOV = 1e-6


def face_centres(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) centroids [m] of triangles ``faces`` (F, 3)."""
    return points[faces].mean(axis=1)


def vertex_values(
    points: np.ndarray,
    tets: np.ndarray,
    cell_values: np.ndarray,
    bfaces: np.ndarray,
    bface_values: np.ndarray,
    bface_dirichlet: np.ndarray,
    bface_priority: np.ndarray,
    cell_grad: np.ndarray | None = None,
    bface_grad: np.ndarray | None = None,
    vert_grad: np.ndarray | None = None,
) -> np.ndarray:
    """Vertex values of a cell-centred field (see the module docstring for the scheme).

    Args:
        points: (P, 3) vertex positions [m].
        tets: (C, 4) vertex indices per cell.
        cell_values: (C, K) cell-centre values (K components, any unit).
        bfaces: (B, 3) boundary triangles.
        bface_values: (B, K) boundary face values.
        bface_dirichlet: (B,) bool, the face's value is imposed.
        bface_priority: (B,) int, among Dirichlet faces at one vertex only those of the
            highest priority count (2 for wall patches, 1 otherwise).
        cell_grad, bface_grad, vert_grad: optional gradients of the field, (C, K, 3),
            (B, K, 3) and (P, K, 3) (d f_k / d x_j) at cells, boundary faces and vertices.
            When given, each sample is first carried to the vertex with the trapezoidal
            Taylor step f + (g_sample + g_vertex)/2 . (x_v - x_sample), which is exact for
            quadratic fields, before the fit (removes the O(h^2) curvature bias of the
            plain linear fit, e.g. 2 % of the centre speed in a coarse Poiseuille pipe).

    Returns:
        (P, K) vertex values.
    """
    n_pts = points.shape[0]
    cell_values = cell_values.reshape(cell_values.shape[0], -1)
    bface_values = bface_values.reshape(bface_values.shape[0], -1)
    k = cell_values.shape[1]
    centres = points[tets].mean(axis=1)

    # samples: (vertex, position, source) triples; values are gathered one component
    # at a time from their source (cell or soft boundary face) to keep memory low
    soft = np.flatnonzero(~bface_dirichlet)
    n_cs = 4 * tets.shape[0]
    sv = np.concatenate([tets.ravel(), bfaces[soft].ravel()])
    src_cell = np.repeat(np.arange(tets.shape[0]), 4)
    src_face = np.repeat(soft, 3)
    dx = np.empty((sv.size, 3))
    dx[:n_cs] = centres[src_cell]
    dx[n_cs:] = face_centres(points, bfaces[src_face]) if soft.size else 0.0
    dx -= points[sv]                              # x_sample - x_vertex
    d2 = np.einsum("ij,ij->i", dx, dx)
    w = 1.0 / np.maximum(d2, 1e-300)
    corrected = cell_grad is not None
    if corrected:
        g_c = cell_grad.reshape(-1, k, 3)
        g_f = bface_grad.reshape(-1, k, 3)
        g_v = vert_grad.reshape(-1, k, 3)

    def sample_values(c: int) -> np.ndarray:
        f = np.concatenate([cell_values[src_cell, c], bface_values[src_face, c]])
        if corrected:
            # trapezoidal Taylor step to the vertex: f - (g_s + g_v)/2 . (x_s - x_v)
            for j in range(3):
                g = np.concatenate([g_c[src_cell, c, j], g_f[src_face, c, j]]) + g_v[sv, c, j]
                f -= 0.5 * g * dx[:, j]
        return f

    # normal equations of the weighted fit in the basis (1, dx/h), h = local scale; with
    # corrected samples the values are already carried to the vertex, so only the mean
    # is fitted (the gradient rows reduce to the Tikhonov term and give 0)
    wsum = np.bincount(sv, weights=w, minlength=n_pts)
    out = np.zeros((n_pts, k))
    used = wsum > 0
    if corrected:
        for c in range(k):
            out[used, c] = (np.bincount(sv, weights=w * sample_values(c), minlength=n_pts)[used]
                            / wsum[used])
    else:
        h = np.sqrt(np.bincount(sv, weights=w * d2, minlength=n_pts) / np.maximum(wsum, 1e-300))
        h = np.where(h > 0, h, 1.0)
        basis = np.empty((sv.size, 4))
        basis[:, 0] = 1.0
        basis[:, 1:] = dx / h[sv, None]
        A = np.zeros((n_pts, 4, 4))
        for i in range(4):
            for j in range(i, 4):
                A[:, i, j] = np.bincount(sv, weights=w * basis[:, i] * basis[:, j],
                                         minlength=n_pts)
                A[:, j, i] = A[:, i, j]
        for i in range(1, 4):
            A[:, i, i] += _TIKHONOV * wsum
        rhs = np.zeros((n_pts, 4, k))
        for c in range(k):
            wf = w * sample_values(c)
            for i in range(4):
                rhs[:, i, c] = np.bincount(sv, weights=wf * basis[:, i], minlength=n_pts)
        out[used] = np.linalg.solve(A[used], rhs[used])[:, 0, :]

    # Dirichlet override, highest priority per vertex
    if bface_dirichlet.any():
        dfaces = bfaces[bface_dirichlet]
        dval = bface_values[bface_dirichlet]
        dpri = bface_priority[bface_dirichlet]
        dv = dfaces.ravel()
        dp = np.repeat(dpri, 3)
        vmax = np.full(n_pts, -1)
        np.maximum.at(vmax, dv, dp)
        keep = dp == vmax[dv]
        dv = dv[keep]
        vals = np.repeat(dval, 3, axis=0)[keep]
        cnt = np.bincount(dv, minlength=n_pts)
        hit = cnt > 0
        for c in range(k):
            s = np.bincount(dv, weights=vals[:, c], minlength=n_pts)
            out[hit, c] = s[hit] / cnt[hit]
    return out
