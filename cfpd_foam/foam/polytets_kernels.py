"""Numba kernels of the polyMesh decomposition (``foam.polytets``): one pass per face,
cell or tet, no (N, 3) temporaries.

The face and cell geometry kernels do the arithmetic of the numpy formulas they replace
in the same order (sums per face or cell in the order of the faces, ``(p + q) + m``,
the cross products term by term, the dot product of the cell volumes as numpy's einsum
sums it), so the face centres, cell centres and volumes are the same numbers.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True, parallel=True)
def face_geometry(points, offsets, flat):
    """OpenFOAM's face centres (F, 3) [m] and area vectors (F, 3) [m^2]
    (``polytets.face_centres_areas``)."""
    n_f = offsets.size - 1
    ctr = np.empty((n_f, 3))
    area = np.empty((n_f, 3))
    for f in nb.prange(n_f):
        s = offsets[f]
        n = offsets[f + 1] - s
        if n == 3:
            a, b, c = flat[s], flat[s + 1], flat[s + 2]
            ux = points[b, 0] - points[a, 0]
            uy = points[b, 1] - points[a, 1]
            uz = points[b, 2] - points[a, 2]
            vx = points[c, 0] - points[a, 0]
            vy = points[c, 1] - points[a, 1]
            vz = points[c, 2] - points[a, 2]
            for j in range(3):
                ctr[f, j] = (points[a, j] + points[b, j] + points[c, j]) / 3.0
            area[f, 0] = 0.5 * (uy * vz - uz * vy)
            area[f, 1] = 0.5 * (uz * vx - ux * vz)
            area[f, 2] = 0.5 * (ux * vy - uy * vx)
            continue
        mx = my = mz = 0.0
        for i in range(s, s + n):
            p = flat[i]
            mx += points[p, 0]
            my += points[p, 1]
            mz += points[p, 2]
        mx /= n
        my /= n
        mz /= n
        cx = cy = cz = 0.0
        ax = ay = az = 0.0
        asum = 0.0
        for i in range(s, s + n):
            p = flat[i]
            q = flat[i + 1] if i + 1 < s + n else flat[s]
            px, py, pz = points[p, 0], points[p, 1], points[p, 2]
            qx, qy, qz = points[q, 0], points[q, 1], points[q, 2]
            ux, uy, uz = qx - px, qy - py, qz - pz
            vx, vy, vz = mx - px, my - py, mz - pz
            nx = uy * vz - uz * vy
            ny = uz * vx - ux * vz
            nz = ux * vy - uy * vx
            a = math.sqrt(nx * nx + ny * ny + nz * nz)
            cx += a * ((px + qx) + mx)
            cy += a * ((py + qy) + my)
            cz += a * ((pz + qz) + mz)
            asum += a
            ax += nx
            ay += ny
            az += nz
        if asum > 1e-300:
            d = 3.0 * asum
            ctr[f, 0] = cx / d
            ctr[f, 1] = cy / d
            ctr[f, 2] = cz / d
        else:
            ctr[f, 0] = mx
            ctr[f, 1] = my
            ctr[f, 2] = mz
        area[f, 0] = 0.5 * ax
        area[f, 1] = 0.5 * ay
        area[f, 2] = 0.5 * az
    return ctr, area


@nb.njit(cache=True)
def cell_geometry(fctr, farea, owner, neighbour, n_cells):
    """OpenFOAM's cell centres (C, 3) [m] and volumes (C,) [m^3]
    (``polytets.cell_centres_volumes``); each cell's sums run over its owned faces, then
    its neighbour faces, in face order."""
    n_f = owner.size
    n_int = neighbour.size
    est = np.zeros((n_cells, 3))
    cnt = np.zeros(n_cells, dtype=np.int64)
    for i in range(n_f + n_int):
        f = i if i < n_f else i - n_f
        c = owner[f] if i < n_f else neighbour[f]
        cnt[c] += 1
        for j in range(3):
            est[c, j] += fctr[f, j]
    for c in range(n_cells):
        d = max(cnt[c], 1)
        for j in range(3):
            est[c, j] /= d
    ctr = np.zeros((n_cells, 3))
    vol = np.zeros(n_cells)
    for i in range(n_f + n_int):
        f = i if i < n_f else i - n_f
        c = owner[f] if i < n_f else neighbour[f]
        sign = 1.0 if i < n_f else -1.0
        dx = fctr[f, 0] - est[c, 0]
        dy = fctr[f, 1] - est[c, 1]
        dz = fctr[f, 2] - est[c, 2]
        # (x + z) + y: the order of numpy's einsum, which gave these volumes before
        pyr3 = sign * ((farea[f, 0] * dx + farea[f, 2] * dz) + farea[f, 1] * dy)
        for j in range(3):
            ctr[c, j] += pyr3 * (0.75 * fctr[f, j] + 0.25 * est[c, j])
        vol[c] += pyr3
    for c in range(n_cells):
        if abs(vol[c]) > 1e-300:
            for j in range(3):
                ctr[c, j] /= vol[c]
        else:
            for j in range(3):
                ctr[c, j] = est[c, j]
        vol[c] /= 3.0
    return ctr, vol


@nb.njit(cache=True, inline="always")
def _six_vol(x, a, b, c, d):
    """6 x signed volume of (a, b, c, d): (x_b - x_a) x (x_c - x_a) . (x_d - x_a)."""
    ux = x[b, 0] - x[a, 0]
    uy = x[b, 1] - x[a, 1]
    uz = x[b, 2] - x[a, 2]
    vx = x[c, 0] - x[a, 0]
    vy = x[c, 1] - x[a, 1]
    vz = x[c, 2] - x[a, 2]
    wx = x[d, 0] - x[a, 0]
    wy = x[d, 1] - x[a, 1]
    wz = x[d, 2] - x[a, 2]
    return (uy * vz - uz * vy) * wx + (uz * vx - ux * vz) * wy + (ux * vy - uy * vx) * wz


@nb.njit(cache=True, parallel=True)
def fan_too_small(x, offsets, flat, owner, nbr, cvol, n_pts, min_fraction):
    """(F,) bool: a triangle of face f's fan from its first point gives, on the owner side
    or (internal faces) the neighbour side, a tet of 6 x volume <= 6 min_fraction x the
    cell's volume.  x: (P + C, 3) points then cell centres; nbr: (F,) neighbour or -1."""
    n_f = offsets.size - 1
    out = np.zeros(n_f, dtype=np.bool_)
    for f in nb.prange(n_f):
        s = offsets[f]
        o = owner[f]
        nb_ = nbr[f]
        lim_o = 6.0 * min_fraction * cvol[o]
        lim_n = 6.0 * min_fraction * cvol[nb_] if nb_ >= 0 else 0.0
        a = flat[s]
        for i in range(offsets[f + 1] - s - 2):
            b = flat[s + 1 + i]
            c = flat[s + 2 + i]
            if -_six_vol(x, a, b, c, n_pts + o) <= lim_o:
                out[f] = True
                break
            if nb_ >= 0 and _six_vol(x, a, b, c, n_pts + nb_) <= lim_n:
                out[f] = True
                break
    return out


@nb.njit(cache=True, parallel=True)
def six_volumes(x, tets):
    """(T,) 6 x signed volume of each tet (T, 4) of the points x (P, 3)."""
    n = tets.shape[0]
    out = np.empty(n)
    for t in nb.prange(n):
        out[t] = _six_vol(x, tets[t, 0], tets[t, 1], tets[t, 2], tets[t, 3])
    return out


@nb.njit(cache=True)
def _match_cell(tets, ts, n_x, keys, who, neighbours, bad, c):
    """Pair the (lo, hi) edges of faces 0-2 of the tets ``ts`` of one cell."""
    m = 0
    for t in ts:
        for k in range(3):
            # face k of (a, b, c, centre) holds the edge of the two others of a, b, c
            u = tets[t, 1] if k == 0 else tets[t, 0]
            v = tets[t, 1] if k == 2 else tets[t, 2]
            keys[m] = min(u, v) * n_x + max(u, v)
            who[m] = 3 * t + k
            m += 1
    order = np.argsort(keys[:m])
    if m % 2:
        bad[c] = True
        return
    for r in range(0, m, 2):
        p, q = order[r], order[r + 1]
        if keys[p] != keys[q]:
            bad[c] = True
            return
        tp, kp = who[p] // 3, who[p] % 3
        tq, kq = who[q] // 3, who[q] % 3
        neighbours[tp, kp] = tq
        neighbours[tq, kq] = tp


@nb.njit(cache=True, parallel=True)
def edge_neighbours(tets, tet_cell, n_cells, n_x, neighbours, n_chunks):
    """Fill faces 0-2 of ``neighbours`` (T, 4): the tet of the same cell that shares the
    face's edge (vertices other than the cell centre, vertex 3).  Returns (C,) bool, the
    cells whose edges do not pair up (the decomposition is not closed there).  The cells
    are processed in n_chunks parallel ranges, each with its own scratch arrays."""
    n_t = tets.shape[0]
    cnt = np.zeros(n_cells + 1, dtype=np.int64)
    for t in range(n_t):
        cnt[tet_cell[t] + 1] += 1
    ptr = np.cumsum(cnt)
    fill = ptr[:-1].copy()
    by_cell = np.empty(n_t, dtype=np.int64)
    for t in range(n_t):
        c = tet_cell[t]
        by_cell[fill[c]] = t
        fill[c] += 1
    bad = np.zeros(n_cells, dtype=np.bool_)
    big = 0
    for c in range(n_cells):
        big = max(big, ptr[c + 1] - ptr[c])
    step = (n_cells + n_chunks - 1) // n_chunks
    for w in nb.prange(n_chunks):
        keys = np.empty(3 * big, dtype=np.int64)
        who = np.empty(3 * big, dtype=np.int64)
        for c in range(w * step, min((w + 1) * step, n_cells)):
            _match_cell(tets, by_cell[ptr[c]:ptr[c + 1]], n_x, keys, who, neighbours, bad, c)
    return bad
