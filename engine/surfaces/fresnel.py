"""Fresnel reflectance of unpolarised light (the mean of the s and p power reflectances), float64.

Relative indices are ``eta = n_back / n_front`` (the index on the far side of the interface from the
normal's side over the near one). Cosines are of the angle between the incident direction and the
normal, signed: a negative cosine means light arriving from the back, for which eta is inverted.
"""

import math

import numpy as np

from ..jit import kernel_array, per_ray, ray_loop


@per_ray
def dielectric_at(cos_i, eta):
    """Reflectance of a dielectric interface for one signed cosine ``cos_i`` and relative index ``eta``
    > 0; 1 beyond the critical angle. Snell's law gives sin^2(theta_t) = sin^2(theta_i) / eta^2 for the
    side light arrives from."""
    if cos_i < 0.0:
        eta = 1.0 / eta
    cos_i = min(abs(cos_i), 1.0)
    sin2_t = (1.0 - cos_i) * (1.0 + cos_i) / (eta * eta)
    if sin2_t >= 1.0:
        return 1.0
    cos_t = math.sqrt(max(1.0 - sin2_t, 0.0))
    parallel, perpendicular = eta * cos_i + cos_t, cos_i + eta * cos_t
    if parallel == 0.0 or perpendicular == 0.0:
        return 1.0
    r_parallel = (eta * cos_i - cos_t) / parallel
    r_perpendicular = (cos_i - eta * cos_t) / perpendicular
    value = 0.5 * (r_parallel * r_parallel + r_perpendicular * r_perpendicular)
    return value if math.isfinite(value) else 1.0


@ray_loop
def _dielectric_all(cos_i, eta, out):
    for i in range(cos_i.shape[0]):
        out[i] = dielectric_at(cos_i[i], eta[i])


def dielectric(cos_i, eta):
    """:func:`dielectric_at` over arrays: ``cos_i`` signed cosines and ``eta`` (scalar or
    broadcastable); the reflectance has their broadcast shape."""
    shape = np.broadcast_shapes(np.shape(cos_i), np.shape(eta))
    out = np.empty(shape)
    _dielectric_all(kernel_array(cos_i, shape, np.float64).reshape(-1),
                    kernel_array(eta, shape, np.float64).reshape(-1), out.reshape(-1))
    return out


def conductor(cos_i, eta):
    """Reflectance of a conductor: ``cos_i`` >= 0 (k,), ``eta`` = (n + i k) / n_front complex (bins, 1).

    Returns (bins, k). At normal incidence it is ((n-1)^2 + k^2) / ((n+1)^2 + k^2) (n, k relative).
    """
    cos_i = np.clip(np.asarray(cos_i, dtype=np.float64), 0.0, 1.0)
    sin2_i = (1.0 - cos_i) * (1.0 + cos_i)
    cos_t = np.sqrt(1.0 - sin2_i / (eta * eta))
    r_parallel = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    r_perpendicular = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    return 0.5 * (np.abs(r_parallel) ** 2 + np.abs(r_perpendicular) ** 2)
