"""Monte-Carlo sampling of directions and surfaces, with the matching densities.

Arrays are structure-of-arrays: 3-vectors (directions, points, normals, axes)
are (3, m) arrays whose row k holds component k of all m vectors, uniforms are
(d, m) arrays whose row i is the i-th dimension (``u[0]``, ``u[1]``, ...), and
per-sample scalars (densities, weights, ``sin2_half``) are (m,).  A single
fixed vector may be given as (3,) where stated; it applies to every sample.

Samplers map uniforms ``u`` in [0, 1) -- a (2, m) array unless stated -- to
samples in a local frame: direction samplers use +z as the hemisphere or cone
axis, area samplers lie in the z = 0 plane centred at the origin.  Directions
are unit vectors, direction pdfs are per steradian and area pdfs per m^2;
every ``pdf`` is the exact density of the matching ``sample``.

Cones are parametrised by ``s = sin^2(theta/2) = (1 - cos theta) / 2`` rather
than ``cos theta``, so that cones of any size, down to half-angles of 1e-12
rad, are sampled and tested without cancellation: a unit direction ``w`` at
angle ``theta`` from a unit axis ``n`` has ``|w - n|^2 / 4 = s``, and a cone of
half-angle ``a`` subtends ``4 pi sin^2(a/2)`` sr.
"""

import numpy as np

from .. import arguments
from ..jit import kernel_array, ray_loop
from .scalar import concentric_disk, cosine_hemisphere, uniform_cone

_Z = np.array([0.0, 0.0, 1.0])


def _rows(a, d, name):
    """``a`` as float64 with a leading axis of length ``d`` (structure of arrays), else ValueError."""
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 0 or a.shape[0] != d:
        raise ValueError(
            f"{name} must have shape ({d}, m) (row k holds component k of every sample), got shape {a.shape}"
        )
    return a


def _vectors(v, name):
    """3-vectors ``v`` as a float64 (3, m) array; a single vector (3,) becomes a (3, 1) column."""
    v = _rows(v, 3, name)
    return v[:, None] if v.ndim == 1 else v


def one_minus_cos(half_angle):
    """``1 - cos(a)`` for angles ``a`` in rad, as ``2 sin^2(a/2)``.

    Accurate to full relative precision however small ``a`` is (down to 1e-12
    rad and beyond), where the subtraction would cancel.  Scalars or arrays.
    """
    return 2.0 * np.sin(0.5 * np.asarray(half_angle, dtype=np.float64)) ** 2


def _basis(n):
    """:func:`orthonormal_basis` of validated (3, ...) unit vectors ``n``: (s, t), each a new (3, ...) array."""
    x, y, z = n
    s = np.empty(n.shape)
    t = np.empty(n.shape)
    sign = np.copysign(1.0, z)
    a = np.add(sign, z)
    np.divide(-1.0, a, out=a)  # a = -1 / (sign + z)
    b = np.multiply(x, y, out=t[0])
    b *= a  # t[0] = b = x y a
    np.multiply(sign, b, out=s[1])
    np.multiply(sign, x, out=s[2])
    np.negative(s[2], out=s[2])  # s[2] = -sign x
    np.multiply(s[2], x, out=s[0])
    s[0] *= a
    np.subtract(1.0, s[0], out=s[0])  # s[0] = 1 - (-sign x x a) = 1 + sign x x a
    np.multiply(y, y, out=t[1])
    t[1] *= a
    t[1] += sign  # t[1] = sign + y y a
    np.negative(y, out=t[2])
    return s, t


def orthonormal_basis(n):
    """Unit vectors ``(s, t)`` completing unit vectors ``n`` ((3, m) or (3,)) to right-handed frames.

    ``s`` and ``t`` have the shape of ``n``; ``s``, ``t``, ``n`` are orthonormal
    with ``s x t = n``.  Branchless and continuous except across z = 0 (Duff et
    al. 2017, "Building an Orthonormal Basis, Revisited"); accurate for every
    ``n`` including ``n`` near -z.
    """
    n = _rows(n, 3, "n")
    s, t = _basis(n[:, None] if n.ndim == 1 else n)
    return (s[:, 0], t[:, 0]) if n.ndim == 1 else (s, t)


def to_world(local, n):
    """Rotate local vectors (3, m) so that local +z maps onto unit vectors ``n`` ((3, m) or (3,)); returns (3, m).

    The local x and y axes map onto the ``s`` and ``t`` of :func:`orthonormal_basis`.
    """
    local = _rows(local, 3, "local")
    n = _vectors(n, "n")
    s, t = _basis(n)
    per_sample = s.shape == local.shape  # else one frame, (3, 1), broadcast against every vector
    out = np.multiply(s, local[0], out=s if per_sample else None)
    tmp = np.multiply(t, local[1], out=t if per_sample else None)
    out += tmp
    out += np.multiply(n, local[2], out=tmp)
    return out


def to_local(world, n):
    """Inverse of :func:`to_world`: components (3, m) of world vectors (3, m) in the frames about ``n``.

    ``n`` are unit vectors, (3, m) or a single (3,).
    """
    world = _rows(world, 3, "world")
    n = _vectors(n, "n")
    s, t = _basis(n)
    out = np.empty((3,) + np.broadcast_shapes(world.shape[1:], n.shape[1:]))
    tmp = np.empty(out.shape[1:])
    for row, e in zip(out, (s, t, n)):  # row = world . e, summed component by component
        np.multiply(world[0], e[0], out=row)
        row += np.multiply(world[1], e[1], out=tmp)
        row += np.multiply(world[2], e[2], out=tmp)
    return out


@ray_loop
def _disk_points(u, scale, out):
    """Rows ``out[0]``, ``out[1]`` (and ``out[2]``: 0) of a (3, m) array: uniforms (2, m) mapped onto the
    disk of radius ``scale`` by :func:`~etendue.engine.sampling.scalar.concentric_disk`."""
    for i in range(u.shape[1]):
        x, y = concentric_disk(u[0, i], u[1, i])
        out[0, i], out[1, i], out[2, i] = scale * x, scale * y, 0.0


@ray_loop
def _cosine_directions(u, out):
    """Columns of a (3, m) array: uniforms (2, m) mapped by
    :func:`~etendue.engine.sampling.scalar.cosine_hemisphere`."""
    for i in range(u.shape[1]):
        out[0, i], out[1, i], out[2, i] = cosine_hemisphere(u[0, i], u[1, i])


def _uniforms(u):
    """Uniforms (2, m) as the float64 C-contiguous array the kernels are compiled for."""
    return np.ascontiguousarray(_rows(u, 2, "u"), dtype=np.float64)


@ray_loop
def _cone_directions(u, sin2_half, out):
    """Columns of a (3, m) array: uniforms (2, m) mapped by
    :func:`~etendue.engine.sampling.scalar.uniform_cone` into cones of ``sin2_half`` (m,)."""
    for i in range(u.shape[1]):
        out[0, i], out[1, i], out[2, i] = uniform_cone(u[0, i], u[1, i], sin2_half[i])


def _cone_local(u, sin2_half):
    """Unit directions (3, m) uniform in cones about +z with ``sin^2(half-angle / 2)`` = ``sin2_half``.

    ``s = sin^2(theta/2)`` is uniform on [0, sin2_half), which is uniform in
    solid angle; ``sin2_half`` is a scalar or (m,) array, 1 meaning the sphere.
    """
    u = _uniforms(u)
    sin2_half = kernel_array(sin2_half, u.shape[1:], np.float64)
    out = np.empty((3,) + u.shape[1:])
    _cone_directions(u, sin2_half, out)
    return out


class UniformHemisphere:
    """Directions uniform in solid angle over the hemisphere z > 0."""

    #: Solid angle of the support, sr.
    solid_angle = 2.0 * np.pi
    #: ``sin^2(half-angle / 2)`` of the hemisphere as a cone of half-angle pi/2.
    sin2_half = 0.5

    def sample(self, u):
        """Local unit directions (3, m) from uniforms ``u`` (2, m); z lies in (0, 1]."""
        return _cone_local(u, self.sin2_half)

    def pdf(self, w):
        """Density (m,) per sr of local unit directions ``w`` (3, m): 1/(2 pi) where z > 0, else 0."""
        w = _rows(w, 3, "w")
        return np.where(w[2] > 0.0, 1.0 / self.solid_angle, 0.0)


class CosineHemisphere:
    """Directions over z > 0 with density cos(theta)/pi (Malley's method)."""

    def sample(self, u):
        """Local unit directions (3, m) from uniforms ``u`` (2, m): concentric-disk points lifted to the hemisphere."""
        u = _uniforms(u)
        out = np.empty((3,) + u.shape[1:])
        _cosine_directions(u, out)
        return out

    def pdf(self, w):
        """Density (m,) per sr of local unit directions ``w`` (3, m): max(z, 0)/pi."""
        w = _rows(w, 3, "w")
        return np.maximum(w[2], 0.0) / np.pi


class UniformSphere:
    """Directions uniform in solid angle over the whole sphere."""

    #: Solid angle of the support, sr.
    solid_angle = 4.0 * np.pi

    def sample(self, u):
        """Unit directions (3, m) from uniforms ``u`` (2, m)."""
        return _cone_local(u, 1.0)

    def pdf(self, w):
        """Density (m,) per sr of unit directions ``w`` (3, m): 1/(4 pi) everywhere."""
        w = _rows(w, 3, "w")
        return np.full(w.shape[1:], 1.0 / self.solid_angle)


class UniformCone:
    """Directions uniform in solid angle within ``half_angle`` (rad) of +z.

    Accurate for any half-angle in (0, pi], down to 1e-12 rad and below.
    """

    def __init__(self, half_angle):
        half_angle = float(half_angle)
        if not 0.0 < half_angle <= np.pi:
            raise ValueError(f"half_angle must be in (0, pi] rad, got {half_angle!r}")
        self.half_angle = half_angle
        #: ``sin^2(half_angle / 2) = (1 - cos(half_angle)) / 2``.
        self.sin2_half = np.sin(0.5 * half_angle) ** 2

    @property
    def solid_angle(self):
        """Solid angle of the cone, ``4 pi sin^2(half_angle / 2)`` sr."""
        return cone_solid_angle(self.sin2_half)

    def sample(self, u):
        """Local unit directions (3, m) from uniforms ``u`` (2, m)."""
        return _cone_local(u, self.sin2_half)

    def pdf(self, w):
        """Density (m,) per sr of local unit directions ``w`` (3, m): 1/solid_angle inside the cone, else 0."""
        return np.where(in_cone(w, _Z, self.sin2_half), 1.0 / self.solid_angle, 0.0)



class DiskSampler:
    """Points uniform by area on the disk x^2 + y^2 <= radius^2 in the plane z = 0."""

    def __init__(self, radius):
        #: Radius, m.
        self.radius = arguments.positive("radius", radius)

    @property
    def area(self):
        """Area of the disk, m^2."""
        return np.pi * self.radius**2

    def sample(self, u):
        """Points (3, m) in m from uniforms ``u`` (2, m), by the concentric mapping (Shirley & Chiu)."""
        u = _uniforms(u)
        out = np.empty((3,) + u.shape[1:])
        _disk_points(u, float(self.radius), out)
        return out

    def pdf(self, points):
        """Density (m,) per m^2 of points (3, m) in the plane (z is ignored): 1/area on the disk, else 0."""
        p = _rows(points, 3, "points")
        inside = p[0] ** 2 + p[1] ** 2 <= self.radius**2
        return np.where(inside, 1.0 / self.area, 0.0)


class RectangleSampler:
    """Points uniform on the rectangle |x| <= width/2, |y| <= height/2 in the plane z = 0."""

    def __init__(self, width, height):
        #: Extents along x and y, m.
        self.width = arguments.positive("width", width)
        self.height = arguments.positive("height", height)

    @property
    def area(self):
        """Area of the rectangle, m^2."""
        return self.width * self.height

    def sample(self, u):
        """Points (3, m) in m from uniforms ``u`` (2, m)."""
        u = _rows(u, 2, "u")
        out = np.empty((3,) + u.shape[1:])
        np.subtract(u[0], 0.5, out=out[0])
        out[0] *= self.width
        np.subtract(u[1], 0.5, out=out[1])
        out[1] *= self.height
        out[2] = 0.0
        return out

    def pdf(self, points):
        """Density (m,) per m^2 of points (3, m) in the plane (z is ignored): 1/area on the rectangle, else 0."""
        p = _rows(points, 3, "points")
        inside = (np.abs(p[0]) <= 0.5 * self.width) & (np.abs(p[1]) <= 0.5 * self.height)
        return np.where(inside, 1.0 / self.area, 0.0)


def sphere_subtended_cone(points, centres, radii):
    """Cones from ``points`` (3, m) that just contain spheres, all in m.

    The spheres have ``centres`` ((3, m) or (3,)) and ``radii`` ((m,) or scalar).
    Returns ``(axis, sin2_half, inside)``: unit axes (3, m) towards the
    centres, ``sin^2(a/2)`` (m,) of the half-angles ``a`` with ``sin a = R/d``,
    and (m,) booleans true where a point lies inside or on its sphere (d <= R);
    there ``sin2_half`` is 1 (the whole sphere of directions) and the axis is
    the direction to the centre, or +z at the centre itself.  Computed as
    ``(1 - cos a)/2`` with ``1 - cos a = (R/d)^2 / (1 + cos a)``, so accurate
    for R/d from 1e-12 to 1.
    """
    axis = _vectors(centres, "centres") - _rows(points, 3, "points")  # to the centres, normalised below
    distance = axis[0] * axis[0]
    distance += axis[1] * axis[1]
    distance += axis[2] * axis[2]
    np.sqrt(distance, out=distance)
    radii = np.asarray(radii, dtype=np.float64)
    inside = distance <= radii
    positive = distance > 0.0
    safe = np.where(positive, distance, 1.0)
    axis /= safe
    if not positive.all():
        axis[:, ~positive] = _Z[:, None]
    sin2_a = np.where(inside, 0.0, (radii / safe) ** 2)
    one_minus_cos_a = sin2_a / (1.0 + np.sqrt(1.0 - sin2_a))
    return axis, np.where(inside, 1.0, 0.5 * one_minus_cos_a), inside


def sample_cone_about(u, axis, sin2_half):
    """Unit directions (3, m) uniform in solid angle within per-sample cones, from uniforms ``u`` (2, m).

    ``axis`` are unit cone axes ((3, m) or (3,)) and ``sin2_half`` ((m,) or
    scalar) the ``sin^2(a/2)`` of the half-angles ``a``; 1 gives the whole
    sphere.  The density is ``1 / cone_solid_angle(sin2_half)`` per sr.
    """
    return to_world(_cone_local(u, np.asarray(sin2_half, dtype=np.float64)), axis)


def in_cone(directions, axis, sin2_half):
    """Whether unit ``directions`` (3, m) lie in cones about unit ``axis`` with ``sin^2(a/2)`` = ``sin2_half``.

    ``axis`` is (3, m) or a single (3,), ``sin2_half`` (m,) or a scalar.
    Tests ``|d - axis|^2 / 4 <= sin2_half``, which does not cancel for tiny
    cones; ``sin2_half >= 1`` (the whole sphere) is always true.  Returns (m,) bool.
    """
    d = _rows(directions, 3, "directions")
    axis = _vectors(axis, "axis")
    sin2_half = np.asarray(sin2_half, dtype=np.float64)
    offset = d[0] - axis[0]
    dist2 = offset * offset
    for k in (1, 2):
        np.subtract(d[k], axis[k], out=offset)
        offset *= offset
        dist2 += offset
    dist2 *= 0.25
    return (dist2 <= sin2_half) | (sin2_half >= 1.0)


def cone_solid_angle(sin2_half):
    """Solid angle, sr, of cones with ``sin^2(a/2)`` = ``sin2_half``: ``4 pi sin2_half``."""
    return 4.0 * np.pi * np.asarray(sin2_half, dtype=np.float64)


def _weight(a, b, beta):
    """``a^beta / (a^beta + b^beta)`` for weighted densities ``a``, ``b`` >= 0, without overflow.

    0 where ``a`` is 0 (including where both are), 1 where ``a`` is infinite.
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        w = 1.0 / (1.0 + (b / a) ** beta)
    return np.where(np.isinf(a), 1.0, np.where(a > 0.0, w, 0.0))


def power_heuristic(nf, f_pdf, ng, g_pdf):
    """Veach's power heuristic (beta = 2) weight ``(nf f)^2 / ((nf f)^2 + (ng g)^2)`` of strategy f against g.

    0 where both densities are 0; 1 where ``f_pdf`` is +inf (a delta).
    """
    return _weight(nf * np.asarray(f_pdf, dtype=np.float64), ng * np.asarray(g_pdf, dtype=np.float64), 2)
