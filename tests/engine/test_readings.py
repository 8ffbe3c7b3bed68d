"""A Reading is built from an observation-info record and the accumulated statistics, without a session:
its quantities against numpy's statistics of the same samples, computed here."""

import numpy as np

from etendue import engine as et
from etendue.engine.run.estimators import Accumulator
from etendue.engine.run.readings import ObservationInfo, Reading, Run

BAND = et.Band(400.0, 600.0, 2)


def _info(**overrides):
    fields = dict(kind="fibre", sampling="cone", imaging=False, pixels=(1, 1), has_power=True,
                  etendue_m2_sr=2.5e-6, band=BAND, seed=7, effects=("direct",))
    return ObservationInfo(**(fields | overrides))


def test_a_single_observers_reading_is_the_mean_and_standard_error_of_its_samples():
    """Power = mean band total, its error s / sqrt(n) (ddof 1), radiance = power / G, spectral power
    the per-bin means, rel_error = error / mean; the record carries the info and the run."""
    rng = np.random.default_rng(4)
    values = rng.exponential(1e-3, size=(2, 500))  # W/nm per bin, two bins
    totals = values.sum(axis=0) * BAND.bin_width_nm  # W
    acc = Accumulator.from_samples(1, np.zeros(500, dtype=int), values, totals)
    run = Run("complete", "samples", 500, 1.5, counters={"truncated_paths": 3})
    reading = Reading.from_accumulator(_info(), acc, run)
    power, error = totals.mean(), totals.std(ddof=1) / np.sqrt(500)
    assert abs(reading.power_W / power - 1) < 1e-14
    assert abs(reading.power_error_W / error - 1) < 1e-12
    assert abs(reading.radiance_W_m2_sr / (power / 2.5e-6) - 1) < 1e-14
    np.testing.assert_allclose(reading.spectral_power_W_nm, values.mean(axis=1), rtol=1e-14)
    np.testing.assert_allclose(reading.spectral_power_error_W_nm, values.std(axis=1, ddof=1) / np.sqrt(500),
                               rtol=1e-12)
    assert abs(reading.rel_error / (error / power) - 1) < 1e-12
    assert (reading.kind, reading.sampling, reading.seed, reading.samples, reading.seconds) == \
        ("fibre", "cone", 7, 500, 1.5)
    assert (reading.truncated_paths, reading.effects, reading.status, reading.stopped_by) == \
        (3, ["direct"], "complete", "samples")


def test_an_imaging_reading_has_the_shape_of_its_pixels_and_no_power_without_etendue():
    """A camera-like observer (no étendue) of 3 x 2 pixels: radiance images of shape (ny, nx) = (2, 3)
    whose pixel p is the mean of pixel p's samples; no power; pixel_samples the counts."""
    rng = np.random.default_rng(5)
    pixel = np.repeat(np.arange(6), 40)
    values = rng.uniform(0.0, 2.0, size=(2, pixel.size))
    totals = values.sum(axis=0) * BAND.bin_width_nm
    acc = Accumulator.from_samples(6, pixel, values, totals)
    info = _info(kind="camera", sampling="pinhole", imaging=True, pixels=(3, 2), has_power=False,
                 etendue_m2_sr=0.0)
    reading = Reading.from_accumulator(info, acc, Run("complete", "samples", 40, 0.1))
    expected = np.array([totals[pixel == p].mean() for p in range(6)]).reshape(2, 3)
    assert reading.power_W is None and reading.radiance_W_m2_sr.shape == (2, 3)
    np.testing.assert_allclose(reading.radiance_W_m2_sr, expected, rtol=1e-14)
    assert reading.spectral_radiance_W_m2_sr_nm.shape == (2, 3, 2)
    assert reading.pixel_samples.tolist() == [[40, 40, 40], [40, 40, 40]]
