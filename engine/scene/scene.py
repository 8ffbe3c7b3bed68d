"""The scene: primitives (shape + material + transform), instances (one mesh + material at a stack of
matrices), non-surface lights and a uniform background.

:meth:`Scene.compile` turns the description into a :class:`CompiledScene` for one wavelength band:
material properties become bin-average arrays, emitters become light-sampling candidates, and the
scene decides whether it is spectrally flat (every spectral function constant), in which case the
tracer carries one bin instead of ``band.bins`` and copies the result into every bin at the end.
The compiler also compiles each fluorescent medium's excitation band (a scene of its own, without
fluorescence). Lengths in m; spectra per nm (radiance W/m^2/sr/nm, intensity W/sr/nm, irradiance W/m^2/nm).
"""

from dataclasses import dataclass, field

import numpy as np

from ..geometry.mesh import TriangleMesh
from ..geometry.shapes import Disk, Rectangle, Sphere
from ..geometry.transform import Transform, affine_matrices
from ..geometry.visibility import RayKind, visibility_flags
from ..lights.base import Light
from ..lights.surface import SurfaceEmitter
from ..media.fluorescence import CompiledFluorescence
from ..media.medium import Medium
from ..spectral.spectrum import Binning, as_spectrum
from .compiled import CompiledScene
from .materials import Material

_SHAPES = (Sphere, Disk, Rectangle, TriangleMesh)


@dataclass(slots=True)
class Primitive:
    """A shape placed in the world with a material.

    ``target``: whether light sampling aims at this primitive (None: yes if it emits). ``visibility``:
    the kinds of ray that see it (:class:`~etendue.engine.geometry.visibility.RayKind` flags, Cycles'
    ray visibility; default all). Slotted: an instance of a shared mesh costs six references and its
    :class:`Transform`.
    """

    shape: object
    material: Material
    transform: Transform = field(default_factory=Transform)
    target: bool = None
    name: str = ""
    visibility: RayKind = RayKind.ALL

    def __post_init__(self):
        if not isinstance(self.shape, _SHAPES):
            raise ValueError(f"shape must be one of {[s.__name__ for s in _SHAPES]}, got {self.shape!r}")
        if not isinstance(self.material, Material):
            raise ValueError(f"material must be a Material, got {self.material!r}")
        if not isinstance(self.transform, Transform):
            raise ValueError("transform must be a Transform")
        if self.target is None:
            self.target = self.material.emission is not None
        self.visibility = visibility_flags(self.visibility)

    def world_bounding_sphere(self):
        centre, radius = self.shape.bounding_sphere
        return self.transform.point(centre), radius * self.transform.max_scale


class Instances:
    """One triangle mesh placed many times with one material: a stack of local -> world matrices.

    The instancing of a Blender scene (collection instances, geometry-nodes scatters) without a
    :class:`Primitive` and a :class:`Transform` per placement: ``matrices`` (k, 4, 4) float64, read-only,
    is all a placement costs here, and the compiled scene reads its rows straight into its stacked tables.
    Each placement is a primitive of the compiled scene all the same (hits, light sampling, names):
    :meth:`placement` gives it as one. ``target``, ``name`` and ``visibility`` as :class:`Primitive`'s,
    for every placement.
    """

    __slots__ = ("shape", "material", "matrices", "target", "name", "visibility")

    def __init__(self, shape, material, transforms, target=None, name="", visibility=RayKind.ALL):
        if not isinstance(shape, TriangleMesh):
            raise ValueError(f"instances place a TriangleMesh, got {shape!r}")
        if not isinstance(material, Material):
            raise ValueError(f"material must be a Material, got {material!r}")
        if not isinstance(transforms, np.ndarray):
            transforms = [t.matrix if isinstance(t, Transform) else t for t in transforms] or np.zeros((0, 4, 4))
        matrices = np.array(transforms, dtype=np.float64)  # a copy of the caller's, read-only
        if matrices.ndim != 3:
            raise ValueError(f"transforms must be a (k, 4, 4) stack of matrices, got shape {matrices.shape}")
        affine_matrices(matrices, "transforms")
        matrices.flags.writeable = False
        self.shape, self.material, self.matrices, self.name = shape, material, matrices, name
        self.target = material.emission is not None if target is None else target
        self.visibility = visibility_flags(visibility)

    def __len__(self):
        return len(self.matrices)

    def placement(self, k):
        """Placement ``k`` as a :class:`Primitive` of its own (built on demand, e.g. as a light target)."""
        return Primitive(self.shape, self.material, Transform(self.matrices[k]), self.target, self.name,
                         self.visibility)


def sphere_light(intensity, radius, transform=None, name="", target=True):
    """A spherical point emitter: a Lambertian sphere of radius ``radius`` (m) radiating ``intensity``.

    A uniform Lambertian sphere of radiance L has intensity pi R^2 L in every direction, so
    L = I / (pi R^2) (W/m^2/sr/nm, ``intensity`` in W/sr/nm). Returns the primitive to add to a scene.
    """
    sphere = Sphere(radius)
    radiance = as_spectrum(intensity, "intensity").scaled(1.0 / (np.pi * sphere.radius**2))
    return Primitive(sphere, Material(emission=radiance), transform if transform is not None else Transform(),
                     target, name)


class Scene:
    """Primitives, groups of instances of one mesh (:meth:`add_instances`), point/spot/distant lights, a
    uniform background radiance and a world medium.

    ``medium``: the :class:`~etendue.engine.media.medium.Medium` filling space outside every closed boundary
    (None: clear). ``background_visibility``: the kinds of ray that see the background
    (:class:`~etendue.engine.geometry.visibility.RayKind` flags; default all).
    """

    def __init__(self, primitives=(), lights=(), background=None, medium=None, background_visibility=RayKind.ALL):
        self.primitives = []
        self.instances = []
        self.lights = []
        self.background = None if background is None else as_spectrum(background, "background")
        self.background_visibility = visibility_flags(background_visibility, "background_visibility")
        if medium is not None and not isinstance(medium, Medium):
            raise ValueError(f"medium must be a Medium, got {medium!r}")
        self.medium = medium
        for p in primitives:
            self.add_primitive(p)
        for light in lights:
            self.add_light(light)

    def add(self, shape, material, transform=None, target=None, name="", visibility=RayKind.ALL):
        """Add ``shape`` with ``material`` at ``transform`` (local -> world), seen by rays of
        ``visibility``; returns the primitive."""
        primitive = Primitive(shape, material, transform if transform is not None else Transform(), target, name,
                              visibility)
        self.primitives.append(primitive)
        return primitive

    def add_instances(self, mesh, material, transforms, target=None, name="", visibility=RayKind.ALL):
        """Place ``mesh`` with ``material`` at each of ``transforms`` (a (k, 4, 4) array of local -> world
        matrices, or Transforms), seen by rays of ``visibility``; returns the :class:`Instances`. Their
        primitives come after every :meth:`add`-ed one in the compiled scene, group by group."""
        instances = Instances(mesh, material, transforms, target, name, visibility)
        self.instances.append(instances)
        return instances

    def surfaces(self):
        """Every primitive, then every group of :class:`Instances` (each with a shape and a material)."""
        return self.primitives + self.instances

    def add_primitive(self, primitive):
        if not isinstance(primitive, Primitive):
            raise ValueError("primitives must be Primitive instances")
        self.primitives.append(primitive)

    def add_light(self, light):
        if not isinstance(light, Light) or isinstance(light, SurfaceEmitter):
            raise ValueError(f"lights must be PointLight or DistantLight (emitting surfaces are primitives), "
                             f"got {light!r}")
        self.lights.append(light)

    def spectral_functions(self):
        """Every spectral function the scene uses (to decide whether it is spectrally flat)."""
        for p in self.surfaces():
            if p.material.emission is not None:
                yield p.material.emission
            if p.material.bsdf is not None:
                yield from p.material.bsdf.spectra()
        for medium in self.media():
            yield from medium.spectra()
        for light in self.lights:
            yield from light.spectra()
        if self.background is not None:
            yield self.background

    def media(self):
        """Every distinct medium of the scene, the world's first."""
        found = [] if self.medium is None else [self.medium]
        for p in self.surfaces():
            for medium in (p.material.interior, p.material.exterior):
                if medium is not None and not any(medium is f for f in found):
                    found.append(medium)
        return found

    @property
    def is_flat(self):
        """Every spectral function constant and no texture (a texture's colours vary)."""
        return all(f.is_constant for f in self.spectral_functions()) and not any(
            p.material.textures for p in self.surfaces())

    @property
    def has_emitters(self):
        return bool(self.lights) or self.background is not None or any(
            p.material.emission is not None for p in self.surfaces()
        ) or any(medium.emission is not None for medium in self.media())

    def compile(self, band, emission_weight=None, fluorescence=True):
        """Compile for ``band``.

        ``emission_weight`` W(lambda) (e.g. an observer's response x photons per joule) multiplies
        every emitter's spectrum before bin averaging, so bins hold averages of L W, not products of
        averages. A scene whose spectra (and W) are all constant is traced with a single bin.
        ``fluorescence``: trace fluorescent media's re-emission (off in the scenes compiled for their
        excitation bands: no cascades).
        """
        flat = self.is_flat and (emission_weight is None or emission_weight.is_constant)
        glowing = self._compile_fluorescence(Binning(band, flat), emission_weight) if fluorescence else {}
        return CompiledScene(self, band, flat, emission_weight, glowing)

    def _compile_fluorescence(self, bins_of, emission_weight):
        """Per fluorescent medium (by its compiled id, 1 + its index in :meth:`media`) its
        :class:`CompiledFluorescence`: the scene compiled for its excitation band and its bin factors."""
        return {1 + i: CompiledFluorescence.bind(medium.fluorescence,
                                                 self.compile(medium.fluorescence.excitation_band, fluorescence=False),
                                                 bins_of, emission_weight)
                for i, medium in enumerate(self.media()) if medium.fluorescence is not None}
