"""Sobol points in numpy, checked against scipy.stats.qmc (the oracle) and by their net property."""

from math import erf

import numpy as np
import pytest
from scipy.stats import qmc

from etendue.engine.sampling.qmc import MAX_DIMENSIONS, Sobol


def test_plain_sequence_equals_scipy():
    """The unscrambled sequence is bit-identical to scipy's Sobol(scramble=False) in all 16
    dimensions for the first 2^14 points, and from an offset (points 5000..5999)."""
    ours = Sobol(MAX_DIMENSIONS).points(0, 2**14)
    reference = qmc.Sobol(MAX_DIMENSIONS, scramble=False).random(2**14)
    np.testing.assert_array_equal(ours.T, reference)
    np.testing.assert_array_equal(Sobol(MAX_DIMENSIONS).points(5000, 1000).T, reference[5000:6000])


def test_randomised_points_are_nets():
    """Linear scrambling + digital shift keeps the (0, m, 1)-net property in every dimension: the first
    2^m points put exactly one point in each interval [k / 2^m, (k + 1) / 2^m) (m = 10)."""
    rng = np.random.default_rng(7)
    x = Sobol(MAX_DIMENSIONS, rng).points(0, 1024)
    for row in x:
        assert np.array_equal(np.sort(np.floor(row * 1024)), np.arange(1024))


def test_randomisations_are_uniform_and_as_good_as_scipys():
    """Randomised points are uniform on average (the mean of a smooth integrand over 64 randomisations
    is unbiased within 4 sigma), and their centred discrepancy is as low as scipy's scrambled Sobol
    (within a factor 1.5 of its median over the same number of randomisations)."""
    f = lambda x: np.prod(1.0 + 0.5 * (x - 0.5), axis=0)  # integral 1 over [0, 1)^d
    estimates, ours, theirs = [], [], []
    for seed in range(64):
        x = Sobol(4, np.random.default_rng(seed)).points(0, 256)
        estimates.append(f(x).mean())
        ours.append(qmc.discrepancy(x.T))
        theirs.append(qmc.discrepancy(qmc.Sobol(4, scramble=True, seed=seed).random(256)))
    estimates = np.array(estimates)
    assert abs(estimates.mean() - 1.0) < 4 * estimates.std(ddof=1) / np.sqrt(64)
    assert np.median(ours) < 1.5 * np.median(theirs)


def test_rqmc_converges_faster_than_monte_carlo():
    """On a smooth integrand the RQMC error falls faster than N^-1/2: the RMS error over 32
    randomisations has a log-log slope steeper than -0.6 from N = 2^6 to 2^12 (plain Monte Carlo: -0.5)."""
    f = lambda x: np.exp(-np.sum((x - 0.3) ** 2, axis=0))
    exact = (np.sqrt(np.pi) / 2 * (erf(0.7) + erf(0.3))) ** 3
    sizes = 2 ** np.arange(6, 13)
    rms = []
    for n in sizes:
        errors = [f(Sobol(3, np.random.default_rng(s)).points(0, n)).mean() - exact for s in range(32)]
        rms.append(np.sqrt(np.mean(np.square(errors))))
    slope = np.polyfit(np.log(sizes), np.log(rms), 1)[0]
    assert slope < -0.6


def test_dimension_limits():
    with pytest.raises(ValueError, match="dimensions"):
        Sobol(MAX_DIMENSIONS + 1)
    with pytest.raises(ValueError, match="dimensions"):
        Sobol(0)
