"""Wavefront path integrator: radiance along batches of rays, stage by stage.

The structure follows pbrt-v4's wavefront integrator, written as numpy structure-of-arrays: a batch
of paths flows through *intersect -> emission (escaped rays and emitting hits) -> surfaces grouped by
material (the fast paths a bound model admits, :class:`~etendue.engine.surfaces.base.FastPath`:
Lambert, next-event estimation + cosine sampling, and mirror, specular reflection; any other model:
its light sampling, eval, pdf and sample, see :mod:`~etendue.engine.surfaces.base`) -> Russian
roulette*, and only the surviving paths are compacted into the next bounce.

Estimator. For a path x0 (the observer), x1, x2, ... with throughput beta (dimensionless, per bin),
radiance is the sum over vertices of beta times emitted radiance. At a vertex with a smooth
(non-delta) lobe, emitters are reached by two strategies combined with Veach's power heuristic (one
sample each):

* light sampling (:class:`~etendue.engine.lights.sampler.LightSampler`): ``f cos L_e w_l / p_light`` with
  ``w_l = p_light^2 / (p_light^2 + p_bsdf^2)``; the light ray's radiance is whatever it meets first
  (an emitter, the background, a sun, or nothing), so all strategies integrate the same function;
  delta lights (points, spots, delta suns) are reached only this way, ``f cos E / s``; vertices whose
  smooth lobe transmits (a rough glass, a thin diffuser, a medium) sample lights over the whole
  sphere, others over the hemisphere of the arriving ray;
* BSDF sampling: the next vertex's emission times ``w_b = p_bsdf^2 / (p_bsdf^2 + p_light^2)``.

Emission seen by the observer's own ray or after a delta lobe (mirror, smooth metal or glass,
transparency) has weight 1. Refraction carries (n_o / n_i)^2 of the radiance (in the BSDF weight).
Ray visibility (:mod:`~etendue.engine.geometry.visibility`): the observer's rays are camera rays; a
bounced ray's kind follows from the event (:func:`_sampled_kinds`), a light ray is the light ray of
the event that would scatter its light (the same function of its direction), a shadow ray towards a
delta light meets only what casts shadows, and a delta light lights only the kinds of event its word
holds.

Russian roulette starts at depth 5 (:data:`~etendue.engine.integrator.rounds.ROULETTE_DEPTH`) with survival probability q = max(floor, min(1, max_bins beta));
survivors are divided by q, so roulette adds variance, not bias. A path still going at ``max_depth``
is cut and counted as truncated (that is the only bias).
"""

from collections import Counter
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..geometry.vectors import angle_between, dot
from ..geometry.visibility import (
    CAMERA,
    DIFFUSE,
    EVERY,
    GLOSSY,
    SHADOW,
    TRANSMISSION,
    VOLUME_SCATTER,
    bounce_mask,
    light_ray,
)
from ..lights.sampler import Selection
from ..media import fluorescence
from ..media.phase import PhaseModel
from ..sampling import warps
from ..scene.materials import ABSORBER, BOUND, LAMBERT, MIRROR
from ..surfaces.base import Lobe
from ..surfaces.local import COSINE
from . import lambertian, rounds, segments
from .emission import emitted

HEMISPHERE = np.pi / 2
_IN_SCATTER = int(bounce_mask(VOLUME_SCATTER))  # rays gathering a medium's excitation: volume-scatter rays



def _shadow_limit(distances):
    """Ray lengths that stop just short of the lights at ``distances`` (m; inf for suns)."""
    return np.where(np.isfinite(distances), distances * (1.0 - 1e-9), np.inf)


def _trace(cs, origins, directions, medium, leads, t_max=None, mask=None):
    """(first hit within t_max, transmittance (bins, m) or None) of light and shadow rays of visibility
    ``mask`` ((m,); None: every kind): beyond null boundaries and through the media on the way when the
    scene has media (``medium`` their ids, ``leads`` see :func:`~etendue.engine.integrator.segments.lead`)."""
    if medium is None:
        return cs.intersect(origins, directions, t_max, mask=EVERY if mask is None else mask), None
    return segments.light_ray(cs, origins, directions, medium, leads, t_max, mask)


def _reflection_kinds(model):
    """The kinds (visibility bits) of a bound model's smooth reflection lobes: diffuse and/or glossy
    (glossy if it has none)."""
    kinds = 0
    for lobe in model.lobes:
        if lobe.smooth and lobe & Lobe.REFLECTION:
            kinds |= DIFFUSE if lobe & Lobe.DIFFUSE else GLOSSY
    return kinds or GLOSSY


def _sampled_kinds(model, wo, wi, delta):
    """The kinds (k,) of the events that scatter between the local directions ``wo`` and ``wi`` (3, k),
    ``delta`` (k,) or one for all: a transmission (the other side), a delta reflection (glossy), a smooth
    reflection (the model's smooth reflection lobes' kinds: diffuse and/or glossy, both where it has both:
    an approximation, the ray then sees what either sees); a phase function's: volume scatter. Cycles
    excludes a light per closure the same way (``_surface_shader_exclude``)."""
    if isinstance(model, PhaseModel):
        return np.full(wi.shape[1], VOLUME_SCATTER)
    reflection = _reflection_kinds(model)
    kinds = np.where(delta, GLOSSY, reflection)
    return np.where(wi[2] * wo[2] < 0, TRANSMISSION, kinds)


def delta_irradiance(cs, points, axis, acceptance, offset):
    """Spectral irradiance (bins, m) on a surface from every delta light, visibility included.

    ``points`` (3, m); ``axis`` (3,) the surface normal, ``acceptance`` the half-angle of the cone of
    directions the surface accepts (pi/2 for a hemisphere). E = sum over delta lights of
    (I s / r^2 or E_sun) cos.
    """
    m = points.shape[1]
    total = np.zeros((cs.bins, m))
    if not cs.lights.n_deltas:
        return total
    origins = points + axis[:, None] * offset
    for j, (w, r, value) in enumerate(cs.lights.delta_geometry(points)):
        cos = dot(w, axis[:, None])
        rows = np.flatnonzero((cos > 0) & (angle_between(w, axis[:, None]) < acceptance))
        if rows.size:
            o, d = origins[:, rows], w[:, rows]
            medium = cs.medium_at(o, d) if cs.has_media else None
            hits, transmittance = _trace(cs, o, d, medium, np.zeros(rows.size), _shadow_limit(r[rows]),
                                         np.full(rows.size, SHADOW & cs.delta_visibility[j]))
            seen = value[:, rows] * (cos[rows] * (hits.prim < 0))
            total[:, rows] += seen if transmittance is None else seen * transmittance
    return total


def _next_event(cs, rng, point, axis, acceptance, kinds, scatter, trace, counters):
    """Light-sampled radiance contribution (bins, k) at the vertices ``point`` (3, k), and the light
    selection made there (kept to weight the next vertex's emission by MIS without recomputing it).

    ``axis`` (3, k) and ``acceptance`` (k,) bound the directions the surfaces scatter into;
    ``kinds(w)`` gives the kinds (k,) of the events that would scatter light from directions ``w``
    (:func:`_sampled_kinds`: the light rays' kinds, and which kinds of vertex a delta light must light);
    ``scatter(w)`` gives f |cos| (bins, k) and the
    BSDF pdf (k,) of directions ``w`` (3, k); ``trace(w, rows, t_max, mask)`` gives the first hit and
    transmittance (or None) of rays of visibility ``mask`` leaving the vertices ``rows`` along ``w``
    (see :func:`_trace`).
    """
    k = point.shape[1]
    sample = cs.lights.sample(rng.random((3, k)), point, axis, acceptance)
    f_cos, bsdf_pdf = scatter(sample.direction)
    kinds = kinds(sample.direction)
    usable = sample.valid & (f_cos.max(axis=0) > 0)
    contribution = np.zeros((cs.bins, k))
    # A direction within rounding of a tiny cone's edge can test as outside it (pdf 0): dropped.
    cone = np.flatnonzero(usable & ~sample.is_delta & (sample.pdf > 0))
    if cone.size:
        counters["light_rays"] += cone.size
        d = sample.direction[:, cone]
        mask = light_ray(kinds[cone])
        hits, transmittance = trace(d, cone, None, mask)
        seen = emitted(cs, d, hits, mask)
        if transmittance is not None:
            seen *= transmittance
        w = warps.power_heuristic(1, sample.pdf[cone], 1, bsdf_pdf[cone])
        contribution[:, cone] = f_cos[:, cone] * seen * (w / sample.pdf[cone])
    delta = np.flatnonzero(usable & sample.is_delta)
    if delta.size:
        counters["shadow_rays"] += delta.size
        d = sample.direction[:, delta]
        word = cs.delta_visibility[sample.choice[delta] - cs.lights.n_smooth]
        hits, transmittance = trace(d, delta, _shadow_limit(sample.distance[delta]), SHADOW & word)
        scale = np.where((hits.prim < 0) & (word & kinds[delta] != 0), 1.0 / sample.selection[delta], 0.0)
        contribution[:, delta] = f_cos[:, delta] * sample.delta_value[:, delta] * scale
        if transmittance is not None:
            contribution[:, delta] *= transmittance
    return contribution, sample.selection_state


@dataclass
class _Bounce:
    """What the surface stage makes of one bounce's vertices (k of them).

    ``direction`` (3, k), ``origin`` (3, k), visibility ``mask`` (k,), ``medium`` (k,) ids and ``lead`` (k,)
    (None without media, see :func:`~etendue.engine.integrator.segments.lead`) of the continuing rays, ``weight`` (bins, k) the throughput factor f |cos| / pdf, ``pdf`` (k,) and
    ``delta`` (k,) of the sampled directions;
    next-event estimation ran at the vertices ``nee`` (or None) and gave ``contribution`` (bins, |nee|),
    with the light ``selection`` there and each vertex's ``position`` in it (-1: none).
    """

    direction: np.ndarray
    origin: np.ndarray
    weight: np.ndarray
    pdf: np.ndarray
    delta: np.ndarray
    mask: np.ndarray = None
    medium: np.ndarray = None
    lead: np.ndarray = None
    nee: np.ndarray = None
    contribution: np.ndarray = None
    selection: object = None
    position: np.ndarray = None


def _scatter(cs, rng, v, mat, dr, counters, shading=None):
    """The scattering stage: next-event estimation and BSDF sampling at the vertices ``v``.

    ``mat`` (k,) their materials (a medium's pseudo-material at collisions), ``dr`` (3, k) the
    arriving directions, ``shading`` None or the textured inputs at the vertices (:func:`_shading`): the
    reflectance of their Lambertian or the base colour of their bound model, their Mix's factor. Vertices whose model
    admits a fast path (Lambert, mirror) take it; every other model's vertices (media's phase
    functions included) are grouped by material and go through the bound model in the frame of the
    geometric normal.
    """
    kind = cs.kind[mat]
    k = mat.size
    bounce = _Bounce(np.empty((3, k)), None, cs.reflectance_T[:, mat], np.zeros(k), kind == MIRROR,
                     np.where(kind == MIRROR, GLOSSY, DIFFUSE))
    lam = np.flatnonzero(kind == LAMBERT)
    groups = [(m, g, cs.models[m].at(v.wavelength[g]) if cs.models[m].dispersive else cs.models[m])
              for m, g in _scatter_groups(mat, kind)]
    if shading is not None:
        groups = _textured(bounce, kind, groups, k, *shading)
    wo = {m: warps.to_local(-dr[:, g], v.normal[:, g]) for m, g, _ in groups}
    # Without media on the way, Lambertian vertices take the compiled stage (it traces its own light rays).
    compiled = lam if v.medium is None else lam[:0]
    general = lam if v.medium is not None else lam[:0]
    estimates = []  # (rows, contribution, selection) of next-event estimation
    if lam.size:
        counters["lambert"] += lam.size
    if compiled.size:
        estimates += _lambertian(cs, rng, v, mat, compiled, bounce, counters)
    if cs.effects.light_sampling:
        smooth = [(m, g, model) for m, g, model in groups if model.has_smooth]
        nee = np.concatenate([general] + [g for _, g, _ in smooth])
        if nee.size:
            estimates.append(_light_sample(cs, rng, v, bounce.weight[:, general], mat, general, smooth, wo, nee,
                                           counters))
    if general.size:
        local = COSINE.sample(rng.random((2, general.size)))
        bounce.direction[:, general] = warps.to_world(local, v.front[:, general])
        bounce.pdf[general] = local[2] / np.pi
    if estimates:
        bounce.nee = np.concatenate([rows for rows, _, _ in estimates])
        bounce.contribution = np.hstack([c for _, c, _ in estimates])
        bounce.selection = Selection.joined([sel for _, _, sel in estimates])
        bounce.position = np.full(k, -1)
        bounce.position[bounce.nee] = np.arange(bounce.nee.size)
    mir = np.flatnonzero(kind == MIRROR)
    if mir.size:
        counters["mirror"] += mir.size
        dm, nm = dr[:, mir], v.front[:, mir]
        bounce.direction[:, mir] = dm - 2.0 * dot(dm, nm) * nm
    for m, g, model in groups:
        counters["scatter"] += g.size
        s = model.sample(wo[m], rng.random((3, g.size)))
        bounce.direction[:, g] = warps.to_world(s.wi, v.normal[:, g])
        bounce.weight[:, g] *= s.weight
        bounce.delta[g] = s.delta
        bounce.pdf[g] = s.pdf
        bounce.mask[g] = bounce_mask(_sampled_kinds(model, wo[m], s.wi, s.delta))
    bounce.origin = v.leave(bounce.direction, np.arange(k)) if groups else v.reflected_origin
    if v.medium is not None:
        bounce.medium = segments.medium_after_crossing(cs, mat, bounce.direction, v.normal, v.medium)
        bounce.lead = segments.lead(v.offset, bounce.direction, v.normal)
    return bounce


def _textured(bounce, kind, groups, k, rows, rho, mixed, factor, rough, roughness):
    """Textured inputs at the vertices (:func:`_shading`): base colours ``rho`` (bins, |rows|) at the
    vertices ``rows``, the reflectance (the throughput weight) of Lambertian ones, the base colour of the
    bound models in ``groups`` ((material, vertices, model)) for the others; mix factors ``factor`` at
    the vertices ``mixed`` (their materials' :class:`~etendue.engine.surfaces.mix.Mix`); roughnesses
    ``roughness`` at the vertices ``rough``. Returns the groups with those models."""
    if rows.size:
        lam = kind[rows] == LAMBERT
        bounce.weight[:, rows[lam]] = rho[:, lam]
    column, share, level = np.full(k, -1), np.full(k, -1), np.full(k, -1)
    column[rows] = np.arange(rows.size)
    share[mixed] = np.arange(mixed.size)
    level[rough] = np.arange(rough.size)
    textured = []
    for m, g, model in groups:
        if level[g[0]] >= 0:
            model = model.with_roughness(roughness[level[g]])
        if column[g[0]] >= 0:
            model = model.with_base_color(rho[:, column[g]])
        if share[g[0]] >= 0:
            model = model.with_factor(factor[share[g]])
        textured.append((m, g, model))
    return textured


def _lambertian(cs, rng, v, mat, lam, bounce, counters):
    """The compiled Lambertian stage (:mod:`.lambertian`) at the vertices ``lam`` (their reflectances
    the columns of ``bounce.weight``): sets their sampled directions and pdfs in ``bounce``; returns
    their next-event estimate [(rows, contribution, selection)] (none without light sampling)."""
    k = lam.size
    point = np.ascontiguousarray(v.point[:, lam])
    contribution, direction, pdf = np.empty((cs.bins, k)), np.empty((3, k)), np.empty(k)
    counts = np.zeros(2, dtype=np.int64)
    sampling = bool(cs.effects.light_sampling)
    prob, cone_axes, sin2, plane_omega = lambertian.scatter(
        cs.aggregate().tables(), cs.emission_tables, cs.lights, sampling, point,
        np.ascontiguousarray(v.front[:, lam]), np.ascontiguousarray(v.offset[lam]),
        np.ascontiguousarray(bounce.weight[:, lam]), rng.random((5, k)), contribution, direction, pdf,
        counts)
    bounce.direction[:, lam], bounce.pdf[lam] = direction, pdf
    for name, count in zip(("light_rays", "shadow_rays"), counts):
        if count:
            counters[name] += int(count)
    if not sampling:
        return []
    return [(lam, contribution, Selection(prob, cone_axes, sin2, point, plane_omega))]


def _light_sample(cs, rng, v, rho, mat, lam, smooth, wo, nee, counters):
    """Next-event estimation at the vertices ``nee``: Lambertian ones (``lam``, reflectances ``rho``
    (bins, |lam|)) over their hemisphere, those of smooth bound models (``smooth``: (material, rows,
    model)) over the sphere if they transmit. Returns (``nee``, contribution (bins, |nee|), light
    selection there)."""
    position = np.full(v.point.shape[1], -1)
    position[nee] = np.arange(nee.size)
    acceptance = np.full(nee.size, HEMISPHERE)
    for _, g, model in smooth:
        if model.smooth_transmits:
            acceptance[position[g]] = np.pi

    every = lam.size == v.point.shape[1]  # all Lambertian: no gathers (the common case)
    front = v.front if every else v.front[:, lam]

    def scatter(w):
        f_cos, pdf = np.empty((cs.bins, nee.size)), np.zeros(nee.size)
        at = slice(None) if every else position[lam]
        cos = np.maximum(dot(w if every else w[:, at], front), 0.0) / np.pi
        f_cos[:, at] = rho * cos
        pdf[at] = cos
        for m, g, model in smooth:
            at = position[g]
            wi = warps.to_local(w[:, at], v.normal[:, g])
            f_cos[:, at] = model.eval(wo[m], wi)
            pdf[at] = model.pdf(wo[m], wi)
        return f_cos, pdf

    def trace(w, at, t_max, mask):
        rows = nee[at]
        origins = v.reflected_origin[:, at] if every else v.leave(w, rows)
        if v.medium is None:
            return _trace(cs, origins, w, None, None, t_max, mask)
        n = v.normal[:, rows]
        medium = segments.medium_after_crossing(cs, mat[rows], w, n, v.medium[rows])
        return _trace(cs, origins, w, medium, segments.lead(v.offset[rows], w, n), t_max, mask)

    def kinds(w):
        k = np.full(nee.size, DIFFUSE)
        for m, g, model in smooth:
            at = position[g]
            k[at] = _sampled_kinds(model, wo[m], warps.to_local(w[:, at], v.normal[:, g]), False)
        return k

    contribution, selection = _next_event(
        cs, rng, v.point if every else v.point[:, nee], front if every else v.front[:, nee], acceptance, kinds,
        scatter, trace, counters)
    return nee, contribution, selection


class _Vertices:
    """The vertices of one bounce: points, geometric normals (at collisions in media: the ray's
    direction), the normal on the side each ray arrived from, spawn offsets (0 in media) and the
    medium each ray arrived in (None without media)."""

    def __init__(self, point, normal, offset, d, medium=None, wavelength=None):
        self.point, self.normal, self.offset, self.medium = point, normal, offset, medium
        self.wavelength = wavelength  # nm per path that dispersion made single-wavelength, else nan
        self.front = normal * np.where(dot(d, normal) < 0, 1.0, -1.0)

    @cached_property
    def reflected_origin(self):
        """Origins (3, k) of rays leaving back into the side each ray arrived from."""
        return self.point + self.front * self.offset

    def leave(self, w, rows):
        """Origins (3, j) of rays leaving the vertices ``rows`` along ``w`` (3, j), off the right side."""
        n = self.normal[:, rows]
        side = np.where(dot(w, n) >= 0, self.offset[rows], -self.offset[rows])
        return self.point[:, rows] + n * side


def _collapse(cs, rng, beta, wavelength, rows, counters):
    """Dispersion: paths ``rows`` that still carry every bin go on at one wavelength.

    Bin b is chosen with probability p_b = beta_b / sum(beta) and the wavelength uniformly within it;
    the throughput becomes beta_b / p_b in bin b and 0 elsewhere (unbiased for every bin). Paths
    already at one wavelength keep it. ``beta`` (bins, paths) and ``wavelength`` are updated in place.
    """
    rows = rows[np.isnan(wavelength[rows])]
    if not rows.size:
        return
    counters["dispersed_paths"] += rows.size
    b = beta[:, rows]
    total = b.sum(axis=0)
    cdf = np.cumsum(b, axis=0)
    u = rng.random((2, rows.size))
    chosen = np.minimum((cdf < (u[0] * total)[None, :]).sum(axis=0), cs.bins - 1)
    beta[:, rows] = 0.0
    beta[chosen, rows] = total  # beta_b / p_b
    edges = cs.band.edges_nm
    wavelength[rows] = edges[chosen] + u[1] * (edges[chosen + 1] - edges[chosen])


def _shading(cs, hits, rows, mat, point):
    """None, or the textured inputs at the vertices ``rows`` (hits' rows, then media collisions:
    untextured) looked up at the hits (:class:`~etendue.engine.textures.table.TextureTable`): the rows
    with a base colour texture and their base colours (bins, .), the rows with a mix factor texture and
    their factors (.), the rows with a roughness texture and their roughnesses (.)."""
    if not cs.textures:
        return None
    looked_up = []
    for name in ("base_color", "mix_factor", "roughness"):
        texture = cs.textures.index[name][mat]
        at = np.flatnonzero(texture >= 0)
        if not at.size:  # nothing to look up (the values are then never read)
            looked_up += [at, None]
            continue
        hit = rows[at]
        lookup = cs.textures.reflectance if name == "base_color" else cs.textures.luminance
        looked_up += [at, lookup(hits.prim[hit], hits.part[hit], point[:, at], texture[at])]
    return tuple(looked_up) if any(rows.size for rows in looked_up[::2]) else None


def _scatter_groups(mat, kind):
    """(material index, rows) of each bound BSDF model among the vertices (the kinds in ``BOUND``)."""
    rows = np.flatnonzero(np.isin(kind, BOUND))
    for m in np.unique(mat[rows]):
        yield m, rows[mat[rows] == m]


def quasi_random_rounds(cs, dimensions):
    """How many of a path's first bounce rounds can read quasi-random points of at most ``dimensions``
    dimensions (:data:`~etendue.engine.integrator.rounds.UNIFORMS_PER_ROUND` each): the bounce rounds'
    (every vertex a fast path, no media) where something scatters, none in the wavefront driver (its
    stages draw their own)."""
    if not (cs.effects.bounces and rounds.eligible(cs)):
        return 0
    return max(0, dimensions) // rounds.UNIFORMS_PER_ROUND


def radiance(cs, origins, directions, rng, max_depth=1000, roulette_floor=0.05, counters=None, first=CAMERA,
             uniforms=None):
    """Spectral radiance (bins, m) arriving at ``origins`` along ``-directions``, and truncation flags.

    ``origins`` (3, m) world points, ``directions`` (3, m) unit vectors. Returns ``(L, truncated)``,
    L in the scene's emission units (W/m^2/sr/nm for spectral scenes), ``truncated`` (m,) bool.
    ``counters`` (a Counter) receives ray counts per stage. ``first``: the visibility mask of the rays
    given (an observer's: camera rays; the bounce rounds take only those). ``uniforms``: None, or the
    rays' quasi-random points for their first :func:`quasi_random_rounds` bounce rounds
    (:func:`~etendue.engine.integrator.rounds.radiance`'s); every other uniform comes from ``rng``.
    """
    counters = Counter() if counters is None else counters
    if rounds.eligible(cs) and first == CAMERA:  # every vertex a fast path, no media: bounces in one kernel
        return rounds.radiance(cs, origins, directions, rng, max_depth, roulette_floor, counters, uniforms)
    m = origins.shape[1]
    L = np.zeros((cs.bins, m))
    truncated = np.zeros(m, dtype=bool)
    path = np.arange(m)
    o, d = origins, directions
    beta = np.ones((cs.bins, m))
    specular = np.ones(m, dtype=bool)  # emission met by the observer's own ray is not MIS-weighted
    mask = np.full(m, first)
    prev_pdf = np.zeros(m)
    prev_selection, prev_index = None, np.zeros(m, dtype=np.int64)  # the light selection at the last vertex
    depth = 0
    medium = cs.medium_at(origins, directions) if cs.has_media else None
    leads = np.zeros(m)
    wavelength = np.full(m, np.nan) if cs.dispersive.any() else None
    while path.size:
        counters["rays"] += path.size
        if medium is None:
            hits, collided = cs.intersect(o, d, mask=mask), None
        else:
            segment = segments.traverse(cs, rng, o, d, medium, beta, L, path, counters, leads, mask)
            hits, collided = segment.hits, segment.collided
            if segment.fluorescent is not None:
                fluorescence.add_emission(cs, rng, segment.fluorescent, L, path, lambda ex, xo, xd: radiance(
                    ex, xo, xd, rng, max_depth, roulette_floor, counters, _IN_SCATTER)[0], counters)
        seen = emitted(cs, d, hits, mask)
        if collided is not None:
            seen[:, collided] = 0.0  # rays that collided in a medium met no surface and did not escape
        mis = np.flatnonzero(~specular & seen.any(axis=0))
        if mis.size and cs.lights.n_smooth:
            light_pdf = cs.lights.pdf_given(prev_selection.take(prev_index[mis]), d[:, mis])
            seen[:, mis] *= warps.power_heuristic(1, prev_pdf[mis], 1, light_pdf)
        if depth == 0 and medium is None:
            L += seen  # beta is 1 and every path is still present
        else:
            L[:, path] += beta * seen
        if not cs.effects.bounces:
            break  # nothing in the scene scatters: every path ends at its first hit

        hit_rows = np.flatnonzero(hits.prim >= 0)
        rows = hit_rows[cs.kind[cs.material_index[hits.prim[hit_rows]]] != ABSORBER]
        in_medium = np.zeros(0, dtype=np.int64) if collided is None else np.flatnonzero(collided)
        if (rows.size or in_medium.size) and depth + 1 >= max_depth:
            truncated[path[rows]] = True
            truncated[path[in_medium]] = True
            counters["truncated"] += rows.size + in_medium.size
            break
        if not (rows.size or in_medium.size):
            break
        point, normal, offset = hits.point[:, rows], hits.normal[:, rows], hits.offset[rows]
        mat = cs.material_index[hits.prim[rows]]
        if in_medium.size:  # collisions in media join as vertices of their phase function's pseudo-material
            counters["medium_collisions"] += in_medium.size
            point = np.hstack([point, segment.point[:, in_medium]])
            normal = np.hstack([normal, d[:, in_medium]])
            offset = np.concatenate([offset, np.zeros(in_medium.size)])
            mat = np.concatenate([mat, cs.phase_material[medium[in_medium]]])
            rows = np.concatenate([rows, in_medium])
        dr = d[:, rows]
        v = _Vertices(point, normal, offset, dr, None if medium is None else medium[rows])
        if wavelength is not None:
            _collapse(cs, rng, beta, wavelength, rows[cs.dispersive[mat]], counters)
            v.wavelength = wavelength[rows]
        bounce = _scatter(cs, rng, v, mat, dr, counters, _shading(cs, hits, rows, mat, point))
        if bounce.nee is not None:
            L[:, path[rows[bounce.nee]]] += beta[:, rows[bounce.nee]] * bounce.contribution
        new_beta = beta[:, rows] * bounce.weight

        depth += 1
        alive = np.ones(rows.size, dtype=bool)
        if depth >= rounds.ROULETTE_DEPTH:
            q = np.clip(new_beta.max(axis=0), roulette_floor, 1.0)
            alive = rng.random(rows.size) < q
            new_beta /= q
        keep = np.flatnonzero(alive & (new_beta.max(axis=0) > 0))
        rows = rows[keep]
        o = bounce.origin[:, keep]
        d = bounce.direction[:, keep]
        if bounce.selection is not None:
            prev_selection, prev_index = bounce.selection, bounce.position[keep]
        else:  # no light sampling this bounce: no MIS at the next vertex
            prev_selection, prev_index = None, np.zeros(keep.size, dtype=np.int64)
        if medium is not None:
            medium, leads = bounce.medium[keep], bounce.lead[keep]
        if wavelength is not None:
            wavelength = wavelength[rows]
        path, beta, mask = path[rows], new_beta[:, keep], bounce.mask[keep]
        specular, prev_pdf = bounce.delta[keep], bounce.pdf[keep]
    return L, truncated
