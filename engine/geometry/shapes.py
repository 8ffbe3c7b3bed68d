"""Exact float64 analytic shapes in their local frame: sphere, disk and rectangle.

The hit tests are per-ray kernels (:func:`sphere_hit`, :func:`planar_hit`) that the scene's closest-hit
query calls (:mod:`~etendue.engine.geometry.aggregate`, which also gives the normals: outward for spheres,
+Z for disks and rectangles, and spawn offsets: ``ANALYTIC_RELATIVE_ERROR`` of the local size). Each
shape's :meth:`intersect` runs them over a batch of local rays ``o + t d`` (origins and directions as
(3, m) structure-of-arrays; ``d`` need not be unit length, so ``t`` is the world ray parameter): the
smallest ``t > 0`` (``inf`` where the ray misses) and an integer ``part`` (0).

``bounding_sphere`` (local centre, radius) is what light sampling by projection targets (spheres and
meshes; disks and rectangles are sampled by area, :class:`~etendue.engine.lights.planar.PlanarTarget`).
"""

import numpy as np

from .. import arguments
from ..jit import per_ray, ray_loop

# Relative float64 error bound of analytic hit points, with a generous margin over the few ulps the
# stable root formulas below produce.
ANALYTIC_RELATIVE_ERROR = 2.0**-30



# Kinds of analytic shape in the compiled tables (:mod:`~etendue.engine.geometry.aggregate`).
SPHERE, DISK, RECTANGLE = 0, 1, 2


@per_ray
def sphere_hit(r, ox, oy, oz, dx, dy, dz):
    """Smallest positive root t of |o + t d|^2 = r^2 (inf: none).

    Uses the geometric discriminant a (r - |f|)(r + |f|), f = o - (o.d / a) d the ray's closest approach
    to the centre (no cancellation between b^2 and a c for distant rays), and the cancellation-free pair
    q / a, c / q.
    """
    a = dx * dx + dy * dy + dz * dz
    b = ox * dx + oy * dy + oz * dz
    k = b / a
    fx, fy, fz = ox - k * dx, oy - k * dy, oz - k * dz
    f_len = np.sqrt(fx * fx + fy * fy + fz * fz)
    disc = a * (r - f_len) * (r + f_len)
    if not disc >= 0.0:
        return np.inf
    o_len = np.sqrt(ox * ox + oy * oy + oz * oz)
    c = (o_len - r) * (o_len + r)
    q = -(b + np.copysign(np.sqrt(disc), b))
    t0 = q / a
    t1 = c / q if q != 0.0 else t0
    near, far = min(t0, t1), max(t0, t1)
    t = near if near > 0.0 else far
    return t if t > 0.0 else np.inf


@per_ray
def planar_hit(kind, width, height, ox, oy, oz, dx, dy, dz):
    """Ray parameter t > 0 where o + t d meets the z = 0 plane inside a DISK (radius ``width``) or a
    RECTANGLE (``width`` x ``height``, centred), inf where it does not."""
    if dz == 0.0:
        return np.inf
    t = -oz / dz
    if not (t > 0.0 and np.isfinite(t)):
        return np.inf
    x, y = ox + t * dx, oy + t * dy
    if kind == DISK:
        inside = x * x + y * y <= width * width
    else:
        inside = abs(x) <= 0.5 * width and abs(y) <= 0.5 * height
    return t if inside else np.inf


@ray_loop
def _hits(kind, width, height, o, d, t):
    """Writes t (m,) of each local ray (``o``, ``d`` (3, m)) on one analytic shape."""
    for i in range(o.shape[1]):
        if kind == SPHERE:
            t[i] = sphere_hit(width, o[0, i], o[1, i], o[2, i], d[0, i], d[1, i], d[2, i])
        else:
            t[i] = planar_hit(kind, width, height, o[0, i], o[1, i], o[2, i], d[0, i], d[1, i], d[2, i])


def _local_hits(kind, width, height, o, d):
    o, d = np.ascontiguousarray(o, dtype=np.float64), np.ascontiguousarray(d, dtype=np.float64)
    t = np.empty(o.shape[1])
    _hits(kind, float(width), float(height), o, d, t)
    return t, np.zeros(o.shape[1], dtype=np.int64)


class Sphere:
    """Sphere of ``radius`` (m) centred on the local origin; the normal points outwards."""

    kind = SPHERE

    def __init__(self, radius):
        self.radius = arguments.positive("radius", radius)
        self.bounding_sphere = (np.zeros(3), self.radius)
        self.area = 4.0 * np.pi * self.radius**2
        self.size = (self.radius, 0.0)

    def intersect(self, o, d):
        """Smallest positive t of each local ray (:func:`sphere_hit`), and part 0."""
        return _local_hits(SPHERE, self.radius, 0.0, o, d)


class _PlanarShape:
    """A flat shape in the local z = 0 plane with normal +Z."""

    def intersect(self, o, d):
        """t of each local ray on the shape (:func:`planar_hit`), and part 0."""
        return _local_hits(self.kind, *self.size, o, d)


class Disk(_PlanarShape):
    """Disk of ``radius`` (m) in the local z = 0 plane, centred on the origin, normal +Z."""

    kind = DISK

    def __init__(self, radius):
        self.radius = arguments.positive("radius", radius)
        self.bounding_sphere = (np.zeros(3), self.radius)
        self.area = np.pi * self.radius**2
        self.size = (self.radius, 0.0)


class Rectangle(_PlanarShape):
    """Rectangle ``width`` x ``height`` (m) in the local z = 0 plane, centred, normal +Z."""

    kind = RECTANGLE

    def __init__(self, width, height):
        self.width = arguments.positive("width", width)
        self.height = arguments.positive("height", height)
        self.bounding_sphere = (np.zeros(3), 0.5 * np.hypot(self.width, self.height))
        self.area = self.width * self.height
        self.size = (self.width, self.height)
