"""A scene compiled for one wavelength band: the tables the integrator reads (bin-average material
properties, light-sampling candidates, media) and ray intersection with float64 hits and spawn offsets.

Lengths in m; every spectral table holds bin averages per nm (radiance W/m^2/sr/nm, intensity W/sr/nm,
irradiance W/m^2/nm) times the observer's emission weight. The scene compiler
(:meth:`~etendue.engine.scene.scene.Scene.compile`) builds it, fluorescent media's excitation scenes included.
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..geometry.aggregate import Aggregate
from ..geometry.mesh import TriangleMesh
from ..geometry.visibility import EVERY, RayKind, light_word, primitive_word
from ..lights.base import DistantCones, DistantDeltas, PointDeltas
from ..lights.sampler import LightSampler
from ..lights.surface import SurfaceEmitter
from ..media.medium import MediaTables
from ..media.phase import PhaseModel
from ..spectral.spectrum import Binning, ProductSpectrum
from ..surfaces.mix import Mix
from ..textures.table import TextureTable
from .effects import Contents, analyse
from .materials import SCATTER, SMOOTH_DIELECTRIC, spread_profile


@dataclass
class Hits:
    """Closest hits of a ray batch: ``prim`` is -1 for rays that escaped.

    ``t`` (m; t_max where none), ``part`` (m) the triangle of a mesh, ``point`` (3, m) world, ``normal``
    (3, m) unit world geometric normal (outward for spheres, +Z for planar shapes, right-hand rule for
    triangles), ``offset`` (m,) the spawn offset (m) of rays leaving the hit point (0 where none).
    """

    t: np.ndarray
    prim: np.ndarray
    part: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    offset: np.ndarray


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
        self.spread = np.full(nm, np.pi)  # the emission's spread (rad, full angle; pi: Lambertian)
        self.kind = np.zeros(nm, dtype=np.int64)
        self.reflectance = np.ones((nm, self.bins))
        self.eta = np.ones(nm)  # smooth interfaces' relative index n_back / n_front (1 for other kinds)
        self.models = [None] * nm  # bound BSDF models (every kind but the absorber)
        for k, mat in enumerate(materials):
            if mat.emission is not None:
                self.emission[k] = self._emission_bins(mat.emission)
            self.two_sided[k] = mat.two_sided
            self.spread[k] = mat.spread
            if mat.bsdf is not None:
                self.models[k] = mat.bsdf.bind(self._bins)
                # A texture gives a Mix's one base-coloured component its colour: the fast path's
                # reflectance (the components' weighted sum) would not follow it.
                mixed = isinstance(mat.bsdf, Mix) and mat.texture("base_color") is not None
                fast = None if mixed else self.models[k].fast_path()
                self.kind[k] = SCATTER if fast is None else fast[0]
                if fast is not None:  # the fast paths read the reflectance from the table
                    self.reflectance[k] = fast[1]
                if self.kind[k] == SMOOTH_DIELECTRIC:
                    self.eta[k] = self.models[k].eta
        self._compile_media(scene, materials)
        self.fluorescence = dict(fluorescence or {})
        self.dispersive = np.array([model is not None and model.dispersive for model in self.models])
        self.emits = self.emission.max(axis=1) > 0
        # (bins, materials) copies: columns gathered per ray give (bins, m) structure-of-arrays.
        self.reflectance_T = np.ascontiguousarray(self.reflectance.T)
        self.background = None if scene.background is None else self._emission_bins(scene.background)
        self.background_visibility = light_word(scene.background_visibility)
        self._scene_lights = list(scene.lights)
        self.lights = self._light_sampler()
        # Visibility words (see geometry.visibility): per primitive, and per sun cone and delta light in
        # the sampler's order (each kind in the order of the scene's lights).
        entry_words = [primitive_word(p.visibility, self.emits[entry_material[i]])
                       for i, p in enumerate(self.primitives.entries)]
        self.visibility = np.repeat(np.array(entry_words, dtype=np.int64).reshape(-1), self.primitives.counts)
        bound = [(type(light.bind(self._emission_bins)), light_word(getattr(light, "visibility", RayKind.ALL)))
                 for light in self._scene_lights]
        self.sun_visibility, self.delta_visibility = (
            np.array([word for kind, word in bound if kind in kinds], dtype=np.int64)
            for kinds in ((DistantCones,), (PointDeltas,)))
        self.delta_visibility = np.concatenate(
            [self.delta_visibility, np.array([word for kind, word in bound if kind is DistantDeltas], dtype=np.int64)])
        # The closest-hit structure over every primitive (key None, built now: its Embree scenes in the
        # compiling thread) and over subsets (medium boundaries).
        self._aggregates = {}
        singles = scene.primitives
        self._aggregates[None] = Aggregate([(i, p.shape, p.transform) for i, p in enumerate(singles)],
                                           len(self.primitives),
                                           [(group.shape, group.matrices) for group in scene.instances],
                                           self.visibility)
        # Textured inputs (an empty, false table without textures): looked up per hit.
        self.textures = TextureTable(materials, self.primitives, self._aggregates[None], self._bins, len(self.models))
        self.contents = self.describe()
        self.effects = analyse(self.contents)
        # The largest world bounding radius: the accelerator's stacked one over the mesh placements.
        scales = [p.world_bounding_sphere()[1] for p in singles if not isinstance(p.shape, TriangleMesh)]
        scales += [self._aggregates[None].accelerator.largest_radius] if len(self._aggregates[None].mesh_prims) else []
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
        self.spread = np.concatenate([self.spread, np.full(count, np.pi)])
        self.kind = np.concatenate([self.kind, np.full(count, SCATTER)])
        self.eta = np.concatenate([self.eta, np.ones(count)])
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

    def aggregate(self, among=None):
        """The :class:`~etendue.engine.geometry.aggregate.Aggregate` of the primitives ``among`` (indices;
        None: all), built once per subset."""
        key = None if among is None else tuple(int(i) for i in among)
        if key not in self._aggregates:
            self._aggregates[key] = Aggregate(
                [(i, self.primitives[i].shape, self.primitives[i].transform) for i in key], len(self.primitives))
        return self._aggregates[key]

    def intersect(self, origins, directions, t_max=None, among=None, mask=EVERY):
        """Closest hits of world rays (origins and unit directions (3, m)) with t < t_max (default inf),
        among the primitives ``among`` (indices; default all) that rays of visibility ``mask`` (one, or
        (m,)) see: see :class:`~etendue.engine.geometry.aggregate.Aggregate`."""
        m = origins.shape[1]
        t_limit = np.full(m, np.inf) if t_max is None else np.asarray(t_max, dtype=np.float64)
        return Hits(*self.aggregate(among).intersect(origins, directions, np.broadcast_to(t_limit, (m,)), mask))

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

    @cached_property
    def emission_tables(self):
        """Emission and environment as kernel tables: per primitive its material, per material whether it
        emits, is two-sided and its radiance (materials, bins); the background (bins) (zeros if none),
        the suns' cones (axes (n, 3), sin^2(a/2) (n,)) and radiances (n, bins); the visibility words
        of the sun cones (n,), of the delta lights (deltas,) and of the background (1,); the emission
        textures (:meth:`~etendue.engine.textures.table.TextureTable.emission_tables`); per material
        its spread's (tan h, normalisation) (:func:`~etendue.engine.scene.materials.spread_profile`)."""
        suns, bins = self.lights.suns, self.bins
        background = np.zeros(bins) if self.background is None else self.background

        def table(values, shape=None, dtype=np.float64):
            values = np.asarray(values, dtype=dtype)
            return np.ascontiguousarray(values if shape is None else values.reshape(shape))

        return (table(self.material_index, dtype=np.int64), table(self.emits, dtype=np.bool_),
                table(self.two_sided, dtype=np.bool_), table(self.emission), table(background),
                table(suns.axes, (-1, 3)), table(suns.sin2_half, (-1,)), table(suns.radiance, (-1, bins)),
                table(self.sun_visibility, dtype=np.int64), table(self.delta_visibility, dtype=np.int64),
                table([self.background_visibility], dtype=np.int64), self.textures.emission_tables(),
                table([spread_profile(s) for s in self.spread], (-1, 2)))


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

