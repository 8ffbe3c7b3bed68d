"""Measure the observers of a Blender scene and keep each reading on its object.

Three steps, so that the slow one can run off Blender's main thread:

1. :func:`prepare` (main thread): translate the depsgraph once and build an engine
   :class:`~etendue.engine.Session` per observer with its samples, target error, time limit, band and
   bins (an invalid observer becomes a failed :class:`Measurement` right away);
2. :meth:`Job.run` (any thread, engine only, no bpy): observe, with progress and a cancel token, in
   this process or on a Dask cluster (a ``distributed.Client``, :mod:`etendue.engine.cluster`);
3. :func:`store` (main thread): keep the reading on the original object (``observer.reading``, JSON,
   saved in the .blend). A failed run leaves the previous reading untouched; a cancelled run stores
   what it had, marked ``partial``.

:func:`measure` chains them in the foreground (the command line, background mode, tests).
"""

import json
from dataclasses import dataclass, field

import bpy
import numpy as np

from .. import engine
from .observers import band, engine_observer, response
from .translate import translate


@dataclass
class Measurement:
    """One observer's outcome: the reading's record, or the error that prevented it, or neither when it
    was not run (``not_run``: a cancel came before it started). ``warnings``: the translation's, which
    may explain an error (a negative emission strength behind "the scene has no emitter").
    ``power_map``: a CCD array's (power, power error) maps (ny, nx, W, top row first), set by
    :func:`store`."""

    name: str
    record: dict = None
    error: str = None
    not_run: bool = False
    warnings: list = field(default_factory=list)
    power_map: tuple = None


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

    def run(self, progress=None, cancel=None, client=None):
        """Observe (on ``client``'s cluster if given); returns a Measurement (the error text if the
        engine refuses the observation)."""
        try:
            reading = self.session.run(self.samples, time_limit=self.time_limit or None,
                                       target_rel_error=self.target_error or None,
                                       progress=progress, cancel=cancel, client=client)
        except (ValueError, FloatingPointError) as error:
            return Measurement(self.name, error=f"{self.name}: {error}", warnings=list(self.warnings))
        record = reading.record(self.name)
        record["warnings"] = list(self.warnings)
        return Measurement(self.name, record=record, warnings=list(self.warnings))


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
            session = engine.Session(translation.scene, observer, band=band(observer_settings),
                                     seed=settings.seed, max_depth=settings.max_depth,
                                     photons=observer_settings.photons, threads=settings.threads,
                                     batch=settings.batch or None, response=response(observer_settings, name),
                                     quasi_random=observer_settings.quasi_random and not observer_settings.target_error)
        except ValueError as error:
            failed.append(Measurement(name, error=f"{name}: {error}", warnings=list(translation.warnings)))
            continue
        jobs.append(Job(name, obj.original.name, session, observer_settings.samples,
                        observer_settings.time_limit, observer_settings.target_error, list(translation.warnings)))
    if wanted is not None:
        found = {j.name for j in jobs} | {m.name for m in failed}
        failed.extend(Measurement(n, error=f"{n}: no such observer in the scene") for n in sorted(wanted - found))
    return jobs, failed


def store(job, measurement):
    """Keep a successful reading on the job's object (a failed one changes nothing).

    A CCD array's power map goes to a float image datablock named "<object> power" (R: power in W per
    pixel, G: its standard error; displayed the right way up); the stored JSON, and the Measurement,
    then hold its total and the image's name.
    """
    record = measurement.record
    if record is None:
        return
    if np.ndim(record["power_W"]) == 2:
        measurement.power_map = (np.asarray(record["power_W"]), np.asarray(record["power_error_W"]))
        power_map(job.object_name, *measurement.power_map)
        record = dict(record, image=f"{job.object_name} power", power_W=float(np.sum(record["power_W"])),
                      power_error_W=float(np.sqrt(np.sum(np.square(record["power_error_W"])))),
                      radiance_W_m2_sr=None, radiance_error_W_m2_sr=None,
                      spectral_power_W_nm=None, spectral_power_error_W_nm=None)
    bpy.data.objects[job.object_name].etendue.observer.reading = json.dumps(record)
    measurement.record = record


def power_map(object_name, power, error):
    """Write (ny, nx) power and error maps into the float image "<object> power" (created if needed)."""
    ny, nx = power.shape
    name = f"{object_name} power"
    image = bpy.data.images.get(name)
    if image is None or tuple(image.size) != (nx, ny):
        if image is not None:
            bpy.data.images.remove(image)
        image = bpy.data.images.new(name, nx, ny, float_buffer=True, is_data=True)
    rgba = np.zeros((ny, nx, 4), dtype=np.float32)
    rgba[..., 0] = power[::-1]  # Blender images run bottom to top
    rgba[..., 1] = error[::-1]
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


def convergence_report(depsgraph, name, out_dir, client=None):
    """Compare the sampling strategies of observer ``name`` (:mod:`etendue.engine.convergence`).

    Runs N/16 .. N samples of each strategy, writes the CSVs and the plot into ``out_dir``, keeps the
    table on the object (``observer.convergence``, JSON) and the plot as the image "<name> convergence".
    Returns (rows, paths); ValueError if the observer cannot run. ``client``: as for :func:`measure`.
    """
    from ..engine import convergence

    jobs, failed = prepare(depsgraph, names=[name])
    if failed:
        raise ValueError(failed[0].error)
    job = jobs[0]
    session = job.session
    counts = sorted({max(1024, job.samples >> k) for k in range(5)})
    all_runs = convergence.runs(session.scene, session.observer, counts, session.band, seed=session.seed,
                                threads=session.threads, client=client)
    rows = convergence.table(all_runs)
    paths = convergence.write(all_runs, rows, out_dir)
    bpy.data.objects[job.object_name].etendue.observer.convergence = json.dumps(rows)
    image_name = f"{job.object_name} convergence"
    if image_name in bpy.data.images:
        bpy.data.images.remove(bpy.data.images[image_name])
    image = bpy.data.images.load(str(paths[2]))
    image.name = image_name
    image.pack()  # kept in the .blend, independent of the temporary folder
    return rows, paths
