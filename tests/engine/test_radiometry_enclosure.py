"""Closed enclosures: uniform emitting cavities (zero-variance cases) and white furnaces.

In a closed cavity whose walls all emit radiance L (and absorb), every ray from any interior point
returns exactly L, so the radiance field is L everywhere and the irradiance on any interior surface
element is pi L. Observers inside must read radiance L * dl (band-integrated), i.e. power
G L dl. With cosine pixel sampling the weight is pi A for every sample, so every sample is exactly
pi A L dl: the reading has zero variance and must match to 1e-12, with a reported error of ~0. The
other strategies (uniform hemisphere: W = 2 pi A cos, cone: W = Omega A cos, targeted: a mixture pdf)
have non-constant weights, so they are only unbiased, and are checked with |z| < 4.

With Lambertian walls of reflectance rho that also emit L, the radiance solves L_tot = L + rho L_tot
everywhere (the irradiance on a wall is pi L_tot and it reflects rho L_tot), so L_tot = L / (1 - rho):
the white furnace. A path's vertex k carries rho^(k-1) L, so truncating at max_depth D drops
rho^D / (1 - rho) L, a relative fraction rho^D of the total.
"""

import numpy as np
import pytest

import analytic as an
from etendue import engine as et

BAND = et.Band(400.0, 500.0, 1)
DL = BAND.max_nm - BAND.min_nm
L = 1.7
# An interior pose that is neither centred nor axis-aligned.
POSE = et.translate(0.3, -0.2, 0.1) @ et.rotate_z(0.4) @ et.rotate_y(1.0) @ et.rotate_x(0.3)


def _sphere_cavity(material, radius=1.0):
    scene = et.Scene()
    scene.add(et.Sphere(radius), material)
    return scene


def _cube_vertices_triangles(half=1.0, inward=True):
    """A closed cube mesh; every triangle's right-hand-rule normal points inwards (or outwards)."""
    v = np.array([[x, y, z] for x in (-half, half) for y in (-half, half) for z in (-half, half)], dtype=float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    triangles = []
    for a, b, c, d in quads:
        for tri in ((a, b, c), (a, c, d)):
            n = np.cross(v[tri[1]] - v[tri[0]], v[tri[2]] - v[tri[0]])
            centroid = v[list(tri)].mean(axis=0)
            points_in = np.dot(n, -centroid) > 0
            triangles.append(tri if points_in == inward else (tri[0], tri[2], tri[1]))
    return v, np.array(triangles, dtype=np.int64)


def _cube_cavity(material):
    v, t = _cube_vertices_triangles()
    normals = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    assert np.all(np.einsum("ij,ij->i", normals, -v[t].mean(axis=1)) > 0)  # all normals point inwards
    scene = et.Scene()
    scene.add(et.TriangleMesh(v, t), material)
    return scene


def _observe(scene, observer, samples, seed=0, max_depth=1, **kw):
    reading = et.observe(scene, observer, samples, band=BAND, seed=seed, threads=2, max_depth=max_depth, **kw)
    assert reading.status == "complete"
    return reading


# ----------------------------------------------------------------------------------------------------
# Zero-variance cases.


@pytest.mark.parametrize("cavity", ["sphere, two-sided emitter", "cube mesh, one-sided inward emitter"])
def test_cosine_pixel_in_uniform_cavity_is_exact(cavity):
    """P = pi A L dl exactly and radiance = L dl; the reported error is ~0 (zero-variance estimator).

    Derivation: see the module docstring: every cosine-sampled ray from inside a closed uniformly
    emitting cavity returns L and carries weight A cos / (cos / pi) = pi A.
    Validity: the cavity is closed (a sphere; a watertight 12-triangle cube whose triangle normals are
    all asserted to point inwards, so its one-sided emission faces the interior), the pixel lies
    inside it, the walls emit L and reflect nothing (max_depth = 1 is exact; nothing is truncated).
    A ray escaping through a crack of the mesh would return 0 and break the 1e-12 agreement.
    """
    material = et.emitter(L, two_sided=True) if cavity.startswith("sphere") else et.emitter(L)
    scene = _sphere_cavity(material) if cavity.startswith("sphere") else _cube_cavity(material)
    pixel = et.Pixel(0.1, 0.07, sampling="cosine", transform=POSE)
    reading = _observe(scene, pixel, 100000, seed=5)
    expected = np.pi * pixel.area * L * DL
    assert reading.truncated_paths == 0
    assert reading.power_W == pytest.approx(expected, rel=1e-12)
    assert reading.power_error_W <= 1e-12 * expected
    assert reading.radiance_W_m2_sr == pytest.approx(L * DL, rel=1e-12)
    assert reading.radiance_error_W_m2_sr <= 1e-12 * L * DL


def test_sight_line_and_camera_in_uniform_cavity_read_L():
    """Radiance = L dl exactly for a sight line and for every pixel of a pinhole camera inside the cavity.

    Both estimate radiance along rays with weight 1; every ray meets the wall, which emits L:
    zero variance, so 1e-12 (the error must be ~0 as well). max_depth = 1 (pure emitter).
    """
    scene = _sphere_cavity(et.emitter(L, two_sided=True))
    line = _observe(scene, et.SightLine(POSE), 1000)
    assert line.power_W is None
    assert line.radiance_W_m2_sr == pytest.approx(L * DL, rel=1e-12)
    assert line.radiance_error_W_m2_sr <= 1e-12 * L * DL
    camera = _observe(scene, et.PinholeCamera((5, 4), 1.2, POSE), 16)
    image = np.asarray(camera.radiance_W_m2_sr)
    assert image.shape == (4, 5)
    np.testing.assert_allclose(image, L * DL, rtol=1e-12)
    assert np.all(np.asarray(camera.radiance_error_W_m2_sr) <= 1e-12 * L * DL)


@pytest.mark.parametrize("sampling", ["cosine", "targeted"])
def test_pixel_under_uniform_sky_is_exact(sampling):
    """P = pi A L_sky dl exactly under a uniform background and nothing else (zero variance).

    A uniform background is a cavity at infinity: every ray escapes and returns L_sky. Cosine sampling
    has constant weight pi A, so every sample is pi A L_sky dl; targeted sampling has no targetable
    emitter here (a background is not a light-sampling candidate), so its mixture reduces to the pixel's
    own cosine distribution (c = 0) and is zero-variance too. 1e-12, error ~0. max_depth = 1.
    """
    scene = et.Scene(background=L)
    pixel = et.Pixel(0.2, 0.1, sampling=sampling, transform=POSE)
    reading = _observe(scene, pixel, 20000, seed=1)
    expected = np.pi * pixel.area * L * DL
    assert reading.power_W == pytest.approx(expected, rel=1e-12)
    assert reading.power_error_W <= 1e-12 * expected


def test_one_sided_sphere_seen_from_inside_is_dark():
    """P = 0 exactly: a one-sided emitting sphere emits along its outward normal, so its inside is dark.

    Every interior ray meets the inner (back) face, which neither emits (one-sided) nor reflects.
    max_depth = 1: the sphere has no BSDF, so nothing can be truncated.
    """
    scene = _sphere_cavity(et.emitter(L))
    reading = _observe(scene, et.Pixel(0.1, 0.1, sampling="cosine", transform=POSE), 5000)
    assert reading.power_W == 0.0 and reading.power_error_W is None  # no non-zero sample: error unknown


# ----------------------------------------------------------------------------------------------------
# Unbiased but not zero-variance strategies in the same cavity.


@pytest.mark.parametrize("make", [
    lambda: et.Pixel(0.1, 0.07, sampling="uniform", transform=POSE),
    lambda: et.Pixel(0.1, 0.07, sampling="targeted", transform=POSE),
    lambda: et.Fibre(0.01, 0.4, sampling="cone", transform=POSE),
    lambda: et.Fibre(0.01, 0.4, sampling="targeted", transform=POSE),
], ids=["pixel-uniform", "pixel-targeted", "fibre-cone", "fibre-targeted"])
def test_other_strategies_in_uniform_cavity(make):
    """P = G L dl (G = pi A for a pixel, pi A sin^2(theta_max) for a fibre): unbiased strategies.

    Derivation: the radiance is L in every direction (module docstring), so P = L dl int_A int cos dw dA
    = G L dl. The uniform and cone weights vary with the sampled direction (2 pi A cos, Omega A cos),
    so those readings have a real error bar; targeted sampling from inside the emitter's bounding
    sphere may have no cone to aim at and fall back to the observer's own distribution (the cosine
    one is then zero-variance). Each reading is checked with |z| < 4 (with a 1e-12 relative floor for
    rounding, see analytic.assert_single_z). max_depth = 1 (pure emitter; nothing truncated).
    """
    observer = make()
    scene = _sphere_cavity(et.emitter(L, two_sided=True))
    reading = _observe(scene, observer, 20000, seed=2)
    assert reading.truncated_paths == 0
    an.assert_single_z(reading.power_W, reading.power_error_W, observer.etendue * L * DL)


# ----------------------------------------------------------------------------------------------------
# White furnaces.

RHO = 0.5
FURNACE_DEPTH = 64  # truncation drops a fraction RHO**64 ~ 5e-20 of the radiance


@pytest.mark.parametrize("cavity", ["sphere", "cube"])
@pytest.mark.parametrize("make", [
    lambda: et.Pixel(0.1, 0.07, sampling="cosine", transform=POSE),
    lambda: et.Fibre(0.01, 0.4, sampling="cone", transform=POSE),
], ids=["pixel", "fibre"])
def test_white_furnace(cavity, make):
    """Radiance = L dl / (1 - rho), P = G L dl / (1 - rho), for Lambertian walls (rho = 0.5) that emit L.

    Derivation: in the module docstring (L_tot = L + rho L_tot). It holds for any closed cavity and any
    interior observer. What it exercises is BSDF (cosine) sampling and Russian roulette at every bounce:
    the observer and every wall point lie inside (or on) the one emitter's bounding sphere, so the
    projection method rarely offers a cone (measured: light rays at ~10 % of the sphere's vertices, from
    wall points that round to just outside it, and none in the cube). Next-event estimation and its MIS
    weights are tested by test_validation_transport's furnace of tiles.
    Validity: sphere (two-sided emission) or closed inward-facing cube mesh (one-sided emission inwards;
    Lambertian reflection on the side light comes from). max_depth = 64: the truncated fraction
    rho^64 = 5e-20 is far below 0.1 sigma (sigma ~ 1e-3 relative). Single run, |z| < 4.
    """
    if cavity == "sphere":
        scene = _sphere_cavity(et.emitter(L, two_sided=True, bsdf=et.Lambertian(RHO)))
    else:
        scene = _cube_cavity(et.emitter(L, bsdf=et.Lambertian(RHO)))
    observer = make()
    reading = _observe(scene, observer, 40000, seed=3, max_depth=FURNACE_DEPTH)
    expected = observer.etendue * L * DL / (1.0 - RHO)
    assert RHO**FURNACE_DEPTH * expected < 1e-3 * reading.power_error_W
    an.assert_single_z(reading.power_W, reading.power_error_W, expected)
    an.assert_single_z(reading.radiance_W_m2_sr, reading.radiance_error_W_m2_sr, L * DL / (1.0 - RHO))


@pytest.mark.parametrize("make", [
    lambda: et.Pixel(0.1, 0.07, sampling="cosine", transform=POSE),
    lambda: et.Fibre(0.01, 0.4, sampling="cone", transform=POSE),
], ids=["pixel", "fibre"])
def test_white_furnace_without_light_sampling(make):
    """Radiance = L dl / (1 - rho) with the walls not targeted (target=False): pure BSDF path tracing.

    Same closed form as test_white_furnace; with no light-sampling candidate the integrator must fall
    back to BSDF sampling with MIS weight 1. max_depth = 64 (truncated fraction 5e-20). |z| < 4.
    """
    scene = et.Scene()
    scene.add(et.Sphere(1.0), et.emitter(L, two_sided=True, bsdf=et.Lambertian(RHO)), target=False)
    observer = make()
    reading = _observe(scene, observer, 40000, seed=4, max_depth=FURNACE_DEPTH)
    assert reading.counters.get("light_rays", 0) == 0
    an.assert_single_z(reading.power_W, reading.power_error_W, observer.etendue * L * DL / (1.0 - RHO))


def test_spectral_white_furnace():
    """Per bin: radiance L / (1 - rho_i) for walls whose reflectance is rho_i = 0.2 .. 0.8 over bin i.

    Derivation: the furnace equation holds wavelength by wavelength; with rho constant within each bin
    (a stepped table, steps 1e-9 nm wide at the inner bin edges, a bias ~1e-11) the bin average of
    L / (1 - rho(lambda)) is exactly L / (1 - rho_i). Russian roulette uses the largest bin's
    throughput, so every bin keeps an unbiased estimate. max_depth = 200: the truncated fraction is at
    most 0.8^200 = 4e-20. Each bin |z| < 4.
    """
    band = et.Band(400.0, 600.0, 4)
    levels = np.array([0.2, 0.4, 0.6, 0.8])
    edges = band.edges_nm
    wl, val = [], []
    for i, level in enumerate(levels):
        wl += [edges[i] + (1e-9 if i else 0.0), edges[i + 1] - (1e-9 if i < 3 else 0.0)]
        val += [level, level]
    scene = _sphere_cavity(et.emitter(L, two_sided=True, bsdf=et.Lambertian(et.TabulatedSpectrum(wl, val))))
    pixel = et.Pixel(0.1, 0.07, sampling="cosine", transform=POSE)
    reading = et.observe(scene, pixel, 40000, band=band, seed=6, threads=2, max_depth=200)
    expected = pixel.etendue * L / (1.0 - levels)
    for b in range(4):
        an.assert_single_z(reading.spectral_power_W_nm[b], reading.spectral_power_error_W_nm[b], expected[b])
    an.assert_single_z(reading.power_W, reading.power_error_W, expected.sum() * band.bin_width_nm)


def test_blackbody_cavity_reads_planck_exactly():
    """Per bin: P / dl = pi A B_bar_i exactly (zero variance), B_bar_i the bin average of Planck's law.

    A closed cavity whose walls emit Planck radiance B(lambda, T) is a blackbody cavity; a cosine pixel
    inside has weight pi A for every sample and every ray returns B, so each bin's power per nm is
    exactly pi A times the bin average of B (scipy quad of Planck's formula, relative ~1e-14; the
    engine integrates it by Gauss-Legendre). 1e-10 relative per bin, error ~0. max_depth = 1.
    """
    band = et.Band(380.0, 780.0, 8)
    T = 2500.0
    scene = _sphere_cavity(et.emitter(et.BlackbodySpectrum(T), two_sided=True))
    pixel = et.Pixel(0.1, 0.07, sampling="cosine", transform=POSE)
    reading = et.observe(scene, pixel, 5000, band=band, seed=7, threads=2, max_depth=1)
    expected = np.pi * pixel.area * an.planck_bin_averages(band.edges_nm, T)
    np.testing.assert_allclose(np.asarray(reading.spectral_power_W_nm), expected, rtol=1e-10)
    assert np.all(np.asarray(reading.spectral_power_error_W_nm) <= 1e-12 * expected)
    assert reading.power_W == pytest.approx(expected.sum() * band.bin_width_nm, rel=1e-10)
