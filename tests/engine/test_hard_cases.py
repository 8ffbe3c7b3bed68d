"""Numerically hard cases: extreme angles, sizes, scales, distances, radiances, meshes and path depths.

Each test pushes one quantity to the edge of float64 (or of Embree's float32) in a geometry whose
answer is known in closed form, and asserts that the engine still returns it: to 1e-12 where the
estimator is zero-variance (or a deterministic bound applies), else with |z| < 4 on a single fixed-seed
run (analytic.assert_single_z, which adds a 1e-12 relative floor for float64 rounding).

Conventions as in test_radiometry_*.py: BAND is one 100 nm bin (dl = 100 nm); UP = rotate_x(pi) turns
an observer's local -Z onto world +Z; pure emitters (no BSDF) end every path at its first hit, so
``max_depth=1`` is exact there and nothing is truncated.

Not covered here: a source straddling the observer's horizon is covered by test_radiometry_pixel.py and
test_radiometry_lights.py; media of other kinds (emission, scattering, fluorescence) by
test_radiometry_media.py and test_radiometry_fluorescence.py.
"""

import warnings

import numpy as np
import pytest

import analytic as an
from etendue import engine as et
from etendue.engine.media.medium import Medium
from etendue.engine.geometry.mesh import DegenerateMeshError

BAND = et.Band(400.0, 500.0, 1)
DL = BAND.max_nm - BAND.min_nm
UP = et.rotate_x(np.pi)  # observer local -Z -> world +Z
# An interior pose that is neither centred nor axis-aligned (as in test_radiometry_enclosure.py).
TILT = et.rotate_z(0.4) @ et.rotate_y(1.0) @ et.rotate_x(0.3)


def _observe(scene, observer, samples, seed, max_depth=1, **kw):
    reading = et.observe(scene, observer, samples, band=BAND, seed=seed, threads=2, max_depth=max_depth, **kw)
    assert reading.status == "complete"
    return reading


def _cavity(radius, L, kind="sphere"):
    """A closed cavity of ``radius`` (sphere) or half-edge ``radius`` (box mesh) emitting L on both sides."""
    scene = et.Scene()
    shape = et.Sphere(radius) if kind == "sphere" else et.TriangleMesh.box((2 * radius,) * 3)
    scene.add(shape, et.emitter(L, two_sided=True))
    return scene


# ----------------------------------------------------------------------------------------------------
# 1. Acceptance angles from a hemisphere down to 1e-6 rad.

ANGLES = [np.pi / 2, 1.0, 0.1, 1e-2, 1e-4, 1e-6]


@pytest.mark.parametrize("sampling", ["cone", "targeted"])
@pytest.mark.parametrize("theta", ANGLES, ids=[f"{a:.0e}" for a in ANGLES])
def test_fibre_acceptance_in_uniform_cavity(theta, sampling):
    """P = L dl pi A sin^2(theta_max), radiance = L dl, G = pi A sin^2(theta_max), theta_max = pi/2 .. 1e-6.

    Derivation: inside a closed sphere emitting L on both sides every ray returns L, so
    P = dl L int_A int_cone cos dw dA = dl L A 2 pi int_0^theta_max cos sin dtheta = dl L A pi sin^2(theta_max).
    The étendue is compared with pi A sin^2(theta_max) computed directly (np.sin is accurate to full
    relative precision at 1e-6 rad; 1 - cos would lose 12 digits there).
    Deterministic bound (any seed): the cone estimator is (1/N) sum Omega A cos(theta_j) L dl with
    cos(theta_j) in [cos theta_max, 1] and E[cos] = (1 + cos theta_max) / 2, so the estimate is within a
    relative tan^2(theta_max / 2) of the exact value: 2.5e-13 at 1e-6 rad, 2.5e-9 at 1e-4 rad. Asserted
    (plus a 1e-12 floor for float64 sums), together with |z| < 4.
    Targeted sampling from inside the emitter's bounding sphere has no cone to aim at and falls back
    to the fibre's own cone, so it obeys the same bound.
    Validity: the fibre face (r = 1 mm) lies well inside the 1 m cavity; max_depth = 1 (pure emitter).
    """
    L, r = 2.0, 1e-3
    scene = _cavity(1.0, L)
    fibre = et.Fibre(r, theta, sampling=sampling, transform=et.translate(0.1, 0.2, -0.1) @ TILT)
    g = np.pi * (np.pi * r**2) * np.sin(theta) ** 2
    assert fibre.etendue == pytest.approx(g, rel=1e-14)
    reading = _observe(scene, fibre, 20000, seed=ANGLES.index(theta) + 1)
    assert reading.etendue_m2_sr == pytest.approx(g, rel=1e-14)
    assert reading.truncated_paths == 0
    expected = L * DL * g
    an.assert_single_z(reading.power_W, reading.power_error_W, expected)
    bound = np.tan(0.5 * theta) ** 2 + 1e-12
    assert abs(reading.power_W / expected - 1.0) <= bound
    assert abs(reading.radiance_W_m2_sr / (L * DL) - 1.0) <= bound
    assert np.isfinite(reading.power_error_W) and np.isfinite(reading.radiance_error_W_m2_sr)


@pytest.mark.parametrize("theta", [0.5, 1e-2, 1e-4, 1e-6])
def test_targeted_fibre_filled_by_sphere_from_outside(theta):
    """P = L dl pi r^2 pi sin^2(theta_max) for a fibre outside a sphere that fills its acceptance.

    Geometry and derivation as test_radiometry_fibre.test_fibre_filled_by_uniform_sphere (validity
    asserted: every ray of the acceptance cone of every face point meets the sphere). The sphere's
    cone (half-angle asin(0.5 / 0.8) = 0.68 rad) is wider than the acceptance: at 0.5 rad the mixture
    samples it (light directions outside the acceptance get weight 0, the rest the mixture weight);
    for small acceptances, where under 1 % of light samples would land inside, the observer samples
    its own cone only (a rarely-sampled light strategy would hide in the variance). |z| < 4 either way.
    max_depth = 1 (pure emitter).
    """
    r, R, h, L = 0.02, 0.5, 0.8, 2.0
    assert np.hypot(h, r) * np.sin(np.arctan(r / h) + theta) < R and h > R
    scene = et.Scene()
    scene.add(et.Sphere(R), et.emitter(L), et.translate(0.0, 0.0, h))
    fibre = et.Fibre(r, theta, sampling="targeted", transform=UP)
    reading = _observe(scene, fibre, 20000, seed=3)
    assert reading.truncated_paths == 0
    g = an.fibre_etendue(r, theta)
    an.assert_single_z(reading.power_W, reading.power_error_W, L * DL * g)
    an.assert_single_z(reading.radiance_W_m2_sr, reading.radiance_error_W_m2_sr, L * DL)
    assert reading.radiance_W_m2_sr == pytest.approx(reading.power_W / g, rel=1e-12)


# ----------------------------------------------------------------------------------------------------
# 2. Pixels from 1e-7 m to 10 m on a side.

PIXEL_CASES = [(1e-7, 1.0, "sphere"), (1e-7, 5e-7, "sphere"), (1e-4, 1.0, "sphere"), (1e-2, 1.0, "sphere"),
               (1.0, 5.0, "sphere"), (10.0, 50.0, "sphere"), (1e-7, 1.0, "box"), (1e-7, 5e-7, "box"),
               (10.0, 50.0, "box")]


@pytest.mark.parametrize("size, cavity_radius, kind", PIXEL_CASES,
                         ids=[f"{s:g}m-in-{c:g}m-{k}" for s, c, k in PIXEL_CASES])
def test_pixel_sizes_in_uniform_cavity_are_exact(size, cavity_radius, kind):
    """P = pi A L dl to 1e-12 for a size x 0.7 size pixel, size = 1e-7 .. 10 m (zero variance).

    Derivation: in a closed cavity emitting L every ray returns L; cosine sampling has the constant
    weight A cos / (cos / pi) = pi A, so every sample is exactly pi A L dl and the reported error is ~0.
    Cases: a 100 nm pixel in a 1 m cavity (1e-7 relative: ray offsets must not depend on the pixel),
    the same pixel in a 0.5 um cavity (everything tiny), up to a 10 m pixel in a 50 m cavity; spheres
    (analytic, float64) and 12-triangle box meshes (Embree float32; a crack would let a ray escape and
    return 0). Validity: the pixel (at 0.1, -0.2, 0.05 times the radius, tilted) lies inside the cavity
    (asserted); emission is two-sided; max_depth = 1 (pure emitter).
    """
    L = 1.7
    centre = np.array([0.1, -0.2, 0.05]) * cavity_radius
    assert np.linalg.norm(centre) + 0.5 * np.hypot(size, 0.7 * size) < cavity_radius
    scene = _cavity(cavity_radius, L, kind)
    pixel = et.Pixel(size, 0.7 * size, transform=et.translate(*centre) @ TILT)
    reading = _observe(scene, pixel, 20000, seed=2)
    expected = np.pi * size * 0.7 * size * L * DL
    assert reading.power_W == pytest.approx(expected, rel=1e-12)
    assert reading.power_error_W <= 1e-12 * expected
    assert reading.radiance_W_m2_sr == pytest.approx(L * DL, rel=1e-12)
    assert reading.etendue_m2_sr == pytest.approx(np.pi * size * 0.7 * size, rel=1e-14)


# ----------------------------------------------------------------------------------------------------
# 3. The same scene at 1e-6 and 1e4 scale.

INSIDE = dict(fibre_radius=0.02, acceptance=0.3, sphere_radius=0.05, height=0.5, L=3.0)


def _scaled_point_source(s, seed=4):
    r, theta, R, h, L = (INSIDE[k] for k in ("fibre_radius", "acceptance", "sphere_radius", "height", "L"))
    scene = et.Scene()
    scene.add(et.Sphere(R * s), et.emitter(L), et.translate(0.0, 0.0, h * s))
    fibre = et.Fibre(r * s, theta, sampling="targeted", transform=UP)
    return _observe(scene, fibre, 12000, seed=seed)


@pytest.mark.parametrize("s", [1e-6, 1e4])
def test_scaled_scene_power_scales_as_s_squared(s):
    """P(s) = pi (s R)^2 L dl Omega_face = s^2 P(1); radiance P / G is scale invariant.

    Derivation: the sphere (radius R, centre at height h) lies inside the acceptance of every face
    point (asserted: atan(r / h) + asin(R / h) < theta_max, as in test_radiometry_fibre), so it acts
    as a point source of intensity pi R^2 L and P = pi R^2 L dl Omega_face, Omega_face = 2 pi
    (1 - h / sqrt(h^2 + r^2)), which is invariant under scaling every length by s; so P ~ s^2.
    Each scaled reading is checked against the closed form (|z| < 4), and against the s = 1 reading
    with the same seed: the same uniforms give the same rays scaled by s and weights scaled by s^2, so
    P(s) / s^2 must equal P(1) to rounding (1e-9; a ray flipping between hit and miss at the sphere's
    rim would move it by ~1e-4), and the radiance likewise. max_depth = 1 (pure emitter).
    """
    r, theta, R, h, L = (INSIDE[k] for k in ("fibre_radius", "acceptance", "sphere_radius", "height", "L"))
    assert np.arctan(r / h) + np.arcsin(R / h) < theta
    unit, scaled = _scaled_point_source(1.0), _scaled_point_source(s)
    expected = np.pi * (R * s) ** 2 * L * DL * an.disk_solid_angle(h * s, r * s)
    assert an.disk_solid_angle(h * s, r * s) == pytest.approx(an.disk_solid_angle(h, r), rel=1e-12)
    an.assert_single_z(scaled.power_W, scaled.power_error_W, expected)
    an.assert_single_z(unit.power_W, unit.power_error_W, expected / s**2)
    assert scaled.power_W / s**2 == pytest.approx(unit.power_W, rel=1e-9)
    assert scaled.power_error_W / s**2 == pytest.approx(unit.power_error_W, rel=1e-6)
    assert scaled.radiance_W_m2_sr == pytest.approx(unit.radiance_W_m2_sr, rel=1e-9)
    assert scaled.etendue_m2_sr == pytest.approx(s**2 * unit.etendue_m2_sr, rel=1e-13)
    assert scaled.truncated_paths == 0


# ----------------------------------------------------------------------------------------------------
# 4. Objects far from the origin.

FAR = np.array([1e4, -1e4, 5e3])


@pytest.mark.parametrize("shape", ["sphere", "mesh"])
def test_millimetre_source_far_from_origin(shape):
    """The same power for a 1 mm emitter + fibre at the origin and translated by (1e4, -1e4, 5e3) m.

    Geometry: a fibre (r = 0.2 mm, theta_max = 0.3) looking along +Z at an emitter of radius
    R = 1 mm centred 1 cm above it: the sphere lies inside the acceptance of every face point
    (asserted), so P = pi R^2 L dl Omega_face (test 3's derivation).
    Mesh: a 24 x 48 UV sphere with every vertex on the sphere of radius R (a convex polyhedron, normals
    outwards, asserted). It contains the concentric sphere of radius r_in (its smallest face-plane
    distance) and is contained in the sphere of radius R, so from every face point its silhouette
    contains r_in's cap and lies in R's cap; both caps lie in the acceptance, above the horizon; hence
    exactly pi r_in^2 L dl Omega_face <= P_mesh <= pi R^2 L dl Omega_face (a band of 0.85 % here,
    ~5 sigma wide), asserted within 4 sigma on either side.
    Far from the origin: analytic spheres are intersected relative to their centre and meshes in their
    recentred frame, so 1.5e4 m of translation costs ~1e-12 m of position; with the same seed the far
    reading must equal the one at the origin to 1e-9 relative, and match the closed form (|z| < 4).
    max_depth = 1 (pure emitter). Targeted sampling (light sampling of the emitter's bounding sphere).
    """
    R, r, h, theta, L = 1e-3, 2e-4, 1e-2, 0.3, 3.0
    assert np.arctan(r / h) + np.arcsin(R / h) < theta
    if shape == "mesh":
        v, t = an.uv_sphere(R)
        n = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
        n /= np.linalg.norm(n, axis=1)[:, None]
        assert np.all(np.einsum("ij,ij->i", n, v[t].mean(axis=1)) > 0)
        r_in = float(np.min(np.einsum("ij,ij->i", n, v[t[:, 0]])))
        assert 0.99 * R < r_in < R
    readings = []
    for offset in (np.zeros(3), FAR):
        scene = et.Scene()
        body = et.Sphere(R) if shape == "sphere" else et.TriangleMesh(v, t)
        scene.add(body, et.emitter(L), et.translate(*(offset + (0.0, 0.0, h))))
        fibre = et.Fibre(r, theta, sampling="targeted", transform=et.translate(*offset) @ UP)
        reading = _observe(scene, fibre, 40000, seed=5)
        assert reading.truncated_paths == 0
        readings.append(reading)
    near, far = readings
    assert far.power_W == pytest.approx(near.power_W, rel=1e-9)
    assert far.power_error_W == pytest.approx(near.power_error_W, rel=1e-6)
    omega = an.disk_solid_angle(h, r)
    outer = np.pi * R**2 * L * DL * omega
    if shape == "sphere":
        an.assert_single_z(far.power_W, far.power_error_W, outer)
    else:
        inner = np.pi * r_in**2 * L * DL * omega
        assert outer - inner > 4 * far.power_error_W  # the band is resolved
        assert inner - 4 * far.power_error_W < far.power_W < outer + 4 * far.power_error_W


BOUNCE_CASES = [(1e-3, (1e4, -1e4, 5e3)), (1e-3, (1e6, 0.0, 0.0)), (1e-6, (0.0, 0.0, 0.0)), (1e-6, (1.0, 2.0, -3.0)),
                (1e3, (0.0, 0.0, 0.0))]


@pytest.mark.parametrize("shape", ["sphere", "mesh"])
@pytest.mark.parametrize("radius, offset", BOUNCE_CASES, ids=[f"R{r:g}-at-{max(np.abs(o)):g}" for r, o in BOUNCE_CASES])
def test_bounces_inside_tiny_huge_and_distant_cavities(radius, offset, shape):
    """Radiance = 5 L dl exactly after 5 vertices in a white (rho = 1), emitting cavity at any scale and place.

    Geometry: a closed sphere (analytic, or the 24 x 48 UV mesh) of radius 1e-6 .. 1e3 m, centred up to
    1e6 m from the origin, emitting L on both sides with Lambertian reflectance 1 and excluded from
    light sampling (target=False); a cosine pixel of 1 % of the radius inside it.
    Derivation: every vertex of every path adds L with throughput 1 (rho = 1, no next-event
    estimation, and roulette survival q = throughput = 1), and every path is cut at max_depth = 5, so
    each sample is exactly 5 pi A L dl: radiance 5 L dl with zero variance (1e-12), and all N paths are
    truncated. A bounce that escaped through the wall (offset too small relative to the distance from
    the origin) or re-hit its own surface (offset too large for the object's size) would end a path
    early and break the count.
    """
    L = 1.0
    scene = et.Scene()
    body = et.Sphere(radius) if shape == "sphere" else et.TriangleMesh(*an.uv_sphere(radius))
    scene.add(body, et.emitter(L, two_sided=True, bsdf=et.Lambertian(1.0)), et.translate(*offset), target=False)
    pose = et.translate(*(np.asarray(offset) + 0.2 * radius)) @ et.rotate_x(0.7)
    pixel = et.Pixel(0.01 * radius, 0.01 * radius, transform=pose)
    reading = _observe(scene, pixel, 20000, seed=1, max_depth=5)
    assert reading.radiance_W_m2_sr == pytest.approx(5.0 * L * DL, rel=1e-12)
    assert reading.radiance_error_W_m2_sr <= 1e-12 * 5.0 * L * DL
    assert reading.truncated_paths == 20000


# ----------------------------------------------------------------------------------------------------
# 5. Grazing incidence to 1e-6 rad.

ELEVATIONS = [1e-6, 1e-3, 0.3, np.pi / 2]


@pytest.mark.parametrize("sampling", ["cosine", "targeted"])
@pytest.mark.parametrize("elevation", ELEVATIONS, ids=[f"{e:.0e}" for e in ELEVATIONS])
def test_distant_light_at_grazing_elevation(elevation, sampling):
    """P = A E_sun sin(elevation) dl exactly, for a delta sun at elevation 1e-6 .. pi/2 rad (zero variance).

    Derivation: a delta distant light of irradiance E (on a surface facing it) delivers E cos(theta_i)
    to a surface whose normal makes theta_i with the direction to the light; here the normal is +z and
    the light is at elevation e in the x-z plane, so cos(theta_i) = sin(e). Apertures add A E cos to
    every sample, so the estimate is exact (error ~0) for any aperture sampling. The light direction is
    built from (cos e, 0, sin e) (no 1 - x cancellation), and the normal has no x component, so the
    engine's cosine must equal sin(e) to ~1e-16 relative: 1e-12 asserted (a cosine computed as
    cos(fl(pi/2 - e)) is off by ~3e-11 at 1e-6 rad). max_depth = 1: no surface in the scene.
    """
    E = 5.0
    scene = et.Scene(lights=[et.DistantLight(E, (-np.cos(elevation), 0.0, -np.sin(elevation)))])
    pixel = et.Pixel(0.01, 0.02, sampling=sampling, transform=UP)
    reading = _observe(scene, pixel, 5000, seed=1)
    expected = pixel.area * E * np.sin(elevation) * DL
    assert reading.power_W == pytest.approx(expected, rel=1e-12)
    assert reading.power_error_W <= 1e-12 * expected


def test_distant_light_just_below_horizon_and_tilted_pixel():
    """P = 0 exactly for a sun 1e-6 rad below the horizon; P = A E cos(pi/2 - e) for a pixel tilted to grazing.

    (i) A delta sun at elevation -1e-6 rad is behind the pixel's plane: cos(theta_i) < 0, nothing
    delivered, exactly 0 with error 0.
    (ii) The sun straight overhead (direction -z) and the pixel's normal tilted by pi/2 - e from it
    (UP @ rotate_y(pi/2 - e), e = 1e-6): the incidence cosine is the z component of the rotated normal,
    i.e. cos(fl(pi/2 - e)) as numpy computes it for the rotation matrix (fl(pi/2 - e) carries the
    6e-17 representation error of pi/2, 6e-11 relative to e, which is the input's, not the engine's).
    1e-12 relative, zero variance.
    (iii) A fibre with acceptance pi/2 receives the sun at elevation 1e-6 (A E sin(e), 1e-12); one
    with acceptance pi/2 - 2e-6 must not (the sun lies 1e-6 rad outside its cone): exactly 0.
    """
    E, e = 5.0, 1e-6
    below = et.Scene(lights=[et.DistantLight(E, (-np.cos(e), 0.0, np.sin(e)))])
    reading = _observe(below, et.Pixel(0.01, 0.02, transform=UP), 2000, seed=1)
    assert reading.power_W == 0.0 and reading.power_error_W is None  # no non-zero sample: error unknown
    overhead = et.Scene(lights=[et.DistantLight(E, (0.0, 0.0, -1.0))])
    pixel = et.Pixel(0.01, 0.02, transform=UP @ et.rotate_y(np.pi / 2 - e))
    reading = _observe(overhead, pixel, 2000, seed=1)
    expected = pixel.area * E * np.cos(np.pi / 2 - e) * DL
    assert reading.power_W == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(pixel.area * E * e * DL, rel=1e-9)
    grazing = et.Scene(lights=[et.DistantLight(E, (-np.cos(e), 0.0, -np.sin(e)))])
    wide = _observe(grazing, et.Fibre(0.01, np.pi / 2, transform=UP), 2000, seed=1)
    assert wide.power_W == pytest.approx(np.pi * 0.01**2 * E * np.sin(e) * DL, rel=1e-12)
    narrow = _observe(grazing, et.Fibre(0.01, np.pi / 2 - 2e-6, transform=UP), 2000, seed=1)
    assert narrow.power_W == 0.0 and narrow.power_error_W is None  # no non-zero sample: error unknown


# ----------------------------------------------------------------------------------------------------
# 6. A point-like source (angular radius 1e-5 rad) reached by light sampling.


def test_point_like_sphere_by_light_sampling():
    """P = pi R^2 L dl Omega_face for a sphere of angular radius R / d = 1e-5 rad, targeted fibre.

    Derivation: test 3 (the sphere lies inside the acceptance of every face point, asserted).
    Estimator: the targeted mixture picks the light with probability c = 0.9 (1 - (Omega_s / 2 pi)^2)
    = 0.9 (the sphere's cone is tiny) and the fibre's cone otherwise. A light sample hits the sphere
    with weight A cos / (c p_light + (1 - c) p_own) ~ A Omega_s / c (cos = 1 - O(1e-6)); a cone sample
    hits it with probability Omega_s / Omega_acc = 1e-8, i.e. practically never. So the per-sample
    value is P / c with probability c and 0 otherwise: the relative standard error is
    sqrt((1 - c) / c / N) = 1 / (3 sqrt(N)), 3.3e-3 at N = 1e4 and 7.5e-4 at N = 2e5. Asserted: the
    reported relative error within 10 % of that (the binomial spread of the error estimate is ~1 %),
    below 1e-3 at 2e5 samples, and |z| < 4 for both. The cone strategy alone at N = 1e4 expects
    1e-4 hits: it reads 0 (or, with a hit, an error of order 100 %), never 1e-2.
    max_depth = 1 (pure emitter).
    """
    R, d, r, theta, L = 1e-5, 1.0, 1e-3, 0.1, 3.0
    assert np.arctan(r / d) + np.arcsin(R / d) < theta
    scene = et.Scene()
    scene.add(et.Sphere(R), et.emitter(L), et.translate(0.0, 0.0, d))
    expected = np.pi * R**2 * L * DL * an.disk_solid_angle(d, r)
    fibre = et.Fibre(r, theta, sampling="targeted", transform=UP)
    for n in (10_000, 200_000):
        reading = _observe(scene, fibre, n, seed=6)
        an.assert_single_z(reading.power_W, reading.power_error_W, expected)
        assert reading.rel_error == pytest.approx(1.0 / (3.0 * np.sqrt(n)), rel=0.1)
    assert reading.rel_error < 1e-3
    cone = _observe(scene, et.Fibre(r, theta, sampling="cone", transform=UP), 10_000, seed=6)
    assert cone.power_W == 0.0 or cone.rel_error > 0.3


# ----------------------------------------------------------------------------------------------------
# 8. Coincident and touching surfaces.


@pytest.mark.parametrize("order", ["emitter first", "absorber first"])
def test_coincident_emitter_and_absorber(order):
    """Two exactly coincident rectangles (an emitter and an absorber): the primitive added first wins.

    What the engine does: both rectangles (same shape, same transform) give bit-identical hit distances;
    the closest-hit loop keeps a hit only when strictly closer, so the first primitive in the scene
    wins every tie. Emitter first: the reading equals the emitter-only scene's reading with the same
    seed bit for bit, which matches the parallel-rectangle closed form (analytic.
    parallel_rectangle_pixel_power; |z| < 4). Absorber first: exactly 0.
    Geometry: a 0.5 x 0.4 m rectangle 0.3 m above a 5 cm pixel, facing it (rotate_x(pi): normal -z,
    one-sided emission downwards). max_depth = 1 (pure emitter / absorber).
    """
    emitter = (et.Rectangle(0.5, 0.4), et.emitter(1.0), et.translate(0.0, 0.0, 0.3) @ et.rotate_x(np.pi))
    absorber = (et.Rectangle(0.5, 0.4), et.absorber(), et.translate(0.0, 0.0, 0.3) @ et.rotate_x(np.pi))
    scene = et.Scene()
    for item in ([emitter, absorber] if order == "emitter first" else [absorber, emitter]):
        scene.add(*item)
    alone = et.Scene()
    alone.add(*emitter)
    pixel = et.Pixel(0.05, 0.05, transform=UP)
    reading = _observe(scene, pixel, 20000, seed=3)
    reference = _observe(alone, pixel, 20000, seed=3)
    expected, _ = an.parallel_rectangle_pixel_power(1.0, 0.25, 0.2, 0.3, 0.025, 0.025, DL)
    an.assert_single_z(reference.power_W, reference.power_error_W, expected)
    if order == "emitter first":
        assert reading.power_W == reference.power_W
    else:
        assert reading.power_W == 0.0 and reading.power_error_W is None  # no non-zero sample: error unknown


def test_touching_half_boxes_do_not_leak():
    """A closed 1 m box made of two touching half-boxes (meshes sharing the face z = 0): no light crosses.

    Geometry: two 1 x 1 x 0.5 m box meshes stacked at z = -0.25 and z = +0.25 (their faces at z = 0
    coincide), Lambertian walls rho = 0.9; an emitting sphere inside the lower half and a large
    two-sided emitting sphere around everything. A pixel in the upper half must read exactly 0: every
    path (camera rays, BSDF-sampled bounces, next-event rays aimed at both emitters) stays in the
    upper half, whose walls emit nothing. Light leaking through the shared face, the shared edges or a
    self-intersection after a bounce's offset would give a non-zero reading. max_depth = 50
    (truncation only drops paths; the answer 0 is exact for any depth); asserts that next-event and
    diffuse bounces did run. Control: a pixel in the lower half, facing the emitter, reads > 0.
    """
    scene = et.Scene()
    scene.add(et.TriangleMesh.box((1.0, 1.0, 0.5)), et.lambertian(0.9), et.translate(0.0, 0.0, -0.25))
    scene.add(et.TriangleMesh.box((1.0, 1.0, 0.5)), et.lambertian(0.9), et.translate(0.0, 0.0, 0.25))
    scene.add(et.Sphere(0.05), et.emitter(1.0), et.translate(0.1, 0.0, -0.25))
    scene.add(et.Sphere(5.0), et.emitter(1.0, two_sided=True))
    upper = et.Pixel(0.1, 0.1, transform=et.translate(0.0, 0.1, 0.25) @ et.rotate_x(0.3))
    reading = _observe(scene, upper, 30000, seed=3, max_depth=50)
    assert reading.power_W == 0.0 and reading.power_error_W is None  # no non-zero sample: error unknown
    assert reading.counters["light_rays"] > 10000 and reading.counters["lambert"] > 100000
    lower = et.Pixel(0.1, 0.1, transform=et.translate(-0.2, 0.1, -0.25) @ et.rotate_y(-np.pi / 2))
    assert _observe(scene, lower, 5000, seed=3, max_depth=50).power_W > 0


# ----------------------------------------------------------------------------------------------------
# 9. Thin shells.


@pytest.mark.parametrize("inside", ["emitter", "pixel"])
def test_thin_shell_does_not_leak(inside):
    """A closed double wall 1e-6 m thick (two nested box meshes, 1 m and 1 - 2e-6 m): nothing crosses it.

    Geometry: Lambertian walls (rho = 0.5) on both boxes; in one case an emitting sphere inside the
    inner box and a pixel outside looking at the box; in the other a pixel inside the inner box and an
    emitting sphere outside (2 m away). The pixel must read exactly 0: the double wall is closed, so no
    camera ray, bounce or next-event ray may pass it. The wall is 1e-6 of the box size, ~17 float32
    ulps at 0.5 m, and the bounce offset (16 float32 ulps of the hit point) must neither cross it nor
    let a ray slip between its two surfaces. max_depth = 50; asserts the bounces (and, with the
    emitter outside, next-event rays) ran. Control: without the shell the pixel reads > 0.
    """
    def scene_with(shell):
        scene = et.Scene()
        if shell:
            scene.add(et.TriangleMesh.box((1.0, 1.0, 1.0)), et.lambertian(0.5))
            scene.add(et.TriangleMesh.box((1.0 - 2e-6,) * 3), et.lambertian(0.5))
        centre = (0.0, 0.0, 0.0) if inside == "emitter" else (2.0, 0.3, 0.2)
        scene.add(et.Sphere(0.1 if inside == "emitter" else 0.3), et.emitter(1.0), et.translate(*centre))
        return scene

    if inside == "emitter":
        pixel = et.Pixel(0.1, 0.1, transform=et.look_at((0.7, 0.3, 0.8), (0.0, 0.0, 0.0)))
    else:
        pixel = et.Pixel(0.1, 0.1, transform=et.translate(-0.2, 0.1, 0.3) @ et.rotate_y(-np.pi / 2))
    reading = _observe(scene_with(True), pixel, 30000, seed=3, max_depth=50)
    assert reading.power_W == 0.0 and reading.power_error_W is None  # no non-zero sample: error unknown
    assert reading.counters["lambert"] > 10000
    if inside == "pixel":
        assert reading.counters["light_rays"] > 1000
    assert _observe(scene_with(False), pixel, 5000, seed=3).power_W > 0


# ----------------------------------------------------------------------------------------------------
# 10. A 1e6-triangle mesh with slivers and zero-area triangles.


def _sliver_square(side, n, eps=1e-6, n_zero=200):
    """A side x side square in z = 0 tessellated into ~2.5 n^2 triangles facing -z.

    Half the cells (a checkerboard) are split into 2 triangles, the other half into 3 around a point e
    on the cell's lower edge at a distance eps * w from its corner (w = side / n): the triangle
    (a, d, e) is a sliver of aspect ratio eps. The T-junctions lie on straight axis-aligned edges, so
    the tiling has no cracks. Appended: n_zero triangles with a repeated vertex and n_zero with three
    collinear vertices (zero area). Returns vertices, triangles, the number of slivers, the number of
    zero-area triangles.
    """
    xs = np.linspace(-0.5 * side, 0.5 * side, n + 1)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    grid = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)
    i, j = (k.ravel() for k in np.meshgrid(np.arange(n), np.arange(n), indexing="ij"))
    a, b, c, d = i * (n + 1) + j, (i + 1) * (n + 1) + j, (i + 1) * (n + 1) + j + 1, i * (n + 1) + j + 1
    sliver = (i + j) % 2 == 0
    e = len(grid) + np.arange(sliver.sum())
    vertices = np.vstack([grid, grid[a[sliver]] + (eps * side / n, 0.0, 0.0)])
    p = ~sliver
    tris = [np.stack(t, axis=1) for t in (
        (a[p], c[p], b[p]), (a[p], d[p], c[p]),
        (a[sliver], d[sliver], e), (e, d[sliver], c[sliver]), (e, c[sliver], b[sliver]),
        (a[:n_zero], a[:n_zero], b[:n_zero]), (a[sliver][:n_zero], e[:n_zero], b[sliver][:n_zero]))]
    return vertices, np.concatenate(tris), int(sliver.sum()), 2 * n_zero


def test_million_triangle_square_with_slivers():
    """P = dl int_pixel E_rect dA for an emitting square of 1e6 triangles incl. slivers and zero-area ones.

    Geometry: a 0.2 m square (633 x 633 cells, 1,001,722 triangles: 200,345 slivers of aspect 1e-6 and
    400 of zero area) 5 cm above a 2 cm pixel, parallel and centred, emitting L = 2 downwards
    (one-sided; every non-degenerate triangle's normal is asserted to be -z). The tiling covers the
    square exactly (total area asserted to 1e-12), so the irradiance is the parallel-rectangle closed
    form (analytic.parallel_rectangle_irradiance), integrated over the pixel by dblquad.
    Asserts: it builds; ``degenerate_triangles`` counts exactly the 400 zero-area ones (the slivers,
    of double area ~8e-14 m^2, are kept); the reading matches with |z| < 4 (cosine sampling, 2e5
    samples). A crack at a sliver or T-junction would let rays through and bias the reading low.
    max_depth = 1 (pure emitter).
    """
    side, n, h, half, L = 0.2, 633, 0.05, 0.01, 2.0
    vertices, triangles, n_slivers, n_zero = _sliver_square(side, n)
    assert len(triangles) >= 1_000_000
    v0, v1, v2 = (vertices[triangles[:, k]] for k in range(3))
    cross = np.cross(v1 - v0, v2 - v0)
    assert np.all(cross[:-n_zero, 2] < 0) and np.all(cross[-n_zero:] == 0)
    assert 0.5 * np.abs(cross[:, 2]).sum() == pytest.approx(side * side, rel=1e-12)
    mesh = et.TriangleMesh(vertices, triangles)
    assert mesh.degenerate_triangles == n_zero
    assert len(mesh.triangles) == len(triangles) - n_zero and n_slivers > 200_000
    assert mesh.area == pytest.approx(side * side, rel=1e-12)
    scene = et.Scene()
    scene.add(mesh, et.emitter(L), et.translate(0.0, 0.0, h))
    reading = _observe(scene, et.Pixel(2 * half, 2 * half, transform=UP), 200_000, seed=1)
    expected, quad_err = an.parallel_rectangle_pixel_power(L, 0.5 * side, 0.5 * side, h, half, half, DL)
    assert quad_err < 1e-3 * reading.power_error_W
    an.assert_single_z(reading.power_W, reading.power_error_W, expected)


# ----------------------------------------------------------------------------------------------------
# 11. Radiances from 1e-30 to 1e30, and overflow.


@pytest.mark.parametrize("L", [1e-30, 1e30])
def test_extreme_radiance_in_cavity(L):
    """Radiance = L dl exactly for cavity radiances of 1e-30 and 1e30 W/m^2/sr/nm; no NaN or Inf anywhere.

    Zero variance: a cosine pixel in a closed cavity emitting L reads pi A L dl to 1e-12 (see test 2).
    Uniform hemisphere sampling (weight 2 pi A cos, not constant) must give a finite, positive error
    and |z| < 4: its squared deviations (~(1e30 x 1e-2)^2 = 1e56, ~1e-64 at 1e-30) are well inside
    float64 range, so the error is still meaningful. max_depth = 1 (pure emitter).
    """
    scene = _cavity(1.0, L)
    pose = et.translate(0.3, -0.2, 0.1) @ TILT
    cosine = _observe(scene, et.Pixel(0.1, 0.07, transform=pose), 10000, seed=2)
    expected = np.pi * 0.1 * 0.07 * L * DL
    assert cosine.power_W == pytest.approx(expected, rel=1e-12)
    assert cosine.radiance_W_m2_sr == pytest.approx(L * DL, rel=1e-12)
    assert 0.0 <= cosine.power_error_W <= 1e-12 * expected
    uniform = _observe(scene, et.Pixel(0.1, 0.07, sampling="uniform", transform=pose), 10000, seed=2)
    assert np.isfinite(uniform.power_error_W) and uniform.power_error_W > 0
    an.assert_single_z(uniform.power_W, uniform.power_error_W, expected)
    for value in (cosine.power_W, cosine.power_error_W, cosine.radiance_W_m2_sr, uniform.radiance_error_W_m2_sr,
                  *np.asarray(uniform.spectral_power_W_nm), *np.asarray(uniform.spectral_power_error_W_nm)):
        assert np.isfinite(value)


def test_radiance_overflow_raises():
    """A per-sample value beyond float64 range raises FloatingPointError naming the overflow.

    A 1 m^2 cosine pixel in a cavity of radiance 1e308 has per-sample spectral power pi A L = 3.1e308,
    beyond the float64 maximum 1.8e308: the engine must raise (not return inf).
    """
    scene = _cavity(1.0, 1e308)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        with pytest.raises(FloatingPointError, match="overflow"):
            _observe(scene, et.Pixel(1.0, 1.0), 100, seed=2)


# ----------------------------------------------------------------------------------------------------
# 12. Deep specular chains between two parallel mirrors.

RHO = 0.99


@pytest.mark.parametrize("optical_depth", [1e-8, 1e-3, 1.0, 30.0, 300.0, 1e3])
def test_absorbing_slab_transmits_exp_minus_sigma_l(optical_depth):
    """Optical depths from 1e-8 to 1e3: an absorbing slab (sigma, thickness l = 0.5 m, 40 m wide box
    mesh, index-matched boundaries) between an emitter and a fibre looking along its normal transmits
    exp(-sigma l).

    An emitter (L = 1, facing up) lies below the slab; the fibre's 1e-4 rad acceptance changes the path
    length by a factor 1 + O(1e-8). Transmittance is applied in closed form (no sampling), and the
    spawn offsets at the boundaries are added back to the medium's path length, so every sample is
    exact: the reading matches exp(-tau) to 1e-6 relative for tau from 1e-8 to 300 (a path-length
    error of 1e-8 relative would show at tau = 300 as 3e-6). At tau = 1e3 the true value 5e-435 is below the
    float64 range and the reading is exactly 0 (never NaN). (Per-sample powers below ~1e-300 W, e.g.
    tau = 700 with this fibre's 1e-17 m^2 sr etendue, are float64 subnormals and lose digits.)
    """
    thickness = 0.5
    scene = et.Scene()
    scene.add(et.TriangleMesh.box((40.0, 40.0, thickness)),
              et.Material(interior=Medium(absorption=optical_depth / thickness)),
              et.translate(0.0, 0.0, -0.5 * thickness))
    scene.add(et.Rectangle(80.0, 80.0), et.emitter(1.0), et.translate(0.0, 0.0, -2.0))
    fibre = et.Fibre(1e-5, 1e-4, transform=et.translate(0.0, 0.0, 1.0))
    reading = _observe(scene, fibre, 500, seed=0, max_depth=1000)
    value = reading.radiance_W_m2_sr / DL
    assert np.isfinite(value)
    assert value == pytest.approx(np.exp(-optical_depth), rel=1e-6, abs=0.0)
    assert "participating media" in reading.effects
    assert reading.counters["boundary_crossings"] >= 1000


def _mirror_pair():
    """Two 4 x 4 m mirrors (rho = 0.99) at z = 0 (facing +z) and z = 1 (facing -z), each emitting L = 1
    on its front face; a fibre (r = 1 mm, theta_max = 1e-4) at z = 0.5 looking down (-z)."""
    scene = et.Scene()
    scene.add(et.Rectangle(4.0, 4.0), et.emitter(1.0, bsdf=et.Mirror(RHO)))
    scene.add(et.Rectangle(4.0, 4.0), et.emitter(1.0, bsdf=et.Mirror(RHO)), et.translate(0.0, 0.0, 1.0)
              @ et.rotate_x(np.pi))
    return scene, et.Fibre(1e-3, 1e-4, transform=et.translate(0.0, 0.0, 0.5))


@pytest.mark.parametrize("depth, samples", [(3, 5000), (20, 20000), (1000, 20000)])
def test_deep_specular_chain_between_parallel_mirrors(depth, samples):
    """P = G L dl sum_{k < D} rho^k = G L dl (1 - rho^D) / (1 - rho), truncated paths ~ N rho^(D - 1).

    Derivation: every fibre ray bounces between the two mirrors; each vertex k (k = 0, 1, ...) is a
    mirror hit that emits L towards the ray, reached with throughput rho^k (weight 1: emission seen
    directly or after a mirror is not MIS-weighted). The path is cut at max_depth D after D vertices,
    so the expected radiance is L sum_{k<D} rho^k. Russian roulette (from depth 3, survival
    q = throughput) keeps this unbiased; a path reaches its D-th vertex with probability
    rho^3 rho^(D - 4) = rho^(D - 1) (D >= 4; 1 for D <= 3), where it is counted as truncated, so
    truncated_paths is Binomial(N, rho^(D - 1)) (asserted within 4 sigma).
    D = 3: no roulette yet, every path has exactly 3 vertices, all are truncated, and the estimate is
    zero-variance up to the cone weight's cos spread (tan^2(theta_max / 2) = 2.5e-9): 1e-8.
    D = 20: |z| < 4 and ~83 % truncated. D = 1000: the truncated fraction rho^999 = 4e-5 is tiny
    (asserted < 1e-3) and the value (|z| < 4, ~0.7 %) matches L (1 - rho^1000) / (1 - rho) ~ 100 L.
    Validity: a ray within 1e-4 rad of the normal drifts at most 1e-4 x 1000 m = 0.1 m sideways in
    1000 vertices, well inside the 2 m half-width of the mirrors, so no ray escapes before D.
    """
    scene, fibre = _mirror_pair()
    assert 1e-3 + (0.5 + depth) * np.tan(1e-4) < 2.0
    reading = _observe(scene, fibre, samples, seed=7, max_depth=depth)
    expected = fibre.etendue * DL * (1.0 - RHO**depth) / (1.0 - RHO)
    p = RHO ** (depth - 1) if depth >= 4 else 1.0
    assert abs(reading.truncated_paths - samples * p) <= 4.0 * np.sqrt(samples * p * (1.0 - p)) + 1e-9
    assert "specular reflection" in reading.effects
    if depth <= 3:
        assert reading.truncated_paths == samples
        assert reading.power_W == pytest.approx(expected, rel=1e-8)
    else:
        an.assert_single_z(reading.power_W, reading.power_error_W, expected)
    if depth == 1000:
        assert reading.truncated_paths < 1e-3 * samples


# ----------------------------------------------------------------------------------------------------
# Invalid inputs: no NaN or Inf gets in, and the error says why.


@pytest.mark.parametrize("make, error, match", [
    (lambda: et.translate(np.nan, 0.0, 0.0), ValueError, "finite"),
    (lambda: et.Transform(np.diag([np.inf, 1.0, 1.0, 1.0])), ValueError, "finite"),
    (lambda: et.TriangleMesh([[0, 0, 0], [1, 0, 0], [0, np.nan, 0]], [[0, 1, 2]]), DegenerateMeshError, "NaN"),
    (lambda: et.TriangleMesh([[0, 0, 0], [1, 0, 0], [0, np.inf, 0]], [[0, 1, 2]]), DegenerateMeshError,
     "infinite"),
    (lambda: et.emitter(np.inf), ValueError, "emission must be finite"),
    (lambda: et.DistantLight(1.0, (0.0, np.nan, -1.0)), ValueError, "direction must be a finite"),
    (lambda: et.DistantLight(1.0, (0.0, 0.0, -1.0), angular_radius=np.nan), ValueError, "angular_radius"),
    (lambda: et.PointLight(np.nan), ValueError, "intensity must be finite"),
    (lambda: et.Scene(background=np.inf), ValueError, "background must be finite"),
    (lambda: et.TabulatedSpectrum([400.0, 500.0], [1.0, np.nan]), ValueError, "finite"),
    (lambda: et.Fibre(np.nan, 0.1), ValueError, "radius must be finite"),
    (lambda: et.Pixel(1e-3, np.inf), ValueError, "height must be finite"),
], ids=["nan-translate", "inf-matrix", "nan-vertex", "inf-vertex", "inf-emission", "nan-sun-direction",
        "nan-sun-radius", "nan-intensity", "inf-background", "nan-spectrum", "nan-fibre", "inf-pixel"])
def test_non_finite_inputs_are_refused(make, error, match):
    """Every NaN / Inf input is refused at construction with an error naming the offending input."""
    with pytest.raises(error, match=match):
        make()


@pytest.mark.parametrize("radiance", [1e-300, 1e-160, 1e154, 1e300])
def test_error_bars_are_scale_invariant_from_1e_minus_300_to_1e300(radiance):
    """The estimator is linear in the radiance: with the same seed, a cavity of radiance L read with
    uniform-hemisphere sampling (not zero-variance) gives the same relative value and relative error
    as L = 1 to 1e-12. Squared deviations of values near 1e+-154 and beyond would overflow or
    underflow without the accumulators' power-of-two scaling (errors NaN or silently 0)."""
    def read(L):
        scene = et.Scene()
        scene.add(et.Sphere(1.0), et.emitter(L, two_sided=True))
        return et.observe(scene, et.Pixel(0.1, 0.07, sampling="uniform"), 10_000, band=et.Band(400, 500, 1),
                          seed=3, threads=2)

    unit, scaled = read(1.0), read(radiance)
    assert scaled.power_W / radiance == pytest.approx(unit.power_W, rel=1e-12)
    assert scaled.rel_error == pytest.approx(unit.rel_error, rel=1e-12) and unit.rel_error > 0


def test_overflow_of_the_band_total_raises():
    """Spectral radiance 1e306 per nm is finite per bin, but its band total overflows float64: the
    session raises FloatingPointError naming the overflow instead of returning inf or NaN."""
    scene = et.Scene()
    scene.add(et.Sphere(1.0), et.emitter(et.TabulatedSpectrum([380.0, 780.0], [1e306, 1e306]), two_sided=True))
    with pytest.raises(FloatingPointError, match="overflow"):
        et.observe(scene, et.Pixel(1.0, 1.0), 1000)


def test_misleading_inputs_get_the_right_message():
    """A NaN look_at position is named as such, and a mesh whose areas overflow says so."""
    with pytest.raises(ValueError, match="position must be a finite"):
        et.look_at((0.0, 0.0, np.nan), (0.0, 0.0, 0.0))
    with pytest.raises(DegenerateMeshError, match="too large"):
        et.TriangleMesh([[0, 0, 0], [1e300, 0, 0], [0, 1e300, 0]], [[0, 1, 2]])
