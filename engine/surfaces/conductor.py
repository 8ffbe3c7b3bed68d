"""Conductors: the ideal mirror and a metal of complex index n + ik, smooth or GGX-rough.

Reflection only, the same from both sides (a back-side wo is mirrored to the front). Reflectances are
dimensionless bin averages; a rough lobe's f (1/sr) is D F G / (4 |cos_o| |cos_i|). Estimators: a
smooth surface is one delta lobe (the mirror direction, weight rho or F(|cos_o|), choice probability
1); a rough one samples the GGX normals visible from wo (Heitz 2018) and reflects about them, weight
F G / G1 and pdf D_wo / (4 |wo . wm|) (:mod:`~etendue.engine.surfaces.microfacet`).
"""

import numpy as np

from ..geometry.vectors import dot
from ..spectral.spectrum import TabulatedSpectrum, as_spectrum
from . import fresnel
from .base import BSDF, BoundModel, FastPath, Lobe, ScatterSample
from .local import flip_to, reflect, reflect_z, side
from .microfacet import GGX
from .parameters import albedo, positive_number

FRESNEL_TABLE_STEPS = 4097  # cos steps of a dispersive conductor's bin-averaged reflectance


class Mirror(BSDF):
    """Ideal specular mirror with reflectance rho(lambda), the same from both sides."""

    def __init__(self, reflectance=1.0):
        self.reflectance = as_spectrum(reflectance, "reflectance")

    def spectra(self):
        return (self.reflectance,)

    def bind(self, binning):
        return _MirrorModel(albedo(binning, self.reflectance, "reflectance"))


class Conductor(BSDF):
    """A metal of complex index n + i k (spectral) in a medium of index ``outside_ior``.

    ``alpha`` = 0: a smooth surface (a delta lobe of Fresnel reflectance F(cos)); ``alpha`` > 0: GGX
    microfacets, f = D F G / (4 cos_o cos_i). Reflects the same from both sides. Where n or k vary
    with wavelength, F is the bin average of the reflectance (Gauss-Legendre on the pieces of each
    bin between the kinks of tabulated n and k, at least 16 points per bin),
    tabulated over cos in 4097 steps and interpolated linearly (error ~1e-7), not the reflectance of
    bin-averaged n and k (which is off at second order in their variation within a bin).
    """

    def __init__(self, n, k, alpha=0.0, outside_ior=1.0):
        self.n, self.k = as_spectrum(n, "n"), as_spectrum(k, "k")
        self.alpha = positive_number(alpha, "alpha", allow_zero=True)
        self.outside_ior = positive_number(outside_ior, "outside_ior")

    def spectra(self):
        return (self.n, self.k)

    def bind(self, binning):
        """The model for a :class:`~etendue.engine.spectral.spectrum.Binning`."""
        if self.n.is_constant and self.k.is_constant:
            n, k = binning(self.n), binning(self.k)
            if np.any(n <= 0):
                raise ValueError("a conductor's n must be > 0 over the observation band")
            return ConductorModel(self.alpha, eta=((n + 1j * k) / self.outside_ior)[:, None])
        kinks = [f.wavelengths_nm for f in (self.n, self.k) if isinstance(f, TabulatedSpectrum)]
        wavelengths, weights = binning.nodes(breaks=np.concatenate([np.zeros(0)] + kinks))
        n, k = self.n(wavelengths), self.k(wavelengths)  # (bins, q)
        if not np.all(np.isfinite(n) & np.isfinite(k) & (n > 0) & (k >= 0)):
            raise ValueError("a conductor's n must be > 0 and k >= 0 over the observation band")
        eta = (n + 1j * k) / self.outside_ior
        cos = np.linspace(0.0, 1.0, FRESNEL_TABLE_STEPS)
        table = np.array([w @ fresnel.conductor(cos, e[:, None]) for e, w in zip(eta, weights)])  # bin by bin
        return ConductorModel(self.alpha, table=table)


class _MirrorModel(BoundModel):
    lobes = (Lobe.REFLECTION | Lobe.SPECULAR,)

    def __init__(self, rho):
        super().__init__(rho.shape[0])
        self.rho = rho

    def fast_path(self):
        return FastPath.MIRROR, self.rho[:, 0]

    def sample(self, wo, u):
        return self.delta_sample(reflect_z(wo), self.rho)


class ConductorModel(BoundModel):
    """Fresnel from the complex index ``eta`` (bins, 1), or from a ``table`` (bins, cos steps) of
    bin-averaged reflectance over cos in [0, 1]."""

    def __init__(self, alpha, eta=None, table=None):
        super().__init__((eta if table is None else table).shape[0])
        self.eta, self.table = eta, table
        self.ggx = GGX(alpha) if alpha > 0 else None
        self.lobes = (Lobe.REFLECTION | (Lobe.SPECULAR if self.ggx is None else Lobe.GLOSSY),)

    def sample(self, wo, u):
        if self.ggx is None:
            return self.delta_sample(reflect_z(wo), self.fresnel_reflectance(np.abs(wo[2])))
        front = side(wo)
        up = flip_to(wo, front)
        wm = self.ggx.sample_visible(up, u[1:])
        wi = reflect(up, wm)
        ok = (wi[2] > 0) & (up[2] > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            weight = self.fresnel_reflectance(dot(up, wm)) * (self.ggx.G(up, wi) / self.ggx.G1(up))
            pdf = self.ggx.pdf_visible(up, wm) / (4.0 * np.abs(dot(up, wm)))
        weight = np.where(ok & np.isfinite(weight), weight, 0.0)
        return ScatterSample(flip_to(wi, front), weight, np.where(ok, pdf, 0.0), np.zeros(wo.shape[1], dtype=bool))

    def fresnel_reflectance(self, cos):
        """Reflectance (bins, k) at cosines (k,)."""
        if self.table is None:
            return fresnel.conductor(cos, self.eta)
        steps = self.table.shape[1] - 1
        x = np.clip(np.nan_to_num(cos), 0.0, 1.0) * steps
        i = np.minimum(x.astype(np.int64), steps - 1)
        f = x - i
        return self.table[:, i] * (1.0 - f) + self.table[:, i + 1] * f

    def _half(self, wo, wi):
        front = side(wo)
        up, ui = flip_to(wo, front), flip_to(wi, front)
        ok = (up[2] > 0) & (ui[2] > 0)
        h = up + ui
        length2 = dot(h, h)
        ok &= length2 > 0
        wm = h / np.sqrt(np.where(ok, length2, 1.0))
        return up, ui, wm, ok

    def eval(self, wo, wi):
        if self.ggx is None:
            return super().eval(wo, wi)
        up, ui, wm, ok = self._half(wo, wi)
        with np.errstate(divide="ignore", invalid="ignore"):
            value = self.fresnel_reflectance(dot(up, wm)) * (
                self.ggx.D(wm) * self.ggx.G(up, ui) / (4.0 * up[2]))
        return np.where(ok & np.isfinite(value), value, 0.0)

    def pdf(self, wo, wi):
        if self.ggx is None:
            return super().pdf(wo, wi)
        up, ui, wm, ok = self._half(wo, wi)
        with np.errstate(divide="ignore", invalid="ignore"):
            value = self.ggx.pdf_visible(up, wm) / (4.0 * dot(up, wm))
        return np.where(ok & np.isfinite(value), value, 0.0)
