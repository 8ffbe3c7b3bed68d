"""Rays between path vertices in scenes with media: index-matched boundaries and media along the way.

Index-matched boundaries (materials with an interior medium and no BSDF) are crossed without making
a vertex: the ray goes on in the same direction in the medium on the far side. Inside media, the
segment up to the next surface adds its emission in closed form and attenuates the throughput, or,
in scattering media, ends at a sampled collision (:class:`~etendue.engine.media.medium.MediaTables`).
"""

from dataclasses import dataclass

import numpy as np

from ..geometry.vectors import dot
from ..geometry.visibility import EVERY
from ..scene.compiled import Hits


def medium_after_crossing(cs, mat, directions, normals, medium):
    """Medium ids (k,) of rays leaving surfaces of materials ``mat`` along ``directions``: the
    interior where a boundary is entered (against its normal), the exterior where it is left, the
    same medium ``medium`` (k,) where the surface is no boundary."""
    entering = dot(directions, normals) < 0
    crossed = np.where(entering, cs.interior[mat], cs.exterior[mat])
    return np.where(cs.boundary[mat], crossed, medium)


def lead(offset, directions, normals):
    """Length (k,) along ``directions`` from a surface to an origin spawned ``offset`` off it along
    its normal: the medium between them, which the next segment adds so that offsets lose none
    (at most 1e3 offsets, for directions within 1e-3 of the surface's plane)."""
    # Capped at 1e3 offsets: a direction that grazes the surface would otherwise give an infinite lead.
    return np.where(offset > 0, offset / np.maximum(np.abs(dot(directions, normals)), 1e-3), 0.0)


def _cross_null(cs, hits, rows, directions, medium):
    """Origins, media and leads of rays continuing through the null boundaries they hit at ``rows``."""
    n = hits.normal[:, rows]
    mat = cs.material_index[hits.prim[rows]]
    new_medium = medium_after_crossing(cs, mat, directions, n, medium)
    offset = hits.offset[rows]
    side = np.where(dot(directions, n) < 0, -offset, offset)
    return hits.point[:, rows] + n * side, new_medium, lead(offset, directions, n)


@dataclass
class Segments:
    """Where each ray's segment ended: ``hits`` at surfaces (prim -1: escaped or collided),
    ``collided`` (m,) bool and the collision ``point`` (3, m); ``fluorescent``: the segments crossed
    in fluorescent media (rows, media, starts, directions, lengths, throughputs at their starts), or
    None (see :func:`~etendue.engine.media.fluorescence.add_emission`)."""

    hits: Hits
    collided: np.ndarray
    point: np.ndarray
    fluorescent: tuple = None


def traverse(cs, rng, origins, directions, medium, beta, L, path, counters, leads, mask=None):
    """Follow rays of visibility ``mask`` ((m,); None: every kind) to their next vertex (a surface they
    see that is not a null boundary, or a collision).

    ``medium`` (m,) ids, updated in place at null crossings; ``beta`` (bins, m) throughputs, multiplied
    in place by the media's transmittance or collision weights; medium emission along the way is added
    to ``L[:, path]`` with the throughput it was reached with. ``leads`` (m,): see :func:`lead`.
    """
    m = origins.shape[1]
    media = cs.media
    t, prim, part = np.full(m, np.inf), np.full(m, -1, dtype=np.int64), np.zeros(m, dtype=np.int64)
    point, normal, offset = np.zeros((3, m)), np.zeros((3, m)), np.zeros(m)
    collided, collision = np.zeros(m, dtype=bool), np.zeros((3, m))
    active, o = np.arange(m), origins
    fluorescent = []
    mask = np.full(m, EVERY) if mask is None else np.asarray(mask)
    while active.size:
        d = directions[:, active]
        hits = cs.intersect(o, d, mask=mask[active])
        med = medium[active]
        stopped = np.zeros(active.size, dtype=bool)
        inside = np.flatnonzero(media.present[med])
        if inside.size:
            at, mm = active[inside], med[inside]
            ahead = leads[inside]
            length = hits.t[inside] + ahead
            start = o[:, inside] - ahead * d[:, inside]  # the segment begins at the surface behind o
            L[:, path[at]] += beta[:, at] * media.emitted(mm, length, start, d[:, inside])
            glowing = np.flatnonzero(media.fluorescent[mm])
            if glowing.size and cs.fluorescence:
                fluorescent.append((at[glowing], mm[glowing], start[:, glowing], d[:, inside[glowing]],
                                    length[glowing], beta[:, at[glowing]].copy()))
            scatters = media.scatters[mm]
            absorbing = ~scatters
            beta[:, at[absorbing]] *= media.transmittance(mm[absorbing], length[absorbing])
            s = np.flatnonzero(scatters)
            if s.size:
                hit, distance, weight = media.sample_distance(mm[s], length[s], rng.random((2, s.size)))
                beta[:, at[s]] *= weight
                c = inside[s[hit]]
                stopped[c] = True
                collided[active[c]] = True
                collision[:, active[c]] = o[:, c] + (distance[hit] - ahead[s[hit]]) * d[:, c]
        null = (hits.prim >= 0) & cs.prim_null[np.maximum(hits.prim, 0)] & ~stopped
        done = np.flatnonzero(~null & ~stopped)
        rows = active[done]
        t[rows], prim[rows], part[rows] = hits.t[done], hits.prim[done], hits.part[done]
        point[:, rows], normal[:, rows], offset[rows] = hits.point[:, done], hits.normal[:, done], hits.offset[done]
        cross = np.flatnonzero(null)
        if cross.size:
            counters["boundary_crossings"] += cross.size
            o, medium[active[cross]], leads = _cross_null(cs, hits, cross, d[:, cross], med[cross])
        active = active[cross]
    records = None
    if fluorescent:
        records = tuple(np.concatenate(parts, axis=-1) for parts in zip(*fluorescent))
    return Segments(Hits(t, prim, part, point, normal, offset), collided, collision, records)


def light_ray(cs, origins, directions, medium, leads, t_max=None, mask=None):
    """First hit beyond null boundaries within ``t_max`` (default inf) among what rays of visibility
    ``mask`` ((m,); None: every kind) see, and the transmittance (bins, m) of the media crossed on the
    way there (or to t_max).

    Used by light sampling and shadow rays: their radiance is what the ray meets first, attenuated.
    ``leads`` (m,): see :func:`lead`.
    """
    m = origins.shape[1]
    remaining = np.full(m, np.inf) if t_max is None else np.array(t_max, dtype=np.float64, copy=True)
    transmittance = np.ones((cs.bins, m))
    t, prim, part = np.full(m, np.inf), np.full(m, -1, dtype=np.int64), np.zeros(m, dtype=np.int64)
    point, normal, offset = np.zeros((3, m)), np.zeros((3, m)), np.zeros(m)
    active, o, medium = np.arange(m), origins, np.array(medium, copy=True)
    mask = np.full(m, EVERY) if mask is None else np.asarray(mask)
    while active.size:
        d = directions[:, active]
        hits = cs.intersect(o, d, remaining[active], mask=mask[active])
        med = medium[active]
        inside = np.flatnonzero(cs.media.present[med])
        if inside.size:
            length = np.minimum(hits.t[inside], remaining[active[inside]]) + leads[inside]
            transmittance[:, active[inside]] *= cs.media.transmittance(med[inside], length)
        null = (hits.prim >= 0) & cs.prim_null[np.maximum(hits.prim, 0)]
        done = np.flatnonzero(~null)
        rows = active[done]
        t[rows], prim[rows], part[rows] = hits.t[done], hits.prim[done], hits.part[done]
        point[:, rows], normal[:, rows], offset[rows] = hits.point[:, done], hits.normal[:, done], hits.offset[done]
        cross = np.flatnonzero(null)
        if cross.size:
            remaining[active[cross]] -= hits.t[cross]
            o, medium[active[cross]], leads = _cross_null(cs, hits, cross, d[:, cross], med[cross])
        active = active[cross]
    return Hits(t, prim, part, point, normal, offset), transmittance
