"""The Lambertian fast path as one compiled stage: next-event estimation and cosine sampling at every
Lambertian vertex of a bounce, in one kernel (shadow rays traced from inside it).

At a vertex with reflectance rho (per bin) and the normal ``front`` on the side the ray arrived from:

* next-event estimation (light sampling, :class:`~etendue.engine.lights.sampler.LightSampler` over the
  front hemisphere): a direction w towards one emitter; its contribution is
  ``rho cos / pi * L_e(w) * w_l / p_light`` with ``w_l`` Veach's power heuristic against the cosine
  density ``cos / pi``, and L_e whatever the light ray meets first (an emitter's front, or either face
  if two-sided, the background, a sun, or nothing); a delta light contributes
  ``rho cos / pi * E / s`` where its shadow ray, stopped just short of the light, meets nothing;
* BSDF sampling: the next direction from the cosine density, pdf cos / pi, throughput factor rho.

Visibility (:mod:`~etendue.engine.geometry.visibility`): light rays are light rays of a diffuse
vertex; a delta light lights the vertex only if its word has the DIFFUSE bit, and its shadow ray meets
only what casts shadows (nothing where the light casts none).

Rays leave ``point + front * offset``. Uniforms: five per vertex (three for the light sample, two for
the direction). Emission and environment tables: :attr:`CompiledScene.emission_tables
<etendue.engine.scene.compiled.CompiledScene.emission_tables>`. Scenes with media
take the general stage of :mod:`~etendue.engine.integrator.path` (their light rays cross media).
"""

import math

import numpy as np

from ..geometry.aggregate import closest_hit
from ..geometry.embree import ray_storage
from ..geometry.visibility import DIFFUSE, SHADOW, light_ray
from ..jit import per_vertex, ray_loop
from ..lights.sampler import draw_at, pdf_at, select_at
from ..sampling.scalar import cosine_hemisphere, frame_to_world, power_heuristic
from .emission import emitted_into

_LIGHT_RAY = light_ray(DIFFUSE)


def scatter(geometry, emission, sampler, light_sampling, point, front, offset, rho, u, contribution, direction,
            pdf, counts):
    """The Lambertian stage over k vertices: ``point``, ``front`` (3, k), ``offset`` (k,) (m), ``rho``
    (bins, k), ``u`` (5, k) uniforms; ``sampler`` the scene's
    :class:`~etendue.engine.lights.sampler.LightSampler`. Writes the light-sampled ``contribution``
    (bins, k) (radiance units, to be multiplied by the path throughput; 0 without ``light_sampling``),
    the sampled ``direction`` (3, k) and its ``pdf`` (k,) (1/sr); ``counts`` gets the light rays [0] and
    shadow rays [1] traced. Returns the light selection at the vertices (prob, cone axes, sin2, flat
    emitters' solid angles), which weights the next vertex's emission by MIS.
    """
    k = point.shape[1]
    n_cones, n_planes, n_deltas = sampler.n_cones, len(sampler.planes), sampler.n_deltas
    selection = (np.zeros((sampler.n_smooth + n_deltas, k)), np.empty((n_cones, 3, k)), np.empty((n_cones, k)),
                 np.zeros((n_planes, k)))
    deltas = np.empty((n_deltas, 3, k)), np.empty((n_deltas, k)), np.empty((n_deltas, k))
    _vertices(geometry, emission, sampler.tables, sampler.n_smooth, bool(light_sampling), point, front, offset, rho,
              u, *selection, *deltas, contribution, direction, pdf, counts, np.empty(rho.shape[0]), *ray_storage())
    return selection


@ray_loop
def _vertices(geometry, emission, lights, n_smooth, light_sampling, point, front, offset, rho, u, prob, cone_axes,
              sin2, plane_omega, delta_w, delta_r, delta_f, contribution, direction, pdf, counts, seen, ray, ids,
              address):
    """:func:`vertex` at each of the k vertices (see :func:`scatter`; ``delta_*`` and ``seen`` (bins,)
    scratch)."""
    for i in range(point.shape[1]):
        dx, dy, dz, pdf[i], _, light_rays, shadow_rays = vertex(
            geometry, emission, lights, n_smooth, light_sampling, point[0, i], point[1, i], point[2, i], front[0, i],
            front[1, i], front[2, i], offset[i], rho, i, u, i, i,
            (prob, cone_axes, sin2, plane_omega, delta_w, delta_r, delta_f), contribution, seen, (ray, ids, address))
        direction[0, i], direction[1, i], direction[2, i] = dx, dy, dz
        counts[0] += light_rays
        counts[1] += shadow_rays


@per_vertex
def vertex(geometry, emission, lights, n_smooth, light_sampling, px, py, pz, nx, ny, nz, offset, rho, r, u, j, i,
           selection, contribution, seen, storage):
    """One Lambertian vertex at p with front normal n and spawn offset (m), reflectance column ``r`` of
    ``rho`` (bins, .), uniforms ``u[0:5, j]``: writes the light selection into column ``i`` of the
    ``selection`` arrays (prob, cone axes, sin2, plane omegas, delta directions, distances, factors) and
    the light-sampled contribution into column ``i`` of ``contribution`` (bins, .); returns the
    cosine-sampled direction (x, y, z), its pdf and its light-sampling pdf under this selection (1/sr;
    0 without ``light_sampling``: the power heuristic's other density where that direction meets an
    emitter) and the light and shadow rays traced (0 or 1 each). ``storage``: :func:`~etendue.engine.geometry.embree.ray_storage`."""
    prob, cone_axes, sin2, plane_omega, delta_w, delta_r, delta_f = selection
    ray, ids, address = storage
    u0, u1, u2, u3, u4 = u[0, j], u[1, j], u[2, j], u[3, j], u[4, j]
    bins = contribution.shape[0]
    delta_values = lights[23]
    ox, oy, oz = px + nx * offset, py + ny * offset, pz + nz * offset
    for b in range(bins):
        contribution[b, i] = 0.0
    light_rays, shadow_rays = 0, 0
    select_at(lights, i, px, py, pz, nx, ny, nz, 0.0, 1.0, True, prob, cone_axes, sin2, plane_omega, delta_w,
              delta_r, delta_f)
    valid, c, chosen, wx, wy, wz, distance = draw_at(lights, n_smooth, i, u0, u1, u2, px, py, pz, prob, cone_axes,
                                                      sin2, delta_w, delta_r)
    cos = wx * nx + wy * ny + wz * nz
    smooth = c < n_smooth
    light_pdf = pdf_at(lights, i, px, py, pz, wx, wy, wz, prob, cone_axes, sin2) if smooth else 0.0
    if light_sampling and valid and cos > 0.0 and (light_pdf > 0.0 or not smooth):
        # A light ray sees what it meets first; a delta light's shadow ray stops just short of it.
        t_max = np.inf if smooth or not math.isfinite(distance) else distance * (1.0 - 1e-9)
        mask = _LIGHT_RAY if smooth else SHADOW & emission[9][c - n_smooth]
        t, prim, part = closest_hit(geometry, ox, oy, oz, wx, wy, wz, t_max, mask, ray, ids, address)
        f = cos / math.pi
        if smooth:
            light_rays = 1
            if emitted_into(geometry, emission, prim, part, mask, t, ox, oy, oz, wx, wy, wz, seen):
                scale = f * power_heuristic(light_pdf, f) / light_pdf
                for b in range(bins):
                    contribution[b, i] = rho[b, r] * seen[b] * scale
        else:
            shadow_rays = 1
            e = c - n_smooth
            if prim < 0 and emission[9][e] & DIFFUSE:
                scale = f * delta_f[e, i] / chosen
                for b in range(bins):
                    contribution[b, i] = rho[b, r] * delta_values[e, b] * scale
    lx, ly, lz = cosine_hemisphere(u3, u4)
    dx, dy, dz = frame_to_world(lx, ly, lz, nx, ny, nz)
    bsdf_light_pdf = pdf_at(lights, i, px, py, pz, dx, dy, dz, prob, cone_axes, sin2) if light_sampling else 0.0
    return dx, dy, dz, lz / math.pi, bsdf_light_pdf, light_rays, shadow_rays
