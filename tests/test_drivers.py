"""Tests of cfpd_foam.drivers: the two drivers, the kernel builds, the patch handlers, and
the engine paths that only the drivers exercise (exact-scheme rotational noise).

Each test runs the production kernels (``drivers.advance`` / ``advance_particles``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cfpd_foam.drivers import advance, advance_particles, pack_terms, setup_run
from cfpd_foam.drivers.build import KernelSpec, assembly_source, kernels_for, spec_for
from cfpd_foam.drivers.kernels import STAT_REBOUNDS
from cfpd_foam.flow import build_flow
from cfpd_foam.integrators import SCHEME_EXACT, SCHEME_OVERDAMPED
from cfpd_foam.mesh import locate
from cfpd_foam.meshgen import box_mesh
from cfpd_foam.particles import (
    ACTIVE,
    DEPOSIT,
    DEPOSITED,
    ESCAPE,
    ESCAPED,
    INVALID,
    REBOUND,
    REFLECT,
    make_particles,
)
from cfpd_foam.physics.parts import RunContext

KT = 1.380649e-23 * 300.0
MU = 1e-3
RHO = 1000.0
SIDE = 40e-6
# box patches in order: xmin, xmax, ymin, ymax, zmin, zmax (meshgen.BOX_PATCHES)


def _shear_box(gdot=-200.0, n=(4, 4, 4), side=SIDE, mu=MU):
    mesh = box_mesh(n, (0, 0, 0), (side, side, side))
    G = np.zeros((3, 3))
    G[0, 2] = gdot                       # U = (gdot z, 0, 0): toward xmin for gdot < 0
    P = mesh.points.shape[0]
    U = mesh.points @ G.T
    return mesh, build_flow(mesh, U, np.broadcast_to(G, (P, 3, 3)).copy(), RHO, mu)


def _particles(mesh, n, a, rho_p, seed, side=SIDE):
    rng = np.random.default_rng(seed)
    r = side * (0.15 + 0.7 * rng.random((n, 3)))
    return make_particles(r, a, rho_p, locate(mesh, r), seed=seed)


def _state(p):
    return {k: getattr(p, k).copy() for k in ("r", "v", "omega", "q", "cell", "fate", "patch",
                                               "t_fate", "rng")}


@pytest.mark.parametrize("lift", [False, True])
def test_fused_and_lockstep_are_bit_identical(lift):
    """Brownian spheres (exact and overdamped schemes mixed) with gravity (and the lift) in
    shear, in a box whose walls deposit, rebound, reflect and let escape: the same bits from
    both drivers, including fates, fate times and counters, over calls of several steps."""
    mesh, flow = _shear_box()
    action = np.array([ESCAPE, REFLECT, REBOUND, REBOUND, DEPOSIT, REBOUND], np.int8)
    en = np.array([1.0, 1.0, 0.7, 0.9, 1.0, 0.5])
    et = np.array([1.0, 1.0, 0.3, -0.5, 1.0, 1.0])
    ctx = RunContext(RHO, MU, (0.0, 0.0, -9.81), 300.0)
    enabled = {"gravity": {}, **({"saffmanMeiLift": {"mei": True}} if lift else {})}
    results = []
    for driver in ("fused", "lockstep"):
        p = _particles(mesh, 600, 1.5e-6, 2500.0, seed=4)
        tau = p.m / (6 * math.pi * MU * p.a)
        scheme = np.where(np.arange(p.n) % 3 == 0, SCHEME_OVERDAMPED, SCHEME_EXACT)
        # kT x 1e5: D = 1.5e-8 m^2/s, so that the spheres reach every wall in 5 ms
        setup = setup_run(mesh, p, dt=20 * tau[0], mu=MU, rho_f=RHO, kT=KT * 1e5,
                          scheme=scheme.astype(np.int8), terms=pack_terms(enabled, ctx),
                          patch_action=action, patch_en=en, patch_et=et, driver=driver)
        for k in range(4):
            advance(mesh, flow, p, setup, 50, k * 50 * setup.dt)
        results.append((_state(p), setup.stats.copy()))
    (a, sa), (b, sb) = results
    for key in a:
        assert np.array_equal(a[key], b[key], equal_nan=True), key
    assert np.array_equal(sa, sb)
    fates = np.bincount(a["fate"], minlength=3)
    # every kind of event happened, so the comparison covers every handler
    assert fates[DEPOSITED] > 0 and fates[ESCAPED] > 0 and fates[ACTIVE] > 0
    assert sa[:, STAT_REBOUNDS].sum() > 100


def test_kernel_builds_are_per_term_set_and_reused():
    """One generated module per set of terms, loaded again (not rebuilt) for the same set;
    the assembly calls each term once with its part of the packed parameters, the constant
    ones (gravity) in ``constant_forces``, the others in ``local_forces``."""
    s1 = KernelSpec(("gravity",), (3,))
    assert kernels_for(s1) is kernels_for(KernelSpec(("gravity",), (3,)))
    s2 = KernelSpec(("gravity", "saffmanMeiLift"), (3, 1))
    assert kernels_for(s2) is not kernels_for(s1)
    src = assembly_source(s2)
    const, local = src.split("def constant_forces")[1], src.split("def constant_forces")[0]
    assert "_term0((par[0], par[1], par[2], )" in const and "_term1" not in const
    assert "_term1((par[3], )" in local and "NEEDS_GRAD = True" in src
    assert "NEEDS_GRAD = False" in assembly_source(s1)
    assert spec_for({"gravity": np.zeros(3)}) == s1
    assert kernels_for(KernelSpec((), ())).advance_fused is not None


def test_patch_handlers_on_aimed_particles():
    """One particle per handler, aimed at the zmax face from 2 um below it, moving 5 um
    in one step (exact scheme with tau_p = 1000 s: ballistic, v dt to 1e-9): escape stops
    at the crossing point with t_fate at the crossing; deposit leaves the sphere touching
    the face; rebound and reflect mirror the rest of the step (centre at zmax - 3 um; a
    rebound 2a lower, mirrored where the sphere touched) and reverse v_z (times e_n for
    rebound)."""
    side = SIDE
    mesh = box_mesh((4, 4, 4), (0, 0, 0), (side, side, side))
    P = mesh.points.shape[0]
    flow = build_flow(mesh, np.zeros((P, 3)), np.zeros((P, 3, 3)), RHO, MU)
    r = (20e-6, 20e-6, side - 2e-6)
    v = (0.0, 0.0, 5.0)                     # 5 um per 1 us step
    tau = 1e3   # a huge relaxation time: the exact scheme moves ballistically, v dt
    for action, en in ((ESCAPE, 1.0), (DEPOSIT, 1.0), (REBOUND, 0.5), (REFLECT, 1.0)):
        p = make_particles(np.array([r]), 1e-7, 1000.0, locate(mesh, np.array([r])))
        p.m[:] = tau * 6 * math.pi * MU * p.a
        p.inertia[:] = 0.4 * p.m * p.a**2
        p.v[0] = v
        npatch = len(mesh.patch_names)
        st = advance_particles(mesh, flow, p, dt=1e-6, n_steps=1,
                               scheme=np.array([SCHEME_EXACT], np.int8),
                               patch_action=np.full(npatch, action, np.int8),
                               patch_en=np.full(npatch, en), patch_et=np.ones(npatch),
                               rotation=False, faxen=False)
        if action == ESCAPE:
            assert p.fate[0] == ESCAPED and p.patch[0] == 5
            assert p.r[0, 2] == pytest.approx(side, abs=1e-12)
            assert p.t_fate[0] == pytest.approx(0.4e-6, rel=1e-6)
        elif action == DEPOSIT:
            assert p.fate[0] == DEPOSITED and p.patch[0] == 5
            assert p.r[0, 2] == pytest.approx(side - 1e-7, abs=1e-12)
        else:
            assert p.fate[0] == ACTIVE
            # rebound: mirrored in the plane a = 0.1 um inside the face (the sphere's
            # touch); reflect (an inflow, no wall): in the face plane
            mirror = side - 3e-6 - (2 * p.a[0] if action == REBOUND else 0.0)
            assert p.r[0, 2] == pytest.approx(mirror, abs=1e-11)
            assert p.v[0, 2] == pytest.approx(-en * 5.0, rel=1e-6)
            assert st.stats[0, STAT_REBOUNDS] == 1


def test_reflect_is_not_a_wall_for_finite_spheres():
    """A sphere whose surface overlaps a reflect patch (inflow) is not collected or pushed:
    only its centre's crossing is reflected; a deposit wall collects the same sphere."""
    mesh = box_mesh((4, 4, 4), (0, 0, 0), (SIDE, SIDE, SIDE))
    P = mesh.points.shape[0]
    flow = build_flow(mesh, np.zeros((P, 3)), np.zeros((P, 3, 3)), RHO, MU)
    r = np.array([[20e-6, 20e-6, SIDE - 1e-6]])      # 1 um from zmax, a = 3 um
    for action, fate in ((REFLECT, ACTIVE), (DEPOSIT, DEPOSITED)):
        p = make_particles(r, 3e-6, 1000.0, locate(mesh, r))
        advance_particles(mesh, flow, p, dt=1e-9, n_steps=1, rotation=False,
                          patch_action=np.full(6, action, np.int8))
        assert p.fate[0] == fate


def test_exact_scheme_rotational_noise():
    """Inertia resolved in rotation (exact scheme, dt = tau_r / 5): <omega^2> = kT / I per
    component at equilibrium, and the body-axis correlation
    <cos theta(t)> = exp(-2 D_r [t - tau_r (1 - e^{-t/tau_r})]) (the OU angular MSD; the
    Gaussian-angle error is O((D_r tau_r)^2) = 1e-3).

    A 10 nm, 1e4 kg/m^3 sphere in a gas-like mu = 1.8e-5 Pa s: D_r tau_r = 0.034, so
    D_r t reaches 0.5 in 15 tau_r.  N = 20000: the variance of omega_x^2 / (kT/I) is 2, so
    the mean over 3N components has std sqrt(2/(3N)) = 0.58 % (5 sigma 2.9 %); cos theta
    has variance <= 1/2, std of the mean <= 0.005 (5 sigma 0.025).
    """
    mu = 1.8e-5
    side = 1e-6
    mesh, flow = _shear_box(gdot=0.0, side=side, mu=mu)
    n = 20000
    a, rho_p = 1e-8, 1e4
    r = np.full((n, 3), side / 2)
    p = make_particles(r, a, rho_p, locate(mesh, r), seed=9)
    tau_r = p.inertia[0] / (8 * math.pi * mu * a**3)
    D_r = KT / (8 * math.pi * mu * a**3)
    dt = tau_r / 5
    setup = setup_run(mesh, p, dt=dt, mu=mu, rho_f=1.2, kT=KT,
                      scheme=np.full(n, SCHEME_EXACT, np.int8), rotation=True,
                      patch_action=np.full(6, REBOUND, np.int8))
    # equilibrate the spin (10 tau_r) before measuring <omega^2>
    advance(mesh, flow, p, setup, 50, 0.0)
    w2 = np.mean(p.omega**2) / (KT / p.inertia[0])
    assert w2 == pytest.approx(1.0, abs=5 * math.sqrt(2 / (3 * n)))
    q0 = p.q.copy()
    done = 0
    for steps in (25, 50, 75):
        advance(mesh, flow, p, setup, steps - done, (50 + done) * dt)
        done = steps
        t = steps * dt
        # cos of the angle between the body z axis (lab frame) at t and at the start
        c = np.sum(_axis(q0) * _axis(p.q), axis=1).mean()
        expect = math.exp(-2 * D_r * (t - tau_r * (1 - math.exp(-t / tau_r))))
        assert c == pytest.approx(expect, abs=0.025), (steps, c, expect)


def _axis(q):
    """(N, 3) lab-frame body z axis R(q) e_z of (N, 4) unit quaternions (w, x, y, z)."""
    w, x, y, z = q.T
    return np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=1)


def test_setup_rejects_unknown_driver():
    mesh, _ = _shear_box()
    p = _particles(mesh, 2, 1e-6, 1000.0, seed=1)
    with pytest.raises(ValueError, match="driver"):
        setup_run(mesh, p, dt=1e-3, mu=MU, rho_f=RHO, driver="parallel")


@pytest.mark.slow
def test_faxen_velocity_in_poiseuille_flow(pipe_loaded):
    """A force-free sphere in the bundled pipe's Poiseuille flow moves at the Faxen velocity
    U + a^2 lap U / 6 = U_c (1 - r^2/R^2 - (2/3) a^2/R^2) (exact for a sphere in a
    quadratic flow), not at U.

    a = 0.15 mm = 0.3 R: the Faxen term is 6 % of the centre speed U_c, above the coarse
    mesh's interpolation error of U (2.6 % rms).  N = 2000 spheres at r < R - a - 0.05 mm,
    x in [3, 8] mm (developed), one overdamped step (v = the drift velocity).  Checks: the
    mean of v_x(faxen) - v_x(no faxen) is -(2/3) U_c (a/R)^2 within 20 % (lap U is the
    derivative of the interpolated grad U, constant per tet: its per-tet error averages
    over the N samples, its bias from the mesh is what remains), and the rms error against
    the Faxen velocity is smaller with the term than without it (measured 2.7 % against
    3.6 % of U_c: the interpolation error of U itself, 2.6 % rms, stays in both).
    """
    lc = pipe_loaded
    R, Uc, a = 0.5e-3, 2e-3, 0.15e-3
    rng = np.random.default_rng(21)
    n = 2000
    x = rng.uniform(3e-3, 8e-3, n)
    rr = (R - a - 0.05e-3) * np.sqrt(rng.random(n))
    th = rng.uniform(0, 2 * np.pi, n)
    pts = np.column_stack([x, rr * np.cos(th), rr * np.sin(th)])
    flow = lc.flow(RHO, MU)
    vx = {}
    for faxen in (True, False):
        p = make_particles(pts, a, RHO, locate(lc.mesh, pts), seed=1)
        advance_particles(lc.mesh, flow, p, dt=1e-6, n_steps=1, faxen=faxen, rotation=False,
                          scheme=np.full(n, SCHEME_OVERDAMPED, np.int8))
        assert np.all(p.fate == ACTIVE)
        vx[faxen] = p.v[:, 0]
    term = -(2 / 3) * Uc * (a / R) ** 2
    diff = vx[True] - vx[False]
    assert diff.mean() == pytest.approx(term, rel=0.2)
    u_faxen = Uc * (1 - rr**2 / R**2) + term
    rms_on = np.sqrt(np.mean((vx[True] - u_faxen) ** 2))
    rms_off = np.sqrt(np.mean((vx[False] - u_faxen) ** 2))
    assert rms_on < 0.85 * rms_off, (rms_on / Uc, rms_off / Uc)


def test_unwritable_kernel_cache_falls_back(tmp_path, monkeypatch, caplog):
    """A kernel cache folder that cannot be created is not a crash: the kernels go to a
    per-user temporary folder, with a warning naming both and the variable to set."""
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    monkeypatch.setenv("CFPD_KERNEL_DIR", str(blocker / "kernels"))
    from cfpd_foam.drivers import build

    monkeypatch.setattr(build, "_loaded", {})      # restored after the test
    with caplog.at_level("WARNING"):
        mod = build.kernels_for(KernelSpec((), (), False, False))
    assert "CFPD_KERNEL_DIR" in caplog.text and str(blocker) in caplog.text
    assert mod.advance_fused is not None and str(blocker) not in mod.__file__


@pytest.mark.parametrize("driver", ["fused", "lockstep"])
def test_non_finite_state_is_fate_invalid(driver):
    """A flow with NaN at the vertices of the right half of the box (what a diverged field
    would give if it got past the reader): spheres carried into it by U = 1 mm/s in x get
    fate INVALID at their last finite state, never stay active with NaN, and the summary's
    counts add up; spheres that stay in the finite half move on, unchanged by the check."""
    from cfpd_foam.io.summary import format_summary, summarize

    mesh = box_mesh((8, 2, 2), (0, 0, 0), (SIDE, SIDE, SIDE))
    P = mesh.points.shape[0]
    U = np.zeros((P, 3))
    U[:, 0] = 1e-3
    U[mesh.points[:, 0] > 0.6 * SIDE] = np.nan
    flow = build_flow(mesh, U, np.zeros((P, 3, 3)), RHO, MU)
    x = np.repeat([0.05, 0.3], 50) * SIDE          # 50 start far from the NaN half
    rng = np.random.default_rng(1)
    r = np.column_stack([x, SIDE * (0.2 + 0.6 * rng.random((100, 2)))])
    p = make_particles(r, 1e-7, 1000.0, locate(mesh, r))
    p.v[:, 0] = 1e-3
    # 1 um per step (tau_p 2 ns: v = U); 10 steps take the second group from x = 12 um
    # into the tets of x in [20, 25] um, whose vertices at x = 25 um are NaN
    dt = 1e-3
    advance_particles(mesh, flow, p, dt=dt, n_steps=10, driver=driver, rotation=False,
                      patch_action=np.full(6, ESCAPE, np.int8))
    first, second = slice(0, 50), slice(50, 100)
    assert np.all(p.fate[first] == ACTIVE)
    np.testing.assert_allclose(p.r[first, 0], 0.05 * SIDE + 10e-6, rtol=1e-9)
    assert np.all(p.fate[second] == INVALID) and np.all(p.patch[second] == -1)
    for k in ("r", "v", "omega", "q", "t_fate"):
        assert np.all(np.isfinite(getattr(p, k)[second])), k
    # stopped at the start of the first step sampled in a tet with NaN vertices
    # (x = 20 um is on the face between the tets: 20 or 21 um)
    assert np.all((p.r[second, 0] >= 0.5 * SIDE) & (p.r[second, 0] <= 0.5 * SIDE + 1.5e-6))
    assert np.all((p.t_fate[second] > 7.9 * dt) & (p.t_fate[second] < 9.1 * dt))
    s = summarize(p, mesh.patch_names)
    assert s["active"] == 50 and s["invalid"]["total"] == 50
    assert "+ invalid 50  ok" in format_summary(s)


@pytest.mark.parametrize("case", ["overdamped_brownian", "exact_inertial"])
def test_build_for_the_runs_schemes_matches_the_generic_build(case):
    """A run's kernel build compiles only its schemes and its draws (``drivers.build``:
    SCH_*, NOISE, NOISE_R): overdamped Brownian spheres get no exact-scheme or Verlet code,
    exact-scheme spheres without noise no random draws.  Such a build gives the bits of the
    build that compiles every path (``KernelSpec`` defaults), fates and counters included,
    in a box whose walls deposit, rebound, reflect and let escape."""
    mesh, flow = _shear_box()
    action = np.array([ESCAPE, REFLECT, REBOUND, REBOUND, DEPOSIT, REBOUND], np.int8)
    od = case == "overdamped_brownian"
    results = []
    for generic in (False, True):
        p = _particles(mesh, 300, 1.5e-6, 2500.0, seed=5)
        tau = p.m / (6 * math.pi * MU * p.a)
        scheme = np.full(p.n, SCHEME_OVERDAMPED if od else SCHEME_EXACT, np.int8)
        setup = setup_run(mesh, p, dt=20 * tau[0], mu=MU, rho_f=RHO,
                          kT=KT * 1e5 if od else 0.0, scheme=scheme, patch_action=action)
        spec = setup.spec
        assert (spec.exact, spec.overdamped, spec.verlet, spec.noise, spec.noise_r) == (
            (False, True, False, True, True) if od else (True, False, False, False, False))
        if generic:
            setup.spec = KernelSpec(spec.terms, spec.sizes)
        else:
            src = assembly_source(spec)
            assert f"SCH_EXACT = {not od}" in src and f"NOISE = {od}" in src
        for k in range(3):
            advance(mesh, flow, p, setup, 40, k * 40 * setup.dt)
        results.append((_state(p), setup.stats.copy()))
    (a, sa), (b, sb) = results
    for key in a:
        assert np.array_equal(a[key], b[key], equal_nan=True), key
    assert np.array_equal(sa, sb)
    fates = np.bincount(a["fate"], minlength=3)
    assert fates[ACTIVE] > 0 and fates[DEPOSITED] + fates[ESCAPED] > 0
