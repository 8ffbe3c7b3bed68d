"""Panels: an observer's settings and its last reading (Properties > Object), the engine's render settings
(Properties > Render) and a material's overrides (Properties > Material), both when Étendue is the
engine, and the Add menu entries for observers."""

import json

import bpy

from . import overlay


class ETENDUE_PT_observer(bpy.types.Panel):
    bl_label = "Étendue Observer"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "object"

    @classmethod
    def poll(cls, context):
        return context.object is not None and context.object.etendue.observer.kind != "NONE"

    def draw(self, context):
        layout = self.layout
        settings = context.object.etendue.observer
        _props(layout, settings, "kind")
        if settings.kind == "FIBRE":
            _props(layout, settings, "radius", "acceptance_angle")
        else:
            _props(layout, settings, "width", "height")
            if settings.kind == "CCD":
                _props(layout.row(), settings, "pixels_x", "pixels_y")
        _props(layout, settings, "sampling", "samples", "quasi_random", "target_error", "time_limit")
        _props(layout.row(), settings, "band_min", "band_max")
        _props(layout, settings, "bins", "photons", "response")
        row = layout.row()
        row.operator("etendue.measure")
        row.operator("etendue.export_reading")
        if settings.reading:
            record = json.loads(settings.reading)
            for line in reading_summary(record):
                layout.label(text=line)
            for message in record.get("warnings", ()):
                layout.label(text=message, icon="ERROR")
        layout.operator("etendue.convergence")
        if settings.convergence:
            for line in convergence_summary(json.loads(settings.convergence)):
                layout.label(text=line)
            image = bpy.data.images.get(f"{context.object.name} convergence")
            if image is not None:
                layout.label(text=f"plot: image '{image.name}' (open it in the Image Editor)")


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
        _props(layout, settings, "samples", "quasi_random", "target_error", "time_limit", "seed", "max_depth")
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
    """Short lines for a stored reading: power +/- error, radiance, étendue, samples, time, sampling."""
    lines = []
    if isinstance(record.get("power_W"), float):
        lines.append(f"P = {record['power_W']:.5g} ± {record['power_error_W']:.2g} {record.get('units', 'W')}")
    if isinstance(record.get("radiance_W_m2_sr"), float):
        lines.append(f"L = {record['radiance_W_m2_sr']:.5g} ± {record['radiance_error_W_m2_sr']:.2g} W/m²/sr")
    lines.append(f"G = {record['etendue_m2_sr']:.4g} m² sr, {record['samples']} samples, {record['seconds']:.2f} s")
    lines.append(f"sampling {record['sampling']}, {record['status']}")
    if record.get("image"):
        lines.append(f"power map: image '{record['image']}'")
    return lines


def convergence_summary(rows):
    """Lines of the convergence table: efficiency and predicted times per strategy, the recommendation."""
    lines = ["strategy: efficiency 1/(σ²t), time to 1 % / 0.1 % / 0.01 %"]
    for row in rows:
        mark = " ← recommended" if row["recommended"] else ""
        lines.append(f"{row['strategy']}: {row['efficiency']:.3g}, {row['seconds_to_0.01']:.3g} / "
                     f"{row['seconds_to_0.001']:.3g} / {row['seconds_to_0.0001']:.3g} s{mark}")
    return lines


def draw_add_menu(self, context):
    layout = self.layout
    layout.separator()
    for kind, label in (("FIBRE", "Étendue Fibre"), ("PIXEL", "Étendue Pixel"), ("CCD", "Étendue CCD Array")):
        layout.operator("etendue.add_observer", text=label).kind = kind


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
