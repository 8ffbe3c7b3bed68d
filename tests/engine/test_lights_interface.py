"""The light interface (lights/base.py): what each light binds to, and a new light kind in one class.

Closed forms: a point light at height h on the axis of a 2a x 2a pixel delivers P = I dl Omega_pixel
(test_radiometry_lights.py derives it); a uniform disk of angular radius a and irradiance E has radiance
E / (pi sin^2 a) (E = L pi sin^2 a is the disk's projected solid angle times L).
"""

import numpy as np
import pytest

import analytic as an
from etendue import engine as et
from etendue.engine.lights.base import DistantCones, DistantDeltas, Light, PointDeltas
from etendue.engine.lights.sampler import LightSampler
from etendue.engine.lights.surface import SurfaceEmitter

BAND = et.Band(400.0, 500.0, 2)


def _bins(spectrum):
    return spectrum.bin_average(BAND)


def test_point_light_binds_to_its_origin_axis_and_intensity():
    """A spot turned upside down (rotate_x(pi)) aims along world +Z; its row holds I per bin."""
    spot = et.SpotProfile(0.4)
    light = et.PointLight(et.TabulatedSpectrum([400.0, 500.0], [1.0, 3.0]),
                          et.translate(0.1, -0.2, 0.3) @ et.rotate_x(np.pi), spot=spot)
    row = light.bind(_bins)
    assert isinstance(row, PointDeltas) and len(row) == 1 and row.spots == (spot,)
    np.testing.assert_allclose(row.positions, [[0.1, -0.2, 0.3]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(row.axes, [[0.0, 0.0, 1.0]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(row.intensity, [[1.5, 2.5]], rtol=1e-14)  # a linear ramp's bin averages
    np.testing.assert_array_equal(row.scale, [row.intensity.max()])


def test_distant_lights_bind_to_a_cone_or_a_delta():
    """A sun of radius a: cone towards the light, sin^2(a/2), radiance E / (pi sin^2 a); a = 0: a delta of E."""
    a, E = 0.05, 2.0
    sun = et.DistantLight(E, (0.0, 0.6, -0.8), angular_radius=a).bind(_bins)
    assert isinstance(sun, DistantCones)
    np.testing.assert_allclose(sun.axes, [[0.0, -0.6, 0.8]], rtol=1e-15)
    np.testing.assert_allclose(sun.sin2_half, [np.sin(a / 2) ** 2], rtol=1e-15)
    np.testing.assert_allclose(sun.radiance, [[E / (np.pi * np.sin(a) ** 2)] * 2], rtol=1e-14)
    delta = et.DistantLight(E, (0.0, 0.0, -1.0)).bind(_bins)
    assert isinstance(delta, DistantDeltas)
    np.testing.assert_array_equal(delta.irradiance, [[E, E]])


def test_rows_stack_in_order_and_empty_records_keep_their_shapes():
    first = et.PointLight(1.0, et.translate(1.0, 0.0, 0.0)).bind(_bins)
    second = et.PointLight(4.0, et.translate(0.0, 2.0, 0.0)).bind(_bins)
    both = PointDeltas.stack([first, second], BAND.bins)
    np.testing.assert_array_equal(both.positions, [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    np.testing.assert_array_equal(both.scale, [1.0, 4.0])
    assert both.spots == (None, None)
    none = DistantCones.stack([], BAND.bins)
    assert len(none) == 0 and none.axes.shape == (0, 3) and none.radiance.shape == (0, BAND.bins)


def test_sampler_orders_candidates_by_kind():
    """Emitting spheres, then suns, then flat targets, then points, then delta suns (the selection's order)."""
    scene = et.Scene(lights=[et.PointLight(1.0), et.DistantLight(1.0, (0, 0, -1), 0.1),
                             et.DistantLight(1.0, (0, 0, -1))])
    ball = scene.add(et.Sphere(0.1), et.emitter(1.0), et.translate(0.0, 0.0, 2.0))
    card = scene.add(et.Disk(0.1), et.emitter(1.0), et.translate(0.0, 0.0, 3.0))
    sampler = LightSampler.bind([SurfaceEmitter(card), SurfaceEmitter(ball)] + scene.lights, _bins, BAND.bins)
    assert (len(sampler.spheres), len(sampler.suns), len(sampler.planes)) == (1, 1, 1)
    assert (sampler.n_cones, sampler.n_smooth, sampler.n_deltas) == (2, 3, 2)
    np.testing.assert_array_equal(sampler.spheres.centres, [[0.0, 0.0, 2.0]])


class _Bulb(Light):
    """A new kind of light, written in one place: an isotropic bulb of ``watts_per_sr`` (W/sr/nm)."""

    def __init__(self, watts_per_sr, position):
        self.intensity = et.ConstantSpectrum(watts_per_sr)
        self.position = np.asarray(position, dtype=np.float64)

    def spectra(self):
        return (self.intensity,)

    def bind(self, emission_bins):
        return PointDeltas(self.position[None], np.array([[0.0, 0.0, -1.0]]), (None,),
                           emission_bins(self.intensity)[None])


def test_a_new_light_kind_needs_only_its_class():
    """A bulb 0.3 m above a 0.2 m pixel reads P = I dl Omega_pixel (z within 4 at one seed)."""
    I, h, a = 2.0, 0.3, 0.1
    scene = et.Scene(lights=[_Bulb(I, (0.0, 0.0, h))])
    band = et.Band(400.0, 500.0, 1)
    reading = et.observe(scene, et.Pixel(2 * a, 2 * a, transform=et.rotate_x(np.pi)), 8000, band=band, seed=4,
                         max_depth=1)
    expected = I * band.width_nm * an.rectangle_solid_angle(h, a, a)
    an.assert_single_z(reading.power_W, reading.power_error_W, expected)


def test_scene_lights_must_be_lights_not_surface_targets():
    with pytest.raises(ValueError, match="lights must be PointLight or DistantLight"):
        et.Scene(lights=["lamp"])
    scene = et.Scene()
    glow = scene.add(et.Sphere(1.0), et.emitter(1.0))
    with pytest.raises(ValueError, match="emitting surfaces are primitives"):
        scene.add_light(SurfaceEmitter(glow))
    with pytest.raises(ValueError, match="does not emit"):
        SurfaceEmitter(scene.add(et.Sphere(1.0), et.Material(bsdf=et.Lambertian(0.5))))
