"""Point, spot and distant (sun) lights on pixels and fibres, against closed forms (analytic.py).

Delta lights (points, spots, a sun of zero angular radius) are never hit by sampled rays: apertures
add A E_delta(x) at each sampled face point x. The scenes contain no surface at all, so every sampled
ray escapes (there is no background) and ``max_depth=1`` is exact; nothing can be truncated.
The pixel looks along +Z from the origin unless a test rotates it.
"""

import numpy as np
import pytest

import analytic as an
from etendue import engine as et

BAND = et.Band(400.0, 500.0, 1)
DL = BAND.max_nm - BAND.min_nm
UP = et.rotate_x(np.pi)


def _observe(scene, observer, samples, seed):
    reading = et.observe(scene, observer, samples, band=BAND, seed=seed, threads=2, max_depth=1)
    assert reading.status == "complete" and reading.truncated_paths == 0
    return reading


# ----------------------------------------------------------------------------------------------------
# Point lights: inverse square with cosine.


def test_point_light_on_axis_of_large_pixel():
    """P = I dl Omega_pixel = I dl 4 arctan(a b / (h sqrt(h^2 + a^2 + b^2))).

    Derivation: E(x) = I cos(theta) / r^2 and int_pixel cos / r^2 dA is the solid angle of the pixel
    seen from the light (on-axis rectangle formula). The 0.2 m pixel at h = 0.3 m spans cos^3 from 1 to
    0.73, so E varies a lot over the face (a point-irradiance shortcut E(0) A would be ~20 % off) and
    the estimator (A E at uniform face points) has a real variance.
    Validity: exact for the finite pixel; the light is above the pixel plane and nothing occludes it.
    Error bars: z^2 over 30 seeds.
    max_depth = 1: the scene has no surface, so it is exact (module docstring).
    """
    I, h, a = 2.0, 0.3, 0.1
    scene = et.Scene(lights=[et.PointLight(I, et.translate(0.0, 0.0, h))])
    pixel = et.Pixel(2 * a, 2 * a, transform=UP)
    expected = I * DL * an.rectangle_solid_angle(h, a, a)
    assert abs(I * DL * 4 * a * a / h**2 - expected) > 0.1 * expected

    def run(seed):
        reading = _observe(scene, pixel, 8000, seed)
        return reading.power_W, reading.power_error_W

    z2, pooled = an.assert_z2_over_seeds(run, expected)
    print(f"point light on axis: mean z^2 = {z2:.3f}, pooled z = {pooled:+.2f}")


@pytest.mark.parametrize("tilted", [False, True])
def test_point_light_off_axis(tilted):
    """P = I dl int_pixel z_l / |x - x_l|^3 dA (cos(theta) / r^2 with cos = z_l / r), by scipy dblquad.

    The light at (0.25, -0.1, 0.2) m is well off the axis of the 0.1 m pixel, so both the cosine and the
    inverse square vary across the face. ``tilted``: the whole configuration (pixel and light) is
    rotated by a rigid rotation, which must not change the reading (the pixel's normal is then no
    longer a coordinate axis). Validity: exact for the finite pixel; the light is above its plane.
    Single run, |z| < 4.
    max_depth = 1: the scene has no surface, so it is exact (module docstring).
    """
    I, a = 1.0, 0.05
    position = np.array([0.25, -0.1, 0.2])
    rigid = et.rotate_z(0.7) @ et.rotate_y(1.1) @ et.rotate_x(-0.4) if tilted else et.translate(0.0, 0.0, 0.0)
    moved = rigid.point(position)
    scene = et.Scene(lights=[et.PointLight(I, et.translate(*moved))])
    pixel = et.Pixel(2 * a, 2 * a, transform=rigid @ UP)
    expected = an.point_light_pixel_power_quadrature(I, position, a, a, DL)
    reading = _observe(scene, pixel, 80000, seed=4)
    an.assert_single_z(reading.power_W, reading.power_error_W, expected)


def test_ccd_cells_under_off_axis_point_light():
    """Each cell's power = I dl int_cell cos(theta) / r^2 dA (dblquad), with the documented cell layout.

    A 4 x 3 CCD (0.2 m x 0.15 m) looks up; cell (row, col) covers, in the CCD's local frame,
    x in col * w + [0, w] - W/2 and y in H/2 - (row + [0, 1]) h (row 0 at +Y, column 0 at -X, as seen
    looking along -Z); the UP transform maps local (x, y) to world (x, -y). An off-axis light makes
    every cell's value distinct, so a transposed or flipped layout would be many sigma off.
    Validity: exact per finite cell; light above the plane. Every cell |z| < 4.
    max_depth = 1: the scene has no surface, so it is exact (module docstring).
    """
    I, position = 1.0, np.array([0.07, 0.05, 0.15])
    nx, ny, width, height = 4, 3, 0.2, 0.15
    ccd = et.CCDArray((nx, ny), width, height, sampling="cosine", transform=UP)
    scene = et.Scene(lights=[et.PointLight(I, et.translate(*position))])
    reading = _observe(scene, ccd, 16000, seed=10)
    power, error = np.asarray(reading.power_W), np.asarray(reading.power_error_W)
    assert power.shape == (ny, nx)
    w, h = width / nx, height / ny
    values = []
    for row in range(ny):
        for col in range(nx):
            local = np.array([(col + 0.5) * w - 0.5 * width, 0.5 * height - (row + 0.5) * h, 0.0])
            centre = UP.point(local)
            expected = an.point_light_pixel_power_quadrature(I, position - centre, 0.5 * w, 0.5 * h, DL)
            an.assert_single_z(power[row, col], error[row, col], expected)
            values.append(expected)
    assert np.ptp(values) > 50 * error.max()


@pytest.mark.parametrize("radius, height, acceptance, case", [
    (0.01, 0.2, 0.3, "light inside the acceptance of every face point"),
    (0.05, 0.1, 0.3, "light inside the acceptance of the central part of the face only"),
])
def test_point_light_on_fibre_axis(radius, height, acceptance, case):
    """P = I dl Omega(rho_c), Omega the solid angle of the part of the face that accepts the light.

    Derivation: a face point at offset rho sees the on-axis light at angle atan(rho / h); it accepts it
    iff rho < rho_c = h tan(theta_max), and then receives I cos / r^2. The power is I times the solid
    angle, seen from the light, of the disk of radius min(r, rho_c): 2 pi (1 - h / sqrt(h^2 + r^2)) if
    the whole face accepts it, else 2 pi (1 - cos theta_max). Exact for the finite face.
    Cone sampling (rays escape; the delta contribution A E(x) is added at each face point).
    Single run, |z| < 4.
    max_depth = 1: the scene has no surface, so it is exact (module docstring).
    """
    I = 2.0
    rho_c = height * np.tan(acceptance)
    if case.startswith("light inside the acceptance of every"):
        assert radius < rho_c
        expected = I * DL * an.disk_solid_angle(height, radius)
    else:
        assert radius > rho_c
        expected = I * DL * 2 * np.pi * (1 - np.cos(acceptance))
    scene = et.Scene(lights=[et.PointLight(I, et.translate(0.0, 0.0, height))])
    reading = _observe(scene, et.Fibre(radius, acceptance, sampling="cone", transform=UP), 20000, seed=12)
    an.assert_single_z(reading.power_W, reading.power_error_W, expected)


def test_point_light_behind_pixel_is_not_seen():
    """P = 0 exactly for a light below the pixel's plane (cos theta < 0 at every face point).

    max_depth = 1: the scene has no surface, so it is exact (module docstring).
    """
    scene = et.Scene(lights=[et.PointLight(5.0, et.translate(0.1, 0.0, -0.2))])
    reading = _observe(scene, et.Pixel(0.1, 0.1, transform=UP), 2000, seed=1)
    assert reading.power_W == 0.0 and reading.power_error_W is None  # no non-zero sample: error unknown


# ----------------------------------------------------------------------------------------------------
# Spot lights: the profile inside, outside, in the blend, and clipped by its edge.

H_SPOT, A_PIX = 0.3, 0.1  # spot height above the pixel centre, pixel half side


@pytest.mark.parametrize("half_angle, blend, case", [
    (0.6, 0.0, "pixel wholly inside the cone"),
    (0.8, 1.0, "pixel wholly inside a full smoothstep blend"),
    (np.arctan(0.12 / H_SPOT), 0.0, "hard cone edge crossing the pixel"),
    (0.42, 0.5, "blend ramp inside, cone edge crossing the pixel"),
])
def test_spot_profile_on_pixel(half_angle, blend, case):
    """P = dl int_pixel I S(theta) cos(theta) / r^2 dA, S the spot profile; the spot points straight down.

    Derivation: a spot is a point light whose intensity in direction theta off its axis is I S(theta),
    S = 0 outside the cone of half-angle a and smoothstep((cos theta - cos a) / ((1 - cos a) blend))
    inside (1 when blend = 0). Aimed down from height h above the pixel centre, the angle to the
    spot axis equals the angle to the pixel normal, so E depends only on rho (the distance from the
    pixel centre): E(rho) = I S h / (h^2 + rho^2)^{3/2}. The power is integrated over the square in
    polar coordinates (8-fold symmetry) with the cone edge and the end of the blend ramp as
    breakpoints (scipy quad, relative 1e-12). Cases: cone wider than the pixel's corner angle (then
    P = I Omega_pixel exactly, also asserted), a full blend, and a hard cone edge (alone, or ending a
    blend ramp that starts inside the pixel's inscribed circle) cutting the square between its edge
    midpoints and its corners. Validity: exact for the finite pixel.
    Single run, |z| < 4.
    max_depth = 1: the scene has no surface, so it is exact (module docstring).
    """
    I = 3.0
    spot = et.SpotProfile(half_angle, blend)
    scene = et.Scene(lights=[et.PointLight(I, et.translate(0.0, 0.0, H_SPOT), spot=spot)])
    pixel = et.Pixel(2 * A_PIX, 2 * A_PIX, transform=UP)
    expected = an.spot_on_axis_power(I, H_SPOT, half_angle, blend, A_PIX, DL)
    corner = np.arctan(np.sqrt(2) * A_PIX / H_SPOT)
    if blend == 0 and half_angle > corner:
        assert expected == pytest.approx(I * DL * an.rectangle_solid_angle(H_SPOT, A_PIX, A_PIX), rel=1e-11)
    if "crossing" in case:
        assert np.arctan(A_PIX / H_SPOT) < half_angle < corner
    reading = _observe(scene, pixel, 160000, seed=6)
    an.assert_single_z(reading.power_W, reading.power_error_W, expected)
    # The profile matters here: the unshaped point light would be many sigma away, except in case 1.
    plain = I * DL * an.rectangle_solid_angle(H_SPOT, A_PIX, A_PIX)
    if case != "pixel wholly inside the cone":
        assert abs(plain - expected) > 10 * reading.power_error_W


@pytest.mark.parametrize("transform", [
    et.translate(0.0, 0.0, H_SPOT) @ et.rotate_x(np.pi),  # pointing up, away from the pixel
    et.translate(0.0, 0.0, H_SPOT) @ et.rotate_x(0.9),  # tilted 0.9 rad away: cone of 0.3 rad misses
])
def test_spot_aimed_away_delivers_nothing(transform):
    """P = 0 exactly when the pixel lies wholly outside the spot's cone.

    Validity: the spot's cone (half-angle 0.3 rad) is aimed 0.9 rad or pi away from the pixel centre,
    and the pixel subtends at most atan(sqrt 2 a / h) = 0.44 rad from the spot's position about the
    downward direction, so 0.9 - 0.44 > 0.3 and every face point is outside the cone.
    max_depth = 1: the scene has no surface, so it is exact (module docstring).
    """
    scene = et.Scene(lights=[et.PointLight(3.0, transform, spot=et.SpotProfile(0.3, 0.2))])
    assert 0.9 - np.arctan(np.sqrt(2) * A_PIX / H_SPOT) > 0.3
    reading = _observe(scene, et.Pixel(2 * A_PIX, 2 * A_PIX, transform=UP), 5000, seed=2)
    assert reading.power_W == 0.0 and reading.power_error_W is None  # no non-zero sample: error unknown


# ----------------------------------------------------------------------------------------------------
# Distant lights.


@pytest.mark.parametrize("sampling", ["uniform", "cosine", "targeted"])
def test_delta_sun_on_tilted_pixel_is_exact(sampling):
    """P = E cos(theta) A dl exactly, with zero variance.

    Derivation: a delta sun gives the same irradiance E cos(theta) at every point of a plane whose normal
    makes theta with the direction to the sun; each sample adds A E cos(theta) (a constant) and its ray
    escapes into a black sky, so every sample is identical: the reading must equal the closed form to
    1e-12 relative and report an error of ~0 (< 1e-12 relative), for every sampling. A sun below the
    horizon of the pixel gives exactly 0.
    max_depth = 1: the scene has no surface, so it is exact (module docstring).
    """
    E, tilt, a = 4.0, 0.4, 0.05
    pixel = et.Pixel(2 * a, 0.6 * a, sampling=sampling, transform=et.rotate_y(tilt) @ UP)
    down = et.Scene(lights=[et.DistantLight(E, (0.0, 0.0, -1.0))])
    reading = _observe(down, pixel, 5000, seed=3)
    expected = E * np.cos(tilt) * (2 * a * 0.6 * a) * DL
    assert reading.power_W == pytest.approx(expected, rel=1e-12)
    assert reading.power_error_W <= 1e-12 * expected
    assert reading.radiance_W_m2_sr == pytest.approx(expected / (np.pi * 2 * a * 0.6 * a), rel=1e-12)
    below = et.Scene(lights=[et.DistantLight(E, (0.3, 0.0, 1.0))])
    reading = _observe(below, pixel, 5000, seed=3)
    assert reading.power_W == 0.0 and reading.power_error_W is None  # no non-zero sample: error unknown


@pytest.mark.parametrize("observer, sampling, a", [
    ("pixel", "targeted", 0.01), ("pixel", "targeted", 1e-5), ("fibre", "cone", 0.01), ("fibre", "targeted", 0.01),
])
def test_finite_sun_wholly_in_view(observer, sampling, a):
    """P = E cos(theta_axis) A dl for a uniform sun disk of angular radius 0.01 rad, radiance E / (pi sin^2 a).

    Derivation: the projected solid angle of a cone of half-angle a whose axis makes theta with the
    normal, wholly above the horizon, is pi sin^2(a) cos(theta) (analytic.cap_projected_solid_angle,
    first branch), so E_surface = E / (pi sin^2 a) * pi sin^2 a cos(theta) = E cos(theta): exactly the
    delta sun's value, for every point of the face (the source is at infinity).
    Validity: pixel tilted 0.5 rad, theta + a < pi/2; fibre with acceptance 0.05 rad whose axis is 0.02 rad
    off the sun, so the whole sun disk (0.02 + 0.01 < 0.05) is inside the acceptance of every face point.
    Uniform or cosine pixel sampling would hit a 3e-4 sr disk too rarely to test; targeted (and the
    fibre's cone) sampling are used; a = 1e-5 rad checks that tiny cones keep full precision.
    Single run, |z| < 4.
    max_depth = 1: the scene has no surface, so it is exact (module docstring).
    """
    E = 5.0
    scene = et.Scene(lights=[et.DistantLight(E, (0.0, 0.0, -1.0), angular_radius=a)])
    if observer == "pixel":
        theta = 0.5
        obs = et.Pixel(0.1, 0.1, sampling=sampling, transform=et.rotate_y(theta) @ UP)
    else:
        theta = 0.02
        assert theta + a < 0.05
        obs = et.Fibre(1e-3, 0.05, sampling=sampling, transform=et.rotate_y(theta) @ UP)
    expected = E * np.cos(theta) * obs.area * DL
    reading = _observe(scene, obs, 80000, seed=8)
    an.assert_single_z(reading.power_W, reading.power_error_W, expected)


@pytest.mark.parametrize("sampling, samples", [("cosine", 800000), ("targeted", 80000)])
def test_finite_sun_straddling_horizon(sampling, samples):
    """P = (E / (pi sin^2 a)) P_cap(sin a, cos theta) A dl for a sun disk cut by the pixel's horizon.

    Derivation: the sun is a uniform cone of radiance E / (pi sin^2 a); the irradiance is that radiance
    times the projected solid angle of its part above the horizon, given in closed form by
    analytic.cap_projected_solid_angle (checked against quadrature in test_radiometry_pixel). The
    source is at infinity, so E is the same at every point of the pixel: exact for the finite pixel.
    Validity: a = 0.2 rad, theta = pi/2 - 0.05: the cone straddles the horizon (theta - a < pi/2 <
    theta + a). The clipped value differs from the unclipped E cos(theta) by many sigma (asserted).
    Single run, |z| < 4.
    max_depth = 1: the scene has no surface, so it is exact (module docstring).
    """
    E, a = 2.0, 0.2
    theta = 0.5 * np.pi - 0.05
    assert theta - a < 0.5 * np.pi < theta + a
    scene = et.Scene(lights=[et.DistantLight(E, (0.0, 0.0, -1.0), angular_radius=a)])
    pixel = et.Pixel(0.1, 0.1, sampling=sampling, transform=et.rotate_y(theta) @ UP)
    expected = E / (np.pi * np.sin(a) ** 2) * an.cap_projected_solid_angle(np.sin(a), np.cos(theta)) * pixel.area * DL
    reading = _observe(scene, pixel, samples, seed=9)
    an.assert_single_z(reading.power_W, reading.power_error_W, expected)
    assert abs(E * np.cos(theta) * pixel.area * DL - expected) > 5 * reading.power_error_W


def test_finite_sun_seen_in_a_mirror():
    """P = rho_m E cos(theta_s) A dl: a pixel looking down at a large horizontal mirror sees the sun's image.

    Derivation: the mirror maps the sun disk (angular radius a, at theta_s from the zenith) onto a disk
    at theta_s from the nadir, of radiance rho_m E / (pi sin^2 a), wholly above the down-looking pixel's
    horizon: projected solid angle pi sin^2(a) cos(theta_s), so E_pixel = rho_m E cos(theta_s).
    Validity: the mirror (radius 1000 m, 0.1 m below the pixel) contains every reflection point of
    rays towards the sun's image (within 0.1 tan(theta_s + a) m of the foot); the real sun is behind the
    pixel. max_depth = 2 (pixel -> mirror -> sky; nothing can be truncated). Cosine sampling (a = 0.1
    rad gives ~1 % hits). Single run, |z| < 4.
    """
    E, a, theta_s, rho = 2.0, 0.1, 0.5, 0.9
    scene = et.Scene(lights=[et.DistantLight(E, (np.sin(theta_s), 0.0, -np.cos(theta_s)), angular_radius=a)])
    scene.add(et.Disk(1000.0), et.mirror(rho))
    pixel = et.Pixel(0.01, 0.01, sampling="cosine", transform=et.translate(0.0, 0.0, 0.1))
    reading = et.observe(scene, pixel, 200000, band=BAND, seed=14, threads=2, max_depth=2)
    assert reading.truncated_paths == 0
    an.assert_single_z(reading.power_W, reading.power_error_W, rho * E * np.cos(theta_s) * pixel.area * DL)
