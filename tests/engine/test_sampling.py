"""Tests of etendue.engine.sampling.warps: every sampler's density is normalised, matches its samples, and covers its support.

Normalisation is checked by deterministic Gauss-Legendre quadrature; agreement
of samples with densities by chi-square tests of 2e5 samples from fixed Philox
seeds (so p-values are deterministic), with expected cell counts from
integrating the density over each cell.  Directions are parametrised by
``s = sin^2(theta/2)`` and ``phi`` (solid angle ``dOmega = 2 ds dphi``) so the
quadrature and the bins resolve cones as small as 1e-12 rad.

Arrays follow the module's structure-of-arrays layout: vectors are (3, m)
(row k is component k), uniforms (d, m), per-sample scalars (m,).
"""

import math
import re
from decimal import Decimal, getcontext
from fractions import Fraction

import numpy as np
import pytest
from scipy import stats

from etendue.engine.sampling import warps as sampling

M = 200_000
P_MIN = 1e-3


def _rng(key):
    return np.random.Generator(np.random.Philox(key=key))


def _quadrature(f, edges0, edges1, order=8):
    """Integrals (n0, n1) of ``f(a, b)`` over the cells of the grid ``edges0 x edges1``, by Gauss-Legendre."""
    x, w = np.polynomial.legendre.leggauss(order)

    def nodes(edges):
        edges = np.asarray(edges, dtype=np.float64)
        half = 0.5 * (edges[1:] - edges[:-1])[:, None]
        return 0.5 * (edges[1:] + edges[:-1])[:, None] + half * x, half * w

    a, wa = nodes(edges0)
    b, wb = nodes(edges1)
    values = f(a[:, :, None, None], b[None, None, :, :])
    return np.einsum("iajb,ia,jb->ij", values, wa, wb)


def _direction(s, phi):
    """Local unit directions (3, ...) at ``s = sin^2(theta/2)`` and azimuth ``phi`` (broadcast together)."""
    s, phi = np.broadcast_arrays(s, phi)
    sin_theta = 2.0 * np.sqrt(s * (1.0 - s))
    return np.stack((sin_theta * np.cos(phi), sin_theta * np.sin(phi), 1.0 - 2.0 * s), axis=0)


def _on_grid(pdf, v):
    """``pdf`` of vectors ``v`` (3, ...) of any grid shape, passed flat as the (3, m) the module takes."""
    return pdf(v.reshape(3, -1)).reshape(v.shape[1:])


def _norm(v):
    """Lengths (m,) of vectors (3, m)."""
    return np.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)


def _dot(a, b):
    """Row-wise dot products (m,) of vectors (3, m)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _s_phi(w):
    """``s = |w - z|^2 / 4 = sin^2(theta/2)`` (no cancellation) and ``phi`` in [0, 2 pi) of local directions (3, m)."""
    s = 0.25 * (w[0] ** 2 + w[1] ** 2 + (1.0 - w[2]) ** 2)
    return s, np.mod(np.arctan2(w[1], w[0]), 2.0 * np.pi)


def _chi_square_p(c0, c1, edges0, edges1, probabilities):
    """p-value of the counts of samples ``(c0, c1)`` in the grid cells against cell ``probabilities``."""
    counts, _, _ = np.histogram2d(c0, c1, bins=[edges0, edges1])
    assert counts.sum() == len(c0), "samples fell outside the binned support"
    assert probabilities.sum() == pytest.approx(1.0, rel=1e-9)
    expected = probabilities / probabilities.sum() * len(c0)
    return stats.chisquare(counts.ravel(), expected.ravel()).pvalue


PHI_EDGES = np.linspace(0.0, 2.0 * np.pi, 17)

# (sampler, s_max = sin^2 of half the support's half-angle)
DIRECTION_SAMPLERS = {
    "uniform-hemisphere": (sampling.UniformHemisphere(), 0.5),
    "cosine-hemisphere": (sampling.CosineHemisphere(), 0.5),
    "uniform-sphere": (sampling.UniformSphere(), 1.0),
    **{
        f"cone-{name}": (sampling.UniformCone(a), math.sin(a / 2) ** 2)
        for name, a in [
            ("90deg", math.radians(90)),
            ("5deg", math.radians(5)),
            ("1e-3rad", 1e-3),
            ("1e-6rad", 1e-6),
            ("170deg", math.radians(170)),
        ]
    },
}


@pytest.mark.parametrize("name", DIRECTION_SAMPLERS)
def test_direction_pdf_integrates_to_one(name):
    """The pdf integrated over the whole sphere, split at the support's edge in s, is 1, and 0 beyond it.

    Fails if the density is mis-normalised (e.g. a wrong solid angle) or leaks outside its support.
    """
    sampler, s_max = DIRECTION_SAMPLERS[name]

    def integrand(s, phi):
        return 2.0 * _on_grid(sampler.pdf, _direction(s, phi))

    edges = [0.0, s_max, 1.0] if s_max < 1.0 else [0.0, 1.0]
    integrals = _quadrature(integrand, edges, PHI_EDGES[::4], order=16)
    assert integrals[0].sum() == pytest.approx(1.0, rel=1e-12)
    assert np.all(integrals[1:] == 0.0)


@pytest.mark.parametrize("name", DIRECTION_SAMPLERS)
def test_direction_samples_follow_pdf(name):
    """Chi-square of 2e5 samples in 20 x 16 (s, phi) cells against the integrated pdf has p > 1e-3.

    Fails if samples are not distributed as the pdf says (wrong mapping, wrong density).
    """
    sampler, s_max = DIRECTION_SAMPLERS[name]
    s, phi = _s_phi(sampler.sample(_rng(list(DIRECTION_SAMPLERS).index(name)).random((2, M))))
    s_edges = np.linspace(0.0, s_max, 21)
    probabilities = _quadrature(lambda s, phi: 2.0 * _on_grid(sampler.pdf, _direction(s, phi)), s_edges, PHI_EDGES)
    assert _chi_square_p(s, phi, s_edges, PHI_EDGES, probabilities) > P_MIN


@pytest.mark.parametrize("name", DIRECTION_SAMPLERS)
def test_direction_samples_in_support(name):
    """Samples are unit vectors to 1e-12, within the support, and have pdf > 0.

    Fails if a mapping leaves the unit sphere or the sample and pdf disagree about the support.
    """
    sampler, s_max = DIRECTION_SAMPLERS[name]
    w = sampler.sample(_rng(100).random((2, M)))
    assert w.shape == (3, M) and w.dtype == np.float64
    assert np.max(np.abs(_norm(w) - 1.0)) < 1e-12
    assert np.all(_s_phi(w)[0] <= s_max * (1.0 + 1e-12))
    pdf = sampler.pdf(w)
    assert pdf.shape == (M,) and np.all(pdf > 0.0)


@pytest.mark.parametrize("half_angle", [1e-6, 1e-12])
def test_tiny_cone_is_accurate(half_angle):
    """For tiny cones, sin^2(theta/2)/sin^2(a/2) of samples is uniform on [0, 1] (KS) and theta <= a (1 + 1e-9).

    Fails if the sampler computes 1 - cos by subtraction, which quantises or
    overshoots angles of 1e-6 rad; also checks the solid angle against the exact series.
    """
    cone = sampling.UniformCone(half_angle)
    s, _ = _s_phi(cone.sample(_rng(7).random((2, M))))
    s_max = math.sin(half_angle / 2) ** 2
    assert stats.kstest(s / s_max, "uniform").pvalue > P_MIN
    assert np.max(2.0 * np.arcsin(np.sqrt(s))) <= half_angle * (1.0 + 1e-9)
    assert cone.solid_angle == pytest.approx(2.0 * math.pi * _one_minus_cos_series(half_angle), rel=1e-15)


def _one_minus_cos_series(a):
    """``1 - cos(a)`` of the float ``a`` from its Taylor series in exact rational arithmetic."""
    a = Fraction(a)
    return float(sum((-1) ** (k + 1) * a ** (2 * k) / math.factorial(2 * k) for k in range(1, 25)))


def test_one_minus_cos_full_precision():
    """one_minus_cos matches the exact Taylor series to 1e-15 relative from 1e-12 rad to 3 rad, on arrays too.

    Fails if 1 - cos(a) is computed by subtraction (all digits lost at 1e-8 rad).
    """
    angles = [1e-12, 1e-9, 1e-6, 1e-3, 0.1, 1.0, 3.0]
    expected = [_one_minus_cos_series(a) for a in angles]
    np.testing.assert_allclose(sampling.one_minus_cos(np.array(angles)), expected, rtol=1e-15, atol=0)
    assert sampling.one_minus_cos(1e-6) == pytest.approx(5e-13 * (1 - 1e-12 / 12), rel=1e-15)


def _sphere_sin2_half_exact(point, centre, radius):
    """``(1 - sqrt(1 - (R/d)^2)) / 2`` at 50 digits, from the exact float inputs."""
    getcontext().prec = 50
    d2 = sum((Decimal(c) - Decimal(p)) ** 2 for p, c in zip(point, centre))
    x2 = Decimal(radius) ** 2 / d2
    return float((1 - (1 - x2).sqrt()) / 2)


def test_sphere_subtended_cone_solid_angle():
    """Omega = 4 pi sin2_half equals 2 pi (1 - sqrt(1 - (R/d)^2)) (50-digit oracle) to 1e-14 for R/d in [1e-9, 0.999].

    Also the axis is the unit direction to the centre.  Fails on cancellation in 1 - cos a for small R/d.
    """
    rng = _rng(11)
    ratios = np.geomspace(1e-9, 0.999, 40)
    points = rng.normal(size=(3, 40))
    towards = rng.normal(size=(3, 40))
    towards /= _norm(towards)
    distances = rng.uniform(1.0, 10.0, 40)
    centres = points + distances * towards
    radii = ratios * distances
    axis, sin2_half, inside = sampling.sphere_subtended_cone(points, centres, radii)
    exact = [_sphere_sin2_half_exact(*sample) for sample in zip(points.T, centres.T, radii)]
    assert axis.shape == (3, 40) and sin2_half.shape == (40,) and inside.shape == (40,)
    assert not inside.any()
    np.testing.assert_allclose(sampling.cone_solid_angle(sin2_half), 4.0 * np.pi * np.array(exact), rtol=1e-14)
    np.testing.assert_allclose(axis, towards, atol=1e-14)


def test_sphere_subtended_cone_inside_and_edge():
    """Points inside, at the centre of, or on a sphere get inside=True, sin2_half = 1 and unit axes; just outside gives ~a hemisphere.

    Fails on division by zero at the centre, or if the d == R boundary is misclassified.
    """
    points = np.array([[3.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])  # (3, 4): columns are points
    radii = np.array([3.0, 3.0, 3.0, np.nextafter(3.0, 0.0)])
    axis, sin2_half, inside = sampling.sphere_subtended_cone(points, np.array([3.0, 0.0, 0.0]), radii)
    np.testing.assert_array_equal(inside, [True, True, True, False])
    np.testing.assert_array_equal(sin2_half[:3], 1.0)
    assert abs(sin2_half[3] - 0.5) < 1e-7
    assert axis.shape == (3, 4)
    np.testing.assert_allclose(_norm(axis), 1.0, atol=1e-15)
    np.testing.assert_array_equal(axis[:, 0], [0.0, 0.0, 1.0])  # at the centre itself: +z
    np.testing.assert_array_equal(axis[:, 1:], np.repeat([[1.0], [0.0], [0.0]], 3, axis=1))


def _test_frame(n):
    """Right-handed orthonormal frames (s, t) (3, m) about unit vectors ``n`` (3, m), by Gram-Schmidt.

    Independent of the module.
    """
    helper = np.where(np.abs(n[0]) < 0.9, [[1.0], [0.0], [0.0]], [[0.0], [1.0], [0.0]])
    s = helper - _dot(helper, n) * n
    s /= _norm(s)
    return s, np.cross(n, s, axis=0)


def _random_cones(rng, m):
    """Random unit axes (3, m) (some exactly +-z) and sin2_half (m,) log-uniform in [1e-12, 1], a tenth exactly 1."""
    axis = rng.normal(size=(3, m))
    axis[:, :2] = [[0.0, 0.0], [0.0, 0.0], [1.0, -1.0]]
    axis /= _norm(axis)
    sin2_half = 10.0 ** rng.uniform(-12.0, 0.0, m)
    sin2_half[rng.random(m) < 0.1] = 1.0
    return axis, sin2_half


def test_sample_cone_about_pdf_integrates_to_one():
    """For per-row cones (tiny to whole sphere), 1/cone_solid_angle inside in_cone integrates to 1 over the sphere, 0 outside.

    Quadrature in s about each axis, split at the cone's edge.  Fails if in_cone and cone_solid_angle disagree.
    """
    axes = np.array([[0.0, 0.0, -1.0], [0.6, 0.0, 0.8], [0.0, 1.0, 0.0], [0.48, 0.6, -0.64], [1.0, 0.0, 0.0]])
    for axis, sin2_half in zip(axes, [1e-12, 1e-6, 0.3, 0.97, 1.0]):
        s_axis, t_axis = _test_frame(axis[:, None])

        def integrand(s, phi, axis=axis, s_axis=s_axis, t_axis=t_axis, sin2_half=sin2_half):
            local = _direction(s, phi)
            shape = local.shape[1:]
            local = local.reshape(3, -1)
            w = local[0] * s_axis + local[1] * t_axis + local[2] * axis[:, None]
            inside = sampling.in_cone(w, axis, sin2_half).reshape(shape)  # a single (3,) axis for every direction
            return 2.0 * np.where(inside, 1.0 / sampling.cone_solid_angle(sin2_half), 0.0)

        edges = [0.0, sin2_half, 1.0] if sin2_half < 1.0 else [0.0, 1.0]
        integrals = _quadrature(integrand, edges, PHI_EDGES[::4], order=16)
        assert integrals[0].sum() == pytest.approx(1.0, rel=1e-12)
        assert np.all(integrals[1:] == 0.0)


def test_sample_cone_about_is_uniform_in_each_cone():
    """Directions from random per-row cones, expressed about each axis, have s/sin2_half and phi uniform (chi-square p > 1e-3).

    Also unit length to 1e-12 and in_cone at every sample.  Fails if the
    rotation to the axis distorts the cone or sin2_half = 1 misses the sphere.
    """
    rng = _rng(21)
    axis, sin2_half = _random_cones(rng, M)
    w = sampling.sample_cone_about(rng.random((2, M)), axis, sin2_half)
    assert w.shape == (3, M)
    assert np.max(np.abs(_norm(w) - 1.0)) < 1e-12
    assert np.all(sampling.in_cone(w, axis, sin2_half))
    s_axis, t_axis = _test_frame(axis)
    relative = 0.25 * _dot(w - axis, w - axis) / sin2_half
    phi = np.mod(np.arctan2(_dot(w, t_axis), _dot(w, s_axis)), 2.0 * np.pi)
    assert np.all(relative <= 1.0 + 1e-9)
    edges = np.linspace(0.0, 1.0 + 1e-9, 21)
    probabilities = np.full((20, 16), 1.0 / 320)
    assert _chi_square_p(relative, phi, edges, PHI_EDGES, probabilities) > P_MIN


def test_in_cone_tiny_and_whole():
    """in_cone separates directions just inside and outside a 1e-9 rad cone, and sin2_half >= 1 accepts everything.

    Fails if the test uses cos(theta) >= cos(a), which cannot resolve 1e-9 rad.
    """
    a = 1e-9
    sin2_half = math.sin(a / 2) ** 2
    w = np.array([[math.sin(t), 0.0, math.cos(t)] for t in (0.0, 0.99 * a, 1.01 * a, math.pi)]).T  # (3, 4)
    np.testing.assert_array_equal(sampling.in_cone(w, [0.0, 0.0, 1.0], sin2_half), [True, True, False, False])
    per_row = np.repeat([[0.0], [0.0], [1.0]], 4, axis=1)
    np.testing.assert_array_equal(sampling.in_cone(w, per_row, np.full(4, sin2_half)), [True, True, False, False])
    assert np.all(sampling.in_cone(w, [0.0, 0.0, 1.0], 1.0))


def test_orthonormal_basis():
    """(s, t, n) is orthonormal and right-handed (s x t = n) to 1e-14, including n = -z, near -z and z = -0.

    Fails on the sign/precision defects near n = -z that Duff et al. 2017 fixed.
    """
    rng = _rng(31)
    n = rng.normal(size=(3, 1000))
    z = -1.0 + 10.0 ** -np.arange(1.0, 16.0)
    near_minus_z = np.stack((np.sqrt(1 - z * z) * 0.6, np.sqrt(1 - z * z) * 0.8, z), axis=0)
    special = [[0, 0, 1], [0, 0, -1], [1, 0, 0], [0, 1, 0], [1, 0, -0.0], [1e-8, 2e-8, -1], [1e-4, -3e-4, -1]]
    special = np.array(special).T
    n = np.concatenate((n, near_minus_z, special), axis=1)
    n /= _norm(n)
    s, t = sampling.orthonormal_basis(n)
    assert s.shape == t.shape == n.shape
    for a, b in [(s, s), (t, t)]:
        np.testing.assert_allclose(_dot(a, b), 1.0, atol=1e-14)
    for a, b in [(s, t), (s, n), (t, n)]:
        np.testing.assert_allclose(_dot(a, b), 0.0, atol=1e-14)
    np.testing.assert_allclose(np.cross(s, t, axis=0), n, atol=1e-14)
    for k in (0, 1001, n.shape[1] - 3):  # a single (3,) vector gives the (3,) frame of that column
        single = sampling.orthonormal_basis(n[:, k])
        assert single[0].shape == single[1].shape == (3,)
        np.testing.assert_array_equal(single[0], s[:, k])
        np.testing.assert_array_equal(single[1], t[:, k])


def test_to_world_to_local():
    """to_world maps +z onto n, preserves lengths and inverts to_local, for (3, m) and broadcast (3,) axes.

    Fails if the rotation is not orthogonal or the frames of to_world and to_local differ.
    """
    rng = _rng(41)
    n = rng.normal(size=(3, 500))
    n /= _norm(n)
    v = rng.normal(size=(3, 500))
    world = sampling.to_world(v, n)
    assert world.shape == (3, 500)
    np.testing.assert_allclose(_norm(world), _norm(v), rtol=1e-14)
    np.testing.assert_allclose(sampling.to_local(world, n), v, atol=1e-13)
    np.testing.assert_allclose(sampling.to_world(np.repeat([[0.0], [0.0], [1.0]], 500, axis=1), n), n, atol=1e-15)
    single = n[:, 3]
    tiled = np.repeat(single[:, None], 500, axis=1)
    assert sampling.to_world(v, single).shape == (3, 500)
    np.testing.assert_array_equal(sampling.to_world(v, single), sampling.to_world(v, tiled))
    np.testing.assert_array_equal(sampling.to_local(v, single), sampling.to_local(v, tiled))
    np.testing.assert_allclose(sampling.to_local(sampling.to_world(v, single), single), v, atol=1e-13)


def test_heuristic_weights_sum_to_one():
    """Weights of strategies f and g sum to 1 (to 1e-14) over densities spanning 1e-300..1e300, and are 0, not NaN, where both vanish.

    Fails on overflow of squared densities or 0/0.
    """
    rng = _rng(51)
    f = 10.0 ** rng.uniform(-300, 300, 1000)
    g = 10.0 ** rng.uniform(-300, 300, 1000)
    f[:100] = 0.0
    g[50:150] = 0.0
    wf = sampling.power_heuristic(3, f, 2, g)
    wg = sampling.power_heuristic(2, g, 3, f)
    assert not np.isnan(wf).any() and not np.isnan(wg).any()
    np.testing.assert_array_equal(wf[50:100], 0.0)
    np.testing.assert_array_equal(wg[50:100], 0.0)
    both = np.r_[0:50, 100:1000]
    np.testing.assert_allclose(wf[both] + wg[both], 1.0, atol=1e-14)


def test_heuristic_values():
    """Power weights equal Veach's formula, and a delta (inf) pdf gets weight 1 against any finite pdf.

    Fails on a wrong exponent or NaN from inf/inf.
    """
    f, g = np.array([0.5, 2.0, 7.0]), np.array([1.5, 2.0, 0.1])
    np.testing.assert_allclose(
        sampling.power_heuristic(2, f, 3, g), (2 * f) ** 2 / ((2 * f) ** 2 + (3 * g) ** 2), rtol=1e-14
    )
    g = np.array([0.0, 1.0, 1e300])
    np.testing.assert_array_equal(sampling.power_heuristic(1, np.full(3, np.inf), 1, g), 1.0)
    np.testing.assert_array_equal(sampling.power_heuristic(1, g, 1, np.full(3, np.inf)), 0.0)


@pytest.mark.parametrize(
    "make, name",
    [
        (lambda: sampling.UniformCone(0.0), "half_angle"),
        (lambda: sampling.UniformCone(-1.0), "half_angle"),
        (lambda: sampling.UniformCone(float("nan")), "half_angle"),
        (lambda: sampling.UniformCone(4.0), "half_angle"),
        (lambda: sampling.DiskSampler(-1.0), "radius"),
        (lambda: sampling.DiskSampler(float("inf")), "radius"),
        (lambda: sampling.RectangleSampler(0.0, 1.0), "width"),
        (lambda: sampling.RectangleSampler(1.0, float("nan")), "height"),
    ],
)
def test_invalid_parameters_raise(make, name):
    """Out-of-range or non-finite parameters raise ValueError naming the parameter.

    Fails if bad geometry is accepted silently (NaN cones, negative disks).
    """
    with pytest.raises(ValueError, match=name):
        make()


def test_disk_pdf_integrates_to_one():
    """The disk pdf integrated in polar coordinates over r in [0, 2R] (split at R) is 1, and 0 beyond R.

    Fails on a wrong area or a pdf that leaks outside the disk.
    """
    disk = sampling.DiskSampler(0.7)

    def integrand(r, phi):
        r, phi = np.broadcast_arrays(r, phi)
        return r * _on_grid(disk.pdf, np.stack((r * np.cos(phi), r * np.sin(phi), np.zeros_like(r)), axis=0))

    integrals = _quadrature(integrand, [0.0, 0.7, 1.4], PHI_EDGES[::4], order=16)
    assert integrals[0].sum() == pytest.approx(1.0, rel=1e-12)
    assert np.all(integrals[1] == 0.0)
    assert disk.area == pytest.approx(math.pi * 0.49, rel=1e-15)


def test_disk_samples_follow_pdf():
    """Chi-square of 2e5 disk samples in 16 x 16 (r^2, phi) cells against the integrated pdf has p > 1e-3; samples lie on the disk, z = 0.

    Fails if the concentric mapping is not area-preserving.
    """
    disk = sampling.DiskSampler(0.7)
    p = disk.sample(_rng(61).random((2, M)))
    assert p.shape == (3, M) and np.all(p[2] == 0.0) and np.all(disk.pdf(p) > 0.0)
    q = p[0] ** 2 + p[1] ** 2
    phi = np.mod(np.arctan2(p[1], p[0]), 2.0 * np.pi)
    q_edges = np.linspace(0.0, 0.49 * (1 + 1e-12), 17)

    def integrand(q, phi):  # dA = dq dphi / 2 with q = r^2
        q, phi = np.broadcast_arrays(q, phi)
        r = np.sqrt(q)
        return 0.5 * _on_grid(disk.pdf, np.stack((r * np.cos(phi), r * np.sin(phi), np.zeros_like(r)), axis=0))

    probabilities = _quadrature(integrand, q_edges, PHI_EDGES)
    assert _chi_square_p(q, phi, q_edges, PHI_EDGES, probabilities) > P_MIN


def _rectangle_pdf(rect):
    def pdf(x, y):
        x, y = np.broadcast_arrays(x, y)
        return _on_grid(rect.pdf, np.stack((x, y, np.zeros_like(x)), axis=0))

    return pdf


def test_rectangle_pdf_integrates_to_one():
    """The rectangle pdf integrated over a box twice its size (split at its edges) is 1, and 0 outside.

    Fails on a wrong area, an off-centre support or a leaking pdf.
    """
    rect = sampling.RectangleSampler(2.0, 0.5)
    integrals = _quadrature(_rectangle_pdf(rect), [-2.0, -1.0, 1.0, 2.0], [-0.5, -0.25, 0.25, 0.5])
    assert integrals[1, 1] == pytest.approx(1.0, rel=1e-12)
    assert integrals.sum() == integrals[1, 1]
    assert rect.area == 1.0


def test_rectangle_samples_follow_pdf():
    """Chi-square of 2e5 rectangle samples in 16 x 16 (x, y) cells against the integrated pdf has p > 1e-3; samples lie in it, z = 0.

    Fails if samples are not uniform or not centred.
    """
    rect = sampling.RectangleSampler(2.0, 0.5)
    p = rect.sample(_rng(71).random((2, M)))
    assert p.shape == (3, M) and np.all(p[2] == 0.0) and np.all(rect.pdf(p) > 0.0)
    x_edges, y_edges = np.linspace(-1.0, 1.0, 17), np.linspace(-0.25, 0.25, 17)
    probabilities = _quadrature(_rectangle_pdf(rect), x_edges, y_edges)
    assert _chi_square_p(p[0], p[1], x_edges, y_edges, probabilities) > P_MIN




@pytest.mark.parametrize(
    "call, shape",
    [
        (lambda a: sampling.UniformCone(0.1).sample(a), "(2, m)"),
        (lambda a: sampling.CosineHemisphere().sample(a), "(2, m)"),
        (lambda a: sampling.DiskSampler(1.0).sample(a), "(2, m)"),
        (lambda a: sampling.RectangleSampler(1.0, 1.0).sample(a), "(2, m)"),
        (lambda a: sampling.sample_cone_about(a, [0.0, 0.0, 1.0], 0.5), "(2, m)"),
        (lambda a: sampling.UniformSphere().pdf(a), "(3, m)"),
        (lambda a: sampling.DiskSampler(1.0).pdf(a), "(3, m)"),
        (lambda a: sampling.in_cone(a, [0.0, 0.0, 1.0], 0.5), "(3, m)"),
        (lambda a: sampling.to_world(a, [0.0, 0.0, 1.0]), "(3, m)"),
        (lambda a: sampling.orthonormal_basis(a), "(3, m)"),
        (lambda a: sampling.sphere_subtended_cone(a, [0.0, 0.0, 1.0], 0.5), "(3, m)"),
    ],
)
def test_old_row_layout_is_rejected(call, shape):
    """Arrays in the former (m, d) layout (here m = 5) raise ValueError naming the (d, m) layout.

    Fails if a caller not yet converted to structure-of-arrays would silently get wrongly shaped results.
    """
    d = int(shape[1])
    with pytest.raises(ValueError, match=re.escape(shape)):
        call(np.full((5, d), 0.5))


def test_turn_and_disk_angles_are_within_two_ulp():
    """The kernels' polynomial cosine and sine (``scalar.cos_sin_turn``: cos 2 pi u, sin 2 pi u; and the
    concentric disk's) against x87 extended precision (64-bit mantissa, ~1e-19 here), at random u and at
    the quarter turns and octant edges where the reduction switches: within 2 ulp of 1 (4.4e-16)."""
    from etendue.engine.sampling import scalar

    assert np.finfo(np.longdouble).nmant >= 63, "needs x87 extended precision as the reference"
    rng = np.random.default_rng(5)
    edges = np.array([0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875, 1.0])
    u = np.concatenate([rng.random(4000), edges, np.nextafter(edges, 2.0), np.nextafter(edges, -1.0)])
    u = np.clip(u, 0.0, 1.0)
    got = np.array([scalar.cos_sin_turn(x) for x in u])
    angle = np.longdouble(2) * np.arccos(np.longdouble(-1)) * u.astype(np.longdouble)
    assert np.abs(got[:, 0] - np.cos(angle)).max() <= 4.5e-16
    assert np.abs(got[:, 1] - np.sin(angle)).max() <= 4.5e-16
    v = rng.random((2, 4000))
    disk = np.array([scalar.concentric_disk(a, b) for a, b in v.T])
    a, b = (2 * v.astype(np.longdouble) - 1)
    wide = np.abs(a) > np.abs(b)
    quarter = np.arccos(np.longdouble(-1)) / 4
    r = np.where(wide, a, b)
    phi = np.where(wide, quarter * (b / a), 2 * quarter - quarter * (a / b))
    np.testing.assert_allclose(disk[:, 0], r * np.cos(phi), rtol=0, atol=4.5e-16)
    np.testing.assert_allclose(disk[:, 1], r * np.sin(phi), rtol=0, atol=4.5e-16)
