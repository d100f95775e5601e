"""Soft-sphere contact: the linear spring-dashpot of Cundall & Strack (1979), between two
spheres and between a sphere and a wall.

Instantaneous impulses (``collide``, ``pairs.contact``) cannot hold a resting contact: a
bead resting on another under gravity gets a new approach velocity g dt every step.  A
soft contact lets the spheres overlap by delta = a_i + a_j - r > 0 (a sphere and a wall:
delta = a - d, d the exact distance from the centre to the nearest wall face) and pushes
them apart along the line of centres n (from j to i; the wall normal into the fluid)::

    F_n = k delta - gamma v_n          (delta > 0; 0 otherwise)

v_n = (v_i - v_j) . n the normal relative velocity (> 0 separating), k [N/m] the normal
stiffness (Cundall & Strack, Geotechnique 29 (1979) 47).  The contact is a damped
oscillator of the reduced mass m_eff = m_i m_j / (m_i + m_j) (m for a wall), and the
damping is chosen from the normal restitution e in (0, 1] by the closed form of the
linear dashpot (e.g. Schwager & Poschel, Granular Matter 9 (2007) 465, Eqs. 5-8)::

    zeta   = -ln e / sqrt(pi^2 + ln^2 e)           (damping ratio)
    gamma  = 2 zeta sqrt(m_eff k)
    t_c    = pi / (omega_0 sqrt(1 - zeta^2)),  omega_0 = sqrt(k / m_eff)   (contact time)
    e      = exp(-zeta pi / sqrt(1 - zeta^2))   (the velocity ratio after / before)

The force is not clipped at zero: at the end of a contact the dashpot pulls slightly
(F_n < 0 while delta > 0, v_n > 0), and only then is the relation e(zeta) above exact
(clipping makes the effective e larger; Schwager & Poschel 2007).  A resting contact
carries its load with an overlap delta = F / k, e.g. m g / k for a bead on the floor.

Tangential friction (``friction`` mu > 0): the Cundall-Strack tangential spring and dashpot
with the Coulomb limit mu k delta, and the torques on both spheres (``friction``), tuned
so that a collision gives the rough-sphere model of Walton (tangential restitution
``tangentialRestitution`` for a sticking contact, Coulomb sliding otherwise).  mu = 0:
frictionless, no torque.

Time step: the contact is resolved by the integrator only if dt <= t_c / STEPS_PER_CONTACT
(``check_time_step``; t_c is smallest for the lightest pair, m_eff = m_min / 2, and for a
wall m_eff = m_min).

Parameters are packed as (k [N/m], zeta, mu, zeta_t); the kernels get the masses to form
gamma.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ...settings_types import number
from ..parts import Param, RunContext
from .base import PairTerm, WallTerm

__all__ = ["SpringDashpot", "SpringDashpotWall", "damping_ratio", "contact_time",
           "check_time_step", "STEPS_PER_CONTACT"]

# fewest steps per contact time accepted (the usual DEM rule, e.g. t_c / 20 to t_c / 50)
STEPS_PER_CONTACT = 20


def damping_ratio(e: float) -> float:
    """zeta = -ln e / sqrt(pi^2 + ln^2 e) of the linear dashpot for restitution e in (0, 1]."""
    if not 0.0 < e <= 1.0:
        raise ValueError(f"restitution must be in (0, 1], got {e!r}")
    le = math.log(e)
    return -le / math.sqrt(math.pi ** 2 + le * le)


def contact_time(k: float, e: float, m_eff: float) -> float:
    """Duration t_c [s] of a linear spring-dashpot contact of stiffness k [N/m],
    restitution e in (0, 1] and reduced mass m_eff [kg]."""
    z = damping_ratio(e)
    return math.pi / (math.sqrt(k / m_eff) * math.sqrt(1.0 - z * z))


def check_time_step(dt: float, k: float, e: float, m_eff: float, entry: str) -> float:
    """Raise ValueError, naming ``entry`` and what to change, unless dt [s] resolves the
    contact time of the lightest contact (reduced mass m_eff [kg]) with at least
    ``STEPS_PER_CONTACT`` steps; returns t_c [s]."""
    tc = contact_time(k, e, m_eff)
    if dt > tc / STEPS_PER_CONTACT:
        k_max = k * (dt * STEPS_PER_CONTACT / tc) ** -2
        raise ValueError(
            f"{entry}: the contact time t_c = pi sqrt(m_eff / k) / sqrt(1 - zeta^2) = "
            f"{tc:.3g} s (stiffness {k:g} N/m, restitution {e:g}, lightest reduced mass "
            f"{m_eff:.3g} kg) needs deltaT <= t_c / {STEPS_PER_CONTACT} = "
            f"{tc / STEPS_PER_CONTACT:.3g} s, but deltaT is {dt:g} s. Reduce deltaT, or "
            f"the stiffness to <= {k_max:.3g} N/m (a resting bead then overlaps by m g / k).")
    return tc


@nb.njit(cache=True, inline="always")
def spring_dashpot_kernel(par, ai, aj, dx, dy, dz, r, dvx, dvy, dvz, xi, mi, mj):
    """Linear spring-dashpot force on i [N]; par = (k, zeta)."""
    delta = ai + aj - r
    if delta <= 0.0:
        return 0.0, 0.0, 0.0
    meff = mi * mj / (mi + mj)
    vn = (dvx * dx + dvy * dy + dvz * dz) / r
    f = (par[0] * delta - 2.0 * par[1] * math.sqrt(meff * par[0]) * vn) / r
    return f * dx, f * dy, f * dz


@nb.njit(cache=True, inline="always")
def spring_dashpot_energy(par, ai, aj, r):
    """Elastic energy k delta^2 / 2 [J] of the overlap (the dashpot stores none)."""
    delta = ai + aj - r
    if delta <= 0.0:
        return 0.0
    return 0.5 * par[0] * delta * delta


@nb.njit(cache=True, inline="always")
def spring_dashpot_wall_kernel(par, a, h, m, vn):
    """Linear spring-dashpot force along the wall normal [N] at gap h [m] (< 0: overlap)
    for normal velocity vn [m/s] (> 0 away from the wall); par = (k, zeta)."""
    if h >= 0.0:
        return 0.0
    return -par[0] * h - 2.0 * par[1] * math.sqrt(m * par[0]) * vn


@nb.njit(cache=True, inline="always")
def spring_dashpot_wall_energy(par, a, h):
    """Elastic energy k h^2 / 2 [J] of the wall overlap -h."""
    if h >= 0.0:
        return 0.0
    return 0.5 * par[0] * h * h


def _params(who: str) -> tuple[Param, ...]:
    return (
        Param("stiffness", None, "N/m", f"normal stiffness k of the {who} contact (a "
              "resting overlap is load / k; the time step must be <= t_c / "
              f"{STEPS_PER_CONTACT})", number(0.0, unit="N/m")),
        Param("restitution", None, "", f"normal restitution e in (0, 1] of the {who} "
              "contact; sets the dashpot (damping ratio -ln e / sqrt(pi^2 + ln^2 e))",
              number(0.0, hi=1.0)),
        Param("friction", "0", "", f"Coulomb friction coefficient mu >= 0 of the {who} "
              "contact (tangential spring and dashpot limited to mu k delta, torques on the "
              "spheres); 0: frictionless", number(0.0, strict=False)),
        Param("tangentialRestitution", "-0.4", "", "tangential restitution e_t in [-1, 0) "
              f"of a {who} contact that sticks (g_t' = e_t g_t; -1 perfectly rough; "
              "Walton's beta_0 = -e_t); sets the tangential dashpot; used when friction > 0",
              number(-1.0, strict=False, hi=0.0)),
    )


def _pack(entry: str, values) -> np.ndarray:
    e = float(values["restitution"])
    if not 0.0 < e <= 1.0:
        raise ValueError(f"{entry}.restitution: expected a number in (0, 1] (e = 0 is the "
                         f"critically damped limit, whose contact never ends); got {e:g}")
    mu = float(values.get("friction", 0.0))
    et = float(values.get("tangentialRestitution", -0.4))
    if mu < 0.0:
        raise ValueError(f"{entry}.friction: expected a number >= 0; got {mu:g}")
    if not -1.0 <= et < 0.0:
        raise ValueError(f"{entry}.tangentialRestitution: expected a number in [-1, 0) (the "
                         "sticking contact's tangential velocity reverses; 0 would be the "
                         f"critically damped limit); got {et:g}")
    return np.array([float(values["stiffness"]), damping_ratio(e), mu, damping_ratio(-et)])


class SpringDashpot(PairTerm):
    name = "springDashpot"
    help = ("soft-sphere contact (DEM): linear spring k delta and dashpot from the "
            "restitution e (Cundall-Strack 1979), tangential spring with Coulomb friction mu "
            "(Walton's rough spheres); replaces the collisions")
    models = ("inertial",)
    params = _params("sphere-sphere")
    kernel = spring_dashpot_kernel
    energy = spring_dashpot_energy

    @classmethod
    def pack(cls, values, ctx: RunContext, dt: float) -> np.ndarray:
        """(4,): k [N/m], zeta, mu, zeta_t."""
        return _pack(f"pairForces.{cls.name}", values)

    @classmethod
    def reach(cls, values, a_max: float) -> float:
        """0: the force acts only while the spheres overlap."""
        return 0.0


class SpringDashpotWall(WallTerm):
    name = "springDashpot"
    help = ("soft-sphere contact with the rebound walls (DEM): linear spring and dashpot "
            "at the exact wall distance, friction as the pair contact; replaces the walls' "
            "rebound")
    models = ("inertial",)
    params = _params("sphere-wall")
    kernel = spring_dashpot_wall_kernel
    energy = spring_dashpot_wall_energy

    @classmethod
    def pack(cls, values, ctx: RunContext, dt: float) -> np.ndarray:
        """(4,): k [N/m], zeta, mu, zeta_t."""
        return _pack(f"wallForces.{cls.name}", values)

    @classmethod
    def reach(cls, values, a_max: float) -> float:
        """0: the force acts only while the sphere overlaps the wall."""
        return 0.0
