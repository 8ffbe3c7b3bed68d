"""How a run ended, and whether its error bars can be trusted (issues 14 and 17).

Closed forms: a sphere of radius R and radiance L (per nm, over a band of width dl) whose centre lies
on the axis of a fibre face of radius r at distance D, wholly inside the acceptance cone from every
point of the face, delivers P = pi R^2 L dl 2 pi (1 - D / sqrt(D^2 + r^2)) (each face element sees
irradiance pi L (R/s)^2 cos(beta) from the sphere at distance s; integrate over the face).
"""

import json

import numpy as np
import pytest

from etendue import engine as et
from etendue.engine.run.readings import describe

BAND = et.Band(400.0, 500.0, 1)
DL = 100.0


def _sphere_power(radius, distance, fibre_radius):
    return np.pi * radius**2 * DL * 2 * np.pi * (1 - distance / np.hypot(distance, fibre_radius))


def _smooth():
    """Light-tailed: a sphere (R = 0.1 m, L = 1) 2 m from a 5 deg fibre (r = 1 mm) fills ~1/3 of the cone:
    every sample is 0 or one value, hit with probability ~0.33."""
    scene = et.Scene()
    scene.add(et.Sphere(0.1), et.emitter(1.0), et.translate(0, 0, -2))
    return scene, et.Fibre(1e-3, np.radians(5.0)), _sphere_power(0.1, 2.0, 1e-3)


# Heavy-tailed: a small sphere (R = 1 cm) 1 m behind the fibre, seen only in a small flat mirror 1 m in
# front of it: a caustic. The fibre's 0.3 rad cone (solid angle 2 pi (1 - cos 0.3)) meets the mirror
# image, 3 m away (angular radius R / 3), with probability p ~ 1.25e-4 per sample.
CAUSTIC_R, MIRROR_D, SOURCE_H = 0.01, 1.0, 1.0
CAUSTIC_P = np.pi * (CAUSTIC_R / 3.0) ** 2 / (2 * np.pi * (1 - np.cos(0.3)))


def _caustic(background=0.0):
    """The caustic; ``background`` (radiance per nm) fills every direction that misses the source."""
    scene = et.Scene(background=background)
    scene.add(et.Disk(0.05), et.mirror(), et.translate(0, 0, -MIRROR_D))
    scene.add(et.Sphere(CAUSTIC_R), et.emitter(1.0), et.translate(0, 0, SOURCE_H))
    fibre = et.Fibre(1e-3, 0.3)
    return scene, fibre, _sphere_power(CAUSTIC_R, 2 * MIRROR_D + SOURCE_H, 1e-3)


def _hits(reading, fibre, background=0.0):
    """Caustic hits counted from the estimate alone: each hit contributes W L dl with the cone weight
    W = Omega A cos(theta) and cos(theta) > 1 - 1e-5 across the mirror image, in place of the
    background's W b dl; the background alone reads b G dl (G the fibre's étendue; its sample-to-sample
    spread, from cos(theta) over the cone, is ~1e-4 of a hit here)."""
    value = 2 * np.pi * (1 - np.cos(fibre.acceptance)) * fibre.area * DL
    return (reading.power_W - background * fibre.etendue * DL) * reading.samples / (value * (1 - background))


def test_all_samples_is_complete_and_says_so():
    scene, fibre, _ = _smooth()
    reading = et.observe(scene, fibre, 20_000, band=BAND, seed=1)
    assert (reading.status, reading.stopped_by, reading.samples, reading.samples_requested) == \
        ("complete", "samples", 20_000, 20_000)
    assert reading.target_rel_error is None and reading.target_reached is None and reading.error_trusted
    assert reading.pixel_samples is None and reading.time_limit_s is None


@pytest.mark.parametrize("samples", [1, 2])
def test_one_sample_or_no_signal_has_an_unknown_error_not_zero(samples):
    """One sample has no variance estimate; two samples that both missed say nothing of what they missed.
    Either way the error is None (null in the record), never 0, and the bar is not trusted."""
    scene = et.Scene()
    scene.add(et.Sphere(0.01), et.emitter(1.0), et.translate(0, 0, -1))  # hit ~1e-4 of the time
    reading = et.observe(scene, et.Pixel(1e-3, 1e-3), samples, band=BAND, seed=0)
    assert reading.power_W == 0.0 and reading.power_error_W is None and reading.radiance_error_W_m2_sr is None
    assert reading.spectral_power_error_W_nm is None and not reading.error_trusted
    record = json.loads(json.dumps(reading.record("p"), allow_nan=False))
    assert record["power_error_W"] is None and record["rel_error"] is None and record["error_trusted"] is False


def test_time_limit_zero_does_not_claim_a_complete_zero():
    scene, fibre, _ = _smooth()
    reading = et.observe(scene, fibre, 10**6, band=BAND, time_limit=0)
    assert (reading.status, reading.stopped_by, reading.samples) == ("partial", "time", 0)
    assert reading.power_error_W is None and np.isnan(reading.rel_error) and not reading.error_trusted
    assert describe(reading.outcome()).startswith("partial (time limit 0 s): error unknown after 0 of 1,000,000")


def test_time_limit_stops_within_one_task_and_records_it():
    """Tasks made to last 0.5 s (a sleep before each; tiny ray counts), two threads, a 0.75 s limit: tasks
    0, 1 run 0-0.5 s, 2, 3 run 0.5-1.0 s while 4, 5 wait. The limit is seen while waiting, so 4 and 5
    are cancelled and the run ends with 2, 3 at ~1.0 s: over by less than one task (a check only after
    each merged task would also wait for 4 and 5, to ~1.5 s). Partial, stopped by the time, the limit
    recorded, and exactly the four tasks kept."""
    import time

    scene, fibre, _ = _smooth()
    session = et.Session(scene, fibre, band=BAND, batch=256, threads=2)
    run_task = session._run_task

    def slow(task):
        time.sleep(0.5)
        return run_task(task)

    session._run_task = slow
    reading = session.run(10**9, time_limit=0.75)
    assert (reading.status, reading.stopped_by, reading.time_limit_s) == ("partial", "time", 0.75)
    assert reading.samples == 4 * 256 and reading.samples_requested == 10**9
    assert 0.95 <= reading.seconds < 1.4


def test_cancelled_image_has_per_pixel_counts_and_no_biased_total():
    """A CCD cancelled after its first task: 16 tasks of 4 pixels x 256 samples, at most the runner's window
    (4) in flight. The pixels that ran keep their samples, the rest have none; the total over the image
    is unavailable (with the reason), not the sum of a part; the sampled pixels read what a full run of
    those tasks reads."""
    scene, _, _ = _smooth()
    ccd = et.CCDArray((8, 8), 0.01, 0.01)
    token = et.CancelToken()
    reading = et.observe(scene, ccd, 256, band=BAND, batch=1024, threads=2, cancel=token,
                         progress=lambda p: token.cancel())
    counts = reading.pixel_samples
    assert counts.shape == (8, 8) and reading.status == "partial" and reading.stopped_by == "cancel"
    assert set(np.unique(counts)) == {0, 256} and np.count_nonzero(counts) <= 16 and reading.samples == 0
    assert reading.total_power_W is None and "pixels have no sample" in reading.total_power_note
    full = et.observe(scene, ccd, 256, band=BAND, batch=1024)
    ran = counts == 256
    assert np.array_equal(reading.power_W[ran], full.power_W[ran])
    assert full.total_power_W == pytest.approx(full.power_W.sum(), rel=1e-12) and full.total_power_note is None
    assert full.total_power_error_W == pytest.approx(np.sqrt(np.nansum(full.power_error_W**2)), rel=1e-12)


def test_target_reached_on_a_smooth_case():
    scene, fibre, expected = _smooth()
    reading = et.observe(scene, fibre, 10**8, band=BAND, seed=3, target_rel_error=0.01)
    assert (reading.status, reading.stopped_by, reading.target_reached) == ("complete", "target", True)
    assert reading.target_rel_error == 0.01 and reading.rel_error <= 0.01 and reading.error_trusted
    assert reading.samples < reading.samples_requested == 10**8
    assert reading.samples_to_target is None and abs(reading.power_W - expected) < 4 * reading.power_error_W
    assert describe(reading.record("f")).startswith("target 1 % reached: ")


def test_cap_hit_gives_the_forecast_and_the_forecast_holds():
    """A 0.5 % target with a 20,000-sample cap on the smooth case is not reached (the error is ~1.4 %):
    partial, stopped by the cap, with the forecast n ((rel / target)^2 - 1) more samples. Running that
    many samples in all (another seed) gives an error within 15 % of the target (the error falls as
    1 / sqrt(n); the error bar's own scatter is a few %)."""
    scene, fibre, _ = _smooth()
    reading = et.observe(scene, fibre, 20_000, band=BAND, seed=4, target_rel_error=0.005)
    assert (reading.status, reading.stopped_by, reading.target_reached) == ("partial", "samples", False)
    assert reading.samples_to_target > 0 and reading.seconds_to_target > 0
    text = describe(reading.record("f"))
    assert text.startswith("target 0.5 % not reached: stopped at the cap of 20,000 samples before reaching the "
                           "target (error ") and "; about " in text
    longer = et.observe(scene, fibre, 20_000 + reading.samples_to_target, band=BAND, seed=5)
    assert longer.rel_error == pytest.approx(0.005, rel=0.15)


def test_target_not_reached_in_time_says_so():
    scene, fibre, _ = _caustic()
    reading = et.observe(scene, fibre, 10**9, band=BAND, target_rel_error=1e-4, time_limit=0.3)
    assert (reading.status, reading.stopped_by, reading.target_reached) == ("partial", "time", False)
    assert "(time limit 0.3 s)" in describe(reading.record("f"))


def test_cancel_of_a_target_run():
    scene, fibre, _ = _smooth()
    token = et.CancelToken()
    reading = et.observe(scene, fibre, 10**8, band=BAND, target_rel_error=1e-5, batch=4096, cancel=token,
                         progress=lambda p: token.cancel())
    assert (reading.status, reading.stopped_by, reading.target_reached) == ("partial", "cancel", False)
    assert "(cancelled)" in describe(reading.record("f"))


@pytest.mark.parametrize("background", [0.0, 1e-5])
def test_heavy_tail_guard_waits_for_ten_caustic_hits(background):
    """On the caustic the relative error is ~1 / sqrt(hits): a 40 % target is met from ~7 hits on, and
    the variance's relative error r ~ 1 / sqrt(hits) is below 0.5 from 5 on. With the session's non-zero
    floor off, the trust rule holds the run: without a background its evidence floor (10 non-zero
    samples); with a dim background (1e-5: every sample non-zero, ~8 % of the mean) the peak share,
    1 / (hits + B) <= 10 %, with B = N b G / (Omega A) the background's sum in units of one hit (~1 at
    ~10^5 samples). Every seed must stop with hits + B >= 9.9, hits counted from its estimate (planted:
    without the trust test in the stop rule seeds stop at 7 hits; without the peak share, the
    background case stops at 6-7). The first check comes after 40,000 samples (~5 hits): before any hit
    the background alone looks smooth, a tail no diagnostic sees, so the seeds are the first 8 whose
    first 40,000 samples hold a hit (P(none) = e^-5 per seed)."""
    scene, fibre, _ = _caustic(background)

    def first_samples_hit(seed):
        session = et.Session(scene, fibre, band=BAND, seed=seed, batch=2048, threads=1)
        return _hits(session.run(40_000), fibre, background) > 0.5

    seeds = [seed for seed in range(40) if first_samples_hit(seed)][:8]
    assert len(seeds) == 8
    for seed in seeds:
        session = et.Session(scene, fibre, band=BAND, seed=seed, batch=2048, threads=1)
        reading = session.run(10**7, target_rel_error=0.4, min_samples=40_000, min_nonzero=0)
        assert reading.target_reached and reading.rel_error <= 0.4
        hit = 2 * np.pi * (1 - np.cos(fibre.acceptance)) * fibre.area
        assert _hits(reading, fibre, background) + reading.samples * background * fibre.etendue / hit >= 9.9, seed


def test_error_bar_trust_on_a_caustic_and_on_a_smooth_case():
    """The diagnostic against the error bars' actual behaviour over 40 seeds.

    Caustic at 40,000 samples (~5 hits each): flagged untrusted in nearly every run (P(>= 10 hits) ~ 3 %),
    and rightly: the reported error bars themselves scatter by > 12 % between seeds (theory ~1 / (2
    sqrt 5) = 22 %). Smooth case at 20,000 samples: trusted in every run, its error bars scatter by < 5 %
    and cover the closed form (>= 34 of 40 within 2 sigma). A long caustic run (~60 hits) is trusted and
    agrees with the closed form of the mirror image."""
    scene, fibre, expected = _caustic()
    heavy = [et.observe(scene, fibre, 40_000, band=BAND, seed=s) for s in range(40)]
    errors = np.array([r.power_error_W for r in heavy if r.power_error_W is not None])
    assert sum(r.error_trusted for r in heavy) <= 5
    assert len(errors) >= 36 and errors.std() / errors.mean() > 0.12
    long = et.observe(scene, fibre, 500_000, band=BAND, seed=99)
    assert long.error_trusted and abs(long.power_W - expected) < 4 * long.power_error_W
    scene, fibre, expected = _smooth()
    light = [et.observe(scene, fibre, 20_000, band=BAND, seed=s) for s in range(40)]
    errors = np.array([r.power_error_W for r in light])
    assert all(r.error_trusted for r in light) and errors.std() / errors.mean() < 0.05
    assert sum(abs(r.power_W - expected) <= 2 * r.power_error_W for r in light) >= 34


def test_image_error_trust_needs_samples_per_pixel():
    """A CCD at 4 samples per pixel cannot estimate its pixels' variances: not trusted; at 256 (the sphere
    filling its view) it is."""
    scene = et.Scene()
    scene.add(et.Sphere(1.0), et.emitter(1.0), et.translate(0, 0, -1.5))
    ccd = et.CCDArray((4, 4), 0.01, 0.01)
    assert not et.observe(scene, ccd, 4, band=BAND).error_trusted
    assert et.observe(scene, ccd, 256, band=BAND).error_trusted
