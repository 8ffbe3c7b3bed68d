"""Emitting primitives as lights: what light sampling aims at on a surface that emits radiance L(lambda)
(W/m^2/sr/nm).

A flat emitter (a disk or rectangle under any affine transform) is sampled by area
(:class:`~etendue.engine.lights.planar.PlanarTarget`); any other shape through the cone that subtends its
world bounding sphere (:class:`~etendue.engine.lights.base.BoundingSpheres`, the projection method).
"""

import numpy as np

from ..geometry.shapes import Disk, Rectangle
from .base import BoundingSpheres, Light
from .planar import PlanarTarget


class SurfaceEmitter(Light):
    """The light-sampling target of an emitting ``primitive`` (a scene primitive whose material emits).

    It comes with its primitive (which rays hit), never on its own in a scene's lights.
    """

    def __init__(self, primitive):
        if primitive.material.emission is None:
            raise ValueError(f"primitive {primitive.name!r} does not emit: it is no light-sampling target")
        self.primitive = primitive

    def spectra(self):
        return (self.primitive.material.emission,)

    def bind(self, emission_bins):
        """Its planar target (flat shapes) or its bounding sphere, weighted by its largest bin radiance."""
        p = self.primitive
        scale = emission_bins(p.material.emission).max()
        if isinstance(p.shape, (Disk, Rectangle)):
            return PlanarTarget(p.shape, p.transform, p.material.two_sided, scale)
        centre, radius = p.world_bounding_sphere()
        return BoundingSpheres(centre[None], np.array([radius]), np.array([scale]))
