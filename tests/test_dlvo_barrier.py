"""Validation test 7 of issue 10: DLVO and deposition of Brownian colloids on the channel
floor (real OpenFOAM mesh and flow, water), through ``drivers.advance`` (lockstep,
overdamped Brownian steps, the floor a deposit wall).

400 colloids (a = 0.5 um) start 10 nm above the floor (the plane y = 0) and diffuse for
T = 1e-4 s (1000 steps of 1e-7 s):

* no wall force: the diffusion-limited run.  Free diffusion towards an absorbing plane
  deposits the fraction erfc(h0 / sqrt(4 D T)) = 0.281 by T (the engine's mobility has no
  wall hindrance without ``hydrodynamics``); a walk checked at discrete steps sees the
  wall as if it were 0.5826 sqrt(2 D dt) farther (Siegmund's correction for a discretely
  monitored barrier), which lowers it to 0.272.  With 400 particles the binomial sigma is
  0.022; the test allows 3 sigma (measured 0.300, +1.3 sigma).
* DLVO with equal potentials (-25 mV, Debye length 10 nm, A = 1e-20 J): the barrier is
  far above kT (computed here from the term's energy: 308 kT at a gap of 2.7 nm), and
  none deposits (measured 0 of 400; the test asks for > 30 kT and none).
* the barrier removed (the wall uncharged: the double layer attracts, HHF, and van der
  Waals remains): at least as fast as the diffusion-limited run (measured: all 400, the
  attraction pulls them in).

Time step: the overdamped (Ermak-McCammon / Euler-Maruyama) update holds the force over a
step, so it resolves a force that changes over the Debye length only if a step's
displacement is small against it: here the Brownian step sqrt(2 D dt) = 0.3 nm and the
drift at the barrier's steepest repulsion F dt / beta = 0.8 nm, against 10 nm (the test
asks for < 2 nm).  Without the wall term the barrier run deposits like the free one.  The
engine caps deltaT at set-up to make that so (``simulate.check_stiff_force_time_step``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import erfc

from cfpd_foam.drivers import WallForceSetup, advance, setup_run
from cfpd_foam.integrators import SCHEME_OVERDAMPED
from cfpd_foam.mesh import locate
from cfpd_foam.particles import DEPOSITED, make_particles
from cfpd_foam.physics.pairs.base import K_BOLTZMANN
from cfpd_foam.physics.pairs.forces import DLVOWall, dlvo_wall_energy, dlvo_wall_kernel
from cfpd_foam.physics.parts import RunContext

A_P, H0, DT, N_STEPS, N = 0.5e-6, 10e-9, 1e-7, 1000, 400
KT = K_BOLTZMANN * 293.15


def _run(channel_loaded, psi_wall: float | None) -> tuple[float, object]:
    """Deposited fraction after N_STEPS; psi_wall None: no wall force."""
    mesh, flow = channel_loaded.mesh, channel_loaded.flow(1000.0, 1e-3)
    rng = np.random.default_rng(7)
    r = np.column_stack([rng.uniform(4e-3, 6e-3, N), np.full(N, A_P + H0),
                         rng.uniform(0.3e-3, 0.7e-3, N)])
    p = make_particles(r, np.full(N, A_P), np.full(N, 1050.0), locate(mesh, r), seed=11)
    walls = None
    par = None
    if psi_wall is not None:
        vals = {**DLVOWall.defaults(), "hamaker": 1e-20, "debyeLength": 1e-8,
                "psiParticle": -0.025, "psiWall": psi_wall}
        ctx = RunContext(rho_f=flow.rho, mu=flow.mu, gravity=(0.0, 0.0, 0.0),
                         temperature=293.15)
        par = DLVOWall.pack(vals, ctx, DT)
        walls = WallForceSetup(("dlvo",), (par,), DLVOWall.reach(vals, A_P))
    s = setup_run(mesh, p, dt=DT, mu=flow.mu, rho_f=flow.rho, kT=KT,
                  scheme=np.full(N, SCHEME_OVERDAMPED, np.int8), faxen=False,
                  rotation=False, driver="lockstep", walls=walls)
    advance(mesh, flow, p, s, N_STEPS)
    return float(np.mean(p.fate == DEPOSITED)), par


@pytest.mark.slow
def test_dlvo_barrier_stops_deposition(channel_loaded):
    beta = 6 * math.pi * 1e-3 * A_P
    D = KT / beta
    T = N_STEPS * DT
    h_eff = H0 + 0.5826 * math.sqrt(2 * D * DT)
    expect = erfc(h_eff / math.sqrt(4 * D * T))
    sigma = math.sqrt(expect * (1 - expect) / N)
    free, _ = _run(channel_loaded, None)
    assert free == pytest.approx(expect, abs=3 * sigma)
    barrier, par = _run(channel_loaded, -0.025)
    hs = np.linspace(0.5e-9, 50e-9, 2000)
    u = np.array([dlvo_wall_energy(par, A_P, h) for h in hs])
    assert u.max() > 30 * KT                                   # a barrier >> kT
    f = np.array([dlvo_wall_kernel(par, A_P, h, 0.0, 0.0) for h in hs])
    assert f.max() * DT / beta < 0.2e-8                        # resolved: << Debye length
    assert barrier == 0.0
    removed, _ = _run(channel_loaded, 0.0)
    assert removed >= free - 3 * sigma
    assert removed > 0.2


def test_stiff_force_time_step_is_checked(channel_case):
    """Set-up refuses a deltaT whose Brownian step or drift is above 0.2 Debye lengths,
    naming the entries and the largest deltaT; a van der Waals-only term is not checked."""
    from cfpd_foam import config as cfgmod
    from cfpd_foam.simulate import check_stiff_force_time_step

    a = np.full(3, A_P)
    over = {"model": "brownian", "wallForces.dlvo.enabled": "true", "deltaT": "1e-5",
            "endTime": "1e-4"}
    cfg = cfgmod.load_config(channel_case, over)
    with pytest.raises(cfgmod.ConfigError, match=r"entries 'deltaT' and 'wallForces\.dlvo"
                       r"\.debyeLength'.*Brownian step.*set deltaT <= "):
        check_stiff_force_time_step(cfg, a, KT)
    check_stiff_force_time_step(cfgmod.load_config(channel_case, {**over, "deltaT": "1e-7"}),
                                a, KT)
    # the drift: a strongly charged pair of small Debye length at a step the noise allows
    hot = {**over, "deltaT": "2e-8", "wallForces.dlvo.debyeLength": "2e-9",
           "wallForces.dlvo.psiParticle": "-0.1", "wallForces.dlvo.psiWall": "-0.1"}
    with pytest.raises(cfgmod.ConfigError, match="drift F deltaT / beta"):
        check_stiff_force_time_step(cfgmod.load_config(channel_case, hot), a, KT)
    vdw = {**over, "wallForces.dlvo.psiParticle": "0", "wallForces.dlvo.psiWall": "0"}
    check_stiff_force_time_step(cfgmod.load_config(channel_case, vdw), a, KT)
