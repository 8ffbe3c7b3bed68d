"""The extension in Blender (bpy as a module): registration, properties, observers as objects, Measure,
the readings' plots and history."""

import json
import math

import bpy
import numpy as np
import pytest

import etendue


def test_register_unregister_twice_leaves_no_trace(extension):
    """register/unregister can repeat in one process; after unregister nothing of ours remains.

    The session fixture keeps the extension registered: unregister it here, check, and register again.
    """
    for _ in range(2):
        etendue.unregister()
        assert not hasattr(bpy.types.Object, "etendue")
        assert not hasattr(bpy.types.Scene, "etendue")
        assert not hasattr(bpy.ops.etendue, "measure") or "measure" not in dir(bpy.ops.etendue)
        etendue.register()
        assert hasattr(bpy.types.Object, "etendue")
        assert "measure" in dir(bpy.ops.etendue)


def _emitting_sphere(material, location=(0.0, 0.0, 0.0), radius=0.1):
    """A UV sphere overridden by an exact sphere, with ``material`` (Blender units)."""
    bpy.ops.mesh.primitive_uv_sphere_add(radius=radius, location=location)
    sphere = bpy.context.object
    sphere.etendue.shape = "SPHERE"
    sphere.data.materials.append(material)
    return sphere


def _fibre(scene, location=(0.0, 0.0, 2.0), samples=50_000):
    bpy.context.scene.cursor.location = location
    bpy.ops.etendue.add_observer(kind="FIBRE")
    fibre = bpy.context.object
    settings = fibre.etendue.observer
    settings.radius = 1e-3
    settings.acceptance_angle = np.radians(5.0)
    settings.sampling = "TARGETED"
    settings.samples = samples
    settings.band_min, settings.band_max, settings.bins = 380.0, 780.0, 4
    return fibre


def test_add_observer_at_cursor(blank):
    """Add > Étendue Fibre creates an Empty at the 3D cursor carrying the observer settings."""
    blank.cursor.location = (1.0, 2.0, 3.0)
    bpy.ops.etendue.add_observer(kind="PIXEL")
    obj = bpy.context.object
    assert obj.type == "EMPTY" and obj.etendue.observer.kind == "PIXEL"
    assert tuple(obj.location) == pytest.approx((1.0, 2.0, 3.0))


def test_measure_fibre_reads_emitting_sphere_and_keeps_reading(blank, emission_material, tmp_path):
    """A fibre 2 m above a white Emission sphere of strength S reads P = pi R^2 (S/400) dlambda Omega_face.

    Emission strength S (band-less, W/m^2/sr) becomes S/400 per nm over 380-780 nm. The sphere
    (R = 0.1 m, 2.87 deg) lies inside the 5 deg acceptance from every point of the r = 1 mm face, so it
    acts as a point source of intensity pi R^2 L: P = pi R^2 L dlambda 2 pi (1 - h / sqrt(h^2 + r^2)),
    with L dlambda = S over the full band. The reading is stored on the object as JSON and survives a
    save and reload of the .blend.
    """
    _emitting_sphere(emission_material(400.0))
    fibre = _fibre(blank)
    assert bpy.ops.etendue.measure() == {"FINISHED"}
    record = json.loads(fibre.etendue.observer.reading)
    h, r, R = 2.0, 1e-3, 0.1
    expected = np.pi * R**2 * 400.0 * 2 * np.pi * (1 - h / np.hypot(h, r))
    assert record["status"] == "complete" and record["kind"] == "fibre"
    assert abs(record["power_W"] - expected) < 4 * record["power_error_W"]
    path, name = tmp_path / "scene.blend", fibre.name
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=str(path))
    reloaded = bpy.data.objects[name]
    assert json.loads(reloaded.etendue.observer.reading)["power_W"] == record["power_W"]
    assert reloaded.etendue.observer.acceptance_angle == pytest.approx(np.radians(5.0))


def test_bad_observer_parameter_is_refused_and_keeps_old_reading(blank, emission_material):
    """A zero radius is refused with a message naming it; the previous reading is not overwritten."""
    _emitting_sphere(emission_material(400.0))
    fibre = _fibre(blank, samples=20_000)
    bpy.ops.etendue.measure()
    before = fibre.etendue.observer.reading
    fibre.etendue.observer.radius = 0.0
    from etendue.addon.measure import measure

    results = measure(bpy.context.evaluated_depsgraph_get())
    assert results[0].error is not None and "radius" in results[0].error
    assert fibre.etendue.observer.reading == before


def test_cancelled_measurement_keeps_partial_reading(blank, emission_material):
    """Cancelling through the session's token keeps what was merged, stored and marked partial."""
    from etendue import engine
    from etendue.addon.measure import measure

    _emitting_sphere(emission_material(400.0))
    fibre = _fibre(blank, samples=10**9)
    token = engine.CancelToken()

    def progress(name, p):
        if p.samples_done >= 100_000:
            token.cancel()

    results = measure(bpy.context.evaluated_depsgraph_get(), progress=progress, cancel=token)
    record = json.loads(fibre.etendue.observer.reading)
    assert results[0].record["status"] == "partial" == record["status"]
    assert 100_000 <= record["samples"] < 10**9 and record["power_W"] > 0


def _half_plane_ccd(scene, emission_material, samples):
    """A 4 x 4 CCD (20 mm square, 1 bin) at the origin, 0.1 mm above the edge of a plane of Emission
    strength 400 covering y > 0."""
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0.0, 5.0, -1e-4))
    bpy.context.object.scale = (10.0, 10.0, 1.0)
    bpy.context.object.data.materials.append(emission_material(400.0))
    scene.cursor.location = (0.0, 0.0, 0.0)
    bpy.ops.etendue.add_observer(kind="CCD")
    ccd = bpy.context.object
    settings = ccd.etendue.observer
    settings.width = settings.height = 0.02
    settings.pixels_x = settings.pixels_y = 4
    settings.samples, settings.bins = samples, 1
    return ccd


def test_ccd_power_map_goes_to_an_image_the_right_way_up(blank, emission_material):
    """A CCD 0.1 mm above the edge of an emitting half-plane (y > 0): its top rows are lit.

    Each pixel sees the hemisphere below; over y > 0 that is almost all emitter (P ~ pi A L dlambda),
    over y < 0 almost none. The map lands in the image "CCD power" (R = power) with Blender's rows
    bottom to top, so the image's top rows (last in Blender's order) must hold the bright pixels.
    """
    settings = _half_plane_ccd(blank, emission_material, samples=2000).etendue.observer
    assert bpy.ops.etendue.measure() == {"FINISHED"}
    record = json.loads(settings.reading)
    image = bpy.data.images[record["image"]]
    power = np.asarray(image.pixels[:]).reshape(4, 4, 4)[::-1, :, 0]  # back to row 0 = top
    full = np.pi * (0.02 / 4) ** 2 * 400.0
    assert np.all(power[:2] > 0.9 * full) and np.all(power[2:] < 0.1 * full)
    assert record["power_W"] == pytest.approx(power.sum(), rel=1e-5)


def test_ccd_power_map_goes_from_the_reading_to_the_image_and_the_exr(blank, emission_material):
    """The CCD's maps come straight from its Reading: the Measurement's power map (the channels the
    command line writes as the EXR) and the float image's R, G, B hold the reading's power, error and
    samples (the image to float32, its precision and the EXR's), NaN where the error is unknown."""
    from etendue.addon.measure import measure

    _half_plane_ccd(blank, emission_material, samples=200)
    [m] = measure(bpy.context.evaluated_depsgraph_get())
    reading = m.reading
    wanted = {"power": reading.power_W, "power_error": reading.power_error_W, "samples": reading.pixel_samples}
    assert list(m.power_map) == list(wanted)  # the EXR's channels, in order
    rgba = np.asarray(bpy.data.images[m.record["image"]].pixels[:], dtype=np.float32).reshape(4, 4, 4)[::-1]
    for channel, name in enumerate(wanted):
        expected = np.asarray(wanted[name], dtype=np.float64)
        np.testing.assert_array_equal(np.asarray(m.power_map[name], dtype=np.float64), expected)
        np.testing.assert_array_equal(rgba[..., channel], expected.astype(np.float32))  # row 0 = top
    assert np.all(reading.pixel_samples == 200) and float(np.sum(reading.power_W)) > 0


def test_export_reading_writes_json_and_csv(blank, emission_material, tmp_path):
    """Export writes the stored record as JSON and its spectrum (one row per bin) as CSV."""
    _emitting_sphere(emission_material(400.0))
    fibre = _fibre(blank, samples=20_000)
    bpy.ops.etendue.measure()
    bpy.context.view_layer.objects.active = fibre
    assert bpy.ops.etendue.export_reading(filepath=str(tmp_path / "fibre.json")) == {"FINISHED"}
    record = json.loads((tmp_path / "fibre.json").read_text())
    assert record == json.loads(fibre.etendue.observer.reading)
    rows = (tmp_path / "fibre.csv").read_text().splitlines()
    assert len(rows) == 1 + record["bins"]
    spectral = np.array([float(r.split(",")[1]) for r in rows[1:]])
    np.testing.assert_allclose(spectral, record["spectral_power_W_nm"], rtol=1e-15)


def test_reading_summary_lines(blank, emission_material):
    """The observer panel's summary shows power +/- error, radiance, étendue, samples, time, sampling."""
    from etendue.panels import reading_summary

    _emitting_sphere(emission_material(400.0))
    fibre = _fibre(blank, samples=20_000)
    bpy.ops.etendue.measure()
    lines = reading_summary(json.loads(fibre.etendue.observer.reading))
    assert lines[0].startswith("P = ") and "±" in lines[0] and lines[1].startswith("L = ")
    assert "20000 samples" in lines[2] and "targeted" in lines[3]


def test_outline_is_to_scale(blank):
    """The drawn aperture has the observer's size and the cone its acceptance half-angle.

    Fibre: aperture points at distance r from the axis; cone rim at angle theta_max from -Z.
    Pixel: rectangle corners at (+-w/2, +-h/2); the acceptance fan opens to 90 deg.
    """
    from etendue.addon.outline import outline

    bpy.ops.etendue.add_observer(kind="FIBRE")
    settings = bpy.context.object.etendue.observer
    settings.radius, settings.acceptance_angle = 2e-3, np.radians(12.0)
    segments = outline(settings, length=1.0)
    aperture = segments[:48, 0]
    # Blender stores float properties in single precision: compare with the stored values.
    np.testing.assert_allclose(np.hypot(aperture[:, 0], aperture[:, 1]), settings.radius, rtol=1e-12)
    rim = segments[48:96, 0]
    angle = np.arctan2(np.hypot(rim[:, 0], rim[:, 1]), -rim[:, 2])
    np.testing.assert_allclose(angle, settings.acceptance_angle, rtol=1e-12)
    bpy.ops.etendue.add_observer(kind="PIXEL")
    pixel = bpy.context.object.etendue.observer
    pixel.width, pixel.height = 0.02, 0.01
    corners = outline(pixel, length=1.0)[:4, 0]
    np.testing.assert_allclose(np.abs(corners[:, :2]), [[pixel.width / 2, pixel.height / 2]] * 4, rtol=1e-12)


def test_observer_response_and_photon_units(blank, emission_material):
    """A response table R(lambda) = 0.5 flat over 380-780 nm halves the power; a bad table is refused.

    The emission is flat, so P_R = 0.5 P exactly in expectation; with the same seed the two runs see the
    same paths and differ only by the factor (relative 1e-12). Photons: each bin's photon rate is the
    bin average of P(lambda) lambda / (h c), which for a flat spectrum over 380-780 nm totals
    P_W * 580 nm / (h c) (the band's mean wavelength).
    """
    from etendue.addon.measure import measure

    _emitting_sphere(emission_material(400.0))
    fibre = _fibre(blank, samples=20_000)
    settings = fibre.etendue.observer
    plain = measure(bpy.context.evaluated_depsgraph_get())[0].record
    settings.response = "380:0.5, 780:0.5"
    halved = measure(bpy.context.evaluated_depsgraph_get())[0].record
    assert halved["power_W"] == pytest.approx(0.5 * plain["power_W"], rel=1e-12)
    settings.response = ""
    settings.photons = True
    photons = measure(bpy.context.evaluated_depsgraph_get())[0].record
    assert photons["units"] == "photons/s"
    assert photons["power_W"] == pytest.approx(plain["power_W"] * 580e-9 / (6.62607015e-34 * 299792458.0),
                                               rel=1e-9)
    settings.photons = False
    settings.response = "380:-1, 780:1"
    failed = measure(bpy.context.evaluated_depsgraph_get())[0]
    assert failed.error is not None and "response" in failed.error


def test_scene_without_emitter_is_refused_with_a_message(blank):
    """Measuring a scene with no emitter reports an error instead of reading 0 +/- 0."""
    from etendue.addon.measure import measure

    bpy.ops.mesh.primitive_cube_add()
    _fibre(blank)
    results = measure(bpy.context.evaluated_depsgraph_get())
    assert results[0].error is not None and "no emitter" in results[0].error


def test_convergence_button_keeps_table_and_plot(blank, emission_material):
    """The Convergence Report operator stores the table on the observer (one row per strategy x
    plain/RQMC, each with its status, at most one recommended) and the plot as a packed image
    datablock; the panel's summary ends with the verdict. The sphere lies inside the acceptance from
    every point of the face, so targeted sampling sees a smooth integrand: asymptotic, with forecasts.
    The observer's report settings are used: 9 replicates per point, the largest run 4,096 samples."""
    from etendue.engine.report.convergence import recommendation
    from etendue.panels import convergence_summary

    _emitting_sphere(emission_material(400.0))
    fibre = _fibre(blank, samples=16_384)
    settings = fibre.etendue.observer
    settings.report_replicates, settings.report_max_samples, settings.report_points = 9, 4096, 7
    bpy.context.view_layer.objects.active = fibre
    assert bpy.ops.etendue.convergence() == {"FINISHED"}
    rows = json.loads(fibre.etendue.observer.convergence)
    assert all((r["replicates"], r["samples"]) == (9, 4096) for r in rows)
    assert [r["strategy"] for r in rows] == ["cone", "cone + RQMC", "targeted", "targeted + RQMC"]
    assert all(r["status"] in ("asymptotic", "pre-asymptotic") for r in rows)
    assert sum(r["recommended"] for r in rows) <= 1
    targeted = rows[2]
    assert targeted["status"] == "asymptotic" and targeted["slope_low"] <= -0.5 <= targeted["slope_high"]
    assert 0 < targeted["seconds_to_0.01"] < targeted["seconds_to_0.0001"]
    image = bpy.data.images[f"{fibre.name} convergence"]
    assert image.packed_file is not None and image.size[0] > 0
    lines = convergence_summary(rows)
    assert lines[-1] == recommendation(rows)
    assert sum(line.startswith(("cone", "targeted")) for line in lines) == 4


class _OperatorProperties:
    """Records the properties a panel sets on an operator button, which must be the operator's."""

    def __init__(self, rna, log):
        object.__setattr__(self, "rna", rna)
        object.__setattr__(self, "log", log)

    def __setattr__(self, name, value):
        assert name in self.rna.properties, f"{self.rna.identifier} has no property {name!r}"
        self.log.append((name, value))


class _Layout:
    """Records what a panel draws (bpy-as-module has no UI to draw into)."""

    def __init__(self, log):
        self.log = log

    def prop(self, data, name):
        assert name in data.bl_rna.properties, f"{type(data).__name__} has no property {name!r}"
        self.log.append(name)

    def row(self):
        return self

    def separator(self):
        pass

    def operator(self, idname, text=None, icon="NONE"):
        module, name = idname.split(".")
        assert name in dir(getattr(bpy.ops, module)), idname
        self.log.append(idname)
        return _OperatorProperties(getattr(getattr(bpy.ops, module), name).get_rna_type(), self.log)

    def label(self, text=""):
        self.log.append(text)


def test_panels_draw_existing_properties_and_operators(blank, emission_material):
    """The observer, render and material panels draw only properties and operators that exist, for each
    kind of observer, surface override and emission spectrum."""
    from types import SimpleNamespace

    from etendue.panels import ETENDUE_PT_material, ETENDUE_PT_observer, ETENDUE_PT_render

    _emitting_sphere(emission_material(400.0))
    fibre = _fibre(blank, samples=20_000)
    bpy.ops.etendue.measure()
    for kind in ("FIBRE", "PIXEL", "CCD"):
        fibre.etendue.observer.kind = kind
        log = []
        ETENDUE_PT_observer.draw(SimpleNamespace(layout=_Layout(log)), SimpleNamespace(object=fibre))
        assert "etendue.measure" in log and "sampling" in log and any(line.startswith("P = ") for line in log)
    log = []
    ETENDUE_PT_render.draw(SimpleNamespace(layout=_Layout(log)), SimpleNamespace(scene=blank))
    assert {"samples", "target_error", "bins", "threads"} <= set(log)
    material = emission_material(1.0)
    for surface, spectrum, shown in (("LIBRARY_METAL", "FLAT", {"library_metal", "roughness", "radiance"}),
                                     ("LIBRARY_GLASS", "BLACKBODY", {"library_glass", "temperature", "scale"}),
                                     ("TABULATED", "TABULATED", {"index_table", "table"}),
                                     ("NODES", "NODES", {"surface", "emission_spectrum"})):
        material.etendue.surface, material.etendue.emission_spectrum = surface, spectrum
        log = []
        ETENDUE_PT_material.draw(SimpleNamespace(layout=_Layout(log)), SimpleNamespace(material=material))
        assert shown <= set(log), (surface, log)


def test_rays_per_task_and_quasi_random_reach_the_sessions(blank, emission_material):
    """Scene.etendue.batch (the command line's --batch) sets the Sessions' rays per task (0: the
    engine's automatic choice), and an observer's Quasi-random option its RQMC sampling (16
    randomisations unless its Randomisations says otherwise), with a target error too."""
    from etendue.addon.measure import prepare

    _emitting_sphere(emission_material(400.0))
    fibre = _fibre(blank)
    [job], failed = prepare(bpy.context.evaluated_depsgraph_get())
    assert not failed and job.session.batch == 65536 and not job.session.quasi_random
    blank.etendue.batch = 4096
    fibre.etendue.observer.quasi_random = True
    [job], _ = prepare(bpy.context.evaluated_depsgraph_get())
    assert job.session.batch == 4096 and job.session.quasi_random and job.session.randomisations == 16
    fibre.etendue.observer.target_error, fibre.etendue.observer.randomisations = 0.01, 4
    [job], _ = prepare(bpy.context.evaluated_depsgraph_get())
    assert job.session.quasi_random and job.target_error == pytest.approx(0.01) and job.session.randomisations == 4


def test_cancelled_ccd_stores_per_pixel_samples_and_no_biased_total(blank, emission_material):
    """A CCD measurement cancelled after its first task: the power image's B channel holds each pixel's
    samples (the tiles of the tasks that ran have all 256, the rest, most of them, none: 16 tasks of 4
    pixels, at most the runner's window of 4 in flight), the stored total is null with the reason,
    and the panel says so and that the run was cancelled."""
    from etendue.addon.measure import measure
    from etendue.engine import CancelToken
    from etendue.panels import reading_summary

    _emitting_sphere(emission_material(400.0), location=(0.0, 0.0, -1.0), radius=0.5)
    blank.cursor.location = (0.0, 0.0, 0.0)
    bpy.ops.etendue.add_observer(kind="CCD")
    settings = bpy.context.object.etendue.observer
    settings.pixels_x = settings.pixels_y = 8
    settings.samples, settings.bins = 256, 1
    blank.etendue.batch, blank.etendue.threads = 1024, 2
    token = CancelToken()
    (outcome,) = measure(bpy.context.evaluated_depsgraph_get(), progress=lambda name, p: token.cancel(),
                         cancel=token)
    record = json.loads(settings.reading)
    samples = np.asarray(bpy.data.images[record["image"]].pixels[:]).reshape(8, 8, 4)[::-1, :, 2]
    assert np.array_equal(samples, outcome.reading.pixel_samples)
    assert set(np.unique(samples)) == {0, 256} and np.count_nonzero(samples) <= 16
    assert record["power_W"] is None and "pixels have no sample" in record["power_note"]
    assert (record["status"], record["stopped_by"]) == ("partial", "cancel")
    lines = reading_summary(record)
    assert lines[0].startswith("P unavailable: ") and any(line.startswith("partial (cancelled)") for line in lines)


def test_panel_flags_a_target_not_reached_with_its_forecast(blank, emission_material):
    """A 0.01 % target with a 2,000-sample cap: the panel's lines say the target was not reached, why (the
    cap) and the forecast; an error bar that cannot be trusted is flagged."""
    from etendue.panels import reading_summary

    _emitting_sphere(emission_material(400.0))
    fibre = _fibre(blank, samples=2000)
    fibre.etendue.observer.target_error = 1e-4
    bpy.ops.etendue.measure()
    record = json.loads(fibre.etendue.observer.reading)
    assert record["target_reached"] is False and record["samples_to_target"] > 0
    line = next(line for line in reading_summary(record) if line.startswith("target "))
    assert "not reached" in line and "stopped at the cap of 2,000 samples before reaching the target" in line
    record.update(error_trusted=False)
    assert reading_summary(record)[-1].endswith("[error bar not trusted]")


def test_measure_draws_the_spectrum_and_keeps_a_bounded_history(blank, emission_material):
    """Measure packs "<object> spectrum" (a PNG of the plot; the Measurement holds the same bytes); the
    history keeps the last HISTORY readings with their seed, samples, time and settings; the panel's
    lines compare the last two: d = P_2 - P_1, sigma = sqrt(s_1^2 + s_2^2) and z computed here, and
    name the settings that changed (seed 0 -> 1, samples 4000 -> 8000)."""
    from etendue.addon.measure import HISTORY, history, measure
    from etendue.panels import history_summary

    _emitting_sphere(emission_material(400.0))
    fibre = _fibre(blank, samples=4000)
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
    from etendue.addon.measure import replot_power_map
    from etendue.engine.report import plots

    ccd = _half_plane_ccd(blank, emission_material, samples=500)
    settings = ccd.etendue.observer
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
    fibre = _fibre(blank, samples=4000)
    bpy.ops.etendue.measure()
    name = f"{fibre.name} spectrum"
    area = bpy.context.window.screen.areas[0]
    area.type = "IMAGE_EDITOR"
    assert bpy.ops.etendue.show_plot(image=name) == {"FINISHED"}
    assert area.spaces.active.image.name == name
    with pytest.raises(RuntimeError, match="no image 'nothing': measure the observer first"):
        bpy.ops.etendue.show_plot(image="nothing")
    log = []
    ETENDUE_PT_observer.draw(SimpleNamespace(layout=_Layout(log)), SimpleNamespace(object=fibre))
    assert log[log.index("etendue.show_plot") + 1] == ("image", name)


def test_observer_kinds_come_from_one_table(blank):
    """Each kind of addon/kinds.py reaches every place that shows or builds observers: its Kind menu item,
    its Add menu entry (adding an Empty of that kind), its panel's aperture properties, its outline and
    its engine observer (the classes and properties written out here, not read from the table)."""
    from types import SimpleNamespace

    from etendue import engine as et
    from etendue.addon.kinds import KINDS
    from etendue.addon.observers import engine_observer
    from etendue.addon.outline import outline
    from etendue.addon.properties import EtendueObserverSettings
    from etendue.panels import ETENDUE_PT_observer, draw_add_menu

    expected = {"FIBRE": (et.Fibre, ["radius", "acceptance_angle"], 48), "PIXEL": (et.Pixel, ["width", "height"], 4),
                "CCD": (et.CCDArray, ["width", "height", "pixels_x", "pixels_y", "map_scale"], 4)}
    kinds = EtendueObserverSettings.bl_rna.properties["kind"].enum_items
    assert [item.identifier for item in kinds] == ["NONE", *expected]
    log = []
    draw_add_menu(SimpleNamespace(layout=_Layout(log)), None)
    assert log == [entry for name in expected for entry in ("etendue.add_observer", ("kind", name))]
    for name, (engine_class, shown, aperture_points) in expected.items():
        bpy.ops.etendue.add_observer(kind=name)
        obj = bpy.context.object
        assert obj.etendue.observer.kind == name and obj.name.startswith(KINDS[name].label)
        log = []
        ETENDUE_PT_observer.draw(SimpleNamespace(layout=_Layout(log)), SimpleNamespace(object=obj))
        props = [entry for entry in log if isinstance(entry, str) and entry in
                 ("radius", "acceptance_angle", "width", "height", "pixels_x", "pixels_y", "map_scale")]
        assert props == shown, name
        segments = outline(obj.etendue.observer)
        assert len(segments) == aperture_points + 48 + 4  # aperture loop, acceptance rim, four generators
        assert type(engine_observer(obj.etendue.observer, obj.matrix_world, 1.0)) is engine_class
