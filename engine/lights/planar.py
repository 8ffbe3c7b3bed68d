"""Flat emitters (disks, rectangles under any affine transform) as light-sampling targets, sampled by area.

A point uniform over the world area A (m^2) seen from x along w at distance t (m) has the solid-angle
density t^2 / (A |cos theta_e|) (1/sr), theta_e the angle between w and the emitter's normal.
"""

import numpy as np

from ..geometry.shapes import Disk, Rectangle
from ..geometry.vectors import dot
from ..sampling import warps


class PlanarTarget:
    """A flat emitting primitive (disk or rectangle, any affine transform) sampled by area.

    ``scale`` is its largest bin radiance (the selection weight's radiance factor); a one-sided emitter
    radiates from its front, the side of its transformed local +Z normal.
    """

    def __init__(self, shape, transform, two_sided, scale):
        if not isinstance(shape, (Disk, Rectangle)):
            raise ValueError(f"a planar target is a Disk or a Rectangle, not a {type(shape).__name__}")
        self.shape, self.transform, self.two_sided, self.scale = shape, transform, bool(two_sided), float(scale)
        self._local = (warps.DiskSampler(shape.radius) if isinstance(shape, Disk)
                       else warps.RectangleSampler(shape.width, shape.height))
        self.centre = transform.origin
        normal = transform.normal(np.array([[0.0], [0.0], [1.0]]))[:, 0]
        self.normal = normal / np.linalg.norm(normal)
        e_x = transform.vector(np.array([[1.0], [0.0], [0.0]]))[:, 0]
        e_y = transform.vector(np.array([[0.0], [1.0], [0.0]]))[:, 0]
        #: World area (m^2): an affine map scales every area of the plane by |M e_x x M e_y|.
        self.area = shape.area * float(np.linalg.norm(np.cross(e_x, e_y)))
        self.bounding_radius = shape.bounding_sphere[1] * transform.max_scale

    def _faces(self, points):
        """Where the emitter shows an emitting face to ``points`` (3, m), strictly off its plane."""
        height = dot(points - self.centre[:, None], self.normal[:, None])
        return (height != 0) if self.two_sided else (height > 0)

    def solid_angle_estimate(self, points):
        """min(2 pi, A |cos theta_e| / d^2) from its centre (m,): 0 where no emitting face is seen."""
        d = self.centre[:, None] - points
        r2 = dot(d, d)
        with np.errstate(divide="ignore", invalid="ignore"):
            omega = self.area * np.abs(dot(d, self.normal[:, None])) / (r2 * np.sqrt(r2))
        return np.where(self._faces(points) & (r2 > 0), np.minimum(omega, 2.0 * np.pi), 0.0)

    def sample(self, u, points):
        """Unit directions (3, m) from ``points`` to points uniform over the emitter (``u`` (2, m))."""
        d = self.transform.point(self._local.sample(u)) - points
        return d / np.sqrt(dot(d, d))

    def pdf(self, points, directions):
        """Solid-angle density (m,) of :meth:`sample`'s directions: t^2 / (A |cos theta_e|) where the
        ray meets an emitting face of the emitter, else 0."""
        o = self.transform.to_local_point(points)
        t, _ = self.shape.intersect(o, self.transform.to_local_vector(directions))
        cos = np.abs(dot(directions, self.normal[:, None]))
        # From a point that sees an emitting face, every ray that meets the emitter meets that face.
        ok = np.isfinite(t) & (cos > 0) & self._faces(points)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(ok, t * t / (self.area * cos), 0.0)
