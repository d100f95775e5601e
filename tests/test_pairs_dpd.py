"""DPD building blocks: the Groot-Warren thermostat sets the temperature kT.

Groot & Warren's (1997) standard fluid in reduced units (m = r_c = kT = 1): density 3,
a_ij = 25, gamma = 4.5 (sigma = 3), 648 particles in a 6^3 box with specular walls
(test code), velocity Verlet (``integrators.verlet``: the forces are evaluated with the
half-kicked velocities, Groot-Warren's lambda = 1/2), the pairs from candidate_pairs at
every step, the pair random numbers from ``pairs.random``.  The measured temperature
<v^2>/3 over the last 3/4 of 40 time units, with its error from 20 block averages:

    dt = 0.01: T = 1.0089 +- 0.0046      dt = 0.02: T = 1.0285 +- 0.0043

(over 80 time units dt = 0.02 gives 1.038 +- 0.0035 and dt = 0.04 gives 1.130: the
O(dt^2) excess of lambda = 1/2).  Tests: T(0.01) within 0.025 of kT, T(0.02) > T(0.01),
and the Richardson extrapolation (4 T(0.01) - T(0.02)) / 3 = 1.0023 +- 0.0063 equals kT
within 4 of its standard errors.
"""

from __future__ import annotations

import numpy as np

from cfpd_foam.integrators.verlet import verlet_drift, verlet_half_kick
from cfpd_foam.physics.pairs.accumulate import sum_pair_forces
from cfpd_foam.physics.pairs.base import K_BOLTZMANN
from cfpd_foam.physics.pairs.cells import candidate_pairs
from cfpd_foam.physics.pairs.forces import DPDRepulsion, DPDThermostat
from cfpd_foam.physics.parts import RunContext

SIDE = 6.0


def temperature(dt: float, duration: float = 40.0) -> tuple[float, float]:
    """(mean, standard error) of <v^2>/3 over the last 3/4 of the run."""
    ctx = RunContext(rho_f=0.0, mu=0.0, gravity=(0.0, 0.0, 0.0),
                     temperature=1.0 / K_BOLTZMANN)  # kT = 1
    pc = tuple(DPDRepulsion.pack({"a": 25.0, "rc": 1.0}, ctx, dt))
    pt = tuple(DPDThermostat.pack({"gamma": 4.5, "rc": 1.0}, ctx, dt))
    reach = max(DPDRepulsion.reach({"rc": 1.0}, 0.0), DPDThermostat.reach({"rc": 1.0}, 0.0))
    n = int(3 * SIDE**3)
    rng = np.random.default_rng(2)
    pos = rng.uniform(0, SIDE, (n, 3))
    vel = np.zeros((n, 3))
    m = np.ones(n)
    a = np.zeros(n)
    active = np.ones(n, bool)

    def forces(step):
        I, J = candidate_pairs(pos, a, active, reach)
        f = np.zeros((n, 3))
        sum_pair_forces(DPDRepulsion.kernel, pc, pos, vel, a, I, J, 0, step, f, np.arange(n))
        sum_pair_forces(DPDThermostat.kernel, pt, pos, vel, a, I, J, 7, step, f, np.arange(n))
        return f

    f = forces(0)
    steps = int(round(duration / dt))
    T = np.empty(steps)
    for s in range(steps):
        verlet_half_kick(vel, f, m, dt, active)
        verlet_drift(pos, vel, dt, active)
        lo = pos < 0.0  # specular walls
        pos[lo] = -pos[lo]
        vel[lo] = -vel[lo]
        hi = pos > SIDE
        pos[hi] = 2 * SIDE - pos[hi]
        vel[hi] = -vel[hi]
        f = forces(s + 1)
        verlet_half_kick(vel, f, m, dt, active)
        T[s] = (vel**2).sum() / (3 * n)
    eq = T[steps // 4:]
    eq = eq[: eq.size // 20 * 20].reshape(20, -1).mean(1)
    return float(eq.mean()), float(eq.std(ddof=1) / np.sqrt(20))


def test_dpd_thermostat_temperature():
    t1, e1 = temperature(0.01)
    t2, e2 = temperature(0.02)
    assert abs(t1 - 1.0) < 0.025
    assert t2 > t1  # the O(dt^2) excess
    t0 = (4 * t1 - t2) / 3
    e0 = np.hypot(4 * e1, e2) / 3
    assert abs(t0 - 1.0) < 4 * e0
