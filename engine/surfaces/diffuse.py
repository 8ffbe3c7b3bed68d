"""Diffuse surfaces: Lambertian reflection, Cycles' rough (Oren-Nayar) diffuse reflection, and a thin diffuser
that reflects and transmits (Lambert lobes).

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


class OrenNayar(BSDF):
    """Cycles' rough diffuse reflection (its Oren-Nayar closure, the Diffuse BSDF's Roughness and the
    Principled BSDF's Diffuse Roughness): roughness sigma in [0, 1], reflectance rho in [0, 1] per bin,

        f(v, l) = rho [A + B s + rho^(k - 1) E_ms (1 - E(cos_v)) (1 - E(cos_l))],

    A = 1 / (pi + sigma (pi / 2 - 2/3)), B = sigma A, s = v . l - cos_v cos_l (divided by max(cos_v,
    cos_l) where positive), E(mu) = A pi + B G(mu) the single-scattering albedo with G(mu) = sin (theta -
    2/3 - sin cos) + 2/3 tan (1 - sin^3) (Fujii's closed form; its series pi/2 - 2/3 - mu below mu =
    1e-6), and the multiple-scattering term E_ms = (1 / pi) rho E_avg / (1 - E_avg) / (1 - rho (1 -
    E_avg)) with E_avg = A pi + B (2 pi - 5.6) / 3, which restores the energy single scattering loses (a
    white surface's albedo is 1 within that fit). ``albedo_power`` k: 1 as Cycles 5.x has it, 2 as
    Blender 4.5's (which squares the reflectance in E_ms). Roughness 0 is Lambertian. Estimator: cosine
    sampling, weight pi f.
    """

    def __init__(self, reflectance, roughness, albedo_power=1):
        self.reflectance = as_spectrum(reflectance, "reflectance")
        self.roughness = float(roughness)
        if not 0.0 <= self.roughness <= 1.0:
            raise ValueError(f"roughness must lie in [0, 1], got {roughness!r}")
        if albedo_power not in (1, 2):
            raise ValueError(f"albedo_power must be 1 (Cycles 5.x) or 2 (Blender 4.5), got {albedo_power!r}")
        self.albedo_power = albedo_power

    def spectra(self):
        return (self.reflectance,)

    def bind(self, binning):
        rho = albedo(binning, self.reflectance, "reflectance")
        if self.roughness == 0.0:
            return _LambertianModel(rho)
        return _OrenNayarModel(rho, self.roughness, self.albedo_power)


def _oren_nayar_g(mu):
    """Fujii's G(mu) (the B term's albedo over B), its series below mu = 1e-6."""
    mu = np.clip(mu, 0.0, 1.0)
    sin = np.sqrt((1.0 - mu) * (1.0 + mu))
    theta = np.arccos(mu)
    with np.errstate(divide="ignore", invalid="ignore"):
        value = sin * (theta - 2.0 / 3.0 - sin * mu) + 2.0 / 3.0 * (sin / mu) * (1.0 - sin * sin * sin)
    return np.where(mu < 1e-6, (np.pi / 2.0 - 2.0 / 3.0) - mu, value)


class _OrenNayarModel(BoundModel):
    """``rho`` (bins, 1), or (bins, k) per vertex (:meth:`with_base_color`, a Principled BSDF's texture)."""

    lobes = (Lobe.REFLECTION | Lobe.DIFFUSE,)

    def __init__(self, rho, roughness, albedo_power):
        super().__init__(rho.shape[0])
        self.rho, self.roughness, self.albedo_power = rho, roughness, albedo_power
        self.a = 1.0 / (np.pi + roughness * (np.pi / 2.0 - 2.0 / 3.0))
        self.b = roughness * self.a
        e_avg = self.a * np.pi + (2.0 * np.pi - 5.6) / 3.0 * self.b
        self.e_ms = rho ** albedo_power / np.pi * (e_avg / (1.0 - e_avg)) / (1.0 - rho * (1.0 - e_avg))

    def with_base_color(self, rho):
        return _OrenNayarModel(rho, self.roughness, self.albedo_power)

    def rows(self, rows):
        return self if self.rho.shape[1] == 1 else self.with_base_color(self.rho[:, rows])

    def _f(self, up, ui):
        """f (bins, k) for wo and wi mirrored to the front (z > 0 both where they are on one side)."""
        cos_v, cos_l = up[2], ui[2]
        s = np.sum(up * ui, axis=0) - cos_v * cos_l
        s = np.where(s > 0.0, s / np.maximum(np.maximum(cos_v, cos_l), np.finfo(float).tiny), s)
        e_v = self.a * np.pi + self.b * _oren_nayar_g(cos_v)
        e_l = self.a * np.pi + self.b * _oren_nayar_g(cos_l)
        return self.rho * (self.a + self.b * s + self.e_ms * (1.0 - e_v) * (1.0 - e_l))

    def sample(self, wo, u):
        front = side(wo)
        up = flip_to(wo, front)
        ui = COSINE.sample(u[1:])
        ok = wo[2] != 0
        weight = np.pi * self._f(up, ui) * ok
        return ScatterSample(flip_to(ui, front), weight, ui[2] / np.pi * ok, np.zeros(wo.shape[1], dtype=bool))

    def eval(self, wo, wi):
        front = side(wo)
        same = wo[2] * wi[2] > 0
        up, ui = flip_to(wo, front), flip_to(wi, front)
        return np.where(same, self._f(up, ui) * np.abs(wi[2]), 0.0)

    def pdf(self, wo, wi):
        return np.where(wo[2] * wi[2] > 0, np.abs(wi[2]) / np.pi, 0.0)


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
