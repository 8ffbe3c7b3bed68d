"""Optical constants: metals (n, k), optical glasses and crystals (Sellmeier index, absorption), air.

Every wavelength in this module's API is a VACUUM wavelength in nm, as everywhere in the tracer. The
public functions:

* :func:`metal` ``(name)`` -> ``(n, k)``: real and imaginary parts of the complex index n + i k, two
  :class:`BoundedTable` spectra (dimensionless), for "Al", "Ag", "Au", "Cu", "W", "Mo" and
  "stainless steel" (names are case-insensitive).
* :func:`glass` ``(name)`` -> :class:`SellmeierIndex`: the absolute (vacuum-referenced) refractive
  index of "N-BK7", "fused silica", "sapphire" (ordinary ray) and "CaF2".
* :func:`internal_absorption` ``(name)`` -> absorption coefficient alpha in 1/m (internal
  transmittance over a thickness d is exp(-alpha d)), where the source gives it (N-BK7 only).
* :func:`air_index`, :func:`vacuum_to_air`, :func:`air_to_vacuum`: the Ciddor (1996) index of air and
  the wavelength conversions it implies.
* :func:`normal_reflectance` ``(n, k)``: Fresnel reflectance of a bare surface at normal incidence
  from vacuum, ((n - 1)^2 + k^2) / ((n + 1)^2 + k^2).

Outside the range of its data nothing is extrapolated: point values, integrals and bin averages that
reach beyond a table or a formula's range of validity raise ValueError naming the range and the source.
(:class:`~etendue.engine.spectral.spectrum.TabulatedSpectrum` itself can only give 0 or hold the end values
outside its table; :class:`BoundedTable` refuses instead.)

Sources
-------
Metals (the tables below transcribe the data; citations also sit next to each table):

* Al, W: Lorentz-Drude model of A. D. Rakić, A. B. Djurišić, J. M. Elazar, M. L. Majewski, "Optical
  properties of metallic films for vertical-cavity optoelectronic devices", Appl. Opt. 37, 5271-5283
  (1998), fitted by the authors to measured data over 0.1-6 eV. The model is evaluated here with the
  published parameters (see ``_LORENTZ_DRUDE``) on 1001 geometrically spaced wavelengths over
  0.1-5 eV (247.97-12398.4 nm, the span of the refractiveindex.info tabulation of the W model); the
  spacing (0.4 % in wavelength) keeps linear interpolation within 0.01 % of the model's normal
  reflectance. The paper finds the LD model adequate for Al and the transition metals but not for the
  interband absorption of the noble metals, so those come from measurements instead:
* Ag, Au, Cu: P. B. Johnson and R. W. Christy, "Optical constants of the noble metals", Phys. Rev. B 6,
  4370-4379 (1972): films measured at room temperature, 0.64-6.6 eV, 49 points per metal
  (187.9-1937 nm), as tabulated in the refractiveindex.info database (Ag/Au/Cu "Johnson").
* Mo: M. M. Kirillova, L. V. Nomerovannaya, M. M. Noskov, "Optical properties of molybdenum single
  crystals", Sov. Phys. JETP 33, 1210-1214 (1971), 265-20000 nm, as tabulated in refractiveindex.info
  (Mo "Kirillova").
* stainless steel: B. Karlsson and C. G. Ribbing, "Optical constants and spectral selectivity of
  stainless steel and its oxides", J. Appl. Phys. 53, 6340-6346 (1982): austenitic steel Avesta 832 MV
  (similar to AISI 316; wt % Cr 18.5, Ni 9.3, Mo 0.44, Mn 1.61), 200-2500 nm in 20 nm steps, as
  extracted from the paper's figure by refractiveindex.info (stainless steel "Karlsson-austenitic"):
  the four digits are those of the digitisation, not of the measurement.

Measured wavelengths are used as given (the Johnson & Christy ones derive from photon energies, so are
vacuum wavelengths; for the figure-read and older tables the air/vacuum difference, under 0.03 %, is
far below the data's resolution). Between table points n and k are interpolated linearly.

Glasses and crystals, n^2 = 1 + sum_i B_i lambda^2 / (lambda^2 - C_i), lambda in um:

* N-BK7: SCHOTT data sheet N-BK7 517642.251 (Zemax catalogue 2017-01-20b), 300-2500 nm.
* fused silica: I. H. Malitson, "Interspecimen comparison of the refractive index of fused silica",
  J. Opt. Soc. Am. 55, 1205-1208 (1965), 20 °C, 210-3710 nm.
* sapphire, ORDINARY ray: I. H. Malitson and M. J. Dodge, J. Opt. Soc. Am. 62, 1405 (1972), formula in
  M. J. Dodge, Handbook of Laser Science and Technology IV, CRC Press (1986), p. 30; 20 °C, 200-5000 nm.
* CaF2: I. H. Malitson, "A redetermination of some optical properties of calcium fluoride", Appl. Opt.
  2, 1103-1107 (1963), 24 °C, 230-9700 nm.

All four formulas are taken to give the index RELATIVE TO AIR as a function of the wavelength IN AIR:
SCHOTT states it (air at 20 °C and normal pressure, 101325 Pa), refractiveindex.info flags the SCHOTT and
the Malitson fused-silica data "n not absolute, wavelength not in vacuum", and Malitson's CaF2 and the
Malitson-Dodge sapphire indices come from the same NBS prism measurements in air and are treated alike.
For that air we take Ciddor's equation for dry air with 450 ppm CO2 at 101325 Pa and the source's
temperature (humidity and CO2 are not stated in our sources; saturated air at 20 °C would move the
absolute index by 1.3e-6). :class:`SellmeierIndex` converts: at a vacuum wavelength lambda it returns
n_rel(lambda / n_air(lambda)) * n_air(lambda), the absolute index. Divide by :func:`air_index` at the
reference conditions to recover the data-sheet value.

Internal transmittance: SCHOTT's N-BK7 data sheet lists tau_i for 10 mm and 25 mm samples at air
wavelengths up to 2500 nm (the 25 mm column from 300 nm); alpha = -ln(tau_i) / 0.025 m from the 25 mm
column (the finer in alpha of the two, both having 3 decimals). Malitson's papers give no transmittance, so the other materials have no absorption here.

Air: P. E. Ciddor, "Refractive index of air: new equations for the visible and near infrared", Appl.
Opt. 35, 1566-1573 (1996), with the saturation vapour pressure over water, enhancement factor and
compressibility of the CIPM-81/91 moist-air density equation (R. S. Davis, Metrologia 29, 67 (1992)) as
given in Ciddor's appendix. NIST's Engineering Metrology Toolbox (J. A. Stone, J. H. Zimmerman, "Index of
refraction of air") publishes check values of this equation, reproduced by the tests.
"""

import copy

import numpy as np

from .spectrum import (
    PLANCK_H,
    SPEED_OF_LIGHT,
    ConstantSpectrum,
    ProductSpectrum,
    SpectralFunction,
    TabulatedSpectrum,
    finite_number,
    non_negative,
    quadrature_integrals,
)

_ELEMENTARY_CHARGE = 1.602176634e-19  # C, exact
_HC_EV_NM = PLANCK_H * SPEED_OF_LIGHT / _ELEMENTARY_CHARGE * 1e9  # photon energy (eV) x wavelength (nm)


def normal_reflectance(n, k):
    """Fresnel reflectance at normal incidence from vacuum onto index n + i k (array-friendly)."""
    n, k = np.asarray(n, dtype=np.float64), np.asarray(k, dtype=np.float64)
    return ((n - 1.0) ** 2 + k**2) / ((n + 1.0) ** 2 + k**2)


class BoundedTable(TabulatedSpectrum):
    """Piecewise-linear table of (vacuum wavelength in nm, value >= 0) that refuses to extrapolate.

    Integrals are exact (as :class:`TabulatedSpectrum`). A point value, integral or bin average that
    reaches below the first or above the last tabulated wavelength raises ValueError naming the
    table's range and ``source`` (a short citation).
    """

    def __init__(self, wavelengths_nm, values, source):
        super().__init__(wavelengths_nm, values, outside="clamp")
        self.source = source

    def _check(self, lo, hi):
        first, last = self.wavelengths_nm[0], self.wavelengths_nm[-1]
        if not (np.isfinite(lo) and np.isfinite(hi)) or lo < first or hi > last:
            raise ValueError(f"{self.source}: tabulated for {first:g}-{last:g} nm (vacuum), "
                             f"asked for {lo:g}-{hi:g} nm")

    def _integrals(self, edges_nm):
        self._check(edges_nm[0], edges_nm[-1])
        return super()._integrals(edges_nm)

    def __call__(self, wavelength_nm):
        wl = np.asarray(wavelength_nm, dtype=np.float64)
        if wl.size:
            self._check(np.min(wl), np.max(wl))
        return super().__call__(wl)

    def scaled(self, factor):
        return BoundedTable(self.wavelengths_nm, self.values * non_negative(factor, "factor"), self.source)


# --- Air: Ciddor (1996) -------------------------------------------------------------------------------

_AIR_RANGE_NM = (230.0, 1700.0)  # Ciddor's dispersion rests on data to 1690 nm; NIST checks it at 300-1700 nm
_AIR_LIMITS = {"temperature_C": (-40.0, 100.0), "pressure_Pa": (10e3, 140e3), "relative_humidity": (0.0, 1.0),
               "co2_ppm": (0.0, 2000.0)}


def _compressibility(T, p, xw):
    """BIPM compressibility Z of moist air (Ciddor 1996, appendix): T in K, p in Pa, xw mole fraction."""
    t = T - 273.15
    a0, a1, a2 = 1.58123e-6, -2.9331e-8, 1.1043e-10  # K/Pa, 1/Pa, 1/(K Pa)
    b0, b1 = 5.707e-6, -2.051e-8  # K/Pa, 1/Pa
    c0, c1 = 1.9898e-4, -2.376e-6  # K/Pa, 1/Pa
    d, e = 1.83e-11, -0.765e-8  # K^2/Pa^2
    pt = p / T
    return 1 - pt * (a0 + a1 * t + a2 * t**2 + (b0 + b1 * t) * xw + (c0 + c1 * t) * xw**2) + pt**2 * (d + e * xw**2)


def _ciddor(vacuum_nm, temperature_C, pressure_Pa, relative_humidity, co2_ppm):
    """Phase index of air by Ciddor's equations, without range checks (array-friendly)."""
    sigma2 = (1e3 / np.asarray(vacuum_nm, dtype=np.float64)) ** 2  # vacuum wavenumber squared, 1/um^2
    T = temperature_C + 273.15
    r_gas = 8.314510  # J/(mol K); cancels in the density ratios
    # Standard dry air (15 °C, 101325 Pa, 450 ppm CO2), then the CO2 content; water vapour at 20 °C, 1333 Pa.
    n_as = 1e-8 * (5792105.0 / (238.0185 - sigma2) + 167917.0 / (57.362 - sigma2))
    n_axs = n_as * (1 + 0.534e-6 * (co2_ppm - 450.0))
    n_ws = 1.022e-8 * (295.235 + 2.6422 * sigma2 - 0.032380 * sigma2**2 + 0.004028 * sigma2**3)
    molar_air = 1e-3 * (28.9635 + 12.011e-6 * (co2_ppm - 400.0))  # kg/mol
    molar_water = 0.018015  # kg/mol
    # Mole fraction of water: saturation vapour pressure over water (Davis) and enhancement factor.
    svp = np.exp(1.2378847e-5 * T**2 - 1.9121316e-2 * T + 33.93711047 - 6.3431645e3 / T)  # Pa
    enhancement = 1.00062 + 3.14e-8 * pressure_Pa + 5.6e-7 * temperature_C**2
    xw = enhancement * relative_humidity * svp / pressure_Pa
    rho_axs = 101325.0 * molar_air / (_compressibility(288.15, 101325.0, 0.0) * r_gas * 288.15)
    rho_ws = 1333.0 * molar_water / (_compressibility(293.15, 1333.0, 1.0) * r_gas * 293.15)
    molar_density = pressure_Pa / (_compressibility(T, pressure_Pa, xw) * r_gas * T)  # mol/m^3
    rho_a = molar_density * molar_air * (1 - xw)
    rho_w = molar_density * molar_water * xw
    return 1 + (rho_a / rho_axs) * n_axs + (rho_w / rho_ws) * n_ws


def _air_conditions(temperature_C, pressure_Pa, relative_humidity, co2_ppm):
    values = {"temperature_C": temperature_C, "pressure_Pa": pressure_Pa,
              "relative_humidity": relative_humidity, "co2_ppm": co2_ppm}
    out = []
    for name, value in values.items():
        number = finite_number(value, name)
        lo, hi = _AIR_LIMITS[name]
        if not lo <= number <= hi:
            raise ValueError(f"{name} must be in [{lo:g}, {hi:g}] for the Ciddor equation, got {value!r}")
        out.append(number)
    if out[2] > 0 and out[0] < 0:
        raise ValueError("humid air below 0 °C needs the saturation pressure over ice, which is not provided; "
                         "give relative_humidity=0")
    return out


def _wavelengths(nm, what):
    wl = np.asarray(nm, dtype=np.float64)
    lo, hi = _AIR_RANGE_NM
    if not np.all(np.isfinite(wl)) or np.any(wl < lo) or np.any(wl > hi):
        raise ValueError(f"{what} must be finite and in {lo:g}-{hi:g} nm for the Ciddor equation")
    return wl


def _scalar_or_array(values):
    return float(values) if values.ndim == 0 else values


def air_index(vacuum_nm, temperature_C=15.0, pressure_Pa=101325.0, relative_humidity=0.0, co2_ppm=450.0):
    """Phase refractive index of air at vacuum wavelengths 230-1700 nm (Ciddor 1996).

    ``temperature_C`` in °C (-40 to 100), ``pressure_Pa`` in Pa (10-140 kPa), ``relative_humidity`` as a
    fraction 0-1 (only at >= 0 °C), ``co2_ppm`` in umol/mol (0-2000). The defaults are Ciddor's standard
    air: dry, 15 °C, 101325 Pa, 450 ppm CO2. Returns a float for a scalar, else an array of its shape.
    """
    wl = _wavelengths(vacuum_nm, "vacuum_nm")
    return _scalar_or_array(_ciddor(wl, *_air_conditions(temperature_C, pressure_Pa, relative_humidity, co2_ppm)))


def vacuum_to_air(vacuum_nm, temperature_C=15.0, pressure_Pa=101325.0, relative_humidity=0.0, co2_ppm=450.0):
    """Wavelength in air (nm) of light of vacuum wavelength ``vacuum_nm``: lambda / n_air(lambda).

    Air as in :func:`air_index`. Array-friendly; a float for a scalar.
    """
    wl = _wavelengths(vacuum_nm, "vacuum_nm")
    return _scalar_or_array(wl / _ciddor(wl, *_air_conditions(temperature_C, pressure_Pa, relative_humidity,
                                                              co2_ppm)))


def _to_vacuum(air_nm, conditions):
    """Vacuum wavelength whose air wavelength is ``air_nm``: fixed point of lambda = air_nm n_air(lambda).

    The map contracts by |dn/dlambda| lambda ~ 1e-6, so each step gains six digits; it stops when a step
    changes nothing at double precision (at most 10 steps).
    """
    vacuum = air_nm * _ciddor(air_nm, *conditions)
    for _ in range(10):
        following = air_nm * _ciddor(vacuum, *conditions)
        if np.array_equal(following, vacuum):
            break
        vacuum = following
    return vacuum


def air_to_vacuum(air_nm, temperature_C=15.0, pressure_Pa=101325.0, relative_humidity=0.0, co2_ppm=450.0):
    """Vacuum wavelength (nm) of light whose wavelength in air is ``air_nm``; the result must be 230-1700 nm.

    Inverts :func:`vacuum_to_air` by fixed-point iteration (round trip exact to ~1e-16 relative). Air as
    in :func:`air_index`. Array-friendly; a float for a scalar.
    """
    wl = np.asarray(air_nm, dtype=np.float64)
    lo, hi = _AIR_RANGE_NM
    # Air wavelengths are shorter than vacuum ones by < 0.1 %: screen first, then check the result.
    if not np.all(np.isfinite(wl)) or np.any(wl < 0.999 * lo) or np.any(wl > hi):
        raise ValueError(f"air_nm must be finite and correspond to vacuum wavelengths in {lo:g}-{hi:g} nm")
    vacuum = _to_vacuum(wl, _air_conditions(temperature_C, pressure_Pa, relative_humidity, co2_ppm))
    if np.any(vacuum < lo * (1 - 1e-12)) or np.any(vacuum > hi * (1 + 1e-12)):  # slack: the last bit
        raise ValueError(f"air_nm must correspond to vacuum wavelengths in {lo:g}-{hi:g} nm")
    return _scalar_or_array(vacuum)


# --- Glasses and crystals -------------------------------------------------------------------------------

class SellmeierIndex(SpectralFunction):
    """Absolute refractive index (dimensionless) at vacuum wavelengths in nm, from an air-referenced formula.

    The source's formula n_rel^2 = 1 + sum B_i x^2 / (x^2 - C_i) (x the wavelength in AIR in um, C_i in
    um^2) gives the index relative to air at ``temperature_C`` and ``pressure_Pa`` (dry, 450 ppm CO2,
    Ciddor's equation). At a vacuum wavelength lambda this returns n_rel(lambda / n_air) * n_air. The
    formula holds for air wavelengths in ``air_range_nm``; outside it point values and bin averages raise
    ValueError (``vacuum_range_nm`` is the same range in vacuum). Bin averages: 8-point Gauss-Legendre on
    panels at most 5 nm wide (relative error < 1e-13 for this smooth function).
    """

    def __init__(self, B, C_um2, air_range_nm, temperature_C, source, pressure_Pa=101325.0):
        self.B, self.C_um2 = np.array(B, dtype=np.float64), np.array(C_um2, dtype=np.float64)
        self.air_range_nm = tuple(float(x) for x in air_range_nm)
        self.temperature_C, self.pressure_Pa = float(temperature_C), float(pressure_Pa)
        self.source = source
        self.scale = 1.0
        self.vacuum_range_nm = tuple(float(x) for x in _to_vacuum(np.array(self.air_range_nm), self._air))

    @property
    def _air(self):
        return (self.temperature_C, self.pressure_Pa, 0.0, 450.0)

    def _check(self, lo, hi):
        first, last = self.vacuum_range_nm
        if not (np.isfinite(lo) and np.isfinite(hi)) or lo < first or hi > last:
            a, b = self.air_range_nm
            raise ValueError(f"{self.source}: valid for {first:.3f}-{last:.3f} nm in vacuum ({a:g}-{b:g} nm in "
                             f"air), asked for {lo:g}-{hi:g} nm")

    def _index(self, vacuum_nm):
        n_air = _ciddor(vacuum_nm, *self._air)
        x2 = (vacuum_nm / n_air * 1e-3)[..., None] ** 2
        n_rel = np.sqrt(1.0 + np.sum(self.B * x2 / (x2 - self.C_um2), axis=-1))
        return self.scale * n_rel * n_air

    def __call__(self, wavelength_nm):
        wl = np.asarray(wavelength_nm, dtype=np.float64)
        if wl.size:
            self._check(np.min(wl), np.max(wl))
        return self._index(wl)

    def _integrals(self, edges_nm):
        self._check(edges_nm[0], edges_nm[-1])
        return quadrature_integrals(self._index, edges_nm, 5.0)

    def scaled(self, factor):
        twin = copy.copy(self)
        twin.scale = self.scale * non_negative(factor, "factor")
        return twin


# SCHOTT N-BK7 517642.251 (Zemax catalogue 2017-01-20b; data sheet): Sellmeier B1..B3, C1..C3 (um^2),
# relative to air at 20 °C, air wavelengths 0.3-2.5 um.
# Malitson 1965, fused silica at 20 °C, 0.21-3.71 um: B and the resonance wavelengths lambda_i (um),
# C_i = lambda_i^2. Malitson & Dodge 1972 (Dodge 1986), sapphire ordinary ray at 20 °C, 0.2-5.0 um.
# Malitson 1963, CaF2 at 24 °C, 0.23-9.7 um.
_GLASSES = {
    "n-bk7": ("N-BK7", (1.03961212, 0.231792344, 1.01046945), (0.00600069867, 0.0200179144, 103.560653),
              (300.0, 2500.0), 20.0, "SCHOTT N-BK7 data sheet (Sellmeier)"),
    "fused silica": ("fused silica", (0.6961663, 0.4079426, 0.8974794),
                     (0.0684043**2, 0.1162414**2, 9.896161**2), (210.0, 3710.0), 20.0,
                     "fused silica, Malitson 1965 (Sellmeier)"),
    "sapphire": ("sapphire", (1.4313493, 0.65054713, 5.3414021), (0.0726631**2, 0.1193242**2, 18.028251**2),
                 (200.0, 5000.0), 20.0, "sapphire ordinary ray, Malitson & Dodge 1972 (Sellmeier)"),
    "caf2": ("CaF2", (0.5675888, 0.4710914, 3.8484723), (0.050263605**2, 0.1003909**2, 34.649040**2),
             (230.0, 9700.0), 24.0, "CaF2, Malitson 1963 (Sellmeier)"),
}
GLASSES = tuple(entry[0] for entry in _GLASSES.values())


def _lookup(table, name, kind):
    key = name.strip().lower() if isinstance(name, str) else None
    if key not in table:
        known = ", ".join(repr(entry[0]) for entry in table.values())
        raise ValueError(f"unknown {kind} {name!r}; known (case-insensitive): {known}")
    return table[key]


def glass(name):
    """Absolute refractive index of a glass or crystal as a :class:`SellmeierIndex` (vacuum nm).

    ``name``: "N-BK7" (300.086-2500.670 nm), "fused silica" (210.066-3710.995 nm), "sapphire" (ordinary
    ray, 200.064-5001.340 nm) or "CaF2" (230.069-9702.564 nm), case-insensitive; the ranges are the
    sources' air-wavelength ranges converted to vacuum. Unknown names raise ValueError listing the
    known ones.
    """
    _, B, C, air_range, temperature_C, source = _lookup(_GLASSES, name, "glass")
    return SellmeierIndex(B, C, air_range, temperature_C, source)


# SCHOTT N-BK7 517642.251 data sheet: internal transmittance tau_i of a 25 mm sample at air wavelengths
# (nm). (The 10 mm column, not used, gives the same alpha within its 3-decimal rounding except at
# 300 nm, where the two columns differ by 2.7 % in alpha.)
_NBK7_TAU_25MM = """
    300 0.050  310 0.250  320 0.520  334 0.780  350 0.920  365 0.971  370 0.977  380 0.983  390 0.989
    400 0.992  405 0.993  420 0.993  436 0.992  460 0.993  500 0.994  546 0.996  580 0.995  620 0.994
    660 0.994  700 0.996 1060 0.997 1530 0.980 1970 0.840 2325 0.560 2500 0.360
"""


def internal_absorption(name):
    """Absorption coefficient alpha in 1/m of a glass, as a :class:`BoundedTable` (vacuum nm).

    The internal transmittance of a thickness d (m) is exp(-alpha d). Only "N-BK7" has data
    (SCHOTT, 300.086-2500.670 nm in vacuum); the other glasses of :func:`glass` raise ValueError (their
    sources give no transmittance), as do unknown names.
    """
    label = _lookup(_GLASSES, name, "glass")[0]
    if label != "N-BK7":
        raise ValueError(f"no internal-transmittance data for {label} in the cited source; only N-BK7 has "
                         "absorption data here")
    air_nm, tau = np.array(_NBK7_TAU_25MM.split(), dtype=np.float64).reshape(-1, 2).T
    vacuum_nm = _to_vacuum(air_nm, (20.0, 101325.0, 0.0, 450.0))
    return BoundedTable(vacuum_nm, -np.log(tau) / 0.025, "N-BK7 internal absorption, SCHOTT data sheet")


# --- Metals ---------------------------------------------------------------------------------------------

# Rakić et al. 1998, Lorentz-Drude parameters: plasma energy omega_p (eV), Drude strength f0 and damping
# Gamma0 (eV), then oscillators (f_j, Gamma_j in eV, omega_j in eV). With Omega_p = sqrt(f0) omega_p,
#   eps(omega) = 1 - Omega_p^2 / (omega (omega + i Gamma0))
#                + sum_j f_j omega_p^2 / (omega_j^2 - omega^2 - i omega Gamma_j),
# and n + i k = sqrt(eps) (principal root; Im eps > 0).
_LORENTZ_DRUDE = {
    "Al": (14.98, 0.523, 0.047, ((0.227, 0.333, 0.162), (0.050, 0.312, 1.544), (0.166, 1.351, 1.808),
                                 (0.030, 3.382, 3.473))),
    "W": (13.22, 0.206, 0.064, ((0.054, 0.530, 1.004), (0.166, 1.281, 1.917), (0.706, 3.332, 3.580),
                                (2.590, 5.836, 7.498))),
}
_LD_ENERGIES_EV = (0.1, 5.0)
_LD_POINTS = 1001


def _lorentz_drude_nk(symbol, wavelength_nm):
    """n, k of the Rakić et al. (1998) Lorentz-Drude model of ``symbol`` at vacuum wavelengths (nm)."""
    omega_p, f0, gamma0, oscillators = _LORENTZ_DRUDE[symbol]
    omega = _HC_EV_NM / np.asarray(wavelength_nm, dtype=np.float64)
    eps = 1 - f0 * omega_p**2 / (omega * (omega + 1j * gamma0))
    for f, gamma, omega_j in oscillators:
        eps = eps + f * omega_p**2 / (omega_j**2 - omega**2 - 1j * omega * gamma)
    root = np.sqrt(eps)
    return root.real, root.imag


# Johnson & Christy 1972, room temperature: wavelength (um), n, k (refractiveindex.info "Johnson").
_JOHNSON_CHRISTY = {
    "Ag": """
        0.1879 1.07 1.212  0.1916 1.10 1.232  0.1953 1.12 1.255  0.1993 1.14 1.277  0.2033 1.15 1.296
        0.2073 1.18 1.312  0.2119 1.20 1.325  0.2164 1.22 1.336  0.2214 1.25 1.342  0.2262 1.26 1.344
        0.2313 1.28 1.357  0.2371 1.28 1.367  0.2426 1.30 1.378  0.2490 1.31 1.389  0.2551 1.33 1.393
        0.2616 1.35 1.387  0.2689 1.38 1.372  0.2761 1.41 1.331  0.2844 1.41 1.264  0.2924 1.39 1.161
        0.3009 1.34 0.964  0.3107 1.13 0.616  0.3204 0.81 0.392  0.3315 0.17 0.829  0.3425 0.14 1.142
        0.3542 0.10 1.419  0.3679 0.07 1.657  0.3815 0.05 1.864  0.3974 0.05 2.070  0.4133 0.05 2.275
        0.4305 0.04 2.462  0.4509 0.04 2.657  0.4714 0.05 2.869  0.4959 0.05 3.093  0.5209 0.05 3.324
        0.5486 0.06 3.586  0.5821 0.05 3.858  0.6168 0.06 4.152  0.6595 0.05 4.483  0.7045 0.04 4.838
        0.7560 0.03 5.242  0.8211 0.04 5.727  0.8920 0.04 6.312  0.9840 0.04 6.992  1.0880 0.04 7.795
        1.2160 0.09 8.828  1.3930 0.13 10.10  1.6100 0.15 11.85  1.9370 0.24 14.08
    """,
    "Au": """
        0.1879 1.28 1.188  0.1916 1.32 1.203  0.1953 1.34 1.226  0.1993 1.33 1.251  0.2033 1.33 1.277
        0.2073 1.30 1.304  0.2119 1.30 1.350  0.2164 1.30 1.387  0.2214 1.30 1.427  0.2262 1.31 1.460
        0.2313 1.30 1.497  0.2371 1.32 1.536  0.2426 1.32 1.577  0.2490 1.33 1.631  0.2551 1.33 1.688
        0.2616 1.35 1.749  0.2689 1.38 1.803  0.2761 1.43 1.847  0.2844 1.47 1.869  0.2924 1.49 1.878
        0.3009 1.53 1.889  0.3107 1.53 1.893  0.3204 1.54 1.898  0.3315 1.48 1.883  0.3425 1.48 1.871
        0.3542 1.50 1.866  0.3679 1.48 1.895  0.3815 1.46 1.933  0.3974 1.47 1.952  0.4133 1.46 1.958
        0.4305 1.45 1.948  0.4509 1.38 1.914  0.4714 1.31 1.849  0.4959 1.04 1.833  0.5209 0.62 2.081
        0.5486 0.43 2.455  0.5821 0.29 2.863  0.6168 0.21 3.272  0.6595 0.14 3.697  0.7045 0.13 4.103
        0.7560 0.14 4.542  0.8211 0.16 5.083  0.8920 0.17 5.663  0.9840 0.22 6.350  1.0880 0.27 7.150
        1.2160 0.35 8.145  1.3930 0.43 9.519  1.6100 0.56 11.21  1.9370 0.92 13.78
    """,
    "Cu": """
        0.1879 0.94 1.337  0.1916 0.95 1.388  0.1953 0.97 1.440  0.1993 0.98 1.493  0.2033 0.99 1.550
        0.2073 1.01 1.599  0.2119 1.04 1.651  0.2164 1.08 1.699  0.2214 1.13 1.737  0.2262 1.18 1.768
        0.2313 1.23 1.792  0.2371 1.28 1.802  0.2426 1.34 1.799  0.2490 1.37 1.783  0.2551 1.41 1.741
        0.2616 1.41 1.691  0.2689 1.45 1.668  0.2761 1.46 1.646  0.2844 1.45 1.633  0.2924 1.42 1.633
        0.3009 1.40 1.679  0.3107 1.38 1.729  0.3204 1.38 1.783  0.3315 1.34 1.821  0.3425 1.36 1.864
        0.3542 1.37 1.916  0.3679 1.36 1.975  0.3815 1.33 2.045  0.3974 1.32 2.116  0.4133 1.28 2.207
        0.4305 1.25 2.305  0.4509 1.24 2.397  0.4714 1.25 2.483  0.4959 1.22 2.564  0.5209 1.18 2.608
        0.5486 1.02 2.577  0.5821 0.70 2.704  0.6168 0.30 3.205  0.6595 0.22 3.747  0.7045 0.21 4.205
        0.7560 0.24 4.665  0.8211 0.26 5.180  0.8920 0.30 5.768  0.9840 0.32 6.421  1.0880 0.36 7.217
        1.2160 0.48 8.245  1.3930 0.60 9.439  1.6100 0.76 11.12  1.9370 1.09 13.43
    """,
}

# Kirillova, Nomerovannaya & Noskov 1971, Mo single crystals: wavelength (um), n, k
# (refractiveindex.info "Kirillova").
_MOLYBDENUM_KIRILLOVA = """
    0.265 1.43 3.57  0.280 1.82 3.72  0.289 1.94 3.76  0.302 2.21 3.56  0.312 2.14 3.61  0.365 2.65 3.50
    0.404 2.66 3.41  0.425 2.71 3.41  0.450 2.84 3.51  0.475 2.95 3.64  0.500 3.15 3.73  0.525 3.22 3.74
    0.550 3.47 3.56  0.575 3.42 3.55  0.600 3.38 3.56  0.650 3.45 3.67  0.675 3.47 3.74  0.700 3.48 3.70
    0.725 3.50 3.80  0.750 3.52 3.65  0.775 3.47 3.57  0.800 3.46 3.65  0.850 3.29 3.58  0.900 3.04 3.67
    0.950 2.84 3.85  1.00 2.62 4.08   1.10 2.28 4.75   1.20 1.99 5.26   1.25 1.89 5.50   1.30 2.00 6.08
    1.35 2.23 6.37   1.40 2.20 6.66   1.45 2.17 6.86   1.50 2.13 7.27   1.55 2.10 7.45   1.60 2.16 7.83
    1.65 2.12 8.15   1.70 2.09 8.58   1.75 2.02 8.79   1.80 2.00 9.08   1.90 1.85 9.80   2.00 1.80 10.4
    2.10 1.80 10.6   2.20 1.75 10.7   2.30 1.67 11.6   2.40 1.76 11.7   2.50 2.10 12.6   2.60 2.35 13.1
    2.70 2.43 13.5   2.80 2.45 13.7   2.90 2.54 14.1   3.00 2.70 14.9   3.10 2.65 15.3   3.20 2.60 16.0
    3.30 2.74 16.2   3.40 3.03 16.5   3.50 2.90 17.5   3.60 2.90 17.7   3.70 3.25 18.2   3.80 3.50 18.6
    3.90 3.60 19.0   4.00 3.47 19.4   4.10 3.38 20.4   4.20 3.50 21.1   4.40 3.60 21.7   4.50 3.70 22.1
    4.75 4.10 22.8   5.00 4.25 23.9   5.25 4.60 25.0   5.50 4.76 26.1   5.75 5.12 27.0   6.50 6.00 30.4
    6.75 6.10 31.6   7.00 6.40 32.7   7.25 6.50 33.6   7.50 7.33 34.9   7.75 7.75 35.8   8.00 8.25 37.8
    8.25 8.20 37.3   8.50 9.35 39.4   8.75 9.93 39.5   9.00 9.73 40.6   9.25 10.1 41.2   9.50 10.1 41.2
    9.75 10.3 42.5   10.0 11.0 43.9   10.5 12.4 47.4   11.0 13.5 49.4   11.5 13.2 50.5   12.0 15.5 52.0
    13.0 17.0 55.2   14.0 19.7 57.1   15.0 21.1 60.5   16.0 22.6 63.5   17.0 24.3 67.9   18.0 27.0 71.0
    19.0 30.7 74.0   20.0 34.0 78.0
"""

# Karlsson & Ribbing 1982, austenitic stainless steel Avesta 832 MV (~AISI 316), read from the paper's
# figure by refractiveindex.info ("Karlsson-austenitic"): wavelength (um), n, k.
_STAINLESS_KARLSSON_RIBBING = """
    0.20 1.1205 1.5667  0.22 1.1683 1.6653  0.24 1.2155 1.7680  0.26 1.2614 1.8785  0.28 1.3009 2.0018
    0.30 1.3241 2.1379  0.32 1.3575 2.2793  0.34 1.3950 2.4165  0.36 1.4354 2.5447  0.38 1.4786 2.6681
    0.40 1.5249 2.7925  0.42 1.5762 2.9240  0.44 1.6386 3.0555  0.46 1.7169 3.1785  0.48 1.7921 3.2933
    0.50 1.8636 3.4010  0.52 1.9349 3.5072  0.54 2.0072 3.6166  0.56 2.0807 3.7298  0.58 2.1557 3.8451
    0.60 2.2325 3.9594  0.62 2.3122 4.0504  0.64 2.3962 4.1378  0.66 2.4839 4.2261  0.68 2.5731 4.3155
    0.70 2.6617 4.4066  0.72 2.7486 4.5036  0.74 2.8331 4.5851  0.76 2.9143 4.6435  0.78 2.9915 4.7009
    0.80 3.0655 4.7583  0.82 3.1374 4.8160  0.84 3.2096 4.8744  0.86 3.2883 4.9360  0.88 3.3564 4.9894
    0.90 3.4180 5.0253  0.92 3.4782 5.0605  0.94 3.5383 5.0956  0.96 3.5995 5.1310  0.98 3.6580 5.1672
    1.00 3.7005 5.2097  1.02 3.7415 5.2505  1.04 3.7820 5.2893  1.06 3.8220 5.3277  1.08 3.8610 5.3660
    1.10 3.8973 5.4046  1.12 3.9279 5.4441  1.14 3.9615 5.4942  1.16 3.9968 5.5463  1.18 4.0326 5.5958
    1.20 4.0685 5.6451  1.22 4.1043 5.6946  1.24 4.1397 5.7452  1.26 4.1751 5.8022  1.28 4.2110 5.8669
    1.30 4.2476 5.9162  1.32 4.2852 5.9638  1.34 4.3234 6.0109  1.36 4.3619 6.0583  1.38 4.4004 6.1066
    1.40 4.4388 6.1560  1.42 4.4769 6.2055  1.44 4.5146 6.2539  1.46 4.5519 6.3011  1.48 4.5888 6.3474
    1.50 4.6253 6.3931  1.52 4.6615 6.4382  1.54 4.6975 6.4828  1.56 4.7334 6.5268  1.58 4.7692 6.5704
    1.60 4.8048 6.6135  1.62 4.8400 6.6562  1.64 4.8744 6.6985  1.66 4.9076 6.7405  1.68 4.9392 6.7822
    1.70 4.9689 6.8236  1.72 4.9969 6.8647  1.74 5.0234 6.9057  1.76 5.0490 6.9464  1.78 5.0740 6.9869
    1.80 5.0988 7.0273  1.82 5.1239 7.0675  1.84 5.1493 7.1076  1.86 5.1749 7.1476  1.88 5.2008 7.1876
    1.90 5.2270 7.2277  1.92 5.2534 7.2679  1.94 5.2799 7.3084  1.96 5.3065 7.3494  1.98 5.3330 7.3911
    2.00 5.3593 7.4336  2.02 5.3853 7.4772  2.04 5.4108 7.5218  2.06 5.4355 7.5673  2.08 5.4596 7.6134
    2.10 5.4833 7.6599  2.12 5.5068 7.7064  2.14 5.5306 7.7527  2.16 5.5549 7.7985  2.18 5.5797 7.8438
    2.20 5.6050 7.8889  2.22 5.6306 7.9337  2.24 5.6563 7.9785  2.26 5.6820 8.0235  2.28 5.7076 8.0682
    2.30 5.7327 8.1123  2.32 5.7563 8.1556  2.34 5.7777 8.1985  2.36 5.8024 8.2410  2.38 5.8293 8.2832
    2.40 5.8543 8.3253  2.42 5.8766 8.3673  2.44 5.8957 8.4091  2.46 5.9110 8.4509  2.48 5.9236 8.4927
    2.50 5.9358 8.5344
"""

_METALS = {
    "al": ("Al", "Al, Rakić et al. 1998 Lorentz-Drude model"),
    "ag": ("Ag", "Ag, Johnson & Christy 1972"),
    "au": ("Au", "Au, Johnson & Christy 1972"),
    "cu": ("Cu", "Cu, Johnson & Christy 1972"),
    "w": ("W", "W, Rakić et al. 1998 Lorentz-Drude model"),
    "mo": ("Mo", "Mo, Kirillova et al. 1971"),
    "stainless steel": ("stainless steel", "austenitic stainless steel, Karlsson & Ribbing 1982"),
}
METALS = tuple(entry[0] for entry in _METALS.values())


def _nk_rows(text):
    um, n, k = np.array(text.split(), dtype=np.float64).reshape(-1, 3).T
    return um * 1e3, n, k


def metal(name):
    """Complex index n + i k of a metal: ``(n, k)``, two :class:`BoundedTable` (dimensionless, vacuum nm).

    ``name`` (case-insensitive) and the tabulated range: "Al" and "W" 247.97-12398.4 nm, "Ag", "Au",
    "Cu" 187.9-1937 nm, "Mo" 265-20000 nm, "stainless steel" 200-2500 nm (sources in the module
    docstring). Beyond the range, evaluation raises ValueError; unknown names raise ValueError listing
    the known ones. Use them e.g. as ``Conductor(*metal("Al"))``.
    """
    symbol, source = _lookup(_METALS, name, "metal")
    if symbol in _LORENTZ_DRUDE:
        low_eV, high_eV = _LD_ENERGIES_EV
        nm = np.geomspace(_HC_EV_NM / high_eV, _HC_EV_NM / low_eV, _LD_POINTS)
        n, k = _lorentz_drude_nk(symbol, nm)
    elif symbol in _JOHNSON_CHRISTY:
        nm, n, k = _nk_rows(_JOHNSON_CHRISTY[symbol])
    elif symbol == "Mo":
        nm, n, k = _nk_rows(_MOLYBDENUM_KIRILLOVA)
    else:
        nm, n, k = _nk_rows(_STAINLESS_KARLSSON_RIBBING)
    return BoundedTable(nm, n, f"n of {source}"), BoundedTable(nm, k, f"k of {source}")


def fitted_conductor(reflectance):
    """(n, k) spectral functions of a conductor whose normal-incidence reflectance is ``reflectance``
    (a spectral function in [0, 1]), e.g. a Blender metal's base colour.

    At each wavelength r = reflectance(lambda) (below 1 - 1e-9) is mapped by O. Gulbrandsen's
    "Artist Friendly Metallic Fresnel" (JCGT 3(4), 2014) with the edge tint g = r + (1 - r) (6/7)^5,
    Schlick's reflectance at cos = 1/7 (82 deg): Cycles' F82 of a metal of Specular Tint white, mapped
    the same way by Cycles for thin films on metals (kernel/closure/bsdf_microfacet.h). Then
    n = g (1 - r)/(1 + r) + (1 - g)(1 + sqrt r)/(1 - sqrt r) = g (1 - r)/(1 + r) + (1 - (6/7)^5)(1 + sqrt r)^2
    and k = sqrt((r (n + 1)^2 - (n - 1)^2) / (1 - r)), so that ((n - 1)^2 + k^2) / ((n + 1)^2 + k^2) = r.
    """
    return FittedIndex(reflectance, 0), FittedIndex(reflectance, 1)


_SCHLICK_82 = (6.0 / 7.0) ** 5  # Schlick's (1 - cos)^5 at cos = 1/7


_MAX_METAL_REFLECTANCE = 1.0 - 1e-9  # k grows without bound as F0 -> 1: a white metal gets F0 = 1 - 1e-9


def _gulbrandsen(F0):
    r = np.minimum(F0, _MAX_METAL_REFLECTANCE)
    g = r + (1.0 - r) * _SCHLICK_82
    n = g * (1.0 - r) / (1.0 + r) + (1.0 - _SCHLICK_82) * (1.0 + np.sqrt(r)) ** 2
    k = np.sqrt(np.maximum(r * (n + 1.0) ** 2 - (n - 1.0) ** 2, 0.0) / (1.0 - r))
    return n, k


class FittedIndex(SpectralFunction):
    """n (``part`` 0) or k (1) of :func:`fitted_conductor` at each wavelength of a reflectance spectrum.

    Integrals by 8-point Gauss-Legendre on panels at most 2 nm wide.
    """

    def __init__(self, reflectance_spectrum, part):
        self.reflectance, self.part = reflectance_spectrum, part
        self.is_constant = reflectance_spectrum.is_constant

    def __call__(self, wavelength_nm):
        return _gulbrandsen(self.reflectance(np.asarray(wavelength_nm, dtype=np.float64)))[self.part]

    def _integrals(self, edges_nm):
        return quadrature_integrals(self, edges_nm, 2.0)

    def scaled(self, factor):
        return ProductSpectrum(self, ConstantSpectrum(factor))
