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


# Taylor coefficients (-1)^k / (2k + 1)! of sin and (-1)^k / (2k)! of cos, to x^15 and x^16: on |x| <= pi/4
# the first terms left out are below 5e-17 and 2e-18, under half an ulp of the results.
_SIN = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(1, 8))
_COS = tuple((-1.0) ** k / math.factorial(2 * k) for k in range(1, 9))


@per_ray
def _polynomial(coefficients, x):
    """sum_k coefficients[k] x^k, by Horner's rule (the loop over a constant tuple is unrolled)."""
    acc = coefficients[len(coefficients) - 1]
    for k in range(len(coefficients) - 2, -1, -1):
        acc = coefficients[k] + x * acc
    return acc


@per_ray
def _cos_sin_octant(x):
    """(cos x, sin x) for |x| <= pi/4, by the polynomials of ``_SIN`` and ``_COS`` in x^2: within 2 ulp of
    the correctly rounded values, several times cheaper than libm's two calls."""
    x2 = x * x
    return 1.0 + x2 * _polynomial(_COS, x2), x + x * x2 * _polynomial(_SIN, x2)


@per_ray
def cos_sin_turn(u):
    """(cos 2 pi u, sin 2 pi u) for u in [0, 1]: u is reduced to the nearest quarter turn n / 4 exactly
    (4u - n is exact), the rest is an angle |x| <= pi/4 for :func:`_cos_sin_octant`, and the quarter
    turn swaps and negates its cosine c and sine s: (c, s), (-s, c), (-c, -s), (s, -c) for n = 0..3.
    Branch-free (selects), as the quarter of a random u is unpredictable."""
    n = math.floor(4.0 * u + 0.5)
    c, s = _cos_sin_octant((4.0 * u - n) * (0.5 * math.pi))
    quarter = int(n) & 3
    odd = quarter & 1
    first, second = (s, c) if odd else (c, s)
    cos_sign = 1.0 - 2.0 * (((quarter + 1) >> 1) & 1)
    sin_sign = 1.0 - 2.0 * (quarter >> 1)
    return cos_sign * first, sin_sign * second


@per_ray
def concentric_disk(u1, u2):
    """A point (x, y) of the unit disk from uniforms (u1, u2), area-preserving (Shirley & Chiu 1997): with
    a, b = 2 u - 1, radius a and angle pi/4 (b / a) where |a| > |b|, else radius b and angle
    pi/2 - pi/4 (a / b) (cos(pi/2 - x) = sin x); both angles' cosine and sine from
    :func:`_cos_sin_octant`. Branch-free (selects): which case holds is unpredictable."""
    a, b = 2.0 * u1 - 1.0, 2.0 * u2 - 1.0
    wide = abs(a) > abs(b)
    r, other = (a, b) if wide else (b, a)
    c, s = _cos_sin_octant(0.25 * math.pi * (other / r if r != 0.0 else 0.0))
    x, y = (c, s) if wide else (s, c)
    return r * x, r * y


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
    cos_phi, sin_phi = cos_sin_turn(u2)
    return sin_theta * cos_phi, sin_theta * sin_phi, 1.0 - 2.0 * s


@per_ray
def power_heuristic(f_pdf, g_pdf):
    """Veach's power heuristic f^2 / (f^2 + g^2) of one sample from strategy f (0 where f is 0)."""
    if not f_pdf > 0.0:
        return 0.0
    if math.isinf(f_pdf):
        return 1.0
    r = g_pdf / f_pdf
    return 1.0 / (1.0 + r * r)
