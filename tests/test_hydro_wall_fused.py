"""The wall-hindered self mobility in the fused driver's step kernel
(``drivers.kernels.wall_hindered_update``) against the lockstep path (``drivers.
interactions.hydro_forces`` -> ``physics.hydro.step.overdamped_step``), on the bundled
pipe: both call ``physics.hydro.wall.hindered_self_step`` with the same nearest wall and
the same normals from each particle's stream, so they agree to rounding."""

from __future__ import annotations

import numpy as np
import pytest

from cfpd_foam import config as cfgmod
from cfpd_foam.drivers import HydroSetup, advance, pack_terms, setup_run
from cfpd_foam.drivers.build import kernels_for
from cfpd_foam.integrators import SCHEME_OVERDAMPED
from cfpd_foam.mesh import locate, wall_candidates, wall_distance
from cfpd_foam.particles import ACTIVE, make_particles
from cfpd_foam.physics.hydro.options import HydroOptions
from cfpd_foam.physics.parts import RunContext

A, RHO_P, KT = 1e-6, 1050.0, 1.380649e-23 * 300.0


def _near_wall(mesh, n, seed, ptr=None, idx=None):
    """Up to n centres at random along the pipe (axis x), at gaps 0.05 a to 4 a from its
    wall (from the faceted wall of the mesh with the wall lists ptr, idx)."""
    rng = np.random.default_rng(seed)
    R = float(np.abs(mesh.points[:, 1]).max())
    x = rng.uniform(2e-3, 4e-3, n)
    th = rng.uniform(0, 2 * np.pi, n)
    rho = R - A * (1.0 + rng.uniform(0.05, 4.0, n))
    r = np.stack([x, rho * np.cos(th), rho * np.sin(th)], 1)
    cell = locate(mesh, r)
    r, cell = r[cell >= 0], cell[cell >= 0]
    if ptr is None:
        return r, cell
    d, *_ = wall_distance(mesh, ptr, idx, cell, r)
    ok = np.isfinite(d) & (d > 1.05 * A)
    return r[ok], cell[ok]


def _run(mesh, flow, r, cell, driver, hinder, ptr, idx, steps):
    p = make_particles(r, np.full(r.shape[0], A), np.full(r.shape[0], RHO_P), cell, seed=7)
    ctx = RunContext(rho_f=flow.rho, mu=flow.mu, gravity=(0.0, -9.81, 0.0), temperature=300.0)
    hydro = HydroSetup(HydroOptions(interactions=False, wall_hindrance=hinder), KT)
    s = setup_run(mesh, p, dt=1e-3, mu=flow.mu, rho_f=flow.rho, kT=KT, driver=driver,
                  scheme=np.full(p.n, SCHEME_OVERDAMPED, np.int8),
                  terms=pack_terms({"gravity": {}}, ctx), hydro=hydro, wall_ptr=ptr,
                  wall_idx=idx, wall_reach=10 * A)
    r0 = p.r.copy()
    advance(mesh, flow, p, s, steps)
    return p, r0, s


def test_fused_wall_hindrance_matches_the_lockstep_path(pipe_loaded):
    """~600 Brownian spheres (a = 1 um) 0.05-4 radii from the pipe wall, 3 overdamped steps
    of 1 ms with gravity: the fused driver's kernel step and the lockstep driver's
    hydrodynamic step give the same displacements, rotations and random streams to
    1e-12 relative (the lockstep path turns its displacement into a force and back:
    rounding of ~1e-16 per step).  Without hindrance the displacements differ at first
    order (the hindered diffusivity is 0.05-0.8 of the free one at these gaps), so the
    comparison is sensitive to the term."""
    mesh, flow = pipe_loaded.mesh, pipe_loaded.flow(1000.0, 1e-3)
    ptr, idx = wall_candidates(mesh, np.array([t == "wall" for t in mesh.patch_types]),
                               10 * A)
    r, cell = _near_wall(mesh, 800, seed=3, ptr=ptr, idx=idx)
    d, *_ = wall_distance(mesh, ptr, idx, cell, r)
    assert r.shape[0] > 400 and (d / A - 1).min() < 0.1
    pf, r0, sf = _run(mesh, flow, r, cell, "fused", True, ptr, idx, 3)
    pl, _r0, sl = _run(mesh, flow, r, cell, "lockstep", True, ptr, idx, 3)
    assert sf.spec.wall_hindrance and not sl.spec.wall_hindrance
    np.testing.assert_array_equal(pf.fate, pl.fate)
    np.testing.assert_array_equal(pf.rng, pl.rng)
    act = pf.fate == ACTIVE
    assert act.sum() > 0.9 * r.shape[0]
    disp = pl.r[act] - r0[act]
    scale = np.abs(disp).max()
    np.testing.assert_allclose(pf.r[act] - r0[act], disp, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(pf.q[act], pl.q[act], rtol=0, atol=1e-12)
    np.testing.assert_allclose(pf.v[act], pl.v[act], rtol=0,
                               atol=1e-12 * np.abs(pl.v[act]).max())
    free, _r0, _s = _run(mesh, flow, r, cell, "lockstep", False, ptr, idx, 3)
    assert np.abs(free.r[act] - pf.r[act]).max() > 0.05 * scale


def test_kept_wall_face_across_calls(pipe_loaded):
    """The fused step keeps each particle's nearest wall face from one ``advance`` call to
    the next (``RunSetup.wall_kept``): 6 steps in calls of 1, 2 and 3 give the result of
    one call of 6, bit for bit; the rows hold the particles' end positions; and a
    particle moved between calls (here: all, by 0.3 a) is searched again, so the run
    still equals the lockstep path's to rounding."""
    mesh, flow = pipe_loaded.mesh, pipe_loaded.flow(1000.0, 1e-3)
    ptr, idx = wall_candidates(mesh, np.array([t == "wall" for t in mesh.patch_types]),
                               10 * A)
    r, cell = _near_wall(mesh, 400, seed=5, ptr=ptr, idx=idx)
    one, _r0, _s = _run(mesh, flow, r, cell, "fused", True, ptr, idx, 6)
    p = make_particles(r, np.full(r.shape[0], A), np.full(r.shape[0], RHO_P), cell, seed=7)
    ctx = RunContext(rho_f=flow.rho, mu=flow.mu, gravity=(0.0, -9.81, 0.0), temperature=300.0)
    hydro = HydroSetup(HydroOptions(interactions=False, wall_hindrance=True), KT)
    kw = dict(dt=1e-3, mu=flow.mu, rho_f=flow.rho, kT=KT,
              scheme=np.full(p.n, SCHEME_OVERDAMPED, np.int8),
              terms=pack_terms({"gravity": {}}, ctx), hydro=hydro, wall_ptr=ptr,
              wall_idx=idx, wall_reach=10 * A)
    s = setup_run(mesh, p, driver="fused", **kw)
    assert s.wall_kept.shape == (p.n, 6)
    t = 0.0
    for n in (1, 2, 3):
        advance(mesh, flow, p, s, n, t)
        t += n * 1e-3
    np.testing.assert_array_equal(p.r, one.r)
    np.testing.assert_array_equal(p.rng, one.rng)
    act = p.fate == ACTIVE
    assert act.sum() > 0.9 * p.n
    np.testing.assert_array_equal(s.wall_kept[act, 3:], p.r[act])
    assert np.all(s.wall_kept[act, 0] >= 0)
    k = kernels_for(s.spec)
    j = int(np.flatnonzero(act)[0])
    kept = k._kept_load(s.wall_kept, j, *p.r[j])
    assert kept == (int(s.wall_kept[j, 0]), int(s.wall_kept[j, 1]), s.wall_kept[j, 2])
    assert k._kept_load(s.wall_kept, j, p.r[j, 0], p.r[j, 1], p.r[j, 2] + 1e-12) == (-1, -1,
                                                                                   0.0)
    # moved between calls: searched again (compared with the lockstep path from there)
    pl = make_particles(r, np.full(r.shape[0], A), np.full(r.shape[0], RHO_P), cell, seed=7)
    sl = setup_run(mesh, pl, driver="lockstep", **kw)
    advance(mesh, flow, pl, sl, 6, 0.0)
    shift = np.array([0.0, 0.0, 0.3 * A])
    for q in (p, pl):
        q.r[:] += shift
        q.cell[:] = locate(mesh, q.r)
    ok = (p.cell >= 0) & (p.fate == ACTIVE)
    p.fate[~ok] = pl.fate[~ok] = 2          # out of the mesh after the shift: left out
    r1 = pl.r.copy()
    advance(mesh, flow, p, s, 2, t)
    advance(mesh, flow, pl, sl, 2, t)
    act = (p.fate == ACTIVE) & (pl.fate == ACTIVE)
    assert act.sum() > 0.8 * p.n
    disp = pl.r[act] - r1[act]
    np.testing.assert_allclose(p.r[act] - r1[act], disp, rtol=0,
                               atol=1e-12 * np.abs(disp).max())


@pytest.mark.parametrize("driver", ["auto", "lockstep"])
def test_hydrodynamic_run_with_a_shortened_step(pipe_case, driver):
    """deltaT 0.7 ms does not divide writeInterval 3 ms nor endTime 10 ms: each interval
    ends with a shortened step, whose coefficients are built as the run's (without the
    kernels' noise, the hydrodynamic step drawing its own).  The run finishes with outputs
    at 0, 3, 6, 9, 10 ms and every particle accounted for, on the fused driver (auto) and
    on the lockstep one; they agree (float32 outputs) (it stopped with a traceback)."""
    import json

    import h5py

    from cfpd_foam.track import main

    pos = {}
    for d in ("auto", driver):
        name = f"hydro_short_{d}"
        assert main([str(pipe_case), "--model", "brownian", "--n", "200", "--dt", "7e-4",
                     "--end-time", "0.01", "--write-interval", "0.003", "--name", name,
                     "--overwrite", "--no-progress", "-q", "--set", "particle.diameter=1e-6",
                     "--set", f"driver={d}", "--set", "hydrodynamics.enabled=true",
                     "--set", "hydrodynamics.interactions=false",
                     "--set", "hydrodynamics.wallHindrance=true"]) == 0
        run = pipe_case / "postProcessing" / "cfpd" / name
        s = json.loads((run / "summary.json").read_text())
        assert s["finished"] and s["end_time_s"] == 0.01
        assert s["active"] + s["deposited"]["total"] + s["escaped"]["total"] == s["injected"]
        with h5py.File(run / "trajectories.h5") as f:
            t = f["particles/tracked/position/time"][()]
            pos[d] = f["particles/tracked/position/value"][()]
        np.testing.assert_allclose(t, [0.0, 0.003, 0.006, 0.009, 0.01], rtol=0, atol=1e-15)
    np.testing.assert_allclose(pos[driver], pos["auto"], rtol=0, atol=1e-10)


def test_auto_driver_is_fused_for_the_wall_hindered_self_mobility(pipe_case):
    """'driver auto' picks the fused driver for hydrodynamics without interactions and
    with wall hindrance (overdamped particles), the lockstep driver otherwise."""
    from cfpd_foam.simulate import run_driver

    od = np.full(3, SCHEME_OVERDAMPED, np.int8)
    base = {"model": "brownian", "hydrodynamics.enabled": "true",
            "hydrodynamics.interactions": "false"}
    cfg = cfgmod.load_config(pipe_case, {**base, "hydrodynamics.wallHindrance": "true"})
    assert run_driver(cfg, od) == "fused"
    assert run_driver(cfg, None) == "lockstep"
    assert run_driver(cfg, np.zeros(3, np.int8)) == "lockstep"      # inertia resolved
    cfg = cfgmod.load_config(pipe_case, {**base, "hydrodynamics.wallHindrance": "false"})
    assert run_driver(cfg, od) == "lockstep"
    cfg = cfgmod.load_config(pipe_case, {**base, "hydrodynamics.wallHindrance": "true",
                                         "hydrodynamics.interactions": "true"})
    assert run_driver(cfg, od) == "lockstep"


@pytest.mark.parametrize("hinder", [True])
def test_fused_run_refuses_interacting_hydrodynamics(pipe_loaded, hinder):
    """The fused driver steps the wall-hindered self mobility only: with interactions on
    it still refuses the run."""
    mesh, flow = pipe_loaded.mesh, pipe_loaded.flow(1000.0, 1e-3)
    r, cell = _near_wall(mesh, 4, seed=1)
    p = make_particles(r, np.full(r.shape[0], A), np.full(r.shape[0], RHO_P), cell, seed=7)
    hydro = HydroSetup(HydroOptions(interactions=True, wall_hindrance=hinder), KT)
    with pytest.raises(ValueError, match="lockstep"):
        setup_run(mesh, p, dt=1e-3, mu=flow.mu, rho_f=flow.rho, kT=KT, driver="fused",
                  scheme=np.full(p.n, SCHEME_OVERDAMPED, np.int8), hydro=hydro)
