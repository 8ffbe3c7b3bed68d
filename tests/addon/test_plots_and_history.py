"""Readings you can look at, in Blender: each Measure draws its plot into a packed image on the object,
the object keeps a short history, the panel compares the last two readings, Show Plot opens an image."""

import json
import math

import bpy
import numpy as np
import pytest

from etendue.addon.measure import HISTORY, history, replot_power_map
from etendue.engine import plots
from etendue.panels import history_summary


def _emitting_sphere(material):
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.1, location=(0.0, 0.0, 0.0))
    sphere = bpy.context.object
    sphere.etendue.shape = "SPHERE"
    sphere.data.materials.append(material)


def _fibre(samples=4000):
    bpy.context.scene.cursor.location = (0.0, 0.0, 2.0)
    bpy.ops.etendue.add_observer(kind="FIBRE")
    fibre = bpy.context.object
    settings = fibre.etendue.observer
    settings.radius, settings.acceptance_angle, settings.sampling = 1e-3, np.radians(5.0), "TARGETED"
    settings.samples, settings.bins = samples, 4
    return fibre


def test_measure_draws_the_spectrum_and_keeps_a_bounded_history(blank, emission_material):
    """Measure packs "<object> spectrum" (a PNG of the plot; the Measurement holds the same bytes); the
    history keeps the last HISTORY readings with their seed, samples, time and settings; the panel's
    lines compare the last two: d = P_2 - P_1, sigma = sqrt(s_1^2 + s_2^2) and z computed here, and
    name the settings that changed (seed 0 -> 1, samples 4000 -> 8000)."""
    from etendue.addon.measure import measure

    _emitting_sphere(emission_material(400.0))
    fibre = _fibre()
    [first] = measure(bpy.context.evaluated_depsgraph_get())
    image = bpy.data.images[f"{fibre.name} spectrum"]
    assert image.packed_file is not None and tuple(image.size) == (700, 420)  # 7 x 4.2 in at 100 dpi
    assert first.plot.kind == "spectrum" and bytes(image.packed_file.data) == first.plot.png
    assert history_summary(history(fibre.etendue.observer)) == []  # nothing to compare with yet
    blank.etendue.seed = 1
    fibre.etendue.observer.samples = 8000
    [second] = measure(bpy.context.evaluated_depsgraph_get())
    entries = history(fibre.etendue.observer)
    assert [(e["seed"], e["samples"], e["settings"]["samples"]) for e in entries] == [(0, 4000, 4000), (1, 8000, 8000)]
    assert entries[-1]["power_W"] == second.record["power_W"] and "spectral_power_W_nm" not in entries[-1]
    a, b = first.record, second.record
    z = (b["power_W"] - a["power_W"]) / math.hypot(a["power_error_W"], b["power_error_W"])
    lines = history_summary(entries)
    assert lines[0] == f"Last vs previous reading ({entries[0]['time']}):"
    assert lines[3] == f"z = {z:+.2f}" + ("  <-- |z| > 3" if abs(z) > 3 else "")
    assert "changed samples: 4000 -> 8000" in lines and "changed seed: 0 -> 1" in lines
    assert lines[-2].startswith(f"{entries[-1]['time']}: seed 1, 8000 samples, P = ")
    for seed in range(2, 2 + HISTORY):
        blank.etendue.seed = seed
        measure(bpy.context.evaluated_depsgraph_get())
    entries = history(fibre.etendue.observer)
    assert [e["seed"] for e in entries] == list(range(2, 2 + HISTORY))


def test_ccd_power_map_plot_and_its_scale_switch(blank, emission_material):
    """A 4 x 4 CCD's reading packs "<object> power map" (the plot of its float image "<object> power",
    pixel size 5 mm in the stored record); switching Map scale to Linear redraws it from the float
    image, as the plot module draws those maps on a linear scale."""
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0.0, 5.0, -1e-4))
    bpy.context.object.scale = (10.0, 10.0, 1.0)
    bpy.context.object.data.materials.append(emission_material(400.0))
    bpy.ops.etendue.add_observer(kind="CCD")
    ccd = bpy.context.object
    settings = ccd.etendue.observer
    settings.width = settings.height = 0.02
    settings.pixels_x = settings.pixels_y = 4
    settings.samples, settings.bins = 500, 1
    assert bpy.ops.etendue.measure() == {"FINISHED"}
    record = json.loads(settings.reading)
    assert record["pixel_size_m"] == pytest.approx([0.005, 0.005])
    logged = bytes(bpy.data.images[f"{ccd.name} power map"].packed_file.data)
    settings.map_scale = "LINEAR"  # the update redraws the plot
    linear = bytes(bpy.data.images[f"{ccd.name} power map"].packed_file.data)
    rgba = np.asarray(bpy.data.images[record["image"]].pixels[:], dtype=np.float64).reshape(4, 4, 4)[::-1]
    expected = plots.png(plots.power_map_figure(record, rgba[..., 0], rgba[..., 1], record["pixel_size_m"], "linear"))
    assert linear == expected != logged
    assert replot_power_map(bpy.data.objects.new("not a CCD", None)) is None


def test_show_plot_opens_the_image_in_an_image_editor(blank, emission_material):
    """Show Plot puts the plot into an open Image Editor; without an image it names the image it lacks;
    the panel draws a button for it."""
    from types import SimpleNamespace

    from etendue.panels import ETENDUE_PT_observer

    _emitting_sphere(emission_material(400.0))
    fibre = _fibre()
    bpy.ops.etendue.measure()
    name = f"{fibre.name} spectrum"
    area = bpy.context.window.screen.areas[0]
    area.type = "IMAGE_EDITOR"
    assert bpy.ops.etendue.show_plot(image=name) == {"FINISHED"}
    assert area.spaces.active.image.name == name
    with pytest.raises(RuntimeError, match="no image 'nothing': measure the observer first"):
        bpy.ops.etendue.show_plot(image="nothing")
    buttons = []

    class Layout:  # records the buttons (bpy-as-module has no UI to draw into)
        def __getattr__(self, name):
            return lambda *args, **kwargs: None

        def row(self):
            return self

        def operator(self, idname, text=None, icon="NONE"):
            buttons.append(SimpleNamespace(idname=idname, text=text))
            return buttons[-1]

    ETENDUE_PT_observer.draw(SimpleNamespace(layout=Layout()), SimpleNamespace(object=fibre))
    [button] = [b for b in buttons if b.idname == "etendue.show_plot"]
    assert (button.text, button.image) == ("Spectrum Plot", name)
