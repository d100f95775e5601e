"""Tests of cfpd_foam.distributions: sampling particle properties.

Moment checks use 5 standard errors of the estimator (stated at each check); all draws
are seeded.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.special import ndtr

from cfpd_foam.config import TRACK_PROPERTIES, load_config
from cfpd_foam.distributions import Distribution, sample_property, truncated_mass

N = 200_000


def test_sample_fixed_and_number():
    rng = np.random.default_rng(0)
    assert np.all(sample_property(1e-6, 5, rng) == 1e-6)
    assert np.all(sample_property(Distribution("fixed", value=2.0), 3, rng) == 2.0)


def test_sample_lognormal_moments():
    med, s = 1e-6, 0.3
    x = sample_property(Distribution("logNormal", median=med, sigma=s), N,
                        np.random.default_rng(1))
    # median of ln x: standard error sigma * sqrt(pi / 2N)
    se_med = s * math.sqrt(math.pi / (2 * N))
    assert abs(np.log(np.median(x)) - math.log(med)) < 5 * se_med
    # mean med * exp(s^2/2); standard error sd / sqrt(N), sd = mean sqrt(exp(s^2) - 1)
    mean = med * math.exp(s * s / 2)
    se_mean = mean * math.sqrt(math.exp(s * s) - 1) / math.sqrt(N)
    assert abs(x.mean() - mean) < 5 * se_mean
    # sigma of ln x: standard error s / sqrt(2N)
    assert abs(np.log(x).std() - s) < 5 * s / math.sqrt(2 * N)


def test_sample_uniform_moments():
    lo, hi = 1e-6, 3e-6
    x = sample_property(Distribution("uniform", min=lo, max=hi), N, np.random.default_rng(2))
    assert x.min() >= lo and x.max() <= hi
    assert abs(x.mean() - (lo + hi) / 2) < 5 * (hi - lo) / math.sqrt(12 * N)


def test_sample_normal_moments():
    mu, sd = 1000.0, 10.0
    x = sample_property(Distribution("normal", mean=mu, std=sd), N, np.random.default_rng(3))
    assert abs(x.mean() - mu) < 5 * sd / math.sqrt(N)
    assert abs(x.std() - sd) < 5 * sd / math.sqrt(2 * N)


def test_sample_truncated_normal_mean():
    mu, sd, lo, hi = 1e-6, 5e-7, 8e-7, 2e-6
    x = sample_property(Distribution("normal", mean=mu, std=sd, min=lo, max=hi), N,
                        np.random.default_rng(4))
    assert x.min() >= lo and x.max() <= hi
    a, b = (lo - mu) / sd, (hi - mu) / sd
    phi = lambda z: math.exp(-z * z / 2) / math.sqrt(2 * math.pi)  # noqa: E731
    mean = mu + sd * (phi(a) - phi(b)) / (ndtr(b) - ndtr(a))
    assert abs(x.mean() - mean) < 5 * sd / math.sqrt(N)  # truncated std < sd


def test_sample_truncated_lognormal_bounds_and_reproducible():
    d = Distribution("logNormal", median=1e-6, sigma=1.0, min=5e-7, max=2e-6)
    x = sample_property(d, 10_000, np.random.default_rng(5))
    assert x.min() >= 5e-7 and x.max() <= 2e-6
    # symmetric truncation in ln x keeps the median
    assert abs(np.log(np.median(x)) - math.log(1e-6)) < 5 * math.sqrt(math.pi / 2e4)
    y = sample_property(d, 10_000, np.random.default_rng(5))
    assert np.array_equal(x, y)


def test_truncated_mass():
    # ln x in [ln m - s, ln m + s]: Phi(1) - Phi(-1)
    d = Distribution("logNormal", median=1.0, sigma=0.5, min=math.exp(-0.5), max=math.exp(0.5))
    assert truncated_mass(d) == pytest.approx(ndtr(1.0) - ndtr(-1.0), rel=1e-12)
    # a normal is cut at 0 unless min is given
    assert truncated_mass(Distribution("normal", mean=1.0, std=1.0)) == pytest.approx(ndtr(1.0))


def test_sample_from_config(tmp_path: Path):
    (tmp_path / "constant").mkdir()
    (tmp_path / "constant" / "transportProperties").write_text("nu 1e-6;\n")
    assert not (tmp_path / TRACK_PROPERTIES).exists()
    cfg = load_config(tmp_path, {"particle.diameter": "{ distribution uniform; min 1e-6; "
                                                       "max 2e-6; }"})
    d = sample_property(cfg.particle.diameter, 100, np.random.default_rng(0))
    assert d.shape == (100,) and np.all((d >= 1e-6) & (d <= 2e-6))
