"""Self resistance of an isolated sphere in Stokes flow (Eq. 7 and its rotational form).

``self_resistance`` is what the stepping kernels call; the array forms below use it, so
that 6 pi mu a and 8 pi mu a^3 are written once.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True, inline="always")
def self_resistance(mu: float, a: float) -> tuple:
    """(beta, beta_r) = (6 pi mu a [kg/s], 8 pi mu a^3 [kg m^2/s]) for radius a [m] and
    viscosity mu [Pa s] (Stokes 1851; Kirchhoff for rotation)."""
    return 6.0 * math.pi * mu * a, 8.0 * math.pi * mu * a * a * a


@nb.vectorize(["float64(float64, float64)"], cache=True)
def _beta(mu, a):
    return self_resistance(mu, a)[0]


@nb.vectorize(["float64(float64, float64)"], cache=True)
def _beta_r(mu, a):
    return self_resistance(mu, a)[1]


def stokes_drag(mu: float, a: np.ndarray) -> np.ndarray:
    """Translational drag coefficient beta = 6 pi mu a [kg/s] (Eq. 7); a (N,) [m]."""
    return _beta(float(mu), np.asarray(a, dtype=np.float64))


def rotational_drag(mu: float, a: np.ndarray) -> np.ndarray:
    """Rotational drag coefficient 8 pi mu a^3 [kg m^2/s]; a (N,) [m]."""
    return _beta_r(float(mu), np.asarray(a, dtype=np.float64))


def relaxation_time(m: np.ndarray, mu: float, a: np.ndarray) -> np.ndarray:
    """Particle relaxation time tau_p = m / beta [s] (Eq. 6); m (N,) [kg], a (N,) [m]."""
    return np.asarray(m) / stokes_drag(mu, a)
