"""Reading plots hold what they say: the plotted data read back from the matplotlib figures.

Records are written by hand (the readings.json format of README.md) or come from a real observation;
every check compares a figure's artists (step patches, images, colour bars, titles) with the record's
numbers, never pixels.
"""

import numpy as np
import pytest
from matplotlib.colors import LogNorm

from etendue import engine as et
from etendue.engine.report import plots


def _spectrum_record(**changes):
    """A fibre record of 4 bins over 400-480 nm (20 nm each): P = sum(S) 20 nm, sigma_P = sqrt(sum e^2) 20 nm."""
    spectrum = [1.0e-6, 2.0e-6, 4.0e-6, 3.0e-6]
    error = [1.0e-8, 2.0e-8, None, 3.0e-8]
    record = {"name": "Probe", "kind": "fibre", "units": "W", "band_nm": [400.0, 480.0], "bins": 4,
              "wavelengths_nm": [410.0, 430.0, 450.0, 470.0], "spectral_power_W_nm": spectrum,
              "spectral_power_error_W_nm": error, "power_W": 2.0e-4, "power_error_W": None,
              "status": "partial", "samples": 5000, "samples_requested": 10000, "stopped_by": "time limit"}
    record.update(changes)
    return record


def _steps(figure):
    """The (values, edges, baseline) of the step patches of the figure's axes: [error band, line]."""
    from matplotlib.patches import StepPatch

    return [p.get_data() for p in figure.axes[0].patches if isinstance(p, StepPatch)]


def test_spectrum_plot_holds_the_bins_their_error_band_and_the_total(tmp_path):
    """The step line is the record's spectrum on the bin edges 400, 420, 440, 460, 480 nm; the band runs
    from S - e to S + e per bin with a gap (NaN) where the error is null; the title gives P and says its
    error is unknown; the corner says partial (time limit) and 5,000 of 10,000 samples; W/nm on y."""
    record = _spectrum_record()
    figure = plots.spectrum_figure(record)
    band, line = _steps(figure)
    edges = np.array([400.0, 420.0, 440.0, 460.0, 480.0])
    np.testing.assert_array_equal(line.edges, edges)
    np.testing.assert_array_equal(line.values, [1.0e-6, 2.0e-6, 4.0e-6, 3.0e-6])
    np.testing.assert_allclose(band.values, [1.01e-6, 2.02e-6, np.nan, 3.03e-6], rtol=1e-15)
    np.testing.assert_allclose(band.baseline, [0.99e-6, 1.98e-6, np.nan, 2.97e-6], rtol=1e-15)
    axes = figure.axes[0]
    assert axes.get_ylabel() == "spectral power (W/nm)" and axes.get_xlabel() == "wavelength (nm)"
    assert "P = 0.0002 ± unknown W" in figure.get_suptitle() and "400-480 nm" in figure.get_suptitle()
    corner = axes.get_title(loc="right")
    assert "status: partial (time limit)" in corner and "samples: 5,000 of 10,000" in corner
    legend = [t.get_text() for t in axes.get_legend().get_texts()]
    assert "error unknown in 1 of 4 bins" in legend
    # median of e/S over the bins with a known error: 1 %, 1 %, 1 %
    assert "± 1 standard error (median 1 % of the bin)" in legend
    path = tmp_path / "Probe_spectrum.png"
    path.write_bytes(plots.png(figure))
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_spectrum_plot_in_photons_and_of_a_complete_reading():
    """Photon counting labels the axis photons/s/nm and the total N; a complete reading's total and
    error (P = 5e-3 +/- 2e-5) appear in the title and the corner is not marked."""
    record = _spectrum_record(units="photons/s", status="complete", samples=10000, stopped_by=None,
                              power_W=5.0e-3, power_error_W=2.0e-5,
                              spectral_power_error_W_nm=[1.0e-8, 2.0e-8, 3.0e-8, 4.0e-8])
    figure = plots.spectrum_figure(record)
    axes = figure.axes[0]
    assert axes.get_ylabel() == "spectral photon rate (photons/s/nm)"
    assert "N = 0.005 ± 2e-05 photons/s" in figure.get_suptitle()
    assert axes.get_title(loc="right") == "status: complete\nsamples: 10,000"
    band, _ = _steps(figure)
    assert np.all(np.isfinite(band.values))


@pytest.mark.parametrize("status", ["failed", "not run"])
def test_spectrum_plot_of_an_observer_that_did_not_run_says_so(status):
    """A failed entry (name, status, error: no numbers) gives a figure naming its status and error."""
    figure = plots.spectrum_figure({"name": "Probe", "status": status, "error": "Probe: radius must be > 0"})
    texts = [t.get_text() for t in figure.axes[0].texts]
    assert texts == [f"nothing to plot: {status}\nProbe: radius must be > 0"] and not _steps(figure)


def test_spectrum_plot_of_a_real_reading_holds_its_record():
    """A fibre over an emitting sphere (4 bins): the plot's line and band are the record's spectrum +/-
    its errors, and its title the record's total."""
    scene = et.Scene()
    scene.add(et.Sphere(0.1), et.emitter(et.BlackbodySpectrum(3000.0)), et.translate(0.0, 0.0, -2.0))
    reading = et.observe(scene, et.Fibre(1e-3, np.radians(5.0), sampling="targeted"), samples=20000,
                         band=et.Band(400.0, 700.0, 4), seed=3)
    record = reading.record("Fibre")
    figure = plots.spectrum_figure(record)
    band, line = _steps(figure)
    spectrum, error = np.array(record["spectral_power_W_nm"]), np.array(record["spectral_power_error_W_nm"])
    np.testing.assert_array_equal(line.values, spectrum)
    np.testing.assert_array_equal(line.edges, [400.0, 475.0, 550.0, 625.0, 700.0])
    np.testing.assert_allclose(band.values - band.baseline, 2 * error, rtol=1e-12)
    assert f"P = {record['power_W']:.5g} ± {record['power_error_W']:.2g} W" in figure.get_suptitle()


def _map_record():
    return {"name": "Sensor", "kind": "ccd", "units": "W", "power_W": 0.5, "power_error_W": 0.01,
            "status": "complete", "samples": 64}


def test_power_map_plot_holds_the_map_its_relative_error_and_the_total():
    """A 3 x 2 map (row 0 at the top): the left image is the power in W with its colour bar, the right
    one sigma/P (grey, NaN, where P = 0); extents in mm centred on the array (pixels 1 x 2 mm); the
    title gives the pixel size and the record's total."""
    power = np.array([[1.0, 2.0, 3.0], [4.0, 0.0, 6.0]]) * 1e-3
    error = np.array([[1.0, 1.0, 1.0], [2.0, 1.0, 3.0]]) * 1e-4
    figure = plots.power_map_figure(_map_record(), power, error, (1e-3, 2e-3), scale="linear")
    power_axes, error_axes = figure.axes[:2]
    shown = power_axes.images[0]
    np.testing.assert_array_equal(shown.get_array().filled(np.nan), power)
    assert shown.origin == "upper" and not isinstance(shown.norm, LogNorm)
    assert (shown.norm.vmin, shown.norm.vmax) == (0.0, 6e-3)
    np.testing.assert_allclose(shown.get_extent(), [-1.5, 1.5, -2.0, 2.0])  # mm: 3 x 1 mm by 2 x 2 mm
    expected = np.array([[0.1, 0.05, 1 / 30], [0.05, np.nan, 0.05]])
    np.testing.assert_allclose(error_axes.images[0].get_array().filled(np.nan), expected, rtol=1e-12)
    labels = [axes.get_ylabel() for axes in figure.axes[2:]]  # the two colour bars
    assert labels[0] == "power per pixel (W)"
    assert labels[1] == "relative standard error σ/P; grey: none or unknown"
    assert figure.get_suptitle() == "Sensor: 3×2 pixels of 1×2 mm, total 0.5 ± 0.01 W"
    assert error_axes.get_title(loc="right") == "status: complete\nsamples: 64"


def test_power_map_scale_switch():
    """"log" puts the positive pixels on a log colour scale (non-positive ones grey); "auto" chooses log
    for a map spanning 1e4 and linear for one spanning 2; another word is refused, naming the setting."""
    wide = np.array([[1e-6, 1e-2], [0.0, 1e-4]])
    error = np.full_like(wide, 1e-7)
    figure = plots.power_map_figure(_map_record(), wide, error, (1e-3, 1e-3), scale="log")
    shown = figure.axes[0].images[0]
    assert isinstance(shown.norm, LogNorm) and (shown.norm.vmin, shown.norm.vmax) == (1e-6, 1e-2)
    assert np.isnan(shown.get_array().filled(np.nan)[1, 0])
    assert "log scale" in figure.axes[2].get_ylabel()
    auto = plots.power_map_figure(_map_record(), wide, error, (1e-3, 1e-3))
    assert isinstance(auto.axes[0].images[0].norm, LogNorm)
    narrow = np.array([[1.0, 2.0], [1.5, 1.2]])
    auto = plots.power_map_figure(_map_record(), narrow, 0.1 * narrow, (1e-3, 1e-3))
    assert not isinstance(auto.axes[0].images[0].norm, LogNorm)
    with pytest.raises(ValueError, match="scale"):
        plots.power_map_figure(_map_record(), narrow, narrow, (1e-3, 1e-3), scale="sqrt")


def test_power_map_of_a_real_ccd_is_the_right_way_up():
    """A 2 x 2 CCD 0.1 mm above the edge of an emitting half-plane at y > 0 (the analytic case of
    tests/addon): each top pixel reads nearly pi A L dlambda, each bottom one nearly nothing, and the
    plot's image row 0 (drawn at the top, +Y) holds the bright pixels."""
    scene = et.Scene()
    scene.add(et.Rectangle(10.0, 10.0), et.emitter(1.0), et.translate(0.0, 5.0, -1e-4))
    ccd = et.CCDArray((2, 2), 0.02, 0.02)
    reading = et.observe(scene, ccd, samples=2000, band=et.Band(400.0, 500.0, 1), seed=1)
    full = np.pi * 0.01**2 * 100.0
    figure = plots.power_map_figure({"name": "CCD", "power_W": float(np.sum(reading.power_W)), "power_error_W": 0.0},
                                    reading.power_W, reading.power_error_W, (ccd.pixel_width, ccd.pixel_height))
    image = figure.axes[0].images[0]
    shown = image.get_array()
    assert image.origin == "upper" and np.all(shown[0] > 0.9 * full) and np.all(shown[1] < 0.1 * full)
    bottom, top = image.get_extent()[2:]
    assert top == pytest.approx(10.0) and bottom == pytest.approx(-10.0)


def test_missing_matplotlib_is_a_clear_error(monkeypatch):
    """With matplotlib unimportable, drawing raises PlotsUnavailable (an ImportError) saying how to get it."""
    import sys

    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)  # import of it raises ImportError
    with pytest.raises(plots.PlotsUnavailable, match="pip install matplotlib"):
        plots.spectrum_figure(_spectrum_record())
    with pytest.raises(ImportError, match="no plots"):
        plots.power_map_figure(_map_record(), np.ones((2, 2)), np.ones((2, 2)), (1e-3, 1e-3))
