"""Weighted sums of BSDFs (Blender's Mix and Add shaders): f = sum of w_j f_j, weights dimensionless.

The weights may vary over the surface: w_j(t) = a_j + b_j t, affine in a factor t in [0, 1] that the
material's ``mix_factor`` texture gives at each hit (a Mix shader's Fac, a Principled BSDF's Alpha or
Metallic read from an image; :class:`~etendue.engine.scene.materials.Material`).

Estimator: one-sample mixture sampling, component j with probability w_j / sum(w) at the vertex; a
smooth sample's weight is then the whole mixture's f |cos| / pdf (eval and pdf summed over the
components, Veach's balance over them), a delta sample's the component's weight times w_j over its
choice probability; a component's failed sample (pdf 0) weighs 0.
"""

import copy

import numpy as np

from .base import BSDF, BoundModel, FastPath, ScatterSample


class Mix(BSDF):
    """f = sum of w_j f_j over ``components`` with weights w_j = ``weights[j]`` + t ``slopes[j]`` (Mix: 1 - t
    and t; Add: 1, 1), t in [0, 1] the material's ``mix_factor`` texture at each hit, 0 without one.

    ``slopes`` (default all 0) let a texture drive the weights; every weight must be >= 0, and their sum
    > 0, at both t = 0 and t = 1 (so at every t: they are affine). Sampling picks component j with
    probability w_j / sum(w).
    """

    def __init__(self, components, weights, slopes=None):
        self.components, self.weights = tuple(components), tuple(float(w) for w in weights)
        self.slopes = (0.0,) * len(self.weights) if slopes is None else tuple(float(s) for s in slopes)
        if len(self.components) != len(self.weights) or len(self.slopes) != len(self.weights) \
                or not self.components:
            raise ValueError("Mix needs one weight per component (and one slope each), and at least one component")
        if not all(isinstance(c, BSDF) for c in self.components):
            raise ValueError("Mix components must be BSDFs")
        at_one = [w + s for w, s in zip(self.weights, self.slopes)]
        if not all(np.isfinite(w) and w >= 0 for w in self.weights + tuple(at_one)) or sum(self.weights) <= 0 \
                or sum(at_one) <= 0:
            raise ValueError(f"Mix weights must be finite, >= 0 and not all 0 at t = 0 and at t = 1, got weights "
                             f"{weights!r}, slopes {slopes!r}")

    @property
    def textured(self):
        """Its weights depend on the factor t (a slope is not 0)."""
        return any(s != 0 for s in self.slopes)

    def spectra(self):
        return tuple(f for c in self.components for f in c.spectra())

    def bind(self, binning):
        used = [(w, s, c.bind(binning)) for w, s, c in zip(self.weights, self.slopes, self.components)
                if w > 0 or w + s > 0]
        return _MixModel([w for w, _, _ in used], [s for _, s, _ in used], [m for _, _, m in used])


class _MixModel(BoundModel):
    """Weighted sum of bound models; one-sample mixture sampling (Veach's balance over components).

    Its lobes and effects are the components'; it refracts or disperses where a component does. The
    weights at the vertices: ``w`` (components, 1) at t = 0, or (components, k) after :meth:`with_factor`.
    """

    def __init__(self, weights, slopes, models):
        super().__init__(max(m.bins for m in models))
        self.weights, self.slopes, self.models = np.array(weights), np.array(slopes), models
        self._weigh(self.weights[:, None])
        self.lobes = tuple(dict.fromkeys(lobe for m in models for lobe in m.lobes))
        self.refracts = any(m.refracts for m in models)
        self.dispersive = any(m.dispersive for m in models)
        self.wavelength = None

    def _weigh(self, w):
        self.w = w
        self.choice = w / w.sum(axis=0)

    @property
    def effects(self):
        """The components' effects (a transparent component stays transparency beside a refracting one)."""
        return tuple(dict.fromkeys(e for m in self.models for e in m.effects))

    def fast_path(self):
        """The components' fast path where they all admit the same one: its reflectance is the
        weighted sum of theirs (f = sum of w_j rho_j / pi for Lambert lobes, a mirror of sum w_j rho_j);
        interfaces have none (a mix of them is not one interface), nor has a mix whose weights vary."""
        paths = [m.fast_path() for m in self.models]
        if any(p is None for p in paths) or len({kind for kind, _ in paths}) != 1 \
                or paths[0][0] == FastPath.SMOOTH_DIELECTRIC or np.any(self.slopes != 0):
            return None
        return paths[0][0], sum(w * rho for w, (_, rho) in zip(self.weights, paths))

    def with_factor(self, t):
        """This model at k vertices whose factors are ``t`` (k,) (clipped to [0, 1]): weights a + b t."""
        view = copy.copy(self)
        view._weigh(self.weights[:, None] + self.slopes[:, None] * np.clip(t, 0.0, 1.0)[None, :])
        return view

    @property
    def base_colored(self):
        """Exactly one component reads a base colour (a texture's is its)."""
        return sum(m.base_colored for m in self.models) == 1

    def with_base_color(self, rho):
        """This model with its one base-coloured component's base colours ``rho`` (bins, k) per vertex."""
        if not self.base_colored:
            raise ValueError("a per-vertex base colour in a Mix needs exactly one component that reads one")
        view = copy.copy(self)
        view.models = [m.with_base_color(rho) if m.base_colored else m for m in self.models]
        return view

    @property
    def roughened(self):
        """A component has a roughness (a texture's is every such component's)."""
        return any(m.roughened for m in self.models)

    def with_roughness(self, roughness):
        """This model with its roughened components at roughnesses ``roughness`` (k,) per vertex."""
        view = copy.copy(self)
        view.models = [m.with_roughness(roughness) if m.roughened else m for m in self.models]
        return view

    def at(self, wavelength_nm):
        if not self.dispersive:
            return self
        view = copy.copy(self)
        view.wavelength = wavelength_nm
        return view

    def rows(self, rows):
        """This model at the vertices ``rows`` of those it holds weights, wavelengths and its
        components' per-vertex inputs for."""
        view = copy.copy(self)
        if self.w.shape[1] > 1:
            view._weigh(self.w[:, rows])
        if self.wavelength is not None:
            view.wavelength = self.wavelength[rows]
        view.models = [m.rows(rows) for m in self.models]
        return view

    def _component(self, j, rows=slice(None)):
        model = self.models[j] if isinstance(rows, slice) else self.models[j].rows(rows)
        return model if self.wavelength is None else model.at(self.wavelength[rows])

    def sample(self, wo, u):
        k = wo.shape[1]
        cdf = np.cumsum(self.choice, axis=0)
        # Rounding can leave u0 past the cumulative sum: it picks the last component with a weight.
        last = len(self.models) - 1 - np.argmax(self.choice[::-1] > 0, axis=0)
        pick = np.minimum((cdf <= u[0]).sum(axis=0), last)
        per_vertex = self.w.shape[1] > 1
        wi, weight = np.zeros((3, k)), np.zeros((self.bins, k))
        pdf, delta = np.zeros(k), np.zeros(k, dtype=bool)
        for j in range(len(self.models)):
            rows = np.flatnonzero(pick == j)
            if not rows.size:
                continue
            at = rows if per_vertex else 0
            choice, w = self.choice[j, at], self.w[j, at]
            v = u[:, rows].copy()
            v[0] = np.clip((v[0] - (cdf[j, at] - choice)) / choice, 0.0, np.nextafter(1.0, 0.0))
            s = self._component(j, rows).sample(wo[:, rows], v)
            wi[:, rows] = s.wi
            delta[rows] = s.delta
            weight[:, rows] = s.weight * (w / choice)
            pdf[rows] = s.pdf * choice
        # A component's failed sample (pdf 0: below the horizon, a refraction back to wo's side) stays 0:
        # its direction is not drawn from that component's density, so the mixture's weight would bias it.
        smooth = np.flatnonzero(~delta & (pdf > 0))
        if smooth.size:
            view = self.rows(smooth)
            p = view.pdf(wo[:, smooth], wi[:, smooth])
            with np.errstate(divide="ignore", invalid="ignore"):
                value = view.eval(wo[:, smooth], wi[:, smooth]) / p
            weight[:, smooth] = np.where(p > 0, value, 0.0)
            pdf[smooth] = p
        return ScatterSample(wi, weight, pdf, delta)

    def eval(self, wo, wi):
        return sum(self.w[j] * self._component(j).eval(wo, wi) for j in range(len(self.models)))

    def pdf(self, wo, wi):
        return sum(self.choice[j] * self._component(j).pdf(wo, wi) for j in range(len(self.models)))
