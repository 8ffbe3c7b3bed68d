"""A compiled scene's textures: the images, the textured meshes' corners and corner coordinates, and
the per-hit lookups (a reflectance, an emitted radiance's colour and strength, a mix factor).

At a hit (primitive, triangle, world point) of a textured material: the point is mapped into the mesh
placement's recentred frame (float64, :func:`~etendue.engine.geometry.accelerator.mesh_point`), its
barycentrics (b0, b1, b2) are computed on the triangle's float64 corners (b1 = n . ((p - v0) x (v2 -
v0)) / |n|^2, b2 = n . ((v1 - v0) x (p - v0)) / |n|^2 with n = (v1 - v0) x (v2 - v0), b0 = 1 - b1 - b2:
affine maps keep barycentrics, so the local frame gives the world's), the texture coordinates are
interpolated from the triangle's corner coordinates, the image is filtered there
(:mod:`~etendue.engine.textures.filtering`) and the colour becomes bin averages through the RGB table
(:mod:`~etendue.engine.textures.spectra`): a reflectance (clipped to [0, 1]) or an emission colour
(unbounded); an emission strength or mix factor texture gives the colour's luminance (0.2126 r + 0.7152 g
+ 0.0722 b, Rec.709, as Blender converts a colour into a number).

Memory: the images' texels (12 bytes each, 16 where the colour is unassociated), per textured mesh
datablock its corners (72 bytes per triangle) and each coordinate set its textures read (24 bytes per
triangle), the RGB table (3 N^2 bins x 8 bytes); per placement one index (8 bytes).
"""

import numpy as np

from ..geometry.accelerator import mesh_point
from ..geometry.mesh import TriangleMesh
from ..jit import per_ray, per_ray_call, ray_loop
from .filtering import filtered
from .image import COLOUR_SPACES, EXTENSIONS, INTERPOLATIONS, TEXTURED_INPUTS
from .spectra import cell_value, colour_cell, reflectance_table

_LUMINANCE = (0.2126, 0.7152, 0.0722)


class TextureTable:
    """The textures of a compiled scene's materials (``materials``: the compiled scene's list, in its
    material order) on the primitives of ``primitives`` (the compiled scene's ``_Primitives``, numbered
    as in ``aggregate``, an :class:`~etendue.engine.geometry.aggregate.Aggregate` over all of them),
    for ``binning``.

    ``index[name][k]``: the texture index of material k's input ``name`` (one of
    :data:`~etendue.engine.scene.materials.TEXTURED_INPUTS`; -1: untextured; ``count`` entries,
    materials past the list's end untextured); :attr:`base_color` is ``index["base_color"]``. Errors
    name the primitive: a texture on a shape that is not a triangle mesh, or on a mesh without the
    texture's corner coordinates. Without textures it is empty (false) and holds no RGB table.
    """

    def __init__(self, materials, primitives, aggregate, binning, count):
        textures = []
        self.index = {name: np.full(count, -1, dtype=np.int64) for name in TEXTURED_INPUTS}
        for k, material in enumerate(materials):
            for name, texture in material.textures:
                if not any(texture is t for t in textures):
                    textures.append(texture)
                self.index[name][k] = next(i for i, t in enumerate(textures) if t is texture)
        self.textures = textures
        self.base_color = self.index["base_color"]
        if textures:
            self.table = reflectance_table(binning)
        else:  # read-only as the shared tables are: one array type for the kernels
            self.table = np.zeros((3, 2, 2, 1 if binning.flat else binning.band.bins))
            self.table.flags.writeable = False
        self._images(textures)
        self._meshes(materials, primitives, aggregate)

    def __bool__(self):
        return bool(self.textures)

    def _images(self, textures):
        sizes = [t.width * t.height for t in textures]
        self.start = np.cumsum([0] + sizes)[:-1].astype(np.int64)
        self.texels = (np.concatenate([t.texels.reshape(-1, 3) for t in textures]) if textures
                       else np.zeros((0, 3), dtype=np.float32))
        alphas = [t.alpha.ravel() for t in textures if t.alpha is not None]
        self.alphas = np.concatenate(alphas) if alphas else np.zeros(0, dtype=np.float32)
        sizes = [t.alpha.size if t.alpha is not None else 0 for t in textures]
        self.alpha_start = np.where([t.alpha is not None for t in textures], np.cumsum([0] + sizes)[:-1],
                                    -1).astype(np.int64)
        self.width = np.array([t.width for t in textures], dtype=np.int64)
        self.height = np.array([t.height for t in textures], dtype=np.int64)
        self.interpolation = np.array([INTERPOLATIONS[t.interpolation] for t in textures], dtype=np.int64)
        self.extension = np.array([EXTENSIONS[t.extension] for t in textures], dtype=np.int64)
        self.colour_space = np.array([COLOUR_SPACES[t.colour_space] for t in textures], dtype=np.int64)
        names = sorted({t.coordinates for t in textures})
        self.coordinate_set = np.array([names.index(t.coordinates) for t in textures], dtype=np.int64)
        self._names = names

    def _meshes(self, materials, primitives, aggregate):
        """Per textured mesh datablock its corners and the coordinate sets its textures read."""
        meshes, self.datablock = aggregate.accelerator.placement_meshes()
        index = {id(mesh): d for d, mesh in enumerate(meshes)}
        needs = {}  # datablock -> coordinate set names
        for entry in primitives.entries:
            for _, texture in entry.material.textures:
                if not isinstance(entry.shape, TriangleMesh):
                    raise ValueError(f"primitive '{entry.name}': a texture needs a triangle mesh with texture "
                                     f"coordinates, got a {type(entry.shape).__name__}")
                if texture.coordinates not in entry.shape.coordinates:
                    raise ValueError(f"primitive '{entry.name}': its mesh has no corner coordinates "
                                     f"{texture.coordinates!r} for its material's texture (it has "
                                     f"{sorted(entry.shape.coordinates)})")
                needs.setdefault(index[id(entry.shape)], set()).add(texture.coordinates)
        self.position_start = np.full(len(meshes), -1, dtype=np.int64)
        self.coordinate_start = np.full((len(meshes), max(len(self._names), 1)), -1, dtype=np.int64)
        corners, coordinates, placed, stored = [], [], 0, 0
        for d in sorted(needs):
            mesh = meshes[d]
            self.position_start[d] = placed
            corners.append(mesh.corners())
            placed += len(mesh.triangles)
            for name in sorted(needs[d]):
                self.coordinate_start[d, self._names.index(name)] = stored
                coordinates.append(mesh.coordinates[name])
                stored += len(mesh.triangles)
        self.corners = np.ascontiguousarray(np.concatenate(corners) if corners else np.zeros((0, 3, 3)))
        self.coordinates = np.ascontiguousarray(np.concatenate(coordinates) if coordinates
                                                else np.zeros((0, 3, 2), dtype=np.float32))
        # The placements' frames (plain arrays: the accelerator's tables 3 to 7, no Embree handle).
        self._placements = aggregate.accelerator.tables()[3:8]
        self._slot = aggregate.slot

    @property
    def nbytes(self):
        """The table's memory (bytes)."""
        return sum(a.nbytes for a in (self.texels, self.alphas, self.corners, self.coordinates, self.table,
                                      self.datablock, self.coordinate_start))

    def kernel_tables(self):
        """The tuple :func:`texture_colour` reads."""
        return (self._placements, self._slot, self.datablock, self.position_start, self.coordinate_start,
                self.corners, self.coordinates, self.texels, self.start, self.width, self.height,
                self.interpolation, self.extension, self.colour_space, self.coordinate_set, self.alphas,
                self.alpha_start)

    def emission_tables(self):
        """What :func:`emission_factor` reads: per material its emission colour and strength textures'
        indices, the kernel tables and the RGB table."""
        return self.index["emission_color"], self.index["emission_strength"], self.kernel_tables(), self.table

    def reflectance_tables(self):
        """What :func:`reflectance_at` reads: per material its base colour texture's index (-1: none), the
        kernel tables and the RGB table."""
        return self.base_color, self.kernel_tables(), self.table

    def reflectance(self, prim, part, point, texture):
        """Reflectance bin averages (bins, k) at hits of primitives ``prim`` (k,), triangles ``part`` (k,),
        world points ``point`` (3, k), of textures ``texture`` (k,) (indices, all >= 0)."""
        out = np.empty((self.table.shape[3], prim.shape[0]))
        _reflectances(self.kernel_tables(), self.table, np.ascontiguousarray(texture, dtype=np.int64),
                      np.ascontiguousarray(prim, dtype=np.int64), np.ascontiguousarray(part, dtype=np.int64),
                      np.ascontiguousarray(point, dtype=np.float64), out)
        return out

    def luminance(self, prim, part, point, texture):
        """The luminance (k,) (0.2126 r + 0.7152 g + 0.0722 b of the linear RGB, unclipped) at hits of
        primitives ``prim`` (k,), triangles ``part`` (k,), world points ``point`` (3, k), of textures
        ``texture`` (k,) (indices, all >= 0)."""
        out = np.empty(prim.shape[0])
        _luminances(self.kernel_tables(), np.ascontiguousarray(texture, dtype=np.int64),
                    np.ascontiguousarray(prim, dtype=np.int64), np.ascontiguousarray(part, dtype=np.int64),
                    np.ascontiguousarray(point, dtype=np.float64), out)
        return out


@per_ray
def texture_coordinates(tables, t, prim, part, px, py, pz):
    """(u, v) of texture ``t`` at a hit of primitive ``prim``, triangle ``part``, world point ``p``."""
    placements, slot, datablock, position_start, coordinate_start = tables[0], tables[1], tables[2], tables[3], \
        tables[4]
    corners, coordinates, coordinate_set = tables[5], tables[6], tables[14]
    e = slot[prim]
    d = datablock[e]
    qx, qy, qz = mesh_point(placements[0], placements[1], placements[2], placements[3], placements[4], e, px,
                            py, pz)
    j = position_start[d] + part
    ax, ay, az = corners[j, 0, 0], corners[j, 0, 1], corners[j, 0, 2]
    ex, ey, ez = corners[j, 1, 0] - ax, corners[j, 1, 1] - ay, corners[j, 1, 2] - az
    fx, fy, fz = corners[j, 2, 0] - ax, corners[j, 2, 1] - ay, corners[j, 2, 2] - az
    gx, gy, gz = qx - ax, qy - ay, qz - az
    nx, ny, nz = ey * fz - ez * fy, ez * fx - ex * fz, ex * fy - ey * fx
    norm2 = nx * nx + ny * ny + nz * nz
    # b1 = n . (g x f) / |n|^2, b2 = n . (e x g) / |n|^2
    b1 = (nx * (gy * fz - gz * fy) + ny * (gz * fx - gx * fz) + nz * (gx * fy - gy * fx)) / norm2
    b2 = (nx * (ey * gz - ez * gy) + ny * (ez * gx - ex * gz) + nz * (ex * gy - ey * gx)) / norm2
    b0 = 1.0 - b1 - b2
    c = coordinate_start[d, coordinate_set[t]] + part
    u = b0 * coordinates[c, 0, 0] + b1 * coordinates[c, 1, 0] + b2 * coordinates[c, 2, 0]
    v = b0 * coordinates[c, 0, 1] + b1 * coordinates[c, 1, 1] + b2 * coordinates[c, 2, 1]
    return u, v


@per_ray
def texture_colour(tables, t, prim, part, px, py, pz):
    """Linear RGB of texture ``t`` at a hit (see :func:`texture_coordinates`)."""
    u, v = texture_coordinates(tables, t, prim, part, px, py, pz)
    return filtered(tables[7], tables[15], tables[8][t], tables[16][t], tables[9][t], tables[10][t], tables[11][t],
                    tables[12][t], tables[13][t], u, v)


@per_ray
def emission_textured(textures, m):
    """Whether material ``m``'s emission has a texture (:meth:`TextureTable.emission_tables`)."""
    return textures[0][m] >= 0 or textures[1][m] >= 0


@per_ray_call
def emission_factor(textures, m, prim, part, px, py, pz, out):
    """Multiply the emitted radiance ``out`` (bins) of material ``m`` at a hit by its emission colour
    texture's spectrum and its emission strength texture's luminance there (:meth:`TextureTable.emission_tables`).
    Called, not inlined (a texture lookup in every kernel that sees emission would lengthen their compile
    times), only where :func:`emission_textured` holds."""
    colour, strength, tables, table = textures
    if colour[m] >= 0:
        r, g, b = texture_colour(tables, colour[m], prim, part, px, py, pz)
        peak, face, i, ti, j, tj = colour_cell(table, r, g, b, np.inf)
        for q in range(out.shape[0]):
            out[q] *= cell_value(table, peak, face, i, ti, j, tj, q)
    if strength[m] >= 0:
        grey = max(_luminance(tables, strength[m], prim, part, px, py, pz), 0.0)
        for q in range(out.shape[0]):
            out[q] *= grey


@per_ray
def _luminance(tables, t, prim, part, px, py, pz):
    """The luminance 0.2126 r + 0.7152 g + 0.0722 b of texture ``t``'s linear RGB at a hit, as Blender
    converts a colour into a number."""
    r, g, b = texture_colour(tables, t, prim, part, px, py, pz)
    return _LUMINANCE[0] * r + _LUMINANCE[1] * g + _LUMINANCE[2] * b


@per_ray
def _reflectance(tables, table, t, prim, part, px, py, pz, out, i):
    """Column ``i`` of ``out`` (bins, k): the reflectance bin averages of texture ``t`` at a hit (its colour
    through the RGB ``table``, clipped to [0, 1])."""
    r, g, b = texture_colour(tables, t, prim, part, px, py, pz)
    peak, face, a, ta, c, tc = colour_cell(table, r, g, b, 1.0)
    for q in range(out.shape[0]):
        out[q, i] = cell_value(table, peak, face, a, ta, c, tc, q)


@per_ray_call
def reflectance_at(textures, t, prim, part, px, py, pz, out):
    """``out[:, 0]`` = the reflectance of texture ``t`` at a hit (:meth:`TextureTable.reflectance_tables`).
    Called, not inlined, as :func:`emission_factor` is, only at textured vertices."""
    _reflectance(textures[1], textures[2], t, prim, part, px, py, pz, out, 0)


@ray_loop
def _luminances(tables, texture, prim, part, point, out):
    for i in range(prim.shape[0]):
        out[i] = _luminance(tables, texture[i], prim[i], part[i], point[0, i], point[1, i], point[2, i])


@ray_loop
def _reflectances(tables, table, texture, prim, part, point, out):
    for i in range(prim.shape[0]):
        _reflectance(tables, table, texture[i], prim[i], part[i], point[0, i], point[1, i], point[2, i], out, i)
