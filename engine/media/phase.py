"""Phase functions: the angular distribution (1/sr) of light scattered in a medium.

:class:`HenyeyGreenstein` describes it; :class:`PhaseModel` is it as a bound scattering model, sampled
exactly (weight 1) so that the integrator treats a collision like a surface vertex with one smooth lobe.
"""

import numpy as np

from ..sampling import warps
from ..surfaces.base import BoundModel, Lobe, ScatterSample


class HenyeyGreenstein:
    """Phase function p(theta) = (1 - g^2) / (4 pi (1 + g^2 - 2 g cos theta)^(3/2)) per sr.

    theta is the angle between the light's direction of travel before and after scattering. For the
    tracer's directions (``d`` the ray's direction of travel from the observer, ``wi`` towards the
    light) cos theta = d . wi.
    """

    def __init__(self, g):
        self.g = np.asarray(g, dtype=np.float64)

    def pdf(self, cos_theta):
        g = self.g
        denominator = 1.0 + g * g - 2.0 * g * cos_theta
        return (1.0 - g * g) / (4.0 * np.pi * denominator * np.sqrt(denominator))

    def sample_cos(self, u):
        """cos theta (k,) by inverting the cdf; uniform where |g| < 1e-4 (the inverse cancels there)."""
        g = self.g
        small = np.abs(g) < 1e-4
        safe = np.where(small, 1.0, g)
        ratio = (1.0 - g * g) / (1.0 - g + 2.0 * g * u)
        cos = (1.0 + g * g - ratio * ratio) / (2.0 * safe)
        return np.clip(np.where(small, 1.0 - 2.0 * u, cos), -1.0, 1.0)

    def sample(self, d, u):
        """Directions wi (3, k) about the travel directions ``d`` (3, k), and their pdf; u (2, k)."""
        cos = self.sample_cos(u[0])
        sin = np.sqrt(np.maximum(0.0, (1.0 - cos) * (1.0 + cos)))
        phi = 2.0 * np.pi * u[1]
        local = np.array([sin * np.cos(phi), sin * np.sin(phi), cos])
        return warps.to_world(local, d), self.pdf(cos)


class PhaseModel(BoundModel):
    """A medium's phase function as a bound scattering model (:class:`~etendue.engine.surfaces.base.BoundModel`).

    In the local frame of any axis: eval = pdf = p(theta) with cos theta = -wo . wi (wo points back
    along the ray), sampled exactly, so the sample weight is 1 (the albedo is in the collision weight).
    One smooth lobe over the whole sphere, the same in every bin.
    """

    lobes = (Lobe.REFLECTION | Lobe.TRANSMISSION | Lobe.GLOSSY,)
    effects = ("volume scattering",)

    def __init__(self, g):
        super().__init__(1)
        self.phase = HenyeyGreenstein(g)

    def eval(self, wo, wi):
        return self.pdf(wo, wi)[None, :]

    def pdf(self, wo, wi):
        return self.phase.pdf(-(wo[0] * wi[0] + wo[1] * wi[1] + wo[2] * wi[2]))

    def sample(self, wo, u):
        wi, pdf = self.phase.sample(-wo, u[1:])
        k = wo.shape[1]
        return ScatterSample(wi, np.ones((1, k)), pdf, np.zeros(k, dtype=bool))
