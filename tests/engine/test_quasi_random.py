"""Randomised quasi-Monte Carlo observations: unbiased, honest error bars, faster convergence."""

import numpy as np
import pytest
from scipy import integrate

import analytic as an
from etendue import engine as et

BAND = et.Band(400.0, 500.0, 1)


def _cavity():
    """A fibre (r = 1 mm, 30 deg) in a uniform cavity of L = 1 per nm: P = pi A sin^2(theta) L dlambda.

    With uniform-cone sampling the per-sample weight Omega A cos(theta) varies smoothly, so the
    estimate is not zero-variance and quasi-random points can show their faster convergence."""
    scene = et.Scene()
    scene.add(et.Sphere(5.0), et.emitter(1.0, two_sided=True))
    fibre = et.Fibre(1e-3, np.radians(30.0))
    return scene, fibre, fibre.etendue * 100.0


def test_quasi_random_is_unbiased_with_honest_errors():
    """Over 30 seeds, ((P - P_exact) / sigma)^2 from 16 randomisations averages within the chi-square
    99 % band for 30 dof, [0.46, 1.79] (sigma from the randomisations' spread)."""
    scene, fibre, exact = _cavity()
    z2 = []
    for seed in range(30):
        r = et.observe(scene, fibre, 4096, band=BAND, seed=seed, quasi_random=True, randomisations=16)
        z2.append(((r.power_W - exact) / r.power_error_W) ** 2)
    assert 0.46 <= np.mean(z2) <= 1.79


def test_quasi_random_converges_faster_than_n_to_the_minus_half():
    """The error reported by RQMC falls with a log-log slope steeper than -0.6 in the sample count
    (plain Monte Carlo: -1/2), from 2^10 to 2^16 samples (16 randomisations)."""
    scene, fibre, _ = _cavity()
    sizes = 2 ** np.arange(10, 17, 2)
    errors = [et.observe(scene, fibre, int(n), band=BAND, seed=1, quasi_random=True).rel_error for n in sizes]
    plain = [et.observe(scene, fibre, int(n), band=BAND, seed=1).rel_error for n in sizes]
    assert np.polyfit(np.log(sizes), np.log(errors), 1)[0] < -0.6
    assert np.polyfit(np.log(sizes), np.log(plain), 1)[0] == pytest.approx(-0.5, abs=0.05)


def test_quasi_random_is_reproducible_and_validated():
    """The same seed gives bit-identical readings for 1 and 2 threads (a fibre and a CCD); sight lines
    (which sample nothing) and bad counts refuse."""
    scene, fibre, _ = _cavity()
    a = et.observe(scene, fibre, 10_000, band=BAND, seed=4, quasi_random=True, threads=1)
    b = et.observe(scene, fibre, 10_000, band=BAND, seed=4, quasi_random=True, threads=2)
    assert a.power_W == b.power_W and a.power_error_W == b.power_error_W
    ccd = et.CCDArray((5, 3), 0.05, 0.03)
    c = et.observe(scene, ccd, 64, band=BAND, seed=4, quasi_random=True, threads=1, batch=200)
    d = et.observe(scene, ccd, 64, band=BAND, seed=4, quasi_random=True, threads=2)
    assert np.array_equal(c.power_W, d.power_W) and np.array_equal(c.power_error_W, d.power_error_W)
    with pytest.raises(ValueError, match="quasi_random"):
        et.observe(scene, et.SightLine(), 4, quasi_random=True)
    with pytest.raises(ValueError, match="randomisations"):
        et.observe(scene, fibre, 100, quasi_random=True, randomisations=1)


def _disk_under_ccd():
    """An 8 x 8 CCD (1 cm pixels) 10 cm above a coaxial emitting disk (r = 5 cm, L = 1 per nm)."""
    scene = et.Scene()
    scene.add(et.Disk(0.05), et.emitter(1.0), et.translate(0.0, 0.0, -0.1))
    return scene, et.CCDArray((8, 8), 0.08, 0.08)


def _disk_pixel_powers():
    """Per-pixel power of :func:`_disk_under_ccd` (dblquad of the coaxial-disk irradiance; by symmetry
    only the 10 distinct pixels are integrated). Image rows run from +Y down, columns from -X."""
    centres = (np.arange(8) + 0.5) * 0.01 - 0.04
    cache, image = {}, np.zeros((8, 8))
    for row in range(8):
        for col in range(8):
            key = tuple(sorted((abs(centres[col]), abs(centres[row]))))
            if key not in cache:
                cache[key] = an.parallel_disk_pixel_power(1.0, 0.05, 0.1, (-key[0], -key[1]), 0.005, 0.005, 100.0)[0]
            image[row, col] = cache[key]
    return image


def test_quasi_random_ccd_is_unbiased_with_honest_errors_and_beats_plain_monte_carlo():
    """RQMC on a CCD (per-pixel Cranley-Patterson rotations of 16 scrambled Sobol sequences): the 64
    pixels' z = (P - P_exact) / sigma, sigma from 16 randomisations (t-distributed, 15 dof: E z^2 =
    15/13), average z^2 within [0.55, 1.9] and stay below 5.5; at the same 4096 samples per pixel the
    RMS relative error is below 0.6 of plain Monte Carlo's (the cosine-weighted integrand is smooth
    except at the disk's edge)."""
    scene, ccd = _disk_under_ccd()
    exact = _disk_pixel_powers()
    rq = et.observe(scene, ccd, 4096, band=BAND, seed=9, quasi_random=True)
    mc = et.observe(scene, ccd, 4096, band=BAND, seed=9)
    z = (rq.power_W - exact) / rq.power_error_W
    assert 0.55 <= np.mean(z**2) <= 1.9 and np.abs(z).max() < 5.5, z
    rms = lambda r: np.sqrt(np.mean(((r.power_W - exact) / exact) ** 2))  # noqa: E731
    assert rms(rq) < 0.6 * rms(mc), (rms(rq), rms(mc))


def test_a_target_error_with_quasi_random_stops_at_a_whole_net_and_meets_it():
    """A 1 % target on the RQMC CCD (cap 10^5 samples per pixel): each of 3 seeds stops on the target (complete, error bar trusted) with
    every one of the 16 randomisations holding 2^m points per pixel (a checkpoint, not any round); the
    pixels' actual RMS relative error against the quadrature is at or below the target (the true error
    halves, or better, between checkpoints: measured 0.65-0.77 of it), and z = (P - P_exact) / sigma
    keeps E z^2 ~ 15/13 (mean z^2 within [0.55, 1.9], as for a fixed count). A 0.1 % target capped at
    2048 samples per pixel is not reached: partial, stopped by the cap, still quasi-random, with a
    forecast."""
    scene, ccd = _disk_under_ccd()
    exact = _disk_pixel_powers()
    for seed, batch in ((0, None), (1, None), (2, 20_000)):  # 20,000 rays: 19 points per task, planned as 16
        r = et.observe(scene, ccd, 10**5, band=BAND, seed=seed, quasi_random=True, target_rel_error=0.01,
                       batch=batch)
        assert (r.status, r.stopped_by, r.target_reached, r.quasi_random) == ("complete", "target", True, True)
        assert r.rel_error <= 0.01 and r.error_trusted
        per_randomisation = r.samples // 16
        assert r.samples == 16 * per_randomisation and np.all(r.pixel_samples == r.samples)
        assert per_randomisation & (per_randomisation - 1) == 0, r.samples
        assert np.sqrt(np.mean(((r.power_W - exact) / exact) ** 2)) <= 0.01
        assert 0.55 <= np.mean(((r.power_W - exact) / r.power_error_W) ** 2) <= 1.9
    capped = et.observe(scene, ccd, 2048, band=BAND, seed=5, quasi_random=True, target_rel_error=0.001)
    assert (capped.status, capped.stopped_by, capped.target_reached) == ("partial", "samples", False)
    assert capped.quasi_random and capped.samples == 2048 and capped.samples_to_target > 0


def test_quasi_random_camera_edge_pixels():
    """A pinhole camera sees a half-plane emitter (L = 1 per nm) whose edge crosses one pixel column at
    a known fraction f of its width: those pixels read f L (the pixel's image-plane area is sampled
    uniformly), the others L or 0 exactly. RQMC over the 16 edge pixels: mean z^2 within [0.35, 2.3]
    (16 t_15 values), and the errors shrink 4x faster than n^(-1/2) would allow between 256 and 4096
    samples: each randomisation's points stratify the pixel."""
    nx, ny, fov = 16, 16, 0.5
    half = np.tan(0.25)
    width = 2 * half / nx
    f = 0.37
    x0 = -half + 9 * width + (1.0 - f) * width  # column 9 is covered on its right-hand f
    scene = et.Scene()
    scene.add(et.Rectangle(100.0, 100.0), et.emitter(1.0), et.translate(x0 + 50.0, 0.0, -1.0))
    camera = et.PinholeCamera((nx, ny), fov)
    errors = []
    for spp in (256, 4096):
        reading = et.observe(scene, camera, spp, band=BAND, seed=2, quasi_random=True)
        image = reading.radiance_W_m2_sr / 100.0
        assert np.all(image[:, :9] == 0.0) and np.allclose(image[:, 10:], 1.0, rtol=1e-12)
        edge, error = image[:, 9], reading.radiance_error_W_m2_sr[:, 9] / 100.0
        z = (edge - f) / error
        assert 0.35 <= np.mean(z**2) <= 2.3, z
        errors.append(np.sqrt(np.mean(error**2)))
    assert errors[1] < errors[0] / 4.0 / 1.5, errors


def test_partial_quasi_random_image_is_unbiased_and_large_seeds_work():
    """A quasi-random camera render cancelled after 6 tasks (4 randomisations, tiles of 256 rays, so the
    first round has not reached every pixel with every randomisation) reads the uniform background
    exactly in every pixel: each pixel averages only the randomisations that reached it. Seeds up to
    2^64 - 1 work for imaging RQMC."""
    scene = et.Scene(background=1.0)
    camera = et.PinholeCamera((32, 32), 0.5)
    cancel = et.CancelToken()
    merged = []

    def progress(p):
        merged.append(p)
        if len(merged) == 6:
            cancel.cancel()

    reading = et.observe(scene, camera, 64, band=BAND, quasi_random=True, randomisations=4, batch=256,
                         threads=1, progress=progress, cancel=cancel)
    assert reading.status == "partial"
    np.testing.assert_allclose(reading.radiance_W_m2_sr, 100.0, rtol=1e-12)
    big = et.observe(scene, et.PinholeCamera((4, 4), 0.5), 8, band=BAND, seed=2**64 - 1, quasi_random=True)
    np.testing.assert_allclose(big.radiance_W_m2_sr, 100.0, rtol=1e-12)


def _lamp_in_a_sphere():
    """A 1 mm cosine pixel looking down (-Z) at the centre of a Lambertian sphere (radius R = 1 m,
    rho = 0.5, seen from inside) lit by an isotropic point light (I = 1 per nm) off centre at s. Returns
    the scene, the pixel and P = A dl (rho / pi) [int_hemisphere I cos_x / |x - s|^2 cos(theta) dw +
    pi rho I / (R^2 (1 - rho))], x = R w the wall point seen along w and cos_x = (s - x) . (-x / R) /
    |x - s| (scipy dblquad).

    Derivation: inside a sphere, light leaving any Lambertian wall element lands uniformly on the whole
    wall (the view factor from dA to dA' is dA' / (4 pi R^2)), so once reflected the lamp's flux 4 pi I
    gives every wall point the irradiance rho I / R^2 (1 + rho + rho^2 + ...) = rho I / (R^2 (1 - rho));
    the direct part I cos_x / |x - s|^2 is not uniform. The wall's radiance is rho / pi times the sum.
    Every bounce's direction matters, and the lamp, a delta light, is reached by next-event estimation
    only. The pixel is treated as a point: across 1 mm the integrand varies by O(1e-6)."""
    rho, radius, intensity, s = 0.5, 1.0, 1.0, np.array([0.3, 0.1, 0.4])
    scene = et.Scene(lights=[et.PointLight(intensity, et.translate(*s))])
    scene.add(et.Sphere(radius), et.lambertian(rho))
    pixel = et.Pixel(1e-3, 1e-3, sampling="cosine")  # at the origin, looking down (-Z)

    def direct(phi, theta):
        w = np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), -np.cos(theta)])
        x = radius * w
        to_lamp = s - x
        d2 = to_lamp @ to_lamp
        cos_x = to_lamp @ (-w) / np.sqrt(d2)
        return intensity * cos_x / d2 * np.cos(theta) * np.sin(theta)

    value, _ = integrate.dblquad(direct, 0.0, np.pi / 2, 0.0, 2 * np.pi, epsabs=0.0, epsrel=1e-10)
    radiance_integral = rho / np.pi * (value + np.pi * rho * intensity / (radius**2 * (1.0 - rho)))
    return scene, pixel, pixel.area * radiance_integral * (BAND.max_nm - BAND.min_nm)


def test_quasi_random_bounce_rounds_are_unbiased_with_honest_errors():
    """With the first two bounce rounds' uniforms (light sample, direction, roulette) continuing each
    ray's quasi-random point (the pixel's 4 dimensions, then 2 x 6: the sequence's 16), a pixel in a
    sphere lit by an off-centre lamp (:func:`_lamp_in_a_sphere`, closed form up to a 2D quadrature)
    reads it without bias: over 30 seeds, mean z^2 (sigma from 16 randomisations' spread) within the
    chi-square 99 % band for 30 dof, [0.46, 1.79]."""
    scene, pixel, exact = _lamp_in_a_sphere()
    assert et.Session(scene, pixel, band=BAND, quasi_random=True).quasi_random_dimensions == 16  # 4, then 2 x 6
    z2 = []
    for seed in range(30):
        r = et.observe(scene, pixel, 4096, band=BAND, seed=seed, quasi_random=True, randomisations=16)
        z2.append(((r.power_W - exact) / r.power_error_W) ** 2)
    assert 0.46 <= np.mean(z2) <= 1.79, np.mean(z2)


def _lit_room():
    """A closed 1 m cube of six inward-facing Lambertian walls (Rectangles, rho = 0.5) with a 0.5 m
    emitting patch (L = 1 per nm) facing down 0.1 mm under the ceiling, and an 8 x 8 pinhole camera
    inside looking at the far wall and floor: most of each pixel's noise is the first vertex's light
    sample and bounce direction (its footprint on the walls is small)."""
    scene = et.Scene()
    grey = et.lambertian(0.5)
    for face in (et.Transform(), et.rotate_x(np.pi), et.rotate_x(np.pi / 2), et.rotate_x(-np.pi / 2),
                 et.rotate_y(np.pi / 2), et.rotate_y(-np.pi / 2)):
        scene.add(et.Rectangle(1.0, 1.0), grey, et.translate(0.0, 0.0, 0.5) @ face @ et.translate(0.0, 0.0, -0.5))
    scene.add(et.Rectangle(0.5, 0.5), et.emitter(1.0), et.translate(0.0, 0.0, 1.0 - 1e-4) @ et.rotate_x(np.pi))
    look = et.translate(0.0, -0.45, 0.5) @ et.rotate_x(np.radians(80.0))  # -Z (the view) towards +Y, a little down
    return scene, et.PinholeCamera((8, 8), np.radians(60.0), transform=look)


def test_quasi_random_bounce_rounds_stratify_a_camera_pixel_s_first_vertex():
    """In a lit room (:func:`_lit_room`) at 16 samples per pixel (2 randomisations of 8 points), the
    per-pixel noise (RMS over pixels of the standard deviation over 8 seeds, relative to the mean) with
    the bounce rounds' uniforms quasi-random is below 0.88 of that with only the camera's own two
    dimensions quasi-random (measured 0.78 on bench (g)'s room, whose geometry this follows; the
    estimate's own precision is ~3 % from 8 x 64 values). Both image means agree within their errors."""
    from etendue.engine.run import session as sessions

    scene, camera = _lit_room()
    noise, means = {}, {}
    for rounds in (0, sessions.QUASI_RANDOM_ROUNDS):
        saved, sessions.QUASI_RANDOM_ROUNDS = sessions.QUASI_RANDOM_ROUNDS, rounds
        try:
            images = np.array([et.observe(scene, camera, 16, band=BAND, seed=seed, quasi_random=True,
                                          randomisations=2).radiance_W_m2_sr for seed in range(8)])
        finally:
            sessions.QUASI_RANDOM_ROUNDS = saved
        means[rounds] = images.mean(axis=(1, 2))
        noise[rounds] = np.sqrt(np.mean(images.var(axis=0, ddof=1))) / images.mean()
    assert noise[sessions.QUASI_RANDOM_ROUNDS] < 0.88 * noise[0], noise
    a, b = means.values()
    assert abs(a.mean() - b.mean()) < 4.0 * np.sqrt((a.var(ddof=1) + b.var(ddof=1)) / len(a))
