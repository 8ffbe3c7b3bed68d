"""Wavelength bands and spectral functions (float64; vacuum wavelengths in nm).

A :class:`Band` is the observation range split into equal bins. A :class:`SpectralFunction` is any
quantity of wavelength (radiance in W/m^2/sr/nm, a dimensionless reflectance, ...) that the tracer
needs only as exact averages over bins and integrals over ranges:

* :class:`ConstantSpectrum` the same value at every wavelength,
* :class:`TabulatedSpectrum` piecewise-linear through a table, integrated exactly,
* :class:`BlackbodySpectrum` Planck spectral radiance in W/m^2/sr/nm, integrated by quadrature.

The physical constants are the exact SI values of the 2019 redefinition.
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

PLANCK_H = 6.62607015e-34  # J s
SPEED_OF_LIGHT = 299792458.0  # m/s
BOLTZMANN_K = 1.380649e-23  # J/K

# Second radiation constant h c / k in nm K: Planck's exponent is _C2_NM_K / (lambda_nm T).
_C2_NM_K = PLANCK_H * SPEED_OF_LIGHT / BOLTZMANN_K * 1e9
# Above this exponent the Planck integrand x^3 / (e^x - 1) is below 1e-295: treated as zero.
_X_MAX = 700.0
_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(8)


def finite_number(value, name):
    """``value`` as a float, or ValueError naming ``name`` if it is not a finite number."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number, got {value!r}") from None
    if not np.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return number


def non_negative(value, name):
    number = finite_number(value, name)
    if number < 0:
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    return number


def quadrature_integrals(f, edges, max_panel):
    """Integrals of ``f`` over each [edges[i], edges[i+1]] (``edges`` non-decreasing).

    Each interval is split into equal panels no wider than ``max_panel``, each integrated by 8-point
    Gauss-Legendre. ``f`` maps an array of abscissae to values of the same shape.
    """
    widths = np.diff(edges)
    panels = np.maximum(np.ceil(widths / max_panel), 1).astype(np.int64)
    owner = np.repeat(np.arange(widths.size), panels)
    first_panel = np.cumsum(panels) - panels
    step = widths[owner] / panels[owner]
    centres = edges[owner] + (np.arange(owner.size) - first_panel[owner] + 0.5) * step
    abscissae = centres[:, None] + 0.5 * step[:, None] * _GAUSS_NODES
    return np.bincount(owner, weights=0.5 * step * (f(abscissae) @ _GAUSS_WEIGHTS), minlength=widths.size)


@dataclass(frozen=True)
class Band:
    """Wavelength band [min_nm, max_nm] divided into ``bins`` equal bins (vacuum wavelengths, nm)."""

    min_nm: float
    max_nm: float
    bins: int

    def __post_init__(self):
        min_nm = finite_number(self.min_nm, "min_nm")
        if min_nm <= 0:
            raise ValueError(f"min_nm must be finite and > 0 nm, got {self.min_nm!r}")
        max_nm = finite_number(self.max_nm, "max_nm")
        if max_nm <= min_nm:
            raise ValueError(f"max_nm must be finite and > min_nm = {min_nm} nm (empty band), got {self.max_nm!r}")
        if isinstance(self.bins, bool) or not isinstance(self.bins, (int, np.integer)) or self.bins < 1:
            raise ValueError(f"bins must be an integer >= 1, got {self.bins!r}")
        object.__setattr__(self, "min_nm", min_nm)
        object.__setattr__(self, "max_nm", max_nm)
        object.__setattr__(self, "bins", int(self.bins))

    @property
    def edges_nm(self):
        """The ``bins + 1`` bin edges in nm, from min_nm to max_nm."""
        return np.linspace(self.min_nm, self.max_nm, self.bins + 1)

    @property
    def centres_nm(self):
        """The ``bins`` bin centres in nm."""
        edges = self.edges_nm
        return 0.5 * (edges[:-1] + edges[1:])

    @property
    def width_nm(self):
        return self.max_nm - self.min_nm

    @property
    def bin_width_nm(self):
        return self.width_nm / self.bins


class Binning:
    """How a compiled scene turns spectral functions into the values its rays carry.

    Called with a :class:`SpectralFunction`, it gives the exact bin averages over ``band`` (one value,
    the band average, when ``flat``); :meth:`nodes` gives Gauss-Legendre wavelengths within each bin,
    for quantities that must be averaged after a non-linear map (a metal's Fresnel reflectance).
    """

    def __init__(self, band, flat=False):
        self.band, self.flat = band, bool(flat)

    def __call__(self, spectrum):
        values = spectrum.bin_average(self.band)
        return np.full(1, values.mean()) if self.flat else values

    def nodes(self, per_bin=16, breaks=()):
        """(wavelengths (bins, q) nm, weights (bins, q), each row summing to 1): Gauss-Legendre rules on
        the pieces of every bin split at ``breaks`` (e.g. the kinks of tabulated factors), about
        ``per_bin`` points per bin and at least 2 per piece; rows are padded with zero weights."""
        edges = np.array([self.band.min_nm, self.band.max_nm]) if self.flat else self.band.edges_nm
        breaks = np.unique(np.asarray(breaks, dtype=np.float64))
        rows = []
        for lo, hi in zip(edges[:-1], edges[1:]):
            points = np.concatenate([[lo], breaks[(breaks > lo) & (breaks < hi)], [hi]])
            x, w = np.polynomial.legendre.leggauss(max(2, -(-per_bin // (len(points) - 1))))
            a, b = points[:-1, None], points[1:, None]
            rows.append(((0.5 * (a + b) + 0.5 * (b - a) * x).ravel(), (0.5 * (b - a) * w / (hi - lo)).ravel()))
        q = max(len(l) for l, _ in rows)
        wavelengths = np.array([np.pad(l, (0, q - len(l)), mode="edge") for l, _ in rows])
        weights = np.array([np.pad(wt, (0, q - len(wt))) for _, wt in rows])
        return wavelengths, weights


class SpectralFunction(ABC):
    """A non-negative function of wavelength (nm), known through its integrals.

    Values carry the unit of the quantity (e.g. W/m^2/sr/nm); integrals carry that unit times nm.
    Subclasses implement :meth:`_integrals` and :meth:`scaled`.
    """

    is_constant = False

    @abstractmethod
    def _integrals(self, edges_nm):
        """Integrals over each [edges_nm[i], edges_nm[i+1]] (positive, non-decreasing edges)."""

    @abstractmethod
    def scaled(self, factor):
        """A new function equal to this one times ``factor`` (finite, >= 0)."""

    @abstractmethod
    def __call__(self, wavelength_nm):
        """Point values at ``wavelength_nm`` (array-friendly, nm > 0)."""

    def bin_average(self, band):
        """Exact average over each bin of ``band``: (band.bins,) float64."""
        return self._integrals(band.edges_nm) / band.bin_width_nm

    def integral(self, min_nm, max_nm):
        """Integral over [min_nm, max_nm] (0 < min_nm <= max_nm, finite), in value units times nm."""
        lo, hi = finite_number(min_nm, "min_nm"), finite_number(max_nm, "max_nm")
        if lo <= 0:
            raise ValueError(f"min_nm must be finite and > 0 nm, got {min_nm!r}")
        if hi < lo:
            raise ValueError(f"max_nm must be finite and >= min_nm = {lo} nm, got {max_nm!r}")
        return float(self._integrals(np.array([lo, hi]))[0])

    def max_value(self, band):
        """The largest bin average over ``band`` (a bound for importance sampling and roulette)."""
        return float(np.max(self.bin_average(band)))


class ConstantSpectrum(SpectralFunction):
    """The same finite value >= 0 at every wavelength (units of the quantity it stands for)."""

    is_constant = True

    def __init__(self, value):
        self.value = non_negative(value, "value")

    def _integrals(self, edges_nm):
        return self.value * np.diff(edges_nm)

    def bin_average(self, band):
        return np.full(band.bins, self.value)

    def scaled(self, factor):
        return ConstantSpectrum(self.value * non_negative(factor, "factor"))

    def __call__(self, wavelength_nm):
        return np.full(np.shape(wavelength_nm), self.value)


class TabulatedSpectrum(SpectralFunction):
    """Piecewise-linear interpolation of a table of (wavelength in nm, value >= 0).

    Outside the table the function is 0 (``outside="zero"``) or holds the end values
    (``outside="clamp"``). Integrals are exact: the trapezoid rule over the table points and bin edges.
    """

    def __init__(self, wavelengths_nm, values, outside="zero"):
        wavelengths = np.array(wavelengths_nm, dtype=np.float64)
        values = np.array(values, dtype=np.float64)
        if wavelengths.ndim != 1 or wavelengths.size < 2:
            raise ValueError(f"wavelengths_nm must be a 1-D table of at least 2 points, got shape {wavelengths.shape}")
        if values.shape != wavelengths.shape:
            raise ValueError(f"values must have the shape of wavelengths_nm {wavelengths.shape}, got {values.shape}")
        if not np.all(np.isfinite(wavelengths)) or wavelengths[0] <= 0 or np.any(np.diff(wavelengths) <= 0):
            raise ValueError("wavelengths_nm must be finite, > 0 nm and strictly increasing")
        if not np.all(np.isfinite(values)) or np.any(values < 0):
            raise ValueError("values must be finite and >= 0")
        if outside not in ("zero", "clamp"):
            raise ValueError(f"outside must be 'zero' or 'clamp', got {outside!r}")
        wavelengths.flags.writeable = False
        values.flags.writeable = False
        self.wavelengths_nm, self.values, self.outside = wavelengths, values, outside

    def _integrals(self, edges_nm):
        table = self.wavelengths_nm
        inner = table[(table > edges_nm[0]) & (table < edges_nm[-1])]
        points = np.union1d(edges_nm, inner)
        heights = np.interp(points, table, self.values)
        pieces = 0.5 * (heights[:-1] + heights[1:]) * np.diff(points)
        if self.outside == "zero":
            middles = 0.5 * (points[:-1] + points[1:])
            pieces[(middles < table[0]) | (middles > table[-1])] = 0.0
        owner = np.searchsorted(edges_nm, points[:-1], side="right") - 1
        return np.bincount(owner, weights=pieces, minlength=edges_nm.size - 1)

    def scaled(self, factor):
        return TabulatedSpectrum(self.wavelengths_nm, self.values * non_negative(factor, "factor"), self.outside)

    def __call__(self, wavelength_nm):
        wl = np.asarray(wavelength_nm, dtype=np.float64)
        values = np.interp(wl, self.wavelengths_nm, self.values)
        if self.outside == "zero":
            values = np.where((wl < self.wavelengths_nm[0]) | (wl > self.wavelengths_nm[-1]), 0.0, values)
        return values


class BlackbodySpectrum(SpectralFunction):
    """Planck spectral radiance in W/m^2/sr/nm at ``temperature_K`` > 0, times ``scale`` >= 0.

    B(lambda) = 2 h c^2 / lambda^5 / (exp(h c / (lambda k T)) - 1) per metre of wavelength, times 1e-9
    per nm. Integrals substitute x = h c / (lambda k T), giving (2 k^4 T^4 / (h^3 c^2)) times the
    integral of x^3 / (e^x - 1) dx, computed by Gauss-Legendre on panels at most 1 wide in x (relative
    error far below 1e-12). This is overflow-free for any T and wavelength; the deep Wien tail
    (x > 700) is taken as exactly 0.
    """

    def __init__(self, temperature_K, scale=1.0):
        self.temperature_K = finite_number(temperature_K, "temperature_K")
        if self.temperature_K <= 0:
            raise ValueError(f"temperature_K must be finite and > 0 K, got {temperature_K!r}")
        self.scale = non_negative(scale, "scale")

    def _integrals(self, edges_nm):
        t = self.temperature_K
        x_edges = np.minimum(_C2_NM_K / (t * edges_nm), _X_MAX)[::-1]
        dimensionless = quadrature_integrals(lambda x: x**3 / np.expm1(x), x_edges, 1.0)[::-1]
        prefactor = 2.0 * (BOLTZMANN_K * t) ** 4 / (PLANCK_H**3 * SPEED_OF_LIGHT**2)  # W/m^2/sr
        return self.scale * prefactor * dimensionless

    def scaled(self, factor):
        return BlackbodySpectrum(self.temperature_K, self.scale * non_negative(factor, "factor"))

    def __call__(self, wavelength_nm):
        wl = np.asarray(wavelength_nm, dtype=np.float64)
        x = _C2_NM_K / (self.temperature_K * wl)
        with np.errstate(over="ignore"):
            per_m = 2.0 * PLANCK_H * SPEED_OF_LIGHT**2 / (wl * 1e-9) ** 5 / np.expm1(np.minimum(x, _X_MAX))
        return self.scale * np.where(x < _X_MAX, per_m * 1e-9, 0.0)


class PhotonsPerJoule(SpectralFunction):
    """lambda / (h c): photons per joule at each vacuum wavelength (1/J). Multiplies W into photons/s."""

    def _integrals(self, edges_nm):
        return np.diff(edges_nm**2) * 0.5e-9 / (PLANCK_H * SPEED_OF_LIGHT)

    def scaled(self, factor):
        return ProductSpectrum(self, ConstantSpectrum(factor))

    def __call__(self, wavelength_nm):
        return np.asarray(wavelength_nm, dtype=np.float64) * 1e-9 / (PLANCK_H * SPEED_OF_LIGHT)


class ProductSpectrum(SpectralFunction):
    """The product of spectral functions (e.g. emission x filter response x photons per joule).

    Integrals by 8-point Gauss-Legendre on panels at most 0.5 nm wide, split at the table points of
    tabulated factors so the piecewise-linear kinks fall on panel edges: exact for products of
    polynomial pieces up to degree 15 and accurate to ~1e-12 for smooth factors.
    """

    def __init__(self, *factors):
        if not factors or not all(isinstance(f, SpectralFunction) for f in factors):
            raise ValueError("ProductSpectrum needs one or more SpectralFunction factors")
        self.factors = factors
        self.is_constant = all(f.is_constant for f in factors)

    def __call__(self, wavelength_nm):
        return np.prod([f(wavelength_nm) for f in self.factors], axis=0)

    def _integrals(self, edges_nm):
        kinks = [f.wavelengths_nm for f in self.factors if isinstance(f, TabulatedSpectrum)]
        inner = np.concatenate([np.zeros(0)] + kinks)
        inner = inner[(inner > edges_nm[0]) & (inner < edges_nm[-1])]
        points = np.union1d(edges_nm, inner)
        pieces = quadrature_integrals(self, points, 0.5)
        owner = np.searchsorted(edges_nm, points[:-1], side="right") - 1
        return np.bincount(owner, weights=pieces, minlength=edges_nm.size - 1)

    def scaled(self, factor):
        return ProductSpectrum(*self.factors, ConstantSpectrum(factor))


class SumSpectrum(SpectralFunction):
    """The sum of spectral functions (e.g. a volume's emission terms)."""

    def __init__(self, terms):
        self.terms = tuple(terms)
        self.is_constant = all(term.is_constant for term in self.terms)

    def __call__(self, wavelength_nm):
        return sum(term(wavelength_nm) for term in self.terms)

    def _integrals(self, edges_nm):
        return sum(term._integrals(edges_nm) for term in self.terms)

    def scaled(self, factor):
        return SumSpectrum(term.scaled(factor) for term in self.terms)


def as_spectrum(value, name):
    """A :class:`SpectralFunction` from a function or a non-negative finite number (``name`` for errors)."""
    if isinstance(value, SpectralFunction):
        return value
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a spectral function or a number, got {value!r}") from None
    if not np.isfinite(number) or number < 0:
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    return ConstantSpectrum(number)
