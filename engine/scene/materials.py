"""Surface materials: what a surface emits and how it scatters.

A :class:`Material` is an optional surface emission (spectral radiance L(lambda) in W/m^2/sr/nm,
uniform and Lambertian, or narrowed by a spread; one- or two-sided) plus an optional BSDF
(:mod:`~etendue.engine.surfaces`). No BSDF means the surface absorbs everything that reaches it.
Reflectances are spectral functions with values in [0, 1] (checked against the observation band when
the scene is compiled).

The compiled scene gives each material a kind: no BSDF (``ABSORBER``), a fast path of the integrator
where the bound model admits one (``LAMBERT``, ``MIRROR``, ``SMOOTH_DIELECTRIC``: see
:class:`~etendue.engine.surfaces.base.FastPath`), else its bound model (``SCATTER``). The wavefront
driver traces the kinds in ``BOUND`` through their bound models (a smooth interface may bound a
medium there).
"""

import math
from dataclasses import dataclass

from .. import arguments
from ..media.medium import Medium
from ..spectral.spectrum import SpectralFunction, as_spectrum
from ..surfaces.base import BSDF, FastPath
from ..surfaces.conductor import Mirror
from ..surfaces.diffuse import Lambertian
from ..surfaces.mix import Mix
from ..surfaces.principled import Principled
from ..textures.image import TEXTURED_INPUTS, ImageTexture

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

    ``textures``: {input: :class:`~etendue.engine.textures.image.ImageTexture`} replacing a BSDF input
    by the texture's value at each hit (kept as sorted (input, texture) pairs). ``"base_color"``: the
    reflectance of a :class:`~etendue.engine.surfaces.diffuse.Lambertian` or the base colour of a
    :class:`~etendue.engine.surfaces.principled.Principled` of metallic 0, or of the one such component
    of a :class:`~etendue.engine.surfaces.mix.Mix` that has no other Lambertian or Principled (the
    texture's colour through :mod:`~etendue.engine.textures.spectra`; the BSDF's own value is not used);
    ``"emission_color"``
    and ``"emission_strength"``: the emitted radiance is ``emission`` times the colour texture's
    spectrum (unbounded) and the strength texture's luminance at each hit (products of bin averages);
    ``"mix_factor"``: the factor t of a :class:`~etendue.engine.surfaces.mix.Mix` BSDF whose weights vary
    (``slopes``), the texture's luminance at each hit clipped to [0, 1] (an alpha or a mask: an image of
    equal channels gives its value); ``"roughness"``: the roughness of every Principled BSDF of the
    material (alone or a Mix's component), the texture's luminance at each hit, clipped to [0, 1] and
    traced at the nearest of 33 levels j / 32 (each level's model bound on first use). Textured
    surfaces must be triangle meshes holding the texture's corner coordinates.

    ``spread`` (rad, in (0, pi]): the full angle of the emission's cone, Blender's area-light Spread in
    Cycles' soft-box model: the radiance leaving at angle theta from the normal is ``emission`` times
    f(theta) = max(tan h - tan theta, 0) / (tan h - h), h = spread / 2 (:func:`spread_profile`), which
    keeps the emitted power that of a Lambertian emitter of radiance ``emission`` (int f cos dw = pi over
    the hemisphere); pi: Lambertian (f = 1).
    """

    emission: SpectralFunction = None
    bsdf: BSDF = None
    two_sided: bool = False
    interior: Medium = None
    exterior: Medium = None
    textures: tuple = ()
    spread: float = math.pi

    def __post_init__(self):
        object.__setattr__(self, "textures", _textures(self.textures, self.bsdf, self.emission))
        spread = arguments.real("spread", self.spread, "rad")
        if not 0.0 < spread <= math.pi:
            raise ValueError(f"spread must be in (0, pi] rad (the emission cone's full angle), got {self.spread!r}")
        object.__setattr__(self, "spread", spread)
        if self.emission is not None:
            object.__setattr__(self, "emission", as_spectrum(self.emission, "emission"))
        if self.bsdf is not None and not isinstance(self.bsdf, BSDF):
            raise ValueError(f"bsdf must be a BSDF, got {self.bsdf!r}")
        for name in ("interior", "exterior"):
            if getattr(self, name) is not None and not isinstance(getattr(self, name), Medium):
                raise ValueError(f"{name} must be a Medium, got {getattr(self, name)!r}")
        if self.interior is not None and self.bsdf is None and self.emission is not None:
            raise ValueError("an index-matched medium boundary (no BSDF) cannot emit: give the medium emission")

    def texture(self, name):
        """The texture of input ``name``, or None."""
        return dict(self.textures).get(name)

    @property
    def is_null(self):
        """An index-matched medium boundary: crossed unchanged, not a path vertex."""
        return self.interior is not None and self.bsdf is None


def _components(bsdf):
    """A Mix's components, or the BSDF alone (the BSDFs a texture of the material can reach)."""
    return bsdf.components if isinstance(bsdf, Mix) else (bsdf,)


def _textures(textures, bsdf, emission):
    """``textures`` ({input: ImageTexture} or (input, texture) pairs) as sorted pairs, checked."""
    pairs = sorted(dict(textures).items())
    for name, texture in pairs:
        if name not in TEXTURED_INPUTS:
            raise ValueError(f"textures: {name!r} is not a textured input (one of {list(TEXTURED_INPUTS)})")
        if not isinstance(texture, ImageTexture):
            raise ValueError(f"textures[{name!r}] must be an ImageTexture, got {texture!r}")
    if "base_color" in dict(pairs):
        readers = [c for c in _components(bsdf) if isinstance(c, (Lambertian, Principled))]
        if len(readers) != 1 or (isinstance(readers[0], Principled) and readers[0].metallic != 0):
            raise ValueError("a base_color texture needs a Lambertian or a Principled BSDF of metallic 0, or a Mix "
                             f"with exactly one of them and no other Lambertian or Principled, got {bsdf!r}")
    if "roughness" in dict(pairs) and not any(isinstance(c, Principled) for c in _components(bsdf)):
        raise ValueError(f"a roughness texture needs a Principled BSDF, alone or in a Mix, got {bsdf!r}")
    if "mix_factor" in dict(pairs) and not (isinstance(bsdf, Mix) and bsdf.textured):
        raise ValueError(f"a mix_factor texture needs a Mix BSDF whose weights vary (slopes not all 0), got {bsdf!r}")
    if emission is None and any(name.startswith("emission") for name, _ in pairs):
        raise ValueError("an emission texture needs an emission spectrum (the radiance it scales)")
    return tuple(pairs)


def spread_profile(spread):
    """(tan h, 1 / (tan h - h)) of a spread (rad, full angle; h = spread / 2): the constants of the
    attenuation f(theta) = max(tan h - tan theta, 0) / (tan h - h) of :class:`Material`'s ``spread``;
    (inf, 0) for pi (no attenuation). The normalisation makes int_0^h f(theta) cos(theta) sin(theta)
    2 pi dtheta = pi: with tan(theta) cos(theta) sin(theta) = sin^2(theta), the same integral of the
    unnormalised tan h - tan theta is 2 pi [tan h sin^2 h / 2 - h / 2 + sin(2h) / 4] = pi (tan h - h).
    tan h - h is taken as its series h^3/3 + 2 h^5/15 + 17 h^7/315 below h = 1e-3 (the difference cancels
    there); Cycles uses 3 / h^3 below h = 0.05, within 0.1 % of this."""
    if spread >= math.pi:
        return math.inf, 0.0
    h = 0.5 * spread
    tan_h = math.tan(h)
    excess = h**3 / 3.0 + 2.0 * h**5 / 15.0 + 17.0 * h**7 / 315.0 if h < 1e-3 else tan_h - h
    return tan_h, 1.0 / excess


def absorber():
    """A black surface: emits nothing, reflects nothing."""
    return Material()


def lambertian(reflectance):
    return Material(bsdf=Lambertian(reflectance))


def mirror(reflectance=1.0):
    return Material(bsdf=Mirror(reflectance))


def emitter(radiance, two_sided=False, bsdf=None, spread=math.pi):
    """A uniform surface emitter of spectral radiance ``radiance`` (W/m^2/sr/nm), Lambertian or narrowed
    to a ``spread`` (rad, full angle; see :class:`Material`)."""
    return Material(emission=radiance, bsdf=bsdf, two_sided=two_sided, spread=spread)
