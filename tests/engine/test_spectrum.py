"""Tests of etendue.engine.spectral.spectrum: bands, exact bin averages, Planck radiance."""

import dataclasses
import math
import warnings

import numpy as np
import pytest
from scipy.integrate import quad

from etendue.engine.spectral.spectrum import (
    BOLTZMANN_K,
    PLANCK_H,
    SPEED_OF_LIGHT,
    Band,
    BlackbodySpectrum,
    ConstantSpectrum,
    PhotonsPerJoule,
    TabulatedSpectrum,
)

STEFAN_BOLTZMANN = 2 * math.pi**5 * BOLTZMANN_K**4 / (15 * PLANCK_H**3 * SPEED_OF_LIGHT**2)  # W/m^2/K^4
WIEN_B_NM_K = 2.897771955e6


def planck_nm(wavelength_nm, temperature_K):
    """Planck spectral radiance in W/m^2/sr/nm, straight from the formula."""
    lam = wavelength_nm * 1e-9
    x = PLANCK_H * SPEED_OF_LIGHT / (lam * BOLTZMANN_K * temperature_K)
    return 2 * PLANCK_H * SPEED_OF_LIGHT**2 / lam**5 / math.expm1(x) * 1e-9


def quad_bins(f, edges, breakpoints=()):
    """Oracle: scipy.integrate.quad of f over each bin, split at the breakpoints inside it."""
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        inner = [p for p in breakpoints if lo < p < hi]
        out.append(quad(f, lo, hi, points=inner or None, epsabs=0, epsrel=1e-13, limit=500)[0])
    return np.array(out)


# --- Band -----------------------------------------------------------------------------------------


def test_band_edges_centres_widths():
    """Band(380, 780, 4): edges every 100 nm, centres midway, widths 400 and 100 nm."""
    band = Band(380, 780, 4)
    np.testing.assert_array_equal(band.edges_nm, [380, 480, 580, 680, 780])
    np.testing.assert_array_equal(band.centres_nm, [430, 530, 630, 730])
    assert band.width_nm == 400.0 and band.bin_width_nm == 100.0
    assert band.edges_nm.dtype == np.float64


def test_band_value_semantics():
    """Equal parameters give equal, equally hashed, immutable bands; the repr shows the parameters."""
    assert Band(380, 780, 40) == Band(380.0, 780.0, np.int64(40))
    assert hash(Band(380, 780, 40)) == hash(Band(380.0, 780.0, 40))
    assert Band(380, 780, 40) != Band(380, 780, 41)
    assert repr(Band(380, 780, 40)) == "Band(min_nm=380.0, max_nm=780.0, bins=40)"
    with pytest.raises(dataclasses.FrozenInstanceError):
        Band(380, 780, 40).bins = 2


@pytest.mark.parametrize(
    "args, name",
    [
        ((0, 780, 4), "min_nm"),
        ((-1, 780, 4), "min_nm"),
        ((math.nan, 780, 4), "min_nm"),
        ((math.inf, 780, 4), "min_nm"),
        (("abc", 780, 4), "min_nm"),
        ((380, 380, 4), "max_nm"),
        ((380, 300, 4), "max_nm"),
        ((380, math.inf, 4), "max_nm"),
        ((380, math.nan, 4), "max_nm"),
        ((380, 780, 0), "bins"),
        ((380, 780, -3), "bins"),
        ((380, 780, 2.5), "bins"),
        ((380, 780, True), "bins"),
        ((380, 780, "4"), "bins"),
    ],
)
def test_band_rejects_bad_parameters(args, name):
    """Each bad parameter raises ValueError naming it."""
    with pytest.raises(ValueError, match=name):
        Band(*args)


def test_photons_per_joule():
    """lambda / (h c): one photon at 500 nm carries h c / lambda = 3.9728917e-19 J (CODATA h, c), so a
    joule holds 1 / 3.9728917e-19 photons there, element-wise on arrays; lambda is linear, so its
    average over a bin is its value at the bin centre, (a + b) / 2 / (h c), exactly."""
    per_joule = PhotonsPerJoule()
    assert per_joule(500.0) == pytest.approx(1 / 3.9728917e-19, rel=1e-7)
    np.testing.assert_allclose(per_joule([250.0, 1000.0]), [0.5 / 3.9728917e-19, 2 / 3.9728917e-19], rtol=1e-7)
    band = Band(400.0, 600.0, 4)
    np.testing.assert_allclose(per_joule.bin_average(band), band.centres_nm / 500.0 / 3.9728917e-19, rtol=1e-7)


# --- ConstantSpectrum -----------------------------------------------------------------------------


def test_constant_spectrum():
    """Bin averages equal the value exactly; integrals are value times width; flagged constant."""
    spectrum = ConstantSpectrum(0.7)
    band = Band(380, 780, 7)
    np.testing.assert_array_equal(spectrum.bin_average(band), np.full(7, 0.7))
    assert spectrum.integral(400, 450) == pytest.approx(35.0, rel=1e-15)
    assert spectrum.is_constant and spectrum.max_value(band) == 0.7
    np.testing.assert_array_equal(spectrum.scaled(2.0).bin_average(band), np.full(7, 1.4))


@pytest.mark.parametrize("value", [math.nan, math.inf, -0.1])
def test_constant_spectrum_rejects_bad_values(value):
    with pytest.raises(ValueError, match="value"):
        ConstantSpectrum(value)


@pytest.mark.parametrize("factor", [math.nan, math.inf, -2.0])
def test_scaled_rejects_bad_factors(factor):
    """scaled() needs a finite factor >= 0, for every kind of spectrum."""
    for spectrum in (ConstantSpectrum(1), TabulatedSpectrum([400, 500], [1, 2]), BlackbodySpectrum(3000)):
        with pytest.raises(ValueError, match="factor"):
            spectrum.scaled(factor)


def test_integral_rejects_bad_ranges():
    """integral() needs 0 < min_nm <= max_nm, both finite; an empty range integrates to 0."""
    spectrum = ConstantSpectrum(1.0)
    with pytest.raises(ValueError, match="max_nm"):
        spectrum.integral(500, 400)
    with pytest.raises(ValueError, match="min_nm"):
        spectrum.integral(0, 400)
    with pytest.raises(ValueError, match="max_nm"):
        spectrum.integral(400, math.inf)
    assert spectrum.integral(500, 500) == 0.0


# --- TabulatedSpectrum ----------------------------------------------------------------------------

TABLE_NM = np.array([400.0, 420.0, 433.0, 450.5, 452.0, 480.0, 515.0, 560.0, 600.0, 640.0, 700.0])
TABLE_VALUES = np.array([0.5, 0.9, 0.2, 1.5, 1.1, 0.0, 0.3, 2.0, 1.2, 0.8, 0.6])


def interpolate(outside):
    """The piecewise-linear function the table stands for, as a scalar callable for quad."""
    def f(lam):
        if outside == "zero" and not TABLE_NM[0] <= lam <= TABLE_NM[-1]:
            return 0.0
        return float(np.interp(lam, TABLE_NM, TABLE_VALUES))

    return f


@pytest.mark.parametrize("outside", ["zero", "clamp"])
@pytest.mark.parametrize(
    "band",
    [
        Band(400, 700, 3),  # many table points per bin
        Band(451.3, 452.1, 7),  # bins far narrower than a table interval, one straddling a point
        Band(350, 750, 13),  # bins over both table ends
        Band(200, 390, 2),  # entirely below the table
        Band(380, 780, 40),
    ],
)
def test_tabulated_bin_averages_are_exact_integrals(band, outside):
    """Bin averages equal quad integrals of the piecewise-linear function / bin width to 1e-12."""
    spectrum = TabulatedSpectrum(TABLE_NM, TABLE_VALUES, outside=outside)
    expected = quad_bins(interpolate(outside), band.edges_nm, TABLE_NM) / band.bin_width_nm
    np.testing.assert_allclose(spectrum.bin_average(band), expected, rtol=1e-12, atol=0)


@pytest.mark.parametrize("outside", ["zero", "clamp"])
def test_tabulated_integral(outside):
    """integral() over a range cutting table intervals, and over a range past the table end."""
    spectrum = TabulatedSpectrum(TABLE_NM, TABLE_VALUES, outside=outside)
    f = interpolate(outside)
    for lo, hi in [(405.0, 612.3), (650.0, 900.0)]:
        expected = quad(f, lo, hi, points=[p for p in TABLE_NM if lo < p < hi], epsabs=0, epsrel=1e-13)[0]
        assert spectrum.integral(lo, hi) == pytest.approx(expected, rel=1e-12)


def test_tabulated_outside_modes_beyond_the_table():
    """Past the table 'zero' gives 0 and 'clamp' the end value (0.6 above 700 nm, 0.5 below 400 nm)."""
    band = Band(720, 800, 2)
    np.testing.assert_array_equal(TabulatedSpectrum(TABLE_NM, TABLE_VALUES).bin_average(band), [0, 0])
    np.testing.assert_allclose(TabulatedSpectrum(TABLE_NM, TABLE_VALUES, "clamp").bin_average(band), [0.6, 0.6])
    assert TabulatedSpectrum(TABLE_NM, TABLE_VALUES, "clamp").integral(300, 350) == pytest.approx(25.0)


def test_tabulated_is_not_constant_and_scales():
    """Even a flat table is not flagged constant; scaled() multiplies every bin average."""
    flat = TabulatedSpectrum([400, 700], [1, 1], outside="clamp")
    assert not flat.is_constant
    band = Band(380, 780, 9)
    spectrum = TabulatedSpectrum(TABLE_NM, TABLE_VALUES)
    np.testing.assert_allclose(spectrum.scaled(3.0).bin_average(band), 3.0 * spectrum.bin_average(band), rtol=1e-15)
    assert spectrum.max_value(band) == spectrum.bin_average(band).max()


@pytest.mark.parametrize(
    "wavelengths, values, outside, name",
    [
        ([400, 500, 600], [1, math.nan, 1], "zero", "values"),
        ([400, 500, 600], [1, math.inf, 1], "zero", "values"),
        ([400, 500, 600], [1, -0.01, 1], "zero", "values"),
        ([400, 500], [1, 2, 3], "zero", "values"),
        ([400, 400, 600], [1, 2, 3], "zero", "wavelengths_nm"),
        ([400, 390, 600], [1, 2, 3], "zero", "wavelengths_nm"),
        ([400, math.nan, 600], [1, 2, 3], "zero", "wavelengths_nm"),
        ([-5, 500, 600], [1, 2, 3], "zero", "wavelengths_nm"),
        ([400], [1], "zero", "wavelengths_nm"),
        ([400, 500], [1, 2], "linear", "outside"),
    ],
)
def test_tabulated_rejects_bad_tables(wavelengths, values, outside, name):
    with pytest.raises(ValueError, match=name):
        TabulatedSpectrum(wavelengths, values, outside=outside)


# --- BlackbodySpectrum ----------------------------------------------------------------------------


@pytest.mark.parametrize("temperature", [300.0, 3000.0, 5778.0])
@pytest.mark.parametrize("centre_nm", [350.0, 1000.0, 10000.0])
def test_blackbody_narrow_bin_is_the_planck_value(temperature, centre_nm):
    """The average over a bin 1e-6 of its wavelength wide equals the Planck formula at the centre."""
    half = 0.5e-6 * centre_nm
    average = BlackbodySpectrum(temperature).bin_average(Band(centre_nm - half, centre_nm + half, 1))[0]
    assert average == pytest.approx(planck_nm(centre_nm, temperature), rel=1e-9)


@pytest.mark.parametrize("temperature", [300.0, 3000.0, 5778.0])
def test_blackbody_stefan_boltzmann(temperature):
    """pi times the radiance integral over 1 nm - 1e8 nm is sigma T^4 (missed tails < 1e-10)."""
    total = math.pi * BlackbodySpectrum(temperature).integral(1.0, 1e8)
    assert total == pytest.approx(STEFAN_BOLTZMANN * temperature**4, rel=1e-9)


@pytest.mark.parametrize("temperature, band", [(3000.0, Band(300, 3000, 9)), (5778.0, Band(200, 2200, 4))])
def test_blackbody_wide_bins_match_quad(temperature, band):
    """Bin averages over wide bins match quad of the Planck formula to 1e-10."""
    expected = quad_bins(lambda lam: planck_nm(lam, temperature), band.edges_nm) / band.bin_width_nm
    np.testing.assert_allclose(BlackbodySpectrum(temperature).bin_average(band), expected, rtol=1e-10)


@pytest.mark.parametrize("temperature", [300.0, 3000.0, 5778.0])
def test_blackbody_wien_peak(temperature):
    """The largest of 0.01 %-wide bin averages sits at Wien's b / T."""
    peak = WIEN_B_NM_K / temperature
    band = Band(0.95 * peak, 1.05 * peak, 1000)
    found = band.centres_nm[np.argmax(BlackbodySpectrum(temperature).bin_average(band))]
    assert abs(found - peak) <= band.bin_width_nm


@pytest.mark.parametrize("temperature", [1.0, 1e6])
def test_blackbody_extreme_temperatures_are_warning_free(temperature):
    """T = 1 K and 1e6 K over 1 nm - 1e5 nm: no overflow, division or invalid warnings (underflow to 0
    is allowed); values finite and >= 0. At 1 K the band is all Wien tail, so averages rise with lambda."""
    band = Band(1.0, 1e5, 1000)
    with warnings.catch_warnings(), np.errstate(over="raise", divide="raise", invalid="raise"):
        warnings.simplefilter("error")
        averages = BlackbodySpectrum(temperature).bin_average(band)
        total = BlackbodySpectrum(temperature).integral(1.0, 1e5)
    assert np.all(np.isfinite(averages)) and np.all(averages >= 0) and np.isfinite(total)
    if temperature == 1.0:
        positive = averages[averages > 0]
        assert positive.size > 100 and np.all(np.diff(positive) > 0)
    else:
        assert math.pi * total == pytest.approx(STEFAN_BOLTZMANN * temperature**4, rel=1e-3)


def test_blackbody_scale():
    """scale and scaled() multiply the radiance; the function is never flagged constant."""
    band = Band(380, 780, 5)
    base = BlackbodySpectrum(5778).bin_average(band)
    np.testing.assert_allclose(BlackbodySpectrum(5778, scale=2.5).bin_average(band), 2.5 * base, rtol=1e-15)
    np.testing.assert_allclose(BlackbodySpectrum(5778).scaled(0.5).bin_average(band), 0.5 * base, rtol=1e-15)
    assert not BlackbodySpectrum(5778).is_constant
    assert BlackbodySpectrum(5778).max_value(band) == base.max()


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"temperature_K": 0.0}, "temperature_K"),
        ({"temperature_K": -10.0}, "temperature_K"),
        ({"temperature_K": math.nan}, "temperature_K"),
        ({"temperature_K": math.inf}, "temperature_K"),
        ({"temperature_K": 3000.0, "scale": -1.0}, "scale"),
        ({"temperature_K": 3000.0, "scale": math.nan}, "scale"),
    ],
)
def test_blackbody_rejects_bad_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name):
        BlackbodySpectrum(**kwargs)
