"""Drag beyond Stokes: Schiller-Naumann (finite Re_p) and Cunningham slip, as parts.

Terminal settling in still air, deterministic (kT = 0), through the engine's kernels:

* Schiller-Naumann: the terminal speed solves m (1 - rho_f/rho_p) g = 3 pi mu d v
  (1 + 0.15 Re_p^0.687), Re_p = rho_f d v / mu (scipy's brentq; the correlation is the
  reference, the engine's linearised per-step update must reach its fixed point).  After
  > 40 effective relaxation times the transient is below 1e-12, so the bound is 1e-6
  relative (the fixed point is exact; the margin covers rounding and the solver's xtol).
  Particles of 100-400 um (density 1000) give Re_p of 1.6-42; dt/tau_p from 0.2 to 20
  (exact OU) and the overdamped scheme.  With the correction off the speed is Stokes',
  21-197 % higher: the same assertion fails.
* Cunningham: a 0.2 um particle settles at Cc v_Stokes with Cc = 1 + Kn (1.257 + 0.4
  exp(-1.1/Kn)), Kn = 2 lambda / d (Davies 1945), 1.887 here; off, it settles at v_Stokes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from cfpd_foam.drivers import advance_particles
from cfpd_foam.flow import build_flow
from cfpd_foam.integrators import SCHEME_EXACT, SCHEME_OVERDAMPED
from cfpd_foam.mesh import locate
from cfpd_foam.meshgen import box_mesh
from cfpd_foam.particles import make_particles
from cfpd_foam.physics.parts import RunContext, drag_corrections

RHO_F = 1.204      # air, 20 C [kg/m^3]
MU = 1.825e-5      # [Pa s]
RHO_P = 1000.0
G = 9.81
SIDE = 1.0e5       # [m]: a box far larger than any fall (the flow is zero)


def _still_air():
    mesh = box_mesh((2, 2, 2), (0, 0, 0), (SIDE, SIDE, SIDE))
    P = mesh.points.shape[0]
    return mesh, build_flow(mesh, np.zeros((P, 3)), np.zeros((P, 3, 3)), RHO_F, MU)


def _settle(d, dt, n_steps, scheme, schiller_naumann=False, drag_factor=None, n=4):
    mesh, flow = _still_air()
    r = np.full((n, 3), SIDE / 2)
    p = make_particles(r, d / 2, RHO_P, locate(mesh, r))
    advance_particles(mesh, flow, p, dt=dt, n_steps=n_steps, gravity=(0.0, 0.0, -G),
                      scheme=np.full(n, scheme, np.int8), rotation=False,
                      schiller_naumann=schiller_naumann, drag_factor=drag_factor)
    assert np.all(p.fate == 0)
    return -p.v[:, 2]


def _sn_terminal(d):
    """Terminal speed [m/s] of the Schiller-Naumann drag balance."""
    w = RHO_P * math.pi * d**3 / 6 * (1 - RHO_F / RHO_P) * G

    def balance(v):
        re = RHO_F * d * v / MU
        return 3 * math.pi * MU * d * v * (1 + 0.15 * re**0.687) - w

    return brentq(balance, 1e-12, w / (3 * math.pi * MU * d), xtol=1e-15, rtol=1e-14)


def _tau(d):
    return RHO_P * d * d / (18 * MU)


@pytest.mark.parametrize("d,dt_over_tau,scheme", [
    (100e-6, 0.2, SCHEME_EXACT),       # Re_p 1.6, f 1.21
    (150e-6, 1.0, SCHEME_EXACT),       # Re_p 4.6, f 1.43
    (200e-6, 20.0, SCHEME_EXACT),      # Re_p 9.3, f 1.69
    (400e-6, 5.0, SCHEME_EXACT),       # Re_p 42, f 2.97
    (200e-6, 200.0, SCHEME_OVERDAMPED),
])
def test_schiller_naumann_terminal_settling(d, dt_over_tau, scheme):
    v_ref = _sn_terminal(d)
    re = RHO_F * d * v_ref / MU
    assert 1.0 < re < 50.0
    dt = dt_over_tau * _tau(d)
    # 40 relaxation times of the (shorter) effective tau_p / f, and at least 200 steps
    n_steps = max(200, int(40 / dt_over_tau) + 1)
    v = _settle(d, dt, n_steps, scheme, schiller_naumann=True)
    print(d, re, v_ref, v[0])
    np.testing.assert_allclose(v, v_ref, rtol=1e-6)
    # switched off: Stokes' speed, well away from the Schiller-Naumann balance
    v_off = _settle(d, dt, n_steps, scheme, schiller_naumann=False, n=1)
    v_stokes = (RHO_P - RHO_F) * G * d * d / (18 * MU)
    np.testing.assert_allclose(v_off, v_stokes, rtol=1e-6)
    assert abs(v_off[0] / v_ref - 1.0) > 0.1


def test_schiller_naumann_is_one_in_the_stokes_limit():
    """A 5 um particle (Re_p 1.7e-3): the correction is 1 + 0.15 Re^0.687 = 1.00018."""
    d = 5e-6
    v = _settle(d, 0.5 * _tau(d), 400, SCHEME_EXACT, schiller_naumann=True)
    v_stokes = (RHO_P - RHO_F) * G * d * d / (18 * MU)
    np.testing.assert_allclose(v, _sn_terminal(d), rtol=1e-6)
    assert v[0] == pytest.approx(v_stokes, rel=5e-4)


@pytest.mark.parametrize("scheme,dt_over_tau", [(SCHEME_EXACT, 0.5), (SCHEME_OVERDAMPED, 1e4)])
def test_cunningham_settling_of_a_submicron_particle(scheme, dt_over_tau):
    d = 0.2e-6
    lam = 0.0665e-6
    kn = 2 * lam / d
    cc = 1 + kn * (1.257 + 0.4 * math.exp(-1.1 / kn))
    part = drag_corrections()["cunningham"]
    values = {p.name: float(p.default) for p in part.params}
    ctx = RunContext(rho_f=RHO_F, mu=MU, gravity=(0.0, 0.0, -G), temperature=293.15)
    factor = part.factor(values, ctx, np.full(4, d / 2))
    tau = _tau(d) * cc
    v = _settle(d, dt_over_tau * tau, 200, scheme, drag_factor=factor)
    v_stokes = (RHO_P - RHO_F) * G * d * d / (18 * MU)
    np.testing.assert_allclose(v, cc * v_stokes, rtol=1e-9)
    v_off = _settle(d, dt_over_tau * tau, 200, scheme, n=1)
    np.testing.assert_allclose(v_off, v_stokes, rtol=1e-9)
    assert cc == pytest.approx(1.887, abs=1e-3)
