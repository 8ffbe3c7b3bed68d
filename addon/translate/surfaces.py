"""Surface shaders -> engine materials: the shader linked to a material's Surface, and the world's background.

Materials (the Cycles output of the node tree; the shader linked to Surface)
    A shader is what Cycles makes of it, a sum of weighted closures: BSDFs f = sum w_j f_j (an engine
    ``Mix`` of constant weights; zero weights are dropped and a single BSDF of weight 1 is used as it
    is) and an emission summed in RGB (colour x strength x weight) before it becomes a two-sided
    emitted spectrum. Roughness r is the GGX width alpha = r^2 (r clipped to [0, 1]; 0: smooth). Outside
    the Principled BSDF every microfacet distribution (GGX, Multiscatter GGX, Beckmann,
    Ashikhmin-Shirley) is traced as single-scattering GGX, whose rough lobes lose the energy of
    multiple scattering between microfacets.

    * Emission: radiance colour x strength; an Image Texture linked into Color (or Emission Color) is
      the colour per hit, into Strength (Emission Strength) its luminance (0.2126 r + 0.7152 g + 0.0722
      b, as Blender converts a colour into a number) the strength, where that node is the surface's
      only emission (elsewhere noted and traced untextured).
    * Principled BSDF, with alpha a, metallic m and transmission t (Transmission Weight), each clipped
      to [0, 1]: f = a [(m + (1 - m)(1 - t)) Principled + (1 - m) t Glass] + (1 - a) Transparent(1),
      as Cycles layers them; Emission Color x Emission Strength x a is emitted. Principled: the engine's
      ``Principled`` (Cycles' Principled v2 stack: coat over an F82-tint metal of metallic m / (m + (1 -
      m)(1 - t)) and the dielectric specular layer on a Lambert base weighted by 1 - the layer's
      albedo, Cycles' energy preservation where the distribution is Multiscatter GGX) from Base Color,
      Roughness, IOR (at least 1), Specular IOR Level, Specular Tint, Coat Weight, Coat Roughness, Coat
      IOR (at least 1) and Coat Tint. Against Cycles (bpy, tests/addon/test_principled_parity.py and
      test_cycles_parity.py) it agrees per image region within noise (4 sigma). Glass: ``Dielectric(IOR,
      alpha)``, not under the coat (a coat over transmission gives a warning), tinted as Cycles tints it:
      its refraction by sqrt(base colour) at each crossing (an image texture's base colour does not tint
      it: noted), its reflection untinted (as in Cycles: a Specular Tint of 0.5 moves no parity region
      beyond noise). Diffuse Roughness: the base is Cycles' Oren-Nayar of the base colour (``Principled``'s
      ``diffuse_roughness``, 4.5's form on 4.5; agrees per parity region within noise at 1). Not traced,
      each with one warning stating its measured size (the image regions of a Cycles parity scene,
      tests/addon/test_cycles_parity.py, where that size is asserted): Sheen (Weight 1 on a default
      material: -13 % to +12 %) and the coat over the transmission (Coat Weight 1 over a smooth glass
      sphere: -23 % to +7 %). Warned (one line per node
      listing them) when not at their defaults, and ignored: Subsurface Weight, Anisotropic, Transmission
      Dispersion Scale, Thin Film Thickness and Thin Wall.
    * Metal colour fit (:func:`conductor_index`, for the Glossy BSDF): Gulbrandsen's (2014) n and k, wavelength by
      wavelength, from F0 and the edge tint F82 = Schlick's reflectance at cos = 1/7, as Cycles maps its
      own F82 metal to n and k for thin films. Cycles' Principled metal is Schlick's F0 + (1 - F0)
      (1 - cos)^5 with the default white Specular Tint (its F82 tint model then has no correction term);
      the fitted conductor has the same normal reflectance, a cosine-weighted hemispherical albedo
      within 0.03 of Schlick's for every F0 and, for F0 > 0.5, reflectances within 0.17 of it at every
      angle. Rejected: the edge tint g = F0 (albedo up to 0.034 off, 0.24 at some angle for F0 > 0.5),
      and k = 0 with n = (1 + sqrt F0)/(1 - sqrt F0), a dielectric whose Brewster dip puts bright
      metals up to 0.5 below Schlick near grazing incidence. The engine's conductor averages the
      reflectance over each bin (Gauss-Legendre, at least 16 points per bin), not n and k, so a bin's
      normal reflectance is the bin average of the colour's spectrum (the fit is exact point by point; the
      average within 1e-6 in 10 nm bins).
    * Diffuse BSDF: Lambertian; Roughness > 0 (clipped to 1): ``OrenNayar``, Cycles' energy-preserving
      Oren-Nayar (Blender 4.5's form on 4.5), which agrees per parity region within noise at roughness 1;
      with an image texture into Color, Lambertian (the roughness noted with its measured size: roughness
      1, -44 % to +22 %).
    * Glossy BSDF: Cycles' Glossy has no Fresnel term (it reflects the colour at every angle). Roughness
      0: ``Mirror`` of the colour, as Cycles does. Roughness > 0: the engine has no GGX lobe without
      Fresnel, so a GGX conductor fitted to the colour (:func:`conductor_index`): the same normal
      reflectance, brighter towards grazing incidence (albedo up to 0.07 above the colour's), no
      warning: a roughness 0.3 grey sphere's image regions agree with Cycles' Multiscatter GGX within
      noise. Anisotropy is ignored (warning).
    * Glass BSDF: ``Dielectric(IOR, alpha)`` whose reflection and refraction its colour tints at each
      crossing. Refraction BSDF: the same refracting without Fresnel (``reflects=False``: nothing
      reflected, every ray refracted, tinted by the colour), as Cycles does (a smooth sphere of IOR 1.5
      agrees per region within noise; traced with Fresnel reflection it was -8 % to +53 %).
    * Transparent BSDF: ``Transparent(colour)``; Translucent BSDF: ``ThinLambertian(0, colour)``.
    * Mix Shader (Fac clipped to [0, 1]: weights 1 - Fac and Fac) and Add Shader (1 and 1) of any of
      these, recursively, emission included; an unlinked shader input adds nothing.
    * Any other shader node: Lambertian grey 0.8 with a warning naming it; nothing linked to Surface:
      black. No material: Lambertian 0.8 (Blender's default surface); a 4.x material not using nodes:
      Lambertian of its diffuse colour.
    * An Image Texture node's Color linked into Diffuse BSDF's Color or Principled BSDF's Base Color
      (metallic 0, not textured) is traced (:mod:`.textures`) where that BSDF is the surface's one Diffuse
      or Principled BSDF (alone, or in Mix and Add shaders with others: Glossy, Glass, Transparent ...,
      the Principled BSDF's own transmission and alpha; beside another Diffuse or Principled BSDF noted
      and traced untextured).
    * Mix factors from an image: an Image Texture's Color (its luminance) or Alpha linked into a Mix
      Shader's Fac, a Principled BSDF's Metallic or else its Alpha makes the closures' weights affine in
      the texture's value x at each hit (Principled is affine in each: Metallic x gives a x Principled
      (metal 1) + a (1 - x)(1 - t) Principled (metal 0) + a (1 - x) t Glass + (1 - a) Transparent(1),
      Alpha x gives x [its closures at alpha 1] + (1 - x) Transparent(1)): an engine ``Mix`` with
      ``slopes`` and a ``mix_factor`` texture, which agrees with Cycles per region within noise
      (tests/addon/test_texture_parity.py). One such texture per surface: a second (a textured Fac over
      shaders that already have one, or over emission; a textured Alpha of an emitting Principled BSDF;
      two in an Add Shader) is noted and its input keeps its unlinked value.
    * An image into a Principled BSDF's Roughness (Color's luminance or Alpha): the engine's roughness
      texture, given to every Principled closure of that node (textured Metallic makes two), traced at
      the nearest roughness j / 32 (0.25 and 0.75 checkers agree with Cycles per region,
      tests/addon/test_texture_parity.py); not to the node's transmission (noted: its unlinked roughness),
      and beside another Principled BSDF noted and traced at the unlinked roughness.
    * Other nodes linked into inputs (Fresnel, Layer Weight, normal maps, textures elsewhere ...) are not
      evaluated: the inputs keep their unlinked default values, with one warning per material and linked
      node, listing the inputs it feeds. Warnings are per material: objects sharing one add none.
    * ``Material.etendue.surface`` other than NODES replaces the BSDF (the nodes still give the
      emission): LIBRARY_METAL ``Conductor(*optical_data.metal(name), alpha)``; LIBRARY_GLASS a
      ``Dielectric`` of the glass's Sellmeier index (dispersive: paths that meet it are traced at one
      wavelength, see the engine's integrator); TABULATED a ``Conductor`` of the 'nm:n:k, ...' table
      ``index_table`` (wavelengths beyond the table raise). ``roughness`` r gives alpha = r^2.
    * ``Material.etendue.emission_spectrum`` other than NODES replaces the emitted spectrum (FLAT,
      BLACKBODY temperature x scale, TABULATED 'nm:value, ...'), keeping the BSDF.

World
    A Background node linked to the world output gives the uniform background colour x strength.
"""

import math
from dataclasses import dataclass, field, replace
from functools import partial

import bpy
import numpy as np

from ...engine import (BlackbodySpectrum, Conductor, ConstantSpectrum, Dielectric, Lambertian, Material, Mirror, Mix,
                       OrenNayar, Principled, TabulatedSpectrum, ThinLambertian, Transparent)
from ...engine.spectral import optical_data
from ...engine.spectral.optical_data import BoundedTable, fitted_conductor
from .nodes import (DEFAULT_GREY, WHITE, Inputs, Notes, etendue_settings, follow, format_value, linked_output,
                    linked_to_output, nodes_in_use)
from .tables import parse_rows, parse_table
from .textures import image_texture
from .units import colour_spectrum, emitted, reflectance, rgb_key
from .volumes import convert_volume, engine_medium


def roughness_alpha(roughness):
    """GGX width alpha = r^2 of a Blender roughness r (clipped to [0, 1] as Cycles does; 0 is smooth)."""
    return float(np.clip(roughness, 0.0, 1.0)) ** 2


def conductor_index(rgb):
    """(n, k) spectral functions of a conductor whose normal-incidence reflectance is ``reflectance(rgb)``
    (:func:`~etendue.engine.spectral.optical_data.fitted_conductor`)."""
    return fitted_conductor(reflectance(rgb))


@dataclass
class _Surface:
    """A shader as Cycles sums its closures: emitted RGB radiance and (weight, slope, BSDF) terms, the
    closure's weight a + b t affine in the factor t of the mix factor texture (``textures["mix_factor"]``,
    whose input's unlinked value is ``fallback``; slopes 0 without one), weights > 0 somewhere in t in
    [0, 1]; ``textures`` the engine textures of its closures' inputs ({input: ImageTexture}),
    ``emitters`` how many closures emit, ``base_owner`` the BSDF a base colour texture belongs to,
    ``rough_owners`` the Principled BSDFs a roughness texture belongs to (one node's closures)."""

    emission: np.ndarray = field(default_factory=lambda: np.zeros(3))
    terms: tuple = ()
    textures: dict = field(default_factory=dict)
    emitters: int = 0
    fallback: float = 0.0
    base_owner: object = None
    rough_owners: tuple = ()

    @classmethod
    def of(cls, *weighted):
        """The terms of (weight, slope, make) triples that weigh something, ``make()`` building the BSDF."""
        return cls(terms=tuple((w, b, make()) for w, b, make in weighted if w > 0 or w + b > 0))

    @property
    def factor(self):
        """The mix factor texture, or None."""
        return self.textures.get("mix_factor")

    def scaled(self, weight):
        """This surface times ``weight``; nothing (its textures with it) at 0."""
        if not weight > 0:
            return _Surface()
        return replace(self, emission=self.emission * weight,
                       terms=tuple((w * weight, b * weight, f) for w, b, f in self.terms))

    def factored(self, texture, fallback, complement=False):
        """This surface's closures times the factor t of ``texture`` (1 - t where ``complement``), t's
        unlinked value ``fallback``; it must have no factor yet and emit nothing."""
        assert self.factor is None and not self.emitters
        sign = -1.0 if complement else 1.0
        terms = tuple((w if complement else 0.0, sign * w, f) for w, _, f in self.terms)
        return replace(self, terms=terms, textures={**self.textures, "mix_factor": texture}, fallback=fallback)

    def unfactored(self):
        """This surface with its factor at the unlinked value (its texture dropped)."""
        textures = {k: v for k, v in self.textures.items() if k != "mix_factor"}
        t = self.fallback
        return replace(self, terms=tuple((w + b * t, 0.0, f) for w, b, f in self.terms if w + b * t > 0),
                       textures=textures, fallback=0.0)

    def plus(self, other, notes):
        """The sum of two surfaces (Add Shader, the two halves of a Mix Shader); where both have
        different mix factor textures, the second's is noted and read at its unlinked value."""
        if self.factor is not None and other.factor is not None and other.factor is not self.factor:
            notes("two different image textures as mix factors in one surface: only the first is traced, the "
                  "other input keeps its unlinked value")
            other = other.unfactored()
        fallback = self.fallback if self.factor is not None else other.fallback
        # The owners of the merged textures (the second's where both have one).
        owner = other.base_owner if "base_color" in other.textures else self.base_owner
        rough = other.rough_owners if "roughness" in other.textures else self.rough_owners
        return _Surface(self.emission + other.emission, self.terms + other.terms, {**self.textures, **other.textures},
                        self.emitters + other.emitters, fallback, owner, rough)

    def traced_textures(self, notes, emits):
        """The textures: a base colour's where its BSDF is the surface's one Diffuse or Principled BSDF (the
        engine's Mix gives a base colour texture to its one Lambertian or Principled component), a
        roughness's where its node's closures are the surface's Principled BSDFs (the engine gives it to
        every one), an emission's where one closure emits (and the surface does: ``emits``), a mix
        factor's; the others noted."""
        textures = dict(self.textures)
        readers = [f for _, _, f in self.terms if isinstance(f, (Lambertian, Principled))]
        if "base_color" in textures and not (len(readers) == 1 and readers[0] is self.base_owner):
            del textures["base_color"]
            notes("an image texture of a BSDF mixed with another Diffuse or Principled BSDF (in a Mix or Add "
                  "shader) is not traced: the BSDF's unlinked colour is")
        principled = {id(f) for _, _, f in self.terms if isinstance(f, Principled)}
        if "roughness" in textures and principled != {id(f) for f in self.rough_owners}:
            del textures["roughness"]
            notes("an image texture into a Principled BSDF's Roughness mixed with another Principled BSDF is not "
                  "traced: its unlinked roughness is")
        if not any(b for _, b, _ in self.terms):  # the closures a factor weighed are gone
            textures.pop("mix_factor", None)
        emission = [name for name in textures if name.startswith("emission")]
        if emission and (self.emitters != 1 or not emits):
            for name in emission:
                del textures[name]
            notes("an image texture of an emission mixed with other emission (or of weight 0) is not traced: "
                  "its unlinked colour and strength are")
        return textures

    def bsdf(self):
        """None (black), the BSDF itself when there is one of weight 1, else their :class:`Mix` (its
        weights varying with the mix factor texture where there is one)."""
        if not self.terms:
            return None
        if len(self.terms) == 1 and self.terms[0][:2] == (1.0, 0.0):
            return self.terms[0][2]
        slopes = [b for _, b, _ in self.terms]
        return Mix([f for _, _, f in self.terms], [w for w, _, _ in self.terms], slopes if any(slopes) else None)


def _one(bsdf, textures=None):
    textures = textures or {}
    return _Surface(terms=((1.0, 0.0, bsdf),), textures=textures, base_owner=bsdf if "base_color" in textures else None)


def _factor_texture(inputs, name):
    """The ImageTexture of an Image Texture node's Color (its luminance) or Alpha linked into the number
    input ``name``, or None."""
    return image_texture(inputs, name, outputs=("Color", "Alpha"))


def _mix_shader(inputs):
    """(1 - Fac) first + Fac second; Fac an image texture's value per hit (Color's luminance or Alpha) where
    one is linked and neither shader emits or has a factor texture of its own (else noted, its unlinked
    value)."""
    first, second = (_shader(socket, inputs) for socket in inputs.node.inputs[1:3])
    fac = _fraction(inputs, "Fac", 0.5)
    texture = _factor_texture(inputs, "Fac")
    if texture is not None:
        if not any(b.emitters or b.factor is not None for b in (first, second)):
            return first.factored(texture, fac, complement=True).plus(second.factored(texture, fac), inputs.notes)
        inputs.note(f"an image texture into Fac over emission or another textured factor is not traced: Fac "
                    f"{format_value(fac)}")
    return first.scaled(1.0 - fac).plus(second.scaled(fac), inputs.notes)


def _add_shader(inputs):
    first, second = (_shader(socket, inputs) for socket in inputs.node.inputs[0:2])
    return first.plus(second, inputs.notes)


def _base_texture(inputs, name):
    """{"base_color": the ImageTexture linked into input ``name``} or {}."""
    texture = image_texture(inputs, name)
    return {} if texture is None else {"base_color": texture}


def _shader(socket, inputs):
    """The :class:`_Surface` of the shader linked to ``socket`` of ``inputs``' node (empty if none is)."""
    node = follow(socket)
    return _Surface() if node is None else _convert_shader(node, inputs.notes)


def _convert_shader(node, notes):
    if node.bl_idname == "ShaderNodeHoldout":  # compositing, not radiometry (translate.visibility)
        raise ValueError(f"{notes.owner}: the Holdout shader node '{node.name}' is not rendered by Étendue: "
                         "remove it")
    convert = _SHADERS.get(node.bl_idname)
    if convert is None:
        notes(f"shader node '{node.name}' ({node.bl_idname}) is not supported: traced as Lambertian grey "
              f"{DEFAULT_GREY}")
        return _one(Lambertian(DEFAULT_GREY))
    return convert(Inputs(node, notes))


def _emission(inputs):
    return _emitting(_Surface(), inputs, "Color", "Strength", 1.0)


def _emitting(surface, inputs, colour, strength, default):
    """``surface`` emitting input ``colour`` x input ``strength`` (unlinked default ``default``), each an
    image texture's where one is linked (the texture then gives the colour, or the strength)."""
    textures = {}
    for name, key in ((colour, "emission_color"), (strength, "emission_strength")):
        texture = image_texture(inputs, name)
        if texture is not None:
            textures[key] = texture
    rgb = WHITE if "emission_color" in textures else inputs.colour(colour, WHITE)
    value = 1.0 if "emission_strength" in textures else inputs.strength(strength, default)
    surface.emission = np.asarray(rgb) * value
    surface.textures = {**surface.textures, **textures}
    surface.emitters = int(bool(textures) or surface.emission.max() > 0)
    return surface


def _rough_diffuse(inputs, name):
    """The Oren-Nayar settings of a diffuse roughness input (clipped to [0, 1]; below 1e-5 Lambertian, as
    in Cycles): {diffuse_roughness, albedo_power} (Blender 4.5's form of the multiple scattering on 4.5)."""
    roughness = float(np.clip(inputs.value(name, 0.0), 0.0, 1.0))
    return {"diffuse_roughness": roughness if roughness >= 1e-5 else 0.0,
            "albedo_power": 1 if bpy.app.version >= (5, 0, 0) else 2}


def _diffuse(inputs):
    """Lambertian, or Cycles' Oren-Nayar where Roughness > 0; a textured colour stays Lambertian (the
    engine's standalone Oren-Nayar takes no texture), the roughness noted."""
    texture = _base_texture(inputs, "Color")
    rough = _rough_diffuse(inputs, "Roughness")
    if not rough["diffuse_roughness"] or texture:
        if texture:
            _diffuse_roughness(inputs, "Roughness")
        return _one(Lambertian(reflectance(inputs.colour("Color"))), texture)
    return _one(OrenNayar(reflectance(inputs.colour("Color")), rough["diffuse_roughness"],
                          albedo_power=rough["albedo_power"]))


def _glossy(inputs):
    inputs.ignored(("Anisotropy", 0.0))
    colour, alpha = inputs.colour("Color"), roughness_alpha(inputs.value("Roughness", 0.5))
    return _one(Conductor(*conductor_index(colour), alpha=alpha) if alpha > 0 else Mirror(reflectance(colour)))


def _dielectric(inputs, reflection_tint=WHITE, transmission_tint=WHITE, reflects=True):
    """Dielectric of the node's IOR (at least 1e-5, as in Cycles) and roughness, reflecting (where it
    ``reflects``) and refracting the tints' (RGB) reflectances at each crossing."""
    return Dielectric(max(inputs.value("IOR", 1.5), 1e-5), alpha=roughness_alpha(inputs.value("Roughness")),
                      reflection_tint=reflectance(reflection_tint), transmission_tint=reflectance(transmission_tint),
                      reflects=reflects)


def _diffuse_roughness(inputs, name):
    """One note when the Oren-Nayar roughness ``name`` is > 0: traced Lambertian, with its measured size
    (this Blender's Cycles: 4.5's Oren-Nayar brightens grazing views more than 5.x's)."""
    roughness = inputs.value(name, 0.0)
    if roughness > 0:
        size = "-44 % to +22 %" if bpy.app.version >= (5, 0, 0) else "-44 % to +27 %"
        inputs.note(f"{name} {format_value(roughness)} not traced: Lambertian (Cycles' Oren-Nayar at {name} 1: "
                    f"parity regions {size})")


def _glass(inputs):
    """Cycles' Glass BSDF: its colour tints the reflection and the refraction at each crossing."""
    inputs.ignored(("Anisotropy", 0.0), ("Thin Film Thickness", 0.0))
    colour = inputs.colour("Color", WHITE)
    return _one(_dielectric(inputs, colour, colour))


def _refraction(inputs):
    """Cycles' Refraction BSDF: it refracts without Fresnel (nothing reflected), tinted by its colour."""
    return _one(_dielectric(inputs, transmission_tint=inputs.colour("Color", WHITE), reflects=False))


def _transparent(inputs):
    return _one(Transparent(reflectance(inputs.colour("Color", WHITE))))


def _translucent(inputs):
    return _one(ThinLambertian(0.0, reflectance(inputs.colour("Color"))))


# Principled inputs the tracer ignores, with their defaults (a warning lists those set otherwise).
_PRINCIPLED_IGNORED = (("Subsurface Weight", 0.0), ("Anisotropic", 0.0), ("Transmission Dispersion Scale", 0.0),
                       ("Thin Film Thickness", 0.0), ("Thin Wall", 0.0))
# Measured sizes of what is not traced: image regions of the Cycles parity scenes (tests/addon/test_cycles_parity.py).
_SHEEN_SIZE = "Cycles' Sheen Weight 1 on a default material: parity regions -13 % to +12 %"
_COATED_GLASS_SIZE = "Coat Weight 1 over a smooth Principled glass sphere: parity regions -23 % to +7 %"


def _fraction(inputs, name, default):
    return float(np.clip(inputs.value(name, default), 0.0, 1.0))


def _principled_layers(inputs, metallic):
    """The engine's :class:`Principled` of the node's inputs (opaque part), with ``metallic``."""
    tint = partial(_tint, inputs)
    return Principled(reflectance(inputs.colour("Base Color")), roughness=_fraction(inputs, "Roughness", 0.5),
                      metallic=metallic, ior=max(inputs.value("IOR", 1.5), 1.0),
                      specular_ior_level=max(inputs.value("Specular IOR Level", 0.5), 0.0),
                      specular_tint=tint("Specular Tint"), coat_weight=_fraction(inputs, "Coat Weight", 0.0),
                      coat_roughness=_fraction(inputs, "Coat Roughness", 0.03),
                      coat_ior=max(inputs.value("Coat IOR", 1.5), 1.0), coat_tint=tint("Coat Tint"),
                      multiscatter=inputs.node.distribution == "MULTI_GGX",
                      **_rough_diffuse(inputs, "Diffuse Roughness"))


def _tint(inputs, name):
    """A tint colour as a spectrum, not clipped at 1 (Cycles clips where it uses it)."""
    return colour_spectrum(rgb_key(inputs.colour(name, WHITE)))


def _principled(inputs):
    """a [(m + (1 - m)(1 - t)) Principled + (1 - m) t Glass] + (1 - a) Transparent(1), emission x a;
    Metallic m, or else Alpha a, an image texture's value per hit where one is linked (Principled is
    affine in each: the closures' weights become affine in the texture's value, :func:`_closures`). A
    textured Alpha: x [the closures at alpha 1] + (1 - x) Transparent(1), where the node emits nothing
    (its emission scales with the alpha: noted, the unlinked alpha)."""
    inputs.ignored(*_PRINCIPLED_IGNORED)
    a, m, t = (_fraction(inputs, name, default)
               for name, default in (("Alpha", 1.0), ("Metallic", 0.0), ("Transmission Weight", 0.0)))
    if inputs.value("Sheen Weight", 0.0) > 0:
        inputs.note(f"Sheen Weight {format_value(inputs.value('Sheen Weight', 0.0))} not traced ({_SHEEN_SIZE})")
    metallic = _factor_texture(inputs, "Metallic")
    alpha = None if metallic is not None else _factor_texture(inputs, "Alpha")
    if t > 0 and (m < 1 or metallic is not None):
        feed = linked_output(inputs.node.inputs["Base Color"])
        if feed is not None and feed.node.bl_idname == "ShaderNodeTexImage":
            inputs.note("the transmission is tinted by the unlinked Base Color, not its image texture")
        if _fraction(inputs, "Coat Weight", 0.0) > 0:
            inputs.note(f"the coat is traced over the opaque layers only, not over the transmission "
                        f"({_COATED_GLASS_SIZE})")
    base = _base_texture(inputs, "Base Color") if m == 0 and metallic is None else {}  # a metal reads it too
    rough = _factor_texture(inputs, "Roughness")
    if rough is not None and t > 0 and (m < 1 or metallic is not None):
        inputs.note("an image texture into Roughness is not traced for the transmission: its unlinked roughness is")
    surface = _closures(inputs, a, m, t, metallic)
    surface.textures = {**surface.textures, **base}
    surface.base_owner = _owner(surface, base)
    _roughened(surface, rough)
    surface = _emitting(surface, inputs, "Emission Color", "Emission Strength", 0.0)
    surface.emission = a * surface.emission
    if alpha is None:
        return surface
    if surface.emitters:
        inputs.note(f"an image texture into Alpha of an emitting Principled BSDF is not traced: Alpha "
                    f"{format_value(a)}")
        return surface
    opaque = _closures(inputs, 1.0, m, t, None)
    opaque.textures, opaque.base_owner = base, _owner(opaque, base)
    _roughened(opaque, rough)
    return _one(Transparent(1.0)).factored(alpha, a, complement=True).plus(opaque.factored(alpha, a), inputs.notes)


def _owner(surface, base):
    """The Principled closure of ``surface`` that a base colour texture ``base`` ({} or its dict) belongs to."""
    return next((f for _, _, f in surface.terms if isinstance(f, Principled)), None) if base else None


def _roughened(surface, texture):
    """Give ``surface``'s Principled closures (one node's) the roughness ``texture`` (None: none)."""
    if texture is not None:
        surface.textures = {**surface.textures, "roughness": texture}
        surface.rough_owners = tuple(f for _, _, f in surface.terms if isinstance(f, Principled))


def _transmission(inputs):
    """The Principled BSDF's transmission as Cycles tints it: its refraction by the square root of the Base
    Color at each crossing (a slab shows the base colour), its reflection not at all."""
    return _dielectric(inputs, transmission_tint=np.sqrt(np.clip(inputs.colour("Base Color"), 0.0, 1.0)))


def _closures(inputs, a, m, t, metallic):
    """The Principled node's closures at alpha ``a``, transmission ``t`` and metallic ``m``, or where
    ``metallic`` is a texture, x its value at a hit: a x Principled(metal 1) + a (1 - x)(1 - t)
    Principled(metal 0) + a (1 - x) t Glass + (1 - a) Transparent(1)."""
    clear = (1.0 - a, 0.0, lambda: Transparent(1.0))
    if metallic is None:
        opaque, glass = m + (1.0 - m) * (1.0 - t), (1.0 - m) * t
        return _Surface.of((a * opaque, 0.0, lambda: _principled_layers(inputs, m / opaque)),
                           (a * glass, 0.0, lambda: _transmission(inputs)), clear)
    surface = _Surface.of((0.0, a, lambda: _principled_layers(inputs, 1.0)),
                          (a * (1.0 - t), -a * (1.0 - t), lambda: _principled_layers(inputs, 0.0)),
                          (a * t, -a * t, lambda: _transmission(inputs)), clear)
    surface.textures, surface.fallback = {"mix_factor": metallic}, m
    return surface


_SHADERS = {
    "ShaderNodeEmission": _emission,
    "ShaderNodeBsdfPrincipled": _principled,
    "ShaderNodeBsdfDiffuse": _diffuse,
    "ShaderNodeBsdfGlossy": _glossy,
    "ShaderNodeBsdfAnisotropic": _glossy,
    "ShaderNodeBsdfGlass": _glass,
    "ShaderNodeBsdfRefraction": _refraction,
    "ShaderNodeBsdfTransparent": _transparent,
    "ShaderNodeBsdfTranslucent": _translucent,
    "ShaderNodeMixShader": _mix_shader,
    "ShaderNodeAddShader": _add_shader,
}


def _override_emission(settings, owner):
    """The emission spectrum set by ``Material.etendue`` (None for NODES)."""
    mode = getattr(settings, "emission_spectrum", "NODES")
    if mode == "NODES":
        return None

    def number(name, positive=False):
        value = float(getattr(settings, name))
        if not math.isfinite(value) or value < 0 or (positive and value == 0):
            raise ValueError(f"{owner}: emission {name} must be finite and {'> 0' if positive else '>= 0'}, "
                             f"got {value!r}")
        return value

    if mode == "FLAT":
        return ConstantSpectrum(number("radiance"))
    if mode == "BLACKBODY":
        return BlackbodySpectrum(number("temperature", positive=True), number("scale"))
    if mode == "TABULATED":
        wavelengths, values = parse_table(settings.table, owner)
        return TabulatedSpectrum(wavelengths, values, outside="zero")
    raise ValueError(f"{owner}: unknown emission spectrum mode {mode!r}")


def _override_surface(settings, notes):
    """The BSDF set by ``Material.etendue.surface`` (None for NODES)."""
    mode = getattr(settings, "surface", "NODES")
    if mode == "NODES":
        return None
    alpha = roughness_alpha(settings.roughness)
    if mode == "LIBRARY_METAL":
        return Conductor(*optical_data.metal(settings.library_metal), alpha=alpha)
    if mode == "LIBRARY_GLASS":
        return Dielectric(optical_data.glass(settings.library_glass), alpha=alpha)
    return _tabulated_conductor(settings.index_table, alpha, notes.owner)


def _tabulated_conductor(text, alpha, owner):
    """Conductor of an 'nm:n:k' table, refusing wavelengths outside it."""
    source = f"{owner}: n, k table"
    wavelengths, (n, k) = parse_rows(text, ("n", "k"), source)
    if np.any(n <= 0):
        raise ValueError(f"{source}: n must be > 0")
    return Conductor(BoundedTable(wavelengths, n, source), BoundedTable(wavelengths, k, source), alpha=alpha)


def _node_surface(material, node, notes, volume):
    """The :class:`_Surface` of the shader ``node`` linked to a material's Surface (its diffuse colour if
    it does not use nodes); none linked is black, or a transparent boundary if ``volume`` is linked."""
    if not nodes_in_use(material):
        return _one(Lambertian(reflectance(material.diffuse_color)))
    if node is None:
        if not volume:
            notes("nothing is linked to the material output's Surface: black")
        return _Surface()
    return _convert_shader(node, notes)


def convert_material(material, warn, metres_per_unit=1.0):
    """Engine :class:`Material` of a Blender material (None: Blender's default grey).

    Its Volume output becomes the ``interior`` medium (coefficients per BU / ``metres_per_unit``): with
    nothing on Surface an index-matched boundary, inside a BSDF otherwise; a linked Surface without a
    BSDF is opaque (black or emitting) and its volume is not traced.
    """
    if material is None:
        return Material(bsdf=Lambertian(DEFAULT_GREY))
    notes = Notes(f"material '{material.name}'", warn)
    node = linked_to_output(material, "ShaderNodeOutputMaterial", "Volume")
    interior = None if node is None else engine_medium(convert_volume(node, notes), 1.0 / metres_per_unit, notes)
    return surface_around(material, interior, notes)


def surface_around(material, interior, notes):
    """The engine :class:`Material` of a material's Surface (and Étendue overrides) bounding ``interior``
    (a Medium or None; dropped, with a note, inside an opaque surface); flushes ``notes``."""
    settings = etendue_settings(material)
    emission = _override_emission(settings, notes.owner)
    bsdf = _override_surface(settings, notes)
    surface_node = linked_to_output(material, "ShaderNodeOutputMaterial", "Surface")
    surface = _node_surface(material, surface_node, notes, interior is not None)
    nodes_emit = emission is None  # the nodes' emission, not Étendue's override
    emission = emitted(surface.emission) if emission is None else emission
    textures = surface.traced_textures(notes, nodes_emit and emission is not None)
    if bsdf is not None:  # Étendue's override replaces the BSDF the textured inputs belong to
        for name in ("base_color", "mix_factor", "roughness"):
            textures.pop(name, None)
    bsdf = surface.bsdf() if bsdf is None else bsdf
    if interior is not None and bsdf is None and (surface_node is not None or emission is not None):
        notes("its surface has no BSDF (opaque, as in Cycles): the volume inside is not traced")
        interior = None
    notes.flush()
    return Material(emission=emission, bsdf=bsdf, two_sided=True, interior=interior, textures=textures)


def convert_world(world, warn):
    """Uniform background spectral radiance of a world (None if it has none or it is black)."""
    if world is None:
        return None
    notes = Notes(f"world '{world.name}'", warn)
    if not nodes_in_use(world):
        return emitted(np.array(tuple(world.color)[:3]))
    node = linked_to_output(world, "ShaderNodeOutputWorld", "Surface")
    if node is None:
        return None
    if node.bl_idname != "ShaderNodeBackground":
        notes(f"node '{node.name}' ({node.bl_idname}) is not a Background: no background")
        return None
    inputs = Inputs(node, notes)
    notes.flush()
    return emitted(np.asarray(inputs.colour("Color", (0.05, 0.05, 0.05))) * inputs.strength("Strength"))
