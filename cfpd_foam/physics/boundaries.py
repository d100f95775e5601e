"""What a patch does to a particle: the handlers of the patch actions.

The action codes (``particles.DEPOSIT``, ``REBOUND``, ``ESCAPE``, ``REFLECT``) and the
per-patch table (action, e_n, e_t) are resolved once per run (``cfpd_foam.patches``); the
kernels dispatch on the code.  Two events reach a patch:

* the centre's path crosses a boundary face (``face_crossing``): escape (fate ESCAPED at
  the crossing point), deposit (fate DEPOSITED, the sphere touching the face), rebound
  (the remaining displacement mirrored in the face plane, the velocity and spin by the
  wall collision rule, Eqs. 51-56, with the patch's e_n, e_t) or reflect (mirrored, the
  velocity reflected specularly: an inflow patch, where the fluid upstream carries a
  particle that diffused back across it into the domain again);
* the sphere's surface touches a wall face while its centre is inside
  (``wall_contact``, finite size; only deposit and rebound patches are walls).

The handlers never raise; they return status codes that the kernels act on, so that a
fate is always recorded.  They run only at boundary events, so they are ordinary
(not inlined) compiled functions: cached once, shared by every kernel build.
"""

from __future__ import annotations

import math

import numba as nb

from ..collide import wall_rebound
from ..integrators.ou import SCHEME_EXACT, SCHEME_TRACER, SCHEME_VERLET
from ..mesh import WALK_INSIDE, nearest_wall, walk
from ..particles import DEPOSIT, ESCAPE, REBOUND

# face_crossing results
CROSS_CONTINUE = 0   # mirrored: walk on from the returned start to the returned end
CROSS_ESCAPED = 1
CROSS_DEPOSITED = 2

# wall_contact results
CONTACT_NONE = 0     # no wall face within the radius
CONTACT_MOVED = 1    # rebounded off a wall: the centre was moved
CONTACT_DEPOSITED = 2
CONTACT_REJECTED = 3  # the rebound could not be placed inside (the step is rejected)

MAX_WALK = 10000


@nb.njit(cache=True)
def face_crossing(action, e_n, e_t, scheme, a, J, rx, ry, rz, x1, y1, z1, tc, nx, ny, nz,
                  vx, vy, vz, wx, wy, wz):
    """The patch action when the step r -> (x1, y1, z1) [m] crosses a boundary face at the
    segment parameter tc; n is the face's unit normal pointing into the fluid.

    Returns (status, px, py, pz, ex, ey, ez, v', w'): for CROSS_CONTINUE the walk goes on
    from p (just inside the crossing point) to the mirrored end e; for CROSS_ESCAPED p is
    the crossing point; for CROSS_DEPOSITED p is the centre of the sphere touching the
    face (crossing point + a n_in).  Velocities change only for rebound/reflect, and only
    for schemes with a velocity of their own (exact, tracer, verlet).
    """
    cx = rx + tc * (x1 - rx)
    cy = ry + tc * (y1 - ry)
    cz = rz + tc * (z1 - rz)
    if action == ESCAPE:
        return CROSS_ESCAPED, cx, cy, cz, x1, y1, z1, vx, vy, vz, wx, wy, wz
    if action == DEPOSIT:
        return (CROSS_DEPOSITED, cx + a * nx, cy + a * ny, cz + a * nz, x1, y1, z1,
                vx, vy, vz, wx, wy, wz)
    # rebound or reflect: mirror the remaining displacement in the face plane
    pen = (x1 - cx) * nx + (y1 - cy) * ny + (z1 - cz) * nz
    x1 -= 2.0 * pen * nx
    y1 -= 2.0 * pen * ny
    z1 -= 2.0 * pen * nz
    if scheme == SCHEME_EXACT or scheme == SCHEME_TRACER or scheme == SCHEME_VERLET:
        if action == REBOUND:
            vx, vy, vz, wx, wy, wz = wall_rebound(vx, vy, vz, wx, wy, wz, nx, ny, nz, a,
                                                  e_n, e_t, J)
        else:
            vn = vx * nx + vy * ny + vz * nz
            vx, vy, vz = vx - 2.0 * vn * nx, vy - 2.0 * vn * ny, vz - 2.0 * vn * nz
    # restart the walk from just inside the crossing point
    eps = 1e-9 * (abs(x1 - cx) + abs(y1 - cy) + abs(z1 - cz)) + 0.0
    return (CROSS_CONTINUE, cx + eps * nx, cy + eps * ny, cz + eps * nz, x1, y1, z1,
            vx, vy, vz, wx, wy, wz)


@nb.njit(cache=True)
def wall_contact(geo, neighbours, wall_ptr, wall_idx, bface_xyz, bface_normal, bface_patch,
                 patch_action, patch_en, patch_et, c, rx, ry, rz, vx, vy, vz, wx, wy, wz,
                 a, J, scheme):
    """Finite size: the sphere of radius a [m] at r in tet c against the wall faces listed
    for c (``mesh.wall_candidates``).  A deposit wall within a collects it; a rebound wall
    pushes the centre to 2a - d from the nearest point (to exactly a in a corner where that
    point is outside), with the collision rule applied if it approaches (exact scheme).

    Returns (status, patch, d, c, r, v, w, rebounds): status CONTACT_*; patch the wall's
    patch (deposit); d [m] the nearest-wall distance at the returned position, or -1 if
    the last push was not checked again (for the wall-gap skin); rebounds the number of
    pushes applied (up to 4, for corners).
    """
    status = CONTACT_NONE
    p = -1
    d = math.inf
    rebounds = 0
    for _k in range(4):
        d, wf, qx, qy, qz = nearest_wall(wall_ptr, wall_idx, bface_xyz, c, rx, ry, rz)
        if d > a:
            break
        p = bface_patch[wf]
        action = patch_action[p]
        if action == DEPOSIT:
            return CONTACT_DEPOSITED, p, d, c, rx, ry, rz, vx, vy, vz, wx, wy, wz, rebounds
        if action != REBOUND:
            break
        if d > 1e-12 * a:
            nx, ny, nz = (rx - qx) / d, (ry - qy) / d, (rz - qz) / d
        else:
            nx, ny, nz = bface_normal[wf, 0], bface_normal[wf, 1], bface_normal[wf, 2]
        push = 2.0 * a - d
        x1, y1, z1 = qx + push * nx, qy + push * ny, qz + push * nz
        st, c2, bf, tc, nc = walk(geo, neighbours, c, rx, ry, rz, x1, y1, z1, MAX_WALK)
        if st != WALK_INSIDE:
            # the mirrored point is outside (a corner): go to exactly d = a
            push = a * (1.0 + 1e-9)
            x1, y1, z1 = qx + push * nx, qy + push * ny, qz + push * nz
            st, c2, bf, tc, nc = walk(geo, neighbours, c, rx, ry, rz, x1, y1, z1, MAX_WALK)
            if st != WALK_INSIDE:
                return (CONTACT_REJECTED, p, d, c, rx, ry, rz, vx, vy, vz, wx, wy, wz,
                        rebounds)
        c = c2
        rx, ry, rz = x1, y1, z1
        status = CONTACT_MOVED
        if scheme == SCHEME_EXACT or scheme == SCHEME_VERLET:
            vn = vx * nx + vy * ny + vz * nz
            if vn < 0.0:
                vx, vy, vz, wx, wy, wz = wall_rebound(vx, vy, vz, wx, wy, wz, nx, ny, nz, a,
                                                      patch_en[p], patch_et[p], J)
        rebounds += 1
        d = -1.0
    return status, p, d, c, rx, ry, rz, vx, vy, vz, wx, wy, wz, rebounds
