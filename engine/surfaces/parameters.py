"""Checks of scattering-model parameters: a bad value raises ValueError naming the setting.

Numbers (widths, indices) are checked when a BSDF is described; spectral reflectances and
transmittances are checked over the observation band when it is bound, as bin averages (bins, 1).
"""

import numpy as np

from ..spectral.spectrum import ConstantSpectrum, SpectralFunction


def albedo(binning, spectrum, name):
    """The bin averages (bins, 1) of a reflectance or transmittance ``spectrum``, which must be <= 1."""
    values = np.asarray(binning(spectrum), dtype=np.float64)
    if np.any(values > 1.0 + 1e-12):
        raise ValueError(f"{name} must lie in [0, 1] over the observation band")
    return values[:, None]


def positive_number(value, name, allow_zero=False):
    """``value`` as a finite float > 0 (>= 0 with ``allow_zero``)."""
    number = float(value)
    if not np.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        raise ValueError(f"{name} must be a finite number {'>=' if allow_zero else '>'} 0, got {value!r}")
    return number


def refractive_index(value, name):
    """A refractive index as a spectral function: a number > 0 or a SpectralFunction (dispersion)."""
    if not isinstance(value, SpectralFunction):
        return ConstantSpectrum(positive_number(value, name))
    return value
