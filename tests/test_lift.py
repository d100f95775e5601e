"""The Saffman-Mei shear lift term (cfpd_foam.physics.forces.lift), called the way the
engine calls it: ``ForceTerm.registry["saffmanMeiLift"]``, its ``pack`` and ``kernel``."""

from __future__ import annotations

import math

import numba as nb
import numpy as np
import pytest

from cfpd_foam.config import _parse_override_value
from cfpd_foam.physics.parts import NEEDS, ForceTerm, RunContext, force_terms
from cfpd_foam.settings_types import Bad as _Bad

force_terms()  # registers the bundled terms
LIFT = ForceTerm.registry["saffmanMeiLift"]
CTX = RunContext(rho_f=1000.0, mu=1e-3, gravity=(0.0, 0.0, -9.81), temperature=293.15)
RHO, MU = 1000.0, 1e-3  # water
NU = MU / RHO
A = 5e-5  # radius [m]
RHO_P = 2500.0
M = RHO_P * 4.0 / 3.0 * math.pi * A**3


def par(mei: bool) -> np.ndarray:
    return LIFT.pack({"mei": mei}, CTX)


def lift(grad, v, u, mei=False, a=A, rho_f=RHO, mu=MU):
    """Force (3,) from the kernel; grad (3, 3) with grad[i, j] = dU_i/dx_j."""
    G = tuple(float(g) for g in np.asarray(grad, dtype=float).reshape(9))
    out = LIFT.kernel(par(mei), a, M, RHO_P, rho_f, mu, *map(float, v), 0.0, 0.0, 0.0,
                      *map(float, u), G)
    assert len(out) == 6 and out[3:] == (0.0, 0.0, 0.0)  # no torque
    return np.array(out[:3])


def shear(G):
    """grad U of U = (G y, 0, 0)."""
    g = np.zeros((3, 3))
    g[0, 1] = G
    return g


def saffman(a, u_rel, G, mu=MU, nu=NU):
    """Saffman (1965, 1968): |F| = 6.46 mu a^2 u_rel sqrt(G / nu)."""
    return 6.46 * mu * a * a * abs(u_rel) * math.sqrt(abs(G) / nu)


def mei_by_hand(rep, reg):
    """Mei (1992), Eq. 8, written out as published."""
    beta = 0.5 * reg / rep
    if rep <= 40.0:
        return (1.0 - 0.3314 * beta**0.5) * math.exp(-rep / 10.0) + 0.3314 * beta**0.5
    return 0.0524 * (beta * rep) ** 0.5


def mei_ratio(rep, reg, d=2 * A):
    """F(mei on) / F(mei off) from the kernel at the given Re_p and Re_G (simple shear)."""
    G = reg * NU / d**2
    u_rel = rep * NU / d
    on = lift(shear(G), (0, 0, 0), (u_rel, 0, 0), mei=True, a=d / 2)
    off = lift(shear(G), (0, 0, 0), (u_rel, 0, 0), mei=False, a=d / 2)
    assert off[1] > 0 and on[0] == 0 and on[2] == 0
    return on[1] / off[1]


# ------------------------------------------------------------------ (a) simple shear


def test_declaration():
    assert LIFT.name == "saffmanMeiLift" and not LIFT.default_on
    assert LIFT.needs == frozenset({"U", "gradU"}) and LIFT.needs <= NEEDS
    assert LIFT.models == ("inertial", "brownian")
    assert [p.name for p in LIFT.params] == ["mei"]


@pytest.mark.parametrize("G", [10.0, -10.0, 0.37, 250.0])
@pytest.mark.parametrize("u_rel", [1e-3, -1e-3, 2.5e-6])
def test_saffman_magnitude(G, u_rel):
    """Mei off: the kernel is Saffman's formula (same formula: 1e-12)."""
    F = lift(shear(G), (0.3, 0, 0), (0.3 + u_rel, 0, 0))
    assert F[0] == 0.0 and F[2] == 0.0
    assert abs(F[1]) == pytest.approx(saffman(A, u_rel, G), rel=1e-12)


def test_saffman_published_number():
    """a = 50 um, water (mu 1e-3 Pa s, nu 1e-6 m^2/s), G = 10 1/s, slip 1 mm/s:
    6.46 * 1e-3 * 2.5e-9 * 1e-3 * sqrt(1e7) = 5.107078e-11 N (by hand)."""
    F = lift(shear(10.0), (0, 0, 0), (1e-3, 0, 0))
    assert F[1] == pytest.approx(5.107078e-11, rel=1e-6)
    # Crowe et al.'s form, 1.61 d^2 sqrt(mu rho / |omega|) |u_rel x omega|, with their
    # rounded 1.61: 1.61 * 1e-8 * sqrt(1/10) * 1e-3 * 10 = 5.0913e-11 N
    assert F[1] == pytest.approx(5.0913e-11, rel=4e-3)


@pytest.mark.parametrize("G", [10.0, -10.0])
def test_direction_towards_faster_fluid_when_lagging(G):
    """U = (G y, 0, 0): the faster fluid is at sign(G) y.  A lagging particle (U - v along
    the flow) is pushed there, a leading one away from it; both at the same strength."""
    u = (G * 1e-4, 0, 0)  # the fluid at y = 1e-4 m moves along sign(G) x
    flow = math.copysign(1.0, u[0])
    lag = lift(shear(G), (u[0] - flow * 1e-4, 0, 0), u)
    lead = lift(shear(G), (u[0] + flow * 1e-4, 0, 0), u)
    faster = math.copysign(1.0, G) * flow  # sign of y where |U| grows, in the flow's sense
    assert np.sign(lag[1]) == faster and np.sign(lead[1]) == -faster
    np.testing.assert_allclose(lag, -lead, rtol=1e-14)


def test_lagging_sign_is_independent_of_the_flow_direction():
    """U = G y for y > 0 with G > 0: the fluid speeds up with y; with u_rel > 0 the lift is
    +y; with the whole flow reversed (G < 0) and the particle still lagging (u_rel < 0)
    the lift is still +y (towards |U| growing)."""
    assert lift(shear(5.0), (0, 0, 0), (1e-3, 0, 0))[1] > 0
    assert lift(shear(-5.0), (0, 0, 0), (-1e-3, 0, 0))[1] > 0


def test_only_slip_across_the_vorticity_counts():
    """omega = (0, 0, -G); slip along z gives no lift, slip at 45 deg in the x-z plane
    gives sin(45 deg) of the lift of slip along x."""
    g = shear(10.0)
    assert np.all(lift(g, (0, 0, 0), (0, 0, 1e-3)) == 0.0)
    full = lift(g, (0, 0, 0), (1e-3, 0, 0))
    s = 1e-3 / math.sqrt(2)
    np.testing.assert_allclose(lift(g, (0, 0, 0), (s, 0, s)), full / math.sqrt(2),
                               rtol=1e-12)
    # slip along y (across the streamlines) gives a streamwise force:
    # (0, w, 0) x (0, 0, -G) = (-w G, 0, 0)
    F = lift(g, (0, 0, 0), (0, 1e-3, 0))
    assert F[0] < 0 and F[1] == 0 and F[2] == 0
    assert abs(F[0]) == pytest.approx(saffman(A, 1e-3, 10.0), rel=1e-12)


def _rotation(rng, proper=True):
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if (np.linalg.det(q) > 0) != proper:
        q[:, 0] = -q[:, 0]
    return q


@pytest.mark.parametrize("mei", [False, True])
@pytest.mark.parametrize("proper", [True, False])
def test_frame_invariance(mei, proper):
    """F(R grad R^T, R v, R u) = R F(grad, v, u) for random rotations (and reflections:
    the lift is a true vector, omega a pseudovector), random gradients and velocities."""
    rng = np.random.default_rng(20240607)
    for _ in range(20):
        R = _rotation(rng, proper)
        g = rng.standard_normal((3, 3)) * 10.0
        v = rng.standard_normal(3) * 1e-3
        u = rng.standard_normal(3) * 1e-3
        F = lift(g, v, u, mei=mei)
        Fr = lift(R @ g @ R.T, R @ v, R @ u, mei=mei)
        np.testing.assert_allclose(Fr, R @ F, rtol=0, atol=1e-12 * np.linalg.norm(F))
        assert np.linalg.norm(F) > 0


@pytest.mark.parametrize("mei", [False, True])
def test_zero_slip_and_zero_shear_give_zero(mei):
    g = shear(10.0)
    for F in (lift(g, (1e-3, 0, 0), (1e-3, 0, 0), mei),          # no slip
              lift(np.zeros((3, 3)), (0, 0, 0), (1e-3, 0, 0), mei),  # no gradient
              lift(g, (0, 0, 0), (1e-3, 0, 0), mei, a=0.0),      # no particle
              lift(g, (0, 0, 0), (1e-300, 0, 0), mei),          # denormal-range slip
              lift(np.eye(3) * 1e-320, (0, 0, 0), (1e-3, 0, 0), mei)):
        assert np.all(np.isfinite(F)) and np.all(np.abs(F) < 1e-250)
    # pure strain and solid-body-free symmetric gradients: curl U = 0, no lift
    rng = np.random.default_rng(3)
    s = rng.standard_normal((3, 3))
    assert np.all(lift(s + s.T, (0, 0, 0), (1e-3, 2e-3, 0), mei) == 0.0)
    # a tiny vorticity still gives the force, no overflow (below ~1e-154 1/s, where
    # |omega|^2 underflows, it counts as zero)
    F = lift(shear(1e-150), (0, 0, 0), (1e-3, 0, 0), mei)
    assert F[1] == pytest.approx(saffman(A, 1e-3, 1e-150), rel=1e-12)
    assert np.all(lift(shear(1e-170), (0, 0, 0), (1e-3, 0, 0), mei) == 0.0)


def test_kernel_inlines_into_a_sum():
    """The engine folds the terms of a run into one jitted function: gravity + lift."""
    grav = ForceTerm.registry["gravity"]
    kg, kl = grav.kernel, LIFT.kernel

    @nb.njit
    def total(pg, pl, a, m, rho_p, rho_f, mu, vx, vy, vz, ux, uy, uz, G):
        f1 = kg(pg, a, m, rho_p, rho_f, mu, vx, vy, vz, 0.0, 0.0, 0.0, ux, uy, uz, G)
        f2 = kl(pl, a, m, rho_p, rho_f, mu, vx, vy, vz, 0.0, 0.0, 0.0, ux, uy, uz, G)
        return f1[0] + f2[0], f1[1] + f2[1], f1[2] + f2[2]

    G = tuple(shear(10.0).reshape(9))
    out = total(grav.pack({}, CTX), par(True), A, M, RHO_P, RHO, MU, 0.0, 0.0, 0.0,
                1e-3, 0.0, 0.0, G)
    wg = M * (1 - RHO / RHO_P) * -9.81
    fl = lift(shear(10.0), (0, 0, 0), (1e-3, 0, 0), mei=True)
    np.testing.assert_allclose(out, (fl[0], fl[1], wg + fl[2]), rtol=1e-14)


# ------------------------------------------------------------------ (b) Mei's factor

# (Re_p, Re_G, f) with f worked out by hand from Mei's Eq. 8 (beta = Re_G / 2 Re_p,
# alpha = 0.3314 sqrt(beta)):
#   Re_p 1,   Re_G 0.1: beta 0.05, alpha 0.0741032, f = 0.9258968 e^-0.1 + alpha = 0.911891
#   Re_p 10,  Re_G 2:   beta 0.1,  alpha 0.1047991, f = 0.8952009 e^-1   + alpha = 0.434124
#   Re_p 0.1, Re_G 0.02: beta 0.1, alpha 0.1047991, f = 0.8952009 e^-0.01 + alpha = 0.991092
#   Re_p 100, Re_G 20:  beta 0.1,  f = 0.0524 sqrt(10) = 0.1657033
#   Re_p 60,  Re_G 0.6: beta 0.005, f = 0.0524 sqrt(0.3) = 0.0287007
MEI_CASES = [(1.0, 0.1, 0.911891), (10.0, 2.0, 0.434124), (0.1, 0.02, 0.991092),
             (100.0, 20.0, 0.1657033), (60.0, 0.6, 0.0287007)]


@pytest.mark.parametrize("rep, reg, f", MEI_CASES)
def test_mei_factor(rep, reg, f):
    assert mei_ratio(rep, reg) == pytest.approx(f, rel=2e-6)  # 6 digits by hand
    assert mei_ratio(rep, reg) == pytest.approx(mei_by_hand(rep, reg), rel=1e-12)


def test_mei_factor_jump_at_40():
    """The beta terms of both branches meet (0.0524 sqrt(40) = 0.331404 ~ 0.3314); what is
    left is (1 - alpha) e^-4.  At beta = 0.1: f(40) = 0.121194 (Re_p <= 40 branch), and
    just above 40 f = 0.0524 sqrt(4) = 0.1048: a jump of 0.016394, 13.5 % of f."""
    beta = 0.1
    below = mei_ratio(40.0, 2 * beta * 40.0)
    above = mei_ratio(40.0 * (1 + 1e-12), 2 * beta * 40.0 * (1 + 1e-12))
    assert below == pytest.approx(0.121194, rel=2e-6)
    assert above == pytest.approx(0.1048, rel=1e-6)
    alpha = 0.3314 * math.sqrt(beta)
    assert below - above == pytest.approx((1 - alpha) * math.exp(-4.0) +
                                          (0.3314 - 0.0524 * math.sqrt(40.0)) * math.sqrt(beta),
                                          rel=1e-6)
    assert below - above == pytest.approx(0.016394, rel=1e-4)
    for b in (0.005, 0.05, 0.4):  # Mei's range of beta: the jump stays below e^-4 = 0.0183
        j = mei_ratio(40.0, 80.0 * b) - mei_ratio(40.0 * (1 + 1e-12), 80.0 * b * (1 + 1e-12))
        assert 0.0 < j < math.exp(-4.0)


def test_mei_factor_tends_to_one_at_small_re():
    """f -> 1 as Re_p -> 0, both at fixed beta (f = 1 - (1 - alpha) x (1 - x / 2) + O(x^3),
    x = Re_p / 10) and at fixed Re_G (f = 1 - x + 0.03314 sqrt(Re_G Re_p / 2) + ...)."""
    for beta in (0.005, 0.1, 0.4):
        alpha = 0.3314 * math.sqrt(beta)
        for rep in (1e-3, 1e-6, 1e-9):
            x = rep / 10
            f = mei_ratio(rep, 2 * beta * rep)
            assert f == pytest.approx(1 - (1 - alpha) * x * (1 - x / 2), rel=x**3 + 1e-14)
            assert f < 1
    for reg in (1e-4, 1e-2):
        fs = [mei_ratio(rep, reg) for rep in (1e-2, 1e-4, 1e-6, 1e-8)]
        for rep, f in zip((1e-2, 1e-4, 1e-6, 1e-8), fs, strict=True):
            assert f == pytest.approx(mei_by_hand(rep, reg), rel=1e-12)
        assert abs(fs[-1] - 1) < 1e-5 and all(
            abs(x - 1) > abs(y - 1) for x, y in zip(fs, fs[1:], strict=False))


def test_mei_factor_small_x_branch_matches():
    """Below Re_p = 1e-4 the kernel uses the series of (1 - e^-x)/x: seamless there."""
    reg = 1e-3
    for rep in (0.99999e-4, 1.00001e-4, 3e-5, 1e-7):
        assert mei_ratio(rep, reg) == pytest.approx(mei_by_hand(rep, reg), rel=1e-13)


# ------------------------------------------------------------------ (c) parameters


def test_pack():
    for mei, val in ((True, 1.0), (False, 0.0)):
        p = LIFT.pack({"mei": mei}, CTX)
        assert isinstance(p, np.ndarray) and p.dtype == np.float64 and p.shape == (1,)
        assert p[0] == val


def test_param_default_parses():
    (p,) = LIFT.params
    assert p.default == "true" and p.unit == "" and p.help
    assert p.parse(_parse_override_value(p.default)) is True
    for word, val in (("false", False), ("on", True), ("no", False)):
        assert p.parse(_parse_override_value(word)) is val
    defaults = {q.name: q.parse(_parse_override_value(q.default)) for q in LIFT.params}
    assert LIFT.pack(defaults, CTX).tolist() == [1.0]


@pytest.mark.parametrize("bad", ["maybe", 1, 0.0, "(1 0)", None])
def test_param_bad_value_raises(bad):
    with pytest.raises(_Bad, match="true or false"):
        LIFT.params[0].parse(_parse_override_value(bad) if isinstance(bad, str) else bad)


@pytest.mark.slow
def test_lateral_migration_in_the_channel(channel_case):
    """Saffman-Mei lift in the bundled channel (laminar duct flow, mean 1 mm/s): 50 um
    spheres of 1500 kg/m^3 at mid-width y = W/2 (where dU/dy = 0), z = 0.25 mm, gravity
    along the flow axis so that the slip is along the flow (a vertical channel).

    Rising against gravity (g = -x) they lag the fluid, and the lift pushes them toward the
    faster fluid, the centreline (+z); sinking with gravity (g = +x) they lead it and are
    pushed toward the floor (-z).  Estimate from the formula integrated along the duct
    profile (v_lift = 0.1714 d v_s sqrt(|dU/dz| / nu), v_s = 6.8e-4 m/s): |dz| = 11 um/s,
    about 33 um in the 3 s run (before the faster, sinking spheres reach the outlet).  The
    same run with the lift off (same seed, no noise) moves nothing in z but the mesh's
    interpolation error, which the difference removes.  Tolerance: 20 to 65 um (-40 % /
    +100 %, for the coarse mesh's grad U and the estimate's use of the analytic profile),
    with opposite signs.  N = 100, deterministic.
    """
    from cfpd_foam.config import load_config
    from cfpd_foam.foam import load_case
    from cfpd_foam.simulate import prepare, run

    lc = load_case(channel_case)
    dz = {}
    for gx in (-9.81, 9.81):
        z = {}
        for lift in ("false", "true"):
            cfg = load_config(channel_case, {
                "model": "inertial", "nParticles": "100", "deltaT": "1e-3",
                "endTime": "3", "gravity": f"({gx} 0 0)", "particle.diameter": "50e-6",
                "particle.density": "1500", "injection.type": "box",
                "injection.min": "(2e-3 0.45e-3 0.24e-3)",
                "injection.max": "(2.1e-3 0.55e-3 0.26e-3)",
                "forces.saffmanMeiLift.enabled": lift, "seed": "3"})
            job = prepare(cfg, lc)
            z0 = job.particles.r[:, 2].copy()
            run(job)
            p = job.particles
            assert np.all(p.fate == 0), np.bincount(p.fate)
            z[lift] = p.r[:, 2] - z0
        dz[gx] = float(np.mean(z["true"] - z["false"]))
    assert 20e-6 < dz[-9.81] < 65e-6, dz
    assert -65e-6 < dz[9.81] < -20e-6, dz
