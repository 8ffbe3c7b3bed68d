"""Command line: ``python -m etendue render|convergence SCENE.blend ...``, ``python -m etendue demo --out DIR``
and ``python -m etendue compare A.json B.json``.

``render`` opens a .blend with Blender as a Python module (PyPI ``bpy``, or Blender's own Python),
measures its observers and renders its camera, frame by frame, writing ``DIR/readings.json``, the
camera's float32 EXR (channels R, G, B, A, radiance, rel_error, samples), each CCD array's power map
as EXR, and each observer's plot (``DIR/<observer>_spectrum.png``, ``DIR/<ccd>_power.png``); with a
readings.json from an earlier run already in DIR it prints each observer's change (difference,
combined sigma, z). ``compare`` prints that comparison for two readings.json files (no Blender).
``convergence`` runs every sampling strategy of one observer (plain and quasi-random), R independent
replicates per sample count, and writes ``convergence.csv``, ``summary.csv``, ``replicates.csv`` and
``convergence.png`` with the measured errors, slopes, forecasts and efficiency table.
``demo`` builds the built-in demo scene, saves it as ``DIR/demo.blend`` and renders it.
``--workers N`` runs the observations on a local Dask cluster of N worker processes (127.0.0.1),
``--scheduler ADDRESS`` on an existing one (:mod:`etendue.engine.run.cluster`); readings are the same.
Every file goes through :class:`~etendue.addon.outputs.OutputFolder` (written under a temporary name,
renamed into place; readings.json last, naming exactly the files of its run; an earlier run's files of
this run's observers that this run did not write, e.g. the plot of an observer that failed, are removed;
one run per folder at a time). .blend files are opened with their scripts disabled (no registered text blocks, no Python
drivers), whatever Blender's auto-run setting. Warnings are printed on stderr, each once.
Errors end with one line on stderr and exit status 1; readings of observers that did run are kept.
SIGINT (Ctrl-C) or SIGTERM: the running observation stops after its tasks in flight and keeps its
partial reading, the observers after it are recorded as "not run", what finished is written and the
exit status is 128 + the signal's number (130, 143); a second signal stops at once. With ``--workers`` the
local cluster's workers ignore both signals (a terminal's Ctrl-C reaches the whole process group): this
process stops the run, then closes the cluster and its workers.
"""

import argparse
import atexit
import signal
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from . import __version__
from .engine.run import cluster
from .engine.report import comparison
from .engine.run.readings import describe


TARGET_CAP = 10**8  # samples per observer (over all pixels of a CCD) when --target-error is given alone


def _arguments(argv):
    parser = argparse.ArgumentParser(prog="python -m etendue", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    render = commands.add_parser("render", help="measure the observers and render the camera of a .blend")
    render.add_argument("scene", type=Path, help="the .blend file")
    report = commands.add_parser("convergence", help="compare the sampling strategies of one observer")
    report.add_argument("scene", type=Path, help="the .blend file")
    report.add_argument("--observer", required=True, help="the observer's object name")
    report.add_argument("--out", required=True, type=Path, help="output folder (created if missing)")
    report.add_argument("--replicates", type=int, help="independent runs per sample count (>= 8, default 8)")
    report.add_argument("--max-samples", type=int, help="largest samples per run (default: the observer's / 8)")
    report.add_argument("--min-samples", type=int, help="smallest samples per run (default: max / 64)")
    report.add_argument("--points", type=int, default=7, help="sample counts, spaced geometrically (default 7)")
    demo = commands.add_parser("demo", help="build the demo scene, save it as DIR/demo.blend and render it")
    compare = commands.add_parser("compare", help="compare two readings.json: each observer's difference, "
                                  "combined sigma and z (|z| > 3 flagged)")
    compare.add_argument("before", type=Path, help="the first readings.json (A)")
    compare.add_argument("after", type=Path, help="the second readings.json (B)")
    for sub in (render, report, demo):
        where = sub.add_mutually_exclusive_group()
        where.add_argument("--workers", type=int, help="run on a local Dask cluster of N worker processes")
        where.add_argument("--scheduler", help="run on the Dask cluster whose scheduler is at ADDRESS")
    for sub in (render, demo):
        sub.add_argument("--out", required=True, type=Path, help="output folder (created if missing)")
        sub.add_argument("--samples", type=int, help="samples per fibre/pixel observer (with --target-error: "
                         f"the cap, default {TARGET_CAP:,})")
        sub.add_argument("--target-error", type=float, help="run each observer until this relative error (0-1] "
                         "is reached with a trusted error bar, the cap or the time limit")
        sub.add_argument("--pixel-samples", type=int, help="samples per camera/CCD pixel (with --target-error: "
                         f"a CCD's cap, default {TARGET_CAP:,} / pixels)")
        sub.add_argument("--time-limit", type=float, help="seconds per observer and for the camera (> 0)")
        sub.add_argument("--seed", type=int)
        sub.add_argument("--batch", type=int, help="rays per task (default: automatic; larger tasks suit clusters)")
        sub.add_argument("--observer", action="append", help="measure only these observers (repeatable)")
        sub.add_argument("--no-camera", action="store_true", help="do not render the camera")
        sub.add_argument("--frames", help="frame range A-B (default: the current frame)")
    return parser.parse_args(argv)


def _blender():
    try:
        import bpy
    except ImportError:
        raise RuntimeError("this command needs Blender's Python module: pip install bpy (./dev installs "
                           "it), or run it with Blender's own Python") from None
    from . import register, unregister

    if not hasattr(bpy.types.Scene, "etendue"):
        register()
        atexit.register(unregister)  # bpy 4.5 hangs at exit while Python classes are registered
        if bpy.app.module:  # bpy 4.5 also hangs at exit after opening a file with Python drivers: close it
            atexit.register(bpy.ops.wm.read_factory_settings, use_empty=True)
    return bpy


def _frames(text, current):
    if not text:
        return [current]
    try:
        first, _, last = text.partition("-")
        first, last = int(first), int(last or first)
    except ValueError:
        raise ValueError(f"--frames must be A or A-B with integers, got {text!r}") from None
    if last < first:
        raise ValueError(f"--frames: the range {text!r} is empty")
    return list(range(first, last + 1))


def _apply_overrides(bpy, args):
    from .addon.kinds import KINDS

    scene = bpy.context.scene
    if args.seed is not None:
        scene.etendue.seed = args.seed
    if args.pixel_samples is not None:
        scene.etendue.samples = args.pixel_samples
    if getattr(args, "batch", None) is not None:
        scene.etendue.batch = args.batch
    if args.time_limit is not None:
        scene.etendue.time_limit = args.time_limit
    for obj in bpy.data.objects:
        settings = obj.etendue.observer
        kind = KINDS.get(settings.kind)
        if kind is None:
            continue
        imaging = kind.imaging
        if args.target_error is not None:  # the sample count becomes the cap
            settings.target_error = args.target_error
            settings.samples = max(1, TARGET_CAP // kind.pixels(settings))
        if args.samples is not None and not imaging:
            settings.samples = args.samples
        if args.pixel_samples is not None and imaging:
            settings.samples = args.pixel_samples
        if args.time_limit is not None:
            settings.time_limit = args.time_limit


def _render_frames(bpy, args, scene_name, client, out, interrupt, previous):
    """Measure and render frame by frame into ``out`` (an OutputFolder); readings.json last; then the
    comparison with ``previous`` (the readings.json an earlier run left in the folder).

    Returns the exit status: 0, 1 if anything failed (an observer, a file), 128 + the signal's number
    if ``interrupt`` (an :class:`_Interrupt`) caught SIGINT or SIGTERM.
    """
    from .addon.kinds import KINDS
    from .addon.measure import measure
    from .addon.passes import camera_channels
    from .addon.render import render_camera

    scene = bpy.context.scene
    cancel = interrupt.token
    observers, files, failures, plot_problems = [], [], [], set()
    own = []  # the names this run's observers' files have (written or not): the rest of the folder is not ours
    warnings = _Warner()
    frames = _frames(args.frames, scene.frame_current)
    for index, frame in enumerate(frames):
        if cancel.cancelled:
            print(f"etendue: frames {frames[index]}-{frames[-1]} not started", file=sys.stderr)
            break
        scene.frame_set(frame)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        suffix = f"_{frame:04d}" if len(frames) > 1 else ""
        for m in measure(depsgraph, names=args.observer, progress=_Ticker(), cancel=cancel, client=client):
            warnings.show(m.warnings)
            own += [f"{m.name}{suffix}_power.exr", f"{m.name}{suffix}_spectrum.png", f"{m.name}{suffix}_power.png"]
            if m.error:
                failures.append(m.error)
                observers.append({"name": m.name, "status": "failed", "error": m.error, "frame": frame,
                                  "warnings": m.warnings})
                continue
            if m.not_run:
                observers.append({"name": m.name, "status": "not run", "frame": frame})
                print(f"{m.name:10s} not run (interrupted)")
                continue
            record = dict(m.record, frame=frame)
            if m.power_map is not None:  # a CCD array: its power map also goes to an EXR
                name = f"{m.name}{suffix}_power.exr"
                record["image"] = _write(out, name, m.power_map, failures)
                if record["image"] is not None:
                    files.append({"name": m.name, "file": name})
            if m.plot is not None:  # drawn by addon.measure.store: DIR/<observer>_spectrum.png or _power.png
                plot = f"{m.name}{suffix}_{m.plot.kind}.png"
                try:
                    out.write(plot, lambda p, png=m.plot.png: p.write_bytes(png))
                    record["plot"] = plot
                except OSError as error:
                    failures.append(str(error))
            if m.plot_problem:
                plot_problems.add(m.plot_problem)
            observers.append(record)
            print(_summary(record))
        if args.no_camera or scene.camera is None:
            continue
        own.append(f"{scene_name}{suffix}.exr")
        if cancel.cancelled:
            print(f"{scene.camera.name:10s} camera    not rendered (interrupted)")
            continue
        ticker = _Ticker()
        reading, band, camera_warnings = render_camera(depsgraph, lambda p: ticker(scene.camera.name, p),
                                                       cancel, samples=args.pixel_samples, client=client)
        name = f"{scene_name}{suffix}.exr"
        written = _write(out, name, camera_channels(reading, band), failures)
        if written is not None:
            files.append({"name": scene.camera.name, "file": name, "frame": frame, "status": reading.status})
        print(f"{_camera_summary(scene.camera.name, reading)} -> {written or 'not written'}")
        warnings.show(camera_warnings)
    if not observers and not files and not failures and interrupt.signal is None:
        camera = " (and --no-camera was given)" if args.no_camera else " and no camera"
        entries = " / ".join(kind.menu for kind in KINDS.values())
        raise ValueError(f"nothing to measure: the scene has no Étendue observer{camera} "
                         f"(add one with Add > {entries})")
    document = {"scene": scene_name, "version": __version__, "interrupted": interrupt.name,
                "observers": observers, "images": files}
    try:
        for name in out.remove_stale(own):
            print(f"removed {name}: an earlier run's, of an observer this run did not write")
        print(f"wrote {out.finish(document)}")
    except OSError as error:
        failures.append(str(error))
    for line in previous.report(observers):
        print(line)
    for message in plot_problems:
        print(f"etendue: warning: {message}", file=sys.stderr)
    for message in failures:
        print(f"etendue: error: {message}", file=sys.stderr)
    if interrupt.signal is not None:
        print(f"etendue: interrupted by {interrupt.name}: what finished is written, marked partial or not run",
              file=sys.stderr)
        return interrupt.status
    return 1 if failures else 0


def _write(out, name, channels, failures):
    """Write an EXR into ``out``; its name, or None (the reason appended to ``failures``) if it failed."""
    try:
        out.write_exr(name, channels)
    except OSError as error:
        failures.append(str(error))
        return None
    return name


class _Warner:
    """Prints each warning once, on stderr (observers of one scene share the translation's warnings)."""

    def __init__(self):
        self._seen = set()

    def show(self, messages):
        for message in messages:
            if message not in self._seen:
                self._seen.add(message)
                print(f"etendue: warning: {message}", file=sys.stderr)


class _Interrupt:
    """SIGINT and SIGTERM, while active (a context manager), set ``token`` (an engine CancelToken).

    The first signal lets the running observation finish its tasks in flight and the outputs be
    written (exit status 128 + the signal's number: 130 for SIGINT, 143 for SIGTERM); a second one
    stops at once (KeyboardInterrupt), writing nothing more. Handlers can only be set from the main
    thread; elsewhere none is installed.
    """

    def __init__(self):
        from .engine import CancelToken

        self.token = CancelToken()
        self.signal = None
        self._previous = {}

    @property
    def name(self):
        return None if self.signal is None else signal.Signals(self.signal).name

    @property
    def status(self):
        return 128 + self.signal

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for number in (signal.SIGINT, signal.SIGTERM):
                self._previous[number] = signal.signal(number, self._caught)
        return self

    def __exit__(self, *exc):
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        self._previous.clear()

    def _caught(self, number, frame):
        if self.signal is not None:
            raise KeyboardInterrupt
        self.signal = number
        self.token.cancel()
        print(f"etendue: {self.name}: finishing the tasks in flight, then writing what finished "
              "(send it again to stop at once)", file=sys.stderr)


# A Dask worker preload (the text of a module): the local cluster's workers ignore SIGINT and SIGTERM.
_WORKERS_IGNORE_SIGNALS = """import signal
def dask_setup(worker):
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
"""


@contextmanager
def _signals_left_to_this_process(workers):
    """While a local cluster of ``workers`` processes starts (``--workers``; None: nothing to do), have its
    workers ignore SIGINT and SIGTERM: a Ctrl-C, which the terminal sends to the whole process group,
    would otherwise kill them mid-task and lose what the run has in flight. This process alone acts on
    the signal (:class:`_Interrupt`), keeps what finished and then closes the cluster, whose nannies stop
    their workers (killing any that do not stop); a worker also exits when this process is gone."""
    try:
        import dask
    except ImportError:  # cluster.connect says what to install
        dask = None
    if workers is None or dask is None:
        yield
        return
    preload = list(dask.config.get("distributed.worker.preload", None) or []) + [_WORKERS_IGNORE_SIGNALS]
    with dask.config.set({"distributed.worker.preload": preload}):
        yield


class _Ticker:
    """Progress on stderr, at most once a second: samples, current error, predicted time to finish."""

    def __init__(self):
        self._last = 0.0

    def __call__(self, name, p):
        now = time.monotonic()
        if now - self._last >= 1.0:
            self._last = now
            trust = "" if p.error_trusted else " (not trusted yet)"
            print(f"  {name}: {p.samples_done:,}/{p.samples_total:,} samples, error {p.rel_error:.3%}{trust}, "
                  f"{p.seconds_left:.1f} s left", file=sys.stderr)


def _open(bpy, path):
    if not path.is_file():
        raise ValueError(f"cannot read {path}: no such file")
    try:
        bpy.ops.wm.open_mainfile(filepath=str(path.resolve()), use_scripts=False)  # README: "Untrusted files"
    except RuntimeError as error:
        raise ValueError(f"cannot read {path}: {str(error).strip().splitlines()[-1]}") from None


def _convergence(bpy, args, client, out):
    """Run every strategy of one observer, R replicates per sample count; write the CSVs and the plot
    (through ``out``); print the table, why each pre-asymptotic strategy is so, and the verdict."""
    from .addon.measure import convergence_report
    from .engine.report.convergence import TARGETS, interval, recommendation

    def ticker(label, samples):
        print(f"  {label}: {samples:,} samples x {args.replicates or 8} replicates done", file=sys.stderr)

    with out.staging() as stage:
        rows, paths = convergence_report(bpy.context.evaluated_depsgraph_get(), args.observer, stage, client,
                                         replicates=args.replicates, max_samples=args.max_samples,
                                         min_samples=args.min_samples, points=args.points, progress=ticker)
        paths = [out.adopt(path) for path in paths]
    print(f"{'strategy':16s} {'status':15s} {'slope [95 %]':>20s} {'efficiency [95 %]':>27s}"
          + "".join(f" {'t(' + format(100 * e, 'g') + '%) s':>24s}" for e in TARGETS))
    for row in rows:
        times = "".join(f" {interval(row, f'seconds_to_{e:g}', '.2g'):>24s}" for e in TARGETS)
        mark = "  <- recommended" if row["recommended"] else ""
        print(f"{row['strategy']:16s} {row['status']:15s} {interval(row, 'slope', '+.2f'):>20s} "
              f"{interval(row, 'efficiency', '.2g'):>27s}{times}{mark}")
    for row in rows:
        if row["reason"]:
            print(f"{row['strategy']}: {row['status']}: {row['reason']}")
    print(recommendation(rows))
    for path in paths:
        print(f"wrote {path}")
    return 0


def _summary(record):
    """An observer's line: power +/- error (or why there is none), seconds, and how the run went
    (:func:`etendue.engine.run.readings.describe`: status, samples, the target and forecast, an untrusted
    error bar)."""
    power, error = record["power_W"], record["power_error_W"]
    if power is not None:
        text = f"P = {power:.6e} +/- {'unknown' if error is None else f'{error:.2e}'} {record['units']}"
    else:
        text = f"P unavailable ({record['power_note']})" if record.get("power_note") else ""
    return f"{record['name']:10s} {record['kind']:9s} {text}, {record['seconds']:.2f} s, {describe(record)}"


def _camera_summary(name, reading):
    """The camera's line: mean radiance over the pixels that have samples, seconds, how the run went."""
    sampled = reading.pixel_samples > 0
    mean = np.mean(np.asarray(reading.radiance_W_m2_sr)[sampled]) if sampled.any() else 0.0
    unsampled = f" ({np.count_nonzero(~sampled):,} pixels without samples)" if not sampled.all() else ""
    return (f"{name:10s} camera    mean L = {mean:.6e} W/m^2/sr{unsampled}, {reading.seconds:.2f} s, "
            f"{describe(reading.outcome())}")


def _checked_options(args):
    """Refuse counts < 1 and float options out of range, naming the option (before Blender starts)."""
    for name in ("samples", "pixel_samples", "workers", "batch"):
        value = getattr(args, name, None)
        if value is not None and value < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be an integer >= 1, got {value}")
    target, limit = getattr(args, "target_error", None), getattr(args, "time_limit", None)
    if target is not None and not (np.isfinite(target) and 0 < target <= 1):
        raise ValueError(f"--target-error must be a relative error in (0, 1] (0.01 is 1 %), got {target}")
    if limit is not None and not (np.isfinite(limit) and limit > 0):
        raise ValueError(f"--time-limit must be a finite number of seconds > 0, got {limit}")


def _compare(args):
    """Print the comparison of two readings.json files (:mod:`etendue.engine.report.comparison`)."""
    labels = (str(args.before), str(args.after))
    for line in comparison.report(comparison.compare(comparison.load(args.before), comparison.load(args.after),
                                                     labels)):
        print(line)
    return 0


def main(argv=None):
    args = _arguments(sys.argv[1:] if argv is None else argv)
    if args.command == "compare":
        try:
            return _compare(args)
        except (ValueError, OSError) as error:
            print(f"etendue: error: {error}", file=sys.stderr)
            return 1
    with _Interrupt() as interrupt:
        try:
            return _run(args, interrupt)
        except KeyboardInterrupt:  # a second signal: stop at once
            print(f"etendue: stopped at once by a second {interrupt.name or 'SIGINT'}: "
                  "readings.json of this run not written", file=sys.stderr)
            return interrupt.status if interrupt.signal is not None else 128 + signal.SIGINT
        except (ValueError, OSError, RuntimeError, ImportError) as error:
            print(f"etendue: error: {error}", file=sys.stderr)
            return 1


def _run(args, interrupt):
    from .addon.outputs import OutputFolder

    _checked_options(args)
    bpy = _blender()
    # Read before this run's first file replaces it (the output folder then removes it).
    previous = comparison.Previous(args.out / "readings.json")
    with OutputFolder(args.out) as out:
        if args.command == "demo":
            from .addon.demo import build_demo_scene

            build_demo_scene()
            path = args.out / "demo.blend"
            out.write(path.name, lambda p: bpy.ops.wm.save_as_mainfile(filepath=str(p.resolve()), copy=True))
        else:
            path = args.scene
            _open(bpy, path)
        if args.command != "convergence":
            _apply_overrides(bpy, args)
        with _signals_left_to_this_process(args.workers), cluster.connect(args.scheduler, args.workers) as client:
            if client is not None:
                print(f"etendue: on the Dask cluster at {client.scheduler.address} "
                      f"({len(client.nthreads())} workers)", file=sys.stderr)
            if args.command == "convergence":
                return _convergence(bpy, args, client, out)
            return _render_frames(bpy, args, path.stem, client, out, interrupt, previous)
