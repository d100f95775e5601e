"""The inertial step with the full many-body resistance: the exact Ornstein-Uhlenbeck
update of the chapter's Eq. 8 for N spheres with mass,

    Mm dV = [F - R (V - U)] dt + B dW,    <B B^T> = 2 kT R,    dX = V dt,

V = (v_i, w_i) (6N,), Mm = diag(m_i I, I_i I) the masses and moments of inertia, R the
grand resistance (6N x 6N, symmetric positive definite: the inverse of the grand
mobility of ``rpy`` / ``rpy_fts``, with lubrication if wanted), U the ambient (u, Omega)
at the centres and F the forces and torques, all held over the step.

Exact for any dt (no dt << tau restriction), by the eigen-decomposition of the
mass-weighted resistance K = Mm^-1/2 R Mm^-1/2 = Q diag(lambda) Q^T (the rates of
M^-1 R, which has the same eigenvalues): in the coordinates z = Q^T Mm^1/2 (V - W),
W = U + R^-1 F, the modes are independent scalar OU processes with rate lambda_k, unit
mass and noise 2 kT lambda_k (Q^T Mm^-1/2 (2 kT R) Mm^-1/2 Q = 2 kT diag(lambda)), so
each is advanced by the one-particle engine's exact update (``integrators.ou.
ou_coefficients``, Ermak & Buckholz 1980) with tau_k = 1 / lambda_k and kT / m -> kT.
The equilibrium is <Mm^1/2 V V^T Mm^1/2> = kT I (equipartition per degree of freedom)
and the velocity autocorrelation <V(t) V(0)^T> = exp(-Mm^-1 R t) kT Mm^-1 (both tested).
Cost O(N^3) per step (one dense eigen-decomposition): for a few hundred spheres.
"""

from __future__ import annotations

import numpy as np

from cfpd_foam.integrators.ou import ou_coefficients


def _mode_coefficients(lam: np.ndarray, dt: float, kT: float) -> np.ndarray:
    """(6N, 5) exact OU coefficients (e1, f1, s_rr, s_vr, s_vv) of every mode."""
    return np.array([ou_coefficients(dt, 1.0 / float(x), kT) for x in lam])


class InertialPropagator:
    """The exact step of ``inertial_step`` for one resistance, mass set, dt and kT: the
    eigen-decomposition and the mode coefficients, computed once (``inertial_step``
    builds one per step, as the resistance changes with the positions; a fixed
    configuration can reuse it)."""

    def __init__(self, mass: np.ndarray, inertia: np.ndarray, resistance: np.ndarray, *,
                 kT: float, dt: float) -> None:
        mass = np.asarray(mass, dtype=np.float64)
        inertia = np.asarray(inertia, dtype=np.float64)
        n = mass.shape[0]
        if inertia.shape != (n,) or resistance.shape != (6 * n, 6 * n):
            raise ValueError(f"inertial_step: resistance must be ({6 * n}, {6 * n}) and "
                             f"inertia ({n},), got {resistance.shape} and {inertia.shape}")
        if not (np.all(mass > 0.0) and np.all(inertia > 0.0) and dt > 0.0 and kT >= 0.0):
            raise ValueError("inertial_step: need mass > 0, inertia > 0, dt > 0, kT >= 0")
        m6 = np.repeat(np.stack([mass, inertia], axis=1), 3, axis=1).reshape(-1)
        self.n = n
        self.dt = float(dt)
        self.kT = float(kT)
        self.resistance = resistance
        self.msq = np.sqrt(m6)
        k = resistance / (self.msq[:, None] * self.msq[None, :])
        lam, self.q = np.linalg.eigh(0.5 * (k + k.T))
        if lam[0] <= 0.0:
            raise ValueError("inertial_step: the resistance is not positive definite "
                             f"(smallest rate {lam[0]:.3g} 1/s)")
        self.rates = lam
        self.coef = _mode_coefficients(lam, dt, kT)

    def step(self, velocity: np.ndarray, force: np.ndarray, ambient: np.ndarray,
             z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(displacement, velocity) after one step from velocity (..., N, 6) (a batch of
        independent copies allowed) with force, ambient (N, 6) and normals z
        (2, ..., 6N); shapes as ``inertial_step``."""
        n6 = 6 * self.n
        v = np.asarray(velocity, dtype=np.float64)
        batch = v.shape[:-2]
        v = v.reshape(-1, n6)
        z = np.asarray(z, dtype=np.float64).reshape(2, -1, n6)
        w = ambient.reshape(-1) + np.linalg.solve(self.resistance, force.reshape(-1))
        c = self.coef
        z0 = (self.msq * (v - w)) @ self.q
        dz = z0 * c[:, 0] + c[:, 3] * z[0] + c[:, 4] * z[1]
        dy = z0 * c[:, 1] + c[:, 2] * z[0]
        v_new = w + (dz @ self.q.T) / self.msq
        disp = w * self.dt + (dy @ self.q.T) / self.msq
        shape = (*batch, self.n, 6)
        return disp.reshape(shape), v_new.reshape(shape)


def inertial_step(
    velocity: np.ndarray,
    mass: np.ndarray,
    inertia: np.ndarray,
    resistance: np.ndarray,
    force: np.ndarray,
    ambient: np.ndarray,
    *,
    kT: float,
    dt: float,
    z: np.ndarray | None = None,
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One exact OU step of N spheres with mass and the full resistance (module
    docstring).

    velocity (N, 6) [m/s, rad/s] (v_i, w_i) at the start; mass (N,) [kg], inertia (N,)
    [kg m^2] (> 0); resistance (6N, 6N) [SI] symmetric positive definite, particle-major
    (F_i, T_i) x (v_j, w_j); force (N, 6) [N, N m] non-hydrodynamic forces and torques;
    ambient (N, 6) [m/s, rad/s] (U(x_i), Omega(x_i)); kT [J] >= 0; dt [s] > 0; z (2, 6N)
    standard normals (the two of each mode), else drawn from rng.

    Returns (displacement (N, 6) [m, rad], velocity (N, 6)) at the end of the step.
    """
    v = np.ascontiguousarray(velocity, dtype=np.float64)
    n = v.shape[0]
    if v.shape != (n, 6) or force.shape != (n, 6) or ambient.shape != (n, 6):
        raise ValueError("inertial_step: velocity, force and ambient must be (N, 6)")
    prop = InertialPropagator(mass, inertia, resistance, kT=kT, dt=dt)
    if z is None:
        if kT > 0.0 and rng is None:
            raise ValueError("inertial_step: kT > 0 needs z (2, 6N) normals or rng")
        z = rng.standard_normal((2, 6 * n)) if kT > 0.0 else np.zeros((2, 6 * n))
    return prop.step(v, force, ambient, z)
