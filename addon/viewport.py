"""Rendered viewport shading: a progressive render on a worker thread, restarted on scene changes.

:class:`ProgressiveRender` owns one engine :class:`~etendue.engine.Session` at a time, running on a
daemon thread and refining pass by pass; :meth:`latest` returns the newest complete pass as a float32
RGBA image (rows bottom to top, as GPU textures want) and :meth:`restart` cancels the running render
and starts a new one (the render engine calls it from ``view_update`` when the depsgraph changes and
from ``view_draw`` when the view moves). The viewport's camera comes from the 3D view's matrices
(:func:`view_camera`). Everything here but the drawing is testable headless.
"""

import threading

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


class ProgressiveRender:
    """The viewport's render: one engine session at a time, refined pass by pass on a thread."""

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

        def progress(p):
            if p.pass_complete and not cancel.cancelled:
                self._publish(p.snapshot(), band, cancel)
                self.status = f"{p.samples_done / max(p.seconds, 1e-9):,.0f} samples/s, error {p.rel_error:.2%}"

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
