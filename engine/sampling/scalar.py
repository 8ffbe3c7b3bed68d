"""The warps of :mod:`~etendue.engine.sampling.warps` for one sample at a time, as compiled kernels that
the light sampler's and the integrator's kernels call (same maps, same densities; scalars in, scalars
out)."""

import math

from ..jit import per_ray


@per_ray
def frame_to_world(lx, ly, lz, nx, ny, nz):
    """Local (lx, ly, lz) about +z rotated so +z maps onto unit n (Duff et al. 2017's frame, as
    :func:`~etendue.engine.sampling.warps.to_world`)."""
    sign = math.copysign(1.0, nz)
    a = -1.0 / (sign + nz)
    b = nx * ny * a
    sx, sy, sz = 1.0 + sign * nx * nx * a, sign * b, -sign * nx
    tx, ty, tz = b, sign + ny * ny * a, -ny
    return sx * lx + tx * ly + nx * lz, sy * lx + ty * ly + ny * lz, sz * lx + tz * ly + nz * lz


@per_ray
def concentric_disk(u1, u2):
    """A point (x, y) of the unit disk from uniforms (u1, u2), area-preserving (Shirley & Chiu 1997)."""
    a, b = 2.0 * u1 - 1.0, 2.0 * u2 - 1.0
    if abs(a) > abs(b):
        r, phi = a, 0.25 * math.pi * (b / a)
    else:
        r = b
        phi = 0.5 * math.pi - 0.25 * math.pi * (a / b if b != 0.0 else a)
    return r * math.cos(phi), r * math.sin(phi)


@per_ray
def cosine_hemisphere(u1, u2):
    """A local direction (x, y, z) over z > 0 with density z / pi (Malley's method)."""
    x, y = concentric_disk(u1, u2)
    return x, y, math.sqrt(max(0.0, 1.0 - x * x - y * y))


@per_ray
def uniform_cone(u1, u2, sin2_half):
    """A local direction (x, y, z) uniform in solid angle within the cone about +z whose half-angle a has
    sin^2(a/2) = ``sin2_half`` (1: the whole sphere): s = sin^2(theta/2) = u1 sin2_half is uniform, so
    cos theta = 1 - 2 s and sin theta = 2 sqrt(s (1 - s)) hold to full precision for tiny cones."""
    s = u1 * sin2_half
    sin_theta = 2.0 * math.sqrt((1.0 - s) * s)
    phi = 2.0 * math.pi * u2
    return sin_theta * math.cos(phi), sin_theta * math.sin(phi), 1.0 - 2.0 * s


@per_ray
def power_heuristic(f_pdf, g_pdf):
    """Veach's power heuristic f^2 / (f^2 + g^2) of one sample from strategy f (0 where f is 0)."""
    if not f_pdf > 0.0:
        return 0.0
    if math.isinf(f_pdf):
        return 1.0
    r = g_pdf / f_pdf
    return 1.0 / (1.0 + r * r)
