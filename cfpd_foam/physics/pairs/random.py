"""The random number of a pair at a step: a counter-based hash, not a stream.

The DPD random force needs one standard normal xi_ij per pair and step with
xi_ij = xi_ji, independent between pairs and steps.  It is a pure function of
(seed, step, min(i, j), max(i, j)): the four words are absorbed one by one into a 64-bit
state through MurmurHash3's 64-bit finaliser ``fmix64`` (A. Appleby, MurmurHash3, public
domain; a bijection of 64-bit words, so distinct keys collide only through the final
64-bit value), and the state starts a SplitMix64 draw of a standard normal
(``cfpd_foam.rng.normal_s``, the project's ziggurat).  So the number depends neither on
the thread count nor on the order in which pairs are visited, and nothing is stored per
pair (Salmon et al., "Parallel random numbers: as easy as 1, 2, 3", SC11, for the idea
of counter-based generators).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ...rng import normal_s

__all__ = ["pair_normal"]

_F1 = np.uint64(0xFF51AFD7ED558CCD)
_F2 = np.uint64(0xC4CEB9FE1A85EC53)
_S33 = np.uint64(33)
_K = np.uint64(0x9E3779B97F4A7C15)  # golden-ratio increment between the absorbed words


@nb.njit(cache=True, inline="always")
def _fmix64(k: np.uint64) -> np.uint64:
    k = k ^ (k >> _S33)
    k = k * _F1
    k = k ^ (k >> _S33)
    k = k * _F2
    return k ^ (k >> _S33)


@nb.njit(cache=True, inline="always")
def pair_normal(seed: int, step: int, i: int, j: int) -> float:
    """Standard normal number of the pair {i, j} at ``step`` for the run's ``seed``.

    Args: seed, step, i, j: integers >= 0 (i != j; the order of i and j does not matter).
    Returns: a float from N(0, 1), the same for (i, j) and (j, i).
    """
    lo = np.uint64(min(i, j))
    hi = np.uint64(max(i, j))
    h = _fmix64(np.uint64(seed) + _K)
    h = _fmix64(h ^ (np.uint64(step) + _K))
    h = _fmix64(h ^ (lo + _K))
    h = _fmix64(h ^ (hi + _K))
    z, _ = normal_s(h)
    return z
