"""Scattering models against references written out here from the physics, not from the engine.

* The rough dielectric (GGX, Walter et al. 2007, "Microfacet models for refraction through rough
  surfaces", eqs. 20-21 with the height-correlated Smith G of Heitz 2014): its BSDF is written out
  below from the paper's formulas (own Fresnel, own half vectors, own D and G), its directional
  reflectance R(wo) and transmittance T(wo) are integrated by Gauss-Legendre quadrature over the
  sphere, and the engine's ``eval`` (pointwise) and ``sample`` (the mean weight in each hemisphere)
  must agree with them. The existing BSDF tests compare the model with itself (albedo against
  quadrature of its own eval), which any Fresnel split passes; these do not.
* The Henyey-Greenstein phase function: the mean cosine of its samples is g (exactly, for the
  normalised density (1 - g^2) / (4 pi (1 + g^2 - 2 g mu)^(3/2))), and a chi-square of sampled mu
  against the density's own cdf, written out here.
"""

import numpy as np
import pytest
from scipy import optimize, stats

from etendue import engine as et
from etendue.engine.media.phase import HenyeyGreenstein, PhaseModel
from etendue.engine.media.medium import Medium
from etendue.engine.spectral.spectrum import Binning

# ----------------------------------------------------------------------------------------------------
# Rough dielectric: Walter et al. 2007, written out independently.


def _fresnel(cos_i, n1, n2):
    """Unpolarised Fresnel reflectance for light in index n1 meeting index n2 at |cos| = cos_i (Hecht)."""
    cos_i = np.abs(cos_i)
    sin2_t = (n1 / n2) ** 2 * (1.0 - cos_i**2)
    cos_t = np.sqrt(np.clip(1.0 - sin2_t, 0.0, None))
    rs = (n1 * cos_i - n2 * cos_t) / (n1 * cos_i + n2 * cos_t)
    rp = (n2 * cos_i - n1 * cos_t) / (n2 * cos_i + n1 * cos_t)
    return np.where(sin2_t >= 1.0, 1.0, 0.5 * (rs**2 + rp**2))


def _ggx_D(h, alpha):
    """GGX normal distribution (Walter eq. 33) at unit half vectors h (3, k) with h_z > 0."""
    cos2 = h[2] ** 2
    tan2 = (1.0 - cos2) / cos2
    return alpha**2 / (np.pi * cos2**2 * (alpha**2 + tan2) ** 2)


def _smith_lambda(w, alpha):
    """Smith Lambda of GGX: (sqrt(1 + alpha^2 tan^2 theta) - 1) / 2 (Heitz 2014, eq. 72)."""
    cos2 = w[2] ** 2
    tan2 = (1.0 - cos2) / cos2
    return 0.5 * (np.sqrt(1.0 + alpha**2 * tan2) - 1.0)


def walter_f_cos(wo, wi, alpha, n_front, n_back):
    """f(wo, wi) |cos theta_i| of a rough dielectric interface (front: +z, index n_front; back n_back).

    Walter 2007 with i = wi (where the light comes from), o = wo (towards the observer):
    reflection (eq. 20)   f_r = F(i.h_r) G D / (4 |i.n| |o.n|),   h_r = sign(i.n) (i + o) / |i + o|;
    transmission (eq. 21) f_t = |i.h| |o.h| / (|i.n| |o.n|) n_o^2 (1 - F) G D / (n_i (i.h) + n_o (o.h))^2,
    h_t = -(n_i i + n_o o) / |.|, flipped into h_z > 0 (D and G are even in h). n_i, n_o the indices on
    the sides of i and o. This is the BTDF for radiance (Walter's n_o^2 factor): it is what the
    observer's side receives, so T(wo) includes (n_o / n_i)^2. Microfacets seen from behind by i or o
    (i.h or o.h of the wrong sign against i.n or o.n) contribute nothing. G is the height-correlated
    Smith term 1 / (1 + Lambda(o) + Lambda(i)).
    """
    n_o = np.where(wo[2] > 0, n_front, n_back)
    n_i = np.where(wi[2] > 0, n_front, n_back)
    reflect = wo[2] * wi[2] > 0
    G = 1.0 / (1.0 + _smith_lambda(wo, alpha) + _smith_lambda(wi, alpha))
    h_r = (wi + wo) * np.sign(wi[2])
    h_t = -(n_i * wi + n_o * wo)
    h = np.where(reflect, h_r, h_t)
    h = h / np.linalg.norm(h, axis=0)
    h = h * np.sign(h[2])
    ih, oh = np.sum(wi * h, axis=0), np.sum(wo * h, axis=0)
    front_facing = (ih * wi[2] > 0) & (oh * wo[2] > 0)
    F = _fresnel(ih, n_i, np.where(reflect, np.where(n_i == n_front, n_back, n_front), n_o))
    D = _ggx_D(h, alpha)
    f_r = F * G * D / (4.0 * np.abs(wi[2]) * np.abs(wo[2]))
    f_t = (np.abs(ih) * np.abs(oh) / (np.abs(wi[2]) * np.abs(wo[2])) * n_o**2 * (1.0 - F) * G * D
           / (n_i * ih + n_o * oh) ** 2)
    return np.where(front_facing, np.where(reflect, f_r, f_t), 0.0) * np.abs(wi[2])


def _sphere_grid(n_mu, n_phi):
    """Gauss-Legendre in mu = cos theta on each hemisphere x midpoint rule in phi: (directions, weights)."""
    x, w = np.polynomial.legendre.leggauss(n_mu)
    mu = np.concatenate([0.5 * (x + 1.0), -0.5 * (x + 1.0)])
    wmu = np.concatenate([0.5 * w, 0.5 * w])
    phi = (np.arange(n_phi) + 0.5) * 2.0 * np.pi / n_phi
    M, P = np.meshgrid(mu, phi, indexing="ij")
    s = np.sqrt(1.0 - M**2)
    dirs = np.stack([s * np.cos(P), s * np.sin(P), M]).reshape(3, -1)
    weights = (wmu[:, None] * np.full(n_phi, 2.0 * np.pi / n_phi)[None, :]).ravel()
    return dirs, weights


def walter_albedo(wo, alpha, n_front, n_back, n_mu=400, n_phi=400):
    """(R, T): int over the hemisphere of wo (R) and the other one (T) of Walter's f |cos theta_i|."""
    dirs, weights = _sphere_grid(n_mu, n_phi)
    value = walter_f_cos(np.repeat(wo[:, None], dirs.shape[1], axis=1), dirs, alpha, n_front, n_back) * weights
    same = dirs[2] * wo[2] > 0
    return value[same].sum(), value[~same].sum()


def _direction(theta, side):
    return np.array([np.sin(theta), 0.0, side * np.cos(theta)])


ROUGH_CASES = [(0.3, 1.5, 0.0, 1), (0.3, 1.5, 0.0, -1), (0.3, 1.5, 30.0, 1), (0.3, 1.5, 70.0, 1), (0.3, 1.5, 20.0, -1), (0.3, 1.5, 50.0, -1),
               (0.6, 1.33, 45.0, 1), (0.1, 1.7, 10.0, -1)]


def test_walter_quadrature_is_converged_and_conserves_energy_at_low_roughness():
    """The reference itself: doubling the grid changes R and T by < 2e-4, and for alpha -> small the
    albedo R + T (n_i / n_o)^2-weighted tends to the smooth interface's: R -> Fresnel R(theta)."""
    wo = _direction(np.radians(40.0), 1)
    coarse = walter_albedo(wo, 0.3, 1.0, 1.5)
    fine = walter_albedo(wo, 0.3, 1.0, 1.5, n_mu=800, n_phi=800)
    assert np.allclose(coarse, fine, atol=2e-4)
    R, _ = walter_albedo(wo, 0.02, 1.0, 1.5, n_mu=1500, n_phi=1500)
    assert R == pytest.approx(float(_fresnel(np.cos(np.radians(40.0)), 1.0, 1.5)), rel=0.02)


@pytest.mark.parametrize("alpha, n, degrees, side", ROUGH_CASES)
def test_rough_dielectric_eval_is_walters_bsdf(alpha, n, degrees, side):
    """eval(wo, wi) = Walter's f |cos theta_i| at random direction pairs on both sides, to 1e-9 relative.

    Catches any change to the Fresnel factor, D, G or the transmission Jacobian in eval (a pdf-only
    fault is caught by the sampling test below)."""
    rng = np.random.default_rng(11)
    model = et.Dielectric(n, alpha=alpha).bind(None)
    wo = _direction(np.radians(degrees), side)
    wi = rng.normal(size=(3, 4000))
    wi /= np.linalg.norm(wi, axis=0)
    wos = np.repeat(wo[:, None], wi.shape[1], axis=1)
    expected = walter_f_cos(wos, wi, alpha, 1.0, n)
    got = model.eval(wos, wi)[0]
    assert np.count_nonzero(expected) > 1000
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12 * expected.max())


@pytest.mark.parametrize("alpha, n, degrees, side", ROUGH_CASES)
def test_rough_dielectric_sampling_splits_by_walters_reflectance(alpha, n, degrees, side):
    """Mean sample weight in wo's hemisphere = R(wo), in the other = T(wo), Walter's quadrature.

    sample() returns weight = f |cos| / pdf with wi drawn from the model's own pdf, so the mean weight
    over the samples landing in each hemisphere estimates that hemisphere's integral of f |cos|:
    R(wo) and T(wo) (T with the radiance factor (n_o / n_i)^2). 4e5 samples; |z| < 4 on each, z from
    the sample standard error plus the quadrature's 2e-4. A wrong reflect/transmit choice (e.g.
    min(1, 2F) instead of F) moves R by ~F, tens of sigma.
    """
    k = 400_000
    model = et.Dielectric(n, alpha=alpha).bind(None)
    wo = _direction(np.radians(degrees), side)
    s = model.sample(np.repeat(wo[:, None], k, axis=1), np.random.default_rng(7).random((3, k)))
    assert not s.delta.any() and np.all(np.isfinite(s.weight))
    R_ref, T_ref = walter_albedo(wo, alpha, 1.0, n)
    same = s.wi[2] * wo[2] > 0
    for estimate, reference in ((s.weight[0] * same, R_ref), (s.weight[0] * ~same, T_ref)):
        sigma = np.hypot(estimate.std() / np.sqrt(k), 2e-4)
        assert abs(estimate.mean() - reference) < 4.0 * sigma, (estimate.mean(), reference, sigma)


# ----------------------------------------------------------------------------------------------------
# Contracts of the bound models that the radiometry cannot see (found by mutation testing).

SMOOTH_PDF_MODELS = {
    "lambertian": lambda: et.Lambertian(0.7),
    "thin": lambda: et.ThinLambertian(0.3, 0.5),
    "mix": lambda: et.Mix([et.Lambertian(0.7), et.ThinLambertian(0.2, 0.6)], [0.3, 0.9]),
}


@pytest.mark.parametrize("name", SMOOTH_PDF_MODELS)
@pytest.mark.parametrize("degrees, side", [(0.0, 1), (0.0, -1), (35.0, 1), (80.0, -1)])
def test_diffuse_pdfs_integrate_to_one_at_every_incidence(name, degrees, side):
    """int pdf(wo, wi) dwi = 1 over the sphere (Gauss-Legendre x midpoint, error < 1e-6) for diffuse
    models, including exact normal incidence (wo = (0, 0, +-1)), where the pdf must not vanish; and
    sample() returns a bool ``delta`` array, a pdf > 0 wherever the weight is > 0, and weight =
    eval / pdf. A pdf that drops to 0 at normal incidence would break MIS weights at a sight line
    looking straight at a sheet."""
    model = SMOOTH_PDF_MODELS[name]().bind(Binning(et.Band(400.0, 500.0, 1)))
    wo = _direction(np.radians(degrees), side)
    dirs, weights = _sphere_grid(200, 64)
    wos = np.repeat(wo[:, None], dirs.shape[1], axis=1)
    assert model.pdf(wos, dirs) @ weights == pytest.approx(1.0, abs=1e-6)
    k = 2000
    s = model.sample(np.repeat(wo[:, None], k, axis=1), np.random.default_rng(5).random((3, k)))
    assert s.delta.dtype == bool and not s.delta.any()
    assert np.all(s.pdf[s.weight.max(axis=0) > 0] > 0)
    np.testing.assert_allclose(s.weight * s.pdf, model.eval(np.repeat(wo[:, None], k, axis=1), s.wi), rtol=1e-12)


def test_mix_and_dispersive_dielectric_validation():
    """A Mix with mismatched weights is refused with a message naming what is wrong, and a dispersive
    index below 1 (valid: e.g. an air bubble in glass as outside_ior > ior) is accepted and used."""
    message = r"^Mix needs one weight per component \(and one slope each\), and at least one component$"
    with pytest.raises(ValueError, match=message):
        et.Mix([et.Lambertian(0.5)], [0.5, 0.5])
    index = et.TabulatedSpectrum([400.0, 700.0], [0.8, 0.9])
    band = et.Band(400.0, 700.0, 3)
    model = et.Dielectric(index).bind(Binning(band))
    assert model.dispersive
    assert model.at(np.array([550.0])).eta == pytest.approx([0.85], rel=1e-12)


# ----------------------------------------------------------------------------------------------------
# Henyey-Greenstein.


def _hg_cdf(mu, g):
    """P(cos theta <= mu) for HG: int_-1^mu 2 pi p dmu = (1 - g^2)/(2g) [1/sqrt(1+g^2-2g mu) - 1/(1+g)],
    (1 + mu) / 2 at g = 0 (isotropic)."""
    if g == 0:
        return 0.5 * (1.0 + mu)
    return (1.0 - g * g) / (2.0 * g) * (1.0 / np.sqrt(1.0 + g * g - 2.0 * g * mu) - 1.0 / (1.0 + g))


@pytest.mark.parametrize("g", [0.85, 0.5, 0.1, 5e-5, 0.0, -0.3, -0.9])
def test_hg_samples_have_mean_cosine_g_and_follow_the_density(g):
    """<cos theta> = g, and a chi-square over 40 equal-probability bins of the HG cdf passes (p > 1e-3).

    The mean cosine of HG is g by construction (its Legendre moment of order 1); g ~ 0 takes the
    sampler's isotropic branch. 2e5 samples: sigma of
    the mean < 1 / sqrt(N) = 2.3e-3; tolerance 4 sigma from the sample std.
    An inverted sampler (mean cosine -g) or a wrong inverse fails by tens of sigma.
    The phase model used at medium collisions must give the same distribution about the travel
    direction: cos = d . wi with d = -wo (see PhaseModel).
    """
    k = 200_000
    rng = np.random.default_rng(3)
    mu = HenyeyGreenstein(g).sample_cos(rng.random(k))
    assert mu.min() >= -1.0 and mu.max() <= 1.0
    assert abs(mu.mean() - g) < 4.0 * mu.std() / np.sqrt(k)
    edges = np.array([_brentq_inverse(g, q) for q in np.linspace(0.0, 1.0, 41)[1:-1]])
    counts = np.bincount(np.searchsorted(edges, mu), minlength=40)
    assert stats.chisquare(counts).pvalue > 1e-3

    d = np.array([0.3, -0.4, np.sqrt(1 - 0.25)])
    s = PhaseModel(g).sample(np.repeat(-d[:, None], k, axis=1), rng.random((3, k)))
    cos = d @ s.wi
    assert abs(cos.mean() - g) < 4.0 * cos.std() / np.sqrt(k)
    np.testing.assert_allclose(s.pdf, (1 - g * g) / (4 * np.pi * (1 + g * g - 2 * g * cos) ** 1.5), rtol=1e-9)
    # eval = pdf = p(cos theta) with cos theta = -wo . wi, for arbitrary (not axis-aligned) pairs.
    wo, wi = rng.normal(size=(2, 3, 1000))
    wo, wi = wo / np.linalg.norm(wo, axis=0), wi / np.linalg.norm(wi, axis=0)
    cos = -np.sum(wo * wi, axis=0)
    p = (1 - g * g) / (4 * np.pi * (1 + g * g - 2 * g * cos) ** 1.5)
    np.testing.assert_allclose(PhaseModel(g).pdf(wo, wi), p, rtol=1e-12)
    np.testing.assert_allclose(PhaseModel(g).eval(wo, wi)[0], p, rtol=1e-12)


def _brentq_inverse(g, q):
    """The mu where the HG cdf reaches q (root of the written-out cdf)."""
    return optimize.brentq(lambda m: _hg_cdf(m, g) - q, -1.0, 1.0, xtol=1e-14)


def test_medium_validation_names_the_setting():
    """Bad media are refused with the setting named: g outside (-1, 1) on either side, a negative
    emission."""
    for g in (-1.0, 1.0, -1.5):
        with pytest.raises(ValueError, match="g must lie in"):
            Medium(scattering=1.0, g=g)
    with pytest.raises(ValueError, match="^emission must be finite"):
        Medium(emission=-1.0)
