"""Radiometry through the scattering models of engine/surfaces, traced by the integrator, against closed forms.

The BSDFs' own sampling, pdfs and reciprocity are tested in test_bsdfs.py; these tests check that the
integrator transports radiance through them correctly: the n^2 rule at refraction, total internal
reflection, multiple reflections between interfaces, Fresnel reflection of conductors, diffuse
transmission, transparency, and next-event estimation + MIS with a glossy (GGX) lobe. Band 500-600 nm,
one bin (every spectrum constant); radiances are band totals (W/m^2/sr).
"""

import numpy as np
import pytest

import analytic as an
from etendue import engine as et

BAND = et.Band(500.0, 600.0, 1)
DL = BAND.max_nm - BAND.min_nm


def _radiance(scene, observer, samples, seed=0, **options):
    reading = et.observe(scene, observer, samples, band=BAND, seed=seed, **options)
    error = reading.radiance_error_W_m2_sr  # None: unknown (no non-zero sample)
    return reading, reading.radiance_W_m2_sr / DL, None if error is None else error / DL


def _glass_sphere(n, radius=1.0, background=1.0):
    scene = et.Scene(background=background)
    scene.add(et.Sphere(radius), et.Material(bsdf=et.Dielectric(n)))
    return scene


@pytest.mark.parametrize("n", [1.33, 1.5, 2.4])
@pytest.mark.parametrize("offset", [0.0, 0.5])
def test_pixel_inside_glass_sphere_reads_n2_L(n, offset):
    """A pixel within R/n of the centre of a lossless glass sphere (index n) in an enclosure of radiance L
    reads n^2 L, exactly.

    Derivation: radiance / n^2 is invariant along rays and conserved at a lossless interface, so in
    equilibrium the radiance inside is n^2 L in every direction. In the tracer each path from the pixel
    meets the surface at an incidence angle with sin(theta) <= r / R < 1/n (the angle stays the same at
    every later hit of the same chord path), so no path is trapped by total internal reflection; at each
    hit it reflects (weight 1, still inside) or refracts out (weight (n_o / n_t)^2 = n^2) and then sees
    L. Every sample is exactly n^2 L and a cosine pixel's samples all have the same weight, so the
    reading equals n^2 L to rounding (1e-12) with no truncated path.
    """
    r = offset / n
    pixel = et.Pixel(1e-4, 1e-4, sampling="cosine", transform=et.translate(r, 0.0, 0.0))
    reading, value, error = _radiance(_glass_sphere(n), pixel, 4000, seed=3)
    assert reading.truncated_paths == 0
    assert value == pytest.approx(n * n, rel=1e-12)
    assert "refraction" in reading.effects and "refraction" not in reading.effects_skipped


def test_total_internal_reflection_traps_tangential_rays():
    """A fibre inside a glass sphere (n = 1.5) at 0.9 R aimed tangentially sees nothing of the outside.

    Every chord of a sphere meets its surface at the same incidence angle, here asin(0.9) = 64 deg
    (+- the fibre's 1 mrad acceptance), past the critical angle asin(1/1.5) = 41.8 deg: total internal
    reflection (Fresnel R = 1) at every hit, so no path ever leaves and every one is cut at max_depth.
    The reading is exactly 0 and every path is reported truncated.
    """
    fibre = et.Fibre(1e-5, 1e-3, transform=et.translate(0.9, 0.0, 0.0) @ et.rotate_x(0.5 * np.pi))
    reading, value, _ = _radiance(_glass_sphere(1.5), fibre, 2000, max_depth=40)
    assert value == 0.0 and reading.radiance_error_W_m2_sr is None
    assert reading.truncated_paths == 2000


@pytest.mark.parametrize("n", [1.5, 3.0])
def test_slab_transmits_one_minus_R_over_one_plus_R(n):
    """A lossless slab (index n, in air) at normal incidence transmits (1 - R) / (1 + R), R = ((n-1)/(n+1))^2.

    Derivation: light crossing the slab is transmitted at both faces (1 - R each) after any even number
    2j of internal reflections: T = (1 - R)^2 sum_j R^(2j) = (1 - R)^2 / (1 - R^2) = (1 - R) / (1 + R).
    Validity: normal incidence (the fibre's acceptance is 1 mrad: R changes by O(theta^2) ~ 1e-7);
    the slab (20 m x 20 m x 0.1 m box mesh) is wide enough that no near-normal path reaches its sides;
    the emitter below (L = 1, facing up) fills the view through it; the observer's side is black, so
    light reflected by the slab adds nothing. The estimator chooses reflection or refraction by R at
    each interface, so readings scatter: mean z^2 over 30 seeds in the chi-square 99 % band.
    """
    R = ((n - 1.0) / (n + 1.0)) ** 2
    scene = et.Scene()
    scene.add(et.TriangleMesh.box((20.0, 20.0, 0.1)), et.Material(bsdf=et.Dielectric(n)))
    scene.add(et.Rectangle(40.0, 40.0), et.emitter(1.0), et.translate(0.0, 0.0, -1.0))
    fibre = et.Fibre(1e-4, 1e-3, transform=et.translate(0.0, 0.0, 1.0))

    def run(seed):
        _, value, error = _radiance(scene, fibre, 3000, seed=seed)
        return value, error

    an.assert_z2_over_seeds(run, (1.0 - R) / (1.0 + R))


@pytest.mark.parametrize("n, k", [(1.0, 6.0), (0.2, 3.0), (2.5, 3.4)])
def test_conductor_normal_incidence(n, k):
    """A smooth conductor seen at normal incidence reflects ((n-1)^2 + k^2) / ((n+1)^2 + k^2) of L.

    A fibre 1 m above a smooth metal plane looks straight down; above it an emitter (L = 1) faces
    down and fills the reflected view. The conductor is a delta lobe of weight F(cos), so every sample
    is F(cos theta) L with theta below the fibre's 0.1 mrad acceptance: F varies by ~1e-8 relative.
    """
    scene = et.Scene()
    scene.add(et.Rectangle(50.0, 50.0), et.Material(bsdf=et.Conductor(n, k)))
    scene.add(et.Rectangle(50.0, 50.0), et.emitter(1.0, two_sided=True), et.translate(0.0, 0.0, 2.0))
    fibre = et.Fibre(1e-5, 1e-4, transform=et.translate(0.0, 0.0, 1.0))
    _, value, _ = _radiance(scene, fibre, 2000)
    expected = ((n - 1.0) ** 2 + k * k) / ((n + 1.0) ** 2 + k * k)
    assert value == pytest.approx(expected, rel=1e-7)


def test_thin_diffuser_transmits_T_L():
    """A thin Lambertian sheet (R, T) over a uniform emitting plane reads T L from the far side.

    The emitter (L = 1, 4 km wide, 1 m below a 4 km sheet) irradiates the sheet with pi L (to 1e-6:
    the planes' extent is 2000 times their gap); the sheet sends T E / pi = T L out of its far side,
    plus nothing reflected back from the emitter (a pure emitter absorbs). A cosine pixel 0.5 m above
    sees that radiance over its whole hemisphere but ~1e-6. Both BSDF lobes are sampled with
    probabilities R/(R+T), T/(R+T), so readings scatter: mean z^2 over 20 seeds. The emitter's bounding
    sphere contains the sheet, so no light sampling runs here: this checks BSDF sampling of the two
    lobes; light sampling through a transmitting lobe is test_validation_transport's thin diffuser lit
    from behind.
    """
    R, T = 0.3, 0.5
    scene = et.Scene()
    scene.add(et.Rectangle(4000.0, 4000.0), et.Material(bsdf=et.ThinLambertian(R, T)))
    scene.add(et.Rectangle(4000.0, 4000.0), et.emitter(1.0), et.translate(0.0, 0.0, -1.0))
    pixel = et.Pixel(1e-3, 1e-3, sampling="cosine", transform=et.translate(0.0, 0.0, 0.5))

    def run(seed):
        _, value, error = _radiance(scene, pixel, 3000, seed=seed)
        return value, error

    an.assert_z2_over_seeds(run, T * (1.0 - 1e-6), seeds=range(20))


def test_transparent_sheet_passes_its_transmittance():
    """A Transparent(t) sheet lets t of the radiance behind it straight through: a cosine pixel reads t L.

    The sheet and the emitter behind it are 4 km wide at 1 m and 2 m, so they fill the pixel's
    hemisphere but ~1e-6 of its projected solid angle; every sample is exactly t L (delta lobe, equal
    weights) where it meets the sheet.
    """
    t = 0.35
    scene = et.Scene()
    scene.add(et.Rectangle(4000.0, 4000.0), et.Material(bsdf=et.Transparent(t)), et.translate(0.0, 0.0, -1.0))
    scene.add(et.Rectangle(4000.0, 4000.0), et.emitter(1.0), et.translate(0.0, 0.0, -2.0))
    pixel = et.Pixel(1e-3, 1e-3, sampling="cosine")
    reading, value, _ = _radiance(scene, pixel, 2000)
    assert value == pytest.approx(t, rel=2e-6)
    assert "transparency" in reading.effects


def _ggx_D(cos_m, alpha):
    """GGX normal distribution of a unit normal with cos(theta_m) (an independent oracle)."""
    c2 = cos_m * cos_m
    return alpha**2 / (np.pi * (c2 * (alpha**2 - 1.0) + 1.0) ** 2)


def _smith_lambda(cos_t, alpha):
    tan2 = (1.0 - cos_t**2) / cos_t**2
    return 0.5 * (np.sqrt(1.0 + alpha**2 * tan2) - 1.0)


def _rough_conductor_f_cos(wo, wi, alpha, F):
    """f cos_i = D F G / (4 cos_o), height-correlated Smith G, for wo and wi (3, m) above +z."""
    h = wo + wi
    h = h / np.linalg.norm(h, axis=0)
    G = 1.0 / (1.0 + _smith_lambda(wo[2], alpha) + _smith_lambda(wi[2], alpha))
    return _ggx_D(h[2], alpha) * F * G / (4.0 * wo[2])


@pytest.mark.parametrize("alpha", [0.1, 0.4])
def test_rough_conductor_under_a_sphere_light(alpha):
    """Radiance of a GGX rough metal lit by a small sphere light: int_light f cos L_e dw, by quadrature.

    Geometry: a metal plane z = 0 (GGX width alpha, n = 0.2, k = 3), a Lambertian sphere light
    (radius 0.05 m, L_e = 1) at (0.4, 0, 1) and a fibre at (-0.4, 0, 1) aimed at the origin with
    1e-5 rad acceptance and 1 um radius, so wo is fixed to 1e-5 rad. The expected radiance is the
    integral of f(wo, wi) cos_i L_e over the light's cone, f = D F G / (4 cos_o cos_i) written out here
    independently of the engine (GGX D, height-correlated Smith G, complex Fresnel F at the half
    vector), by 64 x 64 Gauss-Legendre quadrature in the cone's polar coordinates (the integrand is
    smooth over the 0.05 rad cone). Only the light is seen after one bounce (the plane is the only
    reflector and the light does not reflect), so the reading is that single integral. The
    integrator combines light sampling (projection method) and GGX visible-normal sampling
    by the power heuristic: a wrong eval, pdf or MIS weight biases the mean. 30 seeds, mean z^2.
    """
    n, k = 0.2, 3.0
    centre = np.array([0.4, 0.0, 1.0])
    radius = 0.05
    wo = np.array([-0.4, 0.0, 1.0]) / np.linalg.norm([-0.4, 0.0, 1.0])
    scene = et.Scene()
    scene.add(et.Rectangle(20.0, 20.0), et.Material(bsdf=et.Conductor(n, k, alpha=alpha)))
    scene.add_primitive(et.sphere_light(np.pi * radius**2, radius, et.translate(*centre)))
    fibre = et.Fibre(1e-6, 1e-5, transform=et.look_at((-0.4, 0.0, 1.0), (0.0, 0.0, 0.0)))

    # Quadrature over the light's cone: axis towards the centre, half-angle asin(r / D).
    D = np.linalg.norm(centre)
    axis = centre / D
    cos_max = np.sqrt(1.0 - (radius / D) ** 2)
    x, w = np.polynomial.legendre.leggauss(64)
    cos_t = 0.5 * (1.0 + cos_max) + 0.5 * (1.0 - cos_max) * x
    phi = np.pi * (x + 1.0)
    C, P = np.meshgrid(cos_t, phi, indexing="ij")
    weight = np.outer(0.5 * (1.0 - cos_max) * w, np.pi * w)
    s = np.sqrt(1.0 - C**2)
    u = np.cross(axis, [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    wi = (C[None] * axis[:, None, None] + s[None] * (np.cos(P)[None] * u[:, None, None]
                                                     + np.sin(P)[None] * v[:, None, None])).reshape(3, -1)
    h = wo[:, None] + wi
    h /= np.linalg.norm(h, axis=0)
    eta = complex(n, k)
    cos_h = (wo[:, None] * h).sum(axis=0)
    cos_t_c = np.sqrt(1.0 - (1.0 - cos_h**2) / eta**2)
    rp = (eta * cos_h - cos_t_c) / (eta * cos_h + cos_t_c)
    rs = (cos_h - eta * cos_t_c) / (cos_h + eta * cos_t_c)
    F = 0.5 * (np.abs(rp) ** 2 + np.abs(rs) ** 2)
    f_cos = _rough_conductor_f_cos(np.repeat(wo[:, None], wi.shape[1], axis=1), wi, alpha, F)
    expected = float((f_cos * weight.ravel()).sum())

    def run(seed):
        _, value, error = _radiance(scene, fibre, 4000, seed=seed)
        return value, error

    an.assert_z2_over_seeds(run, expected)


class _Matte(et.Lambertian):
    """A subclass of Lambertian that changes nothing (a user's own name for it)."""


@pytest.mark.parametrize("bsdf, rho, path", [
    (et.Lambertian(0.3), 0.3, "lambert"),
    (_Matte(0.3), 0.3, "lambert"),
    (et.Mix([et.Lambertian(0.6)], [0.5]), 0.3, "lambert"),
    (et.Mix([et.Lambertian(0.25), et.Lambertian(0.5)], [0.5, 0.5]), 0.375, "lambert"),
    (et.Mirror(0.4), 0.4, "mirror"),
    (et.Mix([et.Mirror(0.8)], [0.5]), 0.4, "mirror"),
    (et.Mix([et.Lambertian(0.6), et.Mirror(0.8)], [0.25, 0.25]), 0.35, "scatter"),
])
def test_fast_paths_are_declared_by_the_model(bsdf, rho, path):
    """A plane of reflectance rho in a uniform background L = 1 (a furnace) reads rho L, whichever
    kernel traces it, and the model's own declaration picks the kernel (the reading's stage counters):
    a Lambertian, a subclass of it and a Mix of Lambert lobes (f = sum w_j rho_j / pi) take the Lambert
    fast path, a Mix of one mirror the mirror path, a Mix of both kinds the general bound model.

    Derivation: the 4 km plane fills the lower half of the view of a fibre 1 m above it looking down;
    every point of it sees the background over its upper hemisphere (to 1e-6 sr), so the radiance it
    reflects is rho L (diffuse: rho E / pi with E = pi L; mirror: rho L). Within 4 standard errors
    (diffuse readings scatter by MIS of background and BSDF sampling; mirror ones only by the fibre's
    sample weights, 2e-7 relative).
    """
    scene = et.Scene(background=1.0)
    scene.add(et.Rectangle(4000.0, 4000.0), et.Material(bsdf=bsdf))
    fibre = et.Fibre(1e-5, 1e-3, transform=et.translate(0.0, 0.0, 1.0))
    reading, value, error = _radiance(scene, fibre, 4000, seed=11)
    stages = {stage for stage in ("lambert", "mirror", "scatter") if reading.counters.get(stage, 0) > 0}
    assert stages == {path}
    assert error is not None and abs(value - rho) < 4.0 * error
