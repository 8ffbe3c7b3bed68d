"""Which effects a compiled scene calls for: the integrator runs only those stages.

The analysis reads an explicit description of what the compiled scene holds (:class:`Contents`: its
scattering models in use, whether it has light-sampling targets, media, volume emission, fluorescence,
and how many spectral bins a ray carries), never the compiled scene's tables. It looks at what the
scene holds, never at the observation's budget, and skips a stage only when its contribution is
exactly zero: with no reflecting or transmitting material no path ever
bounces (so neither bounces nor light sampling run: emitters and absorbers are seen directly); with
such materials but none with a smooth (non-delta) lobe, or no emitter that light sampling can reach,
light sampling does not run (BSDF sampling still finds every emitter, background included); a scene
whose spectra are all constant is traced with one bin; a scene without media never looks for them
(no boundary crossing, no transmittance on shadow rays). The path depth is never lowered. Dispersion
is simulated only where a dispersive material is used; elsewhere every path carries all
bins. Fluorescence runs only in scenes with a fluorescent medium.
"""

from dataclasses import dataclass

SURFACE_EFFECTS = ("diffuse reflection", "specular reflection", "glossy reflection", "refraction",
                   "diffuse transmission", "transparency")


@dataclass(frozen=True)
class Effects:
    """The stages to run (booleans) and the lists of effects simulated and skipped, for readings."""

    bounces: bool
    light_sampling: bool
    simulated: tuple
    skipped: tuple


@dataclass(frozen=True)
class Contents:
    """What a compiled scene holds, as far as the choice of stages goes
    (:meth:`~etendue.engine.scene.compiled.CompiledScene.describe` builds it).

    ``models``: the bound scattering models in use: the BSDF models of the materials some primitive
    uses (absorbers have none) and the phase models of the media present that scatter; each states its
    ``effects`` (names from :data:`SURFACE_EFFECTS` or "volume scattering"), ``has_smooth`` (a
    non-delta lobe) and ``dispersive``. ``light_targets``: light sampling has an emitter to aim at.
    ``media``: some medium is present (not clear over the band); ``volume_emission``: some medium
    emits; ``fluorescence``: some fluorescent medium re-emits into the band; ``bins``: the spectral
    values each ray carries (1 for a flat scene).
    """

    models: tuple
    light_targets: bool
    media: bool
    volume_emission: bool
    fluorescence: bool
    bins: int


def analyse(contents):
    """The effects a scene holding ``contents`` (:class:`Contents`) calls for."""
    models = contents.models
    surface = {e for model in models for e in model.effects}
    bounces = bool(models)
    light_sampling = any(model.has_smooth for model in models) and contents.light_targets
    named = {"emission": True, "direct lighting (light sampling)": light_sampling}
    named.update({name: name in surface for name in SURFACE_EFFECTS})
    named["participating media"] = contents.media
    named["volume emission"] = contents.volume_emission
    named["volume scattering"] = "volume scattering" in surface
    named["fluorescence"] = contents.fluorescence
    named["dispersion"] = any(model.dispersive for model in models)
    named["spectral bins"] = contents.bins > 1
    simulated = tuple(name for name, on in named.items() if on)
    skipped = tuple(name for name, on in named.items() if not on)
    return Effects(bounces, light_sampling, simulated, skipped)
