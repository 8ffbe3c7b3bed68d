"""Scattering models (BSDFs): what a surface does with the light that reaches it.

A :class:`BSDF` describes a surface with spectral functions; :meth:`BSDF.bind` turns it into a model
for one observation (its spectra as bin averages, (bins, 1) columns) whose methods work on batches of
local directions (3, k) in the frame of the surface's geometric normal (+z: the side the shape's normal
points to, the "front"). Directions point away from the surface: ``wo`` towards the previous vertex of
the path (the observer's side), ``wi`` towards where the light comes from. A :class:`BoundModel` has

* ``sample(wo, u)`` with u (3, k) uniforms -> :class:`ScatterSample`: ``wi``, ``weight`` (bins, k) =
  f |cos theta_i| / pdf for smooth lobes or the lobe's value over its choice probability for deltas,
  ``pdf`` (k,) (solid angle; the choice probability for deltas) and ``delta`` (k,) bool; weight 0 where
  sampling fails (below the horizon, total internal reflection of a microfacet refraction);
* ``eval(wo, wi)`` f |cos theta_i| (bins, k) and ``pdf(wo, wi)`` (k,) of the smooth lobes only, so
  light sampling and sampling of the BSDF combine by multiple importance sampling;
* ``lobes``: one :class:`Lobe` flag set per lobe (pbrt-v4's BxDFFlags: reflection or transmission,
  and diffuse, glossy or specular), from which follow ``has_smooth`` (a non-delta lobe: light sampling
  is worth it), ``smooth_transmits`` (a smooth lobe transmits: light sampling over the whole sphere),
  ``specular`` (every lobe a delta) and the ``effects`` named in readings; besides them ``refracts``
  (the surface bounds a medium: crossing it changes the medium) and ``dispersive`` (it depends on
  the wavelength within a bin: ``at(wavelength)`` gives the model for single-wavelength paths);
* ``fast_path()``: the :class:`FastPath` (an integrator kernel for one ideal lobe) that computes
  exactly this model, with its reflectance, or None: a model says so itself, so a subclass or a
  :class:`~etendue.engine.surfaces.mix.Mix` of such lobes takes the kernel too.

Radiance transport: a transmission from the far side (index n_i) into the observer's side (n_o)
carries (n_o / n_i)^2 of the radiance (radiance / n^2 is what is conserved), included in f, so that
f(wo, wi) / n_o^2 = f(wi, wo) / n_i^2 (generalised reciprocity).

Estimator: the integrator multiplies a path's throughput (dimensionless, per bin) by the sample
weight, which is unbiased for f |cos| / pdf; f is in 1/sr (a delta lobe's value is a pure number).

Models, one module per family: :mod:`~etendue.engine.surfaces.diffuse` (``Lambertian``,
``ThinLambertian``: diffuse reflection and transmission of a thin sheet),
:mod:`~etendue.engine.surfaces.conductor` (``Mirror``, ``Conductor``: complex index, smooth or GGX),
:mod:`~etendue.engine.surfaces.dielectric` (``Dielectric``: smooth or GGX, Fresnel, total internal
reflection), :mod:`~etendue.engine.surfaces.transparent` (straight through) and
:mod:`~etendue.engine.surfaces.mix` (weighted sums, Blender's Mix and Add shaders); their parts in
:mod:`~etendue.engine.surfaces.fresnel`, :mod:`~etendue.engine.surfaces.microfacet`,
:mod:`~etendue.engine.surfaces.local` (local-frame vector operations) and
:mod:`~etendue.engine.surfaces.parameters` (checks of their settings). Single-scattering GGX loses the
energy of light that would scatter between microfacets more than once: rough lobes have albedo below 1.
"""

import enum
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np


class Lobe(enum.IntFlag):
    """What one lobe of a scattering model does (pbrt-v4's BxDFFlags).

    REFLECTION / TRANSMISSION: back to the side light came from / through to the other side (relative
    to the frame's +z; a phase function's lobe covers the sphere, both). DIFFUSE, GLOSSY (smooth lobes,
    a density over solid angle) or SPECULAR (a delta: one direction per incident one).
    """

    REFLECTION = 1
    TRANSMISSION = 2
    DIFFUSE = 4
    GLOSSY = 8
    SPECULAR = 16

    @property
    def smooth(self):
        """A density over solid angle (diffuse or glossy), reachable by light sampling."""
        return bool(self & (Lobe.DIFFUSE | Lobe.GLOSSY))


class FastPath(enum.IntEnum):
    """The integrator's kernels for ideal lobes (:mod:`~etendue.engine.integrator.path`), without a
    bound model's general sample / eval / pdf.

    LAMBERT: f = rho / pi on the side the path arrives from, cosine-sampled about that side's normal,
    light sampling over its hemisphere; MIRROR: a delta reflection about the normal of weight rho, from
    both sides; SMOOTH_DIELECTRIC: a smooth interface of one relative index (the model's ``eta``, no
    dispersion) from both sides: Fresnel reflection with probability F (weight 1), else Snell refraction
    (weight 1 / etap^2). Their values are the material kinds in a compiled scene's tables
    (:mod:`~etendue.engine.scene.materials`; 3 is the general bound model's).
    """

    LAMBERT = 1
    MIRROR = 2
    SMOOTH_DIELECTRIC = 4


# The effects (names in readings) of surface lobes: (lobe, refracts) -> name.
_EFFECTS = {
    (Lobe.REFLECTION | Lobe.DIFFUSE, False): "diffuse reflection",
    (Lobe.REFLECTION | Lobe.GLOSSY, False): "glossy reflection",
    (Lobe.REFLECTION | Lobe.SPECULAR, False): "specular reflection",
    (Lobe.TRANSMISSION | Lobe.DIFFUSE, False): "diffuse transmission",
    (Lobe.TRANSMISSION | Lobe.SPECULAR, False): "transparency",
    (Lobe.TRANSMISSION | Lobe.GLOSSY, True): "refraction",
    (Lobe.TRANSMISSION | Lobe.SPECULAR, True): "refraction",
}


@dataclass
class ScatterSample:
    """Sampled directions (3, k), weights (bins, k), pdfs (k,) and delta flags (k,)."""

    wi: np.ndarray
    weight: np.ndarray
    pdf: np.ndarray
    delta: np.ndarray


class BSDF(ABC):
    """A surface's scattering, described by spectral functions (independent of any observation)."""

    def spectra(self):
        """The spectral functions the BSDF uses (whether a scene is spectrally flat depends on them)."""
        return ()

    @abstractmethod
    def bind(self, binning):
        """The :class:`BoundModel` for one observation: a :class:`~etendue.engine.spectral.spectrum.Binning`,
        whose call gives a spectrum's bin averages (bins,)."""


class BoundModel(ABC):
    """A scattering model bound to one observation's bins (see the module docstring for the protocol).

    Defaults: no lobe evaluates (delta lobes only), no refraction, no dispersion. Subclasses set
    ``lobes`` and implement :meth:`sample`.
    """

    lobes = ()
    refracts = False
    dispersive = False

    def __init__(self, bins):
        self.bins = bins

    @property
    def has_smooth(self):
        """A lobe is smooth: light sampling (combined with sampling the model by MIS) is worth it."""
        return any(lobe.smooth for lobe in self.lobes)

    @property
    def smooth_transmits(self):
        """A smooth lobe transmits: light sampling looks over the whole sphere, not a hemisphere."""
        return any(lobe.smooth and lobe & Lobe.TRANSMISSION for lobe in self.lobes)

    @property
    def specular(self):
        """Every lobe is a delta."""
        return all(lobe & Lobe.SPECULAR for lobe in self.lobes)

    @property
    def effects(self):
        """The names of the lobes' effects in readings (see :mod:`~etendue.engine.scene.effects`)."""
        return tuple(dict.fromkeys(_EFFECTS[lobe, self.refracts and bool(lobe & Lobe.TRANSMISSION)]
                                   for lobe in self.lobes))

    @abstractmethod
    def sample(self, wo, u):
        """A :class:`ScatterSample` of directions wi for the directions ``wo`` (3, k); ``u`` (3, k) uniforms."""

    def eval(self, wo, wi):
        """f |cos theta_i| (bins, k) of the smooth lobes."""
        return np.zeros((self.bins, wo.shape[1]))

    def pdf(self, wo, wi):
        """The solid-angle density (k,) with which :meth:`sample` gives ``wi`` by its smooth lobes."""
        return np.zeros(wo.shape[1])

    def at(self, wavelength_nm):
        """The model for paths at single wavelengths (k,) (only dispersive models depend on them)."""
        return self

    #: It reads a base colour, which a texture can give per vertex (:meth:`with_base_color`).
    base_colored = False

    def with_base_color(self, rho):
        """This model with base colours ``rho`` (bins, k) per vertex, for batches of those k vertices
        (models that are :attr:`base_colored`)."""
        raise ValueError(f"{type(self).__name__} has no base colour")

    def rows(self, rows):
        """This model at the vertices ``rows`` of the batch its per-vertex inputs (a texture's) are for;
        itself where it has none."""
        return self

    #: It has a roughness, which a texture can give per vertex (:meth:`with_roughness`).
    roughened = False

    def with_roughness(self, roughness):
        """This model at k vertices of roughness ``roughness`` (k,) (models that are :attr:`roughened`)."""
        raise ValueError(f"{type(self).__name__} has no roughness")

    def fast_path(self):
        """None, or (:class:`FastPath`, reflectance (bins,)) where an integrator kernel computes exactly
        this model: the same estimator with fewer operations."""
        return None

    def delta_sample(self, wi, weight, pdf=None):
        """The sample of delta lobes: directions ``wi`` (3, k), weights broadcast to (bins, k), choice
        probabilities ``pdf`` (k,) (1 for a single lobe)."""
        k = wi.shape[1]
        weight = np.broadcast_to(weight, (self.bins, k))
        return ScatterSample(wi, weight, np.ones(k) if pdf is None else pdf, np.ones(k, dtype=bool))
