"""A scene compiled for one wavelength band: the tables the integrator reads (bin-average material
properties, light-sampling candidates, media) and ray intersection with float64 hits and spawn offsets.

Lengths in m; every spectral table holds bin averages per nm (radiance W/m^2/sr/nm, intensity W/sr/nm,
irradiance W/m^2/nm) times the observer's emission weight. The scene compiler
(:meth:`~etendue.engine.scene.scene.Scene.compile`) builds it, fluorescent media's excitation scenes included.
"""

from dataclasses import dataclass

import numpy as np

from ..geometry.accelerator import Accelerator
from ..geometry.mesh import TriangleMesh
from ..geometry.shapes import Sphere
from ..lights.sampler import LightSampler
from ..lights.surface import SurfaceEmitter
from ..media.medium import MediaTables
from ..media.phase import PhaseModel
from ..sampling.warps import in_cone
from ..spectral.spectrum import Binning, ProductSpectrum
from .effects import Contents, analyse
from .materials import SCATTER


@dataclass
class Hits:
    """Closest hits of a ray batch: ``prim`` is -1 for rays that escaped.

    ``t`` (m), ``part`` (m) the triangle of a mesh, ``point`` (3, m) world, ``normal`` (3, m) unit world
    geometric normal (outward for spheres, +Z for planar shapes, right-hand rule for triangles).
    Spawn offsets are computed only for rays that continue (:meth:`CompiledScene.spawn_offset`).
    """

    t: np.ndarray
    prim: np.ndarray
    part: np.ndarray
    point: np.ndarray
    normal: np.ndarray


class CompiledScene:
    """A scene ready to trace for one band: intersection, material tables and the light sampler.

    ``bins`` is the number of spectral values carried per ray: 1 for a flat scene, else band.bins.
    Built by :meth:`Scene.compile <etendue.engine.scene.scene.Scene.compile>`, which also compiles
    ``fluorescence``: {medium id: :class:`~etendue.engine.media.fluorescence.CompiledFluorescence`}
    (ids as in :attr:`media`: 1 + the medium's index in ``scene.media()``).
    """

    def __init__(self, scene, band, flat, emission_weight=None, fluorescence=None):
        self.band = band
        self.emission_weight = emission_weight
        self.flat = bool(flat)
        self.bins = 1 if self.flat else band.bins
        self._bins = Binning(band, self.flat)
        self.primitives = _Primitives(scene.primitives, scene.instances)
        materials = []
        entry_material = np.zeros(len(self.primitives.entries), dtype=np.int64)
        for i, p in enumerate(self.primitives.entries):
            if p.material not in materials:
                materials.append(p.material)
            entry_material[i] = materials.index(p.material)
        self.material_index = np.repeat(entry_material, self.primitives.counts)
        nm = max(len(materials), 1)
        self.emission = np.zeros((nm, self.bins))
        self.two_sided = np.zeros(nm, dtype=bool)
        self.kind = np.zeros(nm, dtype=np.int64)
        self.reflectance = np.ones((nm, self.bins))
        self.models = [None] * nm  # bound BSDF models (every kind but the absorber)
        for k, mat in enumerate(materials):
            if mat.emission is not None:
                self.emission[k] = self._emission_bins(mat.emission)
            self.two_sided[k] = mat.two_sided
            if mat.bsdf is not None:
                self.models[k] = mat.bsdf.bind(self._bins)
                fast = self.models[k].fast_path()
                self.kind[k] = SCATTER if fast is None else fast[0]
                if fast is not None:  # the fast paths read the reflectance from the table
                    self.reflectance[k] = fast[1]
        self._compile_media(scene, materials)
        self.fluorescence = dict(fluorescence or {})
        self.dispersive = np.array([model is not None and model.dispersive for model in self.models])
        self.emits = self.emission.max(axis=1) > 0
        # (bins, materials) copies: columns gathered per ray give (bins, m) structure-of-arrays.
        self.emission_T = np.ascontiguousarray(self.emission.T)
        self.reflectance_T = np.ascontiguousarray(self.reflectance.T)
        self.prim_emits = self.emits[self.material_index] if self.primitives else np.zeros(0, dtype=bool)
        self.background = None if scene.background is None else self._emission_bins(scene.background)
        self._scene_lights = list(scene.lights)
        self.lights = self._light_sampler()
        self.has_environment = self.background is not None or bool(len(self.lights.suns))
        singles = scene.primitives
        meshes = np.flatnonzero(np.fromiter((isinstance(p.shape, TriangleMesh) for p in singles), dtype=bool,
                                            count=len(singles)))
        self._meshes = Accelerator(((singles[i].shape, singles[i].transform) for i in meshes),
                                   [(group.shape, group.matrices) for group in scene.instances])
        # Each primitive's placement in self._meshes (-1: analytic), one -1 past the end for escaped rays:
        # the added meshes, then every placement of every group of instances.
        meshes = np.concatenate([meshes, np.arange(len(singles), len(self.primitives))])
        self._mesh_index = np.full(len(self.primitives) + 1, -1, dtype=np.int64)
        self._mesh_index[meshes] = np.arange(len(meshes))
        # The primitives intersected one by one (analytic shapes, meshes left off the shared frame), by index.
        self._placed = {}
        self._tracers = {}
        self.contents = self.describe()
        self.effects = analyse(self.contents)
        # The largest world bounding radius: the accelerator's stacked one over the mesh placements.
        scales = [p.world_bounding_sphere()[1] for i, p in enumerate(singles) if self._mesh_index[i] < 0]
        scales += [self._meshes.largest_radius] if len(meshes) else []
        self.scale = max(scales) if scales else 1.0

    def describe(self):
        """What this scene holds, as the effect analysis reads it (:class:`~.effects.Contents`)."""
        used = sorted(set(self.material_index.tolist())) if len(self.primitives) else []
        models = [self.models[m] for m in used if self.models[m] is not None]
        scattering = np.flatnonzero(self.media.present & self.media.scatters)
        models += [self.models[self.phase_material[i]] for i in scattering]
        return Contents(models=tuple(models), light_targets=not self.lights.empty,
                        media=bool(self.media.present.any()),
                        volume_emission=bool((self.media.emission.max(axis=1) > 0).any()),
                        fluorescence=bool(self.fluorescence), bins=self.bins)

    def _compile_media(self, scene, materials):
        """Media tables (id 0: clear), each material's interior/exterior ids and boundary flags."""
        media = scene.media()
        self.media = MediaTables.compile(media, self._bins, self._emission_bins, self.bins)

        def medium_id(medium):
            return 0 if medium is None else 1 + next(i for i, m in enumerate(media) if m is medium)

        self.world_medium = medium_id(scene.medium)
        nm = len(self.models)
        self.interior = np.zeros(nm, dtype=np.int64)
        self.exterior = np.full(nm, self.world_medium)
        self.null = np.zeros(nm, dtype=bool)
        self.boundary = np.zeros(nm, dtype=bool)
        for k, mat in enumerate(materials):
            self.interior[k] = medium_id(mat.interior)
            if mat.exterior is not None:
                self.exterior[k] = medium_id(mat.exterior)
            self.null[k] = mat.is_null
            self.boundary[k] = mat.interior is not None or mat.exterior is not None or (
                self.models[k] is not None and self.models[k].refracts)
        # One pseudo-material per medium: collisions in it are scattering vertices of its phase function.
        count = len(self.media.g)
        self.phase_material = nm + np.arange(count)
        self.models += [PhaseModel(g) for g in self.media.g]
        self.emission = np.vstack([self.emission, np.zeros((count, self.bins))])
        self.reflectance = np.vstack([self.reflectance, np.ones((count, self.bins))])
        self.two_sided = np.concatenate([self.two_sided, np.zeros(count, dtype=bool)])
        self.kind = np.concatenate([self.kind, np.full(count, SCATTER)])
        self.interior = np.concatenate([self.interior, np.zeros(count, dtype=np.int64)])
        self.exterior = np.concatenate([self.exterior, np.zeros(count, dtype=np.int64)])
        self.null = np.concatenate([self.null, np.zeros(count, dtype=bool)])
        self.boundary = np.concatenate([self.boundary, np.zeros(count, dtype=bool)])
        # Index-matched boundaries must be crossed even where their media are clear in this band.
        self.has_media = bool(self.media.present.any()) or bool(self.null[self.material_index].any())
        world = self.world_medium
        if self.media.emission[world].max() > 0 and self.media.sigma_t[world].min() <= 0 \
                and not self.media.gridded[world]:
            raise ValueError("an emitting world medium must absorb or scatter in every bin: its radiance "
                             "would be infinite")
        if self.media.fluorescent[world]:
            raise ValueError("a fluorescent world medium is not supported: give the fluorescent medium a closed "
                             "boundary")
        if self.has_media:
            # One False past the end: rays that hit nothing index it (prim -1 -> 0 in an empty scene).
            self.prim_null = np.concatenate([self.null[self.material_index], [False]])
            self._boundaries = np.flatnonzero(self.boundary[self.material_index]) if self.primitives else []

    def _emission_bins(self, spectrum):
        """Bin averages of an emitted spectrum times the emission weight."""
        if self.emission_weight is not None:
            spectrum = ProductSpectrum(spectrum, self.emission_weight)
        return self._bins(spectrum)

    def observer_lights(self, names):
        """The light sampler an observer's targeted sampling uses: every target, or those named.

        ``names`` is None (all targets) or primitive names; an unknown or non-emitting name is an error.
        """
        if names is None:
            return self.lights
        emitting = {p.name for p in self.primitives.entries if p.material.emission is not None}
        unknown = set(names) - emitting
        if unknown:
            raise ValueError(f"targets {sorted(unknown)} are not emitting primitives of the scene")
        return self._light_sampler(set(names))

    def _light_sampler(self, names=None):
        """The sampler of the targeted emitting primitives (or those ``names``) and every scene light."""
        targets = [SurfaceEmitter(p) for p in self.primitives.where(
            lambda p: p.material.emission is not None and (p.target if names is None else p.name in names))]
        return LightSampler.bind(targets + self._scene_lights, self._emission_bins, self.bins)

    def _tracer(self, among):
        """(accelerator, primitive index of each of its placements, primitives intersected one by one in
        float64) for the primitives ``among`` (None: all), built once per subset."""
        key = None if among is None else tuple(int(i) for i in among)
        if key not in self._tracers:
            chosen = np.arange(len(self.primitives)) if key is None else np.array(key, dtype=np.int64)
            meshes = chosen[self._mesh_index[chosen] >= 0]
            accelerator = self._meshes if key is None else Accelerator(
                (self.primitives[i].shape, self.primitives[i].transform) for i in meshes)
            exact = np.union1d(np.setdiff1d(chosen, meshes), meshes[accelerator.exact]).tolist()
            for i in exact:
                if i not in self._placed:
                    self._placed[i] = _placed(self.primitives[i])
            self._tracers[key] = accelerator, meshes, exact
        return self._tracers[key]

    def intersect(self, origins, directions, t_max=None, among=None):
        """Closest hits of world rays (origins and unit directions (3, m)) with t < t_max (default inf).

        ``among``: indices of the primitives to test (default all). Meshes are traced together through
        the scene-wide :class:`~etendue.engine.geometry.accelerator.Accelerator`; analytic shapes, and
        meshes too small for its shared float32 frame, one by one in float64. A tie goes to the primitive
        added first.
        """
        m = origins.shape[1]
        t_limit = np.full(m, np.inf) if t_max is None else np.asarray(t_max, dtype=np.float64)
        accelerator, mesh_prims, exact = self._tracer(among)
        t_best, index, part = accelerator.intersect(origins, directions, t_limit)
        prim = np.where(index >= 0, mesh_prims[np.maximum(index, 0)] if len(mesh_prims) else -1, -1)
        t_best = np.where(index >= 0, t_best, t_limit)
        for i in exact:
            rows, t, pt = self._placed[i].intersect(origins, directions, t_best)
            if rows.size == m:  # every ray was tested: dense updates, no gathers
                closer = (t < t_best) | ((t == t_best) & (prim > i))
                t_best = np.where(closer, t, t_best)
                prim = np.where(closer, i, prim)
                part = np.where(closer, pt, part)
                continue
            closer = (t < t_best[rows]) | ((t == t_best[rows]) & (prim[rows] > i))
            rows = rows[closer]
            t_best[rows] = t[closer]
            prim[rows] = i
            part[rows] = pt[closer]
        # Dense arithmetic beats gathers here: escaped rays get the point at t = 0 and a zero normal.
        is_hit = prim >= 0
        point = origins + np.where(is_hit, t_best, 0.0) * directions
        normal = np.zeros((3, m))
        index = self._mesh_index[prim]
        on_mesh = np.flatnonzero(index >= 0)
        if on_mesh.size:
            normal[:, on_mesh] = self._meshes.normal(index[on_mesh], part[on_mesh])
        for i in np.unique(prim[is_hit & (index < 0)]):
            rows = np.flatnonzero(prim == i)
            normal[:, rows] = self._placed[i].normal(point[:, rows], part[rows])
        return Hits(t_best, prim, part, point, normal)

    def medium_at(self, origins, directions):
        """Medium ids (m,) at ``origins``, from the first medium boundary each ray along ``directions``
        meets: its interior if met from behind, else its exterior; the world medium if none is met.
        Boundaries must be closed surfaces."""
        medium = np.full(origins.shape[1], self.world_medium)
        if len(self._boundaries):
            hits = self.intersect(origins, directions, among=self._boundaries)
            hit = np.flatnonzero(hits.prim >= 0)
            mat = self.material_index[hits.prim[hit]]
            behind = (directions[:, hit] * hits.normal[:, hit]).sum(axis=0) > 0
            medium[hit] = np.where(behind, self.interior[mat], self.exterior[mat])
        return medium

    def spawn_offset(self, hits, rows):
        """Offset lengths (m) for rays leaving the hits ``rows``: bounds on each hit point's float error.

        The shape's own bound (relative to its local size, or float32 ulps for meshes) plus 64 ulps of
        the world hit point's magnitude; no absolute epsilon.
        """
        point, prim, part = hits.point[:, rows], hits.prim[rows], hits.part[rows]
        offset = 64 * np.finfo(np.float64).eps * np.sqrt(point[0] * point[0] + point[1] * point[1]
                                                         + point[2] * point[2])
        index = self._mesh_index[prim]
        on_mesh = np.flatnonzero(index >= 0)
        if on_mesh.size:
            offset[on_mesh] += self._meshes.offset_length(index[on_mesh], point[:, on_mesh])
        for i in np.unique(prim[index < 0]):
            sel = np.flatnonzero(prim == i)
            offset[sel] += self._placed[i].offset(point[:, sel], part[sel])
        return offset

    def environment(self, directions):
        """Radiance (bins, m) arriving along ``-directions`` (3, m) from infinity: background + suns."""
        m = directions.shape[1]
        value = np.zeros((self.bins, m))
        if self.background is not None:
            value += self.background[:, None]
        suns = self.lights.suns
        for axis, sin2_half, radiance in zip(suns.axes, suns.sin2_half, suns.radiance):
            inside = in_cone(directions, axis, np.full(m, sin2_half))
            value[:, inside] += radiance[:, None]
        return value


class _Primitives:
    """The compiled scene's primitives by index: the scene's own, then each group of
    :class:`~etendue.engine.scene.scene.Instances` placement by placement. A group holds matrices, not
    primitives: its placements are built as :class:`~etendue.engine.scene.scene.Primitive` only when asked
    for (a light target, a mesh traced on its own)."""

    def __init__(self, primitives, instances):
        self.entries = list(primitives) + list(instances)
        self._singles = len(primitives)
        self._groups = list(instances)
        # Index of each group's first placement, then the total.
        self._starts = np.cumsum([len(primitives)] + [len(group) for group in instances])
        self.counts = np.array([1] * len(primitives) + [len(group) for group in instances], dtype=np.int64)

    def __len__(self):
        return int(self._starts[-1])

    def __getitem__(self, i):
        if not -len(self) <= i < len(self):
            raise IndexError(f"primitive {i} of {len(self)}")
        i = int(i) % len(self)
        if i < self._singles:
            return self.entries[i]
        group = int(np.searchsorted(self._starts, i, side="right")) - 1
        return self._groups[group].placement(i - int(self._starts[group]))

    def __iter__(self):
        return (self[i] for i in range(len(self)))

    def where(self, test):
        """The primitives, in index order, of the entries (primitives or groups) that pass ``test``."""
        for k, entry in enumerate(self.entries):
            if test(entry):
                yield from (entry,) if k < self._singles else (entry.placement(j) for j in range(len(entry)))


def _placed(primitive):
    """The primitive's shape in world space: spheres under similarity transforms stay analytic there."""
    linear = primitive.transform.linear
    gram = linear.T @ linear
    if isinstance(primitive.shape, Sphere) and np.allclose(gram, gram[0, 0] * np.eye(3), rtol=1e-12, atol=0):
        return _WorldSphere(primitive)
    return _Transformed(primitive)


class _WorldSphere:
    """A sphere whose transform is a similarity: intersected directly in world coordinates."""

    def __init__(self, primitive):
        self.centre, radius = primitive.world_bounding_sphere()
        self.centre = self.centre[:, None]
        self.sphere = Sphere(radius)

    def intersect(self, origins, directions, t_best):
        t, part = self.sphere.intersect(origins - self.centre, directions)
        return np.arange(origins.shape[1]), t, part

    def normal(self, points, part):
        return (points - self.centre) / self.sphere.radius

    def offset(self, points, part):
        return self.sphere.offset_length(points)


class _Transformed:
    """Any shape in its local frame.

    Analytic shapes only see the rays that pass within their world bounding sphere; meshes (those the
    scene-wide accelerator leaves to the float64 path) see every ray and cull by their own bounding
    sphere in :meth:`TriangleMesh.intersect`. An identity transform is skipped.
    """

    def __init__(self, primitive):
        self.shape, self.transform = primitive.shape, primitive.transform
        centre, self.radius = primitive.world_bounding_sphere()
        self.centre = centre[:, None]
        self.radius *= 1.0 + 1e-9
        self.cull = not isinstance(self.shape, TriangleMesh)

    def intersect(self, origins, directions, t_best):
        m = origins.shape[1]
        rows = np.arange(m)
        if self.cull:
            c = self.centre - origins
            along = c[0] * directions[0] + c[1] * directions[1] + c[2] * directions[2]
            miss2 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2] - along * along
            near = (miss2 <= self.radius**2) & (along + self.radius > 0) & (along - self.radius < t_best)
            rows = np.flatnonzero(near)
        o, d = (origins, directions) if rows.size == m else (origins[:, rows], directions[:, rows])
        if not self.transform.is_identity:
            o, d = self.transform.to_local_point(o), self.transform.to_local_vector(d)
        t, part = self.shape.intersect(o, d)
        return rows, t, part

    def normal(self, points, part):
        if self.transform.is_identity:
            return self.shape.normal(points, part)
        return self.transform.normal(self.shape.normal(self.transform.to_local_point(points), part))

    def offset(self, points, part):
        if self.transform.is_identity:
            return self.shape.offset_length(points)
        return self.shape.offset_length(self.transform.to_local_point(points)) * self.transform.max_scale
