"""Time integration of the Langevin equation with Stokes drag, exact for any dt / tau.

Per Cartesian component of the translational velocity (chapter Eq. 8 with a
block-diagonal resistance R = diag(beta, beta_r); Eqs. 2-7, 65-66):

    m dv = [F - beta (v - u_f)] dt + sqrt(2 kT beta) dW,     dr = v dt,

with tau = m / beta and the drift velocity w = u_f + F / beta held fixed over a
step.  The solution (Chandrasekhar 1943, Rev. Mod. Phys. 15:1, ch. II;
Ermak & Buckholz 1980, J. Comput. Phys. 35:169), x = dt / tau:

    v' = w + (v - w) e^-x + dv,      r' = r + w dt + (v - w) tau (1 - e^-x) + dr,

with (dr, dv) jointly Gaussian, zero mean, and
    <dv^2>  = (kT/m) (1 - e^-2x),
    <dr^2>  = (kT/m) tau^2 (2x - 3 + 4 e^-x - e^-2x),
    <dr dv> = (kT/m) tau (1 - e^-x)^2.
(Derivation: dv = sigma Int_0^dt e^-(dt-s)/tau dW(s), dr = sigma tau Int_0^dt
(1 - e^-(dt-s)/tau) dW(s), sigma^2 = 2 kT/(m tau); the moments are the Ito
isometry integrals.)  This is exact, for constant w, at every x, so no
dt < tau restriction exists.  Sampled by a Cholesky factor:

    dr = s_rr z1,   dv = s_vr z1 + s_vv z2,    z1, z2 ~ N(0, 1) independent.

Rotation is the same process with tau_r = I / beta_r, beta_r = 8 pi mu a^3,
kT / I, drift w_r = Omega + T / beta_r; "dr" is then the angular displacement
vector, applied to the orientation quaternion (``rotate_quat``) as one
rotation vector per step.  That is exact while omega keeps its direction
within a step; for rotational diffusion it lowers the decay rate of
<cos theta> by about D_r dt / 6 (relative), e.g. 0.2 % at D_r dt = 0.01.

Schemes (per particle; ``choose_scheme``):
    SCHEME_EXACT      the exact update above;
    SCHEME_OVERDAMPED Ermak & McCammon 1978 (J. Chem. Phys. 69:1352) limit,
                      dr = w dt + sqrt(2 D dt) z, D = kT tau / m = kT / beta,
                      and v is SET to w (the velocity has no memory);
    SCHEME_TRACER     massless fluid tracer, dr/dt = U(r) by classical RK4
                      (``rk4``); no force, no noise;
    SCHEME_VERLET     no fluid coupling (no drag, no Brownian force): velocity Verlet
                      under the particle's own forces (``verlet``; the MD and DPD modes).
The first two are one formula with different coefficients:
    v' = w + (v - w) e1 + s_vr z1 + s_vv z2,    dr = w dt + (v - w) f1 + s_rr z1.

Quaternions are (w, x, y, z), unit norm, mapping body to lab frame
(v_lab = q v_body q*); angular displacements are lab-frame rotation vectors.

The stepping kernels (``cfpd_foam.drivers``) compute the coefficients once per particle
and call ``ou_step`` for translation and rotation; this module is the only copy of the
update, and the statistical tests drive it through the kernels.

All functions are SI: lengths m, times s, velocities m/s, angular velocities
rad/s, forces N, torques N m, kT J, masses kg, moments of inertia kg m^2.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..rng import normal_pair_s, normal_s

SCHEME_EXACT = 0
SCHEME_OVERDAMPED = 1
SCHEME_TRACER = 2
SCHEME_VERLET = 3
SCHEME_NAMES = {SCHEME_EXACT: "exact", SCHEME_OVERDAMPED: "overdamped", SCHEME_TRACER: "tracer",
                SCHEME_VERLET: "verlet"}

# 'auto' takes the overdamped scheme above this dt / tau.  Justification: for
# constant w the two schemes differ in the position increment only by the
# velocity-memory terms, whose relative weight in the mean-square displacement
# is tau / t <= tau / dt (MSD_exact = 6D[t - tau(1 - e^-t/tau)] vs 6Dt), and in a
# varying flow the exact scheme itself only resolves the particle's lag behind
# the flow to O(tau / dt).  At dt / tau = 1e3 the difference is 1e-3 relative:
# invisible next to the sampling error of any feasible ensemble (detecting 1e-3
# at 1 sigma takes ~7e5 particles), while the overdamped step draws half the
# normals and gives a velocity (w) that is physically meaningful at that dt.
AUTO_OVERDAMPED_X = 1.0e3


# Taylor coefficients of g(x) = 2x - 3 + 4e^-x - e^-2x = sum_{n>=3} c_n x^n,
# c_n = (-1)^n (4 - 2^n) / n!; 20 terms give full precision for x < 0.5.
_G_SERIES = np.array([(-1.0) ** n * (4.0 - 2.0**n) / math.factorial(n) for n in range(3, 23)])
_G_SERIES_MAX_X = 0.5


# ----------------------------------------------------------------------------------------------
# coefficients
# ----------------------------------------------------------------------------------------------


@numba.njit(cache=True, fastmath=False)
def _g_pos(x: float) -> float:
    """g(x) = 2x - 3 + 4 e^-x - e^-2x to full relative precision for x > 0.

    Series (Horner, 20 terms) below x = 0.5, where the direct form cancels
    (g ~ 2x^3/3); above, g = 2 (x - (1 - e^-x)) - (1 - e^-x)^2 with expm1.
    """
    if x < _G_SERIES_MAX_X:
        acc = 0.0
        for k in range(_G_SERIES.size - 1, -1, -1):
            acc = acc * x + _G_SERIES[k]
        return acc * x * x * x
    em1 = -math.expm1(-x)
    return 2.0 * (x - em1) - em1 * em1


@numba.njit(cache=True, fastmath=False, error_model="numpy")
def ou_coefficients(dt: float, tau: float, kT_over_m: float) -> tuple:
    """Coefficients of the exact Ornstein-Uhlenbeck (Ermak-Buckholz) step.

    Args:
        dt: time step [s], >= 0.
        tau: relaxation time m / beta [s], > 0 (I / beta_r for rotation).
        kT_over_m: kT / m [m^2/s^2] (kT / I [rad^2/s^2] for rotation), >= 0.

    Returns:
        (e1, f1, s_rr, s_vr, s_vv) with e1 = e^-x [-], f1 = tau (1 - e^-x) [s],
        s_rr [m], s_vr, s_vv [m/s], x = dt/tau, such that per component
            v' = w + (v - w) e1 + s_vr z1 + s_vv z2,
            r' = r + w dt + (v - w) f1 + s_rr z1,
        z1, z2 independent N(0, 1).  s_rr^2, s_rr s_vr, s_vr^2 + s_vv^2 are the
        covariances <dr^2>, <dr dv>, <dv^2> of the module docstring, accurate
        to a few ulp for 1e-8 <= x <= 1e8 and beyond (series / expm1, no
        cancellation); kT = 0 gives exact zeros; dt = 0 gives the identity;
        x = inf (tau = 0 or underflow) gives the overdamped limit (no exception).
    """
    if dt <= 0.0:
        return 1.0, 0.0, 0.0, 0.0, 0.0
    x = dt / tau
    sig = math.sqrt(kT_over_m)  # equilibrium velocity spread per component
    if math.isinf(x):
        return 0.0, tau, math.sqrt(2.0 * kT_over_m * tau * dt), 0.0, sig
    e1 = math.exp(-x)
    em1 = -math.expm1(-x)  # 1 - e^-x
    g = _g_pos(x)
    sg = math.sqrt(g)
    s_rr = sig * tau * sg
    s_vr = sig * (em1 * em1) / sg
    d = -math.expm1(-2.0 * x) - (em1 * em1) * (em1 * em1) / g
    s_vv = sig * math.sqrt(d) if d > 0.0 else 0.0
    return e1, tau * em1, s_rr, s_vr, s_vv


@numba.njit(cache=True, fastmath=False)
def overdamped_coefficients(dt: float, tau: float, kT_over_m: float) -> float:
    """Noise amplitude of the overdamped (Ermak-McCammon) step.

    Args:
        dt: time step [s]; tau: m / beta [s]; kT_over_m: kT / m [m^2/s^2].

    Returns:
        s_r = sqrt(2 D dt) [m] with D = kT tau / m = kT / beta [m^2/s]; the step
        is dr = w dt + s_r z per component, and the velocity is set to w.
    """
    if dt <= 0.0:
        return 0.0
    return math.sqrt(2.0 * kT_over_m * tau * dt)


def _as_positive(name: str, x, n: int | None = None, allow_zero: bool = False) -> np.ndarray:
    """Broadcast ``x`` to float64 (n,) (or keep its shape) and check it is finite and > 0."""
    arr = np.asarray(x, dtype=np.float64)
    if n is not None:
        arr = np.broadcast_to(arr, (n,))
    bad = ~np.isfinite(arr) | ((arr < 0.0) if allow_zero else (arr <= 0.0))
    if np.any(bad):
        k = int(np.flatnonzero(np.ravel(bad))[0])
        what = "finite and >= 0" if allow_zero else "finite and > 0"
        raise ValueError(f"{name} must be {what}; got {np.ravel(arr)[k]!r} (at index {k})")
    return np.require(arr, requirements="C")


def choose_scheme(dt: float, tau: np.ndarray, requested: str = "auto") -> np.ndarray:
    """Scheme id per particle.

    Args:
        dt: time step [s], finite and > 0.
        tau: (N,) (or scalar) relaxation times [s], finite and > 0.
        requested: 'auto' (exact OU when dt/tau <= AUTO_OVERDAMPED_X = 1e3,
            overdamped above; see the constant's comment), or 'exact',
            'overdamped', 'tracer', 'verlet' to force one scheme for all.

    Returns:
        (N,) int8 array of SCHEME_EXACT / SCHEME_OVERDAMPED / SCHEME_TRACER /
        SCHEME_VERLET.

    Raises:
        ValueError: unknown ``requested``, or dt / tau not finite and positive.
    """
    names = ("auto", "exact", "overdamped", "tracer", "verlet")
    if requested not in names:
        raise ValueError(f"integrator scheme must be one of {names}; got {requested!r}")
    dt_a = _as_positive("dt", dt)
    if dt_a.ndim != 0:
        raise ValueError(f"dt must be a scalar; got shape {dt_a.shape}")
    tau_a = _as_positive("tau", np.atleast_1d(tau))
    if requested == "auto":
        x = float(dt_a) / tau_a
        return np.where(x <= AUTO_OVERDAMPED_X, SCHEME_EXACT, SCHEME_OVERDAMPED).astype(np.int8)
    sid = {"exact": SCHEME_EXACT, "overdamped": SCHEME_OVERDAMPED, "tracer": SCHEME_TRACER,
           "verlet": SCHEME_VERLET}
    return np.full(tau_a.shape, sid[requested], dtype=np.int8)



@numba.njit(cache=True, inline="always")
def ou_step(gx, gy, gz, vx, vy, vz, dt, e1, f1, s_rr, s_vr, s_vv, s_od, overdamped, noise,
            st):
    """One step of a 3-vector Ornstein-Uhlenbeck pair (displacement, velocity).

    g [m/s] is the drift velocity w = U + F / beta held over the step (for rotation the
    drift angular velocity Omega + T / beta_r [rad/s]), v the current velocity.
    Exact scheme: d = g dt + (v - g) f1 + s_rr z1, v' = g + (v - g) e1 + s_vr z1 + s_vv z2
    per component with the coefficients of ``ou_coefficients``; overdamped scheme
    (``overdamped`` true): d = g dt + s_od z, v' = g.  ``noise`` false draws nothing.
    st is the particle's random state (uint64, ``rng``).

    Returns (dx, dy, dz, vx', vy', vz', st'): the displacement [m] (angular displacement
    [rad]), the new velocity and the advanced random state.  Draw order (fixed, part of
    the seeded results): exact: z1x, z2x, z1y, z2y, z1z, z2z; overdamped: zx, zy, zz.
    """
    if overdamped:
        if noise:
            z1, z2, st = normal_pair_s(st)
            z3, st = normal_s(st)
        else:
            z1 = z2 = z3 = 0.0
        return (gx * dt + s_od * z1, gy * dt + s_od * z2, gz * dt + s_od * z3, gx, gy, gz, st)
    if noise:
        z1, z2, st = normal_pair_s(st)
        z3, z4, st = normal_pair_s(st)
        z5, z6, st = normal_pair_s(st)
    else:
        z1 = z2 = z3 = z4 = z5 = z6 = 0.0
    return (gx * dt + (vx - gx) * f1 + s_rr * z1,
            gy * dt + (vy - gy) * f1 + s_rr * z3,
            gz * dt + (vz - gz) * f1 + s_rr * z5,
            gx + (vx - gx) * e1 + s_vr * z1 + s_vv * z2,
            gy + (vy - gy) * e1 + s_vr * z3 + s_vv * z4,
            gz + (vz - gz) * e1 + s_vr * z5 + s_vv * z6,
            st)
