"""Bounce rounds in one kernel: paths whose every vertex takes a fast path (Lambertian, its reflectance
possibly a base colour texture's at the hit, mirror or smooth dielectric surfaces, absorbers) in a scene
without media.

The estimator is :mod:`~etendue.engine.integrator.path`'s, stage for stage: per round, each live path's
ray finds its closest hit; the emission it meets (an emitter's face, the background, a sun) is added
with the path throughput, weighted by the power heuristic against the light sampling of the vertex the
ray left (whose light pdf of the ray's direction the vertex computed with its own selection); then the vertex
scatters: a Lambertian one by :func:`~etendue.engine.integrator.lambertian.vertex` (next-event
estimation and cosine sampling), a mirror by reflection (a delta lobe: the next emission has weight 1),
a smooth dielectric of relative index eta (:class:`~etendue.engine.surfaces.base.FastPath`) by Fresnel
reflection with probability F (weight 1) or else Snell refraction (weight 1 / etap^2, etap the far
side's index over the near side's; the ray leaves from the far side), both deltas; an absorber ends
the path. Russian roulette from depth ``ROULETTE_DEPTH`` with survival q = max(floor, min(1, max_b
beta)) (survivors divided by q), and a path still going at ``max_depth`` is cut and flagged as truncated.
Survivors are compacted in place for the next round. Ray visibility
(:mod:`~etendue.engine.geometry.visibility`): a path's first ray is a camera ray, one leaving a
Lambertian vertex a diffuse ray, one leaving a mirror or an interface's reflection a glossy ray, one
refracted by an interface a transmission ray. Uniforms: :data:`UNIFORMS_PER_ROUND` per path and round
(three for the light sample, two for the direction, one for roulette; an interface's choice reads the
first), drawn from the task's stream, or for a path's first rounds given by the caller (randomised
quasi-random points: dimensions 6 r .. 6 r + 5 of a ray's point are its round r's).
"""

import math

import numpy as np

from ..geometry.aggregate import closest_hit, surface_at
from ..geometry.embree import ray_storage
from ..geometry.visibility import CAMERA, DIFFUSE, GLOSSY, TRANSMISSION
from ..jit import ray_loop
from ..sampling.scalar import power_heuristic
from ..scene.materials import ABSORBER, LAMBERT, MIRROR, SMOOTH_DIELECTRIC
from ..surfaces.fresnel import dielectric_at
from ..textures.table import reflectance_at
from .emission import emitted_into
from .lambertian import vertex

#: Russian roulette starts at this depth (vertices along the path), in both integrator drivers. Measured
#: on bench (g) (a grey room, rho = 0.5): from depth 5 the per-sample variance is 1.7x lower than from
#: depth 3, for about 15 % more rays (Mitsuba 3's path integrator also starts at 5).
ROULETTE_DEPTH = 5

#: Uniforms a path reads per round, in order: the light sample's three, the direction's two, roulette's.
UNIFORMS_PER_ROUND = 6

#: Counters a round adds to, by position.
COUNTERS = ("rays", "lambert", "mirror", "light_rays", "shadow_rays", "truncated", "scatter")


def eligible(cs):
    """Whether every path of the compiled scene ``cs`` can run in bounce rounds: no media, and every
    material an absorber, Lambertian (its reflectance possibly a base colour texture), a mirror or a
    smooth dielectric."""
    kinds = set(cs.kind[np.unique(cs.material_index)].tolist()) if len(cs.material_index) else set()
    return not cs.has_media and kinds <= {ABSORBER, LAMBERT, MIRROR, SMOOTH_DIELECTRIC}


def radiance(cs, origins, directions, rng, max_depth, roulette_floor, counters, uniforms=None):
    """Spectral radiance (bins, m) arriving at ``origins`` along ``-directions`` (3, m), and truncation
    flags (m,), for a scene where :func:`eligible` holds; ``counters`` gets the ray counts. ``uniforms``:
    None, or (6 D, m) points in [0, 1) whose rows 6 r .. 6 r + 5 are ray i's uniforms of round r < D
    (later rounds draw from ``rng``)."""
    m = origins.shape[1]
    bins = cs.bins
    L = np.zeros((bins, m))
    truncated = np.zeros(m, dtype=np.bool_)
    effects = cs.effects
    # The rays' state, compacted in place round by round (copies of the caller's arrays); a scene where
    # nothing scatters ends every path at its first hit and writes none of it.
    # Throughputs start at 1; where nothing scatters the kernel reads none but the first column's.
    copy = np.array if effects.bounces else np.ascontiguousarray
    state = (copy(origins, dtype=np.float64), copy(directions, dtype=np.float64),
             np.ones((bins, m if effects.bounces else 1)),
             np.arange(m, dtype=np.int64), np.ones(m, dtype=np.bool_), np.zeros(m), np.zeros(m),
             np.full(m, CAMERA, dtype=np.int64))
    lights = cs.lights
    n_cones, n_deltas = lights.n_cones, lights.n_deltas
    scratch = (np.zeros((lights.n_smooth + n_deltas, 1)), np.empty((n_cones, 3, 1)), np.empty((n_cones, 1)),
               np.zeros((len(lights.planes), 1)), np.empty((n_deltas, 3, 1)), np.empty((n_deltas, 1)),
               np.empty((n_deltas, 1)))
    counts = np.zeros(len(COUNTERS), dtype=np.int64)
    geometry, emission, textures = cs.aggregate().tables(), cs.emission_tables, cs.textures.reflectance_tables()
    reflectance = np.ascontiguousarray(cs.reflectance_T)
    kinds = np.ascontiguousarray(cs.kind, dtype=np.int64)
    live, depth = m, 0
    while live:
        if not effects.bounces:
            u = np.zeros((UNIFORMS_PER_ROUND, 0))  # read only at vertices
        elif uniforms is not None and UNIFORMS_PER_ROUND * depth < len(uniforms):
            # The given points of the live paths (the path column names each one's ray).
            u = uniforms[UNIFORMS_PER_ROUND * depth:UNIFORMS_PER_ROUND * (depth + 1)].take(state[3][:live], axis=1)
        else:
            u = rng.random((UNIFORMS_PER_ROUND, live))
        live = _round(geometry, emission, lights.tables, lights.n_smooth, bool(effects.light_sampling),
                      bool(effects.bounces), kinds, reflectance, textures, np.ascontiguousarray(cs.eta), depth,
                      max_depth, float(roulette_floor), ROULETTE_DEPTH, live, *state,
                      u, L, truncated, scratch, np.empty((bins, 1)), np.empty((bins, 1)), np.empty(bins), counts,
                      ray_storage())
        depth += 1
    for name, count in zip(COUNTERS, counts):
        if count:
            counters[name] += int(count)
    return L, truncated


@ray_loop
def _round(geometry, emission, lights, n_smooth, light_sampling, bounces, kinds, reflectance, textures, eta, depth,
           max_depth, roulette_floor, roulette_depth, live, o, d, beta, path, specular, prev_pdf, prev_light_pdf,
           ray_mask, u, L, truncated, scratch, contribution, textured, seen, counts, storage):
    """One bounce of the ``live`` paths (state in the first ``live`` columns; see the module docstring);
    returns how many go on, their state compacted into the first columns. A Lambertian vertex of a
    material with a base colour texture (``textures``:
    :meth:`~etendue.engine.textures.table.TextureTable.reflectance_tables`) reflects the texture's
    reflectance there (looked up into ``textured`` (bins, 1)) instead of its material's column of
    ``reflectance``."""
    ray, ids, address = storage
    material = emission[0]
    bins = beta.shape[0]
    survivors = 0
    for i in range(live):
        p = path[i]
        ox, oy, oz, dx, dy, dz = o[0, i], o[1, i], o[2, i], d[0, i], d[1, i], d[2, i]
        counts[0] += 1
        mask = ray_mask[i]
        t, prim, part = closest_hit(geometry, ox, oy, oz, dx, dy, dz, np.inf, mask, ray, ids, address)
        if emitted_into(geometry, emission, prim, part, mask, t, ox, oy, oz, dx, dy, dz, seen):
            w = 1.0
            if not specular[i] and n_smooth > 0 and light_sampling:
                w = power_heuristic(prev_pdf[i], prev_light_pdf[i])
            for b in range(bins):
                L[b, p] += beta[b, i if bounces else 0] * seen[b] * w
        if not bounces or prim < 0:
            continue
        mat = material[prim]
        kind = kinds[mat]
        if kind == ABSORBER:
            continue
        if depth + 1 >= max_depth:
            truncated[p] = True
            counts[5] += 1
            continue
        px, py, pz = ox + t * dx, oy + t * dy, oz + t * dz
        nx, ny, nz, offset = surface_at(geometry, prim, part, px, py, pz)
        front = dx * nx + dy * ny + dz * nz < 0.0
        if not front:
            nx, ny, nz = -nx, -ny, -nz  # the normal on the side the ray arrived from
        side, scale = 1.0, 1.0  # the ray leaves on the arrival side (-1: the far side); its weight
        rho, r = reflectance, mat  # the vertex's reflectance: column r of rho
        if kind == LAMBERT:
            counts[1] += 1
            if textures[0][mat] >= 0:
                reflectance_at(textures, textures[0][mat], prim, part, px, py, pz, textured)
                rho, r = textured, np.int64(0)
            wx, wy, wz, pdf, light_pdf, light_rays, shadow_rays = vertex(
                geometry, emission, lights, n_smooth, light_sampling, px, py, pz, nx, ny, nz, offset, rho, r, u, i,
                np.int64(0), scratch, contribution, seen, storage)  # an int64 column, as _vertices passes
            counts[3] += light_rays
            counts[4] += shadow_rays
            for b in range(bins):
                L[b, p] += beta[b, i] * contribution[b, 0]
            delta, next_mask = False, DIFFUSE
        elif kind == MIRROR:
            counts[2] += 1
            c = 2.0 * (dx * nx + dy * ny + dz * nz)
            wx, wy, wz, pdf, light_pdf, delta = dx - c * nx, dy - c * ny, dz - c * nz, 0.0, 0.0, True
            next_mask = GLOSSY
        else:  # SMOOTH_DIELECTRIC
            counts[6] += 1
            cos_i = min(-(dx * nx + dy * ny + dz * nz), 1.0)
            if not cos_i > 0.0:
                continue  # grazing: weight 0
            etap = eta[mat] if front else 1.0 / eta[mat]
            pdf, light_pdf, delta, next_mask = 0.0, 0.0, True, GLOSSY
            if u[0, i] < dielectric_at(cos_i if front else -cos_i, eta[mat]):
                c = 2.0 * cos_i
                wx, wy, wz = dx + c * nx, dy + c * ny, dz + c * nz
            else:
                cos_t = math.sqrt(max(1.0 - (1.0 - cos_i) * (1.0 + cos_i) / (etap * etap), 0.0))
                c = cos_i / etap - cos_t
                wx, wy, wz = dx / etap + c * nx, dy / etap + c * ny, dz / etap + c * nz
                side, scale, next_mask = -1.0, 1.0 / (etap * etap), TRANSMISSION
        q, largest = 1.0, 0.0
        for b in range(bins):
            largest = max(largest, beta[b, i] * rho[b, r] * scale)
        if depth + 1 >= roulette_depth:
            q = min(max(largest, roulette_floor), 1.0)
            if not u[5, i] < q:
                continue
        if not largest > 0.0:
            continue
        j = survivors
        survivors += 1
        for b in range(bins):
            beta[b, j] = beta[b, i] * rho[b, r] * scale / q
        lift = side * offset
        o[0, j], o[1, j], o[2, j] = px + nx * lift, py + ny * lift, pz + nz * lift
        d[0, j], d[1, j], d[2, j] = wx, wy, wz
        path[j], specular[j], prev_pdf[j], prev_light_pdf[j], ray_mask[j] = p, delta, pdf, light_pdf, next_mask
    return survivors
