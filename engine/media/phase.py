"""Phase functions: Henyey-Greenstein, described and bound for one observation (sampled and evaluated per bin)."""

import numpy as np

from ..sampling import warps
from ..surfaces.base import ScatterSample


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


class PhaseModel:
    """A medium's phase function as a bound scattering model (see :mod:`~etendue.engine.surfaces`).

    In the local frame of any axis: eval = pdf = p(theta) with cos theta = -wo . wi (wo points back
    along the ray), sampled exactly, so the sample weight is 1 (the albedo is in the collision weight).
    """

    has_smooth = True
    smooth_transmits = True
    refracts = False
    dispersive = False
    effects = ("volume scattering",)
    bins = 1

    def __init__(self, g):
        self.phase = HenyeyGreenstein(g)

    def eval(self, wo, wi):
        return self.pdf(wo, wi)[None, :]

    def pdf(self, wo, wi):
        return self.phase.pdf(-(wo[0] * wi[0] + wo[1] * wi[1] + wo[2] * wi[2]))

    def sample(self, wo, u):
        wi, pdf = self.phase.sample(-wo, u[1:])
        k = wo.shape[1]
        return ScatterSample(wi, np.ones((1, k)), pdf, np.zeros(k, dtype=bool))
