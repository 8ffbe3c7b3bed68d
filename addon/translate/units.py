"""Blender units and band-less Blender quantities -> engine metres and spectra.

Units
    Lengths are Blender units (BU) times ``unit_settings.scale_length`` (metres per BU; a stored 0 is
    read as 1). Cycles ignores ``scale_length``; Étendue does not, so with scale_length != 1 its
    irradiances differ from Cycles' by 1 / scale_length^2. Geometry keeps its local BU coordinates and
    is placed by ``s M`` (:func:`to_metres`): world metres = s (M @ v_local).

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

import math
from functools import lru_cache

import numpy as np

from ...engine import Band, BlackbodySpectrum, Transform
from ...engine.spectral.colour import rgb_to_spectrum, spectrum_to_linear_rec709

REFERENCE_BAND_NM = (380.0, 780.0)
"""The band (nm) over which band-less Blender quantities are spread, and RGB <-> spectrum is defined."""
REFERENCE_WIDTH_NM = REFERENCE_BAND_NM[1] - REFERENCE_BAND_NM[0]
"""400 nm: a Blender quantity Q becomes Q / 400 per nm."""

_REC709_LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def to_metres(matrix_world, metres_per_unit):
    """Engine :class:`Transform` of a Blender 4x4 world matrix (BU), mapping local BU to world metres.

    world_m = s (M @ v_local_BU) with s = ``metres_per_unit``: both the linear part (rotation and
    object scale) and the translation are multiplied by s. Geometry given in local BU (mesh vertices,
    shape sizes) is thus placed and sized in metres; observers keep only the rotation and the
    (metre) translation of it, lights their origin and axes.
    """
    m = np.array(matrix_world, dtype=np.float64).reshape(4, 4)
    s = float(metres_per_unit)
    if not (math.isfinite(s) and s > 0):
        raise ValueError(f"metres_per_unit must be finite and > 0, got {metres_per_unit!r}")
    m[:3, :] *= s
    return Transform(m)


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
