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
    SCHEME_TRACER     no inertia, no noise: v = w, dr = w dt (with F = 0, a
                      fluid tracer).
All three are one formula with different coefficients (``coefficients``):
    v' = w + (v - w) e1 + s_vr z1 + s_vv z2,    dr = w dt + (v - w) f1 + s_rr z1.

Quaternions are (w, x, y, z), unit norm, mapping body to lab frame
(v_lab = q v_body q*); angular displacements are lab-frame rotation vectors.

Hot path (numba kernels): precompute per particle, once per dt, the 5
coefficients of translation and of rotation (``coefficient_table``, or
``coefficients`` in the kernel for a partial step), load the random state
``s = rng[i]`` once, call ``step_free`` (or ``step_translation`` /
``step_rotation`` + ``rotate_quat``) with scalars and those tuples, thread
the returned state through the particle's time loop, and store it back.
No arrays are passed in the hot path (a non-inlined numba call taking an
array costs ~10 ns of reference counting).

All functions are SI: lengths m, times s, velocities m/s, angular velocities
rad/s, forces N, torques N m, kT J, masses kg, moments of inertia kg m^2.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import prange

from .rng import normal_s, seed_streams

__all__ = [
    "SCHEME_EXACT",
    "SCHEME_OVERDAMPED",
    "SCHEME_TRACER",
    "SCHEME_NAMES",
    "AUTO_OVERDAMPED_X",
    "N_COEF",
    "ou_coefficients",
    "overdamped_coefficients",
    "coefficients",
    "coefficient_table",
    "choose_scheme",
    "quat_mul",
    "quat_from_rotvec",
    "rotate_quat",
    "quat_rotate_vector",
    "step_translation",
    "step_rotation",
    "step_free",
    "simulate_free",
]

SCHEME_EXACT = 0
SCHEME_OVERDAMPED = 1
SCHEME_TRACER = 2
SCHEME_NAMES = {SCHEME_EXACT: "exact", SCHEME_OVERDAMPED: "overdamped", SCHEME_TRACER: "tracer"}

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

# number of coefficients per degree-of-freedom group: (e1, f1, s_rr, s_vr, s_vv)
N_COEF = 5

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


@numba.njit(cache=True, fastmath=False)
def coefficients(scheme: int, dt: float, tau: float, kT_over_m: float) -> tuple:
    """The (e1, f1, s_rr, s_vr, s_vv) of any scheme, for the common update formula.

    EXACT: ``ou_coefficients``; OVERDAMPED: (0, 0, sqrt(2 D dt), 0, 0);
    TRACER: (0, 0, 0, 0, 0).  Units as in ``ou_coefficients``.  Call it in the
    kernel only when dt changes (e.g. a partial step); otherwise precompute
    with ``coefficient_table``.
    """
    if scheme == SCHEME_EXACT:
        return ou_coefficients(dt, tau, kT_over_m)
    if scheme == SCHEME_OVERDAMPED:
        return 0.0, 0.0, overdamped_coefficients(dt, tau, kT_over_m), 0.0, 0.0
    return 0.0, 0.0, 0.0, 0.0, 0.0


@numba.njit(cache=True, fastmath=False)
def _coefficient_table(scheme, dt, tau, kT_over_m, out):
    for k in range(out.shape[0]):
        c = coefficients(scheme[k], dt[k], tau[k], kT_over_m[k])
        for j in range(N_COEF):
            out[k, j] = c[j]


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


def coefficient_table(
    scheme: np.ndarray, dt: float | np.ndarray, tau: np.ndarray, kT_over_m: np.ndarray
) -> np.ndarray:
    """Per-particle step coefficients, for the engine's set-up.

    Args:
        scheme: (N,) int8 scheme ids (``choose_scheme``).
        dt: time step [s], scalar or (N,).
        tau: (N,) relaxation times [s] (m/beta, or I/beta_r for rotation).
        kT_over_m: (N,) or scalar kT/m [m^2/s^2] (kT/I for rotation).

    Returns:
        (N, 5) float64, rows (e1, f1, s_rr, s_vr, s_vv) as in ``coefficients``.
    """
    scheme = np.ascontiguousarray(scheme, dtype=np.int8).reshape(-1)
    n = scheme.size
    if np.any((scheme < SCHEME_EXACT) | (scheme > SCHEME_TRACER)):
        raise ValueError(f"scheme ids must be in {sorted(SCHEME_NAMES)}; got {np.unique(scheme)}")
    dt_a = _as_positive("dt", dt, n)
    tau_a = _as_positive("tau", tau, n)
    kt_a = _as_positive("kT/m", kT_over_m, n, allow_zero=True)
    out = np.empty((n, N_COEF))
    _coefficient_table(scheme, dt_a, tau_a, kt_a, out)
    return out


def choose_scheme(dt: float, tau: np.ndarray, requested: str = "auto") -> np.ndarray:
    """Scheme id per particle.

    Args:
        dt: time step [s], finite and > 0.
        tau: (N,) (or scalar) relaxation times [s], finite and > 0.
        requested: 'auto' (exact OU when dt/tau <= AUTO_OVERDAMPED_X = 1e3,
            overdamped above; see the constant's comment), or 'exact',
            'overdamped', 'tracer' to force one scheme for all.

    Returns:
        (N,) int8 array of SCHEME_EXACT / SCHEME_OVERDAMPED / SCHEME_TRACER.

    Raises:
        ValueError: unknown ``requested``, or dt / tau not finite and positive.
    """
    names = ("auto", "exact", "overdamped", "tracer")
    if requested not in names:
        raise ValueError(f"integrator scheme must be one of {names}; got {requested!r}")
    dt_a = _as_positive("dt", dt)
    if dt_a.ndim != 0:
        raise ValueError(f"dt must be a scalar; got shape {dt_a.shape}")
    tau_a = _as_positive("tau", np.atleast_1d(tau))
    if requested == "auto":
        x = float(dt_a) / tau_a
        return np.where(x <= AUTO_OVERDAMPED_X, SCHEME_EXACT, SCHEME_OVERDAMPED).astype(np.int8)
    sid = {"exact": SCHEME_EXACT, "overdamped": SCHEME_OVERDAMPED, "tracer": SCHEME_TRACER}
    return np.full(tau_a.shape, sid[requested], dtype=np.int8)


# ----------------------------------------------------------------------------------------------
# quaternions
# ----------------------------------------------------------------------------------------------


@numba.njit(cache=True, fastmath=False)
def quat_mul(
    a0: float, a1: float, a2: float, a3: float, b0: float, b1: float, b2: float, b3: float
) -> tuple:
    """Hamilton product a b of quaternions (w, x, y, z); returns 4 floats.

    The rotation of (a b) is "first b, then a".
    """
    return (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


@numba.njit(cache=True, fastmath=False)
def quat_from_rotvec(tx: float, ty: float, tz: float) -> tuple:
    """Unit quaternion of the rotation by the vector theta = (tx, ty, tz) [rad].

    Rotation by |theta| about theta/|theta|: (cos h, sin h theta/|theta|), h =
    |theta|/2; exact for any angle.  For |theta| < 0.1 the even Taylor series of
    cos h and sin(h)/|theta| (to h^8, truncation < 1e-19) avoids 0/0 at
    theta = 0 and any transcendental call.
    """
    a2 = tx * tx + ty * ty + tz * tz
    if a2 < 0.01:
        h2 = 0.25 * a2
        c = 1.0 - h2 * (0.5 - h2 * (1.0 / 24.0 - h2 * (1.0 / 720.0 - h2 * (1.0 / 40320.0))))
        s = 1.0 - h2 * (1.0 / 6.0 - h2 * (1.0 / 120.0 - h2 * (1.0 / 5040.0 - h2 / 362880.0)))
        s *= 0.5
        return c, s * tx, s * ty, s * tz
    ang = math.sqrt(a2)
    s = math.sin(0.5 * ang) / ang
    return math.cos(0.5 * ang), s * tx, s * ty, s * tz


@numba.njit(cache=True, fastmath=False)
def rotate_quat(
    q0: float, q1: float, q2: float, q3: float, thx: float, thy: float, thz: float
) -> tuple:
    """Orientation after a lab-frame rotation by theta [rad]: normalise(dq(theta) q).

    Args: q (w, x, y, z) unit quaternion (body -> lab); theta angular displacement.
    Returns: 4 floats, the new unit quaternion.  theta = 0 returns q unchanged.
    Renormalisation is one Newton step for 1/|p|, (3 - |p|^2)/2, exact to
    rounding when |p|^2 = 1 + d with d ~ 1e-16 (the case here: q and dq are
    unit), and quadratically convergent over steps from a slightly off q.
    """
    if thx == 0.0 and thy == 0.0 and thz == 0.0:
        return q0, q1, q2, q3
    d0, d1, d2, d3 = quat_from_rotvec(thx, thy, thz)
    p0, p1, p2, p3 = quat_mul(d0, d1, d2, d3, q0, q1, q2, q3)
    inv = 0.5 * (3.0 - (p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3))
    return p0 * inv, p1 * inv, p2 * inv, p3 * inv


@numba.njit(cache=True, fastmath=False)
def quat_rotate_vector(
    q0: float, q1: float, q2: float, q3: float, vx: float, vy: float, vz: float
) -> tuple:
    """The vector q v q* (body-frame v to lab frame) for a unit quaternion q; 3 floats.

    Uses v' = v + 2 q0 (u x v) + 2 u x (u x v), u = (q1, q2, q3).
    """
    cx = q2 * vz - q3 * vy
    cy = q3 * vx - q1 * vz
    cz = q1 * vy - q2 * vx
    return (
        vx + 2.0 * (q0 * cx + q2 * cz - q3 * cy),
        vy + 2.0 * (q0 * cy + q3 * cx - q1 * cz),
        vz + 2.0 * (q0 * cz + q1 * cy - q2 * cx),
    )


# ----------------------------------------------------------------------------------------------
# one particle, one step
# ----------------------------------------------------------------------------------------------


@numba.njit(cache=True, fastmath=False)
def _ou_draws(s, c):
    """Normals for one 3-vector step: (z1x, z1y, z1z, z2x, z2y, z2z, s'); only those needed.

    Two per component if the velocity is noisy (s_vr or s_vv != 0), one if only
    the displacement is (overdamped), none if deterministic (kT = 0, tracer).
    """
    # (a new name for the state: s may arrive typed int64 from Python, see rng.uniform_s)
    if c[3] != 0.0 or c[4] != 0.0:
        a0, w = normal_s(s)
        a1, w = normal_s(w)
        a2, w = normal_s(w)
        b0, w = normal_s(w)
        b1, w = normal_s(w)
        b2, w = normal_s(w)
        return a0, a1, a2, b0, b1, b2, w
    if c[2] != 0.0:
        a0, w = normal_s(s)
        a1, w = normal_s(w)
        a2, w = normal_s(w)
        return a0, a1, a2, 0.0, 0.0, 0.0, w
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, np.uint64(s)


@numba.njit(cache=True, fastmath=False)
def step_translation(
    s: np.uint64,
    dt: float,
    rx: float,
    ry: float,
    rz: float,
    vx: float,
    vy: float,
    vz: float,
    ux: float,
    uy: float,
    uz: float,
    fx: float,
    fy: float,
    fz: float,
    mob: float,
    c: tuple,
) -> tuple:
    """Translational step of one particle: returns (rx', ry', rz', vx', vy', vz', s').

    Args:
        s: the particle's random-stream state (uint64, ``rng[i]``); the
            advanced state is returned last.
        dt: step [s]; r [m], v [m/s]: current centre and velocity.
        u: fluid velocity at r [m/s] (Faxen-corrected U + a^2 lap U / 6).
        f: non-hydrodynamic force [N] (gravity - buoyancy, ...), constant over dt.
        mob: translational mobility 1 / beta = 1 / (6 pi mu a) [s/kg].
        c: (e1, f1, s_rr, s_vr, s_vv) from ``coefficients`` (precomputed).
    The drift w = u + f mob is held fixed over the step (exact if it is constant).
    """
    z1x, z1y, z1z, z2x, z2y, z2z, s_new = _ou_draws(s, c)
    e1, f1, s_rr, s_vr, s_vv = c
    wx = ux + fx * mob
    wy = uy + fy * mob
    wz = uz + fz * mob
    dx = vx - wx
    dy = vy - wy
    dz = vz - wz
    return (
        rx + wx * dt + dx * f1 + s_rr * z1x,
        ry + wy * dt + dy * f1 + s_rr * z1y,
        rz + wz * dt + dz * f1 + s_rr * z1z,
        wx + dx * e1 + s_vr * z1x + s_vv * z2x,
        wy + dy * e1 + s_vr * z1y + s_vv * z2y,
        wz + dz * e1 + s_vr * z1z + s_vv * z2z,
        s_new,
    )


@numba.njit(cache=True, fastmath=False)
def step_rotation(
    s: np.uint64,
    dt: float,
    ox: float,
    oy: float,
    oz: float,
    Wx: float,
    Wy: float,
    Wz: float,
    tx: float,
    ty: float,
    tz: float,
    mob_r: float,
    c: tuple,
) -> tuple:
    """Rotational step of one particle: returns (thx, thy, thz, ox', oy', oz', s').

    Args:
        s: random-stream state (uint64); the advanced state is returned last.
        dt: step [s]; o: angular velocity omega [rad/s].
        W: fluid angular velocity Omega = curl(U) / 2 at the centre [rad/s].
        t: non-hydrodynamic torque [N m]; mob_r = 1 / (8 pi mu a^3) [1/(N m s)].
        c: rotational (e1, f1, s_rr, s_vr, s_vv) for tau_r = I mob_r, kT / I.
    Returns the lab-frame angular displacement theta [rad] over the step (apply
    it with ``rotate_quat``) and the new omega.
    """
    return step_translation(
        s, dt, 0.0, 0.0, 0.0, ox, oy, oz, Wx, Wy, Wz, tx, ty, tz, mob_r, c
    )


@numba.njit(cache=True, fastmath=False)
def step_free(
    s: np.uint64,
    dt: float,
    rx: float,
    ry: float,
    rz: float,
    vx: float,
    vy: float,
    vz: float,
    ox: float,
    oy: float,
    oz: float,
    q0: float,
    q1: float,
    q2: float,
    q3: float,
    ux: float,
    uy: float,
    uz: float,
    Wx: float,
    Wy: float,
    Wz: float,
    fx: float,
    fy: float,
    fz: float,
    tx: float,
    ty: float,
    tz: float,
    mob: float,
    mob_r: float,
    ct: tuple,
    cr: tuple,
) -> tuple:
    """One step of one free particle (no walls, no collisions) in a local flow.

    Args:
        s: the particle's random-stream state (uint64): load ``s = rng[i]``
            before the particle's time loop and store the returned one back
            (from Python pass ``np.uint64(s)``: numba types a bare int by value).
        dt: time step [s].
        r, v, o, q: centre [m], velocity [m/s], angular velocity [rad/s],
            orientation quaternion (w, x, y, z).
        u: fluid velocity at r, Faxen-corrected [m/s]; W: fluid angular
            velocity Omega [rad/s].
        f, t: non-hydrodynamic force [N] and torque [N m] (held over dt).
        mob, mob_r: 1/beta = 1/(6 pi mu a) [s/kg] and 1/beta_r = 1/(8 pi mu a^3).
        ct, cr: translational and rotational (e1, f1, s_rr, s_vr, s_vv), e.g. a
            row of ``coefficient_table`` (tau = m mob, kT/m; tau_r = I mob_r, kT/I).

    Returns:
        14 values (rx, ry, rz, vx, vy, vz, ox, oy, oz, q0, q1, q2, q3, s'):
        the new state and the advanced random state.

    Draws 6 normals per 3-vector for exact OU, 3 for overdamped, 0 if
    deterministic, translation first.  The orientation update uses the
    step's angular displacement as one rotation vector, exact while omega
    keeps its direction over the step; for rotational diffusion it makes the
    decay rate of <cos theta> too small by about D_r dt / 6 (relative).
    """
    nrx, nry, nrz, nvx, nvy, nvz, s1 = step_translation(
        s, dt, rx, ry, rz, vx, vy, vz, ux, uy, uz, fx, fy, fz, mob, ct
    )
    thx, thy, thz, nox, noy, noz, s2 = step_rotation(
        s1, dt, ox, oy, oz, Wx, Wy, Wz, tx, ty, tz, mob_r, cr
    )
    n0, n1, n2, n3 = rotate_quat(q0, q1, q2, q3, thx, thy, thz)
    return nrx, nry, nrz, nvx, nvy, nvz, nox, noy, noz, n0, n1, n2, n3, s2


# ----------------------------------------------------------------------------------------------
# N particles in an analytic linear flow (tests, examples)
# ----------------------------------------------------------------------------------------------


@numba.njit(cache=True, fastmath=False, parallel=True)
def _simulate_linear(
    r, v, om, q, th, rng, dt, n_steps, rec_every, U0, G, F, T, mob, mob_r, ct, cr,
    r_out, v_out, om_out, q_out, th_out,
):
    n = r.shape[0]
    Wx = 0.5 * (G[2, 1] - G[1, 2])
    Wy = 0.5 * (G[0, 2] - G[2, 0])
    Wz = 0.5 * (G[1, 0] - G[0, 1])
    for k in prange(n):
        rx, ry, rz = r[k, 0], r[k, 1], r[k, 2]
        vx, vy, vz = v[k, 0], v[k, 1], v[k, 2]
        ox, oy, oz = om[k, 0], om[k, 1], om[k, 2]
        q0, q1, q2, q3 = q[k, 0], q[k, 1], q[k, 2], q[k, 3]
        ax, ay, az = th[k, 0], th[k, 1], th[k, 2]
        c_t = (ct[k, 0], ct[k, 1], ct[k, 2], ct[k, 3], ct[k, 4])
        c_r = (cr[k, 0], cr[k, 1], cr[k, 2], cr[k, 3], cr[k, 4])
        st = rng[k]
        for s in range(n_steps):
            ux = U0[0] + G[0, 0] * rx + G[0, 1] * ry + G[0, 2] * rz
            uy = U0[1] + G[1, 0] * rx + G[1, 1] * ry + G[1, 2] * rz
            uz = U0[2] + G[2, 0] * rx + G[2, 1] * ry + G[2, 2] * rz
            rx, ry, rz, vx, vy, vz, st = step_translation(
                st, dt, rx, ry, rz, vx, vy, vz, ux, uy, uz,
                F[k, 0], F[k, 1], F[k, 2], mob[k], c_t,
            )
            thx, thy, thz, ox, oy, oz, st = step_rotation(
                st, dt, ox, oy, oz, Wx, Wy, Wz, T[k, 0], T[k, 1], T[k, 2], mob_r[k], c_r
            )
            q0, q1, q2, q3 = rotate_quat(q0, q1, q2, q3, thx, thy, thz)
            ax += thx
            ay += thy
            az += thz
            if (s + 1) % rec_every == 0:
                j = (s + 1) // rec_every
                r_out[j, k, 0], r_out[j, k, 1], r_out[j, k, 2] = rx, ry, rz
                v_out[j, k, 0], v_out[j, k, 1], v_out[j, k, 2] = vx, vy, vz
                om_out[j, k, 0], om_out[j, k, 1], om_out[j, k, 2] = ox, oy, oz
                q_out[j, k, 0], q_out[j, k, 1], q_out[j, k, 2], q_out[j, k, 3] = q0, q1, q2, q3
                th_out[j, k, 0], th_out[j, k, 1], th_out[j, k, 2] = ax, ay, az
        rng[k] = st


def simulate_free(
    r0: np.ndarray,
    a: np.ndarray,
    m: np.ndarray,
    inertia: np.ndarray,
    mu: float,
    kT: float,
    dt: float,
    n_steps: int,
    v0: np.ndarray | None = None,
    omega0: np.ndarray | None = None,
    q0: np.ndarray | None = None,
    U0: np.ndarray | None = None,
    G: np.ndarray | None = None,
    F: np.ndarray | None = None,
    T: np.ndarray | None = None,
    scheme: str = "auto",
    seed: int = 0,
    record_every: int = 1,
    ids: np.ndarray | None = None,
) -> dict:
    """Free spheres in the linear flow u_f = U0 + G r, Omega = curl(u_f)/2 (tests, examples).

    Stokes self-resistance beta = 6 pi mu a, beta_r = 8 pi mu a^3; no walls, no
    interactions; F, T are constant.  Translation and rotation each get their
    own scheme from ``choose_scheme(dt, tau, scheme)`` and ``(dt, tau_r, ...)``.
    Particles run in parallel (prange), each with its own stream: results do
    not depend on the thread count.  The exact scheme holds w = u_f(r) + F/beta
    fixed over a step, so it is exact in a uniform flow (G = 0) and first order
    in dt |G| otherwise.

    Args:
        r0: (N, 3) initial centres [m].  a, m, inertia: (N,) or scalar radius [m],
            mass [kg], moment of inertia [kg m^2].
        mu: viscosity [Pa s]; kT: thermal energy [J] (0: deterministic).
        dt: step [s]; n_steps: number of steps; record_every: record stride.
        v0, omega0: (N, 3) initial velocities [m/s, rad/s] (zero if omitted).
        q0: (N, 4) initial quaternions (identity if omitted).
        U0: (3,) [m/s]; G: (3, 3) velocity gradient G[i, j] = d u_i / d x_j [1/s].
        F, T: (3,) or (N, 3) force [N] and torque [N m].
        scheme: 'auto' | 'exact' | 'overdamped' | 'tracer'.
        seed: seeds ``rng.seed_streams(seed, ids)``; ids default to arange(N).

    Returns:
        dict with 't' (R,) [s] and 'r', 'v', 'omega', 'theta' (R, N, 3), 'q'
        (R, N, 4) at t = 0, record_every dt, ... (R = n_steps // record_every + 1);
        'theta' is the accumulated lab-frame angular displacement [rad];
        'scheme_t', 'scheme_r': (N,) int8 schemes used.
    """
    r0 = np.ascontiguousarray(r0, dtype=np.float64).reshape(-1, 3)
    n = r0.shape[0]
    if int(n_steps) < 0 or int(record_every) < 1:
        raise ValueError(f"need n_steps >= 0 and record_every >= 1; got {n_steps}, {record_every}")
    a_ = _as_positive("a", a, n)
    m_ = _as_positive("m", m, n)
    i_ = _as_positive("inertia", inertia, n)
    mu_ = float(_as_positive("mu", mu))
    kT_ = float(_as_positive("kT", kT, allow_zero=True))
    dt_ = float(_as_positive("dt", dt))

    def vec(x, shape, default=0.0):
        if x is None:
            out = np.full(shape, default)
        else:
            out = np.array(np.broadcast_to(np.asarray(x, dtype=np.float64), shape))
        return np.ascontiguousarray(out)

    v = vec(v0, (n, 3))
    om = vec(omega0, (n, 3))
    q = vec(q0, (n, 4))
    if q0 is None:
        q[:, 0] = 1.0
    U0_ = vec(U0, (3,))
    G_ = vec(G, (3, 3))
    F_ = vec(F, (n, 3))
    T_ = vec(T, (n, 3))
    mob = 1.0 / (6.0 * np.pi * mu_ * a_)
    mob_r = 1.0 / (8.0 * np.pi * mu_ * a_**3)
    tau = m_ * mob
    tau_r = i_ * mob_r
    sch_t = choose_scheme(dt_, tau, scheme)
    sch_r = choose_scheme(dt_, tau_r, scheme)
    ct = coefficient_table(sch_t, dt_, tau, kT_ / m_)
    cr = coefficient_table(sch_r, dt_, tau_r, kT_ / i_)
    rng = seed_streams(seed, np.arange(n) if ids is None else np.asarray(ids))
    n_rec = int(n_steps) // int(record_every) + 1
    r_out = np.empty((n_rec, n, 3))
    v_out = np.empty((n_rec, n, 3))
    om_out = np.empty((n_rec, n, 3))
    q_out = np.empty((n_rec, n, 4))
    th_out = np.empty((n_rec, n, 3))
    th = np.zeros((n, 3))
    r_out[0], v_out[0], om_out[0], q_out[0], th_out[0] = r0, v, om, q, th
    _simulate_linear(
        r0.copy(), v, om, q, th, rng, dt_, int(n_steps), int(record_every), U0_, G_, F_, T_,
        mob, mob_r, ct, cr, r_out, v_out, om_out, q_out, th_out,
    )
    return {
        "t": dt_ * record_every * np.arange(n_rec),
        "r": r_out,
        "v": v_out,
        "omega": om_out,
        "q": q_out,
        "theta": th_out,
        "scheme_t": sch_t,
        "scheme_r": sch_r,
    }
