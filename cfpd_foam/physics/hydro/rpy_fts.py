"""Rotne-Prager-Yamakawa grand mobility at the FTS level (forces, torques, stresslets).

The grand mobility M (11N x 11N) of N rigid spheres maps the forces F_j, torques T_j and
stresslets S_j the spheres exert on the fluid to their velocities relative to the
ambient flow (chapter Eqs. 24-26; Durlofsky, Brady & Bossis, J. Fluid Mech. 180, 21,
1987), in particle-major order of 11 components per sphere::

    [u_i - U(x_i), w_i - Omega(x_i), -E(x_i)] = M . [F_j, T_j, S_j]

A stresslet is a symmetric traceless 3 x 3 tensor, written in the orthonormal basis Y_k
(k = 0..4, Y_k : Y_l = delta_kl) of ``BASIS``: s_k = S : Y_k, and the strain row holds
e_k = E : Y_k.  With this basis M is symmetric as a matrix.  For rigid spheres the third
row fixes the stresslets, S = M_SS^-1 (-E - M_SF [F, T]), and eliminating them leaves the
FT mobility and the strain velocity

    M_eff = M_FF - M_FS M_SS^-1 M_SF,      U_E = -M_FS M_SS^-1 e,

(``fts_reduce``), so that particles in a straining flow disturb each other: this is the
resistance term R_FE . E of the chapter's Eq. 26 in mobility form.

Blocks (r = x_i - x_j, e = r / |r|; Wajnryb, Zuk, Ekiel-Jezewska & Szymczak, J. Fluid
Mech. 731, R3, 2013: each block is the Oseen tensor T = (I + e e)/(8 pi mu r) under the
Faxen operators (1 + a^2/6 lap) for translation, (1 + a^2/10 lap) for strain and
stresslet, curl / 2 for rotation; lap^2 T = 0 away from r = 0 so the operators add):

- F, T rows and columns: the FT blocks of ``rpy`` (Zuk et al. 2014), unchanged;
- u_i from S_j:  [3 e (e.S.e) / r^2 + c_ud (12 S.e - 30 e (e.S.e)) / r^4] / (8 pi mu),
  c_ud = a_i^2/6 + a_j^2/10 (the field -d_c T_ab S_bc of a force dipole plus its
  Faxen terms; with a_i -> 0 it is the exact disturbance of a rigid sphere in a
  straining flow, Batchelor 1967 Eq. 4.11.15, which is tested);
- w_i from S_j:  3 (S.e) x e / (8 pi mu r^3) (the vorticity / 2 of that field);
- strain at i from S_j (sym grad of the dipole field, Faxen factor c_dd = (a_i^2 +
  a_j^2)/10):
  [3 I (eSe) + 3 (e Se + Se e) - 15 e e (eSe)] / r^3
  + c_dd [12 S - 60 (e Se + Se e) - 30 I (eSe) + 210 e e (eSe)] / r^5, over 8 pi mu;
- the strain rows from F_j and T_j are the transposes of the u and w rows of the (j, i)
  pair (the matrix is symmetric, Lorentz reciprocity);
- self: the FT self mobilities and 1 / ((20/3) pi mu a^3) on the stresslet (Einstein's
  stresslet of a rigid sphere, S = -(20/3) pi mu a^3 E).

Overlapping pairs, r < a_i + a_j: the FT blocks are the regularised ones of ``rpy``.  The
blocks with a stresslet index are the same averages of the Oseen tensor over the
overlapping spheres (the generalised RPY of Wajnryb et al. 2013), evaluated here from
Zuk et al.'s regularised surface-surface average K_SS(r; a, b) = A I + B e e (``rpy``):
a dipole on a sphere's surface, (3 / 4 pi a^3) S.n, and the strain read-out, the
volume average of grad u, turn surface averages into volume averages by the divergence
theorem, so that

    u_i from S_j = -d_c K_SV,ab S_bc,    strain_i from S_j = -sym d_d d_c K_VV,ab S_bc,
    w_i from S_j = 1/2 curl (-d_c K_VV,ab S_bc),

K_SV (K_VV) the average of K_SS over the radii of sphere j (of both spheres) with the
weight 3 rho^2 / a^3.  K_SS is a piecewise polynomial in the radii between the regime
boundaries, so Gauss-Legendre quadrature split at them is exact to round-off; the
derivatives in r are central differences (step 1e-3 min(a_i, a_j); error ~1e-7
relative).  For separated spheres these averages are the far-field forms above (tested),
so the whole matrix is one positive kernel's Gram matrix and positive definite (tested
on 10^3 random overlapping clusters).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from cfpd_foam.physics.hydro.rpy import _check, _pair_block, _self_block, pair_scalars


def _basis() -> np.ndarray:
    """(5, 3, 3) orthonormal basis of the symmetric traceless tensors."""
    s2 = 1.0 / math.sqrt(2.0)
    s6 = 1.0 / math.sqrt(6.0)
    y = np.zeros((5, 3, 3))
    y[0] = np.diag([s2, -s2, 0.0])
    y[1] = np.diag([s6, s6, -2.0 * s6])
    y[2, 0, 1] = y[2, 1, 0] = s2
    y[3, 0, 2] = y[3, 2, 0] = s2
    y[4, 1, 2] = y[4, 2, 1] = s2
    return y


BASIS = _basis()
NC = 11  # components per sphere: u (3), w (3), strain (5)


def strain_components(strain: np.ndarray) -> np.ndarray:
    """e (N, 5) = E : Y_k of rate-of-strain tensors (N, 3, 3) [1/s] (their symmetric
    traceless part; the trace of an incompressible flow's E is zero up to the
    interpolation)."""
    strain = np.asarray(strain, dtype=np.float64)
    sym = 0.5 * (strain + np.swapaxes(strain, 1, 2))
    return np.einsum("nab,kab->nk", sym, BASIS)


@nb.njit(cache=True, inline="always")
def _u_from_dipole(e, inv_r, c_ud, s, out):
    """out (3,) = 8 pi mu u from the dipole S (3, 3) at distance 1/inv_r, direction e."""
    se0 = s[0, 0] * e[0] + s[0, 1] * e[1] + s[0, 2] * e[2]
    se1 = s[1, 0] * e[0] + s[1, 1] * e[1] + s[1, 2] * e[2]
    se2 = s[2, 0] * e[0] + s[2, 1] * e[1] + s[2, 2] * e[2]
    ese = e[0] * se0 + e[1] * se1 + e[2] * se2
    i2 = inv_r * inv_r
    i4 = i2 * i2
    se = (se0, se1, se2)
    for a in range(3):
        out[a] = 3.0 * e[a] * ese * i2 + c_ud * (12.0 * se[a] - 30.0 * e[a] * ese) * i4


@nb.njit(cache=True, inline="always")
def _w_from_dipole(e, inv_r, s, out):
    """out (3,) = 8 pi mu w = 3 (S.e) x e / r^3."""
    se0 = s[0, 0] * e[0] + s[0, 1] * e[1] + s[0, 2] * e[2]
    se1 = s[1, 0] * e[0] + s[1, 1] * e[1] + s[1, 2] * e[2]
    se2 = s[2, 0] * e[0] + s[2, 1] * e[1] + s[2, 2] * e[2]
    c = 3.0 * inv_r * inv_r * inv_r
    out[0] = c * (se1 * e[2] - se2 * e[1])
    out[1] = c * (se2 * e[0] - se0 * e[2])
    out[2] = c * (se0 * e[1] - se1 * e[0])


@nb.njit(cache=True, inline="always")
def _strain_from_dipole(e, inv_r, c_dd, s, out):
    """out (3, 3) = 8 pi mu x the Faxen-averaged rate of strain of the dipole field."""
    se = np.empty(3)
    for a in range(3):
        se[a] = s[a, 0] * e[0] + s[a, 1] * e[1] + s[a, 2] * e[2]
    ese = e[0] * se[0] + e[1] * se[1] + e[2] * se[2]
    i3 = inv_r * inv_r * inv_r
    i5 = i3 * inv_r * inv_r
    for a in range(3):
        for d in range(3):
            dl = 1.0 if a == d else 0.0
            sym = e[a] * se[d] + e[d] * se[a]
            ee = e[a] * e[d]
            out[a, d] = (3.0 * dl * ese + 3.0 * sym - 15.0 * ee * ese) * i3 + c_dd * (
                12.0 * s[a, d] - 60.0 * sym - 30.0 * dl * ese + 210.0 * ee * ese
            ) * i5


@nb.njit(cache=True, inline="always")
def _dipole_rows(xi, xj, ai, aj, mu, basis, ud, wd, dd):
    """The columns S_j of the rows (u_i, w_i, strain_i): ud (3, 5), wd (3, 5), dd (5, 5)
    [SI], for spheres i, j at xi, xj with radii ai, aj."""
    rx = xi[0] - xj[0]
    ry = xi[1] - xj[1]
    rz = xi[2] - xj[2]
    r = math.sqrt(rx * rx + ry * ry + rz * rz)
    ud[:, :] = 0.0
    wd[:, :] = 0.0
    dd[:, :] = 0.0
    if r == 0.0:
        return
    e = np.empty(3)
    e[0] = rx / r
    e[1] = ry / r
    e[2] = rz / r
    inv_r = 1.0 / r
    c8 = 1.0 / (8.0 * math.pi * mu)
    c_ud = ai * ai / 6.0 + aj * aj / 10.0
    c_dd = (ai * ai + aj * aj) / 10.0
    u = np.empty(3)
    w = np.empty(3)
    st = np.empty((3, 3))
    for k in range(5):
        s = basis[k]
        _u_from_dipole(e, inv_r, c_ud, s, u)
        _w_from_dipole(e, inv_r, s, w)
        _strain_from_dipole(e, inv_r, c_dd, s, st)
        for a in range(3):
            ud[a, k] = c8 * u[a]
            wd[a, k] = c8 * w[a]
        for m in range(5):
            acc = 0.0
            for a in range(3):
                for d in range(3):
                    acc += basis[m, a, d] * st[a, d]
            dd[m, k] = c8 * acc


_GX, _GW = np.polynomial.legendre.leggauss(8)
FD_STEP = 1.0e-3  # central-difference step of the overlapping blocks, in min(a_i, a_j)


@nb.njit(cache=True)
def _breaks(lo, hi, b0, b1, b2, b3, out):
    """Sorted breakpoints lo, (b0..b3 inside (lo, hi)), hi into out; returns their count."""
    out[0] = lo
    k = 1
    for b in (b0, b1, b2, b3):
        if lo < b < hi:
            out[k] = b
            k += 1
    out[k] = hi
    k += 1
    for p in range(1, k):  # insertion sort (at most 6 entries)
        v = out[p]
        q = p - 1
        while q >= 0 and out[q] > v:
            out[q + 1] = out[q]
            q -= 1
        out[q + 1] = v
    return k


@nb.njit(cache=True)
def _sv_scalars(r, ai, aj, gx, gw, bp):
    """(A, B) [mu = 1] of K_SV: the surface average over sphere i of the Oseen tensor,
    volume averaged over sphere j (radius aj) with weight 3 rho^2 / aj^3 (bp: scratch
    (6,))."""
    nb_ = _breaks(0.0, aj, abs(r - ai), r + ai, -1.0, -1.0, bp)
    sa = 0.0
    sb = 0.0
    for p in range(nb_ - 1):
        lo = bp[p]
        hi = bp[p + 1]
        h = 0.5 * (hi - lo)
        for g in range(gx.shape[0]):
            rho = lo + h * (gx[g] + 1.0)
            att, btt, _ar, _br, _g1, _g2 = pair_scalars(r, ai, rho, 1.0)
            wgt = gw[g] * h * rho * rho
            sa += wgt * att
            sb += wgt * btt
    c = 3.0 / aj**3
    return c * sa, c * sb


@nb.njit(cache=True)
def _vv_scalars(r, ai, aj, gx, gw):
    """(A, B) [mu = 1] of K_VV: K_SS volume averaged over both spheres."""
    bp = np.empty(6)
    bq = np.empty(6)
    nb_ = _breaks(0.0, ai, r, r + aj, r - aj, aj - r, bp)
    sa = 0.0
    sb = 0.0
    for p in range(nb_ - 1):
        lo = bp[p]
        hi = bp[p + 1]
        h = 0.5 * (hi - lo)
        for g in range(gx.shape[0]):
            sig = lo + h * (gx[g] + 1.0)
            a1, b1 = _sv_scalars(r, sig, aj, gx, gw, bq)
            wgt = gw[g] * h * sig * sig
            sa += wgt * a1
            sb += wgt * b1
    c = 3.0 / ai**3
    return c * sa, c * sb


@nb.njit(cache=True)
def _kernel(x0, x1, x2, ai, aj, vv, gx, gw, out):
    """out (3, 3) = K_SV (vv False) or K_VV (vv True) at r = (x0, x1, x2), mu = 1."""
    r = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    if vv:
        a_, b_ = _vv_scalars(r, ai, aj, gx, gw)
    else:
        a_, b_ = _sv_scalars(r, ai, aj, gx, gw, np.empty(6))
    x = (x0, x1, x2)
    for p in range(3):
        for q in range(3):
            out[p, q] = b_ * x[p] * x[q] / (r * r) if r > 0.0 else 0.0
        out[p, p] += a_


@nb.njit(cache=True)
def _overlap_dipole_rows(xi, xj, ai, aj, mu, basis, gx, gw, ud, wd, dd, ud_t):
    """``_dipole_rows`` for an overlapping pair (module docstring), by quadrature, and
    ud_t (3, 5), the u_j-from-S_i block of the reversed pair (K_VV is symmetric in the
    radii and its Hessian even in r, so that the reversed pair's wd and dd are these)."""
    r0 = np.empty(3)
    for c in range(3):
        r0[c] = xi[c] - xj[c]
    h = FD_STEP * min(ai, aj)
    k0 = np.empty((3, 3))
    kp = np.empty((3, 3))
    km = np.empty((3, 3))
    grad = np.zeros((3, 3, 3))  # d_c K_SV,ab
    grad_t = np.zeros((3, 3, 3))  # the same, radii swapped, at -r
    hess = np.zeros((3, 3, 3, 3))  # d_c d_d K_VV,ab
    _kernel(r0[0], r0[1], r0[2], ai, aj, True, gx, gw, k0)
    for c in range(3):
        d = np.zeros(3)
        d[c] = h
        _kernel(r0[0] + d[0], r0[1] + d[1], r0[2] + d[2], ai, aj, False, gx, gw, kp)
        _kernel(r0[0] - d[0], r0[1] - d[1], r0[2] - d[2], ai, aj, False, gx, gw, km)
        for p in range(3):
            for q in range(3):
                grad[p, q, c] = (kp[p, q] - km[p, q]) / (2.0 * h)
        _kernel(-r0[0] + d[0], -r0[1] + d[1], -r0[2] + d[2], aj, ai, False, gx, gw, kp)
        _kernel(-r0[0] - d[0], -r0[1] - d[1], -r0[2] - d[2], aj, ai, False, gx, gw, km)
        for p in range(3):
            for q in range(3):
                grad_t[p, q, c] = (kp[p, q] - km[p, q]) / (2.0 * h)
        _kernel(r0[0] + d[0], r0[1] + d[1], r0[2] + d[2], ai, aj, True, gx, gw, kp)
        _kernel(r0[0] - d[0], r0[1] - d[1], r0[2] - d[2], ai, aj, True, gx, gw, km)
        for p in range(3):
            for q in range(3):
                hess[p, q, c, c] = (kp[p, q] - 2.0 * k0[p, q] + km[p, q]) / (h * h)
    k1 = np.empty((3, 3))
    k2 = np.empty((3, 3))
    for c in range(3):
        for e in range(c + 1, 3):
            d = np.zeros(3)
            d[c] = h
            f = np.zeros(3)
            f[e] = h
            _kernel(r0[0] + d[0] + f[0], r0[1] + d[1] + f[1], r0[2] + d[2] + f[2], ai, aj,
                    True, gx, gw, kp)
            _kernel(r0[0] + d[0] - f[0], r0[1] + d[1] - f[1], r0[2] + d[2] - f[2], ai, aj,
                    True, gx, gw, k1)
            _kernel(r0[0] - d[0] + f[0], r0[1] - d[1] + f[1], r0[2] - d[2] + f[2], ai, aj,
                    True, gx, gw, k2)
            _kernel(r0[0] - d[0] - f[0], r0[1] - d[1] - f[1], r0[2] - d[2] - f[2], ai, aj,
                    True, gx, gw, km)
            for p in range(3):
                for q in range(3):
                    v = (kp[p, q] - k1[p, q] - k2[p, q] + km[p, q]) / (4.0 * h * h)
                    hess[p, q, c, e] = v
                    hess[p, q, e, c] = v
    inv_mu = 1.0 / mu
    for k in range(5):
        s = basis[k]
        # u_a = -d_c K_SV,ab S_bc
        for a_ in range(3):
            acc = 0.0
            for b in range(3):
                for c in range(3):
                    acc -= grad[a_, b, c] * s[b, c]
            ud[a_, k] = acc * inv_mu
            acc = 0.0
            for b in range(3):
                for c in range(3):
                    acc -= grad_t[a_, b, c] * s[b, c]
            ud_t[a_, k] = acc * inv_mu
        # g_qp = d_p v_q with v_q = -d_c K_VV,qb S_bc
        gv = np.zeros((3, 3))
        for q in range(3):
            for p in range(3):
                acc = 0.0
                for b in range(3):
                    for c in range(3):
                        acc -= hess[q, b, c, p] * s[b, c]
                gv[q, p] = acc
        wd[0, k] = 0.5 * (gv[2, 1] - gv[1, 2]) * inv_mu
        wd[1, k] = 0.5 * (gv[0, 2] - gv[2, 0]) * inv_mu
        wd[2, k] = 0.5 * (gv[1, 0] - gv[0, 1]) * inv_mu
        for m in range(5):
            acc = 0.0
            for a_ in range(3):
                for d_ in range(3):
                    acc += basis[m, a_, d_] * 0.5 * (gv[a_, d_] + gv[d_, a_])
            dd[m, k] = acc * inv_mu


@nb.njit(cache=True)
def _fill_fts(pos, a, mu, basis, gx, gw, m):
    n = pos.shape[0]
    blk = np.zeros((6, 6))
    ud = np.zeros((3, 5))
    wd = np.zeros((3, 5))
    dd = np.zeros((5, 5))
    ud_t = np.zeros((3, 5))
    wd_t = np.zeros((3, 5))
    dd_t = np.zeros((5, 5))
    c_s = 1.0
    for i in range(n):
        oi = NC * i
        _self_block(a[i], mu, blk)
        for p in range(NC):
            for q in range(NC):
                m[oi + p, oi + q] = 0.0
        for p in range(6):
            for q in range(6):
                m[oi + p, oi + q] = blk[p, q]
        c_s = 1.0 / (20.0 / 3.0 * math.pi * mu * a[i] ** 3)
        for k in range(5):
            m[oi + 6 + k, oi + 6 + k] = c_s
        for j in range(i + 1, n):
            oj = NC * j
            _pair_block(pos[i], pos[j], a[i], a[j], mu, blk)
            dx = pos[i, 0] - pos[j, 0]
            dy = pos[i, 1] - pos[j, 1]
            dz = pos[i, 2] - pos[j, 2]
            if dx * dx + dy * dy + dz * dz < (a[i] + a[j]) ** 2:
                _overlap_dipole_rows(pos[i], pos[j], a[i], a[j], mu, basis, gx, gw, ud, wd,
                                     dd, ud_t)
                wd_t[:, :] = wd
                dd_t[:, :] = dd
            else:
                _dipole_rows(pos[i], pos[j], a[i], a[j], mu, basis, ud, wd, dd)
                _dipole_rows(pos[j], pos[i], a[j], a[i], mu, basis, ud_t, wd_t, dd_t)
            # (i, j) block: rows (u_i, w_i, e_i), columns (F_j, T_j, S_j)
            for p in range(6):
                for q in range(6):
                    m[oi + p, oj + q] = blk[p, q]
                    m[oj + q, oi + p] = blk[p, q]
            for p in range(3):
                for k in range(5):
                    # u_i, w_i from S_j, and their transposes (e_j from F_i, T_i)
                    m[oi + p, oj + 6 + k] = ud[p, k]
                    m[oi + 3 + p, oj + 6 + k] = wd[p, k]
                    m[oj + 6 + k, oi + p] = ud[p, k]
                    m[oj + 6 + k, oi + 3 + p] = wd[p, k]
                    # u_j, w_j from S_i, and e_i from F_j, T_j
                    m[oj + p, oi + 6 + k] = ud_t[p, k]
                    m[oj + 3 + p, oi + 6 + k] = wd_t[p, k]
                    m[oi + 6 + k, oj + p] = ud_t[p, k]
                    m[oi + 6 + k, oj + 3 + p] = wd_t[p, k]
            for k in range(5):
                for q in range(5):
                    v = 0.5 * (dd[k, q] + dd_t[q, k])
                    m[oi + 6 + k, oj + 6 + q] = v
                    m[oj + 6 + q, oi + 6 + k] = v


def fts_mobility(pos: np.ndarray, a: np.ndarray, mu: float) -> np.ndarray:
    """Dense FTS grand mobility (11N, 11N) [SI] of spheres at pos (N, 3) [m] with radii
    a (N,) [m] in a fluid of viscosity mu [Pa s] (module docstring); particle-major,
    11 components per sphere (u 3, w 3, strain 5 in ``BASIS``).  Memory 968 N^2 bytes."""
    pos, a = _check(pos, a, mu)
    n = pos.shape[0]
    m = np.empty((NC * n, NC * n))
    _fill_fts(pos, a, float(mu), BASIS, _GX, _GW, m)
    return m


def fts_reduce(m11: np.ndarray, e: np.ndarray | None = None) -> tuple:
    """Eliminate the stresslets of rigid spheres from an FTS grand mobility m11
    (11N, 11N): returns (M_eff (6N, 6N), U_E (6N,)), M_eff = M_FF - M_FS M_SS^-1 M_SF
    (symmetric positive definite if m11 is) and U_E = -M_FS M_SS^-1 e the velocities
    (u, w per sphere) [m/s, rad/s] driven by the ambient strain e (N, 5) [1/s] (zeros
    if e is None)."""
    from scipy.linalg import cho_factor, cho_solve

    n = m11.shape[0] // NC
    idx = np.arange(NC * n).reshape(n, NC)
    f = idx[:, :6].reshape(-1)
    s = idx[:, 6:].reshape(-1)
    mss = m11[np.ix_(s, s)]
    mfs = m11[np.ix_(f, s)]
    c = cho_factor(mss, lower=True)
    x = cho_solve(c, mfs.T)  # M_SS^-1 M_SF
    m_eff = m11[np.ix_(f, f)] - mfs @ x
    m_eff = 0.5 * (m_eff + m_eff.T)
    if e is None:
        u_e = np.zeros(6 * n)
    else:
        u_e = -mfs @ cho_solve(c, np.asarray(e, dtype=np.float64).reshape(-1))
    return m_eff, u_e


def fts_reduced_times(m11: np.ndarray, v: np.ndarray) -> np.ndarray:
    """M_eff v = M_FF v - M_FS M_SS^-1 M_SF v (6N,) for an FTS grand mobility m11
    (11N, 11N) and v (6N,), without forming M_eff (one Cholesky factor of M_SS and two
    triangular solves: the random finite difference's products)."""
    from scipy.linalg import cho_factor, cho_solve

    n = m11.shape[0] // NC
    idx = np.arange(NC * n).reshape(n, NC)
    f = idx[:, :6].reshape(-1)
    s = idx[:, 6:].reshape(-1)
    mfs = m11[np.ix_(f, s)]
    y = cho_solve(cho_factor(m11[np.ix_(s, s)], lower=True), mfs.T @ v)
    return m11[np.ix_(f, f)] @ v - mfs @ y
