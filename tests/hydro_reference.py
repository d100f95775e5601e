"""Exact two-sphere and sphere-wall results used as references by tests/test_hydro_*.py.

All are the classical bispherical-coordinate series for two equal spheres of radius a
at centre distance r (cosh(alpha) = r / (2 a)), summed to convergence:

- ``stimson_jeffery``: drag factor lambda = F / (6 pi mu a U) of each of two equal
  spheres moving with the same velocity U along their line of centres (Stimson &
  Jeffery, Proc. R. Soc. A 111, 110, 1926); lambda -> 0.645 at contact;
- ``approach``: the same for two equal spheres moving toward each other with equal and
  opposite velocities (Maude 1961; Brenner, Chem. Eng. Sci. 16, 242, 1961);
- ``jeffery_rotation``: torque factor T / (8 pi mu a^3 Omega) of two equal spheres
  rotating about their line of centres, with the same (sign = +1) or opposite
  (sign = -1) angular velocities (Jeffery, Proc. London Math. Soc. 14, 327, 1915).

The mobility functions of Jeffrey & Onishi (J. Fluid Mech. 139, 261, 1984) along the
line of centres follow by symmetry: x11a +- x12a = 1 / lambda (same / approaching),
x11c +- x12c = 1 / (torque factor) (same / opposite).  Checked against Batchelor's
(J. Fluid Mech. 74, 1, 1976) far-field series, x11a = 1 - 15/4 r^-4 + 11/2 r^-6 and
x12a = 3/2 r^-1 - r^-3 + 75/4 r^-7 (r in units of a), in test_hydro_rpy.py.
"""

from __future__ import annotations

import math


def _bisph(rho: float, same: bool) -> float:
    alpha = math.acosh(rho / 2.0)
    sa = math.sinh(alpha)
    s = 0.0
    for n in range(1, 1_000_000):
        k = n + 0.5
        if (2 * n + 1) * alpha > 700.0:
            break
        if same:
            t = 1.0 - (4.0 * math.sinh(k * alpha) ** 2 - (2 * n + 1) ** 2 * sa * sa) / (
                2.0 * math.sinh((2 * n + 1) * alpha) + (2 * n + 1) * math.sinh(2.0 * alpha)
            )
        else:
            t = (4.0 * math.cosh(k * alpha) ** 2 + (2 * n + 1) ** 2 * sa * sa) / (
                2.0 * math.sinh((2 * n + 1) * alpha) - (2 * n + 1) * math.sinh(2.0 * alpha)
            ) - 1.0
        term = n * (n + 1) / ((2.0 * n - 1.0) * (2.0 * n + 3.0)) * t
        s += term
        if abs(term) < 1e-16 * abs(s):
            break
    return 4.0 / 3.0 * sa * s


def stimson_jeffery(rho: float) -> float:
    """Drag factor of two equal spheres moving together along their line of centres;
    rho = r / a > 2."""
    return _bisph(rho, True)


def approach(rho: float) -> float:
    """Drag factor of two equal spheres approaching each other; rho = r / a > 2."""
    return _bisph(rho, False)


def jeffery_rotation(rho: float, sign: float) -> float:
    """Torque factor of two equal spheres rotating about their line of centres with
    angular velocities Omega and sign * Omega; rho = r / a > 2."""
    alpha = math.acosh(rho / 2.0)
    sa = math.sinh(alpha)
    s = 0.0
    for k in range(1, 1_000_000):
        if k * alpha > 300.0:
            break
        t = (sa / math.sinh(k * alpha)) ** 3
        # same rotation: alternating images; opposite: the midplane is a wall
        s += (-sign) ** (k + 1) * t
        if t < 1e-17:
            break
    return s


def x_functions(rho: float) -> dict[str, float]:
    """Exact x11a, x12a, x11c, x12c of two equal spheres at r / a = rho."""
    ls, la = stimson_jeffery(rho), approach(rho)
    cs, co = jeffery_rotation(rho, 1.0), jeffery_rotation(rho, -1.0)
    return {
        "x11a": 0.5 * (1.0 / ls + 1.0 / la),
        "x12a": 0.5 * (1.0 / ls - 1.0 / la),
        "x11c": 0.5 * (1.0 / cs + 1.0 / co),
        "x12c": 0.5 * (1.0 / cs - 1.0 / co),
    }
