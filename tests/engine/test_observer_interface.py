"""The observer interface (observers/base.py): generate() returns a named RayBatch; targets is declared
on the base. Closed forms: a cosine-sampled aperture's weight is W = A cos / (cos / pi) = pi A; a
uniform-cone fibre's is W = Omega A cos (Omega = 2 pi (1 - cos theta_max)); observers without area
weigh 1 and have no area points."""

import numpy as np
import pytest

from etendue import engine as et
from etendue.engine.observers.base import Observer, RayBatch


def test_pixel_batch_holds_origins_on_the_face_and_pi_a_weights():
    pixel = et.Pixel(0.2, 0.1, transform=et.translate(0.0, 0.0, 1.0))
    rays = pixel.generate(np.random.default_rng(1), np.zeros(500, dtype=np.int64), None)
    assert isinstance(rays, RayBatch) and rays.origins.shape == rays.directions.shape == (3, 500)
    np.testing.assert_allclose(rays.weights, np.pi * 0.2 * 0.1, rtol=1e-15)
    assert rays.area_points is rays.origins
    np.testing.assert_array_equal(rays.origins[2], 1.0)
    assert np.all(np.abs(rays.origins[0]) <= 0.1) and np.all(np.abs(rays.origins[1]) <= 0.05)
    assert np.all(rays.directions[2] < 0)  # it looks along its local -Z
    np.testing.assert_allclose(np.linalg.norm(rays.directions, axis=0), 1.0, rtol=1e-14)


def test_fibre_cone_weights_and_sight_line_batch():
    theta, radius = 0.3, 1e-3
    fibre = et.Fibre(radius, theta)
    rays = fibre.generate(np.random.default_rng(2), np.zeros(200, dtype=np.int64), None)
    cos = -rays.directions[2]
    omega = 2 * np.pi * (1 - np.cos(theta))
    np.testing.assert_allclose(rays.weights, omega * np.pi * radius**2 * cos, rtol=1e-12)
    line = et.SightLine().generate(np.random.default_rng(3), np.zeros(4, dtype=np.int64), None)
    assert line.area_points is None
    np.testing.assert_array_equal(line.weights, 1.0)
    np.testing.assert_array_equal(line.directions, np.tile([[0.0], [0.0], [-1.0]], 4))


def test_targets_are_declared_on_every_observer():
    assert et.SightLine().targets is None and et.PinholeCamera((2, 2), 0.5).targets is None
    assert et.Pixel(0.1, 0.1).targets is None
    assert et.Fibre(1e-3, 0.1, sampling="targeted", targets=["lamp"]).targets == ("lamp",)


def test_an_observer_must_generate_rays():
    class Half(Observer):
        dimensions = 0

    with pytest.raises(TypeError, match="generate"):
        Half()
