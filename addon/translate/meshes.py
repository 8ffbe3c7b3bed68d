"""Blender mesh-like objects and their instances -> engine primitives and instances; which instances are
traced.

Objects
    Evaluated meshes (modifiers applied) are read once per evaluated mesh datablock and instanced by
    transform: linked duplicates, collection instances and geometry-nodes instances share one
    :class:`~etendue.engine.TriangleMesh` per material slot, and so do datablocks of the same evaluated
    geometry (a geometry-nodes copy of an object's mesh). Instances of one mesh with the same materials
    become one :class:`~etendue.engine.Instances` group (:class:`MeshPlacements`): a mesh plus a stack of
    matrices. ``Object.etendue.shape`` replaces the mesh
    by an exact Sphere / Disk / Rectangle fitted to the local bounding box, ``Object.etendue.light_target``
    sets the primitive's ``target``. Objects whose ``etendue.observer.kind`` is not NONE are observers,
    never geometry. Smooth-shaded faces are traced flat (the engine has no interpolated shading normals;
    one warning per mesh: a smooth 32 x 16 UV sphere of Blender's default material, parity image regions
    -2 % to +1 % against Cycles, within noise; facets show pixel by pixel). Volume objects become a box
    holding their medium (:mod:`.vdb`), per instance. A
    VIEWPORT depsgraph still holds objects disabled for rendering; they are skipped here (``hide_render``
    of the object, of its instancer, or of every collection holding it).
"""

import hashlib

import numpy as np

from ...engine import (DegenerateMeshError, Disk, Primitive, RayKind, Rectangle, Sphere, Transform,
                       TriangleMesh)
from ...engine import translate as translate_to
from ...engine.geometry.transform import affine_matrices
from .nodes import etendue_settings
from .textures import corner_coordinates, uses_images

MESH_TYPES = {"MESH", "CURVE", "SURFACE", "FONT", "META"}


def _read_mesh(obj):
    """(vertices (n, 3) float64 BU, triangles (m, 3) int, material indices (m,), whether any triangle is
    smooth-shaded, the corner coordinates of textures (:func:`~.textures.corner_coordinates`, {} unless
    its materials hold image textures)) of an evaluated object."""
    mesh = obj.to_mesh()
    try:
        if mesh is None:
            return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64), False, {}
        nv = len(mesh.vertices)
        if len(mesh.polygons) and not len(mesh.loop_triangles):
            mesh.calc_loop_triangles()
        nt = len(mesh.loop_triangles)
        co = np.empty(3 * nv, dtype=np.float32)
        mesh.vertices.foreach_get("co", co)
        tris = np.empty(3 * nt, dtype=np.int32)
        mesh.loop_triangles.foreach_get("vertices", tris)
        slots = np.empty(nt, dtype=np.int32)
        mesh.loop_triangles.foreach_get("material_index", slots)
        smooth = np.empty(nt, dtype=bool)
        mesh.loop_triangles.foreach_get("use_smooth", smooth)
        vertices = co.reshape(nv, 3).astype(np.float64)
        textured = uses_images(slot.material for slot in obj.material_slots)
        coordinates = corner_coordinates(mesh, vertices) if textured and nt else {}
        return vertices, tris.reshape(nt, 3).astype(np.int64), slots, bool(smooth.any()), coordinates
    finally:
        obj.to_mesh_clear()


def build_geometry(obj, name, warn, built):
    """Shapes of one evaluated mesh datablock: a list of (material slot, shape, local Transform or None).

    ``built``: the shapes already built, by :func:`geometry_key` and by content. Datablocks whose evaluated
    geometry is the same (a geometry-nodes Object Info node hands Instance on Points a copy of the object's
    mesh) get the same shapes: one TriangleMesh, not one per copy."""
    vertices, triangles, slots, smooth, coordinates = _read_mesh(obj)
    if len(triangles) == 0:
        return []  # no faces (points, edges, empty geometry): nothing to trace, silently
    broken = ~np.all(np.isfinite(vertices[np.unique(triangles)]), axis=1)
    if broken.any():
        warn(f"object '{name}': {int(broken.sum())} vertex(es) of its faces have NaN or infinite coordinates: "
             "skipped")
        return []
    settings = etendue_settings(obj)
    shape = getattr(settings, "shape", "MESH") if settings is not None else "MESH"
    arrays = (vertices, triangles, slots, *coordinates.values())
    content = ("CONTENT", shape, smooth, tuple(coordinates),
               hashlib.blake2b(b"".join(np.ascontiguousarray(a).tobytes() for a in arrays)).digest())
    if content not in built:
        built[content] = _shapes(vertices, triangles, slots, smooth, shape, name, warn, coordinates)
    return built[content]


def _shapes(vertices, triangles, slots, smooth, shape, name, warn, coordinates):
    """The shapes of :func:`build_geometry` from the datablock's arrays (``smooth``: any face
    smooth-shaded, ``coordinates`` per triangle corner) and its ``shape`` override."""
    if shape != "MESH":
        used = vertices[np.unique(triangles)]
        lo, hi = used.min(axis=0), used.max(axis=0)
        centre, dims = 0.5 * (lo + hi), hi - lo
        place = translate_to(*centre)
        try:
            if shape == "SPHERE":
                surface = Sphere(0.5 * dims.max())
            elif shape == "DISK":
                surface = Disk(0.5 * max(dims[0], dims[1]))
            else:
                surface = Rectangle(dims[0], dims[1])
        except ValueError:
            warn(f"object '{name}': its bounding box is flat or empty, no {shape.lower()} fits: skipped")
            return []
        return [(int(slots[0]), surface, place)]
    if smooth:
        warn(f"object '{name}': smooth shading traced flat (no interpolated normals; a smooth 32 x 16 UV sphere: "
             "parity regions -2 % to +1 %)")
    parts = []
    degenerate = 0
    for slot in np.unique(slots):
        subset = triangles[slots == slot]
        used, inverse = np.unique(subset, return_inverse=True)
        corners = {key: values[slots == slot] for key, values in coordinates.items()}
        try:
            parts.append((int(slot), TriangleMesh(vertices[used], inverse.reshape(-1, 3), corners), None))
        except DegenerateMeshError:
            degenerate += 1
    if not parts:
        warn(f"object '{name}': degenerate mesh (no triangle of non-zero area): skipped")
    elif degenerate:
        warn(f"object '{name}': {degenerate} material slot(s) hold only zero-area triangles: skipped")
    return parts


def geometry_key(obj):
    """Evaluated geometry is shared by everything that instances the same evaluated datablock."""
    data = obj.data
    shape = getattr(etendue_settings(obj), "shape", "MESH") if etendue_settings(obj) is not None else "MESH"
    if obj.type == "MESH" and data is not None:
        return ("MESH", data.as_pointer(), shape)
    return (obj.type, obj.original.as_pointer(), data.as_pointer() if data is not None else 0, shape)


def slot_material(obj, slot):
    slots = obj.material_slots
    return slots[slot].material if 0 <= slot < len(slots) else None


_TARGET = {"AUTO": None, "YES": True, "NO": False}


class MeshPlacements:
    """The mesh-like instances of one translation, grouped for :meth:`Scene.add_instances
    <etendue.engine.Scene.add_instances>`: ten thousand instances of one mesh cost its shapes once and a
    (k, 4, 4) stack of matrices, not a Primitive and a Transform each.

    Instances share a group when they share the evaluated geometry's shapes (:func:`geometry_key`,
    :func:`build_geometry`), the engine material of every slot (object-linked slots differ per object),
    the light-target setting and the ray visibility. :meth:`add_to` places a group of one instance, and every instance of
    an analytic shape (``etendue.shape``), as a :class:`~etendue.engine.Primitive` named after its object,
    and a larger mesh group as one :class:`~etendue.engine.Instances` named after its first instance
    (" + k - 1 more" when the names differ). Groups are placed in the order of their first instance.

    ``material_of(material)``: the engine Material of a Blender material (or None), converted once per
    material by the caller.
    """

    def __init__(self, metres_per_unit, material_of, warn):
        self.metres_per_unit = float(metres_per_unit)
        self.material_of, self.warn = material_of, warn
        self.geometry = {}  # shapes by geometry_key and by content (build_geometry)
        self.groups = {}  # (shapes, materials, target) -> _Group

    def add(self, obj, matrix_world, name, visibility=RayKind.ALL):
        """One instance of a mesh-like evaluated object at ``matrix_world`` (BU, read now: a depsgraph
        instance's matrix changes as its iterator moves on), named ``name`` in warnings and primitives,
        seen by the rays of ``visibility`` (:func:`.visibility.object_visibility`)."""
        key = geometry_key(obj)
        if key not in self.geometry:
            self.geometry[key] = build_geometry(obj, name, self.warn, self.geometry)
        parts = self.geometry[key]
        if not parts:
            return
        materials = tuple(self.material_of(slot_material(obj, slot)) for slot, _, _ in parts)
        settings = etendue_settings(obj)
        target = _TARGET.get(getattr(settings, "light_target", "AUTO") if settings is not None else "AUTO")
        group_key = (id(parts), tuple(id(m) for m in materials), target, int(visibility))
        if group_key not in self.groups:
            self.groups[group_key] = _Group(parts, materials, target, visibility)
        group = self.groups[group_key]
        group.matrices.append(np.array(matrix_world, dtype=np.float64))
        group.names.append(name)

    def add_to(self, scene):
        """Add every group to the engine ``scene``; instances whose matrix places nothing are warned about
        (:func:`placeable`) and skipped."""
        for group in self.groups.values():
            matrices, names = np.array(group.matrices).reshape(-1, 4, 4), group.names
            try:
                affine_matrices(matrices)
            except ValueError:  # name the bad ones, keep the rest
                good = [placeable(m, name, self.warn) for m, name in zip(matrices, names)]
                matrices, names = matrices[good], [name for name, ok in zip(names, good) if ok]
            if not len(matrices):
                continue
            matrices[:, :3, :] *= self.metres_per_unit  # local BU -> world metres (settings.to_metres)
            name = names[0] if len(set(names)) == 1 else f"{names[0]} + {len(names) - 1} more"
            for (_, surface, local), material in zip(group.parts, group.materials):
                placed = matrices if local is None else matrices @ local.matrix
                if len(placed) > 1 and isinstance(surface, TriangleMesh):
                    scene.add_instances(surface, material, placed, group.target, name, group.visibility)
                    continue
                for matrix, single in zip(placed, names):
                    scene.add_primitive(Primitive(surface, material, Transform(matrix), group.target, single,
                                                  group.visibility))


class _Group:
    """Instances of one :class:`MeshPlacements` group: the shared shapes ((slot, shape, local Transform
    or None) each), their engine materials, target and ray visibility, and per instance its matrix (BU)
    and name."""

    __slots__ = ("parts", "materials", "target", "visibility", "matrices", "names")

    def __init__(self, parts, materials, target, visibility):
        self.parts, self.materials, self.target, self.visibility = parts, materials, target, visibility
        self.matrices, self.names = [], []


class RenderVisibility:
    """Which instances a VIEWPORT depsgraph holds that are disabled for rendering: ``hide_render`` of the
    object, of its instancer, or of every collection of the scene holding it. The collections are walked
    once (``Object.users_collection`` scans every collection's objects per call: quadratic in a scene of
    many objects)."""

    def __init__(self, scene):
        self.linked, self.enabled = set(), set()

        def walk(collection, shown):
            shown = shown and not collection.hide_render
            pointers = {obj.as_pointer() for obj in collection.objects}
            self.linked |= pointers
            if shown:
                self.enabled |= pointers
            for child in collection.children:
                walk(child, shown)

        walk(scene.collection, True)

    def hidden(self, inst):
        obj = inst.object.original
        if obj.hide_render:
            return True
        if inst.is_instance:
            parent = inst.parent
            return parent is not None and parent.original.hide_render
        pointer = obj.as_pointer()
        return pointer in self.linked and pointer not in self.enabled


def placeable(matrix_world, name, warn):
    """Whether ``matrix_world`` places an object (an engine Transform accepts it); if not, a warning names
    the object and why (a zero scale on an axis, a NaN or infinite entry): it is skipped, the render
    goes on."""
    try:
        Transform(np.array(matrix_world, dtype=np.float64).reshape(4, 4))
    except ValueError as error:
        warn(f"object '{name}': {error}: skipped")
        return False
    return True
