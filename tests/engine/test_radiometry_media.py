"""Participating media against closed forms: Beer-Lambert, slab emission, scattering equilibrium, single
scattering of a collimated source, and an absorbing glass slab.

Geometry shared by the slab tests: a slab of thickness l occupies -l < z < 0 (a 40 m x 40 m box mesh,
wide enough that no ray used here leaves through its sides); a fibre 1 m above it looks straight
down. Index-matched boundaries are materials with an interior medium and no BSDF. Band 500-600 nm,
one bin (every spectrum constant); radiances are per nm (band totals / 100 nm).
"""

import numpy as np
import pytest

import analytic as an
from etendue import engine as et
from etendue.engine.media.medium import Medium

BAND = et.Band(500.0, 600.0, 1)
DL = BAND.max_nm - BAND.min_nm


def _slab(scene, thickness, medium, bsdf=None):
    scene.add(et.TriangleMesh.box((40.0, 40.0, thickness)),
              et.Material(bsdf=bsdf, interior=medium), et.translate(0.0, 0.0, -0.5 * thickness))


def _fibre(acceptance):
    return et.Fibre(1e-5, acceptance, transform=et.translate(0.0, 0.0, 1.0))


def _radiance(scene, observer, samples, seed=0, **options):
    reading = et.observe(scene, observer, samples, band=BAND, seed=seed, **options)
    return reading, reading.radiance_W_m2_sr / DL, reading.radiance_error_W_m2_sr / DL


@pytest.mark.parametrize("acceptance", [1e-4, 0.3, 1.2])
def test_thin_emitting_slab_reads_epsilon_l(acceptance):
    """A non-absorbing slab emitting epsilon (W/m^3/sr/nm) read along its normal: L = epsilon l, and a
    fibre of half-angle theta reads 2 epsilon l / (1 + cos theta).

    A ray at angle t to the normal crosses the slab over l / cos t and collects epsilon l / cos t. The
    fibre's reading is the cos-weighted mean over its cone: int eps l / cos(t) cos(t) dw / int cos(t) dw
    = eps l 2 pi (1 - cos theta) / (pi sin^2 theta) = 2 eps l / (1 + cos theta). The emission integral
    is exact per ray and the fibre's cone samples carry weight cos t, so every sample's product is the
    same: the reading matches to 1e-10.
    """
    epsilon, thickness = 3.0, 0.2
    scene = et.Scene()
    _slab(scene, thickness, Medium(emission=epsilon))
    reading, value, _ = _radiance(scene, _fibre(acceptance), 1000)
    expected = 2.0 * epsilon * thickness / (1.0 + np.cos(acceptance))
    assert value == pytest.approx(expected, rel=1e-10)
    assert "volume emission" in reading.effects


@pytest.mark.parametrize("optical_depth", [1e-6, 0.5, 20.0])
def test_emitting_absorbing_slab(optical_depth):
    """An emitting (epsilon) and absorbing (sigma) slab reads L = (epsilon / sigma)(1 - exp(-sigma l)).

    Solution of dL/ds = epsilon - sigma L along the normal from L = 0 (black behind the slab); the
    1e-4 rad fibre changes l by 1e-8 relative. Closed-form emission integral per ray: exact to 1e-6.
    """
    epsilon, thickness = 2.0, 0.1
    sigma = optical_depth / thickness
    scene = et.Scene()
    _slab(scene, thickness, Medium(absorption=sigma, emission=epsilon))
    _, value, _ = _radiance(scene, _fibre(1e-4), 500)
    assert value == pytest.approx(epsilon / sigma * -np.expm1(-optical_depth), rel=1e-6)


@pytest.mark.parametrize("g", [0.0, 0.8, -0.5])
def test_scattering_medium_in_uniform_enclosure_stays_at_L(g):
    """A non-absorbing scattering medium (albedo 1) inside a uniform enclosure of radiance L stays at L.

    Equilibrium: with no absorption and no emission, L = const solves the transfer equation for any
    phase function. In the tracer, a grey medium's collision weight sigma_s T / (sigma_t T) and its
    pass weight T / T are both exactly 1 and every path eventually leaves the box (optical depth 5
    across a 1 m box) to see the background: each sample is exactly L, inside and outside the box.
    """
    scene = et.Scene(background=1.0)
    scene.add(et.TriangleMesh.box((1.0, 1.0, 1.0)), et.Material(interior=Medium(scattering=5.0, g=g)))
    for position in [(0.0, 0.0, 0.0), (0.0, 0.0, 2.0)]:
        pixel = et.Pixel(1e-3, 1e-3, sampling="cosine", transform=et.translate(*position))
        reading, value, _ = _radiance(scene, pixel, 2000)
        assert reading.truncated_paths == 0
        assert value == pytest.approx(1.0, rel=1e-12)
        assert "volume scattering" in reading.effects


@pytest.mark.parametrize("g", [0.0, 0.6])
def test_single_scattering_of_a_collimated_sun(g):
    """Single scattering of a delta sun (irradiance E, zenith angle t_s) by a slab, seen along its normal.

    L = int_0^l sigma_s p(-cos t_s) E exp(-sigma_t s (1 + 1/cos t_s)) ds
      = sigma_s p E (1 - exp(-sigma_t l k)) / (sigma_t k),  k = 1 + 1 / cos t_s,
    with p the Henyey-Greenstein phase function at the scattering angle between the sun's direction of
    travel and the upward view (cos = -cos t_s). Only single scattering is counted: max_depth = 2 cuts
    every path at its second vertex, and the sun is a delta light that phase sampling never reaches, so
    the first collision's next-event estimate (through the slab's top boundary: transmittance of the
    shadow ray across a null boundary) is the whole reading. Collision distances are sampled, so the
    readings scatter: mean z^2 over 30 seeds.
    """
    E, theta_s, thickness = 2.0, 0.7, 1.0
    sigma_a, sigma_s = 0.2, 0.5
    sigma_t = sigma_a + sigma_s
    scene = et.Scene(lights=[et.DistantLight(E, (np.sin(theta_s), 0.0, -np.cos(theta_s)))])
    _slab(scene, thickness, Medium(absorption=sigma_a, scattering=sigma_s, g=g))
    k = 1.0 + 1.0 / np.cos(theta_s)
    cos = -np.cos(theta_s)
    phase = (1 - g * g) / (4 * np.pi * (1 + g * g - 2 * g * cos) ** 1.5)
    expected = sigma_s * phase * E * -np.expm1(-sigma_t * thickness * k) / (sigma_t * k)

    def run(seed):
        _, value, error = _radiance(scene, _fibre(1e-4), 3000, seed=seed, max_depth=2)
        return value, error

    an.assert_z2_over_seeds(run, expected)


def test_absorbing_glass_slab():
    """A glass slab (n = 1.5) with internal transmittance tau at normal incidence transmits
    (1 - R)^2 tau / (1 - R^2 tau^2), R = ((n - 1)/(n + 1))^2.

    Each crossing of the slab multiplies by tau = exp(-sigma l); light that crosses 2j + 1 times
    before leaving downwards-to-upwards gives (1 - R)^2 tau (R tau)^(2j), summed as a geometric series.
    Same set-up as the lossless slab of test_radiometry_surfaces (Fresnel lobe choice by R), with the
    glass's interior an absorbing medium: the refracting boundary switches the path's medium. 30 seeds.
    """
    n, sigma, thickness = 1.5, 3.0, 0.2
    R, tau = ((n - 1) / (n + 1)) ** 2, np.exp(-sigma * thickness)
    scene = et.Scene()
    _slab(scene, thickness, Medium(absorption=sigma), bsdf=et.Dielectric(n))
    scene.add(et.Rectangle(80.0, 80.0), et.emitter(1.0), et.translate(0.0, 0.0, -2.0))

    def run(seed):
        _, value, error = _radiance(scene, _fibre(1e-3), 3000, seed=seed)
        return value, error

    an.assert_z2_over_seeds(run, (1 - R) ** 2 * tau / (1 - R * R * tau * tau))


def test_media_free_scene_never_runs_the_media_stages():
    """A scene without media never traverses boundaries or attenuates shadow rays (counters stay 0),
    and lists participating media among the effects skipped."""
    scene = et.Scene(background=1.0)
    scene.add(et.Sphere(1.0), et.Material(bsdf=et.Dielectric(1.5)))
    reading, _, _ = _radiance(scene, et.Pixel(1e-3, 1e-3, sampling="cosine"), 500)
    assert "participating media" in reading.effects_skipped
    assert reading.counters.get("boundary_crossings", 0) == 0
    assert reading.counters.get("medium_collisions", 0) == 0


def test_invalid_media_are_refused():
    """Clear errors: g outside (-1, 1), negative coefficients, an emitting non-absorbing world medium
    (infinite radiance), an emitting null boundary."""
    with pytest.raises(ValueError, match="g must lie"):
        Medium(scattering=1.0, g=1.0)
    with pytest.raises(ValueError, match="absorption"):
        Medium(absorption=-1.0)
    with pytest.raises(ValueError, match="world medium"):
        et.Scene(medium=Medium(emission=1.0), background=1.0).compile(BAND)
    with pytest.raises(ValueError, match="cannot emit"):
        et.Material(emission=1.0, interior=Medium())


def _adding(a, b, tau):
    """Incoherent adding of two elements (R from above, R' from below, T, T') across a layer of internal
    transmittance tau: the geometric series of the reflections between them."""
    Ra, Ra_, Ta, Ta_ = a
    Rb, Rb_, Tb, Tb_ = b
    denominator = 1.0 - Ra_ * tau * tau * Rb
    return (Ra + Ta * tau * tau * Rb * Ta_ / denominator, Rb_ + Tb_ * tau * tau * Ra_ * Tb / denominator,
            Ta * tau * Tb / denominator, Tb_ * tau * Ta_ / denominator)


def test_absorbing_liquid_touching_a_glass_window():
    """Air | glass (n 1.5, 0.1 m) | absorbing liquid (n 1.33, sigma 2/m, 0.2 m) | air, at normal incidence.

    The glass-liquid interface is one surface (Dielectric(1.33, outside_ior=1.5), interior the liquid,
    exterior the glass's clear medium); the liquid-air face names the liquid as its exterior. The
    expected transmittance combines the three Fresnel interfaces R = ((n1 - n2)/(n1 + n2))^2 by the
    incoherent adding method (all orders of reflection between them), with the liquid's internal
    transmittance tau = exp(-sigma 0.2) on each crossing; radiance leaves and arrives in air, so the
    n^2 factors cancel. Planes 40 m wide, fibre of 1 mrad: normal incidence to 1e-6. 30 seeds.
    """
    liquid = Medium(absorption=2.0)

    def interface(n1, n2):
        R = ((n1 - n2) / (n1 + n2)) ** 2
        return (R, R, 1.0 - R, 1.0 - R)

    stack = _adding(_adding(interface(1.0, 1.5), interface(1.5, 1.33), 1.0), interface(1.33, 1.0),
                    np.exp(-2.0 * 0.2))
    scene = et.Scene()
    scene.add(et.Rectangle(40.0, 40.0), et.Material(bsdf=et.Dielectric(1.5)))
    scene.add(et.Rectangle(40.0, 40.0), et.Material(bsdf=et.Dielectric(1.33, outside_ior=1.5), interior=liquid),
              et.translate(0.0, 0.0, -0.1))
    scene.add(et.Rectangle(40.0, 40.0), et.Material(bsdf=et.Dielectric(1.0, outside_ior=1.33), exterior=liquid),
              et.translate(0.0, 0.0, -0.3))
    scene.add(et.Rectangle(80.0, 80.0), et.emitter(1.0), et.translate(0.0, 0.0, -1.0))

    def run(seed):
        _, value, error = _radiance(scene, _fibre(1e-3), 3000, seed=seed)
        return value, error

    an.assert_z2_over_seeds(run, stack[2])


def test_index_matched_box_of_a_medium_clear_in_the_band_is_invisible():
    """A box whose medium absorbs only outside the observed band (and one of no coefficients at all) is
    still an index-matched boundary: a pixel looking through it at a uniform background reads L."""
    red_only = et.TabulatedSpectrum([650.0, 651.0, 800.0], [0.0, 5.0, 5.0], outside="zero")
    for medium in (Medium(), Medium(absorption=red_only)):
        scene = et.Scene(background=1.0)
        scene.add(et.TriangleMesh.box((1.0, 1.0, 1.0)), et.Material(interior=medium))
        pixel = et.Pixel(1e-3, 1e-3, sampling="cosine", transform=et.translate(0.0, 0.0, 2.0))
        _, value, _ = _radiance(scene, pixel, 500)
        assert value == pytest.approx(1.0, rel=1e-12)


def test_world_medium_clear_in_some_bins_and_an_empty_scene():
    """A world medium that absorbs only in red: the clear bins see the background (L = 1 exactly), the
    absorbing ones nothing (an infinite path); a scattering world with no primitive at all runs (its
    rays collide forever and are cut at max_depth) without error."""
    band = et.Band(500.0, 700.0, 2)
    red = et.TabulatedSpectrum([600.0, 601.0, 800.0], [0.0, 0.1, 0.1], outside="zero")
    scene = et.Scene(background=1.0, medium=Medium(absorption=red))
    reading = et.observe(scene, et.Pixel(1e-3, 1e-3, sampling="cosine"), 500, band=band)
    np.testing.assert_allclose(reading.spectral_radiance_W_m2_sr_nm, [1.0, 0.0], rtol=1e-12, atol=0)
    empty = et.Scene(background=1.0, medium=Medium(scattering=0.5))
    reading = et.observe(empty, et.Pixel(1e-3, 1e-3), 200, band=band, max_depth=20)
    assert reading.radiance_W_m2_sr == 0.0 and reading.truncated_paths == 200
