"""Time integrators of the engine, each written once and used by every driver.

``ou``: the exact Ornstein-Uhlenbeck update of (r, v) and (theta, omega) for any
dt / tau_p and its overdamped (Ermak-McCammon) limit, and the automatic choice;
``rk4``: classical RK4 for massless tracers; ``quaternion``: orientation updates.
"""

from .ou import (
    AUTO_OVERDAMPED_X,
    SCHEME_EXACT,
    SCHEME_NAMES,
    SCHEME_OVERDAMPED,
    SCHEME_TRACER,
    SCHEME_VERLET,
    choose_scheme,
    ou_coefficients,
    ou_step,
    overdamped_coefficients,
)
from .quaternion import quat_from_rotvec, quat_mul, quat_rotate_vector, rotate_quat

__all__ = [
    "AUTO_OVERDAMPED_X", "SCHEME_EXACT", "SCHEME_NAMES", "SCHEME_OVERDAMPED", "SCHEME_TRACER",
    "SCHEME_VERLET",
    "choose_scheme", "ou_coefficients", "ou_step", "overdamped_coefficients",
    "quat_from_rotvec", "quat_mul", "quat_rotate_vector", "rotate_quat",
]
