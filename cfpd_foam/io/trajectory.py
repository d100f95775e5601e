"""In-memory track recorder: particle positions and velocities at the output times.

A ``Trajectory`` holds K output times of M tracked particles (M <= N; ``index`` picks
them from the ParticleSet, see ``track_selection``) as float32 arrays, plus, for each
tracked particle, its fate point: the position, velocity and time at which it deposited
or escaped, so that a track ends exactly where the particle left the flow, not at the
next output time.

Usage by the stepping loop::

    traj = new_trajectory(particles.n, k_max, index=track_selection(n, max_tracks))
    record(traj, 0, t0, particles)
    for each step:
        ... move; set fates (r at the fate point, t_fate) ...
        mark_fates(traj, particles)          # cheap, vectorised
        if output step: record(traj, k, t, particles); k += 1
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..particles import ACTIVE, ParticleSet


@dataclass
class Trajectory:
    """Recorded tracks of M particles at up to K output times (SI units).

    Attributes (shapes, units):
        index:   (M,) int64, indices of the tracked particles in the ParticleSet
        ids:     (M,) int64, their particle ids
        times:   (K,) float64, output times [s] (NaN where not recorded yet)
        r:       (K, M, 3) float32, positions [m]
        v:       (K, M, 3) float32, velocities [m/s]
        fate:    (K, M) int8, fate at that output time (ACTIVE / DEPOSITED / ESCAPED)
        final_r: (M, 3) float64, position where the particle got its fate [m] (NaN: active)
        final_v: (M, 3) float64, its velocity then [m/s] (NaN: active)
        final_t: (M,) float64, time of the fate [s] (NaN: active)
        k:       number of output times recorded so far
    """

    index: np.ndarray
    ids: np.ndarray
    times: np.ndarray
    r: np.ndarray
    v: np.ndarray
    fate: np.ndarray
    final_r: np.ndarray
    final_v: np.ndarray
    final_t: np.ndarray
    k: int = 0

    @property
    def n(self) -> int:
        """Number of tracked particles M."""
        return int(self.index.shape[0])

    @property
    def k_max(self) -> int:
        """Capacity K (number of output times that fit)."""
        return int(self.times.shape[0])


def track_selection(n: int, max_tracks: int) -> np.ndarray:
    """Indices of at most ``max_tracks`` of ``n`` particles, evenly spaced, sorted.

    Returns (min(n, max_tracks),) int64; all particles when n <= max_tracks.
    """
    if max_tracks >= n:
        return np.arange(n, dtype=np.int64)
    if max_tracks <= 0:
        return np.zeros(0, dtype=np.int64)
    return np.unique(np.linspace(0, n - 1, max_tracks).round().astype(np.int64))


def new_trajectory(n: int, k_max: int, index: np.ndarray | None = None) -> Trajectory:
    """An empty Trajectory for ``k_max`` output times of the particles ``index`` (default
    all ``n``) of an N = ``n`` ParticleSet.  Positions and velocities are NaN until
    recorded; fates are ACTIVE."""
    idx = np.arange(n, dtype=np.int64) if index is None else np.asarray(index, dtype=np.int64)
    if idx.ndim != 1 or (idx.size and (idx.min() < 0 or idx.max() >= n)):
        raise ValueError(f"index must be a 1-D array of indices in [0, {n})")
    m = idx.shape[0]
    return Trajectory(
        index=idx,
        ids=np.full(m, -1, dtype=np.int64),
        times=np.full(k_max, np.nan),
        r=np.full((k_max, m, 3), np.nan, dtype=np.float32),
        v=np.full((k_max, m, 3), np.nan, dtype=np.float32),
        fate=np.zeros((k_max, m), dtype=np.int8),
        final_r=np.full((m, 3), np.nan),
        final_v=np.full((m, 3), np.nan),
        final_t=np.full(m, np.nan),
    )


def mark_fates(traj: Trajectory, particles: ParticleSet, r_fate: np.ndarray | None = None
               ) -> int:
    """Store the fate point of tracked particles that got a fate since the last call.

    The fate point is ``r_fate`` (N, 3) [m] if given, else ``particles.r`` (the engine
    leaves a particle at its fate point), with ``particles.v`` and ``particles.t_fate``
    (``NaN`` falls back to the latest recorded time).  Returns the number of newly
    marked particles.
    """
    p = traj.index
    new = np.isnan(traj.final_t) & (particles.fate[p] != ACTIVE)
    if not new.any():
        return 0
    sel = p[new]
    r = particles.r if r_fate is None else np.asarray(r_fate, dtype=np.float64)
    traj.final_r[new] = r[sel]
    traj.final_v[new] = particles.v[sel]
    t = particles.t_fate[sel].astype(np.float64)
    if np.isnan(t).any():
        last = traj.times[traj.k - 1] if traj.k else 0.0
        t = np.where(np.isnan(t), last, t)
    traj.final_t[new] = t
    return int(new.sum())


def record(traj: Trajectory, k: int, t: float, particles: ParticleSet) -> None:
    """Record output ``k`` at time ``t`` [s]: positions, velocities and fates of the
    tracked particles (and their fate points, see ``mark_fates``).  ``k`` must be the next
    free slot (``traj.k``) or the last recorded one (to overwrite it)."""
    if not 0 <= k < traj.k_max:
        raise IndexError(f"output {k} does not fit: the trajectory holds {traj.k_max} outputs")
    if k > traj.k:
        raise IndexError(f"output {k} skips outputs {traj.k}..{k - 1}")
    p = traj.index
    if traj.k == 0:
        traj.ids[:] = particles.id[p]
    elif not np.array_equal(traj.ids, particles.id[p]):
        raise ValueError("the ParticleSet's particles differ from the recorded ones "
                         "(same particles, same order, expected)")
    mark_fates(traj, particles)
    traj.times[k] = t
    traj.r[k] = particles.r[p]
    traj.v[k] = particles.v[p]
    traj.fate[k] = particles.fate[p]
    traj.k = max(traj.k, k + 1)


def track_points(traj: Trajectory, j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The points of tracked particle ``j`` (0 <= j < M): its recorded positions while
    active, then its fate point if it has one.

    Returns (times (L,) [s], r (L, 3) [m], v (L, 3) [m/s]) as float64.
    """
    k = traj.k
    alive = traj.fate[:k, j] == ACTIVE
    times = traj.times[:k][alive]
    r = traj.r[:k, j][alive].astype(np.float64)
    v = traj.v[:k, j][alive].astype(np.float64)
    if not np.isnan(traj.final_t[j]):
        times = np.append(times, traj.final_t[j])
        r = np.vstack([r, traj.final_r[j]])
        v = np.vstack([v, traj.final_v[j]])
    return times, r, v


def all_track_points(traj: Trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                               np.ndarray]:
    """All tracks concatenated (vectorised ``track_points``).

    Returns (counts (M,) int64 points per track, times (P,) [s], r (P, 3) [m],
    v (P, 3) [m/s]), particle after particle; P = counts.sum().
    """
    k, m = traj.k, traj.n
    alive = (traj.fate[:k] == ACTIVE).T  # (M, k)
    has_final = ~np.isnan(traj.final_t)
    # (M, k + 1) point table: the k records, then the fate point
    times = np.concatenate([np.broadcast_to(traj.times[:k], (m, k)), traj.final_t[:, None]], 1)
    r = np.concatenate([traj.r[:k].transpose(1, 0, 2).astype(np.float64),
                        traj.final_r[:, None]], 1)
    v = np.concatenate([traj.v[:k].transpose(1, 0, 2).astype(np.float64),
                        traj.final_v[:, None]], 1)
    keep = np.concatenate([alive, has_final[:, None]], 1)
    counts = keep.sum(1).astype(np.int64)
    return counts, times[keep], r[keep], v[keep]


def positions_at(traj: Trajectory, k: int) -> np.ndarray:
    """Positions (M, 3) float64 [m] at output ``k``: the recorded position of active
    particles and the fate point of the others."""
    r = traj.r[k].astype(np.float64)
    done = traj.fate[k] != ACTIVE
    fin = done & ~np.isnan(traj.final_t)
    r[fin] = traj.final_r[fin]
    return r
