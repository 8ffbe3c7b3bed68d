"""Convergence report: what accuracy costs in time, for every sampling strategy of an observer, measured.

**Replicates.** Each strategy that applies to the observer (its ``strategies``: cone / targeted for
fibres; uniform, cosine, targeted for pixels and CCDs), with plain pseudo-random and with randomised
quasi-random points (RQMC), is observed at a geometric series of sample counts N, R >= 8 times at each
N with separate seeds (every run its own seed, so no two runs share a random number or, for RQMC, a
scrambling). A run's value x is its band total (power; radiance for observers without étendue; summed
over a CCD's pixels). At each N the report keeps

* the *measured* relative error m = s / |x_bar|, with s the standard deviation (ddof 1) of the R
  replicate values: an estimate of the true standard error of one run of N samples, whatever the runs'
  own error bars say. If the replicate values are normal (the central-limit regime), (R - 1) s^2 /
  sigma^2 is chi-square with k = R - 1 degrees of freedom, so sigma / |x_bar| lies in
  [m sqrt(k / chi2_k(1 - a/2)), m sqrt(k / chi2_k(a/2))] with confidence 1 - a (95 %): the error bar
  of the plotted point;
* the mean *self-reported* relative error, mean(sigma_i) / |x_bar|, from the runs' own standard errors:
  drawn beside the measured one. Where the two disagree beyond the interval the error bars cannot be
  trusted at that N (``sigma_trusted`` false);
* the heavy-tail indicators of the runs (:mod:`.estimators`): the largest single sample's share of a
  run's total (the maximum over the replicates) and the estimated relative error of a run's variance
  estimate (the median over the replicates).

**Slope.** ln m is fitted against ln N by weighted least squares. Under the same normality ln s has
variance psi'(k/2) / 4 (psi' the trigamma function: ln chi2_k has variance psi'(k/2)), known without
looking at the data, so the fit's slope b has a known standard error and a 95 % interval
b +/- 1.96 se. (A bootstrap over 8 replicates would resample from 8 values: it underestimates a spread
and cannot see a tail the replicates have not reached, while the chi-square weights are exact in the
regime being tested.) The fit's goodness, chi^2 = sum of squared normalised residuals (n - 2 degrees of
freedom), must also stay below its 99 % quantile: an error curve that jumps (a rare bright path arriving
in one replicate) is not falling like N^-1/2 even if its average slope is.

**Asymptotic regime.** A point is *reliable* when no heavy-tail indicator is beyond its limit
(``MAX_PEAK_SHARE``, ``MAX_VARIANCE_REL_ERROR``). A strategy is *asymptotic* from the first point of
the longest run of at least ``MIN_POINTS`` consecutive reliable points ending at the largest N whose
fit is consistent: plain Monte Carlo with slope -1/2 inside the interval and an acceptable chi^2; RQMC
with -1/2 or steeper (the interval reaches -1/2 or below; its error jumps from one N to the next more
than a normal spread allows, so the chi^2 does not apply). Otherwise it is *pre-asymptotic*: it gets
no forecast and the summary says why (the slope and its interval, the scatter, the heavy-tail
indicators, the N where the self-reported error is outside the measured interval). When no replicate
reaches a rare path, no statistic can see it: the indicators say only what the samples show. With
95 % intervals a smooth strategy is flagged about one time in twenty. A strategy whose replicates all
read the same non-zero value has *zero variance* (and is recommended); all zeros is *no signal*.

**Forecasts and efficiency** (asymptotic strategies only). Plain Monte Carlo: m^2 N = C^2 is constant,
pooled over the regime's n points as C_hat^2 = mean(m_i^2 N_i), n (R - 1) C_hat^2 / C^2 being
chi-square with n (R - 1) degrees of freedom; the time to a relative error e is t_e = c C^2 / e^2, with
c the seconds per sample of the largest N, and its range is the chi-square interval of C^2. Efficiency
1 / (m^2 t) = 1 / (C^2 c) (1/s), with the same interval. RQMC: the fitted line
ln m = a + b (ln N - mean ln N) gives ln N_e, and its range is the delta-method 95 % interval from the
fit's errors (a, b uncorrelated once centred); efficiency is that of the largest N (it grows with N),
with the chi-square interval of its m^2. Pre-asymptotic strategies get the efficiency of their largest
N with the interval, for information only. Wall times are medians over the replicates.

**Recommendation.** The most efficient asymptotic strategy is recommended if its efficiency interval
does not overlap any other asymptotic strategy's; otherwise the report says "no clear winner" and names
those it cannot separate; with no asymptotic strategy it recommends none.

:func:`write` saves the points, the replicates and the summary as CSV and the log-log plots (error
against samples and against time) as PNG (matplotlib, imported only there).
"""

import csv
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..run.session import Session

TARGETS = (1e-2, 1e-3, 1e-4)
CONFIDENCE = 0.95  # of every interval but the goodness of fit's
FIT_LEVEL = 0.99  # chi^2 of the fit's residuals must stay below this quantile
MIN_REPLICATES = 8
MIN_POINTS = 4
# Heavy-tail limits of a reliable point: no sample of any replicate carries more than 5 % of its run's
# total (k rare hits give a share ~1/k: the central-limit regime needs ~20 of them; a run of fewer than
# 20 samples never qualifies), and, for plain Monte Carlo, the median run's variance estimate is
# uncertain by at most 30 % (its error bar by ~15 %). An RQMC run's variance comes from the means of its
# 16 randomisations, whose spread is heavy-tailed even for smooth integrands (a median relative error
# of 0.9 on a fibre filled by an emitting sphere): it is reported, not used.
MAX_PEAK_SHARE = 0.05
MAX_VARIANCE_REL_ERROR = 0.3
_Z = 1.959963984540054  # the standard normal's 97.5 % quantile (CONFIDENCE two-sided)


# --- the chi-square distribution (numpy has none; scipy is no engine dependency) -------------------

def _regularised_gamma(a, x):
    """P(a, x), the regularised lower incomplete gamma function (series below a + 1, else Lentz's
    continued fraction for Q = 1 - P; Numerical Recipes 6.2), to ~1e-14."""
    if x <= 0:
        return 0.0
    log_prefactor = a * math.log(x) - x - math.lgamma(a)
    if x < a + 1.0:
        term = total = 1.0 / a
        n = a
        while abs(term) > 1e-16 * abs(total):
            n += 1.0
            term *= x / n
            total += term
        return total * math.exp(log_prefactor)
    b, c, d = x + 1.0 - a, 1e300, 1.0 / (x + 1.0 - a)
    h = d
    for i in range(1, 1000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = 1e-300 if abs(d) < 1e-300 else d
        c = b + an / c
        c = 1e-300 if abs(c) < 1e-300 else c
        d = 1.0 / d
        h *= d * c
        if abs(d * c - 1.0) < 1e-16:
            break
    return 1.0 - math.exp(log_prefactor) * h


@lru_cache(maxsize=None)
def chi2_quantile(p, dof):
    """The p-quantile of the chi-square distribution with ``dof`` degrees of freedom (bisection on
    P(dof/2, x/2) to a relative 1e-12)."""
    low, high = 0.0, max(1.0, dof)
    while _regularised_gamma(0.5 * dof, 0.5 * high) < p:
        high *= 2.0
    while high - low > 1e-12 * high:
        middle = 0.5 * (low + high)
        low, high = (middle, high) if _regularised_gamma(0.5 * dof, 0.5 * middle) < p else (low, middle)
    return 0.5 * (low + high)


def _trigamma_half(k):
    """psi'(k / 2) for an integer k >= 1, in closed form: psi'(n) = pi^2/6 - sum_{j<n} 1/j^2 and
    psi'(n + 1/2) = pi^2/2 - 4 sum_{j<=n} 1/(2j - 1)^2."""
    if k % 2 == 0:
        return math.pi**2 / 6 - sum(1.0 / j**2 for j in range(1, k // 2))
    return math.pi**2 / 2 - 4.0 * sum(1.0 / (2 * j - 1) ** 2 for j in range(1, (k - 1) // 2 + 1))


def log_spread_sigma(replicates):
    """Standard deviation of ln s for the standard deviation s of ``replicates`` normal values:
    sqrt(psi'(k/2)) / 2 with k = replicates - 1 (0.287 for 8, about 1 / sqrt(2 k) for many)."""
    return math.sqrt(_trigamma_half(int(replicates) - 1)) / 2.0


# --- the runs ---------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Run:
    """One replicate: a strategy's observation of ``samples`` samples with its own ``seed``.

    ``value`` and ``error``: the band total and its self-reported standard error (W, or W/m^2/sr for
    observers without étendue); ``peak_share`` and ``variance_rel_error`` as the Reading gives them.
    """

    strategy: str
    quasi_random: bool
    samples: int
    seed: int
    value: float
    error: float
    seconds: float
    peak_share: float = float("nan")
    variance_rel_error: float = float("nan")

    @property
    def label(self):
        return f"{self.strategy}{' + RQMC' if self.quasi_random else ''}"


def sample_counts(max_samples, min_samples=None, points=7):
    """``points`` sample counts spaced geometrically from ``min_samples`` (default max / 64) to
    ``max_samples``, multiples of 16 (an RQMC run's 16 randomisations get equal shares)."""
    max_samples, points = int(max_samples), int(points)
    min_samples = max(16, max_samples // 64) if min_samples is None else int(min_samples)
    if points < MIN_POINTS:
        raise ValueError(f"points must be an integer >= {MIN_POINTS} (a slope needs them), got {points}")
    if min_samples < 16:
        raise ValueError(f"min_samples must be an integer >= 16, got {min_samples}")
    if max_samples < 2 * min_samples:
        raise ValueError(f"max_samples must be at least twice min_samples ({min_samples}), got {max_samples}")
    counts = np.geomspace(min_samples, max_samples, points)
    counts = sorted({int(16 * max(1, round(n / 16))) for n in counts})
    if len(counts) < MIN_POINTS:
        raise ValueError(f"min_samples {min_samples} .. max_samples {max_samples} hold fewer than "
                         f"{MIN_POINTS} distinct multiples of 16")
    return counts


def _total(reading):
    """A reading's band total and its standard error (summed over an image's pixels)."""
    value = reading.power_W if reading.power_W is not None else reading.radiance_W_m2_sr
    error = reading.power_error_W if reading.power_W is not None else reading.radiance_error_W_m2_sr
    return float(np.sum(value)), float(np.sqrt(np.sum(np.square(error))))


def runs(scene, observer, sample_counts, band, replicates=MIN_REPLICATES, seed=0, threads=2, runner=None,
         strategies=None, quasi_random=(False, True), progress=None):
    """Observe ``observer`` ``replicates`` times with each strategy x ``quasi_random`` at each of
    ``sample_counts`` (``runner``: where the tasks run, as in :meth:`Session.run`; on a Dask cluster the
    times are the cluster's).

    Run i (in the order strategy, plain/RQMC, count, replicate) has seed ``seed + 1 + i`` (mod 2^64).
    ``strategies``: a subset of ``observer.strategies`` (default all). ``progress(label, samples)``
    is called after each sample count's replicates.
    """
    replicates = int(replicates)
    if replicates < MIN_REPLICATES:
        raise ValueError(f"replicates must be an integer >= {MIN_REPLICATES}, got {replicates}")
    chosen = observer.strategies if strategies is None else tuple(strategies)
    unknown = [s for s in chosen if s not in observer.strategies]
    if unknown:
        raise ValueError(f"strategies {unknown} do not apply to a {observer.kind} (it has {observer.strategies})")
    out, index = [], 0
    for strategy in chosen:
        variant = observer.with_sampling(strategy)
        for quasi in quasi_random:
            for n in sample_counts:
                for _ in range(replicates):
                    index += 1
                    run_seed = (int(seed) + index) % 2**64
                    session = Session(scene, variant, band=band, seed=run_seed, threads=threads,
                                      quasi_random=quasi)
                    reading = session.run(int(n), runner=runner)
                    value, error = _total(reading)
                    out.append(Run(strategy, bool(quasi), reading.samples, run_seed, value, error, reading.seconds,
                                   float(np.nanmax(reading.peak_share)) if np.any(np.isfinite(reading.peak_share))
                                   else float("nan"),
                                   float(np.nanmedian(reading.variance_rel_error))
                                   if np.any(np.isfinite(reading.variance_rel_error)) else float("nan")))
                if progress is not None:
                    progress(out[-1].label, out[-1].samples)
    return out


# --- points, fits, the table ------------------------------------------------------------------------

@dataclass(frozen=True)
class Point:
    """The R replicates of one strategy at one sample count (see the module docstring)."""

    label: str
    quasi_random: bool
    samples: int
    replicates: int
    mean: float
    measured: float  # relative spread of the replicate values (NaN without signal)
    measured_low: float
    measured_high: float
    reported: float  # mean self-reported standard error / |mean|
    seconds: float  # median wall time of a run (robust to a shared machine's load spikes)
    peak_share: float  # largest over the replicates
    variance_rel_error: float  # median over the replicates

    @property
    def usable(self):
        return bool(np.isfinite(self.measured) and self.measured > 0)

    @property
    def heavy_tailed(self):
        """A heavy-tail indicator is beyond its limit (MAX_PEAK_SHARE; MAX_VARIANCE_REL_ERROR, plain only)."""
        return bool(self.peak_share > MAX_PEAK_SHARE
                    or (not self.quasi_random and self.variance_rel_error > MAX_VARIANCE_REL_ERROR))

    @property
    def reliable(self):
        """Usable, and no heavy-tail indicator beyond its limit."""
        return self.usable and not self.heavy_tailed

    @property
    def sigma_trusted(self):
        """The self-reported error lies inside the measured one's interval."""
        return self.usable and self.measured_low <= self.reported <= self.measured_high


def points(all_runs):
    """One Point per (strategy, sample count), in the order of the runs."""
    groups = {}
    for r in all_runs:
        groups.setdefault((r.label, r.samples), []).append(r)
    out = []
    for (label, n), group in groups.items():
        values = np.array([r.value for r in group])
        k = len(group) - 1
        mean = float(values.mean())
        with np.errstate(divide="ignore", invalid="ignore"):
            measured = float(values.std(ddof=1) / abs(mean)) if k > 0 and mean != 0 else float("nan")
            reported = float(np.mean([r.error for r in group]) / abs(mean)) if mean != 0 else float("nan")
        low = measured * math.sqrt(k / chi2_quantile(0.5 + 0.5 * CONFIDENCE, k)) if k > 0 else float("nan")
        high = measured * math.sqrt(k / chi2_quantile(0.5 - 0.5 * CONFIDENCE, k)) if k > 0 else float("nan")
        peaks = [r.peak_share for r in group if np.isfinite(r.peak_share)]
        variance_errors = [r.variance_rel_error for r in group if np.isfinite(r.variance_rel_error)]
        out.append(Point(label, group[0].quasi_random, n, len(group), mean, measured, low, high, reported,
                         float(np.median([r.seconds for r in group])), max(peaks, default=float("nan")),
                         float(np.median(variance_errors)) if variance_errors else float("nan")))
    return out


@dataclass(frozen=True)
class Fit:
    """Weighted least-squares line ln m = intercept + slope (ln N - centre) through points."""

    slope: float
    slope_error: float
    intercept: float
    intercept_error: float
    centre: float
    chi2: float
    dof: int

    @property
    def slope_low(self):
        return self.slope - _Z * self.slope_error

    @property
    def slope_high(self):
        return self.slope + _Z * self.slope_error

    @property
    def fits(self):
        """The residuals are no larger than the error bars allow (chi^2 below its FIT_LEVEL quantile)."""
        return self.dof < 1 or self.chi2 <= chi2_quantile(FIT_LEVEL, self.dof)

    def consistent(self, quasi_random):
        """Plain: falls like N^-1/2 within the interval, and fits. RQMC: falls at least as fast within
        the interval (its error jumps from one N to the next by more than a normal spread would, as the
        scrambled nets' variance depends on N's digits: the goodness of fit does not apply)."""
        if quasi_random:
            return self.slope_low <= -0.5
        return self.fits and self.slope_low <= -0.5 <= self.slope_high


def fit(pts):
    """The weighted fit of ln(measured) against ln N (weights: :func:`log_spread_sigma`)."""
    x = np.log([p.samples for p in pts])
    y = np.log([p.measured for p in pts])
    w = np.array([1.0 / log_spread_sigma(p.replicates) ** 2 for p in pts])
    centre = float(np.sum(w * x) / np.sum(w))
    u = x - centre
    intercept = float(np.sum(w * y) / np.sum(w))
    slope = float(np.sum(w * u * y) / np.sum(w * u * u))
    residual = y - intercept - slope * u
    return Fit(slope, float(1.0 / math.sqrt(np.sum(w * u * u))), intercept, float(1.0 / math.sqrt(np.sum(w))),
               centre, float(np.sum(w * residual**2)), len(pts) - 2)


def _regime(pts, quasi_random):
    """The index of the first point of the asymptotic regime in ``pts`` (None if there is none): the
    longest run of >= MIN_POINTS reliable points ending at the last one whose fit is consistent."""
    first = len(pts)
    while first > 0 and pts[first - 1].reliable:
        first -= 1
    for start in range(first, len(pts) - MIN_POINTS + 1):
        if fit(pts[start:]).consistent(quasi_random):
            return start
    return None


def _chi2_range(value, dof):
    """The CONFIDENCE interval of a variance-like ``value`` estimated with ``dof`` degrees of freedom."""
    return (value * dof / chi2_quantile(0.5 + 0.5 * CONFIDENCE, dof),
            value * dof / chi2_quantile(0.5 - 0.5 * CONFIDENCE, dof))


def _why(pts, overall, quasi_random):
    """Plain words: why the strategy is pre-asymptotic (slope and scatter of ``overall``, the fit of
    every usable point; the heavy-tail indicators; untrustworthy error bars)."""
    reasons = []
    if overall is not None:
        expected = "-0.5 or steeper" if quasi_random else "-0.5"
        reasons.append(f"slope {overall.slope:+.2f} [{overall.slope_low:+.2f}, {overall.slope_high:+.2f}] over "
                       f"all points (expected {expected})")
        if not overall.fits:
            reasons.append(f"errors scatter beyond their error bars (chi2 {overall.chi2:.1f} for {overall.dof} dof)")
    tailed = [p for p in pts if p.heavy_tailed]
    shown = max(tailed, key=lambda p: (np.nan_to_num(p.peak_share), p.samples)) if tailed else pts[-1]
    indicators = []
    if np.isfinite(shown.peak_share):
        indicators.append(f"one sample carries up to {100 * shown.peak_share:.3g} % of a run's total")
    if np.isfinite(shown.variance_rel_error):
        indicators.append(f"a run's variance estimate is uncertain by {100 * shown.variance_rel_error:.3g} %")
    if tailed:
        reasons.append("heavy tail at N = " + ", ".join(str(p.samples) for p in tailed)
                       + (f" (at N = {shown.samples}: " + " and ".join(indicators) + ")" if indicators else ""))
    elif indicators:
        reasons.append(f"at N = {shown.samples} " + " and ".join(indicators))
    untrusted = [p.samples for p in pts if p.usable and not p.sigma_trusted]
    if untrusted:
        reasons.append("self-reported error outside the measured interval at N = "
                       + ", ".join(str(n) for n in untrusted))
    if len([p for p in pts if p.reliable]) < MIN_POINTS:
        reasons.append(f"fewer than {MIN_POINTS} reliable points")
    return "; ".join(reasons)


def table(all_runs):
    """One row per strategy (see the module docstring; README "Convergence report" lists the keys)."""
    rows = []
    all_points = points(all_runs)
    for label in dict.fromkeys(p.label for p in all_points):
        pts = [p for p in all_points if p.label == label]
        quasi = pts[0].quasi_random
        last = pts[-1]
        usable = [p for p in pts if p.usable]
        first = _regime(pts, quasi)
        regime_fit = fit(pts[first:]) if first is not None else (fit(usable) if len(usable) >= 3 else None)
        row = {"strategy": label, "status": "asymptotic" if first is not None else "pre-asymptotic",
               "slope": None, "slope_low": None, "slope_high": None, "asymptotic_from": None,
               "efficiency": None, "efficiency_low": None, "efficiency_high": None}
        for e in TARGETS:
            row.update({f"seconds_to_{e:g}": None, f"seconds_to_{e:g}_low": None, f"seconds_to_{e:g}_high": None})
        row.update(samples=last.samples, replicates=last.replicates, measured_rel_error=_number(last.measured),
                   reported_rel_error=_number(last.reported), peak_share=_number(last.peak_share),
                   variance_rel_error=_number(last.variance_rel_error), reason="", recommended=False)
        if not usable and any(p.mean != 0 for p in pts):
            row.update(status="zero variance", reason="every replicate read the same value: no error at any N")
        elif not usable:
            row.update(status="no signal", reason="every replicate read 0: no light reaches the observer")
        if regime_fit is not None:
            row.update(slope=regime_fit.slope, slope_low=regime_fit.slope_low, slope_high=regime_fit.slope_high)
        per_sample = last.seconds / last.samples
        if first is None:
            if usable:
                row["reason"] = _why(pts, regime_fit, quasi)
                if last.usable:
                    _efficiency(row, 1.0 / (last.measured**2 * last.seconds), _chi2_range(1.0, last.replicates - 1))
            rows.append(row)
            continue
        regime = pts[first:]
        row["asymptotic_from"] = regime[0].samples
        if quasi:
            ratio = _chi2_range(1.0, last.replicates - 1)
            _efficiency(row, 1.0 / (last.measured**2 * last.seconds), ratio)
            for e in TARGETS if regime_fit.slope < 0 else ():
                u = (math.log(e) - regime_fit.intercept) / regime_fit.slope
                spread = _Z * math.hypot(regime_fit.intercept_error, u * regime_fit.slope_error) / abs(regime_fit.slope)
                n_e = math.exp(regime_fit.centre + u)
                _forecast(row, e, per_sample * n_e, math.exp(-spread), math.exp(spread))
        else:
            c2 = float(np.mean([p.measured**2 * p.samples for p in regime]))
            dof = sum(p.replicates - 1 for p in regime)
            low, high = _chi2_range(1.0, dof)
            _efficiency(row, 1.0 / (c2 * per_sample), (low, high))
            for e in TARGETS:
                _forecast(row, e, per_sample * c2 / e**2, low, high)
        rows.append(row)
    _recommend(rows)
    return rows


def _number(value):
    """A finite float, or None (unknown) for the CSV and JSON."""
    return float(value) if np.isfinite(value) else None


def _efficiency(row, value, variance_ratio):
    """Efficiency 1 / (m^2 t) and its interval: m^2 lies in [low, high] x its estimate."""
    low, high = variance_ratio
    row.update(efficiency=value, efficiency_low=value / high, efficiency_high=value / low)


def _forecast(row, e, seconds, low, high):
    row.update({f"seconds_to_{e:g}": seconds, f"seconds_to_{e:g}_low": seconds * low,
                f"seconds_to_{e:g}_high": seconds * high})


def _recommend(rows):
    """Mark the clear winner (``recommended``): a zero-variance strategy, else the most efficient
    asymptotic one if its efficiency interval is clear of every other asymptotic strategy's."""
    exact = [r for r in rows if r["status"] == "zero variance"]
    if exact:
        exact[0]["recommended"] = True
        return
    candidates = [r for r in rows if r["status"] == "asymptotic"]
    if not candidates:
        return
    best = max(candidates, key=lambda r: r["efficiency"])
    rivals = [r for r in candidates if r is not best and r["efficiency_high"] >= best["efficiency_low"]]
    best["recommended"] = not rivals


def recommendation(rows):
    """The verdict in one sentence: the recommended strategy, "no clear winner" (naming the strategies
    whose efficiency intervals overlap the best's), or why there is none."""
    chosen = [r for r in rows if r["recommended"]]
    if chosen and chosen[0]["status"] == "zero variance":
        return f"recommended: {chosen[0]['strategy']} (it has no variance here)"
    if chosen:
        return f"recommended: {chosen[0]['strategy']} (its efficiency interval is clear of the others')"
    candidates = [r for r in rows if r["status"] == "asymptotic"]
    if not candidates:
        return ("no recommendation: no strategy reached its asymptotic regime (see the reasons); "
                "run more samples")
    best = max(candidates, key=lambda r: r["efficiency"])
    tied = [best] + [r for r in candidates if r is not best and r["efficiency_high"] >= best["efficiency_low"]]
    return "no clear winner: " + ", ".join(r["strategy"] for r in tied) + " (efficiency intervals overlap)"


def interval(row, key, spec=".3g"):
    """A row's ``key`` with its 95 % range as text, "value [low, high]" (``spec`` the number format),
    or "-" where it is unknown (a pre-asymptotic strategy's forecast)."""
    value, low, high = row[key], row[f"{key}_low"], row[f"{key}_high"]
    return "-" if value is None else f"{value:{spec}} [{low:{spec}}, {high:{spec}}]"


# --- files ------------------------------------------------------------------------------------------

POINT_COLUMNS = ("strategy", "quasi_random", "samples", "replicates", "mean", "measured_rel_error",
                 "measured_low", "measured_high", "reported_rel_error", "sigma_trusted", "seconds",
                 "peak_share", "variance_rel_error")
REPLICATE_COLUMNS = ("strategy", "quasi_random", "samples", "seed", "value", "error", "seconds", "peak_share",
                     "variance_rel_error")


def _cell(value):
    if isinstance(value, (float, np.floating)):
        return repr(float(value)) if np.isfinite(value) else ""
    return value


def write(all_runs, rows, out_dir):
    """Write ``convergence.csv`` (points), ``summary.csv`` (rows), ``convergence.png`` and
    ``replicates.csv`` (every run) into ``out_dir``; returns the four paths in that order."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / n for n in ("convergence.csv", "summary.csv", "convergence.png", "replicates.csv")]
    pts = points(all_runs)
    with open(paths[0], "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(POINT_COLUMNS)
        for p in pts:
            writer.writerow([_cell(v) for v in (p.label, p.quasi_random, p.samples, p.replicates, p.mean,
                                                p.measured, p.measured_low, p.measured_high, p.reported,
                                                p.sigma_trusted, p.seconds, p.peak_share, p.variance_rel_error)])
    with open(paths[1], "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows([{k: _cell(v) for k, v in row.items()} for row in rows])
    with open(paths[3], "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(REPLICATE_COLUMNS)
        for r in all_runs:
            writer.writerow([_cell(v) for v in (r.label, r.quasi_random, r.samples, r.seed, r.value, r.error,
                                                r.seconds, r.peak_share, r.variance_rel_error)])
    _plot(pts, rows, paths[2])
    return tuple(paths)


def _plot(pts, rows, path):
    """Two log-log panels, error against samples and against wall time, legend outside the data."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.ticker import LogFormatterSciNotation, LogLocator, NullFormatter

    fig, (by_samples, by_time) = plt.subplots(1, 2, figsize=(12, 4.8), layout="constrained")
    handles = []
    for i, row in enumerate(rows):
        mine = [p for p in pts if p.label == row["strategy"] and p.usable]
        colour = f"C{i % 10}"
        status = "" if row["status"] == "asymptotic" else f" ({row['status']})"
        handles.append(Line2D([], [], color=colour, marker="o", label=f"{row['strategy']}{status}"))
        if not mine:
            continue
        n = np.array([p.samples for p in mine], dtype=float)
        t = np.array([p.seconds for p in mine])
        m = np.array([p.measured for p in mine])
        bars = np.array([[p.measured - p.measured_low for p in mine], [p.measured_high - p.measured for p in mine]])
        reported = np.array([p.reported for p in mine])
        for axis, x in ((by_samples, n), (by_time, t)):
            axis.errorbar(x, m, yerr=bars, color=colour, marker="o", ms=4, capsize=2, lw=1.2)
            axis.plot(x, reported, color=colour, marker="x", ls=":", lw=1, alpha=0.8)
        # The guide starts at the asymptotic regime's first point, or else at the first reliable one:
        # a pre-asymptotic curve is seen leaving it.
        first = [j for j, p in enumerate(mine) if p.samples == row["asymptotic_from"]] or \
            [j for j, p in enumerate(mine) if p.reliable]
        if first:
            k = first[0]
            guide = m[k] * np.sqrt(n[k] / n[k:])
            by_samples.plot(n[k:], guide, color=colour, ls="--", lw=0.8, alpha=0.7)
            # time grows ~ linearly with N, so the same guide against time is m_k sqrt(t_k / t)
            span = np.array([t[k], t[k:].max()])
            by_time.plot(span, m[k] * np.sqrt(t[k] / span), color=colour, ls="--", lw=0.8, alpha=0.7)
    handles += [Line2D([], [], color="0.3", marker="o", label="measured: spread of replicates (95 % χ² bar)"),
                Line2D([], [], color="0.3", marker="x", ls=":", label="mean self-reported σ"),
                Line2D([], [], color="0.3", ls="--", label="N^-1/2 from the first reliable point")]
    for axis, xlabel in ((by_samples, "samples per run N"), (by_time, "wall time per run (s)")):
        axis.set_xscale("log")
        axis.set_yscale("log")
        axis.set(xlabel=xlabel, ylabel="relative error of one run")
        for which, limits in ((axis.xaxis, axis.get_xlim()), (axis.yaxis, axis.get_ylim())):
            # Labelled ticks at 1, 2, 5 (or 1, 3) x 10^k when the axis spans few decades, else decades only:
            # never more than ~8 labels, never the minor labels matplotlib adds on short axes.
            decades = math.log10(max(limits) / min(limits))
            subs = (1.0, 2.0, 5.0) if decades < 1.5 else (1.0, 3.0) if decades < 3 else (1.0,)
            which.set_major_locator(LogLocator(base=10.0, subs=subs, numticks=12))
            which.set_major_formatter(LogFormatterSciNotation(labelOnlyBase=False))
            which.set_minor_locator(LogLocator(base=10.0, subs=np.arange(2, 10), numticks=12))
            which.set_minor_formatter(NullFormatter())
        axis.grid(True, which="major", alpha=0.3)
    by_samples.set_title("error against samples")
    by_time.set_title("error against time")
    fig.legend(handles=handles, loc="outside right center", fontsize=8, frameon=False)
    fig.savefig(path, dpi=100)
    plt.close(fig)
