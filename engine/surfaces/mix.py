"""Weighted sums of BSDFs (Blender's Mix and Add shaders): f = sum of w_j f_j, weights dimensionless.

Estimator: one-sample mixture sampling, component j with probability w_j / sum(w); a smooth sample's
weight is then the whole mixture's f |cos| / pdf (eval and pdf summed over the components, Veach's
balance over them), a delta sample's the component's weight times w_j over its choice probability.
"""

import numpy as np

from .base import BSDF, BoundModel, FastPath, ScatterSample


class Mix(BSDF):
    """f = sum of w_j f_j over ``components`` with constant ``weights`` >= 0 (Mix: 1 - t and t; Add: 1, 1).

    Sampling picks component j with probability w_j / sum(w).
    """

    def __init__(self, components, weights):
        self.components, self.weights = tuple(components), tuple(float(w) for w in weights)
        if len(self.components) != len(self.weights) or not self.components:
            raise ValueError("Mix needs one weight per component, and at least one component")
        if not all(isinstance(c, BSDF) for c in self.components):
            raise ValueError("Mix components must be BSDFs")
        if not all(np.isfinite(w) and w >= 0 for w in self.weights) or sum(self.weights) <= 0:
            raise ValueError(f"Mix weights must be finite, >= 0 and not all 0, got {weights!r}")

    def spectra(self):
        return tuple(f for c in self.components for f in c.spectra())

    def bind(self, binning):
        used = [(w, c.bind(binning)) for w, c in zip(self.weights, self.components) if w > 0]
        return _MixModel([w for w, _ in used], [m for _, m in used])


class _MixModel(BoundModel):
    """Weighted sum of bound models; one-sample mixture sampling (Veach's balance over components).

    Its lobes and effects are the components'; it refracts or disperses where a component does."""

    def __init__(self, weights, models):
        super().__init__(max(m.bins for m in models))
        self.weights, self.models = np.array(weights), models
        self.choice = self.weights / self.weights.sum()
        self.lobes = tuple(dict.fromkeys(lobe for m in models for lobe in m.lobes))
        self.refracts = any(m.refracts for m in models)
        self.dispersive = any(m.dispersive for m in models)
        self.wavelength = None

    @property
    def effects(self):
        """The components' effects (a transparent component stays transparency beside a refracting one)."""
        return tuple(dict.fromkeys(e for m in self.models for e in m.effects))

    def fast_path(self):
        """The components' fast path where they all admit the same one: its reflectance is the
        weighted sum of theirs (f = sum of w_j rho_j / pi for Lambert lobes, a mirror of sum w_j rho_j);
        interfaces have none (a mix of them is not one interface)."""
        paths = [m.fast_path() for m in self.models]
        if any(p is None for p in paths) or len({kind for kind, _ in paths}) != 1 \
                or paths[0][0] == FastPath.SMOOTH_DIELECTRIC:
            return None
        return paths[0][0], sum(w * rho for w, (_, rho) in zip(self.weights, paths))

    def at(self, wavelength_nm):
        if not self.dispersive:
            return self
        view = _MixModel(self.weights, self.models)
        view.wavelength = wavelength_nm
        return view

    def _component(self, j, rows=slice(None)):
        model = self.models[j]
        return model if self.wavelength is None else model.at(self.wavelength[rows])

    def sample(self, wo, u):
        k = wo.shape[1]
        cdf = np.cumsum(self.choice)
        pick = np.minimum(np.searchsorted(cdf, u[0], side="right"), len(self.models) - 1)
        wi, weight = np.zeros((3, k)), np.zeros((self.bins, k))
        pdf, delta = np.zeros(k), np.zeros(k, dtype=bool)
        for j in range(len(self.models)):
            rows = np.flatnonzero(pick == j)
            if not rows.size:
                continue
            start = cdf[j] - self.choice[j]
            v = u[:, rows].copy()
            v[0] = np.clip((v[0] - start) / self.choice[j], 0.0, np.nextafter(1.0, 0.0))
            s = self._component(j, rows).sample(wo[:, rows], v)
            wi[:, rows] = s.wi
            delta[rows] = s.delta
            weight[:, rows] = s.weight * (self.weights[j] / self.choice[j])
            pdf[rows] = s.pdf * self.choice[j]
        smooth = np.flatnonzero(~delta)
        if smooth.size:
            view = self if self.wavelength is None else self.at(self.wavelength[smooth])
            p = view.pdf(wo[:, smooth], wi[:, smooth])
            with np.errstate(divide="ignore", invalid="ignore"):
                value = view.eval(wo[:, smooth], wi[:, smooth]) / p
            weight[:, smooth] = np.where(p > 0, value, 0.0)
            pdf[smooth] = p
        return ScatterSample(wi, weight, pdf, delta)

    def eval(self, wo, wi):
        return sum(w * self._component(j).eval(wo, wi) for j, w in enumerate(self.weights))

    def pdf(self, wo, wi):
        return sum(c * self._component(j).pdf(wo, wi) for j, c in enumerate(self.choice))
