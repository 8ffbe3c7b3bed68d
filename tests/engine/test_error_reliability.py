"""The error bar's reliability: higher moments of the band totals and the variance's relative error.

References are computed here from the raw samples (numpy's moments of the concatenated data) and from
the sampling distribution of s^2 over many independent replicates, never from the accumulator itself.
"""

import numpy as np
import pytest

from etendue.engine.run.estimators import Accumulator, RandomisedEstimate, variance_rel_error


def _batch(values, pixel, n_pixels):
    return Accumulator.from_samples(n_pixels, pixel, values[None, :], values)


@pytest.mark.parametrize("n_pixels", [1, 3])
def test_merged_moments_equal_those_of_the_pooled_samples(n_pixels):
    """Pebay's pairwise merge of M3, M4 (and the peak) equals the moments of all samples at once, for
    batches of very different magnitudes (the power-of-two rescaling is exercised)."""
    rng = np.random.default_rng(7)
    acc = Accumulator(n_pixels, 1)
    every = []
    for k, scale in enumerate([1e-3, 1.0, 5e2, 3.0, 1e-1]):
        values = rng.exponential(scale, 50 + 17 * k)
        pixel = rng.integers(0, n_pixels, values.size)
        acc.merge(_batch(values, pixel, n_pixels))
        every.append((values, pixel))
    values = np.concatenate([v for v, _ in every])
    pixel = np.concatenate([p for _, p in every])
    for p in range(n_pixels):
        x = values[pixel == p]
        d = x - x.mean()
        m2, m4 = (d**2).sum(), (d**4).sum()
        expected = np.sqrt(((x.size * m4 / m2**2) - (x.size - 3) / (x.size - 1)) / x.size)
        assert acc.total_variance_rel_error[p] == pytest.approx(expected, rel=1e-10)
        assert acc._total_m3[p] * acc.scale**3 == pytest.approx((d**3).sum(), rel=1e-9)
        assert acc.total_peak_share[p] == pytest.approx(x.max() / x.sum(), rel=1e-12)


def test_variance_rel_error_matches_the_spread_of_s2_over_replicates():
    """For exponential samples (kappa = 9) the spread of s^2 over 2000 replicates of n = 1000 gives the
    true relative error of the variance estimate, sqrt((kappa - (n-3)/(n-1)) / n); the per-run estimate
    averages to it within 6 %, as for Gaussian samples (kappa = 3, sqrt(2/n)). (At n = 200 the exponential
    case's estimate is ~10 % low: the sample kurtosis of a skewed law is biased low at small n, one
    reason a target error also asks for a floor of evidence.)"""
    rng = np.random.default_rng(3)
    for draw, kappa in ((rng.exponential, 9.0), (rng.standard_normal, 3.0)):
        n = 1000
        x = draw(size=(2000, n))
        s2 = x.var(axis=1, ddof=1)
        measured = s2.std() / s2.mean()
        theory = np.sqrt((kappa - (n - 3) / (n - 1)) / n)
        assert measured == pytest.approx(theory, rel=0.06)
        d = x - x.mean(axis=1, keepdims=True)
        estimate = variance_rel_error(np.full(2000, n), (d**2).sum(axis=1), (d**4).sum(axis=1))
        assert np.mean(estimate) == pytest.approx(theory, rel=0.06)


def test_heavy_tail_is_flagged_and_light_tail_is_not():
    """One rare bright sample among many small ones (a caustic path) gives a variance relative error
    near 1 and a large peak share; the same count of uniform samples gives sqrt(1.2/n)-ish."""
    n = 10_000
    heavy = np.full(n, 1e-3)
    heavy[1234] = 50.0
    light = np.random.default_rng(1).random(n)
    h = _batch(heavy, np.zeros(n, dtype=np.int64), 1)
    ell = _batch(light, np.zeros(n, dtype=np.int64), 1)
    assert h.total_variance_rel_error[0] > 0.9
    assert h.total_peak_share[0] > 0.8
    assert ell.total_variance_rel_error[0] < 0.02
    assert ell.total_peak_share[0] < 1e-3


def test_undefined_cases_are_nan_not_zero():
    """Fewer than 4 samples, or no spread at all, leave the reliability unknown (NaN)."""
    few = _batch(np.array([1.0, 2.0, 3.0]), np.zeros(3, dtype=np.int64), 1)
    flat = _batch(np.full(10, 2.0), np.zeros(10, dtype=np.int64), 1)
    dark = _batch(np.zeros(10), np.zeros(10, dtype=np.int64), 1)
    assert np.isnan(few.total_variance_rel_error[0])
    assert np.isnan(flat.total_variance_rel_error[0])
    assert np.isnan(dark.total_variance_rel_error[0]) and np.isnan(dark.total_peak_share[0])


def test_randomised_estimate_reliability_comes_from_the_randomisation_means():
    """RQMC's error bar is the spread of R means; its reliability is that of R values."""
    rng = np.random.default_rng(5)
    est = RandomisedEstimate(1, 1, 16)

    class Task:
        pixel_start = 0

    means = []
    for r in range(16):
        values = rng.normal(1.0, 0.1, 64)
        means.append(values.mean())
        Task.randomisation = r
        est.merge_task(_batch(values, np.zeros(64, dtype=np.int64), 1), Task)
    m = np.array(means)
    d = m - m.mean()
    expected = variance_rel_error(16, (d**2).sum(), (d**4).sum())
    assert est.total_variance_rel_error[0] == pytest.approx(float(expected), rel=1e-10)
    assert 0.2 < est.total_variance_rel_error[0] < 1.0
