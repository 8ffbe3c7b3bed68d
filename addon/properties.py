"""Étendue's data on Blender IDs: ``Scene.etendue``, ``Object.etendue`` (with ``.observer``), ``Material.etendue``.

Lengths are in scene units (Blender units; the engine multiplies them by ``unit_settings.scale_length``
to get metres), angles are stored in radians and shown in degrees (``subtype='ANGLE'``), wavelengths in
nm. A reading measured by the Measure operator is kept on its object as JSON (``observer.reading``), so
it is saved in the .blend, with the last few readings' totals and settings (``observer.history``).
"""

import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty,
                       StringProperty)

from ..engine.spectral.optical_data import GLASSES, METALS
from ..engine.report.plots import PlotsUnavailable
from .kinds import KINDS
from .measure import replot_power_map

OBSERVER_KINDS = [("NONE", "None", "Not an observer")] + [(name, kind.label, kind.description)
                                                            for name, kind in KINDS.items()]

SAMPLING = [
    ("AUTO", "Automatic", "Cone for fibres, cosine for pixels and CCD arrays"),
    ("CONE", "Uniform cone", "Uniform directions in the fibre's acceptance cone"),
    ("COSINE", "Cosine", "Cosine-weighted hemisphere (pixels, CCD arrays)"),
    ("UNIFORM", "Uniform hemisphere", "Uniform directions over the hemisphere (pixels, CCD arrays)"),
    ("TARGETED", "Targeted", "Aim at the emitters (projection method) mixed with the observer's own sampling"),
]


def _replot_power_map(settings, context):
    try:
        replot_power_map(settings.id_data)
    except PlotsUnavailable as error:  # an update callback cannot report to the UI: the console says it
        print(f"Étendue: {error}")


class EtendueObserverSettings(bpy.types.PropertyGroup):
    """An observer attached to an Empty; it looks along the object's local -Z axis."""

    kind: EnumProperty(name="Observer", items=OBSERVER_KINDS, default="NONE")
    radius: FloatProperty(name="Radius", description="Fibre core radius", default=0.0005, min=0.0,
                          subtype="DISTANCE", unit="LENGTH", precision=5)
    acceptance_angle: FloatProperty(name="Acceptance", description="Fibre acceptance half-angle (0, 90] deg",
                                    default=0.0872665, min=0.0, max=1.5707963267948966, subtype="ANGLE")
    width: FloatProperty(name="Width", description="Pixel or sensor width", default=0.01, min=0.0,
                         subtype="DISTANCE", unit="LENGTH", precision=5)
    height: FloatProperty(name="Height", description="Pixel or sensor height", default=0.01, min=0.0,
                          subtype="DISTANCE", unit="LENGTH", precision=5)
    # 4096 x 4096 pixels of one bin need ~3 GB; the session refuses what exceeds its memory budget.
    pixels_x: IntProperty(name="Pixels X", default=32, min=1, max=4096)
    pixels_y: IntProperty(name="Pixels Y", default=32, min=1, max=4096)
    sampling: EnumProperty(name="Sampling", items=SAMPLING, default="AUTO")
    samples: IntProperty(name="Samples", description="Samples (per pixel for CCD arrays); with a target "
                         "error, the most the run may take (the cap)", default=100_000, min=1)
    quasi_random: BoolProperty(name="Quasi-random", description="Randomised quasi-Monte Carlo: scrambled "
                               "Sobol points in independent randomisations (the error bar is their spread); "
                               "faster convergence on smooth integrands. A target error is checked when "
                               "every randomisation has 2^m points", default=False)
    randomisations: IntProperty(name="Randomisations", description="Quasi-random: independently scrambled "
                                "Sobol sequences, each taking Samples / Randomisations points per pixel. Fewer "
                                "stratify more (at 16 camera samples, 2 gave 0.79x the noise of 16) but make "
                                "a rougher error bar", default=16, min=2, max=256)
    target_error: FloatProperty(name="Target error", description="Run until this relative standard error "
                                "is reached with a trusted error bar, at most Samples samples and the time "
                                "limit (0: run all samples)", default=0.0, min=0.0, max=1.0, precision=4)
    time_limit: FloatProperty(name="Time limit", description="Stop after this many seconds (0: no limit)",
                              default=0.0, min=0.0, unit="TIME_ABSOLUTE")
    band_min: FloatProperty(name="Band min (nm)", default=380.0, min=1.0, max=1.0e5)
    band_max: FloatProperty(name="Band max (nm)", default=780.0, min=1.0, max=1.0e5)
    bins: IntProperty(name="Bins", default=40, min=1, max=10_000)
    photons: BoolProperty(name="Photons", description="Report photons/s instead of W", default=False)
    response: StringProperty(name="Response", description="Spectral response (filter x quantum efficiency) "
                             "as 'nm:value' pairs separated by commas, 0 outside the table; empty: 1",
                             default="")
    map_scale: EnumProperty(name="Map scale", description="Colour scale of a CCD's power-map plot",
                            default="AUTO", update=_replot_power_map, items=[
                                ("AUTO", "Automatic", "Logarithmic when the lit pixels span more than 100x"),
                                ("LINEAR", "Linear", "Linear from 0"),
                                ("LOG", "Logarithmic", "Logarithmic over the pixels with power (others grey)")])
    reading: StringProperty(name="Reading", description="The last reading (JSON)", default="")
    history: StringProperty(name="History", description="The last few readings' totals with their settings, "
                            "seed, samples and time (JSON list, oldest first)", default="")
    convergence: StringProperty(name="Convergence", description="The last convergence table (JSON)", default="")
    report_replicates: IntProperty(name="Replicates", description="Convergence Report: independent runs per "
                                   "sample count (their spread is the measured error)", default=8, min=8, max=256)
    report_max_samples: IntProperty(name="Largest run", description="Convergence Report: samples of the largest "
                                    "run (0: the observer's samples / 8)", default=0, min=0)
    report_points: IntProperty(name="Sample counts", description="Convergence Report: sample counts, spaced "
                               "geometrically from the largest run / 64", default=7, min=4, max=16)


class EtendueObjectSettings(bpy.types.PropertyGroup):
    """Per-object overrides for scene translation and the observer attached to the object."""

    observer: PointerProperty(type=EtendueObserverSettings)
    shape: EnumProperty(name="Shape", default="MESH", items=[
        ("MESH", "Mesh", "Trace the evaluated mesh"),
        ("SPHERE", "Sphere", "An exact sphere of the object's radius (half its largest local dimension)"),
        ("DISK", "Disk", "An exact disk in the local XY plane"),
        ("RECTANGLE", "Rectangle", "An exact rectangle in the local XY plane"),
    ])
    light_target: EnumProperty(name="Light sampling", default="AUTO", items=[
        ("AUTO", "Automatic", "Target it when it emits"),
        ("YES", "Target", "Aim light sampling at it"),
        ("NO", "Ignore", "Never aim light sampling at it (it is still seen)"),
    ])


class EtendueMaterialSettings(bpy.types.PropertyGroup):
    """Per-material overrides: the surface's scattering model and the emitted spectrum (the node tree
    gives everything that is not overridden)."""

    surface: EnumProperty(name="Surface", default="NODES", items=[
        ("NODES", "From nodes", "Scattering from the material's shader nodes"),
        ("LIBRARY_METAL", "Library metal", "A metal of measured complex index n + i k (reflection only)"),
        ("LIBRARY_GLASS", "Library glass", "A glass or crystal of Sellmeier index (dispersive)"),
        ("TABULATED", "Tabulated n, k", "A conductor of complex index n + i k given as 'nm:n:k' triples"),
    ])
    library_metal: EnumProperty(name="Metal", items=[(name, name, "") for name in METALS], default=METALS[0])
    library_glass: EnumProperty(name="Glass", items=[(name, name, "") for name in GLASSES], default=GLASSES[0])
    roughness: FloatProperty(name="Roughness", description="Blender roughness r of a library or tabulated "
                             "surface: GGX width alpha = r^2 (0: smooth)", default=0.0, min=0.0, max=1.0)
    index_table: StringProperty(name="n, k table", description="Triples 'nm:n:k' separated by commas "
                                "(vacuum nm; the band observed must lie within the table)", default="")
    emission_spectrum: EnumProperty(name="Emission spectrum", default="NODES", items=[
        ("NODES", "From nodes", "Colour and strength from the Emission / Principled nodes"),
        ("FLAT", "Flat", "A flat spectrum of the given radiance"),
        ("BLACKBODY", "Blackbody", "Planck radiance at the given temperature, times the scale"),
        ("TABULATED", "Tabulated", "Pairs 'nm:value' separated by commas, W/m^2/sr/nm"),
    ])
    radiance: FloatProperty(name="Radiance (W/m^2/sr/nm)", default=1.0, min=0.0)
    temperature: FloatProperty(name="Temperature (K)", default=3000.0, min=1.0, max=1.0e6)
    scale: FloatProperty(name="Scale", default=1.0, min=0.0)
    table: StringProperty(name="Table", default="")


class EtendueSceneSettings(bpy.types.PropertyGroup):
    """Render settings of the Étendue engine."""

    samples: IntProperty(name="Samples", description="Camera samples per pixel (with a target error, the "
                         "cap)", default=16, min=1)
    quasi_random: BoolProperty(name="Quasi-random", description="Randomised quasi-Monte Carlo: scrambled "
                               "Sobol points in independent randomisations (the error bar is their spread); "
                               "faster convergence on smooth integrands. A target error is checked when "
                               "every randomisation has 2^m points", default=False)
    randomisations: IntProperty(name="Randomisations", description="Quasi-random: independently scrambled "
                                "Sobol sequences, each taking Samples / Randomisations points per pixel. Fewer "
                                "stratify more (at 16 camera samples, 2 gave 0.79x the noise of 16) but make "
                                "a rougher error bar", default=16, min=2, max=256)
    target_error: FloatProperty(name="Target error", description="Render until this RMS relative error over "
                                "lit pixels is reached with trusted error bars, at most Samples per pixel and "
                                "the time limit (0: run all samples)", default=0.0, min=0.0, max=1.0,
                                precision=4)
    time_limit: FloatProperty(name="Time limit", description="Stop the render after this many seconds "
                              "(0: no limit)", default=0.0, min=0.0, unit="TIME_ABSOLUTE")
    seed: IntProperty(name="Seed", default=0, min=0)
    max_depth: IntProperty(name="Max depth", default=1000, min=1)
    band_min: FloatProperty(name="Band min (nm)", default=380.0, min=1.0, max=1.0e5)
    band_max: FloatProperty(name="Band max (nm)", default=780.0, min=1.0, max=1.0e5)
    bins: IntProperty(name="Bins", default=20, min=1, max=1000)  # an image holds pixels x bins values
    threads: IntProperty(name="Threads", default=2, min=1, max=256)
    batch: IntProperty(name="Rays per task", description="Rays per task (0: automatic, 32768-65536); larger "
                       "tasks amortise a cluster's per-task cost", default=0, min=0)


CLASSES = (EtendueObserverSettings, EtendueObjectSettings, EtendueMaterialSettings, EtendueSceneSettings)
_POINTERS = (
    (bpy.types.Object, EtendueObjectSettings),
    (bpy.types.Material, EtendueMaterialSettings),
    (bpy.types.Scene, EtendueSceneSettings),
)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    for owner, group in _POINTERS:
        owner.etendue = PointerProperty(type=group)


def unregister():
    for owner, _ in _POINTERS:
        del owner.etendue
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
