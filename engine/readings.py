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

Imaging observers give arrays of shape (ny, nx) (and (ny, nx, bins)); single observers give scalars
(and (bins,)). Spectrally flat scenes are traced with one bin; every bin then holds the same value.
"""

from dataclasses import dataclass, field

import numpy as np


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

    @property
    def rel_error(self):
        """Relative standard error of the band total (RMS over lit pixels for images)."""
        value = self.power_W if self.power_W is not None else self.radiance_W_m2_sr
        error = self.power_error_W if self.power_W is not None else self.radiance_error_W_m2_sr
        value, error = np.atleast_1d(value), np.atleast_1d(error)
        lit = value != 0
        if not lit.any():
            return float("inf")
        return float(np.sqrt(np.mean((error[lit] / np.abs(value[lit])) ** 2)))

    @classmethod
    def from_accumulator(cls, session, acc, status, seconds):
        """The reading of an accumulator's per-sample statistics."""
        return cls.from_statistics(session, acc.count, acc.mean, acc.error, acc.total_mean, acc.total_error,
                                   status, seconds, acc.total_variance_rel_error, acc.total_peak_share)

    @classmethod
    def from_statistics(cls, session, count, mean, error, total_mean, total_error, status, seconds,
                        variance_rel_error, peak_share):
        """The reading of per-pixel estimates: spectral (P, bins) and total (P,) means and errors, and
        the per-pixel reliability of the totals' error bars (P,)."""
        obs, band = session.observer, session.band
        shape = (obs.pixels[1], obs.pixels[0]) if obs.imaging else ()
        spectral = np.broadcast_to(mean, (mean.shape[0], band.bins))
        spectral_err = np.broadcast_to(error, spectral.shape)

        def image(a, per_bin):
            # No copy: a flat scene's bins stay a broadcast (read-only) view of its single bin.
            a = np.asarray(a, dtype=np.float64)
            return a.reshape(shape + ((band.bins,) if per_bin else ())) if shape else (
                a[0] if per_bin else float(a[0]))

        total, total_err = image(total_mean, False), image(total_error, False)
        spec, spec_err = image(spectral, True), image(spectral_err, True)
        if obs.has_power:
            g = obs.etendue
            power, power_err = total, total_err
            radiance, radiance_err = total / g, total_err / g
            spec_rad, spec_rad_err = spec / g, spec_err / g
        else:
            power = power_err = spec_power = spec_power_err = None
            radiance, radiance_err, spec_rad, spec_rad_err = total, total_err, spec, spec_err
        if obs.has_power:
            spec_power, spec_power_err = spec, spec_err
        counters = dict(session.counters)
        return cls(
            kind=obs.kind, sampling=obs.sampling_name, band_nm=(band.min_nm, band.max_nm), bins=band.bins,
            status=status, seed=session.seed, samples=int(np.min(count)) if len(count) else 0,
            seconds=seconds, truncated_paths=int(counters.get("truncated_paths", 0)),
            etendue_m2_sr=float(obs.etendue), wavelengths_nm=band.centres_nm,
            power_W=power, power_error_W=power_err, spectral_power_W_nm=spec_power,
            spectral_power_error_W_nm=spec_power_err, radiance_W_m2_sr=radiance,
            radiance_error_W_m2_sr=radiance_err, spectral_radiance_W_m2_sr_nm=spec_rad,
            spectral_radiance_error_W_m2_sr_nm=spec_rad_err, units="photons/s" if session.photons else "W",
            quasi_random=session.quasi_random,
            effects=_effects(session, counters), effects_skipped=list(session.compiled.effects.skipped),
            counters=counters, variance_rel_error=image(variance_rel_error, False),
            peak_share=image(peak_share, False),
        )

    def record(self, name):
        """The reading as a ``readings.json`` observer entry (JSON-ready; keys as documented in README)."""
        def plain(value):
            if value is None:
                return None
            array = np.asarray(value, dtype=np.float64)
            return array.tolist() if array.ndim else float(array)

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
            "spectral_power_W_nm": plain(self.spectral_power_W_nm),
            "spectral_power_error_W_nm": plain(self.spectral_power_error_W_nm),
            "variance_rel_error": _finite_or_none(self.variance_rel_error),
            "peak_share": _finite_or_none(self.peak_share),
        }


def _finite_or_none(value):
    """A JSON-ready scalar or nested list with NaN (unknown) as None (null)."""
    array = np.asarray(value, dtype=np.float64)
    if array.ndim == 0:
        return float(array) if np.isfinite(array) else None
    return [_finite_or_none(v) for v in array]


def _effects(session, counters):
    """The effects simulated, by the scene's analysis (:mod:`etendue.engine.effects`)."""
    return list(session.compiled.effects.simulated)
