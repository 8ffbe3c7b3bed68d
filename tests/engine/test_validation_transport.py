"""Light transport against references that see what the closed-form suite does not.

Each test here was written to fail under a specific planted fault (listed in tests/MUTATION.md and in
each docstring): Mix weights, dispersion's collapsed paths, light sampling of flat emitters and of
several lights at one vertex, spot lights reached by next-event estimation, the pinhole camera's
shift and sensor fit, and multiple scattering with absorption in one and several bins. References are
closed forms derived in the docstrings or quadratures written in the test; none calls the engine.
Band 400-500 nm with one bin unless said; radiances are band totals (per-nm values times dl).
"""

import numpy as np
import pytest
from scipy import integrate

import analytic as an
from etendue import engine as et
from etendue.engine.media.medium import Medium

BAND = et.Band(400.0, 500.0, 1)
DL = BAND.max_nm - BAND.min_nm
POSE = et.translate(0.3, -0.2, 0.1) @ et.rotate_z(0.4) @ et.rotate_y(1.0) @ et.rotate_x(0.3)


def _observe(scene, observer, samples, seed=0, band=BAND, **kw):
    reading = et.observe(scene, observer, samples, band=band, seed=seed, threads=2, **kw)
    assert reading.status == "complete"
    return reading


def _sphere_furnace(bsdf, L):
    scene = et.Scene()
    scene.add(et.Sphere(1.0), et.emitter(L, two_sided=True, bsdf=bsdf))
    return scene


# ----------------------------------------------------------------------------------------------------
# Mix of two Lambertians in a white furnace.


@pytest.mark.parametrize("second", ["lambertian", "mirror"])
def test_mix_in_a_furnace(second):
    """Radiance = L dl / (1 - a), a = sum w_j a_j: a Lambertian (0.2, weight 0.25) mixed with a second
    Lambertian (0.8) or a mirror (0.8), weight 0.5; a = 0.45.

    A Mix is f = sum w_j f_j (weights not normalised: Blender's Add shader has weights 1, 1), so its
    directional albedo is sum w_j a_j, the same for every direction when each component's is (a
    Lambertian's rho, a mirror's rho), and the furnace equation of test_radiometry_enclosure gives
    L / (1 - a) for a closed cavity whose walls emit L. The Mix goes through the generic bound-model
    path (light sampling, eval, pdf, mixture sampling with delta and smooth components), so eval's
    weights matter both in next-event estimation and in the sampled weight f / pdf. Dropping the
    weights from eval makes a = 1 (no closed form; the reading runs to max_depth).
    max_depth 80: truncation drops 0.45^80 ~ 1e-28. |z| < 4.
    """
    L, weights = 1.3, (0.25, 0.5)
    other = et.Lambertian(0.8) if second == "lambertian" else et.Mirror(0.8)
    mix = et.Mix([et.Lambertian(0.2), other], weights)
    albedo = 0.25 * 0.2 + 0.5 * 0.8
    pixel = et.Pixel(0.1, 0.07, sampling="cosine", transform=POSE)
    reading = _observe(_sphere_furnace(mix, L), pixel, 40000, seed=11, max_depth=80)
    an.assert_single_z(reading.radiance_W_m2_sr, reading.radiance_error_W_m2_sr, L * DL / (1.0 - albedo))
    assert reading.truncated_paths == 0


# ----------------------------------------------------------------------------------------------------
# A furnace whose walls are many small emitters: light sampling does the work.


def _tiled_cube(material, tiles=2, half=1.0):
    """A closed cube of side 2 half from tiles x tiles square emitters per face (Rectangles on four faces,
    two-triangle meshes on two), every tile facing inwards. Returns the scene and the tiles' bounding
    spheres (centre, radius) as the scene reports them."""
    scene = et.Scene()
    side = 2.0 * half / tiles
    centres = (np.arange(tiles) + 0.5) * side - half
    faces = [et.rotate_x(np.pi), et.Transform(), et.rotate_x(np.pi / 2), et.rotate_x(-np.pi / 2),
             et.rotate_y(np.pi / 2), et.rotate_y(-np.pi / 2)]
    # A tile with normal +Z at z = -half faces inwards (+Z); each face rotates that tile into place.
    for f, face in enumerate(faces):
        for a in centres:
            for b in centres:
                place = face @ et.translate(a, b, -half)
                if f < 4:
                    scene.add(et.Rectangle(side, side), material, place)
                else:
                    h = 0.5 * side
                    v = np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])
                    scene.add(et.TriangleMesh(place.point(v.T).T, np.array([[0, 1, 2], [0, 2, 3]])), material)
    return scene


@pytest.mark.parametrize("make", [
    lambda: et.Pixel(0.1, 0.07, sampling="cosine", transform=POSE),
    lambda: et.Pixel(0.1, 0.07, sampling="targeted", transform=POSE),
    lambda: et.Fibre(0.01, 0.4, sampling="cone", transform=POSE),
], ids=["pixel-cosine", "pixel-targeted", "fibre-cone"])
def test_furnace_of_tiles_by_light_sampling(make):
    """Radiance = L dl / (1 - rho) in a cube of 24 emitting Lambertian tiles (rho = 0.5), with most of
    the walls' reflected light found by next-event estimation.

    Derivation: the white furnace (test_radiometry_enclosure's module docstring) for a closed cavity
    whose every wall element emits L and reflects rho. Unlike the single-primitive furnaces, each tile
    (1 m, bounding radius 0.71 m) lies outside the bounding sphere of the observer and of most wall
    points, so light sampling has cones to aim at (counted: light rays > 0.5 per Lambertian vertex)
    and the MIS weights of both strategies matter at every bounce. The observer is asserted outside
    every tile's bounding sphere. Validity: tiles share edges exactly (Rectangles and meshes placed by
    the same transforms), normals inwards (asserted by the one-sided emission: a tile seen from behind
    would read 0 and bias the result by its share). max_depth 64 (truncation 0.5^64). |z| < 4.
    """
    L, rho = 1.1, 0.5
    scene = _tiled_cube(et.emitter(L, bsdf=et.Lambertian(rho)))
    observer = make()
    position = observer.transform.origin
    for p in scene.primitives:
        centre, radius = p.world_bounding_sphere()
        assert np.linalg.norm(position - centre) > radius + 0.1
    reading = _observe(scene, observer, 20000, seed=12, max_depth=64)
    assert reading.counters["light_rays"] > 0.5 * reading.counters["lambert"]
    an.assert_single_z(reading.radiance_W_m2_sr, reading.radiance_error_W_m2_sr, L * DL / (1.0 - rho))


# ----------------------------------------------------------------------------------------------------
# Targeted observers that really target flat emitters.


@pytest.mark.parametrize("shape", ["disk", "rectangle", "mesh"])
def test_targeted_pixel_aims_at_flat_emitters(shape):
    """P = dl int_pixel E dA for a disk / rectangle / mesh emitter 0.6 m above a 0.2 m pixel, outside
    the emitter's bounding sphere, so targeted sampling aims at it.

    References: the coaxial-disk irradiance and the parallel-rectangle corner form of analytic.py (both
    checked against direct quadrature in test_radiometry_pixel), integrated over the pixel by dblquad.
    The pixel centre is asserted outside the bounding sphere (so the projection method offers a cone),
    and targeting is shown to act: the targeted run's standard error is below 0.7 of the cosine run's
    at the same sample count (measured: 0.31 for the disk, 0.54 for the rectangle and the mesh, whose
    bounding cones are mostly empty). Both readings |z| < 4. max_depth 1 (pure emitter).
    """
    d, L, a = 0.6, 1.3, 0.1
    scene = et.Scene()
    down = et.translate(0.0, 0.0, d) @ et.rotate_x(np.pi)
    if shape == "disk":
        R = 0.3
        scene.add(et.Disk(R), et.emitter(L), down)
        expected, _ = an.coaxial_disk_pixel_power(L, R, d, a, a, DL)
    else:
        A, B = 0.3, 0.2
        if shape == "rectangle":
            scene.add(et.Rectangle(2 * A, 2 * B), et.emitter(L), down)
        else:
            v = np.array([[-A, -B, d], [A, -B, d], [A, B, d], [-A, B, d]])
            scene.add(et.TriangleMesh(v, np.array([[0, 2, 1], [0, 3, 2]])), et.emitter(L))
        value, _ = integrate.dblquad(lambda y, x: an.parallel_rectangle_irradiance(L, A, B, d, x, y),
                                     -a, a, -a, a, epsabs=0, epsrel=1e-12)
        expected = DL * value
    centre, radius = scene.primitives[0].world_bounding_sphere()
    assert np.linalg.norm(centre) > radius + np.hypot(a, a)
    errors = {}
    for sampling in ("cosine", "targeted"):
        reading = _observe(scene, et.Pixel(2 * a, 2 * a, sampling=sampling, transform=et.rotate_x(np.pi)), 20000, seed=13)
        an.assert_single_z(reading.power_W, reading.power_error_W, expected)
        errors[sampling] = reading.power_error_W
    assert errors["targeted"] < 0.7 * errors["cosine"], errors


# ----------------------------------------------------------------------------------------------------
# Several lights at one vertex, spot lights by next-event estimation.


def test_several_lights_at_one_lambertian_vertex():
    """A sight line onto a Lambertian floor lit by a point, a spot, a delta sun, a finite sun and a
    sphere light reads rho / pi * sum of their irradiances at the floor point.

    The floor (disk of radius 20 m, rho = 0.6, facing +Z) is the only reflecting surface; the sight
    line meets it at x0 = (0.2, 0.1, 0). Irradiances at x0 (normal +Z), written from the physics:
    point I cos / r^2; spot I s(theta) cos / r^2 with Cycles' smoothstep profile s about the spot's
    axis (straight down); delta sun E cos; finite sun (uniform disk of angular radius a, fully above
    the horizon) E cos too; sphere light of radiance Ls, angular radius sigma, fully above the horizon
    pi Ls sin^2 sigma cos (the projected solid angle of a cap not cut by the horizon).
    All five are chosen among by the light sampler at the one vertex (delta ones reached only by
    next-event estimation, the two cones by both strategies with MIS); rays leaving the floor meet
    nothing else. Exact expectation; |z| < 4 over 40000 samples.
    """
    rho = 0.6
    x0 = np.array([0.2, 0.1, 0.0])
    I_point, p_point = 0.8, np.array([0.5, -0.3, 1.2])
    I_spot, p_spot, half, blend = 1.5, np.array([-0.4, 0.2, 0.8]), 0.7, 0.4
    E_sun, d_sun = 0.3, np.array([0.3, 0.2, -1.0])
    E_disk, d_disk, a_disk = 0.2, np.array([-0.5, 0.1, -1.0]), 0.05
    Ls, r_s, c_s = 4.0, 0.1, np.array([0.3, 0.4, 0.7])
    scene = et.Scene(lights=[
        et.PointLight(I_point, et.translate(*p_point)),
        et.PointLight(I_spot, et.translate(*p_spot), spot=et.SpotProfile(half, blend)),
        et.DistantLight(E_sun, d_sun), et.DistantLight(E_disk, d_disk, angular_radius=a_disk)])
    scene.add(et.Disk(20.0), et.lambertian(rho))
    scene.add(et.Sphere(r_s), et.emitter(Ls), et.translate(*c_s))

    def cos_up(v):
        return v[2] / np.linalg.norm(v)

    E = 0.0
    r = p_point - x0
    E += I_point * cos_up(r) / (r @ r)
    r = p_spot - x0
    E += I_spot * an.spot_relative_intensity(cos_up(r), half, blend) * cos_up(r) / (r @ r)
    E += E_sun * cos_up(-d_sun) + E_disk * cos_up(-d_disk)
    r = c_s - x0
    sin2 = r_s**2 / (r @ r)
    assert np.arcsin(np.sqrt(sin2)) < np.arcsin(cos_up(r))  # the cap is wholly above the horizon
    E += np.pi * Ls * sin2 * cos_up(r)
    assert an.spot_relative_intensity(cos_up(p_spot - x0), half, blend) < 0.9  # in the blend edge
    reading = _observe(scene, et.SightLine(et.translate(*(x0 + [0.0, 0.0, 2.0]))), 40000, seed=14, max_depth=4)
    assert reading.counters["shadow_rays"] > 0 and reading.counters["light_rays"] > 0
    an.assert_single_z(reading.radiance_W_m2_sr, reading.radiance_error_W_m2_sr, rho / np.pi * E * DL)


# ----------------------------------------------------------------------------------------------------
# Pinhole camera: shift and sensor fit.


@pytest.mark.parametrize("fit, pixels, shift", [
    ("auto", (8, 5), (0.0, 0.0)), ("auto", (8, 5), (0.12, -0.07)), ("vertical", (8, 5), (0.1, 0.05)),
    ("horizontal", (5, 8), (-0.08, 0.1)), ("auto", (5, 8), (0.05, 0.2))])
def test_pinhole_camera_shift_and_sensor_fit(fit, pixels, shift):
    """Each pixel of a camera looking at a quadrant-shaped emitter reads L dl times the fraction of the
    pixel's image-plane window that the emitter covers.

    Blender's convention, written out here: on the image plane at unit distance the fitted dimension
    (the larger one for "auto") spans 2 tan(fov / 2), the other that times its pixel-count ratio, and
    shift (sx, sy) moves the window by s times the fitted span. Pixel (row, col) covers
    x in x_left + [col, col + 1] w, y in y_top - [row + 1, row] h (row 0 at the top). The emitter (one-
    sided, facing the camera at z = -1) covers x > ex, y > ey of the image plane, so the covered
    fraction is clip((x_right - ex) / w) clip((y_top - ey) / h). Pixels jitter uniformly over their
    window, so the expectation is exact; |z| < 4 per pixel (pixels wholly in or out are exact).
    """
    fov, L = 0.9, 1.7
    nx, ny = pixels
    horizontal = nx >= ny if fit == "auto" else fit == "horizontal"
    span = 2.0 * np.tan(0.5 * fov)
    width, height = (span, span * ny / nx) if horizontal else (span * nx / ny, span)
    x_left = -0.5 * width + shift[0] * span
    y_top = 0.5 * height + shift[1] * span
    w, h = width / nx, height / ny
    ex, ey = x_left + 2.37 * w, y_top - 3.61 * h  # edges inside pixel column 2 and row 3
    scene = et.Scene()
    scene.add(et.Rectangle(40.0, 40.0), et.emitter(L), et.translate(ex + 20.0, ey + 20.0, -1.0))
    camera = et.PinholeCamera(pixels, fov, sensor_fit=fit, shift=shift)
    reading = _observe(scene, camera, 400, seed=15, max_depth=1)
    col, row = np.meshgrid(np.arange(nx), np.arange(ny))
    fx = np.clip((x_left + (col + 1) * w - ex) / w, 0.0, 1.0)
    fy = np.clip((y_top - row * h - ey) / h, 0.0, 1.0)
    expected = L * DL * fx * fy
    image, error = np.asarray(reading.radiance_W_m2_sr), np.asarray(reading.radiance_error_W_m2_sr)
    # A pixel none of whose samples saw the emitter has an unknown error (NaN) and reads exactly 0: it
    # must then be a pixel the emitter does not cover at all.
    assert np.all(image[np.isnan(error)] == 0.0)
    error = np.where(np.isnan(error), 0.0, error)
    assert image.shape == (ny, nx)
    assert np.all(np.abs(image - expected) <= 4.0 * error + 1e-12 * L * DL), np.round(image - expected, 3)
    assert 0.3 < fx[0, 2] < 0.8 and 0.3 < fy[3, 0] < 0.8


# ----------------------------------------------------------------------------------------------------
# Dispersion: a glass sphere in a uniform enclosure.


def _dispersive_sphere_scene(L, n_blue, n_red):
    index = et.TabulatedSpectrum([400.0, 700.0], [n_blue, n_red])
    scene = et.Scene()
    scene.add(et.Sphere(2.0), et.emitter(L, two_sided=True))
    scene.add(et.Sphere(0.5), et.Material(bsdf=et.Dielectric(index)))
    return scene


def test_dispersive_glass_sphere_in_uniform_enclosure():
    """Inside a dispersive glass sphere in a uniform enclosure of radiance L the radiance is n(lambda)^2 L,
    outside it L: a sight line at the sphere's centre reads the bin average of n^2 L per bin, one
    outside looking through the sphere reads L per bin.

    Derivation: radiance / n^2 is invariant along rays and across lossless interfaces (Fresnel's
    reflected and transmitted parts of L / n^2 sum to L / n^2), so a closed lossless system in
    equilibrium with walls at L has L n^2 in a medium of index n. From the centre every ray meets the
    surface at normal incidence (no total internal reflection) and every path escapes; from outside,
    a sphere never traps light that entered it. n(lambda) is linear from 1.8 (400 nm) to 1.4 (700 nm),
    so the bin average of n^2 is the exact integral of a quadratic. Paths collapse to one wavelength
    at the glass (dispersion), so every bin's value comes from collapsed paths only: a wrong factor
    on collapsed paths shows in every bin. |z| < 4 per bin, 30000 samples, 6 bins.
    """
    band = et.Band(400.0, 700.0, 6)
    L, n_blue, n_red = 0.9, 1.8, 1.4
    scene = _dispersive_sphere_scene(L, n_blue, n_red)
    slope = (n_red - n_blue) / 300.0
    edges = band.edges_nm

    def n2_integral(lam):
        return (n_blue + slope * (lam - 400.0)) ** 3 / (3.0 * slope)

    mean_n2 = (n2_integral(edges[1:]) - n2_integral(edges[:-1])) / np.diff(edges)
    inside = _observe(scene, et.SightLine(), 30000, seed=16, band=band, max_depth=200)
    outside = _observe(scene, et.SightLine(et.translate(0.2, 0.1, 1.5)), 30000, seed=17, band=band,
                       max_depth=200)
    assert inside.counters["dispersed_paths"] > 0 and outside.counters["dispersed_paths"] > 0
    for reading, expected in ((inside, mean_n2 * L), (outside, np.full(6, L))):
        values = np.asarray(reading.spectral_radiance_W_m2_sr_nm)
        errors = np.asarray(reading.spectral_radiance_error_W_m2_sr_nm)
        for b in range(6):
            an.assert_single_z(values[b], errors[b], expected[b])


# ----------------------------------------------------------------------------------------------------
# Multiple scattering with absorption: a slab against adding-doubling.


def _hg_azimuthal(mu_out, mu_in, g, n_phi=720):
    """h(mu_out_i, mu_in_j) = int_0^2pi p_HG(cos Theta) dphi, cos Theta = mu_i mu_j + s_i s_j cos phi
    (p per sr, normalised over the sphere; the midpoint rule is exact to rounding for this smooth
    periodic integrand)."""
    phi = (np.arange(n_phi) + 0.5) * 2.0 * np.pi / n_phi
    s_out, s_in = np.sqrt(1.0 - mu_out**2), np.sqrt(1.0 - mu_in**2)
    cos = mu_out[:, None, None] * mu_in[None, :, None] + s_out[:, None, None] * s_in[None, :, None] * np.cos(phi)
    p = (1.0 - g * g) / (4.0 * np.pi * (1.0 + g * g - 2.0 * g * cos) ** 1.5)
    return p.sum(axis=2) * (2.0 * np.pi / n_phi)


def doubling_slab(tau, albedo, g, mu_view, n_mu=24, doublings=24):
    """(reflected, transmitted) radiance leaving a slab (optical depth tau, single-scattering albedo,
    HG g) at cos mu_view from its normal, when uniform unit radiance falls on one side only.

    Adding-doubling on the azimuthally averaged transfer equation mu dL/dtau = -L + albedo int h L dmu',
    Gauss-Legendre in mu on (0, 1) (n_mu nodes, plus mu_view as a node of zero weight so its row is
    computed and its column adds nothing). A layer of depth d = tau / 2^doublings starts at first
    order: R_ij = albedo d h(mu_i, -mu_j) w_j / mu_i, T_ij = exp(-d / mu_i) delta_ij +
    albedo d h(mu_i, mu_j) w_j / mu_i; a homogeneous layer is the same seen from either side, so
    doubling is Gamma = (1 - R R)^-1, R' = R + T Gamma R T, T' = T Gamma T. Uniform unit illumination
    gives sum_j R_0j back towards the lit side and sum_j T_0j out of the other (T holds the direct
    exp(-tau / mu)).
    """
    x, w = np.polynomial.legendre.leggauss(n_mu)
    mu = np.concatenate([[mu_view], 0.5 * (x + 1.0)])
    wt = np.concatenate([[0.0], 0.5 * w])
    d = tau / 2.0**doublings
    R = albedo * d * _hg_azimuthal(mu, -mu, g) * wt[None, :] / mu[:, None]
    T = np.diag(np.exp(-d / mu)) + albedo * d * _hg_azimuthal(mu, mu, g) * wt[None, :] / mu[:, None]
    identity = np.eye(mu.size)
    for _ in range(doublings):
        gamma = np.linalg.inv(identity - R @ R)
        R, T = R + T @ gamma @ R @ T, T @ gamma @ T
    return float(R[0].sum()), float(T[0].sum())


def test_doubling_reference_conserves_and_converges():
    """The reference itself: with albedo 1, R + T = 1 (uniform radiance on both sides is an equilibrium),
    with albedo 0 R = 0 and T = exp(-tau / mu), and doubling the angular nodes changes an absorbing
    slab's values by < 1e-5."""
    assert sum(doubling_slab(1.3, 1.0, 0.6, 0.8)) == pytest.approx(1.0, abs=1e-6)
    assert doubling_slab(1.3, 0.0, 0.6, 0.8) == pytest.approx((0.0, np.exp(-1.3 / 0.8)), rel=1e-6)
    np.testing.assert_allclose(doubling_slab(1.0, 0.8, 0.6, 1.0), doubling_slab(1.0, 0.8, 0.6, 1.0, n_mu=48),
                               atol=1e-5)


def _stepped(values, band):
    """A spectrum constant at values[i] over bin i (steps 1e-9 nm wide at inner edges); trailing bins of
    value 0 lie outside the table, where it is exactly 0 (a clear bin, not 1e-11 of the step)."""
    used = max(i for i, v in enumerate(values) if v > 0) + 1
    edges, wl, val = band.edges_nm, [], []
    for i, level in enumerate(values[:used]):
        wl += [edges[i] + (1e-9 if i else 0.0), edges[i + 1] - (1e-9 if i < used - 1 else 0.0)]
        val += [level, level]
    return et.TabulatedSpectrum(wl, val)


SLAB_BINS = [  # (sigma_s, sigma_a) per bin, 1/m; the slab is 0.5 m thick
    [(1.6, 0.4)],
    [(1.6, 0.4), (0.5, 1.0), (3.0, 0.1)],
    [(1.6, 0.4), (0.0, 0.0)],
]


@pytest.mark.parametrize("coefficients", SLAB_BINS, ids=["one-bin", "three-bins", "one-bin-clear"])
def test_absorbing_scattering_slab_against_adding_doubling(coefficients):
    """Sight lines above and below an absorbing, multiply scattering HG slab (g = 0.6) lit from above by
    a uniform background read, per bin, the adding-doubling reflection and transmission at mu = 1.

    Geometry: a 40 m x 40 m x 0.5 m box mesh with index-matched boundaries (a medium and no BSDF), so
    the slab is a plane-parallel layer for every path that matters (optical depths 0.75-1.55 across,
    20 m to the sides); a black disk (radius 1 km) 1 m below hides the background's lower half. The
    upper sight line (0.5 m above, looking down) reads R, the lower one (0.25 m below, looking up) T.
    Forward scattering (g > 0) sends less light back than isotropic or backward scattering, so R
    depends on the phase function's orientation (R is 0.073 for g = 0.6, 0.32 for g = -0.6 in bin 0).
    With several bins the collision distances are sampled by spectral MIS (one bin's sigma_t, the pdf
    averaged over bins); bins differ in tau (0.75-1.55) and albedo (0.33-0.97), and a clear bin
    (sigma = 0: R = 0, T = 1) must neither collide nor change the other bin's collision density. No closed form for
    multiple scattering with absorption: doubling_slab is the independent solution. |z| < 4 per bin
    and sight line, with 1e-5 added for the reference's accuracy.
    """
    band = et.Band(400.0, 400.0 + 100.0 * len(coefficients), len(coefficients))
    sigma_s = np.array([c[0] for c in coefficients])
    sigma_a = np.array([c[1] for c in coefficients])
    thickness, g, L = 0.5, 0.6, 1.0
    medium = Medium(absorption=_stepped(sigma_a, band), scattering=_stepped(sigma_s, band), g=g)
    scene = et.Scene(background=L)
    scene.add(et.TriangleMesh.box((40.0, 40.0, thickness)), et.Material(interior=medium),
              et.translate(0.0, 0.0, -0.5 * thickness))
    scene.add(et.Disk(1000.0), et.absorber(), et.translate(0.0, 0.0, -thickness - 1.0))
    views = [(0, et.SightLine(et.translate(0.0, 0.0, 0.5))),
             (1, et.SightLine(et.translate(0.0, 0.0, -thickness - 0.25) @ et.rotate_x(np.pi)))]
    for side, line in views:
        reading = _observe(scene, line, 30000, seed=18 + side, band=band)
        assert reading.counters["medium_collisions"] > 0
        values = np.asarray(reading.spectral_radiance_W_m2_sr_nm)
        errors = np.asarray(reading.spectral_radiance_error_W_m2_sr_nm)
        for b, (s, a) in enumerate(coefficients):
            expected = L * doubling_slab((s + a) * thickness, s / (s + a) if s + a > 0 else 0.0, g, 1.0)[side]
            an.assert_single_z(values[b], np.hypot(errors[b], 1e-5), expected)


# ----------------------------------------------------------------------------------------------------
# Light sampling through a transmitting lobe.


def test_thin_diffuser_lit_from_behind_by_light_sampling():
    """A sight line onto a thin diffusing sheet (R, T) lit from behind by a sphere light reads
    T Ls sin^2(sigma) cos(theta): the sheet's transmitted radiance T E / pi, E = pi Ls sin^2 sigma cos theta
    (the sphere wholly on the far side of the sheet's plane, angular radius sigma, at theta from the
    normal).

    The sheet (disk of radius 10 m, facing +Z) is the only scattering surface; the light (radius 0.1 m,
    0.6 m below, offset sideways) is outside the bounding sphere of the sheet's vertex, and the
    ThinLambertian lobe transmits, so next-event estimation samples lights over the whole sphere: the
    test asserts that light rays are traced at > 0.5 of the sheet's vertices (sampling over the
    hemisphere of the arriving ray would find no light there, and leave the reading to BSDF sampling,
    still unbiased but without light rays). |z| < 4 over 20000 samples.
    """
    R, T, Ls, r_s = 0.3, 0.5, 3.0, 0.1
    x0, c_s = np.array([0.1, -0.2, 0.0]), np.array([0.4, 0.1, -0.6])
    scene = et.Scene()
    scene.add(et.Disk(10.0), et.Material(bsdf=et.ThinLambertian(R, T)))
    scene.add(et.Sphere(r_s), et.emitter(Ls), et.translate(*c_s))
    r = c_s - x0
    sin2, cos = r_s**2 / (r @ r), -r[2] / np.linalg.norm(r)
    assert np.arcsin(np.sqrt(sin2)) < np.arcsin(cos)  # wholly below the sheet's plane
    reading = _observe(scene, et.SightLine(et.translate(*(x0 + [0.0, 0.0, 1.0]))), 20000, seed=20, max_depth=4)
    assert reading.counters["light_rays"] > 0.5 * reading.counters["scatter"]
    an.assert_single_z(reading.radiance_W_m2_sr, reading.radiance_error_W_m2_sr, T * Ls * sin2 * cos * DL)


def test_spectrally_varying_slab_emission_is_seen_per_bin():
    """A non-absorbing slab whose emission steps between two bins (1 and 3 W/m^3/sr/nm) read along its
    normal gives L_b = epsilon_b l in each bin (the emission integral of a clear medium; exact).

    Everything else in the scene is spectrally flat, so the medium's emission spectrum alone must
    keep the observation spectral (a scene judged flat would average the two bins)."""
    band = et.Band(400.0, 600.0, 2)
    thickness = 0.2
    scene = et.Scene()
    scene.add(et.TriangleMesh.box((40.0, 40.0, thickness)),
              et.Material(interior=Medium(emission=_stepped([1.0, 3.0], band))),
              et.translate(0.0, 0.0, -0.5 * thickness))
    reading = _observe(scene, et.SightLine(et.translate(0.0, 0.0, 1.0)), 100, band=band)
    np.testing.assert_allclose(np.asarray(reading.spectral_radiance_W_m2_sr_nm), [0.2, 0.6], rtol=1e-9)
    assert reading.counters["boundary_crossings"] == 2 * 100  # in through the top, out through the bottom


def test_one_point_light_at_the_origin_and_one_delta_sun():
    """A sight line onto a Lambertian floor (z = -1, rho = 0.5) lit by one point light left at the
    default transform (the origin) and one delta sun reads rho / pi (I cos / r^2 + E cos).

    The smallest mix of delta lights: one of each kind, so the light sampler's count of delta
    candidates must add them (a difference would be 0), and a point light without a transform sits
    at the origin. Both are reached only by next-event estimation; rays leaving the floor meet nothing.
    Exact expectation, |z| < 4 (the error comes from choosing between the two lights)."""
    rho, I, E, d_sun = 0.5, 0.7, 0.4, np.array([0.2, -0.3, -1.0])
    x0 = np.array([0.3, 0.2, -1.0])
    scene = et.Scene(lights=[et.PointLight(I), et.DistantLight(E, d_sun)])
    scene.add(et.Disk(20.0), et.lambertian(rho), et.translate(0.0, 0.0, -1.0))
    r = -x0
    expected = rho / np.pi * (I * r[2] / np.linalg.norm(r) / (r @ r) + E * -d_sun[2] / np.linalg.norm(d_sun))
    reading = _observe(scene, et.SightLine(et.translate(*(x0 + [0.0, 0.0, 0.5]))), 20000, seed=21, max_depth=2)
    assert reading.counters["shadow_rays"] > 0
    an.assert_single_z(reading.radiance_W_m2_sr, reading.radiance_error_W_m2_sr, expected * DL)


def test_point_light_through_an_absorbing_slab_on_a_pixel():
    """A 1 mm pixel 2 m under a point light, with an absorbing slab (sigma = 2 /m, 0.5 m thick,
    index-matched) between them, receives P = A I exp(-sigma l) / r^2 (to 1e-6: the pixel's half-width
    subtends 2.5e-4 rad, so cos and path-length corrections are ~1e-7).

    Delta lights reach an aperture only through the irradiance added to each sample, whose shadow ray
    must carry the transmittance of the media it crosses and stop at the light (a black disk 0.5 m
    behind the light must not shadow it); nothing else is in view (the slab does not emit or
    scatter), so every sample is the same: exact. Also: a furnace cut at max_depth counts
    each truncated path once in the counters."""
    I, sigma, l, r = 0.9, 2.0, 0.5, 2.0
    scene = et.Scene(lights=[et.PointLight(I, et.translate(0.0, 0.0, r))])
    scene.add(et.TriangleMesh.box((40.0, 40.0, l)), et.Material(interior=Medium(absorption=sigma)),
              et.translate(0.0, 0.0, 1.0))
    scene.add(et.Disk(50.0), et.absorber(), et.translate(0.0, 0.0, r + 0.5))  # behind the light: no shadow
    pixel = et.Pixel(1e-3, 1e-3, transform=et.rotate_x(np.pi))
    reading = _observe(scene, pixel, 200)
    assert reading.power_W == pytest.approx(pixel.area * I * np.exp(-sigma * l) / r**2 * DL, rel=1e-6)

    furnace = _sphere_furnace(et.Lambertian(0.9), 1.0)
    cut = _observe(furnace, et.Pixel(0.1, 0.1, transform=POSE), 2000, max_depth=3)
    assert cut.truncated_paths > 0 and cut.counters["truncated"] == cut.truncated_paths
