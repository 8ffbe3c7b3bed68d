"""Distant lights: irradiance E(lambda) (W/m^2/nm) from one direction, a delta or a uniform disk (the sun)."""

import numpy as np

from ..geometry.visibility import RayKind, visibility_flags
from ..spectral.spectrum import as_spectrum
from .base import DistantCones, DistantDeltas, Light


class DistantLight(Light):
    """Light from direction ``-direction`` (``direction`` is where the light travels).

    ``irradiance`` E(lambda) (W/m^2/nm) is measured on a surface facing the light; ``angular_radius``
    (rad, [0, pi/2)) is the source's apparent radius, 0 for a delta direction. ``visibility``
    (:class:`~etendue.engine.geometry.visibility.RayKind` flags): the kinds of ray that see the disk
    (CAMERA, DIFFUSE, ...) or, for a delta, the kinds of vertex it lights and (SHADOW) whether it casts
    shadows.
    """

    def __init__(self, irradiance, direction, angular_radius=0.0, visibility=RayKind.ALL):
        self.irradiance = as_spectrum(irradiance, "irradiance")
        direction = np.asarray(direction, dtype=np.float64)
        norm = np.linalg.norm(direction)
        if direction.shape != (3,) or not np.isfinite(norm) or norm == 0:
            raise ValueError("direction must be a finite non-zero 3-vector")
        self.direction = direction / norm
        if not (np.isfinite(angular_radius) and 0 <= angular_radius < np.pi / 2):
            raise ValueError(f"angular_radius must be in [0, pi/2) rad, got {angular_radius!r}")
        self.angular_radius = float(angular_radius)
        self.visibility = visibility_flags(visibility)

    @property
    def sin2_half(self):
        """sin^2(a/2) of the source's cone (0 for a delta)."""
        return np.sin(0.5 * self.angular_radius) ** 2

    def radiance_scale(self):
        """Radiance / irradiance of the uniform disk: 1 / (pi sin^2 a)."""
        return 1.0 / (np.pi * np.sin(self.angular_radius) ** 2)

    def spectra(self):
        return (self.irradiance,)

    def bind(self, emission_bins):
        """A fixed cone towards the light of radiance E / (pi sin^2 a) (W/m^2/sr/nm) when a > 0, else a delta
        direction of irradiance E (W/m^2/nm)."""
        towards = -self.direction[None]
        if self.angular_radius > 0:
            return DistantCones(towards, np.array([self.sin2_half]),
                                (emission_bins(self.irradiance) * self.radiance_scale())[None])
        return DistantDeltas(towards, emission_bins(self.irradiance)[None])
