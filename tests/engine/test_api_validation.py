"""Invalid parameters raise ValueError naming the parameter and its allowed range."""

import numpy as np
import pytest

from etendue import engine as et


@pytest.mark.parametrize("make, match", [
    (lambda: et.Fibre(-1e-3, 0.1), "radius"),
    (lambda: et.Fibre(0.0, 0.1), "radius"),
    (lambda: et.Fibre(1e-3, 0.0), r"acceptance_angle.*\(0, pi/2\]"),
    (lambda: et.Fibre(1e-3, np.pi / 2 + 1e-9), "acceptance_angle"),
    (lambda: et.Fibre(1e-3, np.nan), "acceptance_angle"),
    (lambda: et.Fibre(1e-3, 0.1, sampling="uniform"), "sampling"),
    (lambda: et.Pixel(0.0, 1e-2), "width"),
    (lambda: et.Pixel(1e-2, -1.0), "height"),
    (lambda: et.Pixel(1e-2, 1e-2, sampling="cone"), "sampling"),
    (lambda: et.CCDArray((0, 4), 1e-2, 1e-2), "pixels"),
    (lambda: et.PinholeCamera((4, 4), np.pi), "fov"),
    (lambda: et.Sphere(-1.0), "radius"),
    (lambda: et.Rectangle(1.0, np.inf), "height"),
    (lambda: et.Band(500.0, 500.0, 1), "max_nm"),
    (lambda: et.Band(400.0, 500.0, 0), "bins"),
    (lambda: et.ConstantSpectrum(np.nan), "value"),
    (lambda: et.ConstantSpectrum(-1.0), "value"),
    (lambda: et.TabulatedSpectrum([400, 500], [1.0, -0.5]), "values"),
    (lambda: et.emitter(-2.0), "emission"),
    (lambda: et.lambertian(np.nan), "reflectance"),
    (lambda: et.PointLight(1.0, spot=et.SpotProfile(0.0)), "half_angle"),
    (lambda: et.DistantLight(1.0, (0, 0, 0)), "direction"),
    (lambda: et.DistantLight(1.0, (0, 0, -1), angular_radius=2.0), "angular_radius"),
])
def test_invalid_parameters_are_named(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def _scene():
    scene = et.Scene()
    scene.add(et.Sphere(0.1), et.emitter(1.0), et.translate(0, 0, -1))
    return scene


@pytest.mark.parametrize("kwargs, match", [
    ({"samples": 0}, "samples"),
    ({"samples": 10, "seed": -1}, "seed"),
    ({"samples": 10, "max_depth": 0}, "max_depth"),
])
def test_invalid_observation_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        et.observe(_scene(), et.Fibre(1e-3, 0.1), **kwargs)


def test_reflectance_above_one_is_refused_for_the_band():
    """A reflectance > 1 anywhere in the observed band would create energy: refused at compile."""
    scene = _scene()
    scene.add(et.Sphere(0.1), et.lambertian(et.TabulatedSpectrum([400, 500], [0.5, 1.5])))
    with pytest.raises(ValueError, match="reflectance"):
        et.observe(scene, et.Fibre(1e-3, 0.1), 10, band=et.Band(400, 500, 4))


@pytest.mark.parametrize("make, match", [
    (lambda: et.Fibre("1", 0.1), "radius"),
    (lambda: et.Fibre(1e-3, True), "acceptance_angle"),
    (lambda: et.Pixel(1e-2, "0.01"), "height"),
    (lambda: et.CCDArray((2.5, 5), 1e-2, 1e-2), r"pixels \(nx\)"),
    (lambda: et.CCDArray((4, True), 1e-2, 1e-2), r"pixels \(ny\)"),
    (lambda: et.CCDArray(4, 1e-2, 1e-2), "pixels"),
    (lambda: et.PinholeCamera((4, 4), "0.5"), "fov"),
    (lambda: et.PinholeCamera((4, 4), 0.5, shift=(0.0, "1")), "shift"),
])
def test_wrong_argument_types_are_refused_not_converted(make, match):
    """A float, string or bool where an integer or a number is expected raises, naming the parameter,
    instead of turning 2.5 into 2, "1" into 1.0 or True into 1."""
    with pytest.raises(ValueError, match=match):
        make()


@pytest.mark.parametrize("session_options, run_options, match", [
    ({}, {"samples": 2.7}, "samples must be an integer"),
    ({}, {"samples": True}, "samples must be an integer"),
    ({}, {"samples": "100"}, "samples must be an integer"),
    ({}, {"samples": 10, "time_limit": -1.0}, "time_limit"),
    ({}, {"samples": 10, "time_limit": float("nan")}, "time_limit"),
    ({}, {"samples": 10, "time_limit": float("inf")}, "time_limit"),
    ({}, {"samples": 10, "time_limit": "1"}, "time_limit"),
    ({}, {"samples": 10, "target_rel_error": 2.0}, r"target_rel_error must be in \(0, 1\]"),
    ({}, {"samples": 10, "target_rel_error": -0.1}, "target_rel_error"),
    ({}, {"samples": 10, "target_rel_error": 0.0}, "target_rel_error"),
    ({}, {"samples": 10, "target_rel_error": float("nan")}, "target_rel_error"),
    ({}, {"samples": 10, "passes": 1.5}, "passes"),
    ({}, {"samples": 10, "min_nonzero": False}, "min_nonzero"),
    ({"threads": True}, {"samples": 10}, "threads"),
    ({"threads": 0}, {"samples": 10}, "threads"),
    ({"batch": 1024.0}, {"samples": 10}, "batch"),
    ({"max_depth": 1.5}, {"samples": 10}, "max_depth"),
    ({"seed": True}, {"samples": 10}, "seed"),
    ({"seed": 1.0}, {"samples": 10}, "seed"),
    ({"quasi_random": True, "randomisations": True}, {"samples": 10}, "randomisations"),
])
def test_observation_arguments_are_checked_by_type_and_range(session_options, run_options, match):
    with pytest.raises(ValueError, match=match):
        et.Session(_scene(), et.Fibre(1e-3, 0.1), **session_options).run(**run_options)
