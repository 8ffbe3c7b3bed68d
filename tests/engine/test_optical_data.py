"""Tests of etendue.engine.spectral.optical_data: metal n, k tables, Sellmeier indices, N-BK7 absorption, air.

Reference values come from the sources cited in the module (and in each test's docstring); values
quoted from refractiveindex.info are that database's transcription of the same papers.
"""

import numpy as np
import pytest
from scipy.integrate import quad

from etendue.engine.spectral import optical_data as od
from etendue.engine.spectral.spectrum import Band

# Standard spectral lines, wavelengths in air (nm), as used by glass data sheets (SCHOTT TIE-29).
LINE_NM = {"t": 1013.98, "s": 852.11, "r": 706.5188, "C": 656.2725, "C'": 643.8469, "HeNe": 632.8,
           "D": 589.2938, "d": 587.5618, "e": 546.0740, "F": 486.1327, "F'": 479.9914, "g": 435.8343,
           "h": 404.6561, "i": 365.0146}


def relative_index(g, air_nm):
    """Index of glass ``g`` relative to its reference air at air wavelength ``air_nm``: the data-sheet value."""
    vacuum = od.air_to_vacuum(air_nm, g.temperature_C, g.pressure_Pa)
    return g(vacuum) / od.air_index(vacuum, g.temperature_C, g.pressure_Pa)


def sellmeier(B, C_um2, um):
    """n from n^2 = 1 + sum B x^2 / (x^2 - C), straight from the formula (x in um)."""
    x2 = np.asarray(um, dtype=float)[..., None] ** 2
    return np.sqrt(1 + np.sum(np.array(B) * x2 / (x2 - np.array(C_um2)), axis=-1))


def reflectance_at(name, nm):
    n, k = od.metal(name)
    return float(od.normal_reflectance(n(nm), k(nm)))


# --- Metals: names and table hygiene -------------------------------------------------------------------


def test_metal_names_are_case_insensitive():
    """'al', 'AL' and ' Al ' give the same table; so do spellings of 'stainless steel'."""
    reference = od.metal("Al")[1].values
    for spelling in ("al", "AL", " Al "):
        np.testing.assert_array_equal(od.metal(spelling)[1].values, reference)
    np.testing.assert_array_equal(od.metal("Stainless Steel")[0].values, od.metal("stainless steel")[0].values)


def test_unknown_metal_raises_listing_the_known_ones():
    """An unknown name (or a non-string) is a ValueError that names every known metal."""
    for bad in ("Pt", "", 3):
        with pytest.raises(ValueError) as excinfo:
            od.metal(bad)
        for known in od.METALS:
            assert repr(known) in str(excinfo.value)


@pytest.mark.parametrize("name", od.METALS)
def test_every_metal_table_is_well_formed(name):
    """n and k share one strictly increasing wavelength grid covering at least 300-1000 nm; n > 0, k >= 0, finite."""
    n, k = od.metal(name)
    np.testing.assert_array_equal(n.wavelengths_nm, k.wavelengths_nm)
    wl = n.wavelengths_nm
    assert np.all(np.diff(wl) > 0)
    assert wl[0] <= 300.0 and wl[-1] >= 1000.0
    assert np.all(np.isfinite(n.values)) and np.all(np.isfinite(k.values))
    assert np.all(n.values > 0) and np.all(k.values >= 0)


# --- Metals: values from the sources ---------------------------------------------------------------------


def test_aluminium_reflectance_at_550_nm():
    """Al (Rakić et al. 1998 LD model) at 550 nm: R = 0.9152, inside the usual 0.91-0.92 for bulk Al.

    refractiveindex.info's tabulation of the same model gives n = 0.96708, k = 6.4617 at 550.33 nm,
    i.e. R = 0.91521; 0.33 nm moves R by < 1e-5, so 1e-4 covers the 5-digit rounding.
    """
    r = reflectance_at("Al", 550.0)
    assert 0.91 < r < 0.92
    assert r == pytest.approx(0.91521, abs=1e-4)


# refractiveindex.info "Rakic-LD" pages (script by M. Polyanskiy evaluating the Rakić 1998 parameters),
# printed to 5 significant digits: (metal, wavelength nm, n, k). The first Al row sits in the interband
# feature near 1.5 eV, the steepest part of the Al curves.
LD_PUBLISHED = [
    ("Al", 806.28, 2.7026, 8.2847), ("Al", 550.33, 0.96708, 6.4617), ("Al", 300.20, 0.25129, 3.4853),
    ("Al", 1000.5, 1.4765, 9.2887), ("W", 247.97, 2.7211, 2.2959), ("W", 551.23, 3.4586, 2.7601),
    ("W", 702.71, 3.7759, 2.8337), ("W", 1003.5, 3.0270, 3.4880),
]


@pytest.mark.parametrize("name, nm, n_ref, k_ref", LD_PUBLISHED)
def test_lorentz_drude_tables_match_the_published_tabulation(name, nm, n_ref, k_ref):
    """The tabulated LD model reproduces an independent evaluation of Rakić's parameters.

    Tolerances: 5e-4 relative in n and k (the 5-digit rounding is <= 5e-5; our linear interpolation
    between grid points adds up to 2e-4 in n at the 806 nm feature), 1e-4 relative in R. A mistyped
    parameter moves these by percents.
    """
    n, k = od.metal(name)
    assert float(n(nm)) == pytest.approx(n_ref, rel=5e-4)
    assert float(k(nm)) == pytest.approx(k_ref, rel=5e-4)
    assert float(od.normal_reflectance(n(nm), k(nm))) == pytest.approx(
        float(od.normal_reflectance(n_ref, k_ref)), rel=1e-4)


@pytest.mark.parametrize("name", ["Al", "W"])
def test_lorentz_drude_grid_interpolates_the_model_closely(name):
    """Halfway between grid points, R from the interpolated n, k is within 1e-4 (relative) of the model's R.

    (The requirement is < 0.5 %; the 0.4 % grid gives < 3e-5.)
    """
    n, k = od.metal(name)
    wl = n.wavelengths_nm
    middle = np.sqrt(wl[1:] * wl[:-1])
    n_model, k_model = od._lorentz_drude_nk(name, middle)
    r_table = od.normal_reflectance(n(middle), k(middle))
    np.testing.assert_allclose(r_table, od.normal_reflectance(n_model, k_model), rtol=1e-4)


def test_silver_reflectance_in_the_visible():
    """Ag (Johnson & Christy 1972) rows give R = 0.98035 (450.9 nm: n 0.04, k 2.657), 0.98284 (548.6 nm:
    0.06, 3.586) and 0.99347 (704.5 nm: 0.04, 4.838).

    Johnson & Christy's silver reflects a little more than the 0.96-0.98 often quoted for bulk silver;
    the test holds the source's values: at the rows to 1e-9 (the table is the source), and every R
    from 450 to 700 nm within 0.975-0.995.
    """
    for nm, r in ((450.9, 0.9803469959), (548.6, 0.9828362963), (704.5, 0.9934661459)):
        assert reflectance_at("Ag", nm) == pytest.approx(r, abs=1e-9)
    n, k = od.metal("Ag")
    visible = np.linspace(450.0, 700.0, 251)
    r = od.normal_reflectance(n(visible), k(visible))
    assert np.all((r > 0.975) & (r < 0.995))


def test_gold_reflectance_red_high_blue_low():
    """Au (Johnson & Christy 1972): R(700 nm) = 0.9705 > 0.95 and R(450 nm) = 0.4082 < 0.45.

    700 nm interpolates the rows 659.5 nm (0.14, 3.697) and 704.5 nm (0.13, 4.103); 450 nm the rows
    430.5 (1.45, 1.948) and 450.9 nm (1.38, 1.914), whose own R is 0.40822. Tolerance 1e-3: the value
    depends only on the transcribed rows and linear interpolation.
    """
    r700, r450 = reflectance_at("Au", 700.0), reflectance_at("Au", 450.0)
    assert r700 > 0.95 and r450 < 0.45
    assert r700 == pytest.approx(0.9705, abs=1e-3)
    assert r450 == pytest.approx(0.4082, abs=1e-3)


def test_copper_reflectance_rises_through_the_visible():
    """Cu (Johnson & Christy 1972): R(500 nm) = 0.578 (rows 495.9 nm: 1.22, 2.564 -> 0.5757; 520.9 nm:
    1.18, 2.608 -> 0.5915), rising to R(700 nm) = 0.955 (row 704.5 nm: 0.21, 4.205 -> 0.9561)."""
    r500, r700 = reflectance_at("Cu", 500.0), reflectance_at("Cu", 700.0)
    assert 0.5 < r500 < 0.6 and r700 > 0.9
    assert r500 == pytest.approx(0.5783, abs=1e-3)
    assert r700 == pytest.approx(0.9550, abs=1e-3)


@pytest.mark.parametrize("name, nm, n_ref, k_ref, r_ref", [
    ("Mo", 550.0, 3.47, 3.56, 0.5749437),  # Kirillova et al. 1971 row
    ("Mo", 1000.0, 2.62, 4.08, 0.6477406),  # Kirillova et al. 1971 row
    ("stainless steel", 560.0, 2.0807, 3.7298, 0.6443570),  # Karlsson & Ribbing 1982 (austenitic) row
    ("stainless steel", 2000.0, 5.3593, 7.4336, 0.7759937),  # same
])
def test_tabulated_rows_are_reproduced(name, nm, n_ref, k_ref, r_ref):
    """At a source row the table returns the published n, k exactly, and R as computed from them (1e-4)."""
    n, k = od.metal(name)
    assert float(n(nm)) == n_ref and float(k(nm)) == k_ref
    assert float(od.normal_reflectance(n(nm), k(nm))) == pytest.approx(r_ref, abs=1e-4)


# --- Metals: bin averages and the table's range ----------------------------------------------------------


@pytest.mark.parametrize("name", od.METALS)
def test_bin_averages_inside_the_table_are_bounded(name):
    """Over Band(300, 1000, 35) the bin averages are finite and lie within the table's min and max."""
    band = Band(300.0, 1000.0, 35)
    for table in od.metal(name):
        averages = table.bin_average(band)
        assert averages.shape == (35,) and np.all(np.isfinite(averages))
        assert np.all(averages >= table.values.min()) and np.all(averages <= table.values.max())


def test_bin_average_is_the_exact_mean_of_the_interpolant():
    """A bin average of a table equals the integral of its linear interpolant over the bin (quad, 1e-9)."""
    n, _ = od.metal("Cu")
    band = Band(480.0, 720.0, 4)
    edges = band.edges_nm
    expected = [quad(lambda x: float(n(x)), a, b, points=n.wavelengths_nm[(n.wavelengths_nm > a) &
                                                                        (n.wavelengths_nm < b)], limit=200)[0]
                / band.bin_width_nm for a, b in zip(edges[:-1], edges[1:])]
    np.testing.assert_allclose(n.bin_average(band), expected, rtol=1e-9)


@pytest.mark.parametrize("name", od.METALS)
def test_evaluation_outside_the_table_raises(name):
    """Point values, bin averages and integrals reaching beyond the table raise ValueError naming the source."""
    n, k = od.metal(name)
    first, last = n.wavelengths_nm[0], n.wavelengths_nm[-1]
    for table in (n, k, k.scaled(2.0)):
        with pytest.raises(ValueError, match="tabulated for"):
            table.bin_average(Band(first * 0.5, first * 1.5, 4))
        with pytest.raises(ValueError, match="tabulated for"):
            table(np.array([first * 1.1, last * 1.01]))
        with pytest.raises(ValueError, match="tabulated for"):
            table.integral(last * 0.9, last * 1.1)
        table.bin_average(Band(first, last, 3))  # the full table is fine


def test_scaled_table_keeps_values_and_bounds():
    """k.scaled(2) doubles k and keeps the source and the range."""
    _, k = od.metal("Au")
    twice = k.scaled(2.0)
    assert isinstance(twice, od.BoundedTable) and twice.source == k.source
    np.testing.assert_allclose(twice(np.array([500.0, 600.0])), 2 * k(np.array([500.0, 600.0])))


# --- Glasses ----------------------------------------------------------------------------------------------


def test_nbk7_d_F_C_indices_and_abbe_number():
    """SCHOTT N-BK7 data sheet: n_d = 1.51680, n_F = 1.52238, n_C = 1.51432 (relative to air, at air
    wavelengths), V_d = (n_d - 1) / (n_F - n_C) = 64.17.

    Tolerances: 1e-5 on n (the sheet rounds to 5 decimals), 0.01 on V_d (2 decimals). The public API
    takes vacuum wavelengths, so each line is converted from air and the index divided by n_air.
    """
    g = od.glass("N-BK7")
    n_d, n_F, n_C = (relative_index(g, LINE_NM[line]) for line in ("d", "F", "C"))
    assert n_d == pytest.approx(1.51680, abs=1e-5)
    assert n_F == pytest.approx(1.52238, abs=1e-5)
    assert n_C == pytest.approx(1.51432, abs=1e-5)
    assert (n_d - 1) / (n_F - n_C) == pytest.approx(64.17, abs=0.01)


# SCHOTT N-BK7 data sheet, refractive indices (relative to air) at the standard lines.
NBK7_SHEET = {"t": 1.50731, "s": 1.50980, "r": 1.51289, "C": 1.51432, "C'": 1.51472, "HeNe": 1.51509,
              "D": 1.51673, "d": 1.51680, "e": 1.51872, "F": 1.52238, "F'": 1.52283, "g": 1.52668,
              "h": 1.53024, "i": 1.53627}


@pytest.mark.parametrize("line", sorted(NBK7_SHEET))
def test_nbk7_matches_every_data_sheet_line(line):
    """Each tabulated N-BK7 index of the SCHOTT data sheet, to 5e-6 (half a unit of its last decimal)."""
    assert relative_index(od.glass("N-BK7"), LINE_NM[line]) == pytest.approx(NBK7_SHEET[line], abs=5e-6)


def test_nbk7_index_is_absolute_at_vacuum_wavelengths():
    """At the vacuum wavelength of the d line the absolute index is n_d n_air = 1.51680 x 1.000272 = 1.51721.

    It differs from the data-sheet 1.51680 by 4.1e-4: an implementation that skipped the air/vacuum
    conversion would fail this (and the 1e-5 tests above).
    """
    g = od.glass("N-BK7")
    vacuum_d = od.air_to_vacuum(LINE_NM["d"], temperature_C=20.0)
    n_air = od.air_index(vacuum_d, temperature_C=20.0)
    assert float(g(vacuum_d)) == pytest.approx(1.51680 * n_air, abs=1e-5)
    assert float(g(vacuum_d)) - 1.51680 > 4e-4


def test_fused_silica_d_line():
    """Malitson (1965) fused silica: n = 1.45846 at 0.5876 um (refractiveindex.info's evaluation of the
    formula, relative to air), i.e. the 1.4585 of handbooks. Tolerance 1e-5 (the quoted digits)."""
    assert relative_index(od.glass("fused silica"), LINE_NM["d"]) == pytest.approx(1.45846, abs=1e-5)


def test_fused_silica_agrees_with_schott_lithosil():
    """Malitson's formula vs SCHOTT's Lithosil-Q fused silica (Sellmeier 0.67071081 / 0.00449192312,
    0.433322857 / 0.0132812976, 0.877379057 / 95.8899878; n_d = 1.45844), both relative to air at
    20 °C: within 5e-5 from 400 to 1600 nm (different makers' silica; observed 1.8-2.6e-5)."""
    air_nm = np.array([400.0, 500.0, 600.0, 800.0, 1000.0, 1300.0, 1600.0])
    schott = sellmeier((0.67071081, 0.433322857, 0.877379057), (0.00449192312, 0.0132812976, 95.8899878),
                       air_nm * 1e-3)
    np.testing.assert_allclose(relative_index(od.glass("fused silica"), air_nm), schott, atol=5e-5)


def test_caf2_d_line_and_daimon_masumura():
    """Malitson (1963) CaF2: n_d = 1.4338 (to 1e-4; the formula gives 1.43385). Cross-check: Daimon &
    Masumura, Appl. Opt. 41, 5275 (2002), 20 °C, four-term Sellmeier, agrees within 1e-4 over 400-1600 nm
    (observed 1.4-3.8e-5; dn/dT ~ -1e-5/K times Malitson's 24 °C vs 20 °C accounts for most of it)."""
    g = od.glass("CaF2")
    assert relative_index(g, LINE_NM["d"]) == pytest.approx(1.4338, abs=1e-4)
    air_nm = np.array([400.0, 500.0, 600.0, 800.0, 1000.0, 1300.0, 1600.0])
    daimon = sellmeier((0.443749998, 0.444930066, 0.150133991, 8.85319946),
                       (0.00178027854, 0.00788536061, 0.0124119491, 2752.28175), air_nm * 1e-3)
    np.testing.assert_allclose(relative_index(g, air_nm), daimon, atol=1e-4)


def test_sapphire_ordinary_index():
    """Malitson & Dodge (1972) sapphire, ordinary ray: n_o(589.3 nm) = 1.7681 (the familiar 1.768; to 2e-4).
    Cross-check: Malitson's 1962 formula (J. Opt. Soc. Am. 52, 1377; 24 °C; 1.023798 / 0.06144821,
    1.058264 / 0.1106997, 5.280792 / 17.92656 um) within 1e-4 over 400-1600 nm (observed 4.9-8.2e-5:
    4 K at dn/dT ~ +1.3e-5/K, and another specimen)."""
    g = od.glass("sapphire")
    assert relative_index(g, 589.3) == pytest.approx(1.768, abs=2e-4)
    air_nm = np.array([400.0, 500.0, 600.0, 800.0, 1000.0, 1300.0, 1600.0])
    malitson_1962 = sellmeier((1.023798, 1.058264, 5.280792), (0.06144821**2, 0.1106997**2, 17.92656**2),
                              air_nm * 1e-3)
    np.testing.assert_allclose(relative_index(g, air_nm), malitson_1962, atol=1e-4)


@pytest.mark.parametrize("name", od.GLASSES)
def test_glass_bin_averages_match_quadrature(name):
    """Bin averages over Band(400, 700, 6) equal scipy's quad of n(lambda) per bin (1e-12), lie within the
    band's min and max index, and integral() agrees with them."""
    g = od.glass(name)
    band = Band(400.0, 700.0, 6)
    edges = band.edges_nm
    expected = np.array([quad(lambda x: float(g(x)), a, b, epsabs=0, epsrel=1e-13)[0]
                         for a, b in zip(edges[:-1], edges[1:])]) / band.bin_width_nm
    averages = g.bin_average(band)
    np.testing.assert_allclose(averages, expected, rtol=1e-12)
    assert np.all(averages <= float(g(400.0))) and np.all(averages >= float(g(700.0)))
    assert g.integral(400.0, 700.0) == pytest.approx(averages.sum() * band.bin_width_nm, rel=1e-12)


def test_glass_outside_its_formula_range_raises():
    """N-BK7 holds for 300-2500 nm in air (300.086-2500.670 nm in vacuum): 299 nm and a band from 290 nm
    raise ValueError; 300.1 nm is fine. Unknown glasses raise ValueError listing the known ones."""
    g = od.glass("n-bk7")
    assert g.vacuum_range_nm == pytest.approx((300.0860, 2500.6705), abs=1e-3)
    with pytest.raises(ValueError, match="valid for"):
        g(299.0)
    with pytest.raises(ValueError, match="valid for"):
        g.bin_average(Band(290.0, 400.0, 2))
    with pytest.raises(ValueError, match="valid for"):
        g.scaled(0.5)(np.array([500.0, 3000.0]))
    assert np.isfinite(g(300.1))
    with pytest.raises(ValueError) as excinfo:
        od.glass("BK7")
    for known in od.GLASSES:
        assert repr(known) in str(excinfo.value)


def test_scaled_glass_index():
    """scaled(f) multiplies the index and leaves the original alone."""
    g = od.glass("sapphire")
    half = g.scaled(0.5)
    assert float(half(600.0)) == pytest.approx(0.5 * float(g(600.0)), rel=1e-15)
    assert g.scale == 1.0


# refractiveindex.info "SCHOTT N-BK7" page: extinction coefficient k at air wavelengths (um), derived
# there from the same data sheet's 25 mm internal transmittance.
NBK7_K = [(0.300, 2.8607e-06), (0.310, 1.3679e-06), (0.320, 6.6608e-07), (0.334, 2.6415e-07),
          (0.350, 9.2894e-08), (0.365, 3.4191e-08), (0.370, 2.7405e-08), (0.380, 2.0740e-08),
          (0.390, 1.3731e-08), (0.400, 1.0227e-08), (0.405, 9.0558e-09), (0.420, 9.3912e-09),
          (0.436, 1.1147e-08), (0.460, 1.0286e-08), (0.500, 9.5781e-09), (0.546, 6.9658e-09),
          (0.580, 9.2541e-09), (0.620, 1.1877e-08), (0.660, 1.2643e-08), (0.700, 8.9305e-09),
          (1.060, 1.0137e-08), (1.530, 9.8390e-08), (1.970, 1.0933e-06), (2.325, 4.2911e-06),
          (2.500, 8.1300e-06)]


def test_nbk7_internal_absorption_matches_the_data_sheet():
    """alpha (1/m) at each data-sheet wavelength equals 4 pi k / lambda from refractiveindex.info's k (an
    independent transcription of the SCHOTT 25 mm column), to 2e-4 relative (k has 5 digits). E.g. at
    500 nm tau_i(25 mm) = 0.994, so alpha = -ln(0.994) / 0.025 m = 0.2407 /m."""
    alpha = od.internal_absorption("N-BK7")
    air_nm = np.array([um for um, _ in NBK7_K]) * 1e3
    np.testing.assert_allclose(alpha.wavelengths_nm, od._to_vacuum(air_nm, (20.0, 101325.0, 0.0, 450.0)))
    expected = np.array([4 * np.pi * k / (um * 1e-6) for um, k in NBK7_K])
    np.testing.assert_allclose(alpha.values, expected, rtol=2e-4)
    vacuum_500 = alpha.wavelengths_nm[list(air_nm).index(500.0)]
    assert np.exp(-float(alpha(vacuum_500)) * 0.025) == pytest.approx(0.994, abs=1e-12)
    with pytest.raises(ValueError, match="tabulated for"):
        alpha(290.0)


@pytest.mark.parametrize("name", ["fused silica", "sapphire", "CaF2"])
def test_internal_absorption_without_data_raises(name):
    """Glasses whose source gives no transmittance raise ValueError saying so; unknown names list the known."""
    with pytest.raises(ValueError, match="no internal-transmittance data"):
        od.internal_absorption(name)
    with pytest.raises(ValueError, match="unknown glass"):
        od.internal_absorption("ZnSe")


# --- Air --------------------------------------------------------------------------------------------------


def test_ciddor_standard_air_at_633_nm():
    """Ciddor's standard air (dry, 15 °C, 101325 Pa, 450 ppm CO2) at 633 nm: (n - 1) 1e8 =
    5792105 / (238.0185 - s^2) + 167917 / (57.362 - s^2), s = 1 / 0.633 um, i.e. n - 1 = 2.765302e-4.
    The full equations must reduce to it exactly at these conditions (1e-12)."""
    s2 = (1 / 0.633) ** 2
    expected = 1e-8 * (5792105 / (238.0185 - s2) + 167917 / (57.362 - s2))
    assert expected == pytest.approx(2.765302e-4, abs=1e-10)
    assert od.air_index(633.0) - 1 == pytest.approx(expected, abs=1e-12)


# NIST Engineering Metrology Toolbox, "Index of Refraction of Air" (J. A. Stone, J. H. Zimmerman),
# comparison table of the Ciddor and modified Edlén equations, Ciddor column:
# (temperature °C, relative humidity %, pressure kPa, vacuum wavelength nm, n).
NIST_CIDDOR = [
    (20, 0, 101.325, 633, 1.000271800), (20, 0, 60, 633, 1.000160924), (20, 0, 120, 633, 1.000321916),
    (50, 0, 100, 633, 1.000243285), (5, 0, 100, 633, 1.000282756), (-40, 0, 100, 633, 1.000337580),
    (50, 100, 120, 633, 1.000287924), (40, 75, 120, 633, 1.000299418), (20, 100, 100, 633, 1.000267394),
    (40, 100, 110, 1700, 1.000270247), (20, 0, 101.325, 1700, 1.000268479), (40, 100, 110, 300, 1.000289000),
    (20, 0, 101.325, 300, 1.000286581), (-40, 0, 120, 300, 1.000427233),
]


@pytest.mark.parametrize("t, rh, p_kPa, nm, n_nist", NIST_CIDDOR)
def test_air_index_matches_nist_check_values(t, rh, p_kPa, nm, n_nist):
    """Each NIST check value of the Ciddor equation (450 ppm CO2), to 1e-9: NIST prints 9 decimals, and
    NIST's IAPWS saturation pressure differs slightly from Ciddor's (Davis) one used here (humid rows)."""
    n = od.air_index(nm, temperature_C=t, pressure_Pa=p_kPa * 1e3, relative_humidity=rh / 100)
    assert n == pytest.approx(n_nist, abs=1e-9)


def test_air_vacuum_round_trip():
    """air_to_vacuum inverts vacuum_to_air to 1e-12 relative (arrays keep their shape; scalars give floats),
    and the air wavelength is shorter by the factor n_air."""
    vacuum = np.linspace(230.0, 1700.0, 36).reshape(6, 6)
    for conditions in ({}, {"temperature_C": 35.0, "pressure_Pa": 80e3, "relative_humidity": 0.6, "co2_ppm": 800}):
        air = od.vacuum_to_air(vacuum, **conditions)
        assert air.shape == vacuum.shape and np.all(air < vacuum)
        np.testing.assert_allclose(air * od.air_index(vacuum, **conditions), vacuum, rtol=1e-15)
        np.testing.assert_allclose(od.air_to_vacuum(air, **conditions), vacuum, rtol=1e-12)
    assert isinstance(od.air_to_vacuum(587.5618), float)
    assert od.air_to_vacuum(od.vacuum_to_air(500.0)) == pytest.approx(500.0, rel=1e-12)


def test_air_rejects_inputs_outside_the_equation():
    """Wavelengths outside 230-1700 nm, temperatures outside -40..100 °C, humidity outside 0..1 or below
    0 °C, and non-numbers raise ValueError."""
    with pytest.raises(ValueError, match="230-1700 nm"):
        od.air_index(np.array([500.0, 2000.0]))
    with pytest.raises(ValueError, match="230-1700 nm"):
        od.air_to_vacuum(200.0)
    with pytest.raises(ValueError, match="temperature_C"):
        od.air_index(500.0, temperature_C=150.0)
    with pytest.raises(ValueError, match="relative_humidity"):
        od.vacuum_to_air(500.0, relative_humidity=1.5)
    with pytest.raises(ValueError, match="over ice"):
        od.air_index(500.0, temperature_C=-10.0, relative_humidity=0.5)
    with pytest.raises(ValueError, match="pressure_Pa"):
        od.air_index(500.0, pressure_Pa="high")


def test_normal_reflectance():
    """((n-1)^2 + k^2) / ((n+1)^2 + k^2): 0.04 for n = 1.5, 0 for n = 1, 1/2 for n = 1, k = 2; broadcasts."""
    np.testing.assert_allclose(od.normal_reflectance([1.5, 1.0, 1.0], [0.0, 0.0, 2.0]), [0.04, 0.0, 0.5])
    assert od.normal_reflectance(np.ones((2, 3)), 0.0).shape == (2, 3)
