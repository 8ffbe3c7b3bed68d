"""The isotropic GGX (Trowbridge-Reitz) microfacet distribution with height-correlated Smith masking.

Directions are local unit vectors (3, k) about the macro-surface normal +z; microfacet normals ``wm``
lie in z >= 0. ``alpha`` > 0 is the distribution's width (Blender's roughness r gives alpha = r^2).

* D(wm) = alpha^2 / (pi (alpha^2 z^2 + x^2 + y^2)^2), the normal distribution (1/sr);
* Lambda(w) = alpha^2 s / (2 |z| (sqrt(z^2 + alpha^2 s) + |z|)) with s = x^2 + y^2 (the cancellation-free
  form of (sqrt(1 + alpha^2 tan^2) - 1) / 2); G1 = 1 / (1 + Lambda), G = 1 / (1 + Lambda_o + Lambda_i);
* visible normals D_w(wm) = G1(w) max(0, w.wm) D(wm) / |w_z| (w flipped into z >= 0), sampled exactly
  (Heitz 2018).
"""

import numpy as np

from ..geometry.vectors import dot


def normalise(v):
    return v / np.sqrt(dot(v, v))


class GGX:
    """GGX of width ``alpha``: distribution, masking and visible-normal sampling."""

    def __init__(self, alpha):
        self.alpha = float(alpha)

    def D(self, wm):
        a2 = self.alpha * self.alpha
        denominator = a2 * wm[2] * wm[2] + wm[0] * wm[0] + wm[1] * wm[1]
        return np.where(wm[2] > 0, a2 / (np.pi * denominator * denominator), 0.0)

    def Lambda(self, w):
        a2s = self.alpha * self.alpha * (w[0] * w[0] + w[1] * w[1])
        z = np.abs(w[2])
        with np.errstate(divide="ignore", invalid="ignore"):
            value = a2s / (2.0 * z * (np.sqrt(z * z + a2s) + z))
        return np.where(z > 0, np.where(a2s > 0, value, 0.0), np.inf)

    def G1(self, w):
        return 1.0 / (1.0 + self.Lambda(w))

    def G(self, wo, wi):
        return 1.0 / (1.0 + self.Lambda(wo) + self.Lambda(wi))

    def pdf_visible(self, w, wm):
        """Density (1/sr) of the normals ``wm`` visible from ``w`` flipped into z >= 0 (as sampled)."""
        z = np.abs(w[2])
        facing = np.maximum(np.where(w[2] < 0, -1.0, 1.0) * dot(w, wm), 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            value = self.G1(w) * facing * self.D(wm) / z
        return np.where(z > 0, value, 0.0)

    def sample_visible(self, w, u):
        """Microfacet normals (3, k) distributed as D_w, seen from ``w`` flipped into z >= 0; u (2, k)."""
        sign = np.where(w[2] < 0, -1.0, 1.0)
        v = normalise(np.array([self.alpha * w[0] * sign, self.alpha * w[1] * sign, w[2] * sign]))
        length2 = v[0] * v[0] + v[1] * v[1]
        safe = np.sqrt(np.where(length2 > 0, length2, 1.0))
        t1 = np.where(length2 > 0, np.array([-v[1], v[0], np.zeros_like(v[0])]) / safe,
                      np.array([np.ones_like(v[0]), np.zeros_like(v[0]), np.zeros_like(v[0])]))
        t2 = np.array([v[1] * t1[2] - v[2] * t1[1], v[2] * t1[0] - v[0] * t1[2], v[0] * t1[1] - v[1] * t1[0]])
        r = np.sqrt(u[0])
        phi = 2.0 * np.pi * u[1]
        p1, p2 = r * np.cos(phi), r * np.sin(phi)
        s = 0.5 * (1.0 + v[2])
        p2 = (1.0 - s) * np.sqrt(np.maximum(1.0 - p1 * p1, 0.0)) + s * p2
        p3 = np.sqrt(np.maximum(1.0 - p1 * p1 - p2 * p2, 0.0))
        n = p1 * t1 + p2 * t2 + p3 * v
        return normalise(np.array([self.alpha * n[0], self.alpha * n[1], np.maximum(n[2], 0.0)]))
