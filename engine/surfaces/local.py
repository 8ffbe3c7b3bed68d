"""Vector operations in a surface's local frame, shared by the scattering models.

Directions are unit vectors (3, k) in the frame of the surface's geometric normal (+z, the front), as
in :mod:`~etendue.engine.surfaces.base`; every operation here is exact up to rounding (no sampling).
"""

import numpy as np

from ..geometry.vectors import dot
from ..sampling import warps

#: Cosine-weighted directions over z > 0 (density cos theta / pi per sr), the sampler of Lambert lobes.
COSINE = warps.CosineHemisphere()

#: The geometric normal in the local frame, as a (3, 1) column.
NORMAL = np.array([0.0, 0.0, 1.0])[:, None]


def reflect_z(w):
    """The mirror image (3, k) of ``w`` about the normal: (-x, -y, z)."""
    return np.array([-w[0], -w[1], w[2]])


def reflect(w, m):
    """The mirror image (3, k) of ``w`` about the unit vectors ``m`` (3, k) (microfacet normals)."""
    return 2.0 * dot(w, m) * m - w


def refract(w, m, eta):
    """Refraction of ``w`` through the interface of normal ``m`` (z >= 0) and relative index ``eta``.

    Returns (wt, etap, ok): etap = n_t / n_w, the index of the side wt enters over that of w's side;
    ok is False on total internal reflection.
    """
    cos_i = dot(w, m)
    etap = np.where(cos_i < 0, 1.0 / eta, eta)
    sign = np.where(cos_i < 0, -1.0, 1.0)
    cos_i = np.abs(cos_i)
    sin2_t = (1.0 - cos_i) * (1.0 + cos_i) / (etap * etap)
    ok = sin2_t < 1.0
    cos_t = np.sqrt(np.maximum(1.0 - sin2_t, 0.0))
    wt = -w / etap + (cos_i / etap - cos_t) * (m * sign)
    return wt, etap, ok


def flip_to(w, sign):
    """``w`` with its z component multiplied by ``sign`` (k,): mirror a frame to a surface's other side."""
    return np.array([w[0], w[1], w[2] * sign])


def side(w):
    """+1 where ``w`` (3, k) is on the front (z >= 0), -1 behind it (k,)."""
    return np.where(w[2] < 0, -1.0, 1.0)
