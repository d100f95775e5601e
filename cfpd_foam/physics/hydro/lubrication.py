"""Near-field lubrication between close pairs of unequal spheres (Stokesian-dynamics style).

The far-field grand resistance M^-1 (the inverse of the RPY mobility of ``rpy``) misses
the singular resistance of a thin fluid gap.  For each pair closer than the cut-off
xi_c, the leading singular terms of the exact two-sphere resistance (Jeffrey & Onishi,
J. Fluid Mech. 139, 261, 1984, Sections 3-6; Kim & Karrila, Microhydrodynamics, 1991,
Ch. 11) are added,

    R = M^-1 + sum_pairs [R_sing(xi) - R_sing(xi_c)],   xi = 2 (r - a_1 - a_2)/(a_1 + a_2),

so that the correction is continuous and vanishes at the cut-off (the O(1) parts of
the exact resistance are left to the far-field M^-1; Ball & Melrose, Physica A 247,
444, 1997, use the same subtraction).  With lambda = a_2 / a_1 and d the unit vector
from sphere 1 to sphere 2, the singular parts are, in Jeffrey & Onishi's normalisation
(A: 3 pi mu (a_a + a_b), B: pi mu (a_a + a_b)^2, C: pi mu (a_a + a_b)^3):

    X11A = g1(l)/xi + g2(l) ln(1/xi),  g1 = 2 l^2/(1+l)^3,  g2 = l (1 + 7 l + l^2)/(5 (1+l)^3)
    Y11A = g(l) ln(1/xi),              g = 4 l (2 + l + 2 l^2)/(15 (1+l)^3)
    Y11B = g(l) ln(1/xi),              g = -l (4 + l)/(5 (1+l)^2)
    Y11C = g(l) ln(1/xi),              g = 2 l/(5 (1+l))
    Y12C = g(l) ln(1/xi),              g = 4 l^2/(5 (1+l)^4)

and, by the symmetries of the two-sphere problem, X12A = -2/(1+l) X11A(l),
X22A = X11A(1/l) (the same for Y A), Y12B = -4/(1+l)^2 Y11B(l), Y21B = 4 l^2/(1+l)^2
Y11B(1/l), Y22B = -Y11B(1/l), Y22C = Y11C(1/l), Y21C = Y12C.  X C (rotation about the
line of centres) has no singular term.  For equal spheres these are the familiar
1/(4 xi) + 9/40 ln(1/xi), 1/6 ln, -1/4 ln, 1/5 ln and 1/20 ln.  Each pair's 12 x 12
block is symmetric and positive semi-definite (tested), so R stays positive definite.

The near-field strain coupling (FTS level): the singular parts of the force-strain and
torque-strain resistance functions (Jeffrey & Onishi 1984; Jeffrey, Phys. Fluids A 4,
16, 1992), minus their values at the cut-off,

    X11G = g1/xi + g2 ln(1/xi),  g1 = 3 l^2/(1+l)^3,  g2 = 3 l (1 + 12 l - 4 l^2)/(10 (1+l)^3)
    Y11G = g(l) ln(1/xi),        g = l (4 - l + 7 l^2)/(10 (1+l)^3)
    Y11H = g(l) ln(1/xi),        g = l (2 - l)/(10 (1+l)^2)
    Y12H = 8/(1+l)^3 g5(l) ln(1/xi),   g5 = l^2 (1 + 7 l)/(20 (1+l)^2)

with X12G = -4/(1+l)^2 X11G(l), X21G = 4 l^2/(1+l)^2 X11G(1/l), X22G = -X11G(1/l) (the
same for Y G), Y21H = Y12H(1/l), Y22H = Y11H(1/l), normalised by pi mu (a_a + a_b)^2 (G)
and pi mu (a_a + a_b)^3 (H).  By reciprocity the force and torque on sphere alpha from
the strain E_b at sphere beta are (d from sphere 1 to sphere 2, E symmetric traceless)

    F_a = pi mu (a_a + a_b)^2 [XG_ba (d.E_b.d) d + 2 YG_ba (E_b.d - (d.E_b.d) d)]
    T_a = 2 pi mu (a_a + a_b)^3 YH_ba d x (E_b.d),

the lubrication part of R_FE . E (``strain_force``).  For a uniform E these sums are
exactly the lubrication resistance above applied to the ambient velocities E.x_b of the
centres, -R_lub . (E.x_b, 0) (a pair held still in a strain feels no singular force:
the surfaces do not move relative to each other), times (a_1 + a_2)/r; this ties the
G and H coefficients to the A and B ones and is tested.  It fixes only the sums over
beta, which a uniform strain sees; the split between the strains of the two spheres
(for a non-uniform E) is Jeffrey & Onishi's.

Contact and overlap: xi is clamped at ``XI_MIN`` (the pairs are counted), so that the
resistance stays finite and the step never produces NaN.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from cfpd_foam.physics.hydro.rpy_fts import BASIS

# gaps xi below this (contact, overlap) are evaluated at it
XI_MIN = 1.0e-4


@nb.njit(cache=True, inline="always")
def _coefs(lam: float) -> tuple:
    """(g1 XA, g2 XA, g YA, g YB, g YC 11, g YC 12) of Jeffrey & Onishi at radius ratio
    lam = a_2 / a_1."""
    lp = 1.0 + lam
    lp3 = lp * lp * lp
    return (
        2.0 * lam * lam / lp3,
        lam * (1.0 + 7.0 * lam + lam * lam) / (5.0 * lp3),
        4.0 * lam * (2.0 + lam + 2.0 * lam * lam) / (15.0 * lp3),
        -lam * (4.0 + lam) / (5.0 * lp * lp),
        2.0 * lam / (5.0 * lp),
        4.0 * lam * lam / (5.0 * lp3 * lp),
    )


@nb.njit(cache=True)
def pair_functions(xi: float, xi_c: float, lam: float) -> np.ndarray:
    """The singular resistance functions minus their value at the cut-off, (2, 2, 5):
    [alpha, beta] x (XA, YA, YB, YC, unused) in Jeffrey & Onishi's normalisation, for the
    gap xi (clamped at XI_MIN), cut-off xi_c, lam = a_2 / a_1.  Zero for xi >= xi_c."""
    out = np.zeros((2, 2, 5))
    if xi >= xi_c:
        return out
    x = max(xi, XI_MIN)
    inv = 1.0 / x - 1.0 / xi_c
    lg = math.log(xi_c / x)
    g1, g2, ga, gb, gc, gc12 = _coefs(lam)
    h1, h2, ha, hb, hc, _ = _coefs(1.0 / lam)
    lp = 1.0 + lam
    xa11 = g1 * inv + g2 * lg
    ya11 = ga * lg
    out[0, 0, 0] = xa11
    out[0, 1, 0] = out[1, 0, 0] = -2.0 / lp * xa11
    out[1, 1, 0] = h1 * inv + h2 * lg
    out[0, 0, 1] = ya11
    out[0, 1, 1] = out[1, 0, 1] = -2.0 / lp * ya11
    out[1, 1, 1] = ha * lg
    out[0, 0, 2] = gb * lg
    out[0, 1, 2] = -4.0 / (lp * lp) * gb * lg
    out[1, 0, 2] = 4.0 * lam * lam / (lp * lp) * hb * lg
    out[1, 1, 2] = -hb * lg
    out[0, 0, 3] = gc * lg
    out[0, 1, 3] = out[1, 0, 3] = gc12 * lg
    out[1, 1, 3] = hc * lg
    return out


@nb.njit(cache=True, inline="always")
def _line_and_gap(x1, x2, a1: float, a2: float) -> tuple:
    """The unit vector d (3,) from sphere 1 at x1 to sphere 2 at x2 (z for coincident
    centres) and the gap xi = 2 (r - a1 - a2) / (a1 + a2) of the pair."""
    d = np.empty(3)
    r = 0.0
    for k in range(3):
        d[k] = x2[k] - x1[k]
        r += d[k] * d[k]
    r = math.sqrt(r)
    xi = 2.0 * (r - a1 - a2) / (a1 + a2)
    if r > 0.0:
        d /= r
    else:
        d[0] = 0.0
        d[1] = 0.0
        d[2] = 1.0
    return d, xi


@nb.njit(cache=True)
def pair_block(x1, x2, a1: float, a2: float, mu: float, xi_c: float) -> np.ndarray:
    """The lubrication resistance (12, 12) of spheres 1, 2 at x1, x2 (3,) [m], radii a1,
    a2 [m]: rows (F_1, T_1, F_2, T_2), columns (U_1, Omega_1, U_2, Omega_2), SI units
    (N s/m, N s, N m s).  Zero beyond the cut-off."""
    out = np.zeros((12, 12))
    d, xi = _line_and_gap(x1, x2, a1, a2)
    if xi >= xi_c:
        return out
    f = pair_functions(xi, xi_c, a2 / a1)
    rad = (a1, a2)
    for al in range(2):
        for be in range(2):
            s = rad[al] + rad[be]
            ca = 3.0 * math.pi * mu * s
            cb = math.pi * mu * s * s
            cc = cb * s
            ro = 6 * al
            co = 6 * be
            for i in range(3):
                for j in range(3):
                    dd = d[i] * d[j]
                    dl = 1.0 if i == j else 0.0
                    # A: force on alpha by the velocity of beta
                    out[ro + i, co + j] = ca * (f[al, be, 0] * dd + f[al, be, 1] * (dl - dd))
                    # C (X C has no singular part)
                    out[ro + 3 + i, co + 3 + j] = cc * f[al, be, 3] * (dl - dd)
            # B: torque on alpha by the velocity of beta, Y B eps_ijk d_k; the force on
            # beta by the rotation of alpha is its transpose (symmetric resistance)
            yb = cb * f[al, be, 2]
            eps = np.zeros((3, 3))
            eps[0, 1] = yb * d[2]
            eps[1, 2] = yb * d[0]
            eps[2, 0] = yb * d[1]
            eps[1, 0] = -yb * d[2]
            eps[2, 1] = -yb * d[0]
            eps[0, 2] = -yb * d[1]
            for i in range(3):
                for j in range(3):
                    out[ro + 3 + i, co + j] = eps[i, j]
                    out[co + j, ro + 3 + i] = eps[i, j]
    return out


@nb.njit(cache=True, inline="always")
def _pair_gap(pos, a, i, j) -> float:
    """The gap xi = 2 (r - a_i - a_j) / (a_i + a_j) of spheres i and j (rows of pos, a)."""
    dx = pos[i, 0] - pos[j, 0]
    dy = pos[i, 1] - pos[j, 1]
    dz = pos[i, 2] - pos[j, 2]
    r = math.sqrt(dx * dx + dy * dy + dz * dz)
    return 2.0 * (r - a[i] - a[j]) / (a[i] + a[j])


@nb.njit(cache=True)
def add_lubrication(pos, a, mu, xi_c, r_mat):
    """r_mat (6N, 6N) += the lubrication blocks of every pair with gap xi < xi_c
    (particle-major (F_i, T_i) x (U_j, Omega_j)).  Returns (pairs within the cut-off,
    pairs clamped at XI_MIN)."""
    n = pos.shape[0]
    n_pairs = 0
    n_clamped = 0
    for i in range(n):
        for j in range(i + 1, n):
            xi = _pair_gap(pos, a, i, j)
            if xi >= xi_c:
                continue
            n_pairs += 1
            if xi < XI_MIN:
                n_clamped += 1
            blk = pair_block(pos[i], pos[j], a[i], a[j], mu, xi_c)
            idx = (i, j)
            for p in range(2):
                for q in range(2):
                    for u in range(6):
                        for v in range(6):
                            r_mat[6 * idx[p] + u, 6 * idx[q] + v] += blk[6 * p + u, 6 * q + v]
    return n_pairs, n_clamped


@nb.njit(cache=True, inline="always")
def _strain_coefs(lam: float) -> tuple:
    """(g1 XG, g2 XG, g YG, g YH 11, g5 YH 12) of Jeffrey & Onishi / Jeffrey 1992 at
    radius ratio lam = a_2 / a_1."""
    lp = 1.0 + lam
    lp3 = lp * lp * lp
    return (
        3.0 * lam * lam / lp3,
        0.3 * lam * (1.0 + 12.0 * lam - 4.0 * lam * lam) / lp3,
        0.1 * lam * (4.0 - lam + 7.0 * lam * lam) / lp3,
        0.1 * lam * (2.0 - lam) / (lp * lp),
        0.05 * lam * lam * (1.0 + 7.0 * lam) / (lp * lp),
    )


@nb.njit(cache=True)
def strain_functions(xi: float, xi_c: float, lam: float) -> np.ndarray:
    """The singular force-strain and torque-strain resistance functions minus their value
    at the cut-off, (2, 2, 3): [alpha, beta] x (XG, YG, YH) in Jeffrey & Onishi's
    normalisation (module docstring), for the gap xi (clamped at XI_MIN), cut-off xi_c,
    lam = a_2 / a_1.  Zero for xi >= xi_c."""
    out = np.zeros((2, 2, 3))
    if xi >= xi_c:
        return out
    x = max(xi, XI_MIN)
    inv = 1.0 / x - 1.0 / xi_c
    lg = math.log(xi_c / x)
    g1, g2, gg, gh, gh5 = _strain_coefs(lam)
    h1, h2, hg, hh, hh5 = _strain_coefs(1.0 / lam)
    lp2 = (1.0 + lam) * (1.0 + lam)
    xg11 = g1 * inv + g2 * lg
    xg22 = h1 * inv + h2 * lg
    out[0, 0, 0] = xg11
    out[0, 1, 0] = -4.0 / lp2 * xg11
    out[1, 0, 0] = 4.0 * lam * lam / lp2 * xg22
    out[1, 1, 0] = -xg22
    out[0, 0, 1] = gg * lg
    out[0, 1, 1] = -4.0 / lp2 * gg * lg
    out[1, 0, 1] = 4.0 * lam * lam / lp2 * hg * lg
    out[1, 1, 1] = -hg * lg
    out[0, 0, 2] = gh * lg
    out[0, 1, 2] = 8.0 / (lp2 * (1.0 + lam)) * gh5 * lg
    out[1, 0, 2] = 8.0 * lam**3 / (lp2 * (1.0 + lam)) * hh5 * lg
    out[1, 1, 2] = hh * lg
    return out


@nb.njit(cache=True)
def pair_strain_block(x1, x2, a1: float, a2: float, mu: float, xi_c: float,
                      basis) -> np.ndarray:
    """The lubrication part of R_FE (12, 10) of spheres 1, 2 at x1, x2 (3,) [m], radii
    a1, a2 [m]: rows (F_1, T_1, F_2, T_2) [N, N m], columns the strain components
    (e_1, e_2) [1/s] of each sphere in the orthonormal basis (5, 3, 3) of symmetric
    traceless tensors (``rpy_fts.BASIS``).  Zero beyond the cut-off."""
    out = np.zeros((12, 10))
    d, xi = _line_and_gap(x1, x2, a1, a2)
    if xi >= xi_c:
        return out
    f = strain_functions(xi, xi_c, a2 / a1)
    rad = (a1, a2)
    ed = np.empty(3)
    for al in range(2):
        for be in range(2):
            s = rad[al] + rad[be]
            cg = math.pi * mu * s * s
            ch = 2.0 * cg * s
            # force and torque on alpha from the strain at beta: the transposes of the
            # (stresslet on beta, motion of alpha) functions
            xg = f[be, al, 0]
            yg = f[be, al, 1]
            yh = f[be, al, 2]
            for k in range(5):
                e = basis[k]
                ded = 0.0
                for i in range(3):
                    ed[i] = e[i, 0] * d[0] + e[i, 1] * d[1] + e[i, 2] * d[2]
                    ded += d[i] * ed[i]
                col = 5 * be + k
                for i in range(3):
                    out[6 * al + i, col] = cg * (xg * ded * d[i]
                                                 + 2.0 * yg * (ed[i] - ded * d[i]))
                out[6 * al + 3, col] = ch * yh * (d[1] * ed[2] - d[2] * ed[1])
                out[6 * al + 4, col] = ch * yh * (d[2] * ed[0] - d[0] * ed[2])
                out[6 * al + 5, col] = ch * yh * (d[0] * ed[1] - d[1] * ed[0])
    return out


@nb.njit(cache=True)
def _add_strain_force(pos, a, mu, xi_c, e5, basis, out):
    n = pos.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            if _pair_gap(pos, a, i, j) >= xi_c:
                continue
            blk = pair_strain_block(pos[i], pos[j], a[i], a[j], mu, xi_c, basis)
            idx = (i, j)
            for p in range(2):
                for u in range(6):
                    acc = 0.0
                    for k in range(5):
                        acc += blk[6 * p + u, k] * e5[i, k] + blk[6 * p + u, 5 + k] * e5[j, k]
                    out[idx[p], u] += acc


def strain_force(pos: np.ndarray, a: np.ndarray, mu: float, xi_c: float,
                 e5: np.ndarray) -> np.ndarray:
    """The near-field strain force R_FE^lub : E (N, 6) [N, N m] (force, torque per
    sphere) of every pair with gap xi < xi_c: spheres at pos (N, 3) [m] with radii a (N,)
    [m] in a fluid of viscosity mu [Pa s], ambient strain e5 (N, 5) [1/s] at the centres
    in the basis of ``rpy_fts.BASIS`` (``rpy_fts.strain_components``)."""
    out = np.zeros((pos.shape[0], 6))
    _add_strain_force(np.ascontiguousarray(pos, dtype=np.float64),
                      np.ascontiguousarray(a, dtype=np.float64), float(mu), float(xi_c),
                      np.ascontiguousarray(e5, dtype=np.float64), BASIS, out)
    return out
