"""Validation of the scattering models of etendue.engine.surfaces and the Fresnel and GGX functions they use.

Conventions (those of engine/surfaces): directions are local (3, k) unit vectors about the surface's
geometric normal +z, pointing away from the surface; ``wo`` towards the observer, ``wi`` towards the
light. ``eval(wo, wi)`` is f |cos theta_i| (bins, k), ``pdf(wo, wi)`` (k,) the solid-angle density of
the smooth lobes, ``sample(wo, u)`` a ScatterSample(wi, weight, pdf, delta).

Method, as in test_sampling.py: fixed Philox seeds (so every p-value and every Monte-Carlo estimate
is deterministic), 2e5 samples per distribution test, p-value threshold 1e-3, directions in
``s = sin^2(theta/2)`` (about +z, so the horizon is the line s = 1/2) and azimuth ``phi``, solid angle
dOmega = 2 ds dphi. Integrals of pdfs and of eval over the sphere are deterministic: Gauss-Legendre
(order 6) on a grid graded towards the lobes' specular directions and the horizon, refined adaptively
(each panel split in four until the split changes no component by more than 4e-9). The pdfs of rough
dielectrics have creases and jumps along curves no grid line follows (the images of the critical angle
and of horizontal microfacets), so the refinement, not the grid, carries the accuracy there: against
order 8 refined to 1e-11 no total of any case moved by more than 8e-6; the tests allow 3e-5
(test_sphere_quadrature_converges re-checks the hardest case at a 10x tighter tolerance).

Monte-Carlo comparisons use |estimate - exact| <= 4 standard errors (plus the quadrature allowance);
where the estimator has zero variance they are exact to rounding (1e-12 relative in the furnace
tests, 1e-9 absolute against a quadrature).
"""

import functools
import math
from dataclasses import dataclass

import numpy as np
import pytest
from scipy import stats

from etendue import engine as et
from etendue.engine.media.phase import PhaseModel
from etendue.engine.surfaces import fresnel
from etendue.engine.surfaces.base import BoundModel
from etendue.engine.surfaces.microfacet import GGX
from etendue.engine.spectral.spectrum import Band, Binning, ConstantSpectrum, TabulatedSpectrum

M = 200_000
P_MIN = 1e-3
QUAD_TOL = 4e-9  # per panel, absolute, on every integrated component
QUAD_ALLOWANCE = 3e-5  # absolute accuracy allowed to the adaptive sphere integrals (measured <= 8e-6)

BAND1 = Band(500.0, 600.0, 1)
BAND3 = Band(400.0, 700.0, 3)


_one_bin = Binning(BAND1)
_three_bins = Binning(BAND3)


# A gold-like metal whose complex index varies across the three bins (bin averages are what binds).
METAL_N = TabulatedSpectrum([400.0, 550.0, 700.0], [1.5, 0.6, 0.2])
METAL_K = TabulatedSpectrum([400.0, 550.0, 700.0], [1.9, 2.4, 4.0])
ALPHAS = (0.05, 0.3, 0.8)
TINT_R = TabulatedSpectrum([400.0, 550.0, 700.0], [0.9, 0.5, 0.7])
TINT_T = TabulatedSpectrum([400.0, 550.0, 700.0], [0.3, 0.8, 0.6])


def _rng(key):
    return np.random.Generator(np.random.Philox(key=key))


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _norm(v):
    return np.sqrt(_dot(v, v))


def _unit(v):
    return v / _norm(v)


def _random_directions(rng, k):
    """Directions (3, k) uniform on the sphere."""
    return _unit(rng.normal(size=(3, k)))


def _direction(s, phi):
    """Unit directions (3, ...) at ``s = sin^2(theta/2)`` and azimuth ``phi`` about +z."""
    s, phi = np.broadcast_arrays(s, phi)
    sin_theta = 2.0 * np.sqrt(s * (1.0 - s))
    return np.stack((sin_theta * np.cos(phi), sin_theta * np.sin(phi), 1.0 - 2.0 * s), axis=0)


def _s_phi(w):
    """``s = |w - z|^2 / 4`` (no cancellation near +z) and ``phi`` in [-pi, pi] of directions (3, k)."""
    return 0.25 * (w[0] ** 2 + w[1] ** 2 + (1.0 - w[2]) ** 2), np.arctan2(w[1], w[0])


def _wo(degrees, side=1.0, azimuth=np.pi):
    """wo (3, 1) at ``degrees`` from the normal on ``side`` (+1 front, -1 back); azimuth pi puts the
    specular reflection and the refraction at phi = 0."""
    theta = math.radians(degrees)
    return np.array([[math.sin(theta) * math.cos(azimuth)], [math.sin(theta) * math.sin(azimuth)],
                     [side * math.cos(theta)]])


# ----------------------------------------------------------------------------------------------------
# Deterministic integration over the sphere.

_GL = np.polynomial.legendre.leggauss(6)


def _graded_edges(lo, hi, centres, h0, h_max, ratio=1.6):
    """Panel edges on [lo, hi]: uniform at most ``h_max`` apart, and geometrically finer (first width
    ``h0``, growing by ``ratio``) on both sides of each of ``centres``, which are edges themselves."""
    points = [lo, hi, *np.linspace(lo, hi, int(math.ceil((hi - lo) / h_max)) + 1)]
    for c in centres:
        for step_sign in (1.0, -1.0):
            x, h = c, h0
            while lo <= x <= hi:
                points.append(x)
                x += step_sign * h
                h = min(h * ratio, h_max)
    edges = np.unique(np.clip(points, lo, hi))
    return edges[np.r_[True, np.diff(edges) > 1e-13 * (hi - lo)]]


def _rule(f, s0, s1, p0, p1):
    """Tensor Gauss-Legendre integrals (c, n) of f(w) dOmega over the (s, phi) rectangles."""
    x, w = _GL
    hs, cs = 0.5 * (s1 - s0), 0.5 * (s1 + s0)
    hp, cp = 0.5 * (p1 - p0), 0.5 * (p1 + p0)
    s = cs[:, None] + hs[:, None] * x  # (n, order) nodes
    phi = cp[:, None] + hp[:, None] * x
    sin_theta = 2.0 * np.sqrt(s * (1.0 - s))
    w3 = np.empty((3, s0.size, x.size, x.size))
    np.multiply(sin_theta[:, :, None], np.cos(phi)[:, None, :], out=w3[0])
    np.multiply(sin_theta[:, :, None], np.sin(phi)[:, None, :], out=w3[1])
    w3[2] = (1.0 - 2.0 * s)[:, :, None]
    values = np.asarray(f(w3.reshape(3, -1)))
    values = values.reshape(values.shape[0], s0.size, x.size, x.size)
    return 2.0 * hs * hp * np.einsum("cnij,i,j->cn", values, w, w)


def _rules(f, rects, chunk=12_000):
    parts = [_rule(f, *(r[i:i + chunk] for r in rects)) for i in range(0, rects[0].size, chunk)]
    return np.concatenate(parts, axis=1)


@dataclass
class _Integrals:
    panels: np.ndarray  # (c, ns, nphi) integral over each panel of the initial grid
    error: np.ndarray  # (c,) sum over accepted panels of |refined - unrefined|
    unresolved: int  # panels still above the tolerance when the refinement budget ran out

    @property
    def total(self):
        return self.panels.sum(axis=(1, 2))


def _sphere_integrals(f, s_edges, phi_edges, tol=None, max_panels=2_000_000):
    tol = QUAD_TOL if tol is None else tol
    """Adaptive integrals of ``f(w)`` (c, k) over the panels of the grid ``s_edges x phi_edges``."""
    s0, p0 = np.meshgrid(s_edges[:-1], phi_edges[:-1], indexing="ij")
    s1, p1 = np.meshgrid(s_edges[1:], phi_edges[1:], indexing="ij")
    rects = [a.ravel() for a in (s0, s1, p0, p1)]
    owner = np.arange(rects[0].size)
    coarse = _rules(f, rects)
    panels = np.zeros((coarse.shape[0], owner.size))
    error = np.zeros(coarse.shape[0])
    unresolved = 0
    while owner.size:
        a0, a1, b0, b1 = rects
        am, bm = 0.5 * (a0 + a1), 0.5 * (b0 + b1)
        children = [np.stack(c, axis=1).ravel() for c in
                    ((a0, a0, am, am), (am, am, a1, a1), (b0, bm, b0, bm), (bm, b1, bm, b1))]
        fine = _rules(f, children)
        refined = fine.reshape(fine.shape[0], -1, 4).sum(axis=2)
        change = np.abs(refined - coarse)
        done = np.all(change <= tol, axis=0)
        if 4 * np.count_nonzero(~done) * 4 > max_panels:  # budget exhausted: accept and report
            unresolved = int(np.count_nonzero(~done))
            done[:] = True
        for c in range(panels.shape[0]):
            np.add.at(panels[c], owner[done], refined[c, done])
        error += change[:, done].sum(axis=1)
        again = np.repeat(~done, 4)
        rects = [c[again] for c in children]
        coarse = fine[:, again]
        owner = np.repeat(owner, 4)[again]
    return _Integrals(panels.reshape(-1, s_edges.size - 1, phi_edges.size - 1), error, unresolved)


def _panel_counts(w, s_edges, phi_edges):
    """Counts (ns, nphi) of directions (3, k) in the panels of the grid."""
    s, phi = _s_phi(w)
    i = np.clip(np.searchsorted(s_edges, s, side="right") - 1, 0, s_edges.size - 2)
    j = np.clip(np.searchsorted(phi_edges, phi, side="right") - 1, 0, phi_edges.size - 2)
    return np.bincount(i * (phi_edges.size - 1) + j, minlength=(s_edges.size - 1) * (phi_edges.size - 1)).reshape(
        s_edges.size - 1, phi_edges.size - 1)


def _quantile_groups(marginal, n):
    """Start indices of about ``n`` consecutive groups of roughly equal mass of a marginal."""
    cdf = np.cumsum(marginal) / marginal.sum()
    starts = np.searchsorted(cdf, np.arange(1, n) / n, side="right") + 1
    return np.unique(np.r_[0, starts[starts < marginal.size]])


def _chi_square_p(probability, counts, s_edges, n_s=10, n_phi=12, pool_below=5.0):
    """p-value of panel ``counts`` against panel ``probability`` masses (both (ns, nphi)).

    Cells: in each hemisphere, groups of panels by the quantiles of that hemisphere's s and phi
    marginals (so narrow lobes get several cells); cells expecting fewer than ``pool_below`` samples
    are pooled into one cell.
    """
    total = counts.sum()
    scale = total / probability.sum()
    expected, observed = [], []
    for rows in (s_edges[1:] <= 0.5, s_edges[:-1] >= 0.5):
        p, c = probability[rows], counts[rows]
        if p.sum() == 0.0:
            expected.append(0.0)
            observed.append(c.sum())
            continue
        r, q = _quantile_groups(p.sum(axis=1), n_s), _quantile_groups(p.sum(axis=0), n_phi)
        expected.extend((np.add.reduceat(np.add.reduceat(p, r, axis=0), q, axis=1) * scale).ravel())
        observed.extend(np.add.reduceat(np.add.reduceat(c, r, axis=0), q, axis=1).ravel())
    expected, observed = np.array(expected), np.array(observed, dtype=np.float64)
    small = expected < pool_below
    expected = np.r_[expected[~small], expected[small].sum()]
    observed = np.r_[observed[~small], observed[small].sum()]
    if expected[-1] == 0.0:
        assert observed[-1] == 0, f"{observed[-1]} samples where the pdf integrates to 0"
        expected, observed = expected[:-1], observed[:-1]
    assert expected.size >= 20, "too few cells for a meaningful test"
    return stats.chisquare(observed, expected * (observed.sum() / expected.sum())).pvalue


# ----------------------------------------------------------------------------------------------------
# The models with smooth lobes, and the incidences at which they are tested.


@dataclass(frozen=True)
class _Spec:
    make: object  # () -> BSDF
    bins_of: object
    alpha: float = 1.0  # lobe width, for the grading of the quadrature grid
    n_front: float = 1.0  # refractive index on the +z side (for the n^2 rule)
    n_back: float = 1.0
    refracts: bool = False  # a transmission lobe about Snell's direction

    def n_of(self, z):
        return np.where(z < 0, self.n_back, self.n_front)


def _conductor(alpha, bins_of):
    return _Spec(lambda: et.Conductor(METAL_N, METAL_K, alpha=alpha), bins_of, alpha)


def _dielectric(alpha, ior, outside):
    return _Spec(lambda: et.Dielectric(ior, outside_ior=outside, alpha=alpha), _one_bin, alpha, outside, ior, True)


SMOOTH = {
    "lambertian": _Spec(lambda: et.Lambertian(0.7), _one_bin),
    "thin-lambertian": _Spec(lambda: et.ThinLambertian(0.3, 0.5), _one_bin),
    "oren-nayar": _Spec(lambda: et.OrenNayar(TINT_T, 0.7), _three_bins),
    "oren-nayar-4.5": _Spec(lambda: et.OrenNayar(0.6, 1.0, albedo_power=2), _one_bin),
    **{f"conductor-a{a}": _conductor(a, _three_bins if a == 0.3 else _one_bin) for a in ALPHAS},
    **{f"dielectric-1.5-a{a}": _dielectric(a, 1.5, 1.0) for a in ALPHAS},
    **{f"dielectric-1/1.5-a{a}": _dielectric(a, 1.0, 1.5) for a in ALPHAS},
    # Reflection and transmission tinted differently in each of three bins (Cycles' Glass colour, its
    # Principled transmission's sqrt(base colour)): every lobe test holds bin by bin.
    "dielectric-1.5-tinted-a0.3": _Spec(lambda: et.Dielectric(1.5, alpha=0.3, reflection_tint=TINT_R,
                                                              transmission_tint=TINT_T), _three_bins, 0.3, 1.0, 1.5,
                                        True),
    # Cycles' Refraction BSDF: refraction alone, without Fresnel (reflect nothing, refract through every
    # visible microfacet that lets the ray through).
    "dielectric-1.5-refraction-a0.3": _Spec(lambda: et.Dielectric(1.5, alpha=0.3, transmission_tint=TINT_T,
                                                                  reflects=False), _three_bins, 0.3, 1.0, 1.5, True),
    "mix-lambertian-conductor": _Spec(
        lambda: et.Mix([et.Lambertian(0.5), et.Conductor(METAL_N, METAL_K, alpha=0.3)], [0.4, 0.6]),
        _three_bins, 0.3),
    # A component that reads the choice's uniform (the dielectric's reflect-or-refract): the Mix hands it
    # the remapped uniform, (u0 - the cdf below) / its choice.
    "mix-lambertian-dielectric": _Spec(lambda: et.Mix([et.Lambertian(0.5), et.Dielectric(1.5, alpha=0.3)], [0.4, 0.6]),
                                       _one_bin, 0.3, 1.0, 1.5, True),
    "mix-lambertian-transparent": _Spec(
        lambda: et.Mix([et.Lambertian(0.6), et.Transparent(0.9)], [0.3, 0.7]), _one_bin),
}
ANGLES = (0, 45, 80, 89)


def _cases():
    cases = []
    for name, spec in SMOOTH.items():
        if name.startswith("dielectric-1.5"):
            sides = [(deg, side) for side in (1, -1) for deg in ANGLES]
        elif name.startswith("dielectric-1/1.5"):  # the dense side in front
            sides = [(deg, 1) for deg in ANGLES]
        else:  # reflection models are the same from both sides: the back once
            sides = [(deg, 1) for deg in ANGLES] + [(45, -1)]
        cases += [(name, deg, side) for deg, side in sides]
    return cases


CASES = _cases()
CASE_IDS = [f"{name}-{deg}deg-{'front' if side > 0 else 'back'}" for name, deg, side in CASES]


@dataclass
class _Run:
    """Everything the per-incidence tests need from one model at one wo (samples are summarised)."""

    spec: _Spec
    wo: np.ndarray
    bins: int
    integrals: _Integrals  # components: pdf, eval per bin, eval[0] * (n_i / n_o)^2
    s_edges: np.ndarray
    counts: np.ndarray  # (ns, nphi) smooth samples with pdf > 0 per panel
    smooth_ok: int  # smooth samples with pdf > 0
    delta: int
    bad_failures: int  # smooth samples with pdf 0 but a non-zero weight
    nonfinite: int
    albedo: np.ndarray  # (bins,) mean of weight over smooth samples (0 for the others)
    albedo_se: np.ndarray
    energy: float  # mean of weight[0] (n_i / n_o)^2 over smooth samples
    energy_se: float


@functools.lru_cache(maxsize=None)
def _run(name, degrees, side):
    spec = SMOOTH[name]
    model = spec.make().bind(spec.bins_of)
    wo = _wo(degrees, side)
    key = CASES.index((name, degrees, side)) + 1000
    sample = model.sample(np.repeat(wo, M, axis=1), _rng(key).random((3, M)))
    smooth = ~sample.delta
    ok = smooth & (sample.pdf > 0)
    n_ratio2 = (spec.n_of(sample.wi[2]) / spec.n_of(wo[2])) ** 2
    weight = np.where(smooth, sample.weight, 0.0)
    energy = weight[0] * n_ratio2

    z = wo[2, 0]
    centres = [(1.0 - z) / 2.0, 0.5]  # specular reflection (same z as wo), horizon
    if spec.refracts:
        n_here, n_there = (spec.n_front, spec.n_back) if z > 0 else (spec.n_back, spec.n_front)
        sin2_t = (1.0 - z * z) * (n_here / n_there) ** 2
        if sin2_t < 1.0:
            centres.append((1.0 + math.copysign(math.sqrt(1.0 - sin2_t), z)) / 2.0)
    s_edges = _graded_edges(0.0, 1.0, centres, 0.05 * spec.alpha**2, 1.0 / 32.0)
    phi_edges = _graded_edges(-np.pi, np.pi, [0.0], 0.05 * spec.alpha, 2.0 * np.pi / 16.0)

    def integrand(w):
        wo_k = np.broadcast_to(wo, w.shape)
        value = model.eval(wo_k, w)
        ratio2 = (spec.n_of(w[2]) / spec.n_of(wo[2])) ** 2
        return np.concatenate((model.pdf(wo_k, w)[None], value, (value[0] * ratio2)[None]))

    integrals = _sphere_integrals(integrand, s_edges, phi_edges)
    return _Run(
        spec=spec, wo=wo, bins=model.bins, integrals=integrals, s_edges=s_edges,
        counts=_panel_counts(sample.wi[:, ok], s_edges, phi_edges),
        smooth_ok=int(ok.sum()), delta=int(sample.delta.sum()),
        bad_failures=int(np.count_nonzero(smooth & (sample.pdf == 0) & np.any(sample.weight != 0, axis=0))),
        nonfinite=int(np.count_nonzero(~np.isfinite(sample.weight)) + np.count_nonzero(~np.isfinite(sample.pdf))),
        albedo=weight.mean(axis=1), albedo_se=weight.std(axis=1) / math.sqrt(M),
        energy=float(energy.mean()), energy_se=float(energy.std() / math.sqrt(M)),
    )


def _closed_form_integral(name, degrees, side):
    """The exact integral of the pdf over the sphere where one is known (None elsewhere).

    * Lambertian, ThinLambertian: 1; Mix with a delta: the smooth component's choice probability.
    * GGX at normal incidence (wo = +-z) reflecting on a facet of tilt theta_m: the reflection leaves
      at 2 theta_m from the normal, through the surface exactly when theta_m > 45 deg. The visible
      normals at normal incidence have the density D cos(theta_m), whose mass beyond theta_m is
      alpha^2 / (alpha^2 + tan^2 theta_m) (alpha^2 / (alpha^2 + 1) beyond 45 deg), so the
      pdf of a rough conductor integrates to 1 - alpha^2 / (1 + alpha^2) = 1 / (1 + alpha^2). The same
      holds for a dielectric seen from the dense side when its critical angle (asin(1/1.5) = 41.8 deg)
      is below 45 deg: every facet steeper than 41.8 deg reflects totally, those beyond 45 deg through
      the surface, and a refraction through a facet below 41.8 deg, deviated by theta_t - theta_m
      < 90 deg, always leaves on the far side. A Mix integrates to the choice-weighted sum.
    """
    spec = SMOOTH[name]
    if name in ("lambertian", "thin-lambertian") or name.startswith("oren-nayar"):
        return 1.0
    if name == "mix-lambertian-transparent":
        return 0.3
    if degrees != 0:
        return None
    if name.startswith("conductor"):
        return 1.0 / (1.0 + spec.alpha**2)
    if name == "mix-lambertian-conductor":
        return 0.4 + 0.6 / (1.0 + 0.09)
    if name == "mix-lambertian-dielectric":  # the dielectric's share as below, from the dense side only
        return 0.4 + 0.6 / (1.0 + 0.09) if side < 0 else None
    dense_side = spec.n_of(np.array(float(side))) > spec.n_of(np.array(-float(side)))
    if spec.refracts and dense_side and "refraction" not in name:  # refraction alone loses the reflected mass
        return 1.0 / (1.0 + spec.alpha**2)
    return None


@pytest.mark.parametrize("case", CASES, ids=CASE_IDS)
def test_pdf_integrates_to_one_minus_failures(case):
    """The smooth pdf integrates over the sphere to the measured fraction of smooth samples with pdf > 0.

    That fraction is 1 minus the failures (a microfacet reflection below the horizon or a refraction
    back to wo's side; total internal reflection picks reflection, R = 1) and, for a Mix with a delta
    component, the smooth component's choice probability. The quadrature (allowance 3e-5, estimated
    error < 1e-5) must agree with the binomial estimate within 4 standard errors; where the integral is
    known in closed form (see _closed_form_integral) the quadrature must match it to 1e-6. Failed
    samples must have weight exactly 0, and no weight or pdf may be NaN/inf.
    """
    run = _run(*case)
    assert run.nonfinite == 0
    assert run.bad_failures == 0, "samples with pdf 0 but a non-zero weight"
    assert run.integrals.unresolved == 0
    integral, quad_error = run.integrals.total[0], run.integrals.error[0]
    assert quad_error < 1e-5
    q = run.smooth_ok / M
    se = math.sqrt(q * (1.0 - q) / M)
    assert abs(integral - q) <= 4.0 * se + QUAD_ALLOWANCE, (integral, q, se, quad_error)
    exact = _closed_form_integral(*case)
    if exact is not None:
        assert integral == pytest.approx(exact, abs=1e-6)


@pytest.mark.parametrize("case", CASES, ids=CASE_IDS)
def test_samples_follow_pdf(case):
    """Chi-square (p > 1e-3) of the 2e5 sampled directions (smooth, pdf > 0) against the pdf over the sphere.

    Cells are grouped from the quadrature panels by the quantiles of each hemisphere's s and phi
    marginals, so the reflection and transmission lobes are both resolved whatever their widths;
    cells expecting fewer than 5 samples are pooled. Fails on a sampling routine whose density is
    not the pdf it reports (a wrong Jacobian, a wrong Fresnel split, a wrong side).
    """
    run = _run(*case)
    assert _chi_square_p(run.integrals.panels[0], run.counts, run.s_edges) > P_MIN


@pytest.mark.parametrize("case", CASES, ids=CASE_IDS)
def test_albedo_matches_quadrature(case):
    """The mean sample weight (directional albedo, per bin) equals the quadrature of eval over the sphere.

    Within 4 standard errors of the mean plus the quadrature allowance 3e-5; where the weight is
    constant (Lambertian: rho) the standard error is 0. The quadrature is asserted converged: its
    estimated error is below 1e-5 and no panel was left unrefined. Also the same with the n^2 factor
    of refraction removed (weight (n_i / n_o)^2 against eval (n_i / n_o)^2), the energy balance.
    """
    run = _run(*case)
    integrals, error = run.integrals.total, run.integrals.error
    assert run.integrals.unresolved == 0 and np.all(error[1:] < 1e-5), error
    # zero variance (a constant weight): the smooth lobes' quadrature is then exact to rounding
    tolerance = 4.0 * run.albedo_se + np.where(run.albedo_se > 0, QUAD_ALLOWANCE, 1e-9)
    assert np.all(np.abs(run.albedo - integrals[1:run.bins + 1]) <= tolerance), (run.albedo, integrals)
    assert abs(run.energy - integrals[-1]) <= 4.0 * run.energy_se + QUAD_ALLOWANCE


def test_sphere_quadrature_converges():
    """The adaptive sphere integrals (pdf and eval) of the hardest case move by less than the allowance
    (3e-5) when the refinement tolerance is made 10x tighter: the quadrature the other tests rely on
    has converged. Case: a wide rough dielectric at 80 deg from the thin side (the largest change
    measured against an order-8, 1e-11 reference: 7e-6).
    """
    run = _run("dielectric-1.5-a0.8", 80, 1)
    model = run.spec.make().bind(run.spec.bins_of)

    def integrand(w):
        wo = np.broadcast_to(run.wo, w.shape)
        return np.concatenate((model.pdf(wo, w)[None], model.eval(wo, w)))

    phi_edges = _graded_edges(-np.pi, np.pi, [0.0], 0.05 * run.spec.alpha, 2.0 * np.pi / 16.0)
    tight = _sphere_integrals(integrand, run.s_edges, phi_edges, tol=QUAD_TOL / 10)
    assert tight.unresolved == 0
    np.testing.assert_allclose(tight.total, run.integrals.total[:-1], rtol=0, atol=QUAD_ALLOWANCE)


def _energy(name, degrees, side):
    return _run(name, degrees, side).integrals.total[-1]


def test_rough_dielectric_loses_energy_single_scattering():
    """Single-scattering GGX loses the light that would scatter between facets more than once.

    R + T with the n^2 factor removed (the quadrature of eval (n_i / n_o)^2, whose Monte-Carlo
    agreement test_albedo_matches_quadrature checks) for a rough interface of ior 1.5:

    * from the thin side at normal incidence: within 1e-3 of 1 at alpha = 0.05 (measured loss 2.8e-4:
      masking and the rare reflections of facets beyond 45 deg, weight alpha^2 / (1 + alpha^2) times
      F ~ 0.05); below 1 but above 0.8 at alpha = 0.8 (measured 0.926 at 0 deg, 0.856 at 45 deg);
    * from the dense side at normal incidence, facets steeper than 45 deg reflect totally out of the
      surface (see _closed_form_integral), so R + T < 1 / (1 + alpha^2): within 1e-3 of 0.99751 at
      alpha = 0.05 (measured 0.99735) and between 0.5 and 1 / 1.64 = 0.6098 at alpha = 0.8 (measured
      0.534);
    * the loss grows with alpha from both sides.
    """
    front = [_energy(f"dielectric-1.5-a{a}", 0, 1) for a in ALPHAS]
    back = [_energy(f"dielectric-1.5-a{a}", 0, -1) for a in ALPHAS]
    assert 1.0 - 1e-3 < front[0] < 1.0
    assert 0.8 < front[2] < 1.0 and 0.8 < _energy("dielectric-1.5-a0.8", 45, 1) < 1.0
    assert abs(back[0] - 1.0 / (1.0 + 0.05**2)) < 1e-3 and back[0] < 1.0 / (1.0 + 0.05**2)
    assert 0.5 < back[2] < 1.0 / (1.0 + 0.8**2)
    assert front[0] > front[1] > front[2] and back[0] > back[1] > back[2]
    # Index-matched geometry: ior 1/1.5 seen from its dense front is ior 1.5 seen from its back.
    for a in ALPHAS:
        mirrored = _energy(f"dielectric-1.5-a{a}", 0, -1)
        assert _energy(f"dielectric-1/1.5-a{a}", 0, 1) == pytest.approx(mirrored, abs=1e-6)


# ----------------------------------------------------------------------------------------------------
# Consistency of sample, eval and pdf; reciprocity.


@pytest.mark.parametrize("name", SMOOTH)
def test_sample_weight_is_eval_over_pdf(name):
    """For smooth samples with pdf > 0, weight == eval(wo, wi) / pdf(wo, wi) and pdf == pdf(wo, wi) (1e-9 relative).

    Over 2e4 wo uniform on the sphere (both sides). Valid away from wo exactly on the horizon (where
    the model returns weight 0). Smooth samples with pdf 0 have weight exactly 0; delta samples of a
    Mix carry the delta's value over its choice probability. Fails if sample() and eval()/pdf()
    disagree about a lobe's value or density (MIS would then be biased).
    """
    spec = SMOOTH[name]
    model = spec.make().bind(spec.bins_of)
    rng = _rng(list(SMOOTH).index(name) + 2000)
    k = 20_000
    wo = _random_directions(rng, k)
    s = model.sample(wo, rng.random((3, k)))
    assert s.wi.shape == (3, k) and s.weight.shape == (model.bins, k) and s.pdf.shape == (k,) and s.delta.shape == (k,)
    np.testing.assert_allclose(_norm(s.wi), 1.0, atol=1e-12)
    good = ~s.delta & (s.pdf > 0)
    assert good.mean() > 0.25
    value, pdf = model.eval(wo[:, good], s.wi[:, good]), model.pdf(wo[:, good], s.wi[:, good])
    assert np.all(value > 0) and np.all(pdf > 0)
    np.testing.assert_allclose(s.weight[:, good], value / pdf, rtol=1e-9, atol=0)
    np.testing.assert_allclose(s.pdf[good], pdf, rtol=1e-9, atol=0)
    np.testing.assert_array_equal(s.weight[:, ~s.delta & (s.pdf == 0)], 0.0)
    if name == "mix-lambertian-transparent":
        assert s.delta.any()
        np.testing.assert_allclose(s.weight[:, s.delta], 0.9 * 0.7 / 0.7, rtol=1e-14)
        np.testing.assert_allclose(s.pdf[s.delta], 0.7, rtol=1e-14)
        np.testing.assert_array_equal(s.wi[:, s.delta], -wo[:, s.delta])


def _thin_side_cosine(wo, wi, n_o, n_i):
    """|cos| between the generalised half vector n_o wo + n_i wi and the direction on the thin side."""
    h = _unit(n_o * wo + n_i * wi)
    return np.where(n_o < n_i, np.abs(_dot(wo, h)), np.abs(_dot(wi, h)))


@pytest.mark.parametrize("name", SMOOTH)
def test_generalised_reciprocity(name):
    """f(wo, wi) / n_o^2 == f(wi, wo) / n_i^2 with f = eval / |cos theta_i|, for 1e5 random pairs.

    n_o, n_i are the indices on the sides of wo and wi (equal for reflection: plain reciprocity).
    Relative tolerance 1e-10, and f vanishes for exactly the same pairs both ways. Validity for a
    refraction: the dense side's Fresnel term needs cos_t = sqrt(1 - n^2 sin^2), which loses digits as
    eps / cos_t^2 near the facet's critical angle (cos_t is the thin side's cosine to the half vector);
    the tolerance there is 1e-14 / cos_t^2 (measured: 3e-16 / cos_t^2), which exceeds 1e-10 for the
    ~2e-4 of pairs with cos_t < 1e-2. Fails on a missing or inverted (n_o / n_i)^2 or a Jacobian
    that is not symmetric.
    """
    spec = SMOOTH[name]
    model = spec.make().bind(spec.bins_of)
    rng = _rng(list(SMOOTH).index(name) + 3000)
    k = 100_000
    wo, wi = _random_directions(rng, k), _random_directions(rng, k)
    n_o, n_i = spec.n_of(wo[2]), spec.n_of(wi[2])
    forward = model.eval(wo, wi) / np.abs(wi[2]) / n_o**2
    backward = model.eval(wi, wo) / np.abs(wo[2]) / n_i**2
    np.testing.assert_array_equal(forward == 0, backward == 0)
    nonzero = np.any(forward != 0, axis=0)
    assert nonzero.mean() > (0.05 if "refraction" in name else 0.3)  # refraction alone: crossing pairs only
    tolerance = np.full(k, 1e-10)
    if spec.refracts:
        crossing = nonzero & (wo[2] * wi[2] < 0)
        assert crossing.mean() > 0.05  # rough transmission is exercised
        tolerance = np.where(crossing, 1e-10 + 1e-14 / _thin_side_cosine(wo, wi, n_o, n_i) ** 2, tolerance)
    relative = np.abs(forward[:, nonzero] / backward[:, nonzero] - 1.0)
    assert np.all(relative <= tolerance[nonzero]), relative.max()


# ----------------------------------------------------------------------------------------------------
# Smooth (delta) models: furnaces.


def _fresnel_from_angles(cos_i, n):
    """Unpolarised reflectance for light in index 1 meeting index ``n`` at incidence cos_i (0, 1], below
    the critical angle: r_s = -sin(ti - tt) / sin(ti + tt), r_p = tan(ti - tt) / tan(ti + tt)."""
    ti = np.arccos(cos_i)
    tt = np.arcsin(np.sin(ti) / n)
    rs = -np.sin(ti - tt) / np.sin(ti + tt)
    rp = np.tan(ti - tt) / np.tan(ti + tt)
    return 0.5 * (rs * rs + rp * rp)


def _fresnel_transmittance(cos_i, n):
    """Unpolarised power transmittance from the amplitude transmission coefficients
    t_s = 2 cos_i / (cos_i + n cos_t), t_p = 2 cos_i / (n cos_i + cos_t), T = n cos_t / cos_i t^2."""
    cos_t = np.sqrt(1.0 - (1.0 - cos_i**2) / n**2)
    ts = 2.0 * cos_i / (cos_i + n * cos_t)
    tp = 2.0 * cos_i / (n * cos_i + cos_t)
    return 0.5 * n * cos_t / cos_i * (ts * ts + tp * tp)


def _conductor_reflectance(cos_i, n, k):
    """Unpolarised reflectance of a conductor (relative index n + i k) in real arithmetic (the classic
    a^2 + b^2 form), independent of fresnel.conductor's complex arithmetic. cos_i (m,), n, k (bins, 1)."""
    sin2 = 1.0 - cos_i**2
    t0 = n * n - k * k - sin2
    a2b2 = np.sqrt(t0 * t0 + 4.0 * n * n * k * k)
    a = np.sqrt(np.maximum(0.5 * (a2b2 + t0), 0.0))
    t1, t2 = a2b2 + cos_i**2, 2.0 * a * cos_i
    rs = (t1 - t2) / (t1 + t2)
    t3, t4 = a2b2 * cos_i**2 + sin2 * sin2, t2 * sin2
    rp = rs * (t3 - t4) / (t3 + t4)
    return 0.5 * (rs + rp)


def _incidences(rng, k, extra=()):
    """wo (3, k) alternately in front and behind at angles from exactly normal to 1e-6 rad from the
    horizon (and the ``extra`` angles), random azimuths."""
    theta = np.concatenate((np.zeros(4), np.linspace(0.0, np.pi / 2 - 1e-6, k - 8 - len(extra)),
                            np.full(4, np.pi / 2 - 1e-6), extra))
    side = np.where(np.arange(theta.size) % 2 == 0, 1.0, -1.0)
    phi = rng.uniform(0.0, 2.0 * np.pi, theta.size)
    return np.stack((np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), side * np.cos(theta)))


@pytest.mark.parametrize("ior, outside", [(1.5, 1.0), (1.0, 1.5), (2.4, 1.33)])
def test_smooth_dielectric_furnace(ior, outside):
    """Smooth lossless dielectric: every sample's weight n_i^2 / n_o^2 is 1 (1e-12), from both sides at all incidences.

    The n^2 rule: seen from index n_o, the sample weights are 1 for reflection and (n_o / n_t)^2 for
    refraction, so R + T (n_o / n_t)^2 is carried with zero variance. Past the critical angle
    asin(n_t / n_o) from the dense side every sample reflects. Also: reflection is the mirror
    direction exactly, refraction obeys Snell's law n_o sin theta_o = n_t sin theta_t (1e-12) in
    the plane of incidence, the choice probability (pdf) is the Fresnel R from the angle formulas
    (1e-12), and the measured reflection fraction matches the mean of R within 4 binomial standard
    errors.
    """
    model = et.Dielectric(ior, outside_ior=outside).bind(_three_bins)
    assert not model.has_smooth and model.refracts and model.bins == 1
    rng = _rng(4000 + int(ior * 10))
    k = 100_000
    theta_c = math.asin(min(ior / outside, outside / ior))  # from the dense side
    wo = _incidences(rng, k, extra=np.repeat([theta_c - 1e-9, theta_c + 1e-9], 2))  # each on both sides
    s = model.sample(wo, rng.random((3, k)))
    assert np.all(s.delta) and np.all(np.isfinite(s.weight)) and np.all(np.isfinite(s.pdf))
    n_o = np.where(wo[2] > 0, outside, ior)
    n_i = np.where(s.wi[2] > 0, outside, ior)
    np.testing.assert_allclose(s.weight[0] * n_i**2 / n_o**2, 1.0, rtol=1e-12, atol=0)
    reflected = s.wi[2] * wo[2] > 0
    np.testing.assert_array_equal(s.wi[:, reflected], wo[:, reflected] * np.array([[-1.0], [-1.0], [1.0]]))
    t = ~reflected
    np.testing.assert_allclose(_norm(s.wi[:, t]), 1.0, atol=1e-12)
    sin_o, sin_t = np.hypot(wo[0, t], wo[1, t]), np.hypot(s.wi[0, t], s.wi[1, t])
    np.testing.assert_allclose(n_o[t] * sin_o, n_i[t] * sin_t, rtol=1e-12, atol=1e-15)
    # Tangential parts antiparallel: the refracted ray continues through the surface.
    np.testing.assert_allclose(wo[0, t] * s.wi[1, t] - wo[1, t] * s.wi[0, t], 0.0, atol=1e-15)
    assert np.all(wo[0, t] * s.wi[0, t] + wo[1, t] * s.wi[1, t] <= 0)
    # Fresnel choice probabilities from the angle formulas, below the critical angle.
    cos_o = np.abs(wo[2])
    relative_n = np.where(wo[2] > 0, ior / outside, outside / ior)
    sin2_t = (1.0 - cos_o**2) / relative_n**2
    below = (sin2_t < 1.0 - 1e-6) & (cos_o < 1.0 - 1e-9) & (cos_o > 1e-3)
    R = _fresnel_from_angles(cos_o[below], relative_n[below])
    np.testing.assert_allclose(np.where(reflected[below], s.pdf[below], 1.0 - s.pdf[below]), R, rtol=1e-12, atol=1e-15)
    total_internal = sin2_t > 1.0
    assert total_internal.sum() > 1000 and np.all(reflected[total_internal])
    np.testing.assert_array_equal(s.pdf[total_internal], 1.0)
    expected_R = np.where(total_internal, 1.0, fresnel.dielectric(wo[2], ior / outside))
    se = math.sqrt(np.sum(expected_R * (1.0 - expected_R))) / k
    assert abs(reflected.mean() - expected_R.mean()) < 4.0 * se


def test_mirror_furnace():
    """Mirror(1): every weight is exactly 1, wi is exactly the mirror direction and pdf 1 (delta), from both sides.

    Zero variance: fails on any rounding in the weight or a reflection that is not (-x, -y, z).
    """
    model = et.Mirror(1.0).bind(_three_bins)
    assert not model.has_smooth and not model.smooth_transmits
    rng = _rng(4100)
    wo = _incidences(rng, 10_000)
    s = model.sample(wo, rng.random((3, wo.shape[1])))
    np.testing.assert_array_equal(s.weight, 1.0)
    assert s.weight.shape == (3, wo.shape[1])
    np.testing.assert_array_equal(s.wi, wo * np.array([[-1.0], [-1.0], [1.0]]))
    np.testing.assert_array_equal(s.pdf, 1.0)
    assert np.all(s.delta)
    np.testing.assert_array_equal(model.eval(wo, s.wi), 0.0)
    np.testing.assert_array_equal(model.pdf(wo, s.wi), 0.0)


def test_smooth_conductor_weight_is_fresnel():
    """Smooth Conductor: the sample weight (per bin) is the bin average over wavelength of the conductor
    Fresnel reflectance at |cos theta_o|.

    Compared with the classic real-arithmetic a^2 + b^2 formula averaged over 4000 midpoints per bin
    (independent of the engine's piecewise Gauss-Legendre rule and cos table), for a metal whose
    n + i k vary within and between the three bins (a kink at 550 nm), relative to an outside index
    1.33, from both sides and at all incidences: 2e-7 relative (the cos table's linear interpolation;
    averaging n and k first would be off by 1e-2 here). wi is the mirror direction, delta, pdf 1.
    """
    bsdf = et.Conductor(METAL_N, METAL_K, outside_ior=1.33)
    model = bsdf.bind(_three_bins)
    assert model.specular and not model.has_smooth
    rng = _rng(4200)
    wo = _incidences(rng, 2000)
    s = model.sample(wo, rng.random((3, wo.shape[1])))
    expected = []
    for lo, hi in zip(BAND3.edges_nm[:-1], BAND3.edges_nm[1:]):
        wavelengths = lo + (np.arange(4000) + 0.5) * (hi - lo) / 4000
        n, k = (METAL_N(wavelengths) / 1.33)[:, None], (METAL_K(wavelengths) / 1.33)[:, None]
        expected.append(_conductor_reflectance(np.abs(wo[2])[None, :], n, k).mean(axis=0))
    expected = np.array(expected)
    assert np.ptp(expected[:, 0]) > 0.05  # the bins really differ
    np.testing.assert_allclose(s.weight, expected, rtol=2e-7, atol=0)
    np.testing.assert_array_equal(s.wi, wo * np.array([[-1.0], [-1.0], [1.0]]))
    assert np.all(s.delta) and np.all(s.pdf == 1.0)


# ----------------------------------------------------------------------------------------------------
# Fresnel in closed form.


@pytest.mark.parametrize("n, k", [(0.2, 3.0), (1.5, 0.0), (2.5, 0.5), (0.05, 5.0), (1.0, 1e-3)])
def test_conductor_normal_incidence(n, k):
    """fresnel.conductor at cos = 1 is ((n-1)^2 + k^2) / ((n+1)^2 + k^2) to 1e-14, and so is the smooth
    Conductor's sample weight at wo = +-z.

    The Conductor's indices are relative to outside_ior (here 1 and 1.2). Fails on a sign error in
    the complex index or a missing |r|^2.
    """
    exact = ((n - 1) ** 2 + k**2) / ((n + 1) ** 2 + k**2)
    value = fresnel.conductor(np.array([1.0]), np.array([[n + 1j * k]]))
    assert value.shape == (1, 1)
    assert value[0, 0] == pytest.approx(exact, rel=1e-14)
    wo = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, -1.0]])
    for outside in (1.0, 1.2):
        model = et.Conductor(n * outside, k * outside, outside_ior=outside).bind(_one_bin)
        np.testing.assert_allclose(model.sample(wo, np.full((3, 2), 0.5)).weight, exact, rtol=1e-14)


@pytest.mark.parametrize("n", [1.33, 1.5, 2.4, 1 / 1.5])
def test_dielectric_normal_incidence(n):
    """fresnel.dielectric at normal incidence is ((n-1)/(n+1))^2 to 1e-15 from both sides (cos = +-1).

    From the back the relative index is 1/n, which gives the same value.
    """
    exact = ((n - 1) / (n + 1)) ** 2
    np.testing.assert_allclose(fresnel.dielectric(np.array([1.0, -1.0]), n), exact, rtol=1e-15)


@pytest.mark.parametrize("n", [1.33, 1.5, 2.4])
def test_total_internal_reflection(n):
    """Past the critical angle asin(1/n) from the dense side, fresnel.dielectric is exactly 1; just below it, < 1.

    Dense side: cos < 0 with eta = n (light from the back) and cos > 0 with eta = 1/n. At 1e-9 rad
    below the critical angle R is below 1 (by about sqrt(2e-9) relative). Fails on a >= / > slip
    or a NaN from sqrt(negative).
    """
    theta_c = math.asin(1.0 / n)
    beyond = np.linspace(theta_c + 1e-9, np.pi / 2, 200)
    np.testing.assert_array_equal(fresnel.dielectric(-np.cos(beyond), n), 1.0)
    np.testing.assert_array_equal(fresnel.dielectric(np.cos(beyond), 1.0 / n), 1.0)
    inside = np.array([theta_c - 1e-9, theta_c - 1e-6, theta_c - 1e-3])
    for values in (fresnel.dielectric(-np.cos(inside), n), fresnel.dielectric(np.cos(inside), 1.0 / n)):
        assert np.all(values < 1.0) and np.all(np.diff(values) < 0)  # rising to 1 at the critical angle
        assert 1.0 - values[0] > 1e-5


@pytest.mark.parametrize("n", [1.33, 1.5, 2.4])
def test_brewster_angle(n):
    """At Brewster's angle atan(m) for the relative index m (n, or 1/n from the dense side) r_p vanishes,
    so R = r_s^2 / 2 (1e-13).

    There ti + tt = 90 deg, so the angle form r_s = -sin(ti - tt) / sin(ti + tt) is -sin(ti - tt).
    Fails if the p term pairs the wrong cosines with the index.
    """
    for cos_sign, eta, m in ((1.0, n, n), (-1.0, n, 1.0 / n), (1.0, 1.0 / n, 1.0 / n)):
        ti = math.atan(m)
        tt = math.asin(math.sin(ti) / m)
        assert ti + tt == pytest.approx(math.pi / 2, abs=1e-15)
        rs = -math.sin(ti - tt)
        R = fresnel.dielectric(np.array([cos_sign * math.cos(ti)]), eta)[0]
        assert R == pytest.approx(0.5 * rs * rs, rel=1e-13)


@pytest.mark.parametrize("n", [1.33, 1.5, 2.4, 1 / 1.5])
def test_dielectric_fresnel_energy_and_angle_forms(n):
    """Below the critical angle R equals the angle-form Fresnel (1e-12) and R + T = 1 (1e-14) with T from
    the transmission coefficients t_s, t_p (computed independently of R). Both sides."""
    cos_i = np.cos(np.linspace(1e-4, np.pi / 2 - 1e-4, 400))
    if n < 1:
        cos_i = cos_i[(1.0 - cos_i**2) < n * n * (1 - 1e-9)]
    for cos_sign, eta, m in ((1.0, n, n), (-1.0, 1.0 / n, n)):  # from the back with eta = 1/n: the same interface
        R = fresnel.dielectric(cos_sign * cos_i, eta)
        np.testing.assert_allclose(R, _fresnel_from_angles(cos_i, m), rtol=1e-12, atol=1e-16)
        np.testing.assert_allclose(R + _fresnel_transmittance(cos_i, m), 1.0, rtol=0, atol=1e-14)


@pytest.mark.parametrize("eta", [1.5, 2.4, 1 / 1.5, 0.9])
def test_conductor_with_k0_equals_dielectric(eta):
    """fresnel.conductor with k = 0 equals fresnel.dielectric (1e-13) at every incidence from the front,
    including past the critical angle when eta < 1 (both 1 there, to 1e-15)."""
    cos_i = np.cos(np.linspace(0.0, np.pi / 2, 301))
    conductor = fresnel.conductor(cos_i, np.array([[eta + 0j]]))[0]
    dielectric = fresnel.dielectric(cos_i, eta)
    np.testing.assert_allclose(conductor, dielectric, rtol=1e-13, atol=1e-15)
    if eta < 1:
        beyond = (1.0 - cos_i**2) > eta * eta * (1 + 1e-9)
        assert beyond.sum() > 10
        np.testing.assert_allclose(conductor[beyond], 1.0, atol=1e-15)


def test_conductor_matches_real_arithmetic_formula():
    """fresnel.conductor (bins, k) equals the classic real-arithmetic formula to 1e-12 over incidences and metals."""
    cos_i = np.cos(np.linspace(0.0, np.pi / 2, 301))
    n = np.array([[0.05], [0.2], [1.5], [2.5], [0.6]])
    k = np.array([[5.0], [3.0], [0.0], [0.5], [2.4]])
    value = fresnel.conductor(cos_i, n + 1j * k)
    assert value.shape == (5, cos_i.size)
    np.testing.assert_allclose(value, _conductor_reflectance(cos_i, n, k), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(value[:, -1], 1.0, atol=1e-15)  # grazing


# ----------------------------------------------------------------------------------------------------
# GGX.


def _cap_integral(f, alpha, s_max=0.5, order=16):
    """Integral of f(w) dOmega (f of (3, k) directions) over the cap s < s_max about +z (s_max = 1/2: the
    hemisphere), Gauss-Legendre on s-panels graded geometrically from the pole at the scale alpha^2
    (where GGX concentrates), 8 phi panels."""
    s_edges = _graded_edges(0.0, s_max, [0.0], 1e-3 * alpha**2, s_max / 32.0, ratio=1.4)
    x, w = np.polynomial.legendre.leggauss(order)
    hs = 0.5 * np.diff(s_edges)
    s = (0.5 * (s_edges[1:] + s_edges[:-1])[:, None] + hs[:, None] * x).ravel()
    ws = (hs[:, None] * w).ravel()
    phi_edges = np.linspace(-np.pi, np.pi, 9)
    hp = 0.5 * np.diff(phi_edges)
    phi = (0.5 * (phi_edges[1:] + phi_edges[:-1])[:, None] + hp[:, None] * x).ravel()
    wp = (hp[:, None] * w).ravel()
    values = f(_direction(s[:, None], phi[None, :]).reshape(3, -1)).reshape(s.size, phi.size)
    return 2.0 * np.einsum("ij,i,j->", values, ws, wp)


@pytest.mark.parametrize("alpha", [0.01, 0.05, 0.3, 0.8, 1.5])
def test_ggx_projected_area_normalisation(alpha):
    """D integrates to 1 against cos(theta_m) over the hemisphere (1e-10), and its mass over the cap
    theta_m < theta_0 is tan^2 / (alpha^2 + tan^2) (1e-10); D matches alpha^2 / (pi cos^4 (alpha^2 +
    tan^2)^2) (1e-12); D = 0 below the horizon.

    Fails on a wrong normalisation constant or a D of the wrong shape.
    """
    ggx = GGX(alpha)
    assert _cap_integral(lambda w: ggx.D(w) * w[2], alpha) == pytest.approx(1.0, abs=1e-10)
    for theta0 in (0.5 * alpha, alpha, 0.5, 1.2):
        cap = _cap_integral(lambda w: ggx.D(w) * w[2], alpha, s_max=math.sin(theta0 / 2) ** 2)
        tan2 = math.tan(theta0) ** 2
        assert cap == pytest.approx(tan2 / (alpha**2 + tan2), abs=1e-10)
    theta = np.linspace(0.0, np.pi / 2 - 1e-3, 50)
    wm = np.stack((np.sin(theta) * 0.6, np.sin(theta) * 0.8, np.cos(theta)))
    tan2 = np.tan(theta) ** 2
    np.testing.assert_allclose(ggx.D(wm), alpha**2 / (np.pi * np.cos(theta) ** 4 * (alpha**2 + tan2) ** 2), rtol=1e-12)
    np.testing.assert_array_equal(ggx.D(-wm), 0.0)


def test_ggx_lambda_closed_form():
    """Lambda(w) = (sqrt(1 + alpha^2 tan^2 theta) - 1) / 2, evaluated here as alpha^2 tan^2 / (2 (sqrt(1 +
    alpha^2 tan^2) + 1)) (no cancellation), to 1e-12 from 0.01 to 1.5 rad, front and back; 0 at normal
    incidence, finite at 1e-8 rad above the horizon; G1 = 1 / (1 + Lambda); G symmetric."""
    rng = _rng(5000)
    for alpha in (0.05, 0.3, 0.8):
        ggx = GGX(alpha)
        theta = np.linspace(0.01, 1.5, 100)
        w = np.stack((np.sin(theta), np.zeros_like(theta), np.cos(theta)))
        a2t2 = alpha**2 * np.tan(theta) ** 2
        direct = a2t2 / (2.0 * (np.sqrt(1.0 + a2t2) + 1.0))
        np.testing.assert_allclose(ggx.Lambda(w), direct, rtol=1e-12)
        np.testing.assert_allclose(ggx.Lambda(w * np.array([[1.0], [1.0], [-1.0]])), direct, rtol=1e-12)
        np.testing.assert_allclose(ggx.G1(w), 1.0 / (1.0 + direct), rtol=1e-12)
        assert ggx.Lambda(np.array([[0.0], [0.0], [1.0]]))[0] == 0.0
        assert np.isfinite(ggx.Lambda(np.array([[math.cos(1e-8)], [0.0], [math.sin(1e-8)]]))[0])
        a, b = _random_directions(rng, 100), _random_directions(rng, 100)
        np.testing.assert_allclose(ggx.G(a, b), ggx.G(b, a), rtol=1e-15)
        np.testing.assert_allclose(ggx.G(a, b), 1.0 / (1.0 + ggx.Lambda(a) + ggx.Lambda(b)), rtol=1e-15)


def _visible_integral(ggx, w, order=10):
    """Integral over wm (z > 0) of pdf_visible(w, wm), on the exact visible domain.

    With w at azimuth 0 and polar angle theta_w (front or back), the facets visible from w
    (w.wm > 0 after flipping w to the front) are theta < theta_max(phi) = atan2(cos theta_w,
    max(0, -sin theta_w cos phi)); integrating theta = tau theta_max(phi), tau in [0, 1] graded
    towards the pole, phi split at +-pi/2 (the kinks of theta_max), keeps the integrand smooth.
    """
    up = w * (1.0 if w[2, 0] >= 0 else -1.0)
    sin_w, cos_w = math.hypot(up[0, 0], up[1, 0]), up[2, 0]
    azimuth = math.atan2(up[1, 0], up[0, 0])
    x, gw = np.polynomial.legendre.leggauss(order)
    tau_edges = np.r_[0.0, np.geomspace(1e-4, 1.0, 25)]
    # theta_max falls from pi/2 to ~cos(theta_w) within ~cos(theta_w) of phi = +-pi/2: grade there.
    phi_edges = _graded_edges(-np.pi, np.pi, [-np.pi / 2, np.pi / 2], min(1e-2, 0.1 * cos_w), np.pi / 16, ratio=1.5)

    def nodes(edges):
        h = 0.5 * np.diff(edges)
        return (0.5 * (edges[1:] + edges[:-1])[:, None] + h[:, None] * x).ravel(), (h[:, None] * gw).ravel()

    tau, wt = nodes(tau_edges)
    phi, wp = nodes(phi_edges)
    theta_max = np.arctan2(cos_w, np.maximum(0.0, -sin_w * np.cos(phi)))  # (nphi,)
    theta = tau[:, None] * theta_max[None, :]
    wm = np.stack((np.sin(theta) * np.cos(phi + azimuth), np.sin(theta) * np.sin(phi + azimuth), np.cos(theta)))
    values = ggx.pdf_visible(np.broadcast_to(w, (3, theta.size)), wm.reshape(3, -1)).reshape(theta.shape)
    jacobian = np.sin(theta) * theta_max[None, :]
    return np.einsum("ij,ij,i,j->", values, jacobian, wt, wp)


@pytest.mark.parametrize("alpha", ALPHAS)
def test_ggx_visible_normal_pdf_normalised(alpha):
    """pdf_visible(w, .) integrates to 1 over the visible normals (1e-12) for w at 0, 30, 60, 80, 89 deg
    and 89.99 deg, in front and behind (Smith's identity: the projected visible facet area is cos theta_w).

    Fails on a G1 that does not match D (e.g. the uncorrelated Lambda of another distribution).
    """
    ggx = GGX(alpha)
    for degrees in (0.0, 30.0, 60.0, 80.0, 89.0, 89.99):
        for side in (1.0, -1.0):
            w = _wo(degrees, side, azimuth=0.7)
            assert _visible_integral(ggx, w) == pytest.approx(1.0, abs=1e-12), (degrees, side)


@pytest.mark.parametrize(
    "alpha, degrees, side", [(0.05, 45, 1), (0.3, 0, 1), (0.3, 80, 1), (0.8, 89, 1), (0.3, 60, -1)])
def test_ggx_sample_visible_follows_pdf(alpha, degrees, side):
    """Chi-square (p > 1e-3) of 2e5 sample_visible normals against pdf_visible over the hemisphere of normals;
    samples are unit vectors with z >= 0 facing the (front-flipped) w.

    Fails if Heitz's mapping is mis-implemented (wrong stretch, wrong hemisphere blend).
    """
    ggx = GGX(alpha)
    w = _wo(degrees, side, azimuth=0.0 if side > 0 else np.pi)  # the visible normals lean towards phi = 0
    wm = ggx.sample_visible(np.repeat(w, M, axis=1), _rng(6000 + degrees + int(100 * alpha)).random((2, M)))
    np.testing.assert_allclose(_norm(wm), 1.0, atol=1e-12)
    assert np.all(wm[2] >= 0) and np.all(side * _dot(wm, w) >= -1e-12)
    peak = (1.0 - abs(w[2, 0])) / 2.0
    s_edges = _graded_edges(0.0, 1.0, [0.0, peak, 0.5], 0.05 * alpha**2, 1.0 / 32.0)
    phi_edges = _graded_edges(-np.pi, np.pi, [0.0], 0.05 * alpha, 2.0 * np.pi / 16.0)

    def visible_pdf(m):  # pdf_visible is meant for visible normals only (it uses |w.wm|): mask the others
        wk = np.broadcast_to(w, m.shape)
        return (ggx.pdf_visible(wk, m) * (side * _dot(wk, m) > 0))[None]

    integrals = _sphere_integrals(visible_pdf, s_edges, phi_edges)
    # The grid does not follow the visibility crease w.wm = 0 (test_ggx_visible_normal_pdf_normalised
    # integrates on the exact domain to 1e-9); for the cell probabilities 1e-5 is ample.
    assert integrals.total[0] == pytest.approx(1.0, abs=1e-5)
    assert _chi_square_p(integrals.panels[0], _panel_counts(wm, s_edges, phi_edges), s_edges) > P_MIN


# ----------------------------------------------------------------------------------------------------
# Input validation, flags, and numerically hard incidences.


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: et.Conductor(0.2, 3.0, alpha=-0.1), "alpha"),
        (lambda: et.Conductor(0.2, 3.0, alpha=float("nan")), "alpha"),
        (lambda: et.Conductor(0.2, 3.0, alpha=float("inf")), "alpha"),
        (lambda: et.Conductor(0.2, 3.0, outside_ior=0.0), "outside_ior"),
        (lambda: et.Dielectric(1.5, alpha=-1e-3), "alpha"),
        (lambda: et.Dielectric(1.5, alpha=float("nan")), "alpha"),
        (lambda: et.Dielectric(0.0), "ior"),
        (lambda: et.Dielectric(-1.5), "ior"),
        (lambda: et.Dielectric(float("nan")), "ior"),
        (lambda: et.Dielectric(1.5, outside_ior=0.0), "outside_ior"),
        (lambda: et.Mix([et.Lambertian(0.5)], [-1.0]), "weights"),
        (lambda: et.Mix([et.Lambertian(0.5)], [1.0, 2.0]), "one weight per component"),
        (lambda: et.Mix([et.Lambertian(0.5), et.Mirror()], [0.0, 0.0]), "weights"),
    ],
)
def test_invalid_parameters_raise(make, message):
    """Negative, NaN or infinite roughness, indices <= 0 or NaN and bad Mix weights raise ValueError at
    construction, with a message naming the parameter."""
    with pytest.raises(ValueError, match=message):
        make()


@pytest.mark.parametrize(
    "bsdf, bins_of, message",
    [
        (et.Lambertian(1.2), _one_bin, "reflectance"),
        (et.Lambertian(TabulatedSpectrum([400.0, 700.0], [0.5, 1.5])), _three_bins, "reflectance"),
        (et.Mirror(1.01), _one_bin, "reflectance"),
        (et.Transparent(1.5), _one_bin, "transmittance"),
        (et.ThinLambertian(1.1, 0.0), _one_bin, "reflectance"),
        (et.ThinLambertian(0.6, 0.6), _one_bin, r"reflectance \+ transmittance"),
        (et.ThinLambertian(TabulatedSpectrum([400.0, 700.0], [0.2, 0.7]), 0.45), _three_bins,
         r"reflectance \+ transmittance"),
        (et.Conductor(0.0, 3.0), _one_bin, "n must be > 0"),
        (et.Mix([et.Lambertian(0.5), et.Lambertian(1.3)], [0.5, 0.5]), _one_bin, "reflectance"),
    ],
)
def test_unphysical_spectra_raise_at_bind(bsdf, bins_of, message):
    """A reflectance or transmittance above 1 in some bin of the observation band, R + T > 1 for a thin sheet
    and a conductor n <= 0 raise ValueError when bound (the bins are only known then)."""
    with pytest.raises(ValueError, match=message):
        bsdf.bind(bins_of)


def test_dispersive_index_must_be_positive():
    """A wavelength-dependent index that is 0 over a bin raises ValueError at bind; one that reaches 0 at a
    wavelength raises when the model is taken at that wavelength."""
    with pytest.raises(ValueError, match="refractive indices"):
        et.Dielectric(TabulatedSpectrum([400.0, 600.0], [1.5, 1.5])).bind(_three_bins)  # 0 beyond 600 nm
    model = et.Dielectric(TabulatedSpectrum([400.0, 700.0], [1.5, 0.0])).bind(_three_bins)
    assert model.dispersive
    model.at(np.array([450.0, 600.0]))
    with pytest.raises(ValueError, match="refractive indices"):
        model.at(np.array([450.0, 700.0]))


@pytest.mark.parametrize("alpha", [0.0, 0.3])
def test_dispersive_dielectric_is_the_constant_one_at_each_wavelength(alpha):
    """A dispersive Dielectric taken at per-path wavelengths behaves, path by path, as the constant-index
    Dielectric of that wavelength's index: the same samples (1e-14), eval and pdf (1e-13).

    Index: a tabulated glass 1.53 at 400 nm to 1.50 at 700 nm in water-like 1.33 (both constant and
    dispersive sides exercised). Fails if the per-path relative index is misapplied (e.g. inverted, or
    broadcast against the wrong axis).
    """
    glass = TabulatedSpectrum([400.0, 700.0], [1.53, 1.50])
    water = TabulatedSpectrum([400.0, 700.0], [1.34, 1.33])
    model = et.Dielectric(glass, outside_ior=water, alpha=alpha).bind(_three_bins)
    assert model.dispersive and model.bins == 1
    rng = _rng(7500 + int(alpha * 10))
    wavelengths = np.array([400.0, 480.0, 550.0, 610.0, 700.0])
    k = 4000
    wo, wi, u = _random_directions(rng, k), _random_directions(rng, k), rng.random((3, k))
    per_path = np.repeat(wavelengths, k // wavelengths.size)
    view = model.at(per_path)
    s = view.sample(wo, u)
    for j, wl in enumerate(wavelengths):
        cols = slice(j * (k // 5), (j + 1) * (k // 5))
        constant = et.Dielectric(float(glass(np.array([wl]))[0]), outside_ior=float(water(np.array([wl]))[0]),
                                    alpha=alpha).bind(_one_bin)
        c = constant.sample(wo[:, cols], u[:, cols])
        np.testing.assert_allclose(s.wi[:, cols], c.wi, rtol=0, atol=1e-14)
        np.testing.assert_allclose(s.weight[:, cols], c.weight, rtol=1e-14)
        np.testing.assert_allclose(s.pdf[cols], c.pdf, rtol=1e-14)
        np.testing.assert_array_equal(s.delta[cols], c.delta)
        if alpha > 0:
            np.testing.assert_allclose(view.eval(wo, wi)[:, cols], constant.eval(wo[:, cols], wi[:, cols]), rtol=1e-13)
            np.testing.assert_allclose(view.pdf(wo, wi)[cols], constant.pdf(wo[:, cols], wi[:, cols]), rtol=1e-13)


def test_limits_are_accepted():
    """The edges of the valid ranges bind: reflectance 1, R + T = 1, alpha = 0 (smooth), k = 0, a constant
    index given as a spectrum."""
    for bsdf in (et.Lambertian(1.0), et.ThinLambertian(0.5, 0.5), et.Conductor(1.5, 0.0, alpha=0.0),
                 et.Dielectric(ConstantSpectrum(1.5)), et.Mirror(1.0), et.Transparent(1.0)):
        assert bsdf.bind(_three_bins).bins >= 1


@pytest.mark.parametrize(
    "bsdf, specular, has_smooth, smooth_transmits",
    [
        (et.Lambertian(0.5), False, True, False),
        (et.ThinLambertian(0.3, 0.5), False, True, True),
        (et.Mirror(), True, False, False),
        (et.Transparent(), True, False, False),
        (et.Conductor(0.2, 3.0), True, False, False),
        (et.Conductor(0.2, 3.0, alpha=0.3), False, True, False),
        (et.Dielectric(1.5), True, False, False),
        (et.Dielectric(1.5, alpha=0.3), False, True, True),
        (et.Mix([et.Lambertian(0.5), et.Transparent()], [0.3, 0.7]), False, True, False),
        (et.Mix([et.Lambertian(0.5), et.ThinLambertian(0.2, 0.4)], [0.3, 0.7]), False, True, True),
        (et.Mix([et.Mirror(), et.Transparent()], [0.5, 0.5]), True, False, False),
        (et.Mix([et.Lambertian(0.5), et.Mirror()], [0.0, 1.0]), True, False, False),
    ],
)
def test_flags(bsdf, specular, has_smooth, smooth_transmits):
    """specular (every lobe a delta), has_smooth (light sampling is worth it) and smooth_transmits (a
    smooth lobe transmits: light sampling over the whole sphere; delta transmission needs none) follow
    from the lobes; a Mix component of weight 0 does not count."""
    model = bsdf.bind(_one_bin)
    assert (model.specular, model.has_smooth, model.smooth_transmits) == (specular, has_smooth, smooth_transmits)


ALL_MODELS = {
    **{name: (spec.make, spec.bins_of) for name, spec in SMOOTH.items()},
    "mirror": (lambda: et.Mirror(0.9), _one_bin),
    "transparent": (lambda: et.Transparent(0.9), _one_bin),
    "smooth-conductor": (lambda: et.Conductor(METAL_N, METAL_K), _three_bins),
    "smooth-dielectric-1.5": (lambda: et.Dielectric(1.5), _one_bin),
    "smooth-dielectric-1/1.5": (lambda: et.Dielectric(1.0, outside_ior=1.5), _one_bin),
}


@pytest.mark.parametrize(
    "bsdf, effects",
    [
        (et.Lambertian(0.5), {"diffuse reflection"}),
        (et.ThinLambertian(0.3, 0.5), {"diffuse reflection", "diffuse transmission"}),
        (et.Mirror(), {"specular reflection"}),
        (et.Transparent(), {"transparency"}),
        (et.Conductor(0.2, 3.0), {"specular reflection"}),
        (et.Conductor(0.2, 3.0, alpha=0.3), {"glossy reflection"}),
        (et.Dielectric(1.5), {"specular reflection", "refraction"}),
        (et.Dielectric(1.5, alpha=0.3), {"glossy reflection", "refraction"}),
        (et.Mix([et.Dielectric(1.5), et.Transparent()], [0.5, 0.5]),
         {"specular reflection", "refraction", "transparency"}),
        (et.Mix([et.Lambertian(0.5), et.Mirror()], [0.0, 1.0]), {"specular reflection"}),
    ],
)
def test_effects_follow_the_lobes(bsdf, effects):
    """The effects a model reports in readings, written out by hand per model: each lobe names one
    (a transmitting lobe is refraction only where the model bends light: a transparent component of a
    Mix beside a glass stays transparency); a Mix component of weight 0 names none."""
    assert set(bsdf.bind(_one_bin).effects) == effects


def test_scattering_interfaces_are_abstract():
    """BSDF and BoundModel are abstract: a description without ``bind`` or a bound model without
    ``sample`` cannot be made; every bound model (phase functions included) is a BoundModel."""
    class Unbound(et.BSDF):
        pass

    class Unsampled(BoundModel):
        pass

    with pytest.raises(TypeError):
        Unbound()
    with pytest.raises(TypeError):
        Unsampled(1)
    models = [make().bind(bins_of) for make, bins_of in ALL_MODELS.values()] + [PhaseModel(0.3)]
    assert all(isinstance(model, BoundModel) for model in models)


@pytest.mark.parametrize("name", ALL_MODELS)
def test_grazing_and_normal_incidence_are_finite(name):
    """wo exactly normal (+-z) and 1e-6 rad from the horizon (both sides, two azimuths): sample weights and
    pdfs, and eval and pdf for the sampled, random and swapped direction pairs, are finite and >= 0; sampled
    wi are unit vectors; smooth samples keep weight == eval / pdf (1e-9). Uniforms include 0 and 1 - ulp.

    Fails on 0/0 in the masking functions, the half vector or the Fresnel terms at the extremes.
    """
    make, bins_of = ALL_MODELS[name]
    model = make().bind(bins_of)
    rng = _rng(7000 + list(ALL_MODELS).index(name))
    k = 20_000
    e = 1e-6
    for w in ([0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [math.cos(e), 0.0, math.sin(e)], [math.cos(e), 0.0, -math.sin(e)],
              [0.6 * math.cos(e), -0.8 * math.cos(e), math.sin(e)]):
        wo = np.repeat(np.array(w)[:, None], k, axis=1)
        u = rng.random((3, k))
        u[:, :4] = [[0.0, 0.5, np.nextafter(1.0, 0.0), 0.0]] * 3
        s = model.sample(wo, u)
        v = _random_directions(rng, k)
        outputs = [s.weight, s.pdf, model.eval(wo, s.wi), model.pdf(wo, s.wi), model.eval(wo, v),
                   model.pdf(wo, v), model.eval(v, wo), model.pdf(v, wo)]
        for out in outputs:
            assert np.all(np.isfinite(out)) and np.all(out >= 0), w
        np.testing.assert_allclose(_norm(s.wi), 1.0, atol=1e-12)
        good = ~s.delta & (s.pdf > 0)
        if good.any():
            value, pdf = model.eval(wo[:, good], s.wi[:, good]), model.pdf(wo[:, good], s.wi[:, good])
            np.testing.assert_allclose(s.weight[:, good], value / pdf, rtol=1e-9)
        # Something scatters, but where refraction alone meets total internal reflection (grazing from the
        # dense side: nothing leaves, as in Cycles' Refraction BSDF).
        assert np.any(good | s.delta) or ("refraction" in name and -1e-5 < w[2] < 0)


def test_mix_of_dispersive_glass_and_transparency_samples_per_path_wavelengths():
    """A Mix of a dispersive rough Dielectric and a delta Transparent, at one wavelength per path: its
    smooth samples' weights equal eval / pdf of the same view (the rows of each wavelength line up)."""
    glass = TabulatedSpectrum([400.0, 700.0], [1.53, 1.50])
    mix = et.Mix([et.Dielectric(glass, alpha=0.3), et.Transparent(1.0)], [0.5, 0.5]).bind(
        Binning(Band(400.0, 700.0, 3)))
    k = 4000
    rng = np.random.default_rng(11)
    wavelength = rng.uniform(400.0, 700.0, k)
    wo = np.repeat([[0.0], [0.6], [0.8]], k, axis=1)
    view = mix.at(wavelength)
    s = view.sample(wo, rng.random((3, k)))
    smooth = np.flatnonzero(~s.delta & (s.pdf > 0))
    assert 1000 < smooth.size < 3000 and np.all(s.weight[:, s.delta] == 0.5 / 0.5)
    rows = mix.at(wavelength[smooth])
    np.testing.assert_allclose(s.weight[0, smooth], rows.eval(wo[:, smooth], s.wi[:, smooth])[0]
                               / rows.pdf(wo[:, smooth], s.wi[:, smooth]), rtol=1e-9)


def test_visible_normal_pdf_is_zero_for_normals_facing_away():
    """pdf_visible(w, wm) = 0 where wm faces away from w (flipped into z >= 0), as the sampler never
    returns such normals (w and -w flip to the same direction, so they see the same normals)."""
    ggx = GGX(0.3)
    w = np.array([[np.sin(1.0)], [0.0], [np.cos(1.0)]])
    away = np.array([[np.sin(-1.2)], [0.0], [np.cos(-1.2)]])
    towards = np.array([[np.sin(0.5)], [0.0], [np.cos(0.5)]])
    assert float((w * away).sum()) < 0 < float((w * towards).sum())
    assert ggx.pdf_visible(w, away)[0] == 0.0 == ggx.pdf_visible(-w, away)[0]
    assert ggx.pdf_visible(w, towards)[0] > 0.0 and ggx.pdf_visible(-w, towards)[0] == ggx.pdf_visible(w, towards)[0]


def test_a_smooth_tinted_dielectric_weighs_each_event_by_its_tint():
    """A smooth interface of eta 1.5 tinted R (reflection) and T (transmission), per bin: it still reflects
    with probability F(cos_o) (the choice and its pdf do not see the tints), a reflection weighs R, a
    refraction into the dense side T / 1.5^2 (the n^2 rule), from the dense side T 1.5^2 (where it does
    not reflect totally); tinted, it takes no fast path (the bounce rounds' interface is untinted)."""
    tinted = et.Dielectric(1.5, reflection_tint=TINT_R, transmission_tint=TINT_T)
    model = tinted.bind(_three_bins)
    R, T = _three_bins(TINT_R), _three_bins(TINT_T)
    k = 4000
    rng = _rng(77)
    for side, scale in ((1, 1.0 / 2.25), (-1, 2.25)):
        wo = np.repeat(_wo(30, side), k, axis=1)
        s = model.sample(wo, rng.random((3, k)))
        reflected = s.wi[2] * wo[2] > 0
        F = fresnel.dielectric(wo[2], 1.5)
        assert s.delta.all() and 0 < reflected.sum() < k
        np.testing.assert_allclose(s.pdf, np.where(reflected, F, 1.0 - F), rtol=1e-14)
        np.testing.assert_allclose(s.weight[:, reflected], np.repeat(R[:, None], reflected.sum(), axis=1), rtol=1e-14)
        np.testing.assert_allclose(s.weight[:, ~reflected], np.repeat(T[:, None] * scale, (~reflected).sum(), axis=1),
                                   rtol=1e-12)
    assert model.fast_path() is None and et.Dielectric(1.5).bind(_three_bins).fast_path() is not None


def test_a_smooth_refraction_alone_refracts_every_ray_without_fresnel():
    """Cycles' Refraction BSDF (reflects=False): every sample refracts (delta, choice probability 1) with
    weight T / etap^2 whatever the incidence (no 1 - F), and beyond the critical angle from the dense
    side (asin(1 / 1.5) = 41.8 deg) nothing leaves (weight 0)."""
    model = et.Dielectric(1.5, transmission_tint=TINT_T, reflects=False).bind(_three_bins)
    T = _three_bins(TINT_T)
    rng = _rng(78)
    for degrees, side, scale in ((0, 1, 1.0 / 2.25), (80, 1, 1.0 / 2.25), (30, -1, 2.25), (60, -1, 0.0)):
        wo = np.repeat(_wo(degrees, side), 100, axis=1)
        s = model.sample(wo, rng.random((3, 100)))
        assert s.delta.all() and np.all(s.pdf == 1.0)
        if scale:
            assert np.all(s.wi[2] * wo[2] < 0)
        np.testing.assert_allclose(s.weight, np.repeat(T[:, None] * scale, 100, axis=1), rtol=1e-12)
    assert len(model.lobes) == 1 and model.fast_path() is None


def test_a_mix_picks_a_component_with_weight_where_rounding_leaves_u_past_the_sum():
    """Weights (a, b, 0, 0) whose normalised cumulative sum rounds to 1 - 2^-53: a uniform of 1 - 2^-53 lies
    at that sum, and the pick falls back to the last component with a weight (the second), never to one of
    weight 0 (its delta sample would be 0 / 0). Delta components (Transparent of 0.2, 0.4, 0.6, 0.8):
    the sample weighs that component's 0.4 times (a + b) / (a + b), exactly."""
    a, b = 0.48519097443163506, 0.9807371998012386
    bsdf = et.Mix([et.Transparent(x) for x in (0.2, 0.4, 0.6, 0.8)], [a, b, 0.0, 0.0], slopes=[0.0, 0.0, 1.0, 1.0])
    model = bsdf.bind(_one_bin).with_factor(np.zeros(1))
    assert np.cumsum(model.choice[:, 0])[-1] == np.nextafter(1.0, 0.0)
    s = model.sample(_wo(30), np.array([[np.nextafter(1.0, 0.0)], [0.5], [0.5]]))
    assert s.delta[0] and np.isfinite(s.weight).all()
    np.testing.assert_allclose(s.weight, 0.4 * (a + b), rtol=1e-15)


@pytest.mark.parametrize("roughness", [0.2, 0.6, 1.0])
def test_a_white_oren_nayar_surface_keeps_its_energy(roughness):
    """Cycles' Oren-Nayar with its multiple-scattering term: a white surface (rho = 1) reflects all it
    receives, albedo E(v) = E_ss(v) + (1 - E_ss(v)) E_avg' / E_avg', within Cycles' fit of E_avg
    (E_avg = A pi + B (2 pi - 5.6) / 3 against the exact 2 int E_ss mu dmu): quadrature of eval over the
    hemisphere within 1e-3 of 1 at every incidence (measured: 1.0000), and the single-scattering part
    alone (the multiple-scattering term dropped: rho^2 E_ms -> 0 as rho -> 0, so at rho = 1e-6 f / rho)
    loses energy, the most at normal view (E_ss(0) < E_ss(80 deg) < 1 for sigma > 0; at sigma 1 it is
    0.78 face-on). Roughness 0 is the Lambertian (the same model)."""
    white = et.OrenNayar(1.0, roughness).bind(_one_bin)
    dim = et.OrenNayar(1e-6, roughness).bind(_one_bin)
    x, w = np.polynomial.legendre.leggauss(64)
    mu, weight_mu = 0.5 * (x + 1.0), 0.5 * w
    phi = np.linspace(0.0, 2.0 * np.pi, 129)[:-1]
    M, P = np.meshgrid(mu, phi, indexing="ij")
    S = np.sqrt(1.0 - M * M)
    wi = np.stack([S * np.cos(P), S * np.sin(P), M]).reshape(3, -1)
    areas = np.repeat(weight_mu, phi.size) * (2.0 * np.pi / phi.size)
    single = []
    for degrees in (0, 30, 60, 80, 89):
        wo = np.repeat(_wo(degrees, azimuth=0.3), wi.shape[1], axis=1)
        assert abs(np.sum(white.eval(wo, wi)[0] * areas) - 1.0) < 1e-3, degrees
        single.append(np.sum(dim.eval(wo, wi)[0] * areas) / 1e-6)
    assert single[0] < single[3] < 1.0
    assert type(et.OrenNayar(0.5, 0.0).bind(_one_bin)) is type(et.Lambertian(0.5).bind(_one_bin))
