"""Radiometric validation of the Pixel observer against closed forms (analytic.py).

The pixel sits in the plane z = 0 centred on the origin and looks along +Z (``rotate_x(pi)`` maps its
local -Z onto +Z), so its normal is +z and its horizon is the plane z = 0 for every point of its face.
Emitters are pure emitters (no BSDF): every path ends at its first hit, ``max_depth=1`` is exact and
the tests assert ``truncated_paths == 0``, except the mirror test (see there).
"""

import numpy as np
import pytest
from scipy import integrate

import analytic as an
from etendue import engine as et

BAND = et.Band(400.0, 500.0, 1)
DL = BAND.max_nm - BAND.min_nm
UP = et.rotate_x(np.pi)
SAMPLINGS = ("uniform", "cosine", "targeted")


def _observe(scene, pixel, samples, seed, max_depth=1):
    reading = et.observe(scene, pixel, samples, band=BAND, seed=seed, threads=2, max_depth=max_depth)
    assert reading.status == "complete"
    assert reading.etendue_m2_sr == pytest.approx(np.pi * pixel.width * pixel.height, rel=1e-14)
    assert reading.radiance_W_m2_sr == pytest.approx(reading.power_W / reading.etendue_m2_sr, rel=1e-12)
    return reading


# ----------------------------------------------------------------------------------------------------
# 2. A sphere wholly above the horizon of every point of the pixel: a point source of intensity pi R^2 L.

SPHERE = dict(half=0.1, radius=0.3, height=1.0, L=1.5)


@pytest.mark.parametrize("sampling, samples", [("uniform", 160000), ("cosine", 160000), ("targeted", 16000)])
def test_sphere_in_view_of_pixel(sampling, samples):
    """P = pi R_s^2 L dl Omega_pixel, Omega_pixel = 4 arctan(a b / (h sqrt(h^2 + a^2 + b^2))).

    Derivation: a surface element that sees the whole sphere above its horizon, at distance d from the
    centre and with the centre at angle theta from its normal, receives E = L pi sin^2(alpha) cos(theta)
    with sin alpha = R_s / d (projected solid angle of a cap wholly above the horizon; see
    analytic.cap_projected_solid_angle), i.e. E = I cos(theta) / d^2 with I = pi R_s^2 L: exactly a
    point source at the centre. Integrating over the 2a x 2b pixel gives I times the pixel's solid
    angle seen from the centre (the on-axis rectangle formula, checked against a quadrature here).
    Validity (exact for the whole finite pixel): the sphere lies entirely above the pixel's plane
    (h > R_s), so every point of the pixel sees all of it above its horizon, unoccluded.
    max_depth = 1 (pure emitter). Error bars: z^2 over 30 seeds.
    """
    a, R, h, L = SPHERE["half"], SPHERE["radius"], SPHERE["height"], SPHERE["L"]
    assert h > R
    omega = an.rectangle_solid_angle(h, a, a)
    assert omega == pytest.approx(an.rectangle_solid_angle_quadrature(h, a, a), rel=1e-11)
    expected = np.pi * R**2 * L * DL * omega
    scene = et.Scene()
    scene.add(et.Sphere(R), et.emitter(L), et.translate(0.0, 0.0, h))
    pixel = et.Pixel(2 * a, 2 * a, sampling=sampling, transform=UP)

    def run(seed):
        reading = _observe(scene, pixel, samples, seed)
        assert reading.truncated_paths == 0
        return reading.power_W, reading.power_error_W

    z2, pooled = an.assert_z2_over_seeds(run, expected)
    print(f"sphere in view of pixel ({sampling}): mean z^2 = {z2:.3f}, pooled z = {pooled:+.2f}")


@pytest.mark.parametrize("sampling, samples", [("cosine", 400000), ("targeted", 80000)])
def test_small_sphere_in_front_of_large_sphere(sampling, samples):
    """P = dl [pi R_b^2 L_b Omega_b + pi R_s^2 (L_s - L_b) Omega_s] for a small sphere hiding part of a big one.

    Derivation: from each pixel point the small sphere's cap lies wholly inside the big sphere's cap, so
    the radiance is L_s inside the small cap and L_b in the rest of the big cap: E = L_b P_b +
    (L_s - L_b) P_s with P the projected solid angles of the two caps (both wholly above the horizon),
    i.e. two point sources at the centres of intensities pi R_b^2 L_b and pi R_s^2 (L_s - L_b); the
    pixel integral gives the on-axis rectangle solid angles Omega_b, Omega_s from each centre.
    Validity (whole pixel): for a face point at offset p the caps' axes differ by
    atan(|p| / h_s) - atan(|p| / h_b), largest at the corners; the small cap's half-angle is at most
    asin(R_s / h_s) and the big one's at least asin(R_b / sqrt(h_b^2 + 2 a^2)); the test asserts
    max offset + max small half-angle < min big half-angle, and that the spheres are disjoint.
    Targeted sampling picks either cone, and its pdf must be the sum over both cones (a direction in
    the small cone is also in the big one); the darker front sphere also checks occlusion.
    max_depth = 1 (pure emitters). Single run, |z| < 4.
    """
    a, Rb, hb, Lb, Rs, hs, Ls = 0.05, 0.3, 1.0, 1.0, 0.05, 0.4, 0.25
    corner = np.sqrt(2) * a
    offset = np.arctan(corner / hs) - np.arctan(corner / hb)
    assert offset + np.arcsin(Rs / hs) < np.arcsin(Rb / np.hypot(hb, corner)) and hs + Rs < hb - Rb
    scene = et.Scene()
    scene.add(et.Sphere(Rb), et.emitter(Lb), et.translate(0.0, 0.0, hb))
    scene.add(et.Sphere(Rs), et.emitter(Ls), et.translate(0.0, 0.0, hs))
    expected = DL * (np.pi * Rb**2 * Lb * an.rectangle_solid_angle(hb, a, a)
                     + np.pi * Rs**2 * (Ls - Lb) * an.rectangle_solid_angle(hs, a, a))
    reading = _observe(scene, et.Pixel(2 * a, 2 * a, sampling=sampling, transform=UP), samples, seed=13)
    assert reading.truncated_paths == 0
    an.assert_single_z(reading.power_W, reading.power_error_W, expected)
    unoccluded = DL * np.pi * Rb**2 * Lb * an.rectangle_solid_angle(hb, a, a)
    assert abs(unoccluded - expected) > 10 * reading.power_error_W


# ----------------------------------------------------------------------------------------------------
# 3. A pixel under a coaxial emitting disk, large enough for the off-axis fall-off to matter.

DISK = dict(half=0.1, radius=0.3, distance=0.25, L=1.0)


def _disk_scene(radius, distance, L):
    scene = et.Scene()
    # Disk normal +Z; rotate_x(pi) turns it to -Z so that its one-sided emission goes down to the pixel.
    scene.add(et.Disk(radius), et.emitter(L), et.translate(0.0, 0.0, distance) @ et.rotate_x(np.pi))
    return scene


@pytest.mark.parametrize("sampling, samples", [("uniform", 80000), ("cosine", 80000), ("targeted", 80000)])
def test_pixel_under_coaxial_disk(sampling, samples):
    """P = dl int_pixel E(rho) dA, E(rho) = (pi L / 2)[1 - (d^2 + rho^2 - R^2) / sqrt((d^2 + rho^2 + R^2)^2 - 4 R^2 rho^2)].

    Derivation: E(rho) is the irradiance on a plane parallel to a uniform Lambertian disk of radius R
    at distance d, at lateral offset rho from its axis (differential-element-to-parallel-disk view
    factor times pi L); it is integrated over the 0.2 m pixel by scipy dblquad (relative accuracy
    1e-12, far below sigma). Across the pixel E falls by ~15 % from centre to corner, so a
    point-irradiance shortcut would be many sigma off.
    Validity: the disk faces the pixel (one-sided emission towards -Z), nothing else is in the scene,
    and the formula is exact for every rho (it covers points outside the disk's shadow too).
    max_depth = 1 (pure emitter). Error bars: z^2 over 30 seeds. The pixel lies inside the disk's
    bounding sphere (d < R), so "targeted" has no cone to aim at and runs the cosine samples (bit-identical readings); targeting
    of flat emitters is test_validation_transport.test_targeted_pixel_aims_at_flat_emitters.
    """
    a, R, d, L = DISK["half"], DISK["radius"], DISK["distance"], DISK["L"]
    assert an.coaxial_disk_irradiance(L, R, d, 0.0) == pytest.approx(np.pi * L * R**2 / (R**2 + d**2), rel=1e-14)
    expected, quad_err = an.coaxial_disk_pixel_power(L, R, d, a, a, DL)
    corner = an.coaxial_disk_irradiance(L, R, d, np.hypot(a, a)) / an.coaxial_disk_irradiance(L, R, d, 0.0)
    assert corner < 0.9  # the off-axis variation matters
    scene = _disk_scene(R, d, L)
    pixel = et.Pixel(2 * a, 2 * a, sampling=sampling, transform=UP)

    def run(seed):
        reading = _observe(scene, pixel, samples, seed)
        assert reading.truncated_paths == 0
        assert quad_err < 1e-4 * reading.power_error_W
        return reading.power_W, reading.power_error_W

    z2, pooled = an.assert_z2_over_seeds(run, expected)
    print(f"coaxial disk ({sampling}): mean z^2 = {z2:.3f}, pooled z = {pooled:+.2f}")


def test_back_of_one_sided_disk_is_dark():
    """P = 0 exactly: the disk's one-sided emission leaves along its normal (+Z), away from the pixel.

    Every ray that reaches the disk meets its back face (d . n > 0), which emits nothing, and the disk
    absorbs; nothing else is in the scene, so every sample is exactly 0 for every sampling.
    max_depth = 1 (pure emitter, exact).
    """
    scene = et.Scene()
    scene.add(et.Disk(0.3), et.emitter(1.0), et.translate(0.0, 0.0, 0.25))
    for sampling in SAMPLINGS:
        reading = _observe(scene, et.Pixel(0.2, 0.2, sampling=sampling, transform=UP), 5000, seed=2)
        assert reading.power_W == 0.0 and reading.power_error_W is None, sampling  # no non-zero sample: error unknown


def test_two_sided_disk_seen_from_its_back():
    """P = test 3's coaxial-disk power: a two-sided emitter emits L from both faces.

    Same geometry as test 3 with the disk's normal pointing away from the pixel (+Z) and two-sided
    emission. max_depth = 1. Single run, |z| < 4.
    """
    a, R, d, L = DISK["half"], DISK["radius"], DISK["distance"], DISK["L"]
    scene = et.Scene()
    scene.add(et.Disk(R), et.emitter(L, two_sided=True), et.translate(0.0, 0.0, d))
    reading = _observe(scene, et.Pixel(2 * a, 2 * a, sampling="cosine", transform=UP), 20000, seed=3)
    expected, _ = an.coaxial_disk_pixel_power(L, R, d, a, a, DL)
    an.assert_single_z(reading.power_W, reading.power_error_W, expected)


@pytest.mark.parametrize("shape", ["sphere", "disk"])
def test_uniformly_scaled_shapes(shape):
    """A shape of local size s under et.scale(k) radiates exactly like the same shape of size k s.

    Closed forms: the sphere of test 2 (P = pi R^2 L dl Omega_pixel) and the disk of test 3, with the
    world radius k r (here r = 0.1, k = 3). A scale must change hit distances, normals, the light
    sampler's bounding sphere and spawn offsets consistently. max_depth = 1. Targeted sampling (it uses
    the bounding sphere); the scaled disk's bounding sphere (radius 0.3 m at 0.25 m) contains the
    pixel, so for the disk it falls back to cosine sampling and checks the scale only through the
    geometry. Single run, |z| < 4.
    """
    k, L = 3.0, 1.0
    scene = et.Scene()
    if shape == "sphere":
        a, h = SPHERE["half"], SPHERE["height"]
        scene.add(et.Sphere(0.1), et.emitter(L), et.translate(0.0, 0.0, h) @ et.scale(k))
        expected = np.pi * (0.1 * k) ** 2 * L * DL * an.rectangle_solid_angle(h, a, a)
    else:
        a, d = DISK["half"], DISK["distance"]
        scene.add(et.Disk(0.1), et.emitter(L), et.translate(0.0, 0.0, d) @ et.rotate_x(np.pi) @ et.scale(k))
        expected, _ = an.coaxial_disk_pixel_power(L, 0.1 * k, d, a, a, DL)
    reading = _observe(scene, et.Pixel(2 * a, 2 * a, sampling="targeted", transform=UP), 20000, seed=4)
    an.assert_single_z(reading.power_W, reading.power_error_W, expected)


@pytest.mark.parametrize("shape", ["rectangle", "mesh"])
@pytest.mark.parametrize("sampling", ["cosine", "targeted"])
def test_pixel_under_parallel_rectangle(shape, sampling):
    """P = dl int_pixel E(x, y) dA, E the element-to-parallel-rectangle irradiance (analytic corner form).

    Derivation: analytic.parallel_rectangle_irradiance (the corner view factor, checked against a
    direct quadrature of L cos^2 / r^2 here), integrated over the pixel by dblquad. The emitter is a
    0.6 m x 0.4 m rectangle 0.25 m above a 0.2 m pixel, offset by (0.05, -0.03) m so nothing is
    symmetric, either an analytic Rectangle or a two-triangle TriangleMesh (Embree, refined in
    float64) whose right-hand-rule normal points down, towards the pixel.
    Validity: exact for the finite pixel; the rectangle is parallel to the pixel and nothing else is
    in the scene. max_depth = 1 (pure emitter). Single run, |z| < 4. The pixel is inside the
    rectangle's bounding sphere (0.26 m from its centre, radius 0.36 m), so "targeted" falls back to
    cosine sampling here; see test_validation_transport.test_targeted_pixel_aims_at_flat_emitters.
    """
    A, B, c, L, a = 0.3, 0.2, 0.25, 1.3, 0.1
    off = np.array([0.05, -0.03])
    for x, y in ((0.0, 0.0), (0.2, -0.1), (0.5, 0.4)):
        assert an.parallel_rectangle_irradiance(L, A, B, c, x, y) == pytest.approx(
            an.parallel_rectangle_irradiance_quadrature(L, A, B, c, x, y), rel=1e-10)
    scene = et.Scene()
    if shape == "rectangle":
        scene.add(et.Rectangle(2 * A, 2 * B), et.emitter(L), et.translate(off[0], off[1], c) @ et.rotate_x(np.pi))
    else:
        v = np.array([[-A, -B, 0.0], [A, -B, 0.0], [A, B, 0.0], [-A, B, 0.0]]) + (off[0], off[1], c)
        t = np.array([[0, 2, 1], [0, 3, 2]])
        normals = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
        assert np.all(normals[:, 2] < 0)
        scene.add(et.TriangleMesh(v, t), et.emitter(L))
    value, _ = integrate.dblquad(lambda y, x: an.parallel_rectangle_irradiance(L, A, B, c, x - off[0], y - off[1]),
                                 -a, a, -a, a, epsabs=0, epsrel=1e-12)
    reading = _observe(scene, et.Pixel(2 * a, 2 * a, sampling=sampling, transform=UP), 20000, seed=5)
    assert reading.truncated_paths == 0
    an.assert_single_z(reading.power_W, reading.power_error_W, DL * value)


# ----------------------------------------------------------------------------------------------------
# 4. A sphere straddling the pixel's horizon.

HORIZON = dict(half=0.05, radius=0.2, centre=(0.5, 0.1, 0.05), L=2.0)


@pytest.mark.parametrize("sin_sigma", [0.05, 0.3, 0.7, 0.95])
def test_cap_projected_solid_angle_matches_quadrature(sin_sigma):
    """The closed form of analytic.cap_projected_solid_angle against a direct 2-D quadrature.

    The closed form (contour-integral derivation in its docstring) covers a cap wholly above, straddling
    and wholly below the horizon; the oracle integrates cos(theta') sin(theta') over the exact set of
    directions inside the cap and above the horizon with scipy dblquad. Checked on a grid of cap axes
    from the zenith to beyond the nadir side of the horizon, to 1e-10 absolute (the values are O(1)).
    (No tracing: a check of the oracle itself.)
    """
    for theta in np.linspace(1e-3, np.pi - 1e-3, 23):
        closed = an.cap_projected_solid_angle(sin_sigma, np.cos(theta))
        quad = an.cap_projected_solid_angle_quadrature(sin_sigma, np.cos(theta))
        assert abs(closed - quad) < 1e-10, (theta, closed, quad)
    sigma = np.arcsin(sin_sigma)
    # Continuity at both branch points and the full-view value pi sin^2(sigma) cos(theta).
    for theta in (0.5 * np.pi - sigma, 0.5 * np.pi + sigma):
        for eps in (-1e-9, 1e-9):
            lhs = an.cap_projected_solid_angle(sin_sigma, np.cos(theta + eps))
            full = np.pi * sin_sigma**2 * max(np.cos(theta + eps), 0.0) if theta < 0.5 * np.pi else 0.0
            assert abs(lhs - full) < 1e-7


@pytest.mark.parametrize("sampling, samples", [("uniform", 160000), ("cosine", 160000), ("targeted", 40000)])
def test_sphere_straddling_pixel_horizon(sampling, samples):
    """P = dl int_pixel L P_cap(R / d(x), z_c / d(x)) dA, P_cap the projected solid angle of the visible part.

    Derivation: for a uniform sphere the irradiance at a point is L times the projected solid angle of
    the part of its cap (half-angle sigma, sin sigma = R / d, axis at theta from the normal with
    cos theta = z_c / d) above the horizon, which analytic.cap_projected_solid_angle gives in closed
    form (Snyder's / the "partly below the horizon" view factor; derived there by the contour form
    and checked against quadrature by the test above). It is integrated over the pixel by dblquad.
    Validity: the sphere's centre is 0.05 m above the pixel plane with R = 0.2 m, so from every point
    of the 0.1 m pixel the cap straddles the horizon (asserted: theta - sigma < pi/2 < theta + sigma at
    all four corners); the sphere does not cut the pixel itself, and nothing else is in the scene. The
    part below z = 0 cannot be reached by directions above the horizon, so it is invisible, as the
    closed form assumes.
    max_depth = 1 (pure emitter). Error bars: z^2 over 30 seeds.
    """
    a, R, centre, L = HORIZON["half"], HORIZON["radius"], HORIZON["centre"], HORIZON["L"]
    for x in (-a, a):
        for y in (-a, a):
            d = np.linalg.norm(np.subtract(centre, (x, y, 0.0)))
            theta, sigma = np.arccos(centre[2] / d), np.arcsin(R / d)
            assert theta - sigma < 0.5 * np.pi < theta + sigma and d - R > 0.1
    expected, quad_err = an.sphere_over_plane_power(L, R, centre, a, a, DL)
    full_view = an.point_light_pixel_power_quadrature(np.pi * R**2 * L, centre, a, a, DL)
    scene = et.Scene()
    scene.add(et.Sphere(R), et.emitter(L), et.translate(*centre))
    pixel = et.Pixel(2 * a, 2 * a, sampling=sampling, transform=UP)

    def run(seed):
        reading = _observe(scene, pixel, samples, seed)
        assert reading.truncated_paths == 0
        assert quad_err < 1e-4 * reading.power_error_W
        # The clipped value is far (many sigma) from the unclipped point-source value.
        assert abs(full_view - expected) > 5 * reading.power_error_W
        return reading.power_W, reading.power_error_W

    z2, pooled = an.assert_z2_over_seeds(run, expected)
    print(f"horizon sphere ({sampling}): mean z^2 = {z2:.3f}, pooled z = {pooled:+.2f}")


# ----------------------------------------------------------------------------------------------------
# 6. A plane mirror folding the coaxial-disk geometry.


@pytest.mark.parametrize("rho", [1.0, 0.6])
def test_mirror_reflecting_disk_equals_rho_times_unfolded(rho):
    """P = rho_m * dl int_pixel E(|(x, y) - (x_e, 0)|; D) dA with D = 2 h_m - z_e (E of test 3).

    Geometry: the pixel looks up (+Z); a large horizontal mirror at height h_m; an emitting disk of
    radius R at (x_e, 0, z_e), 0 < z_e < h_m, emitting upwards (+Z, towards the mirror, away from the
    pixel). The mirror maps the disk onto its image at (x_e, 0, D), D = 2 h_m - z_e, facing -Z: the
    unfolded geometry is a disk parallel to the pixel at distance D with its axis offset by x_e, whose
    irradiance E(rho) is test 3's closed form at lateral offset rho (integrated over the pixel by
    dblquad); an ideal mirror multiplies every reflected radiance by rho_m.
    Validity: (i) the 3 m mirror contains every point where a pixel ray bound for the image crosses
    z = h_m (|x|, |y| < 0.5 m); (ii) such a ray crosses the disk's plane z_e on its way up at
    x <= a + (z_e / D)(x_e + R + a) < x_e - R, so the real disk blocks none of them (asserted), while
    rays that meet the disk directly meet its dark back face; (iii) nothing else emits.
    max_depth = 2: the paths are pixel -> mirror -> disk, and the disk is a pure emitter (absorber),
    so no path can be truncated (asserted: truncated_paths == 0). Single run, |z| < 4; plus the same
    disk really placed at its image position (same sampling) must agree within the joint error.
    """
    a, R, L = 0.05, 0.1, 1.0
    h_m, x_e, z_e = 0.3, 0.4, 0.05
    D = 2 * h_m - z_e
    assert a + (z_e / D) * (x_e + R + a) < x_e - R
    scene = et.Scene()
    scene.add(et.Rectangle(3.0, 3.0), et.mirror(rho), et.translate(0.0, 0.0, h_m))
    scene.add(et.Disk(R), et.emitter(L), et.translate(x_e, 0.0, z_e))
    pixel = et.Pixel(2 * a, 2 * a, sampling="cosine", transform=UP)
    reading = _observe(scene, pixel, 400000, seed=11, max_depth=2)
    assert reading.truncated_paths == 0
    direct, _ = an.parallel_disk_pixel_power(L, R, D, (x_e, 0.0), a, a, DL)
    an.assert_single_z(reading.power_W, reading.power_error_W, rho * direct)
    image = et.Scene()
    image.add(et.Disk(R), et.emitter(L), et.translate(x_e, 0.0, D) @ et.rotate_x(np.pi))
    unfolded = _observe(image, pixel, 400000, seed=12)
    an.assert_single_z(unfolded.power_W, unfolded.power_error_W, direct)
    joint = np.hypot(reading.power_error_W, rho * unfolded.power_error_W)
    assert abs(reading.power_W - rho * unfolded.power_W) < 4 * joint
