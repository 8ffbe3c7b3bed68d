"""Only the effects a scene calls for: skipped stages never run, and skipping changes no result."""

import numpy as np
import pytest

from etendue import engine as et

BAND = et.Band(400.0, 700.0, 6)


def _emitters_and_absorbers():
    scene = et.Scene()
    scene.add(et.Sphere(0.2), et.emitter(et.BlackbodySpectrum(3000.0)), et.translate(0, 0, -2))
    scene.add(et.Rectangle(5, 5), et.absorber(), et.translate(0, 0, -3))
    return scene


def test_emitters_and_absorbers_need_no_bounce():
    """With nothing that reflects, each sample costs one ray: no bounce, no light sampling (counters
    prove the stages never ran), and the readings list them as skipped."""
    reading = et.observe(_emitters_and_absorbers(), et.Fibre(1e-3, 0.2), 50_000, band=BAND)
    assert reading.counters["rays"] == 50_000
    assert reading.counters.get("lambert", 0) == 0 and reading.counters.get("light_rays", 0) == 0
    assert "diffuse reflection" in reading.effects_skipped
    assert "direct lighting (light sampling)" in reading.effects_skipped
    assert "spectral bins" in reading.effects


def test_skipping_equals_the_full_simulation():
    """The same scene plus a Lambertian patch behind the fibre, outside its acceptance: the analysis
    now turns bounces and light sampling on (the full pipeline), and since the patch contributes
    nothing the reading agrees with the lean one within errors (|z| < 4)."""
    lean = et.observe(_emitters_and_absorbers(), et.Fibre(1e-3, 0.2), 100_000, band=BAND, seed=3)
    full_scene = _emitters_and_absorbers()
    full_scene.add(et.Rectangle(0.1, 0.1), et.lambertian(0.5), et.translate(0, 0, 5))  # behind the fibre
    full = et.observe(full_scene, et.Fibre(1e-3, 0.2), 100_000, band=BAND, seed=4)
    assert "diffuse reflection" in full.effects
    z = (lean.power_W - full.power_W) / np.hypot(lean.power_error_W, full.power_error_W)
    assert abs(z) < 4


def test_flat_scene_traces_one_bin_and_equals_spectral_tracing():
    """A scene of constant spectra carries one bin; forcing a spectral weight of 1 everywhere (a
    response table equal to 1) makes it carry every bin: the two readings agree bin by bin to 1e-12
    with the same seed (the same paths, the same constant values)."""
    scene = et.Scene()
    scene.add(et.Sphere(0.2), et.emitter(2.0), et.translate(0, 0, -2))
    scene.add(et.Rectangle(5, 5), et.lambertian(0.3), et.translate(0, 0, -3))
    flat = et.observe(scene, et.Fibre(1e-3, 0.3), 20_000, band=BAND, seed=5)
    ones = et.TabulatedSpectrum([100.0, 2000.0], [1.0, 1.0])
    assert not ones.is_constant
    spectral = et.observe(scene, et.Fibre(1e-3, 0.3), 20_000, band=BAND, seed=5, response=ones)
    assert "spectral bins" not in flat.effects and "spectral bins" in spectral.effects
    np.testing.assert_allclose(flat.spectral_power_W_nm, spectral.spectral_power_W_nm, rtol=1e-12)
    assert flat.power_W == pytest.approx(spectral.power_W, rel=1e-12)


def test_analysis_reads_only_the_scene_description():
    """analyse() takes an explicit Contents: a mirror-only scene (no smooth lobe) bounces without light
    sampling even with emitters to aim at; a Lambertian one samples lights only if there is a target;
    the other flags are passed through to the lists."""
    from etendue.engine.scene.effects import Contents, analyse
    from etendue.engine.spectral.spectrum import Binning

    binning = Binning(BAND)
    mirror, diffuse = et.Mirror(0.9).bind(binning), et.Lambertian(0.5).bind(binning)
    glossy = analyse(Contents(models=(mirror,), light_targets=True, media=False, volume_emission=False,
                              fluorescence=True, bins=1))
    assert glossy.bounces and not glossy.light_sampling
    assert "specular reflection" in glossy.simulated and "fluorescence" in glossy.simulated
    assert "spectral bins" in glossy.skipped and "diffuse reflection" in glossy.skipped
    lit = analyse(Contents(models=(diffuse,), light_targets=True, media=True, volume_emission=True,
                           fluorescence=False, bins=6))
    assert lit.light_sampling and {"participating media", "volume emission", "spectral bins"} <= set(lit.simulated)
    dark = analyse(Contents(models=(diffuse,), light_targets=False, media=False, volume_emission=False,
                            fluorescence=False, bins=6))
    assert dark.bounces and not dark.light_sampling
    nothing = analyse(Contents(models=(), light_targets=True, media=False, volume_emission=False,
                               fluorescence=False, bins=6))
    assert not nothing.bounces and not nothing.light_sampling
