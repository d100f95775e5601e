"""Instantaneous collision rules for rough, inelastic spheres (chapter Eqs. 42-56).

Derivation (pair).  Spheres i, j: masses m_i, m_j, radii a_i, a_j, moments of
inertia I = J m a^2 (J = 2/5 for a solid sphere), unit normal n = n_ij from j to
i (Eq. 42), contact point r_i - a_i n = r_j + a_j n.  The relative velocity of
the surfaces at the contact is (Eq. 48)

    g = v_i - v_j - (a_i w_i + a_j w_j) x n,   g_n = (g.n) n,  g_t = g - g_n.

An impulse P acts on i at the contact point (-P on j).  Then
    dv_i = P / m_i,   dv_j = -P / m_j,
    dw_i = -(a_i / I_i) n x P,   dw_j = -(a_j / I_j) n x P,
and, since (n x P) x n = P_t,
    dg = P / mu + (1/(J_i m_i) + 1/(J_j m_j)) P_t,    1/mu = 1/m_i + 1/m_j  (Eq. 47).
The normal part sets g_n' = -e_n g_n and the tangential part g_t' = e_t g_t:
    P = -mu (1 + e_n) g_n - mu_t (1 - e_t) g_t,
    1/mu_t = 1/mu + 1/(J_i m_i) + 1/(J_j m_j).
Sign convention of e_t (checked against Eq. 43): e_t = +1 leaves g_t unchanged
(perfectly smooth, no tangential impulse), e_t = -1 reverses it (perfectly
rough, elastic in the tangential direction), e_t = 0 stops the contact from
sliding; e_n = 1, e_t = +-1 conserve kinetic energy.  For J_i = J_j = J,
mu_t / mu = 1 / (1 + 1/J) and mu_t / (J_i m_i a_i) = (mu / (m_i a_i)) / (1 + J):
exactly Eqs. 43-46.  The impulse acts at the contact point, so linear
momentum, each sphere's angular momentum about the contact point and the
pair's total angular momentum are conserved exactly.

Wall (Eqs. 51-56): sphere j of infinite mass and radius at rest, n the wall's
unit normal into the fluid: mu = m_i, mu_t = m_i / (1 + 1/J),
    v' = v - (1 + e_n) g_n - (1 - e_t) / (1 + 1/J) g_t,
    w' = w + (1 - e_t) / (1 + J) (n x g_t) / a,        g = v - a w x n.
(The printed Eq. 51 reads "1 + J - 1" for 1 + J^-1.)  ``pair_collision`` with
m_j = inf, v_j = w_j = 0 gives the same result.

The functions apply the impulse unconditionally: the caller decides that the
spheres are in contact and approaching (g . n < 0).  SI units throughout;
velocities m/s, angular velocities rad/s, radii m, masses kg; e_n, e_t, J
dimensionless.
"""

from __future__ import annotations

import numba

__all__ = ["wall_rebound", "pair_collision", "contact_velocity"]


@numba.njit(cache=True, fastmath=False)
def contact_velocity(
    vx: float, vy: float, vz: float,
    wx: float, wy: float, wz: float,
    nx: float, ny: float, nz: float,
    a: float,
) -> tuple:
    """Velocity v - a (w x n) [m/s] of a sphere's surface point at -a n; 3 floats.

    Args: v [m/s], w [rad/s], n unit normal (pointing from the contact to the
    centre), a radius [m].  With the relative v and (a_i w_i + a_j w_j) it is g
    of Eq. 48; with a wall it is Eq. 55.
    """
    return (
        vx - a * (wy * nz - wz * ny),
        vy - a * (wz * nx - wx * nz),
        vz - a * (wx * ny - wy * nx),
    )


@numba.njit(cache=True, fastmath=False)
def wall_rebound(
    vx: float, vy: float, vz: float,
    wx: float, wy: float, wz: float,
    nx: float, ny: float, nz: float,
    a: float, eps_n: float, eps_t: float, J: float,
) -> tuple:
    """Post-collision (v', w') of a sphere hitting a wall at rest (Eqs. 51-56).

    Args:
        v: velocity [m/s]; w: angular velocity [rad/s].
        n: unit normal of the wall, pointing into the fluid (towards the sphere).
        a: radius [m] (a = 0: a point particle, w is left unchanged).
        eps_n: normal restitution in [0, 1]; eps_t: tangential restitution in
            [-1, 1] (+1 smooth, -1 perfectly rough; see the module docstring).
        J: I / (m a^2) > 0 (0.4 for a solid sphere).

    Returns:
        6 floats (vx', vy', vz', wx', wy', wz') with (g'.n) = -eps_n (g.n) and
        g_t' = eps_t g_t, g = v - a w x n.
    """
    gx, gy, gz = contact_velocity(vx, vy, vz, wx, wy, wz, nx, ny, nz, a)
    gn = gx * nx + gy * ny + gz * nz
    tx = gx - gn * nx
    ty = gy - gn * ny
    tz = gz - gn * nz
    cn = 1.0 + eps_n
    ct = (1.0 - eps_t) * J / (1.0 + J)  # (1 - e_t) / (1 + 1/J)
    nvx = vx - cn * gn * nx - ct * tx
    nvy = vy - cn * gn * ny - ct * ty
    nvz = vz - cn * gn * nz - ct * tz
    if a == 0.0:
        return nvx, nvy, nvz, wx, wy, wz
    cw = (1.0 - eps_t) / ((1.0 + J) * a)
    return (
        nvx, nvy, nvz,
        wx + cw * (ny * tz - nz * ty),
        wy + cw * (nz * tx - nx * tz),
        wz + cw * (nx * ty - ny * tx),
    )


@numba.njit(cache=True, fastmath=False)
def pair_collision(
    vix: float, viy: float, viz: float,
    wix: float, wiy: float, wiz: float,
    vjx: float, vjy: float, vjz: float,
    wjx: float, wjy: float, wjz: float,
    nx: float, ny: float, nz: float,
    ai: float, aj: float,
    mi: float, mj: float,
    Ji: float, Jj: float,
    eps_n: float, eps_t: float,
) -> tuple:
    """Post-collision velocities of two spheres i, j (Eqs. 42-50, unequal a, m, J).

    Args:
        vi, wi, vj, wj: velocities [m/s] and angular velocities [rad/s].
        n: unit normal from j to i, (r_i - r_j) / |r_i - r_j| (Eq. 42).
        ai, aj: radii [m] > 0.  mi, mj: masses [kg] > 0; either may be inf
            (an immovable sphere; its velocities are then unchanged).
        Ji, Jj: I / (m a^2) > 0 of each sphere.
        eps_n in [0, 1], eps_t in [-1, 1]: restitution (module docstring).

    Returns:
        12 floats: vi'(3), wi'(3), vj'(3), wj'(3).  The impulse on i is
        P = -mu (1 + e_n) g_n - mu_t (1 - e_t) g_t with 1/mu = 1/m_i + 1/m_j and
        1/mu_t = 1/mu + 1/(J_i m_i) + 1/(J_j m_j) (derivation in the module
        docstring); it reduces to Eqs. 43-46 when J_i = J_j.
    """
    inv_i = 1.0 / mi
    inv_j = 1.0 / mj
    inv_mu = inv_i + inv_j
    inv_mut = inv_mu + inv_i / Ji + inv_j / Jj
    # g = v_ij - (a_i w_i + a_j w_j) x n  (Eq. 48)
    sx = ai * wix + aj * wjx
    sy = ai * wiy + aj * wjy
    sz = ai * wiz + aj * wjz
    gx, gy, gz = contact_velocity(vix - vjx, viy - vjy, viz - vjz, sx, sy, sz, nx, ny, nz, 1.0)
    gn = gx * nx + gy * ny + gz * nz
    tx = gx - gn * nx
    ty = gy - gn * ny
    tz = gz - gn * nz
    pn = -(1.0 + eps_n) * gn / inv_mu
    pt = -(1.0 - eps_t) / inv_mut
    px = pn * nx + pt * tx
    py = pn * ny + pt * ty
    pz = pn * nz + pt * tz
    # n x P = pt (n x g_t)
    cx = pt * (ny * tz - nz * ty)
    cy = pt * (nz * tx - nx * tz)
    cz = pt * (nx * ty - ny * tx)
    ki = inv_i / (Ji * ai)
    kj = inv_j / (Jj * aj)
    return (
        vix + px * inv_i, viy + py * inv_i, viz + pz * inv_i,
        wix - ki * cx, wiy - ki * cy, wiz - ki * cz,
        vjx - px * inv_j, vjy - py * inv_j, vjz - pz * inv_j,
        wjx - kj * cx, wjy - kj * cy, wjz - kj * cz,
    )
