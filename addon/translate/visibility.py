"""Blender's ray-visibility flags -> the engine's :class:`~etendue.engine.RayKind` words, and the
compositing features Étendue refuses (holdout, shadow catcher).

Objects (Object > Visibility > Ray Visibility, bpy 4.5 and 5.x): ``visible_camera``, ``visible_diffuse``,
``visible_glossy``, ``visible_transmission``, ``visible_volume_scatter`` and ``visible_shadow`` give the
bits CAMERA ... SHADOW of the object's primitives (an observer's own rays are camera rays). An
instance inherits its instancer's flags too (Cycles: hidden for a ray kind in the parent, hidden in the
children): the word is the AND of both.

Lights: a light object's ``visible_camera`` ... ``visible_volume_scatter`` say which rays see the light
(its emitting surface, its sun disk) and which kinds of surface it lights (a delta light too);
``Light.use_shadow`` (Cast Shadow; ``cycles.cast_shadow`` before bpy 4.x) whether its light is occluded:
the SHADOW bit of a delta light (point, spot, delta sun). Cycles' lights never occlude other lights'
light (they are not met by shadow rays): their surfaces carry no SHADOW bit. What the engine cannot do
(Cast Shadow off on an area light, a sphere light or a sun of finite size) is reported by the light
converters (:mod:`.lights`).

The world (World > Ray Visibility, ``World.cycles_visibility``: camera, diffuse, glossy, transmission,
scatter): the kinds of ray that see the background.

Holdout (``Object.is_holdout``, a Holdout shader node) and Shadow Catcher (``Object.is_shadow_catcher``)
make images for compositing, not radiometry: :func:`refuse_compositing` stops the render with a clear
error naming the object (the material's Holdout node: :mod:`.surfaces`).
"""

from ...engine import RayKind

#: Object property -> the ray kind it switches.
OBJECT_FLAGS = (("visible_camera", RayKind.CAMERA), ("visible_diffuse", RayKind.DIFFUSE),
                ("visible_glossy", RayKind.GLOSSY), ("visible_transmission", RayKind.TRANSMISSION),
                ("visible_volume_scatter", RayKind.VOLUME_SCATTER), ("visible_shadow", RayKind.SHADOW))


def _flags(obj, names):
    word = RayKind(0)
    for name, kind in names:
        if getattr(obj, name, True):
            word |= kind
    return word


def object_visibility(inst):
    """The :class:`RayKind` word of a depsgraph object instance ``inst``: its object's flags, and its
    instancer's where it is an instance."""
    word = _flags(inst.object, OBJECT_FLAGS)
    parent = inst.parent if inst.is_instance else None
    return word if parent is None else word & _flags(parent, OBJECT_FLAGS)


def casts_shadow(light):
    """A Blender Light's Cast Shadow (``use_shadow``; ``cycles.cast_shadow`` where that is all there is)."""
    if hasattr(light, "use_shadow"):
        return bool(light.use_shadow)
    return bool(getattr(getattr(light, "cycles", None), "cast_shadow", True))


def light_visibility(obj):
    """The :class:`RayKind` word of a light object: its ray-visibility flags (no SHADOW: lights are not
    occluders) and, with Cast Shadow on, SHADOW (its light is occluded)."""
    word = _flags(obj, OBJECT_FLAGS[:-1])
    return word | RayKind.SHADOW if casts_shadow(obj.data) else word


#: World ray-visibility property (``World.cycles_visibility``) -> the ray kind it switches.
WORLD_FLAGS = (("camera", RayKind.CAMERA), ("diffuse", RayKind.DIFFUSE), ("glossy", RayKind.GLOSSY),
               ("transmission", RayKind.TRANSMISSION), ("scatter", RayKind.VOLUME_SCATTER))


def world_visibility(world):
    """The :class:`RayKind` word of the world's background (every kind without a world or the Cycles
    settings)."""
    settings = getattr(world, "cycles_visibility", None) if world is not None else None
    return RayKind.ALL if settings is None else _flags(settings, WORLD_FLAGS) | RayKind.SHADOW


def refuse_compositing(obj, name):
    """Raise ValueError naming the object if it is a holdout or a shadow catcher."""
    for prop, feature in (("is_holdout", "Holdout"), ("is_shadow_catcher", "Shadow Catcher")):
        if getattr(obj, prop, False):
            raise ValueError(f"object '{name}' is a {feature} (Object > Visibility): compositing features are not "
                             f"radiometry and Étendue does not render them; turn {feature} off")
