"""Input checks whose messages and boundaries no radiometric test sees (found by mutation testing).

Each bad setting must be refused with a ValueError whose message names the setting; each value at
the edge of its documented range must be accepted.
"""

import numpy as np
import pytest

from etendue import engine as et
from etendue.engine.sampling import warps as sampling


def test_light_settings_are_checked_at_their_documented_bounds():
    """DistantLight angular_radius in [0, pi/2), SpotProfile half_angle in (0, pi], PointLight spot a
    SpotProfile (message names it exactly)."""
    for bad in (np.pi / 2, 2.0, -0.1, float("nan")):
        with pytest.raises(ValueError, match="^angular_radius must be in"):
            et.DistantLight(1.0, (0.0, 0.0, -1.0), angular_radius=bad)
    et.DistantLight(1.0, (0.0, 0.0, -1.0), angular_radius=np.nextafter(np.pi / 2, 0.0))
    full = et.SpotProfile(np.pi)  # a spot may open to the whole sphere
    np.testing.assert_array_equal(full.relative_intensity(np.array([1.0, 0.3, -0.9])), 1.0)
    for bad in (0.0, np.nextafter(np.pi, 4.0)):
        with pytest.raises(ValueError, match="^spot half_angle must be in"):
            et.SpotProfile(bad)
    with pytest.raises(ValueError, match="^spot must be a SpotProfile$"):
        et.PointLight(1.0, spot=0.5)


def test_observer_settings_and_their_copies():
    """Observers refuse a non-Transform placement, targets without targeted sampling and a field of
    view outside (0, pi), naming the setting; targets given with targeted sampling are kept, are
    checked against the scene (an unknown name is an error) and survive ``with_sampling("targeted")``
    (the convergence study's copies; other strategies drop them), as does every geometric setting."""
    with pytest.raises(ValueError, match="^transform must be a Transform$"):
        et.Pixel(0.1, 0.1, transform="up")
    with pytest.raises(ValueError, match="^targets apply only to sampling='targeted'$"):
        et.Pixel(0.1, 0.1, sampling="cosine", targets=["lamp"])
    for bad in (0.0, np.pi, 4.0, float("nan")):
        with pytest.raises(ValueError, match="^fov must be (in|finite)"):
            et.PinholeCamera((2, 2), bad)
    pose = et.translate(0.1, 0.2, 0.3) @ et.rotate_x(0.4)
    pixel = et.Pixel(0.1, 0.07, sampling="targeted", transform=pose, targets=["lamp"])
    ccd = et.CCDArray((4, 3), 0.2, 0.1, sampling="targeted", transform=pose, targets=["lamp"])
    fibre = et.Fibre(0.01, 0.3, sampling="targeted", transform=pose, targets=["lamp"])
    for observer, other in ((pixel, "cosine"), (ccd, "uniform"), (fibre, "cone")):
        assert observer.targets == ("lamp",)
        same, plain = observer.with_sampling("targeted"), observer.with_sampling(other)
        assert same.targets == ("lamp",) and plain.targets is None and plain.sampling_name == other
        for copy in (same, plain):
            assert type(copy) is type(observer)
            for name in ("width", "height", "pixels", "radius", "acceptance", "area", "etendue"):
                assert getattr(copy, name, None) == getattr(observer, name, None), name
            np.testing.assert_allclose(copy.transform.matrix, observer.transform.matrix, rtol=0, atol=1e-15)
    scene = et.Scene()
    scene.add(et.Sphere(0.1), et.emitter(1.0), et.translate(0.0, 0.0, -1.0), name="lamp")
    et.observe(scene, pixel, 100, band=et.Band(400.0, 500.0, 1))
    with pytest.raises(ValueError, match="are not emitting primitives of the scene"):
        et.observe(scene, et.Pixel(0.1, 0.1, sampling="targeted", targets=["lump"]), 100,
                   band=et.Band(400.0, 500.0, 1))


@pytest.mark.parametrize("fit, pixels, shift", [("auto", (4, 3), (0.1, -0.2)), ("vertical", (5, 2), (0.0, 0.3))])
def test_pinhole_rays_point_through_their_image_points(fit, pixels, shift):
    """Camera rays are unit vectors through the image-plane point (x, y, -1) of each sample, with x, y
    from Blender's convention written out in test_validation_transport's camera test (fitted span
    2 tan(fov / 2), shift in units of it, row 0 at the top), here for the given uniforms."""
    fov = 0.8
    camera = et.PinholeCamera(pixels, fov, sensor_fit=fit, shift=shift)
    nx, ny = pixels
    k = nx * ny * 3
    pixel = np.arange(k) % (nx * ny)
    u = np.random.default_rng(2).random((2, k))
    rays = camera.generate(np.random.default_rng(0), pixel, None, uniforms=u)
    directions, weights = rays.directions, rays.weights
    horizontal = nx >= ny if fit == "auto" else fit == "horizontal"
    span = 2.0 * np.tan(0.5 * fov)
    width, height = (span, span * ny / nx) if horizontal else (span * nx / ny, span)
    col, row = pixel % nx, pixel // nx
    x = -0.5 * width + shift[0] * span + (col + u[0]) * width / nx
    y = 0.5 * height + shift[1] * span - (row + u[1]) * height / ny
    expected = np.array([x, y, -np.ones(k)]) / np.sqrt(x * x + y * y + 1.0)
    np.testing.assert_allclose(directions, expected, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(weights, 1.0)


def test_samplers_name_bad_arrays():
    """Sampling helpers refuse arrays of the wrong shape naming the argument; a cone keeps its half-angle."""
    bad = np.zeros((2, 4))
    with pytest.raises(ValueError, match=r"^directions must have shape \(3, m\)"):
        sampling.in_cone(bad, np.array([0.0, 0.0, 1.0]), 0.1)
    with pytest.raises(ValueError, match=r"^world must have shape \(3, m\)"):
        sampling.to_local(bad, np.array([0.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match=r"^w must have shape \(3, m\)"):
        sampling.UniformSphere().pdf(bad)
    assert sampling.UniformCone(0.3).half_angle == 0.3
