"""The rigid-body mobility of an aggregate from its members' grand mobility.

The members of a rigid aggregate move as one body: member i (centre b_i relative to the
body's reference point) has u_i = U + Omega x b_i, w_i = Omega, i.e. the 6m member
velocities are Sigma . (U, Omega) with the (6m x 6) rigid-body matrix

    Sigma_i = [[I, -[b_i]x], [0, I]]          ([b]x v = b x v).

With the members' grand resistance R = M^-1 (M the RPY grand mobility of ``physics.hydro.
rpy``, 6m x 6m), the hydrodynamic force and torque on the body moving with (U, Omega) in
an ambient flow of member velocities u_inf are Sigma^T R (u_inf - Sigma (U, Omega)), so
the body's 6 x 6 resistance is the projection R_rb = Sigma^T R Sigma and its mobility
M_rb = R_rb^-1 (the rigid multiblob method: Swan, Brady et al. 2011; Usabiaga et al.,
J. Chem. Phys. 2016).  For a force-and-torque-free body in the ambient flow linearised
about the reference point, U(x) = U_0 + G (x - x_0),

    (U, Omega) = (U_0, Omega_0) + M_rb Sigma^T R [E b_i + a_i^2/6 lap U; 0]  + M_rb (F, T):

the rigid-body part (U_0, Omega_0) of the flow carries the body, its strain E acts through
the 6 x 9 "shear mobility" K = M_rb Sigma^T R [E b_i; 0] (the source of Jeffery's
tumbling), and the members' Faxen terms through the 6 x 3 L.  These matrices are
constant in the body frame and rotated with the orientation (lab = Q . body . Q^T).

The reference point is the **centre of mobility**, where the translation-rotation
coupling block is symmetric (Harvey & Garcia de la Torre, Macromolecules 13, 960,
1980): there the Brownian drift kT div M of a free body vanishes (the lab-frame
coupling's only orientation derivative is its antisymmetric part), so the Euler-Maruyama
step needs no drift term.  Shifting the reference point by d changes the coupling
linearly, C' = C + M_rr [d]x, which is solved for d.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..physics.hydro.rpy import rpy_mobility
from ..physics.resistance.stokes import rotational_drag, stokes_drag
from .definition import AggregateSet


def cross_matrix(b: np.ndarray) -> np.ndarray:
    """[b]x (..., 3, 3) with [b]x v = b x v, for b (..., 3)."""
    b = np.asarray(b, np.float64)
    z = np.zeros(b.shape[:-1])
    return np.stack([np.stack([z, -b[..., 2], b[..., 1]], -1),
                     np.stack([b[..., 2], z, -b[..., 0]], -1),
                     np.stack([-b[..., 1], b[..., 0], z], -1)], -2)


def rigid_matrix(b: np.ndarray) -> np.ndarray:
    """Sigma (6m, 6): member velocities (u_i, w_i) of a rigid motion (U, Omega) of the
    body, for member offsets b (m, 3) [m] from the reference point."""
    m = b.shape[0]
    s = np.zeros((m, 6, 6))
    s[:, :3, :3] = np.eye(3)
    s[:, 3:, 3:] = np.eye(3)
    s[:, :3, 3:] = -cross_matrix(b)
    return s.reshape(6 * m, 6)


def grand_resistance(b: np.ndarray, a: np.ndarray, mu: float) -> np.ndarray:
    """R = M^-1 (6m, 6m) of the members' RPY grand mobility (offsets b (m, 3) [m], radii
    a (m,) [m], viscosity mu [Pa s]), by Cholesky."""
    m = rpy_mobility(b, a, mu)
    lo = np.linalg.cholesky(m)
    inv_l = np.linalg.solve(lo, np.eye(m.shape[0]))
    r = inv_l.T @ inv_l
    return 0.5 * (r + r.T)


def _rb(b: np.ndarray, r_grand: np.ndarray) -> np.ndarray:
    s = rigid_matrix(b)
    r_rb = s.T @ r_grand @ s
    return 0.5 * (r_rb + r_rb.T)


def _axial(c: np.ndarray) -> np.ndarray:
    """Axial vector of c - c^T (zero iff c symmetric)."""
    w = c - c.T
    return np.array([w[2, 1], w[0, 2], w[1, 0]])


def centre_of_mobility(b: np.ndarray, a: np.ndarray, mu: float,
                       r_grand: np.ndarray | None = None) -> np.ndarray:
    """Offset d (3,) [m] from the frame of b (m, 3) to the centre of mobility (r_grand:
    the members' grand resistance if already computed; it depends on their relative
    positions only)."""
    if b.shape[0] == 1:
        return b[0].copy()
    r_grand = grand_resistance(b, a, mu) if r_grand is None else r_grand
    x0 = b.mean(axis=0)
    m0 = np.linalg.inv(_rb(b - x0, r_grand))
    c0 = m0[3:, :3]
    mrr = m0[3:, 3:]
    # C(d) = C0 + Mrr [d]x: axial(C(d)) linear in d
    jac = np.column_stack([_axial(mrr @ cross_matrix(e)) for e in np.eye(3)])
    d = np.linalg.solve(jac, -_axial(c0))
    return x0 + d


@dataclass(frozen=True)
class BodyMobility:
    """Body-frame hydrodynamics of A aggregates about their centres of mobility.

    mob (A, 6, 6): M_rb [(U, Omega) from (F, T)]; sqrt_mob (A, 6, 6): its lower Cholesky
    factor; shear (A, 6, 3, 3): K, (U, Omega) from the strain E [1/s]; faxen (A, 6, 3):
    L, (U, Omega) from lap U [1/(m s)]; offsets (M, 3) [m]: the members' centres from
    the centre of mobility, in the body frame; centre_shift (A, 3) [m]: the centre of
    mobility in the frame the aggregates were given in.
    """

    mob: np.ndarray
    sqrt_mob: np.ndarray
    shear: np.ndarray
    faxen: np.ndarray
    offsets: np.ndarray
    centre_shift: np.ndarray


def aggregate_mobility(b: np.ndarray, a: np.ndarray, mu: float,
                       r_grand: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M_rb (6, 6), K (6, 3, 3) and L (6, 3) (module docstring) of one aggregate with
    member offsets b (m, 3) [m] from its reference point and radii a (m,) [m].  One
    member (at the reference point): the sphere's self mobility 1/(6 pi mu a),
    1/(8 pi mu a^3) and Faxen a^2/6, exactly as the single-sphere engine has them."""
    if b.shape[0] == 1:
        mt = 1.0 / stokes_drag(mu, a)[0]
        mr = 1.0 / rotational_drag(mu, a)[0]
        mob = np.diag([mt, mt, mt, mr, mr, mr])
        faxen = np.zeros((6, 3))
        faxen[:3] = np.eye(3) * (a[0] * a[0] / 6.0)
        return mob, np.zeros((6, 3, 3)), faxen
    r_grand = grand_resistance(b, a, mu) if r_grand is None else r_grand
    s = rigid_matrix(b)
    r_rb = s.T @ r_grand @ s
    mob = np.linalg.inv(0.5 * (r_rb + r_rb.T))
    mob = 0.5 * (mob + mob.T)
    m = b.shape[0]
    # member velocities from E_pq (unit): u_i = e_p b_iq; from lap U_p: u_i = a_i^2/6 e_p
    ue = np.zeros((m, 6, 3, 3))
    for p in range(3):
        ue[:, p, p, :] = b
    ul = np.zeros((m, 6, 3))
    for p in range(3):
        ul[:, p, p] = a * a / 6.0
    proj = mob @ s.T @ r_grand
    shear = (proj @ ue.reshape(6 * m, 9)).reshape(6, 3, 3)
    faxen = proj @ ul.reshape(6 * m, 3)
    return mob, shear, faxen


def body_mobility(agg: AggregateSet, mu: float) -> BodyMobility:
    """``BodyMobility`` of every aggregate of ``agg`` (its members' frame: any; each is
    put about its centre of mobility) in a fluid of viscosity mu [Pa s]."""
    na = agg.n_aggregates
    mob = np.empty((na, 6, 6))
    sq = np.empty((na, 6, 6))
    shear = np.empty((na, 6, 3, 3))
    fax = np.empty((na, 6, 3))
    offs = np.empty_like(agg.centres)
    shift = np.empty((na, 3))
    done: dict[bytes, int] = {}
    for k in range(na):
        c, r = agg.members(k)
        # aggregates of the same shape (same members relative to the first) share it
        key = (c - c[0]).tobytes() + r.tobytes()
        j = done.get(key)
        if j is not None:
            mob[k], sq[k], shear[k], fax[k] = mob[j], sq[j], shear[j], fax[j]
            d = c[0] + (shift[j] - agg.members(j)[0][0])
        else:
            rg = grand_resistance(c, r, mu) if c.shape[0] > 1 else None
            d = centre_of_mobility(c, r, mu, rg)
            mob[k], shear[k], fax[k] = aggregate_mobility(c - d, r, mu, rg)
            sq[k] = (np.sqrt(mob[k]) if c.shape[0] == 1 else np.linalg.cholesky(mob[k]))
            done[key] = k
        offs[agg.ptr[k]:agg.ptr[k + 1]] = c - d
        shift[k] = d
    return BodyMobility(mob, sq, shear, fax, offs, shift)


def diffusion_coefficients(mob: np.ndarray, kT: float) -> tuple[float, float]:
    """Orientation-averaged translational and rotational diffusion coefficients
    D_t = kT tr(M_tt)/3 [m^2/s] and D_r = kT tr(M_rr)/3 [1/s] of a mobility (6, 6) about
    the centre of mobility."""
    return kT * np.trace(mob[:3, :3]) / 3.0, kT * np.trace(mob[3:, 3:]) / 3.0
