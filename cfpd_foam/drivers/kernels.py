"""The stepping kernels: one particle step in two phases, and the two drivers.

A step of one particle is

* ``sample_and_forces`` (phase 1): interpolate the flow at the centre (Eq. 41) — U, the
  Faxen-corrected U + a^2 lap U / 6 (Eq. 65), Omega = curl U / 2 (Eq. 66), grad U when a
  term needs it — and sum the local force and torque terms Q^p (``local_forces``, folded
  from the registered terms of the run by ``drivers.build``); tracers take their RK4
  velocity here;
* ``integrate_and_move`` (phase 2): add the forces and torques of the interactions (pair
  and many-body terms, computed for all particles between the phases), update (r, v) and
  (theta, omega) with the particle's scheme — exact Ornstein-Uhlenbeck for any dt/tau_p,
  overdamped, or the tracer's RK4 step — walk the mesh to the new centre with the patch
  actions at boundary faces, and test the sphere against the wall faces near it.

``advance_fused`` runs both phases back to back for each particle over all its steps
(parallel over particles, the tets of a particle stay in cache): the fast path for
particles that do not interact.  ``lockstep_step`` moves all particles by one step, the
interaction forces of that step (pair and many-body terms, computed by the driver for all
particles from the state at the step's start) added between the phases: what
interactions and collisions need.  Both call the same two phase functions with the same
per-particle random streams, so for non-interacting particles they give bit-identical
results.

This file is compiled once per *kernel spec* (the set of force terms of a run, whether it
moves tracers or finite particles, whether rotation is on): ``drivers.build`` writes a
copy in which the import marked ASSEMBLY is replaced by the run's ``local_forces`` and
those switches as constants, so that numba inlines the terms, compiles only the paths the
run takes, and caches the result per spec.  Imported as it is, it carries the default
assembly (gravity, finite particles, rotation).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from cfpd_foam.chunks import run_chunks

# ASSEMBLY BEGIN (drivers.build replaces this import by the run's assembly)
from cfpd_foam.drivers.assembly_default import (
    DRAG_SN,
    NEEDS_GRAD,
    NOISE,
    NOISE_R,
    ROTATION,
    SCH_EXACT,
    SCH_OVERDAMPED,
    SCH_VERLET,
    TRACER_RUN,
    WALL_HINDRANCE,
    constant_forces,
    local_forces,
)

# ASSEMBLY END
from cfpd_foam.drivers.move import walk_move, walk_move_inline, wall_skin, wall_skin_inline  # noqa: F401,E501
from cfpd_foam.drivers.prefetch import prefetch_row
from cfpd_foam.flow import gradient_at, velocity_at
from cfpd_foam.integrators.ou import (
    SCHEME_EXACT,
    SCHEME_OVERDAMPED,
    SCHEME_TRACER,
    SCHEME_VERLET,
    ou_coefficients,
    ou_step,
    overdamped_coefficients,
)
from cfpd_foam.integrators.quaternion import rotate_quat
from cfpd_foam.integrators.rk4 import rk4_velocity
from cfpd_foam.mesh import BARY_TOL, KEEP_TOL, bary, nearest_wall_kept
from cfpd_foam.particles import ACTIVE, INVALID
from cfpd_foam.physics.hydro.wall import hindered_self_step
from cfpd_foam.physics.resistance.schiller_naumann import schiller_naumann_factor
from cfpd_foam.physics.resistance.stokes import self_resistance
from cfpd_foam.rng import normal_s

# per-particle counters in ``stats``
STAT_CROSSINGS = 0      # internal faces crossed
STAT_REBOUNDS = 1       # wall rebounds and inflow reflections
STAT_WALK_RETRY = 2     # walks that hit the step bound and were retried
STAT_REJECTED = 3       # steps rejected because the walk could not be completed
N_STATS = 4
STAT_NAMES = ("face_crossings", "wall_rebounds", "walk_retries", "rejected_steps")

# per-particle step coefficients (``step_coefficients``)
C_MOB, C_E1, C_F1, C_SRR, C_SVR, C_SVV, C_SOD, C_NOISE = 0, 1, 2, 3, 4, 5, 6, 7
C_MOB_R, C_RE1, C_RF1, C_RSRR, C_RSVR, C_RSVV, C_RSOD, C_NOISE_R = 8, 9, 10, 11, 12, 13, 14, 15
C_TAU, C_KTM = 16, 17   # tau_p [s] and kT/m [m^2/s^2]: the per-step drag correction (DRAG_SN)
N_COEF = 18

_ZERO9 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def step_coefficients(scheme: np.ndarray, a: np.ndarray, m: np.ndarray, inertia: np.ndarray,
                      drag_factor: np.ndarray, mu: float, kT: float, dt: float,
                      rotation: bool, brownian_torque: bool, out: np.ndarray) -> None:
    """Fill out (N, N_COEF) with each particle's mobility and update coefficients.

    Mobilities 1 / beta, 1 / beta_r from ``physics.resistance.self_resistance``, beta times
    the particle's constant drag correction drag_factor (N,) (1 / Cc: ``physics.parts.
    DragCorrection``; 1 without); translation:
    the exact-OU coefficients (e1, f1, s_rr, s_vr, s_vv) of ``integrators.ou`` for
    tau_p = m / beta and kT/m, or the overdamped amplitude s_od; the same for rotation
    with tau_r = I / beta_r and kT/I (rotational noise only with ``brownian_torque``).
    A solid sphere has tau_r = 0.3 tau_p, so an overdamped particle is overdamped in
    rotation too.  Inputs: scheme (N,) int8, a, m, inertia (N,) [m, kg, kg m^2], mu [Pa s],
    kT [J] (0: no noise), dt [s].  (A serial kernel on chunks from threads,
    ``chunks.run_chunks``: as a prange loop it cost 3 s of parallel compilation.)
    """
    run_chunks(_step_coefficients, scheme.shape[0], scheme, a, m, inertia, drag_factor,
               float(mu), float(kT), float(dt), bool(rotation), bool(brownian_torque), out)


@nb.njit(cache=True, nogil=True)
def _step_coefficients(scheme, a, m, inertia, drag_factor, mu, kT, dt, rotation,
                       brownian_torque, out, k0, k1):
    for i in range(k0, k1):
        sch = scheme[i]
        for k in range(N_COEF):
            out[i, k] = 0.0
        if sch == SCHEME_TRACER:
            continue
        if sch == SCHEME_VERLET:
            # no fluid coupling: the half kicks dt / 2m, dt / 2I of velocity Verlet
            out[i, C_E1] = 0.5 * dt / m[i]
            if rotation:
                out[i, C_RE1] = 0.5 * dt / inertia[i]
            continue
        beta, beta_r = self_resistance(mu, a[i])
        beta *= drag_factor[i]
        out[i, C_MOB] = 1.0 / beta
        tau = m[i] / beta
        kTm = kT / m[i]
        out[i, C_TAU] = tau
        out[i, C_KTM] = kTm
        if sch == SCHEME_EXACT:
            (out[i, C_E1], out[i, C_F1], out[i, C_SRR], out[i, C_SVR],
             out[i, C_SVV]) = ou_coefficients(dt, tau, kTm)
        else:
            out[i, C_SOD] = overdamped_coefficients(dt, tau, kTm)
        out[i, C_NOISE] = 1.0 if kTm > 0.0 else 0.0
        if rotation:
            out[i, C_MOB_R] = 1.0 / beta_r
            tau_r = inertia[i] / beta_r
            kTI = kT / inertia[i] if brownian_torque else 0.0
            if sch == SCHEME_OVERDAMPED:
                out[i, C_RF1] = tau_r
                out[i, C_RSOD] = overdamped_coefficients(dt, tau_r, kTI)
            else:
                (out[i, C_RE1], out[i, C_RF1], out[i, C_RSRR], out[i, C_RSVR],
                 out[i, C_RSVV]) = ou_coefficients(dt, tau_r, kTI)
            out[i, C_NOISE_R] = 1.0 if kTI > 0.0 else 0.0


@nb.njit(cache=True)
def constant_force_table(par, a, m, rho_p, rho_f, mu, out):
    """out (N, 6): each particle's constant force and torque terms [N, N m].  Serial: a
    few ns per particle once per ``advance`` call, where a parallel loop would add its
    compilation to every build."""
    for i in range(a.shape[0]):
        f = constant_forces(par, a[i], m[i], rho_p[i], rho_f, mu, 0.0, 0.0, 0.0, 0.0, 0.0,
                            0.0, 0.0, 0.0, 0.0, _ZERO9)
        for k in range(6):
            out[i, k] = f[k]


@nb.njit(cache=True, inline="always")
def _row6(t, i):
    return t[i, 0], t[i, 1], t[i, 2], t[i, 3], t[i, 4], t[i, 5]


@nb.njit(cache=True, inline="always")
def _coef_row(coef, i):
    c = coef[i]
    return (c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11], c[12],
            c[13], c[14], c[15], c[16], c[17])


@nb.njit(cache=True, inline="always")
def sample_and_forces(geo, neighbours, tets, uvt, ovt, lapU, G_vert, R, par, fc, c, l0, l1,
                      l2, l3, rx, ry, rz, vx, vy, vz, wx, wy, wz, a, m, rho_p, sch):
    """Phase 1 of a step: returns (U_f (3), Omega (3), F (3), T (3)).

    geo, neighbours, tets the mesh arrays and uvt, ovt, lapU, G_vert the flow arrays (the
    items of the mesh and flow tuples of ``drivers.advance``; passed one by one because
    taking an array out of a tuple costs a reference count at every step); R the run
    tuple; c, l the particle's tet and barycentrics; r, v, w its centre [m],
    velocity [m/s], angular velocity [rad/s]; a, m, rho_p its radius, mass, density;
    sch its scheme.

    U_f [m/s] is the fluid velocity the particle is dragged towards (Faxen-corrected,
    Eq. 65; for a tracer its RK4 mean velocity over the step); Omega [rad/s] the fluid's
    angular velocity (zero without rotation); F [N], T [N m] the sum of the run's local
    force and torque terms at the start of the step: the particle's constant terms fc
    (a 6-tuple from ``constant_force_table``) plus those evaluated now.
    """
    rho_f, mu, dt, faxen = R[0], R[1], R[2], R[3]
    if TRACER_RUN:
        ux, uy, uz = rk4_velocity(geo, neighbours, uvt, c, rx, ry, rz, l1, l2, l3, dt)
        return ux, uy, uz, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    ux, uy, uz = velocity_at(uvt, c, l1, l2, l3)
    if NEEDS_GRAD:
        G = gradient_at(G_vert, tets, c, l0, l1, l2, l3)
    else:
        G = _ZERO9
    fx, fy, fz, tx, ty, tz = local_forces(par, a, m, rho_p, rho_f, mu, vx, vy, vz,
                                          wx, wy, wz, ux, uy, uz, G)
    fx, fy, fz = fc[0] + fx, fc[1] + fy, fc[2] + fz
    tx, ty, tz = fc[3] + tx, fc[4] + ty, fc[5] + tz
    if faxen:
        fa = a * a / 6.0
        ux += fa * lapU[c, 0]
        uy += fa * lapU[c, 1]
        uz += fa * lapU[c, 2]
    if ROTATION:
        ox, oy, oz = velocity_at(ovt, c, l1, l2, l3)
    else:
        ox = oy = oz = 0.0
    return ux, uy, uz, ox, oy, oz, fx, fy, fz, tx, ty, tz


@nb.njit(cache=True, inline="always")
def wall_hindered_update(wall_ptr, wall_idx, bface_xyz, bface_normal, wall_bounds, R, c, rx,
                         ry, rz, a, smp, st, wkeep):
    """The overdamped step of a sphere of radius a [m] at (rx, ry, rz) [m] in tet c with
    its wall-hindered self mobility (``wall.hindered_self_step``), relative to the
    nearest wall face of the tet's wall list (``mesh.nearest_wall``: none, free mobility;
    found by ``mesh.nearest_wall_kept`` from the kept answer wkeep of the particle's
    previous step) with kT = R[8] [J]; smp as in ``integrate_and_move``.  Six normals
    from the particle's stream st, in the order of ``interactions.draw_normals`` (the
    lockstep path's).  Returns (displacement (3) [m], velocity (3) [m/s], rotation
    vector (3) [rad], angular velocity (3) [rad/s], st', wkeep'), the velocities
    displacement / dt as the lockstep path leaves them."""
    mu, dt, kT = R[1], R[2], R[8]
    h, f, wkeep = nearest_wall_kept(wall_ptr, wall_idx, bface_xyz, wall_bounds, c, rx, ry,
                                    rz, wkeep)
    if f >= 0:
        nrm = (bface_normal[f, 0], bface_normal[f, 1], bface_normal[f, 2])
    else:
        nrm = (0.0, 0.0, 1.0)
    x0, st = normal_s(st)
    x1, st = normal_s(st)
    x2, st = normal_s(st)
    x3, st = normal_s(st)
    x4, st = normal_s(st)
    x5, st = normal_s(st)
    beta, beta_r = self_resistance(mu, a)
    if ROTATION:
        torque = (smp[9], smp[10], smp[11])
    else:
        torque = (0.0, 0.0, 0.0)
    _v, _w, d, th = hindered_self_step(
        1.0 / beta, 1.0 / beta_r, a, h, nrm, (smp[6], smp[7], smp[8]), torque,
        (smp[0], smp[1], smp[2]), (smp[3], smp[4], smp[5]), kT, (x0, x1, x2, x3, x4, x5), dt)
    return (d[0], d[1], d[2], d[0] / dt, d[1] / dt, d[2] / dt, th[0], th[1], th[2],
            th[0] / dt, th[1] / dt, th[2] / dt, st, wkeep)


@nb.njit(cache=True, inline="always")
def integrate_and_move(geo, neighbours, bface_patch, bface_normal, bface_xyz, wall_bounds,
                       wall_ptr, wall_idx, patch_action, patch_en, patch_et, cyc, R, cf, smp,
                       c, lam, pos, vel, spin, quat, gap, st_rng, a, sch, t_now, wkeep):
    """Phase 2 of a step of a particle: update, walk, boundaries, wall contact.

    The mesh arrays (the mesh tuple without tets) and the patch table (patch_action,
    patch_en, patch_et) come one by one, as in ``sample_and_forces``; cyc is the cyclic
    pairs' tuple (``cyclic.CyclicTable.arrays``, read only at a cyclic crossing); the state of the
    particle as tuples pos, vel, spin = (r), (v), (omega) (CPython passes a call of more
    than 30 arguments as one tuple, which numba cannot inline).

    cf is the particle's row of ``step_coefficients`` as a tuple (loaded once per call).

    smp = (U_f (3), Omega (3), F (3), T (3)) as from ``sample_and_forces`` with F, T
    [N, N m] the total forces and torques (local terms + interactions); lam = (l0..l3)
    the barycentrics in tet c; quat = (q0..q3).

    Wall contact uses a skin: ``gap`` is a lower bound of the particle's distance to the
    nearest wall minus its radius, reduced by each displacement; the nearest wall face is
    searched only when it reaches zero (-1: search now).

    wkeep = (face, tet, margin): the nearest wall face kept from the particle's previous
    step for the wall-hindered update (``mesh.nearest_wall_kept``; (-1, -1, 0.0): none),
    returned updated as the last item (only a ``WALL_HINDRANCE`` build reads it).
    """
    dt, J, wall_reach = R[2], R[5], R[6]
    ux, uy, uz, ox, oy, oz, fx, fy, fz, tx, ty, tz = smp
    rx, ry, rz = pos
    vx, vy, vz = vel
    wx, wy, wz = spin
    fate = ACTIVE
    fpatch = -1
    tf = math.nan
    n_reb = 0
    n_retry = 0
    n_rej = 0
    l0, l1, l2, l3 = lam
    q0, q1, q2, q3 = quat
    ox0, oy0, oz0 = rx, ry, rz
    v_old = (vx, vy, vz, wx, wy, wz)
    if TRACER_RUN:
        vx, vy, vz = ux, uy, uz
        dx, dy, dz = vx * dt, vy * dt, vz * dt
    elif SCH_VERLET and sch == SCHEME_VERLET:
        # velocity Verlet, first half: kick with the forces at the step's start, drift;
        # the driver gives the second half kick with the forces at the end
        h = cf[C_E1]
        vx, vy, vz = vx + h * fx, vy + h * fy, vz + h * fz
        dx, dy, dz = vx * dt, vy * dt, vz * dt
        if ROTATION:
            hr = cf[C_RE1]
            wx, wy, wz = wx + hr * tx, wy + hr * ty, wz + hr * tz
            q0, q1, q2, q3 = rotate_quat(q0, q1, q2, q3, wx * dt, wy * dt, wz * dt)
    elif WALL_HINDRANCE:
        # overdamped, wall-hindered self mobility (no interactions): the step of
        # ``physics.hydro.step`` for one sphere, at the exact distance to its nearest wall
        (dx, dy, dz, vx, vy, vz, thx, thy, thz, wx, wy, wz,
         st_rng, wkeep) = wall_hindered_update(wall_ptr, wall_idx, bface_xyz, bface_normal,
                                               wall_bounds, R, c, rx, ry, rz, a, smp, st_rng,
                                               wkeep)
        if ROTATION:
            q0, q1, q2, q3 = rotate_quat(q0, q1, q2, q3, thx, thy, thz)
    else:
        # the run's schemes and noise are constants of the build (``drivers.build``): a
        # scheme or a draw no particle of the run uses is not compiled
        if SCH_EXACT and SCH_OVERDAMPED:
            od = sch == SCHEME_OVERDAMPED
        else:
            od = SCH_OVERDAMPED
        if NOISE:
            noise = cf[C_NOISE] != 0.0
        else:
            noise = False
        mob = cf[C_MOB]
        e1, f1, s_rr, s_vr, s_vv, s_od = (cf[C_E1], cf[C_F1], cf[C_SRR], cf[C_SVR],
                                          cf[C_SVV], cf[C_SOD])
        if DRAG_SN:
            # Schiller-Naumann: beta_eff = f(Re_p) beta at the slip of the step's start,
            # the step's coefficients recomputed for it (physics.resistance.schiller_naumann)
            sx, sy, sz = ux - vx, uy - vy, uz - vz
            fd = schiller_naumann_factor(
                R[0] * 2.0 * a * math.sqrt(sx * sx + sy * sy + sz * sz) / R[1])
            if fd != 1.0:
                mob = mob / fd
                tau_eff = cf[C_TAU] / fd
                if od:
                    s_od = overdamped_coefficients(dt, tau_eff, cf[C_KTM])
                else:
                    e1, f1, s_rr, s_vr, s_vv = ou_coefficients(dt, tau_eff, cf[C_KTM])
        gx, gy, gz = ux + fx * mob, uy + fy * mob, uz + fz * mob  # drift velocity w
        dx, dy, dz, vx, vy, vz, st_rng = ou_step(
            gx, gy, gz, vx, vy, vz, dt, e1, f1, s_rr, s_vr, s_vv, s_od, od, noise, st_rng)
        if ROTATION:
            if NOISE_R:
                noise_r = cf[C_NOISE_R] != 0.0
            else:
                noise_r = False
            mob_r = cf[C_MOB_R]
            thx, thy, thz, wx, wy, wz, st_rng = ou_step(
                ox + tx * mob_r, oy + ty * mob_r, oz + tz * mob_r, wx, wy, wz, dt,
                cf[C_RE1], cf[C_RF1], cf[C_RSRR], cf[C_RSVR],
                cf[C_RSVV], cf[C_RSOD], od, noise_r, st_rng)
            q0, q1, q2, q3 = rotate_quat(q0, q1, q2, q3, thx, thy, thz)

    # 2-D case: no motion normal to the plane (as OpenFOAM's constrainDisplacement)
    if R[7] == 0:
        dx = vx = 0.0
    elif R[7] == 1:
        dy = vy = 0.0
    elif R[7] == 2:
        dz = vz = 0.0

    # ---- non-finite state (NaN / inf from the flow, the forces or the update): fate
    # INVALID, the particle kept as it was at the start of the step; never counted active
    if not math.isfinite(dx + dy + dz + vx + vy + vz + wx + wy + wz + q0 + q1 + q2 + q3):
        return (c, l0, l1, l2, l3, rx, ry, rz, v_old[0], v_old[1], v_old[2], v_old[3],
                v_old[4], v_old[5], quat[0], quat[1], quat[2], quat[3], gap, st_rng,
                INVALID, -1, t_now, 0, 0, 0, 0, wkeep)

    # ---- move: in the tet (most steps), or walk with the patch actions (``move``)
    x1, y1, z1 = rx + dx, ry + dy, rz + dz
    crossings = 0
    e0, e1, e2, e3 = bary(geo, c, x1, y1, z1)
    if min(min(e0, e1), min(e2, e3)) >= -BARY_TOL:
        rx, ry, rz = x1, y1, z1
        l0, l1, l2, l3 = e0, e1, e2, e3
    else:
        (c, rx, ry, rz, vx, vy, vz, wx, wy, wz, q0, q1, q2, q3, fate, fpatch, tf, crossings,
         n_reb, n_retry, n_rej) = walk_move(
            geo, neighbours, bface_patch, bface_normal, patch_action, patch_en, patch_et, cyc,
            c, (rx, ry, rz), (x1, y1, z1), (l0, l1, l2, l3), (e0, e1, e2, e3), (vx, vy, vz),
            (wx, wy, wz), (q0, q1, q2, q3), a, J, sch, dt, t_now)
        if fate != ACTIVE:
            return (c, l0, l1, l2, l3, rx, ry, rz, vx, vy, vz, wx, wy, wz, q0, q1, q2, q3, gap,
                    st_rng, fate, fpatch, tf, crossings, n_reb, n_retry, n_rej, wkeep)
        # walked (or bounced) into another tet: barycentrics there
        l0, l1, l2, l3 = bary(geo, c, rx, ry, rz)

    # ---- finite size: contact with a wall face near the tet, when the skin ran out
    if a > 0.0:
        gap -= math.sqrt((rx - ox0) ** 2 + (ry - oy0) ** 2 + (rz - oz0) ** 2)
        if gap <= 0.0:
            (gap, c, rx, ry, rz, vx, vy, vz, wx, wy, wz, l0, l1, l2, l3, fate, fpatch, dreb,
             drej) = wall_skin(geo, neighbours, bface_patch, bface_normal, bface_xyz,
                               wall_bounds, wall_ptr, wall_idx, patch_action, patch_en,
                               patch_et, c, (rx, ry, rz), (vx, vy, vz), (wx, wy, wz),
                               (l0, l1, l2, l3), a, J, sch, wall_reach, (ox0, oy0, oz0),
                               n_reb > 0)
            n_reb += dreb
            n_rej += drej
            if fate != ACTIVE:
                tf = t_now + dt
    if WALL_HINDRANCE:
        # the kept face's margin over the runner-up shrinks by at most twice the move
        mv = math.sqrt((rx - ox0) ** 2 + (ry - oy0) ** 2 + (rz - oz0) ** 2)
        wkeep = (wkeep[0], wkeep[1], wkeep[2] - 2.0 * mv * (1.0 + KEEP_TOL))
    return (c, l0, l1, l2, l3, rx, ry, rz, vx, vy, vz, wx, wy, wz, q0, q1, q2, q3, gap, st_rng,
            fate, fpatch, tf, crossings, n_reb, n_retry, n_rej, wkeep)


@nb.njit(cache=True, inline="always")
def _store(r, v, omega, q, cell, rng, gap, stats, i, c, rx, ry, rz, vx, vy, vz, wx, wy, wz,
           quat, g, st_rng, counts):
    """Write particle i's state back and add its counts (crossings, rebounds, walk
    retries, rejected steps) to stats[i] (not touched when all are zero: most lockstep
    steps, where the row's read and write would be memory traffic for nothing)."""
    if counts[0] != 0 or counts[1] != 0 or counts[2] != 0 or counts[3] != 0:
        stats[i, STAT_CROSSINGS] += counts[0]
        stats[i, STAT_REBOUNDS] += counts[1]
        stats[i, STAT_WALK_RETRY] += counts[2]
        stats[i, STAT_REJECTED] += counts[3]
    rng[i] = st_rng
    gap[i] = g
    r[i, 0], r[i, 1], r[i, 2] = rx, ry, rz
    v[i, 0], v[i, 1], v[i, 2] = vx, vy, vz
    omega[i, 0], omega[i, 1], omega[i, 2] = wx, wy, wz
    q[i, 0], q[i, 1], q[i, 2], q[i, 3] = quat
    cell[i] = c


@nb.njit(cache=True, nogil=True, _nrt=False)
def _advance_chunk(M, F, B, R, par, fconst, coef, r, v, omega, q, cell, fate, patch, t_fate,
                   rng, gap, a, m, rho_p, scheme, n_steps, t0, order, stats, wall_kept, k0,
                   k1):
    """All n_steps steps of the ACTIVE particles order[k0:k1] (``advance_fused``'s
    chunks), each particle's steps back to back.  Serial, run on chunks from threads
    (``chunks.run_chunks``; the GIL is released): numba's parallel loop around it cost
    9 s of compilation on a first run.  The tuples are unpacked here, once per chunk,
    not in the step loop (``sample_and_forces``).

    Compiled without numba's reference counting (``_nrt=False``; nothing here allocates):
    inlining binds the array arguments of the phase functions to new variables, and
    with reference counting each is an atomic incref/decref in the step loop (a tracer
    step took 1.5x as long)."""
    (geo, neighbours, tets, bface_patch, bface_normal, bface_xyz, wall_bounds, wall_ptr,
     wall_idx) = M
    uvt, ovt, lapU, G_vert = F
    patch_action, patch_en, patch_et, cy0, cy1, cy2, cy3, cy4, cy5 = B
    cyc = (cy0, cy1, cy2, cy3, cy4, cy5)
    dt = R[2]
    for k in range(k0, k1):
        i = order[k]
        if fate[i] != ACTIVE:
            continue
        c = cell[i]
        rx, ry, rz = r[i, 0], r[i, 1], r[i, 2]
        vx, vy, vz = v[i, 0], v[i, 1], v[i, 2]
        wx, wy, wz = omega[i, 0], omega[i, 1], omega[i, 2]
        q0, q1, q2, q3 = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
        ai, mi, rhoi, sch = a[i], m[i], rho_p[i], scheme[i]
        g = gap[i]
        st_rng = rng[i]
        cf = _coef_row(coef, i)
        fc = _row6(fconst, i)
        l0, l1, l2, l3 = bary(geo, c, rx, ry, rz)
        n_cross = n_reb = n_retry = n_rej = 0
        wkeep = (-1, -1, 0.0)   # the nearest wall face, kept over the steps
        if WALL_HINDRANCE and wall_kept.shape[0] > 0:
            wkeep = _kept_load(wall_kept, i, rx, ry, rz)
        for s in range(n_steps):
            ux, uy, uz, ox, oy, oz, fx, fy, fz, tx, ty, tz = sample_and_forces(
                geo, neighbours, tets, uvt, ovt, lapU, G_vert, R, par, fc, c, l0, l1, l2, l3,
                rx, ry, rz, vx, vy, vz, wx, wy, wz, ai, mi, rhoi, sch)
            # no interactions: + 0.0 where the lockstep driver adds them, same rounding
            smp = (ux, uy, uz, ox, oy, oz, fx + 0.0, fy + 0.0, fz + 0.0, tx + 0.0,
                   ty + 0.0, tz + 0.0)
            (c, l0, l1, l2, l3, rx, ry, rz, vx, vy, vz, wx, wy, wz, q0, q1, q2, q3, g,
             st_rng, f_new, f_patch, f_t, dc, dr, dw, dj, wkeep) = integrate_and_move(
                geo, neighbours, bface_patch, bface_normal, bface_xyz, wall_bounds, wall_ptr,
                wall_idx, patch_action, patch_en, patch_et, cyc, R, cf, smp, c, (l0, l1, l2, l3),
                (rx, ry, rz), (vx, vy, vz), (wx, wy, wz), (q0, q1, q2, q3), g, st_rng, ai, sch,
                t0 + s * dt, wkeep)
            n_cross += dc
            n_reb += dr
            n_retry += dw
            n_rej += dj
            if f_new != ACTIVE:
                fate[i] = f_new
                patch[i] = f_patch
                t_fate[i] = f_t
                break
        _store(r, v, omega, q, cell, rng, gap, stats, i, c, rx, ry, rz, vx, vy, vz, wx, wy, wz,
               (q0, q1, q2, q3), g, st_rng, (n_cross, n_reb, n_retry, n_rej))
        if WALL_HINDRANCE and wall_kept.shape[0] > 0:
            _kept_store(wall_kept, i, wkeep, rx, ry, rz)


@nb.njit(cache=True, inline="always")
def _kept_load(wall_kept, i, rx, ry, rz):
    """Particle i's kept nearest wall face (face, tet, margin) from row i of wall_kept
    (N, 6) = (face, tet, margin, x, y, z), if the row was stored at the particle's
    present centre (bit for bit: nothing moved it since); else none, (-1, -1, 0.0)."""
    if (wall_kept[i, 3] == rx and wall_kept[i, 4] == ry and wall_kept[i, 5] == rz
            and wall_kept[i, 0] >= 0.0):
        return (np.int64(wall_kept[i, 0]), np.int64(wall_kept[i, 1]), wall_kept[i, 2])
    return (-1, -1, 0.0)


@nb.njit(cache=True, inline="always")
def _kept_store(wall_kept, i, wkeep, rx, ry, rz):
    """Store particle i's kept face wkeep and its centre (rx, ry, rz) [m] in row i of
    wall_kept (``_kept_load``)."""
    wall_kept[i, 0] = wkeep[0]
    wall_kept[i, 1] = wkeep[1]
    wall_kept[i, 2] = wkeep[2]
    wall_kept[i, 3] = rx
    wall_kept[i, 4] = ry
    wall_kept[i, 5] = rz


# particles per chunk of the fused driver, at least (a chunk is a call from a thread)
FUSED_MIN_CHUNK = 64
# chunks per thread: the threads balance one that starts late or particles that leave
# early; two static halves made 2-thread runs at N = 1e4 vary by +-20 %
FUSED_CHUNKS_PER_THREAD = 16


def advance_fused(M, F, B, R, par, fconst, coef, r, v, omega, q, cell, fate, patch, t_fate,
                  rng, gap, a, m, rho_p, scheme, n_steps, t0, order, stats,
                  wall_kept=None) -> None:
    """Advance every ACTIVE particle by n_steps steps of dt [s] from t0 [s], each
    particle's steps back to back (no interactions), on ``numba.get_num_threads()``
    threads.

    M, F, B, R: the mesh, flow, patch-table and run tuples (``drivers.advance``).
    Arrays (N particles), updated in place: r, v, omega (N, 3) [m, m/s, rad/s], q (N, 4),
    cell (N,), fate (N,) int8, patch (N,) int32, t_fate (N,) [s], rng (N,) uint64,
    gap (N,) [m] (the wall skin; -1 to search), stats (N, N_STATS) int64 (added to).
    Read: a, m, rho_p (N,) [m, kg, kg/m^3], scheme (N,) int8, coef (N, N_COEF)
    (``step_coefficients``), par the packed term parameters, fconst (N, 6) the constant
    terms (``constant_force_table``), order (N,) the processing
    order (particles by tet, so that a thread's particles share cached tets).
    wall_kept (N, 6): each particle's nearest wall face kept from one call to the next
    by a wall-hindrance build (``_kept_load``; None or no rows: none kept).
    """
    if wall_kept is None:
        wall_kept = np.zeros((0, 6))
    run_chunks(_advance_chunk, order.shape[0], M, F, B, R, par, fconst, coef, r, v, omega, q,
               cell, fate, patch, t_fate, rng, gap, a, m, rho_p, scheme, n_steps, t0, order,
               stats, wall_kept, min_parallel=2 * FUSED_MIN_CHUNK,
               chunks_per_thread=FUSED_CHUNKS_PER_THREAD)


# lockstep: the particles in chunks of LOCKSTEP_CHUNK (in processing order), one
# non-inlined call per chunk, so that the tuples are unpacked (and their arrays
# reference-counted) once per chunk rather than once per particle
LOCKSTEP_CHUNK = 256
# how many particles ahead ``_step_chunk`` prefetches a particle's rows
PREFETCH_AHEAD = 24


@nb.njit(cache=True, _nrt=False)
def _step_chunk(M, F, B, R, par, fconst, coef, species, interaction, r, v, omega, q, cell,
                fate, patch, t_fate, rng, gap, a, m, rho_p, scheme, t_now, stats, k0, k1):
    """One step of the ACTIVE particles k0 <= i < k1 with their interaction forces
    (``lockstep_step``; an interaction array of no rows: none, not read).  Without
    reference counting, as ``_advance_chunk``."""
    inter = interaction.shape[0] > 0
    (geo, neighbours, tets, bface_patch, bface_normal, bface_xyz, wall_bounds, wall_ptr,
     wall_idx) = M
    uvt, ovt, lapU, G_vert = F
    patch_action, patch_en, patch_et, cy0, cy1, cy2, cy3, cy4, cy5 = B
    cyc = (cy0, cy1, cy2, cy3, cy4, cy5)
    faxen = R[3]
    for i in range(k0, k1):
        j = i + PREFETCH_AHEAD
        if j < k1:
            cj = cell[j]
            sj = species[j]
            prefetch_row(coef, sj, 0)
            prefetch_row(coef, sj, 64)
            if DRAG_SN:
                prefetch_row(coef, sj, 128)   # C_TAU, C_KTM: read only then
            prefetch_row(fconst, sj, 0)
            prefetch_row(r, j, 0)
            prefetch_row(v, j, 0)
            prefetch_row(omega, j, 0)
            prefetch_row(q, j, 0)
            prefetch_row(geo, cj, 0)
            prefetch_row(geo, cj, 64)
            prefetch_row(uvt, cj, 0)
            prefetch_row(uvt, cj, 64)
            if ROTATION:
                prefetch_row(ovt, cj, 0)
                prefetch_row(ovt, cj, 64)
            if faxen:
                prefetch_row(lapU, cj, 0)
            prefetch_row(neighbours, cj, 0)
        if fate[i] != ACTIVE:
            continue
        c = cell[i]
        rx, ry, rz = r[i, 0], r[i, 1], r[i, 2]
        vx, vy, vz = v[i, 0], v[i, 1], v[i, 2]
        wx, wy, wz = omega[i, 0], omega[i, 1], omega[i, 2]
        ai, sch = a[i], scheme[i]
        sp = species[i]
        l0, l1, l2, l3 = bary(geo, c, rx, ry, rz)
        ux, uy, uz, ox, oy, oz, fx, fy, fz, tx, ty, tz = sample_and_forces(
            geo, neighbours, tets, uvt, ovt, lapU, G_vert, R, par, _row6(fconst, sp), c,
            l0, l1, l2, l3, rx, ry, rz, vx, vy, vz, wx, wy, wz, ai, m[i], rho_p[i], sch)
        if inter:
            smp = (ux, uy, uz, ox, oy, oz, fx + interaction[i, 0], fy + interaction[i, 1],
                   fz + interaction[i, 2], tx + interaction[i, 3], ty + interaction[i, 4],
                   tz + interaction[i, 5])
        else:
            # no interactions: + 0.0 as in the fused driver, same rounding
            smp = (ux, uy, uz, ox, oy, oz, fx + 0.0, fy + 0.0, fz + 0.0, tx + 0.0,
                   ty + 0.0, tz + 0.0)
        (c, l0, l1, l2, l3, rx, ry, rz, vx, vy, vz, wx, wy, wz, q0, q1, q2, q3, g,
         st_rng, f_new, f_patch, f_t, dc, dr, dw, dj, _wk) = integrate_and_move(
            geo, neighbours, bface_patch, bface_normal, bface_xyz, wall_bounds, wall_ptr,
            wall_idx, patch_action, patch_en, patch_et, cyc, R, _coef_row(coef, sp), smp, c,
            (l0, l1, l2, l3), (rx, ry, rz), (vx, vy, vz), (wx, wy, wz),
            (q[i, 0], q[i, 1], q[i, 2], q[i, 3]), gap[i], rng[i], ai, sch, t_now,
            (-1, -1, 0.0))
        if f_new != ACTIVE:
            fate[i] = f_new
            patch[i] = f_patch
            t_fate[i] = f_t
        _store(r, v, omega, q, cell, rng, gap, stats, i, c, rx, ry, rz, vx, vy, vz, wx, wy,
               wz, (q0, q1, q2, q3), g, st_rng, (dc, dr, dw, dj))


@nb.njit(cache=True, parallel=True)
def lockstep_step(M, F, B, R, par, fconst, coef, species, interaction, r, v, omega, q, cell,
                  fate, patch, t_fate, rng, gap, a, m, rho_p, scheme, t_now, stats,
                  n_steps=1):
    """n_steps steps of dt [s] from t_now [s] for every ACTIVE particle, all of them one
    step at a time (the lockstep driver's step; n_steps > 1 only when nothing is computed
    between steps, so that the loop over steps is not a Python loop of calls, each of
    which cost ~0.13 ms of argument checking): sample the flow and the local terms, add
    the particle's row of interaction
    (N, 6) (the pair and many-body forces and torques [N, N m] of the step, computed by
    the driver from the state at the step's start; (0, 6): no interactions), update,
    walk, boundaries.  Arguments
    as ``advance_fused`` (without n_steps and order: the particles are processed in index
    order, which the driver makes tet order by gathering them), except that coef and
    fconst are tables of species (S, N_COEF), (S, 6) and particle i reads their rows
    species[i] (``drivers.species_table``: particles of the same size and material share
    a row, so that a step reads 192 bytes less per particle from memory)."""
    n = r.shape[0]
    dt = R[2]
    for s in range(n_steps):
        # the time as the driver's Python loop computes it, t0 + s dt: the same rounding
        t_s = t_now + s * dt
        for ch in nb.prange((n + LOCKSTEP_CHUNK - 1) // LOCKSTEP_CHUNK):
            k0 = ch * LOCKSTEP_CHUNK
            _step_chunk(M, F, B, R, par, fconst, coef, species, interaction, r, v, omega, q,
                        cell, fate, patch, t_fate, rng, gap, a, m, rho_p, scheme, t_s, stats,
                        k0, min(k0 + LOCKSTEP_CHUNK, n))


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
