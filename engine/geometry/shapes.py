"""Exact float64 analytic shapes in their local frame: sphere, disk and rectangle.

Every shape answers the same three questions for a batch of local rays ``o + t d`` (origins and
directions as (3, m) structure-of-arrays; ``d`` need not be unit length, so ``t`` is the world ray
parameter):

* :meth:`intersect` -> the smallest ``t > 0`` (``inf`` where the ray misses) and an integer ``part``
  (a triangle index for meshes, 0 here),
* :meth:`normal` -> the outward (sphere) or +Z (disk, rectangle) local normal at local hit points,
* :meth:`offset_length` -> a local length that bounds the float error of a hit point, used to spawn
  rays off the surface without an absolute epsilon.

``bounding_sphere`` (local centre, radius) is what light sampling by projection targets (spheres and
meshes; disks and rectangles are sampled by area, :class:`~etendue.engine.lights.planar.PlanarTarget`).
"""

import numpy as np

from .. import arguments

# Relative float64 error bound of analytic hit points, with a generous margin over the few ulps the
# stable root formulas below produce.
_ANALYTIC_RELATIVE_ERROR = 2.0**-30



class Sphere:
    """Sphere of ``radius`` (m) centred on the local origin; the normal points outwards."""

    def __init__(self, radius):
        self.radius = arguments.positive("radius", radius)
        self.bounding_sphere = (np.zeros(3), self.radius)
        self.area = 4.0 * np.pi * self.radius**2

    def intersect(self, o, d):
        """Smallest positive root of |o + t d|^2 = R^2.

        Uses the geometric discriminant a (R - |f|)(R + |f|), f = o - (o.d / a) d the ray's closest
        approach to the centre (no cancellation between b^2 and a c for distant rays), and the
        cancellation-free pair q / a, c / q.
        """
        r = self.radius
        a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        b = o[0] * d[0] + o[1] * d[1] + o[2] * d[2]
        k = b / a
        f = o - k * d
        f_len = np.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
        disc = a * (r - f_len) * (r + f_len)
        o_len = np.sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2])
        c = (o_len - r) * (o_len + r)
        hit = disc >= 0
        root = np.sqrt(np.where(hit, disc, 0.0))
        q = -(b + np.copysign(root, b))
        with np.errstate(divide="ignore", invalid="ignore"):
            t0 = q / a
            t1 = np.where(q != 0, c / q, t0)
        near, far = np.minimum(t0, t1), np.maximum(t0, t1)
        t = np.where(near > 0, near, far)
        t[~hit | (t <= 0)] = np.inf
        return t, np.zeros(len(t), dtype=np.int64)

    def normal(self, p, part):
        return p / self.radius

    def offset_length(self, p):
        return np.full(p.shape[1], _ANALYTIC_RELATIVE_ERROR * self.radius)


class _PlanarShape:
    """A flat shape in the local z = 0 plane with normal +Z."""

    def intersect(self, o, d):
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -o[2] / d[2]
        x = o[0] + t * d[0]
        y = o[1] + t * d[1]
        ok = (t > 0) & np.isfinite(t) & self._inside(x, y)
        return np.where(ok, t, np.inf), np.zeros(len(t), dtype=np.int64)

    def normal(self, p, part):
        n = np.zeros_like(p)
        n[2] = 1.0
        return n

    def offset_length(self, p):
        scale = np.maximum(np.abs(p[0]), np.abs(p[1])) + self.bounding_sphere[1]
        return _ANALYTIC_RELATIVE_ERROR * scale


class Disk(_PlanarShape):
    """Disk of ``radius`` (m) in the local z = 0 plane, centred on the origin, normal +Z."""

    def __init__(self, radius):
        self.radius = arguments.positive("radius", radius)
        self.bounding_sphere = (np.zeros(3), self.radius)
        self.area = np.pi * self.radius**2

    def _inside(self, x, y):
        return x * x + y * y <= self.radius**2


class Rectangle(_PlanarShape):
    """Rectangle ``width`` x ``height`` (m) in the local z = 0 plane, centred, normal +Z."""

    def __init__(self, width, height):
        self.width = arguments.positive("width", width)
        self.height = arguments.positive("height", height)
        self.bounding_sphere = (np.zeros(3), 0.5 * np.hypot(self.width, self.height))
        self.area = self.width * self.height

    def _inside(self, x, y):
        return (np.abs(x) <= 0.5 * self.width) & (np.abs(y) <= 0.5 * self.height)
