"""Self mobility of a sphere near a plane wall, relative to its free-space value.

h is the distance of the centre from the wall [m], a the radius [m], delta = h - a the
gap, eps = delta / a.  Each function returns (f, df/dh): f the ratio of the hindered
to the free mobility (1 for h -> infinity, 0 or a finite limit at contact), df/dh [1/m].
They are ``numba.njit`` scalar functions so that per-particle kernels can call them.

- normal translation: Bevan & Prieve (J. Chem. Phys. 113, 1228, 2000, Eq. 15), a smooth
  rational fit to Brenner's exact series (Chem. Eng. Sci. 16, 242, 1961), within 0.7 % of
  it at every gap (tested); ``normal_brenner`` is the exact series itself.
- parallel translation (torque-free) and rotation about an axis parallel to the wall
  (force-free): far from the wall the method-of-reflections series (Faxen for
  translation, f = 1 - 9/16 x + 1/8 x^3 - 45/256 x^4 - 1/16 x^5, x = a/h; rotation
  f = 1 - 5/16 x^3, Goldman, Cox & Brenner, Chem. Eng. Sci. 22, 637, 1967); near the
  wall the lubrication asymptotics of Goldman, Cox & Brenner (1967) for the resistance,
      f_tt = 8/15 L + 0.9588, f_tr = 2/15 L + 0.2526, f_rr = 2/5 L + 0.3817,
      L = ln(1/eps), in units 6 pi mu a, 6 pi mu a^2 and 8 pi mu a^3,
  inverted for the torque-free (force-free) mobility, f = 1 / (f_tt - 3/4 f_tr^2 / f_rr)
  (rotation: f = 1 / (f_rr - 3/4 f_tr^2 / f_tt)).  The two are blended by a C^2
  smoothstep in ln(eps) over eps_c / 3 < eps < 3 eps_c around the gap eps_c where they
  cross (eps_c = 0.0164 translation, 0.0668 rotation), so that f and df/dh are smooth;
  outside that band each form is used alone (far particles cost a polynomial only).
- rotation about the wall normal: Jeffery's exact series (Proc. London Math. Soc. 14,
  327, 1915), 1/f = sinh^3(alpha) sum_{k>=1} csch^3(k alpha), cosh(alpha) = h/a, summed
  by the Chebyshev recurrence of sinh(k alpha) / sinh(alpha).

- translation-rotation coupling (a sphere pushed parallel to the wall rotates, in the
  sense of rolling on it; a sphere turned about an axis parallel to the wall moves as if
  rolling): the coupling mobility mu_rt = g / (6 pi mu a^2), omega = mu_rt n x F and
  u = mu_rt T x n (the mobility stays symmetric).  Far from the wall g = 3/32 x^4, the
  leading method-of-reflections term (Goldman, Cox & Brenner 1967; Swan & Brady, Phys.
  Fluids 19, 113306, 2007); near it the same lubrication resistances inverted,
  g = 3/4 f_tr / (f_tt f_rr - 3/4 f_tr^2), blended around their crossing gap
  (eps_c = 0.00889) as above.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

# contact clamp: gaps below EPS_MIN * a are evaluated at EPS_MIN * a
EPS_MIN = 1e-6
# half-width (as a factor) of the blending band around the crossing gap
BLEND = 3.0
# gaps eps where the far-field and lubrication forms are equal (root of their difference)
_EPS_C_PAR = 0.016438
_EPS_C_ROT = 0.066806
_EPS_C_CPL = 0.0088924


@nb.njit(cache=True)
def normal_brenner(h: float, a: float) -> float:
    """Brenner's (1961) exact normal mobility ratio 1/lambda for a sphere of radius a [m]
    with its centre at h > a [m] from a plane wall, summed to a relative 1e-14."""
    alpha = math.acosh(h / a)
    s = 0.0
    for n in range(1, 10_000_000):
        num = 2.0 * math.sinh((2 * n + 1) * alpha) + (2 * n + 1) * math.sinh(2.0 * alpha)
        den = 4.0 * math.sinh((n + 0.5) * alpha) ** 2 - (2 * n + 1) ** 2 * math.sinh(alpha) ** 2
        t = n * (n + 1) / ((2.0 * n - 1.0) * (2.0 * n + 3.0)) * (num / den - 1.0)
        s += t
        if n > 3 and abs(t) < 1e-14 * abs(s):
            break
        if (2 * n + 1) * alpha > 700.0:
            break
    return 1.0 / (4.0 / 3.0 * math.sinh(alpha) * s)


@nb.njit(cache=True, inline="always")
def normal_mobility(h: float, a: float) -> tuple:
    """(f, df/dh) for translation normal to the wall: Bevan & Prieve (2000)
    f = (6 d^2 + 2 a d) / (6 d^2 + 9 a d + 2 a^2), d = h - a."""
    if not h < math.inf:
        return 1.0, 0.0
    d = max(h - a, EPS_MIN * a)
    num = 6.0 * d * d + 2.0 * a * d
    den = 6.0 * d * d + 9.0 * a * d + 2.0 * a * a
    dnum = 12.0 * d + 2.0 * a
    dden = 12.0 * d + 9.0 * a
    return num / den, (dnum * den - num * dden) / (den * den)


@nb.njit(cache=True, inline="always")
def _lubrication(eps: float) -> tuple:
    """(f_tt, f_tr, f_rr) of Goldman, Cox & Brenner (1967) and their d/d eps."""
    lg = -math.log(eps)
    dl = -1.0 / eps
    return (
        8.0 / 15.0 * lg + 0.9588,
        2.0 / 15.0 * lg + 0.2526,
        2.0 / 5.0 * lg + 0.3817,
        8.0 / 15.0 * dl,
        2.0 / 15.0 * dl,
        2.0 / 5.0 * dl,
    )


@nb.njit(cache=True, inline="always")
def _weight(eps, eps_c):
    """Lubrication weight w and dw/d eps: 1 below eps_c / BLEND, 0 above eps_c * BLEND,
    a C^2 smoothstep in ln(eps) between."""
    if eps <= eps_c / BLEND:
        return 1.0, 0.0
    if eps >= eps_c * BLEND:
        return 0.0, 0.0
    x = 0.5 * (math.log(eps / eps_c) / math.log(BLEND) + 1.0)
    w = 1.0 - x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)
    dwdx = -30.0 * x * x * (1.0 - x) * (1.0 - x)
    return w, dwdx * 0.5 / (math.log(BLEND) * eps)


@nb.njit(cache=True, inline="always")
def _blend(eps, w, dw, f_far, df_far, f_near, df_near):
    """w f_near + (1 - w) f_far and its derivative in eps."""
    f = w * f_near + (1.0 - w) * f_far
    df = w * df_near + (1.0 - w) * df_far + dw * (f_near - f_far)
    return f, df


@nb.njit(cache=True, inline="always")
def parallel_far(h: float, a: float) -> tuple:
    """(f, df/dh) of Faxen's series for translation parallel to the wall."""
    x = a / h
    x2 = x * x
    f = 1.0 - 9.0 / 16.0 * x + x2 * x * (1.0 / 8.0 - 45.0 / 256.0 * x - x2 / 16.0)
    dfdx = -9.0 / 16.0 + x2 * (3.0 / 8.0 - 45.0 / 64.0 * x - 5.0 * x2 / 16.0)
    return f, dfdx * (-x / h)


@nb.njit(cache=True, inline="always")
def parallel_near(eps: float) -> tuple:
    """(f, df/d eps) of the torque-free lubrication asymptote for parallel translation."""
    ftt, ftr, frr, dtt, dtr, drr = _lubrication(eps)
    g = ftt - 0.75 * ftr * ftr / frr
    dg = dtt - 0.75 * (2.0 * ftr * dtr * frr - ftr * ftr * drr) / (frr * frr)
    return 1.0 / g, -dg / (g * g)


@nb.njit(cache=True, inline="always")
def rotation_parallel_far(h: float, a: float) -> tuple:
    """(f, df/dh) of the far-field rotation about an axis parallel to the wall."""
    x = a / h
    x3 = x * x * x
    return 1.0 - 5.0 / 16.0 * x3, 15.0 / 16.0 * x3 / h


@nb.njit(cache=True, inline="always")
def rotation_parallel_near(eps: float) -> tuple:
    """(f, df/d eps) of the force-free lubrication asymptote for rotation about an axis
    parallel to the wall."""
    ftt, ftr, frr, dtt, dtr, drr = _lubrication(eps)
    g = frr - 0.75 * ftr * ftr / ftt
    dg = drr - 0.75 * (2.0 * ftr * dtr * ftt - ftr * ftr * dtt) / (ftt * ftt)
    return 1.0 / g, -dg / (g * g)


@nb.njit(cache=True, inline="always")
def parallel_mobility(h: float, a: float) -> tuple:
    """(f, df/dh) for translation parallel to the wall (torque-free), all gaps."""
    if not h < math.inf:
        return 1.0, 0.0
    eps = max(h / a - 1.0, EPS_MIN)
    w, dw = _weight(eps, _EPS_C_PAR)
    if w == 0.0:
        return parallel_far(h, a)
    f_far, df_far = parallel_far(a * (1.0 + eps), a)
    if w == 1.0:
        f_near, df_near = parallel_near(eps)
        return f_near, df_near / a
    f_near, df_near = parallel_near(eps)
    f, df = _blend(eps, w, dw, f_far, df_far * a, f_near, df_near)
    return f, df / a


@nb.njit(cache=True, inline="always")
def rotation_parallel(h: float, a: float) -> tuple:
    """(f, df/dh) for rotation about an axis parallel to the wall (force-free)."""
    if not h < math.inf:
        return 1.0, 0.0
    eps = max(h / a - 1.0, EPS_MIN)
    w, dw = _weight(eps, _EPS_C_ROT)
    if w == 0.0:
        return rotation_parallel_far(h, a)
    f_far, df_far = rotation_parallel_far(a * (1.0 + eps), a)
    if w == 1.0:
        f_near, df_near = rotation_parallel_near(eps)
        return f_near, df_near / a
    f_near, df_near = rotation_parallel_near(eps)
    f, df = _blend(eps, w, dw, f_far, df_far * a, f_near, df_near)
    return f, df / a


@nb.njit(cache=True, inline="always")
def coupling_far(h: float, a: float) -> tuple:
    """(g, dg/dh) of the far-field coupling g = 3/32 (a/h)^4."""
    x = a / h
    x4 = x * x * x * x
    return 3.0 / 32.0 * x4, -12.0 / 32.0 * x4 / h


@nb.njit(cache=True, inline="always")
def coupling_near(eps: float) -> tuple:
    """(g, dg/d eps) of the lubrication coupling g = 3/4 f_tr / (f_tt f_rr - 3/4 f_tr^2)."""
    ftt, ftr, frr, dtt, dtr, drr = _lubrication(eps)
    den = ftt * frr - 0.75 * ftr * ftr
    dden = dtt * frr + ftt * drr - 1.5 * ftr * dtr
    return 0.75 * ftr / den, 0.75 * (dtr * den - ftr * dden) / (den * den)


@nb.njit(cache=True, inline="always")
def coupling_mobility(h: float, a: float) -> tuple:
    """(g, dg/dh): the translation-rotation coupling mobility times 6 pi mu a^2 (module
    docstring), all gaps; 0 for h = inf."""
    if not h < math.inf:
        return 0.0, 0.0
    eps = max(h / a - 1.0, EPS_MIN)
    w, dw = _weight(eps, _EPS_C_CPL)
    if w == 0.0:
        return coupling_far(h, a)
    f_far, df_far = coupling_far(a * (1.0 + eps), a)
    f_near, df_near = coupling_near(eps)
    if w == 1.0:
        return f_near, df_near / a
    f, df = _blend(eps, w, dw, f_far, df_far * a, f_near, df_near)
    return f, df / a


@nb.njit(cache=True, inline="always")
def rotation_normal(h: float, a: float) -> tuple:
    """(f, df/dh) for rotation about the wall normal: Jeffery's (1915) exact series
    1/f = sum_{k>=1} (sinh alpha / sinh k alpha)^3, cosh alpha = c = h/a, summed as
    sum_k U_{k-1}(c)^-3 with the Chebyshev polynomials of the second kind (sinh k alpha /
    sinh alpha = U_{k-1}(cosh alpha): U_0 = 1, U_1 = 2c, U_{k+1} = 2c U_k - U_{k-1}),
    so that no hyperbolic function is evaluated (112 -> 10 ns far from the wall).  Summed
    until a term is below 1e-13 of the sum: a few terms far from the wall; at contact,
    where the terms fall as k^-3, ~2e4 of them and a truncation of ~1e-10 relative."""
    if not h < math.inf:
        return 1.0, 0.0
    c = max(h / a, 1.0 + EPS_MIN)
    s = 1.0          # k = 1: U_0 = 1
    ds = 0.0         # d s / d c
    u_prev, u = 1.0, 2.0 * c       # U_{k-2}, U_{k-1} for k = 2
    du_prev, du = 0.0, 2.0         # their d/dc
    for _k in range(2, 10_000_000):
        iu = 1.0 / u
        t = iu * iu * iu
        s += t
        ds -= 3.0 * t * iu * du
        if t < 1e-13 * s:
            break
        u_prev, u, du_prev, du = u, 2.0 * c * u - u_prev, du, 2.0 * u + 2.0 * c * du - du_prev
    # f = 1 / s; dc/dh = 1 / a
    return 1.0 / s, -ds / (s * s) / a


@nb.njit(cache=True, inline="always")
def wall_factor_row(h: float, a: float) -> tuple:
    """The wall factors of one sphere of radius a [m] with its centre at h [m] from the
    wall (np.inf: no wall): (f_normal, df_normal/dh [1/m], f_parallel, f_rot_parallel,
    f_rot_normal, g), as ``wall_factors``."""
    fn, dfn = normal_mobility(h, a)
    return (fn, dfn, parallel_mobility(h, a)[0], rotation_parallel(h, a)[0],
            rotation_normal(h, a)[0], coupling_mobility(h, a)[0])


@nb.njit(cache=True)
def wall_factors(a, h):
    """Per-particle wall factors for radii a (N,) [m] and centre-wall distances h (N,) [m]
    (np.inf: no wall).  Returns (N, 6): f_normal, df_normal/dh [1/m], f_parallel,
    f_rot_parallel, f_rot_normal (translation normal / parallel to the wall, rotation
    about an axis parallel to it / about its normal), g the translation-rotation
    coupling (``coupling_mobility``)."""
    n = a.shape[0]
    out = np.empty((n, 6))
    for i in range(n):
        row = wall_factor_row(h[i], a[i])
        for k in range(6):
            out[i, k] = row[k]
    return out


@nb.njit(cache=True, inline="always")
def _project(n0, n1, n2, f_par, f_nor, x0, x1, x2):
    """(f_par (I - n n) + f_nor n n) . x for the unit normal n."""
    c = (f_nor - f_par) * (n0 * x0 + n1 * x1 + n2 * x2)
    return f_par * x0 + c * n0, f_par * x1 + c * n1, f_par * x2 + c * n2


@nb.njit(cache=True, inline="always")
def hindered_self_step(mt0: float, mr0: float, a: float, h: float, nrm: tuple,
                       force: tuple, torque: tuple, u: tuple, omega: tuple, kT: float,
                       xi: tuple, dt: float) -> tuple:
    """One overdamped step of one sphere with its wall-hindered self mobility (no
    interactions; ``physics.hydro.step``): the one implementation, called by
    ``step.overdamped_step`` for each sphere and by the step kernel of the fused driver.

    mt0 = 1 / (6 pi mu a) [s/kg], mr0 = 1 / (8 pi mu a^3) the free mobilities, a [m],
    h the centre-wall distance [m] (np.inf: no wall, free mobility), nrm the unit normal
    of the wall into the fluid (3-tuple), force [N], torque [N m], u [m/s], omega [rad/s]
    (3-tuples: the non-hydrodynamic force and torque, the ambient flow and its Omega),
    kT [J], xi the 6 standard normals (translation, then rotation), dt [s].

    The mobility in the wall frame: mu_t (f_p (I - n n) + f_n n n) and mu_r likewise
    (``wall_factor_row``), the coupling c = mu_t g / a (u += c T x n, w += c n x F), the
    drift kT mu_t df_n/dh n, the noise sqrt(2 kT dt) B xi with B the Cholesky factor of
    each tangential (translation, rolling rotation) 2 x 2 block.  Returns (velocity,
    angular velocity, displacement [m], rotation vector [rad]) as 3-tuples, the first two
    the deterministic parts (U + M F + kT div M, Omega + M T)."""
    n0, n1, n2 = nrm
    fn, dfn, fp, frp, frn, g = wall_factor_row(h, a)
    kmt = kT * mt0 * dfn
    drift = (kmt * n0, kmt * n1, kmt * n2)
    amp = math.sqrt(2.0 * kT * dt)
    fx, fy, fz = force
    tx, ty, tz = torque
    v = _project(n0, n1, n2, mt0 * fp, mt0 * fn, fx, fy, fz)
    w = _project(n0, n1, n2, mr0 * frp, mr0 * frn, tx, ty, tz)
    bv = _project(n0, n1, n2, math.sqrt(mt0 * fp), math.sqrt(mt0 * fn), xi[0], xi[1], xi[2])
    c = mt0 * g / a  # coupling mobility g / (6 pi mu a^2)
    if c == 0.0:
        bw = _project(n0, n1, n2, math.sqrt(mr0 * frp), math.sqrt(mr0 * frn), xi[3], xi[4],
                      xi[5])
    else:
        # u += c T x n, w += c n x F; the noise by the Cholesky factor of each
        # tangential (translation, rolling rotation) 2 x 2 block
        v = (v[0] + c * (ty * n2 - tz * n1), v[1] + c * (tz * n0 - tx * n2),
             v[2] + c * (tx * n1 - ty * n0))
        w = (w[0] + c * (n1 * fz - n2 * fy), w[1] + c * (n2 * fx - n0 * fz),
             w[2] + c * (n0 * fy - n1 * fx))
        at = mt0 * fp
        l21 = c / math.sqrt(at)
        l22 = math.sqrt(max(mr0 * frp - c * c / at, 0.0))
        bw = _project(n0, n1, n2, l22, math.sqrt(mr0 * frn), xi[3], xi[4], xi[5])
        x0, x1, x2 = xi[0], xi[1], xi[2]
        bw = (bw[0] + l21 * (n1 * x2 - n2 * x1), bw[1] + l21 * (n2 * x0 - n0 * x2),
              bw[2] + l21 * (n0 * x1 - n1 * x0))
    vel = (u[0] + v[0] + drift[0], u[1] + v[1] + drift[1], u[2] + v[2] + drift[2])
    ang = (omega[0] + w[0], omega[1] + w[1], omega[2] + w[2])
    disp = (vel[0] * dt + amp * bv[0], vel[1] * dt + amp * bv[1], vel[2] * dt + amp * bv[2])
    rot = (ang[0] * dt + amp * bw[0], ang[1] * dt + amp * bw[1], ang[2] * dt + amp * bw[2])
    return vel, ang, disp, rot
