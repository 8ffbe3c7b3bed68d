"""One Embree scene over every mesh placement of a scene: cost per ray O(log objects).

Each :class:`~etendue.engine.geometry.mesh.TriangleMesh` datablock has one Embree scene of its own (its
recentred float32 vertices), and each placement is an Embree *instance* of it: a 3x4 float32 transform,
no copy of the triangles. Ten thousand placements of one mesh cost ten thousand transforms.

Precision. Embree transforms the ray into each instance in float32, from the *Embree frame*: the world
shifted by the centre of the traced placements. A ray origin is first moved (in float64) to where the ray
enters the bounding sphere of those placements, so every float32 coordinate Embree sees is at most
``S`` (that sphere's radius: the half-diagonal of their bounding box) in magnitude, and its rounding error a few 2**-24 S. Hits are then refined
in float64 on the hit triangle (:func:`~etendue.engine.geometry.embree.trace`), so only the choice of
triangle near edges and silhouettes carries that error. A placement is traced by Embree only if that
error stays below ``2**-24 * MAX_SPREAD`` of its own size (its mesh's bounding radius times the
placement's smallest stretch): ``S <= MAX_SPREAD * r``. The others, e.g. a 1 mm object 10 km from the
rest of the scene, are listed in :attr:`Accelerator.exact`: the caller intersects them one by one, each
ray shifted into the mesh's own frame in float64 first (:meth:`TriangleMesh.intersect`), as precise as a
mesh alone. Nothing is dropped.
"""

import threading

import numpy as np

from . import embree
from .mesh import float32_offset

# Largest ratio of the Embree frame's radius to a traced placement's size: float32 errors of the shared
# frame then stay within 2**-24 * 1024 ~ 6e-5 of each placement's size (edge and silhouette choices only).
MAX_SPREAD = 1024.0


class Accelerator:
    """The scene-wide structure over ``placements``, (mesh, transform) pairs (local -> world), then over
    ``instances``, (mesh, matrices) pairs: one mesh at each of a (k, 4, 4) stack of local -> world matrices.
    Placements are numbered in that order.

    :attr:`traced` lists the placements in the Embree scene, :attr:`exact` those left to their own
    float64-shifted frames (see the module docstring). The Embree scene is built with the tables (in the
    compiling thread); it is not pickled, and a process that unpickles one builds its own on the first
    :meth:`intersect`.
    """

    def __init__(self, placements, instances=()):
        self._tables(placements, instances)
        self._scene = None
        self._lock = threading.Lock()
        if len(self.traced):  # built here, in the compiling thread, once the tables' temporaries are freed
            self._embree_scene()

    def _tables(self, placements, instances):
        """The stacked per-placement tables, the traced / exact split and the Embree frame."""
        # One pass gathers the datablocks and the placement matrices; every table below is built stacked
        # from them (no per-placement objects or copies: a placement costs its rows).
        meshes, which, matrices = {}, [], []
        for mesh, transform in placements:
            which.append(meshes.setdefault(id(mesh), (len(meshes), mesh))[0])
            matrices.append(transform.matrix)
        blocks, which = [np.array(matrices).reshape(-1, 4, 4)], [np.array(which, dtype=np.int64)]
        for mesh, stack in instances:
            blocks.append(stack)
            which.append(np.full(len(stack), meshes.setdefault(id(mesh), (len(meshes), mesh))[0], dtype=np.int64))
        self._datablocks = unique = [mesh for _, mesh in meshes.values()]
        self._datablock = which = np.concatenate(which)
        nonempty = [block for block in blocks if len(block)]
        matrices = nonempty[0] if len(nonempty) == 1 else np.concatenate(blocks)
        linear = self._linear = np.ascontiguousarray(matrices[:, :3, :3])
        self._offset = np.ascontiguousarray(matrices[:, :3, 3])
        self._identity = np.all(matrices == np.eye(4), axis=(1, 2))
        del matrices
        self._centre = np.array([mesh.centre for mesh in unique]).reshape(-1, 3)[which]
        self._inverse = np.linalg.inv(linear)
        max_scale = np.linalg.norm(linear, ord=2, axis=(1, 2))
        # World centres of the meshes' bounding spheres (their bounding-box centres), radius mesh_r times
        # the largest stretch. A placement's size is mesh_r times its smallest stretch, bounded below by
        # 1 / |L^-1|_F (the Frobenius norm bounds the spectral one).
        centres = self._placed_centres()
        mesh_r = np.array([mesh.bounding_sphere[1] for mesh in unique])[which]
        radii = mesh_r * max_scale
        self.largest_radius = float(radii.max()) if len(radii) else 0.0
        sizes = mesh_r / np.linalg.norm(self._inverse, axis=(1, 2))
        # Largest placements first: the longest run whose bounding box keeps S <= MAX_SPREAD * size (S the
        # box's half-diagonal, sizes decreasing), then any later placement lying inside that box and
        # large enough for it. The rest stay exact.
        order = np.argsort(-sizes, kind="stable")
        lo = np.minimum.accumulate((centres - radii[:, None])[order], axis=0)
        hi = np.maximum.accumulate((centres + radii[:, None])[order], axis=0)
        spread = 0.5 * np.linalg.norm(hi - lo, axis=1)
        run = int(np.argmin(spread <= MAX_SPREAD * sizes[order])) if len(order) else 0
        if len(order) and spread[-1] <= MAX_SPREAD * sizes[order[-1]]:
            run = len(order)
        traced = np.zeros(len(which), dtype=bool)
        traced[order[:run]] = True
        if run:
            lo, hi, spread = lo[run - 1], hi[run - 1], spread[run - 1]
            traced |= np.all(centres - radii[:, None] >= lo, axis=1) & np.all(centres + radii[:, None] <= hi, axis=1) \
                & (spread <= MAX_SPREAD * sizes)
            shift = 0.5 * (lo + hi)
        self.traced = np.flatnonzero(traced)
        self.exact = np.flatnonzero(~traced)
        if len(self.traced):
            self.shift, self.radius = shift, spread * (1 + 1e-6)
        # Tables over every placement (traced or not), indexed by its position in ``placements``: the
        # instance IDs of the Embree scene, and the rows :meth:`normal` and :meth:`offset_length` gather.
        starts = np.cumsum([0] + [len(mesh.triangles) for mesh in unique])
        self._normals = np.ascontiguousarray(np.hstack([m._normals for m in unique])) if unique else np.zeros((3, 0))
        self._plane = np.concatenate([m._plane for m in unique]) if unique else np.zeros(0)
        self._first = starts[which].astype(np.int64)
        self._max_scale = max_scale
        self._extent = np.array([mesh.extent for mesh in unique]).reshape(-1)[which]

    def __getstate__(self):
        state = dict(self.__dict__)
        del state["_scene"], state["_lock"]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state, _scene=None, _lock=threading.Lock())

    @property
    def _normal_matrix(self):
        """Each placement's M^-T (k, 3, 3): a view of the stacked inverses, not a table of its own."""
        return self._inverse.transpose(0, 2, 1)

    def _placed_centres(self):
        """World centres (k, 3) of the placed meshes' bounding boxes, L c + b (m)."""
        return np.einsum("kij,kj->ki", self._linear, self._centre) + self._offset

    def _embree_scene(self):
        with self._lock:
            if self._scene is None:
                # Recentred mesh frame -> Embree frame: x = L (x_rc + c) + b - shift.
                rows = self.traced if len(self.traced) < len(self._linear) else slice(None)  # a slice: no copies
                transforms = np.empty((len(self.traced), 3, 4))
                transforms[:, :, :3] = self._linear[rows]
                np.subtract(self._placed_centres()[rows], self.shift, out=transforms[:, :, 3])
                self._scene = embree.instance_scene(
                    self.traced, [self._datablocks[k].embree_scene() for k in self._datablock[self.traced]], transforms)
            return self._scene

    def intersect(self, origins, directions, t_max):
        """Closest hits among the traced placements of world rays (3, m) with t < ``t_max`` (m,).

        Returns t (inf where none), the placement's index into the constructor's list (-1 where none)
        and the hit triangle (0 where none). Only :attr:`traced` placements are tested.
        """
        m = origins.shape[1]
        t, entry, part = np.full(m, np.inf), np.full(m, -1, dtype=np.int64), np.zeros(m, dtype=np.int64)
        if not len(self.traced):
            return t, entry, part
        embree.trace(self._embree_scene().handle, self.shift, self.radius, np.ascontiguousarray(origins),
                     np.ascontiguousarray(directions), np.ascontiguousarray(t_max, dtype=np.float64),
                     self._identity, self._inverse, self._offset, self._centre, self._first, self._normals,
                     self._plane, t, entry, part)
        return t, entry, part

    def _local(self, index, point):
        """World points (3, k) of hits on placements ``index`` -> their meshes' original frames."""
        local = point.copy()
        moved = np.flatnonzero(~self._identity[index])
        if moved.size:
            rows = index[moved]
            local[:, moved] = np.einsum("kij,jk->ik", self._inverse[rows], point[:, moved] - self._offset[rows].T)
        return local, moved

    def normal(self, index, part):
        """Unit world geometric normals (3, k) of hits on placements ``index`` (k,), triangles ``part``
        (the float64 triangle normal, through each placement's inverse transpose)."""
        normal = self._normals[:, self._first[index] + part]
        moved = np.flatnonzero(~self._identity[index])
        if moved.size:
            w = np.einsum("kij,jk->ik", self._normal_matrix[index[moved]], normal[:, moved])
            normal[:, moved] = w / np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
        return normal

    def offset_length(self, index, point):
        """Spawn offsets (m, (k,)) of hits ``point`` (3, k) on placements ``index``:
        :meth:`TriangleMesh.offset_length` in each mesh's frame, times the placement's largest stretch."""
        local, moved = self._local(index, point)
        magnitude = np.abs(local - self._centre[index].T).max(axis=0)
        offset = float32_offset(magnitude, self._extent[index])
        offset[moved] *= self._max_scale[index[moved]]
        return offset
