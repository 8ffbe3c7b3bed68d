"""Emission seen along a ray: what an emitter's face, the background or a sun sends back along it.

One lookup, :func:`radiance_seen`, over the compiled scene's emission tables
(:attr:`CompiledScene.emission_tables <etendue.engine.scene.compiled.CompiledScene.emission_tables>`):
a ray that met primitive ``prim`` sees its material's radiance (W/m^2/sr/nm per bin) if the material
emits and the ray arrives on its emitting face (the front, against the geometric normal, or either face
if two-sided), times its spread's attenuation along the ray (:func:`spread_attenuation`) and its emission
textures there (:func:`~etendue.engine.textures.table.emission_factor`);
a ray that met nothing sees the background plus every sun whose cone holds its direction, each where
its visibility word shares a bit with the ray's mask (:mod:`~etendue.engine.geometry.visibility`; the
primitives a ray does not see it has not met).
:func:`emitted_into` finds the normal itself (kernels that hold only the hit), :func:`emitted` runs the
lookup over a batch of :class:`~etendue.engine.scene.compiled.Hits`.
"""

import math

import numpy as np

from ..geometry.aggregate import surface_at
from ..geometry.visibility import EVERY
from ..jit import kernel_array, per_ray, ray_loop
from ..textures.table import emission_factor, emission_textured


@per_ray
def radiance_seen(emission, prim, part, mask, px, py, pz, dx, dy, dz, nx, ny, nz, out):
    """Radiance (bins) arriving back along a ray of direction d and visibility ``mask`` from its hit on
    ``prim`` (triangle ``part``, world point p) with geometric normal n (or from infinity where prim <
    0), written into ``out``; returns whether any is non-zero."""
    material, emits, two_sided, radiance, background = emission[0], emission[1], emission[2], emission[3], \
        emission[4]
    sun_axis, sun_sin2, sun_radiance, sun_word, textures = emission[5], emission[6], emission[7], emission[8], \
        emission[11]
    bins = out.shape[0]
    for b in range(bins):
        out[b] = 0.0
    if prim < 0:
        seen = False
        if emission[10][0] & mask:
            for b in range(bins):
                out[b] = background[b]
                seen = seen or background[b] != 0.0
        for s in range(sun_sin2.shape[0]):
            if not sun_word[s] & mask:
                continue
            ex, ey, ez = dx - sun_axis[s, 0], dy - sun_axis[s, 1], dz - sun_axis[s, 2]
            if 0.25 * (ex * ex + ey * ey + ez * ez) <= sun_sin2[s] or sun_sin2[s] >= 1.0:
                for b in range(bins):
                    out[b] += sun_radiance[s, b]
                seen = True
        return seen
    m = material[prim]
    if not emits[m] or not (two_sided[m] or dx * nx + dy * ny + dz * nz < 0.0):
        return False
    spread = emission[12]
    factor = 1.0
    if spread[m, 1] > 0.0:  # a spread: the soft-box attenuation f(theta) of the leaving direction -d
        factor = spread_attenuation(spread[m, 0], spread[m, 1], abs(dx * nx + dy * ny + dz * nz))
        if not factor > 0.0:
            return False
    for b in range(bins):
        out[b] = radiance[m, b] * factor
    if emission_textured(textures, m):
        emission_factor(textures, m, np.int64(prim), np.int64(part), px, py, pz, out)  # int64s: one compiled call
    return True


@per_ray
def spread_attenuation(tan_h, normalisation, cos):
    """f(theta) = max(tan h - tan theta, 0) x normalisation of an emission spread
    (:func:`~etendue.engine.scene.materials.spread_profile`) at |cos theta| = ``cos`` from the normal;
    tan theta = sqrt((1 - cos)(1 + cos)) / cos (no cancellation near the normal)."""
    if not cos > 0.0:
        return 0.0
    return max((tan_h - math.sqrt(max((1.0 - cos) * (1.0 + cos), 0.0)) / cos) * normalisation, 0.0)


@per_ray
def emitted_into(geometry, emission, prim, part, mask, t, ox, oy, oz, dx, dy, dz, out):
    """:func:`radiance_seen` of the ray o + t d of visibility ``mask`` that met ``prim`` (``part``) at
    ``t``; the normal is looked up only where a one-sided emitter or a spread needs it."""
    nx, ny, nz = 0.0, 0.0, 0.0
    px, py, pz = ox + t * dx, oy + t * dy, oz + t * dz
    if prim >= 0 and emission[1][emission[0][prim]] and (not emission[2][emission[0][prim]]
                                                         or emission[12][emission[0][prim], 1] > 0.0):
        nx, ny, nz, _ = surface_at(geometry, prim, part, px, py, pz)
    return radiance_seen(emission, prim, part, mask, px, py, pz, dx, dy, dz, nx, ny, nz, out)


@ray_loop
def _seen(emission, prim, part, mask, points, directions, normals, value, out):
    for i in range(prim.shape[0]):
        if radiance_seen(emission, prim[i], part[i], mask[i], points[0, i], points[1, i], points[2, i],
                         directions[0, i], directions[1, i], directions[2, i], normals[0, i], normals[1, i],
                         normals[2, i], out):
            for b in range(out.shape[0]):
                value[b, i] = out[b]


def emitted(cs, directions, hits, mask=EVERY):
    """Radiance (bins, m) arriving back along each ray (unit ``directions`` (3, m), visibility ``mask``:
    one or (m,)) from its first hit (``hits``), or from infinity."""
    m = directions.shape[1]
    value = np.zeros((cs.bins, m))
    mask = kernel_array(mask, (m,), np.int64)
    _seen(cs.emission_tables, np.ascontiguousarray(hits.prim, dtype=np.int64),
          np.ascontiguousarray(hits.part, dtype=np.int64), mask, np.ascontiguousarray(hits.point, dtype=np.float64),
          np.ascontiguousarray(directions, dtype=np.float64), np.ascontiguousarray(hits.normal, dtype=np.float64),
          value, np.empty(cs.bins))
    return value
