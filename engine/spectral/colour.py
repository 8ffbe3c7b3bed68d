"""Colour: CIE 1931 XYZ of spectra, linear Rec.709 RGB, and bounded RGB -> spectrum upsampling (float64).

Colour matching functions
    The CIE 1931 2-degree observer by the multi-lobe piecewise-Gaussian fit (their Eq. 4) of C. Wyman,
    P.-P. Sloan and P. Shirley, "Simple Analytic Approximations to the CIE XYZ Color Matching Functions",
    JCGT 2(2), 2013. The authors report its error to be below the spread between the observers pooled
    into the CIE standard. Over 360-830 nm the tabulated CMFs each integrate to about 106.86 nm; the
    fit gives 106.77, 106.92 and 106.88 nm (within 0.1 %), and its point values are within about 1 %
    of the CMF peaks. The CMFs are dimensionless: XYZ of a radiance in W/m^2/sr/nm is in W/m^2/sr.

Spectrum -> RGB convention (equal-energy white)
    An equal-energy spectrum is white: ``spectrum_to_linear_rec709`` divides XYZ by Y_E, the integral
    of ybar over the reference range 380-780 nm, adapts the white of the fitted CMFs over that range,
    (X_E, Y_E, Z_E) / Y_E, to D65 by the Bradford transform, then applies ``XYZ_TO_LINEAR_REC709``.
    A flat spectral radiance L (per nm) over 380-780 nm thus gives RGB (L, L, L), of luminance L.
    Spectra reaching past 380-780 nm also pick up the (small) CMF tails there.

RGB -> spectrum (Jakob & Hanika 2019)
    W. Jakob and J. Hanika, "A Low-Dimensional Function Space for Efficient Spectral Upsampling",
    Computer Graphics Forum 38(2), 2019: s(lambda) = S(c0 x^2 + c1 x + c2), S(z) = 1/2 + z / (2 sqrt(1 + z^2)),
    x = (lambda - 380 nm) / 400 nm, so 0 <= s <= 1. Instead of the paper's precomputed table, the three
    coefficients are fitted per colour (about 1 ms) by Levenberg-Marquardt from c = 0, on the CIELAB
    (D65 white) difference between the target and the colour of s under the equal-energy convention
    above, with s sampled at the centres of 1 nm bins and |c_i| <= 1000. The target is the colour
    scaled to a largest component of 1 and the spectrum is scaled back (:func:`rgb_to_spectrum`):
    the sigmoid family cannot make dark saturated colours directly, its tails near 0 being too heavy.
    Measured round trip rgb -> spectrum -> 40 bins over 380-780 nm -> rgb: within 0.4 % of max(rgb)
    for all colours tried across the Rec.709 cube (~1e-5 with 1 nm bins); colours the family cannot
    reach (within ~0.01 of white but not grey) miss by up to 0.04 in CIELAB.
"""

import math

import numpy as np

from .spectrum import (
    Band,
    ConstantSpectrum,
    SpectralFunction,
    non_negative,
    quadrature_integrals,
)

# Lobes of the Wyman-Sloan-Shirley fit, one per row: amplitude, mean (nm), sigma below and above the mean (nm).
_LOBES = np.array(
    [
        (1.056, 599.8, 37.9, 31.0),
        (0.362, 442.0, 16.0, 26.7),
        (-0.065, 501.1, 20.4, 26.2),
        (0.821, 568.8, 46.9, 40.5),
        (0.286, 530.9, 16.3, 31.1),
        (1.217, 437.0, 11.8, 36.0),
        (0.681, 459.0, 26.0, 13.8),
    ]
)
# Which of xbar, ybar, zbar each lobe adds to.
_LOBE_TO_CMF = np.repeat(np.eye(3), (3, 2, 2), axis=0)
_ERF = np.vectorize(math.erf, otypes=[np.float64])


def _lobe_sum(wavelength_nm, antiderivative):
    """The CMFs (..., 3) at ``wavelength_nm``, or their antiderivatives (each lobe's is 0 at its mean)."""
    lam = np.asarray(wavelength_nm, dtype=np.float64)[..., None]
    amplitude, mean, below, above = _LOBES.T
    sigma = np.where(lam < mean, below, above)
    t = (lam - mean) / sigma
    lobes = sigma * np.sqrt(np.pi / 2) * _ERF(t / np.sqrt(2)) if antiderivative else np.exp(-0.5 * t * t)
    return (amplitude * lobes) @ _LOBE_TO_CMF


def cie_xyz(wavelength_nm):
    """CIE 1931 (xbar, ybar, zbar) at ``wavelength_nm`` (nm, any shape): array of shape (..., 3)."""
    return _lobe_sum(wavelength_nm, antiderivative=False)


def xyz_bin_weights(band):
    """Integral in nm of each CMF over each bin of ``band`` (exact via erf, to ~1e-14 nm): (bins, 3).

    ``XYZ = sum over bins of spectral_value[bin] * weights[bin]`` for bin-averaged spectral values.
    """
    return np.diff(_lobe_sum(band.edges_nm, antiderivative=True), axis=0)


def spectrum_to_xyz(spectral_values, band):
    """CIE XYZ of bin averages ``spectral_values`` (..., band.bins): (..., 3), in value units times nm."""
    values = np.asarray(spectral_values, dtype=np.float64)
    if values.shape[-1:] != (band.bins,):
        raise ValueError(f"spectral_values must end in an axis of band.bins = {band.bins}, got shape {values.shape}")
    return values @ xyz_bin_weights(band)


def _xy_to_xyz(x, y):
    return np.array([x / y, 1.0, (1.0 - x - y) / y])


# Rec.709 / sRGB primaries and D65 white (chromaticities); the matrix is derived so that D65 -> (1, 1, 1).
_D65_XYZ = _xy_to_xyz(0.3127, 0.3290)
_PRIMARIES_XYZ = np.column_stack([_xy_to_xyz(0.64, 0.33), _xy_to_xyz(0.30, 0.60), _xy_to_xyz(0.15, 0.06)])
_REC709_TO_XYZ = _PRIMARIES_XYZ * np.linalg.solve(_PRIMARIES_XYZ, _D65_XYZ)
XYZ_TO_LINEAR_REC709 = np.linalg.inv(_REC709_TO_XYZ)
"""XYZ (D65 white, Y = 1) -> linear Rec.709 RGB, 3x3 (read-only), acting on column vectors."""
XYZ_TO_LINEAR_REC709.flags.writeable = False


def xyz_to_linear_rec709(xyz):
    """Linear Rec.709 RGB (..., 3) of XYZ (..., 3) relative to a D65 white of Y = 1."""
    return np.asarray(xyz, dtype=np.float64) @ XYZ_TO_LINEAR_REC709.T


def linear_rec709_to_xyz(rgb):
    """XYZ (..., 3), D65 white of Y = 1, of linear Rec.709 RGB (..., 3)."""
    return np.asarray(rgb, dtype=np.float64) @ _REC709_TO_XYZ.T


# The reference range: its equal-energy white is the RGB white, and rgb_to_spectrum fits over it.
_REFERENCE_MIN_NM, _REFERENCE_MAX_NM = 380.0, 780.0
_BRADFORD = np.array([[0.8951, 0.2664, -0.1614], [-0.7502, 1.7135, 0.0367], [0.0389, -0.0685, 1.0296]])


def _bradford(source_white, target_white):
    """Bradford chromatic adaptation matrix taking XYZ under ``source_white`` to ``target_white``."""
    gains = (_BRADFORD @ target_white) / (_BRADFORD @ source_white)
    return np.linalg.solve(_BRADFORD, gains[:, None] * _BRADFORD)


_EQUAL_ENERGY_XYZ = xyz_bin_weights(Band(_REFERENCE_MIN_NM, _REFERENCE_MAX_NM, 1))[0]
# Spectral XYZ (value units times nm) -> D65-relative XYZ in which a flat spectrum of 1 is the white.
_SPECTRAL_TO_D65_XYZ = _bradford(_EQUAL_ENERGY_XYZ / _EQUAL_ENERGY_XYZ[1], _D65_XYZ) / _EQUAL_ENERGY_XYZ[1]


def spectrum_to_linear_rec709(spectral_values, band):
    """Linear Rec.709 RGB (..., 3) of bin averages (..., band.bins), equal-energy white (module docstring).

    A flat spectrum of value L over 380-780 nm gives (L, L, L).
    """
    return xyz_to_linear_rec709(spectrum_to_xyz(spectral_values, band) @ _SPECTRAL_TO_D65_XYZ.T)


_FIT_BAND = Band(_REFERENCE_MIN_NM, _REFERENCE_MAX_NM, 400)
_FIT_X = (_FIT_BAND.centres_nm - _REFERENCE_MIN_NM) / (_REFERENCE_MAX_NM - _REFERENCE_MIN_NM)
_FIT_BASIS = np.column_stack([_FIT_X**2, _FIT_X, np.ones_like(_FIT_X)])
# D65-relative XYZ of a spectrum = its values at the 1 nm bin centres of _FIT_BAND @ _FIT_XYZ_WEIGHTS.
_FIT_XYZ_WEIGHTS = xyz_bin_weights(_FIT_BAND) @ _SPECTRAL_TO_D65_XYZ.T


def _sigmoid(z):
    """Jakob-Hanika's S(z) = 1/2 + z / (2 sqrt(1 + z^2)), in (0, 1)."""
    return 0.5 + 0.5 * z / np.sqrt(1.0 + z * z)


class SigmoidSpectrum(SpectralFunction):
    """Jakob-Hanika spectrum ``scale * S(c0 x^2 + c1 x + c2)`` with x = (lambda - 380 nm) / 400 nm.

    Values lie in [0, scale]: a dimensionless reflectance for scale <= 1, otherwise in the unit that
    ``scale`` carries (W/m^2/sr/nm for emission). Outside 380-780 nm x is held at 0 or 1, so the end
    values continue flat. Integrals use 8-point Gauss-Legendre on panels at most 10 nm wide and at most
    half the distance from the real axis to the nearest complex pole of s (relative error ~1e-14).
    """

    def __init__(self, coefficients, scale=1.0):
        coefficients = np.array(coefficients, dtype=np.float64)
        if coefficients.shape != (3,) or not np.all(np.isfinite(coefficients)):
            raise ValueError(f"coefficients must be 3 finite numbers (c0, c1, c2), got {coefficients!r}")
        coefficients.flags.writeable = False
        self.coefficients = coefficients
        self.scale = non_negative(scale, "scale")

    def _unscaled(self, wavelength_nm):
        """S(c0 x^2 + c1 x + c2) at wavelengths within 380-780 nm."""
        x = (wavelength_nm - _REFERENCE_MIN_NM) / (_REFERENCE_MAX_NM - _REFERENCE_MIN_NM)
        c0, c1, c2 = self.coefficients
        return _sigmoid((c0 * x + c1) * x + c2)

    def __call__(self, wavelength_nm):
        wl = np.clip(np.asarray(wavelength_nm, dtype=np.float64), _REFERENCE_MIN_NM, _REFERENCE_MAX_NM)
        return self.scale * self._unscaled(wl)

    def _integrals(self, edges_nm):
        inside = quadrature_integrals(
            self._unscaled, np.clip(edges_nm, _REFERENCE_MIN_NM, _REFERENCE_MAX_NM), self._panel_nm()
        )
        below = np.diff(np.minimum(edges_nm, _REFERENCE_MIN_NM)) * self._unscaled(_REFERENCE_MIN_NM)
        above = np.diff(np.maximum(edges_nm, _REFERENCE_MAX_NM)) * self._unscaled(_REFERENCE_MAX_NM)
        return self.scale * (below + inside + above)

    def _panel_nm(self):
        """Half the distance (nm, at most 10) from 380-780 nm to the nearest pole of s, where z = +-i."""
        c0, c1, c2 = self.coefficients
        poles = np.concatenate([np.roots([c0, c1, c2 - 1j]), np.roots([c0, c1, c2 + 1j])])
        distance = np.abs(poles - np.clip(poles.real, 0.0, 1.0)) * (_REFERENCE_MAX_NM - _REFERENCE_MIN_NM)
        return min(10.0, 0.5 * distance.min(initial=np.inf))

    def scaled(self, factor):
        return SigmoidSpectrum(self.coefficients, self.scale * non_negative(factor, "factor"))


# Bound on |c_i|: keeps fits of unreachable colours from sharpening without end (and quadrature cheap).
_MAX_COEFFICIENT = 1e3
_LAB_DELTA = 6.0 / 29.0
_LAB_MATRIX = np.array([[0.0, 116.0, 0.0], [500.0, -500.0, 0.0], [0.0, 200.0, -200.0]])
_LAB_OFFSET = np.array([-16.0, 0.0, 0.0])


def _lab_and_jacobian(xyz):
    """CIELAB (D65 white of Y = 1) of ``xyz`` and its 3x3 derivative with respect to xyz."""
    t = xyz / _D65_XYZ
    cube = t > _LAB_DELTA**3
    root = np.cbrt(np.maximum(t, _LAB_DELTA**3))  # only used where t > delta^3
    f = np.where(cube, root, t / (3.0 * _LAB_DELTA**2) + 4.0 / 29.0)
    slope = np.where(cube, 1.0 / (3.0 * root * root), 1.0 / (3.0 * _LAB_DELTA**2))
    return _LAB_MATRIX @ f + _LAB_OFFSET, _LAB_MATRIX * (slope / _D65_XYZ)


def _fit_coefficients(rgb, iterations=40):
    """Levenberg-Marquardt fit of (c0, c1, c2) giving S(c0 x^2 + c1 x + c2) the linear Rec.709 colour ``rgb``.

    Stops at a CIELAB miss below 1e-9, or once a step gains under 1e-6 (an unreachable colour).
    """
    target, _ = _lab_and_jacobian(linear_rec709_to_xyz(rgb))

    def residual_and_jacobian(c):
        z = _FIT_BASIS @ c
        lab, dlab_dxyz = _lab_and_jacobian(_sigmoid(z) @ _FIT_XYZ_WEIGHTS)
        ds_dc = (0.5 / (1.0 + z * z) ** 1.5)[:, None] * _FIT_BASIS
        return lab - target, dlab_dxyz @ (_FIT_XYZ_WEIGHTS.T @ ds_dc)

    c = np.zeros(3)
    r, jac = residual_and_jacobian(c)
    damping = 1e-3
    for _ in range(iterations):
        normal = jac.T @ jac
        step = np.linalg.solve(normal + damping * np.diag(np.diag(normal)), -jac.T @ r)
        candidate = np.clip(c + step, -_MAX_COEFFICIENT, _MAX_COEFFICIENT)
        r_new, jac_new = residual_and_jacobian(candidate)
        if r_new @ r_new < r @ r:
            improvement = 1.0 - (r_new @ r_new) / (r @ r)
            c, r, jac, damping = candidate, r_new, jac_new, damping / 3.0
            if r @ r < 1e-18 or improvement < 1e-6:
                break
        else:
            damping *= 4.0
    return c


def rgb_to_spectrum(rgb):
    """Bounded spectrum (Jakob & Hanika 2019) with linear Rec.709 colour ``rgb`` (3 finite values >= 0).

    Greys (g, g, g), black and white included, give ``ConstantSpectrum(g)`` exactly. Any other colour
    gives ``SigmoidSpectrum(fit(rgb / m), scale=m)`` with m = max(rgb): the sigmoid is fitted to the
    colour normalised to a largest component of 1 (module docstring), so the values lie in [0, m]
    (a valid reflectance when m <= 1, an emission spectrum of the right brightness when m > 1).
    Out-of-gamut colours get the closest fit in CIELAB.
    """
    rgb = np.array(rgb, dtype=np.float64)
    if rgb.shape != (3,) or not np.all(np.isfinite(rgb)) or np.any(rgb < 0):
        raise ValueError(f"rgb must be 3 finite values >= 0, got {rgb!r}")
    peak = float(rgb.max())
    if rgb.min() == peak:
        return ConstantSpectrum(peak)
    return SigmoidSpectrum(_fit_coefficients(rgb / peak), peak)
