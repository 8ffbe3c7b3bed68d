"""Triangle meshes intersected by Embree 4 (:mod:`.embree`) and refined in float64.

Embree works in float32. A mesh therefore stores its vertices recentred on their bounding-box centre
(so float32 keeps precision relative to the mesh's own size, wherever the mesh sits), rays reach Embree
already shifted into that frame in float64, and every Embree hit is refined in float64 on the hit
triangle: the ray parameter is recomputed from the triangle's plane, and the geometric normal comes from
the float64 vertices. Spawned rays are offset by a length that scales with the hit point's magnitude in
the mesh frame (:func:`float32_offset`).

One Embree scene is built per mesh and shared by every placement of it (the scene-wide
:class:`~etendue.engine.geometry.accelerator.Accelerator` instances it). A mesh pickles without it (each
process that unpickles one, e.g. a cluster worker, builds its own on first use).
"""

import threading

import numpy as np

from ..jit import per_ray
from . import embree

# float32 relative rounding is 2**-24; Embree's watertight test and the float32 cast of origins and
# directions stay within a few ulps of that. 16 ulps of the hit point's magnitude is a safe offset.
_FLOAT32_RELATIVE_ERROR = 16 * 2.0**-24


@per_ray
def float32_offset(magnitude, extent):
    """Spawn offset (m) off a mesh hit whose largest coordinate in the recentred mesh frame is
    ``magnitude`` (m), on a mesh of bounding-box diagonal ``extent`` (m)."""
    return _FLOAT32_RELATIVE_ERROR * (magnitude + 1e-3 * extent)


class DegenerateMeshError(ValueError):
    """The mesh has no triangle of non-zero area, or malformed vertex / index arrays."""


def _corner_coordinates(coordinates, count, usable):
    """The corner-coordinate sets of :class:`TriangleMesh` (``count`` triangles given, ``usable`` kept)."""
    kept = {}
    for name, values in dict(coordinates or {}).items():
        values = np.asarray(values)
        if not isinstance(name, str) or values.shape != (count, 3, 2) or not np.all(np.isfinite(values)):
            raise DegenerateMeshError(f"corner coordinates {name!r} must be a ({count}, 3, 2) array of finite "
                                      f"values (one (u, v) per triangle corner), got shape {values.shape}")
        kept[name] = np.ascontiguousarray(values[usable], dtype=np.float32)
    return kept


class TriangleMesh:
    """A triangle mesh (vertices in m, local frame); faces are one-sided only for emission.

    The face normal follows the right-hand rule on (v0, v1, v2). Zero-area triangles are kept out of
    Embree (they can never be hit) and counted in ``degenerate_triangles``.

    ``coordinates``: named corner-coordinate sets for textures (a UV map, Blender's Generated or Object
    coordinates), {name: (triangles, 3, 2) values at each triangle's three corners}, kept as float32
    (24 bytes per triangle and set) for the usable triangles, in :attr:`coordinates`.
    """

    def __init__(self, vertices, triangles, coordinates=None):
        vertices = np.asarray(vertices, dtype=np.float64)
        triangles = np.asarray(triangles)
        if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) < 3:
            raise DegenerateMeshError("vertices must be an (n >= 3, 3) array of positions in m")
        if not np.all(np.isfinite(vertices)):
            raise DegenerateMeshError("vertices contain NaN or infinite coordinates")
        if triangles.ndim != 2 or triangles.shape[1] != 3 or len(triangles) == 0:
            raise DegenerateMeshError("triangles must be a non-empty (n, 3) integer array")
        if not np.issubdtype(triangles.dtype, np.integer):
            raise DegenerateMeshError("triangles must hold integer vertex indices")
        if triangles.min() < 0 or triangles.max() >= len(vertices):
            raise DegenerateMeshError(f"triangle indices must lie in [0, {len(vertices) - 1}]")
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        self.centre = 0.5 * (lo + hi)
        self.vertices = vertices - self.centre
        v0, v1, v2 = (self.vertices[triangles[:, k]] for k in range(3))
        with np.errstate(over="ignore", invalid="ignore"):
            cross = np.cross(v1 - v0, v2 - v0)
            double_area = np.linalg.norm(cross, axis=1)
        if not np.all(np.isfinite(double_area)):
            raise DegenerateMeshError("vertex coordinates are too large: triangle areas overflow float64 "
                                      "(give the mesh in a unit where its size is below ~1e150)")
        extent = float(np.linalg.norm(hi - lo))
        usable = double_area > (1e-14 * extent) ** 2
        if not usable.any():
            raise DegenerateMeshError("mesh has no triangle of non-zero area")
        self.degenerate_triangles = int((~usable).sum())
        # Only usable triangles are kept; primitive ids index these arrays.
        self.triangles = np.ascontiguousarray(triangles[usable], dtype=np.int32)
        # Per-triangle unit normals, (3, n) structure-of-arrays.
        self._normals = np.ascontiguousarray((cross[usable] / double_area[usable, None]).T)
        # Plane offsets n . v0 in the recentred frame: a hit's t is (offset - n . o) / (n . d).
        self._plane = np.einsum("ij,ji->i", v0[usable], self._normals)
        self.coordinates = _corner_coordinates(coordinates, len(triangles), usable)
        self.triangle_areas = 0.5 * double_area[usable]
        self.area = float(self.triangle_areas.sum())
        self.extent = extent
        radius = float(np.linalg.norm(self.vertices, axis=1).max())
        self.bounding_sphere = (self.centre.copy(), radius)
        self._embree = None
        self._lock = threading.Lock()

    def corners(self):
        """The recentred float64 vertices (triangles, 3, 3) at each usable triangle's corners (m)."""
        return self.vertices[self.triangles]

    @classmethod
    def box(cls, size):
        """An axis-aligned box of edge lengths ``size`` = (sx, sy, sz) m centred on the origin, normals out."""
        half = 0.5 * np.asarray(size, dtype=np.float64)
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)
        faces = np.array([
            [0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
            [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3],
        ])
        return cls(corners * half, faces)

    @classmethod
    def prism(cls, outline_xz, length):
        """A right prism: the convex polygon ``outline_xz`` ((n, 2) points (x, z), m, either winding)
        extruded over -length/2 <= y <= length/2, normals out (prisms, slabs, wedges)."""
        outline = np.asarray(outline_xz, dtype=np.float64)
        x, z = outline[:, 0], outline[:, 1]
        if np.dot(x, np.roll(z, -1)) - np.dot(np.roll(x, -1), z) < 0:
            outline = outline[::-1]  # counter-clockwise in (x, z)
        n = len(outline)
        half = 0.5 * float(length)
        vertices = np.array([[x, y, z] for y in (-half, half) for x, z in outline])
        caps = [(0, j, j + 1) for j in range(1, n - 1)] + [(n, n + j + 1, n + j) for j in range(1, n - 1)]
        sides = [face for j in range(n) for face in ((j, n + j, n + (j + 1) % n), (j, n + (j + 1) % n, (j + 1) % n))]
        return cls(vertices, np.array(caps + sides))

    def __getstate__(self):
        state = dict(self.__dict__)
        del state["_embree"], state["_lock"]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state, _embree=None, _lock=threading.Lock())

    def embree_scene(self):
        """This mesh's Embree scene (recentred vertices), built on first use in each process."""
        with self._lock:
            if self._embree is None:
                self._embree = embree.mesh_scene(self.vertices, self.triangles)
            return self._embree

    def intersect(self, o, d):
        """Closest hit for local rays (o, d (3, m) in the mesh's original frame, float64).

        Embree finds the triangle in float32 from rays shifted into the recentred frame; ``t`` is then
        recomputed in float64 from the triangle's plane, t = ((v0 - o) . n) / (d . n).
        """
        m = o.shape[1]
        t, part = np.empty(m), np.empty(m, dtype=np.int64)
        embree.trace_mesh(self.embree_scene().handle, self.centre, self.bounding_sphere[1] * (1 + 1e-6), self._normals,
                          self._plane, np.ascontiguousarray(o), np.ascontiguousarray(d), t, part)
        return t, part
