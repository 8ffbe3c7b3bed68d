"""Parity with Cycles (bpy's own, on the CPU) of every mapped shader node and light type.

One small scene per node or light (:mod:`cycles_parity`: 32 x 24 pixels, a 4 m floor and a flat-shaded
sphere, mostly under a 1 m area light, 12 regions of 8 x 8 pixels, noise from two seeds of each engine:
Cycles 256 and Étendue 128 samples per pixel). Colours are grey: Étendue's spectral products of grey
spectra are then Cycles' RGB products (coloured products:
test_principled_parity.test_coloured_tints_differ_as_products_of_spectra).

Exact mappings (:data:`SHADERS`, the lights of :data:`LIGHTS` but three; an Emission sphere is the
emissive-mesh light) agree within 4 sigma in every region and channel. Measured (bpy 5.3): every
region within 2.5 sigma, whole images within 0.8 %. Glossy BSDF of roughness 0.3 (a fitted GGX
conductor for Cycles' Multiscatter GGX without Fresnel) agrees within noise here too.

Approximations (:data:`APPROXIMATE`) each give one warning stating the measured range of their region
ratios; that range and the whole-image ratio (:data:`IMAGE_RATIOS`) are asserted, so a change in either
engine shows.
"""

import re

import bpy
import numpy as np
import pytest
from etendue.addon.translate import translate

from cycles_parity import (AREA_LIGHT, add_camera, add_light, add_plane, add_sphere, compare, floor_and_sphere,
                           new_material, shader_material, shader_node)

GREY = (0.8, 0.8, 0.8, 1.0)
HALF = (0.5, 0.5, 0.5, 1.0)


def _diffuse(grey=0.8):
    return lambda: shader_material("ShaderNodeBsdfDiffuse", Color=(grey, grey, grey, 1.0))


def _node(kind, properties=None, **inputs):
    return lambda: shader_material(kind, properties, **inputs)


def _combined(kind, first, second, **inputs):
    """A Mix or Add Shader of two :func:`shader_node` specifications (kind, properties, inputs)."""
    def make():
        material, nodes = new_material(kind)
        node = shader_node(nodes, kind, **inputs)
        offset = 1 if kind == "ShaderNodeMixShader" else 0  # a Mix Shader's input 0 is its Fac
        for k, (shader, properties, values) in enumerate((first, second)):
            child = shader_node(nodes, shader, properties, **values)
            material.node_tree.links.new(child.outputs[0], node.inputs[offset + k])
        output = next(n for n in nodes if n.type == "OUTPUT_MATERIAL")
        material.node_tree.links.new(node.outputs[0], output.inputs["Surface"])
        return material
    return make


def _principled(**inputs):
    return _node("ShaderNodeBsdfPrincipled", **inputs)


GGX = {"distribution": "GGX"}

SHADERS = {
    "diffuse": floor_and_sphere(_diffuse()),
    "glossy mirror": floor_and_sphere(_node("ShaderNodeBsdfGlossy", Color=GREY, Roughness=0.0), floor=_diffuse()),
    # a GGX conductor fitted to the grey (Cycles: Multiscatter GGX without Fresnel); agrees within noise here
    "glossy rough": floor_and_sphere(_node("ShaderNodeBsdfGlossy", Color=GREY, Roughness=0.3), floor=_diffuse()),
    "glass": floor_and_sphere(_node("ShaderNodeBsdfGlass", Roughness=0.0, IOR=1.5), floor=_diffuse()),
    "rough glass ggx": floor_and_sphere(_node("ShaderNodeBsdfGlass", GGX, Roughness=0.3, IOR=1.5),
                                        floor=_diffuse()),
    # Tinted at each crossing: the Glass BSDF's colour tints reflection and refraction, the Principled
    # BSDF's base colour its refraction by its square root, and its Specular Tint not its reflection (a
    # glass sphere tinted 0.5 grey was traced clear before: regions -1 % to +96 %, whole image 1.067).
    # Cycles' energy-preserving Oren-Nayar (4.5's form on 4.5; traced Lambertian before: regions -44 % to
    # +22 %, whole image 1.049, and 4.5 1.082).
    "diffuse roughness": floor_and_sphere(_node("ShaderNodeBsdfDiffuse", Color=GREY, Roughness=1.0)),
    "principled diffuse roughness": floor_and_sphere(_principled(Diffuse_Roughness=1.0)),
    "diffuse roughness half": floor_and_sphere(_node("ShaderNodeBsdfDiffuse", Color=(0.5, 0.3, 0.2, 1.0),
                                                     Roughness=0.5), floor=_diffuse()),
    # Refraction alone, without Fresnel (traced with Fresnel reflection: regions -8 % to +53 %).
    "refraction": floor_and_sphere(_node("ShaderNodeBsdfRefraction", Roughness=0.0, IOR=1.5), floor=_diffuse()),
    "rough refraction": floor_and_sphere(_node("ShaderNodeBsdfRefraction", GGX, Roughness=0.3, IOR=1.5,
                                               Color=HALF), floor=_diffuse()),
    "glass tinted": floor_and_sphere(_node("ShaderNodeBsdfGlass", Roughness=0.0, IOR=1.5, Color=HALF),
                                     floor=_diffuse()),
    "principled transmission tinted": floor_and_sphere(_principled(Transmission_Weight=1.0, Roughness=0.0,
                                                                   Base_Color=HALF), floor=_diffuse()),
    "principled transmission specular tint": floor_and_sphere(_principled(Transmission_Weight=1.0, Roughness=0.0,
                                                                          Specular_Tint=HALF), floor=_diffuse()),
    "translucent": floor_and_sphere(_node("ShaderNodeBsdfTranslucent", Color=GREY), floor=_diffuse()),
    "transparent": floor_and_sphere(_node("ShaderNodeBsdfTransparent", Color=(0.5, 0.5, 0.5, 1.0)),
                                    floor=_diffuse()),
    "emission": floor_and_sphere(_node("ShaderNodeEmission", Strength=3.0), floor=_diffuse(), light=None),
    "mix": floor_and_sphere(_combined("ShaderNodeMixShader", ("ShaderNodeBsdfDiffuse", None, {"Color": GREY}),
                                      ("ShaderNodeBsdfGlossy", None, {"Color": GREY, "Roughness": 0.0}), Fac=0.3)),
    "add": floor_and_sphere(_combined("ShaderNodeAddShader",
                                      ("ShaderNodeBsdfDiffuse", None, {"Color": (0.4, 0.4, 0.4, 1.0)}),
                                      ("ShaderNodeBsdfTransparent", None, {"Color": (0.5, 0.5, 0.5, 1.0)})),
                            floor=_diffuse()),
    "principled metallic": floor_and_sphere(_principled(Metallic=1.0, Roughness=0.3, Base_Color=GREY),
                                            floor=_diffuse()),
    "principled transmission": floor_and_sphere(_principled(Transmission_Weight=1.0, Roughness=0.0, IOR=1.45,
                                                            Base_Color=(1.0, 1.0, 1.0, 1.0)), floor=_diffuse()),
    "principled specular tint": floor_and_sphere(_principled(Specular_Tint=(0.5, 0.5, 0.5, 1.0), Roughness=0.2)),
    "principled ior level": floor_and_sphere(_principled(Specular_IOR_Level=0.9, IOR=1.33, Roughness=0.4)),
    "principled coat": floor_and_sphere(_principled(Coat_Weight=1.0, Coat_Roughness=0.1, Coat_IOR=1.6,
                                                    Base_Color=(0.3, 0.3, 0.3, 1.0))),
    "principled alpha emission": floor_and_sphere(_principled(Alpha=0.4, Emission_Strength=0.5), floor=_diffuse()),
}


def _world(scene, grey=0.5):
    world = bpy.data.worlds.new("World")
    if world.node_tree is None:
        world.use_nodes = True
    background = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
    background.inputs["Color"].default_value = (grey, grey, grey, 1.0)
    background.inputs["Strength"].default_value = 1.0
    scene.world = world


def _background(scene):
    _world(scene)
    material = _diffuse()()
    add_plane(material)
    add_sphere(material)
    add_camera()


def _volume(kind, **inputs):
    """A cube of nothing on Surface and the volume node ``kind`` on Volume, on a diffuse floor."""
    def build(scene):
        add_plane(_diffuse()())
        bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0.0, 0.0, 0.6))
        bpy.context.object.data.materials.append(shader_material(kind, socket="Volume", **inputs))
        kind_, location, rotation, settings = AREA_LIGHT
        add_light(kind_, location, rotation, **settings)
        add_camera()
    return build


SHADERS |= {
    "background": _background,
    "volume absorption": _volume("ShaderNodeVolumeAbsorption", Color=(0.5, 0.5, 0.5, 1.0), Density=1.5),
    "volume scatter": _volume("ShaderNodeVolumeScatter", Color=GREY, Density=1.0, Anisotropy=0.3),
    "principled volume": _volume("ShaderNodeVolumePrincipled", Color=GREY, Density=1.0),
    "volume coefficients": _volume("ShaderNodeVolumeCoefficients", Absorption_Coefficients=(0.5, 0.5, 0.5),
                                   Scatter_Coefficients=(1.0, 1.0, 1.0), Emission_Coefficients=(0.3, 0.3, 0.3)),
}

_DOWN = (0.0, 0.0, 0.0)
_TILTED = (np.radians(20.0), np.radians(-15.0), 0.0)
LIGHTS = {
    "point": ("POINT", (0.8, -0.6, 2.0), _DOWN, {"energy": 200.0, "shadow_soft_size": 0.0}),
    "point radius": ("POINT", (0.8, -0.6, 2.0), _DOWN, {"energy": 200.0, "shadow_soft_size": 0.3,
                                                       "use_soft_falloff": False}),
    "point soft falloff": ("POINT", (0.8, -0.6, 2.0), _DOWN, {"energy": 200.0, "shadow_soft_size": 0.3}),
    "spot blend": ("SPOT", (0.0, 0.2, 2.0), _DOWN, {"energy": 400.0, "shadow_soft_size": 0.0,
                                                   "spot_size": np.radians(80.0), "spot_blend": 0.5}),
    "spot radius": ("SPOT", (0.0, 0.2, 2.0), _DOWN, {"energy": 400.0, "shadow_soft_size": 0.2,
                                                    "spot_size": np.radians(80.0), "spot_blend": 0.5}),
    "sun angle": ("SUN", (0.0, 0.0, 3.0), (np.radians(30.0), np.radians(20.0), 0.0), {"energy": 3.0,
                                                                                      "angle": np.radians(30.0)}),
    "area square": ("AREA", (0.8, -0.6, 2.0), _TILTED, {"energy": 200.0, "shape": "SQUARE", "size": 0.8}),
    "area rectangle": ("AREA", (0.8, -0.6, 2.0), _TILTED, {"energy": 200.0, "shape": "RECTANGLE", "size": 1.2,
                                                          "size_y": 0.4}),
    "area disk": ("AREA", (0.8, -0.6, 2.0), _TILTED, {"energy": 200.0, "shape": "DISK", "size": 0.8}),
    "area ellipse": ("AREA", (0.8, -0.6, 2.0), _TILTED, {"energy": 200.0, "shape": "ELLIPSE", "size": 1.2,
                                                        "size_y": 0.4}),
    "area spread": ("AREA", (0.0, 0.2, 2.0), _DOWN, {"energy": 200.0, "size": 1.0, "spread": np.radians(120.0)}),
}


def _lit(name):
    """A grey floor and sphere under the light ``name``; under the sun a mirror sphere, which shows the
    sun's disk (its angle: a sun of angle 0 is not seen in a mirror)."""
    sphere = _node("ShaderNodeBsdfGlossy", Color=GREY, Roughness=0.0) if name == "sun angle" else _diffuse()
    return floor_and_sphere(sphere, floor=_diffuse(), light=LIGHTS[name])


def _smooth(scene):
    """The default material's scene with the sphere smooth-shaded (Cycles interpolates its normals)."""
    floor_and_sphere(_principled())(scene)
    bpy.ops.object.select_all(action="DESELECT")
    bpy.data.objects["Sphere"].select_set(True)
    bpy.context.view_layer.objects.active = bpy.data.objects["Sphere"]
    bpy.ops.object.shade_smooth()


EXACT = [*SHADERS, *(name for name in LIGHTS if name not in ("point soft falloff", "spot radius", "area spread"))]


@pytest.mark.parametrize("name", EXACT)
def test_exact_mappings_agree_with_cycles(blank, name, tmp_path):
    """Every region and channel within 4 sigma (and the comparison resolves 2 %: median sigma / C)."""
    compare(SHADERS[name] if name in SHADERS else _lit(name), tmp_path).assert_agree()


APPROXIMATE = {
    "principled sheen": floor_and_sphere(_principled(Sheen_Weight=1.0)),
    "principled transmission coat": floor_and_sphere(_principled(Transmission_Weight=1.0, Roughness=0.0,
                                                                 Coat_Weight=1.0, Base_Color=(1.0, 1.0, 1.0, 1.0)),
                                                     floor=_diffuse()),
    "point soft falloff": _lit("point soft falloff"),
    "spot radius": _lit("spot radius"),
    "smooth shading": _smooth,
}
"""Scenes of what Étendue approximates; each warns, stating the size measured in its scene."""

IMAGE_RATIOS = {  # measured whole-image ratios E / C, the same for bpy 5.3 and 4.5
    "principled sheen": 1.064,
    "principled transmission coat": 0.981, "point soft falloff": 1.023, "spot radius": 1.028,
    "smooth shading": 1.003,
}


@pytest.mark.parametrize("name", APPROXIMATE)
def test_approximations_differ_by_their_documented_size(blank, name, tmp_path):
    """The translation warns once, stating the measured range of region ratios ("regions -13 % to +12 %");
    the rendered range and the whole-image ratio match the documented ones within 5 standard errors (the
    documented value is itself one such measurement: sqrt 2 x 3.5 sigma; for an end of the range the
    largest error of the regions within 5 of their standard errors of it, any of which may be the
    extreme) or 1 point, whichever is larger, plus the documented value's rounding."""
    comparison = compare(APPROXIMATE[name], tmp_path)
    comparison.assert_resolved()
    sizes = [re.search(r"regions ([+-]\d+) % to ([+-]\d+) %", w) for w in
             translate(bpy.context.evaluated_depsgraph_get()).warnings]
    [documented] = [np.array([float(m[1]), float(m[2])]) for m in sizes if m]
    ratio, error = comparison.ratio, 5.0 * comparison.ratio_error
    measured = 100.0 * (np.array([ratio.min(), ratio.max()]) - 1.0)
    contenders = (ratio - error <= ratio.min(), ratio + error >= ratio.max())  # regions that may be the extreme
    tolerance = 100.0 * np.maximum([error[c].max() for c in contenders], 0.01) + 0.5
    assert np.all(np.abs(measured - documented) < tolerance), (measured, documented, tolerance, comparison.report())
    image, image_error = comparison.image_ratio, comparison.image_ratio_error
    assert np.all(np.abs(image - IMAGE_RATIOS[name]) < np.maximum(5.0 * image_error, 0.01) + 5e-4), \
        (image, image_error)


def test_area_spread_agrees_with_cycles(blank, tmp_path):
    """An area light of spread 120 deg (Cycles' soft-box attenuation, power-preserving; it was traced
    Lambertian before: whole image 0.571 of Cycles) agrees with Cycles per region within 4 sigma. Its
    emission is peaked (2.5x the Lambertian radiance along the normal), so Étendue renders 256 samples per
    pixel here: at the suite's 128, seeds 1 and 2 gave one region of the 12 at z = 4.3 (ratio 1.016),
    while seeds 3-8 gave |z| <= 2.6 everywhere (that region: 0.0, -0.2, 0.1)."""
    compare(_lit("area spread"), tmp_path, etendue_samples=256).assert_agree()
