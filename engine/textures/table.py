"""A compiled scene's textures: the images, the textured meshes' corners and corner coordinates, and
the per-hit reflectance lookup.

At a hit (primitive, triangle, world point) of a textured material: the point is mapped into the mesh
placement's recentred frame (float64, :func:`~etendue.engine.geometry.accelerator.mesh_point`), its
barycentrics (b0, b1, b2) are computed on the triangle's float64 corners (b1 = n . ((p - v0) x (v2 -
v0)) / |n|^2, b2 = n . ((v1 - v0) x (p - v0)) / |n|^2 with n = (v1 - v0) x (v2 - v0), b0 = 1 - b1 - b2:
affine maps keep barycentrics, so the local frame gives the world's), the texture coordinates are
interpolated from the triangle's corner coordinates, the image is filtered there
(:mod:`~etendue.engine.textures.filtering`) and the colour becomes reflectance bin averages through the
RGB grid (:mod:`~etendue.engine.textures.spectra`).

Memory: the images' texels (12 bytes each), per textured mesh datablock its corners (72 bytes per
triangle) and each coordinate set its textures read (24 bytes per triangle), the RGB grid (N^3 bins x 8
bytes); per placement one index (8 bytes).
"""

import numpy as np

from ..geometry.accelerator import mesh_point
from ..geometry.mesh import TriangleMesh
from ..jit import per_ray, ray_loop
from .filtering import filtered
from .image import COLOUR_SPACES, EXTENSIONS, INTERPOLATIONS
from .spectra import reflectance_spectrum, reflectance_table


class TextureTable:
    """The textures of a compiled scene's materials (``materials``: the compiled scene's list, in its
    material order) on the primitives of ``primitives`` (the compiled scene's ``_Primitives``, numbered
    as in ``aggregate``, an :class:`~etendue.engine.geometry.aggregate.Aggregate` over all of them),
    for ``binning``.

    ``base_color[k]``: the texture index of material k's base colour (-1: untextured; ``count``
    entries, materials past the list's end untextured). Errors name the primitive: a texture on a shape
    that is not a triangle mesh, or on a mesh without the texture's corner coordinates.
    """

    def __init__(self, materials, primitives, aggregate, binning, count):
        textures = []
        self.base_color = np.full(count, -1, dtype=np.int64)
        for k, material in enumerate(materials):
            texture = material.texture("base_color")
            if texture is not None:
                if not any(texture is t for t in textures):
                    textures.append(texture)
                self.base_color[k] = next(i for i, t in enumerate(textures) if t is texture)
        self.textures = textures
        self.table = reflectance_table(binning)
        self._images(textures)
        self._meshes(materials, primitives, aggregate)

    def __bool__(self):
        return bool(self.textures)

    def _images(self, textures):
        sizes = [t.width * t.height for t in textures]
        self.start = np.cumsum([0] + sizes)[:-1].astype(np.int64)
        self.texels = (np.concatenate([t.texels.reshape(-1, 3) for t in textures]) if textures
                       else np.zeros((0, 3), dtype=np.float32))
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
            texture = entry.material.texture("base_color")
            if texture is None:
                continue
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
        self._slot = aggregate.slot
        self._aggregate = aggregate

    @property
    def nbytes(self):
        """The table's memory (bytes)."""
        return sum(a.nbytes for a in (self.texels, self.corners, self.coordinates, self.table, self.datablock,
                                      self.coordinate_start))

    def kernel_tables(self):
        """The tuple :func:`texture_colour` reads (keeps the aggregate's mesh tables)."""
        return (self._aggregate.tables()[0], self._slot, self.datablock, self.position_start, self.coordinate_start,
                self.corners, self.coordinates, self.texels, self.start, self.width, self.height,
                self.interpolation, self.extension, self.colour_space, self.coordinate_set)

    def reflectance(self, prim, part, point, texture):
        """Reflectance bin averages (bins, k) at hits of primitives ``prim`` (k,), triangles ``part`` (k,),
        world points ``point`` (3, k), of textures ``texture`` (k,) (indices, all >= 0)."""
        out = np.empty((self.table.shape[3], prim.shape[0]))
        _reflectances(self.kernel_tables(), self.table, np.ascontiguousarray(texture, dtype=np.int64),
                      np.ascontiguousarray(prim, dtype=np.int64), np.ascontiguousarray(part, dtype=np.int64),
                      np.ascontiguousarray(point, dtype=np.float64), out)
        return out


@per_ray
def texture_coordinates(tables, t, prim, part, px, py, pz):
    """(u, v) of texture ``t`` at a hit of primitive ``prim``, triangle ``part``, world point ``p``."""
    meshes, slot, datablock, position_start, coordinate_start = tables[0], tables[1], tables[2], tables[3], tables[4]
    corners, coordinates, coordinate_set = tables[5], tables[6], tables[14]
    e = slot[prim]
    d = datablock[e]
    qx, qy, qz = mesh_point(meshes, e, px, py, pz)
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
    return filtered(tables[7], tables[8][t], tables[9][t], tables[10][t], tables[11][t], tables[12][t], tables[13][t],
                    u, v)


@ray_loop
def _reflectances(tables, table, texture, prim, part, point, out):
    for i in range(prim.shape[0]):
        r, g, b = texture_colour(tables, texture[i], prim[i], part[i], point[0, i], point[1, i], point[2, i])
        reflectance_spectrum(table, r, g, b, out, i)
