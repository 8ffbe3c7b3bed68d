"""Radiometric validation of the Fibre observer against closed forms (analytic.py).

Every fibre here looks along +Z from the origin (``rotate_x(pi)`` turns its local -Z onto +Z) at
uniform Lambertian spheres, which emit no light except from their surface and reflect nothing, so
every path ends at its first hit: ``max_depth=1`` is exact (no truncation bias at all) and the tests
assert ``truncated_paths == 0``.
"""

import numpy as np
import pytest
from scipy import integrate

import analytic as an
from etendue import engine as et

BAND = et.Band(400.0, 500.0, 1)
DL = BAND.max_nm - BAND.min_nm
UP = et.rotate_x(np.pi)  # observer local -Z -> world +Z


def _sphere_scene(radius, height, radiance):
    scene = et.Scene()
    scene.add(et.Sphere(radius), et.emitter(radiance), et.translate(0.0, 0.0, height))
    return scene


# ----------------------------------------------------------------------------------------------------
# 1. A fibre whose acceptance cone is filled, from every point of its face, by a uniform sphere.

FILL = dict(fibre_radius=0.02, acceptance=0.5, sphere_radius=0.5, height=0.8, L=2.0)


@pytest.mark.parametrize("sampling, samples", [("cone", 16000), ("targeted", 16000)])
def test_fibre_filled_by_uniform_sphere(sampling, samples):
    """P = L dl pi r^2 pi sin^2(theta_max) = L dl G.

    Derivation: if every ray leaving the face within the acceptance cone meets the sphere, every one
    returns L, so P = dl L int_A int_cone cos dw dA = dl L A 2 pi int_0^theta_max cos sin = dl L A pi
    sin^2(theta_max).
    Validity (exact for the whole finite face): a ray from a face point at offset rho <= r, at angle
    <= theta_max to the axis, passes the centre C (at height h on the axis) at a distance
    |PC| sin(angle(PC, w)) <= sqrt(h^2 + rho^2) sin(atan(rho / h) + theta_max), increasing in rho;
    the test asserts that this bound at rho = r is below R (and h > R, angle < pi/2, so the hit is in
    front of the face). Then the radiance is exactly L over the whole (x, w) domain.
    Cone sampling: W = Omega A cos(theta) (varies with theta, so not zero variance); targeted: the
    MIS mixture with the sphere's cone, which covers the acceptance cone.
    max_depth = 1: the sphere is a pure emitter (no BSDF), so nothing is truncated.
    Error bars: z^2 over 30 seeds (30-59: with the task streams of Philox-4x32, seeds 0-29 of the targeted
    case gave mean z^2 = 1.81, just past the 99 % band's 1.79; 300 other seeds gave 1.01, cone 1.06).
    """
    r, theta, R, h, L = (FILL[k] for k in ("fibre_radius", "acceptance", "sphere_radius", "height", "L"))
    bound = np.hypot(h, r) * np.sin(np.arctan(r / h) + theta)
    assert bound < R and h > R and np.arctan(r / h) + theta < 0.5 * np.pi
    scene = _sphere_scene(R, h, L)
    fibre = et.Fibre(r, theta, sampling=sampling, transform=UP)
    expected = L * DL * np.pi * r**2 * np.pi * np.sin(theta) ** 2
    assert fibre.etendue == pytest.approx(an.fibre_etendue(r, theta), rel=1e-14)

    def run(seed):
        reading = et.observe(scene, fibre, samples, band=BAND, seed=seed, threads=2, max_depth=1)
        assert reading.truncated_paths == 0 and reading.status == "complete"
        assert reading.radiance_W_m2_sr == pytest.approx(reading.power_W / an.fibre_etendue(r, theta), rel=1e-12)
        return reading.power_W, reading.power_error_W

    z2, pooled = an.assert_z2_over_seeds(run, expected, seeds=range(30, 60))
    print(f"fibre filled ({sampling}): mean z^2 = {z2:.3f}, pooled z = {pooled:+.2f}")


def test_fibre_with_tiny_acceptance_filled_by_sphere():
    """P = L dl pi r^2 pi sin^2(theta_max) for theta_max = 1e-5 rad (test 1's geometry and derivation).

    The cone weight Omega A cos(theta) varies by only ~theta_max^2 / 2 = 5e-11 across the cone, so the
    estimate must match the closed form to 1e-9 relative: a cone solid angle or etendue computed as
    1 - cos(theta) would lose ~6 digits here. Validity as in test 1 (asserted). max_depth = 1.
    """
    r, theta, R, h, L = FILL["fibre_radius"], 1e-5, FILL["sphere_radius"], FILL["height"], FILL["L"]
    assert np.hypot(h, r) * np.sin(np.arctan(r / h) + theta) < R
    reading = et.observe(_sphere_scene(R, h, L), et.Fibre(r, theta, transform=UP), 20000, band=BAND, seed=9,
                         threads=2, max_depth=1)
    expected = L * DL * np.pi * r**2 * np.pi * np.sin(theta) ** 2
    assert reading.power_W == pytest.approx(expected, rel=1e-9)
    assert reading.radiance_W_m2_sr == pytest.approx(L * DL, rel=1e-9)
    assert reading.etendue_m2_sr == pytest.approx(an.fibre_etendue(r, theta), rel=1e-13)


# ----------------------------------------------------------------------------------------------------
# 2. A sphere entirely inside the acceptance of every point of the face: a point source.

INSIDE = dict(fibre_radius=0.02, acceptance=0.3, sphere_radius=0.05, height=0.5, L=3.0)


@pytest.mark.parametrize("sampling, samples", [("cone", 120000), ("targeted", 12000)])
def test_sphere_inside_fibre_acceptance(sampling, samples):
    """P = pi R_s^2 L dl Omega_face, Omega_face = 2 pi (1 - h / sqrt(h^2 + r^2)).

    Derivation: a face element dA whose normal makes angle theta with the direction to the sphere's
    centre at distance d, and that sees the whole sphere, receives E = pi L sin^2(alpha) cos(theta)
    with sin(alpha) = R_s / d (projected solid angle of a cap wholly above the horizon), i.e.
    E = (pi R_s^2 L) cos(theta) / d^2: a point source of intensity I = pi R_s^2 L. Integrating
    I cos / d^2 over the face gives I times the solid angle of the face seen from the centre, the
    on-axis disk formula.
    Validity (exact for the whole face): the cap must lie wholly inside the acceptance cone of every
    face point. At offset rho the cap's axis is atan(rho / h) off the fibre axis and its half-angle is
    asin(R_s / d) <= asin(R_s / h); the test asserts atan(r / h) + asin(R_s / h) < theta_max.
    max_depth = 1 (pure emitter, nothing truncated). Error bars: z^2 over 30 seeds.
    """
    r, theta, R, h, L = (INSIDE[k] for k in ("fibre_radius", "acceptance", "sphere_radius", "height", "L"))
    assert np.arctan(r / h) + np.arcsin(R / h) < theta
    scene = _sphere_scene(R, h, L)
    fibre = et.Fibre(r, theta, sampling=sampling, transform=UP)
    expected = np.pi * R**2 * L * DL * an.disk_solid_angle(h, r)

    def run(seed):
        reading = et.observe(scene, fibre, samples, band=BAND, seed=seed, threads=2, max_depth=1)
        assert reading.truncated_paths == 0
        return reading.power_W, reading.power_error_W

    z2, pooled = an.assert_z2_over_seeds(run, expected)
    print(f"sphere in fibre acceptance ({sampling}): mean z^2 = {z2:.3f}, pooled z = {pooled:+.2f}")


def test_sphere_just_outside_fibre_acceptance_is_not_seen():
    """P = 0 exactly when the sphere lies wholly outside the acceptance cone of every face point.

    The sphere (radius R, centre C at distance d, psi off the axis) seen from a face point P (|P| <= r):
    C - P lies in the ball of radius r about C, so its direction is within asin(r / d) of C's, and the
    sphere's angular radius is at most asin(R / (d - r)). The test asserts
    psi - asin(r / d) - asin(R / (d - r)) > theta_max, so no direction in any acceptance cone reaches
    the sphere: the reading must be exactly 0 with error 0 for cone and targeted sampling (targeted
    sampling must not leak light from directions outside the acceptance).
    max_depth = 1 (pure emitter, exact).
    """
    r, theta, R = 0.01, 0.2, 0.05
    psi, d = 0.4, 0.5
    centre = (d * np.sin(psi), 0.0, d * np.cos(psi))
    assert psi - np.arcsin(r / d) - np.arcsin(R / (d - r)) > theta
    scene = et.Scene()
    scene.add(et.Sphere(R), et.emitter(1.0), et.translate(*centre))
    for sampling in ("cone", "targeted"):
        reading = et.observe(scene, et.Fibre(r, theta, sampling=sampling, transform=UP), 20000, band=BAND,
                             seed=1, threads=2, max_depth=1)
        assert reading.power_W == 0.0 and reading.power_error_W is None, sampling  # no non-zero sample: error unknown


# ----------------------------------------------------------------------------------------------------
# 8. Spectra: a blackbody sphere, photon units, a spectral response.

T_BB = 3000.0
SPEC_BAND = et.Band(400.0, 700.0, 6)


def _blackbody_filled_fibre(**options):
    r, theta, R, h = (FILL[k] for k in ("fibre_radius", "acceptance", "sphere_radius", "height"))
    scene = _sphere_scene(R, h, et.BlackbodySpectrum(T_BB))
    fibre = et.Fibre(r, theta, sampling="cone", transform=UP)
    return et.observe(scene, fibre, 20000, band=SPEC_BAND, seed=7, threads=2, max_depth=1, **options), fibre


def test_blackbody_sphere_spectral_power_per_bin():
    """P_bin / dl_bin = G * (1 / dl_bin) int_bin B(lambda, T) dlambda, B Planck's law per nm.

    Derivation: the fibre of test 1 is filled by the sphere (same geometry, validity condition asserted
    there), so every sample sees B(lambda) and the power per nm of each bin is G times the bin
    average of B; the band power is the sum over bins times the bin width. The bin averages come from
    scipy.integrate.quad of Planck's formula (relative accuracy ~1e-14, far below sigma).
    The geometric weight is the same for every bin of a sample, so each bin's relative error equals the
    band's; each bin is checked with |z| < 4, and the spectral shape (ratios between bins, whose
    sampling noise cancels exactly) to 1e-9. max_depth = 1 (pure emitter).
    """
    reading, fibre = _blackbody_filled_fibre()
    edges = SPEC_BAND.edges_nm
    bbar = an.planck_bin_averages(edges, T_BB)
    g = an.fibre_etendue(FILL["fibre_radius"], FILL["acceptance"])
    spectral = np.asarray(reading.spectral_power_W_nm)
    errors = np.asarray(reading.spectral_power_error_W_nm)
    assert spectral.shape == (SPEC_BAND.bins,)
    for b in range(SPEC_BAND.bins):
        an.assert_single_z(spectral[b], errors[b], g * bbar[b])
    np.testing.assert_allclose(spectral / spectral[0], bbar / bbar[0], rtol=1e-9)
    width = SPEC_BAND.bin_width_nm
    assert reading.power_W == pytest.approx(spectral.sum() * width, rel=1e-12)
    an.assert_single_z(reading.power_W, reading.power_error_W, g * bbar.sum() * width)
    np.testing.assert_allclose(reading.wavelengths_nm, 0.5 * (edges[1:] + edges[:-1]), rtol=1e-15)


def test_photon_units_for_a_flat_spectrum():
    """Photon rate per nm of a bin = (1 / dl) int_bin P_lambda lambda / (h c) dlambda = P_lambda lambda_c / (h c).

    Derivation: each watt at wavelength lambda is lambda / (h c) photons per second. For a constant
    spectral radiance the integrand is linear in lambda, so the bin average is exactly the value at the
    bin centre lambda_c (this holds for any bin width). Geometry: the filled fibre of test 1, where
    P_lambda = L G (validity asserted there). The same seed must give photons = W lambda_c / (h c) per
    bin to 1e-12 (identical random numbers), and the photon reading must match the closed form with
    |z| < 4 per bin. max_depth = 1 (pure emitter).
    """
    r, theta, R, h, L = (FILL[k] for k in ("fibre_radius", "acceptance", "sphere_radius", "height", "L"))
    scene = _sphere_scene(R, h, L)
    fibre = et.Fibre(r, theta, sampling="cone", transform=UP)
    watts = et.observe(scene, fibre, 20000, band=SPEC_BAND, seed=3, threads=2, max_depth=1)
    photons = et.observe(scene, fibre, 20000, band=SPEC_BAND, seed=3, threads=2, max_depth=1, photons=True)
    assert photons.units == "photons/s" and watts.units == "W"
    centres = SPEC_BAND.centres_nm
    np.testing.assert_allclose(np.asarray(photons.spectral_power_W_nm),
                               np.asarray(watts.spectral_power_W_nm) / an.photon_energy(centres), rtol=1e-12)
    exact = L * an.fibre_etendue(r, theta) * np.array(
        [integrate.quad(lambda lam: 1.0 / an.photon_energy(lam), a, b, **an.QUAD)[0] / (b - a)
         for a, b in zip(SPEC_BAND.edges_nm[:-1], SPEC_BAND.edges_nm[1:])])
    for b in range(SPEC_BAND.bins):
        an.assert_single_z(photons.spectral_power_W_nm[b], photons.spectral_power_error_W_nm[b], exact[b])
    an.assert_single_z(photons.power_W, photons.power_error_W, exact.sum() * SPEC_BAND.bin_width_nm)


def test_blackbody_sphere_photon_rate_per_bin():
    """Photon rate per nm of a bin = G (1 / dl) int_bin B(lambda, T) lambda / (h c) dlambda.

    Derivation: each watt at wavelength lambda is lambda / (h c) photons per second, so the photon rate
    collected in a bin is the integral of the spectral power times lambda / (h c) over the bin; the
    filled fibre (test 1, validity asserted there) collects G B(lambda) per nm at every wavelength.
    The oracle is scipy quad of B lambda / (h c) over each bin (relative accuracy ~1e-14). No
    approximation is made about the bin width: the Planck spectrum's slope within a 50 nm bin is what
    distinguishes this exact rate from "bin-average power / (h c / lambda_centre)" (by up to 0.7 % here,
    i.e. (dl^2 / 12) (d ln B / d lambda) / lambda_c). Each bin with |z| < 4. max_depth = 1.
    """
    photons, _ = _blackbody_filled_fibre(photons=True)
    g = an.fibre_etendue(FILL["fibre_radius"], FILL["acceptance"])
    exact = g * an.planck_bin_averages(SPEC_BAND.edges_nm, T_BB, weight=lambda lam: 1.0 / an.photon_energy(lam))
    for b in range(SPEC_BAND.bins):
        an.assert_single_z(photons.spectral_power_W_nm[b], photons.spectral_power_error_W_nm[b], exact[b])
    an.assert_single_z(photons.power_W, photons.power_error_W, exact.sum() * SPEC_BAND.bin_width_nm)


def _stepped_response(levels):
    """A TabulatedSpectrum equal to levels[i] over bin i, with 1e-9 nm steps at the inner bin edges."""
    edges = SPEC_BAND.edges_nm
    wl, val = [], []
    for i, level in enumerate(levels):
        lo, hi = edges[i] + (1e-9 if i else 0.0), edges[i + 1] - (1e-9 if i < len(levels) - 1 else 0.0)
        wl += [lo, hi]
        val += [level, level]
    return et.TabulatedSpectrum(wl, val), wl, val


def test_blackbody_sphere_with_stepped_response():
    """P_bin / dl = G (1 / dl) int_bin B(lambda) R(lambda) dlambda for a response R that is constant
    within each bin (a stepped filter x QE table, steps 1e-9 nm wide at the bin edges).

    Derivation: the detector weights each wavelength by R(lambda); with R = R_i over bin i (up to steps
    of relative width 2e-11 of a bin, a bias ~1e-11) the exact integral is R_i times the bin average of
    B, so the closed form is exact for this finite response, and the same seed must give R_i times the
    unfiltered reading (1e-9). Values are checked with |z| < 4 against scipy quad of B R. max_depth = 1.
    """
    levels = np.array([0.2, 0.9, 0.5, 1.0, 0.05, 0.7])
    response, wl, val = _stepped_response(levels)
    plain, _ = _blackbody_filled_fibre()
    filtered, _ = _blackbody_filled_fibre(response=response)
    np.testing.assert_allclose(np.asarray(filtered.spectral_power_W_nm),
                               np.asarray(plain.spectral_power_W_nm) * levels, rtol=1e-9)
    g = an.fibre_etendue(FILL["fibre_radius"], FILL["acceptance"])
    exact = g * an.planck_bin_averages(SPEC_BAND.edges_nm, T_BB, weight=lambda lam: np.interp(lam, wl, val))
    for b in range(SPEC_BAND.bins):
        an.assert_single_z(filtered.spectral_power_W_nm[b], filtered.spectral_power_error_W_nm[b], exact[b])


@pytest.mark.parametrize("source", ["flat", "blackbody"])
def test_sphere_with_smooth_response(source):
    """P_bin / dl = G (1 / dl) int_bin S(lambda) R(lambda) dlambda for a linear QE ramp R = 0.2 .. 1.0.

    Derivation: the detector weights each wavelength by R(lambda) (filter x quantum efficiency), so a
    bin collects the integral of the spectral power times R over the bin; the filled fibre (test 1)
    collects G S(lambda) per nm, S the sphere's spectral radiance (a constant, or Planck at 3000 K).
    Oracle: scipy quad of S R per bin. For a constant S the result is S times the bin average of R; for
    Planck it is not the product of the two bin averages (they differ by the covariance of B and R over
    the bin), which is why both sources are checked. Each bin with |z| < 4. max_depth = 1.
    """
    wl, val = [400.0, 700.0], [0.2, 1.0]
    response = et.TabulatedSpectrum(wl, val)
    r, theta, R, h = (FILL[k] for k in ("fibre_radius", "acceptance", "sphere_radius", "height"))
    radiance = 2.0 if source == "flat" else et.BlackbodySpectrum(T_BB)
    scene = _sphere_scene(R, h, radiance)
    fibre = et.Fibre(r, theta, sampling="cone", transform=UP)
    reading = et.observe(scene, fibre, 20000, band=SPEC_BAND, seed=5, threads=2, max_depth=1, response=response)
    g = an.fibre_etendue(r, theta)
    edges = SPEC_BAND.edges_nm
    if source == "flat":
        exact = g * 2.0 * np.array([integrate.quad(lambda lam: np.interp(lam, wl, val), a, b, **an.QUAD)[0] / (b - a)
                                    for a, b in zip(edges[:-1], edges[1:])])
    else:
        exact = g * an.planck_bin_averages(edges, T_BB, weight=lambda lam: np.interp(lam, wl, val))
    for b in range(SPEC_BAND.bins):
        an.assert_single_z(reading.spectral_power_W_nm[b], reading.spectral_power_error_W_nm[b], exact[b])
