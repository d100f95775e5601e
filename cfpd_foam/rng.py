"""Reproducible per-particle random streams (SplitMix64 + ziggurat normals).

Every particle owns one ``uint64`` state.  A draw advances only that
particle's state, so a run gives bit-identical numbers whatever the number of
threads or the order in which particles are processed.

Generator: SplitMix64 (G. L. Steele, D. Lea, C. H. Flood, "Fast splittable
pseudorandom number generators", OOPSLA 2014; reference C code by S. Vigna,
https://prng.di.unimi.it/splitmix64.c).  The state is a Weyl sequence
``s += 0x9E3779B97F4A7C15`` and each output is the 64-bit finaliser (Stafford's
"Mix13") of the new state.  SplitMix64 passes BigCrush.

Streams: ``seed_streams`` puts each particle at a pseudo-random point of the
single 2^64-long Weyl cycle, from a double hash of (seed, id).  Two streams of
length L among N particles overlap with probability about N^2 L / 2^64
(1e5 particles x 1e8 draws each: 5e-5); an overlap would only make two
particles share a lagged noise sequence.  This is the limit of one 64-bit
state per particle (``ParticleSet.rng``).

Normal variates: 256-layer ziggurat (G. Marsaglia, W. W. Tsang, "The ziggurat
method for generating random variables", J. Stat. Softw. 5(8), 2000), ~4 ns
each (Box-Muller: ~14 ns).  The ziggurat tables are computed at import from libm
exp/log/erfc: streams are bit-identical on one machine (the DESIGN's promise),
not necessarily across libm versions.

The draws take and return the scalar state (numba ``@njit``, no allocation):
``uniform_s(s) -> (u, s')``, ``normal_s(s) -> (z, s')``,
``normal_pair_s(s) -> (z1, z2, s')``.  A non-inlined numba call that takes an
array costs ~10 ns of reference counting, a scalar state costs nothing.  Load
``s = state[i]`` once per particle, thread it through the time loop, store it
back at the end.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "seed_streams",
    "uniform_s",
    "normal_s",
    "normal_pair_s",
]

_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_S8 = np.uint64(8)
_LOW8 = np.uint64(0xFF)
_ONE = np.uint64(1)
# distinct odd constant so that seed and id enter the hash differently
_SEED_KEY = np.uint64(0xD1B54A32D192ED03)
_TWO_M53 = 2.0**-53


# ----------------------------------------------------------------------------------------------
# seeding
# ----------------------------------------------------------------------------------------------


@numba.njit(cache=True, fastmath=False, inline="always")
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
    SplitMix64 cycle.  The same (seed, id) always gives the same stream, so a
    particle's noise does not depend on which other particles are in the run.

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


# ----------------------------------------------------------------------------------------------
# ziggurat tables
# ----------------------------------------------------------------------------------------------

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


# ----------------------------------------------------------------------------------------------
# scalar-state draws (hot path)
# ----------------------------------------------------------------------------------------------


@numba.njit(cache=True, fastmath=False, inline="always")
def uniform_s(s: np.uint64) -> tuple:
    """Uniform variate in the open interval (0, 1) from state s; returns (u, s').

    SplitMix64 ``next()``; the top 53 bits k give u = (k + 1/2) 2^-53, so
    2^-54 <= u <= 1 - 2^-54: never 0 or 1 (safe for log(u), log(1 - u)).
    (s is cast to uint64 into a new variable: a Python int below 2^63 is typed
    int64, and numba would unify int64 with uint64 into float64.)
    """
    x = np.uint64(s) + _GAMMA
    return (float(_mix64(x) >> _S11) + 0.5) * _TWO_M53, x


@numba.njit(cache=True, fastmath=False, inline="always")
def normal_s(s: np.uint64) -> tuple:
    """Standard normal variate from state s by the ziggurat method; returns (z, s').

    256 layers, 53-bit abscissa; one 64-bit draw (bits 0-7: layer, bit 8:
    sign, bits 11-63: abscissa) is accepted 98.8 % of the time, otherwise
    a wedge test or the tail (x > R = 3.654, Marsaglia's exponential
    rejection) draws more.  The number of draws varies but is a
    deterministic function of the stream.  s is cast to uint64 (see uniform_s).
    Only the accepted first draw is inlined; the rest is ``_normal_slow``
    (a call), which keeps the kernels that inline many draws quick to compile.
    """
    w = np.uint64(s) + _GAMMA
    z = _mix64(w)
    idx = np.intp(z & _LOW8)
    rabs = z >> _S11
    if rabs < _ZIG_K[idx]:
        x = float(rabs) * _ZIG_W[idx]
        return (-x if (z >> _S8) & _ONE else x), w
    return _normal_slow(w, z)


@numba.njit(cache=True, fastmath=False)
def _normal_slow(w: np.uint64, z: np.uint64) -> tuple:
    """The ziggurat after draw z (state w) missed the rectangle: wedge or tail test,
    then further draws until one is accepted; returns (z, s')."""
    while True:
        idx = np.intp(z & _LOW8)
        neg = (z >> _S8) & _ONE
        rabs = z >> _S11
        x = float(rabs) * _ZIG_W[idx]
        if rabs < _ZIG_K[idx]:
            return (-x if neg else x), w
        if idx == 0:
            while True:
                u1, w = uniform_s(w)
                u2, w = uniform_s(w)
                xx = -math.log(u1) / _ZIG_R
                yy = -math.log(u2)
                if yy + yy > xx * xx:
                    return (-(_ZIG_R + xx) if neg else _ZIG_R + xx), w
        else:
            u, w = uniform_s(w)
            y = _ZIG_F[idx] + u * (_ZIG_F[idx + 1] - _ZIG_F[idx])
            if y < math.exp(-0.5 * x * x):
                return (-x if neg else x), w
        w = w + _GAMMA
        z = _mix64(w)


@numba.njit(cache=True, fastmath=False, inline="always")
def normal_pair_s(s: np.uint64) -> tuple:
    """Two independent standard normals from state s; returns (z1, z2, s')."""
    z1, w = normal_s(s)
    z2, w = normal_s(w)
    return z1, z2, w
