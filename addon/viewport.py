"""Rendered viewport shading: a progressive render on a worker thread, restarted on scene changes.

:class:`ProgressiveRender` owns one engine :class:`~etendue.engine.Session` at a time, running on a
daemon thread and refining as tasks merge; :meth:`latest` returns the newest published image as a float32
RGBA image (rows bottom to top, as GPU textures want) and :meth:`restart` cancels the running render
and starts a new one (the render engine calls it from ``view_update`` when the depsgraph changes and
from ``view_draw`` when the view moves). The viewport's camera comes from the 3D view's matrices
(:func:`view_camera`). Everything here but the drawing is testable headless.

When an image is shown again (:class:`Refresh`, for F12 and the viewport alike): as soon as the first
task has merged (its pixels are the first pixels; a progressive run's first task is a sixteenth of a
tile, :func:`~etendue.engine.run.session._plan`), then after tasks once the time since the last showing is
at least ``spacing`` times what that showing cost (the Reading, the pass images and the copy into
Blender: 0.4-0.8 s for a 1920 x 1080 frame at 20 bins on the benchmark machine, a few ms for the
viewport's 320 pixels across), and not sooner than ``interval`` s unless a pass has just completed.
Showing then takes at most 1 / (1 + spacing) of the render's time.
"""

import threading
import time

import numpy as np

from .. import engine
from .passes import images
from .settings import frame_to_metres


def view_camera(view_matrix, window_matrix, size, metres_per_unit):
    """A pinhole camera for a 3D view: ``view_matrix`` (world -> view), perspective ``window_matrix``.

    The vertical field of view follows from the projection, window[1][1] = 1 / tan(fov_y / 2);
    ``size`` = (width, height) in pixels. Orthographic views are refused with ValueError.
    """
    window = np.array(window_matrix, dtype=np.float64)
    if abs(window[3, 3]) > 1e-12:
        raise ValueError("orthographic viewports are not supported: switch the view to perspective")
    fov_y = 2.0 * np.arctan(1.0 / window[1, 1])
    camera_to_world = np.linalg.inv(np.array(view_matrix, dtype=np.float64))
    transform = frame_to_metres(camera_to_world[:3, :3], camera_to_world[:3, 3], metres_per_unit)
    return engine.PinholeCamera(size, fov_y, transform=transform, sensor_fit="vertical")


class Refresh:
    """Decides when a progressive render shows its image (module docstring): call it from the session's
    progress callback with the :class:`~etendue.engine.run.session.Progress` and a function that shows
    the image; it calls that function when due, times it, and returns whether it did.

    ``interval`` (s): the least time between showings within a pass; ``spacing``: the least time between
    showings as a multiple of the last showing's cost; ``clock``: seconds (``time.perf_counter``).
    """

    def __init__(self, interval=1.0, spacing=4.0, clock=time.perf_counter):
        self.interval, self.spacing, self._clock = float(interval), float(spacing), clock
        self._last = None  # when the last showing ended
        self._cost = 0.0  # how long it took (s)
        self.shown = 0

    def __call__(self, progress, show):
        now = self._clock()
        if self._last is not None:
            wait = max(self.spacing * self._cost, 0.0 if progress.pass_complete else self.interval)
            if now - self._last < wait:
                return False
        show()
        self._last = self._clock()
        self._cost = self._last - now
        self.shown += 1
        return True


class ProgressiveRender:
    """The viewport's render: one engine session at a time, refined on a thread as its tasks merge."""

    def __init__(self, on_update=None):
        self._lock = threading.Lock()
        self._image = None
        self._cancel = None
        self._thread = None
        self._on_update = on_update
        self.status = ""

    def restart(self, session, samples):
        """Cancel any running render and start ``session`` (an engine Session of a camera, built by
        :func:`etendue.addon.settings.session`) for ``samples`` samples per pixel."""
        self.stop()
        cancel = engine.CancelToken()
        band = session.band
        refresh = Refresh()

        def show(p):
            reading = p.snapshot(spectral_errors=False)
            self._publish(reading, band, cancel)
            self.status = f"{p.samples_done / max(p.seconds, 1e-9):,.0f} samples/s, error {reading.rel_error:.2%}"

        def progress(p):
            if not cancel.cancelled:
                refresh(p, lambda: show(p))

        def work():
            reading = session.run(samples, progress=progress, cancel=cancel, passes=samples)
            self._publish(reading, band, cancel)
            if not cancel.cancelled:
                self.status = f"done: {reading.samples} samples/pixel, error {reading.rel_error:.2%}"

        self._cancel = cancel
        self._thread = threading.Thread(target=work, daemon=True)
        self._thread.start()

    def _publish(self, reading, band, cancel):
        rgba = images(reading, band)["Combined"][::-1].astype(np.float32)
        with self._lock:
            if not cancel.cancelled:
                self._image = np.ascontiguousarray(rgba)
        if self._on_update is not None:
            self._on_update()

    def latest(self):
        """The newest published image (ny, nx, 4) float32, bottom row first, or None."""
        with self._lock:
            return self._image

    def stop(self):
        """Cancel the running render and wait for its current task to finish."""
        if self._cancel is not None:
            self._cancel.cancel()
        if self._thread is not None:
            self._thread.join()
        self._thread = self._cancel = None

    @property
    def running(self):
        return self._thread is not None and self._thread.is_alive()
