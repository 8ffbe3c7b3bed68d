"""Étendue's tracer: spectral Monte-Carlo radiometry on numpy and Embree, with no Blender imports.

Units are SI throughout (m, W, sr, nm, rad). The usual entry point is :func:`observe`::

    from etendue import engine as et
    scene = et.Scene()
    scene.add(et.Sphere(0.1), et.emitter(1.0), et.translate(0, 0, -2))
    fibre = et.Fibre(radius=1e-3, acceptance_angle=0.0873)
    reading = et.observe(scene, fibre, samples=100_000)
    print(reading.power_W, "+/-", reading.power_error_W)
"""

from .geometry.mesh import DegenerateMeshError, TriangleMesh
from .geometry.shapes import Disk, Rectangle, Sphere
from .geometry.transform import (
    Transform,
    look_at,
    rotate_x,
    rotate_y,
    rotate_z,
    scale,
    translate,
)
from .geometry.visibility import RayKind
from .lights.base import Light
from .lights.distant import DistantLight
from .lights.point import PointLight, SpotProfile
from .media.fluorescence import Fluorescence
from .media.medium import Medium
from .media.phase import HenyeyGreenstein
from .media.voxels import VoxelGrid
from .observers.apertures import CCDArray, Fibre, Pixel
from .observers.base import Observer, RayBatch
from .observers.cameras import PinholeCamera, SightLine
from .run.readings import Reading
from .run.session import DEFAULT_BAND, CancelToken, Progress, Session, observe
from .scene.materials import (
    Lambertian,
    Material,
    Mirror,
    absorber,
    emitter,
    lambertian,
    mirror,
)
from .scene.scene import Instances, Primitive, Scene, sphere_light
from .spectral.spectrum import (
    Band,
    BlackbodySpectrum,
    ConstantSpectrum,
    ProductSpectrum,
    SpectralFunction,
    SumSpectrum,
    TabulatedSpectrum,
)
from .surfaces.base import BSDF, BoundModel, Lobe
from .surfaces.conductor import Conductor
from .surfaces.dielectric import Dielectric
from .surfaces.diffuse import OrenNayar, ThinLambertian
from .surfaces.mix import Mix
from .surfaces.principled import Principled
from .surfaces.transparent import Transparent
from .textures.image import ImageTexture

__all__ = [
    "BSDF", "BoundModel", "Band", "BlackbodySpectrum", "CCDArray", "CancelToken", "Conductor", "ConstantSpectrum",
    "DEFAULT_BAND", "DegenerateMeshError", "Dielectric", "Disk", "DistantLight", "Fibre", "Fluorescence",
    "HenyeyGreenstein", "ImageTexture", "Instances", "Lambertian", "Light", "Lobe", "Medium", "ProductSpectrum", "SumSpectrum", "VoxelGrid",
    "Material", "Mirror", "Mix", "Observer", "OrenNayar", "Principled",
    "PinholeCamera", "Pixel", "PointLight", "Primitive", "Progress", "RayBatch", "RayKind", "Reading", "Rectangle",
    "Scene",
    "Session", "SightLine", "SpectralFunction", "Sphere", "SpotProfile", "TabulatedSpectrum", "ThinLambertian",
    "Transform", "Transparent",
    "TriangleMesh", "absorber", "emitter", "lambertian", "look_at", "mirror", "observe", "rotate_x",
    "rotate_y", "rotate_z", "scale", "sphere_light", "translate",
]
