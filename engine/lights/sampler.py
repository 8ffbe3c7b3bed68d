"""The light sampler: one emitter and a direction towards it per shading point, and the light pdf (1/sr)
of any direction. Points in m, directions unit (3, m) arrays; the emitters are the candidates every
:class:`~etendue.engine.lights.base.Light` of the scene binds to (:mod:`.base`), their bin values per nm.

The :class:`LightSampler` samples a direction towards one emitter per shading point:

* flat emitters (a :class:`~etendue.engine.geometry.shapes.Disk` or
  :class:`~etendue.engine.geometry.shapes.Rectangle` under any affine transform: :class:`PlanarTarget`)
  by a point uniform over their world area, which in solid angle has the density
  p(w) = t^2 / (A |cos theta_e|) (t the distance along w to the emitter, theta_e the angle to its
  normal) where w meets the emitter's front (or either face, two-sided), 0 elsewhere;
* every other targeted emitter by the *projection method*: it is wrapped in its bounding sphere, and the
  cone subtending that sphere is sampled uniformly (exact for a sphere, and for a distant light of finite
  size, which is its own cone);
* delta lights (points, spots, delta suns) by their one direction.

An emitter is chosen with selection probability s_k proportional to (its solid angle x its largest
radiance) — the cone's solid angle, or min(2 pi, A cos theta_e / d^2) from the centre of a flat one —
or (intensity / r^2) for deltas, among those that can reach the acceptance (a surface's hemisphere or
an observer's cone). The light-sampling pdf of a direction w is the sum over all non-delta emitters,
``p_light(w) = sum_k s_k p_k(w)``, not only the one that was sampled.
"""

from dataclasses import dataclass

import numpy as np

from ..geometry.vectors import angle_between, dot
from ..sampling import warps
from .base import BoundingSpheres, DistantCones, DistantDeltas, PointDeltas
from .planar import PlanarTarget


def _as_axis(a):
    """A per-point (3, m) axis, or a fixed one as (3,) (stored as (3, 1))."""
    return a[:, 0] if a.shape[1] == 1 else a


class LightSampler:
    """Chooses an emitter and a direction towards it, and evaluates the light pdf of any direction.

    Built by the compiled scene for one band. Candidates are, in order: targeted emitting primitives
    (bounding spheres), finite distant lights (fixed cones), flat targeted emitters (:class:`PlanarTarget`),
    point/spot lights and delta distant lights; the first ``n_smooth`` have solid-angle densities.
    The acceptance of a sampling point is a cone (``axis`` (3, m) or (3,), half-angle ``acceptance``,
    a number or one per point): pi/2 for a surface's hemisphere, pi for a surface that also transmits,
    the fibre's acceptance angle for a fibre. Points and directions
    are (3, m) structure-of-arrays.

    The candidates are named records (:mod:`.base`): ``spheres`` (:class:`BoundingSpheres`), ``suns``
    (:class:`DistantCones`), ``point_lights`` (:class:`PointDeltas`), ``delta_suns``
    (:class:`DistantDeltas`) and ``planes`` (a list of :class:`PlanarTarget`).
    """

    @classmethod
    def bind(cls, lights, emission_bins, bins):
        """The sampler of ``lights`` (:class:`~etendue.engine.lights.base.Light`) for one band: each binds to
        its candidate (see :meth:`Light.bind <etendue.engine.lights.base.Light.bind>`), kept in the
        order given within each kind; ``bins`` is the number of values rays carry."""
        candidates = [light.bind(emission_bins) for light in lights]

        def rows(kind):
            return kind.stack([c for c in candidates if type(c) is kind], bins)

        planes = [c for c in candidates if isinstance(c, PlanarTarget)]
        return cls(rows(BoundingSpheres), rows(DistantCones), rows(PointDeltas), rows(DistantDeltas), planes)

    def __init__(self, spheres, suns, point_lights, delta_suns, planes=()):
        self.spheres, self.suns, self.point_lights, self.delta_suns = spheres, suns, point_lights, delta_suns
        self.planes = list(planes)
        self.bins = point_lights.intensity.shape[1]
        self.n_cones = len(spheres) + len(suns)
        self.n_smooth = self.n_cones + len(self.planes)
        self.n_deltas = len(point_lights) + len(delta_suns)
        self.cone_scale = np.concatenate([spheres.scale, suns.scale])

    @property
    def empty(self):
        return self.n_smooth + self.n_deltas == 0

    def _cones(self, points):
        """Per-point cones of every cone candidate: lists of axes (3, m) and sin2_half (m,).

        A point inside (or on) a target's bounding sphere gets sin2_half = 0 for it: the projection
        method has no cone to offer there, so the candidate is not selected and directions towards it
        are left to the other strategy (BSDF or observer sampling), which keeps the estimate unbiased.
        """
        m = points.shape[1]
        axes, sin2 = [], []
        for centre, radius in zip(self.spheres.centres, self.spheres.radii):
            axis, s2, inside = warps.sphere_subtended_cone(points, centre, radius)
            axes.append(axis)
            sin2.append(np.where(inside, 0.0, s2))
        for axis, s2 in zip(self.suns.axes, self.suns.sin2_half):
            axes.append(axis[:, None])
            sin2.append(np.full(m, s2))
        return axes, sin2

    def delta_geometry(self, points):
        """Per delta light: unit directions (3, m), distances (m,) and incident value (bins, m).

        The value is I(lambda) x spot / r^2 for points and E(lambda) for delta suns: multiplied by the
        receiver's cosine it is the irradiance (W/m^2/nm) the light delivers.
        """
        m = points.shape[1]
        out = []
        lamps = self.point_lights
        for position, axis, spot, intensity in zip(lamps.positions, lamps.axes, lamps.spots, lamps.intensity):
            diff = position[:, None] - points
            r = np.sqrt(dot(diff, diff))
            safe = np.where(r > 0, r, 1.0)
            w = diff / safe
            scale = np.where(r > 0, 1.0 / (safe * safe), 0.0)
            if spot is not None:
                scale = scale * spot.relative_intensity(-dot(w, axis[:, None]))
            out.append((w, r, intensity[:, None] * scale))
        for axis, irradiance in zip(self.delta_suns.axes, self.delta_suns.irradiance):
            out.append((np.broadcast_to(axis[:, None], (3, m)), np.full(m, np.inf),
                        np.broadcast_to(irradiance[:, None], (len(irradiance), m))))
        return out

    def _selection(self, points, axis, acceptance, with_deltas):
        """Selection probabilities (candidates, m) and the per-candidate geometry they came from."""
        axis = axis[:, None] if axis.ndim == 1 else axis
        cone_axes, sin2 = self._cones(points)
        weights = []
        for k, (a, s2) in enumerate(zip(cone_axes, sin2)):
            half = 2.0 * np.arcsin(np.sqrt(np.minimum(s2, 1.0)))
            visible = angle_between(a, axis) < half + acceptance
            weights.append(np.where(visible, warps.cone_solid_angle(s2) * self.cone_scale[k], 0.0))
        plane_omega = []
        for plane in self.planes:
            # Reachable unless its bounding sphere, seen from outside, lies wholly beyond the acceptance.
            a, s2, inside = warps.sphere_subtended_cone(points, plane.centre, plane.bounding_radius)
            half = 2.0 * np.arcsin(np.sqrt(np.minimum(s2, 1.0)))
            visible = inside | (angle_between(a, axis) < half + acceptance)
            omega = plane.solid_angle_estimate(points)
            plane_omega.append(omega)
            weights.append(np.where(visible, omega * plane.scale, 0.0))
        deltas = self.delta_geometry(points) if with_deltas and self.n_deltas else []
        for w, _, value in deltas:
            accepted = angle_between(w, axis) < acceptance
            weights.append(np.where(accepted, value.max(axis=0) * np.abs(dot(w, axis)), 0.0))
        m = points.shape[1]
        prob = np.array(weights).reshape(len(weights), m)
        total = prob.sum(axis=0)
        prob = np.divide(prob, total, out=np.zeros_like(prob), where=total > 0)
        return Selection(prob, cone_axes, sin2, points, plane_omega, deltas)

    def pdf_given(self, selection, directions):
        """Light-sampling solid-angle pdf (1/sr) of ``directions`` (3, m) from the points a
        :class:`Selection` (from :meth:`sample`) was built at.

        Sum over non-delta candidates of s_k p_k(w): s_k 1[w in C_k] / Omega_k for cones, s_k t^2 /
        (A |cos theta_e|) for flat emitters (:meth:`PlanarTarget.pdf`), with the selection probabilities
        that :meth:`sample` used at those points.
        """
        total = np.zeros(directions.shape[1])
        for k in range(self.n_cones):
            s2, prob = selection.sin2[k], selection.prob[k]
            inside = warps.in_cone(directions, _as_axis(selection.cone_axes[k]), s2) & (prob > 0)
            omega = warps.cone_solid_angle(s2)
            total += np.where(inside, prob / np.where(inside, omega, 1.0), 0.0)
        for j, plane in enumerate(self.planes):
            prob = selection.prob[self.n_cones + j]
            rows = np.flatnonzero(prob > 0)
            if rows.size:
                total[rows] += prob[rows] * plane.pdf(selection.points[:, rows], directions[:, rows])
        return total

    def sample(self, u, points, axis, acceptance, with_deltas=True):
        """Sample one emitter per point and a direction towards it.

        ``u`` is (3, m) uniforms. Returns a :class:`LightSample`: for cone candidates the direction
        and the total light pdf of that direction; for delta candidates the direction, distance,
        incident value (see :meth:`delta_geometry`) and the selection probability; ``valid`` is False
        where no emitter is visible.
        """
        selection = self._selection(points, axis, acceptance, with_deltas)
        prob = selection.prob
        m = points.shape[1]
        if prob.shape[0] == 0:
            prob = np.zeros((1, m))  # no candidate at all: one empty slot keeps the shapes simple
        cdf = np.cumsum(prob, axis=0)
        valid = cdf[-1] > 0
        choice = np.minimum((cdf < u[0] * cdf[-1]).sum(axis=0), prob.shape[0] - 1)
        chosen = np.take_along_axis(prob, choice[None, :], axis=0)[0]
        directions = np.zeros((3, m))
        distance = np.full(m, np.inf)
        delta_value = np.zeros((self.bins, m))
        for k in range(self.n_cones):
            rows = np.flatnonzero(valid & (choice == k))
            if rows.size:
                a = _as_axis(selection.cone_axes[k])
                a = a[:, rows] if a.ndim == 2 else a
                directions[:, rows] = warps.sample_cone_about(u[1:, rows], a, selection.sin2[k][rows])
        for j, plane in enumerate(self.planes):
            rows = np.flatnonzero(valid & (choice == self.n_cones + j))
            if rows.size:
                directions[:, rows] = plane.sample(u[1:, rows], points[:, rows])
        for j, (w, r, value) in enumerate(selection.deltas):
            rows = np.flatnonzero(valid & (choice == self.n_smooth + j))
            if rows.size:
                directions[:, rows] = w[:, rows]
                distance[rows] = r[rows]
                delta_value[:, rows] = value[:, rows]
        is_delta = valid & (choice >= self.n_smooth)
        pdf = self.pdf_given(selection, directions)
        return LightSample(valid, is_delta, directions, pdf, distance, delta_value, chosen, selection)


@dataclass
class LightSample:
    """One light sample per point: see :meth:`LightSampler.sample`. Vectors (3, m), values (bins, m)."""

    valid: np.ndarray
    is_delta: np.ndarray
    direction: np.ndarray
    pdf: np.ndarray
    distance: np.ndarray
    delta_value: np.ndarray
    selection: np.ndarray
    selection_state: "Selection"


@dataclass
class Selection:
    """Per-point candidate cones, flat emitters' solid-angle estimates and selection probabilities, at
    the shading ``points`` (3, m) (reused to evaluate pdfs)."""

    prob: np.ndarray
    cone_axes: list
    sin2: list
    points: np.ndarray
    plane_omega: list
    deltas: list

    def take(self, index):
        """The selection at points ``index`` only (what :meth:`LightSampler.pdf_given` needs)."""
        axes = [a if a.shape[1] == 1 else a[:, index] for a in self.cone_axes]
        return Selection(self.prob[:, index], axes, [s2[index] for s2 in self.sin2], self.points[:, index],
                         [o[index] for o in self.plane_omega], [])

    def solid_angles(self):
        """Per non-delta candidate, the solid angle (m,) it was weighted by: cones exactly, flat
        emitters by their estimate."""
        return [warps.cone_solid_angle(s2) for s2 in self.sin2] + list(self.plane_omega)
