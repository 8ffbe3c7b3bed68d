"""Dispersion: a 60 deg N-BK7 prism at fixed incidence spreads a small sun into a spectrum.

The sun (angular radius 2 mrad) shines on the left face of an equilateral prism (apex up, edge along
y) at 50 deg incidence; a pinhole camera (the observer model of a CCD behind a pinhole) looks back
through the right face. For each wavelength the sun appears in the direction -e(lambda), where e is
the sun's direction after refraction at both faces by Snell's law with the Sellmeier index n(lambda)
of N-BK7 (engine.spectral.optical_data, checked against Schott's data sheet in test_optical_data). The spot of
each bin is the sun's disk smeared over the bin's wavelengths: its centroid along the image x axis is
the mean over the bin of tan-plane coordinate u(lambda) of -e(lambda) (first order in the sun's 2 mrad
radius; the second-order shape term is below 0.02 px here).
"""

import numpy as np
import pytest

from etendue import engine as et
from etendue.engine.spectral import optical_data

BAND = et.Band(400.0, 700.0, 6)
SIDE, DEPTH = 0.1, 0.1
HEIGHT = SIDE * np.sqrt(3.0) / 2.0
LEFT_NORMAL = np.array([-np.sqrt(3.0) / 2.0, 0.0, 0.5])
RIGHT_NORMAL = np.array([np.sqrt(3.0) / 2.0, 0.0, 0.5])
INCIDENCE = np.radians(50.0)
SUN_RADIUS = 2e-3
PIXELS, FOV = (300, 31), 0.06


def _prism():
    """Equilateral prism mesh (side 0.1 m, apex up at z = HEIGHT, 0.2 m long in y), normals out."""
    return et.TriangleMesh.prism([(-SIDE / 2, 0.0), (SIDE / 2, 0.0), (0.0, HEIGHT)], 2 * DEPTH)


def _refract(i, n, eta):
    """Snell refraction of unit i through a surface of unit normal n facing i, eta = n_from / n_to."""
    cos_i = -np.dot(n, i)
    cos_t = np.sqrt(1.0 - eta * eta * (1.0 - cos_i * cos_i))
    return eta * i + (eta * cos_i - cos_t) * n


def _sun_direction():
    """Travel direction of the sun's light: 50 deg from the left face's inward normal, tilted up."""
    along_face = np.array([0.5, 0.0, np.sqrt(3.0) / 2.0])
    return np.cos(INCIDENCE) * -LEFT_NORMAL + np.sin(INCIDENCE) * along_face


def _exit_direction(wavelength_nm, index):
    inside = _refract(_sun_direction(), LEFT_NORMAL, 1.0 / index(np.array([wavelength_nm]))[0])
    return _refract(inside, -RIGHT_NORMAL, index(np.array([wavelength_nm]))[0])


def test_prism_spectrum_centroids_follow_snell_and_sellmeier():
    """Per bin, |centroid - prediction| < 4 sigma_centroid + 0.05 px, and the spots move monotonically
    (blue deviated most). sigma_centroid propagates the reading's per-pixel standard errors through
    c = sum(I u) / sum(I). The prediction is independent of the engine's optics: vector Snell's law
    written here and the N-BK7 Sellmeier index."""
    index = optical_data.glass("N-BK7")
    scene = et.Scene(lights=[et.DistantLight(1.0, _sun_direction(), angular_radius=SUN_RADIUS)])
    scene.add(_prism(), et.Material(bsdf=et.Dielectric(index)))
    centre = _exit_direction(550.0, index)
    face_centre = np.array([SIDE / 4.0, 0.0, HEIGHT / 2.0])
    position = face_centre + 0.3 * centre
    camera = et.PinholeCamera(PIXELS, FOV, transform=et.look_at(position, face_centre, up=(0.0, 1.0, 0.0)))
    reading = et.observe(scene, camera, 96, band=BAND, seed=5)
    assert "dispersion" in reading.effects
    assert reading.counters["dispersed_paths"] > 0

    image = reading.spectral_radiance_W_m2_sr_nm  # (ny, nx, bins)
    # Dark pixels (no non-zero sample) have unknown errors (NaN); their sample variance, 0, is what
    # they add to the centroid's.
    error = np.nan_to_num(reading.spectral_radiance_error_W_m2_sr_nm, nan=0.0)
    nx = PIXELS[0]
    half = np.tan(0.5 * FOV)
    u_pixels = ((np.arange(nx) + 0.5) / nx * 2.0 - 1.0) * half
    frame = camera.transform.linear
    x_axis, z_axis = frame[:, 0], frame[:, 2]
    nodes, weights = np.polynomial.legendre.leggauss(8)
    pixel = 2.0 * half / nx
    centroids = []
    for b, (lo, hi) in enumerate(zip(BAND.edges_nm[:-1], BAND.edges_nm[1:])):
        column = image[:, :, b].sum(axis=0)
        column_err = np.sqrt((error[:, :, b] ** 2).sum(axis=0))
        total = column.sum()
        c = (column * u_pixels).sum() / total
        sigma = np.sqrt((column_err**2 * (u_pixels - c) ** 2).sum()) / total
        wl = 0.5 * (lo + hi) + 0.5 * (hi - lo) * nodes
        u = []
        for w in wl:
            v = -_exit_direction(w, index)
            u.append(np.dot(v, x_axis) / -np.dot(v, z_axis))
        expected = 0.5 * (weights * np.array(u)).sum()
        assert abs(c - expected) < 4.0 * sigma + 0.05 * pixel, (b, (c - expected) / pixel, sigma / pixel)
        centroids.append(c)
    steps = np.diff(centroids)
    assert np.all(steps > 0) or np.all(steps < 0)
    assert abs(centroids[0] - centroids[-1]) > 40 * pixel  # the spectrum spans tens of pixels


def test_one_bin_band_still_disperses():
    """With one bin the path's wavelength is still sampled within the band: the prism's spot is the
    whole 400-700 nm spectrum smeared, so its centroid is the band average of u(lambda) (the six-bin
    test's bins averaged), within 4 sigma + 0.05 px."""
    index = optical_data.glass("N-BK7")
    band = et.Band(400.0, 700.0, 1)
    scene = et.Scene(lights=[et.DistantLight(1.0, _sun_direction(), angular_radius=SUN_RADIUS)])
    scene.add(_prism(), et.Material(bsdf=et.Dielectric(index)))
    centre = _exit_direction(550.0, index)
    face_centre = np.array([SIDE / 4.0, 0.0, HEIGHT / 2.0])
    camera = et.PinholeCamera(PIXELS, FOV, transform=et.look_at(face_centre + 0.3 * centre, face_centre,
                                                                  up=(0.0, 1.0, 0.0)))
    reading = et.observe(scene, camera, 32, band=band, seed=6)
    assert "dispersion" in reading.effects
    nx, half = PIXELS[0], np.tan(0.5 * FOV)
    u_pixels = ((np.arange(nx) + 0.5) / nx * 2.0 - 1.0) * half
    column = reading.radiance_W_m2_sr.sum(axis=0)
    column_err = np.sqrt((np.nan_to_num(reading.radiance_error_W_m2_sr, nan=0.0) ** 2).sum(axis=0))
    c = (column * u_pixels).sum() / column.sum()
    sigma = np.sqrt((column_err**2 * (u_pixels - c) ** 2).sum()) / column.sum()
    frame = camera.transform.linear
    nodes, weights = np.polynomial.legendre.leggauss(16)
    u = [np.dot(-_exit_direction(w, index), frame[:, 0]) / -np.dot(-_exit_direction(w, index), frame[:, 2])
         for w in 550.0 + 150.0 * nodes]
    expected = 0.5 * (weights * np.array(u)).sum()
    assert abs(c - expected) < 4.0 * sigma + 0.05 * 2.0 * half / nx


def test_non_dispersive_scene_carries_every_bin():
    """The same prism with a constant index: no path is split ("dispersion" skipped, counter 0)."""
    scene = et.Scene(lights=[et.DistantLight(1.0, _sun_direction(), angular_radius=SUN_RADIUS)])
    scene.add(_prism(), et.Material(bsdf=et.Dielectric(1.5168)))
    reading = et.observe(scene, et.Pixel(1e-3, 1e-3, transform=et.translate(0.3, 0.0, 0.0)), 2000,
                         band=BAND, seed=1)
    assert "dispersion" in reading.effects_skipped
    assert reading.counters.get("dispersed_paths", 0) == 0


def test_invalid_index_is_refused():
    """A dispersive index that is not > 0 over the band fails with a clear message."""
    bad = et.TabulatedSpectrum([300.0, 600.0, 650.0, 800.0], [1.5, 1.5, 0.0, 0.0])
    scene = et.Scene(background=1.0)
    scene.add(et.Sphere(1.0), et.Material(bsdf=et.Dielectric(bad)))
    with pytest.raises(ValueError, match="refractive ind"):
        et.observe(scene, et.Pixel(1e-3, 1e-3, transform=et.translate(0.0, 0.0, 2.0)), 2000, band=BAND)
