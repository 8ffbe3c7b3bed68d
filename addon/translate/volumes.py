"""Volume shaders -> engine media: the shader linked to a material's or world's Volume output.

Volumes (the shader linked to Volume; Cycles' definitions, kernel/svm/closure.h)
    A volume shader is a sum of closures with RGB coefficients per BU (Cycles' densities are per unit
    length); each becomes a spectrum (the colour spectrum of the RGB triple, :func:`.units.reflectance`'s
    fit, times its largest component) divided by scale_length: per metre. Emission (W/m^2/sr per BU per
    channel) is spread over the reference band like any band-less quantity: ``spectral(Q, c) / s``
    W/m^3/sr/nm. Coefficients below 0 read as 0.

    * Volume Absorption: sigma_a = Density (1 - Color). Volume Scatter: sigma_s = Density Color,
      Henyey-Greenstein of the Anisotropy (|g| clamped to 1 - 1e-3 as Cycles does); its other phase
      functions (Fournier-Forand, Draine, Rayleigh, Mie) are traced as HG of the Anisotropy input, with
      a warning. Volume Coefficients: the absorption, scattering and emission coefficients as given.
    * Principled Volume (d Density, c Color, a Absorption Color): sigma_s = d c, sigma_a = d max(1 - c, 0)
      max(1 - sqrt(a), 0), HG of the Anisotropy; emission Emission Color x Emission Strength (not scaled
      by the density); with Blackbody Intensity b > 0 and Temperature T, Cycles' blackbody radiance
      I = 1e-6 (sigma_SB / pi) ((1 - b) + b T^4) per BU (it tints the luminance-normalised colour of T
      with Blackbody Tint). Étendue gives I Planck's shape at T, normalised to integrate to I over
      380-780 nm (the band-less convention, so visible brightness follows Cycles), times the tint's
      spectrum. Over all wavelengths that is I / f, not Cycles' Stefan-Boltzmann total I: f, Planck's
      fraction in 380-780 nm, is 1.7e-3 at 1500 K, 0.13 at 3000 K, 0.47 at 6000 K. (The physical
      alternative, B_T(lambda) I / (sigma_SB T^4 / pi), would make flames 1 / f dimmer than Cycles in the
      visible.) Color Attribute is ignored (warning).
    * Emission on Volume: uniform emission Color x Strength. Add Shader: coefficients and emission add;
      Mix Shader: (1 - Fac) first + Fac second. The HG g of several scattering closures is their mean
      weighted by mean scattering coefficient (an approximation: a sum of HG lobes is not an HG lobe).
    * Any other node on Volume (a surface BSDF, a texture ...): traced as clear, warned; nodes linked into
      inputs keep the unlinked default value, warned as for surfaces.
    * The medium is the material's ``interior``: with nothing on Surface the surface is an index-matched
      boundary (Cycles: transparent), crossed unchanged; with a BSDF the medium lies inside it (a
      Principled glass with a volume: ``Dielectric`` around the medium); a linked Surface with no BSDF
      (black or emission only) is opaque and its volume is dropped (warning). Closed meshes with normals
      pointing out bound their medium. The World's Volume is the scene's world medium (Scene.medium);
      its emission is dropped (warning) unless it absorbs or scatters in every channel.

Volume objects (file-backed OpenVDB grids driving these closures) are read by :mod:`.vdb`.
"""

import math
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from ...engine import BlackbodySpectrum, SpectralFunction
from ...engine.media.medium import Medium
from ...engine.media.voxels import VoxelGrid
from ...engine.spectral.spectrum import ProductSpectrum, SumSpectrum
from .nodes import WHITE, Inputs, Notes, add, follow, linked_to_output, mix
from .units import REFERENCE_BAND_NM, colour_spectrum, rgb_key, spectral

_BLACKBODY_PER_K4 = 5.670373e-8 * 1e-6 / math.pi
"""Cycles' Principled Volume blackbody radiance per K^4 (W/m^2/sr per BU): its Stefan-Boltzmann constant
over pi, times 1e-6 (kernel/svm/closure.h)."""
_MAX_ANISOTROPY = 1.0 - 1e-3  # Cycles clamps |g| to this (volume_henyey_greenstein_setup)


@dataclass(frozen=True)
class _Glow:
    """A volume emission term: a spectrum per nm per BU, times the grid ``grid`` ((name, VoxelGrid)) if any."""

    spectrum: SpectralFunction
    grid: tuple = None

    def scaled(self, weight):
        return _Glow(self.spectrum.scaled(weight), self.grid)


@dataclass
class _Volume:
    """A volume shader as Cycles sums its closures: RGB absorption and scattering coefficients per BU,
    ``g_moment`` = sum of g x mean scattering coefficient over the scattering closures, emission terms."""

    absorption: np.ndarray = field(default_factory=lambda: np.zeros(3))
    scattering: np.ndarray = field(default_factory=lambda: np.zeros(3))
    g_moment: float = 0.0
    glows: tuple = ()

    def scaled(self, weight):
        glows = tuple(glow.scaled(weight) for glow in self.glows) if weight > 0 else ()
        return _Volume(self.absorption * weight, self.scattering * weight, self.g_moment * weight, glows)

    def __add__(self, other):
        return _Volume(self.absorption + other.absorption, self.scattering + other.scattering,
                       self.g_moment + other.g_moment, self.glows + other.glows)


def _scattering(coefficients, g):
    """A scattering closure of RGB ``coefficients`` (per BU, clipped to >= 0) and HG anisotropy ``g``."""
    g = float(np.clip(g, -_MAX_ANISOTROPY, _MAX_ANISOTROPY))
    coefficients = np.maximum(np.asarray(coefficients, dtype=np.float64), 0.0)
    return _Volume(scattering=coefficients, g_moment=g * float(coefficients.mean()))


def _density(inputs, attribute=None):
    """The node's Density (>= 0), times the mean of a grid driving it or named by the input ``attribute``
    (read only when the Density is > 0, as Cycles does): the engine's absorption and scattering are
    homogeneous."""
    value, driver = inputs.field("Density", 1.0)
    value = max(float(value), 0.0)
    named = inputs.attribute(attribute) if attribute is not None and value > 0 else None
    for grid_name, grid in (g for g in (driver, named) if g is not None):
        mean = float(grid.values.mean())
        inputs.note(f"density varies with grid '{grid_name}': traced homogeneous at its mean {mean:.4g} over "
                    "its active box")
        value *= mean
    return value


def _phase(inputs, g):
    phase = getattr(inputs.node, "phase", "HENYEY_GREENSTEIN")
    if phase != "HENYEY_GREENSTEIN":
        inputs.note(f"{phase.replace('_', '-').title()} phase function traced as Henyey-Greenstein of "
                    f"anisotropy {g:.3g}")


def _rgb_glows(rgb, grid=None):
    """The emission term of an RGB radiance per BU (times ``grid``): () if black."""
    rgb = np.asarray(rgb, dtype=np.float64)
    rgb = np.maximum(np.where(np.isfinite(rgb), rgb, 0.0), 0.0)
    return (_Glow(spectral(1.0, rgb), grid),) if rgb.max() > 0 else ()


def _strength_glows(inputs, strength, colour, default):
    value, grid = inputs.field(strength, default)
    if grid is None:
        value = inputs.strength(strength, default)
    return _rgb_glows(np.asarray(inputs.colour(colour, WHITE)) * value, grid)


def _volume_absorption(inputs):
    """sigma_a = Density (1 - Color) per channel."""
    colour = np.asarray(inputs.colour("Color"))
    return _Volume(absorption=_density(inputs) * np.maximum(1.0 - colour, 0.0))


def _volume_scatter(inputs):
    """sigma_s = Density Color, HG of the Anisotropy."""
    g = inputs.value("Anisotropy")
    _phase(inputs, g)
    return _scattering(_density(inputs) * np.asarray(inputs.colour("Color")), g)


def _volume_coefficients(inputs):
    """The coefficients as given (per BU, per channel)."""
    g = inputs.value("Anisotropy")
    _phase(inputs, g)
    volume = _scattering(inputs.colour("Scatter Coefficients"), g)
    volume.absorption = np.maximum(np.asarray(inputs.colour("Absorption Coefficients")), 0.0)
    volume.glows = _rgb_glows(inputs.colour("Emission Coefficients"))
    return volume


def _volume_emission(inputs):
    """Emission linked to Volume: Color x Strength per BU, uniform (or times the grid driving Strength)."""
    return _Volume(glows=_strength_glows(inputs, "Strength", "Color", 1.0))


def _principled_volume(inputs):
    """sigma_s = d c, sigma_a = d max(1 - c, 0) max(1 - sqrt(a), 0) (d: Density, c: Color, a: Absorption
    Color), HG of the Anisotropy, emission Emission Color x Emission Strength plus the blackbody."""
    if inputs.attribute("Color Attribute") is not None:
        inputs.note("the colour grid is not traced (ignored)")
    density = _density(inputs, "Density Attribute")
    colour = np.maximum(np.asarray(inputs.colour("Color", (0.5, 0.5, 0.5))), 0.0)
    tint = np.sqrt(np.maximum(np.asarray(inputs.colour("Absorption Color", (0.0, 0.0, 0.0))), 0.0))
    volume = _scattering(density * colour, inputs.value("Anisotropy"))
    volume.absorption = density * np.maximum(1.0 - colour, 0.0) * np.maximum(1.0 - tint, 0.0)
    volume.glows = _strength_glows(inputs, "Emission Strength", "Emission Color", 0.0) + _blackbody_glows(inputs)
    return volume


def _blackbody_glows(inputs):
    """Principled Volume's blackbody: radiance (sigma / pi) 1e-6 ((1 - b) + b T^4) per BU (b: Blackbody
    Intensity, T: Temperature) with Planck's shape at T, times the Blackbody Tint (module docstring)."""
    b, grid = inputs.field("Blackbody Intensity")
    if grid is None and b <= 0:
        return ()
    temperature = inputs.value("Temperature", 1000.0)
    hot = inputs.attribute("Temperature Attribute")
    if hot is not None and grid is not None:
        inputs.note(f"temperature grid '{hot[0]}' ignored (the blackbody intensity already varies with a grid)")
    elif hot is not None:
        temperature, grid = _temperature_field(inputs, temperature, hot)
    visible = BlackbodySpectrum(temperature).integral(*REFERENCE_BAND_NM) if temperature > 0 else 0.0
    if not visible > 0:
        inputs.note(f"no blackbody emission traced at {temperature:.4g} K (none over 380-780 nm)")
        return ()
    radiance = _BLACKBODY_PER_K4 * (b * temperature**4 + (0.0 if grid is not None else 1.0 - b))
    shape = BlackbodySpectrum(temperature, radiance / visible)
    tint = colour_spectrum(rgb_key(inputs.colour("Blackbody Tint", WHITE)))
    spectrum = shape.scaled(tint.value) if tint.is_constant else ProductSpectrum(shape, tint)
    return (_Glow(spectrum, grid),)


def _temperature_field(inputs, temperature, hot):
    """(T_ref, (name, VoxelGrid of (T(x) / T_ref)^4)) for T(x) = Temperature x the grid ``hot``: each
    voxel keeps its blackbody radiance, all take the colour of the radiance-weighted mean T_ref."""
    grid_name, grid = hot
    kelvin = max(temperature, 0.0) * grid.values
    fourth = kelvin**4
    if not fourth.sum() > 0:
        return 0.0, None
    reference = float((fourth * kelvin).sum() / fourth.sum())
    inputs.note(f"temperature varies with grid '{grid_name}': every voxel's blackbody colour taken at "
                f"{reference:.0f} K (the radiance-weighted mean), its radiance kept")
    return reference, (f"{grid_name} (T^4)", VoxelGrid((kelvin / reference) ** 4, grid.lower, grid.upper))


def convert_volume(node, notes, fields=None):
    """The :class:`_Volume` of a volume shader node (``fields``: a Volume object's grids, or None)."""
    convert = _VOLUME_SHADERS.get(node.bl_idname)
    if convert is None:
        notes(f"volume shader node '{node.name}' ({node.bl_idname}) is not supported: traced as clear")
        return _Volume()
    return convert(Inputs(node, notes, fields))


def _volume_branch(socket, inputs):
    node = follow(socket)
    return _Volume() if node is None else convert_volume(node, inputs.notes, inputs.fields)


_VOLUME_SHADERS = {
    "ShaderNodeVolumeAbsorption": _volume_absorption,
    "ShaderNodeVolumeScatter": _volume_scatter,
    "ShaderNodeVolumePrincipled": _principled_volume,
    "ShaderNodeVolumeCoefficients": _volume_coefficients,
    "ShaderNodeEmission": _volume_emission,
    "ShaderNodeMixShader": partial(mix, branch=_volume_branch),
    "ShaderNodeAddShader": partial(add, branch=_volume_branch),
}


def _emission_fields(glows):
    """{grid name (None: uniform): (summed spectrum, VoxelGrid or None)} of emission terms, first seen first."""
    grouped = {}
    for glow in glows:
        key = None if glow.grid is None else glow.grid[0]
        grouped.setdefault(key, (glow.grid, []))[1].append(glow.spectrum)
    return {key: (spectra[0] if len(spectra) == 1 else SumSpectrum(spectra), None if grid is None else grid[1])
            for key, (grid, spectra) in grouped.items()}


def _coefficient(rgb, per_unit):
    return colour_spectrum(rgb_key(rgb)).scaled(per_unit)


def engine_medium(volume, per_unit, notes, bounded=True):
    """The engine :class:`Medium` of a :class:`_Volume`; ``per_unit`` turns per BU into per metre.

    The HG g of several scattering closures is their mean weighted by mean scattering coefficient. One
    emission field per medium: the first is kept. ``bounded`` False (a world medium): emission needs
    extinction in every channel, or it is dropped.
    """
    fields = _emission_fields(volume.glows)
    if len(fields) > 1:
        names = [("uniform" if key is None else f"grid '{key}'") for key in fields]
        notes(f"volume emission varies with several fields ({', '.join(names)}): only the {names[0]} one "
              "is traced (one emission grid per medium)")
    emission, grid = next(iter(fields.values()), (None, None))
    if emission is not None and not bounded and (volume.absorption + volume.scattering).min() <= 0:
        notes("an emitting world volume must absorb or scatter in every colour channel (its radiance would "
              "be infinite): emission not traced")
        emission = grid = None
    scattering = float(volume.scattering.mean())
    return Medium(absorption=_coefficient(volume.absorption, per_unit),
                  scattering=_coefficient(volume.scattering, per_unit),
                  g=volume.g_moment / scattering if scattering > 0 else 0.0,
                  emission=None if emission is None else emission.scaled(per_unit), emission_grid=grid)


def convert_world_medium(world, warn, metres_per_unit=1.0):
    """The world :class:`Medium` of a world's Volume output (None if nothing is linked to it)."""
    node = None if world is None else linked_to_output(world, "ShaderNodeOutputWorld", "Volume")
    if node is None:
        return None
    notes = Notes(f"world '{world.name}'", warn)
    medium = engine_medium(convert_volume(node, notes), 1.0 / metres_per_unit, notes, bounded=False)
    notes.flush()
    return medium
