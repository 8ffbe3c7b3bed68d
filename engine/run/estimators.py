"""Mergeable Monte-Carlo estimators: streaming mean and variance per pixel and per bin.

Each accumulator holds, per pixel, the sample count n, the mean and the sum of squared deviations M2
(Welford), both for every spectral bin and for the band total. Batches are reduced to their own
(n, mean, M2) and merged with Chan et al.'s pairwise update

    n = n_a + n_b,  delta = mean_b - mean_a,  mean = mean_a + delta n_b / n,
    M2 = M2_a + M2_b + delta^2 n_a n_b / n,

which is exact in arithmetic and, applied in task order, bit-reproducible however tasks were
scheduled. The standard error of the mean is sqrt(M2 / (n (n - 1))).

**How far the error bar can be trusted.** For the band totals the accumulator also keeps the third
and fourth central-moment sums M3, M4 (merged with Pebay's 2008 pairwise formulas, the same exactness
and order as M2) and the largest single-sample magnitude. From them :func:`variance_rel_error` gives
the estimated relative standard error of the variance estimate s^2,

    Var(s^2) = (mu_4 - sigma^4 (n - 3) / (n - 1)) / n   (the finite-sample variance of s^2),
    r = sqrt(Var(s^2)) / sigma^2 = sqrt((kappa - (n - 3) / (n - 1)) / n),   kappa = mu_4 / sigma^4,

with mu_4 and sigma^2 estimated by M4 / n and M2 / n. r ~ sqrt(2 / n) for Gaussian samples; a heavy
tail (a rare bright path: a caustic) makes kappa, and so r, large. The error bar sigma / sqrt(n) then
has a relative uncertainty of about r / 2. r says nothing of a tail no sample has reached yet; the
peak share (largest single sample / sum of all) is the companion indicator of one sample dominating.

**When an error bar is trusted** (:func:`trusted`): its variance estimate has an estimated relative
error r <= :data:`TRUSTED_VARIANCE_REL_ERROR` (0.5: the error bar good to about 25 %), no single sample
carries more than :data:`TRUSTED_PEAK_SHARE` (10 %) of the estimate (so about ten samples of the largest
size have been seen), and at least :data:`TRUSTED_NONZERO` (10) samples were non-zero. An image's RMS
error is trusted when pixels trusted so carry 90 % of it (:func:`headline`). Below 2 samples,
or with no non-zero sample, the error bar itself is unknown (NaN), never 0: a run whose samples all
missed says nothing about what it missed.

Statistics are kept in units of a power-of-two ``scale`` near the largest magnitude seen, so squared
deviations neither overflow (values up to the float64 limit) nor underflow (values down to 1e-300):
rescaling by a power of two is exact. An accumulator that has seen only zeros has scale 0.
"""

import math

import numpy as np

from ..jit import per_ray, ray_loop

TRUSTED_VARIANCE_REL_ERROR = 0.5
TRUSTED_PEAK_SHARE = 0.1
TRUSTED_NONZERO = 10
TRUSTED_IMAGE_SHARE = 0.9


@per_ray
def _run_end(pixel, start):
    """Where the run of samples of pixel ``pixel[start]`` that begins at ``start`` ends (exclusive)."""
    stop = start + 1
    while stop < pixel.shape[0] and pixel[stop] == pixel[start]:
        stop += 1
    return stop


@ray_loop
def _batch_moments(pixel, values, totals, count, nonzero, mean, m2, total_mean, total_m2, total_m3, total_m4,
                   total_peak, drift):
    """One batch's per-pixel statistics, written into the zeroed arrays of an :class:`Accumulator`: samples
    ``values`` (bins, k) and ``totals`` (k,) of pixels ``pixel`` (k,), in units of the returned scale (the
    power of two above their largest magnitude, 0 if all are 0: dividing by it is exact).

    Means by the corrected two-pass algorithm (Chan, Golub & LeVeque 1983): a first pass sums, a second
    sums the deviations d from that mean and their powers; M2 = sum d^2 - (sum d)^2 / n, and the mean moves
    by (sum d) / n (the first pass's rounding, removed). M3 and M4, which only judge the error bar, are
    taken about the first pass's mean. ``drift`` (P, bins + 1), zeroed, holds the sums of deviations."""
    bins, k = values.shape
    peak = 0.0
    for j in range(k):
        peak = max(peak, abs(totals[j]))
    for b in range(bins):  # bin by bin: the rows of ``values`` are contiguous
        for j in range(k):
            peak = max(peak, abs(values[b, j]))
    if not peak > 0.0:
        for j in range(k):
            count[pixel[j]] += 1
        return 0.0
    _, exponent = math.frexp(peak)
    scale = math.ldexp(1.0, exponent)
    # x * (1 / scale) is x / scale exactly where 1 / scale is finite (both are scalings by a power of two,
    # rounded once); below 2^-1023 only the division is.
    inv = 1.0 / scale
    exact = math.isfinite(inv)
    # Samples of one pixel come in runs (a task's samples are grouped by pixel): sums are kept in
    # registers along a run and added to the pixel's at its end.
    start = 0
    while start < k:
        p, stop = pixel[start], _run_end(pixel, start)
        count[p] += stop - start
        total_sum = 0.0
        for j in range(start, stop):
            total = totals[j] * inv if exact else totals[j] / scale
            nonzero[p] += total != 0.0
            total_sum += total
            total_peak[p] = max(total_peak[p], abs(total))
        total_mean[p] += total_sum
        for b in range(bins):
            row_sum = 0.0
            for j in range(start, stop):
                row_sum += values[b, j] * inv if exact else values[b, j] / scale
            mean[p, b] += row_sum
        start = stop
    for p in range(count.shape[0]):
        if count[p]:
            total_mean[p] /= count[p]
            for b in range(bins):
                mean[p, b] /= count[p]
    start = 0
    while start < k:
        p, stop = pixel[start], _run_end(pixel, start)
        centre = total_mean[p]
        d_sum = d2_sum = d3_sum = d4_sum = 0.0
        for j in range(start, stop):
            d = (totals[j] * inv if exact else totals[j] / scale) - centre
            d2 = d * d
            d_sum += d
            d2_sum += d2
            d3_sum += d2 * d
            d4_sum += d2 * d2
        drift[p, bins] += d_sum
        total_m2[p] += d2_sum
        total_m3[p] += d3_sum
        total_m4[p] += d4_sum
        for b in range(bins):
            centre = mean[p, b]
            e_sum = e2_sum = 0.0
            for j in range(start, stop):
                e = (values[b, j] * inv if exact else values[b, j] / scale) - centre
                e_sum += e
                e2_sum += e * e
            drift[p, b] += e_sum
            m2[p, b] += e2_sum
        start = stop
    for p in range(count.shape[0]):
        if count[p]:
            n = count[p]
            total_m2[p] = max(total_m2[p] - drift[p, bins] ** 2 / n, 0.0)
            total_mean[p] += drift[p, bins] / n
            for b in range(bins):
                m2[p, b] = max(m2[p, b] - drift[p, b] ** 2 / n, 0.0)
                mean[p, b] += drift[p, b] / n
    return scale


def variance_rel_error(count, m2, m4):
    """Estimated relative standard error of the sample variance (see the module docstring).

    ``count`` (n), ``m2``, ``m4`` (sums of squared and fourth-power deviations) per pixel, any
    consistent unit. NaN where it cannot be estimated (n < 4, or every sample equal: a zero variance
    has no relative error to speak of).
    """
    n = np.asarray(count, dtype=np.float64)
    m2, m4 = np.asarray(m2, dtype=np.float64), np.asarray(m4, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        kurtosis = n * m4 / (m2 * m2)
        r2 = (kurtosis - (n - 3.0) / (n - 1.0)) / n
        return np.where((n >= 4) & (m2 > 0), np.sqrt(np.maximum(r2, 0.0)), np.nan)


def trusted(rel, variance_rel_error, peak_share, nonzero):
    """Whether error bars can be trusted (module docstring), elementwise: a finite relative error
    ``rel`` whose variance estimate has r <= TRUSTED_VARIANCE_REL_ERROR, a peak share <=
    TRUSTED_PEAK_SHARE and at least TRUSTED_NONZERO non-zero samples."""
    rel, r = np.asarray(rel, dtype=np.float64), np.asarray(variance_rel_error, dtype=np.float64)
    peak = np.asarray(peak_share, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return (np.isfinite(rel) & np.isfinite(r) & (r <= TRUSTED_VARIANCE_REL_ERROR)
                & (peak <= TRUSTED_PEAK_SHARE) & (np.asarray(nonzero) >= TRUSTED_NONZERO))


def headline(estimate):
    """An observation's relative standard error and whether it can be trusted: (rel, trusted); the one
    place that computes a reading's ``rel_error`` (and a run's, for its target and progress).

    ``estimate``: an :class:`Accumulator` or :class:`RandomisedEstimate`, whose per-pixel (P,)
    ``count``, ``nonzero``, ``total_mean``, ``total_error``, ``total_variance_rel_error`` and
    ``total_peak_share`` are used. One pixel: rel = error / |mean|, trusted by :func:`trusted`. An image: rel is
    the RMS of error / |mean| over lit pixels (>= 2 samples, mean != 0); it is trusted when the pixels
    whose own error bars are trusted carry at least TRUSTED_IMAGE_SHARE of the sum of the relative
    variances v_p = (error_p / mean_p)^2, and the mean of the v_p, each estimated independently with
    relative error r_p, has the relative error sqrt(sum (v_p r_p)^2) / sum v_p <=
    TRUSTED_VARIANCE_REL_ERROR; never while a sampled pixel has a single sample. rel is inf without
    signal and NaN where no error is known.
    """
    count, nonzero = np.asarray(estimate.count), np.asarray(estimate.nonzero)
    mean = np.asarray(estimate.total_mean, dtype=np.float64)
    error = np.asarray(estimate.total_error, dtype=np.float64)
    r = np.asarray(estimate.total_variance_rel_error, dtype=np.float64)
    peak = np.asarray(estimate.total_peak_share, dtype=np.float64)
    lit = (count > 1) & (mean != 0)
    if not lit.any():
        return (np.inf if (count > 1).any() else np.nan), False
    v = (error[lit] / mean[lit]) ** 2
    rel = float(np.sqrt(np.mean(v)))
    if count.size == 1:
        return rel, bool(trusted(rel, r[0], peak[0], nonzero[0]))
    if (count == 1).any() or not v.sum() > 0:
        return rel, False
    good = trusted(np.sqrt(v), r[lit], peak[lit], nonzero[lit])
    combined = np.sqrt(np.sum((v * r[lit]) ** 2)) / v.sum()
    return rel, bool(v[good].sum() >= TRUSTED_IMAGE_SHARE * v.sum() and combined <= TRUSTED_VARIANCE_REL_ERROR)


class Totals:
    """The per-pixel statistics of an estimate's band totals, each computed once: ``count``, ``nonzero``,
    ``total_mean``, ``total_error``, ``total_variance_rel_error``, ``total_peak_share`` (P,), as
    :func:`headline` and a Reading read them. ``estimate``: an :class:`Accumulator` or
    :class:`RandomisedEstimate`, whose properties recompute these on every access (each a pass over every
    pixel: tens of ms for a megapixel image)."""

    def __init__(self, estimate):
        self.count, self.nonzero = np.asarray(estimate.count), np.asarray(estimate.nonzero)
        self.total_mean, self.total_error = estimate.total_mean, estimate.total_error
        self.total_variance_rel_error = estimate.total_variance_rel_error
        self.total_peak_share = estimate.total_peak_share


class Accumulator:
    """Per-pixel statistics of per-sample values (spectral (P, bins) and total (P,)).

    For the totals also M3, M4 and the largest |sample|, for the error bar's reliability.
    """

    def __init__(self, n_pixels, bins):
        self.count = np.zeros(n_pixels, dtype=np.int64)
        self.nonzero = np.zeros(n_pixels, dtype=np.int64)
        self.scale = 0.0  # 0 until a non-zero value arrives
        self._mean = np.zeros((n_pixels, bins))
        self._m2 = np.zeros((n_pixels, bins))
        self._total_mean = np.zeros(n_pixels)
        self._total_m2 = np.zeros(n_pixels)
        self._total_m3 = np.zeros(n_pixels)
        self._total_m4 = np.zeros(n_pixels)
        self._total_peak = np.zeros(n_pixels)

    @classmethod
    def from_samples(cls, n_pixels, pixel, values, totals):
        """Statistics of one batch: ``values`` (bins, k) and ``totals`` (k,) for samples of ``pixel``
        (:func:`_batch_moments`)."""
        acc = cls(n_pixels, values.shape[0])
        acc.scale = _batch_moments(np.ascontiguousarray(pixel, dtype=np.int64),
                                   np.ascontiguousarray(values, dtype=np.float64),
                                   np.ascontiguousarray(totals, dtype=np.float64), acc.count, acc.nonzero,
                                   acc._mean, acc._m2, acc._total_mean, acc._total_m2, acc._total_m3,
                                   acc._total_m4, acc._total_peak, np.zeros((n_pixels, values.shape[0] + 1)))
        return acc

    def _rescale(self, scale):
        """Express the statistics in units of ``scale`` (a power of two >= self.scale > 0): exact."""
        if scale != self.scale and self.scale == 0:
            # Only zeros so far: every statistic is 0 in any unit. Not multiplied by 0: a megapixel
            # many-bin accumulator's first merge would touch all of its (still unmapped) memory.
            self.scale = scale
        elif scale != self.scale:
            ratio = self.scale / scale
            self._mean *= ratio
            self._total_mean *= ratio
            self._m2 *= ratio * ratio
            self._total_m2 *= ratio * ratio
            self._total_m3 *= ratio**3
            self._total_m4 *= ratio**4
            self._total_peak *= ratio
            self.scale = scale

    def merge(self, other, start=0):
        """Merge ``other`` (covering pixels ``start`` .. ``start + len(other)``) into this one."""
        scale = max(self.scale, other.scale)
        if scale > 0:
            self._rescale(scale)
        ratio = other.scale / scale if scale > 0 else 0.0
        sl = slice(start, start + len(other.count))
        na, nb = self.count[sl].astype(np.float64), other.count.astype(np.float64)
        n = na + nb
        with np.errstate(divide="ignore", invalid="ignore"):
            fb = np.where(n > 0, nb / n, 0.0)
            cross = np.where(n > 0, na * nb / n, 0.0)
        delta = other._mean * ratio - self._mean[sl]
        self._mean[sl] += delta * fb[:, None]
        self._m2[sl] += other._m2 * (ratio * ratio) + delta**2 * cross[:, None]
        dt = other._total_mean * ratio - self._total_mean[sl]
        m2a, m3a = self._total_m2[sl], self._total_m3[sl]
        m2b, m3b = other._total_m2 * ratio**2, other._total_m3 * ratio**3
        with np.errstate(divide="ignore", invalid="ignore"):  # Pebay (2008), eqs. 2.1-2.3 for p = 3, 4
            inv = np.where(n > 0, 1.0 / n, 0.0)
            self._total_m4[sl] += (other._total_m4 * ratio**4 + dt**4 * cross * (na * na - na * nb + nb * nb) * inv**2
                                   + 6.0 * dt**2 * (na * na * m2b + nb * nb * m2a) * inv**2
                                   + 4.0 * dt * (na * m3b - nb * m3a) * inv)
            self._total_m3[sl] += (m3b + dt**3 * cross * (na - nb) * inv
                                   + 3.0 * dt * (na * m2b - nb * m2a) * inv)
        self._total_mean[sl] += dt * fb
        self._total_m2[sl] += m2b + dt**2 * cross
        np.maximum(self._total_peak[sl], other._total_peak * ratio, out=self._total_peak[sl])
        self.count[sl] += other.count
        self.nonzero[sl] += other.nonzero

    def merge_task(self, other, task):
        """Merge the Accumulator of a session task (it covers the task's pixel tile)."""
        self.merge(other, task.pixel_start)

    def _error(self, m2):
        """sqrt(M2 / (n (n - 1))) per pixel; NaN (unknown) with fewer than 2 samples or no non-zero one."""
        known = ((self.count > 1) & (self.nonzero > 0)).reshape((-1,) + (1,) * (m2.ndim - 1))
        n = self.count.astype(np.float64).reshape(known.shape)
        error = np.maximum(m2, 0.0)  # in place from here: one (P, bins) array, not five
        with np.errstate(divide="ignore", invalid="ignore"):
            error /= n * (n - 1)
        np.sqrt(error, out=error)
        error *= self.scale
        np.copyto(error, np.nan, where=~known)
        return error

    @property
    def mean(self):
        """Spectral means (P, bins)."""
        return self._mean * self.scale

    @property
    def total_mean(self):
        """Means of the band totals (P,)."""
        return self._total_mean * self.scale

    @property
    def m2(self):
        """Sums of squared deviations of the spectral values (P, bins), in value units squared."""
        return self._m2 * self.scale**2

    @property
    def error(self):
        """Standard error of the spectral means (P, bins)."""
        return self._error(self._m2)

    @property
    def total_error(self):
        """Standard error of the total means (P,)."""
        return self._error(self._total_m2)

    @property
    def total_variance_rel_error(self):
        """Estimated relative standard error of each pixel's total variance estimate (P,); NaN where
        it cannot be estimated (:func:`variance_rel_error`)."""
        return variance_rel_error(self.count, self._total_m2, self._total_m4)

    @property
    def total_peak_share(self):
        """Largest single-sample |total| over the sum of the totals, n |mean| (P, at most 1): 1 / n for
        equal samples, near 1 when one sample carries the estimate; NaN with no signal."""
        n = self.count.astype(np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            share = self._total_peak / (n * np.abs(self._total_mean))
        return np.where((n > 0) & (self._total_mean != 0), np.minimum(share, 1.0), np.nan)


class RandomisedEstimate:
    """Randomised quasi-Monte Carlo: R independent randomisations, each an Accumulator of its points.

    The estimate is the mean of the randomisations' means and its standard error the spread of
    those means, s_R / sqrt(R): the per-sample variance of quasi-random points says nothing about
    the error, the independence of the randomisations does. Randomisations with no sample yet (an
    observation stopped early) are left out; with fewer than two, the error is the pooled samples'
    plain Monte-Carlo error (an overestimate). Exposes the same statistics as :class:`Accumulator`.
    """

    def __init__(self, n_pixels, bins, randomisations):
        self.parts = [Accumulator(n_pixels, bins) for _ in range(randomisations)]

    def merge_task(self, other, task):
        self.parts[task.randomisation].merge(other, task.pixel_start)

    @property
    def count(self):
        return sum(p.count for p in self.parts)

    @property
    def nonzero(self):
        return sum(p.nonzero for p in self.parts)

    def _spread(self, mean_name, error_name):
        """Per pixel, the mean and spread of the randomisations that have reached it (a partial image's
        pixels may have different ones); pixels reached by fewer than two get the pooled estimate."""
        counts = np.array([p.count for p in self.parts])  # (R, P)
        reached = counts > 0
        n = reached.sum(axis=0)
        values = np.array([getattr(p, mean_name) for p in self.parts])  # (R, P) or (R, P, bins)
        mask = reached.reshape(reached.shape + (1,) * (values.ndim - 2))
        used = np.maximum(n, 1).reshape(n.shape + (1,) * (values.ndim - 2))
        mean = np.where(mask, values, 0.0).sum(axis=0) / used
        spread = np.sqrt(np.where(mask, (values - mean) ** 2, 0.0).sum(axis=0) / np.maximum(used - 1, 1) / used)
        dark = (sum(p.nonzero for p in self.parts) == 0).reshape(spread.shape[:1] + (1,) * (spread.ndim - 1))
        spread = np.where(dark, np.nan, spread)  # no non-zero sample: the error is unknown
        few = n < 2
        if few.any():
            pooled = Accumulator(counts.shape[1], self.parts[0]._mean.shape[1])
            for p in self.parts:
                if p.count.sum() > 0:
                    pooled.merge(p)
            mean[few], spread[few] = getattr(pooled, mean_name)[few], getattr(pooled, error_name)[few]
        return mean, spread

    @property
    def mean(self):
        return self._spread("mean", "error")[0]

    @property
    def error(self):
        return self._spread("mean", "error")[1]

    @property
    def total_mean(self):
        return self._spread("total_mean", "total_error")[0]

    @property
    def total_error(self):
        return self._spread("total_mean", "total_error")[1]

    @property
    def total_variance_rel_error(self):
        """Relative error of the variance of the randomisations' means (the error bar's basis), from
        their fourth moment (:func:`variance_rel_error` over the R means; NaN with fewer than 4)."""
        counts = np.array([p.count for p in self.parts])  # (R, P)
        reached = counts > 0
        values = np.array([p.total_mean for p in self.parts])
        n = reached.sum(axis=0)
        mean = np.where(reached, values, 0.0).sum(axis=0) / np.maximum(n, 1)
        d = np.where(reached, values - mean, 0.0)
        return variance_rel_error(n, (d**2).sum(axis=0), (d**4).sum(axis=0))

    @property
    def total_peak_share(self):
        """Largest single-sample |total| of any randomisation over the pooled sum of totals."""
        count = self.count.astype(np.float64)
        peak = np.max([p._total_peak * p.scale for p in self.parts], axis=0)
        mean = self.total_mean
        with np.errstate(divide="ignore", invalid="ignore"):
            share = peak / (count * np.abs(mean))
        return np.where((count > 0) & (mean != 0), np.minimum(share, 1.0), np.nan)
