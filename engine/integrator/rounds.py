"""Bounce rounds in one kernel: paths whose every vertex takes a fast path (Lambertian or mirror
surfaces, absorbers) in a scene without media.

The estimator is :mod:`~etendue.engine.integrator.path`'s, stage for stage: per round, each live path's
ray finds its closest hit; the emission it meets (an emitter's face, the background, a sun) is added
with the path throughput, weighted by the power heuristic against the light sampling of the vertex the
ray left (recomputed there: the selection depends only on that point and its normal); then the vertex
scatters: a Lambertian one by :func:`~etendue.engine.integrator.lambertian.vertex` (next-event
estimation and cosine sampling), a mirror by reflection (a delta lobe: the next emission has weight 1);
an absorber ends the path. Russian roulette from depth ``ROULETTE_DEPTH`` with survival q = max(floor, min(1, max_b
beta)) (survivors divided by q), and a path still going at ``max_depth`` is cut and flagged as truncated.
Survivors are compacted in place for the next round. Ray visibility
(:mod:`~etendue.engine.geometry.visibility`): a path's first ray is a camera ray, one leaving a
Lambertian vertex a diffuse ray, one leaving a mirror a glossy ray. Uniforms: six per path and round (three for the
light sample, two for the direction, one for roulette), drawn by the caller from the task's stream.
"""

import math

import numpy as np

from ..geometry.aggregate import closest_hit, surface_at
from ..geometry.embree import ray_storage
from ..geometry.visibility import CAMERA, DIFFUSE, GLOSSY
from ..jit import ray_loop
from ..lights.sampler import pdf_at, select_at
from ..sampling.scalar import power_heuristic
from ..scene.materials import ABSORBER, LAMBERT, MIRROR
from .emission import emitted_into
from .lambertian import vertex

#: Russian roulette starts at this depth (vertices along the path), in both integrator drivers. Measured
#: on bench (g) (a grey room, rho = 0.5): from depth 5 the per-sample variance is 1.7x lower than from
#: depth 3, for about 15 % more rays (Mitsuba 3's path integrator also starts at 5).
ROULETTE_DEPTH = 5

#: Counters a round adds to, by position.
COUNTERS = ("rays", "lambert", "mirror", "light_rays", "shadow_rays", "truncated")


def eligible(cs):
    """Whether every path of the compiled scene ``cs`` can run in bounce rounds: no media, and every
    material an absorber, Lambertian or a mirror."""
    kinds = set(cs.kind[np.unique(cs.material_index)].tolist()) if len(cs.material_index) else set()
    return not cs.has_media and kinds <= {ABSORBER, LAMBERT, MIRROR}


def radiance(cs, origins, directions, rng, max_depth, roulette_floor, counters):
    """Spectral radiance (bins, m) arriving at ``origins`` along ``-directions`` (3, m), and truncation
    flags (m,), for a scene where :func:`eligible` holds; ``counters`` gets the ray counts."""
    m = origins.shape[1]
    bins = cs.bins
    L = np.zeros((bins, m))
    truncated = np.zeros(m, dtype=np.bool_)
    effects = cs.effects
    # The rays' state, compacted in place round by round (copies of the caller's arrays); a scene where
    # nothing scatters ends every path at its first hit and writes none of it.
    copy = np.array if effects.bounces else np.ascontiguousarray
    state = (copy(origins, dtype=np.float64), copy(directions, dtype=np.float64), np.ones((bins, m)),
             np.arange(m, dtype=np.int64), np.ones(m, dtype=np.bool_), np.zeros(m), np.zeros((3, m)),
             np.zeros((3, m)))
    lights = cs.lights
    n_cones, n_deltas = lights.n_cones, lights.n_deltas
    scratch = (np.zeros((lights.n_smooth + n_deltas, 1)), np.empty((n_cones, 3, 1)), np.empty((n_cones, 1)),
               np.zeros((len(lights.planes), 1)), np.empty((n_deltas, 3, 1)), np.empty((n_deltas, 1)),
               np.empty((n_deltas, 1)))
    counts = np.zeros(len(COUNTERS), dtype=np.int64)
    geometry, emission = cs.aggregate().tables(), cs.emission_tables
    reflectance = np.ascontiguousarray(cs.reflectance_T)
    kinds = np.ascontiguousarray(cs.kind, dtype=np.int64)
    live, depth = m, 0
    while live:
        u = rng.random((6, live)) if effects.bounces else np.zeros((6, 0))  # read only at vertices
        live = _round(geometry, emission, lights.tables, lights.n_smooth, bool(effects.light_sampling),
                      bool(effects.bounces), kinds, reflectance, depth, max_depth, float(roulette_floor), ROULETTE_DEPTH,
                      live, *state,
                      u, L, truncated, scratch, np.empty((bins, 1)), np.empty(bins), counts, ray_storage())
        depth += 1
    for name, count in zip(COUNTERS, counts):
        if count:
            counters[name] += int(count)
    return L, truncated


@ray_loop
def _round(geometry, emission, lights, n_smooth, light_sampling, bounces, kinds, reflectance, depth, max_depth,
           roulette_floor, roulette_depth, live, o, d, beta, path, specular, prev_pdf, prev_point, prev_front, u, L, truncated,
           scratch, contribution, seen, counts, storage):
    """One bounce of the ``live`` paths (state in the first ``live`` columns; see the module docstring);
    returns how many go on, their state compacted into the first columns."""
    prob, cone_axes, sin2, plane_omega, delta_w, delta_r, delta_f = scratch
    ray, ids, address = storage
    material = emission[0]
    bins = beta.shape[0]
    survivors = 0
    for i in range(live):
        p = path[i]
        ox, oy, oz, dx, dy, dz = o[0, i], o[1, i], o[2, i], d[0, i], d[1, i], d[2, i]
        counts[0] += 1
        mask = CAMERA if depth == 0 else (GLOSSY if specular[i] else DIFFUSE)
        t, prim, part = closest_hit(geometry, ox, oy, oz, dx, dy, dz, np.inf, mask, ray, ids, address)
        if emitted_into(geometry, emission, prim, part, mask, t, ox, oy, oz, dx, dy, dz, seen):
            w = 1.0
            if not specular[i] and n_smooth > 0 and light_sampling:
                qx, qy, qz = prev_point[0, i], prev_point[1, i], prev_point[2, i]
                select_at(lights, 0, qx, qy, qz, prev_front[0, i], prev_front[1, i], prev_front[2, i], 0.5 * math.pi,
                          True, prob, cone_axes, sin2, plane_omega, delta_w, delta_r, delta_f)
                w = power_heuristic(prev_pdf[i], pdf_at(lights, 0, qx, qy, qz, dx, dy, dz, prob, cone_axes, sin2))
            for b in range(bins):
                L[b, p] += beta[b, i] * seen[b] * w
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
        if dx * nx + dy * ny + dz * nz >= 0.0:
            nx, ny, nz = -nx, -ny, -nz  # the normal on the side the ray arrived from
        if kind == LAMBERT:
            counts[1] += 1
            wx, wy, wz, pdf, light_rays, shadow_rays = vertex(
                geometry, emission, lights, n_smooth, light_sampling, px, py, pz, nx, ny, nz, offset, reflectance,
                mat, u, i, 0, scratch, contribution, seen, storage)
            counts[3] += light_rays
            counts[4] += shadow_rays
            for b in range(bins):
                L[b, p] += beta[b, i] * contribution[b, 0]
            delta = False
        else:  # MIRROR
            counts[2] += 1
            c = 2.0 * (dx * nx + dy * ny + dz * nz)
            wx, wy, wz, pdf, delta = dx - c * nx, dy - c * ny, dz - c * nz, 0.0, True
        q, largest = 1.0, 0.0
        for b in range(bins):
            largest = max(largest, beta[b, i] * reflectance[b, mat])
        if depth + 1 >= roulette_depth:
            q = min(max(largest, roulette_floor), 1.0)
            if not u[5, i] < q:
                continue
        if not largest > 0.0:
            continue
        j = survivors
        survivors += 1
        for b in range(bins):
            beta[b, j] = beta[b, i] * reflectance[b, mat] / q
        o[0, j], o[1, j], o[2, j] = px + nx * offset, py + ny * offset, pz + nz * offset
        d[0, j], d[1, j], d[2, j] = wx, wy, wz
        path[j], specular[j], prev_pdf[j] = p, delta, pdf
        prev_point[0, j], prev_point[1, j], prev_point[2, j] = px, py, pz
        prev_front[0, j], prev_front[1, j], prev_front[2, j] = nx, ny, nz
    return survivors
