"""Velocity Verlet for the conservative (MD) mode: kick - drift - (new forces) - kick.

    v(t + dt/2) = v(t) + (dt / 2) F(t) / m            verlet_half_kick
    r(t + dt)   = r(t) + dt v(t + dt/2)                verlet_drift
    v(t + dt)   = v(t + dt/2) + (dt / 2) F(t + dt) / m  verlet_half_kick

Symplectic and time-reversible, second order (Swope, Andersen, Berens, Wilson,
J. Chem. Phys. 76 (1982) 637): the energy error stays bounded, O(dt^2), with no drift
for smooth forces.  Inactive particles are left alone.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["verlet_half_kick", "verlet_drift"]


@nb.njit(cache=True)
def verlet_half_kick(vel: np.ndarray, force: np.ndarray, m: np.ndarray, dt: float,
                     active: np.ndarray) -> None:
    """v += (dt / 2) F / m in place; vel, force (N, 3) [m/s], [N]; m (N,) [kg]; dt [s]."""
    h = 0.5 * dt
    for i in range(vel.shape[0]):
        if active[i]:
            c = h / m[i]
            vel[i, 0] += c * force[i, 0]
            vel[i, 1] += c * force[i, 1]
            vel[i, 2] += c * force[i, 2]


@nb.njit(cache=True)
def verlet_drift(pos: np.ndarray, vel: np.ndarray, dt: float, active: np.ndarray) -> None:
    """r += dt v in place; pos (N, 3) [m], vel (N, 3) [m/s], dt [s]."""
    for i in range(pos.shape[0]):
        if active[i]:
            pos[i, 0] += dt * vel[i, 0]
            pos[i, 1] += dt * vel[i, 1]
            pos[i, 2] += dt * vel[i, 2]
