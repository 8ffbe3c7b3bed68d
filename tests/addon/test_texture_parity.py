"""Parity with Cycles (bpy's own, on the CPU) of Image Texture nodes: a checker image on a 4 m plane
under a sun (the camera of :mod:`cycles_parity` looking down at it), each texture mode in its own scene.

Texture modes: UV (unlinked Vector: the active UV map; a UV Map node), Generated and Object
coordinates (Texture Coordinate node); Closest and Linear interpolation; Repeat, Extend, Clip and
Mirror; 8-bit sRGB images (packed, and from a PNG file), float images (Linear Rec.709) and 8-bit
Non-Color ones, opaque and with alpha; into Diffuse BSDF's Color, Principled BSDF's Base Color and
Emission Color, and Emission's Color and Strength; Color or Alpha into a Mix Shader's Fac and a
Principled BSDF's Alpha and Metallic. Grey texels (flat spectra) make every mode an exact mapping: every
region and channel within 4 sigma (:meth:`cycles_parity.Comparison.assert_agree`). The plane alone
under a sun reflects once, so coloured texels compare as Cycles' RGB too, within 4 sigma plus the
colour round trip (:data:`COLOUR_ROUND_TRIP`); the Generated scene adds a sphere. These scenes are all
but noiseless (sigma ~1e-4 of the value), so the comparison is sharp: it shows that Cycles decodes
8-bit sRGB textures after filtering (decoding texels first fails the Linear sRGB cases) and that the
Principled BSDF's layers differ from Cycles' by up to 0.7 % here, untextured too
(:data:`PRINCIPLED_LAYERS`).
"""

import bpy
import numpy as np
import pytest
from cycles_parity import (
    add_camera,
    add_light,
    add_plane,
    add_sphere,
    compare,
    new_material,
    shader_node,
)
from etendue import engine as et
from etendue.addon.translate import translate

GREYS = np.array([[0.8, 0.8, 0.8], [0.25, 0.25, 0.25]])  # the checker's two values (greys: flat spectra)
COLOURS = np.array([[0.8, 0.5, 0.3], [0.3, 0.45, 0.75]])
BINS = 100
"""Étendue's bins over 380-780 nm here: a colour's spectrum keeps its RGB within 0.4 % of the largest
channel only with fine bins (engine.spectral.colour; 20 bins, the default: up to 3 % in a dark channel)."""
COLOUR_ROUND_TRIP = 0.004
"""That bound (a fraction of a region's largest channel), added to 4 sigma where the texels are coloured."""
PRINCIPLED_LAYERS = 0.01
"""Added to 4 sigma (a fraction of Cycles' value) for the Principled BSDF: in this sunlit scene its layers
themselves differ from Cycles' by +0.1 % (face-on) to +0.7 % (grazing regions), measured untextured with a
0.8 grey base colour too, at 100-200 sigma (the scene is all but noiseless)."""


def _checker(colours, size=4, alpha=False):
    """RGBA texels (size, size, 4): colours[0] where (x + y) is even, colours[1] elsewhere, bottom row first;
    the lower left texel a third colour (their mean) so that flips and swaps show. Alpha 1, or where
    ``alpha`` the texels' red channel (a mask: 0.8, 0.25 and their mix), the colours then white."""
    x, y = np.meshgrid(np.arange(size), np.arange(size))
    texels = np.where(((x + y) % 2 == 0)[:, :, None], colours[0], colours[1])
    texels[0, 0] = colours.mean(axis=0)
    texels[0, 1] = colours[0] * 0.5
    if alpha:
        return np.concatenate([np.ones((size, size, 3)), texels[:, :, :1]], axis=2)
    return np.concatenate([texels, np.ones((size, size, 1))], axis=2)


RGBA = np.concatenate([_checker(GREYS)[:, :, :3], _checker(GREYS)[::-1, :, :1]], axis=2)
"""Grey checker colours, alphas the checker upside down (bright colours where the alpha is low): Cycles
premultiplies them (8-bit: truncated to bytes) and, where the Alpha output is used, divides the filtered
colour by the filtered alpha (translate.textures)."""
RGBA_DIM = np.concatenate([RGBA[:, :, :3] * RGBA[:, :, 3:], RGBA[:, :, 3:]], axis=2)
"""RGBA with colours no brighter than their alphas: 4.5's Cycles takes a float image's colours as
premultiplied and divides them by the alpha, beyond 1 for RGBA's (where the engine clips reflectances)."""


def _image(texels, float_buffer=False, colour_space="sRGB", source="packed", tmp_path=None):
    """A Blender image of ``texels`` (h, w, 4): packed into the .blend, or saved to a PNG and loaded."""
    height, width = texels.shape[:2]
    image = bpy.data.images.new("checker", width, height, alpha=True, float_buffer=float_buffer)
    image.colorspace_settings.name = colour_space
    image.pixels.foreach_set(np.ascontiguousarray(texels, dtype=np.float32).ravel())
    if source == "packed":
        image.pack()
        return image
    path = str(tmp_path / "checker.png")
    image.filepath_raw, image.file_format = path, "PNG"
    image.save()
    loaded = bpy.data.images.load(path)
    loaded.colorspace_settings.name = colour_space
    return loaded


def _material(image, shader="ShaderNodeBsdfDiffuse", socket="Color", interpolation="Closest", extension="REPEAT",
              coordinates=None, inputs=None, output="Color", shaders=(), colour=None):
    """A material of ``shader`` (its ``inputs`` set) whose input(s) ``socket`` (a name or a tuple) is an
    Image Texture of ``image`` (its ``output``: Color or Alpha); ``coordinates``: None (unlinked Vector),
    "UV MAP" (a UV Map node naming the mesh's map) or a Texture Coordinate output; ``shaders``: (kind,
    inputs) of the shaders linked into a Mix Shader's two shader inputs; ``colour``: an input, of the
    shader or else of the first of ``shaders``, that the texture's Color feeds too."""
    material, nodes = new_material("textured")
    links = material.node_tree.links
    bsdf = shader_node(nodes, shader, **(inputs or {}))
    branches = [shader_node(nodes, kind, **settings) for kind, settings in shaders]
    for socket_index, branch in enumerate(branches, start=1):
        links.new(branch.outputs[0], bsdf.inputs[socket_index])
    texture = nodes.new("ShaderNodeTexImage")
    texture.image, texture.interpolation, texture.extension = image, interpolation, extension
    for name in (socket,) if isinstance(socket, str) else socket:
        links.new(texture.outputs[output], bsdf.inputs[name])
    if colour is not None:
        links.new(texture.outputs["Color"], (bsdf if colour in bsdf.inputs else branches[0]).inputs[colour])
    if coordinates == "UV MAP":
        uv = nodes.new("ShaderNodeUVMap")
        uv.uv_map = "UVMap"
        links.new(uv.outputs["UV"], texture.inputs["Vector"])
    elif coordinates is not None:
        links.new(nodes.new("ShaderNodeTexCoord").outputs[coordinates], texture.inputs["Vector"])
    output = next(n for n in nodes if n.type == "OUTPUT_MATERIAL")
    links.new(bsdf.outputs[0], output.inputs["Surface"])
    return material


def _plane(make, sphere=False):
    """The scene builder: the plane (and a sphere) of the material ``make()`` under a sun."""
    def build(scene):
        scene.etendue.bins = BINS
        material = make()
        add_plane(material)
        if sphere:
            add_sphere(material)
        add_light("SUN", (0.0, 0.0, 5.0), (0.35, 0.25, 0.0), energy=3.0)
        add_camera()
    return build


def _case(tmp_path, *, texels=None, float_buffer=False, colour_space="sRGB", source="packed", sphere=False,
          **material):
    texels = _checker(GREYS) if texels is None else texels
    return _plane(lambda: _material(_image(texels, float_buffer, colour_space, source, tmp_path), **material), sphere)


CASES = {
    "uv closest srgb packed": {},
    "uv linear srgb file uv map node": dict(source="file", interpolation="Linear", coordinates="UV MAP"),
    "uv linear float": dict(float_buffer=True, colour_space="Linear Rec.709", interpolation="Linear"),
    "uv linear non-color principled": dict(colour_space="Non-Color", interpolation="Linear",
                                           shader="ShaderNodeBsdfPrincipled", socket="Base Color",
                                           tolerance=PRINCIPLED_LAYERS),
    "generated closest": dict(coordinates="Generated", sphere=True),
    "colours uv linear srgb": dict(texels=_checker(COLOURS), interpolation="Linear", tolerance=COLOUR_ROUND_TRIP),
    "object linear mirror": dict(coordinates="Object", interpolation="Linear", extension="MIRROR"),
    "object closest clip": dict(coordinates="Object", extension="CLIP"),
    "object linear extend": dict(coordinates="Object", interpolation="Linear", extension="EXTEND"),
    "emission color": dict(shader="ShaderNodeEmission", interpolation="Linear", inputs={"Strength": 2.0}),
    "emission color and strength": dict(shader="ShaderNodeEmission", socket=("Color", "Strength"),
                                        texels=_checker(COLOURS), tolerance=COLOUR_ROUND_TRIP),
    "principled emission": dict(shader="ShaderNodeBsdfPrincipled", socket=("Base Color", "Emission Color"),
                                inputs={"Emission_Strength": 0.5}, tolerance=PRINCIPLED_LAYERS),
    "mix shader fac": dict(shader="ShaderNodeMixShader", socket="Fac", interpolation="Linear",
                           shaders=(("ShaderNodeBsdfDiffuse", {"Color": (0.9, 0.9, 0.9, 1.0)}),
                                    ("ShaderNodeBsdfDiffuse", {"Color": (0.05, 0.05, 0.05, 1.0)}))),
    "mix shader fac alpha": dict(shader="ShaderNodeMixShader", socket="Fac", output="Alpha",
                                 texels=_checker(GREYS, alpha=True),
                                 shaders=(("ShaderNodeBsdfTransparent", {}),
                                          ("ShaderNodeBsdfDiffuse", {"Color": (0.7, 0.7, 0.7, 1.0)}))),
    "principled alpha": dict(shader="ShaderNodeBsdfPrincipled", socket="Alpha", output="Alpha",
                             texels=_checker(GREYS, alpha=True), tolerance=PRINCIPLED_LAYERS),
    "principled alpha and base color": dict(shader="ShaderNodeBsdfPrincipled", socket="Alpha", output="Alpha",
                                            texels=RGBA, colour="Base Color", interpolation="Linear",
                                            tolerance=PRINCIPLED_LAYERS),
    "mix shader alpha and color": dict(shader="ShaderNodeMixShader", socket="Fac", output="Alpha", colour="Color",
                                       texels=RGBA, interpolation="Linear",
                                       shaders=(("ShaderNodeBsdfDiffuse", {}), ("ShaderNodeBsdfTransparent", {}))),
    "rgba color srgb": dict(texels=RGBA),
    "rgba color float linear": dict(texels=RGBA, interpolation="Linear", float_buffer=True,
                                    colour_space="Linear Rec.709"),
    "mix shader alpha and color float": dict(shader="ShaderNodeMixShader", socket="Fac", output="Alpha",
                                             colour="Color", texels=RGBA_DIM, interpolation="Linear", float_buffer=True,
                                             colour_space="Linear Rec.709",
                                             shaders=(("ShaderNodeBsdfDiffuse", {}),
                                                      ("ShaderNodeBsdfTransparent", {}))),
    "mix shader diffuse and transparent": dict(shader="ShaderNodeMixShader", socket=(), colour="Color",
                                               interpolation="Linear", inputs={"Fac": 0.3},
                                               shaders=(("ShaderNodeBsdfDiffuse", {}),
                                                        ("ShaderNodeBsdfTransparent", {}))),
    "principled roughness": dict(shader="ShaderNodeBsdfPrincipled", socket="Roughness", colour_space="Non-Color",
                                 texels=_checker(np.array([[0.25] * 3, [0.75] * 3])), tolerance=PRINCIPLED_LAYERS),
    "principled metallic and roughness": dict(shader="ShaderNodeBsdfPrincipled", socket="Metallic", colour="Roughness",
                                              colour_space="Non-Color", texels=_checker(np.array([[0.25] * 3,
                                                                                                   [0.75] * 3])),
                                              inputs={"Base_Color": (0.9, 0.6, 0.3, 1.0)}, tolerance=PRINCIPLED_LAYERS),
    "principled metallic": dict(shader="ShaderNodeBsdfPrincipled", socket="Metallic", colour_space="Non-Color",
                                inputs={"Base_Color": (0.9, 0.6, 0.3, 1.0)}, tolerance=PRINCIPLED_LAYERS),
}


@pytest.mark.parametrize("name", CASES)
def test_image_textures_agree_with_cycles(blank, name, tmp_path):
    """Every region and channel within 4 sigma (plus, where given, the documented tolerance: the colour
    round trip where the texels are coloured, the Principled layers' own deviation), and the texture
    traced without a warning."""
    case = dict(CASES[name])
    tolerance = case.pop("tolerance", None)
    comparison = compare(_case(tmp_path, **case), tmp_path)
    assert not translate(bpy.context.evaluated_depsgraph_get()).warnings
    if tolerance is None:
        comparison.assert_agree()
        return
    comparison.assert_resolved()
    allowed = 4.0 * comparison.sigma + tolerance * comparison.cycles.max(axis=2, keepdims=True)
    assert np.all(np.abs(comparison.etendue - comparison.cycles) < allowed), comparison.report()


def test_untraced_links_keep_their_warning(blank, tmp_path):
    """A Mapping node between the coordinates and the image is not traced: the input keeps its unlinked
    value, and the warnings say so (the image's and the node's)."""
    image = _image(_checker(GREYS), tmp_path=tmp_path)
    material = _material(image, coordinates="UV")
    nodes, links = material.node_tree.nodes, material.node_tree.links
    texture = next(n for n in nodes if n.bl_idname == "ShaderNodeTexImage")
    mapping = nodes.new("ShaderNodeMapping")
    links.new(mapping.outputs["Vector"], texture.inputs["Vector"])
    add_plane(material)
    add_light("SUN", (0.0, 0.0, 5.0), energy=3.0)
    warnings = translate(bpy.context.evaluated_depsgraph_get()).warnings
    assert any("not traced" in w and "Vector" in w for w in warnings), warnings
    assert any("is not supported: traced with the unlinked default value of input 'Color'" in w for w in warnings), \
        warnings


def test_a_texture_in_a_mix_beside_another_diffuse_is_noted_and_traced_untextured(blank, tmp_path):
    """A textured Diffuse BSDF in a Mix Shader with a Glossy BSDF keeps its texture (the engine Mix's one
    Lambertian component reads it); beside a second Diffuse BSDF its colour is the unlinked one, with a
    warning saying so, and the material has no texture."""
    from etendue.addon.translate.surfaces import convert_material

    def mixed(other):
        material = _material(_image(_checker(GREYS), tmp_path=tmp_path))
        nodes, links = material.node_tree.nodes, material.node_tree.links
        diffuse = next(n for n in nodes if n.bl_idname == "ShaderNodeBsdfDiffuse")
        mix = nodes.new("ShaderNodeMixShader")
        links.new(diffuse.outputs[0], mix.inputs[1])
        links.new(nodes.new(other).outputs[0], mix.inputs[2])
        links.new(mix.outputs[0], next(n for n in nodes if n.type == "OUTPUT_MATERIAL").inputs["Surface"])
        return material

    warnings = []
    glossy = convert_material(mixed("ShaderNodeBsdfGlossy"), warnings.append)
    assert [name for name, _ in glossy.textures] == ["base_color"] and not warnings
    converted = convert_material(mixed("ShaderNodeBsdfDiffuse"), warnings.append)
    assert converted.textures == ()
    assert any("mixed with another Diffuse or Principled BSDF" in w for w in warnings), warnings


def test_factor_textures_become_a_textured_mix_and_a_second_one_is_noted(blank, tmp_path):
    """A Mix Shader's Fac from an image: the engine Mix has weights (1, 0) and slopes (-1, 1) and the
    image as its mix factor texture. Alpha from an image on an emitting Principled BSDF, and a second
    factor texture in an Add Shader, are noted and read at their unlinked values."""
    from etendue.addon.translate.surfaces import convert_material

    shaders = (("ShaderNodeBsdfDiffuse", {}), ("ShaderNodeBsdfTransparent", {}))
    warnings = []
    mixed = convert_material(_material(_image(_checker(GREYS), tmp_path=tmp_path), shader="ShaderNodeMixShader",
                                       socket="Fac", shaders=shaders), warnings.append)
    assert mixed.bsdf.weights == (1.0, 0.0) and mixed.bsdf.slopes == (-1.0, 1.0) and not warnings
    assert [name for name, _ in mixed.textures] == ["mix_factor"]
    # A Mix Shader of constant Fac 1 whose first shader (weight 0) holds the factor texture: its textures go
    # with it (the engine material has none, and no Mix).
    hidden = _material(_image(_checker(GREYS, alpha=True), tmp_path=tmp_path), shader="ShaderNodeBsdfPrincipled",
                       socket="Alpha", output="Alpha")
    nodes, links = hidden.node_tree.nodes, hidden.node_tree.links
    outer = shader_node(nodes, "ShaderNodeMixShader", Fac=1.0)
    links.new(next(n for n in nodes if n.bl_idname == "ShaderNodeBsdfPrincipled").outputs[0], outer.inputs[1])
    links.new(shader_node(nodes, "ShaderNodeBsdfDiffuse").outputs[0], outer.inputs[2])
    links.new(outer.outputs[0], next(n for n in nodes if n.type == "OUTPUT_MATERIAL").inputs["Surface"])
    unseen = convert_material(hidden, warnings.append)
    assert unseen.textures == () and isinstance(unseen.bsdf, et.Lambertian)
    overridden = _material(_image(_checker(GREYS), tmp_path=tmp_path), shader="ShaderNodeMixShader", socket="Fac",
                           shaders=shaders)
    overridden.etendue.surface = "LIBRARY_METAL"  # replaces the BSDF the factor belongs to
    metal = convert_material(overridden, warnings.append)
    assert metal.textures == () and isinstance(metal.bsdf, et.Conductor)
    glowing = convert_material(_material(_image(_checker(GREYS, alpha=True), tmp_path=tmp_path),
                                         shader="ShaderNodeBsdfPrincipled", socket="Alpha", output="Alpha",
                                         inputs={"Alpha": 0.5, "Emission_Strength": 1.0}), warnings.append)
    assert glowing.textures == () and glowing.bsdf.weights == (0.5, 0.5)
    assert any("into Alpha of an emitting Principled BSDF is not traced: Alpha 0.5" in w for w in warnings), warnings
    # Two textured Mix Shaders added: the first's texture is traced, the second's Fac is its unlinked 0.25.
    material, nodes = new_material("two")
    links = material.node_tree.links
    add = nodes.new("ShaderNodeAddShader")
    for i, value in enumerate((0.5, 0.25)):
        mix = shader_node(nodes, "ShaderNodeMixShader", Fac=value)
        for j, (kind, settings) in enumerate(shaders, start=1):
            links.new(shader_node(nodes, kind, **settings).outputs[0], mix.inputs[j])
        texture = nodes.new("ShaderNodeTexImage")
        texture.image = _image(_checker(GREYS), tmp_path=tmp_path)
        links.new(texture.outputs["Color"], mix.inputs["Fac"])
        links.new(mix.outputs[0], add.inputs[i])
    links.new(add.outputs[0], next(n for n in nodes if n.type == "OUTPUT_MATERIAL").inputs["Surface"])
    warnings.clear()
    both = convert_material(material, warnings.append)
    assert both.bsdf.weights == (1.0, 0.0, 0.75, 0.25) and both.bsdf.slopes == (-1.0, 1.0, 0.0, 0.0)
    assert any("two different image textures as mix factors" in w for w in warnings), warnings


def test_a_roughness_texture_beside_another_principled_is_noted(blank, tmp_path):
    """An image into a Principled BSDF's Roughness gives the engine material a roughness texture; mixed with
    a second Principled BSDF (whose roughness the engine's texture would set too) it is noted and the
    unlinked roughness traced."""
    from etendue.addon.translate.surfaces import convert_material

    warnings = []
    alone = convert_material(_material(_image(_checker(GREYS), colour_space="Non-Color", tmp_path=tmp_path),
                                       shader="ShaderNodeBsdfPrincipled", socket="Roughness"), warnings.append)
    assert [name for name, _ in alone.textures] == ["roughness"] and not warnings
    material = _material(_image(_checker(GREYS), colour_space="Non-Color", tmp_path=tmp_path),
                         shader="ShaderNodeBsdfPrincipled", socket="Roughness")
    nodes, links = material.node_tree.nodes, material.node_tree.links
    principled = next(n for n in nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    mix = nodes.new("ShaderNodeMixShader")
    links.new(principled.outputs[0], mix.inputs[1])
    links.new(nodes.new("ShaderNodeBsdfPrincipled").outputs[0], mix.inputs[2])
    links.new(mix.outputs[0], next(n for n in nodes if n.type == "OUTPUT_MATERIAL").inputs["Surface"])
    mixed = convert_material(material, warnings.append)
    assert mixed.textures == ()
    assert any("Roughness mixed with another Principled BSDF" in w for w in warnings), warnings
