"""Panels: an observer's settings and its last reading (Properties > Object), the engine's render settings
(Properties > Render) and a material's overrides (Properties > Material), both when Étendue is the
engine, and the Add menu entries for observers."""

import json

import bpy

from ..addon.kinds import KINDS
from ..addon.measure import history, plot_image_name
from ..engine.report import comparison
from ..engine.report.convergence import TARGETS, interval, recommendation
from ..engine.report.plots import plus_minus
from ..engine.run.readings import describe
from . import overlay


class ETENDUE_PT_observer(bpy.types.Panel):
    bl_label = "Étendue Observer"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "object"

    @classmethod
    def poll(cls, context):
        return context.object is not None and context.object.etendue.observer.kind in KINDS

    def draw(self, context):
        layout = self.layout
        settings = context.object.etendue.observer
        kind = KINDS[settings.kind]
        _props(layout, settings, "kind")
        for item in kind.shape:
            if isinstance(item, tuple):  # one row
                _props(layout.row(), settings, *item)
            else:
                _props(layout, settings, item)
        _props(layout, settings, "sampling", "samples", "quasi_random", "randomisations", "target_error",
               "time_limit")
        _props(layout.row(), settings, "band_min", "band_max")
        _props(layout, settings, "bins", "photons", "response")
        _props(layout, settings, *kind.extra)
        row = layout.row()
        row.operator("etendue.measure")
        row.operator("etendue.export_reading")
        name = context.object.name
        if settings.reading:
            record = json.loads(settings.reading)
            for line in reading_summary(record):
                layout.label(text=line)
            for message in record.get("warnings", ()):
                layout.label(text=message, icon="ERROR")
            _plot_button(layout, name, "power" if kind.imaging else "spectrum")
        for line in history_summary(history(settings)):
            layout.label(text=line)
        _props(layout.row(), settings, "report_replicates", "report_max_samples", "report_points")
        layout.operator("etendue.convergence")
        if settings.convergence:
            for line in convergence_summary(json.loads(settings.convergence)):
                layout.label(text=line)
            _plot_button(layout, name, "convergence")


class ETENDUE_PT_render(bpy.types.Panel):
    """Render properties of the Étendue engine (shown only when it is the scene's engine)."""

    bl_label = "Étendue"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"

    @classmethod
    def poll(cls, context):
        return context.engine == "ETENDUE"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.etendue
        _props(layout, settings, "samples", "quasi_random", "randomisations", "target_error", "time_limit", "seed",
               "max_depth")
        _props(layout.row(), settings, "band_min", "band_max")
        _props(layout, settings, "bins", "threads", "batch")


class ETENDUE_PT_material(bpy.types.Panel):
    """A material's Étendue overrides: a library or tabulated surface, and the emitted spectrum."""

    bl_label = "Étendue"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "material"

    @classmethod
    def poll(cls, context):
        return context.engine == "ETENDUE" and context.material is not None

    def draw(self, context):
        layout = self.layout
        settings = context.material.etendue
        _props(layout, settings, "surface")
        surface = {"LIBRARY_METAL": ("library_metal",), "LIBRARY_GLASS": ("library_glass",),
                   "TABULATED": ("index_table",)}.get(settings.surface)
        if surface:
            _props(layout, settings, *surface, "roughness")
        _props(layout, settings, "emission_spectrum")
        spectrum = {"FLAT": ("radiance",), "BLACKBODY": ("temperature", "scale"), "TABULATED": ("table",)}
        _props(layout, settings, *spectrum.get(settings.emission_spectrum, ()))


def _props(layout, settings, *names):
    """Draw ``settings``' properties ``names`` one under the other (or side by side in a row)."""
    for name in names:
        layout.prop(settings, name)


def reading_summary(record):
    """Short lines for a stored reading: power +/- error, radiance, étendue, samples, time, sampling, and
    how the run went (complete or partial and why, the target reached or not with the forecast, an
    error bar that cannot be trusted is flagged; an unknown error reads "unknown")."""
    lines = []
    if isinstance(record.get("power_W"), float):
        lines.append(f"P = {plus_minus(record['power_W'], record.get('power_error_W'), record.get('units', 'W'))}")
    elif record.get("power_note"):
        lines.append(f"P unavailable: {record['power_note']}")
    if isinstance(record.get("radiance_W_m2_sr"), float):
        lines.append(f"L = {plus_minus(record['radiance_W_m2_sr'], record.get('radiance_error_W_m2_sr'), 'W/m²/sr')}")
    lines.append(f"G = {record['etendue_m2_sr']:.4g} m² sr, {record['samples']} samples, {record['seconds']:.2f} s")
    lines.append(f"sampling {record['sampling']}, {record['status']}")
    if "stopped_by" in record:  # readings stored before issue 17 lack it
        lines.append(describe(record))
    if record.get("image"):
        lines.append(f"power map: image '{record['image']}'")
    return lines


def _plot_button(layout, object_name, kind):
    """A button opening the object's plot ``kind`` in an Image Editor, if the plot exists."""
    image = plot_image_name(object_name, kind)
    if image in bpy.data.images:
        text = {"spectrum": "Spectrum Plot", "power": "Power Map Plot", "convergence": "Convergence Plot"}[kind]
        layout.operator("etendue.show_plot", text=text, icon="IMAGE_DATA").image = image


def history_summary(entries):
    """Lines comparing the last reading with the one before it (:mod:`etendue.engine.report.comparison`:
    totals, difference +/- combined sigma, z, flagged beyond 3 sigma; the settings that changed) and
    the kept readings' totals, newest first."""
    if len(entries) < 2:
        return []
    before, last = entries[-2], entries[-1]
    lines = [f"Last vs previous reading ({before.get('time', '?')}):"]
    lines += comparison.difference(before, last, ("the previous", "the last")).parts()
    changes = comparison.changed_settings(before.get("settings", {}), last.get("settings", {}))
    lines += [f"changed {change}" for change in changes] or ["no setting changed"]
    lines.append(f"History (last {len(entries)}):")
    for entry in reversed(entries):
        quantity, value, error, units = comparison.band_total(entry)
        lines.append(f"{entry.get('time', '?')}: seed {entry.get('seed')}, {entry.get('samples')} samples, "
                     f"{quantity} = {plus_minus(value, error, units)}, {entry.get('status')}")
    return lines


def convergence_summary(rows):
    """Lines of the convergence table: per strategy its status and slope, efficiency and predicted
    times to 1 % / 0.1 % / 0.01 % with their 95 % ranges (asymptotic strategies), or why it is
    pre-asymptotic; then the verdict (:func:`etendue.engine.report.convergence.recommendation`)."""
    lines = ["strategy: slope, efficiency 1/(σ²t), time to 1 % / 0.1 % / 0.01 % (95 % ranges)"]
    for row in rows:
        mark = " ← recommended" if row["recommended"] else ""
        slope = "" if row["slope"] is None else f", slope {interval(row, 'slope', '+.2f')}"
        lines.append(f"{row['strategy']}: {row['status']}{slope}{mark}")
        if row["status"] == "asymptotic":
            times = " / ".join(interval(row, f"seconds_to_{e:g}", ".2g") for e in TARGETS)
            lines.append(f"    efficiency {interval(row, 'efficiency', '.2g')}, {times} s")
        lines.extend(f"    {reason}" for reason in row["reason"].split("; ") if reason)
    lines.append(recommendation(rows))
    return lines


def draw_add_menu(self, context):
    layout = self.layout
    layout.separator()
    for name, kind in KINDS.items():
        layout.operator("etendue.add_observer", text=kind.menu).kind = name


CLASSES = (ETENDUE_PT_observer, ETENDUE_PT_render, ETENDUE_PT_material)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.VIEW3D_MT_add.append(draw_add_menu)
    overlay.register()


def unregister():
    overlay.unregister()
    bpy.types.VIEW3D_MT_add.remove(draw_add_menu)
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
