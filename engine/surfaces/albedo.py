"""Directional albedos of single-scattering GGX reflection, by deterministic quadrature.

For a reflection lobe f = D F G / (4 cos_o cos_i) of width ``alpha``
(:mod:`~etendue.engine.surfaces.microfacet`), the directional albedo seen from a direction of cosine
mu = cos_o is E_F(mu) = integral of f cos_i over the hemisphere of wi (dimensionless, <= 1; below 1
for F = 1 by the energy single scattering loses; it rises back to 1 at grazing view, where G / G1 ->
1). Changing variables from wi to the microfacet normal wm (dwi = 4 |wo.wm| dwm) gives

    E_F(mu) = integral over wm of D(wm) F(wo.wm) G(wo, wi) (wo.wm) / mu,   wi = 2 (wo.wm) wm - wo,

over the normals whose reflection stays above the horizon: for each azimuth phi of wm, theta_m below
theta_max(phi) = atan2(sin_o cos phi, mu) / 2 + pi / 4 (wi.z = 0 there, so the integrand, which
vanishes with G, has no kink inside the domain). Gauss-Legendre in phi over [0, pi] (the lobe is
symmetric about the plane of wo; ``ORDER`` nodes) and in theta_m on panels halving from theta_max
down to below alpha / 2 (``ORDER`` / 4 nodes each), so D's peak is resolved for any alpha. Tables
are over t = sqrt(mu) in ``STEPS`` equal steps (finer near grazing view, where E changes fastest;
t = 0 taken as 1 / (8 STEPS)) and interpolated linearly. Accuracy (tests/engine/test_principled.py):
within 3e-5 of the test's own hemisphere integrals; against twice the nodes and steps < 5e-5 for
mu >= 0.1 and < 3e-3 below. Memory: (STEPS + 1) floats per table, two per (alpha, eta) (~2 kB),
cached for 64 pairs; 0.1-0.3 s per pair to compute.
"""

import functools

import numpy as np

from . import fresnel
from .microfacet import GGX

ORDER = 48  # Gauss-Legendre nodes in phi; ORDER / 4 in theta_m on each graded panel
STEPS = 128  # table steps over t = sqrt(mu) in [0, 1]


def _theta_rule(alpha, theta_max, order):
    """Gauss-Legendre nodes and weights (n, m) in theta_m over [0, theta_max] (n,), on panels whose
    edges halve from theta_max down to below alpha / 2 (D's width): peak and tail resolved alike."""
    panels = int(np.ceil(np.log2(np.pi / alpha))) + 1
    edges = theta_max[:, None] * np.concatenate([[0.0], 0.5 ** np.arange(panels - 1, -1, -1)])
    x, w = np.polynomial.legendre.leggauss(order)
    a, b = edges[:, :-1, None], edges[:, 1:, None]
    n = theta_max.shape[0]
    return (0.5 * (a + b) + 0.5 * (b - a) * x).reshape(n, -1), (0.5 * (b - a) * w).reshape(n, -1)


def albedo_tables(alpha, weights=(), order=ORDER, steps=STEPS):
    """Tables over t = sqrt(mu) (mu = cos_o) at ``steps`` + 1 equal steps in [0, 1]: E for F = 1, then
    one per Fresnel weight in ``weights`` (functions of cos(wo, wm) -> same shape), as a
    (1 + len, steps + 1) array. ``alpha`` > 0."""
    ggx = GGX(alpha)
    x, w = np.polynomial.legendre.leggauss(order)
    phi, w_phi = 0.5 * np.pi * (x + 1.0), np.pi * w  # [0, pi] counted twice (symmetry about wo's plane)
    t = np.linspace(0.0, 1.0, steps + 1)
    t[0] = 1.0 / (8 * steps)
    tables = np.zeros((1 + len(weights), steps + 1))
    for j, c in enumerate(t * t):
        s = np.sqrt(max(1.0 - c * c, 0.0))
        # wi.z = s cos(phi) sin(2 theta_m) + c cos(2 theta_m) > 0 below theta_max(phi):
        theta, w_theta = _theta_rule(alpha, 0.5 * np.arctan2(s * np.cos(phi), c) + 0.25 * np.pi, order // 4)
        sin_m = np.sin(theta)
        wm = np.array([sin_m * np.cos(phi)[:, None], sin_m * np.sin(phi)[:, None], np.cos(theta)]).reshape(3, -1)
        wo = np.array([s, 0.0, c])[:, None]
        cos_om = wo[0] * wm[0] + wo[2] * wm[2]
        wi = 2.0 * cos_om * wm - wo
        ok = (cos_om > 0) & (wi[2] > 0)
        common = np.where(ok, ggx.D(wm) * ggx.G(wo, wi) * cos_om / c, 0.0) * (
            sin_m * w_theta * w_phi[:, None]).ravel()
        tables[0, j] = common.sum()
        for i, fresnel in enumerate(weights, start=1):
            tables[i, j] = (common * fresnel(np.clip(cos_om, 0.0, 1.0))).sum()
    return tables


def lookup(table, mu):
    """Linear interpolation in t = sqrt(mu) (..., k) of ``table`` (..., steps + 1) at cosines ``mu`` (k,)."""
    steps = table.shape[-1] - 1
    x = np.sqrt(np.clip(np.nan_to_num(np.abs(mu)), 0.0, 1.0)) * steps
    i = np.minimum(x.astype(np.int64), steps - 1)
    f = x - i
    return table[..., i] * (1.0 - f) + table[..., i + 1] * f


def hemispherical_average(table):
    """2 * integral of table(mu) mu dmu over [0, 1] = 4 * integral of table t^3 dt (the cosine-weighted
    average, e.g. E_avg), by the trapezoid rule on the table's steps in t."""
    t = np.linspace(0.0, 1.0, table.shape[-1])
    y = table * t ** 3
    return 4.0 * (t[1] - t[0]) * (y[..., 1:] + y[..., :-1]).sum(axis=-1) / 2.0  # numpy 1.26 has no trapezoid


def dielectric_remap(cos, eta):
    """Cycles' Principled Fresnel interpolant s = clip((F(cos, eta) - F(1, eta)) / (1 - F(1, eta)), 0, 1):
    the layer's reflectance is F = f0 + (1 - f0) s, exactly the dielectric's F where f0 = F(1, eta)."""
    f0 = ((eta - 1.0) / (eta + 1.0)) ** 2
    return np.clip((fresnel.dielectric(cos, eta) - f0) / (1.0 - f0), 0.0, 1.0)


@functools.lru_cache(maxsize=64)
def remapped_dielectric_tables(alpha, eta):
    """(E, E_s) over t = sqrt(mu) for GGX of width ``alpha`` > 0: the albedo for F = 1 and for F = s, the
    remap of a dielectric of relative index ``eta`` > 1 (:func:`dielectric_remap`), so that the albedo for
    F = f0 + (1 - f0) s is f0 (E - E_s) + E_s. Cached (read-only arrays)."""
    tables = albedo_tables(alpha, (lambda cos: dielectric_remap(cos, eta),))
    tables.flags.writeable = False
    return tables[0], tables[1]
