"""Tests of etendue.engine.spectral.colour: CIE 1931 CMFs, Rec.709 conversion, RGB -> spectrum round trips."""

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import quad

from etendue.engine.spectral.colour import (
    XYZ_TO_LINEAR_REC709,
    SigmoidSpectrum,
    cie_xyz,
    linear_rec709_to_xyz,
    rgb_to_spectrum,
    spectrum_to_linear_rec709,
    spectrum_to_xyz,
    xyz_bin_weights,
    xyz_to_linear_rec709,
)
from etendue.engine.spectral.spectrum import Band, ConstantSpectrum

REFERENCE_BAND = Band(380, 780, 40)
LOBE_MEANS_NM = (599.8, 442.0, 501.1, 568.8, 530.9, 437.0, 459.0)

IN_GAMUT = [
    (1.0, 0.0, 0.0),
    (0.0, 1.0, 0.0),
    (0.0, 0.0, 1.0),
    (1.0, 1.0, 0.0),
    (0.0, 1.0, 1.0),
    (1.0, 0.0, 1.0),
    (0.8, 0.2, 0.1),
    (0.2, 0.6, 0.3),
    (0.1, 0.2, 0.7),
    (0.5, 0.5, 0.2),
    (0.9, 0.7, 0.6),
    (0.05, 0.1, 0.08),
    (0.02, 0.005, 0.001),
    (0.3, 0.3, 0.31),
]


def quad_bins(f, edges, breakpoints):
    """Oracle: scipy.integrate.quad of f over each bin, split at the breakpoints inside it."""
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        inner = [p for p in breakpoints if lo < p < hi]
        out.append(quad(f, lo, hi, points=inner or None, epsabs=0, epsrel=1e-13, limit=200)[0])
    return np.array(out)


def sigmoid_values(coefficients, wavelength_nm):
    """The documented Jakob-Hanika formula, x held in [0, 1] outside 380-780 nm."""
    x = min(max((wavelength_nm - 380.0) / 400.0, 0.0), 1.0)
    z = (coefficients[0] * x + coefficients[1]) * x + coefficients[2]
    return 0.5 + z / (2.0 * math.sqrt(1.0 + z * z))


# --- colour matching functions --------------------------------------------------------------------


@pytest.mark.parametrize(
    "wavelength, cie",
    [(450.0, (0.3362, 0.0380, 1.7721)), (555.0, (0.5121, 1.0000, 0.0057)), (600.0, (1.0622, 0.6310, 0.0008))],
)
def test_cmf_point_values_match_the_cie_table(wavelength, cie):
    """CIE 1931 table values; the Wyman fit is within about 1 % of the peaks (asserted to 0.015)."""
    np.testing.assert_allclose(cie_xyz(wavelength), cie, rtol=0, atol=0.015)


def test_cmf_integrals_match_the_cie_table():
    """The CIE 1931 CMFs each integrate to about 106.86 nm over 360-830 nm; the fit is within 0.1 %
    (measured), asserted to 0.2 %."""
    np.testing.assert_allclose(xyz_bin_weights(Band(360, 830, 1))[0], 106.86, rtol=2e-3)


def test_cmf_shape():
    """cie_xyz maps (...) wavelengths to (..., 3)."""
    assert cie_xyz(np.full((2, 5), 500.0)).shape == (2, 5, 3)


@pytest.mark.parametrize("band", [Band(400, 700, 7), Band(555, 555.5, 3), Band(360, 830, 2)])
def test_bin_weights_are_cmf_integrals(band):
    """xyz_bin_weights equals quad of the point CMFs over each bin (split at the lobe means) to 1e-10,
    or 1e-13 nm absolute in the far tails, where the erf antiderivative loses relative precision."""
    for channel in range(3):
        expected = quad_bins(lambda lam: cie_xyz(lam)[channel], band.edges_nm, LOBE_MEANS_NM)
        np.testing.assert_allclose(xyz_bin_weights(band)[:, channel], expected, rtol=1e-10, atol=1e-13)


def test_bin_weights_add_up_over_bins():
    """Weights of 40 bins sum to the weight of the single bin covering the same range."""
    np.testing.assert_allclose(
        xyz_bin_weights(REFERENCE_BAND).sum(axis=0), xyz_bin_weights(Band(380, 780, 1))[0], rtol=1e-13
    )


def test_spectrum_to_xyz_shapes_and_validation():
    """Leading axes are kept; a last axis other than band.bins is a ValueError."""
    assert spectrum_to_xyz(np.ones((2, 5, 40)), REFERENCE_BAND).shape == (2, 5, 3)
    np.testing.assert_allclose(spectrum_to_xyz(np.ones(40), REFERENCE_BAND), xyz_bin_weights(Band(380, 780, 1))[0])
    with pytest.raises(ValueError, match="bins"):
        spectrum_to_xyz(np.ones(39), REFERENCE_BAND)


# --- RGB matrices ---------------------------------------------------------------------------------


def test_rec709_matrix():
    """XYZ -> linear Rec.709 is the sRGB (IEC 61966-2-1) matrix, maps D65 to (1, 1, 1), inverts exactly."""
    srgb = [[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]]
    np.testing.assert_allclose(XYZ_TO_LINEAR_REC709, srgb, rtol=0, atol=6e-4)
    d65 = np.array([0.3127, 0.3290, 1 - 0.3127 - 0.3290]) / 0.3290
    np.testing.assert_allclose(xyz_to_linear_rec709(d65), [1, 1, 1], rtol=1e-13)
    rgb = np.array([[0.2, 0.5, 0.9], [1.0, 0.0, 0.3]])
    np.testing.assert_allclose(xyz_to_linear_rec709(linear_rec709_to_xyz(rgb)), rgb, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(linear_rec709_to_xyz([1, 0, 0])[1], 0.2126, atol=1e-4)  # Rec.709 luma of red
    assert not XYZ_TO_LINEAR_REC709.flags.writeable


@pytest.mark.parametrize("band", [REFERENCE_BAND, Band(380, 780, 7)])
def test_flat_spectrum_is_white(band):
    """A flat radiance L over 380-780 nm maps to RGB (L, L, L), whatever the binning."""
    np.testing.assert_allclose(spectrum_to_linear_rec709(np.full(band.bins, 2.5), band), [2.5, 2.5, 2.5], rtol=1e-12)


# --- RGB -> spectrum ------------------------------------------------------------------------------


@pytest.mark.parametrize("grey", [0.0, 0.3, 1.0, 2.0])
def test_greys_are_exactly_constant(grey):
    """Black, greys, white and bright greys give ConstantSpectrum(g) exactly."""
    spectrum = rgb_to_spectrum((grey, grey, grey))
    assert isinstance(spectrum, ConstantSpectrum) and spectrum.is_constant and spectrum.value == grey


@pytest.mark.parametrize("rgb", IN_GAMUT)
def test_round_trip(rgb):
    """rgb -> spectrum -> 40 bin averages over 380-780 nm -> rgb within 1 % of max(rgb) (measured < 0.4 %),
    and within 1e-4 with 1 nm bins (the fit itself)."""
    spectrum = rgb_to_spectrum(rgb)
    assert isinstance(spectrum, SigmoidSpectrum) and not spectrum.is_constant
    for band, tolerance in [(REFERENCE_BAND, 1e-2), (Band(380, 780, 400), 1e-4)]:
        back = spectrum_to_linear_rec709(spectrum.bin_average(band), band)
        np.testing.assert_allclose(back, rgb, rtol=0, atol=tolerance * max(rgb))


@pytest.mark.parametrize("rgb", IN_GAMUT + [(1.0, 0.999, 1.0), (0.99, 1.0, 1.0)])
def test_spectra_are_bounded(rgb):
    """For rgb in [0, 1]^3 the spectrum stays in [0, max(rgb)] (0.05 nm bins over 300-900 nm)."""
    averages = rgb_to_spectrum(rgb).bin_average(Band(300, 900, 12000))
    assert averages.min() >= 0.0 and averages.max() <= max(rgb)


def test_brighter_than_one_scales():
    """rgb with m = max(rgb) > 1 gives m times the spectrum of rgb / m, and round-trips."""
    bright = rgb_to_spectrum((5.0, 2.0, 0.5))
    unit = rgb_to_spectrum((1.0, 0.4, 0.1))
    np.testing.assert_allclose(bright.bin_average(REFERENCE_BAND), 5.0 * unit.bin_average(REFERENCE_BAND), rtol=1e-12)
    back = spectrum_to_linear_rec709(bright.bin_average(REFERENCE_BAND), REFERENCE_BAND)
    np.testing.assert_allclose(back, [5.0, 2.0, 0.5], rtol=0, atol=0.05)
    assert bright.max_value(REFERENCE_BAND) <= 5.0


def test_out_of_gamut_gets_a_close_fit():
    """A near-white the sigmoid family cannot reach exactly still gets a spectrum within 1e-3 in RGB."""
    spectrum = rgb_to_spectrum((0.99, 1.0, 1.0))
    back = spectrum_to_linear_rec709(spectrum.bin_average(Band(380, 780, 400)), Band(380, 780, 400))
    np.testing.assert_allclose(back, [0.99, 1.0, 1.0], rtol=0, atol=1e-3)


def test_fit_is_warning_free():
    """Fitting saturated and near-white colours raises no floating-point warnings."""
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        for rgb in [(1.0, 0.0, 0.0), (0.0, 1e-9, 1.0), (1.0, 1.0, 0.999999), (1e-12, 0.0, 0.0)]:
            rgb_to_spectrum(rgb).bin_average(REFERENCE_BAND)


@pytest.mark.parametrize("rgb", [(-0.1, 0.5, 0.5), (math.nan, 0.5, 0.5), (math.inf, 0.5, 0.5), (0.5, 0.5)])
def test_rgb_validation(rgb):
    with pytest.raises(ValueError, match="rgb"):
        rgb_to_spectrum(rgb)


@pytest.mark.parametrize("band", [Band(380, 780, 40), Band(300, 900, 7), Band(600.1, 600.2, 2)])
def test_sigmoid_bin_averages_match_quad(band):
    """SigmoidSpectrum bin averages equal quad of the documented formula (ends held flat) to 1e-10."""
    coefficients = (120.0, -95.0, 17.0)  # a steep magenta-like dip
    spectrum = SigmoidSpectrum(coefficients, scale=0.8)
    expected = 0.8 * quad_bins(lambda lam: sigmoid_values(coefficients, lam), band.edges_nm, (380, 780))
    np.testing.assert_allclose(spectrum.bin_average(band), expected / band.bin_width_nm, rtol=1e-10)
    np.testing.assert_allclose(spectrum.scaled(0.5).bin_average(band), 0.5 * spectrum.bin_average(band), rtol=1e-15)


@pytest.mark.parametrize(
    "args, name",
    [(((1.0, 2.0),), "coefficients"), (((1.0, math.nan, 0.0),), "coefficients"), (((1, 2, 3), -1.0), "scale")],
)
def test_sigmoid_validation(args, name):
    with pytest.raises(ValueError, match=name):
        SigmoidSpectrum(*args)
