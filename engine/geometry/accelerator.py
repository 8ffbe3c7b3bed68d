"""Embree scenes over every mesh placement of a scene: cost per ray O(log objects).

Each :class:`~etendue.engine.geometry.mesh.TriangleMesh` datablock has one Embree scene of its own (its
recentred float32 vertices), and each placement is an Embree *instance* of it: a 3x4 float32 transform,
no copy of the triangles. Ten thousand placements of one mesh cost ten thousand transforms.

Precision. Embree transforms the ray into each instance in float32, from a *frame*: an Embree scene of
instances whose coordinates are the world's shifted by the centre of its placements. A ray origin is
first moved (in float64) to where the ray enters the frame's bounding sphere, so every float32 coordinate
Embree sees is at most ``S`` (that sphere's radius: the half-diagonal of the placements' bounding box)
in magnitude, and its rounding error a few 2**-24 S. Hits are then refined in float64 on the hit
triangle (:func:`~etendue.engine.geometry.embree.closest_in_frame`), so only the choice of triangle near
edges and silhouettes carries that error. A placement joins a frame only if that error stays below
``2**-24 * MAX_SPREAD`` of its own size (its mesh's bounding radius times the placement's smallest
stretch): ``S <= MAX_SPREAD * r``. The placements are split into as few frames as that allows, largest
first: usually one; a 1 mm object 10 km from the rest of the scene gets a frame of its own. A placement
stretched so unevenly that even its own world frame fails the test (a ratio of stretches above ~600) is
traced in its mesh's own recentred frame, the ray mapped there in float64 first. Nothing is dropped.
"""

import threading

import numpy as np

from ..jit import per_ray, ray_loop
from . import embree
from .mesh import float32_offset

# Largest ratio of the Embree frame's radius to a traced placement's size: float32 errors of the shared
# frame then stay within 2**-24 * 1024 ~ 6e-5 of each placement's size (edge and silhouette choices only).
MAX_SPREAD = 1024.0


class Accelerator:
    """The Embree frames over ``placements``, a list of (mesh, transform) (local -> world).

    :attr:`frames` lists each frame's placements (indices into ``placements``); the kernels read the
    frames as :attr:`to_frame` ((frames, 3, 4): world -> frame affine maps, float64) and
    :attr:`frame_radius` (m), and every placement through the tables :meth:`tables` returns. The Embree
    scenes are built on first use in each process and are not pickled.
    """

    def __init__(self, placements):
        placements = list(placements)
        linear = self._linear = np.array([t.linear for _, t in placements]).reshape(-1, 3, 3)
        self._offset = np.array([t.offset for _, t in placements]).reshape(-1, 3)
        self._centre = np.array([mesh.centre for mesh, _ in placements]).reshape(-1, 3)
        self._inverse = np.array([t.inverse_linear for _, t in placements]).reshape(-1, 3, 3)
        # World centres of the meshes' bounding spheres (their bounding-box centres), radius mesh_r times
        # the largest stretch. A placement's size is mesh_r times its smallest stretch, bounded below by
        # 1 / |L^-1|_F (the Frobenius norm bounds the spectral one).
        centres = self._placed_centre = np.einsum("kij,kj->ki", linear, self._centre) + self._offset
        mesh_r = np.array([mesh.bounding_sphere[1] for mesh, _ in placements])
        radii = mesh_r * np.array([t.max_scale for _, t in placements])
        sizes = mesh_r / np.linalg.norm(self._inverse, axis=(1, 2))
        self.frames, to_frame, frame_radius = [], [], []
        left = np.argsort(-sizes, kind="stable")
        while len(left):
            members, shift, spread = _frame(left, centres, radii, sizes)
            if len(members):
                affine = np.hstack([np.eye(3), -shift[:, None]])
            else:  # even alone too stretched for a world frame: its mesh's own recentred frame
                k = left[0]
                members, spread = np.array([k]), mesh_r[k]
                affine = np.hstack([self._inverse[k], -(self._inverse[k] @ self._offset[k] + self._centre[k])[:, None]])
            self.frames.append(np.sort(members))
            to_frame.append(affine)
            frame_radius.append(spread * (1 + 1e-6))
            left = left[~np.isin(left, members)]
        self.to_frame = np.array(to_frame).reshape(-1, 3, 4)
        self.frame_radius = np.array(frame_radius)
        self._placements = placements
        # Tables over every placement, indexed by its position in ``placements`` (its instance ID in its
        # frame), that the kernels gather.
        meshes = {}
        for mesh, _ in placements:
            meshes.setdefault(id(mesh), (len(meshes), mesh))
        unique = [mesh for _, mesh in meshes.values()]
        starts = np.cumsum([0] + [len(mesh.triangles) for mesh in unique])
        self._normals = np.ascontiguousarray(np.hstack([m._normals for m in unique])) if unique else np.zeros((3, 0))
        self._plane = np.concatenate([m._plane for m in unique]) if unique else np.zeros(0)
        self._first = np.array([starts[meshes[id(mesh)][0]] for mesh, _ in placements], dtype=np.int64)
        self._identity = np.array([t.is_identity for _, t in placements], dtype=np.bool_)
        self._normal_matrix = np.array([t.normal_matrix for _, t in placements]).reshape(-1, 3, 3)
        self._max_scale = np.array([t.max_scale for _, t in placements])
        self._extent = np.array([mesh.extent for mesh, _ in placements])
        self._scenes = None
        self._lock = threading.Lock()

    def __getstate__(self):
        state = dict(self.__dict__)
        del state["_scenes"], state["_lock"]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state, _scenes=None, _lock=threading.Lock())

    def _embree_scenes(self):
        """Each frame's Embree scene of instances, built once per process."""
        with self._lock:
            if self._scenes is None:
                scenes = []
                for members, affine in zip(self.frames, self.to_frame):
                    # Recentred mesh frame -> frame: x = A (L (x_rc + c) + b) = (A L) x_rc + A (L c + b) + a.
                    transforms = np.empty((len(members), 3, 4))
                    transforms[:, :, :3] = np.einsum("ij,kjl->kil", affine[:, :3], self._linear[members])
                    transforms[:, :, 3] = self._placed_centre[members] @ affine[:, :3].T + affine[:, 3]
                    scenes.append(embree.instance_scene(
                        members, [self._placements[k][0].embree_scene() for k in members], transforms))
                self._scenes = scenes
            return self._scenes

    def tables(self):
        """The tables :func:`closest_mesh_hit`, :func:`mesh_normal` and :func:`mesh_offset` read (a tuple;
        it holds the Embree scenes' handles: keep this accelerator alive while it is in use)."""
        embree.library()  # the kernels' machine code calls into it, even with no frame to trace
        handles = np.array([scene.handle for scene in self._embree_scenes()], dtype=np.uintp)
        return (handles, np.ascontiguousarray(self.to_frame), self.frame_radius, self._identity, self._inverse,
                self._offset, self._centre, self._first, self._normals, self._plane, self._normal_matrix,
                self._max_scale, self._extent)

    def intersect(self, origins, directions, t_max):
        """Closest hits of world rays (3, m) with t < ``t_max`` (m,): t (inf where none), the placement's
        index into the constructor's list (-1 where none) and the hit triangle (0 where none)."""
        m = origins.shape[1]
        t, entry, part = np.empty(m), np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
        _intersect(self.tables(), np.ascontiguousarray(origins), np.ascontiguousarray(directions),
                   np.ascontiguousarray(t_max, dtype=np.float64), t, entry, part, *embree.ray_storage())
        return t, entry, part


def _frame(order, centres, radii, sizes):
    """The placements (of ``order``, sizes decreasing) that share one frame with the first: the longest
    run whose bounding box keeps S <= MAX_SPREAD * size (S the box's half-diagonal), then any later
    placement inside that box and large enough for it. Returns (members, the box's centre, S); no
    members if the first fails the test alone."""
    lo = np.minimum.accumulate(centres[order] - radii[order, None], axis=0)
    hi = np.maximum.accumulate(centres[order] + radii[order, None], axis=0)
    spread = 0.5 * np.linalg.norm(hi - lo, axis=1)
    fits = spread <= MAX_SPREAD * sizes[order]
    run = len(order) if fits.all() else int(np.argmin(fits))
    if not run:
        return order[:0], None, None
    lo, hi, spread = lo[run - 1], hi[run - 1], spread[run - 1]
    inside = np.all(centres[order] - radii[order, None] >= lo, axis=1) \
        & np.all(centres[order] + radii[order, None] <= hi, axis=1) & (spread <= MAX_SPREAD * sizes[order])
    inside[:run] = True
    return order[inside], 0.5 * (lo + hi), spread


@per_ray
def closest_mesh_hit(meshes, ox, oy, oz, dx, dy, dz, t_max, ray, ids, address):
    """Closest hit with t < ``t_max`` of one world ray among the placements of ``meshes``
    (:meth:`Accelerator.tables`), frame by frame: (t (inf: none), placement (-1: none), triangle)."""
    t_best, entry, part = t_max, -1, 0
    for f in range(meshes[0].shape[0]):
        t, e, k = embree.closest_in_frame(meshes[0][f], meshes[1], f, meshes[2][f], ox, oy, oz, dx, dy, dz, t_best,
                                          meshes[3], meshes[4], meshes[5], meshes[6], meshes[7], meshes[8],
                                          meshes[9], ray, ids, address)
        if e >= 0 and t < t_best:
            t_best, entry, part = t, e, k
    return (t_best if entry >= 0 else np.inf), entry, part


@per_ray
def mesh_normal(meshes, e, k):
    """Unit world geometric normal of triangle ``k`` of placement ``e`` (the float64 triangle normal,
    through the placement's inverse transpose)."""
    identity, normals, first, normal_matrix = meshes[3], meshes[8], meshes[7], meshes[10]
    j = first[e] + k
    nx, ny, nz = normals[0, j], normals[1, j], normals[2, j]
    if identity[e]:
        return nx, ny, nz
    m = normal_matrix[e]
    wx = m[0, 0] * nx + m[0, 1] * ny + m[0, 2] * nz
    wy = m[1, 0] * nx + m[1, 1] * ny + m[1, 2] * nz
    wz = m[2, 0] * nx + m[2, 1] * ny + m[2, 2] * nz
    length = np.sqrt(wx * wx + wy * wy + wz * wz)
    return wx / length, wy / length, wz / length


@per_ray
def mesh_offset(meshes, e, px, py, pz):
    """Spawn offset (m) of a hit at world point ``p`` on placement ``e``: :func:`float32_offset` of the
    point's largest coordinate in the recentred mesh frame, times the placement's largest stretch."""
    identity, inverse, offset, centre, max_scale, extent = meshes[3], meshes[4], meshes[5], meshes[6], \
        meshes[11], meshes[12]
    if not identity[e]:
        m = inverse[e]
        qx, qy, qz = px - offset[e, 0], py - offset[e, 1], pz - offset[e, 2]
        px = m[0, 0] * qx + m[0, 1] * qy + m[0, 2] * qz
        py = m[1, 0] * qx + m[1, 1] * qy + m[1, 2] * qz
        pz = m[2, 0] * qx + m[2, 1] * qy + m[2, 2] * qz
    magnitude = max(abs(px - centre[e, 0]), abs(py - centre[e, 1]), abs(pz - centre[e, 2]))
    length = float32_offset(magnitude, extent[e])
    return length if identity[e] else length * max_scale[e]


@ray_loop
def _intersect(meshes, origins, directions, t_max, t_out, entry_out, part_out, ray, ids, address):
    for i in range(origins.shape[1]):
        t_out[i], entry_out[i], part_out[i] = closest_mesh_hit(
            meshes, origins[0, i], origins[1, i], origins[2, i], directions[0, i], directions[1, i],
            directions[2, i], t_max[i], ray, ids, address)
