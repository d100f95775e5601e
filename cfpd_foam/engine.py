"""The DHD stepping kernel: particles through a frozen flow on a TetMesh.

One numba kernel advances every active particle by ``n_steps`` steps of ``dt``
(parallel over particles; each particle's steps run back to back, so its tets stay
in cache).  Per particle and step:

1. Interpolate the flow at the centre (Eq. 41): U, Faxen-corrected U + a^2 lap U / 6
   (Eq. 65), Omega = curl U / 2 (Eqs. 16, 66).
2. Update (r, v) and (theta, omega) with the scheme chosen for the particle
   (``integrate``): exact Ornstein-Uhlenbeck (any dt/tau_p), overdamped
   (Ermak-McCammon) or tracer (classical RK4 on dr/dt = U, stages located by walking).
   External forces F (gravity, buoyancy, later conservative Q^p terms) enter through the
   drift velocity w = U + F / beta, beta = 6 pi mu a; torques through Omega + T / beta_r.
3. Walk the mesh from the old to the new centre.  Crossing a boundary face applies the
   patch's interaction: escape (fate ESCAPED, at the crossing point), deposit (fate
   DEPOSITED) or rebound (the remaining displacement is mirrored in the face plane and
   the velocity follows the wall collision rule, Eqs. 51-56).
4. Finite size: if the sphere overlaps a wall face listed for its tet (distance <= a),
   deposit (interception) or rebound: the centre is mirrored to distance 2a - d and the
   collision rule applied.  A particle never ends outside the mesh or overlapping a wall.

Patch interaction kinds: INTERACT_ESCAPE, INTERACT_DEPOSIT, INTERACT_REBOUND.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .collide import wall_rebound
from .flow import velocity_at
from .integrate import (
    SCHEME_EXACT,
    SCHEME_OVERDAMPED,
    SCHEME_TRACER,
    ou_coefficients,
    overdamped_coefficients,
    rotate_quat,
)
from .mesh import (
    BARY_TOL,
    WALK_BOUNDARY,
    WALK_INSIDE,
    bary,
    nearest_wall,
    walk,
    walk_from,
    wall_face_bounds,
    wall_gap_bound,
)
from .particles import ACTIVE, DEPOSITED, ESCAPED
from .rng import normal_pair_s, normal_s

# the same codes as config.DEPOSIT / REBOUND / ESCAPE
INTERACT_DEPOSIT = 0
INTERACT_REBOUND = 1
INTERACT_ESCAPE = 2

# per-particle counters in ``stats``
STAT_CROSSINGS = 0      # internal faces crossed
STAT_REBOUNDS = 1       # wall rebounds
STAT_WALK_RETRY = 2     # walks that hit the step bound and were retried
STAT_REJECTED = 3       # steps rejected because the walk could not be completed
N_STATS = 4

MAX_WALK = 10000
MAX_BOUNCES = 8


@nb.njit(cache=True, inline="always")
def _locate_point(geo, neighbours, c, x0, y0, z0, x1, y1, z1):
    """Tet holding (x1, y1, z1), walking from (x0, y0, z0) in c; on the boundary the last
    tet reached (its linear interpolant is then extrapolated a little)."""
    st, c2, bf, t, n = walk(geo, neighbours, c, x0, y0, z0, x1, y1, z1, MAX_WALK)
    return c2


@nb.njit(cache=True, inline="always")
def _fluid_velocity(geo, uvt, lapU, c, x, y, z, faxen_a2_6):
    l0, l1, l2, l3 = bary(geo, c, x, y, z)
    ux, uy, uz = velocity_at(uvt, c, l1, l2, l3)
    if faxen_a2_6 != 0.0:
        ux += faxen_a2_6 * lapU[c, 0]
        uy += faxen_a2_6 * lapU[c, 1]
        uz += faxen_a2_6 * lapU[c, 2]
    return ux, uy, uz


@nb.njit(cache=True, inline="always")
def _ou_vector(gx, gy, gz, vx, vy, vz, dt, e1, f1, s_rr, s_vr, s_vv, s_od, overdamped, noise,
               st):
    """One step of a 3-vector Ornstein-Uhlenbeck pair (displacement, velocity).

    Exact: d = g dt + (v - g) f1 + s_rr z1, v' = g + (v - g) e1 + s_vr z1 + s_vv z2 per
    component (integrate.ou_coefficients); overdamped: d = g dt + s_od z, v' = g.  g is the
    drift velocity (or angular velocity); st the random state.  Returns (d, v', st).
    """
    if overdamped:
        if noise:
            z1, z2, st = normal_pair_s(st)
            z3, st = normal_s(st)
        else:
            z1 = z2 = z3 = 0.0
        return (gx * dt + s_od * z1, gy * dt + s_od * z2, gz * dt + s_od * z3, gx, gy, gz, st)
    if noise:
        z1, z2, st = normal_pair_s(st)
        z3, z4, st = normal_pair_s(st)
        z5, z6, st = normal_pair_s(st)
    else:
        z1 = z2 = z3 = z4 = z5 = z6 = 0.0
    return (gx * dt + (vx - gx) * f1 + s_rr * z1,
            gy * dt + (vy - gy) * f1 + s_rr * z3,
            gz * dt + (vz - gz) * f1 + s_rr * z5,
            gx + (vx - gx) * e1 + s_vr * z1 + s_vv * z2,
            gy + (vy - gy) * e1 + s_vr * z3 + s_vv * z4,
            gz + (vz - gz) * e1 + s_vr * z5 + s_vv * z6,
            st)


@nb.njit(cache=True, parallel=True)
def advance(
    geo, neighbours, tets, bface_patch, bface_normal, bface_xyz, wall_bounds, wall_ptr,
    wall_idx, uvt, ovt, lapU,
    patch_kind, patch_en, patch_et,
    r, v, omega, q, cell, fate, patch, t_fate, rng,
    a, m, inertia, force, torque, scheme,
    mu, kT, dt, n_steps, t0, faxen, rotation, brownian, brownian_torque, J,
    wall_reach, order, stats,
):
    """Advance all ACTIVE particles by n_steps steps of dt [s] from time t0 [s].

    Arrays (N particles): r, v, omega (N, 3) [m, m/s, rad/s], q (N, 4) quaternion, cell (N,),
    fate (N,) int8, patch (N,) int32, t_fate (N,) [s], rng (N,) uint64 — all updated in place;
    a, m, inertia (N,) [m, kg, kg m^2]; force, torque (N, 3) external [N, N m];
    scheme (N,) int8 (integrate.SCHEME_*); stats (N, N_STATS) int64 counters (added to).
    Mesh and flow arrays as in TetMesh / FrozenFlow; wall_ptr / wall_idx from
    ``mesh.wall_candidates``, wall_bounds (B, 5) from ``mesh.wall_face_bounds``;
    patch_kind / patch_en / patch_et (n_patches,) interactions.
    Scalars: mu [Pa s], kT [J], faxen, rotation, brownian, brownian_torque flags, J = I/(m a^2),
    wall_reach [m]: the radius the wall lists were built for (every wall face within
    wall_reach of any point of a tet is listed for it).  order (N,): the processing order
    (particles sorted by tet, so that consecutive particles of one thread share cached tets).

    Wall contact is tested with a skin: each particle keeps a lower bound of its gap to the
    nearest wall (min(d, wall_reach) - a), reduced by its displacement every step, and the
    nearest wall face is searched only when the bound reaches zero.
    """
    n = r.shape[0]
    for k_ord in nb.prange(n):
        i = order[k_ord]
        if fate[i] != ACTIVE:
            continue
        c = cell[i]
        rx, ry, rz = r[i, 0], r[i, 1], r[i, 2]
        vx, vy, vz = v[i, 0], v[i, 1], v[i, 2]
        wx, wy, wz = omega[i, 0], omega[i, 1], omega[i, 2]
        q0, q1, q2, q3 = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
        ai = a[i]
        sch = scheme[i]
        fa = ai * ai / 6.0 if faxen else 0.0
        beta = 6.0 * math.pi * mu * ai
        kTm = kT / m[i] if brownian else 0.0
        if sch == SCHEME_TRACER:
            fx = fy = fz = 0.0
            tau = 0.0
        else:
            fx, fy, fz = force[i, 0] / beta, force[i, 1] / beta, force[i, 2] / beta
            tau = m[i] / beta
        e1, f1, s_rr, s_vr, s_vv = ou_coefficients(dt, tau, kTm) if sch == SCHEME_EXACT \
            else (0.0, 0.0, 0.0, 0.0, 0.0)
        s_r = overdamped_coefficients(dt, tau, kTm) if sch == SCHEME_OVERDAMPED else 0.0
        do_rot = rotation and sch != SCHEME_TRACER
        if do_rot:
            beta_r = 8.0 * math.pi * mu * ai ** 3
            tau_r = inertia[i] / beta_r
            kTI = kT / inertia[i] if (brownian and brownian_torque) else 0.0
            tx, ty, tz = torque[i, 0] / beta_r, torque[i, 1] / beta_r, torque[i, 2] / beta_r
            if sch == SCHEME_OVERDAMPED:
                # tau_r = 0.3 tau_p for a solid sphere: overdamped in rotation too
                re1, rf1, rs_rr, rs_vr, rs_vv = 0.0, tau_r, overdamped_coefficients(
                    dt, tau_r, kTI), 0.0, 0.0
            else:
                re1, rf1, rs_rr, rs_vr, rs_vv = ou_coefficients(dt, tau_r, kTI)
        else:
            tx = ty = tz = 0.0
            re1 = rf1 = rs_rr = rs_vr = rs_vv = 0.0
            kTI = 0.0
        has_noise = kTm > 0.0
        crossings = 0
        st_rng = rng[i]
        check_walls = ai > 0.0
        gap = -1.0
        l0, l1, l2, l3 = bary(geo, c, rx, ry, rz)
        for s in range(n_steps):
            t_now = t0 + s * dt
            ox0, oy0, oz0 = rx, ry, rz
            ux, uy, uz = velocity_at(uvt, c, l1, l2, l3)
            if sch == SCHEME_TRACER:
                # classical RK4 on dr/dt = U(r); stages located by walking from c
                k1x, k1y, k1z = ux, uy, uz
                h = 0.5 * dt
                px, py, pz = rx + h * k1x, ry + h * k1y, rz + h * k1z
                c2 = _locate_point(geo, neighbours, c, rx, ry, rz, px, py, pz)
                k2x, k2y, k2z = _fluid_velocity(geo, uvt, lapU, c2, px, py, pz, 0.0)
                px, py, pz = rx + h * k2x, ry + h * k2y, rz + h * k2z
                c3 = _locate_point(geo, neighbours, c, rx, ry, rz, px, py, pz)
                k3x, k3y, k3z = _fluid_velocity(geo, uvt, lapU, c3, px, py, pz, 0.0)
                px, py, pz = rx + dt * k3x, ry + dt * k3y, rz + dt * k3z
                c4 = _locate_point(geo, neighbours, c, rx, ry, rz, px, py, pz)
                k4x, k4y, k4z = _fluid_velocity(geo, uvt, lapU, c4, px, py, pz, 0.0)
                vx = (k1x + 2.0 * k2x + 2.0 * k3x + k4x) / 6.0
                vy = (k1y + 2.0 * k2y + 2.0 * k3y + k4y) / 6.0
                vz = (k1z + 2.0 * k2z + 2.0 * k3z + k4z) / 6.0
                dx, dy, dz = vx * dt, vy * dt, vz * dt
            else:
                if fa != 0.0:
                    ux += fa * lapU[c, 0]
                    uy += fa * lapU[c, 1]
                    uz += fa * lapU[c, 2]
                gx, gy, gz = ux + fx, uy + fy, uz + fz          # drift velocity w
                dx, dy, dz, vx, vy, vz, st_rng = _ou_vector(
                    gx, gy, gz, vx, vy, vz, dt, e1, f1, s_rr, s_vr, s_vv, s_r,
                    sch == SCHEME_OVERDAMPED, has_noise, st_rng)
                if do_rot:
                    ox, oy, oz = velocity_at(ovt, c, l1, l2, l3)
                    ox += tx
                    oy += ty
                    oz += tz
                    thx, thy, thz, wx, wy, wz, st_rng = _ou_vector(
                        ox, oy, oz, wx, wy, wz, dt, re1, rf1, rs_rr, rs_vr, rs_vv, rs_rr,
                        sch == SCHEME_OVERDAMPED, kTI > 0.0, st_rng)
                    q0, q1, q2, q3 = rotate_quat(q0, q1, q2, q3, thx, thy, thz)

            # ---- move: walk, boundary interactions
            x1, y1_, z1_ = rx + dx, ry + dy, rz + dz
            done = False
            e0, e1_, e2, e3 = bary(geo, c, x1, y1_, z1_)
            stayed = min(min(e0, e1_), min(e2, e3)) >= -BARY_TOL
            if stayed:
                rx, ry, rz = x1, y1_, z1_
                l0, l1, l2, l3 = e0, e1_, e2, e3
                done = True
            for _b in range(0 if done else MAX_BOUNCES):
                if _b == 0:
                    # the barycentrics of start (l) and end (e) in c are known
                    st, c2, bf, tc, nc = walk_from(geo, neighbours, c, rx, ry, rz, x1, y1_,
                                                   z1_, l0, l1, l2, l3, e0, e1_, e2, e3,
                                                   MAX_WALK)
                else:
                    st, c2, bf, tc, nc = walk(geo, neighbours, c, rx, ry, rz, x1, y1_, z1_,
                                              MAX_WALK)
                if st != WALK_INSIDE and st != WALK_BOUNDARY:
                    # degenerate walk (cycling around an edge): continue from the tet it
                    # reached, which starts the face sequence elsewhere
                    stats[i, STAT_WALK_RETRY] += 1
                    crossings += nc
                    st, c2, bf, tc, nc = walk(geo, neighbours, c2, rx, ry, rz, x1, y1_, z1_,
                                              4 * MAX_WALK)
                crossings += nc
                if st == WALK_INSIDE:
                    c = c2
                    rx, ry, rz = x1, y1_, z1_
                    done = True
                    break
                if st != WALK_BOUNDARY:
                    stats[i, STAT_REJECTED] += 1   # keep the old position
                    done = True
                    break
                p = bface_patch[bf]
                kind = patch_kind[p]
                cx = rx + tc * (x1 - rx)
                cy = ry + tc * (y1_ - ry)
                cz = rz + tc * (z1_ - rz)
                nx, ny, nz = bface_normal[bf, 0], bface_normal[bf, 1], bface_normal[bf, 2]
                if kind == INTERACT_ESCAPE:
                    fate[i] = ESCAPED
                    patch[i] = p
                    t_fate[i] = t_now + tc * dt
                    rx, ry, rz = cx, cy, cz
                    c = c2
                    done = True
                    break
                if kind == INTERACT_DEPOSIT:
                    fate[i] = DEPOSITED
                    patch[i] = p
                    t_fate[i] = t_now + tc * dt
                    rx, ry, rz = cx + ai * nx, cy + ai * ny, cz + ai * nz
                    c = _locate_point(geo, neighbours, c2, cx, cy, cz, rx, ry, rz)
                    done = True
                    break
                # rebound: mirror the remaining displacement in the face plane
                pen = (x1 - cx) * nx + (y1_ - cy) * ny + (z1_ - cz) * nz
                x1 -= 2.0 * pen * nx
                y1_ -= 2.0 * pen * ny
                z1_ -= 2.0 * pen * nz
                if sch == SCHEME_EXACT or sch == SCHEME_TRACER:
                    vx, vy, vz, wx, wy, wz = wall_rebound(vx, vy, vz, wx, wy, wz, nx, ny, nz,
                                                          ai, patch_en[p], patch_et[p], J)
                stats[i, STAT_REBOUNDS] += 1
                # restart the walk from just inside the crossing point
                eps = 1e-9 * (abs(x1 - cx) + abs(y1_ - cy) + abs(z1_ - cz)) + 0.0
                rx, ry, rz = cx + eps * nx, cy + eps * ny, cz + eps * nz
                c = c2
            if not done:
                stats[i, STAT_REJECTED] += 1
            if fate[i] != ACTIVE:
                break
            if not stayed:
                # walked (or bounced) into another tet: barycentrics there
                l0, l1, l2, l3 = bary(geo, c, rx, ry, rz)

            # ---- finite size: contact with a wall face near the tet
            if not check_walls:
                continue
            gap -= math.sqrt((rx - ox0) ** 2 + (ry - oy0) ** 2 + (rz - oz0) ** 2)
            if gap > 0.0:
                continue
            if wall_ptr[c + 1] == wall_ptr[c]:
                gap = wall_reach - ai
                continue
            lb = wall_gap_bound(wall_ptr, wall_idx, bface_normal, wall_bounds, c, rx, ry, rz)
            if lb > ai:
                # no contact; the bound renews the skin without the exact search
                gap = min(lb, wall_reach) - ai
                continue
            moved = False
            for _k in range(4):
                d, wf, qx, qy, qz = nearest_wall(wall_ptr, wall_idx, bface_xyz, c, rx, ry, rz)
                moved = False
                if d > ai:
                    break
                p = bface_patch[wf]
                kind = patch_kind[p]
                if kind == INTERACT_DEPOSIT:
                    fate[i] = DEPOSITED
                    patch[i] = p
                    t_fate[i] = t_now + dt
                    break
                if kind != INTERACT_REBOUND:
                    break
                if d > 1e-12 * ai:
                    nx, ny, nz = (rx - qx) / d, (ry - qy) / d, (rz - qz) / d
                else:
                    nx, ny, nz = bface_normal[wf, 0], bface_normal[wf, 1], bface_normal[wf, 2]
                push = 2.0 * ai - d
                x1, y1_, z1_ = qx + push * nx, qy + push * ny, qz + push * nz
                st, c2, bf, tc, nc = walk(geo, neighbours, c, rx, ry, rz, x1, y1_, z1_,
                                          MAX_WALK)
                if st != WALK_INSIDE:
                    # the mirrored point is outside (a corner): go to exactly d = a
                    push = ai * (1.0 + 1e-9)
                    x1, y1_, z1_ = qx + push * nx, qy + push * ny, qz + push * nz
                    st, c2, bf, tc, nc = walk(geo, neighbours, c, rx, ry, rz, x1, y1_, z1_,
                                              MAX_WALK)
                    if st != WALK_INSIDE:
                        stats[i, STAT_REJECTED] += 1
                        break
                c = c2
                rx, ry, rz = x1, y1_, z1_
                moved = True
                if sch == SCHEME_EXACT:
                    vn = vx * nx + vy * ny + vz * nz
                    if vn < 0.0:
                        vx, vy, vz, wx, wy, wz = wall_rebound(vx, vy, vz, wx, wy, wz, nx, ny,
                                                              nz, ai, patch_en[p],
                                                              patch_et[p], J)
                stats[i, STAT_REBOUNDS] += 1
            if fate[i] != ACTIVE:
                break
            if moved:
                gap = -1.0      # moved by the last rebound: test again next step
                l0, l1, l2, l3 = bary(geo, c, rx, ry, rz)
            else:
                gap = min(d, wall_reach) - ai
        rng[i] = st_rng
        r[i, 0], r[i, 1], r[i, 2] = rx, ry, rz
        v[i, 0], v[i, 1], v[i, 2] = vx, vy, vz
        omega[i, 0], omega[i, 1], omega[i, 2] = wx, wy, wz
        q[i, 0], q[i, 1], q[i, 2], q[i, 3] = q0, q1, q2, q3
        cell[i] = c
        stats[i, STAT_CROSSINGS] += crossings


@nb.njit(cache=True)
def order_by_cell(cell: np.ndarray, n_cells: int) -> np.ndarray:
    """(N,) int64 permutation putting particles in ascending tet order, stable (a counting
    sort, O(N + C); ``np.argsort(cell, kind="stable")`` without the N log N)."""
    start = np.zeros(n_cells + 1, dtype=np.int64)
    for i in range(cell.shape[0]):
        start[cell[i] + 1] += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    out = np.empty(cell.shape[0], dtype=np.int64)
    for i in range(cell.shape[0]):
        c = cell[i]
        out[start[c]] = i
        start[c] += 1
    return out


def empty_stats(n: int) -> np.ndarray:
    """(n, N_STATS) int64 zeroed counters for ``advance``."""
    return np.zeros((n, N_STATS), dtype=np.int64)



def advance_particles(mesh, flow, particles, *, dt: float, n_steps: int, t0: float = 0.0,
                      kT: float = 0.0, force=None, torque=None, scheme=None,
                      patch_kind=None, patch_en=None, patch_et=None, wall_ptr=None,
                      wall_idx=None, wall_reach: float | None = None, wall_bounds=None,
                      faxen: bool = True,
                      rotation: bool = True, brownian_torque: bool = True, J: float = 0.4,
                      stats=None) -> np.ndarray:
    """Advance a ParticleSet in place by n_steps of dt [s] (thin wrapper of ``advance``).

    Args:
        mesh: TetMesh; flow: FrozenFlow; particles: ParticleSet (updated in place).
        kT: thermal energy [J]; 0 switches the Brownian force and torque off.
        force, torque: (N, 3) external [N], [N m]; zero if None.
        scheme: (N,) int8 integrate.SCHEME_*; exact OU if None.
        patch_kind / patch_en / patch_et: per-patch interaction (default: deposit on
            ``wall`` patches, escape elsewhere, e = et = 1).
        wall_ptr, wall_idx: ``mesh.wall_candidates`` lists (built here if None), built for
            radius wall_reach [m] (default: the largest particle radius).
        wall_bounds: ``mesh.wall_face_bounds(mesh)`` (computed here if None).

    Returns:
        stats (N, N_STATS) counters.
    """
    from .mesh import wall_candidates

    n = particles.n
    force = np.zeros((n, 3)) if force is None else np.ascontiguousarray(force, float)
    torque = np.zeros((n, 3)) if torque is None else np.ascontiguousarray(torque, float)
    scheme = np.zeros(n, np.int8) if scheme is None else np.asarray(scheme, np.int8)
    npatch = len(mesh.patch_names)
    if patch_kind is None:
        patch_kind = np.array([INTERACT_DEPOSIT if t == "wall" else INTERACT_ESCAPE
                               for t in mesh.patch_types], dtype=np.int8)
    patch_en = np.ones(npatch) if patch_en is None else np.asarray(patch_en, float)
    patch_et = np.ones(npatch) if patch_et is None else np.asarray(patch_et, float)
    if wall_ptr is None:
        wall_reach = float(particles.a.max()) if n else 0.0
        wall_ptr, wall_idx = wall_candidates(mesh, patch_kind != INTERACT_ESCAPE, wall_reach)
    if wall_reach is None:
        wall_reach = float(particles.a.max()) if n else 0.0
    stats = empty_stats(n) if stats is None else stats
    p = particles
    if wall_bounds is None:
        wall_bounds = wall_face_bounds(mesh)
    # ~16 chunks per thread: the scheduler balances a worker that starts late or particles
    # that leave early; two static halves made 2-thread runs at N = 1e4 vary by +-20 %
    chunk = max(64, -(-n // (16 * nb.get_num_threads())))
    with nb.parallel_chunksize(chunk):
        advance(mesh.geo, mesh.neighbours, mesh.tets, mesh.bface_patch, mesh.bface_normal,
                mesh.bface_xyz, wall_bounds, wall_ptr, wall_idx, flow.uvt, flow.ovt, flow.lapU,
                np.asarray(patch_kind, np.int8), patch_en, patch_et,
                p.r, p.v, p.omega, p.q, p.cell, p.fate, p.patch, p.t_fate, p.rng,
                p.a, p.m, p.inertia, force, torque, scheme,
                flow.mu, kT, dt, int(n_steps), t0, faxen, rotation, kT > 0.0, brownian_torque,
                J, float(wall_reach), order_by_cell(p.cell, mesh.n_tets), stats)
    return stats
