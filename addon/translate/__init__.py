"""Blender depsgraph -> Étendue engine scene.

:func:`translate` reads an evaluated depsgraph (RENDER inside a render engine, or VIEWPORT from
``context.evaluated_depsgraph_get()``) and returns a :class:`Translation`: the engine
:class:`~etendue.engine.Scene` in metres (:mod:`etendue.addon.settings`), the observer objects, the
scene camera and one-line warnings about everything that had to be approximated.

The translators, one module per kind of Blender data (each documents what it reads and how):

* :mod:`.units`: band-less Blender quantities (W, colours) -> spectra;
* :mod:`.meshes`: mesh-like objects and their instances, and which instances are traced;
* :mod:`.lights`: Blender lights, one converter per light type;
* :mod:`.visibility`: ray-visibility flags of objects and lights; holdouts and shadow catchers refused;
* :mod:`.surfaces`: a material's Surface shader (and Étendue's overrides), the world's background;
* :mod:`.volumes`: Volume shaders -> media (a material's interior, the world medium);
* :mod:`.vdb`: file-backed Volume objects (OpenVDB grids);
* :mod:`.nodes`: node-tree reading and warnings shared by surfaces and volumes; :mod:`.tables`: the
  'nm:value' tables of Étendue's settings.

Bad values (one object or value never sinks the render; each is warned, naming the object or material)
    An object (mesh, light or volume) whose world matrix is singular (a zero scale on an axis) or holds
    NaN or infinity is skipped, and so is a mesh with a NaN or infinite vertex on a face. A NaN or
    infinite node input (a colour channel, a strength) reads as 0; a negative emission strength emits
    nothing (as in Cycles). NaN voxels of a grid read as 0 (:mod:`.vdb`).
"""

from dataclasses import dataclass, field

from ...engine import RayKind, Scene
from .. import settings as run_settings
from ..settings import to_metres
from .lights import convert_light
from .meshes import MESH_TYPES, MeshPlacements, RenderVisibility, placeable
from .nodes import etendue_settings
from .surfaces import convert_material, convert_world
from .vdb import convert_volume_object
from .visibility import light_visibility, object_visibility, refuse_compositing, world_visibility
from .volumes import convert_world_medium


@dataclass
class Translation:
    """The result of :func:`translate`.

    ``scene``: the engine scene (metres). ``observers``: an :class:`ObserverEntry`
    ``(name, object, matrix_world)`` per observer object (the matrix a copy, BU). ``metres_per_unit``: the
    scene's scale_length (1.0 when it reads 0). ``camera``: the evaluated scene camera or None.
    ``warnings``: one-line strings, no duplicates.
    """

    scene: Scene
    observers: list = field(default_factory=list)
    metres_per_unit: float = 1.0
    camera: object = None
    warnings: list = field(default_factory=list)


class ObserverEntry(tuple):
    """``(name, object, matrix_world)`` of an observer in the depsgraph.

    ``object`` is the evaluated object (``settings`` gives its current ``etendue.observer``); ``matrix_world``
    is a copy (``mathutils.Matrix``, BU) of the instance's world matrix, taken before the depsgraph
    iterator moved on (for instances it differs from ``object.matrix_world``).
    ``transform(metres_per_unit)`` gives the engine transform.
    """

    def __new__(cls, name, obj, matrix_world):
        return super().__new__(cls, (name, obj, matrix_world))

    @property
    def name(self):
        return self[0]

    @property
    def object(self):
        return self[1]

    @property
    def matrix_world(self):
        return self[2]

    @property
    def settings(self):
        """The current ``etendue.observer`` settings, read from the original object.

        Read them here rather than from ``object``: editing Étendue properties from Python does not
        tag the object for the depsgraph, so the evaluated copy of a reused VIEWPORT depsgraph keeps
        the old values until something else (a move, ``update_tag()``) re-evaluates it.
        """
        return etendue_settings(self[1]).observer

    def transform(self, metres_per_unit):
        return to_metres(self.matrix_world, metres_per_unit)


class _Warnings:
    """Collects unique one-line warnings into a caller's list."""

    def __init__(self, target):
        self.list = target if target is not None else []
        self._seen = set(self.list)

    def __call__(self, message):
        if message not in self._seen:
            self._seen.add(message)
            self.list.append(message)


def _observer_kind(obj):
    settings = etendue_settings(obj)
    observer = getattr(settings, "observer", None) if settings is not None else None
    return getattr(observer, "kind", "NONE") if observer is not None else "NONE"


def translate(depsgraph, warnings=None):
    """Translate an evaluated depsgraph into a :class:`Translation` (module docstring).

    ``warnings``: a list to append the warnings to (also returned as ``Translation.warnings``).
    Raises ValueError for invalid Étendue settings (e.g. a bad emission table), naming the material, and
    for holdouts and shadow catchers, naming the object.
    """
    warn = _Warnings(warnings)
    scene_eval = depsgraph.scene_eval
    original_scene = depsgraph.scene
    metres_per_unit = run_settings.metres_per_unit(scene_eval)
    camera = original_scene.camera
    camera = camera.evaluated_get(depsgraph) if camera is not None else None
    viewport = depsgraph.mode != "RENDER"
    visibility = RenderVisibility(original_scene) if viewport else None

    scene = Scene(background=convert_world(scene_eval.world, warn),
                  medium=convert_world_medium(scene_eval.world, warn, metres_per_unit),
                  background_visibility=world_visibility(scene_eval.world))
    observers = []
    materials = {}

    def material_of(mat):
        key = None if mat is None else mat.original.as_pointer()
        if key not in materials:
            materials[key] = convert_material(mat, warn, metres_per_unit)
        return materials[key]

    meshes = MeshPlacements(metres_per_unit, material_of, warn)
    unseen_lights = []  # lights an observer could look at whose Camera ray visibility is off
    for inst in depsgraph.object_instances:
        obj = inst.object
        if viewport and visibility.hidden(inst):
            continue
        name = obj.name if not inst.is_instance or inst.parent is None else f"{inst.parent.name}/{obj.name}"
        if _observer_kind(obj) != "NONE":
            observers.append(ObserverEntry(name, obj, inst.matrix_world.copy()))
            continue
        if obj.type in MESH_TYPES | {"VOLUME"} and inst.show_self:  # bpy reads is_shadow_catcher True on lights
            refuse_compositing(obj, name)
        if obj.type in MESH_TYPES:
            if inst.show_self:  # placeable or not: checked stacked, in add_to
                meshes.add(obj, inst.matrix_world, name, object_visibility(inst))
            continue
        traced = obj.type == "LIGHT" or (obj.type == "VOLUME" and inst.show_self)
        if traced and not placeable(inst.matrix_world, name, warn):
            continue
        if obj.type == "LIGHT":
            lights, primitives = convert_light(obj, inst.matrix_world.copy(), metres_per_unit, name, warn)
            seen_directly = primitives or (obj.data.type == "SUN" and getattr(obj.data, "angle", 0.0) > 0.0)
            if seen_directly and not light_visibility(obj) & RayKind.CAMERA:
                unseen_lights.append(name)
            for light in lights:
                scene.add_light(light)
            for primitive in primitives:
                scene.add_primitive(primitive)
            continue
        if obj.type == "VOLUME" and inst.show_self:
            primitive = convert_volume_object(obj, inst.matrix_world.copy(), metres_per_unit, name, warn)
            if primitive is not None:
                scene.add_primitive(primitive)

    meshes.add_to(scene)
    if observers and unseen_lights:
        warn(f"light(s) {', '.join(unseen_lights)} have Camera ray visibility off (Object > Visibility > Ray "
             f"Visibility; Blender's default for lights) and observers' own rays are camera rays: observers see "
             f"their light only by its reflections, not directly; turn Camera on to measure a light directly")
    return Translation(scene=scene, observers=observers, metres_per_unit=metres_per_unit, camera=camera,
                       warnings=warn.list)
