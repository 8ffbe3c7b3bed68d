"""Measure the observers of a Blender scene and keep each reading on its object.

Three steps, so that the slow one can run off Blender's main thread:

1. :func:`prepare` (main thread): translate the depsgraph once and build an engine
   :class:`~etendue.engine.Session` per observer with its samples, target error, time limit, band and
   bins (an invalid observer becomes a failed :class:`Measurement` right away);
2. :meth:`Job.run` (any thread, engine only, no bpy): observe, with progress and a cancel token, in
   this process or on a Dask cluster (a ``distributed.Client``, :mod:`etendue.engine.run.cluster`);
3. :func:`store` (main thread): keep the reading on the original object (``observer.reading``, JSON,
   saved in the .blend), add it to the object's short history (``observer.history``: the last
   HISTORY readings' totals with their settings, seed, samples and time, for comparing runs) and draw
   its plot (:mod:`etendue.engine.report.plots`) as a packed image. A failed run leaves the previous reading
   untouched; a cancelled run stores what it had, marked ``partial``.

:func:`measure` chains them in the foreground (the command line, background mode, tests).
"""

import json
import tempfile
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import bpy
import numpy as np

from .. import engine
from ..engine.report import plots
from ..engine.run import cluster
from .observers import engine_observer, response
from .passes import power_map
from .settings import session as engine_session
from .translate import translate


HISTORY = 5  # readings kept per object for comparing runs
# Outputs, display options and the convergence report's own settings: not a measurement's settings.
_NOT_SETTINGS = ("name", "reading", "convergence", "history", "map_scale", "report_replicates", "report_max_samples",
                 "report_points")


@dataclass
class Measurement:
    """One observer's outcome: the reading's record, or the error that prevented it, or neither when it
    was not run (``not_run``: a cancel came before it started). ``warnings``: the translation's, which
    may explain an error (a negative emission strength behind "the scene has no emitter").
    ``power_map``: a CCD array's maps straight from its reading (:func:`etendue.addon.passes.power_map`:
    power, power_error in W and samples, (ny, nx), top row first), set by :func:`store`; once stored, its
    plot (:class:`Plot`), or why there is none."""

    name: str
    record: dict = None
    error: str = None
    reading: engine.Reading = None
    plot: "Plot" = None
    plot_problem: str = None
    not_run: bool = False
    warnings: list = field(default_factory=list)
    power_map: dict = None


@dataclass(frozen=True)
class Plot:
    """A reading's plot: ``kind`` "spectrum" (fibre, pixel) or "power" (CCD map), and the PNG bytes."""

    kind: str
    png: bytes


@dataclass
class Job:
    """An observation ready to run: pure engine state, safe to run on a worker thread."""

    name: str
    object_name: str
    session: engine.Session
    samples: int
    time_limit: float
    target_error: float
    warnings: list = field(default_factory=list)
    settings: dict = field(default_factory=dict)

    def run(self, progress=None, cancel=None, client=None):
        """Observe (on ``client``'s cluster if given); returns a Measurement (the error text if the
        engine refuses the observation)."""
        try:
            reading = self.session.run(self.samples, time_limit=self.time_limit or None,
                                       target_rel_error=self.target_error or None,
                                       progress=progress, cancel=cancel, runner=cluster.runner(client))
        except (ValueError, FloatingPointError) as error:
            return Measurement(self.name, error=f"{self.name}: {error}", warnings=list(self.warnings))
        record = reading.record(self.name)
        record["warnings"] = list(self.warnings)
        return Measurement(self.name, record=record, reading=reading, warnings=list(self.warnings))


def prepare(depsgraph, names=None):
    """Jobs for every observer of ``depsgraph`` (or those in ``names``), and Measurements that failed."""
    translation = translate(depsgraph)
    settings = depsgraph.scene.etendue
    wanted = None if names is None else set(names)
    jobs, failed = [], []
    for name, obj, matrix in translation.observers:
        if wanted is not None and name not in wanted:
            continue
        # Settings from the original object: the evaluated copy can lag behind edits made from Python.
        observer_settings = obj.original.etendue.observer
        try:
            observer = engine_observer(observer_settings, matrix, translation.metres_per_unit)
            session = engine_session(translation.scene, observer, settings, observer_settings,
                                     photons=observer_settings.photons,
                                     response=response(observer_settings, name))
        except ValueError as error:
            failed.append(Measurement(name, error=f"{name}: {error}", warnings=list(translation.warnings)))
            continue
        jobs.append(Job(name, obj.original.name, session, observer_settings.samples,
                        observer_settings.time_limit, observer_settings.target_error, list(translation.warnings),
                        run_settings(observer_settings, depsgraph.scene)))
    if wanted is not None:
        found = {j.name for j in jobs} | {m.name for m in failed}
        failed.extend(Measurement(n, error=f"{n}: no such observer in the scene") for n in sorted(wanted - found))
    return jobs, failed


def run_settings(observer_settings, scene):
    """What a run was asked to do: the observer's settings (floats to Blender's single precision, 7
    digits) and the scene's seed, depth, rays per task and frame."""
    settings = {}
    for prop in observer_settings.bl_rna.properties:
        if prop.identifier in _NOT_SETTINGS or prop.type not in ("BOOLEAN", "INT", "FLOAT", "STRING", "ENUM"):
            continue
        value = getattr(observer_settings, prop.identifier)
        settings[prop.identifier] = float(f"{value:.7g}") if prop.type == "FLOAT" else value
    scene_settings = scene.etendue
    settings.update(seed=scene_settings.seed, max_depth=scene_settings.max_depth, batch=scene_settings.batch,
                    frame=scene.frame_current)
    return settings


def store(job, measurement):
    """Keep a successful reading on the job's object (a failed one changes nothing), add it to the
    object's history and draw its plot.

    A CCD array's power map goes to a float image datablock named "<object> power" (R: power in W per
    pixel, G: its standard error, NaN where unknown, B: samples per pixel; displayed the right way up);
    the stored JSON, and the Measurement, then hold its total (``power_W`` null, with the reason in
    ``power_note``, when the total is unavailable: :meth:`engine.Reading.from_accumulator`), the image's
    name and the pixel size (``pixel_size_m``, width and height).
    """
    record, reading = measurement.record, measurement.reading
    if record is None:
        return
    maps = None
    if reading.pixel_samples is not None:
        maps = measurement.power_map = power_map(reading)
        power_map_image(job.object_name, maps)
        observer = job.session.observer
        record = dict(record, image=f"{job.object_name} power", power_W=reading.total_power_W,
                      power_error_W=reading.total_power_error_W, power_note=reading.total_power_note,
                      radiance_W_m2_sr=None, radiance_error_W_m2_sr=None,
                      spectral_power_W_nm=None, spectral_power_error_W_nm=None,
                      pixel_size_m=[observer.pixel_width, observer.pixel_height])
    settings = bpy.data.objects[job.object_name].etendue.observer
    settings.reading = json.dumps(record)
    settings.history = json.dumps(remember(history(settings), record, job.settings))
    measurement.record = record
    try:
        measurement.plot = reading_plot(job.object_name, record, maps, settings.map_scale.lower())
    except plots.PlotsUnavailable as error:
        measurement.plot_problem = str(error)
    except OSError as error:  # a plot that cannot be written loses nothing else
        measurement.plot_problem = f"{job.name}: plot not drawn: {error}"


def history(settings):
    """The object's stored history: a list of entries, oldest first (:func:`remember`)."""
    return json.loads(settings.history) if settings.history else []


def remember(entries, record, settings):
    """``entries`` with ``record`` added and only the last HISTORY kept. An entry holds the record's
    scalars (totals, errors, status, seed, samples, seconds, units; and its band), the run's
    ``settings`` (:func:`run_settings`) and the time it was stored (UTC, ISO 8601)."""
    entry = {k: v for k, v in record.items() if k == "band_nm" or not isinstance(v, (list, dict))}
    entry.update(time=datetime.now(timezone.utc).isoformat(timespec="seconds"), settings=dict(settings))
    return [*entries, entry][-HISTORY:]


def reading_plot(object_name, record, maps=None, scale="auto"):
    """Draw a stored record's plot (the spectrum; for a CCD, its ``maps``' power and power_error on the colour
    ``scale``) into the packed image "<object> spectrum" or "<object> power map"; returns the
    :class:`Plot`. PlotsUnavailable without matplotlib."""
    if maps is None:
        kind, figure = "spectrum", plots.spectrum_figure(record)
    else:
        kind, figure = "power", plots.power_map_figure(record, maps["power"], maps["power_error"],
                                                       record["pixel_size_m"], scale)
    plot = Plot(kind, plots.png(figure))
    packed_image(plot_image_name(object_name, kind), plot.png)
    return plot


def plot_image_name(object_name, kind):
    """The image datablock of an object's plot: kind "spectrum", "power" (the map) or "convergence"."""
    return f"{object_name} {'power map' if kind == 'power' else kind}"


def replot_power_map(obj):
    """Redraw a CCD's power-map plot from its stored reading and float image (after a change of
    ``map_scale``); nothing if it has none."""
    record = json.loads(obj.etendue.observer.reading or "{}")
    image = bpy.data.images.get(record.get("image") or "")
    if image is None or "pixel_size_m" not in record:
        return None
    nx, ny = image.size
    rgba = np.empty(nx * ny * 4, dtype=np.float32)
    image.pixels.foreach_get(rgba)
    rgba = rgba.reshape(ny, nx, 4)[::-1].astype(np.float64)  # back to row 0 at the top
    maps = {"power": rgba[..., 0], "power_error": rgba[..., 1]}
    return reading_plot(obj.name, record, maps, obj.etendue.observer.map_scale.lower())


def packed_image(name, png):
    """The image datablock ``name`` holding the PNG bytes ``png``, packed into the .blend; it replaces
    an older one of that name everywhere that showed it (an Image Editor shows the new plot)."""
    old = bpy.data.images.get(name)
    with tempfile.TemporaryDirectory(prefix="etendue-plot-") as folder:
        path = Path(folder) / "plot.png"
        path.write_bytes(png)
        image = bpy.data.images.load(str(path))
        image.pack()  # kept in the .blend, independent of the temporary folder
    if old is not None:
        old.user_remap(image)
        bpy.data.images.remove(old)
    image.name = name
    return image


def power_map_image(object_name, maps):
    """Write a CCD's ``maps`` (:func:`etendue.addon.passes.power_map`: power, power_error, samples) into
    the float image "<object> power" (created if needed) as R, G and B."""
    ny, nx = maps["power"].shape
    name = f"{object_name} power"
    image = bpy.data.images.get(name)
    if image is None or tuple(image.size) != (nx, ny):
        if image is not None:
            bpy.data.images.remove(image)
        image = bpy.data.images.new(name, nx, ny, float_buffer=True, is_data=True)
    rgba = np.zeros((ny, nx, 4), dtype=np.float32)
    for channel, name in enumerate(("power", "power_error", "samples")):
        rgba[..., channel] = maps[name][::-1]  # Blender images run bottom to top
    rgba[..., 3] = 1.0
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    return image


def measure(depsgraph, names=None, progress=None, cancel=None, client=None):
    """Prepare, run and store every observer in the foreground; returns the list of Measurements.

    ``progress(name, engine.Progress)`` is called as tasks finish; ``cancel`` is an engine CancelToken:
    once it is set the running observation stops after its tasks in flight (its partial reading is
    kept) and the observers after it are not started (``Measurement.not_run``).
    ``client`` a ``distributed.Client`` to observe on its cluster (None: in this process).
    """
    jobs, results = prepare(depsgraph, names)
    for job, outcome in run_jobs(jobs, progress, cancel, client):
        store(job, outcome)
        results.append(outcome)
    return results


def run_jobs(jobs, progress=None, cancel=None, client=None):
    """Yield (job, Measurement) for each job in turn (any thread, no bpy): observed, or, once ``cancel``
    is set, not run. ``progress(name, engine.Progress)``, ``client``: as for :func:`measure`."""
    for job in jobs:
        if cancel is not None and cancel.cancelled:
            yield job, Measurement(job.name, not_run=True, warnings=list(job.warnings))
        else:
            yield job, job.run(None if progress is None else (lambda p, n=job.name: progress(n, p)), cancel, client)


def convergence_report(depsgraph, name, out_dir, client=None, replicates=None, max_samples=None,
                       min_samples=None, points=7, progress=None):
    """Compare the sampling strategies of observer ``name`` (:mod:`etendue.engine.report.convergence`).

    Runs ``replicates`` (default 8) independent observations of each strategy at ``points`` sample
    counts from ``min_samples`` (default max / 64) to ``max_samples`` (default the observer's samples
    / 8: with 8 replicates the report then costs about two measurements per strategy), writes the
    CSVs and the plot into ``out_dir``, keeps the table on the object (``observer.convergence``,
    JSON) and the plot as the image "<name> convergence". Returns (rows, paths); ValueError if the
    observer cannot run or a setting is out of range (before anything runs).
    ``client``: as for :func:`measure`; ``progress(label, samples)`` after each sample count.
    """
    from ..engine.report import convergence

    jobs, failed = prepare(depsgraph, names=[name])
    if failed:
        raise ValueError(failed[0].error)
    job = jobs[0]
    session = job.session
    counts = convergence.sample_counts(max_samples or max(16 * convergence.MIN_POINTS, job.samples // 8),
                                       min_samples, points)
    all_runs = convergence.runs(session.scene, session.observer, counts, session.band,
                                replicates=convergence.MIN_REPLICATES if replicates is None else replicates,
                                seed=session.seed, threads=session.threads, runner=cluster.runner(client),
                                progress=progress)
    rows = convergence.table(all_runs)
    paths = convergence.write(all_runs, rows, out_dir)
    bpy.data.objects[job.object_name].etendue.observer.convergence = json.dumps(rows)
    packed_image(plot_image_name(job.object_name, "convergence"), paths[2].read_bytes())
    return rows, paths
