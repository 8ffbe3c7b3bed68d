"""Point and spot lights: an isotropic point of intensity I(lambda) (W/sr/nm), optionally shaped by a
:class:`SpotProfile` about its local -Z axis. Delta lights: only light sampling reaches them.
"""

from dataclasses import dataclass

import numpy as np

from ..geometry.transform import Transform
from ..geometry.visibility import RayKind, visibility_flags
from ..sampling import warps
from ..spectral.spectrum import as_spectrum
from .base import Light, PointDeltas


@dataclass(frozen=True)
class SpotProfile:
    """A spot cone of half-angle ``half_angle`` (rad, (0, pi]) with Cycles' smoothstep edge.

    Relative intensity at angle theta from the axis: 0 outside the cone; inside it
    smoothstep(t) with t = (cos theta - cos a) / ((1 - cos a) * blend), or 1 when ``blend`` is 0.
    """

    half_angle: float
    blend: float = 0.0

    def __post_init__(self):
        if not (np.isfinite(self.half_angle) and 0 < self.half_angle <= np.pi):
            raise ValueError(f"spot half_angle must be in (0, pi] rad, got {self.half_angle!r}")
        if not (np.isfinite(self.blend) and 0 <= self.blend <= 1):
            raise ValueError(f"spot blend must be in [0, 1], got {self.blend!r}")

    def relative_intensity(self, cos_theta):
        one_minus_cos_a = warps.one_minus_cos(self.half_angle)
        inside = 1.0 - cos_theta < one_minus_cos_a
        if self.blend == 0:
            return inside.astype(np.float64)
        t = np.clip((cos_theta - (1.0 - one_minus_cos_a)) / (one_minus_cos_a * self.blend), 0.0, 1.0)
        return np.where(inside, t * t * (3.0 - 2.0 * t), 0.0)


class PointLight(Light):
    """Point emitter of intensity ``intensity`` (W/sr/nm) at the transform's origin.

    With a ``spot`` profile the intensity is shaped around the local -Z axis. ``visibility``
    (:class:`~etendue.engine.geometry.visibility.RayKind` flags): the kinds of vertex it lights (DIFFUSE,
    GLOSSY, TRANSMISSION, VOLUME_SCATTER) and, with SHADOW, whether it casts shadows.
    """

    def __init__(self, intensity, transform=None, spot=None, visibility=RayKind.ALL):
        self.intensity = as_spectrum(intensity, "intensity")
        self.transform = transform if transform is not None else Transform()
        if spot is not None and not isinstance(spot, SpotProfile):
            raise ValueError("spot must be a SpotProfile")
        self.spot = spot
        self.visibility = visibility_flags(visibility)

    def spectra(self):
        return (self.intensity,)

    def bind(self, emission_bins):
        """A delta position: the light's origin, spot axis (world -Z) and intensity bins (W/sr/nm)."""
        return PointDeltas(self.transform.origin[None], -self.transform.axis_z[None], (self.spot,),
                           emission_bins(self.intensity)[None])
