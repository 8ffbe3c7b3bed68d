"""The observer interface: pixels, étendue and area per pixel, and the checks every observer's settings pass."""

import numpy as np

from .. import arguments
from ..geometry.transform import Transform


def _positive(name, value, unit="m"):
    value = arguments.real(name, value, unit)
    if value <= 0:
        raise ValueError(f"{name} must be finite and > 0 {unit}, got {value!r}")
    return value


def _pixels(pixels):
    try:
        nx, ny = pixels
    except (TypeError, ValueError):
        raise ValueError(f"pixels must be a pair of integers (nx, ny), got {pixels!r}") from None
    nx, ny = arguments.integer("pixels (nx)", nx), arguments.integer("pixels (ny)", ny)
    if nx < 1 or ny < 1:
        raise ValueError(f"pixels must be >= 1 in each direction, got {pixels!r}")
    return nx, ny


def _rigid(transform):
    """The rotation + translation part of ``transform`` (observer sizes are given explicitly)."""
    transform = transform if transform is not None else Transform()
    if not isinstance(transform, Transform):
        raise ValueError("transform must be a Transform")
    u, _, vt = np.linalg.svd(transform.linear)
    rotation = u @ vt
    if np.linalg.det(rotation) < 0:
        raise ValueError("observer transform must not mirror the frame")
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = rotation, transform.offset
    return Transform(m)


class Observer:
    """Base: ``pixels`` is (nx, ny); ``etendue`` per pixel (m^2 sr); ``area`` per pixel (m^2)."""

    kind = "observer"
    area = 0.0
    etendue = 0.0
    acceptance = np.pi / 2
    pixels = (1, 1)
    sampling_name = ""
    imaging = False

    @property
    def n_pixels(self):
        return self.pixels[0] * self.pixels[1]

    @property
    def has_power(self):
        return self.etendue > 0
