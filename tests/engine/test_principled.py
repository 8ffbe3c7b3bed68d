"""Validation of etendue.engine.surfaces.principled (Blender's Principled BSDF as Cycles layers it) and
of the GGX albedo tables it uses (etendue.engine.surfaces.albedo).

Oracles, all computed here independently of the code under test:

* integrals over the hemisphere of wi by a tensor Gauss-Legendre rule (order 6) in (theta_i, phi_i) on
  panels graded about the mirror direction (``_hemisphere``; panels 4x finer move them by < 2e-6,
  test_quadrature_converges);
* closed forms: the Fresnel reflectance from Snell's angles, F(1) = ((n - 1) / (n + 1))^2, the
  Specular IOR Level mapping F(1) = 2 l F0(IOR), the F82-tint identity F(1/7) = t F_Schlick(1/7);
* the energy bookkeeping of a layer stack: with the base white, light the specular layer does not
  reflect reaches the base and is all returned, so the albedo is A + (1 - A) = 1 exactly when the layer
  weight A is the layer's true albedo (Cycles' ``closure_layering_weight`` with the energy-preserved
  lobe); without energy preservation Cycles weights the base by 1 - E_F / E (its albedo estimate
  assumes E = 1), so the albedo is 1 - E_F (1 - E) / E, E_F and E integrated here;
* Monte Carlo with fixed seeds against those integrals within 4 standard errors, and a chi-square
  test of the sampler against the pdf integrated over cells (p > 1e-3).
"""

import numpy as np
import pytest
from etendue import engine as et
from etendue.engine.spectral.spectrum import Band, Binning, TabulatedSpectrum
from etendue.engine.surfaces import albedo as tables
from etendue.engine.surfaces.microfacet import GGX
from etendue.engine.surfaces.principled import Principled
from scipy import stats

BINS3 = Binning(Band(400.0, 700.0, 3))
BINS1 = Binning(Band(500.0, 600.0, 1))
MUS = (1.0, 0.7, 0.3, 0.08)


def _rng(key):
    return np.random.Generator(np.random.Philox(key=key))


def _wo(mu, k=1, azimuth=0.0):
    s = np.sqrt(1.0 - mu * mu)
    return np.repeat(np.array([[s * np.cos(azimuth)], [s * np.sin(azimuth)], [mu]]), k, axis=1)


def _graded(lo, hi, centre, h0, h_max=0.1, ratio=1.5):
    """Panel edges on [lo, hi], at most ``h_max`` apart and geometrically finer (from ``h0``) about ``centre``."""
    points = list(np.linspace(lo, hi, int(np.ceil((hi - lo) / h_max)) + 1))
    for sign in (1.0, -1.0):
        x, h = centre, h0
        while lo <= x <= hi:
            points.append(x)
            x, h = x + sign * h, min(h * ratio, h_max)
    edges = np.unique(np.clip(points, lo, hi))
    return edges[np.r_[True, np.diff(edges) > 1e-12]]


def _rule(edges, order):
    x, w = np.polynomial.legendre.leggauss(order)
    a, b = edges[:-1, None], edges[1:, None]
    return (0.5 * (a + b) + 0.5 * (b - a) * x).ravel(), (0.5 * (b - a) * w).ravel()


def _hemisphere(f, mu=1.0, h0=0.004, order=6):
    """Integral of f(wi) (c, n) over the hemisphere z > 0 (dOmega = sin theta dtheta dphi) -> (c,), on
    Gauss-Legendre panels in (theta, phi) graded from ``h0`` about the mirror direction of wo = (mu,
    azimuth 0), where the lobes peak."""
    theta, wt = _rule(_graded(0.0, 0.5 * np.pi, np.arccos(mu), h0), order)
    phi, wp = _rule(_graded(0.0, 2.0 * np.pi, np.pi, h0), order)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    wi = np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)]).reshape(3, -1)
    weight = (np.outer(wt, wp) * np.sin(t)).ravel()
    return np.asarray(f(wi)) @ weight


def _albedo(model, mu, h0=0.004):
    """Directional albedo (bins,) of a bound model seen from cos = mu: the integral of eval over wi."""
    return _hemisphere(lambda wi: model.eval(_wo(mu, wi.shape[1]), wi), mu, h0)


def _fresnel(cos_i, n):
    """Unpolarised reflectance from Snell's angles: r_s = -sin(ti - tt) / sin(ti + tt), r_p =
    tan(ti - tt) / tan(ti + tt) (light in index 1 meeting index n > 1); ((n - 1) / (n + 1))^2 at cos 1."""
    cos_i = np.asarray(cos_i, dtype=np.float64)
    if np.all(cos_i == 1.0):
        return ((n - 1.0) / (n + 1.0)) ** 2 * np.ones_like(cos_i)
    ti = np.arccos(cos_i)
    tt = np.arcsin(np.sin(ti) / n)
    rs = -np.sin(ti - tt) / np.sin(ti + tt)
    rp = np.tan(ti - tt) / np.tan(ti + tt)
    return 0.5 * (rs * rs + rp * rp)


def test_quadrature_converges():
    """The test's own hemisphere rule: panels 4x finer about the peak move the albedo by < 2e-6."""
    model = Principled(base_color=0.0, roughness=0.3, coat_weight=1.0, coat_roughness=0.3).bind(BINS1)
    for mu in MUS:
        assert abs(_albedo(model, mu)[0] - _albedo(model, mu, h0=0.001)[0]) < 2e-6


# ----------------------------------------------------------------------------------------------------
# The albedo tables.


@pytest.mark.parametrize("alpha", [0.0025, 0.09, 0.25, 1.0])
def test_albedo_table_matches_hemisphere_quadrature(alpha):
    """E(mu) and E_s(mu) (F = 1 and F = Cycles' remap of a dielectric of index 1.5) against the test's
    hemisphere integral of D G F / (4 mu) over wi (alpha = 0.0025, a narrow lobe: panels from 2e-4 rad
    about the mirror direction)."""
    E, E_s = tables.remapped_dielectric_tables(alpha, 1.5)
    ggx = GGX(alpha)
    for mu in MUS:
        wo = _wo(mu)

        def lobe(wi):
            h = wi + wo
            wm = h / np.sqrt((h * h).sum(axis=0))
            cos = (wm * wo).sum(axis=0)
            f = ggx.D(wm) * ggx.G(wo, wi) / (4.0 * mu)
            s = (_fresnel(np.clip(cos, 1e-12, 1.0), 1.5) - 0.04) / 0.96
            return np.array([f, f * np.clip(s, 0.0, 1.0)])

        expected = _hemisphere(lobe, mu, h0=0.004 if alpha > 0.01 else 0.0002)
        got = np.array([tables.lookup(E, np.array([mu]))[0], tables.lookup(E_s, np.array([mu]))[0]])
        assert np.all(np.abs(got - expected) < 3e-5), (mu, got, expected)


def test_albedo_tables_resolution():
    """The stated accuracy of the tables: against twice the nodes and steps, < 5e-5 for mu >= 0.1 and
    < 3e-3 below (where E rises steeply to 1 at grazing view)."""
    mu = np.linspace(0.0, 1.0, 1001)
    for alpha in (0.01, 0.25, 1.0):
        coarse = tables.albedo_tables(alpha, (lambda c: tables.dielectric_remap(c, 1.5),))
        fine = tables.albedo_tables(alpha, (lambda c: tables.dielectric_remap(c, 1.5),), order=96, steps=256)
        d = np.abs(tables.lookup(coarse, mu) - tables.lookup(fine, mu))
        assert d[:, mu >= 0.1].max() < 5e-5 and d.max() < 3e-3, (alpha, d[:, mu >= 0.1].max(), d.max())


# ----------------------------------------------------------------------------------------------------
# Energy: white furnaces and the losses Cycles' layering keeps.


@pytest.mark.parametrize("roughness", [0.3, 0.5, 0.8])
@pytest.mark.parametrize("kind", ["dielectric", "coat", "metal"])
def test_white_furnace_is_one(kind, roughness):
    """Energy-preserving stacks over a white base (or a white metal, F = 1) return all the light:
    albedo 1 at every view angle (to the tables' and the test's quadrature accuracy, 2e-4)."""
    settings = {"dielectric": dict(specular_ior_level=0.8, ior=1.6),
                "coat": dict(coat_weight=1.0, coat_roughness=roughness, coat_ior=1.4),
                "metal": dict(metallic=1.0)}[kind]
    model = Principled(base_color=1.0, roughness=roughness, **settings).bind(BINS1)
    for mu in MUS:
        assert abs(_albedo(model, mu)[0] - 1.0) < 2e-4, (mu, _albedo(model, mu))


@pytest.mark.parametrize("roughness", [0.3, 0.6])
def test_single_scatter_loss_is_as_cycles(roughness):
    """Without "Multiscatter GGX" Cycles' base weight 1 - E_F / E over-counts the layer's albedo E_F
    by 1 / E: a white base then returns 1 - E_F (1 - E) / E (E_F: the layer alone over a black base;
    E: a white metal, F = 1, single scattering), and the albedo stays <= 1."""
    for mu in MUS:
        E_F = _albedo(Principled(base_color=0.0, roughness=roughness, multiscatter=False).bind(BINS1), mu)[0]
        E = _albedo(Principled(base_color=1.0, metallic=1.0, roughness=roughness, multiscatter=False).bind(BINS1),
                    mu)[0]
        total = _albedo(Principled(base_color=1.0, roughness=roughness, multiscatter=False).bind(BINS1), mu)[0]
        assert E < 1.0 and abs(total - (1.0 - E_F * (1.0 - E) / E)) < 2e-4, (mu, total, E_F, E)
        assert total <= 1.0 + 2e-4


def test_base_is_lambert_scaled_by_one_minus_layer_albedo():
    """The diffuse part is (1 - A(mu)) rho / pi, A the layer's own albedo (integrated here with a
    black base), per bin for a spectral base colour; it depends on the view direction only."""
    base = TabulatedSpectrum([400.0, 550.0, 700.0], [0.2, 0.9, 0.5])
    rho = BINS3(base)
    layer = Principled(base_color=0.0, roughness=0.5).bind(BINS3)
    model = Principled(base_color=base, roughness=0.5).bind(BINS3)
    wi = np.array([[0.3, -0.5, 0.0], [0.1, 0.2, 0.6], [0.9, 0.4, 0.1]])
    wi /= np.sqrt((wi * wi).sum(axis=0))
    for mu in MUS:
        A = _albedo(layer, mu)
        wo = _wo(mu, 3, azimuth=0.4)
        diffuse = model.eval(wo, wi) - layer.eval(wo, wi)
        expected = (1.0 - A[:, None]) * rho[:, None] * wi[2] / np.pi
        assert np.allclose(diffuse, expected, rtol=3e-4, atol=0), (mu, diffuse, expected)


def test_coat_tint_filters_what_lies_below():
    """Coat over a white base: A_c + (1 - A_c) (1 - w + w t^(1 / cos_t)), cos_t the refracted cosine
    in the coat (Cycles' path-length tint), A_c the coat alone (no specular layer, black base)."""
    w, t, n = 0.7, 0.6, 1.45
    coat = Principled(base_color=0.0, specular_ior_level=0.0, coat_weight=w, coat_roughness=0.4,
                      coat_ior=n).bind(BINS1)
    model = Principled(base_color=1.0, roughness=0.5, coat_weight=w, coat_roughness=0.4, coat_ior=n,
                       coat_tint=t).bind(BINS1)
    for mu in MUS:
        A_c = _albedo(coat, mu)[0]
        cos_t = np.sqrt(1.0 - (1.0 - mu * mu) / n**2)
        expected = A_c + (1.0 - A_c) * (1.0 - w + w * t ** (1.0 / cos_t))
        assert abs(_albedo(model, mu)[0] - expected) < 2e-4, (mu, _albedo(model, mu)[0], expected)


def test_metal_energy_compensation_follows_kulla_conty():
    """A coloured metal (F82 with f0 = 0.5, tint 0.7): albedo k E_F with k = 1 + F_ms (1 - E) / E,
    F_ms = F_ss E_avg / (1 - F_ss (1 - E_avg)); E, E_F and E_avg = 2 int E mu dmu integrated here
    (Gauss-Legendre over mu), F_ss = 2 int F(mu) mu dmu of the closed-form F82 (the code uses its
    closed form mix(f0, 1, 1/21) - b / 126)."""
    roughness, f0, tint = 0.6, 0.5, 0.7
    x, w = np.polynomial.legendre.leggauss(24)
    mus = 0.5 * (x + 1.0)
    white = Principled(base_color=1.0, metallic=1.0, roughness=roughness, multiscatter=False).bind(BINS1)
    E = np.array([_albedo(white, mu)[0] for mu in mus])
    E_avg = np.sum(w * E * mus)
    s = 1.0 - mus
    f5 = (6.0 / 7.0) ** 5
    b = (f0 + (1 - f0) * f5) * (1 - tint) * 7.0 / (6.0 / 7.0) ** 6
    F_ss = np.sum(w * np.clip(f0 + (1 - f0) * s**5 - b * mus * s**6, 0, 1) * mus)
    F_ms = F_ss * E_avg / (1.0 - F_ss * (1.0 - E_avg))
    single = Principled(base_color=f0, metallic=1.0, roughness=roughness, specular_tint=tint,
                        multiscatter=False).bind(BINS1)
    model = Principled(base_color=f0, metallic=1.0, roughness=roughness, specular_tint=tint).bind(BINS1)
    for mu in MUS:
        E_mu = _albedo(white, mu)[0]
        expected = (1.0 + F_ms * (1.0 - E_mu) / E_mu) * _albedo(single, mu)[0]
        assert abs(_albedo(model, mu)[0] - expected) < 3e-4, (mu, _albedo(model, mu)[0], expected)


# ----------------------------------------------------------------------------------------------------
# Closed-form limits: smooth layers.


def _delta_reflectance(model, mu, k=2000, key=5):
    """The delta lobe's reflectance at cos mu: weight * choice probability over the delta samples
    (equal for all of them), and the smooth samples' (diffuse) mean weight."""
    s = model.sample(_wo(mu, k), _rng(key).random((3, k)))
    values = s.weight[:, s.delta] * s.pdf[s.delta]
    assert s.delta.any() and np.allclose(values, values[:, :1], rtol=1e-12, atol=0)
    return values[:, 0], s


@pytest.mark.parametrize("ior", [1.33, 1.5, 2.4])
def test_smooth_layer_is_fresnel_over_a_lambert_base(ior):
    """Roughness 0: a delta reflection of the dielectric's Fresnel F(mu) (Snell's angles) and the base
    rho (1 - F(mu)) / pi: face-on F = ((n - 1) / (n + 1))^2, at grazing view F -> 1 and the base dark."""
    rho = 0.7
    model = Principled(base_color=rho, roughness=0.0, ior=ior).bind(BINS1)
    wi = np.array([[0.2], [0.1], [np.sqrt(0.95)]])
    for mu in (1.0, 0.6, 0.2, 0.01):
        F = _fresnel(mu, ior)
        got, _ = _delta_reflectance(model, mu)
        assert abs(got[0] - F) < 2e-7, (mu, got, F)  # the lobe's Fresnel table, 4097 steps in cos
        assert np.allclose(model.eval(_wo(mu), wi), (1.0 - F) * rho * wi[2] / np.pi, rtol=1e-6)


@pytest.mark.parametrize("level", [0.0, 0.25, 0.5, 1.0])
def test_specular_ior_level_scales_normal_reflectance(level):
    """Specular IOR Level l: F(1) = 2 l ((n - 1) / (n + 1))^2 (Cycles' F0 adjustment); 0 removes the layer
    (the base alone, rho / pi)."""
    model = Principled(base_color=0.5, roughness=0.0, ior=1.5, specular_ior_level=level).bind(BINS1)
    if level == 0:
        s = model.sample(_wo(1.0, 100), _rng(1).random((3, 100)))
        assert not s.delta.any() and np.allclose(s.weight, 0.5, rtol=1e-12)
        return
    got, _ = _delta_reflectance(model, 1.0)
    assert abs(got[0] - 2.0 * level * 0.04) < 2e-7


def test_specular_tint_scales_f0_per_bin():
    """Specular Tint t (a spectrum) multiplies F0 bin by bin: F(1) = t F0 (the remap keeps F(1) = f0)."""
    tint = TabulatedSpectrum([400.0, 550.0, 700.0], [0.2, 1.0, 0.6])
    model = Principled(base_color=0.5, roughness=0.0, specular_tint=tint).bind(BINS3)
    got, _ = _delta_reflectance(model, 1.0)
    assert np.allclose(got, 0.04 * BINS3(tint), rtol=1e-9)


def test_metal_f82_tint_limits():
    """Smooth metal: F(1) = f0 (the base colour), F(1/7) = t (f0 + (1 - f0) (6/7)^5) (the F82 tint
    multiplies Schlick's value at ~82 degrees), F -> 1 at grazing view."""
    base = TabulatedSpectrum([400.0, 550.0, 700.0], [0.9, 0.6, 0.3])
    f0 = BINS3(base)
    for tint in (1.0, 0.5):
        model = Principled(base_color=base, metallic=1.0, roughness=0.0, specular_tint=tint).bind(BINS3)
        assert np.allclose(_delta_reflectance(model, 1.0)[0], f0, rtol=1e-6)
        assert np.allclose(_delta_reflectance(model, 1.0 / 7.0)[0], tint * (f0 + (1 - f0) * (6 / 7) ** 5),
                           rtol=1e-6)
        assert np.allclose(_delta_reflectance(model, 1e-4)[0], 1.0, atol=2e-3)


# ----------------------------------------------------------------------------------------------------
# Sampling: pdf against eval, chi-square, Monte-Carlo albedo, reciprocity of the single-scattering core.

ROUGH_CASES = {
    "default": dict(),
    "coated metal": dict(base_color=0.6, metallic=0.5, roughness=0.35, coat_weight=0.8, coat_roughness=0.15),
    "smooth coat": dict(roughness=0.7, coat_weight=1.0, coat_roughness=0.0),
}


@pytest.mark.parametrize("name", ROUGH_CASES)
def test_sampler_matches_pdf_and_eval(name):
    """For wo at 1, 0.5 and 0.15 (and mirrored to the back side): the pdf integrates over the
    hemisphere to the fraction of samples that do not fail (below-horizon GGX reflections), smooth
    sample weights are eval / pdf at the sampled directions, and their mean plus the delta samples'
    matches the albedo integrated here (4 sigma); chi-square of the directions against the pdf over
    12 x 12 cells in (cos theta_i, phi_i) (p > 1e-3)."""
    model = Principled(**ROUGH_CASES[name]).bind(BINS3)
    n = 100_000
    for j, (mu, sign) in enumerate(((1.0, 1.0), (0.5, -1.0), (0.15, 1.0))):
        wo = _wo(mu, n)
        wo[2] *= sign
        s = model.sample(wo, _rng(10 + j).random((3, n)))
        assert np.all(np.isfinite(s.weight)) and np.all(s.weight >= 0)
        assert np.all(s.wi[2, s.pdf > 0] * sign > 0) and np.all(s.weight[:, s.pdf == 0] == 0)
        smooth = ~s.delta & (s.pdf > 0)
        front = s.wi * np.array([[1.0], [1.0], [sign]])
        assert np.allclose(s.pdf[smooth], model.pdf(wo[:, smooth], s.wi[:, smooth]), rtol=1e-9)
        ratio = model.eval(wo[:, smooth], s.wi[:, smooth]) / s.pdf[smooth]
        assert np.allclose(s.weight[:, smooth], ratio, rtol=1e-9)
        up = _wo(mu)
        pdf_mass = _hemisphere(lambda wi: model.pdf(np.repeat(up, wi.shape[1], 1), wi)[None], mu)[0]
        ok = (s.pdf > 0).mean()
        sigma = np.sqrt(ok * (1 - ok) / n)
        if not s.delta.any():
            assert abs(pdf_mass - ok) < 4 * sigma + 1e-5, (mu, pdf_mass, ok)
        smooth_weight = s.weight * ~s.delta  # the smooth lobes' part estimates the integral of eval
        mean, error = smooth_weight.mean(axis=1), smooth_weight.std(axis=1) / np.sqrt(n)
        albedo = _albedo(model, mu)
        assert np.all(np.abs(mean - albedo) < 4 * error + 1e-5), (mu, mean, albedo, error)
        # chi-square of the smooth samples' directions against the pdf over cells in (sin^2 theta, phi)
        s2_edges, p_edges = np.linspace(0.0, 1.0, 13), np.linspace(-np.pi, np.pi, 13)
        expected = _cells(lambda wi: model.pdf(np.repeat(up, wi.shape[1], 1), wi), s2_edges, p_edges)
        counts = np.histogram2d(1.0 - front[2, smooth] ** 2, np.arctan2(front[1, smooth], front[0, smooth]),
                                bins=[s2_edges, p_edges])[0]
        expected = expected / expected.sum() * counts.sum()
        keep = expected > 5
        p_value = stats.chisquare(counts[keep], expected[keep] * counts[keep].sum() / expected[keep].sum()).pvalue
        assert p_value > 1e-3, (name, mu, p_value)


def _cells(f, s2_edges, p_edges, sub=16, order=4):
    """Integrals of f(wi) over the cells of the hemisphere between ``s2_edges`` (sin^2 theta) and
    ``p_edges`` (phi): each cell split into sub x sub Gauss-Legendre panels of ``order`` nodes
    (dOmega = d(sin^2 theta) dphi / (2 cos theta))."""
    def nodes(edges):
        fine = np.concatenate([np.linspace(a, b, sub + 1)[:-1] for a, b in zip(edges[:-1], edges[1:])] + [edges[-1:]])
        return _rule(fine, order)

    s2, ws = nodes(s2_edges)
    phi, wp = nodes(p_edges)
    a, b = np.meshgrid(s2, phi, indexing="ij")
    cos = np.sqrt(1.0 - a)
    wi = np.array([np.sqrt(a) * np.cos(b), np.sqrt(a) * np.sin(b), cos]).reshape(3, -1)
    values = (f(wi) * (np.outer(ws, wp) / (2.0 * cos)).ravel()).reshape(len(s2_edges) - 1, sub * order,
                                                                        len(p_edges) - 1, sub * order)
    return values.sum(axis=(1, 3))


def test_single_scattering_core_is_reciprocal():
    """With Multiscatter off, no coat and a black base, what is left is Cycles' single-scattering lobes
    (metal and specular, constant weights m and 1 - m), whose F depends on wo.wm = wi.wm: f(wo, wi) =
    f(wi, wo) (eval / |cos_i|). The full model is not reciprocal (layer weights depend on the view
    direction, as in Cycles): checked to differ."""
    rng = _rng(3)
    wo, wi = rng.normal(size=(2, 3, 500))
    wo, wi = wo / np.sqrt((wo * wo).sum(axis=0)), wi / np.sqrt((wi * wi).sum(axis=0))
    wo[2], wi[2] = np.abs(wo[2]), np.abs(wi[2])
    core = Principled(base_color=0.0, roughness=0.4, multiscatter=False, metallic=0.3).bind(BINS1)
    assert np.allclose(core.eval(wo, wi) / wi[2], core.eval(wi, wo) / wo[2], rtol=1e-8)
    full = Principled(roughness=0.4).bind(BINS1)
    assert not np.allclose(full.eval(wo, wi) / wi[2], full.eval(wi, wo) / wo[2], rtol=1e-3)


def test_back_side_mirrors_front():
    """The model is the same from both sides: eval(wo, wi) with both z negated is unchanged, and light
    arriving from the other side of the surface is not transmitted."""
    model = Principled(roughness=0.4, coat_weight=0.5).bind(BINS3)
    rng = _rng(4)
    wo, wi = rng.normal(size=(2, 3, 200))
    wo, wi = wo / np.sqrt((wo * wo).sum(axis=0)), wi / np.sqrt((wi * wi).sum(axis=0))
    wo[2], wi[2] = np.abs(wo[2]), np.abs(wi[2])
    flip = np.array([[1.0], [1.0], [-1.0]])
    assert np.allclose(model.eval(wo, wi), model.eval(wo * flip, wi * flip), rtol=1e-12)
    assert np.all(model.eval(wo, wi * flip) == 0) and np.all(model.pdf(wo, wi * flip) == 0)


# ----------------------------------------------------------------------------------------------------
# Settings.


@pytest.mark.parametrize("setting, value, message", [
    ("roughness", 1.5, "roughness must lie in"), ("metallic", -0.1, "metallic must be"),
    ("ior", 0.9, "ior must be >= 1"), ("coat_ior", 0.5, "coat_ior must be >= 1"),
    ("coat_weight", 2.0, "coat_weight must lie in"), ("specular_ior_level", -1.0, "specular_ior_level must be"),
    ("coat_roughness", float("nan"), "coat_roughness must be"), ("specular_tint", -1.0, "specular_tint must be"),
])
def test_bad_settings_raise_naming_them(setting, value, message):
    with pytest.raises(ValueError, match=message):
        Principled(**{setting: value})


def test_base_color_above_one_raises_at_bind():
    with pytest.raises(ValueError, match="base_color must lie in"):
        Principled(base_color=1.2).bind(BINS1)


def test_lobes_and_effects():
    assert Principled().bind(BINS1).effects == ("glossy reflection", "diffuse reflection")
    assert Principled(roughness=0.0).bind(BINS1).effects == ("specular reflection", "diffuse reflection")
    metal = Principled(metallic=1.0).bind(BINS1)
    assert metal.effects == ("glossy reflection",) and not metal.smooth_transmits and metal.has_smooth


# ----------------------------------------------------------------------------------------------------
# Through the integrator.


@pytest.mark.parametrize("mu", [1.0, 0.3])
def test_furnace_plane_reads_the_directional_albedo(mu):
    """A Principled plane (Blender's default material: base 0.8, roughness 0.5) in a uniform background
    L = 1, seen by a fibre at cos theta = mu, reads albedo(mu) L (the integral of eval over wi, here),
    within 4 standard errors: the integrator's light sampling, BSDF sampling and MIS over the layers.

    Derivation: the 4 km plane fills the fibre's 1 mrad view from 1 m; each of its points sees the
    background over its upper hemisphere (to 1e-6 sr), so the radiance it returns towards wo is the
    integral of f cos_i L dwi = albedo(mu) L. Face-on the default material returns 0.808 (not the base's
    0.8: the layer adds its ~0.046 and takes it from the base), at mu = 0.3 0.82.
    """
    band = Band(500.0, 600.0, 1)
    bsdf = et.Principled()
    scene = et.Scene(background=1.0)
    scene.add(et.Rectangle(4000.0, 4000.0), et.Material(bsdf=bsdf))
    theta = np.arccos(mu)
    position = (np.sin(theta), 0.0, mu)
    fibre = et.Fibre(1e-5, 1e-3, transform=et.look_at(position, (0.0, 0.0, 0.0)))
    reading = et.observe(scene, fibre, 4000, band=band, seed=7)
    value, error = reading.radiance_W_m2_sr / 100.0, reading.radiance_error_W_m2_sr / 100.0
    expected = _albedo(bsdf.bind(Binning(band)), mu)[0]
    assert abs(value - expected) < 4.0 * error and error < 3e-3, (value, error, expected)


def test_a_rough_diffuse_base_is_the_oren_nayar_of_the_base_colour():
    """Principled of IOR 1 (no specular layer: eta = 1), metallic 0 and no coat is its diffuse base alone: with
    diffuse_roughness sigma it evaluates (and samples) exactly as OrenNayar(base colour, sigma), and with
    0 as the Lambertian of the base colour; a per-vertex base colour (a texture's) gives each vertex's
    Oren-Nayar."""
    binning = Binning(et.Band(400.0, 700.0, 3))
    colour = et.TabulatedSpectrum([400.0, 700.0], [0.2, 0.9])
    rng = np.random.default_rng(5)
    wo, wi = rng.normal(size=(2, 3, 500))
    wo, wi = wo / np.linalg.norm(wo, axis=0), wi / np.linalg.norm(wi, axis=0)
    for sigma, power in ((0.6, 1), (1.0, 2)):
        rough = et.Principled(colour, ior=1.0, diffuse_roughness=sigma, albedo_power=power).bind(binning)
        alone = et.OrenNayar(colour, sigma, albedo_power=power).bind(binning)
        np.testing.assert_allclose(rough.eval(wo, wi), alone.eval(wo, wi), rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(rough.pdf(wo, wi), alone.pdf(wo, wi), rtol=1e-12, atol=1e-300)
        u = rng.random((3, 500))
        np.testing.assert_allclose(rough.sample(wo, u).weight, alone.sample(wo, u).weight, rtol=1e-12)
    smooth = et.Principled(colour, ior=1.0).bind(binning)
    np.testing.assert_allclose(smooth.eval(wo, wi), et.Lambertian(colour).bind(binning).eval(wo, wi), rtol=1e-12)
    rho = rng.random((3, 500))
    textured = et.Principled(colour, ior=1.0, diffuse_roughness=0.6).bind(binning).with_base_color(rho)
    for i in (0, 7, 499):
        one = et.OrenNayar(et.ConstantSpectrum(1.0), 0.6).bind(binning).with_base_color(rho[:, i:i + 1])
        np.testing.assert_allclose(textured.eval(wo, wi)[:, i], one.eval(wo[:, i:i + 1], wi[:, i:i + 1])[:, 0],
                                   rtol=1e-12)
