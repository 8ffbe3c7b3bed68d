"""The filtered colour of an image texture at texture coordinates (u, v), as a compiled per-ray function.

See :mod:`~etendue.engine.textures.image` for the conventions (Cycles' CPU lookup: texel centres at
half-integers of x = u w, y = v h; closest or bilinear; repeat / extend / clip / mirror; sRGB decoded
after filtering). Texels of every image of a scene are stacked in one (texels, 3) float32 array, image
``t`` starting at row ``start[t]``, row-major from the bottom row; the alphas of the images whose colour
is divided by their filtered alpha (:class:`~etendue.engine.textures.image.ImageTexture`'s
``unassociate``) in one (alphas,) float32 array the same way, from ``alpha_start[t]`` (-1: none).
"""

import math

import numpy as np

from ..jit import per_ray, ray_loop
from .image import COLOUR_SPACES, EXTENSIONS, INTERPOLATIONS

_REPEAT, _EXTEND, _CLIP, _MIRROR = (EXTENSIONS[name] for name in ("repeat", "extend", "clip", "mirror"))
_CLOSEST = INTERPOLATIONS["closest"]
_SRGB = COLOUR_SPACES["srgb"]


@per_ray
def _wrap(i, n, extension):
    """Texel index ``i`` of an axis of ``n`` texels under ``extension``; -1 for a black (clipped) tap."""
    if extension == _REPEAT:
        return i % n
    if extension == _EXTEND:
        return min(max(i, 0), n - 1)
    if extension == _MIRROR:
        m = i % (2 * n)
        return m if m < n else 2 * n - 1 - m
    return i if 0 <= i < n else -1


@per_ray
def _srgb_decode(c):
    """IEC 61966-2-1 sRGB -> linear of one channel (negative -> 0), as Cycles' color_srgb_to_linear."""
    if c < 0.04045:
        return max(c, 0.0) / 12.92
    return ((c + 0.055) / 1.055) ** 2.4


@per_ray
def filtered(texels, alphas, start, alpha_start, width, height, interpolation, extension, colour_space, u, v):
    """Linear RGB (r, g, b) of one image (its rows from ``start`` in ``texels``) at (u, v); where
    ``alpha_start`` >= 0 (its alphas from there in ``alphas``), the filtered colour divided by the
    filtered alpha (0 where that is 0) before it is decoded."""
    if extension == _CLIP and (u < 0.0 or v < 0.0 or u > 1.0 or v > 1.0):
        return 0.0, 0.0, 0.0
    x, y = u * width, v * height
    r, g, b, a = 0.0, 0.0, 0.0, 0.0
    if interpolation == _CLOSEST:
        ix, iy = _wrap(math.floor(x), width, extension), _wrap(math.floor(y), height, extension)
        if ix >= 0 and iy >= 0:
            offset = iy * width + ix
            row = start + offset
            r, g, b = float(texels[row, 0]), float(texels[row, 1]), float(texels[row, 2])
            if alpha_start >= 0:
                a = float(alphas[alpha_start + offset])
    else:
        fx, fy = math.floor(x - 0.5), math.floor(y - 0.5)
        tx, ty = x - 0.5 - fx, y - 0.5 - fy
        for dy in range(2):
            iy = _wrap(fy + dy, height, extension)
            wy = ty if dy else 1.0 - ty
            for dx in range(2):
                ix = _wrap(fx + dx, width, extension)
                if ix < 0 or iy < 0:
                    continue
                w = (tx if dx else 1.0 - tx) * wy
                offset = iy * width + ix
                row = start + offset
                r += w * texels[row, 0]
                g += w * texels[row, 1]
                b += w * texels[row, 2]
                if alpha_start >= 0:
                    a += w * alphas[alpha_start + offset]
    if alpha_start >= 0:
        scale = 1.0 / a if a > 0.0 else 0.0
        r, g, b = r * scale, g * scale, b * scale
    if colour_space == _SRGB:
        return _srgb_decode(r), _srgb_decode(g), _srgb_decode(b)
    return r, g, b


@ray_loop
def _colours(texels, alphas, alpha_start, width, height, interpolation, extension, colour_space, u, v, out):
    for i in range(u.shape[0]):
        out[0, i], out[1, i], out[2, i] = filtered(texels, alphas, 0, alpha_start, width, height, interpolation,
                                                   extension, colour_space, u[i], v[i])


def colours_at(texture, u, v):
    """Linear RGB (3, k) of an :class:`~etendue.engine.textures.image.ImageTexture` at coordinates
    ``u``, ``v`` (k,) (what a hit there reads, before the reflectance is clipped to [0, 1])."""
    u = np.ascontiguousarray(u, dtype=np.float64).ravel()
    v = np.ascontiguousarray(v, dtype=np.float64).ravel()
    out = np.empty((3, u.size))
    alphas = np.zeros(0, dtype=np.float32) if texture.alpha is None else texture.alpha.ravel()
    _colours(texture.texels.reshape(-1, 3), alphas, 0 if texture.alpha is not None else -1, texture.width,
             texture.height, INTERPOLATIONS[texture.interpolation], EXTENSIONS[texture.extension],
             COLOUR_SPACES[texture.colour_space], u, v, out)
    return out
