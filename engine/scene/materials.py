"""Surface materials: what a surface emits and how it scatters.

A :class:`Material` is an optional surface emission (spectral radiance L(lambda) in W/m^2/sr/nm,
uniform and Lambertian, one- or two-sided) plus an optional BSDF (:mod:`~etendue.engine.surfaces`). No
BSDF means the surface absorbs everything that reaches it. Reflectances are spectral functions with
values in [0, 1] (checked against the observation band when the scene is compiled).

The compiled scene gives each material a kind: no BSDF (``ABSORBER``), a fast path of the integrator
where the bound model admits one (``LAMBERT``, ``MIRROR``, ``SMOOTH_DIELECTRIC``: see
:class:`~etendue.engine.surfaces.base.FastPath`), else its bound model (``SCATTER``). The wavefront
driver traces the kinds in ``BOUND`` through their bound models (a smooth interface may bound a
medium there).
"""

from dataclasses import dataclass

from ..media.medium import Medium
from ..spectral.spectrum import SpectralFunction, as_spectrum
from ..surfaces.base import BSDF, FastPath
from ..surfaces.conductor import Mirror
from ..surfaces.diffuse import Lambertian

# Material kinds in a compiled scene's tables.
ABSORBER, SCATTER = 0, 3
LAMBERT, MIRROR, SMOOTH_DIELECTRIC = int(FastPath.LAMBERT), int(FastPath.MIRROR), int(FastPath.SMOOTH_DIELECTRIC)
BOUND = (SCATTER, SMOOTH_DIELECTRIC)


@dataclass(frozen=True)
class Material:
    """Emission (W/m^2/sr/nm, Lambertian) and/or a BSDF; neither means a black absorber.

    One-sided emission leaves from the side the surface normal points to (outside of a sphere, +Z of a
    disk or rectangle, the right-hand-rule side of a mesh triangle).

    Media: a closed surface whose material has an ``interior`` :class:`~etendue.engine.media.medium.Medium`
    bounds that medium (the side opposite the normal); ``exterior`` is the medium outside it (default:
    the scene's world medium). With an interior and no BSDF the surface is an index-matched boundary:
    rays cross it unchanged and it is not a path vertex. A refracting BSDF (a dielectric) with no
    interior bounds clear space. Where two media touch (a liquid in a glass cell), their interface is
    one surface with both media named (``interior`` and ``exterior``) and the relative index in its
    Dielectric, not two coincident surfaces.
    """

    emission: SpectralFunction = None
    bsdf: BSDF = None
    two_sided: bool = False
    interior: Medium = None
    exterior: Medium = None

    def __post_init__(self):
        if self.emission is not None:
            object.__setattr__(self, "emission", as_spectrum(self.emission, "emission"))
        if self.bsdf is not None and not isinstance(self.bsdf, BSDF):
            raise ValueError(f"bsdf must be a BSDF, got {self.bsdf!r}")
        for name in ("interior", "exterior"):
            if getattr(self, name) is not None and not isinstance(getattr(self, name), Medium):
                raise ValueError(f"{name} must be a Medium, got {getattr(self, name)!r}")
        if self.interior is not None and self.bsdf is None and self.emission is not None:
            raise ValueError("an index-matched medium boundary (no BSDF) cannot emit: give the medium emission")

    @property
    def is_null(self):
        """An index-matched medium boundary: crossed unchanged, not a path vertex."""
        return self.interior is not None and self.bsdf is None


def absorber():
    """A black surface: emits nothing, reflects nothing."""
    return Material()


def lambertian(reflectance):
    return Material(bsdf=Lambertian(reflectance))


def mirror(reflectance=1.0):
    return Material(bsdf=Mirror(reflectance))


def emitter(radiance, two_sided=False, bsdf=None):
    """A uniform Lambertian surface emitter of spectral radiance ``radiance`` (W/m^2/sr/nm)."""
    return Material(emission=radiance, bsdf=bsdf, two_sided=two_sided)
