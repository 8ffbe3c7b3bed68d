"""What a reading becomes as images: render passes, the viewport's picture, EXR channels, CCD power maps.

Images here are float64 arrays (ny, nx[, channels]), row 0 at the top. Blender's render passes and
images run bottom to top in float32 (:func:`float32_rows_bottom_up`).

Camera passes (:func:`images`): Combined = linear Rec.709 RGBA of the spectral estimate (a band-less
radiance S renders as S: :mod:`etendue.addon.translate.units`), ``Radiance`` = radiance over the
observation band (W/m^2/sr), ``RelError`` = its relative standard error (NaN where unknown: a pixel
with fewer than 2 samples), ``Samples`` = samples each pixel got. :func:`camera_channels` names them for
an EXR file.

CCD power map (:func:`power_map`): ``power`` (W per pixel), ``power_error`` (its standard error, NaN
where unknown) and ``samples`` per pixel, straight from the reading, for the EXR file and the Blender
image alike.
"""

import numpy as np

from ..engine.spectral.colour import spectrum_to_linear_rec709
from .translate.units import REFERENCE_WIDTH_NM

PASSES = (("Radiance", "W/m^2/sr over the band"), ("RelError", "relative standard error"),
          ("Samples", "samples per pixel"))
"""The render passes besides Combined: (name, what it holds)."""


def images(reading, band):
    """Pass images (ny, nx, channels), row 0 at the top: combined RGBA and the named passes."""
    radiance = np.asarray(reading.radiance_W_m2_sr, dtype=np.float64)
    error = np.asarray(reading.radiance_error_W_m2_sr, dtype=np.float64)
    rgb = spectrum_to_linear_rec709(reading.spectral_radiance_W_m2_sr_nm, band) * REFERENCE_WIDTH_NM
    combined = np.concatenate([rgb, np.ones(radiance.shape + (1,))], axis=2)
    rel = np.divide(error, radiance, out=np.zeros_like(error), where=radiance != 0)  # NaN: unknown
    samples = reading.pixel_samples.astype(np.float64)
    return {"Combined": combined, "Radiance": radiance[..., None], "RelError": rel[..., None],
            "Samples": samples[..., None]}


def camera_channels(reading, band):
    """The camera's EXR channels ({name: (ny, nx)}): R, G, B, A, radiance, rel_error, samples."""
    planes = images(reading, band)
    rgba = planes["Combined"]
    return {"R": rgba[..., 0], "G": rgba[..., 1], "B": rgba[..., 2], "A": rgba[..., 3],
            "radiance": planes["Radiance"][..., 0], "rel_error": planes["RelError"][..., 0],
            "samples": planes["Samples"][..., 0]}


def power_map(reading):
    """A CCD reading's maps ({name: (ny, nx)}): power (W), power_error (W), samples (float32 counts)."""
    return {"power": np.asarray(reading.power_W), "power_error": np.asarray(reading.power_error_W),
            "samples": reading.pixel_samples.astype(np.float32)}


def float32_rows_bottom_up(image):
    """Blender's pass layout: float32, rows bottom to top, values clipped to float32's range."""
    finite_max = np.finfo(np.float32).max
    return np.clip(image[::-1], -finite_max, finite_max).astype(np.float32).ravel()
