"""Dielectric interfaces: Fresnel reflection and refraction, smooth or GGX-rough, total internal reflection.

The relative index eta = n_back / n_front is dimensionless; refraction into the observer's side
carries (n_o / n_i)^2 of the radiance (:mod:`~etendue.engine.surfaces.base`). Estimators: a smooth
interface reflects with probability F(cos_o) and refracts otherwise (weights 1 and 1 / etap^2, the
Fresnel factor cancelling its choice probability); a rough one samples the GGX normals visible from
wo, then reflects with probability F(wo . wm) or refracts (Walter et al. 2007), weight G / G1 (over
etap^2 for refraction), so every bin has the same weight (bins = 1) unless the interface is tinted:
reflection then weighs the reflection tint's bin averages in, refraction the transmission tint's, at
every crossing (Cycles' Glass BSDF tints both by its colour; its Principled BSDF's transmission by the
square root of the base colour, so that a slab, crossed twice, shows the base colour).
"""

import numpy as np

from ..geometry.vectors import dot
from ..spectral.spectrum import ConstantSpectrum, as_spectrum
from . import fresnel
from .base import BSDF, BoundModel, FastPath, Lobe, ScatterSample
from .local import NORMAL, reflect, reflect_z, refract
from .microfacet import GGX
from .parameters import albedo, positive_number, refractive_index


class Dielectric(BSDF):
    """An interface between ``outside_ior`` (front, the normal's side) and ``ior`` (back).

    Indices are numbers or spectral functions of the vacuum wavelength (e.g. a Sellmeier glass from
    :mod:`~etendue.engine.spectral.optical_data`): a wavelength-dependent one disperses, and paths that meet
    it are traced at one wavelength from then on (see the integrator). ``alpha`` = 0: smooth (Fresnel
    reflection and Snell refraction, total internal reflection past the critical angle); ``alpha`` > 0:
    GGX microfacets (Walter et al. 2007). ``reflection_tint`` and ``transmission_tint`` (dimensionless
    spectra in [0, 1], default 1) multiply what is reflected and what is refracted at each crossing.
    ``reflects`` False: Cycles' Refraction BSDF, which only refracts, without Fresnel: every ray refracts
    (through its microfacet), with the transmission tint over etap^2; where it would reflect totally
    nothing leaves.
    """

    def __init__(self, ior, outside_ior=1.0, alpha=0.0, reflection_tint=1.0, transmission_tint=1.0,
                 reflects=True):
        self.ior = refractive_index(ior, "ior")
        self.outside_ior = refractive_index(outside_ior, "outside_ior")
        self.alpha = positive_number(alpha, "alpha", allow_zero=True)
        self.reflection_tint = as_spectrum(reflection_tint, "reflection_tint")
        self.transmission_tint = as_spectrum(transmission_tint, "transmission_tint")
        self.reflects = bool(reflects)

    @property
    def tinted(self):
        """A tint is not 1."""
        return not all(isinstance(t, ConstantSpectrum) and t.value == 1.0
                       for t in (self.reflection_tint, self.transmission_tint))

    def spectra(self):
        return (self.ior, self.outside_ior, self.reflection_tint, self.transmission_tint)

    def bind(self, binning):
        tints = None
        if self.tinted:
            tints = (albedo(binning, self.reflection_tint, "reflection_tint"),
                     albedo(binning, self.transmission_tint, "transmission_tint"))
        if self.ior.is_constant and self.outside_ior.is_constant:
            return _DielectricModel(self._eta(np.array([550.0]))[0], self.alpha, tints=tints, reflects=self.reflects)
        if not np.all(np.asarray(binning(self.ior)) > 0) or not np.all(np.asarray(binning(self.outside_ior)) > 0):
            raise ValueError("refractive indices must be finite and > 0 over the observation band")
        return _DielectricModel(None, self.alpha, self._eta, tints, self.reflects)

    def _eta(self, wavelength_nm):
        eta = self.ior(wavelength_nm) / self.outside_ior(wavelength_nm)
        if not np.all(np.isfinite(eta) & (eta > 0)):
            raise ValueError("refractive indices must be finite and > 0 over the observation band")
        return eta


class _DielectricModel(BoundModel):
    """``tints``: None, or the reflection and transmission tints' bin averages (bins, 1) each;
    ``reflects``: see :class:`Dielectric` (without, F is taken as 0 wherever a ray can refract)."""

    refracts = True

    def __init__(self, eta, alpha, index=None, tints=None, reflects=True):
        # Untinted, the same weights in every bin (dispersive: the path has one wavelength).
        super().__init__(1 if tints is None else tints[0].shape[0])
        self.eta, self.alpha, self.index, self.tints, self.reflects = eta, alpha, index, tints, reflects
        self.dispersive = index is not None
        self.ggx = GGX(alpha) if alpha > 0 else None
        width = Lobe.SPECULAR if self.ggx is None else Lobe.GLOSSY
        self.lobes = ((Lobe.REFLECTION | width,) if reflects else ()) + (Lobe.TRANSMISSION | width,)

    def fast_path(self):
        """A smooth untinted interface of one index takes the integrator's kernel (weights need no
        reflectance)."""
        if self.ggx is None and not self.dispersive and self.tints is None and self.reflects:
            return FastPath.SMOOTH_DIELECTRIC, np.ones(self.bins)
        return None

    def at(self, wavelength_nm):
        """The interface at one wavelength per path: eta (k,) from the indices."""
        if not self.dispersive:
            return self
        return _DielectricModel(self.index(wavelength_nm), self.alpha, tints=self.tints, reflects=self.reflects)

    def _fresnel(self, cos):
        """The Fresnel reflectance F at cosines ``cos``, 0 where the interface does not reflect."""
        F = fresnel.dielectric(cos, self.eta)
        return F if self.reflects else np.zeros_like(F)

    def _tinted(self, weight, reflected):
        """Weights (1 or bins, k) times the reflection or transmission tint where ``reflected`` (k,)."""
        if self.tints is None:
            return weight
        return weight * np.where(reflected, self.tints[0], self.tints[1])

    def sample(self, wo, u):
        k = wo.shape[1]
        if self.ggx is None:
            R = self._fresnel(wo[2])
            reflected = u[0] < R
            wt, etap, ok = refract(wo, NORMAL, self.eta)
            wi = np.where(reflected | ~ok, reflect_z(wo), wt)  # no refraction (not reflecting): weight 0
            weight = np.where(reflected, 1.0, np.where(ok, 1.0 / (etap * etap), 0.0)) * (wo[2] != 0)
            return self.delta_sample(wi, self._tinted(weight[None, :], reflected), np.where(reflected, R, 1.0 - R))
        wm = self.ggx.sample_visible(wo, u[1:])
        cos_om = dot(wo, wm)
        R = self._fresnel(cos_om)
        reflected = u[0] < R
        wr = reflect(wo, wm)
        wt, etap, refracted = refract(wo, wm, self.eta)
        wi = np.where(reflected | ~refracted, wr, wt)
        same = wo[2] * wi[2] > 0
        ok = np.where(reflected, same, refracted & ~same & (wi[2] != 0)) & (wo[2] != 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = self.ggx.G(wo, wi) / self.ggx.G1(wo)
            weight = np.where(reflected, ratio, ratio / (etap * etap))
        weight = np.where(ok & np.isfinite(weight), weight, 0.0)
        pdf = np.where(ok, self.pdf(wo, wi), 0.0)
        weight = np.broadcast_to(self._tinted(weight[None, :], reflected), (self.bins, k))
        return ScatterSample(wi, weight, pdf, np.zeros(k, dtype=bool))

    def _half(self, wo, wi):
        """The generalised half vector (z >= 0), etap and the validity of the pair (wo, wi)."""
        reflected = wo[2] * wi[2] > 0
        etap = np.where(reflected, 1.0, np.where(wo[2] > 0, self.eta, 1.0 / self.eta))
        h = wi * etap + wo
        length2 = dot(h, h)
        ok = (wo[2] != 0) & (wi[2] != 0) & (length2 > 0)
        wm = h / np.sqrt(np.where(ok, length2, 1.0))
        wm = wm * np.where(wm[2] < 0, -1.0, 1.0)
        # Microfacets seen from behind by either direction contribute nothing.
        ok &= (dot(wm, wi) * wi[2] > 0) & (dot(wm, wo) * wo[2] > 0)
        return reflected, etap, wm, ok

    def eval(self, wo, wi):
        if self.ggx is None:
            return super().eval(wo, wi)
        reflected, etap, wm, ok = self._half(wo, wi)
        D, G = self.ggx.D(wm), self.ggx.G(wo, wi)
        F = self._fresnel(dot(wo, wm))
        cos_om, cos_im = dot(wo, wm), dot(wi, wm)
        with np.errstate(divide="ignore", invalid="ignore"):
            f_cos_r = D * G * F / (4.0 * np.abs(wo[2]))
            denominator = cos_im + cos_om / etap
            f_cos_t = D * G * (1.0 - F) * np.abs(cos_im * cos_om / (wo[2] * denominator * denominator)) / (
                etap * etap)
        value = np.where(reflected, f_cos_r, f_cos_t)
        value = np.where(ok & np.isfinite(value), value, 0.0)
        return np.broadcast_to(self._tinted(value[None, :], reflected), (self.bins, wo.shape[1]))

    def pdf(self, wo, wi):
        if self.ggx is None:
            return super().pdf(wo, wi)
        reflected, etap, wm, ok = self._half(wo, wi)
        F = self._fresnel(dot(wo, wm))
        cos_om, cos_im = dot(wo, wm), dot(wi, wm)
        visible = self.ggx.pdf_visible(wo, wm)
        with np.errstate(divide="ignore", invalid="ignore"):
            p_r = visible / (4.0 * np.abs(cos_om)) * F
            denominator = cos_im + cos_om / etap
            p_t = visible * np.abs(cos_im) / (denominator * denominator) * (1.0 - F)
        value = np.where(reflected, p_r, p_t)
        return np.where(ok & np.isfinite(value), value, 0.0)
