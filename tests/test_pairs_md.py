"""MD mode building blocks: a Lennard-Jones cluster in vacuum, velocity Verlet, NVE.

27 argon atoms (eps = 1.654e-21 J, sigma = 3.405e-10 m, m = 6.634e-26 kg, time unit
tau = sigma sqrt(m / eps) = 2.16 ps) start on a cubic lattice of spacing 1.12 sigma with
velocities at kT = 0.2 eps (zero total momentum), shifted-force LJ cut at 2.5 sigma, the
pairs from candidate_pairs at every step.  Measured on this machine: over 10^4 steps of
dt = 0.005 tau the energy deviates by at most 2.1e-4 of |E_0| (E_0 = -59.1 eps), with a
linear drift of 1.3e-7 |E_0| over the run; at dt / 2 the deviation is 5.5e-5 (ratio 3.9:
second order).  Bounds: deviation < 1e-3 |E_0|, drift < 1e-5 |E_0|, the halving ratio in
[3, 5]; momentum conserved to 1e-12 of the thermal momentum scale.
"""

from __future__ import annotations

import numpy as np

from cfpd_foam.integrators.verlet import verlet_drift, verlet_half_kick
from cfpd_foam.physics.pairs.accumulate import sum_pair_energy, sum_pair_forces
from cfpd_foam.physics.pairs.cells import candidate_pairs
from cfpd_foam.physics.pairs.forces import LennardJones
from cfpd_foam.physics.parts import RunContext

EPS, SIG, MASS = 1.654e-21, 3.405e-10, 6.634e-26
TAU = SIG * np.sqrt(MASS / EPS)


def run_cluster(dt_tau, steps=10_000):
    ctx = RunContext(rho_f=0.0, mu=0.0, gravity=(0.0, 0.0, 0.0), temperature=0.0)
    vals = {"epsilon": EPS, "sigma": SIG, "cutoff": 2.5}
    par = tuple(LennardJones.pack(vals, ctx, 1.0))
    reach = LennardJones.reach(vals, 0.0)
    g = np.arange(3) * 1.12 * SIG
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3).copy()
    n = pos.shape[0]
    rng = np.random.default_rng(1)
    vscale = np.sqrt(0.2 * EPS / MASS)
    vel = rng.normal(0.0, vscale, (n, 3))
    vel -= vel.mean(0)
    m = np.full(n, MASS)
    a = np.zeros(n)
    active = np.ones(n, bool)
    dt = dt_tau * TAU

    def forces():
        I, J = candidate_pairs(pos, a, active, reach)
        f = np.zeros((n, 3))
        sum_pair_forces(LennardJones.kernel, par, pos, vel, a, I, J, 0, 0, f, np.arange(n))
        return f, sum_pair_energy(LennardJones.energy, par, pos, a, I, J)

    f, u = forces()
    energy = [u + 0.5 * (m[:, None] * vel**2).sum()]
    for _ in range(steps):
        verlet_half_kick(vel, f, m, dt, active)
        verlet_drift(pos, vel, dt, active)
        f, u = forces()
        verlet_half_kick(vel, f, m, dt, active)
        energy.append(u + 0.5 * (m[:, None] * vel**2).sum())
    momentum = np.abs((m[:, None] * vel).sum(0)).max() / (MASS * vscale)
    spread = np.linalg.norm(pos - pos.mean(0), axis=1).max() / SIG
    return np.array(energy), momentum, spread


def test_lennard_jones_cluster_keeps_its_energy():
    e, mom, spread = run_cluster(0.005)
    e0 = e[0]
    assert e0 < -50 * EPS  # a bound cluster
    dev = np.abs(e - e0).max() / abs(e0)
    drift = abs(np.polyfit(np.arange(e.size), e, 1)[0]) * e.size / abs(e0)
    assert dev < 1e-3
    assert drift < 1e-5
    assert mom < 1e-12
    assert spread < 4.0  # no atom evaporated
    e2, _, _ = run_cluster(0.0025)
    ratio = dev / (np.abs(e2 - e2[0]).max() / abs(e2[0]))
    assert 3.0 < ratio < 5.0
