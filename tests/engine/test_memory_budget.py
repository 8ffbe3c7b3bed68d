"""Memory known before the run: the session's estimate against tracemalloc, the budget (issue 14).

tracemalloc sees numpy's allocations (the accumulator, the tasks' ray and spectral arrays, the
reading), which is what scales with bins x rays x pixels; Embree's scene memory is outside it and
does not depend on those settings.
"""

import tracemalloc

import pytest

from etendue import engine as et


def _scene():
    """A blackbody sphere over a grey Lambertian floor: spectra in every bin, one bounce and light
    sampling, so the integrator's per-bin arrays are all used."""
    scene = et.Scene()
    scene.add(et.Sphere(0.1), et.emitter(et.BlackbodySpectrum(3000.0)), et.translate(0, 0, -1))
    scene.add(et.Rectangle(10, 10), et.lambertian(et.TabulatedSpectrum([300, 900], [0.2, 0.8])),
              et.translate(0, 0, -2))
    return scene


def _peak(session, samples, **options):
    tracemalloc.start()
    try:
        session.run(samples, **options)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize("observer, bins, samples, options", [
    (et.Fibre(1e-3, 0.3), 200, 4096, {}),
    (et.CCDArray((32, 32), 0.1, 0.1), 40, 8, {}),
    (et.CCDArray((32, 32), 0.1, 0.1), 40, 32, {"quasi_random": True}),
])
def test_estimate_bounds_the_measured_peak(observer, bins, samples, options):
    """The estimate is at least the peak tracemalloc measures and at most 5 times it (it assumes every
    ray scatters with all bins; measured 1.1-4.9x)."""
    session = et.Session(_scene(), observer, band=et.Band(400, 700, bins), threads=2, **options)
    peak = _peak(session, samples)
    assert peak <= session.memory_estimate(samples) <= 5 * peak


def test_many_bins_lower_the_batch_so_memory_does_not_grow_with_bins_times_rays():
    """The issue's fibre of 10,000 bins (16 GB before): rays per task fall as 1 / bins (to 256), so the
    estimate stays under 1 GiB; 1,000 bins measure under their estimate too."""
    wide = et.Session(_scene(), et.Fibre(1e-3, 0.3), band=et.Band(400, 700, 10_000))
    assert wide.batch == 256 and wide.memory_estimate() < 2**30
    session = et.Session(_scene(), et.Fibre(1e-3, 0.3), band=et.Band(400, 700, 1000), threads=1)
    assert _peak(session, 2 * session.batch) <= session.memory_estimate() < 2**29


def test_budget_lowers_the_batch_and_the_run_keeps_within_it():
    """A budget below the default batch's estimate halves the batch until it fits; the run's measured
    peak is then within the budget."""
    observer, band = et.CCDArray((32, 32), 0.1, 0.1), et.Band(400, 700, 40)
    default = et.Session(_scene(), observer, band=band, threads=2)
    budget = default.memory_estimate() / 3
    lowered = et.Session(_scene(), observer, band=band, threads=2, memory_budget=budget)
    assert lowered.batch < default.batch and lowered.memory_estimate() <= budget
    assert _peak(lowered, 64) <= budget


def test_beyond_the_budget_is_refused_naming_the_settings():
    observer = et.CCDArray((4096, 4096), 0.1, 0.1)
    with pytest.raises(ValueError, match=r"4096 x 4096 pixels, 40 bins.*memory_budget.*bins or the pixels"):
        et.Session(_scene(), observer, band=et.Band(400, 700, 40), memory_budget=2**30)
    with pytest.raises(ValueError, match="memory_budget"):
        et.Session(_scene(), observer, band=et.Band(400, 700, 40), memory_budget="1e9")
