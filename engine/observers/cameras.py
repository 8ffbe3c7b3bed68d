"""Observers without area: sight lines and pinhole cameras estimate radiance only (W/m^2/sr per nm of
the spectral radiance's band; weight 1, étendue 0). Angles in rad, positions in m."""

import numpy as np

from .. import arguments
from .base import Observer, RayBatch, pixel_counts, rigid_frame


class SightLine(Observer):
    """A single line of sight from the origin along -Z: estimates radiance only (G = 0)."""

    kind = "sightline"
    sampling_name = "ray"

    def __init__(self, transform=None):
        self.transform = rigid_frame(transform)
        self.axis = -self.transform.axis_z

    dimensions = 0

    def generate(self, rng, pixel, lights, uniforms=None):
        k = len(pixel)
        origins = np.repeat(self.transform.origin[:, None], k, axis=1)
        return RayBatch(origins, np.repeat(self.axis[:, None], k, axis=1), np.ones(k), None)


class PinholeCamera(Observer):
    """A pinhole camera of ``pixels`` = (nx, ny) looking along -Z with +Y up (radiance only, G = 0).

    ``fov`` (rad, (0, pi)) spans the larger image dimension, or the one named by ``sensor_fit``
    ("auto", "horizontal", "vertical"); ``shift`` = (sx, sy) moves the image window in units of the
    fitted dimension, as Blender's lens shift does. Each sample jitters uniformly over its pixel.
    Images are (ny, nx) with row 0 at the top.
    """

    kind = "camera"
    imaging = True
    sampling_name = "pinhole"

    def __init__(self, pixels, fov, transform=None, sensor_fit="auto", shift=(0.0, 0.0)):
        self.pixels = pixel_counts(pixels)
        fov = arguments.real("fov", fov, "rad")
        if not 0 < fov < np.pi:
            raise ValueError(f"fov must be in (0, pi) rad, got {fov!r}")
        if sensor_fit not in ("auto", "horizontal", "vertical"):
            raise ValueError(f"sensor_fit must be 'auto', 'horizontal' or 'vertical', got {sensor_fit!r}")
        self.fov = fov
        self.transform = rigid_frame(transform)
        nx, ny = self.pixels
        horizontal = nx >= ny if sensor_fit == "auto" else sensor_fit == "horizontal"
        half = np.tan(0.5 * fov)
        fit = nx if horizontal else ny
        self.half_width = half * nx / fit
        self.half_height = half * ny / fit
        self.shift = tuple(arguments.real("shift", s) * 2 * half for s in (shift[0], shift[1]))

    dimensions = 2

    def generate(self, rng, pixel, lights, uniforms=None):
        k = len(pixel)
        nx, ny = self.pixels
        u = rng.random((2, k)) if uniforms is None else uniforms
        col, row = pixel % nx, pixel // nx
        x = ((col + u[0]) / nx * 2.0 - 1.0) * self.half_width + self.shift[0]
        y = (1.0 - (row + u[1]) / ny * 2.0) * self.half_height + self.shift[1]
        inv_norm = 1.0 / np.sqrt(x * x + y * y + 1.0)
        local = np.stack([x * inv_norm, y * inv_norm, -inv_norm])
        origins = np.repeat(self.transform.origin[:, None], k, axis=1)
        return RayBatch(origins, self.transform.vector(local), np.ones(k), None)
