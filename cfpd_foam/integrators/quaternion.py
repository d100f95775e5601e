"""Unit quaternions (w, x, y, z) for the orientation of a sphere (body -> lab frame)."""

from __future__ import annotations

import math

import numba


@numba.njit(cache=True, fastmath=False, inline="always")
def quat_mul(
    a0: float, a1: float, a2: float, a3: float, b0: float, b1: float, b2: float, b3: float
) -> tuple:
    """Hamilton product a b of quaternions (w, x, y, z); returns 4 floats.

    The rotation of (a b) is "first b, then a".
    """
    return (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


@numba.njit(cache=True, fastmath=False, inline="always")
def quat_from_rotvec(tx: float, ty: float, tz: float) -> tuple:
    """Unit quaternion of the rotation by the vector theta = (tx, ty, tz) [rad].

    Rotation by |theta| about theta/|theta|: (cos h, sin h theta/|theta|), h =
    |theta|/2; exact for any angle.  For |theta| < 0.1 the even Taylor series of
    cos h and sin(h)/|theta| (to h^8, truncation < 1e-19) avoids 0/0 at
    theta = 0 and any transcendental call.
    """
    a2 = tx * tx + ty * ty + tz * tz
    if a2 < 0.01:
        h2 = 0.25 * a2
        c = 1.0 - h2 * (0.5 - h2 * (1.0 / 24.0 - h2 * (1.0 / 720.0 - h2 * (1.0 / 40320.0))))
        s = 1.0 - h2 * (1.0 / 6.0 - h2 * (1.0 / 120.0 - h2 * (1.0 / 5040.0 - h2 / 362880.0)))
        s *= 0.5
        return c, s * tx, s * ty, s * tz
    ang = math.sqrt(a2)
    s = math.sin(0.5 * ang) / ang
    return math.cos(0.5 * ang), s * tx, s * ty, s * tz


@numba.njit(cache=True, fastmath=False, inline="always")
def rotate_quat(
    q0: float, q1: float, q2: float, q3: float, thx: float, thy: float, thz: float
) -> tuple:
    """Orientation after a lab-frame rotation by theta [rad]: normalise(dq(theta) q).

    Args: q (w, x, y, z) unit quaternion (body -> lab); theta angular displacement.
    Returns: 4 floats, the new unit quaternion.  theta = 0 returns q unchanged.
    Renormalisation is one Newton step for 1/|p|, (3 - |p|^2)/2, exact to
    rounding when |p|^2 = 1 + d with d ~ 1e-16 (the case here: q and dq are
    unit), and quadratically convergent over steps from a slightly off q.
    """
    if thx == 0.0 and thy == 0.0 and thz == 0.0:
        return q0, q1, q2, q3
    d0, d1, d2, d3 = quat_from_rotvec(thx, thy, thz)
    p0, p1, p2, p3 = quat_mul(d0, d1, d2, d3, q0, q1, q2, q3)
    inv = 0.5 * (3.0 - (p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3))
    return p0 * inv, p1 * inv, p2 * inv, p3 * inv


@numba.njit(cache=True, fastmath=False, inline="always")
def quat_rotate_vector(
    q0: float, q1: float, q2: float, q3: float, vx: float, vy: float, vz: float
) -> tuple:
    """The vector q v q* (body-frame v to lab frame) for a unit quaternion q; 3 floats.

    Uses v' = v + 2 q0 (u x v) + 2 u x (u x v), u = (q1, q2, q3).
    """
    cx = q2 * vz - q3 * vy
    cy = q3 * vx - q1 * vz
    cz = q1 * vy - q2 * vx
    return (
        vx + 2.0 * (q0 * cx + q2 * cz - q3 * cy),
        vy + 2.0 * (q0 * cy + q3 * cx - q1 * cz),
        vz + 2.0 * (q0 * cz + q1 * cy - q2 * cx),
    )
