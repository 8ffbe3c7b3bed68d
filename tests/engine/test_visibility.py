"""Ray visibility (engine/geometry/visibility.py): primitives and lights seen only by the kinds of ray
their flags hold, in both integrator drivers (the bounce rounds of fast-path scenes and the wavefront),
for analytic shapes and for meshes (Embree instance masks).

Every scene here is built so that the expected value is a closed form; most are exact (a sight line
meets one point, the only light is a delta or nothing is random along the path), so the engine must
reproduce them to rounding. The wavefront driver is forced by a thin diffuser placed where no light
reaches and no ray goes (a material without a fast path: the bounce rounds are then not eligible);
each test asserts which driver it ran.
"""

import numpy as np
import pytest
from etendue import engine as et
from etendue.engine.integrator import rounds

BAND = et.Band(500.0, 510.0, 1)
DL = BAND.max_nm - BAND.min_nm
RayKind = et.RayKind
ALL = RayKind.ALL
DRIVERS = ("rounds", "wavefront")
SHAPES = ("analytic", "mesh")


def _square(side, shape):
    """A square of ``side`` (m) in the local z = 0 plane facing +Z: a Rectangle or a two-triangle mesh."""
    if shape == "analytic":
        return et.Rectangle(side, side)
    h = 0.5 * side
    vertices = np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])
    return et.TriangleMesh(vertices, np.array([[0, 1, 2], [0, 2, 3]]))


def _scene(driver, position):
    """An empty scene; for the wavefront driver with a thin diffuser (no fast path) at ``position``."""
    scene = et.Scene()
    if driver == "wavefront":
        scene.add(et.Sphere(0.05), et.Material(bsdf=et.ThinLambertian(0.5, 0.5)), et.translate(*position))
    return scene


def _radiance(scene, driver, observer, samples, seed=3):
    """(mean radiance per nm, its standard error: None where unknown, as for an estimate of exactly 0)
    of ``observer``, after checking the driver."""
    assert rounds.eligible(scene.compile(BAND)) == (driver == "rounds")  # "general": the wavefront too
    reading = et.observe(scene, observer, samples, band=BAND, seed=seed, threads=1)
    assert reading.status == "complete" and reading.truncated_paths == 0
    error = reading.radiance_error_W_m2_sr
    return reading.radiance_W_m2_sr / DL, None if error is None else error / DL


def _looking_down(height=2.0):
    return et.SightLine(et.translate(0.0, 0.0, height))


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("driver", DRIVERS)
def test_an_emitter_invisible_to_camera_rays_shows_what_is_behind_it(driver, shape):
    """A sight line looking down at two stacked emitters facing it (one-sided, radiance per nm L_front
    at z = 1 m, L_back at z = 0): with the front one's camera bit off the line sees L_back exactly;
    with every bit on, L_front (both exact: one ray, one hit, no scattering)."""
    L_front, L_back = 3.0, 5.0
    for visibility, expected in ((ALL & ~RayKind.CAMERA, L_back), (ALL, L_front)):
        scene = _scene(driver, (10.0, 0.0, 5.0))
        scene.add(_square(1.0, shape), et.emitter(L_front), et.translate(0.0, 0.0, 1.0), visibility=visibility)
        scene.add(_square(1.0, shape), et.emitter(L_back))
        value, error = _radiance(scene, driver, _looking_down(), 4)
        assert value == pytest.approx(expected, rel=1e-12) and error == 0.0


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("driver", DRIVERS)
def test_a_camera_invisible_emitter_is_still_seen_in_a_mirror_and_a_glossy_invisible_one_is_not(driver, shape):
    """A sight line looking down at a mirror (reflectance 0.6) tilted 45 deg sends its ray along +x to
    an emitter facing -x (radiance L). Camera bit off: the reflected (glossy) ray sees it, 0.6 L;
    glossy bit off: it sees nothing, 0 (exact: one ray, a delta bounce)."""
    L, rho = 4.0, 0.6
    facing_minus_x = et.translate(3.0, 0.0, 0.0) @ et.rotate_y(-np.pi / 2)
    for visibility, expected in ((ALL & ~RayKind.CAMERA, rho * L), (ALL & ~RayKind.GLOSSY, 0.0)):
        scene = _scene(driver, (-10.0, 0.0, 5.0))
        scene.add(_square(1.0, shape), et.mirror(rho), et.rotate_y(np.pi / 4))
        scene.add(_square(1.0, shape), et.emitter(L), facing_minus_x, visibility=visibility)
        value, error = _radiance(scene, driver, _looking_down(), 4)
        assert value == pytest.approx(expected, rel=1e-12, abs=1e-300) and error in (0.0, None)


def _floor_under_a_point_light(driver, occluder_shape, occluder_visibility, light_visibility):
    """A Lambertian floor (rho = 0.5, 20 m square; for the "general" driver a thin diffuser of
    reflectance rho and transmittance 0: the wavefront's bound-model stage) under a point light of
    intensity I at height h over the origin, an absorbing 0.4 m square at h / 2 between them; the sight
    line looks at the origin from the side, past the occluder."""
    I, h, rho = 2.0, 1.0, 0.5
    scene = _scene("rounds" if driver == "general" else driver, (0.0, 0.0, -3.0))  # under the floor: unlit
    floor = et.Material(bsdf=et.ThinLambertian(rho, 0.0)) if driver == "general" else et.lambertian(rho)
    scene.add(_square(20.0, "analytic"), floor)
    scene.add(_square(0.4, occluder_shape), et.absorber(), et.translate(0.0, 0.0, 0.5 * h),
              visibility=occluder_visibility)
    scene.add_light(et.PointLight(I, et.translate(0.0, 0.0, h), visibility=light_visibility))
    sight = et.SightLine(et.look_at((2.0, 0.0, 0.5), (0.0, 0.0, 0.0)))
    return scene, sight, rho * I / (np.pi * h**2)


@pytest.mark.parametrize("occluder_shape", SHAPES)
@pytest.mark.parametrize("driver", (*DRIVERS, "general"))
def test_an_occluder_invisible_to_shadow_rays_lets_a_point_light_through(driver, occluder_shape):
    """The floor point under the light and the occluder: L = rho E / pi with E = I cos(0) / h^2 when the
    occluder's shadow bit is off (or the light casts no shadows), 0 when it casts its shadow, 0 when
    the light's diffuse bit is off (it lights no diffuse surface). Exact: the only light is a delta
    (selection probability 1) and nothing else emits, so every path carries exactly that."""
    cases = ((ALL & ~RayKind.SHADOW, ALL, 1.0), (ALL, ALL, 0.0), (ALL, ALL & ~RayKind.SHADOW, 1.0),
             (ALL & ~RayKind.SHADOW, ALL & ~RayKind.DIFFUSE, 0.0))
    for occluder, light, fraction in cases:
        scene, sight, lit = _floor_under_a_point_light(driver, occluder_shape, occluder, light)
        value, error = _radiance(scene, driver, sight, 4)
        assert value == pytest.approx(fraction * lit, rel=1e-12, abs=1e-300) and error in (0.0, None)


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("driver", DRIVERS)
def test_an_emitter_invisible_to_diffuse_rays_is_gone_from_the_indirect_light_only(driver, shape):
    """A one-sided square emitter (side a, radiance L) facing down at height h over a Lambertian floor
    (rho = 0.5). The floor point under its centre has L_floor = rho E / pi, E = L x the projected
    solid angle of the square, which for a square of half-side b at height h seen on its axis is
    4 c atan(c), c = b / sqrt(b^2 + h^2) (four quadrants of the point-to-parallel-rectangle form factor
    pi F = 1/2 [X / sqrt(1 + X^2) atan(Y / sqrt(1 + X^2)) + (X <-> Y)], X = Y = b / h). The floor is
    flat and the emitter does not reflect: no other path carries light. Diffuse bit on: that value, by
    light sampling and BSDF sampling (MIS: within 4.5 standard errors, the error bar itself checked
    against the spread of 4 seeds); diffuse bit off: exactly 0 on the floor, while the camera still
    sees the emitter itself (L exactly)."""
    L, a, h, rho = 2.0, 1.0, 1.0, 0.5
    b = 0.5 * a
    c = b / np.sqrt(b * b + h * h)
    projected = 4.0 * c * np.arctan(c)
    expected = rho * L * projected / np.pi
    sight = et.SightLine(et.look_at((2.0, 0.0, 0.5), (0.0, 0.0, 0.0)))

    def scene_with(visibility):
        scene = _scene(driver, (0.0, 0.0, -3.0))
        scene.add(_square(20.0, "analytic"), et.lambertian(rho))
        scene.add(_square(a, shape), et.emitter(L), et.translate(0.0, 0.0, h) @ et.rotate_x(np.pi),
                  visibility=visibility)
        return scene

    runs = [_radiance(scene_with(ALL), driver, sight, 4000, seed) for seed in range(4)]
    values, errors = np.array(runs).T
    assert np.all(errors.astype(float) > 0)
    pooled_error = np.sqrt(np.sum(errors**2)) / len(errors)
    assert abs(values.mean() - expected) < 4.5 * pooled_error, (values, expected)
    assert 0.3 < np.std(values, ddof=1) / np.mean(errors) < 3.0  # the error bars match the spread
    hidden = scene_with(ALL & ~RayKind.DIFFUSE)
    assert _radiance(hidden, driver, sight, 400) == (0.0, None)
    looking_up = et.SightLine(et.translate(0.0, 0.0, 0.5) @ et.rotate_x(np.pi))
    assert _radiance(hidden, driver, looking_up, 4)[0] == pytest.approx(L, rel=1e-12)


@pytest.mark.parametrize("driver", DRIVERS)
def test_a_background_invisible_to_camera_rays_still_lights_the_floor(driver):
    """A uniform background L_b over a Lambertian floor (rho = 0.5, 20 m square, nothing above): the
    floor point's radiance is rho L_b exactly (no light is sampled; every cosine-sampled bounce escapes
    and sees L_b, weight rho). Camera bit off: a sight line into the sky sees 0, the floor still rho L_b;
    diffuse bit off: the sky is seen (L_b) and the floor is dark (0)."""
    L_b, rho = 1.5, 0.5
    sight = et.SightLine(et.look_at((2.0, 0.0, 0.5), (0.0, 0.0, 0.0)))
    sky = et.SightLine(et.rotate_x(np.pi))
    for visibility, floor, seen in ((ALL & ~RayKind.CAMERA, rho * L_b, 0.0), (ALL & ~RayKind.DIFFUSE, 0.0, L_b)):
        scene = _scene(driver, (0.0, 0.0, -3.0))
        scene.background, scene.background_visibility = et.ConstantSpectrum(L_b), visibility
        scene.add(_square(20.0, "analytic"), et.lambertian(rho))
        assert _radiance(scene, driver, sight, 400)[0] == pytest.approx(floor, rel=1e-12, abs=1e-300)
        assert _radiance(scene, driver, sky, 4)[0] == pytest.approx(seen, rel=1e-12, abs=1e-300)


def test_visibility_must_be_ray_kind_flags():
    """A bad visibility names the setting."""
    for bad in (-1, 64, 1.5, True, "camera"):
        with pytest.raises(ValueError, match="visibility"):
            et.Primitive(et.Sphere(1.0), et.absorber(), visibility=bad)
        with pytest.raises(ValueError, match="visibility"):
            et.PointLight(1.0, visibility=bad)
        with pytest.raises(ValueError, match="background_visibility"):
            et.Scene(background=1.0, background_visibility=bad)
