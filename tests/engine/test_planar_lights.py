"""Flat emitters (disks, rectangles) sampled by area for next-event estimation.

References are independent of the sampler: direct quadrature of the irradiance integral
E = L int cos(theta) cos(theta_e) / r^2 dA over the emitter (scipy), and the normalisation of the
solid-angle pdf estimated by uniform directions on the sphere.
"""

import numpy as np
import pytest
from etendue import engine as et
from etendue.engine.lights.base import (
    BoundingSpheres,
    DistantCones,
    DistantDeltas,
    PointDeltas,
)
from etendue.engine.lights.planar import PlanarTarget
from etendue.engine.lights.sampler import LightSampler
from etendue.engine.sampling.warps import UniformSphere
from scipy import integrate


def _irradiance_under(shape, height, radiance, offset=(0.0, 0.0), profile=None):
    """Irradiance (W/m^2/nm) on an upward-facing point at ``offset`` (x, y), ``height`` below a flat
    emitter of uniform radiance in the plane z = height, by quadrature: for a point at the origin and a
    parallel emitter, cos(theta) = cos(theta_e) = h / r, so E = L int h^2 / (x^2 + y^2 + h^2)^2 dx dy.
    ``profile``: the radiance's factor as a function of tan(theta_e) (None: 1, Lambertian)."""
    ox, oy = offset

    def f(y, x):
        d2 = (x - ox) ** 2 + (y - oy) ** 2
        factor = 1.0 if profile is None else profile(np.sqrt(d2) / height)
        return factor * height**2 / (d2 + height**2) ** 2

    tolerance = dict(epsabs=1e-13, epsrel=1e-11 if profile is None else 1e-8)  # a profile's cone edge is a kink
    if isinstance(shape, et.Rectangle):
        w, h = 0.5 * shape.width, 0.5 * shape.height
        value, _ = integrate.dblquad(f, -w, w, -h, h, **tolerance)
    else:
        r = shape.radius
        value, _ = integrate.dblquad(f, -r, r, lambda x: -np.sqrt(r * r - x * x), lambda x: np.sqrt(r * r - x * x),
                                     **tolerance)
    return radiance * value


@pytest.mark.parametrize("shape, offset, budget", [(et.Rectangle(0.6, 0.3), (0.0, 0.0), 2e-3),
                                                   (et.Rectangle(0.6, 0.3), (0.5, -0.2), 5e-3),
                                                   (et.Disk(0.25), (0.1, 0.3), 2.9e-3)])
def test_lambert_floor_under_a_flat_emitter_is_lit_by_light_sampling(shape, offset, budget):
    """A sight line sees one point of a Lambert floor (rho = 0.5) under a one-sided emitter facing down,
    height 0.4 m; the emitter's back is black, so the point's radiance is exactly rho E / pi with E the
    quadrature above. Light samples must do the work (counted), and the reading must agree within 4
    sigma. The relative error must be within ``budget``: sampling the emitters' bounding-sphere cones
    gave 5.8e-3, 7.1e-3 and 3.2e-3 here (same seed and samples), area sampling 1.2e-3, 3.7e-3, 2.6e-3."""
    height, radiance, rho = 0.4, 2.0, 0.5
    scene = et.Scene()
    scene.add(et.Rectangle(20.0, 20.0), et.lambertian(rho))
    scene.add(shape, et.emitter(radiance), et.translate(0, 0, height) @ et.rotate_x(np.pi))
    target = np.array([*offset, 0.0])
    eye = target + np.array([0.3, 0.0, 0.1])
    line = et.SightLine(et.look_at(eye, target))
    band = et.Band(500, 510, 1)
    session = et.Session(scene, line, band=band, seed=3)
    reading = session.run(40_000)
    expected = rho * _irradiance_under(shape, height, radiance, offset) / np.pi * band.width_nm
    assert session.counters["light_rays"] >= 30_000
    assert abs(reading.radiance_W_m2_sr - expected) < 4 * reading.radiance_error_W_m2_sr
    assert reading.rel_error < budget


def test_one_sided_flat_emitter_lights_nothing_behind_it():
    """A floor point above a one-sided rectangle facing down gets no light: the light sampler offers no
    sample there (the emitter is not a candidate), none is traced towards its back, and the reading is 0;
    a point in front of it is offered one."""
    scene = et.Scene()
    scene.add(et.Rectangle(20.0, 20.0), et.lambertian(0.5), et.translate(0, 0, 1.0))
    scene.add(et.Rectangle(0.5, 0.5), et.emitter(1.0), et.rotate_x(np.pi))
    line = et.SightLine(et.look_at((0.3, 0.0, 1.2), (0.0, 0.0, 1.0)))
    session = et.Session(scene, line, band=et.Band(500, 510, 1), seed=1)
    reading = session.run(2000)
    assert session.counters["light_rays"] == 0
    assert reading.radiance_W_m2_sr == 0.0
    lights = session.compiled.lights
    # Points 0.2 m above it (behind) and 0.5 m below (in front), each with a hemisphere facing it.
    points = np.array([[0.0, 0.2], [0.0, 0.1], [0.2, -0.5]])
    facing = np.array([[0.0, 0.0], [0.0, 0.0], [-1.0, 1.0]])
    sample = lights.sample(np.full((3, 2), 0.5), points, facing, np.pi / 2)
    assert sample.valid.tolist() == [False, True]


def _sampler_of(plane):
    """The light sampler of one flat emitter alone (its selection probability is 1 wherever it is seen)."""
    return LightSampler(BoundingSpheres.stack([], 1), DistantCones.stack([], 1), PointDeltas.stack([], 1),
                        DistantDeltas.stack([], 1), [plane])


@pytest.mark.parametrize("two_sided", [False, True])
def test_area_pdf_integrates_to_one_over_directions(two_sided):
    """For a sheared, non-uniformly scaled rectangle, E_uniform[p(w) / p_uniform(w)] over the sphere of
    directions from a point that sees its front is 1 (the sampler's directions all meet the emitter),
    from a point behind a one-sided emitter 0; and sampled directions have pdf > 0 and meet it. The
    pdf is the light sampler's (its kernels) with this emitter alone and the whole sphere accepted."""
    m = np.eye(4)
    m[:3, :3] = [[0.7, 0.2, 0.0], [0.0, 0.4, 0.1], [0.0, 0.0, 1.0]]
    m[:3, 3] = [0.1, -0.2, 0.5]
    transform = et.Transform(m)
    plane = PlanarTarget(et.Rectangle(1.0, 2.0), transform, two_sided, 1.0)
    sampler = _sampler_of(plane)
    up = np.array([0.0, 0.0, 1.0])
    rng = np.random.default_rng(11)
    n = 2_000_000
    w = UniformSphere().sample(rng.random((2, n)))
    for point, expected in (((0.3, 0.1, 1.5), 1.0), ((0.3, 0.1, -0.7), 1.0 if two_sided else 0.0)):
        p = np.repeat(np.array(point, dtype=float)[:, None], n, axis=1)
        selection = sampler.sample(rng.random((3, n)), p, up, np.pi).selection_state
        values = sampler.pdf_given(selection, w) * 4.0 * np.pi
        assert values.mean() == pytest.approx(expected, abs=5 * values.std() / np.sqrt(n) + 1e-12)
    p = np.repeat(np.array([[0.3], [0.1], [1.5]]), 1000, axis=1)
    sample = sampler.sample(rng.random((3, 1000)), p, up, np.pi)
    assert np.all(sample.valid) and np.all(sample.pdf > 0)
    d = sample.direction
    t, _ = plane.shape.intersect(transform.to_local_point(p), transform.to_local_vector(d))
    assert np.all(np.isfinite(t))


def test_targeted_pixel_under_a_rectangle_matches_quadrature():
    """A 1 cm targeted pixel 0.3 m under an emitting 0.4 m x 0.2 m rectangle, off-centre: its power is
    E A with E the quadrature over the rectangle (the pixel's own extent changes E by < 1e-4 here),
    within 4 sigma; its relative error 9.3e-4 (bounding-sphere cones: 3.3e-3) within 1.5e-3."""
    height, radiance = 0.3, 1.0
    scene = et.Scene()
    rect = et.Rectangle(0.4, 0.2)
    scene.add(rect, et.emitter(radiance), et.translate(0.05, 0.02, height) @ et.rotate_x(np.pi))
    pixel = et.Pixel(0.01, 0.01, sampling="targeted", transform=et.rotate_x(np.pi))
    band = et.Band(500, 510, 1)
    reading = et.observe(scene, pixel, 200_000, band=band, seed=2)
    expected = _irradiance_under(rect, height, radiance, (-0.05, -0.02)) * 1e-4 * band.width_nm
    assert abs(reading.power_W - expected) < 4 * reading.power_error_W
    assert reading.rel_error < 1.5e-3


def test_flat_emitters_are_chosen_in_proportion_to_solid_angle_times_radiance():
    """Two one-sided rectangles facing down, centred at (-2, 0, 1) and (2, 0, 1), sqrt(5) m from the
    origin: 0.2 x 0.2 m of radiance 3, and 0.4 x 0.2 m of radiance 1 tilted by 60 deg towards the origin. The origin's
    selection weights are A |cos theta_e| / d^2 x L, theta_e the angle between each normal and the line
    to its centre, computed here by hand."""
    scene = et.Scene()
    scene.add(et.Rectangle(0.2, 0.2), et.emitter(3.0), et.translate(-2, 0, 1) @ et.rotate_x(np.pi))
    scene.add(et.Rectangle(0.4, 0.2), et.emitter(1.0), et.translate(2, 0, 1) @ et.rotate_x(np.pi) @ et.rotate_y(np.radians(-60)))
    lights = et.Session(scene, et.SightLine(), band=et.Band(500, 510, 1)).compiled.lights
    point = np.zeros((3, 1))
    d = np.sqrt(5.0)
    up = np.array([0.0, 0.0, 1.0])
    sample = lights.sample(np.array([[0.1], [0.5], [0.5]]), point, up, np.pi / 2)
    w1 = 0.04 * (1.0 / d) / d**2 * 3.0
    n2 = et.rotate_x(np.pi) @ et.rotate_y(np.radians(-60))
    normal2 = n2.normal(np.array([[0.0], [0.0], [1.0]]))[:, 0]
    cos2 = abs(np.dot(normal2, np.array([2.0, 0.0, 1.0]) / d))
    w2 = 0.08 * cos2 / d**2 * 1.0
    assert sample.selection[0] == pytest.approx(w1 / (w1 + w2), rel=1e-12)


def _soft_box(spread):
    """Cycles' area-light spread attenuation as a function of tan(theta): max(tan h - tan theta, 0) /
    (tan h - h), h = spread / 2 (written here from Cycles' definition, independently of the engine)."""
    h = 0.5 * spread
    return lambda tan_theta: max(np.tan(h) - tan_theta, 0.0) / (np.tan(h) - h)


@pytest.mark.parametrize("spread_deg", [120.0, 40.0])
def test_a_spread_narrows_a_flat_emitter_and_keeps_its_power(spread_deg):
    """An emitting rectangle with a spread (Blender's area-light Spread):
    * its profile keeps the power: 2 pi int_0^(pi/2) f cos sin dtheta = pi (quadrature of the profile);
    * a sight line meeting it at angle theta0 from its normal reads L f(theta0) (no variance);
    * Lambert floor points (rho = 0.5) under it, at its centre and off it (part of the rectangle outside
      the cone), read rho E / pi with E the quadrature of L f(theta) cos cos / r^2 over it, within 4 sigma
      (light samples and BSDF samples both meet the profile)."""
    spread = np.radians(spread_deg)
    profile = _soft_box(spread)
    power, _ = integrate.quad(lambda t: 2 * np.pi * profile(np.tan(t)) * np.cos(t) * np.sin(t), 0.0, 0.5 * np.pi,
                              points=[0.5 * spread], epsabs=0.0, epsrel=1e-10)
    assert power == pytest.approx(np.pi, rel=1e-8)
    height, radiance, rho = 0.4, 2.0, 0.5
    shape = et.Rectangle(0.6, 0.3)
    band = et.Band(500, 510, 1)
    lamp = et.emitter(radiance, spread=spread)
    theta0 = 0.3 * spread
    seen = et.Scene()
    seen.add(shape, lamp, et.translate(0, 0, height) @ et.rotate_x(np.pi))
    eye = np.array([0.0, 0.0, height]) - 0.5 * np.array([np.sin(theta0), 0.0, np.cos(theta0)])
    direct = et.observe(seen, et.SightLine(et.look_at(eye, np.array([0.0, 0.0, height]))), 64, band=band)
    assert direct.radiance_W_m2_sr == pytest.approx(radiance * profile(np.tan(theta0)) * band.width_nm, rel=1e-12)
    for offset in ((0.0, 0.0), (0.35, 0.1)):
        scene = et.Scene()
        scene.add(et.Rectangle(20.0, 20.0), et.lambertian(rho))
        scene.add(shape, lamp, et.translate(0, 0, height) @ et.rotate_x(np.pi))
        target = np.array([*offset, 0.0])
        line = et.SightLine(et.look_at(target + np.array([0.3, 0.0, 0.1]), target))
        session = et.Session(scene, line, band=band, seed=5)
        reading = session.run(40_000)
        expected = rho * _irradiance_under(shape, height, radiance, offset, profile) / np.pi * band.width_nm
        assert session.counters["light_rays"] >= 30_000
        assert abs(reading.radiance_W_m2_sr - expected) < 4 * reading.radiance_error_W_m2_sr, (offset, reading)


def test_bad_spreads_are_refused():
    """A spread must be a number in (0, pi] rad."""
    for bad in (0.0, -0.1, 3.2, float("nan"), "wide"):
        with pytest.raises(ValueError, match="spread"):
            et.emitter(1.0, spread=bad)
