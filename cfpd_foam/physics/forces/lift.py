"""Saffman shear lift with Mei's finite-Reynolds-number correction.

A sphere of diameter d = 2 a that slips through a sheared fluid feels a force across the
slip.  In the vector form used by the Euler-Lagrange codes (Crowe et al. 2012, Eq. 4.142;
OpenFOAM's ``SaffmanMeiLiftForce``)::

    F = 1.615 f d^2 sqrt(rho_f mu / |omega|) (u_rel x omega)              [N]

    u_rel = U - v            slip: fluid velocity at the centre minus particle velocity
    omega = curl U           fluid vorticity at the centre, from G[3 i + j] = dU_i/dx_j:
                             (G[7] - G[5], G[2] - G[6], G[3] - G[1])
    |F|   = 1.615 f mu d |u_rel| sqrt(Re_G) sin(u_rel, omega)
          = 6.46 f mu a^2 |u_rel| sqrt(|omega| / nu) sin(u_rel, omega)

In simple shear U = (G y, 0, 0) with |u_rel| along x this is Saffman's (1965, with the
numerical value of the 1968 corrigendum, 6.46 = 81.2 / 4 pi) F = 6.46 mu a^2 u_rel
sqrt(G / nu), directed towards the faster-moving fluid when the particle lags (u_rel
along the flow) and towards the slower fluid when it leads: omega = (0, 0, -G) and
u_rel x omega = (0, u_rel G, 0), which points to +y (faster) for u_rel > 0 whatever the
sign of G.  Only the slip across omega counts (sin); the lift is a true vector (it does not
change sign under reflections, omega being a pseudovector).  The particle's own rotation
does not enter (Saffman: it is of higher order; the spin lift is a separate term).

Mei's correction (Mei 1992, Eq. 8; Crowe et al. 2012, Eqs. 4.145-4.146), f = 1 if the
parameter ``mei`` is false::

    f = (1 - 0.3314 beta^0.5) exp(-Re_p / 10) + 0.3314 beta^0.5    Re_p <= 40
    f = 0.0524 (beta Re_p)^0.5                                      Re_p  > 40

    Re_p = d |u_rel| / nu,   Re_G = d^2 |omega| / nu,   beta = Re_G / (2 Re_p) = a |omega| / |u_rel|

f -> 1 as Re_p -> 0 (at fixed beta and at fixed Re_G).  The two branches meet in their
beta term (0.0524 sqrt(40) = 0.33140) and differ by (1 - 0.3314 beta^0.5) exp(-4) at
Re_p = 40, a jump of at most exp(-4) = 0.018 in f (Mei's correlation is a fit, not
continuous).

Validity: Saffman's result needs Re_p << Re_G^0.5 << 1 (the inner, Stokes region smaller
than the Saffman length sqrt(nu / |omega|) and the slip Reynolds number smaller still),
far from walls.  McLaughlin (1991) showed it falls off when eps = Re_G^0.5 / Re_p is not
large; Mei's fit of McLaughlin's and Dandy & Dwyer's (1990) results covers
0.1 <= Re_p <= 100 and 0.005 <= beta <= 0.4.  Outside that range it is an extrapolation
(for beta > 9.1 the fit even exceeds Saffman's value at finite Re_p).  No wall
corrections.

Numerics: the Re_p <= 40 branch is evaluated as
``exp(-x) + 0.03314 sqrt(Re_G Re_p / 2) (1 - exp(-x)) / x`` with x = Re_p / 10 (the same
number, without dividing by Re_p), and the vorticity enters through its unit vector, so
zero slip or zero vorticity give exact zeros, never NaN.

References:
    P. G. Saffman, The lift on a small sphere in a slow shear flow, J. Fluid Mech. 22
        (1965) 385-400; Corrigendum, J. Fluid Mech. 31 (1968) 624.
    J. B. McLaughlin, Inertial migration of a small sphere in linear shear flows, J. Fluid
        Mech. 224 (1991) 261-274.
    R. Mei, An approximate expression for the shear lift force on a spherical particle at
        finite Reynolds number, Int. J. Multiphase Flow 18 (1992) 145-147.
    C. T. Crowe, J. D. Schwarzkopf, M. Sommerfeld, Y. Tsuji, Multiphase Flows with Droplets
        and Particles, 2nd ed., CRC Press (2012), Sec. 4.3.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ...settings_types import boolean
from ..parts import ForceTerm, Param, RunContext

# Saffman's 6.46 for F in terms of the radius a; 6.46 / 4 for the diameter d.
SAFFMAN = 6.46
_C_D = SAFFMAN / 4.0  # 1.615
# Mei (1992)
MEI_A = 0.3314
MEI_B = 0.0524
MEI_RE = 40.0


@nb.njit(cache=True, inline="always")
def mei_factor(rep, reg):
    """Mei's F / F_Saffman at slip Reynolds number ``rep`` >= 0 and shear Reynolds number
    ``reg`` >= 0 (definitions in the module docstring); 1 at rep = 0."""
    if rep > MEI_RE:
        return MEI_B * math.sqrt(0.5 * reg)
    x = 0.1 * rep
    if x > 1e-5:
        h = -math.expm1(-x) / x  # (1 - exp(-x)) / x
    else:
        h = 1.0 - 0.5 * x * (1.0 - x / 3.0)
    # alpha (1 - e^-x) with alpha = 0.3314 sqrt(reg / (2 rep)) = 0.03314 sqrt(reg rep / 2) h
    return math.exp(-x) + 0.1 * MEI_A * math.sqrt(0.5 * reg * rep) * h


@nb.njit(cache=True, inline="always")
def saffman_mei_lift(par, a, m, rho_p, rho_f, mu, vx, vy, vz, wx, wy, wz, ux, uy, uz, G):
    """Shear lift [N] (no torque); par = (mei,), mei 1.0 or 0.0.  See the module docstring."""
    ox = G[7] - G[5]
    oy = G[2] - G[6]
    oz = G[3] - G[1]
    om = math.sqrt(ox * ox + oy * oy + oz * oz)
    if om == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    ex = ox / om
    ey = oy / om
    ez = oz / om
    rx = ux - vx
    ry = uy - vy
    rz = uz - vz
    d = 2.0 * a
    # 1.615 d^2 sqrt(rho mu / |omega|) (u_rel x omega) = c (u_rel x e_omega)
    c = _C_D * d * d * math.sqrt(rho_f * mu * om)
    if par[0] != 0.0:
        rep = rho_f * d * math.sqrt(rx * rx + ry * ry + rz * rz) / mu
        reg = rho_f * d * d * om / mu
        c *= mei_factor(rep, reg)
    return (c * (ry * ez - rz * ey), c * (rz * ex - rx * ez), c * (rx * ey - ry * ex),
            0.0, 0.0, 0.0)


class SaffmanMeiLift(ForceTerm):
    name = "saffmanMeiLift"
    help = ("Saffman shear lift 1.615 f d^2 sqrt(rho_f mu/|curl U|) (U - v) x curl U, "
            "f Mei's finite-Re correction (Saffman 1965/68, Mei 1992)")
    default_on = False
    models = ("inertial", "brownian")
    needs = frozenset({"U", "gradU"})
    params = (
        Param("mei", "true", "", "Mei's (1992) finite-Reynolds-number correction of the "
              "Saffman lift (false: Saffman's Re_p << Re_G^0.5 << 1 value)", boolean),
    )
    kernel = saffman_mei_lift

    @classmethod
    def pack(cls, values, ctx: RunContext) -> np.ndarray:
        """(1,) float64: mei as 1.0 / 0.0."""
        return np.array([1.0 if values["mei"] else 0.0], dtype=np.float64)
