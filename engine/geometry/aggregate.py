"""The closest-hit query over every placed shape of a scene, as compiled kernels called per ray.

An :class:`Aggregate` holds the meshes in the Embree frames of an
:class:`~etendue.engine.geometry.accelerator.Accelerator` (cost per ray O(log objects)) and the analytic
shapes (spheres, disks, rectangles) in a table intersected exactly in float64, each ray mapped into the
shape's local frame first and tested only where it passes within the shape's world bounding sphere.
:func:`closest_hit` answers one ray; :func:`surface_at` gives the geometric normal and spawn offset of a
hit. Both are called from the integrator's kernels, and :meth:`Aggregate.intersect` runs them over a batch.

Visibility: each primitive has a word (:mod:`~etendue.engine.geometry.visibility`), each ray a mask;
a primitive whose word shares no bit with the ray's mask is not met (meshes: Embree instance masks;
analytic shapes: a test per row).

Primitives are numbered as in the caller's list; a tie in t goes to the primitive added first among the
analytic shapes and against a mesh. Geometric normals: outward for spheres, +Z for planar shapes,
right-hand rule for triangles. Spawn offsets (m) bound a hit point's float error: the shape's own bound
(relative to its local size, or float32 ulps for meshes) plus 64 ulps of the world point's magnitude; no
absolute epsilon.
"""

import numpy as np

from ..jit import kernel_array, per_ray, ray_loop
from . import embree
from .accelerator import Accelerator, closest_mesh_hit, mesh_normal, mesh_offset
from .mesh import TriangleMesh
from .shapes import ANALYTIC_RELATIVE_ERROR, SPHERE, Sphere, planar_hit, sphere_hit
from .visibility import EVERY

_EPS64 = np.finfo(np.float64).eps


class Aggregate:
    """Every shape of ``placements``, a list of (primitive index, shape, transform), and of ``instances``,
    (mesh, (k, 4, 4) local -> world matrices) pairs whose placements are the last primitives, numbered in
    order; ``count`` is the number of primitives in the caller's numbering (indices lie in [0, count));
    ``words`` (count,) their visibility words (None: seen by every ray).

    Spheres under similarity transforms are intersected in world coordinates (centre and radius in m);
    every other analytic shape in its local frame. The tables for the kernels come from :meth:`tables`.
    """

    def __init__(self, placements, count, instances=(), words=None):
        placements, instances = list(placements), list(instances)
        meshes = [(i, s, t) for i, s, t in placements if isinstance(s, TriangleMesh)]
        analytic = [(i, s, t) for i, s, t in placements if not isinstance(s, TriangleMesh)]
        words = np.full(count, EVERY, dtype=np.int64) if words is None else np.asarray(words, dtype=np.int64)
        placed = sum(len(matrices) for _, matrices in instances)
        self.mesh_prims = np.concatenate([np.array([i for i, _, _ in meshes], dtype=np.int64),
                                          np.arange(count - placed, count, dtype=np.int64)])
        self.accelerator = Accelerator([(s, t) for _, s, t in meshes], instances, words[self.mesh_prims])
        # slot[prim]: its placement in the accelerator (>= 0) or -1 - its row in the analytic table.
        self.slot = np.zeros(count + 1, dtype=np.int64)
        self.slot[self.mesh_prims] = np.arange(len(self.mesh_prims))
        n = len(analytic)
        self.slot[[i for i, _, _ in analytic]] = -1 - np.arange(n)
        self.prim = np.array([i for i, _, _ in analytic], dtype=np.int64)
        self.word = np.ascontiguousarray(words[self.prim])  # the analytic rows' visibility words
        self.kind = np.zeros(n, dtype=np.int64)
        self.size = np.zeros((n, 2))
        self.moved = np.zeros(n, dtype=np.bool_)  # points are mapped by inverse @ (p - offset)
        self.inverse = np.tile(np.eye(3), (n, 1, 1))
        self.offset = np.zeros((n, 3))
        self.turned = np.zeros(n, dtype=np.bool_)  # normals are mapped by normal_matrix and renormalised
        self.normal_matrix = np.tile(np.eye(3), (n, 1, 1))
        self.scale = np.ones(n)  # the local -> world stretch bounding the spawn offset
        self.bound = np.zeros(n)  # planar shapes' local bounding radius (offset term)
        self.cull_centre = np.zeros((n, 3))
        self.cull_radius = np.zeros(n)
        for j, (_, shape, transform) in enumerate(analytic):
            centre, radius = shape.bounding_sphere
            world_centre, world_radius = transform.point(centre), radius * transform.max_scale
            self.cull_centre[j], self.cull_radius[j] = world_centre, world_radius * (1.0 + 1e-9)
            self.kind[j], self.size[j], self.bound[j] = shape.kind, shape.size, radius
            gram = transform.linear.T @ transform.linear
            if isinstance(shape, Sphere) and np.allclose(gram, gram[0, 0] * np.eye(3), rtol=1e-12, atol=0):
                # A similarity keeps a sphere a sphere: intersected in world coordinates.
                self.moved[j], self.offset[j], self.size[j, 0] = True, world_centre, world_radius
            elif not transform.is_identity:
                self.moved[j], self.turned[j] = True, True
                self.inverse[j], self.offset[j] = transform.inverse_linear, transform.offset
                self.normal_matrix[j], self.scale[j] = transform.normal_matrix, transform.max_scale

    def tables(self):
        """The tuple :func:`closest_hit` and :func:`surface_at` read (it holds Embree scene handles: keep
        this aggregate alive while it is in use)."""
        return (self.accelerator.tables(), self.mesh_prims, self.slot, self.prim, self.kind, self.size,
                self.moved, self.inverse, self.offset, self.turned, self.normal_matrix, self.scale, self.bound,
                self.cull_centre, self.cull_radius, self.word)

    def intersect(self, origins, directions, t_max, mask=EVERY):
        """Closest hits of world rays (``origins``, unit ``directions`` (3, m)) with t < ``t_max`` (m,)
        among the primitives seen by rays of ``mask`` (one for all or (m,)):
        (t, primitive (-1: none), part, point (3, m), normal (3, m), spawn offset (m,)).

        Rays that hit nothing get t = t_max, their origin as point, a zero normal and offset 0.
        """
        m = origins.shape[1]
        mask = kernel_array(mask, (m,), np.int64)
        t, prim, part = np.empty(m), np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
        point, normal, offset = np.empty((3, m)), np.empty((3, m)), np.empty(m)
        _intersect(self.tables(), np.ascontiguousarray(origins, dtype=np.float64),
                   np.ascontiguousarray(directions, dtype=np.float64), kernel_array(t_max, (m,), np.float64), mask,
                   t, prim, part, point, normal, offset, *embree.ray_storage())
        return t, prim, part, point, normal, offset


@per_ray
def _local(moved, inverse, offset, j, px, py, pz):
    """World point -> analytic row ``j``'s local frame: inverse @ (p - offset) where moved."""
    if not moved[j]:
        return px, py, pz
    m = inverse[j]
    qx, qy, qz = px - offset[j, 0], py - offset[j, 1], pz - offset[j, 2]
    return (m[0, 0] * qx + m[0, 1] * qy + m[0, 2] * qz, m[1, 0] * qx + m[1, 1] * qy + m[1, 2] * qz,
            m[2, 0] * qx + m[2, 1] * qy + m[2, 2] * qz)


@per_ray
def closest_hit(geometry, ox, oy, oz, dx, dy, dz, t_max, mask, ray, ids, address):
    """Closest hit with t < ``t_max`` of one world ray of visibility ``mask`` (a ray kind's bit of
    :mod:`~etendue.engine.geometry.visibility`) among the primitives it sees: (t (``t_max`` where none),
    primitive (-1: none), part).

    ``geometry``: :meth:`Aggregate.tables`; ``ray``, ``ids``, ``address``: from
    :func:`~etendue.engine.geometry.embree.ray_storage`.
    """
    meshes, mesh_prims, prim_of = geometry[0], geometry[1], geometry[3]
    kind, size, moved, inverse, offset, turned = geometry[4], geometry[5], geometry[6], geometry[7], \
        geometry[8], geometry[9]
    cull_centre, cull_radius, word = geometry[13], geometry[14], geometry[15]
    t_best, e, part = closest_mesh_hit(meshes, ox, oy, oz, dx, dy, dz, t_max, mask, ray, ids, address)
    prim = mesh_prims[e] if e >= 0 else -1
    if e < 0:
        t_best = t_max
    for j in range(kind.shape[0]):
        cx, cy, cz = cull_centre[j, 0] - ox, cull_centre[j, 1] - oy, cull_centre[j, 2] - oz
        along = cx * dx + cy * dy + cz * dz
        r = cull_radius[j]
        if cx * cx + cy * cy + cz * cz - along * along > r * r or along + r <= 0.0 or along - r >= t_best \
                or not word[j] & mask:
            continue
        lx, ly, lz = _local(moved, inverse, offset, j, ox, oy, oz)
        vx, vy, vz = dx, dy, dz
        if turned[j]:
            m = inverse[j]
            vx, vy, vz = (m[0, 0] * dx + m[0, 1] * dy + m[0, 2] * dz, m[1, 0] * dx + m[1, 1] * dy + m[1, 2] * dz,
                          m[2, 0] * dx + m[2, 1] * dy + m[2, 2] * dz)
        if kind[j] == SPHERE:
            t = sphere_hit(size[j, 0], lx, ly, lz, vx, vy, vz)
        else:
            t = planar_hit(kind[j], size[j, 0], size[j, 1], lx, ly, lz, vx, vy, vz)
        if t < t_best or (t == t_best and t < np.inf and (prim < 0 or prim_of[j] < prim)):
            t_best, prim, part = t, prim_of[j], 0
    return t_best, prim, part


@per_ray
def surface_at(geometry, prim, part, px, py, pz):
    """(unit world geometric normal x, y, z, spawn offset (m)) of a hit of primitive ``prim`` (part
    ``part``) at world point ``p``."""
    meshes, slot, kind, size = geometry[0], geometry[2], geometry[4], geometry[5]
    moved, inverse, offset, turned, normal_matrix = geometry[6], geometry[7], geometry[8], geometry[9], geometry[10]
    scale, bound = geometry[11], geometry[12]
    spawn = 64.0 * _EPS64 * np.sqrt(px * px + py * py + pz * pz)
    s = slot[prim]
    if s >= 0:
        nx, ny, nz = mesh_normal(meshes, s, part)
        return nx, ny, nz, spawn + mesh_offset(meshes, s, px, py, pz)
    j = -1 - s
    lx, ly, lz = _local(moved, inverse, offset, j, px, py, pz)
    if kind[j] == SPHERE:
        r = size[j, 0]
        nx, ny, nz = lx / r, ly / r, lz / r
        own = ANALYTIC_RELATIVE_ERROR * r
    else:
        nx, ny, nz = 0.0, 0.0, 1.0
        own = ANALYTIC_RELATIVE_ERROR * (max(abs(lx), abs(ly)) + bound[j])
    if turned[j]:
        m = normal_matrix[j]
        wx = m[0, 0] * nx + m[0, 1] * ny + m[0, 2] * nz
        wy = m[1, 0] * nx + m[1, 1] * ny + m[1, 2] * nz
        wz = m[2, 0] * nx + m[2, 1] * ny + m[2, 2] * nz
        length = np.sqrt(wx * wx + wy * wy + wz * wz)
        nx, ny, nz = wx / length, wy / length, wz / length
        own *= scale[j]
    return nx, ny, nz, spawn + own


@ray_loop
def _intersect(geometry, origins, directions, t_max, mask, t_out, prim_out, part_out, point, normal, offset, ray,
               ids, address):
    for i in range(origins.shape[1]):
        ox, oy, oz = origins[0, i], origins[1, i], origins[2, i]
        dx, dy, dz = directions[0, i], directions[1, i], directions[2, i]
        t, prim, part = closest_hit(geometry, ox, oy, oz, dx, dy, dz, t_max[i], mask[i], ray, ids, address)
        t_out[i], prim_out[i], part_out[i] = t, prim, part
        if prim < 0:
            point[0, i], point[1, i], point[2, i] = ox, oy, oz
            normal[0, i], normal[1, i], normal[2, i] = 0.0, 0.0, 0.0
            offset[i] = 0.0
            continue
        px, py, pz = ox + t * dx, oy + t * dy, oz + t * dz
        point[0, i], point[1, i], point[2, i] = px, py, pz
        normal[0, i], normal[1, i], normal[2, i], offset[i] = surface_at(geometry, prim, part, px, py, pz)
