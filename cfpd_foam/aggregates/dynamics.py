"""The overdamped (Brownian) step of rigid aggregates: centre + unit quaternion.

Formulation: each aggregate is one rigid body with 6 degrees of freedom (its centre of
mobility X and orientation q, body -> lab), not m spheres held by constraint forces.
The members' offsets b_i are constant in the body frame, so every intra-aggregate
distance is exactly what it was given as at every step (to rounding of the rotation
x + Q b_i, ~1e-16 relative), in every regime, with no iteration: the rigid-body form is
RATTLE's converged limit without its tolerance.  The aggregate's mobility is the
projection of its members' grand resistance (``mobility``).

Per step (Ermak-McCammon for the 6 coordinates, Euler-Maruyama on the lab frame):

    (U, Omega)_lab = (U_0, Omega_0) + Q6 [M_b Q6^T (F, T) + K : (Q^T E Q) + L Q^T lap U]
    dX = U dt + sqrt(2 kT dt) (Q6 B_b Q6^T xi)_t,  theta = Omega dt + (...)_r,
    q <- normalise(dq(theta) q)

with B_b the Cholesky factor of the body mobility M_b (so Q6 B_b Q6^T is a square root
of the lab mobility Q6 M_b Q6^T: <dX dX^T> = 2 kT dt M_lab), xi 6 standard normals from
the aggregate's own random stream, Q6 = diag(Q, Q).  No drift term: about the centre of
mobility the free body's kT div M is zero (``mobility``).  For a one-member aggregate
M_b is the sphere's self mobility exactly, B_b diagonal, and the step is the
single-sphere engine's (``physics.hydro.step._self_step``) to rounding.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..integrators.quaternion import rotate_quat
from ..rng import normal_s


@nb.njit(cache=True, inline="always")
def rotation_matrix(q0, q1, q2, q3, r):
    """Fill r (3, 3) with the rotation matrix of the unit quaternion q (body -> lab)."""
    r[0, 0] = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
    r[0, 1] = 2.0 * (q1 * q2 - q0 * q3)
    r[0, 2] = 2.0 * (q1 * q3 + q0 * q2)
    r[1, 0] = 2.0 * (q1 * q2 + q0 * q3)
    r[1, 1] = 1.0 - 2.0 * (q1 * q1 + q3 * q3)
    r[1, 2] = 2.0 * (q2 * q3 - q0 * q1)
    r[2, 0] = 2.0 * (q1 * q3 - q0 * q2)
    r[2, 1] = 2.0 * (q2 * q3 + q0 * q1)
    r[2, 2] = 1.0 - 2.0 * (q1 * q1 + q2 * q2)


@nb.njit(cache=True, inline="always")
def body_strain(grad, k, r, e, eb):
    """The rate of strain E = (G + G^T)/2 of grad[k] (3, 3) [1/s] into e, and in the body
    frame of rotation matrix r, R^T E R, into eb (both (3, 3), written)."""
    for i in range(3):
        for j in range(3):
            e[i, j] = 0.5 * (grad[k, i, j] + grad[k, j, i])
    for i in range(3):
        for j in range(3):
            s = 0.0
            for p in range(3):
                for m in range(3):
                    s += r[p, i] * e[p, m] * r[m, j]
            eb[i, j] = s


@nb.njit(cache=True)
def draw_xi(rng, active, xi):
    """xi (A, K) standard normals (K = 6 overdamped, 12 inertial) from each active
    aggregate's stream rng (A,) uint64 (advanced in place); zeros for the others."""
    for k in range(rng.shape[0]):
        if not active[k]:
            for j in range(xi.shape[1]):
                xi[k, j] = 0.0
            continue
        s = rng[k]
        for j in range(xi.shape[1]):
            x, s = normal_s(s)
            xi[k, j] = x
        rng[k] = s


@nb.njit(cache=True)
def rigid_step(active, q, mob, sqm, shear, fax, u0, om0, grad, lapu, force, torque, xi,
               amp, dt, disp, theta):
    """One overdamped step of A aggregates (module docstring), in place.

    active (A,) bool; q (A, 4) orientations (updated); mob, sqm (A, 6, 6) body mobility
    and its Cholesky factor; shear (A, 6, 3, 3); fax (A, 6, 3); u0, om0 (A, 3) [m/s],
    [rad/s] ambient velocity and Omega at the centres; grad (A, 3, 3) dU_i/dx_j [1/s];
    lapu (A, 3) [1/(m s)]; force, torque (A, 3) [N], [N m] about the centre; xi (A, 6)
    normals; amp = sqrt(2 kT dt); dt [s].  Writes disp (A, 3) [m] and theta (A, 3) [rad]
    (the centre's displacement and the rotation vector).
    """
    na = q.shape[0]
    r = np.empty((3, 3))
    e = np.empty((3, 3))
    eb = np.empty((3, 3))
    fb = np.empty(6)
    lb = np.empty(3)
    vb = np.empty(6)
    nb_ = np.empty(6)
    xb = np.empty(6)
    lf = np.empty(6)
    for k in range(na):
        if not active[k]:
            for j in range(3):
                disp[k, j] = 0.0
                theta[k, j] = 0.0
            continue
        rotation_matrix(q[k, 0], q[k, 1], q[k, 2], q[k, 3], r)
        body_strain(grad, k, r, e, eb)
        # F, T, lap U and xi rotated into the body frame
        for i in range(3):
            f = 0.0
            t = 0.0
            lp = 0.0
            x1 = 0.0
            x2 = 0.0
            for p in range(3):
                f += r[p, i] * force[k, p]
                t += r[p, i] * torque[k, p]
                lp += r[p, i] * lapu[k, p]
                x1 += r[p, i] * xi[k, p]
                x2 += r[p, i] * xi[k, 3 + p]
            fb[i] = f
            fb[3 + i] = t
            lb[i] = lp
            xb[i] = x1
            xb[3 + i] = x2
        for i in range(6):
            s = 0.0
            w = 0.0
            fx = 0.0
            for j in range(6):
                s += mob[k, i, j] * fb[j]
                w += sqm[k, i, j] * xb[j]
            for p in range(3):
                for m in range(3):
                    s += shear[k, i, p, m] * eb[p, m]
                fx += fax[k, i, p] * lb[p]
            vb[i] = s
            nb_[i] = w
            lf[i] = fx
        for i in range(3):
            v = 0.0
            w = 0.0
            n1 = 0.0
            n2 = 0.0
            l1 = 0.0
            l2 = 0.0
            for p in range(3):
                v += r[i, p] * vb[p]
                w += r[i, p] * vb[3 + p]
                n1 += r[i, p] * nb_[p]
                n2 += r[i, p] * nb_[3 + p]
                l1 += r[i, p] * lf[p]
                l2 += r[i, p] * lf[3 + p]
            # the order of the single-sphere step: (U + Faxen) + M F, then + noise
            disp[k, i] = ((u0[k, i] + l1) + v) * dt + amp * n1
            theta[k, i] = ((om0[k, i] + l2) + w) * dt + amp * n2
        q[k, 0], q[k, 1], q[k, 2], q[k, 3] = rotate_quat(
            q[k, 0], q[k, 1], q[k, 2], q[k, 3], theta[k, 0], theta[k, 1], theta[k, 2])


@nb.njit(cache=True)
def member_positions(ptr, offsets, x, q, out):
    """out (M, 3) [m]: lab-frame centres X_k + Q_k b_i of every member."""
    r = np.empty((3, 3))
    for k in range(ptr.shape[0] - 1):
        rotation_matrix(q[k, 0], q[k, 1], q[k, 2], q[k, 3], r)
        for i in range(ptr[k], ptr[k + 1]):
            for j in range(3):
                out[i, j] = x[k, j] + (r[j, 0] * offsets[i, 0] + r[j, 1] * offsets[i, 1]
                                       + r[j, 2] * offsets[i, 2])


@nb.njit(cache=True)
def gravity_load(q, weight, moment, g, force, torque):
    """Buoyant weight and its torque about each centre: force (A, 3) = weight_k g [N],
    torque (A, 3) = (Q_k s_k) x weight... with weight (A,) [kg] the buoyant masses
    sum (rho_p - rho_f) V_i and moment (A, 3) [kg m] their body-frame moments
    sum (rho_p - rho_f) V_i b_i; g (3,) [m/s^2]."""
    r = np.empty((3, 3))
    for k in range(q.shape[0]):
        rotation_matrix(q[k, 0], q[k, 1], q[k, 2], q[k, 3], r)
        s = np.empty(3)
        for j in range(3):
            s[j] = r[j, 0] * moment[k, 0] + r[j, 1] * moment[k, 1] + r[j, 2] * moment[k, 2]
            force[k, j] = weight[k] * g[j]
        torque[k, 0] = s[1] * g[2] - s[2] * g[1]
        torque[k, 1] = s[2] * g[0] - s[0] * g[2]
        torque[k, 2] = s[0] * g[1] - s[1] * g[0]


def random_quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 4) uniformly distributed unit quaternions (w, x, y, z) (Haar measure on
    SO(3): normalised 4-D Gaussian vectors), w >= 0."""
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    q[q[:, 0] < 0] *= -1.0
    return q


def rotation_matrices(q: np.ndarray) -> np.ndarray:
    """(A, 3, 3) rotation matrices of unit quaternions q (A, 4)."""
    out = np.empty((q.shape[0], 3, 3))
    for k in range(q.shape[0]):
        rotation_matrix(q[k, 0], q[k, 1], q[k, 2], q[k, 3], out[k])
    return out
