"""Image textures: an RGB image, how it is filtered and wrapped, and how its values decode to linear RGB.

An :class:`ImageTexture` is a (height, width, 3) array of texels (float32; row 0 at the bottom, as
Blender stores ``Image.pixels`` and as texture coordinates run: (u, v) = (0, 0) is the lower left corner
of the image, (1, 1) the upper right), read at 2D texture coordinates named by ``coordinates`` (a set of
corner coordinates of the mesh it is applied to, :class:`~etendue.engine.geometry.mesh.TriangleMesh`).

Filtering, as Cycles' CPU image lookup does (``kernel/device/cpu/image.h``), at x = u w, y = v h:

* ``"closest"``: the texel (floor x, floor y);
* ``"linear"``: bilinear between the four texels around (x - 1/2, y - 1/2) (texel centres at half-integers).

Extension (texel indices outside the image): ``"repeat"`` wraps them (period w, h), ``"extend"`` clamps
them to the edge, ``"mirror"`` reflects them (period 2w, 2h), ``"clip"`` gives black: every coordinate
outside [0, 1] is black, and so are the taps of a linear lookup that fall outside the image.

Alpha: an image whose ``unassociate`` is set holds colours premultiplied by its alpha (texels' fourth
channel); the colour read is the filtered colour divided by the filtered alpha (0 where that is 0), then
decoded, as Cycles reads an image of straight alpha whose Alpha output is used (it premultiplies the
image, filters, and divides again: with Linear interpolation the colour near an alpha edge is weighted
by the alpha). Otherwise the alpha channel is dropped.

Colour space: ``"linear"`` texels are linear Rec.709 values already (float images, Non-Color and
Linear Rec.709 data); ``"srgb"`` texels are sRGB-encoded and decoded *after* filtering by the sRGB
transfer function (IEC 61966-2-1, :func:`srgb_to_linear`), as Cycles does for 8-bit sRGB images (it
keeps them compressed and decodes the filtered value). A texel value is a dimensionless reflectance;
values outside [0, 1] are clipped where a reflectance is read.
"""

import numpy as np

TEXTURED_INPUTS = ("base_color", "emission_color", "emission_strength", "mix_factor", "roughness")
"""The material inputs a texture can drive (see :class:`~etendue.engine.scene.materials.Material`)."""
INTERPOLATIONS = {"closest": 0, "linear": 1}
EXTENSIONS = {"repeat": 0, "extend": 1, "clip": 2, "mirror": 3}
COLOUR_SPACES = {"linear": 0, "srgb": 1}


def srgb_to_linear(values):
    """Linear values of sRGB-encoded ``values`` (any shape): v / 12.92 below 0.04045, else
    ((v + 0.055) / 1.055)^2.4 (IEC 61966-2-1); negative values give 0 (as Cycles)."""
    v = np.asarray(values, dtype=np.float64)
    return np.where(v < 0.04045, np.maximum(v, 0.0) / 12.92, ((np.maximum(v, 0.04045) + 0.055) / 1.055) ** 2.4)


def _choice(value, options, name):
    if value not in options:
        raise ValueError(f"{name} must be one of {sorted(options)}, got {value!r}")
    return value


class ImageTexture:
    """An RGB image read at the texture coordinates ``coordinates`` of the mesh it is applied to.

    ``texels``: (height, width, 3) or (height, width, 4) finite values, row 0 at the bottom; stored as
    float32 (12 bytes per texel). ``unassociate``: the texels are (height, width, 4), their colours
    premultiplied by their alphas in [0, 1], and the colour read is divided by the filtered alpha
    (module docstring; the alphas stored as :attr:`alpha`, 4 more bytes per texel); otherwise alpha is
    dropped (:attr:`alpha` None). ``interpolation`` "closest" or "linear", ``extension`` "repeat",
    "extend", "clip" or "mirror", ``colour_space`` "linear" or "srgb" (module docstring);
    ``coordinates`` the name of a corner-coordinate set of the mesh (a string).
    """

    def __init__(self, texels, coordinates="UVMap", interpolation="linear", extension="repeat",
                 colour_space="linear", unassociate=False):
        texels = np.asarray(texels)
        if texels.ndim != 3 or texels.shape[2] not in (3, 4) or texels.shape[0] < 1 or texels.shape[1] < 1:
            raise ValueError(f"texels must be a (height, width, 3 or 4) array, got shape {texels.shape}")
        if not np.issubdtype(texels.dtype, np.number) or not np.all(np.isfinite(texels)):
            raise ValueError("texels must be finite numbers")
        self.texels = np.ascontiguousarray(texels[:, :, :3], dtype=np.float32)
        self.texels.flags.writeable = False
        self.alpha = None
        if unassociate:
            if texels.shape[2] != 4 or np.any(texels[:, :, 3] < 0) or np.any(texels[:, :, 3] > 1):
                raise ValueError("unassociate needs (height, width, 4) texels whose alphas are in [0, 1]")
            self.alpha = np.ascontiguousarray(texels[:, :, 3], dtype=np.float32)
            self.alpha.flags.writeable = False
        self.height, self.width = self.texels.shape[:2]
        if not isinstance(coordinates, str) or not coordinates:
            raise ValueError(f"coordinates must name a corner-coordinate set of the mesh, got {coordinates!r}")
        self.coordinates = coordinates
        self.interpolation = _choice(interpolation, INTERPOLATIONS, "interpolation")
        self.extension = _choice(extension, EXTENSIONS, "extension")
        self.colour_space = _choice(colour_space, COLOUR_SPACES, "colour_space")

    def __repr__(self):
        return (f"ImageTexture({self.width}x{self.height}, coordinates={self.coordinates!r}, "
                f"{self.interpolation}, {self.extension}, {self.colour_space}"
                f"{', unassociated' if self.alpha is not None else ''})")
