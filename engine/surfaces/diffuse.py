"""Diffuse surfaces: Lambertian reflection, and a thin diffuser that reflects and transmits (Lambert lobes).

f = rho / pi (1/sr) with rho a dimensionless bin average. Estimator: cosine sampling of the lobe's
hemisphere, so the weight f |cos| / pdf is rho exactly; the thin sheet first picks reflection with
probability mean(R) / (mean(R) + mean(T)) and divides by it.
"""

import numpy as np

from ..spectral.spectrum import as_spectrum
from .base import BSDF, BoundModel, FastPath, Lobe, ScatterSample
from .local import COSINE, flip_to, side
from .parameters import albedo


class Lambertian(BSDF):
    """Ideal diffuse reflector, f = rho(lambda) / pi on the side light arrives from."""

    def __init__(self, reflectance):
        self.reflectance = as_spectrum(reflectance, "reflectance")

    def spectra(self):
        return (self.reflectance,)

    def bind(self, binning):
        return _LambertianModel(albedo(binning, self.reflectance, "reflectance"))


class ThinLambertian(BSDF):
    """A thin diffusing sheet: f = R / pi back to the side light came from, T / pi through to the other."""

    def __init__(self, reflectance, transmittance):
        self.reflectance = as_spectrum(reflectance, "reflectance")
        self.transmittance = as_spectrum(transmittance, "transmittance")

    def spectra(self):
        return (self.reflectance, self.transmittance)

    def bind(self, binning):
        R = albedo(binning, self.reflectance, "reflectance")
        T = albedo(binning, self.transmittance, "transmittance")
        if np.any(R + T > 1.0 + 1e-12):
            raise ValueError("reflectance + transmittance must be <= 1 over the observation band")
        return _ThinLambertianModel(R, T)


class _LambertianModel(BoundModel):
    lobes = (Lobe.REFLECTION | Lobe.DIFFUSE,)
    base_colored = True

    def __init__(self, rho):
        super().__init__(rho.shape[0])
        self.rho = rho

    def with_base_color(self, rho):
        return _LambertianModel(rho)

    def rows(self, rows):
        return self if self.rho.shape[1] == 1 else _LambertianModel(self.rho[:, rows])

    def fast_path(self):
        return FastPath.LAMBERT, self.rho[:, 0]

    def sample(self, wo, u):
        wi = flip_to(COSINE.sample(u[1:]), side(wo))
        ok = wo[2] != 0
        return ScatterSample(wi, self.rho * ok, np.abs(wi[2]) / np.pi * ok, np.zeros(wo.shape[1], dtype=bool))

    def eval(self, wo, wi):
        return self.rho * self.pdf(wo, wi)

    def pdf(self, wo, wi):
        return np.where(wo[2] * wi[2] > 0, np.abs(wi[2]) / np.pi, 0.0)


class _ThinLambertianModel(BoundModel):
    lobes = (Lobe.REFLECTION | Lobe.DIFFUSE, Lobe.TRANSMISSION | Lobe.DIFFUSE)

    def __init__(self, R, T):
        super().__init__(R.shape[0])
        self.R, self.T = R, T
        total = R.mean() + T.mean()
        self.p_reflect = R.mean() / total if total > 0 else 1.0

    def sample(self, wo, u):
        reflect = u[0] < self.p_reflect
        wi = flip_to(COSINE.sample(u[1:]), side(wo) * np.where(reflect, 1.0, -1.0))
        p = np.where(reflect, self.p_reflect, 1.0 - self.p_reflect)
        with np.errstate(divide="ignore", invalid="ignore"):
            weight = np.where(reflect, self.R, self.T) / p
        ok = (wo[2] != 0) & (p > 0)
        return ScatterSample(wi, np.where(ok, weight, 0.0), p * np.abs(wi[2]) / np.pi * ok,
                             np.zeros(wo.shape[1], dtype=bool))

    def eval(self, wo, wi):
        same = wo[2] * wi[2] > 0
        return np.where(same, self.R, self.T) * (np.abs(wi[2]) / np.pi) * (wo[2] != 0) * (wi[2] != 0)

    def pdf(self, wo, wi):
        same = wo[2] * wi[2] > 0
        p = np.where(same, self.p_reflect, 1.0 - self.p_reflect)
        return p * np.abs(wi[2]) / np.pi * (wo[2] != 0) * (wi[2] != 0)
