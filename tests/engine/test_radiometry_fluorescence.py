"""Fluorescence: a slab lit only at 400-450 nm glows at 600-700 nm, read in the red band.

Set-up: a Lambertian emitter plane (radiance L = 1 W/m^2/sr/nm in 400-450 nm, 0 elsewhere) lies below
a fluorescent slab (thickness l, index-matched boundaries, 40 m wide) that absorbs sigma_f in
400-450 nm and re-emits the normalised spectrum S (a triangle on 600-700 nm) with quantum yield Phi.
A fibre 1 m above looks straight down with 1e-4 rad acceptance; the observed band (600-700 nm) does
not contain the excitation band, so every bit of the reading needs excitation light traced outside it.

Closed form. At height h above the slab's bottom, the scalar irradiance of the plane seen through the
absorbing slab is E0(h, l') = 2 pi L E_2(sigma_f h) (E_n the exponential integrals), so
    int_0^l E0 dh = (2 pi L / sigma_f) (1/2 - E_3(sigma_f l)),
and the emission epsilon = Phi S(lambda) int sigma_f (l' / lambda) E0 / (4 pi) dl' integrated along
the view (the slab does not absorb in the red) gives
    L(lambda) = Phi (S(lambda) / lambda) (1/2) (1/2 - E_3(sigma_f l)) int_400^450 l' L dl'.
Per bin, S / lambda is averaged over the bin (by scipy quadrature here). Valid for a slab whose width
(40 m) is 200 times its thickness (the plane's irradiance is that of an infinite plane to ~1e-3 of
the grazing directions, which E_2 weighs by exp(-sigma_f h / mu) ~ 0).
"""

import numpy as np
import pytest
from scipy import integrate, special

import analytic as an
from etendue import engine as et
from etendue.engine.media.fluorescence import Fluorescence, _Reciprocal
from etendue.engine.media.medium import Medium

BAND = et.Band(600.0, 700.0, 4)
EXCITATION = et.Band(400.0, 450.0, 5)
PHI, SIGMA, THICKNESS = 0.8, 5.0, 0.2
S_TABLE = ([600.0, 650.0, 700.0], [0.0, 1.0, 0.0])  # normalised by the engine (its integral is 50 nm)


def _scene(red_absorption=0.0, floor_blue_reflectance=0.0):
    """The slab scene; ``red_absorption`` (1/m) makes the slab's host absorb over 600-700 nm only,
    ``floor_blue_reflectance`` makes the emitter plane a Lambertian reflector over 400-450 nm only."""
    scene = et.Scene()
    glow = Fluorescence(EXCITATION, SIGMA, et.TabulatedSpectrum(*S_TABLE), quantum_yield=PHI)
    red = et.TabulatedSpectrum([600.0, 700.0], [red_absorption, red_absorption], outside="zero")
    scene.add(et.TriangleMesh.box((40.0, 40.0, THICKNESS)),
              et.Material(interior=Medium(absorption=red, fluorescence=glow)),
              et.translate(0.0, 0.0, -0.5 * THICKNESS))
    blue = et.TabulatedSpectrum([400.0, 450.0], [1.0, 1.0], outside="zero")
    bsdf = et.Lambertian(blue.scaled(floor_blue_reflectance)) if floor_blue_reflectance else None
    scene.add(et.Rectangle(80.0, 80.0), et.emitter(blue, bsdf=bsdf), et.translate(0.0, 0.0, -THICKNESS - 0.5))
    return scene


def _expected_bins(geometry=0.5 * (0.5 - special.expn(3, SIGMA * THICKNESS))):
    """Per-bin radiance (W/m^2/sr/nm) for the slab's geometry factor (the closed form's by default)."""
    s = et.TabulatedSpectrum(*S_TABLE)
    norm = 50.0
    first_moment = 0.5 * (450.0**2 - 400.0**2)  # int l' L dl' with L = 1
    edges = BAND.edges_nm
    ratio = [integrate.quad(lambda x: s(np.array([x]))[0] / norm / x, a, b, points=[650.0])[0] / (b - a)
             for a, b in zip(edges[:-1], edges[1:])]
    return PHI * np.array(ratio) * geometry * first_moment


def _reading(seed, samples=4000):
    fibre = et.Fibre(1e-5, 1e-4, transform=et.translate(0.0, 0.0, 1.0))
    return et.observe(_scene(), fibre, samples, band=BAND, seed=seed)


def test_fluorescent_slab_band_radiance():
    """Band-integrated radiance against the closed form: mean z^2 over 30 seeds in the chi-square band."""
    expected = _expected_bins().sum() * BAND.bin_width_nm

    def run(seed):
        reading = _reading(seed)
        return reading.radiance_W_m2_sr, reading.radiance_error_W_m2_sr

    an.assert_z2_over_seeds(run, expected)


def test_fluorescent_slab_spectrum_and_effects():
    """Per bin, the pooled spectrum of 8 seeds follows (S / lambda) within 4 sigma; fluorescence is listed as
    simulated, and the excitation-band paths were traced (counter)."""
    readings = [_reading(seed, 8000) for seed in range(100, 108)]
    mean = np.mean([r.spectral_radiance_W_m2_sr_nm for r in readings], axis=0)
    error = np.sqrt(np.sum([r.spectral_radiance_error_W_m2_sr_nm**2 for r in readings], axis=0)) / len(readings)
    expected = _expected_bins()
    assert np.all(np.abs(mean - expected) < 4 * error), (mean, expected, error)
    assert "fluorescence" in readings[0].effects
    assert readings[0].counters["fluorescence_paths"] > 0


def test_fluorescence_input_is_checked():
    """Clear errors: a quantum yield outside [0, 1], an emission spectrum with no area, a fluorescent
    world medium."""
    with pytest.raises(ValueError, match="quantum_yield"):
        Fluorescence(EXCITATION, 1.0, 1.0, quantum_yield=1.5)
    with pytest.raises(ValueError, match="positive integral"):
        Fluorescence(EXCITATION, 1.0, et.TabulatedSpectrum([600.0, 700.0], [0.0, 0.0]))
    glow = Fluorescence(EXCITATION, 1.0, et.TabulatedSpectrum(*S_TABLE))
    with pytest.raises(ValueError, match="fluorescent world medium"):
        et.Scene(medium=Medium(fluorescence=glow), background=1.0).compile(BAND)


def test_one_medium_in_two_bodies_glows_from_both():
    """Two fluorescent slabs crossed by the same ray: one shared Medium object or two equal ones give
    the same reading (within 4 combined sigma): each segment's fluorescence is added, none lost."""
    band = et.Band(600.0, 700.0, 1)

    def scene(shared):
        make = lambda: Medium(fluorescence=Fluorescence(EXCITATION, SIGMA, et.TabulatedSpectrum(*S_TABLE), PHI))  # noqa: E731
        first = make()
        second = first if shared else make()
        s = et.Scene()
        s.add(et.TriangleMesh.box((40.0, 40.0, 0.1)), et.Material(interior=first), et.translate(0.0, 0.0, -0.05))
        s.add(et.TriangleMesh.box((40.0, 40.0, 0.1)), et.Material(interior=second), et.translate(0.0, 0.0, -0.25))
        blue = et.TabulatedSpectrum([400.0, 450.0], [1.0, 1.0], outside="zero")
        s.add(et.Rectangle(80.0, 80.0), et.emitter(blue), et.translate(0.0, 0.0, -0.8))
        return s

    fibre = et.Fibre(1e-5, 1e-4, transform=et.translate(0.0, 0.0, 1.0))
    a, b = (et.observe(scene(shared), fibre, 20000, band=band, seed=1) for shared in (False, True))
    assert abs(a.radiance_W_m2_sr - b.radiance_W_m2_sr) < 4 * np.hypot(a.radiance_error_W_m2_sr,
                                                                        b.radiance_error_W_m2_sr)


def test_fluorescent_slab_absorbing_its_own_glow():
    """The slab's host also absorbs sigma_r = 3 /m over 600-700 nm (not in the excitation band), and the
    fibre reads through a response R = 0.5: per bin R times the closed form with the geometry factor
    (1/2)(1/2 - E_3(sigma_f l)) replaced by (1/2) int_0^l sigma_f E_2(sigma_f h) exp(-sigma_r (l - h)) dh
    (the glow from height h above the bottom crosses l - h of red absorption to the top; scipy quad).

    The re-emission point along each segment is then sampled from the truncated exponential of the
    red attenuation (the clear case samples it uniformly), so its pdf and the attenuation weight are
    what this checks; the response enters through the fluorescence's observed-band factor. Pooled
    over 4 seeds, |z| < 4 per bin and on the band total."""
    sigma_r, response = 3.0, 0.5
    geometry, _ = integrate.quad(lambda h: 0.5 * SIGMA * special.expn(2, SIGMA * h) * np.exp(-sigma_r * (THICKNESS - h)),
                                 0.0, THICKNESS, epsabs=0.0, epsrel=1e-12)
    expected = response * _expected_bins(geometry)
    assert expected.sum() < 0.8 * response * _expected_bins().sum()  # the absorption matters
    fibre = et.Fibre(1e-5, 1e-4, transform=et.translate(0.0, 0.0, 1.0))
    readings = [et.observe(_scene(sigma_r), fibre, 6000, band=BAND, seed=seed, response=et.ConstantSpectrum(response))
                for seed in range(4)]
    mean = np.mean([r.spectral_radiance_W_m2_sr_nm for r in readings], axis=0)
    error = np.sqrt(np.sum([np.square(r.spectral_radiance_error_W_m2_sr_nm) for r in readings], axis=0)) / 4
    assert np.all(np.abs(mean - expected) < 4 * error), (mean, expected, error)
    total = np.mean([r.radiance_W_m2_sr for r in readings])
    total_error = np.sqrt(np.sum([r.radiance_error_W_m2_sr**2 for r in readings])) / 4
    an.assert_single_z(total, total_error, expected.sum() * BAND.bin_width_nm)


def test_fluorescence_settings_at_their_bounds():
    """Messages name the setting; a quantum yield of 0 and an emission spectrum of small area are
    valid (the spectrum is normalised to unit area); the helper 1/lambda and lambda spectra integrate
    exactly and scale."""
    with pytest.raises(ValueError, match="^excitation_band must be a Band$"):
        Fluorescence((400.0, 450.0), 1.0, 1.0)
    with pytest.raises(ValueError, match="^absorption must be finite"):
        Fluorescence(EXCITATION, -1.0, 1.0)
    with pytest.raises(ValueError, match="^emission must be finite"):
        Fluorescence(EXCITATION, 1.0, -1.0)
    dim = Fluorescence(EXCITATION, 1.0, et.TabulatedSpectrum([600.0, 700.0], [0.002, 0.002]), quantum_yield=0.0)
    assert dim.quantum_yield == 0.0 and dim.emission.integral(600.0, 700.0) == pytest.approx(1.0, rel=1e-12)
    assert _Reciprocal(-1).integral(400.0, 500.0) == pytest.approx(np.log(1.25), rel=1e-14)
    assert _Reciprocal(1).integral(400.0, 500.0) == pytest.approx(0.5 * (500.0**2 - 400.0**2), rel=1e-14)
    assert _Reciprocal(-1).scaled(3.0).integral(400.0, 500.0) == pytest.approx(3.0 * np.log(1.25), rel=1e-9)
    with pytest.raises(ValueError, match="^factor must be finite"):
        _Reciprocal(-1).scaled(-1.0)


def test_excitation_paths_that_bounce_off_a_blue_reflecting_floor():
    """The emitter plane also reflects (rho = 0.6) over 400-450 nm and nothing in the red: the reading is
    still the closed form of test_fluorescent_slab_band_radiance.

    No blue light travels down onto the plane (the slab absorbs blue and nothing above emits it), so
    its reflection adds no excitation, and it reflects no red: the closed form is unchanged. What
    changes is the excitation trace: its paths from the slab now meet a reflecting surface and bounce
    (next-event estimation, BSDF sampling, roulette at depth), which must run with the session's
    path-length limit and add nothing. Pooled over 4 seeds, |z| < 4."""
    fibre = et.Fibre(1e-5, 1e-4, transform=et.translate(0.0, 0.0, 1.0))
    readings = [et.observe(_scene(floor_blue_reflectance=0.6), fibre, 4000, band=BAND, seed=seed)
                for seed in range(200, 204)]
    total = np.mean([r.radiance_W_m2_sr for r in readings])
    error = np.sqrt(np.sum([r.radiance_error_W_m2_sr**2 for r in readings])) / 4
    an.assert_single_z(total, error, _expected_bins().sum() * BAND.bin_width_nm)


def test_scene_compiler_builds_the_excitation_scene():
    """Scene.compile compiles each fluorescent medium's excitation scene (its band, no fluorescence of
    its own: no cascades) and keys it by the medium's compiled id; fluorescence=False builds none."""
    scene = _scene()
    compiled = scene.compile(BAND)
    (medium_id, glow), = compiled.fluorescence.items()
    assert medium_id == 1 and compiled.media.fluorescent[medium_id]
    assert glow.excitation.band is EXCITATION and glow.excitation.fluorescence == {}
    assert glow.excitation.bins == EXCITATION.bins and glow.observed.shape == (BAND.bins,)
    assert scene.compile(BAND, fluorescence=False).fluorescence == {}
