"""Schiller-Naumann correction of the Stokes drag at finite particle Reynolds number.

    beta_eff = f(Re_p) beta,   f = 1 + 0.15 Re_p^0.687   (Re_p <= 1000),
                               f = 0.44 Re_p / 24        (Re_p > 1000: C_D = 0.44),
    Re_p = rho_f d |U_f - v| / mu

(Schiller & Naumann 1933; Clift, Grace & Weber 1978, Table 5.2: within ~5 % of the
standard drag curve up to Re_p = 800; the branch above 1000 is Newton's regime, as in
OpenFOAM's ``SchillerNaumann`` drag model).  f = 1.012 at Re_p = 0.1, 1.15 at 1, 1.73 at
10, 4.5 at 100.  beta = 6 pi mu a / Cc (the Cunningham factor, if on, multiplies).

How it enters the engine.  The drag depends on the slip, which changes within a step.
The kernels linearise it about the slip at the start of the step: f is evaluated there
(U_f Faxen-corrected, v the particle velocity; in the overdamped scheme v is the previous
step's drift velocity), beta_eff = f beta is held over the step, and the step's exact
Ornstein-Uhlenbeck coefficients (or the overdamped amplitude) are recomputed for tau_eff
= tau_p / f.  So the update stays unconditionally stable and exact for any dt / tau_p
given beta_eff; the only approximation is the lag of f by one step.  At a terminal or
slip steady state the fixed point is the exact drag balance F = f(Re_p) beta |u_slip|;
the overdamped scheme reaches it by the iteration u_slip <- F / (beta f(Re(u_slip))),
a contraction because d ln f / d ln Re_p < 0.687 < 1.  The Brownian noise follows the
fluctuation-dissipation theorem for beta_eff (kT / m with tau_eff).  The rotational
resistance stays Stokes' 8 pi mu a^3.

References:
    L. Schiller, A. Naumann, Ueber die grundlegenden Berechnungen bei der
        Schwerkraftaufbereitung, Z. Ver. Dtsch. Ing. 77 (1933) 318-320.
    R. Clift, J. R. Grace, M. E. Weber, Bubbles, Drops, and Particles, Academic Press
        (1978), Ch. 5.
"""

from __future__ import annotations

import numba as nb

from ..parts import DragCorrection

RE_NEWTON = 1000.0


@nb.njit(cache=True, inline="always")
def schiller_naumann_factor(rep):
    """f(Re_p) >= 1 (module docstring) for the particle Reynolds number rep >= 0."""
    if rep > RE_NEWTON:
        return 0.44 * rep / 24.0
    if rep <= 0.0:
        return 1.0
    return 1.0 + 0.15 * rep**0.687


@nb.vectorize(["float64(float64)"], cache=True)
def drag_factor(rep):
    """Array form of ``schiller_naumann_factor``: f for Re_p (N,)."""
    return schiller_naumann_factor(rep)


class SchillerNaumann(DragCorrection):
    name = "schillerNaumann"
    help = ("Schiller-Naumann finite-Re drag beta f(Re_p), f = 1 + 0.15 Re_p^0.687 "
            "(Re_p <= 1000; C_D = 0.44 above), linearised at the start of each step")
    per_step = True
    params = ()


__all__ = ["RE_NEWTON", "SchillerNaumann", "drag_factor", "schiller_naumann_factor"]
