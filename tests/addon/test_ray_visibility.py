"""Blender's ray-visibility flags (addon/translate/visibility.py): what the translation reads, what it
refuses, and parity with Cycles (bpy's own, on the CPU: :mod:`cycles_parity`) where the flags change
the image.

Parity scenes (exact mappings: every region and channel within 4 sigma):

* an area light facing the camera in its view, visible_camera off: both engines show the sphere and
  floor behind it (Étendue's emitting square would otherwise cover them);
* the sphere with visible_shadow off under a point light: no shadow on the floor, the sphere still
  seen and still bouncing light (a delta light: only next-event estimation reaches it, so the
  estimators of both engines integrate the same function);
* the sphere with visible_diffuse off under a point light: it keeps its shadow and its own shading
  but sends no diffuse light to the floor.
"""

import math

import bpy
import numpy as np
import pytest
from cycles_parity import (
    add_camera,
    add_light,
    add_plane,
    add_sphere,
    compare,
    regions,
    shader_material,
)
from etendue.addon import translate as tr
from etendue.engine import RayKind, Rectangle

ALL = RayKind.ALL
FLAGS = {"visible_camera": RayKind.CAMERA, "visible_diffuse": RayKind.DIFFUSE, "visible_glossy": RayKind.GLOSSY,
         "visible_transmission": RayKind.TRANSMISSION, "visible_volume_scatter": RayKind.VOLUME_SCATTER,
         "visible_shadow": RayKind.SHADOW}


def _translate():
    return tr.translate(bpy.context.evaluated_depsgraph_get())


def _plane(name="Plane"):
    bpy.ops.mesh.primitive_plane_add(size=1.0)
    bpy.context.object.name = name
    return bpy.context.object


def _light(kind, **settings):
    bpy.ops.object.light_add(type=kind, location=(0.0, 0.0, 2.0))
    for key, value in settings.items():
        setattr(bpy.context.object.data, key, value)
    return bpy.context.object


@pytest.mark.parametrize("flag", FLAGS)
def test_each_object_flag_clears_its_ray_kind(blank, flag):
    """A mesh with one ray-visibility flag off: its primitive is seen by every kind of ray but that one."""
    setattr(_plane(), flag, False)
    [primitive] = _translate().scene.primitives
    assert primitive.visibility == ALL & ~FLAGS[flag]


def test_an_instance_inherits_its_instancers_flags(blank):
    """A plane instanced on the vertices of a parent mesh: hidden from a ray kind in the parent (glossy)
    or in itself (shadow), hidden from both in every instance (Cycles' inheritance)."""
    bpy.ops.mesh.primitive_plane_add(size=4.0)
    parent = bpy.context.object
    parent.instance_type, parent.visible_glossy = "VERTS", False
    child = _plane("Child")
    child.parent, child.visible_shadow = parent, False
    translation = _translate()
    [group] = translation.scene.instances  # the four instances share the plane: one group
    assert len(group.matrices) == 4 and group.name.startswith("Plane/Child")
    assert group.visibility == ALL & ~RayKind.GLOSSY & ~RayKind.SHADOW


def test_observers_are_told_of_lights_their_rays_do_not_see(blank):
    """An observer's rays are camera rays, and Blender makes lights with Camera visibility off: a fibre in
    a scene with such an area light gets one warning naming it (a radius-0 point light, reached only by
    light sampling, is not named); with the area light's Camera flag on, or without an observer, none."""
    area = _light("AREA", size=1.0)
    area.name = "Panel"
    _light("POINT", shadow_soft_size=0.0)
    assert _translate().warnings == []  # no observer: a camera render follows Cycles silently
    fibre = bpy.data.objects.new("Fibre", None)
    bpy.context.scene.collection.objects.link(fibre)
    fibre.etendue.observer.kind = "FIBRE"
    [warning] = _translate().warnings
    assert "Panel" in warning and "Point" not in warning and "Camera ray visibility off" in warning
    area.visible_camera = True
    assert _translate().warnings == []


def test_light_flags_and_cast_shadow(blank):
    """An area light's flags reach its emitting surface (never an occluder: no SHADOW bit, as Cycles'
    lights); a point light's Cast Shadow off clears its SHADOW bit without a warning; an area light's
    Cast Shadow off cannot be honoured: one warning naming it."""
    area = _light("AREA", size=1.0)
    area.visible_camera, area.visible_diffuse = True, False  # Blender's lights are camera-invisible by default
    point = _light("POINT", shadow_soft_size=0.0, use_shadow=False)
    point.visible_glossy = False
    translation = _translate()
    [surface] = translation.scene.primitives
    assert isinstance(surface.shape, Rectangle)
    assert surface.visibility == ALL & ~RayKind.DIFFUSE & ~RayKind.SHADOW
    [light] = translation.scene.lights
    assert light.visibility == ALL & ~RayKind.CAMERA & ~RayKind.GLOSSY & ~RayKind.SHADOW  # camera: by default
    assert translation.warnings == []
    area.data.use_shadow = False
    warnings = _translate().warnings
    assert len(warnings) == 1 and "Cast Shadow" in warnings[0] and area.name in warnings[0]


def test_the_worlds_ray_visibility_reaches_the_background(blank):
    """World > Ray Visibility: Camera and Glossy off leave the background seen by every other kind."""
    world = bpy.data.worlds.new("World")
    world.color = (0.2, 0.2, 0.2)
    bpy.context.scene.world = world
    world.cycles_visibility.camera = world.cycles_visibility.glossy = False
    scene = _translate().scene
    assert scene.background is not None
    assert scene.background_visibility == ALL & ~RayKind.CAMERA & ~RayKind.GLOSSY


@pytest.mark.parametrize("prop", ["is_holdout", "is_shadow_catcher"])
def test_holdouts_and_shadow_catchers_are_refused_naming_the_object(blank, prop):
    setattr(_plane("Catcher"), prop, True)
    with pytest.raises(ValueError, match="'Catcher'"):
        _translate()


def test_a_holdout_node_is_refused_naming_the_material(blank):
    plane = _plane()
    plane.data.materials.append(shader_material("ShaderNodeHoldout"))
    with pytest.raises(ValueError, match="ShaderNodeHoldout.*Holdout"):
        _translate()


GREY = (0.8, 0.8, 0.8, 1.0)


def _diffuse():
    return shader_material("ShaderNodeBsdfDiffuse", Color=GREY)


def _floor_sphere_point(flag):
    """A grey floor and sphere under a 200 W point light (radius 0), the sphere's ``flag`` off (or on)."""
    def build(off=True):
        def scene_(scene):
            add_plane(_diffuse())
            setattr(add_sphere(_diffuse()), flag, not off)
            add_light("POINT", (0.8, -0.6, 2.0), energy=200.0, shadow_soft_size=0.0)
            add_camera()
        return scene_
    return build


def _area_light_in_view(off=True):
    """A 0.5 m area light of 30 W in the camera's view, facing it (its local -Z towards -Y), over a grey
    floor and sphere also lit by a point light; visible_camera off (or on)."""
    def scene_(scene):
        add_plane(_diffuse())
        add_sphere(_diffuse())
        area = add_light("AREA", (0.9, 0.8, 0.6), (-math.pi / 2, 0.0, 0.0), energy=30.0, size=0.5)
        area.visible_camera = not off
        add_light("POINT", (-0.8, -0.6, 2.0), energy=100.0, shadow_soft_size=0.0)
        add_camera()
    return scene_


PARITY = {"area light visible_camera off": _area_light_in_view,
          "sphere visible_shadow off": _floor_sphere_point("visible_shadow"),
          "sphere visible_diffuse off": _floor_sphere_point("visible_diffuse")}


@pytest.mark.parametrize("name", PARITY)
def test_visibility_flags_agree_with_cycles(blank, name, tmp_path):
    """Every region and channel within 4 sigma (and the comparison resolves 2 %: median sigma / C); the
    flag matters: Étendue's render with it on differs from Cycles' with it off by more than 8 sigma in
    some region."""
    comparison = compare(PARITY[name](), tmp_path)
    print(name, comparison.report(), comparison.image_ratio)
    comparison.assert_agree()
    flag_on, flag_on_error = regions(PARITY[name](off=False), "ETENDUE", tmp_path / "on")
    z = (flag_on - comparison.cycles) / np.hypot(flag_on_error, comparison.cycles_error)
    assert np.abs(z).max() > 8.0, z.round(1)
