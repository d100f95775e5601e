"""Tangential friction of the soft-sphere contact: the Cundall-Strack tangential spring and
dashpot with a Coulomb limit, tuned to give the rough-sphere (Walton) collision model.

The contact (``springdashpot``) pushes along the normal n with F_n = k delta - gamma v_n.
Tangentially the surfaces at the contact move with the relative velocity

    g = v_i - v_j - (l_i w_i + l_j w_j) x n,    g_t = g - (g . n) n

(pair; l_i = a_i r / (a_i + a_j), l_j = a_j r / (a_i + a_j) are the lever arms from the
centres to the contact point, which divides the line of centres in the ratio of the radii,
so that l_i + l_j = r and the torques of the pair's forces cancel about any point: total
angular momentum is conserved exactly).  A wall: g = v - d w x n, l = d the distance from
the centre to the wall.  The contact remembers its tangential displacement xi, the integral
of g_t over the contact (Cundall & Strack, Geotechnique 29 (1979) 47), turned into the
current tangent plane every step (its length kept), and pushes back with

    F_t* = -k_t xi - gamma_t g_t,     F_t = F_t*  if |F_t*| <= mu k delta,
    else F_t = mu k delta F_t* / |F_t*| and xi = -(F_t + gamma_t g_t) / k_t (sliding)

(the history reset of Luding, Granular Matter 10 (2008) 235).  The torques are
T_i = -l_i n x F_t on i and T_j = -l_j n x F_t on j (the force -F_t on j acts at the same
contact point).

Why these choices give Walton's model (Walton & Braun, J. Rheol. 30 (1986) 949; Walton
1993; the rough sphere with the three parameters e_n, mu, beta_0):

* Coulomb limit on the elastic normal force k delta only: over a whole contact the
  dashpot's impulse is -gamma times the integral of v_n = -d delta / dt, which is zero
  (delta = 0 at both ends), so the integral of k delta is the normal impulse P_n exactly.
  A contact that slides throughout therefore receives the tangential impulse mu P_n
  opposite g_t, which is Walton's sliding branch: g_t' = e_t g_t with
  e_t = 1 - mu (1 + e_n) (m_eff / m_t) |g_n| / |g_t|.
* Tangential spring and dashpot tuned to the normal contact: the sticking contact is a
  damped oscillator of the tangential mass m_t, 1/m_t = 1/m_i + 1/m_j + 1/(J_i m_i) +
  1/(J_j m_j) (a wall: 1/m + 1/(J m)).  Its stiffness is chosen so that its damped
  half-period equals the normal contact time t_c, k_t = k (m_t / m_eff) (1 - zeta^2) /
  (1 - zeta_t^2) (with zeta = zeta_t and equal J this is the classic k_t / k = J / (1 + J)
  = 2/7 of equal normal and tangential periods), and its damping ratio zeta_t from beta_0
  as the normal one from e_n.  Starting at xi = 0, g_t at the touch, the oscillator is at
  xi = 0 again at t_c with g_t' = -beta_0 g_t: Walton's sticking branch, e_t = -beta_0.
  (``tangentialRestitution`` is that e_t, in the convention of ``collide``: -1 perfectly
  rough, elastic; beta_0 = -e_t.)

Walton's model takes the larger of the two e_t; the spring model goes from one branch to
the other continuously (a contact that sticks, then slides).  A fine-step integration of
one contact gave e_t within 0.02 of Walton's at and near the switch, and the engine
matches both branches within 5e-4 |g| (``tests/test_pairs_friction.py``).

Parameters are packed as (k [N/m], zeta, mu, zeta_t) after the normal ones
(``springdashpot``); masses and J come from the particles.  SI units.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .springdashpot import spring_dashpot_kernel

__all__ = ["tangential_mass", "tangential_force", "sum_contact_forces", "pair_key"]

# par layout shared with springdashpot.pack
P_K, P_ZETA, P_MU, P_ZETA_T = 0, 1, 2, 3


@nb.njit(cache=True, inline="always")
def tangential_mass(mi: float, mj: float, Ji: float, Jj: float) -> float:
    """m_t [kg] of the pair's tangential motion at the contact: 1/m_t = 1/m_i + 1/m_j +
    1/(J_i m_i) + 1/(J_j m_j); mj = inf for a wall."""
    return 1.0 / (1.0 / mi + 1.0 / mj + 1.0 / (Ji * mi) + 1.0 / (Jj * mj))


@nb.njit(cache=True, inline="always")
def tangential_force(par, delta: float, meff: float, mt: float, nx: float, ny: float,
                     nz: float, gx: float, gy: float, gz: float, xx: float, xy: float,
                     xz: float, dt: float) -> tuple:
    """The tangential contact force [N] on i and the new tangential displacement xi [m].

    Args: par packed (k, zeta, mu, zeta_t); delta > 0 the overlap [m]; meff, mt the
    normal and tangential masses [kg]; n unit normal (from j to i, or from the wall);
    g the relative surface velocity at the contact [m/s] (any normal part is dropped);
    xi the displacement remembered from the last step [m] (0 for a new contact); dt [s].

    Returns 6 floats: F_t (3) [N], xi' (3) [m] (module docstring).
    """
    k, zn, mu, zt = par[P_K], par[P_ZETA], par[P_MU], par[P_ZETA_T]
    gn = gx * nx + gy * ny + gz * nz
    gx -= gn * nx
    gy -= gn * ny
    gz -= gn * nz
    # the remembered displacement turned into the current tangent plane, length kept
    x2 = xx * xx + xy * xy + xz * xz
    xn = xx * nx + xy * ny + xz * nz
    xx -= xn * nx
    xy -= xn * ny
    xz -= xn * nz
    y2 = xx * xx + xy * xy + xz * xz
    if y2 > 0.0:
        s = math.sqrt(x2 / y2)
        xx *= s
        xy *= s
        xz *= s
    xx += gx * dt
    xy += gy * dt
    xz += gz * dt
    kt = k * (mt / meff) * (1.0 - zn * zn) / (1.0 - zt * zt)
    gt = 2.0 * zt * math.sqrt(mt * kt)
    fx = -kt * xx - gt * gx
    fy = -kt * xy - gt * gy
    fz = -kt * xz - gt * gz
    lim = mu * k * delta
    f = math.sqrt(fx * fx + fy * fy + fz * fz)
    if f > lim:
        s = lim / f
        fx *= s
        fy *= s
        fz *= s
        xx = -(fx + gt * gx) / kt
        xy = -(fy + gt * gy) / kt
        xz = -(fz + gt * gz) / kt
    return fx, fy, fz, xx, xy, xz


@nb.njit(cache=True, inline="always")
def pair_key(id_i: int, id_j: int) -> int:
    """The history key of a pair of particle ids (< 2^31): lower id in the high bits."""
    if id_i < id_j:
        return (id_i << 32) | id_j
    return (id_j << 32) | id_i


@nb.njit(cache=True)
def sum_contact_forces(par, pos: np.ndarray, vel: np.ndarray, omega: np.ndarray,
                       a: np.ndarray, m: np.ndarray, J: float, ids: np.ndarray,
                       I: np.ndarray, Jp: np.ndarray, dt: float, hist_key: np.ndarray,
                       hist_xi: np.ndarray, new_key: np.ndarray, new_xi: np.ndarray,
                       force: np.ndarray, torque: np.ndarray) -> int:
    """Add the soft contact's normal and tangential forces and torques of every
    overlapping pair (I[p], Jp[p]) to force and torque (N, 3) [N, N m], in place.

    Args:
        par: packed (k, zeta, mu, zeta_t) (``springdashpot.SpringDashpot.pack``).
        pos, vel, omega: (N, 3) centres [m], velocities [m/s], spins [rad/s].
        a, m: (N,) radii [m] and masses [kg]; J = I / (m a^2).
        ids: (N,) int64 particle ids (key the history, so it follows the particles
            whatever the order of the arrays).
        I, Jp: (P,) candidate pairs.  dt: time step [s] (the history grows by g_t dt).
        hist_key (H,) int64 sorted, hist_xi (H, 3): the contacts of the last call and
            their xi, oriented from the lower id to the higher.
        new_key (P,), new_xi (P, 3): filled with this call's contacts (unsorted).

    Returns the number of contacts written to new_key / new_xi.  With mu = 0 the
    tangential force is zero and no history is kept.
    """
    nh = hist_key.shape[0]
    cnt = 0
    fric = par[P_MU] > 0.0
    for p in range(I.shape[0]):
        i = I[p]
        j = Jp[p]
        dx = pos[i, 0] - pos[j, 0]
        dy = pos[i, 1] - pos[j, 1]
        dz = pos[i, 2] - pos[j, 2]
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        delta = a[i] + a[j] - r
        if r == 0.0 or delta <= 0.0:
            continue
        fx, fy, fz = spring_dashpot_kernel(par, a[i], a[j], dx, dy, dz, r,
                                           vel[i, 0] - vel[j, 0], vel[i, 1] - vel[j, 1],
                                           vel[i, 2] - vel[j, 2], 0.0, m[i], m[j])
        if fric:
            nx, ny, nz = dx / r, dy / r, dz / r
            li = a[i] * r / (a[i] + a[j])
            lj = r - li
            sx = li * omega[i, 0] + lj * omega[j, 0]
            sy = li * omega[i, 1] + lj * omega[j, 1]
            sz = li * omega[i, 2] + lj * omega[j, 2]
            gx = vel[i, 0] - vel[j, 0] - (sy * nz - sz * ny)
            gy = vel[i, 1] - vel[j, 1] - (sz * nx - sx * nz)
            gz = vel[i, 2] - vel[j, 2] - (sx * ny - sy * nx)
            key = pair_key(ids[i], ids[j])
            sg = 1.0 if ids[i] < ids[j] else -1.0     # xi is stored for the lower id as i
            xx = xy = xz = 0.0
            h = np.searchsorted(hist_key, key)
            if h < nh and hist_key[h] == key:
                xx, xy, xz = sg * hist_xi[h, 0], sg * hist_xi[h, 1], sg * hist_xi[h, 2]
            meff = m[i] * m[j] / (m[i] + m[j])
            mt = tangential_mass(m[i], m[j], J, J)
            tx, ty, tz, xx, xy, xz = tangential_force(par, delta, meff, mt, nx, ny, nz,
                                                      gx, gy, gz, xx, xy, xz, dt)
            new_key[cnt] = key
            new_xi[cnt, 0], new_xi[cnt, 1], new_xi[cnt, 2] = sg * xx, sg * xy, sg * xz
            cnt += 1
            fx += tx
            fy += ty
            fz += tz
            # T = -l n x F_t on both spheres
            cx = ny * tz - nz * ty
            cy = nz * tx - nx * tz
            cz = nx * ty - ny * tx
            torque[i, 0] -= li * cx
            torque[i, 1] -= li * cy
            torque[i, 2] -= li * cz
            torque[j, 0] -= lj * cx
            torque[j, 1] -= lj * cy
            torque[j, 2] -= lj * cz
        force[i, 0] += fx
        force[i, 1] += fy
        force[i, 2] += fz
        force[j, 0] -= fx
        force[j, 1] -= fy
        force[j, 2] -= fz
    return cnt
