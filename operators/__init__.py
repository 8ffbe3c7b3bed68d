"""Operators: add observers at the 3D cursor, and Measure.

Measure runs in the foreground under ``blender --background`` and bpy-as-module (no event loop), and
on a worker thread with a progress line and Esc in the interactive UI (the engine part only: readings
are stored on the main thread). With a Dask scheduler in the preferences (and online access allowed) it
observes on that cluster (:mod:`etendue.addon.preferences`). Export writes the active observer's reading
as JSON and CSV. Show Plot opens one of the object's plots (spectrum, power map, convergence) in an
Image Editor.
"""

import json
import tempfile
import threading
from pathlib import Path

import bpy
from bpy.props import EnumProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from .. import engine
from ..addon import preferences
from ..addon.kinds import KINDS
from ..addon.measure import convergence_report, measure, prepare, run_jobs, store
from ..engine.run import cluster
from ..engine.report.convergence import recommendation

_KINDS = [(name, kind.label, kind.description) for name, kind in KINDS.items()]


class ETENDUE_OT_add_observer(bpy.types.Operator):
    """Add an Étendue observer (an Empty looking along its local -Z) at the 3D cursor"""

    bl_idname = "etendue.add_observer"
    bl_label = "Add Observer"
    bl_options = {"REGISTER", "UNDO"}

    kind: EnumProperty(name="Kind", items=_KINDS, default="FIBRE")

    def execute(self, context):
        kind = KINDS[self.kind]
        obj = bpy.data.objects.new(kind.label, None)
        obj.empty_display_type = "SINGLE_ARROW"
        obj.location = context.scene.cursor.location
        obj.etendue.observer.kind = self.kind
        _, _, size = kind.aperture(obj.etendue.observer)
        obj.empty_display_size = max(size * 20, 0.05)
        context.collection.objects.link(obj)
        for other in context.selected_objects:
            other.select_set(False)
        obj.select_set(True)
        context.view_layer.objects.active = obj
        return {"FINISHED"}


class ETENDUE_OT_measure(bpy.types.Operator):
    """Measure the selected Étendue observers (all observers if none is selected); Esc cancels"""

    bl_idname = "etendue.measure"
    bl_label = "Measure"

    def _targets(self, context):
        selected = [o.name for o in context.selected_objects if o.etendue.observer.kind != "NONE"]
        return selected or None

    def _scheduler(self, context):
        """The scheduler address from the preferences, or None (in-process); warns when it is ignored."""
        address, warning = preferences.scheduler(context)
        if warning:
            self.report({"WARNING"}, warning)
        return address

    def execute(self, context):
        """Foreground: background mode, scripts and tests."""
        address = self._scheduler(context)
        try:
            with cluster.connect(address) as client:
                results = measure(context.evaluated_depsgraph_get(), names=self._targets(context), client=client)
        except (OSError, ImportError) as error:  # no distributed, or the scheduler cannot be reached
            return self._finish([], str(error))
        return self._finish(results)

    def invoke(self, context, event):
        """Interactive: the observations run on a worker thread; a timer shows progress, Esc cancels."""
        if bpy.app.background:
            return self.execute(context)
        address = self._scheduler(context)
        self._jobs, self._results = prepare(context.evaluated_depsgraph_get(), names=self._targets(context))
        if not self._jobs:
            return self._finish(self._results)
        self._cancel, self._done, self._status, self._failure = engine.CancelToken(), [], None, None

        def work():
            try:
                with cluster.connect(address) as client:
                    for done in run_jobs(self._jobs, self._progress, self._cancel, client):
                        self._done.append(done)  # after Esc: the observers left are not run
            except Exception as error:  # the thread's boundary: whatever stopped it is reported
                self._failure = str(error) or type(error).__name__

        self._thread = threading.Thread(target=work, daemon=True)
        self._thread.start()
        self._timer = context.window_manager.event_timer_add(0.25, window=context.window)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _progress(self, name, p):
        self._status = (name, p)  # worded by the timer (4 times a second), not after every task

    def _status_text(self):
        if not self._status:
            return None
        name, p = self._status
        trust = "" if p.error_trusted else " (not trusted yet)"
        return (f"Étendue: {name}: {p.samples_done:,}/{p.samples_total:,} samples, error {p.rel_error:.2%}{trust}, "
                f"{p.seconds_left:.0f} s left (Esc cancels)")

    def modal(self, context, event):
        if event.type == "ESC":
            self._cancel.cancel()
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        context.workspace.status_text_set(self._status_text())
        while self._done:  # readings are stored on the main thread only
            job, outcome = self._done.pop(0)
            store(job, outcome)
            self._results.append(outcome)
        if self._thread.is_alive():
            return {"RUNNING_MODAL"}
        context.window_manager.event_timer_remove(self._timer)
        context.workspace.status_text_set(None)
        return self._finish(self._results, self._failure)

    def _finish(self, results, failure=None):
        """Report the outcome: each warning once (the panel shows them with the reading), errors, the
        observers a cancel left unmeasured; ``failure``: why observing stopped short, if it did."""
        for message in dict.fromkeys(w for m in results for w in m.warnings):
            self.report({"WARNING"}, message)
        failed = [m.error for m in results if m.error]
        for message in failed + ([failure] if failure else []):
            self.report({"ERROR"}, message)
        for problem in sorted({m.plot_problem for m in results if m.plot_problem}):
            self.report({"WARNING"}, problem)
        if not results and failure:
            return {"CANCELLED"}
        if not results:
            self.report({"WARNING"}, "no observer in the scene: add one with Add > Étendue Observer")
            return {"CANCELLED"}
        skipped = [m.name for m in results if m.not_run]
        if skipped:
            self.report({"WARNING"}, f"cancelled: not measured: {', '.join(skipped)}")
        done = len(results) - len(failed) - len(skipped)
        self.report({"INFO"}, f"measured {done} observer(s)")
        return {"FINISHED"} if done else {"CANCELLED"}


class ETENDUE_OT_export_reading(bpy.types.Operator, ExportHelper):
    """Export the active observer's last reading as JSON, and its spectrum as CSV"""

    bl_idname = "etendue.export_reading"
    bl_label = "Export Reading"
    filename_ext = ".json"

    @classmethod
    def poll(cls, context):
        return context.object is not None and bool(context.object.etendue.observer.reading)

    def execute(self, context):
        record = json.loads(context.object.etendue.observer.reading)
        path = Path(self.filepath)
        path.write_text(json.dumps(record, indent=2))
        if record.get("spectral_power_W_nm") is not None:
            rows = zip(record["wavelengths_nm"], record["spectral_power_W_nm"], record["spectral_power_error_W_nm"])
            lines = ["wavelength_nm,spectral_power_W_nm,spectral_power_error_W_nm"]
            lines += [f"{w!r},{p!r},{e!r}" for w, p, e in rows]
            path.with_suffix(".csv").write_text("\n".join(lines) + "\n")
        self.report({"INFO"}, f"wrote {path}")
        return {"FINISHED"}


class ETENDUE_OT_convergence(bpy.types.Operator):
    """Compare the sampling strategies of the active observer: error against samples and time, from the
    observer's Replicates, Largest run and Sample counts"""

    bl_idname = "etendue.convergence"
    bl_label = "Convergence Report"

    @classmethod
    def poll(cls, context):
        return context.object is not None and context.object.etendue.observer.kind != "NONE"

    def execute(self, context):
        out = Path(tempfile.mkdtemp(prefix="etendue-convergence-"))
        try:
            settings = context.object.etendue.observer
            rows, _ = convergence_report(context.evaluated_depsgraph_get(), context.object.name, out,
                                         replicates=settings.report_replicates,
                                         max_samples=settings.report_max_samples or None,
                                         points=settings.report_points)
        except ValueError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        self.report({"INFO"}, f"{recommendation(rows)} (report in {out})")
        return {"FINISHED"}


class ETENDUE_OT_show_plot(bpy.types.Operator):
    """Show an observer's plot in an Image Editor (an open one, else a new window)"""

    bl_idname = "etendue.show_plot"
    bl_label = "Show Plot"

    image: StringProperty(name="Image", description="The plot's image datablock")

    def execute(self, context):
        image = bpy.data.images.get(self.image)
        if image is None:
            self.report({"ERROR"}, f"no image {self.image!r}: measure the observer first")
            return {"CANCELLED"}
        area = _image_editor(context)
        if area is None:
            self.report({"ERROR"}, f"no window to open an Image Editor in; the plot is the image '{image.name}'")
            return {"CANCELLED"}
        area.spaces.active.image = image
        return {"FINISHED"}


def _image_editor(context):
    """An Image Editor area: the first open one in any window, else one in a new window (None if no
    window can be opened, as without Blender's UI)."""
    windows = context.window_manager.windows
    for window in windows:
        for area in window.screen.areas:
            if area.type == "IMAGE_EDITOR":
                return area
    if context.window is None:
        return None
    before = {window.as_pointer() for window in windows}
    try:
        bpy.ops.screen.userpref_show("INVOKE_DEFAULT")  # a new window of one area, which becomes the editor
    except RuntimeError:
        return None
    new = [window for window in windows if window.as_pointer() not in before]
    if not new:
        return None
    area = new[0].screen.areas[0]
    area.type = "IMAGE_EDITOR"
    return area


CLASSES = (ETENDUE_OT_add_observer, ETENDUE_OT_measure, ETENDUE_OT_export_reading, ETENDUE_OT_convergence,
           ETENDUE_OT_show_plot)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
