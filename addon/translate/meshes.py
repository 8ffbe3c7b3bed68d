"""Blender mesh-like objects and their instances -> engine primitives; which instances are traced.

Objects
    Evaluated meshes (modifiers applied) are read once per evaluated mesh datablock and instanced by
    transform: linked duplicates, collection instances and geometry-nodes instances share one
    :class:`~etendue.engine.TriangleMesh` per material slot, and so do datablocks of the same evaluated
    geometry (a geometry-nodes copy of an object's mesh). ``Object.etendue.shape`` replaces the mesh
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

from ...engine import DegenerateMeshError, Disk, Primitive, RayKind, Rectangle, Sphere, Transform, TriangleMesh
from ...engine import translate as translate_to
from ..settings import to_metres
from .nodes import etendue_settings

MESH_TYPES = {"MESH", "CURVE", "SURFACE", "FONT", "META"}


def _read_mesh(obj):
    """(vertices (n, 3) float64 BU, triangles (m, 3) int, material indices (m,), whether any triangle is
    smooth-shaded) of an evaluated object."""
    mesh = obj.to_mesh()
    try:
        if mesh is None:
            return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64), False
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
        return co.reshape(nv, 3).astype(np.float64), tris.reshape(nt, 3).astype(np.int64), slots, bool(smooth.any())
    finally:
        obj.to_mesh_clear()


def build_geometry(obj, name, warn, built):
    """Shapes of one evaluated mesh datablock: a list of (material slot, shape, local Transform or None).

    ``built``: the shapes already built, by :func:`geometry_key` and by content. Datablocks whose evaluated
    geometry is the same (a geometry-nodes Object Info node hands Instance on Points a copy of the object's
    mesh) get the same shapes: one TriangleMesh, not one per copy."""
    vertices, triangles, slots, smooth = _read_mesh(obj)
    if len(triangles) == 0:
        return []  # no faces (points, edges, empty geometry): nothing to trace, silently
    broken = ~np.all(np.isfinite(vertices[np.unique(triangles)]), axis=1)
    if broken.any():
        warn(f"object '{name}': {int(broken.sum())} vertex(es) of its faces have NaN or infinite coordinates: "
             "skipped")
        return []
    settings = etendue_settings(obj)
    shape = getattr(settings, "shape", "MESH") if settings is not None else "MESH"
    content = ("CONTENT", shape, smooth, hashlib.blake2b(b"".join(np.ascontiguousarray(a).tobytes()
                                                          for a in (vertices, triangles, slots))).digest())
    if content not in built:
        built[content] = _shapes(vertices, triangles, slots, smooth, shape, name, warn)
    return built[content]


def _shapes(vertices, triangles, slots, smooth, shape, name, warn):
    """The shapes of :func:`build_geometry` from the datablock's arrays (``smooth``: any face
    smooth-shaded) and its ``shape`` override."""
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
        try:
            parts.append((int(slot), TriangleMesh(vertices[used], inverse.reshape(-1, 3)), None))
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


def instance_primitives(obj, matrix_world, metres_per_unit, name, geometry, material_of, warn,
                        visibility=RayKind.ALL):
    """The primitives of one instance of a mesh-like object, placed by its ``matrix_world`` (BU), seen by
    the rays of ``visibility`` (:func:`.visibility.object_visibility`).

    ``geometry``: the shapes already built, by :func:`geometry_key` and by content (filled here: instances
    of one evaluated datablock, or of datablocks of the same geometry, share its shapes); ``material_of(material)``: the engine Material of a Blender
    material (or None), converted once per material by the caller.
    """
    key = geometry_key(obj)
    if key not in geometry:
        geometry[key] = build_geometry(obj, name, warn, geometry)
    parts = geometry[key]
    if not parts:
        return []
    transform = to_metres(matrix_world, metres_per_unit)
    settings = etendue_settings(obj)
    target = _TARGET.get(getattr(settings, "light_target", "AUTO") if settings is not None else "AUTO")
    return [Primitive(surface, material_of(slot_material(obj, slot)),
                      transform if local is None else transform @ local, target, name, visibility)
            for slot, surface, local in parts]


def render_collections(scene):
    """Pointers of the collections of ``scene`` enabled for rendering (not under a hide_render one)."""
    enabled = set()

    def walk(collection):
        if collection.hide_render:
            return
        enabled.add(collection.as_pointer())
        for child in collection.children:
            walk(child)

    walk(scene.collection)
    return enabled


def hidden_in_render(inst, enabled):
    obj = inst.object.original
    if obj.hide_render:
        return True
    if inst.is_instance:
        parent = inst.parent
        return parent is not None and parent.original.hide_render
    collections = list(obj.users_collection)
    return bool(collections) and not any(c.as_pointer() in enabled for c in collections)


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
