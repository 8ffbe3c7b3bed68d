"""Rendered viewport shading, headless: the progressive render, its restart, and the view's camera."""

import time

import bpy
import numpy as np
import pytest

from etendue import engine
from etendue.addon import settings as run_settings
from etendue.addon.viewport import ProgressiveRender, view_camera


def _cavity(radiance):
    scene = engine.Scene()
    scene.add(engine.Sphere(10.0), engine.emitter(radiance, two_sided=True))
    return scene


def _wait(render, timeout=30.0):
    start = time.perf_counter()
    while render.running and time.perf_counter() - start < timeout:
        time.sleep(0.01)
    assert not render.running


def test_progressive_render_publishes_and_restarts():
    """Inside an emitting cavity of L per nm over 380-780 nm the image is (400 L) in R, G and B; a
    restart on a changed scene replaces it (the old render is cancelled, never published over it)."""
    band = engine.Band(380.0, 780.0, 4)
    camera = engine.PinholeCamera((8, 6), 1.0)
    updates = []
    render = ProgressiveRender(on_update=lambda: updates.append(1))
    render.restart(engine.Session(_cavity(1.0 / 400.0), camera, band=band), samples=4)
    _wait(render)
    first = render.latest()
    assert first.shape == (6, 8, 4) and first.dtype == np.float32
    np.testing.assert_allclose(first[..., :3], 1.0, rtol=0.01)
    assert len(updates) >= 2  # refined pass by pass
    render.restart(engine.Session(_cavity(3.0 / 400.0), camera, band=band), samples=4)
    _wait(render)
    np.testing.assert_allclose(render.latest()[..., :3], 3.0, rtol=0.01)
    assert render.status.startswith("done")


def test_restart_cancels_a_long_render_promptly():
    """Restarting while a huge render runs cancels it within a task and starts the new one."""
    band = engine.Band(380.0, 780.0, 1)
    render = ProgressiveRender()
    render.restart(engine.Session(_cavity(1.0), engine.PinholeCamera((64, 64), 1.0), band=band), samples=10**6)
    time.sleep(0.3)
    start = time.perf_counter()
    render.restart(engine.Session(_cavity(2.0), engine.PinholeCamera((4, 4), 1.0), band=band), samples=1)
    assert time.perf_counter() - start < 2.0
    _wait(render)
    assert render.latest().shape == (4, 4, 4)


def test_view_camera_from_view_matrices(blank):
    """The viewport camera reproduces a Blender camera's view: same position, -Z axis and vertical fov.

    Built from a camera's own matrices (view = inverse of matrix_world; projection from
    calc_matrix_camera), which is what a 3D view looking through that camera holds.
    """
    bpy.ops.object.camera_add(location=(1.0, -2.0, 3.0), rotation=(1.1, 0.0, 0.4))
    cam = bpy.context.object
    depsgraph = bpy.context.evaluated_depsgraph_get()
    window = cam.calc_matrix_camera(depsgraph, x=80, y=60)
    camera = view_camera(cam.matrix_world.inverted(), window, (80, 60), 1.0)
    np.testing.assert_allclose(camera.transform.origin, (1.0, -2.0, 3.0), atol=1e-6)
    axis = -np.array(cam.matrix_world)[:3, 2]
    np.testing.assert_allclose(-camera.transform.axis_z, axis / np.linalg.norm(axis), atol=1e-6)
    fov_y = 2 * np.arctan(0.5 * cam.data.sensor_width * 60 / 80 / cam.data.lens)
    assert camera.fov == pytest.approx(fov_y, rel=1e-5)
    ortho = np.array(window)
    ortho[3] = (0, 0, 0, 1)
    with pytest.raises(ValueError, match="orthographic"):
        view_camera(cam.matrix_world.inverted(), ortho, (80, 60), 1.0)


def test_every_session_reads_the_same_scene_settings(blank):
    """F12, the viewport and Measure build their sessions in one place (addon/settings.py): the scene's
    seed, depth, threads and rays per task, the band and quasi-random sampling of what observes (the
    scene's for a camera, an observer's for Measure), quasi-random kept under a target error."""
    settings = blank.etendue
    settings.seed, settings.max_depth, settings.threads, settings.batch = 7, 12, 3, 4096
    settings.band_min, settings.band_max, settings.bins = 400.0, 700.0, 6
    settings.quasi_random, settings.randomisations = True, 2
    camera = engine.PinholeCamera((4, 4), 1.0)
    session = run_settings.session(_cavity(1.0), camera, settings)
    assert (session.seed, session.max_depth, session.threads, session.batch) == (7, 12, 3, 4096)
    assert session.quasi_random is True and session.randomisations == 2
    assert (session.band.min_nm, session.band.max_nm, session.band.bins) == (400.0, 700.0, 6)
    settings.target_error, settings.batch = 0.01, 0
    session = run_settings.session(_cavity(1.0), camera, settings)
    assert session.quasi_random is True and session.batch != 4096  # automatic batch
    obj = bpy.data.objects.new("Fibre", None)
    observer = obj.etendue.observer
    observer.kind, observer.band_min, observer.band_max, observer.bins = "FIBRE", 500.0, 600.0, 2
    observer.quasi_random = True
    session = run_settings.session(_cavity(1.0), engine.Fibre(1e-3, 0.1), settings, observer, photons=True)
    assert (session.band.min_nm, session.band.max_nm, session.band.bins) == (500.0, 600.0, 2)
    assert session.quasi_random is True and session.photons is True and session.seed == 7


def test_first_image_is_the_first_task_and_comes_before_the_render_ends():
    """The viewport shows the first task's pixels as soon as it has merged: with 32 rays per task a
    32 x 24 view's 1-sample pass is 24 tiles of 32 pixels, the first task a sixteenth of one (the plan
    of a progressive run of 16 tiles or more a pass), so the first image has exactly 2 pixels at the
    cavity's white (1, 1, 1; as in the test above) and the rest black, and later images follow it, the
    last all white."""
    band = engine.Band(380.0, 780.0, 4)
    shots = []
    render = ProgressiveRender(on_update=lambda: shots.append(render.latest().copy()))
    render.restart(engine.Session(_cavity(1.0 / 400.0), engine.PinholeCamera((32, 24), 1.0), band=band, batch=32),
                   samples=3)
    _wait(render)
    lit = np.all(np.abs(shots[0][..., :3] - 1.0) < 0.01, axis=-1)
    black = np.all(shots[0][..., :3] == 0.0, axis=-1)
    assert lit.sum() == 2 and black.sum() == 32 * 24 - 2
    assert len(shots) >= 3
    np.testing.assert_allclose(shots[-1][..., :3], 1.0, rtol=0.01)


def test_refresh_shows_at_once_then_spaced_by_its_cost():
    """Refresh's rule on a hand-driven clock (interval 1 s, spacing 4): the first progress is shown at
    once; a showing that cost 0.5 s blocks the next for 4 x 0.5 = 2 s even at the end of a pass; a
    0.01 s showing lets the next pass end show 0.04 s later, but a task within a pass waits the 1 s
    interval."""
    from etendue.addon.viewport import Refresh

    now = [0.0]
    refresh = Refresh(interval=1.0, spacing=4.0, clock=lambda: now[0])

    def at(t, pass_complete, cost=0.0):
        now[0] = t
        return refresh(engine.Progress(1, 10, t, 0.0, pass_complete), lambda: now.__setitem__(0, t + cost))

    assert at(0.0, False, cost=0.5)  # the first pixels; the showing ends at 0.5 s
    assert not at(1.5, True)  # 1.0 s after it: < 2.0 s
    assert not at(2.45, False)
    assert at(2.55, False, cost=0.01)  # 2.05 s after: due; ends at 2.56 s
    assert not at(2.58, True)  # 0.02 s < 0.04 s
    assert at(2.61, True)  # 0.05 s: a pass end, due
    assert not at(3.0, False)  # within a pass: 0.39 s < 1 s
    assert at(3.62, False) and refresh.shown == 4
