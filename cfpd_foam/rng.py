"""Reproducible per-particle random streams (SplitMix64).

Every particle owns one ``uint64`` state.  A draw advances only that
particle's state, so a run gives bit-identical numbers whatever the number of
threads or the order in which particles are processed.

Generator: SplitMix64 (G. L. Steele, D. Lea, C. H. Flood, "Fast splittable
pseudorandom number generators", OOPSLA 2014; reference C code by S. Vigna,
https://prng.di.unimi.it/splitmix64.c).  The state is a Weyl sequence
``s += 0x9E3779B97F4A7C15`` and each output is the MurmurHash3-style 64-bit
finaliser (Stafford's "Mix13") of the new state.  SplitMix64 passes BigCrush.

Streams: ``seed_streams`` puts each particle at a pseudo-random point of the
single 2^64-long Weyl cycle, from a hash of (seed, id).  Two streams of
length L among N particles overlap with probability about N^2 L / 2^64
(e.g. 1e5 particles x 1e8 draws each: 5e-5); an overlap only makes two
particles share a lagged noise sequence.  This is the limit of one 64-bit
state per particle (``ParticleSet.rng``).

Normal variates: 256-layer ziggurat (Marsaglia & Tsang 2000).  Its tables are
computed at import from libm exp/log/erfc: bit-identical results are
guaranteed on one machine (the DESIGN's promise), not across libm versions.

Public njit functions (hot path, no allocation):
    next_uniform(state, i)    -> float in (0, 1)
    standard_normal(state, i) -> float, N(0, 1)
    normal_pair(state, i)     -> (float, float), two independent N(0, 1)
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "seed_streams",
    "next_uniform",
    "standard_normal",
    "normal_pair",
    "normal_pair_box_muller",
    "uniforms",
    "normals",
]

_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
# distinct odd constant so that seed and id enter the hash differently
_SEED_KEY = np.uint64(0xD1B54A32D192ED03)
_TWO_M53 = 2.0**-53
_TWO_PI = 2.0 * math.pi


@numba.njit(cache=True, fastmath=False)
def _mix64(z: np.uint64) -> np.uint64:
    """SplitMix64 output function (bijective 64-bit finaliser)."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


def _mix64_np(z: np.ndarray) -> np.ndarray:
    """Vectorised ``_mix64`` on a uint64 array (wrapping arithmetic)."""
    z = z.astype(np.uint64, copy=True)
    with np.errstate(over="ignore"):
        z = (z ^ (z >> _S30)) * _M1
        z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


def seed_streams(seed: int, ids: np.ndarray) -> np.ndarray:
    """Initial random-stream states for particles.

    state_k = mix64(mix64(seed) XOR mix64(id_k * K + GAMMA)), a double hash, so
    neighbouring ids (and neighbouring seeds) land at unrelated points of the
    SplitMix64 cycle.  The same (seed, id) always gives the same stream.

    Args:
        seed: any Python int; reduced modulo 2^64 (negative seeds allowed).
        ids: (N,) integer particle ids (int64 or uint64).

    Returns:
        (N,) uint64 states, to be stored in ``ParticleSet.rng``.
    """
    ids = np.asarray(ids)
    if ids.ndim != 1:
        raise ValueError(f"seed_streams: ids must be a 1-D array, got shape {ids.shape}")
    if ids.size and not np.issubdtype(ids.dtype, np.integer):
        raise ValueError(f"seed_streams: ids must be integers, got dtype {ids.dtype}")
    s = _mix64_np(np.array([int(seed) % 2**64], dtype=np.uint64))[0]
    k = ids.astype(np.int64).view(np.uint64) if ids.dtype != np.uint64 else ids.copy()
    with np.errstate(over="ignore"):
        h = _mix64_np(k * _SEED_KEY + _GAMMA)
    return _mix64_np(h ^ s)


@numba.njit(cache=True, fastmath=False)
def next_uniform(state: np.ndarray, i: int) -> float:
    """Next uniform variate of stream ``i``, in the open interval (0, 1).

    Advances ``state[i]`` (uint64 array, modified in place).  Uses the top 53
    bits: u = (k + 1/2) 2^-53, k in [0, 2^53), so 2^-54 <= u <= 1 - 2^-54; never
    0 or 1 (safe for log(u)).
    """
    s = state[i] + _GAMMA
    state[i] = s
    k = _mix64(s) >> _S11
    return (float(k) + 0.5) * _TWO_M53


# right edge of the base layer of the 256-layer normal ziggurat (Marsaglia & Tsang 2000)
_ZIG_R = 3.6541528853610088


def _ziggurat_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tables of the 256-layer ziggurat for the half-normal f(x) = exp(-x^2/2).

    Layer i (0..255) is the box [0, X[i]] x [F[i], F[i+1]] of area V, with
    X[1] = R > X[2] > ... > X[255] > X[256] = 0 and F = f(X) (F[256] = 1); the
    base layer 0 has pseudo-width X[0] = V / f(R) and holds the tail x > R.
    R is the root for 256 layers (Marsaglia & Tsang 2000; numpy uses the same).

    Returns:
        K: (256,) uint64, floor(2^53 X[i+1] / X[i]), the quick-accept bound;
        W: (256,) float64, X[i] 2^-53;  F: (257,) float64, f(X[i]).
    """
    f0 = math.exp(-0.5 * _ZIG_R * _ZIG_R)
    v = _ZIG_R * f0 + math.sqrt(0.5 * math.pi) * math.erfc(_ZIG_R / math.sqrt(2.0))
    x = np.zeros(257)
    x[0] = v / f0
    x[1] = _ZIG_R
    for i in range(1, 255):
        x[i + 1] = math.sqrt(-2.0 * math.log(math.exp(-0.5 * x[i] * x[i]) + v / x[i]))
    fx = np.exp(-0.5 * x * x)
    fx[256] = 1.0
    k = np.array([math.floor(2.0**53 * x[i + 1] / x[i]) for i in range(256)], dtype=np.uint64)
    return k, x[:256] * _TWO_M53, fx


_ZIG_K, _ZIG_W, _ZIG_F = _ziggurat_tables()
_LOW8 = np.uint64(0xFF)
_S8 = np.uint64(8)
_ONE = np.uint64(1)


@numba.njit(cache=True, fastmath=False)
def standard_normal(state: np.ndarray, i: int) -> float:
    """One standard normal variate from stream ``i`` (ziggurat method).

    Marsaglia & Tsang, "The ziggurat method for generating random variables",
    J. Stat. Softw. 5(8), 2000, with 256 layers and 53-bit resolution; the tail
    beyond R = 3.654 by Marsaglia's exponential rejection.  One 64-bit draw
    (bits 0-7: layer, bit 8: sign, bits 11-63: abscissa) is accepted 98.8 % of
    the time; otherwise extra draws follow, so the number of draws per normal
    varies, but it is a deterministic function of the stream.  Updates
    ``state[i]`` (uint64 array) in place.
    """
    while True:
        s = state[i] + _GAMMA
        state[i] = s
        z = _mix64(s)
        idx = np.intp(z & _LOW8)
        neg = (z >> _S8) & _ONE
        rabs = z >> _S11
        x = float(rabs) * _ZIG_W[idx]
        if rabs < _ZIG_K[idx]:
            return -x if neg else x
        if idx == 0:
            while True:
                xx = -math.log(next_uniform(state, i)) / _ZIG_R
                yy = -math.log(next_uniform(state, i))
                if yy + yy > xx * xx:
                    return -(_ZIG_R + xx) if neg else _ZIG_R + xx
        y = _ZIG_F[idx] + next_uniform(state, i) * (_ZIG_F[idx + 1] - _ZIG_F[idx])
        if y < math.exp(-0.5 * x * x):
            return -x if neg else x


@numba.njit(cache=True, fastmath=False)
def normal_pair(state: np.ndarray, i: int) -> tuple[float, float]:
    """Two independent standard normal variates from stream ``i``.

    Two ``standard_normal`` (ziggurat) draws: about 3x faster than Box-Muller
    (see ``normal_pair_box_muller``, kept as the reference).  Updates
    ``state[i]`` in place.
    """
    z1 = standard_normal(state, i)
    z2 = standard_normal(state, i)
    return z1, z2


@numba.njit(cache=True, fastmath=False)
def normal_pair_box_muller(state: np.ndarray, i: int) -> tuple[float, float]:
    """Two independent standard normals from stream ``i`` by Box-Muller (reference).

    Box & Muller, Ann. Math. Stat. 29:610 (1958).  Consumes exactly two
    uniforms; |z| <= sqrt(2 * 54 ln 2) = 8.65 since u >= 2^-54.
    """
    u1 = next_uniform(state, i)
    u2 = next_uniform(state, i)
    rad = math.sqrt(-2.0 * math.log(u1))
    ang = _TWO_PI * u2
    return rad * math.cos(ang), rad * math.sin(ang)


@numba.njit(cache=True, fastmath=False)
def uniforms(state: np.ndarray, i: int, n: int) -> np.ndarray:
    """(n,) float64 uniforms in (0, 1) from stream ``i`` (set-up/tests; allocates)."""
    out = np.empty(n)
    for k in range(n):
        out[k] = next_uniform(state, i)
    return out


@numba.njit(cache=True, fastmath=False)
def normals(state: np.ndarray, i: int, n: int) -> np.ndarray:
    """(n,) float64 standard normals from stream ``i`` (set-up/tests; allocates).

    Same numbers as n successive ``standard_normal`` calls.
    """
    out = np.empty(n)
    for k in range(n):
        out[k] = standard_normal(state, i)
    return out
