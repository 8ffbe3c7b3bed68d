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

Selection, sampling and the pdf are compiled kernels (:mod:`etendue.engine.jit`) over flat tables the
sampler builds once from the records: one loop per shading point, no per-candidate numpy pass.
"""

import math
from dataclasses import dataclass

import numpy as np

from ..geometry.shapes import Disk
from ..jit import per_ray, ray_loop
from ..sampling import warps
from ..sampling.scalar import concentric_disk, frame_to_world, uniform_cone
from .base import BoundingSpheres, DistantCones, DistantDeltas, PointDeltas
from .planar import PlanarTarget

_DISK, _RECTANGLE = 0, 1


# Positions in LightSampler.tables (one tuple, read by the per-point functions below).
_SPHERE_CENTRE, _SPHERE_RADIUS, _SUN_AXIS, _SUN_SIN2, _CONE_SCALE = 0, 1, 2, 3, 4
_PLANE_CENTRE, _PLANE_NORMAL, _PLANE_AREA, _PLANE_BOUND, _PLANE_SCALE, _TWO_SIDED = 5, 6, 7, 8, 9, 10
_POINT_POSITION, _POINT_AXIS, _SPOT_OMC, _SPOT_BLEND, _POINT_MAX, _SUN_DELTA_AXIS, _SUN_MAX = 11, 12, 13, 14, 15, 16, 17
_PLANE_SHAPE, _PLANE_SIZE, _PLANE_LINEAR, _PLANE_OFFSET, _PLANE_INVERSE, _DELTA_VALUES = 18, 19, 20, 21, 22, 23


# Slack of the reachability test: a candidate within rounding of the acceptance's edge is kept (keeping
# one that cannot reach costs only efficiency; dropping one that can would bias).
_REACH_SLACK = 1e-12


@per_ray
def _reaches(ax, ay, az, s2, nx, ny, nz, cos_acc, sin_acc):
    """Whether a cone (unit axis a, half-angle h with sin^2(h/2) = ``s2``) meets an acceptance cone (unit
    axis n, half-angle acc given by its cosine and sine): angle(a, n) < h + acc, tested on cosines
    (cos h = 1 - 2 s2, sin h = 2 sqrt(s2 (1 - s2))), always true where h + acc >= pi."""
    s2 = min(s2, 1.0)
    cos_h = 1.0 - 2.0 * s2
    if cos_h <= -cos_acc:
        return True
    sin_h = 2.0 * math.sqrt(s2 * (1.0 - s2))
    return ax * nx + ay * ny + az * nz > cos_h * cos_acc - sin_h * sin_acc - _REACH_SLACK


@per_ray
def _subtended(px, py, pz, cx, cy, cz, radius):
    """Cone from a point that just contains a sphere (centre c): (axis x, y, z, sin^2(a/2), inside); see
    :func:`~etendue.engine.sampling.warps.sphere_subtended_cone`."""
    ax, ay, az = cx - px, cy - py, cz - pz
    d = math.sqrt(ax * ax + ay * ay + az * az)
    inside = d <= radius
    if d > 0.0:
        ax, ay, az = ax / d, ay / d, az / d
    else:
        ax, ay, az = 0.0, 0.0, 1.0
    if inside:
        return ax, ay, az, 1.0, True
    sin2_a = (radius / d) ** 2
    return ax, ay, az, 0.5 * (sin2_a / (1.0 + math.sqrt(1.0 - sin2_a))), False


@per_ray
def _plane_faces(lights, j, px, py, pz):
    """Whether flat emitter ``j`` shows an emitting face to the point (strictly off its plane)."""
    plane_centre, plane_normal = lights[_PLANE_CENTRE], lights[_PLANE_NORMAL]
    h = ((px - plane_centre[j, 0]) * plane_normal[j, 0] + (py - plane_centre[j, 1]) * plane_normal[j, 1]
         + (pz - plane_centre[j, 2]) * plane_normal[j, 2])
    return h != 0.0 if lights[_TWO_SIDED][j] else h > 0.0


@per_ray
def select_at(lights, i, px, py, pz, nx, ny, nz, cos_acc, sin_acc, with_deltas, prob, cone_axes, sin2, plane_omega,
              delta_w, delta_r, delta_f):
    """Selection at one point p with acceptance cone (axis n, half-angle acc given by ``cos_acc`` and
    ``sin_acc``: 0 and 1 for a surface's hemisphere), written into column
    ``i`` of: selection probabilities ``prob`` (candidates, m), cone axes (cones, 3, m) and sin^2(a/2)
    (cones, m), flat emitters' solid-angle estimates (planes, m), and per delta light its direction
    (deltas, 3, m), distance (deltas, m) and the factor (deltas, m) of its bin values (spot / r^2 for
    points, 1 for suns); see :class:`LightSampler`."""
    sphere_centre, sphere_radius, sun_axis, sun_sin2 = lights[0], lights[1], lights[2], lights[3]
    cone_scale, plane_centre, plane_normal, plane_area = lights[4], lights[5], lights[6], lights[7]
    plane_bound, plane_scale, point_position, point_axis = lights[8], lights[9], lights[11], lights[12]
    spot_omc, spot_blend, point_max, sun_delta_axis, sun_max = lights[13], lights[14], lights[15], lights[16], \
        lights[17]
    n_spheres, n_suns, n_planes = sphere_radius.shape[0], sun_sin2.shape[0], plane_area.shape[0]
    n_points, n_sun_deltas = point_position.shape[0], sun_delta_axis.shape[0]
    n_cones = n_spheres + n_suns
    n_deltas = n_points + n_sun_deltas
    n = n_cones + n_planes + (n_deltas if with_deltas else 0)
    for k in range(prob.shape[0]):
        prob[k, i] = 0.0
    for k in range(n_cones):
        if k < n_spheres:
            ax, ay, az, s2, inside = _subtended(px, py, pz, sphere_centre[k, 0], sphere_centre[k, 1],
                                                sphere_centre[k, 2], sphere_radius[k])
            if inside:
                s2 = 0.0  # no cone inside the bounding sphere: left to the other strategy
        else:
            ax, ay, az = sun_axis[k - n_spheres, 0], sun_axis[k - n_spheres, 1], sun_axis[k - n_spheres, 2]
            s2 = sun_sin2[k - n_spheres]
        cone_axes[k, 0, i], cone_axes[k, 1, i], cone_axes[k, 2, i] = ax, ay, az
        sin2[k, i] = s2
        if _reaches(ax, ay, az, s2, nx, ny, nz, cos_acc, sin_acc):
            prob[k, i] = 4.0 * math.pi * s2 * cone_scale[k]
    for j in range(n_planes):
        # Reachable unless its bounding sphere, seen from outside, lies wholly beyond the acceptance.
        ax, ay, az, s2, inside = _subtended(px, py, pz, plane_centre[j, 0], plane_centre[j, 1], plane_centre[j, 2],
                                            plane_bound[j])
        visible = inside or _reaches(ax, ay, az, s2, nx, ny, nz, cos_acc, sin_acc)
        dx, dy, dz = plane_centre[j, 0] - px, plane_centre[j, 1] - py, plane_centre[j, 2] - pz
        r2 = dx * dx + dy * dy + dz * dz
        omega = 0.0
        if r2 > 0.0 and _plane_faces(lights, j, px, py, pz):
            cos = abs(dx * plane_normal[j, 0] + dy * plane_normal[j, 1] + dz * plane_normal[j, 2])
            omega = min(plane_area[j] * cos / (r2 * math.sqrt(r2)), 2.0 * math.pi)
        plane_omega[j, i] = omega
        if visible:
            prob[n_cones + j, i] = omega * plane_scale[j]
    for j in range(n_deltas):
        if j < n_points:
            dx, dy, dz = point_position[j, 0] - px, point_position[j, 1] - py, point_position[j, 2] - pz
            r = math.sqrt(dx * dx + dy * dy + dz * dz)
            safe = r if r > 0.0 else 1.0
            wx, wy, wz = dx / safe, dy / safe, dz / safe
            f = 1.0 / (safe * safe) if r > 0.0 else 0.0
            omc = spot_omc[j]
            if omc >= 0.0:  # a spot: Cycles' smoothstep edge about the light's axis
                cos_t = -(wx * point_axis[j, 0] + wy * point_axis[j, 1] + wz * point_axis[j, 2])
                if not 1.0 - cos_t < omc:
                    f = 0.0
                elif spot_blend[j] != 0.0:
                    t = min(max((cos_t - (1.0 - omc)) / (omc * spot_blend[j]), 0.0), 1.0)
                    f *= t * t * (3.0 - 2.0 * t)
            peak = point_max[j]
        else:
            e = j - n_points
            wx, wy, wz = sun_delta_axis[e, 0], sun_delta_axis[e, 1], sun_delta_axis[e, 2]
            r, f, peak = np.inf, 1.0, sun_max[e]
        delta_w[j, 0, i], delta_w[j, 1, i], delta_w[j, 2, i] = wx, wy, wz
        delta_r[j, i], delta_f[j, i] = r, f
        if with_deltas and _reaches(wx, wy, wz, 0.0, nx, ny, nz, cos_acc, sin_acc):
            prob[n_cones + n_planes + j, i] = peak * f * abs(wx * nx + wy * ny + wz * nz)
    total = 0.0
    for k in range(n):
        total += prob[k, i]
    for k in range(n):
        prob[k, i] = prob[k, i] / total if total > 0.0 else 0.0


@per_ray
def _plane_pdf(lights, j, px, py, pz, wx, wy, wz):
    """Solid-angle density (1/sr) of flat emitter ``j``'s area sampling from a point along a unit
    direction: t^2 / (A |cos theta_e|) where the ray meets an emitting face, else 0."""
    plane_normal, plane_area, plane_shape, plane_size = lights[6], lights[7], lights[18], lights[19]
    plane_offset, plane_inverse = lights[21], lights[22]
    qx, qy, qz = px - plane_offset[j, 0], py - plane_offset[j, 1], pz - plane_offset[j, 2]
    inv = plane_inverse
    oz = inv[j, 2, 0] * qx + inv[j, 2, 1] * qy + inv[j, 2, 2] * qz
    dz = inv[j, 2, 0] * wx + inv[j, 2, 1] * wy + inv[j, 2, 2] * wz
    if dz == 0.0:
        return 0.0
    t = -oz / dz
    if not (t > 0.0 and math.isfinite(t)):
        return 0.0
    x = inv[j, 0, 0] * qx + inv[j, 0, 1] * qy + inv[j, 0, 2] * qz + t * (
        inv[j, 0, 0] * wx + inv[j, 0, 1] * wy + inv[j, 0, 2] * wz)
    y = inv[j, 1, 0] * qx + inv[j, 1, 1] * qy + inv[j, 1, 2] * qz + t * (
        inv[j, 1, 0] * wx + inv[j, 1, 1] * wy + inv[j, 1, 2] * wz)
    if plane_shape[j] == _DISK:
        hit = x * x + y * y <= plane_size[j, 0] ** 2
    else:
        hit = abs(x) <= 0.5 * plane_size[j, 0] and abs(y) <= 0.5 * plane_size[j, 1]
    cos = abs(wx * plane_normal[j, 0] + wy * plane_normal[j, 1] + wz * plane_normal[j, 2])
    # From a point that sees an emitting face, every ray that meets the emitter meets that face.
    if not (hit and cos > 0.0 and _plane_faces(lights, j, px, py, pz)):
        return 0.0
    return t * t / (plane_area[j] * cos)


@per_ray
def pdf_at(lights, i, px, py, pz, wx, wy, wz, prob, cone_axes, sin2):
    """Light-sampling pdf (1/sr) of the unit direction w from point p under the selection in column ``i``:
    sum_k s_k 1[w in C_k] / Omega_k over cones plus sum_j s_j p_j(w) over flat emitters."""
    n_cones, n_planes = sin2.shape[0], lights[_PLANE_AREA].shape[0]
    acc = 0.0
    for k in range(n_cones):
        s2, p = sin2[k, i], prob[k, i]
        if p > 0.0:
            dx, dy, dz = wx - cone_axes[k, 0, i], wy - cone_axes[k, 1, i], wz - cone_axes[k, 2, i]
            if 0.25 * (dx * dx + dy * dy + dz * dz) <= s2 or s2 >= 1.0:
                acc += p / (4.0 * math.pi * s2)
    for j in range(n_planes):
        p = prob[n_cones + j, i]
        if p > 0.0:
            acc += p * _plane_pdf(lights, j, px, py, pz, wx, wy, wz)
    return acc


@per_ray
def draw_at(lights, n_smooth, i, u0, u1, u2, px, py, pz, prob, cone_axes, sin2, delta_w, delta_r):
    """One candidate by ``u0`` against the cumulative selection in column ``i``, and a direction towards it
    by (u1, u2): uniform in the cone, uniform over a flat emitter's area, or a delta's own direction.
    Returns (valid, choice, chosen probability, direction x, y, z, distance (inf but for point lights))."""
    plane_shape, plane_size, plane_linear, plane_offset = lights[18], lights[19], lights[20], lights[21]
    n = prob.shape[0]
    n_cones = sin2.shape[0]
    total = 0.0
    for k in range(n):
        total += prob[k, i]
    if not total > 0.0:
        return False, 0, 0.0, 0.0, 0.0, 0.0, np.inf
    target, cdf, c = u0 * total, 0.0, 0
    for k in range(n):
        cdf += prob[k, i]
        if cdf < target:
            c += 1
    c = min(c, n - 1)
    distance = np.inf
    if c < n_cones:
        lx, ly, lz = uniform_cone(u1, u2, sin2[c, i])
        wx, wy, wz = frame_to_world(lx, ly, lz, cone_axes[c, 0, i], cone_axes[c, 1, i], cone_axes[c, 2, i])
    elif c < n_smooth:
        j = c - n_cones
        if plane_shape[j] == _DISK:
            x, y = concentric_disk(u1, u2)
            lx, ly = plane_size[j, 0] * x, plane_size[j, 0] * y
        else:
            lx, ly = (u1 - 0.5) * plane_size[j, 0], (u2 - 0.5) * plane_size[j, 1]
        lin = plane_linear
        dx = lin[j, 0, 0] * lx + lin[j, 0, 1] * ly + plane_offset[j, 0] - px
        dy = lin[j, 1, 0] * lx + lin[j, 1, 1] * ly + plane_offset[j, 1] - py
        dz = lin[j, 2, 0] * lx + lin[j, 2, 1] * ly + plane_offset[j, 2] - pz
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        wx, wy, wz = dx / length, dy / length, dz / length
    else:
        j = c - n_smooth
        wx, wy, wz = delta_w[j, 0, i], delta_w[j, 1, i], delta_w[j, 2, i]
        distance = delta_r[j, i]
    return True, c, prob[c, i], wx, wy, wz, distance


@ray_loop
def _select_all(lights, points, axis, cos_acc, sin_acc, with_deltas, prob, cone_axes, sin2, plane_omega, delta_w,
                delta_r, delta_f):
    for i in range(points.shape[1]):
        select_at(lights, i, points[0, i], points[1, i], points[2, i], axis[0, i], axis[1, i], axis[2, i],
                  cos_acc[i], sin_acc[i], with_deltas, prob, cone_axes, sin2, plane_omega, delta_w, delta_r, delta_f)


@ray_loop
def _pdf_all(lights, points, directions, prob, cone_axes, sin2, out):
    for i in range(points.shape[1]):
        out[i] = pdf_at(lights, i, points[0, i], points[1, i], points[2, i], directions[0, i], directions[1, i],
                        directions[2, i], prob, cone_axes, sin2)


@ray_loop
def _draw_all(lights, n_smooth, u, points, prob, cone_axes, sin2, delta_w, delta_r, valid, choice, chosen,
              directions, distance):
    for i in range(points.shape[1]):
        valid[i], choice[i], chosen[i], directions[0, i], directions[1, i], directions[2, i], distance[i] = \
            draw_at(lights, n_smooth, i, u[0, i], u[1, i], u[2, i], points[0, i], points[1, i], points[2, i],
                    prob, cone_axes, sin2, delta_w, delta_r)


def _floats(a, shape=None):
    """``a`` (broadcast to ``shape`` if given) as a C-contiguous, writeable float64 array: the one array
    type the kernels are compiled for (a read-only view would compile them a second time)."""
    a = np.asarray(a, dtype=np.float64)
    return np.require(a if shape is None else np.broadcast_to(a, shape), np.float64, ("C", "W"))


def _axes(axis, m):
    """A (3, m), (3, 1) or (3,) axis as a (3, m) kernel array."""
    a = np.asarray(axis, dtype=np.float64)
    return _floats(a[:, None] if a.ndim == 1 else a, (3, m))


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
    (:class:`DistantDeltas`) and ``planes`` (a list of :class:`PlanarTarget`); the kernels read them as
    flat tables (one row per candidate, float64 in m, sr and the bins' units) built here once.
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

        def table(values, shape, dtype=np.float64):
            return np.require(np.array(values, dtype=dtype).reshape(shape), dtype, ("C", "W"))

        p = len(self.planes)
        spots = point_lights.spots
        #: Per delta light (points, then suns) its bin values: I (W/sr/nm) or E (W/m^2/nm).
        self._delta_values = np.concatenate([point_lights.intensity, delta_suns.irradiance])
        # Spots as 1 - cos(half-angle) (-1: an isotropic point light) and their blend; delta lights'
        # largest bin values weight their selection.
        #: Every table the kernels read, one tuple (positions: the module's _SPHERE_CENTRE, ...).
        self.tables = (
            table(spheres.centres, (-1, 3)), table(spheres.radii, (-1,)), table(suns.axes, (-1, 3)),
            table(suns.sin2_half, (-1,)), table(np.concatenate([spheres.scale, suns.scale]), (-1,)),
            table([t.centre for t in self.planes], (p, 3)), table([t.normal for t in self.planes], (p, 3)),
            table([t.area for t in self.planes], (p,)), table([t.bounding_radius for t in self.planes], (p,)),
            table([t.scale for t in self.planes], (p,)), table([t.two_sided for t in self.planes], (p,), np.bool_),
            table(point_lights.positions, (-1, 3)), table(point_lights.axes, (-1, 3)),
            table([-1.0 if s is None else warps.one_minus_cos(s.half_angle) for s in spots], (-1,)),
            table([0.0 if s is None else s.blend for s in spots], (-1,)),
            table(np.asarray(point_lights.intensity, dtype=np.float64).reshape(len(spots), self.bins).max(
                axis=1, initial=0.0), (-1,)),
            table(delta_suns.axes, (-1, 3)),
            table(np.asarray(delta_suns.irradiance, dtype=np.float64).reshape(-1, self.bins).max(
                axis=1, initial=0.0), (-1,)),
            table([_DISK if isinstance(t.shape, Disk) else _RECTANGLE for t in self.planes], (p,), np.int64),
            table([(t.shape.radius, 0.0) if isinstance(t.shape, Disk) else (t.shape.width, t.shape.height)
                   for t in self.planes], (p, 2)),
            table([t.transform.linear for t in self.planes], (p, 3, 3)),
            table([t.transform.offset for t in self.planes], (p, 3)),
            table([t.transform.inverse_linear for t in self.planes], (p, 3, 3)),
            table(self._delta_values, (-1, self.bins)))

    @property
    def empty(self):
        return self.n_smooth + self.n_deltas == 0

    def _select(self, points, axis, acceptance, with_deltas):
        """The selection arrays of :func:`select_at` at ``points`` (3, m) for an acceptance cone."""
        m = points.shape[1]
        n = self.n_smooth + (self.n_deltas if with_deltas else 0)
        arrays = (np.zeros((n, m)), np.empty((self.n_cones, 3, m)), np.empty((self.n_cones, m)),
                  np.zeros((len(self.planes), m)), np.empty((self.n_deltas, 3, m)), np.empty((self.n_deltas, m)),
                  np.empty((self.n_deltas, m)))
        acceptance = _floats(acceptance, (m,))
        _select_all(self.tables, _floats(points), _axes(axis, m), np.cos(acceptance), np.sin(acceptance),
                    bool(with_deltas), *arrays)
        return arrays

    def delta_geometry(self, points):
        """Per delta light: unit directions (3, m), distances (m,) and incident value (bins, m).

        The value is I(lambda) x spot / r^2 for points and E(lambda) for delta suns: multiplied by the
        receiver's cosine it is the irradiance (W/m^2/nm) the light delivers.
        """
        *_, delta_w, delta_r, delta_f = self._select(points, np.array([0.0, 0.0, 1.0]), 0.0, False)
        values = self._delta_values
        return [(delta_w[j], delta_r[j], values[j][:, None] * delta_f[j]) for j in range(self.n_deltas)]

    def pdf_given(self, selection, directions):
        """Light-sampling solid-angle pdf (1/sr) of ``directions`` (3, m) from the points a
        :class:`Selection` (from :meth:`sample`) was built at.

        Sum over non-delta candidates of s_k p_k(w): s_k 1[w in C_k] / Omega_k for cones, s_k t^2 /
        (A |cos theta_e|) for flat emitters (:meth:`PlanarTarget.pdf`), with the selection probabilities
        that :meth:`sample` used at those points.
        """
        pdf = np.empty(selection.points.shape[1])
        _pdf_all(self.tables, selection.points, _floats(directions), selection.prob, selection.cone_axes,
                 selection.sin2, pdf)
        return pdf

    def sample(self, u, points, axis, acceptance, with_deltas=True):
        """Sample one emitter per point and a direction towards it.

        ``u`` is (3, m) uniforms. Returns a :class:`LightSample`: for cone candidates the direction
        and the total light pdf of that direction; for delta candidates the direction, distance,
        incident value (see :meth:`delta_geometry`) and the selection probability; ``valid`` is False
        where no emitter is visible.
        """
        points = _floats(points)
        prob, cone_axes, sin2, plane_omega, delta_w, delta_r, delta_f = self._select(
            points, axis, acceptance, with_deltas)
        m = points.shape[1]
        valid, choice, chosen = np.zeros(m, dtype=np.bool_), np.zeros(m, dtype=np.int64), np.zeros(m)
        directions, distance = np.zeros((3, m)), np.full(m, np.inf)
        _draw_all(self.tables, self.n_smooth, _floats(u), points, prob, cone_axes, sin2, delta_w, delta_r, valid,
                  choice, chosen, directions, distance)
        delta_value = np.zeros((self.bins, m))
        is_delta = valid & (choice >= self.n_smooth)
        if is_delta.any():
            rows = np.flatnonzero(is_delta)
            j = choice[rows] - self.n_smooth
            delta_value[:, rows] = self._delta_values[j].T * delta_f[j, rows]
        selection = Selection(prob, cone_axes, sin2, points, plane_omega)
        pdf = self.pdf_given(selection, directions)
        return LightSample(valid, is_delta, directions, pdf, distance, delta_value, chosen, selection, choice)


@dataclass
class LightSample:
    """One light sample per point: see :meth:`LightSampler.sample`. Vectors (3, m), values (bins, m);
    ``choice`` (m,) the candidate drawn (delta lights from ``n_smooth``, points then suns)."""

    valid: np.ndarray
    is_delta: np.ndarray
    direction: np.ndarray
    pdf: np.ndarray
    distance: np.ndarray
    delta_value: np.ndarray
    selection: np.ndarray
    selection_state: "Selection"
    choice: np.ndarray = None


@dataclass
class Selection:
    """Per-point selection probabilities ``prob`` (candidates, m), candidate cones (``cone_axes``
    (cones, 3, m), ``sin2`` (cones, m)) and flat emitters' solid-angle estimates ``plane_omega``
    (planes, m), at the shading ``points`` (3, m) (reused to evaluate pdfs)."""

    prob: np.ndarray
    cone_axes: np.ndarray
    sin2: np.ndarray
    points: np.ndarray
    plane_omega: np.ndarray

    @classmethod
    def joined(cls, parts):
        """One selection over the points of ``parts`` (selections at disjoint points), in their order."""
        if len(parts) == 1:
            return parts[0]
        return cls(*(_floats(np.concatenate([getattr(p, name) for p in parts], axis=-1))
                     for name in ("prob", "cone_axes", "sin2", "points", "plane_omega")))

    def take(self, index):
        """The selection at points ``index`` only (what :meth:`LightSampler.pdf_given` needs)."""
        return Selection(_floats(self.prob[:, index]), _floats(self.cone_axes[:, :, index]),
                         _floats(self.sin2[:, index]), _floats(self.points[:, index]),
                         _floats(self.plane_omega[:, index]))
