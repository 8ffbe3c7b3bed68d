"""Estimators and sessions: exact merges, reproducibility, cancellation, progress, early stopping."""

import threading

import numpy as np
import pytest

from etendue import engine as et
from etendue.engine.run.estimators import Accumulator

BAND = et.Band(400.0, 500.0, 1)


def _sphere_scene():
    scene = et.Scene()
    scene.add(et.Sphere(0.1), et.emitter(1.0), et.translate(0, 0, -1))
    return scene


def test_chan_merge_equals_one_pass_statistics():
    """Merging per-batch (n, mean, M2) in any split gives numpy's mean and unbiased variance.

    Chan's update is exact in arithmetic; in float64 the two agree to ~1e-13 relative for values of
    very different magnitudes (1e6 offset, unit spread), where a naive sum of squares would not.
    """
    rng = np.random.default_rng(3)
    values = 1e6 + rng.normal(size=(10_000, 3))
    pixel = rng.integers(0, 4, 10_000)
    totals = values.sum(axis=1)
    whole = Accumulator.from_samples(4, pixel, values.T, totals)
    merged = Accumulator(4, 3)
    for chunk in np.array_split(np.arange(10_000), 7):
        merged.merge(Accumulator.from_samples(4, pixel[chunk], values[chunk].T, totals[chunk]))
    for p in range(4):
        v = values[pixel == p]
        np.testing.assert_allclose(merged.mean[p], v.mean(axis=0), rtol=1e-13)
        np.testing.assert_allclose(merged.m2[p] / (len(v) - 1), v.var(axis=0, ddof=1), rtol=1e-9)
        np.testing.assert_allclose(merged.error[p], v.std(axis=0, ddof=1) / np.sqrt(len(v)), rtol=1e-9)
    np.testing.assert_allclose(merged.total_mean, whole.total_mean, rtol=1e-13)
    assert merged.count.tolist() == whole.count.tolist()


@pytest.mark.parametrize("magnitude", [1.0, 1e-300, 3e-310, 1e300])
def test_batch_statistics_match_numpy_per_pixel(magnitude):
    """One batch's per-pixel statistics (count, non-zero count, mean, M2 per bin and for the totals, M3,
    M4 and the peak of the totals) equal numpy's, computed here pixel by pixel about numpy's mean, for
    samples grouped in runs of a pixel and scattered, a pixel with no samples, zeros, and magnitudes from
    subnormal (3e-310: the scale's reciprocal overflows, so values are divided) to 1e300 (squares would
    overflow without the scale). The statistics are in units of the returned scale."""
    rng = np.random.default_rng(8)
    k = 3000
    values = magnitude * (2.0 + rng.normal(size=(2, k)))
    values[:, rng.random(k) < 0.2] = 0.0
    totals = values.sum(axis=0)
    runs = np.repeat(np.array([0, 2, 3, 2]), k // 4)  # pixel 1 has none; pixel 2 two runs
    for pixel in (runs, rng.permutation(runs)):
        acc = Accumulator.from_samples(4, pixel, values, totals)
        for p in (0, 2, 3):
            v, t = values[:, pixel == p] / acc.scale, totals[pixel == p] / acc.scale
            d = t - t.mean()
            assert acc.count[p] == t.size and acc.nonzero[p] == np.count_nonzero(t)
            np.testing.assert_allclose(acc._mean[p], v.mean(axis=1), rtol=1e-13)
            np.testing.assert_allclose(acc._m2[p], ((v - v.mean(axis=1)[:, None]) ** 2).sum(axis=1), rtol=1e-12)
            np.testing.assert_allclose([acc._total_mean[p], acc._total_m2[p], acc._total_m4[p], acc._total_peak[p]],
                                       [t.mean(), (d**2).sum(), (d**4).sum(), np.abs(t).max()], rtol=1e-12)
            np.testing.assert_allclose(acc._total_m3[p], (d**3).sum(), rtol=1e-9, atol=1e-12 * (d**2).sum() ** 1.5)
        assert acc.count[1] == 0 and acc._mean[1].tolist() == [0.0, 0.0] and acc._total_m2[1] == 0.0
        peak = max(np.abs(values).max(), np.abs(totals).max())
        assert 0.5 <= peak / acc.scale < 1.0  # the power of two just above the largest magnitude


def test_batch_of_zeros_has_scale_zero_and_counts():
    """A batch whose samples are all 0 keeps scale 0 (nothing to scale) and counts its samples."""
    acc = Accumulator.from_samples(2, np.array([0, 0, 1]), np.zeros((3, 3)), np.zeros(3))
    assert acc.scale == 0.0 and acc.count.tolist() == [2, 1] and acc.nonzero.tolist() == [0, 0]


@pytest.mark.parametrize("observer", [
    et.Fibre(1e-3, 0.1, sampling="targeted"),
    et.CCDArray((7, 5), 0.02, 0.01),
])
def test_fixed_seed_is_bit_identical_for_any_thread_count(observer):
    """Tasks draw from streams keyed by (seed, task) and merge in task order: threads change nothing."""
    scene = _sphere_scene()
    samples = 70_000 if not observer.imaging else 50
    one = et.observe(scene, observer, samples, band=BAND, seed=11, threads=1, batch=8192)
    two = et.observe(scene, observer, samples, band=BAND, seed=11, threads=2, batch=8192)
    other = et.observe(scene, observer, samples, band=BAND, seed=12, threads=2, batch=8192)
    assert np.array_equal(one.power_W, two.power_W)
    assert np.array_equal(one.power_error_W, two.power_error_W, equal_nan=True)  # NaN: dark pixels, unknown
    assert not np.array_equal(one.power_W, other.power_W)


def test_cancel_keeps_partial_result_marked_partial():
    """Cancelling from the progress callback stops the run; merged tasks are kept, status 'partial'."""
    token = et.CancelToken()
    seen = []

    def progress(p):
        seen.append(p.samples_done)
        if len(seen) == 3:
            token.cancel()

    reading = et.observe(_sphere_scene(), et.Fibre(1e-3, 0.2), 10_000_000, band=BAND, batch=10_000,
                         progress=progress, cancel=token)
    assert reading.status == "partial"
    assert 30_000 <= reading.samples < 10_000_000
    assert reading.power_W > 0 and np.isfinite(reading.power_error_W)


def test_cancel_from_another_thread_stops_within_a_second():
    """A token set from another thread ends a long observation promptly, keeping what was merged."""
    token = et.CancelToken()
    threading.Timer(0.5, token.cancel).start()
    reading = et.observe(_sphere_scene(), et.Fibre(1e-3, 0.2), 10**9, band=BAND, cancel=token)
    assert reading.status == "partial" and reading.seconds < 1.5 and reading.samples > 0


def test_progress_reports_monotone_counts_and_error():
    """Progress callbacks see growing sample counts, the total, and a finite relative error."""
    seen = []
    et.observe(_sphere_scene(), et.Fibre(1e-3, 0.2), 100_000, band=BAND, batch=10_000, progress=seen.append)
    counts = [p.samples_done for p in seen]
    assert counts == sorted(counts) and counts[-1] == 100_000
    assert all(p.samples_total == 100_000 for p in seen)
    assert np.isfinite(seen[-1].rel_error) and seen[-1].rel_error > 0


def test_target_error_stops_when_reached():
    """A target relative error stops the run once reached, and the reached error is at or below it."""
    session = et.Session(_sphere_scene(), et.Fibre(1e-3, 0.2, sampling="targeted"), band=BAND, batch=20_000)
    reading = session.run(10**8, target_rel_error=2e-3)
    assert reading.rel_error <= 2e-3
    assert 10_000 <= reading.samples < 10**8


def test_time_limit_stops():
    """A time budget stops a run that would otherwise take far longer; fewer samples than asked is
    "partial" (this test asserted "complete" before issue 14), stopped by the time, with the request
    and the limit recorded."""
    reading = et.Session(_sphere_scene(), et.Fibre(1e-3, 0.2), band=BAND).run(10**9, time_limit=0.5)
    assert reading.seconds < 2.0 and reading.samples < 10**9 and reading.status == "partial"
    assert reading.stopped_by == "time" and reading.samples_requested == 10**9 and reading.time_limit_s == 0.5


def test_scene_without_emitter_is_refused():
    """Observing a scene that cannot emit would report 0 +/- 0: it is an error instead."""
    scene = et.Scene()
    scene.add(et.Sphere(1.0), et.lambertian(0.5))
    with pytest.raises(ValueError, match="no emitter"):
        et.observe(scene, et.Fibre(1e-3, 0.1), 1000)


def test_targets_restrict_light_sampling_and_stay_unbiased():
    """Aiming a targeted fibre at one of two emitters changes the variance, not the expectation.

    Two spheres fill parts of the acceptance; targeting only one still samples the other through the
    cone strategy of the mixture, so both readings agree within their errors (|z| < 4). Unknown names
    are refused.
    """
    scene = et.Scene()
    scene.add(et.Sphere(0.05), et.emitter(1.0), et.translate(0.05, 0, -1), name="A")
    scene.add(et.Sphere(0.05), et.emitter(2.0), et.translate(-0.05, 0, -1), name="B")
    every = et.observe(scene, et.Fibre(1e-3, 0.15, sampling="targeted"), 200_000, band=BAND, seed=1)
    only_a = et.observe(scene, et.Fibre(1e-3, 0.15, sampling="targeted", targets=["A"]), 200_000,
                        band=BAND, seed=2)
    z = (every.power_W - only_a.power_W) / np.hypot(every.power_error_W, only_a.power_error_W)
    assert abs(z) < 4
    with pytest.raises(ValueError, match="targets"):
        et.observe(scene, et.Fibre(1e-3, 0.15, sampling="targeted", targets=["C"]), 10, band=BAND)


def test_sphere_light_intensity():
    """sphere_light(I, r) seen from far away delivers I / d^2 over the aperture (point-source limit).

    A pixel of area A at distance d facing the sphere: P = I A / d^2 to O(r^2/d^2) and O(A/d^2).
    """
    scene = et.Scene([et.sphere_light(3.0, 1e-3, et.translate(0, 0, -2))])
    reading = et.observe(scene, et.Pixel(1e-3, 1e-3, sampling="targeted"), 50_000, band=BAND)
    expected = 3.0 * 1e-6 / 4.0 * 100.0
    assert abs(reading.power_W - expected) < 4 * reading.power_error_W + 1e-6 * expected


def test_progressive_plan_starts_small_and_covers_every_pixel_once_per_pass():
    """A large progressive run's plan: 4000 pixels, 8 samples in 4 passes of 2, 400 rays per task, so
    tiles of 200 pixels, 20 a pass (>= 16): the first pass starts at a sixteenth of a tile (12 pixels)
    and doubles up to a tile (12, 24, 48, 96, 192: 372 pixels, then 18 tiles and the last 28); later
    passes are whole tiles (20 each). Every pass gives every pixel its 2 samples exactly once and tasks
    are numbered in order. Whole tiles from the start with passes of fewer than 16 tiles (1000 pixels:
    5) and for a single pass; but one-sample passes (the viewport's) start small whatever their tiles
    (1000 pixels, tiles of 400: 25, 50, 100, 200, 400 and the last 225, then 400, 400, 200 a pass)."""
    from etendue.engine.run.session import _plan

    tasks = list(_plan(4000, 8, 400, passes=4))
    assert [t.index for t in tasks] == list(range(len(tasks)))
    sizes = [t.pixel_stop - t.pixel_start for t in tasks]
    assert sizes[:5] == [12, 24, 48, 96, 192] and sizes[5:23] == [200] * 18 and sizes[23] == 28
    assert sizes[24:] == [200] * 60
    counts = np.zeros((4, 4000), dtype=int)
    done = np.zeros(4000, dtype=int)
    for t in tasks:
        assert t.samples_per_pixel == 2
        counts[done[t.pixel_start], t.pixel_start:t.pixel_stop] += 1
        done[t.pixel_start:t.pixel_stop] += 1
    np.testing.assert_array_equal(counts, 1)
    assert [t.pixel_stop - t.pixel_start for t in _plan(1000, 8, 400, passes=4)] == [200] * 20
    assert [t.pixel_stop - t.pixel_start for t in _plan(4000, 8, 400, passes=1)][:2] == [50, 50]
    viewport = [t.pixel_stop - t.pixel_start for t in _plan(1000, 8, 400, passes=8)]
    assert viewport == [25, 50, 100, 200, 400, 225] + [400, 400, 200] * 7
