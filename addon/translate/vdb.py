"""File-backed Blender Volume objects (OpenVDB): their grids as engine voxel grids in world metres, and
the box primitive holding the medium their material makes of them (:func:`convert_volume_object`).

The float grids are read from the object's .vdb file with the ``openvdb`` module bundled with Blender
(``bpy.utils.expose_bundled_modules()`` puts it on ``sys.path`` under bpy-as-module, where it is not
importable before that; in the Blender executable it is importable already and the call does nothing).
Only what a volume material reads is loaded (:meth:`FileGrids.grid`), densely over the grid's
active-voxel bounding box.

Placement: OpenVDB holds voxel ijk's value at the index point ijk, which the grid's index-to-world
transform (Blender's ``VolumeGrid.matrix_object``: index -> object BU) maps into the object; the
object's world matrix and ``scale_length`` take it on to metres. The engine's
:class:`~etendue.engine.media.voxels.VoxelGrid` gives the value to the whole cell [ijk - 1/2, ijk + 1/2]
(nearest neighbour; Cycles interpolates trilinearly between index points, which keeps a grid's
integral but not its edges). A VoxelGrid is axis-aligned: a grid whose index axes are not parallel to
the world axes (a rotated object or grid transform) is skipped with a warning; mirrored axes are
flipped. Negative values (level sets, signed fields) read as 0, and so do NaN or infinite ones, with a
warning naming the grid.

Not read: generated volumes (Mesh to Volume, geometry nodes: no file), the modifiers of a file-backed
volume (its file's grids are traced, with a warning), vector grids, grids of more than
:data:`MAX_VOXELS` cells in their active box, and ``render.clipping`` (voxels below it still count).

The medium of a Volume object fills an index-matched box, the union of the voxel boxes of the grids the
material reads (Cycles bounds a volume object by them and renders nothing if the shader reads no grid:
skipped with a warning); the material's Surface, if any, applies to the box (Cycles shades its generated
bounding mesh). Grids are read by geometry Attribute nodes (Fac) driving Density, Strength, Emission
Strength or Blackbody Intensity, and by the Principled Volume's Density Attribute (when Density > 0) and
Temperature Attribute (when Blackbody Intensity > 0); a missing grid reads 0 (a missing Density Attribute
grid: 1), as in Cycles. The engine's absorption and scattering are homogeneous: a grid-driven density is
traced at its mean over the grid's active box (warning). Emission driven by a grid is exact per voxel (the
medium's ``emission_grid``); a Temperature Attribute T(x) keeps each voxel's radiance I(T(x)) (the (1 - b)
term, 1e-6 sigma_SB / pi ~ 1.8e-14 W/m^2/sr, dropped) with the colour of the radiance-weighted mean
temperature (warning). One emission field per medium (the first; warning). Coefficients of object-space
volumes (``render.space`` OBJECT, the default) are divided by |L (1, 1, 1) / sqrt 3|, L the object's
linear transform (Cycles' object_volume_density). Uniform emission fills the box of the voxels; Cycles'
fills its bounding mesh, thicker by ~1 voxel (5.3) or ~7 (4.5) in a test.
"""

import bpy
import numpy as np

from ...engine import Primitive, TriangleMesh
from ...engine import translate as translate_to
from ...engine.media.voxels import VoxelGrid
from ..settings import to_metres
from .meshes import slot_material
from .nodes import Notes, linked_to_output
from .surfaces import surface_around
from .volumes import convert_volume, engine_medium

MAX_VOXELS = 1 << 25
"""Largest dense grid read (cells of the active-voxel box): 32 Mi cells, 256 MiB as float64."""

_SCALAR_TYPES = {"float", "double"}
_AXIS_TOLERANCE = 1e-9  # off-diagonal terms below this fraction of the diagonal count as axis-aligned


def bundled_openvdb():
    """Blender's bundled ``openvdb`` module, or None when it cannot be imported."""
    expose = getattr(bpy.utils, "expose_bundled_modules", None)
    if expose is not None:
        expose()
    try:
        import openvdb
    except ImportError:
        return None
    return openvdb


def density_scale(volume, matrix_world):
    """Cycles' ``object_volume_density`` of a Volume datablock placed by ``matrix_world`` (BU).

    With ``render.space`` OBJECT (the default) a volume's coefficients are per object unit: Cycles
    divides them by |L (1, 1, 1) / sqrt 3| (L the linear part of the world matrix; the scale k for a
    uniform scale k). WORLD: 1.
    """
    if volume.render.space != "OBJECT":
        return 1.0
    linear = np.array(matrix_world, dtype=np.float64).reshape(4, 4)[:3, :3]
    return 1.0 / float(np.linalg.norm(linear @ np.full(3, 3.0**-0.5)))


def _index_matrix(transform):
    """4x4 affine index -> world matrix of a linear OpenVDB transform."""
    origin = np.array(transform.indexToWorld((0, 0, 0)), dtype=np.float64)
    matrix = np.eye(4)
    for axis in range(3):
        unit = [0, 0, 0]
        unit[axis] = 1
        matrix[:3, axis] = np.array(transform.indexToWorld(tuple(unit))) - origin
    matrix[:3, 3] = origin
    return matrix


def _placed(values, lo, hi, matrix):
    """The VoxelGrid of ``values`` (index box lo..hi) placed by the index -> metres ``matrix``; None if
    its axes are not the world's (or it is flattened)."""
    linear = matrix[:3, :3]
    diagonal = np.diag(linear)
    off_axis = np.abs(linear - np.diag(diagonal)) > _AXIS_TOLERANCE * np.abs(diagonal).max()
    if np.any(diagonal == 0) or np.any(off_axis):
        return None
    a = matrix @ np.append(np.asarray(lo, dtype=np.float64) - 0.5, 1.0)
    b = matrix @ np.append(np.asarray(hi, dtype=np.float64) + 0.5, 1.0)
    mirrored = tuple(np.flatnonzero(diagonal < 0))
    if mirrored:
        values = np.flip(values, axis=mirrored)
    return VoxelGrid(values, np.minimum(a, b)[:3], np.maximum(a, b)[:3])


class FileGrids:
    """The scalar grids of one instance of a file-backed Volume object, read on demand.

    ``transform``: the instance's local BU -> world metres :class:`~etendue.engine.Transform`.
    ``used``: the grids read so far, by name (they bound the object's medium: :meth:`box`).
    """

    def __init__(self, vdb, path, transform, owner, warn):
        self.vdb, self.path, self.transform, self.owner, self.warn = vdb, path, transform, owner, warn
        self.types = {grid.name: grid.valueTypeName for grid in vdb.readAllGridMetadata(path)}
        self.used = {}
        self._read = {}

    @classmethod
    def of(cls, obj, transform, owner, warn):
        """The grids of an evaluated Volume object, or None (warned) when they cannot be read."""
        volume = obj.data
        if obj.original.type != "VOLUME" or not volume.filepath:
            warn(f"{owner}: generated volumes (Mesh to Volume, geometry nodes) are not supported: skipped")
            return None
        if len(obj.original.modifiers):
            warn(f"{owner}: volume modifiers are not applied: the grids of its file are traced")
        vdb = bundled_openvdb()
        if vdb is None:
            warn(f"{owner}: the openvdb module bundled with Blender cannot be imported: volume skipped")
            return None
        path = bpy.path.abspath(volume.grids.frame_filepath or volume.filepath, library=volume.original.library)
        try:
            return cls(vdb, path, transform, owner, warn)
        except OSError as error:
            warn(f"{owner}: cannot read '{path}' ({error}): volume skipped")
            return None

    def grid(self, name, quiet=False):
        """The :class:`VoxelGrid` of the scalar grid ``name``; None (a missing attribute, which Cycles
        reads as 0) if the file has none, with a warning unless ``quiet``, or if it cannot be placed."""
        if name not in self._read:
            self._read[name] = self._load(name, quiet)
            if self._read[name] is not None:
                self.used[name] = self._read[name]
        return self._read[name]

    def _load(self, name, quiet):
        kind = self.types.get(name)
        if kind not in _SCALAR_TYPES:
            if not quiet:
                held = "no such grid" if kind is None else f"a {kind} grid"
                self.warn(f"{self.owner}: grid '{name}' cannot be read ({held}; scalar grids only): it reads 0")
            return None
        grid = self.vdb.read(self.path, name)
        lo, hi = (np.array(corner) for corner in grid.evalActiveVoxelBoundingBox())
        problem = None
        if np.any(hi < lo):
            problem = "it has no active voxel"
        elif not grid.transform.isLinear:
            problem = "its transform is not affine (frustum)"
        elif np.prod(hi - lo + 1, dtype=np.float64) > MAX_VOXELS:
            problem = f"its active box holds more than {MAX_VOXELS} voxels"
        if problem is not None:
            self.warn(f"{self.owner}: grid '{name}' skipped: {problem}")
            return None
        values = np.zeros(hi - lo + 1, dtype=np.float64)
        grid.copyToArray(values, ijk=tuple(int(i) for i in lo))
        broken = int(np.count_nonzero(~np.isfinite(values)))
        if broken:
            self.warn(f"{self.owner}: grid '{name}' has {broken} NaN or infinite voxel(s): read as 0")
        values = np.maximum(np.nan_to_num(values, nan=0.0, posinf=0.0, neginf=0.0), 0.0)
        placed = _placed(values, lo, hi, self.transform.matrix @ _index_matrix(grid.transform))
        if placed is None:
            self.warn(f"{self.owner}: grid '{name}' is not aligned with the world axes (rotated or flattened; "
                      "a voxel grid is axis-aligned): skipped")
        return placed

    def box(self):
        """(lower, upper) world corners (m) of the union of the grids read, or None if none was."""
        if not self.used:
            return None
        grids = list(self.used.values())
        return (np.min([g.lower for g in grids], axis=0), np.max([g.upper for g in grids], axis=0))


def convert_volume_object(obj, matrix_world, metres_per_unit, name, warn):
    """The box primitive holding the medium of a file-backed Volume object instance, or None.

    The medium is its material's Volume output reading the object's grids (:class:`FileGrids`), its
    coefficients per BU times Cycles' object-space density factor, divided by ``metres_per_unit``. The
    box is the union of the voxel boxes of the grids it reads: Cycles bounds a volume object by the
    grids its shader reads, and renders nothing when it reads none. The material's Surface applies to
    the box as to a mesh (Cycles shades its generated bounding mesh with it).
    """
    owner = f"volume '{name}'"
    material = slot_material(obj, 0)
    node = None if material is None else linked_to_output(material, "ShaderNodeOutputMaterial", "Volume")
    if node is None:
        warn(f"{owner}: no material with a Volume shader: skipped")
        return None
    fields = FileGrids.of(obj, to_metres(matrix_world, metres_per_unit), owner, warn)
    if fields is None:
        return None
    notes = Notes(f"material '{material.name}' of {owner}", warn)
    volume = convert_volume(node, notes, fields)
    box = fields.box()
    if box is None:
        notes("its volume shader reads no grid of the volume (Cycles then renders nothing): skipped")
        notes.flush()
        return None
    medium = engine_medium(volume, density_scale(obj.data, matrix_world) / metres_per_unit, notes)
    lower, upper = box
    return Primitive(TriangleMesh.box(upper - lower), surface_around(material, medium, notes),
                     translate_to(*(0.5 * (lower + upper))), None, name)
