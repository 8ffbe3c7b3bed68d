"""Band-less Blender quantities (watts, W/m^2, colours) -> engine spectra.

Lengths go to metres in :mod:`etendue.addon.settings` (:func:`~etendue.addon.settings.to_metres`).

Band-less Blender quantities
    Blender's watts, W/m^2 and colours carry no wavelength information. A quantity Q (W, W/sr, W/m^2,
    W/m^2/sr ...) of linear Rec.709 colour c becomes the spectral function
    ``rgb_to_spectrum(c).scaled(Q / 400)`` per nm: Q spread over the 400 nm wide reference band
    :data:`REFERENCE_BAND_NM` = 380-780 nm, the band over which the engine's RGB <-> spectrum
    conversions are defined (an equal-energy spectrum is white there). So a white Emission of
    strength S has the flat radiance S / 400 W/m^2/sr/nm, integrates to S W/m^2/sr over 380-780 nm and
    converts back to RGB (S, S, S) with ``spectrum_to_linear_rec709(values) * 400``. Outside the band
    the Jakob-Hanika spectra continue with their end values, so an observation band reaching beyond
    380-780 nm collects more than Q.
"""

from functools import lru_cache

import numpy as np

from ...engine import Band, BlackbodySpectrum
from ...engine.spectral.colour import rgb_to_spectrum, spectrum_to_linear_rec709

REFERENCE_BAND_NM = (380.0, 780.0)
"""The band (nm) over which band-less Blender quantities are spread, and RGB <-> spectrum is defined."""
REFERENCE_WIDTH_NM = REFERENCE_BAND_NM[1] - REFERENCE_BAND_NM[0]
"""400 nm: a Blender quantity Q becomes Q / 400 per nm."""

_REC709_LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def spectral(quantity, rgb):
    """The spectral function of a band-less quantity ``quantity`` of linear Rec.709 colour ``rgb``.

    ``rgb_to_spectrum(rgb).scaled(quantity / 400)``: per nm, spread over the reference band (module
    docstring). Negative colour components are clipped to 0.
    """
    return colour_spectrum(rgb_key(rgb)).scaled(float(quantity) / REFERENCE_WIDTH_NM)


def reflectance(rgb):
    """Spectral reflectance of a colour clipped to [0, 1]."""
    return colour_spectrum(rgb_key(np.clip(np.asarray(rgb, dtype=np.float64)[:3], 0.0, 1.0)))


def rgb_key(rgb):
    values = np.asarray(tuple(rgb)[:3], dtype=np.float64)
    values = np.where(np.isfinite(values), values, 0.0)
    return tuple(float(v) for v in np.maximum(values, 0.0))


@lru_cache(maxsize=4096)
def colour_spectrum(rgb):
    return rgb_to_spectrum(rgb)


def blackbody_rgb(temperature_K):
    """Linear Rec.709 colour of a Planck spectrum over 380-780 nm, scaled to luminance 1 (fallback of
    ``Light.temperature_color``)."""
    band = Band(*REFERENCE_BAND_NM, 400)
    rgb = spectrum_to_linear_rec709(BlackbodySpectrum(temperature_K).bin_average(band), band)
    rgb = np.maximum(rgb, 0.0)
    return rgb / float(_REC709_LUMINANCE @ rgb)


def emitted(rgb):
    """The emitted spectrum of an RGB radiance (W/m^2/sr per channel), None if black."""
    rgb = np.where(np.isfinite(rgb), rgb, 0.0)
    return spectral(1.0, rgb) if rgb.max() > 0 else None
