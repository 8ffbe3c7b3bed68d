"""Scattering models (BSDFs): what a surface does with the light that reaches it.

A :class:`BSDF` describes a surface with spectral functions; :meth:`BSDF.bind` turns it into a model
for one observation (its spectra as bin averages, (bins, 1) columns) whose methods work on batches of
local directions (3, k) in the frame of the surface's geometric normal (+z: the side the shape's normal
points to, the "front"). Directions point away from the surface: ``wo`` towards the previous vertex of
the path (the observer's side), ``wi`` towards where the light comes from. A bound model has

* ``sample(wo, u)`` with u (3, k) uniforms -> :class:`ScatterSample`: ``wi``, ``weight`` (bins, k) =
  f |cos theta_i| / pdf for smooth lobes or the lobe's value over its choice probability for deltas,
  ``pdf`` (k,) (solid angle; the choice probability for deltas) and ``delta`` (k,) bool; weight 0 where
  sampling fails (below the horizon, total internal reflection of a microfacet refraction);
* ``eval(wo, wi)`` f |cos theta_i| (bins, k) and ``pdf(wo, wi)`` (k,) of the smooth lobes only, so
  light sampling and sampling of the BSDF combine by multiple importance sampling;
* flags: ``has_smooth`` (worth light sampling), ``smooth_transmits`` (a smooth lobe transmits: light
  sampling over the whole sphere),
  ``refracts`` (the surface bounds a medium: crossing it changes the medium) and ``effects`` (the
  names reported in readings).

Radiance transport: a transmission from the far side (index n_i) into the observer's side (n_o)
carries (n_o / n_i)^2 of the radiance (radiance / n^2 is what is conserved), included in f, so that
f(wo, wi) / n_o^2 = f(wi, wo) / n_i^2 (generalised reciprocity).

Models: :class:`Lambertian`, :class:`Mirror`, :class:`Conductor` (complex index, smooth or GGX),
:class:`Dielectric` (smooth or GGX, Fresnel, total internal reflection), :class:`ThinLambertian`
(diffuse reflection and transmission of a thin sheet), :class:`Transparent` (straight through) and
:class:`Mix` (weighted sums, Blender's Mix and Add shaders). Single-scattering GGX loses the energy of
light that would scatter between microfacets more than once: rough lobes have albedo below 1.
"""

from dataclasses import dataclass

import numpy as np

from ..geometry.vectors import dot
from ..sampling import warps
from ..spectral.spectrum import ConstantSpectrum, SpectralFunction

_COSINE = warps.CosineHemisphere()


@dataclass
class ScatterSample:
    """Sampled directions (3, k), weights (bins, k), pdfs (k,) and delta flags (k,)."""

    wi: np.ndarray
    weight: np.ndarray
    pdf: np.ndarray
    delta: np.ndarray


def _reflect_z(w):
    return np.array([-w[0], -w[1], w[2]])


def _reflect(w, m):
    return 2.0 * dot(w, m) * m - w


def _refract(w, m, eta):
    """Refraction of ``w`` through the interface of normal ``m`` (z >= 0) and relative index ``eta``.

    Returns (wt, etap, ok): etap = n_t / n_w, the index of the side wt enters over that of w's side;
    ok is False on total internal reflection.
    """
    cos_i = dot(w, m)
    etap = np.where(cos_i < 0, 1.0 / eta, eta)
    side = np.where(cos_i < 0, -1.0, 1.0)
    cos_i = np.abs(cos_i)
    sin2_t = (1.0 - cos_i) * (1.0 + cos_i) / (etap * etap)
    ok = sin2_t < 1.0
    cos_t = np.sqrt(np.maximum(1.0 - sin2_t, 0.0))
    wt = -w / etap + (cos_i / etap - cos_t) * (m * side)
    return wt, etap, ok


def _flip_to(w, sign):
    """``w`` with its z component multiplied by ``sign`` (k,): mirror a frame to a surface's other side."""
    return np.array([w[0], w[1], w[2] * sign])


def _side(w):
    return np.where(w[2] < 0, -1.0, 1.0)


def _albedo(binning, spectrum, name):
    values = np.asarray(binning(spectrum), dtype=np.float64)
    if np.any(values > 1.0 + 1e-12):
        raise ValueError(f"{name} must lie in [0, 1] over the observation band")
    return values[:, None]


def _positive_number(value, name, allow_zero=False):
    number = float(value)
    if not np.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        raise ValueError(f"{name} must be a finite number {'>=' if allow_zero else '>'} 0, got {value!r}")
    return number


def _index(value, name):
    """A refractive index as a spectral function: a number > 0 or a SpectralFunction (dispersion)."""
    if not isinstance(value, SpectralFunction):
        return ConstantSpectrum(_positive_number(value, name))
    return value


class BSDF:
    """Base of the scattering descriptions. ``specular``: every lobe is a delta."""

    specular = False

    def spectra(self):
        """The spectral functions the BSDF uses (whether a scene is spectrally flat depends on them)."""
        return ()

    def bind(self, binning):
        """The model for one observation: a :class:`~etendue.engine.spectral.spectrum.Binning`, whose call
        gives a spectrum's bin averages (bins,)."""
        raise NotImplementedError


class _Model:
    """Shared defaults of bound models: no smooth lobe, reflection only."""

    has_smooth = False
    smooth_transmits = False
    refracts = False
    dispersive = False
    effects = ()

    def __init__(self, bins):
        self.bins = bins

    def eval(self, wo, wi):
        return np.zeros((self.bins, wo.shape[1]))

    def pdf(self, wo, wi):
        return np.zeros(wo.shape[1])

    def at(self, wavelength_nm):
        """The model for paths at single wavelengths (k,) (only dispersive models depend on them)."""
        return self

    def _delta(self, wi, weight, pdf=None):
        k = wi.shape[1]
        weight = np.broadcast_to(weight, (self.bins, k))
        return ScatterSample(wi, weight, np.ones(k) if pdf is None else pdf, np.ones(k, dtype=bool))
