"""Particle property distributions (diameter, density): the value and drawing samples.

A property of the particles is a fixed number or a ``Distribution`` (fixed, logNormal,
uniform, normal, the normal kinds optionally truncated to [min, max]).  ``config`` reads
it from ``particle { diameter ...; density ...; }`` (validated by
``settings_types.distribution``); ``sample_property`` draws the values at injection.
SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DISTRIBUTIONS = ("fixed", "logNormal", "uniform", "normal")

# per kind: (required, optional) parameters of the sub-dictionary
PARAMETERS: dict[str, tuple[set[str], set[str]]] = {
    "fixed": ({"value"}, set()),
    "logNormal": ({"median", "sigma"}, {"min", "max"}),
    "uniform": ({"min", "max"}, set()),
    "normal": ({"mean", "std"}, {"min", "max"}),
}


@dataclass(frozen=True)
class Distribution:
    """A particle property: a fixed value or a (truncated) distribution, SI units.

    ``distribution`` is ``fixed`` (``value``), ``logNormal`` (``median``, ``sigma`` = the
    standard deviation of ln x, i.e. ln of the geometric standard deviation), ``uniform``
    (``min``, ``max``) or ``normal`` (``mean``, ``std``).  ``min``/``max`` truncate the
    distribution (samples are drawn from the truncated distribution, not clipped).
    """

    distribution: str = "fixed"
    value: float | None = None
    median: float | None = None
    sigma: float | None = None
    mean: float | None = None
    std: float | None = None
    min: float | None = None
    max: float | None = None


def std_normal_bounds(d: Distribution) -> tuple[float, float, float, float]:
    """(loc, scale, a, b) of a logNormal or normal ``d``: x = loc + scale * z (logNormal:
    ln x), z standard normal truncated to [a, b].  A normal without ``min`` is truncated
    below at 0 (a positive property)."""
    if d.distribution == "logNormal":
        loc, scale = math.log(d.median), d.sigma  # type: ignore[arg-type]
        lo = math.log(d.min) if d.min else -math.inf
        hi = math.log(d.max) if d.max is not None else math.inf
    else:  # normal; truncated below at 0 (a positive property) unless min is given
        loc, scale = d.mean, d.std  # type: ignore[assignment]
        lo = d.min if d.min is not None else 0.0
        hi = d.max if d.max is not None else math.inf
    return loc, scale, (lo - loc) / scale, (hi - loc) / scale  # type: ignore[operator]


def truncated_mass(d: Distribution) -> float:
    """The probability that the untruncated logNormal or normal ``d`` falls in its
    [min, max] (1 without bounds, apart from the cut at 0 of a normal)."""
    from scipy.special import ndtr

    _, _, a, b = std_normal_bounds(d)
    return float(ndtr(b) - ndtr(a))


def sample_property(spec: Distribution | float, n: int, rng: np.random.Generator
                    ) -> np.ndarray:
    """Draw ``n`` values of a particle property (SI units) from ``spec``.

    ``spec`` is a number (every particle gets it) or a ``Distribution``: fixed, logNormal
    (median, sigma of ln x), uniform (min, max) or normal (mean, std; truncated below at 0
    unless min is given), each optionally truncated to [min, max] by inverse-CDF sampling
    (exactly one uniform draw per particle, so results are reproducible for a seed).

    Returns (n,) float64.
    """
    from scipy.special import ndtr, ndtri

    if not isinstance(spec, Distribution):
        return np.full(n, float(spec))
    d = spec
    if d.distribution == "fixed":
        return np.full(n, float(d.value))  # type: ignore[arg-type]
    u = rng.random(n)
    if d.distribution == "uniform":
        return d.min + (d.max - d.min) * u  # type: ignore[operator]
    loc, scale, a, b = std_normal_bounds(d)
    pa, pb = ndtr(a), ndtr(b)
    z = ndtri(pa + (pb - pa) * u)
    z = np.clip(z, a, b)
    x = loc + scale * z
    return np.exp(x) if d.distribution == "logNormal" else x
