"""Gravity with buoyancy."""

from __future__ import annotations

import numpy as np


def gravity_buoyancy(m: np.ndarray, rho_p: np.ndarray, rho_f: float, g) -> np.ndarray:
    """Weight minus buoyancy, F = m (1 - rho_f / rho_p) g.

    Args:
        m: (N,) particle masses [kg]; rho_p: (N,) particle densities [kg/m^3].
        rho_f: fluid density [kg/m^3]; g: (3,) gravitational acceleration [m/s^2].

    Returns:
        (N, 3) force [N].
    """
    g = np.asarray(g, dtype=np.float64).reshape(3)
    return (m * (1.0 - rho_f / rho_p))[:, None] * g[None, :]
