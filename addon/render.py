"""The ``ETENDUE`` render engine: the active camera as a pinhole observer, rendered into passes.

Passes (float32; :mod:`.passes`): Combined = linear Rec.709 of the spectral estimate, ``Radiance``,
``RelError`` and ``Samples``. The image refines as tasks merge (``update_result``: the first task's
pixels as soon as it has merged, then as often as :class:`.viewport.Refresh` allows), progress and
statistics are reported (the final stats say how the render ended: complete, partial and why, the
target error reached or not with the forecast, an error bar not trusted), ``Scene.etendue.time_limit``
stops it, ``test_break`` cancels within one task (the partial image is kept), and engine errors reach the user through
``report`` and ``error_set``. Every path shares the engine :class:`~etendue.engine.Session` loop.
"""

import threading

import bpy

from .. import engine
from ..engine.run import cluster
from ..engine.run.readings import describe
from ..engine.run.session import warm_up
from . import settings as run_settings
from .observers import engine_camera
from .passes import PASSES, float32_rows_bottom_up, images
from .translate import translate
from .viewport import ProgressiveRender, Refresh, view_camera

VIEWPORT_PIXELS = 320  # the viewport renders at most this many pixels across, then scales up
def resolution(render):
    """Rendered image size (nx, ny) with the resolution percentage applied."""
    scale = render.resolution_percentage / 100.0
    return max(1, int(render.resolution_x * scale)), max(1, int(render.resolution_y * scale))


def render_camera(depsgraph, progress=None, cancel=None, samples=None, passes=1, client=None):
    """Render the scene camera of ``depsgraph`` with the engine; returns (reading, band, warnings).

    The loop behind F12 and the command line. ``samples`` overrides ``Scene.etendue.samples``;
    ``client``: a ``distributed.Client`` to render on its Dask cluster (the command line's ``--workers``
    and ``--scheduler``; F12 renders in Blender's process).
    """
    scene = depsgraph.scene
    settings = scene.etendue
    translation = translate(depsgraph)
    if translation.camera is None:
        raise ValueError("the scene has no active camera")
    warnings = list(translation.warnings)
    camera = engine_camera(translation.camera, translation.camera.matrix_world.copy(),
                           translation.metres_per_unit, resolution(scene.render), warnings)
    session = run_settings.session(translation.scene, camera, settings)
    spp = settings.samples if samples is None else samples
    reading = session.run(spp, progress=progress, cancel=cancel, passes=min(spp, passes),
                          target_rel_error=settings.target_error or None, time_limit=settings.time_limit or None,
                          runner=cluster.runner(client))
    return reading, session.band, warnings


class EtendueRenderEngine(bpy.types.RenderEngine):
    bl_idname = "ETENDUE"
    bl_label = "Étendue"
    bl_use_preview = False

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._viewport = None
        self._view_key = None
        self._translation = None

    def __del__(self):
        viewport = getattr(self, "_viewport", None)
        if viewport is not None:
            viewport.stop()

    # Rendered viewport shading: thin wiring over viewport.ProgressiveRender (tested headless).

    def view_update(self, context, depsgraph):
        """The scene changed: translate it again (main thread) and restart at the next draw."""
        self._translation = translate(depsgraph)
        self._view_key = None

    def view_draw(self, context, depsgraph):
        region, view = context.region, context.region_data
        scale = min(1.0, VIEWPORT_PIXELS / max(region.width, region.height))
        size = (max(1, int(region.width * scale)), max(1, int(region.height * scale)))
        key = (tuple(map(tuple, view.view_matrix)), tuple(map(tuple, view.window_matrix)), size)
        if self._viewport is None:
            self._viewport = ProgressiveRender(on_update=self.tag_redraw)
        if self._translation is None:
            self._translation = translate(depsgraph)
        if key != self._view_key:
            self._view_key = key
            settings = depsgraph.scene.etendue
            try:
                camera = view_camera(view.view_matrix, view.window_matrix, size, self._translation.metres_per_unit)
                self._viewport.restart(run_settings.session(self._translation.scene, camera, settings),
                                       settings.samples)
            except ValueError as error:
                self.report({"ERROR"}, f"Étendue: {error}")
                return
        image = self._viewport.latest()
        if image is not None:
            self._draw_image(depsgraph.scene, region, image)
        self.update_stats("Étendue", self._viewport.status)

    def _draw_image(self, scene, region, image):
        import gpu
        from gpu_extras.presets import draw_texture_2d

        ny, nx = image.shape[:2]
        buffer = gpu.types.Buffer("FLOAT", nx * ny * 4, image.ravel())
        texture = gpu.types.GPUTexture((nx, ny), format="RGBA32F", data=buffer)
        self.bind_display_space_shader(scene)
        draw_texture_2d(texture, (0, 0), region.width, region.height)
        self.unbind_display_space_shader()

    def update_render_passes(self, scene=None, renderlayer=None):
        self.register_pass(scene, renderlayer, "Combined", 4, "RGBA", "COLOR")
        for name, _ in PASSES:
            self.register_pass(scene, renderlayer, name, 1, "X", "VALUE")

    def render(self, depsgraph):
        try:
            self._render(depsgraph)
        except (ValueError, FloatingPointError, OSError) as error:
            self.report({"ERROR"}, f"Étendue: {error}")
            self.error_set(f"Étendue: {error}")

    def _render(self, depsgraph):
        nx, ny = resolution(depsgraph.scene.render)
        band = run_settings.band(depsgraph.scene.etendue)
        cancel = engine.CancelToken()
        result = self.begin_result(0, 0, nx, ny)
        refresh = Refresh()
        shown = [None]  # the last reading shown: its error goes into the stats between showings

        def show(p):
            shown[0] = p.snapshot(spectral_errors=False)
            self._fill(result, shown[0], band)
            self.update_result(result)

        def progress(p):
            if self.test_break():
                cancel.cancel()
            self.update_progress(p.samples_done / p.samples_total)
            if not cancel.cancelled:
                refresh(p, lambda: show(p))
            # The error of the image shown, not recomputed after every task (a pass over every pixel).
            error = "error unknown yet" if shown[0] is None else f"error {shown[0].rel_error:.2%}" + (
                "" if shown[0].error_trusted else " (error bar not trusted yet)")
            self.update_stats("Étendue", f"{p.samples_done / max(p.seconds, 1e-9):,.0f} samples/s, "
                              f"{error}, {p.seconds_left:.1f} s left")

        try:
            reading, band, warnings = render_camera(depsgraph, progress, cancel, passes=8)
        except BaseException:
            self.end_result(result, cancel=True)
            raise
        for message in warnings:
            self.report({"WARNING"}, message)
        self._fill(result, reading, band)
        if cancel.cancelled:
            self.report({"WARNING"}, f"Étendue: cancelled: the image keeps the {reading.samples} samples/pixel "
                        "that finished (partial)")
        self.update_stats("Étendue", f"{describe(reading.outcome())}, {reading.seconds:.2f} s; "
                          f"simulated: {', '.join(reading.effects)}; skipped: {', '.join(reading.effects_skipped)}")
        self.end_result(result)

    @staticmethod
    def _fill(result, reading, band):
        layer = result.layers[0]
        for name, image in images(reading, band).items():
            layer.passes[name].rect.foreach_set(float32_rows_bottom_up(image))


_warming = None  # the thread loading the kernels after register (engine.run.session.warm_up)


def start_warm_up():
    """Load the tracer's kernels on a background thread (:func:`~etendue.engine.run.session.warm_up`),
    so that the first F12 or viewport render does not wait for them; returns the thread."""
    global _warming
    if _warming is None:
        _warming = threading.Thread(target=warm_up, name="etendue-warm-up", daemon=True)
        _warming.start()
    return _warming


def register():
    """Register the engine; with Blender's interface up (not ``bpy.app.background``: the command line,
    ``blender -b``, bpy as a module, which render at once and would only race the warm-up), also start
    the warm-up."""
    bpy.utils.register_class(EtendueRenderEngine)
    if not bpy.app.background:
        start_warm_up()


def unregister():
    global _warming
    if _warming is not None:  # never leave it compiling while the interpreter shuts down
        _warming.join()
        _warming = None
    bpy.utils.unregister_class(EtendueRenderEngine)
