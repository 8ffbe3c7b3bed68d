"""Fresnel reflectance of unpolarised light (the mean of the s and p power reflectances), float64.

Relative indices are ``eta = n_back / n_front`` (the index on the far side of the interface from the
normal's side over the near one). Cosines are of the angle between the incident direction and the
normal, signed: a negative cosine means light arriving from the back, for which eta is inverted.
"""

import numpy as np


def dielectric(cos_i, eta):
    """Reflectance (same shape) of a dielectric interface; 1 beyond the critical angle.

    ``cos_i`` signed cosines, ``eta`` > 0 the relative index (scalar or broadcastable). Snell's law
    gives sin^2(theta_t) = sin^2(theta_i) / eta^2 for the side light arrives from.
    """
    cos_i = np.asarray(cos_i, dtype=np.float64)
    eta = np.where(cos_i < 0, 1.0 / eta, eta)
    cos_i = np.minimum(np.abs(cos_i), 1.0)
    sin2_t = (1.0 - cos_i) * (1.0 + cos_i) / (eta * eta)
    total = sin2_t >= 1.0
    cos_t = np.sqrt(np.maximum(1.0 - sin2_t, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        r_parallel = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
        r_perpendicular = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    value = 0.5 * (r_parallel * r_parallel + r_perpendicular * r_perpendicular)
    return np.where(total | ~np.isfinite(value), 1.0, value)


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
