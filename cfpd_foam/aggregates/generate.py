"""Generators of aggregates: dimer, linear chain, tunable fractal (seeded).

``fractal`` is the tunable particle-cluster aggregation of Filippov, Zurita & Rosner
(J. Colloid Interface Sci. 229, 261, 2000): monomers of radius a are added one at a time
so that after every addition the cluster obeys the fractal law

    N = k_f (R_g / a)^D_f,      R_g^2 = (1/N) sum |x_i - x_c|^2   (point masses),

exactly.  With the N-cluster's centre of mass x_c, the (N+1)th monomer must sit at the
distance Gamma from x_c given by (their Eq. for particle-cluster growth)

    Gamma^2 = (N + 1)/N [(N + 1) R_{g,N+1}^2 - N R_{g,N}^2],

touching one monomer (centre distance 2a) and overlapping none: it is put at a uniform
random point of the circle where the sphere |x - x_c| = Gamma meets the sphere
|x - x_j| = 2a of a random monomer j that can reach it.  The first two monomers are a
touching pair.  When no monomer can reach the distance Gamma (possible for the first
few additions with extreme D_f, k_f), Gamma is clamped to the nearest reachable value;
the count of clamped additions is returned (``FractalResult.clamped``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..settings_types import ConfigError
from .definition import AggregateSet, from_list

MAX_TRIES = 2000


def dimer(a1: float, a2: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Two touching spheres of radii a1, a2 [m] (a2 = a1 if None) along x, centred on
    their centroid; returns centres (2, 3) [m] and radii (2,) [m]."""
    a2 = a1 if a2 is None else a2
    return chain([a1, a2])


def chain(radii: list[float] | np.ndarray, n: int | None = None
          ) -> tuple[np.ndarray, np.ndarray]:
    """A straight chain of touching spheres along x, centred at the midpoint of its two
    ends: radii (m,) [m], or one radius and n members.  Returns centres (m, 3), radii (m,)."""
    r = np.atleast_1d(np.asarray(radii, np.float64))
    if n is not None:
        if r.size != 1:
            raise ValueError("chain: give one radius with n, or the radii")
        r = np.full(int(n), r[0])
    if r.size < 1 or np.any(r <= 0):
        raise ValueError("chain: radii must be positive")
    x = np.concatenate([[0.0], np.cumsum(r[:-1] + r[1:])])
    x -= 0.5 * (x[0] - r[0] + x[-1] + r[-1])
    c = np.zeros((r.size, 3))
    c[:, 0] = x
    return c, r


@dataclass(frozen=True)
class FractalResult:
    """A fractal aggregate: centres (N, 3) [m] about the centre of mass, radii (N,) [m],
    and the number of additions whose Gamma had to be clamped."""

    centres: np.ndarray
    radii: np.ndarray
    clamped: int


def radius_of_gyration(centres: np.ndarray) -> float:
    """Point-mass radius of gyration [m] of centres (N, 3)."""
    c = np.asarray(centres, np.float64)
    return float(math.sqrt(np.mean(np.sum((c - c.mean(axis=0)) ** 2, axis=1))))


def _unit_perp(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([1.0, 0.0, 0.0]) if abs(v[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(v, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(v, e1)


def fractal(n: int, df: float, kf: float, a: float, seed: int) -> FractalResult:
    """A tunable particle-cluster fractal of n monomers of radius a [m] with fractal
    dimension df and prefactor kf (module docstring), from the random seed."""
    if n < 1 or not (1.0 <= df <= 3.0) or not kf > 0.0 or not a > 0.0:
        raise ValueError(f"fractal: need n >= 1, 1 <= D_f <= 3, k_f > 0, a > 0 (got {n}, "
                         f"{df}, {kf}, {a})")
    rng = np.random.default_rng(seed)
    x = np.zeros((n, 3))
    if n == 1:
        return FractalResult(x, np.full(1, a), 0)
    x[1] = 2.0 * a * _random_unit(rng)
    clamped = 0

    def rg2(m: int) -> float:
        return a * a * (m / kf) ** (2.0 / df)

    for m in range(2, n):
        xc = x[:m].mean(axis=0)
        g2 = (m + 1) / m * ((m + 1) * rg2(m + 1) - m * rg2(m))
        gam = math.sqrt(max(g2, 0.0))
        dist = np.linalg.norm(x[:m] - xc, axis=1)
        lo, hi = float(np.min(np.abs(dist - 2 * a))), float(np.max(dist + 2 * a))
        ok = np.flatnonzero(np.abs(dist - gam) <= 2.0 * a)
        if ok.size == 0:
            gam = min(max(gam, lo), hi)
            ok = np.flatnonzero(np.abs(dist - gam) <= 2.0 * a * (1 + 1e-12))
            clamped += 1
        placed = False
        for _ in range(MAX_TRIES):
            j = int(ok[rng.integers(ok.size)])
            p = _on_circle(xc, gam, x[j], 2.0 * a, rng)
            if p is None:
                continue
            d = np.linalg.norm(x[:m] - p, axis=1)
            if np.all(d >= 2.0 * a * (1.0 - 1e-9)):
                x[m] = p
                placed = True
                break
        if not placed:
            raise RuntimeError(f"fractal: could not place monomer {m + 1} of {n} without "
                               f"overlap in {MAX_TRIES} tries (D_f {df}, k_f {kf}); try "
                               "another seed or a smaller D_f")
    x -= x.mean(axis=0)
    return FractalResult(x, np.full(n, a), clamped)


def _random_unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.standard_normal(3)
    return v / np.linalg.norm(v)


def _on_circle(c: np.ndarray, rc: float, xj: np.ndarray, rj: float,
               rng: np.random.Generator) -> np.ndarray | None:
    """A uniform random point on the circle where |x - c| = rc meets |x - xj| = rj
    (None if the spheres do not meet)."""
    v = xj - c
    d = float(np.linalg.norm(v))
    if d == 0.0:
        if abs(rc - rj) > 1e-12 * rj:
            return None
        return c + rc * _random_unit(rng)
    # distance from c along v of the circle's plane, and the circle's radius
    t = (d * d + rc * rc - rj * rj) / (2.0 * d)
    h2 = rc * rc - t * t
    if h2 < -1e-12 * rc * rc:
        return None
    h = math.sqrt(max(h2, 0.0))
    e = v / d
    e1, e2 = _unit_perp(e)
    phi = rng.uniform(0.0, 2.0 * math.pi)
    return c + t * e + h * (math.cos(phi) * e1 + math.sin(phi) * e2)


GENERATORS = ("dimer", "chain", "fractal")


def generate(kind: str, count: int, *, radius: float, radius2: float | None = None,
             members: int = 2, df: float = 1.8, kf: float = 1.3, seed: int = 1,
             where: str = "aggregates") -> AggregateSet:
    """``count`` aggregates of one kind: 'dimer' (radii radius, radius2), 'chain'
    (``members`` spheres of ``radius``) or 'fractal' (``members`` monomers, df, kf; each
    aggregate its own seed from ``seed``).  Radii in metres."""
    if kind not in GENERATORS:
        raise ConfigError(f"{where}: entry 'type': expected one of {', '.join(GENERATORS)} "
                          f"or file, got {kind!r}.")
    out = []
    for k in range(count):
        if kind == "dimer":
            out.append(dimer(radius, radius2))
        elif kind == "chain":
            out.append(chain([radius], n=members))
        else:
            f = fractal(members, df, kf, radius, seed=(int(seed) * 1_000_003 + k) % 2**63)
            out.append((f.centres, f.radii))
    return from_list(out, where)
