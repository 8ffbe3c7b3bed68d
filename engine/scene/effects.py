"""Which effects a compiled scene calls for: the integrator runs only those stages.

The analysis looks at what the scene holds, never at the observation's budget, and skips a stage only
when its contribution is exactly zero: with no reflecting or transmitting material no path ever
bounces (so neither bounces nor light sampling run: emitters and absorbers are seen directly); with
such materials but none with a smooth (non-delta) lobe, or no emitter that light sampling can reach,
light sampling does not run (BSDF sampling still finds every emitter, background included); a scene
whose spectra are all constant is traced with one bin; a scene without media never looks for them
(no boundary crossing, no transmittance on shadow rays). The path depth is never lowered. Dispersion
is simulated only where a dispersive material is used; elsewhere every path carries all
bins. Fluorescence runs only in scenes with a fluorescent medium.
"""

from dataclasses import dataclass

import numpy as np

SURFACE_EFFECTS = ("diffuse reflection", "specular reflection", "glossy reflection", "refraction",
                   "diffuse transmission", "transparency")


@dataclass(frozen=True)
class Effects:
    """The stages to run (booleans) and the lists of effects simulated and skipped, for readings."""

    bounces: bool
    light_sampling: bool
    simulated: tuple
    skipped: tuple


def analyse(cs):
    """The effects ``cs`` (a CompiledScene) calls for."""
    used = set(cs.material_index.tolist()) if len(cs.primitives) else set()
    models = [cs.models[m] for m in sorted(used) if cs.models[m] is not None]
    media = cs.media.present
    models += [cs.models[cs.phase_material[i]] for i in np.flatnonzero(media & cs.media.scatters)]
    surface = {e for model in models for e in model.effects}
    bounces = bool(models)
    light_sampling = any(model.has_smooth for model in models) and not cs.lights.empty
    named = {"emission": True, "direct lighting (light sampling)": light_sampling}
    named.update({name: name in surface for name in SURFACE_EFFECTS})
    named["participating media"] = bool(media.any())
    named["volume emission"] = bool((cs.media.emission.max(axis=1) > 0).any())
    named["volume scattering"] = "volume scattering" in surface
    named["fluorescence"] = bool(cs.fluorescence)
    named["dispersion"] = any(model.dispersive for model in models)
    named["spectral bins"] = cs.bins > 1
    simulated = tuple(name for name, on in named.items() if on)
    skipped = tuple(name for name, on in named.items() if not on)
    return Effects(bounces, light_sampling, simulated, skipped)
