"""Velocity Verlet for the modes without fluid coupling (MD, DPD): kick - drift - (new
forces) - kick.

    v(t + dt/2) = v(t) + (dt / 2) F(t) / m            the step kernel (scheme verlet)
    r(t + dt)   = r(t) + dt v(t + dt/2)                the step kernel, with the walk
    v(t + dt)   = v(t + dt/2) + (dt / 2) F(t + dt) / m  verlet_half_kick (lockstep driver)

Symplectic and time-reversible, second order (Swope, Andersen, Berens, Wilson,
J. Chem. Phys. 76 (1982) 637): the energy error stays bounded, O(dt^2), with no drift
for smooth forces.  Inactive particles are left alone.
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["verlet_half_kick"]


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
