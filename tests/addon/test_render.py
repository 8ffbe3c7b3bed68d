"""F12 through the ETENDUE render engine: passes, EXR output, orientation, cancellation, errors."""

import bpy
import numpy as np
import pytest


def _camera_scene(scene, material, plane_y=0.0, size=(16, 12), samples=4):
    """A camera at the origin looking down -Z at an emitting plane 5 m away filling y >= ``plane_y``."""
    bpy.ops.object.camera_add(location=(0, 0, 0), rotation=(0, 0, 0))
    scene.camera = bpy.context.object
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0.0, plane_y + 50.0, -5.0))
    plane = bpy.context.object
    plane.scale = (100.0, 100.0, 1.0)
    plane.data.materials.append(material)
    scene.render.engine = "ETENDUE"
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.etendue.samples = samples
    scene.etendue.bins = 4


def _render_exr(scene, path):
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):  # Blender 5.x: choose the multilayer medium first
        settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    assert path.exists(), "the render wrote no file (the operator's FINISHED is not evidence)"
    bpy.utils.expose_bundled_modules()
    import OpenImageIO as oiio

    channels = {}
    reader = oiio.ImageInput.open(str(path))
    subimage = 0
    while reader.seek_subimage(subimage, 0):
        spec = reader.spec()
        pixels = reader.read_image(subimage, 0, 0, spec.nchannels, "float")
        for k, name in enumerate(spec.channelnames):
            channels[name] = np.asarray(pixels)[..., k]
        subimage += 1
    reader.close()
    return channels


def _channel(channels, suffix):
    names = [n for n in channels if n.endswith(suffix)]
    assert names, f"no channel ending in {suffix!r} among {sorted(channels)}"
    return channels[names[0]]


def test_f12_of_uniform_emitter_gives_radiance_and_combined(blank, emission_material, tmp_path):
    """A camera filled by an Emission of strength S: Radiance pass = S, Combined = (S, S, S).

    Strength S is a band-less radiance S W/m^2/sr, i.e. S/400 per nm over 380-780 nm; the band of
    the render is that whole band, so the Radiance pass reads S exactly (zero variance: every camera
    ray meets the same emitter) and Combined renders white at S within 1 %.
    """
    _camera_scene(blank, emission_material(3.0), plane_y=-50.0)
    channels = _render_exr(blank, tmp_path / "render.exr")
    radiance = _channel(channels, "Radiance.X")
    np.testing.assert_allclose(radiance, 3.0, rtol=1e-6)
    for c in "RGB":
        np.testing.assert_allclose(_channel(channels, f"Combined.{c}"), 3.0, rtol=0.01)
    assert np.all(_channel(channels, "Samples.X") == 4)


def test_image_is_the_right_way_up(blank, emission_material, tmp_path):
    """An emitter filling only the upper half of the view (y > 0) lights the top rows of the EXR."""
    _camera_scene(blank, emission_material(1.0), plane_y=0.0, size=(8, 8))
    radiance = _channel(_render_exr(blank, tmp_path / "half.exr"), "Radiance.X")
    assert np.all(radiance[:3] > 0.99) and np.all(radiance[-3:] == 0.0)


def test_render_without_camera_reports_an_error(blank, tmp_path):
    """No active camera: the engine reports an error and writes no image."""
    bpy.ops.mesh.primitive_plane_add()
    blank.render.engine = "ETENDUE"
    blank.render.filepath = str(tmp_path / "none.png")
    with pytest.raises(RuntimeError, match="camera"):
        bpy.ops.render.render(write_still=True)
    assert not (tmp_path / "none.png").exists()


def test_render_stops_at_its_target_error(blank, emission_material):
    """Scene.etendue.target_error stops a camera render once the RMS relative error over lit pixels
    reaches it, long before the (huge) sample count; the reading says how far it got."""
    from etendue.addon.render import render_camera

    _lit_floor_in_view(blank, emission_material)
    blank.etendue.samples, blank.etendue.target_error, blank.etendue.bins = 10**6, 0.05, 1
    reading, _, _ = render_camera(bpy.context.evaluated_depsgraph_get())
    assert reading.rel_error <= 0.05 and reading.samples < 10**6


def test_render_honours_its_time_limit_and_passes_count_samples_per_pixel(blank, emission_material):
    """Scene.etendue.time_limit stops a camera render asked for 10^6 samples per pixel: partial, stopped by
    the time, within the limit plus a task; the Samples pass holds each pixel's own count."""
    from etendue.addon.passes import images
    from etendue.addon.render import render_camera

    _lit_floor_in_view(blank, emission_material)
    blank.etendue.samples, blank.etendue.time_limit, blank.etendue.bins = 10**6, 0.5, 1
    reading, band, _ = render_camera(bpy.context.evaluated_depsgraph_get())
    assert (reading.status, reading.stopped_by) == ("partial", "time") and reading.samples < 10**6
    assert 0.5 <= reading.seconds < 3.0
    np.testing.assert_array_equal(images(reading, band)["Samples"][..., 0], reading.pixel_samples)


def _lit_floor_in_view(blank, emission_material):
    """An 8 x 8 camera looking down at a wide white floor lit by a small emitting sphere."""
    bpy.ops.object.camera_add(location=(0, 0, 0))
    blank.camera = bpy.context.object
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0.0, 0.0, -5.0))
    bpy.context.object.scale = (100.0, 100.0, 1.0)
    bpy.context.object.data.materials.append(_lambert_lit(emission_material))
    blank.render.resolution_x = blank.render.resolution_y = 8


def _lambert_lit(emission_material):
    """A white floor lit by a small emitting sphere above it: a noisy image (NEE + bounces)."""
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.2, location=(0.0, 0.0, -3.0))
    bpy.context.object.etendue.shape = "SPHERE"
    bpy.context.object.data.materials.append(emission_material(50.0))
    return bpy.data.materials.new("White")


def test_quasi_random_render_also_with_a_target_error(blank, emission_material):
    """Scene.etendue.quasi_random renders the camera with RQMC (16 randomisations: the reading says so
    and its per-pixel errors come from their spread, so a noisy scene gets non-zero ones); with a
    target error too, stopping on it where each randomisation holds 2^m points per pixel."""
    from etendue.addon.render import render_camera

    _lit_floor_in_view(blank, emission_material)
    blank.etendue.samples, blank.etendue.bins, blank.etendue.quasi_random = 64, 1, True
    reading, _, _ = render_camera(bpy.context.evaluated_depsgraph_get())
    assert reading.quasi_random and reading.samples == 64 and np.all(reading.radiance_error_W_m2_sr > 0)
    blank.etendue.target_error, blank.etendue.samples = 0.2, 10**6
    reading, _, _ = render_camera(bpy.context.evaluated_depsgraph_get())
    assert reading.quasi_random and (reading.status, reading.stopped_by) == ("complete", "target")
    per_randomisation = reading.samples // 16
    assert reading.rel_error <= 0.2 and reading.samples == 16 * per_randomisation
    assert per_randomisation & (per_randomisation - 1) == 0


def test_f12_shows_the_first_task_before_its_first_pass_ends(blank, emission_material, monkeypatch):
    """The first image update comes as soon as the first task has merged, not at the end of a pass.

    A 32 x 24 frame at 8 samples per pixel renders in 8 passes of 1 sample; with 32 rays per task a pass
    is 24 tiles of 32 pixels, and a progressive render of 16 tiles or more a pass starts at a sixteenth
    of a tile (the engine's plan): the first image shown holds exactly the first 2 pixels in row order,
    with 1 sample each and Radiance S (the emitter fills the view: zero variance), the other 766 with
    none (Radiance 0); the last image is the finished render, 8 samples everywhere.
    """
    from etendue.addon.render import EtendueRenderEngine

    shown = []
    fill = EtendueRenderEngine._fill

    def recording_fill(result, reading, band):
        shown.append(reading)
        fill(result, reading, band)

    monkeypatch.setattr(EtendueRenderEngine, "_fill", staticmethod(recording_fill))
    _camera_scene(blank, emission_material(3.0), plane_y=-50.0, size=(32, 24), samples=8)
    blank.etendue.batch = 32
    bpy.ops.render.render()
    first, last = shown[0], shown[-1]
    samples, radiance = first.pixel_samples.ravel(), np.asarray(first.radiance_W_m2_sr).ravel()
    np.testing.assert_array_equal(samples[:2], 1)
    np.testing.assert_array_equal(samples[2:], 0)
    np.testing.assert_allclose(radiance[:2], 3.0, rtol=1e-6)
    np.testing.assert_array_equal(radiance[2:], 0.0)
    assert np.all(last.pixel_samples == 8) and last.status == "complete"
