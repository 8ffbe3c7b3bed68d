"""Image Texture nodes -> engine image textures, and the corner coordinates of meshes they are read at.

An Image Texture node's Color linked (through reroutes) into a textured input (Diffuse BSDF's Color,
Principled BSDF's Base Color, emission colours and strengths), or its Color or Alpha into a mix factor
(a Mix Shader's Fac, Principled BSDF's Alpha or Metallic: :mod:`.surfaces`), becomes an
:class:`~etendue.engine.ImageTexture`:

* the image: packed or from its file, through ``Image.pixels`` (float32, bottom row first, RGB of the
  RGBA buffer), Blender loading it as Cycles does; the Alpha output: the buffer's alpha channel (linear,
  in all three channels, so its luminance is the alpha; 1 for an image without alpha or whose alpha mode
  is None); the Color output of a colour image with straight alpha as Cycles gives it: premultiplied by
  the alpha where the node's Alpha output is unused, else divided by the filtered alpha again
  (:func:`_premultiplied`);
* colour space: float images' pixels are linear already; 8-bit images of ``sRGB`` are decoded after
  filtering (as Cycles decodes its compressed sRGB textures), of ``Non-Color``, ``Linear Rec.709`` (or
  4.x's ``Linear``) read as they are; any other colour space: not traced, noted;
* interpolation Closest or Linear (Cubic and Smart are noted and traced Linear), extension Repeat,
  Extend, Clip or Mirror, projection Flat only (others: not traced, noted);
* coordinates (the node's Vector input): unlinked, the mesh's active render UV map; a UV Map node's
  map (its own, or the active render one when it names none); a Texture Coordinate node's UV, Generated
  or Object output (without its object set). Image Texture reads (x, y) of them. Anything else between
  (a Mapping node ...): not traced, noted.

Where a texture is not traced the input keeps its unlinked value with the usual warning about the node.

Corner coordinates (:func:`corner_coordinates`, read only for meshes whose materials hold an Image
Texture node): per loop triangle and corner, every UV map (``"UV:<name>"``, and ``"UV:"`` for the active
render one; (0, 0) without any UV map, as Cycles reads a missing one), Blender's Generated coordinates
(the mesh's texture space: (co - location + size) / (2 size), from the evaluated mesh: with deforming
modifiers Cycles uses the undeformed positions) and the Object coordinates (local positions, in Blender
units). 24 bytes per triangle per set.
"""

import bpy
import numpy as np

from ...engine import ImageTexture
from .nodes import linked_output

ACTIVE_UV = "UV:"
"""The coordinate set of the active render UV map."""
GENERATED, OBJECT = "Generated", "Object"

_INTERPOLATION = {"Closest": "closest", "Linear": "linear", "Cubic": "linear", "Smart": "linear"}
_LINEAR_SPACES = {"Non-Color", "Linear Rec.709", "Linear", "Raw"}
_DATA_SPACES = {"Non-Color", "Raw"}  # read as numbers: Cycles never premultiplies them


def image_texture(inputs, name, outputs=("Color",)):
    """The :class:`~etendue.engine.ImageTexture` of an Image Texture node's output (one of ``outputs``:
    "Color", or "Alpha" for a number's input) linked into input ``name`` of ``inputs``' node, or None
    (nothing linked, another node, or not traceable: noted). A traced texture's link is no longer
    reported as unsupported."""
    socket = inputs.node.inputs.get(name)
    output = linked_output(socket) if socket is not None and socket.enabled else None
    if output is None or output.node.bl_idname != "ShaderNodeTexImage" or output.identifier not in outputs:
        return None
    node = output.node
    reason, texture = _texture(node, output.identifier == "Alpha")
    if texture is None:
        inputs.note(f"Image Texture '{node.name}' into {name} not traced: {reason}")
        return None
    if node.interpolation not in ("Closest", "Linear"):
        inputs.note(f"Image Texture '{node.name}': {node.interpolation} interpolation traced as Linear")
    inputs.evaluated(name)
    return texture


def _texture(node, alpha=False):
    """(why not, None) or (None, the ImageTexture) of an Image Texture node: its colour, or its ``alpha``
    (linear, in all three channels: its luminance is the alpha)."""
    image = node.image
    if image is None:
        return "it has no image", None
    if node.projection != "FLAT":
        return f"{node.projection} projection (only Flat is)", None
    coordinates = _coordinates(node.inputs["Vector"])
    if coordinates is None:
        return "its Vector input is not a UV map, Generated or Object coordinates", None
    width, height = image.size  # loads the image (packed or from its file)
    pixels = np.empty(len(image.pixels), dtype=np.float32) if width and height else None
    if pixels is None or not pixels.size:
        return f"image '{image.name}' has no pixels (missing file?)", None
    space = image.colorspace_settings.name
    if not image.is_float and space not in _LINEAR_SPACES and space != "sRGB":
        return f"image '{image.name}': colour space {space} (only sRGB, Non-Color and Linear Rec.709 are)", None
    colour_space = "linear" if image.is_float or space in _LINEAR_SPACES else "srgb"
    image.pixels.foreach_get(pixels)
    texels = pixels.reshape(height, width, -1)
    if alpha:  # an image without alpha (or whose alpha is ignored) is opaque, as in Cycles
        values = texels[:, :, 3] if texels.shape[2] == 4 and image.alpha_mode != "NONE" else np.ones((height, width))
        return None, ImageTexture(np.repeat(values[:, :, None], 3, axis=2), coordinates,
                                  _INTERPOLATION.get(node.interpolation, "linear"), node.extension.lower(), "linear")
    if texels.shape[2] < 3:
        texels = np.repeat(texels[:, :, :1], 3, axis=2)
    rgb, unassociate = texels[:, :, :3], False
    if _premultiplied(image, texels):
        if not image.is_float:  # Cycles stores the products as bytes again, truncated (measured)
            rgb = np.floor(rgb * texels[:, :, 3:] * 255.0 + 1e-6) / 255.0
        elif bpy.app.version >= (5, 0, 0):  # 4.x's Cycles takes a float buffer as premultiplied already
            rgb = rgb * texels[:, :, 3:]
        unassociate = node.outputs["Alpha"].is_linked
        if unassociate:
            rgb = np.concatenate([rgb, texels[:, :, 3:]], axis=2)
    return None, ImageTexture(rgb, coordinates, _INTERPOLATION.get(node.interpolation, "linear"),
                              node.extension.lower(), colour_space, unassociate)


def _premultiplied(image, texels):
    """Whether Cycles reads the image's colour premultiplied by its alpha (measured, bpy 5.3 and 4.5): a
    colour (not data) image of straight alpha. It multiplies the texel values as stored (an 8-bit
    image's encoded values, truncated to bytes again; a float image's linear ones, which 4.5 takes as
    premultiplied already), filters them and decodes the result; where the node's Alpha output is linked
    it divides the filtered colour by the filtered alpha first (an unassociated
    :class:`~etendue.engine.ImageTexture`; in 4.5 a float image's colour over its alpha can exceed 1,
    which a reflectance is clipped to)."""
    return (texels.shape[2] == 4 and image.alpha_mode == "STRAIGHT"
            and image.colorspace_settings.name not in _DATA_SPACES)


def _coordinates(vector):
    """The coordinate set an Image Texture's Vector input reads, or None if not one of ours."""
    output = linked_output(vector)
    if output is None:
        return ACTIVE_UV
    node = output.node
    if node.bl_idname == "ShaderNodeUVMap":
        return "UV:" + node.uv_map if node.uv_map else ACTIVE_UV
    if node.bl_idname == "ShaderNodeTexCoord" and getattr(node, "object", None) is None:
        return {"UV": ACTIVE_UV, "Generated": GENERATED, "Object": OBJECT}.get(output.identifier)
    return None


def uses_images(materials):
    """Whether any of ``materials`` (Blender materials or None) holds an Image Texture node."""
    return any(m is not None and m.node_tree is not None and any(n.bl_idname == "ShaderNodeTexImage"
                                                                   for n in m.node_tree.nodes) for m in materials)


def corner_coordinates(mesh, vertices):
    """{set name: (loop triangles, 3, 2) float32} of an evaluated mesh (its loop triangles computed) whose
    vertex positions are ``vertices`` (n, 3) BU: every UV map, Generated and Object (module docstring)."""
    nt = len(mesh.loop_triangles)
    loops = np.empty(3 * nt, dtype=np.int32)
    mesh.loop_triangles.foreach_get("loops", loops)
    corners = np.empty(3 * nt, dtype=np.int32)
    mesh.loop_triangles.foreach_get("vertices", corners)
    sets = {}
    for layer in mesh.uv_layers:
        uv = np.empty(2 * len(mesh.loops), dtype=np.float32)
        layer.data.foreach_get("uv", uv)
        sets["UV:" + layer.name] = uv.reshape(-1, 2)[loops].reshape(nt, 3, 2)
        if layer.active_render:
            sets[ACTIVE_UV] = sets["UV:" + layer.name]
    sets.setdefault(ACTIVE_UV, np.zeros((nt, 3, 2), dtype=np.float32))  # no UV map: Cycles reads (0, 0)
    position = vertices[corners].reshape(nt, 3, 3)
    location, size = np.array(mesh.texspace_location), np.array(mesh.texspace_size)
    size = np.where(size == 0.0, 1.0, size)
    sets[GENERATED] = ((position - (location - size)) / (2.0 * size))[:, :, :2].astype(np.float32)
    sets[OBJECT] = position[:, :, :2].astype(np.float32)
    return sets
