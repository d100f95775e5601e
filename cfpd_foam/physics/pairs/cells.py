"""Pair search in O(N) memory: a cell list with sorted cell keys.

Space is cut into cubes of side ``h >= 2 max(a) + reach`` (over the active particles),
so that every pair with ``|r_i - r_j| < a_i + a_j + reach`` lies in the same or in
neighbouring cubes.  Each active particle gets the integer key of its cube,
``(c_x << (b_y + b_z)) | (c_y << b_z) | c_z`` with c counted from the lowest corner of
the particles' bounding box and b the bits that the box needs along each axis; the
particles are sorted by key (LSD radix sort, O(N)), so that only occupied cubes exist
(memory O(N) for any size of the domain).  If the box spans more than 2^21 - 2
cubes along an axis the cubes are made larger (still correct, only more candidates).

For each occupied cube the 13 neighbour cubes of larger key (half of the 26) are found in
the sorted keys: with this key order the cubes (c_x + o_x, c_y + o_y, c_z - 1 .. c_z + 1)
are consecutive, so 4 ranges of 3 cubes plus (c_x, c_y, c_z + 1) cover them, and the
start of each range only grows from one occupied cube to the next, so 5 pointers sweep
the keys once (a merge, no search).  Each pair is tested once with the exact
distance; the output is sorted by (I, J).  Time O(N + pairs) for the search, plus
O(pairs log pairs) for sorting its output.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["candidate_pairs"]

_BITS = 21
_MAXC = (1 << _BITS) - 2  # largest cube coordinate, so that c + 1 still fits


@nb.njit(cache=True, inline="always")
def _key(cx, cy, cz, by, bz):
    return (cx << (by + bz)) | (cy << bz) | cz


@nb.njit(cache=True)
def _radix_argsort(keys, bits):
    """Permutation sorting the non-negative int64 ``keys`` of at most ``bits`` bits
    (LSD radix sort, 11-bit digits, stable; O(N) per digit)."""
    m = keys.shape[0]
    perm = np.arange(m)
    k = keys.copy()
    tk = np.empty_like(k)
    tp = np.empty_like(perm)
    count = np.empty(2049, dtype=np.int64)
    shift = 0
    while shift < bits:
        count[:] = 0
        for s in range(m):
            count[((k[s] >> shift) & 2047) + 1] += 1
        for d in range(2048):
            count[d + 1] += count[d]
        for s in range(m):
            d = (k[s] >> shift) & 2047
            tk[count[d]] = k[s]
            tp[count[d]] = perm[s]
            count[d] += 1
        k, tk = tk, k
        perm, tp = tp, perm
        shift += 11
    return perm


@nb.njit(cache=True)
def _search(xs, ys, zs, as_, orig, ckey, cstart, by, bz, lim, I, J):
    """The pairs within reach from the occupied cubes (ckey, cstart) of the particles in
    sorted slots, written to I, J (original indices, I < J, unsorted) as long as they
    fit; returns their number (call again with larger arrays if it exceeds their size)."""
    ncell = ckey.shape[0]
    cap = I.shape[0]
    n = 0
    cur = np.zeros(5, dtype=np.int64)  # the lower bounds only grow with c: merge-like sweep
    rlo = np.empty(14, dtype=np.int64)  # slot ranges of the cube and its 13 neighbours
    rhi = np.empty(14, dtype=np.int64)
    for c in range(ncell):
        k = ckey[c]
        cx = k >> (by + bz)
        cy = (k >> bz) & ((1 << by) - 1)
        cz = k & ((1 << bz) - 1)
        s0 = cstart[c]
        s1 = cstart[c + 1]
        rlo[0] = s0
        rhi[0] = s1
        ng = 1
        # 5 key ranges hold the 13 neighbour cubes with a larger key
        for q in range(5):
            if q == 4:
                klo = _key(cx, cy, cz + 1, by, bz)
                khi = klo
            else:
                ox = 0 if q == 3 else 1
                oy = 1 if q == 3 else q - 1
                ny = cy + oy
                if ny < 0:
                    continue
                klo = _key(cx + ox, ny, max(cz - 1, 0), by, bz)
                khi = _key(cx + ox, ny, cz + 1, by, bz)
            d = cur[q]
            while d < ncell and ckey[d] < klo:
                d += 1
            cur[q] = d
            e = d
            while e < ncell and ckey[e] <= khi:
                e += 1
            if e > d:  # cubes d .. e-1 are consecutive slots
                rlo[ng] = cstart[d]
                rhi[ng] = cstart[e]
                ng += 1
        for s in range(s0, s1):
            xi = xs[s]
            yi = ys[s]
            zi = zs[s]
            ri = as_[s] + lim
            for g in range(ng):
                t0 = s + 1 if g == 0 else rlo[g]
                for t in range(t0, rhi[g]):
                    dx = xs[t] - xi
                    dy = ys[t] - yi
                    dz = zs[t] - zi
                    r = ri + as_[t]
                    if dx * dx + dy * dy + dz * dz < r * r:
                        if n < cap:
                            i = orig[s]
                            j = orig[t]
                            I[n] = min(i, j)
                            J[n] = max(i, j)
                        n += 1
    return n


@nb.njit(cache=True)
def candidate_pairs(pos: np.ndarray, a: np.ndarray, active: np.ndarray,
                    reach: float) -> tuple:
    """All pairs i < j of active particles with |r_i - r_j| < a_i + a_j + reach.

    Args:
        pos: (N, 3) float64 centres [m].
        a: (N,) float64 radii [m] >= 0.
        active: (N,) bool; inactive particles are never paired.
        reach: extra surface-to-surface distance [m] >= 0 (e.g. a force's range, or the
            largest relative displacement of a step).

    Returns:
        (I, J): two (P,) int64 arrays, I < J, sorted by (I, J).  Memory O(N + P) for any
        spread of the particles (sorted cell keys, module docstring).  Raises ValueError
        for mismatched shapes, a negative or non-finite reach, or an active particle with
        a non-finite centre or radius.
    """
    n = pos.shape[0]
    if pos.shape[1] != 3 or a.shape[0] != n or active.shape[0] != n:
        raise ValueError("candidate_pairs: pos must be (N, 3), a and active (N,)")
    if not (reach >= 0.0 and math.isfinite(reach)):
        raise ValueError("candidate_pairs: reach must be a finite number >= 0 [m]")
    m = 0
    amax = 0.0
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for i in range(n):
        if active[i]:
            for d in range(3):
                x = pos[i, d]
                if not math.isfinite(x):
                    raise ValueError("candidate_pairs: an active particle has a "
                                     "non-finite position")
                lo[d] = min(lo[d], x)
                hi[d] = max(hi[d], x)
            if not (a[i] >= 0.0 and math.isfinite(a[i])):
                raise ValueError("candidate_pairs: radii must be finite and >= 0 [m]")
            amax = max(amax, a[i])
            m += 1
    h = 2.0 * amax + reach
    if m < 2 or h <= 0.0:
        return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
    for d in range(3):  # at most _MAXC cubes along an axis (larger cubes stay correct)
        h = max(h, (hi[d] - lo[d]) / _MAXC * (1.0 + 1e-12))
    # bits per axis: the largest cube coordinate + 1 (a neighbour's) must fit
    b = np.empty(3, dtype=np.int64)
    for d in range(3):
        top = min(np.int64((hi[d] - lo[d]) / h), _MAXC) + 1
        b[d] = 1
        while (1 << b[d]) <= top:
            b[d] += 1
    by = b[1]
    bz = b[2]
    keys = np.empty(m, dtype=np.int64)
    idx = np.empty(m, dtype=np.int64)
    k = 0
    for i in range(n):
        if active[i]:
            cx = min(np.int64((pos[i, 0] - lo[0]) / h), _MAXC)
            cy = min(np.int64((pos[i, 1] - lo[1]) / h), _MAXC)
            cz = min(np.int64((pos[i, 2] - lo[2]) / h), _MAXC)
            keys[k] = _key(cx, cy, cz, by, bz)
            idx[k] = i
            k += 1
    perm = _radix_argsort(keys, b[0] + b[1] + b[2])
    skeys = keys[perm]
    orig = idx[perm]
    xs = np.empty(m)
    ys = np.empty(m)
    zs = np.empty(m)
    as_ = np.empty(m)
    for s in range(m):
        i = orig[s]
        xs[s] = pos[i, 0]
        ys[s] = pos[i, 1]
        zs[s] = pos[i, 2]
        as_[s] = a[i]
    ncell = 1
    for s in range(1, m):
        if skeys[s] != skeys[s - 1]:
            ncell += 1
    ckey = np.empty(ncell, dtype=np.int64)
    cstart = np.empty(ncell + 1, dtype=np.int64)
    c = 0
    ckey[0] = skeys[0]
    cstart[0] = 0
    for s in range(1, m):
        if skeys[s] != skeys[s - 1]:
            c += 1
            ckey[c] = skeys[s]
            cstart[c] = s
    cstart[ncell] = m
    I = np.empty(4 * m, dtype=np.int64)
    J = np.empty(4 * m, dtype=np.int64)
    total = _search(xs, ys, zs, as_, orig, ckey, cstart, by, bz, reach, I, J)
    if total > I.shape[0]:
        I = np.empty(total, dtype=np.int64)
        J = np.empty(total, dtype=np.int64)
        _search(xs, ys, zs, as_, orig, ckey, cstart, by, bz, reach, I, J)
    # sort by (I, J): one int64 key (n^2 < 2^63 for n < 3e9)
    pk = I[:total] * np.int64(n) + J[:total]
    pk.sort()
    I = np.empty(total, dtype=np.int64)
    J = np.empty(total, dtype=np.int64)
    for p in range(total):
        I[p] = pk[p] // n
        J[p] = pk[p] % n
    return I, J
