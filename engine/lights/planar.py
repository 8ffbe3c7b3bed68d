"""Flat emitters (disks, rectangles under any affine transform) as light-sampling targets, sampled by area.

A point uniform over the world area A (m^2) seen from x along w at distance t (m) has the solid-angle
density t^2 / (A |cos theta_e|) (1/sr), theta_e the angle between w and the emitter's normal. The
:class:`~etendue.engine.lights.sampler.LightSampler`'s kernels sample and evaluate it from the
geometry a :class:`PlanarTarget` holds.
"""

import numpy as np

from ..geometry.shapes import Disk, Rectangle


class PlanarTarget:
    """A flat emitting primitive (disk or rectangle, any affine transform) sampled by area.

    ``scale`` is its largest bin radiance (the selection weight's radiance factor); a one-sided emitter
    radiates from its front, the side of its transformed local +Z normal. Holds the world ``centre``
    (m), unit ``normal``, world ``area`` (m^2) and ``bounding_radius`` (m) the sampler's tables use.
    """

    def __init__(self, shape, transform, two_sided, scale):
        if not isinstance(shape, (Disk, Rectangle)):
            raise ValueError(f"a planar target is a Disk or a Rectangle, not a {type(shape).__name__}")
        self.shape, self.transform, self.two_sided, self.scale = shape, transform, bool(two_sided), float(scale)
        self.centre = transform.origin
        normal = transform.normal(np.array([[0.0], [0.0], [1.0]]))[:, 0]
        self.normal = normal / np.linalg.norm(normal)
        e_x = transform.vector(np.array([[1.0], [0.0], [0.0]]))[:, 0]
        e_y = transform.vector(np.array([[0.0], [1.0], [0.0]]))[:, 0]
        #: World area (m^2): an affine map scales every area of the plane by |M e_x x M e_y|.
        self.area = shape.area * float(np.linalg.norm(np.cross(e_x, e_y)))
        self.bounding_radius = shape.bounding_sphere[1] * transform.max_scale
