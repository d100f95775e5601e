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
  327, 1915), 1/f = sinh^3(alpha) sum_{k>=1} csch^3(k alpha), cosh(alpha) = h/a.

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


@nb.njit(cache=True)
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


@nb.njit(cache=True)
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


@nb.njit(cache=True)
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


@nb.njit(cache=True)
def _blend(eps, w, dw, f_far, df_far, f_near, df_near):
    """w f_near + (1 - w) f_far and its derivative in eps."""
    f = w * f_near + (1.0 - w) * f_far
    df = w * df_near + (1.0 - w) * df_far + dw * (f_near - f_far)
    return f, df


@nb.njit(cache=True)
def parallel_far(h: float, a: float) -> tuple:
    """(f, df/dh) of Faxen's series for translation parallel to the wall."""
    x = a / h
    x2 = x * x
    f = 1.0 - 9.0 / 16.0 * x + x2 * x * (1.0 / 8.0 - 45.0 / 256.0 * x - x2 / 16.0)
    dfdx = -9.0 / 16.0 + x2 * (3.0 / 8.0 - 45.0 / 64.0 * x - 5.0 * x2 / 16.0)
    return f, dfdx * (-x / h)


@nb.njit(cache=True)
def parallel_near(eps: float) -> tuple:
    """(f, df/d eps) of the torque-free lubrication asymptote for parallel translation."""
    ftt, ftr, frr, dtt, dtr, drr = _lubrication(eps)
    g = ftt - 0.75 * ftr * ftr / frr
    dg = dtt - 0.75 * (2.0 * ftr * dtr * frr - ftr * ftr * drr) / (frr * frr)
    return 1.0 / g, -dg / (g * g)


@nb.njit(cache=True)
def rotation_parallel_far(h: float, a: float) -> tuple:
    """(f, df/dh) of the far-field rotation about an axis parallel to the wall."""
    x = a / h
    x3 = x * x * x
    return 1.0 - 5.0 / 16.0 * x3, 15.0 / 16.0 * x3 / h


@nb.njit(cache=True)
def rotation_parallel_near(eps: float) -> tuple:
    """(f, df/d eps) of the force-free lubrication asymptote for rotation about an axis
    parallel to the wall."""
    ftt, ftr, frr, dtt, dtr, drr = _lubrication(eps)
    g = frr - 0.75 * ftr * ftr / ftt
    dg = drr - 0.75 * (2.0 * ftr * dtr * ftt - ftr * ftr * dtt) / (ftt * ftt)
    return 1.0 / g, -dg / (g * g)


@nb.njit(cache=True)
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


@nb.njit(cache=True)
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


@nb.njit(cache=True)
def coupling_far(h: float, a: float) -> tuple:
    """(g, dg/dh) of the far-field coupling g = 3/32 (a/h)^4."""
    x = a / h
    x4 = x * x * x * x
    return 3.0 / 32.0 * x4, -12.0 / 32.0 * x4 / h


@nb.njit(cache=True)
def coupling_near(eps: float) -> tuple:
    """(g, dg/d eps) of the lubrication coupling g = 3/4 f_tr / (f_tt f_rr - 3/4 f_tr^2)."""
    ftt, ftr, frr, dtt, dtr, drr = _lubrication(eps)
    den = ftt * frr - 0.75 * ftr * ftr
    dden = dtt * frr + ftt * drr - 1.5 * ftr * dtr
    return 0.75 * ftr / den, 0.75 * (dtr * den - ftr * dden) / (den * den)


@nb.njit(cache=True)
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


@nb.njit(cache=True)
def rotation_normal(h: float, a: float) -> tuple:
    """(f, df/dh) for rotation about the wall normal: Jeffery's (1915) exact series."""
    if not h < math.inf:
        return 1.0, 0.0
    ha = max(h / a, 1.0 + EPS_MIN)
    alpha = math.acosh(ha)
    sa = math.sinh(alpha)
    ca = math.cosh(alpha)
    s = 0.0
    ds = 0.0
    sk = sa  # sinh(k alpha), cosh(k alpha) by the addition formulas
    ck = ca
    for k in range(1, 10_000_000):
        if k * alpha > 300.0:
            break
        t = (sa / sk) ** 3
        s += t
        ds += 3.0 * (sa / sk) ** 2 * (ca * sk - k * sa * ck) / (sk * sk)
        if t < 1e-13 * s:
            break
        sk, ck = sk * ca + ck * sa, ck * ca + sk * sa
    # f = 1 / s; d alpha / dh = 1 / (a sinh alpha)
    return 1.0 / s, -ds / (s * s) / (a * sa)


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
        fn, dfn = normal_mobility(h[i], a[i])
        out[i, 0] = fn
        out[i, 1] = dfn
        out[i, 2] = parallel_mobility(h[i], a[i])[0]
        out[i, 3] = rotation_parallel(h[i], a[i])[0]
        out[i, 4] = rotation_normal(h[i], a[i])[0]
        out[i, 5] = coupling_mobility(h[i], a[i])[0]
    return out
