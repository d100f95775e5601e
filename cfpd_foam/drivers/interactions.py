"""The interactions of a lockstep step: pair forces before it, collisions after it.

``pair_forces`` fills the (N, 6) interaction rows that ``kernels.lockstep_step`` adds to
each particle's local terms, from the state at the start of the step: the run's pair
terms (``physics.pairs``) summed over the candidate pairs of a cell list with the
largest reach of the terms.  ``collide_step`` runs after the step: the contacts between
spheres during it (their straight paths from the start to the end of the step) are
resolved in time order with the collision rule (``physics.pairs.contact``), and each
particle whose end point changed is walked there through the mesh (``relocate``).

Arrays are in the lockstep driver's gathered (tet) order; ``ids`` (N,) are the particles'
ids, which key the pair random numbers, so the results do not depend on that order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from ..mesh import WALK_INSIDE, bary, walk
from ..particles import ACTIVE
from ..physics.pairs.accumulate import sum_pair_forces
from ..physics.pairs.base import pair_terms
from ..physics.pairs.cells import candidate_pairs
from ..physics.pairs.contact import resolve_pair_collisions

MAX_WALK = 10000


@dataclass(frozen=True)
class PairSetup:
    """The pair terms of a run: names, packed parameters (each (P,) float64), the largest
    reach [m] (surface-to-surface gap) over the terms, and the seed of the pair random
    numbers."""

    names: tuple[str, ...]
    pars: tuple[np.ndarray, ...]
    reach: float
    seed: int


@dataclass(frozen=True)
class CollisionSetup:
    """Particle-particle collisions: normal restitution e_n in [0, 1], tangential e_t in
    [-1, 1] (``collide``) and J = I / (m a^2)."""

    e_n: float
    e_t: float
    J: float


def pair_forces(pairs: PairSetup, r: np.ndarray, v: np.ndarray, a: np.ndarray,
                fate: np.ndarray, ids: np.ndarray, step: int, out: np.ndarray,
                work: np.ndarray) -> int:
    """Set out (N, 6) to the pair forces [N] (columns 0-2; no pair torques) on every
    ACTIVE particle for centres r, velocities v (N, 3) [m, m/s], radii a (N,) [m], at
    the run's step number ``step``; work is an (N, 3) scratch array.  Returns the number
    of candidate pairs."""
    out[:] = 0.0
    if not pairs.names:
        return 0
    active = fate == ACTIVE
    I, J = candidate_pairs(r, a, active, pairs.reach)
    work[:] = 0.0
    reg = pair_terms()
    for name, par in zip(pairs.names, pairs.pars, strict=True):
        sum_pair_forces(reg[name].kernel, par, r, v, a, I, J, pairs.seed, step, work, ids)
    out[:, :3] = work
    return int(I.shape[0])


@nb.njit(cache=True)
def relocate(geo, neighbours, cell, r, target, moved, lam_ok):
    """Walk each particle with moved[i] from r[i] to target[i] (N, 3) [m] through the
    mesh, in place (r, cell).  A path that would leave the mesh (a collision near a
    wall) keeps the particle where it was; returns how many did (the wall contact of the
    next step handles such a particle).  lam_ok is unused scratch (N,) bool."""
    kept = 0
    for i in range(r.shape[0]):
        if not moved[i]:
            continue
        st, c2, bf, tc, nc = walk(geo, neighbours, cell[i], r[i, 0], r[i, 1], r[i, 2],
                                  target[i, 0], target[i, 1], target[i, 2], MAX_WALK)
        if st == WALK_INSIDE:
            cell[i] = c2
            r[i, 0], r[i, 1], r[i, 2] = target[i, 0], target[i, 1], target[i, 2]
            l0, l1, l2, l3 = bary(geo, c2, r[i, 0], r[i, 1], r[i, 2])
            lam_ok[i] = min(min(l0, l1), min(l2, l3)) > -1e-9
        else:
            kept += 1
    return kept


def collide_step(col: CollisionSetup, mesh, r0: np.ndarray, r: np.ndarray,
                 v: np.ndarray, omega: np.ndarray, a: np.ndarray, m: np.ndarray,
                 fate: np.ndarray, cell: np.ndarray, dt: float) -> tuple[int, float, int]:
    """Resolve the collisions of the step just taken: r0 (N, 3) the centres at its start,
    r (N, 3) at its end (changed in place, as v, omega and cell).  Only particles ACTIVE
    at the end take part.  Returns (collisions, largest overlap relative to a_i + a_j,
    particles kept at their uncorrected end because the corrected one left the mesh)."""
    active = fate == ACTIVE
    if active.sum() < 2:
        return 0, 0.0, 0
    disp = np.where(active[:, None], r - r0, 0.0)
    before = disp.copy()
    n_coll, worst = resolve_pair_collisions(r0, disp, v, omega, a, m,
                                            np.full(a.shape[0], col.J), col.e_n, col.e_t,
                                            active, dt)
    moved = active & np.any(disp != before, axis=1)
    kept = 0
    if moved.any():
        kept = relocate(mesh.geo, mesh.neighbours, cell, r, r0 + disp, moved,
                        np.ones(a.shape[0], dtype=np.bool_))
    return int(n_coll), float(worst), int(kept)
