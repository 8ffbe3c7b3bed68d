"""The Reading: what an observation reports, with its errors, cost and provenance.

Quantities (each with its standard error):

* ``power_W`` — collected power over the band, sum_bins P_bin dlambda (W; photons/s when the session
  counts photons); ``None`` for observers without étendue (cameras, sight lines).
* ``spectral_power_W_nm`` — power per nm in each bin (W/nm).
* ``radiance_W_m2_sr`` — mean radiance over the band, power / étendue (W/m^2/sr); for cameras and sight
  lines the radiance estimate itself, integrated over the band.
* ``spectral_radiance_W_m2_sr_nm`` — per bin.
* ``etendue_m2_sr`` — G per pixel.

How far each error bar can be trusted (per pixel for images; :mod:`.estimators`):

* ``variance_rel_error`` — the estimated relative standard error of the variance behind the error bar
  (from the fourth moment of the band totals; the error bar itself is uncertain by about half of it);
  NaN where it cannot be estimated (fewer than 4 samples, or no spread).
* ``peak_share`` — the largest single sample's share of the band total (1/n for equal samples; near 1
  when one rare path carries the estimate).
* ``rel_error`` — the relative standard error reached (RMS over lit pixels for images; inf without
  signal, NaN where unknown) and ``error_trusted`` — whether that error bar can be trusted
  (:func:`~etendue.engine.run.estimators.trusted`: the variance's relative error, the peak share, at least 10 non-zero
  samples).

Errors are unknown, never 0, with fewer than 2 samples or no non-zero sample: ``None`` for single
observers (``null`` in the record), NaN per pixel for images (``null`` in the record).

How the run went: ``status`` is "complete" when the request was met (every requested sample of every
pixel ran, or, with a target error, the target was reached), else "partial"; ``stopped_by`` says why it
stopped ("samples": all ran, "target", "time", "cancel"); ``samples_requested`` (per pixel; the cap
with a target), ``samples`` (the least any pixel got), ``pixel_samples`` (images: (ny, nx) counts),
``time_limit_s`` and ``seconds``; with a target, ``target_rel_error``, ``target_reached`` and, when not
reached, the forecast ``samples_to_target`` (more samples per pixel) and ``seconds_to_target`` from
t ~ t_N (rel / target)^2. An image's ``total_power_W`` (+ error) sums its pixels: ``None``, with the
reason in ``total_power_note``, when some pixel has no sample (its error when some has only one).

Imaging observers give arrays of shape (ny, nx) (and (ny, nx, bins)); single observers give scalars
(and (bins,)). Spectrally flat scenes are traced with one bin; every bin then holds the same value.
"""

from dataclasses import dataclass, field

import numpy as np

from .estimators import Totals, headline


@dataclass
class Reading:
    kind: str
    sampling: str
    band_nm: tuple
    bins: int
    status: str
    seed: int
    samples: int
    seconds: float
    truncated_paths: int
    etendue_m2_sr: float
    wavelengths_nm: np.ndarray
    power_W: object
    power_error_W: object
    spectral_power_W_nm: object
    spectral_power_error_W_nm: object
    radiance_W_m2_sr: object
    radiance_error_W_m2_sr: object
    spectral_radiance_W_m2_sr_nm: object
    spectral_radiance_error_W_m2_sr_nm: object
    units: str = "W"
    quasi_random: bool = False
    effects: list = field(default_factory=list)
    effects_skipped: list = field(default_factory=list)
    counters: dict = field(default_factory=dict)
    variance_rel_error: object = float("nan")
    peak_share: object = float("nan")
    rel_error: float = float("nan")
    error_trusted: bool = False
    samples_requested: int = 0
    pixel_samples: object = None
    stopped_by: str = None
    time_limit_s: float = None
    target_rel_error: float = None
    target_reached: bool = None
    samples_to_target: int = None
    seconds_to_target: float = None
    total_power_W: float = None
    total_power_error_W: float = None
    total_power_note: str = None

    @classmethod
    def from_accumulator(cls, info, acc, run, spectral_errors=True):
        """The reading of an observation (``info``, an :class:`ObservationInfo`) from its accumulated
        per-sample statistics ``acc`` (an :class:`~.estimators.Accumulator` or
        :class:`~.estimators.RandomisedEstimate`), for the run ``run`` (a :class:`Run`).
        ``spectral_errors=False``: the per-bin errors are left out (None), e.g. for a displayed image."""
        totals = Totals(acc)
        reading = cls._from_statistics(info, acc, totals, run, spectral_errors)
        reading.rel_error, reading.error_trusted = headline(totals)
        reading.samples_requested, reading.stopped_by = run.samples_requested, run.stopped_by
        reading.time_limit_s, reading.target_rel_error = run.time_limit_s, run.target_rel_error
        if reading.pixel_samples is not None:
            reading._total(acc.count, acc.nonzero)
        if run.target_rel_error is not None:
            reading.target_reached = bool(run.target_reached)
            growth = (reading.rel_error / run.target_rel_error) ** 2 - 1.0
            if not run.target_reached and np.isfinite(growth) and growth > 0:
                reading.samples_to_target = int(np.ceil(reading.samples * growth))
                reading.seconds_to_target = float(run.seconds * growth)
        return reading

    def _total(self, count, nonzero):
        """An image's total power: the sum of its pixels' unbiased means, with the error of the sum
        sqrt(sum sigma_p^2) (a pixel whose samples were all 0 adds 0 +/- 0 to it: its sample variance
        is 0); unavailable when a pixel has no sample, its error unknown when one has a single sample."""
        if self.power_W is None:
            return
        if np.any(count == 0):
            missing = int(np.sum(count == 0))
            self.total_power_note = (f"{missing:,} of {count.size:,} pixels have no sample (the run stopped "
                                     "early): the total over the image is unavailable")
            return
        self.total_power_W = float(np.sum(self.power_W))
        if np.any(count < 2) or not np.any(nonzero > 0):
            self.total_power_note = "the error of the total is unknown: some pixel has a single sample"
            return
        error = np.where(nonzero.reshape(self.power_W.shape) > 0, self.power_error_W, 0.0)
        self.total_power_error_W = float(np.sqrt(np.sum(np.square(error))))

    @classmethod
    def _from_statistics(cls, info, acc, totals, run, spectral_errors=True):
        """The reading's quantities from the per-pixel estimates of ``acc`` and its band ``totals``
        (:class:`~.estimators.Totals`): spectral (P, bins) and total (P,) means and errors (NaN:
        unknown; the spectral ones None without ``spectral_errors``), and the per-pixel reliability of
        the totals' error bars (P,)."""
        band, count = info.band, totals.count
        shape = (info.pixels[1], info.pixels[0]) if info.imaging else ()

        def image(a, per_bin):
            # No copy: a flat scene's bins stay a broadcast (read-only) view of its single bin.
            a = np.asarray(a, dtype=np.float64)
            if per_bin:
                a = np.broadcast_to(a, (a.shape[0], band.bins))
            return a.reshape(shape + ((band.bins,) if per_bin else ())) if shape else (
                a[0] if per_bin else float(a[0]))

        mean = acc.mean  # (P, traced bins): one bin for a flat scene
        error = acc.error if spectral_errors else None
        total, total_err = image(totals.total_mean, False), image(totals.total_error, False)
        spec, spec_err = image(mean, True), None if error is None else image(error, True)
        if not shape and not np.isfinite(total_err):  # a single observer's unknown error: None
            total_err = spec_err = None
        if info.has_power:
            g = info.etendue_m2_sr
            power, power_err = total, total_err
            radiance, radiance_err = total / g, _scaled(total_err, 1.0 / g)
            # Scaled before the bins are broadcast: a flat scene's copies stay views.
            spec_rad = image(mean / g, True)
            spec_rad_err = None if spec_err is None else image(error * (1.0 / g), True)
        else:
            power = power_err = spec_power = spec_power_err = None
            radiance, radiance_err, spec_rad, spec_rad_err = total, total_err, spec, spec_err
        if info.has_power:
            spec_power, spec_power_err = spec, spec_err
        counters = dict(run.counters)
        return cls(
            kind=info.kind, sampling=info.sampling, band_nm=(band.min_nm, band.max_nm), bins=band.bins,
            status=run.status, seed=info.seed, samples=int(np.min(count)) if len(count) else 0,
            seconds=run.seconds, truncated_paths=int(counters.get("truncated_paths", 0)),
            etendue_m2_sr=info.etendue_m2_sr, wavelengths_nm=band.centres_nm,
            power_W=power, power_error_W=power_err, spectral_power_W_nm=spec_power,
            spectral_power_error_W_nm=spec_power_err, radiance_W_m2_sr=radiance,
            radiance_error_W_m2_sr=radiance_err, spectral_radiance_W_m2_sr_nm=spec_rad,
            spectral_radiance_error_W_m2_sr_nm=spec_rad_err, units=info.units, quasi_random=info.quasi_random,
            effects=list(info.effects), effects_skipped=list(info.effects_skipped),
            counters=counters, variance_rel_error=image(totals.total_variance_rel_error, False),
            peak_share=image(totals.total_peak_share, False),
            # A copy: a snapshot's counts must not follow the accumulator as later tasks merge.
            pixel_samples=np.array(count, dtype=np.int64).reshape(shape) if shape else None,
        )

    def record(self, name):
        """The reading as a ``readings.json`` observer entry (JSON-ready; keys as documented in README)."""
        def plain(value):
            return None if value is None else _finite_or_none(value)

        # Images keep their per-pixel spectra and reliability in the Reading (and the EXR), not the record.
        per_bin = (lambda value: None) if self.pixel_samples is not None else plain
        return {
            "name": name, "kind": self.kind, "sampling": self.sampling, "quasi_random": self.quasi_random,
            "band_nm": list(self.band_nm),
            "bins": self.bins, "status": self.status, "seed": self.seed, "effects": list(self.effects),
            "effects_skipped": list(self.effects_skipped),
            "truncated_paths": self.truncated_paths, "units": self.units,
            "power_W": plain(self.power_W), "power_error_W": plain(self.power_error_W),
            "radiance_W_m2_sr": plain(self.radiance_W_m2_sr),
            "radiance_error_W_m2_sr": plain(self.radiance_error_W_m2_sr),
            "etendue_m2_sr": self.etendue_m2_sr, "samples": self.samples, "seconds": self.seconds,
            "wavelengths_nm": plain(self.wavelengths_nm),
            "spectral_power_W_nm": per_bin(self.spectral_power_W_nm),
            "spectral_power_error_W_nm": per_bin(self.spectral_power_error_W_nm),
            "variance_rel_error": per_bin(self.variance_rel_error),
            "peak_share": per_bin(self.peak_share),
            **self.outcome(),
        }

    def outcome(self):
        """How the run went, JSON-ready (the record's keys of that name; :func:`describe` words them)."""
        return {
            "kind": self.kind, "status": self.status, "samples": self.samples, "seconds": self.seconds,
            "rel_error": _finite_or_none(self.rel_error), "error_trusted": self.error_trusted,
            "samples_requested": self.samples_requested, "stopped_by": self.stopped_by,
            "time_limit_s": self.time_limit_s, "target_rel_error": self.target_rel_error,
            "target_reached": self.target_reached, "samples_to_target": self.samples_to_target,
            "seconds_to_target": self.seconds_to_target,
        }


@dataclass(frozen=True)
class ObservationInfo:
    """What a Reading needs to know of its observation besides the statistics, handed over by the
    session (:meth:`Session.info <etendue.engine.run.session.Session.info>`): the observer's ``kind``
    and ``sampling`` (strategy name); ``imaging`` and ``pixels`` (nx, ny); whether it has an étendue
    (``has_power``: fibres, pixels, CCDs; not cameras and sight lines) and its ``etendue_m2_sr`` per
    pixel (m^2 sr); the ``band`` (a :class:`~etendue.engine.spectral.spectrum.Band`); the ``seed``;
    ``units`` ("W", or "photons/s" when the session counts photons); ``quasi_random``; the effects the
    scene's analysis simulates and skips (:mod:`etendue.engine.scene.effects`)."""

    kind: str
    sampling: str
    imaging: bool
    pixels: tuple
    has_power: bool
    etendue_m2_sr: float
    band: object
    seed: int
    units: str = "W"
    quasi_random: bool = False
    effects: tuple = ()
    effects_skipped: tuple = ()


@dataclass(frozen=True)
class Run:
    """How an observation ran, for its Reading: the status, why it stopped (None while it runs), the
    samples requested per pixel (the cap with a target), seconds used, the time limit and the target
    error asked for (None: none), whether the target was reached and the integrator's counters
    (e.g. ``truncated_paths``) so far."""

    status: str
    stopped_by: str
    samples_requested: int
    seconds: float
    time_limit_s: float = None
    target_rel_error: float = None
    target_reached: bool = False
    counters: dict = field(default_factory=dict)


def _scaled(value, factor):
    """``value`` * ``factor``, or None for an unknown (None) value."""
    return None if value is None else value * factor


def _finite_or_none(value):
    """A JSON-ready scalar or nested list with NaN (unknown) as None (null)."""
    array = np.asarray(value, dtype=np.float64)
    if array.ndim == 0:
        return float(array) if np.isfinite(array) else None
    out = array.astype(object)  # whole-array: a megapixel image is one pass, not a million calls
    out[~np.isfinite(array)] = None
    return out.tolist()


def describe(record):
    """One line saying how a run went, from a record's keys (:meth:`Reading.outcome`): whether it is
    complete, why it stopped, the error reached and whether its error bar is trusted; with a target
    error, whether it was reached and, if not, the forecast. For the command line, the panel and the
    render stats, e.g. "target 1 % not reached: stopped at the cap of 200,000 samples before reaching the
    target (error 3.3 %); about 2,000,000 more samples / 9.8 s needed" (raise the cap, the samples, or
    the target)."""
    per = " per pixel" if record.get("kind") in ("ccd", "camera") else ""
    done, asked = record.get("samples", 0), record.get("samples_requested") or record.get("samples", 0)
    rel, target = record.get("rel_error"), record.get("target_rel_error")
    error = "unknown" if rel is None else _percent(rel)
    why = {"time": f"time limit {record.get('time_limit_s') or 0:g} s",
           "cancel": "cancelled", "target": "target"}.get(record.get("stopped_by"), "running")
    if target is not None:
        if record.get("target_reached"):
            text = f"target {_percent(target)} reached: {error} after {done:,} samples{per}"
        else:
            if record.get("stopped_by") == "samples":  # the cap (samples_requested) ran out first
                text = (f"target {_percent(target)} not reached: stopped at the cap of {asked:,} samples{per} "
                        f"before reaching the target (error {error})")
            else:
                text = f"target {_percent(target)} not reached: {error} after {done:,} samples{per} ({why})"
            more, seconds = record.get("samples_to_target"), record.get("seconds_to_target")
            if more is not None:
                text += f"; about {more:,} more samples{per} / {seconds:.3g} s needed"
            elif rel is not None and rel <= target:
                text += "; the error bar is not trusted yet"
    elif record.get("status") == "complete":
        text = f"complete: error {error} after {done:,} samples{per}"
    else:
        text = f"partial ({why}): error {error} after {done:,} of {asked:,} samples{per}"
    if rel is not None and not record.get("error_trusted"):
        text += " [error bar not trusted]"
    return text


def _percent(fraction):
    """A relative error as a percentage with 3 significant digits: 0.033 -> "3.3 %"."""
    return f"{100.0 * fraction:.3g} %"
