"""Blender's Principled BSDF as Cycles (Blender 4.x / 5.x, "Principled v2") layers it: coat over metal,
and over the rest a dielectric specular layer on a Lambertian base. Opaque, reflection only, the same
from both sides (a back-side wo is mirrored to the front, as Cycles turns the normal to the viewer).

For a view direction wo of cosine mu and the light's direction wi, with layer weights that depend on
mu only (dimensionless, per bin) and GGX lobes f_ss = D F G / (4 cos_o cos_i) of alpha = roughness^2:

    f = w_c k_c f_ss(alpha_c; F_coat) + W m k_m f_ss(alpha; F82) + W (1 - m) [k_s f_ss(alpha; F_spec)
        + clip(1 - A_s(mu), 0, 1) rho / pi],        W = clip(1 - A_c(mu), 0, 1) T_c(mu),

* coat (weight w_c, index n_c, roughness r_c): F_coat the dielectric Fresnel of n_c; it takes A_c =
  w_c k_c E_coat(mu) of the light from what lies under it, and its tint t_c filters that along the
  refracted path, T_c = 1 - w_c + w_c t_c^(1 / cos_t) with cos_t = sqrt(1 - (1 - mu^2) / n_c^2);
* metal (metallic m): F82 = clip(f0 + (1 - f0) x^5 - b cos x^6, 0, 1), x = 1 - cos, f0 the base colour,
  b = F_Schlick(1/7) (1 - t) 7 / (6/7)^6 with t = min(Specular Tint, 1), so that F82(1/7) =
  t F_Schlick(1/7) (Kutz et al., "Novel aspects of the Adobe Standard Material");
* specular layer: eta from the IOR and Specular IOR Level l (f0 = F0(IOR) 2 l, eta = (1 + sqrt f0) /
  (1 - sqrt f0), f0 < 0.99; no layer where eta = 1); F_spec = f0' + (1 - f0') s(cos) with f0' =
  clip(f0 Specular Tint, 0, 1) and s Cycles' remap of the real Fresnel of eta
  (:func:`~etendue.engine.surfaces.albedo.dielectric_remap`); it takes A_s of the light from the base;
* the base: Lambertian, rho the base colour (Cycles' Oren-Nayar of rho where the diffuse roughness is
  > 0: its weight then carries everything but rho, which the Oren-Nayar lobe holds).

Energy (Cycles' ``microfacet_ggx_preserve_energy``, after Kulla and Conty): with E(mu) the albedo of
f_ss for F = 1, E_avg its cosine-weighted average and F_ss the cosine-weighted average of F,
k = 1 + F_ms (1 - E) / E with F_ms = F_ss E_avg / (1 - F_ss (1 - E_avg)) restores the energy multiple
scattering between microfacets would return, for the metal and the specular layer where
``multiscatter`` (Blender's default "Multiscatter GGX"; k = 1 for "GGX") and for the coat always. A
layer's albedo is what Cycles' ``bsdf_albedo`` estimates: k E_F(mu), E_F the albedo of f_ss with its
F (E_F / E without ``multiscatter``), from tables computed here by quadrature
(:mod:`~etendue.engine.surfaces.albedo`) rather than read from Cycles' 16^3 and 32^2 tables; F_ss of a
dielectric is integrated (Gauss-Legendre; Cycles uses Kulla and Conty's fit, 2.3e-3 below it at eta 1.5
and within 6.5e-3 for eta in [1, 3], entering only F_ms). The base's weight 1 - A is taken bin by bin
where Cycles takes the largest of its RGB channels (the same wherever the layer is untinted, Specular
Tint white).

Memory: each GGX lobe holds its Fresnel as a table over cos (4097 steps, linear interpolation, error
~1e-7, as :class:`~etendue.engine.surfaces.conductor.Conductor`): 32 kB per bin for the metal and the
specular layer (one bin for the untinted coat), plus the albedo tables (2 kB per roughness and index);
a roughness texture's levels share the Fresnel tables (:meth:`_PrincipledModel.at_level`).

Estimator: one lobe picked with probability proportional to its bin-averaged albedo at wo, then the
whole f |cos| / pdf over the mixture's pdf (Veach's balance over the lobes) for smooth samples, the
lobe's weight over its choice probability for delta lobes (roughness 0). Not reciprocal: the layer
weights depend on the view direction, as in Cycles.
"""

import copy

import numpy as np

from ..spectral.spectrum import as_spectrum
from . import fresnel
from .albedo import (
    dielectric_remap,
    hemispherical_average,
    lookup,
    remapped_dielectric_tables,
)
from .base import BSDF, BoundModel, Lobe, ScatterSample
from .conductor import FRESNEL_TABLE_STEPS, ConductorModel
from .diffuse import Lambertian, OrenNayar, _OrenNayarModel
from .local import flip_to, side
from .parameters import albedo, positive_number

_COS = np.linspace(0.0, 1.0, FRESNEL_TABLE_STEPS)  # the cos steps of the lobes' Fresnel tables


def _fraction(value, name):
    number = positive_number(value, name, allow_zero=True)
    if number > 1.0:
        raise ValueError(f"{name} must lie in [0, 1], got {value!r}")
    return number


def _index(value, name):
    number = positive_number(value, name)
    if number < 1.0:
        raise ValueError(f"{name} must be >= 1 (an interface into a denser medium), got {value!r}")
    return number


def f0_from_ior(eta):
    """Reflectance ((eta - 1) / (eta + 1))^2 of a dielectric at normal incidence."""
    return ((eta - 1.0) / (eta + 1.0)) ** 2


def ior_from_f0(f0):
    """The relative index whose normal-incidence reflectance is ``f0`` (clipped to [0, 0.99], as Cycles)."""
    root = np.sqrt(np.clip(f0, 0.0, 0.99))
    return (1.0 + root) / (1.0 - root)


def dielectric_average(eta, order=64):
    """F_ss = 2 * integral of F(mu, eta) mu dmu over [0, 1] (Gauss-Legendre; F smooth for eta >= 1)."""
    x, w = np.polynomial.legendre.leggauss(order)
    mu = 0.5 * (x + 1.0)
    return float(np.sum(w * fresnel.dielectric(mu, eta) * mu))


def f82_tint(cos, f0, tint):
    """Cycles' metal reflectance (bins, k) at cosines ``cos`` (k,): F0 ``f0`` and F82 tint ``tint`` (bins, 1)."""
    x = 1.0 - np.clip(cos, 0.0, 1.0)
    f = 6.0 / 7.0
    b = (f0 + (1.0 - f0) * f ** 5) * (7.0 / f ** 6) * (1.0 - np.minimum(tint, 1.0))
    return np.clip(f0 + (1.0 - f0) * x ** 5 - b * cos * x ** 6, 0.0, 1.0), b


class Principled(BSDF):
    """Blender's Principled BSDF (opaque part: no transmission, subsurface, sheen or thin film).

    Spectra (dimensionless, per bin): ``base_color`` in [0, 1], ``specular_tint`` and ``coat_tint``
    >= 0. Numbers: ``roughness``, ``metallic``, ``coat_weight``, ``coat_roughness`` in [0, 1];
    ``ior``, ``coat_ior`` >= 1; ``specular_ior_level`` >= 0 (0.5 keeps the IOR's reflectance);
    ``multiscatter``: Blender's "Multiscatter GGX" distribution (True) or "GGX". ``diffuse_roughness``
    in [0, 1]: the base is Cycles' Oren-Nayar of the base colour (:class:`~etendue.engine.surfaces.diffuse.
    OrenNayar`, ``albedo_power`` its form: 1 Cycles 5.x, 2 Blender 4.5) instead of the Lambertian where it
    is > 0. Defaults are Blender's.
    """

    def __init__(self, base_color=0.8, roughness=0.5, metallic=0.0, ior=1.5, specular_ior_level=0.5,
                 specular_tint=1.0, coat_weight=0.0, coat_roughness=0.03, coat_ior=1.5, coat_tint=1.0,
                 multiscatter=True, diffuse_roughness=0.0, albedo_power=1):
        self.base_color = as_spectrum(base_color, "base_color")
        self.specular_tint = as_spectrum(specular_tint, "specular_tint")
        self.coat_tint = as_spectrum(coat_tint, "coat_tint")
        self.roughness = _fraction(roughness, "roughness")
        self.metallic = _fraction(metallic, "metallic")
        self.ior = _index(ior, "ior")
        self.specular_ior_level = positive_number(specular_ior_level, "specular_ior_level", allow_zero=True)
        self.coat_weight = _fraction(coat_weight, "coat_weight")
        self.coat_roughness = _fraction(coat_roughness, "coat_roughness")
        self.coat_ior = _index(coat_ior, "coat_ior")
        self.multiscatter = bool(multiscatter)
        self.diffuse_roughness = _fraction(diffuse_roughness, "diffuse_roughness")
        self.albedo_power = albedo_power

    def spectra(self):
        return (self.base_color, self.specular_tint, self.coat_tint)

    def bind(self, binning):
        rho = albedo(binning, self.base_color, "base_color")
        tint = np.asarray(binning(self.specular_tint), dtype=np.float64)[:, None]
        coat_tint = np.asarray(binning(self.coat_tint), dtype=np.float64)[:, None]
        alpha = self.roughness ** 2
        layers = []
        if self.coat_weight > 0:
            eta = self.coat_ior
            f0 = np.full((1, 1), f0_from_ior(eta))
            table = f0 + (1.0 - f0) * dielectric_remap(_COS, eta)
            layers.append(_Layer("coat", self.coat_roughness ** 2, table, eta, f0, dielectric_average(eta), True))
        if self.metallic > 0:
            f0 = np.minimum(rho, 1.0)
            table, b = f82_tint(_COS, f0, tint)
            layers.append(_Layer("metal", alpha, table, None, f0,
                                 f0 + (1.0 - f0) / 21.0 - b / 126.0, self.multiscatter))
        f0 = f0_from_ior(self.ior) * 2.0 * self.specular_ior_level
        eta = self.ior if self.specular_ior_level == 0.5 else float(ior_from_f0(f0))
        if self.metallic < 1 and eta != 1.0:
            f0 = np.clip(f0 * tint, 0.0, 1.0)
            real_f0 = f0_from_ior(eta)
            s_avg = np.clip((dielectric_average(eta) - real_f0) / (1.0 - real_f0), 0.0, 1.0)
            table = f0 + (1.0 - f0) * dielectric_remap(_COS, eta)
            layers.append(_Layer("specular", alpha, table, eta, f0, f0 + (1.0 - f0) * s_avg, self.multiscatter))
        base = None
        if self.metallic < 1:  # the diffuse base; an Oren-Nayar one carries the base colour itself
            base = (Lambertian(1.0) if self.diffuse_roughness == 0 else
                    OrenNayar(self.base_color, self.diffuse_roughness, self.albedo_power)).bind(binning)
        return _PrincipledModel(rho, self.metallic, self.coat_weight, self.coat_ior, coat_tint, layers, base)


class _Layer:
    """One GGX reflection lobe of the stack: its model (a Fresnel table over cos), the albedo tables
    and the energy factor k(mu).

    ``table`` (bins, cos steps) F over cos in [0, 1]; ``eta`` the dielectric index whose remapped
    Fresnel F = f0 + (1 - f0) s the table holds (None for the metal, which needs E only: E does not
    depend on eta, any table pair gives it); ``fresnel_average`` F_ss, the cosine-weighted average of F
    (bins, 1) or a number; ``preserve``: apply k.
    """

    def __init__(self, name, alpha, table, eta, f0, fresnel_average, preserve):
        self.name, self.alpha, self.f0 = name, alpha, f0
        self.eta, self.fresnel_average = eta, fresnel_average
        self.model = ConductorModel(alpha, table=table)
        self.delta = alpha == 0
        self.preserve = preserve
        if self.delta:
            return
        E, E_s = remapped_dielectric_tables(alpha, 1.5 if eta is None else eta)
        self.E = E
        self.E_F = None if eta is None else f0 * (E - E_s) + E_s  # (bins, steps + 1)
        E_avg = hemispherical_average(E)
        F_ss = np.reshape(np.asarray(fresnel_average, dtype=np.float64), (-1, 1))
        self.F_ms = F_ss * E_avg / (1.0 - F_ss * (1.0 - E_avg))

    def at(self, alpha):
        """This layer at GGX width ``alpha``, its Fresnel table shared."""
        return _Layer(self.name, alpha, self.model.table, self.eta, self.f0, self.fresnel_average, self.preserve)

    def reflectance(self, mu):
        """F (bins, k) at cosines ``mu`` (k,) (the delta lobe's weight, and its albedo)."""
        return self.model.fresnel_reflectance(mu)

    def energy(self, mu):
        """k(mu) (bins, k): 1 + F_ms (1 - E) / E, or 1 (delta lobes, or without energy preservation)."""
        if self.delta or not self.preserve:
            return np.ones((self.model.bins, mu.shape[0]))
        E = lookup(self.E, mu)
        return np.broadcast_to(1.0 + self.F_ms * (1.0 - E) / E, (self.model.bins, mu.shape[0]))

    def albedo(self, mu):
        """The layer's albedo at mu as Cycles estimates it (bins, k): k E_F, or E_F / E without
        energy preservation; F(mu) for a delta lobe."""
        if self.delta:
            return self.reflectance(mu)
        E_F = lookup(self.E_F, mu)
        return self.energy(mu) * E_F if self.preserve else E_F / lookup(self.E, mu)


#: Roughness textures are traced at the nearest of the roughnesses j / ROUGHNESS_LEVELS (j = 0 .. 32).
ROUGHNESS_LEVELS = 32


class _PrincipledModel(BoundModel):
    def __init__(self, rho, metallic, coat_weight, coat_ior, coat_tint, layers, base):
        super().__init__(max([rho.shape[0], coat_tint.shape[0]] + [lay.model.bins for lay in layers]))
        self.rho, self.metallic = rho, metallic
        self.coat_weight, self.coat_ior, self.coat_tint = coat_weight, coat_ior, coat_tint
        self.layers = {layer.name: layer for layer in layers}
        self.base = base
        self.coloured_base = isinstance(base, _OrenNayarModel)  # it holds the base colour, not its coefficient
        self.levels = {}  # this model at roughness levels (at_level), shared by its copies
        self.bound = (rho, base)  # its own base colour and base, which copies with per-vertex ones keep
        self.models = [layer.model for layer in layers] + ([base] if base is not None else [])
        self.lobes = tuple(dict.fromkeys(
            [Lobe.REFLECTION | (Lobe.SPECULAR if layer.delta else Lobe.GLOSSY) for layer in layers]
            + ([Lobe.REFLECTION | Lobe.DIFFUSE] if base is not None else [])))

    @property
    def base_colored(self):
        """Only where the metal layer is absent (metallic 0: the base colour feeds the Lambertian base alone)."""
        return "metal" not in self.layers

    def with_base_color(self, rho):
        if not self.base_colored:
            raise ValueError("a per-vertex base colour needs metallic 0")
        model = copy.copy(self)
        model.rho = rho
        if self.coloured_base:
            model.base = self.base.with_base_color(rho)
            model.models = self.models[:-1] + [model.base]
        return model

    def rows(self, rows):
        return self if self.rho.shape[1] == 1 else self.with_base_color(self.rho[:, rows])

    roughened = True

    def with_roughness(self, roughness):
        """This model at k vertices of roughness ``roughness`` (k,) (a texture's): each vertex's rounded to
        the nearest level j / :data:`ROUGHNESS_LEVELS` (clipped to [0, 1]), where the model is bound
        anew (:class:`_RoughnessLevels`)."""
        level = np.rint(np.clip(roughness, 0.0, 1.0) * ROUGHNESS_LEVELS).astype(np.int64)
        return _RoughnessLevels(self, level, None if self.rho is self.bound[0] else self.rho)

    def at_level(self, j):
        """This model at roughness j / :data:`ROUGHNESS_LEVELS` (the metal and specular layers at GGX width
        (j / 32)^2, their Fresnel tables shared; made once per level and model, the new widths' albedo
        tables taking 0.05-0.3 s each), of the base colour it was bound with (per-vertex ones are applied
        to it by :class:`_RoughnessLevels`)."""
        if j not in self.levels:
            alpha = (j / ROUGHNESS_LEVELS) ** 2
            layers = [layer if layer.name == "coat" else layer.at(alpha) for layer in self.layers.values()]
            rho, base = self.bound
            self.levels[j] = _PrincipledModel(rho, self.metallic, self.coat_weight, self.coat_ior, self.coat_tint,
                                              layers, base)
        return self.levels[j]

    def weights(self, mu):
        """The coefficients (bins, k) of the lobes in ``models`` at view cosines ``mu`` (k,) and their
        choice probabilities (lobes, k), proportional to the bin-averaged albedos."""
        k = mu.shape[0]
        ones = np.ones((self.bins, k))
        below = ones  # what reaches the layers under the coat
        coefficients, albedos = [], []
        coat = self.layers.get("coat")
        if coat is not None:
            coefficients.append(self.coat_weight * coat.energy(mu) * ones)
            albedos.append(self.coat_weight * coat.albedo(mu) * ones)
            cos_t = np.sqrt(1.0 - (1.0 - mu * mu) / self.coat_ior ** 2)
            below = np.clip(1.0 - albedos[-1], 0.0, 1.0) * (
                1.0 - self.coat_weight + self.coat_weight * self.coat_tint ** (1.0 / cos_t))
        metal = self.layers.get("metal")
        if metal is not None:
            coefficients.append(below * self.metallic * metal.energy(mu))
            albedos.append(coefficients[-1] * (metal.reflectance(mu) if metal.delta else lookup(metal.E, mu)))
        below = below * (1.0 - self.metallic)
        specular = self.layers.get("specular")
        if specular is not None:
            coefficients.append(below * specular.energy(mu))
            layer_albedo = specular.albedo(mu)
            albedos.append(below * layer_albedo)
            below = below * np.clip(1.0 - layer_albedo, 0.0, 1.0)
        if self.base is not None:
            coefficients.append(below if self.coloured_base else below * self.rho)
            albedos.append(below * self.rho)
        choice = np.array([a.mean(axis=0) for a in albedos])
        total = choice.sum(axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            choice = np.where(total > 0, choice / total, 1.0 / len(albedos))
        return coefficients, choice

    def sample(self, wo, u):
        k = wo.shape[1]
        front = side(wo)
        up = flip_to(wo, front)
        coefficients, choice = self.weights(np.abs(wo[2]))
        cdf = np.cumsum(choice, axis=0)
        pick = np.minimum((u[0] >= cdf).sum(axis=0), len(self.models) - 1)
        wi, weight = np.zeros((3, k)), np.zeros((self.bins, k))
        pdf, delta = np.zeros(k), np.zeros(k, dtype=bool)
        for j, model in enumerate(self.models):
            rows = np.flatnonzero(pick == j)
            if not rows.size:
                continue
            p = choice[j, rows]
            v = u[:, rows].copy()
            v[0] = np.clip((v[0] - (cdf[j, rows] - p)) / p, 0.0, np.nextafter(1.0, 0.0))
            s = model.rows(rows).sample(up[:, rows], v)
            wi[:, rows] = s.wi
            delta[rows] = s.delta
            with np.errstate(divide="ignore", invalid="ignore"):
                weight[:, rows] = np.where(p > 0, coefficients[j][:, rows] * s.weight / p, 0.0)
            pdf[rows] = s.pdf * p
        smooth = np.flatnonzero(~delta)
        if smooth.size:
            p = self._pdf(up[:, smooth], wi[:, smooth], choice[:, smooth])
            with np.errstate(divide="ignore", invalid="ignore"):
                value = self._eval(up[:, smooth], wi[:, smooth], [c[:, smooth] for c in coefficients]) / p
            weight[:, smooth] = np.where((p > 0) & (wi[2, smooth] > 0), value, 0.0)
            pdf[smooth] = p
        return ScatterSample(flip_to(wi, front), weight, pdf, delta)

    def _eval(self, up, ui, coefficients):
        return sum(c * model.eval(up, ui) for c, model in zip(coefficients, self.models))

    def _pdf(self, up, ui, choice):
        return sum(p * model.pdf(up, ui) for p, model in zip(choice, self.models))

    def _front(self, wo, wi):
        """(wo, wi) mirrored so that wo is in front, the layer weights and choice probabilities at wo, and
        where both directions are in front (reflection: the model transmits nothing)."""
        front = side(wo)
        up, ui = flip_to(wo, front), flip_to(wi, front)
        coefficients, choice = self.weights(np.abs(wo[2]))
        return up, ui, coefficients, choice, (up[2] > 0) & (ui[2] > 0)

    def eval(self, wo, wi):
        up, ui, coefficients, _, same = self._front(wo, wi)
        return np.where(same, self._eval(up, ui, coefficients), 0.0)

    def pdf(self, wo, wi):
        up, ui, _, choice, same = self._front(wo, wi)
        return np.where(same, self._pdf(up, ui, choice), 0.0)


class _RoughnessLevels(BoundModel):
    """A Principled model at k vertices whose roughness a texture gives: vertex i is traced by the model
    bound at roughness ``level[i]`` / :data:`ROUGHNESS_LEVELS` (``parent.at_level``), with its base colour
    ``rho[:, i]`` where per-vertex base colours ``rho`` (bins, k) are given. Its lobes are every level's
    (a level of roughness 0 is a delta lobe)."""

    roughened = True

    def __init__(self, parent, level, rho=None):
        super().__init__(parent.bins)
        self.parent, self.level, self.rho = parent, level, rho
        self.lobes = tuple(dict.fromkeys(parent.lobes + (Lobe.REFLECTION | Lobe.GLOSSY,
                                                         Lobe.REFLECTION | Lobe.SPECULAR)))

    @property
    def base_colored(self):
        return self.parent.base_colored

    def with_base_color(self, rho):
        if not self.base_colored:
            raise ValueError("a per-vertex base colour needs metallic 0")
        return _RoughnessLevels(self.parent, self.level, rho)

    def with_roughness(self, roughness):
        return self.parent.with_roughness(roughness) if self.rho is None else \
            self.parent.with_roughness(roughness).with_base_color(self.rho)

    def rows(self, rows):
        return _RoughnessLevels(self.parent, self.level[rows], None if self.rho is None else self.rho[:, rows])

    def _levels(self):
        """(vertices, model) of each level present."""
        for j in np.unique(self.level):
            g = np.flatnonzero(self.level == j)
            model = self.parent.at_level(int(j))
            yield g, model if self.rho is None else model.with_base_color(self.rho[:, g])

    def sample(self, wo, u):
        k = wo.shape[1]
        wi, weight = np.zeros((3, k)), np.zeros((self.bins, k))
        pdf, delta = np.zeros(k), np.zeros(k, dtype=bool)
        for g, model in self._levels():
            s = model.sample(wo[:, g], u[:, g])
            wi[:, g], weight[:, g], pdf[g], delta[g] = s.wi, s.weight, s.pdf, s.delta
        return ScatterSample(wi, weight, pdf, delta)

    def eval(self, wo, wi):
        out = np.zeros((self.bins, wo.shape[1]))
        for g, model in self._levels():
            out[:, g] = model.eval(wo[:, g], wi[:, g])
        return out

    def pdf(self, wo, wi):
        out = np.zeros(wo.shape[1])
        for g, model in self._levels():
            out[g] = model.pdf(wo[:, g], wi[:, g])
        return out
