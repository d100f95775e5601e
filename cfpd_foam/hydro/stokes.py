"""Self resistance of an isolated sphere in Stokes flow (Eq. 7 and its rotational form)."""

from __future__ import annotations

import numpy as np


def stokes_drag(mu: float, a: np.ndarray) -> np.ndarray:
    """Translational drag coefficient beta = 6 pi mu a [kg/s] (Eq. 7); a (N,) [m]."""
    return 6.0 * np.pi * mu * np.asarray(a)


def rotational_drag(mu: float, a: np.ndarray) -> np.ndarray:
    """Rotational drag coefficient 8 pi mu a^3 [kg m^2/s]; a (N,) [m]."""
    return 8.0 * np.pi * mu * np.asarray(a) ** 3


def relaxation_time(m: np.ndarray, mu: float, a: np.ndarray) -> np.ndarray:
    """Particle relaxation time tau_p = m / beta [s] (Eq. 6); m (N,) [kg], a (N,) [m]."""
    return np.asarray(m) / stokes_drag(mu, a)
