"""Gravity with buoyancy: F = m (1 - rho_f / rho_p) g."""

from __future__ import annotations

import numba as nb
import numpy as np

from ..parts import ForceTerm, RunContext


@nb.njit(cache=True, inline="always")
def gravity_buoyancy(par, a, m, rho_p, rho_f, mu, vx, vy, vz, wx, wy, wz, ux, uy, uz, G):
    """Weight minus buoyancy [N] (no torque); par = (gx, gy, gz) [m/s^2]."""
    c = m * (1.0 - rho_f / rho_p)
    return c * par[0], c * par[1], c * par[2], 0.0, 0.0, 0.0


class Gravity(ForceTerm):
    name = "gravity"
    help = ("weight minus buoyancy m (1 - rho_f/rho_p) g, with g from the entry 'gravity' "
            "(default constant/g)")
    default_on = True
    needs = frozenset()
    constant = True
    kernel = gravity_buoyancy

    @classmethod
    def pack(cls, values, ctx: RunContext) -> np.ndarray:
        """(3,) gravitational acceleration [m/s^2]."""
        return np.asarray(ctx.gravity, dtype=np.float64).reshape(3)
