"""Embree scenes over every mesh placement of a scene: cost per ray O(log objects).

Each :class:`~etendue.engine.geometry.mesh.TriangleMesh` datablock has one Embree scene of its own (its
recentred float32 vertices), and its placements (of one visibility word, in one frame) are one Embree
*instance array* of it: a 3x4 float32 transform each in one buffer and a leaf in the frame's BVH, no copy
of the triangles and no instance geometry per placement. Ten thousand placements of one mesh cost ten
thousand transforms. Meshes placed
only once are not instanced: their vertices, mapped into the frame, make one triangle geometry of the
frame's own scene (one level of traversal instead of two: closest hits in bench (g)'s room of six boxes
cost 194 ns instead of 295, and 650 instead of 996 among (e)'s 10,000 distinct boxes; one buffer for all
of them, so a frame builds as fast as with instances), in the float32 coordinates an instance would
reach them in.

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

import functools
import threading

import numpy as np

from ..jit import kernel_array, per_ray, ray_loop
from . import embree
from .mesh import float32_offset
from .visibility import EVERY

# Largest ratio of the Embree frame's radius to a traced placement's size: float32 errors of the shared
# frame then stay within 2**-24 * 1024 ~ 6e-5 of each placement's size (edge and silhouette choices only).
MAX_SPREAD = 1024.0
# Placements per block of the per-placement tables' and Embree transforms' build: the temporaries stay
# ~0.3 MB however many placements there are.
BLOCK = 1024


class Accelerator:
    """The Embree frames over ``placements``, (mesh, transform) pairs (local -> world), then over
    ``instances``, (mesh, matrices) pairs: one mesh at each of a (k, 4, 4) stack of local -> world matrices.
    Placements are numbered in that order.

    :attr:`frames` lists each frame's placements; the kernels read the frames as :attr:`to_frame`
    ((frames, 3, 4): world -> frame affine maps, float64) and :attr:`frame_radius` (m), and every
    placement through the tables :meth:`tables` returns. The Embree scenes are built with the tables (in
    the compiling thread); they are not pickled, and a process that unpickles one builds its own on first
    use.
    """

    def __init__(self, placements, instances=(), masks=None):
        self._tables(placements, instances)
        # Each placement's visibility word (its Embree instance mask): rays whose mask shares no bit with
        # it pass through (see :mod:`~etendue.engine.geometry.visibility`).
        count = len(self._datablock)
        self._masks = np.full(count, embree.ALL_MASK, dtype=np.int64) if masks is None else \
            np.asarray(masks, dtype=np.int64).reshape(count)
        self._scenes = self._kernel_tables = None
        self._lock = threading.Lock()
        if len(self.frames):  # built here, in the compiling thread, once the tables' temporaries are freed
            self._embree_scenes()

    def _tables(self, placements, instances):
        """The stacked per-placement tables, the traced / exact split and the Embree frames."""
        # One pass gathers the datablocks and the placement matrices, kept as they are (the placements'
        # own arrays in a list, the instance stacks: the scene's own read-only arrays; no copy); every
        # table below is built stacked from them (no per-placement objects: a placement costs its rows).
        meshes, which, matrices = {}, [], []
        for mesh, transform in placements:
            which.append(meshes.setdefault(id(mesh), (len(meshes), mesh))[0])
            matrices.append(transform.matrix)
        blocks, which = [matrices], [np.array(which, dtype=np.int64)]
        for mesh, stack in instances:
            blocks.append(stack)
            which.append(np.full(len(stack), meshes.setdefault(id(mesh), (len(meshes), mesh))[0], dtype=np.int64))
        self._datablocks = unique = [mesh for _, mesh in meshes.values()]
        self._datablock = which = np.concatenate(which)
        self._blocks = [block for block in blocks if len(block)]
        self._block_start = np.cumsum([0] + [len(block) for block in self._blocks])
        # Per datablock: its recentring centre (m).
        self._centre = np.array([mesh.centre for mesh in unique]).reshape(-1, 3)
        # Per placement, :data:`BLOCK` rows at a time (bounded temporaries): the offset, whether it is the
        # identity, the inverse linear part, the largest stretch, and the world centre of its mesh's bounding
        # sphere (its bounding-box centre; radius mesh_r times the largest stretch). A placement's size is
        # mesh_r times its smallest stretch, bounded below by 1 / |L^-1|_F (the Frobenius norm bounds the
        # spectral one).
        count = len(which)
        self._offset, self._identity = np.empty((count, 3)), np.empty(count, dtype=np.bool_)
        self._inverse, self._max_scale = np.empty((count, 3, 3)), np.empty(count)
        centres, inverse_norm = np.empty((count, 3)), np.empty(count)
        for i in range(0, count, BLOCK):
            rows = slice(i, i + BLOCK)
            matrices = self._matrices(np.arange(i, min(i + BLOCK, count)))
            self._offset[rows] = matrices[:, :3, 3]
            self._identity[rows] = np.all(matrices == np.eye(4), axis=(1, 2))
            self._inverse[rows] = np.linalg.inv(matrices[:, :3, :3])
            self._max_scale[rows] = np.linalg.norm(matrices[:, :3, :3], ord=2, axis=(1, 2))
            centres[rows] = _placed_centres(matrices, self._centre[which[rows]])
            inverse_norm[rows] = np.linalg.norm(self._inverse[rows], axis=(1, 2))
        max_scale = self._max_scale
        mesh_r = np.array([mesh.bounding_sphere[1] for mesh in unique])[which]
        radii = mesh_r * max_scale
        self.largest_radius = float(radii.max()) if len(radii) else 0.0
        sizes = mesh_r / inverse_norm
        self.frames, to_frame, frame_radius = [], [], []
        left = np.argsort(-sizes, kind="stable")
        while len(left):
            members, shift, spread = _frame(left, centres, radii, sizes)
            if len(members):
                affine = np.hstack([np.eye(3), -shift[:, None]])
            else:  # even alone too stretched for a world frame: its mesh's own recentred frame
                k = left[0]
                members, spread = left[:1], mesh_r[k]
                affine = np.hstack([self._inverse[k], -(self._inverse[k] @ self._offset[k]
                                                        + self._centre[which[k]])[:, None]])
            self.frames.append(np.sort(members))
            to_frame.append(affine)
            frame_radius.append(spread * (1 + 1e-6))
            left = left[~np.isin(left, members)]
        self.to_frame = np.array(to_frame).reshape(-1, 3, 4)
        self.frame_radius = np.array(frame_radius)
        # Tables per datablock that the kernels gather through a placement's datablock.
        starts = np.cumsum([0] + [len(mesh.triangles) for mesh in unique])
        self._normals = np.ascontiguousarray(np.hstack([m._normals for m in unique])) if unique else np.zeros((3, 0))
        self._plane = np.concatenate([m._plane for m in unique]) if unique else np.zeros(0)
        self._first = starts[:-1].astype(np.int64)
        self._extent = np.array([mesh.extent for mesh in unique]).reshape(-1)

    def _matrices(self, rows):
        """The local -> world matrices (len(rows), 4, 4) of placements ``rows``, gathered from the
        placements' own matrices and the instance stacks."""
        block = np.searchsorted(self._block_start, rows, side="right") - 1
        out = np.empty((len(rows), 4, 4))
        for b in np.unique(block):
            chosen = block == b
            source, local = self._blocks[b], rows[chosen] - self._block_start[b]
            if not isinstance(source, np.ndarray):
                out[chosen] = [source[k] for k in local]
            elif chosen.all():
                np.take(source, local, axis=0, out=out)
            else:
                out[chosen] = source[local]
        return out

    def __getstate__(self):
        state = dict(self.__dict__)
        del state["_scenes"], state["_kernel_tables"], state["_lock"]
        state.pop("_owners", None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state, _scenes=None, _kernel_tables=None, _lock=threading.Lock())

    def _embree_scenes(self):
        """Each frame's Embree scene of placements (one instance array per datablock and visibility word,
        and one geometry of the triangles of the meshes placed once), built once per process, with the
        tables that name a hit's placement (:func:`~etendue.engine.geometry.embree.closest_in_frame`'s
        ``owners``)."""
        with self._lock:
            if self._scenes is None:
                # Merged: the meshes placed once and seen by every kind of ray (a merged geometry has one mask).
                once = (np.bincount(self._datablock, minlength=len(self._datablocks))[self._datablock] == 1) \
                    & ((self._masks & EVERY) == EVERY)
                scenes, start, entries, parts, rows = [], [], [], [], 0
                frame_groups, group_first, grouped = [], [], []
                for members, affine in zip(self.frames, self.to_frame):
                    alone = once[members]
                    merged = None
                    if alone.any():
                        merged, entry, part = self._merged(members[alone], self._frame_transforms(members[alone],
                                                                                                  affine))
                        start.append(rows)
                        entries.append(entry)
                        parts.append(part)
                        rows += len(entry)
                    else:
                        start.append(-1)
                    # The instanced placements, grouped by datablock and then word: one instance array each,
                    # its transforms written into Embree's buffer a block of rows at a time.
                    shared = members[~alone]
                    shared = shared[np.lexsort((self._masks[shared], self._datablock[shared]))]
                    mesh, mask = self._datablock[shared], self._masks[shared]
                    first = np.flatnonzero(np.r_[True, (mesh[1:] != mesh[:-1]) | (mask[1:] != mask[:-1])]) \
                        if len(shared) else np.zeros(0, dtype=np.int64)
                    last = np.r_[first[1:], len(shared)].astype(np.int64)
                    frame_groups.append(len(group_first))
                    group_first.extend(sum(map(len, grouped)) + first)
                    grouped.append(shared)
                    scenes.append(embree.frame_scene(
                        [(self._datablocks[mesh[i]].embree_scene(), mask[i], j - i,
                          functools.partial(self._write_transforms, shared[i:j], affine)) for i, j in zip(first, last)],
                        merged))
                none = np.zeros(0, dtype=np.int64)
                self._owners = (np.array(start, dtype=np.int64), np.concatenate(entries or [none]),
                                np.concatenate(parts or [none]), np.array(frame_groups, dtype=np.int64),
                                np.array(group_first, dtype=np.int64), np.concatenate(grouped or [none]))
                self._scenes = scenes
            return self._scenes

    def _frame_transforms(self, rows, affine):
        """The maps (len(rows), 3, 4) (linear part, then translation) from placements ``rows``' recentred
        mesh frames to the frame of the world -> frame map ``affine`` (3, 4): x = A (L (x_rc + c) + b) + a
        = (A L) x_rc + A (L c + b) + a."""
        matrices = self._matrices(rows)
        transforms = np.empty((len(rows), 3, 4))
        transforms[:, :, :3] = np.einsum("ij,kjl->kil", affine[:, :3], matrices[:, :3, :3])
        transforms[:, :, 3] = _placed_centres(matrices, self._centre[self._datablock[rows]]) @ affine[:, :3].T \
            + affine[:, 3]
        return transforms

    def _write_transforms(self, rows, affine, buffer):
        """:meth:`_frame_transforms` of ``rows`` into ``buffer`` (len(rows), 4, 3) float32 (Embree's
        column-major 3x4 layout), :data:`BLOCK` rows at a time (bounded temporaries)."""
        for i in range(0, len(rows), BLOCK):
            buffer[i:i + BLOCK] = self._frame_transforms(rows[i:i + BLOCK], affine).transpose(0, 2, 1)

    def _merged(self, members, transforms):
        """The triangles of placements ``members`` (each its mesh's only one) in one geometry: (vertices
        mapped by ``transforms`` (k, 3, 4), triangles), and per triangle its placement and its index in
        that placement's mesh."""
        meshes = [self._datablocks[k] for k in self._datablock[members]]
        vertices = np.concatenate([mesh.vertices @ a[:, :3].T + a[:, 3] for mesh, a in zip(meshes, transforms)])
        counts = np.array([len(mesh.vertices) for mesh in meshes])
        shift = np.repeat(np.cumsum(counts) - counts, [len(mesh.triangles) for mesh in meshes])
        triangles = np.concatenate([mesh.triangles for mesh in meshes]) + shift[:, None]
        entry = np.repeat(members, [len(mesh.triangles) for mesh in meshes]).astype(np.int64)
        part = np.concatenate([np.arange(len(mesh.triangles), dtype=np.int64) for mesh in meshes])
        return (vertices, triangles), entry, part

    def tables(self):
        """The tables :func:`closest_mesh_hit`, :func:`mesh_normal` and :func:`mesh_offset` read (a tuple,
        built once per process; it holds the Embree scenes' handles: keep this accelerator alive while it
        is in use)."""
        if self._kernel_tables is None:
            embree.library()  # the kernels' machine code calls into it, even with no frame to trace
            handles = np.array([scene.handle for scene in self._embree_scenes()], dtype=np.uintp)
            self._kernel_tables = (handles, np.ascontiguousarray(self.to_frame), self.frame_radius, self._identity,
                                   self._inverse, self._offset, self._datablock, self._centre, self._first,
                                   self._normals, self._plane, self._max_scale, self._extent, self._owners)
        return self._kernel_tables

    def placement_meshes(self):
        """(the distinct meshes, each placement's index among them (placements,) int64)."""
        return list(self._datablocks), self._datablock

    def intersect(self, origins, directions, t_max):
        """Closest hits of world rays (3, m) with t < ``t_max`` (m,): t (inf where none), the placement's
        number (-1 where none) and the hit triangle (0 where none)."""
        m = origins.shape[1]
        t, entry, part = np.empty(m), np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
        _intersect(self.tables(), np.ascontiguousarray(origins), np.ascontiguousarray(directions),
                   kernel_array(t_max, (m,), np.float64), t, entry, part, *embree.ray_storage())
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


def _placed_centres(matrices, centres):
    """World centres (k, 3) of placed meshes' bounding boxes, L c + b (m), from the placements'
    local -> world ``matrices`` (k, 4, 4) and their meshes' recentring ``centres`` (k, 3)."""
    return np.einsum("kij,kj->ki", matrices[:, :3, :3], centres) + matrices[:, :3, 3]


@per_ray
def closest_mesh_hit(meshes, ox, oy, oz, dx, dy, dz, t_max, mask, ray, ids, address):
    """Closest hit with t < ``t_max`` of one world ray among the placements of ``meshes``
    (:meth:`Accelerator.tables`) whose mask shares a bit with the ray's ``mask``, frame by frame:
    (t (inf: none), placement (-1: none), triangle)."""
    t_best, entry, part = t_max, -1, 0
    for f in range(meshes[0].shape[0]):
        t, e, k = embree.closest_in_frame(meshes[0][f], meshes[1], f, meshes[2][f], ox, oy, oz, dx, dy, dz, t_best,
                                          mask, meshes[3], meshes[4], meshes[5], meshes[6], meshes[7], meshes[8],
                                          meshes[9], meshes[10], meshes[13], ray, ids, address)
        if e >= 0 and t < t_best:
            t_best, entry, part = t, e, k
    return (t_best if entry >= 0 else np.inf), entry, part


@per_ray
def mesh_normal(meshes, e, k):
    """Unit world geometric normal of triangle ``k`` of placement ``e`` (the float64 triangle normal,
    through the placement's inverse transpose)."""
    identity, inverse, normals = meshes[3], meshes[4], meshes[9]
    j = meshes[8][meshes[6][e]] + k
    nx, ny, nz = normals[0, j], normals[1, j], normals[2, j]
    if identity[e]:
        return nx, ny, nz
    m = inverse[e]  # the normal matrix is its transpose
    wx = m[0, 0] * nx + m[1, 0] * ny + m[2, 0] * nz
    wy = m[0, 1] * nx + m[1, 1] * ny + m[2, 1] * nz
    wz = m[0, 2] * nx + m[1, 2] * ny + m[2, 2] * nz
    length = np.sqrt(wx * wx + wy * wy + wz * wz)
    return wx / length, wy / length, wz / length


@per_ray
def mesh_offset(meshes, e, px, py, pz):
    """Spawn offset (m) of a hit at world point ``p`` on placement ``e``: :func:`float32_offset` of the
    point's largest coordinate in the recentred mesh frame, times the placement's largest stretch."""
    identity, max_scale, extent = meshes[3], meshes[11], meshes[12]
    qx, qy, qz = mesh_point(identity, meshes[4], meshes[5], meshes[6], meshes[7], e, px, py, pz)
    length = float32_offset(max(abs(qx), abs(qy), abs(qz)), extent[meshes[6][e]])
    return length if identity[e] else length * max_scale[e]


@per_ray
def mesh_point(identity, inverse, offset, datablock, centre, e, px, py, pz):
    """World point ``p`` in placement ``e``'s recentred mesh frame (the frame of
    :attr:`~etendue.engine.geometry.mesh.TriangleMesh.vertices`), float64; the placements' tables
    (:meth:`Accelerator.tables` 3 to 7: whether each is the identity, inverse linear maps, offsets,
    datablocks, and the datablocks' centres)."""
    if not identity[e]:
        m = inverse[e]
        qx, qy, qz = px - offset[e, 0], py - offset[e, 1], pz - offset[e, 2]
        px = m[0, 0] * qx + m[0, 1] * qy + m[0, 2] * qz
        py = m[1, 0] * qx + m[1, 1] * qy + m[1, 2] * qz
        pz = m[2, 0] * qx + m[2, 1] * qy + m[2, 2] * qz
    c = datablock[e]
    return px - centre[c, 0], py - centre[c, 1], pz - centre[c, 2]


@ray_loop
def _intersect(meshes, origins, directions, t_max, t_out, entry_out, part_out, ray, ids, address):
    for i in range(origins.shape[1]):
        t_out[i], entry_out[i], part_out[i] = closest_mesh_hit(
            meshes, origins[0, i], origins[1, i], origins[2, i], directions[0, i], directions[1, i],
            directions[2, i], t_max[i], embree.ALL_MASK, ray, ids, address)
