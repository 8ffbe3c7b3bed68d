"""Observation sessions: split an observation into tasks, run them on threads, merge, report.

An observation of ``samples`` samples (per pixel, for imaging observers) is cut into tasks of about
``batch`` rays. Task ``i`` draws from the random stream (seed, i) and covers a fixed tile of pixels and
a fixed slice of their samples, so its result depends on nothing but (seed, i). Tasks run on a thread
pool (Embree and large numpy operations release the GIL), or wherever the runner :meth:`Session.run` is
given sends them (:mod:`.runners`; a Dask cluster: :mod:`.cluster`), and are merged strictly in task
order: a fixed sample count gives bit-identical readings for any number of threads or workers. A
session can stop early on a cancel token, a time limit or a target relative error (with a trusted
error bar); the reading says why (``stopped_by``), is ``partial`` unless the request was met, and keeps
everything merged so far. Such a run is reproducible only in its task count: where it stops depends on
how fast tasks finish.
Before a run the session estimates its peak memory (:meth:`Session.memory_estimate`) and lowers the
batch, or refuses, beyond its memory budget.
"""

import os
import threading
import time
from collections import Counter, deque
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .. import arguments
from ..geometry.mesh import TriangleMesh
from ..geometry.shapes import Sphere
from ..geometry.transform import translate
from ..integrator import path, rounds
from ..observers.cameras import PinholeCamera
from ..sampling import qmc
from ..sampling.random import stream
from ..scene.materials import Material, emitter
from ..scene.scene import Scene
from ..spectral.spectrum import Band, PhotonsPerJoule, ProductSpectrum, SpectralFunction
from ..surfaces.diffuse import Lambertian
from ..surfaces.principled import Principled
from . import allocator
from .estimators import Accumulator, RandomisedEstimate, headline
from .readings import ObservationInfo, Reading, Run
from .runners import ThreadRunner

DEFAULT_BAND = Band(380.0, 780.0, 40)


class CancelToken:
    """Set from any thread to stop a running session after the tasks already running finish."""

    def __init__(self):
        self._event = threading.Event()

    def cancel(self):
        self._event.set()

    @property
    def cancelled(self):
        return self._event.is_set()


@dataclass
class Progress:
    """What a progress callback receives after each merged task.

    ``snapshot()`` builds the reading of everything merged so far (status "partial"), e.g. to refine
    a displayed image as tasks merge; ``snapshot(spectral_errors=False)`` leaves the per-bin errors out
    (None; a displayed image needs none, and they are most of a many-bin image's cost);
    ``pass_complete`` is True when every pixel has the same number of samples (the end of a refinement
    pass); ``error_trusted`` whether ``rel_error``'s error bar can be
    trusted yet (:func:`~etendue.engine.run.estimators.trusted`); ``seconds_left`` the least of the time to all samples,
    the forecast time to the target and the time limit's remainder. ``rel_error`` and
    ``error_trusted`` are computed when first read, like ``snapshot()`` from what has been merged by
    then (read them in the callback): a pass over every pixel (70 ms for a megapixel CCD) is too much to
    spend after every task for a callback that looks once a second. With a target error they are the
    values the stopping rule used after this task.
    """

    samples_done: int
    samples_total: int
    seconds: float
    seconds_left: float
    pass_complete: bool = True
    snapshot: object = None
    headline: object = None  # () -> (rel_error, error_trusted), evaluated once, on first use

    @cached_property
    def _headline(self):
        return self.headline() if self.headline is not None else (np.nan, False)

    @property
    def rel_error(self):
        """The relative standard error of everything merged so far (RMS over lit pixels for images)."""
        return self._headline[0]

    @property
    def error_trusted(self):
        return self._headline[1]


@dataclass(frozen=True)
class _Task:
    index: int
    pixel_start: int
    pixel_stop: int
    samples_per_pixel: int
    randomisation: int = -1  # >= 0: the quasi-random randomisation this task draws points from
    first_point: int = 0


MIN_BATCH = 256  # rays per task at least, when the memory budget lowers the batch
SPECTRAL_VALUES_PER_TASK = 2**21  # rays x traced bins per task by default (16 MiB per spectral array)
MEMORY_BUDGET_FRACTION = 0.5  # of physical memory: the default memory budget of a session


def default_memory_budget():
    """Half the machine's physical memory (bytes); 8 GiB where the system does not say."""
    try:
        return MEMORY_BUDGET_FRACTION * os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return MEMORY_BUDGET_FRACTION * 16 * 2**30


# Key space of the quasi-random randomisations' scramble streams, apart from the tasks' own streams.
_QMC_KEY = 2**62
#: Bounce rounds whose uniforms continue a quasi-random point (as far as the sequence's 16 dimensions
#: reach). Measured on bench (g) (a camera in a grey room, 16 spp).
QUASI_RANDOM_ROUNDS = 2


FIRST_TILE_FRACTION = 16  # a large progressive run's first task is 1/16 of a tile (its first pixels come sooner)


def _plan(n_pixels, samples, batch, passes=1):
    """Tasks covering ``samples`` samples of each of ``n_pixels`` pixels, about ``batch`` rays each.

    Tasks run pass by pass: each pass gives every pixel the same number of samples (at least
    ``passes`` passes when there are that many samples), so a partial result is a uniform image.
    A progressive render (more than one pass) whose passes are at least FIRST_TILE_FRACTION tiles (a
    large image: F12's frame) or one sample per pixel each (the viewport's refinement) starts its first
    pass with smaller tiles, 1 / FIRST_TILE_FRACTION of a tile, doubling up to the full tile: its first
    pixels are ready in a sixteenth of a task's time, at the cost of four more tasks. (A pass of a few
    tiles of several samples shows its first pixels within a small share of the pass anyway.) A
    generator: a long observation's tasks are made as they are needed.
    """
    per_pass = max(1, -(-samples // max(1, passes)))
    tile = min(n_pixels, max(1, batch // per_pass))
    chunk = min(per_pass, max(1, batch // tile))
    index = 0
    for s0 in range(0, samples, chunk):
        spp = min(chunk, samples - s0)
        ramp = s0 == 0 and passes > 1 and (n_pixels >= FIRST_TILE_FRACTION * tile or per_pass == 1)
        p0, size = 0, max(1, tile // FIRST_TILE_FRACTION) if ramp else tile
        while p0 < n_pixels:
            yield _Task(index, p0, min(p0 + size, n_pixels), spp)
            index, p0, size = index + 1, p0 + size, min(tile, 2 * size)


def _plan_quasi_random(n_pixels, samples, batch, randomisations, nets=False):
    """Tasks for quasi-random sampling: each randomisation gets samples / R consecutive points of every
    pixel, handed out round-robin over the randomisations (then over tiles of pixels) so that a run
    stopped early still has every randomisation, and every pixel has as many points as the others
    at the end of each round (a pass). ``nets``: points per task a power of two, so that some round
    ends where every randomisation holds 2^m points (a whole scrambled net: the target's checkpoints)."""
    per = -(-samples // randomisations)
    if n_pixels == 1:
        tile, chunk = 1, min(per, max(1, batch // randomisations))
    else:
        chunk = min(per, max(1, batch // (randomisations * n_pixels)))
        tile = min(n_pixels, max(1, batch // chunk))
    if nets:
        chunk = 1 << (chunk.bit_length() - 1)
    index = 0
    for first in range(0, per, chunk):
        for r in range(randomisations):
            for p0 in range(0, n_pixels, tile):
                yield _Task(index, p0, min(p0 + tile, n_pixels), min(chunk, per - first), r, first)
                index += 1


class Session:
    """Runs one observer over one compiled scene.

    ``response``: optional spectral response R(lambda) (filter x quantum efficiency, dimensionless);
    ``photons``: report photons/s instead of W. Both weight the emitted spectra before bin averaging
    (bins hold averages of L R lambda / hc), so they are exact for any spectrum.
    ``quasi_random``: draw the observer's own uniforms (aperture point, direction, strategy; a camera's
    position within each pixel) from ``randomisations`` independently scrambled Sobol sequences
    (randomised QMC); the error bar is the spread of the randomisations' estimates. The pixels of an
    imaging observer share each randomisation's sequence, decorrelated by a Cranley-Patterson rotation
    of their own (a hashed shift per pixel and randomisation; unbiased, though a rotated net is no
    longer stratified in every elementary interval as a single pixel's scrambled points are). Where the
    paths run in bounce rounds, the same points carry on into the first :data:`QUASI_RANDOM_ROUNDS` rounds'
    uniforms (light sample, direction, roulette: as many rounds as the sequence's dimensions hold);
    later uniforms stay pseudo-random.
    ``batch``: rays per task (default 65536 for flat scenes, 32768, fewer beyond 64 bins: at most
    SPECTRAL_VALUES_PER_TASK rays x bins). ``memory_budget`` (bytes; default half the physical memory):
    the batch is halved while the estimate exceeds it, and a session that cannot fit even MIN_BATCH rays
    per task raises ValueError naming the pixels and bins.
    """

    def __init__(self, scene, observer, band=DEFAULT_BAND, seed=0, max_depth=1000, roulette_floor=0.05,
                 response=None, photons=False, threads=2, batch=None, quasi_random=False, randomisations=16,
                 memory_budget=None):
        if not scene.has_emitters:
            raise ValueError("the scene has no emitter: every reading would be 0")
        if response is not None and not isinstance(response, SpectralFunction):
            raise ValueError("response must be a SpectralFunction")
        max_depth = arguments.integer("max_depth", max_depth, 1)
        threads = arguments.integer("threads", threads, 1)
        batch = None if batch is None else arguments.integer("batch", batch, 1)
        randomisations = arguments.integer("randomisations", randomisations, 2)
        stream(seed, 0)  # validates the seed
        if quasi_random and observer.dimensions == 0:
            raise ValueError(f"quasi_random sampling needs an observer that samples (a {observer.kind} does not)")
        self.quasi_random, self.randomisations = bool(quasi_random), randomisations
        allocator.tune()
        self.scene, self.observer, self.band, self.seed = scene, observer, band, int(seed)
        self.max_depth, self.roulette_floor = max_depth, float(roulette_floor)
        self.threads, self.response = threads, response
        weight = response
        if photons:
            weight = PhotonsPerJoule() if weight is None else ProductSpectrum(weight, PhotonsPerJoule())
        self.photons = bool(photons)
        self.compiled = scene.compile(band, emission_weight=weight)
        self.observer_lights = self.compiled.observer_lights(observer.targets)
        # The quasi-random points' dimensions: the observer's, then the first bounce rounds' uniforms.
        rounds_read = min(QUASI_RANDOM_ROUNDS, path.quasi_random_rounds(self.compiled, qmc.MAX_DIMENSIONS
                                                                        - observer.dimensions))
        self._dimensions = observer.dimensions + rounds.UNIFORMS_PER_ROUND * rounds_read if quasi_random else 0
        # Measured on the benchmark scenes: 65536 rays per task for flat (one-bin) scenes, 32768 when
        # every ray carries many bins (larger batches then fall out of the caches); with more bins,
        # fewer rays, so that a task holds at most SPECTRAL_VALUES_PER_TASK values per spectral array.
        if batch is None:
            bins = self.compiled.bins
            batch = 65536 if bins <= 4 else min(32768, max(MIN_BATCH, SPECTRAL_VALUES_PER_TASK // bins))
        self.memory_budget = default_memory_budget() if memory_budget is None else \
            arguments.real("memory_budget", memory_budget, "bytes")
        self.batch = self._fit_batch(batch)
        self.counters = Counter()
        self._lock = threading.Lock()
        self._sequences = {}

    def memory_estimate(self, samples=None, batch=None):
        """Estimated peak memory of a run of ``samples`` (per pixel; None: a long run) in bytes, from
        bins x batch x image size.

        The accumulator holds per pixel a mean and M2 per traced bin and eight per-pixel scalars
        (P (16 B + 64) bytes, times R randomisations for quasi-random sampling); each running task
        (one per thread) about 128 B per ray and traced bin (32 B where the whole bounce loop runs in
        one kernel, :mod:`~etendue.engine.integrator.rounds`: it keeps only L, which then holds the task's
        weighted values, and the throughput per bin, plus a temporary) plus 512 B per ray (the integrator's
        spectral throughputs and its per-ray geometry; measured with tracemalloc on scattering
        scenes: 40-110 B and ~2-4 kB per ray at 40 bins); up to the runner's window of finished tasks
        wait to be merged; quasi-random tasks add their points (3 x 8 B per dimension and ray); the reading adds about (4 B + 2 B_band + 6) doubles per pixel (4 times that with quasi-random
        sampling: the randomisations' estimates are combined into it; measured).
        """
        batch = self.batch if batch is None else batch
        pixels, bins, band_bins = self.observer.n_pixels, self.compiled.bins, self.band.bins
        if samples is not None:  # a short run's tasks hold all its rays (a randomisation's share, for RQMC)
            per_task = -(-samples // self.randomisations) if self.quasi_random else samples
            batch = min(batch, per_task * pixels)
        parts = self.randomisations if self.quasi_random else 1
        accumulator = parts * pixels * (16 * bins + 64)
        reading = 8 * pixels * (4 * bins + 2 * band_bins + 6) * (4 if self.quasi_random else 1)
        per_bin = 32 if rounds.eligible(self.compiled) else 128
        tasks = self.threads * batch * (per_bin * bins + 512)
        waiting = 2 * self.threads * min(pixels, batch) * (16 * bins + 64)
        # Quasi-random tasks hold their points, shifted per pixel, and the dither: ~3 copies of
        # dimensions doubles per ray.
        points = self.threads * batch * 24 * self._dimensions
        return accumulator + reading + tasks + waiting + points

    def _fit_batch(self, batch):
        """``batch``, halved (down to MIN_BATCH rays) while the run's memory estimate exceeds the budget;
        ValueError naming the settings if even that does not fit."""
        while self.memory_estimate(batch=batch) > self.memory_budget and batch > MIN_BATCH:
            batch = max(MIN_BATCH, batch // 2)
        need = self.memory_estimate(batch=batch)
        if need > self.memory_budget:
            obs = self.observer
            size = f"{obs.pixels[0]} x {obs.pixels[1]} pixels" if obs.n_pixels > 1 else "1 pixel"
            raise ValueError(f"the {obs.kind} ({size}, {self.band.bins} bins"
                             f"{', quasi-random' if self.quasi_random else ''}) needs about {need / 2**30:.1f} GiB, "
                             f"more than the memory budget of {self.memory_budget / 2**30:.1f} GiB (memory_budget): "
                             "lower the bins or the pixels (resolution)")
        return batch

    @cached_property
    def info(self):
        """What this session's readings say about the observation (:class:`~.readings.ObservationInfo`)."""
        obs, effects = self.observer, self.compiled.effects
        return ObservationInfo(kind=obs.kind, sampling=obs.sampling_name, imaging=bool(obs.imaging),
                               pixels=tuple(obs.pixels), has_power=bool(obs.has_power),
                               etendue_m2_sr=float(obs.etendue), band=self.band, seed=self.seed,
                               units="photons/s" if self.photons else "W", quasi_random=self.quasi_random,
                               effects=tuple(effects.simulated), effects_skipped=tuple(effects.skipped))

    @property
    def quasi_random_dimensions(self):
        """The dimensions of each ray's quasi-random point: the observer's, then the bounce rounds' it
        reaches into (0 when pseudo-random)."""
        return self._dimensions

    def description(self):
        """The picklable arguments that rebuild this session elsewhere: ``Session(**description)``.

        A cluster worker builds its own session (and Embree scenes) from them; threads do not matter
        there (each worker thread runs one task at a time).
        """
        return dict(scene=self.scene, observer=self.observer, band=self.band, seed=self.seed,
                    max_depth=self.max_depth, roulette_floor=self.roulette_floor, response=self.response,
                    photons=self.photons, threads=1, batch=self.batch, quasi_random=self.quasi_random,
                    randomisations=self.randomisations, memory_budget=self.memory_budget)

    def _sequence(self, randomisation):
        """The scrambled Sobol sequence of one randomisation (built once, shared by its tasks)."""
        with self._lock:
            if randomisation not in self._sequences:
                rng = stream(self.seed, _QMC_KEY + randomisation)
                self._sequences[randomisation] = qmc.Sobol(self._dimensions, rng)
            return self._sequences[randomisation]

    def _run_task(self, task):
        rng = stream(self.seed, task.index)
        obs = self.observer
        pixels = np.repeat(np.arange(task.pixel_start, task.pixel_stop), task.samples_per_pixel)
        uniforms = None
        if task.randomisation >= 0:
            uniforms = self._sequence(task.randomisation).points(task.first_point, task.samples_per_pixel)
            if obs.n_pixels > 1:  # every pixel its own rotation of the shared points
                tile = np.arange(task.pixel_start, task.pixel_stop)
                key = (self.seed * self.randomisations + task.randomisation) % 2**64
                shift = qmc.hashed_uniforms(key, tile, uniforms.shape[0])
                uniforms = np.repeat(shift, task.samples_per_pixel, axis=1) + np.tile(uniforms, tile.size)
                uniforms -= np.floor(uniforms)
            # A uniform dither inside each point's 2^-32 cell removes the 32-bit grid's bias (~1e-10).
            uniforms += rng.random(uniforms.shape) * 2.0**-32
            np.minimum(uniforms, np.nextafter(1.0, 0.0), out=uniforms)
        own, later = uniforms, None  # the observer's dimensions, then the bounce rounds'
        if uniforms is not None and len(uniforms) > obs.dimensions:
            own, later = uniforms[:obs.dimensions], uniforms[obs.dimensions:]
        rays = obs.generate(rng, pixels, self.observer_lights, own)
        counters = Counter()
        L, truncated = path.radiance(self.compiled, rays.origins, rays.directions, rng, self.max_depth,
                                     self.roulette_floor, counters, uniforms=later)
        value = L  # the radiance's array becomes the samples' values W L (W per nm, or radiance)
        with np.errstate(over="ignore", invalid="ignore"):
            value *= rays.weights
        if rays.area_points is not None and self.compiled.lights.n_deltas:
            offset = 64 * np.finfo(float).eps * (np.abs(rays.area_points).max(axis=0) + self.compiled.scale)
            value += obs.area * path.delta_irradiance(self.compiled, rays.area_points, obs.axis, obs.acceptance,
                                                            offset)
        width = self.band.bin_width_nm if value.shape[0] > 1 else self.band.width_nm
        with np.errstate(over="ignore", invalid="ignore"):
            totals = value.sum(axis=0) * width
        # A non-finite value makes its sample's total non-finite (NaN and inf propagate through the sum),
        # so the totals alone tell.
        if not np.all(np.isfinite(totals)):
            raise FloatingPointError(f"non-finite radiance or power in task {task.index}: the scene's "
                                     "spectra or geometry produce overflow (values beyond float64 range)")
        acc = Accumulator.from_samples(task.pixel_stop - task.pixel_start, pixels - task.pixel_start, value, totals)
        counters["truncated_paths"] = int(truncated.sum())
        return acc, counters

    def run(self, samples, time_limit=None, target_rel_error=None, progress=None, cancel=None,
            min_samples=10_000, min_nonzero=100, passes=1, runner=None):
        """Observe with ``samples`` samples (per pixel for imaging observers); returns a Reading.

        Runs until every sample ran, ``cancel`` is set, ``time_limit`` seconds (>= 0; None: no limit)
        have passed, or, with ``target_rel_error`` (in (0, 1]; ``samples`` is then the cap), the relative
        standard error of the total (RMS over lit pixels for images) is at or below the target with an
        error bar that can be trusted (:func:`~etendue.engine.run.estimators.trusted`), after at least ``min_samples``
        samples and ``min_nonzero`` non-zero ones in all. The reading says which (``stopped_by``) and is
        "complete" only if the request was met (:mod:`.readings`). The time limit is checked while tasks
        run: at most the tasks already running (one task's time) finish after it, and are kept.
        ``passes``: refinement passes for imaging observers (see :class:`Progress`).
        ``runner``: where the tasks run, a callable session -> :class:`~.runners.Runner` (None: this
        process's threads; ``cluster.runner(client)``: a Dask cluster, :mod:`.cluster`); the reading of
        a fixed sample count is the same bit for bit.
        With quasi-random sampling the target is checked only at its checkpoints: when every
        randomisation holds 2^m points of every pixel (a whole scrambled net; tasks are then planned in
        powers of two and none beyond a checkpoint runs before it is checked) and at the cap. There the
        R randomisations' estimates are independent and alike, so their spread is the error of their
        mean (R - 1 degrees of freedom: uncertain by about 1 / sqrt(2 (R - 1)), 18 % for R = 16, and
        trusted by the same rule as plain Monte Carlo's, from the R means' kurtosis); between checkpoints
        the true error falls by sqrt(2) (plain) to 2 or more (QMC), which outweighs that scatter: where
        the run stops the actual error is 0.90-0.92 of the target (RMS) in a simulation of 16 replicates
        whose errors fall only as n^-1/2, 0.65-0.77 measured on a CCD (tests/engine/test_quasi_random.py).
        Checking after every round instead would stop on the first round whose spread is low by chance:
        1.15 times the target in the same simulation.
        """
        samples = arguments.integer("samples", samples, 1)
        if time_limit is not None:
            time_limit = arguments.real("time_limit", time_limit, "s")
            if time_limit < 0:
                raise ValueError(f"time_limit must be >= 0 s (None: no limit), got {time_limit!r}")
        if target_rel_error is not None:
            target_rel_error = arguments.real("target_rel_error", target_rel_error)
            if not 0 < target_rel_error <= 1:
                raise ValueError(f"target_rel_error must be in (0, 1] (a relative error), got {target_rel_error!r}")
        min_samples = arguments.integer("min_samples", min_samples, 0)
        min_nonzero = arguments.integer("min_nonzero", min_nonzero, 0)
        passes = arguments.integer("passes", passes, 1)
        obs = self.observer
        nets = self.quasi_random and target_rel_error is not None  # the target waits for whole nets
        if self.quasi_random:
            tasks = _plan_quasi_random(obs.n_pixels, samples, self.batch, self.randomisations, nets)
            acc = RandomisedEstimate(obs.n_pixels, self.compiled.bins, self.randomisations)
        else:
            tasks = _plan(obs.n_pixels, samples, self.batch, passes)
            acc = Accumulator(obs.n_pixels, self.compiled.bins)
        runner = (ThreadRunner if runner is None else runner)(self)
        start = time.perf_counter()
        watch = _Watch(cancel, None if time_limit is None else start + time_limit)
        stopped_by = "samples"
        rel, trusted_now = np.nan, False
        pending = deque()
        next_task = next(tasks, None)
        total_samples = samples * obs.n_pixels

        def target_met():
            return (target_rel_error is not None and trusted_now and rel <= target_rel_error
                    and acc.count.sum() >= min_samples and acc.nonzero.sum() >= min_nonzero
                    and (not nets or checkpoint()))

        def checkpoint():
            """Quasi-random with a target: every randomisation holds the same 2^m points of every pixel,
            or every task has run."""
            counts = np.array([part.count for part in acc.parts])
            points = int(counts.flat[0])
            return bool(np.all(counts == points)) and (points & (points - 1) == 0 or next_task is None)

        def snapshot(a=acc, t=0.0, spectral_errors=True):
            return Reading.from_accumulator(self.info, a, Run("partial", None, samples, t, time_limit, target_rel_error,
                                                             counters=dict(self.counters)), spectral_errors)

        try:
            while next_task is not None or pending:
                reason = watch.reason()
                met = reason is None and target_met()
                if met and not pending:
                    reason = "target"
                # Once the target is met no task is submitted, the pending ones are merged (in order, so
                # the reading stays that of a prefix of the tasks) and the target checked again.
                while (reason is None and not met and next_task is not None and len(pending) < runner.window
                       and not (nets and pending and _opens_net(next_task))):  # a checkpoint waits for its net
                    pending.append((next_task, runner.submit(next_task)))
                    next_task = next(tasks, None)
                if reason is not None:
                    stopped_by = reason
                    for task, result in runner.stop(list(pending)):
                        self._merge(acc, task, result)
                    if target_rel_error is not None:
                        rel, trusted_now = headline(acc)
                    break
                task, future = pending[0]
                result = runner.result(future, watch)
                if result is None:  # cancelled or out of time while waiting: the stop branch handles it
                    continue
                pending.popleft()
                self._merge(acc, task, result)
                if target_rel_error is not None and (not nets or checkpoint()):  # a target needs the error
                    rel, trusted_now = headline(acc)
                if progress is not None:
                    elapsed = time.perf_counter() - start
                    done_samples = int(acc.count.sum())
                    left = elapsed * (total_samples - done_samples) / max(done_samples, 1)
                    if target_rel_error is not None and np.isfinite(rel) and rel > 0:
                        left = min(left, elapsed * ((rel / target_rel_error) ** 2 - 1.0))
                    if time_limit is not None:
                        left = min(left, time_limit - elapsed)
                    uniform = bool(acc.count.min() == acc.count.max())
                    known = (rel, trusted_now) if target_rel_error is not None else None
                    progress(Progress(done_samples, total_samples, elapsed, max(left, 0.0), uniform,
                                      lambda spectral_errors=True, a=acc, t=elapsed: snapshot(a, t, spectral_errors),
                                      (lambda k=known: k) if known is not None else (lambda a=acc: headline(a))))
        finally:
            runner.close()
        seconds = time.perf_counter() - start
        reached = target_met()
        if stopped_by == "samples" and reached:
            stopped_by = "target"
        done = reached if target_rel_error is not None else stopped_by == "samples"
        return Reading.from_accumulator(self.info, acc, Run("complete" if done else "partial", stopped_by, samples,
                                                            seconds, time_limit, target_rel_error, reached,
                                                            dict(self.counters)))

    def _merge(self, acc, task, result):
        partial, counters = result
        acc.merge_task(partial, task)
        with self._lock:
            self.counters.update(counters)


def _opens_net(task):
    """Whether ``task`` (quasi-random) is the first of the round that starts every randomisation's points
    at 2^m: the checkpoint before it must be checked first."""
    first = task.first_point
    return first > 0 and first & (first - 1) == 0 and task.randomisation == 0 and task.pixel_start == 0


class _Watch:
    """Why a run must stop now, if it must: "cancel" (the token is set) or "time" (past the deadline).
    Its ``cancelled`` flag is what the runners poll while they wait for a result."""

    def __init__(self, cancel, deadline):
        self._cancel, self._deadline = cancel, deadline

    def reason(self):
        if self._cancel is not None and self._cancel.cancelled:
            return "cancel"
        if self._deadline is not None and time.perf_counter() >= self._deadline:
            return "time"
        return None

    @property
    def cancelled(self):
        return self.reason() is not None


def observe(scene, observer, samples, band=DEFAULT_BAND, seed=0, time_limit=None, target_rel_error=None,
            progress=None, cancel=None, runner=None, **options):
    """Observe ``scene`` with ``observer``: the one-call API. ``options`` go to :class:`Session`;
    ``runner`` says where the tasks run (:meth:`Session.run`; ``cluster.runner(client)`` for a Dask
    cluster)."""
    session = Session(scene, observer, band=band, seed=seed, **options)
    return session.run(samples, time_limit=time_limit, target_rel_error=target_rel_error,
                       progress=progress, cancel=cancel, runner=runner)


def warm_up():
    """Load the tracer's compiled kernels into this process, by one tiny observation; returns the seconds
    it took.

    A 4 x 4 pinhole camera, 4 samples per pixel, looking at a box (a triangle mesh) of Blender's default
    material (a Principled BSDF), then of a grey Lambertian one, under an emitting sphere: Embree's traversal and the light sampler's
    kernels run once, so they come from the cache (or are compiled into it when it is cold) here rather
    than in the first render, and the Principled model's albedo tables are computed (once per process).
    The first kernel call of a process also sets numba's own machinery up (about 0.5 s on the benchmark
    machine; the tables 0.25 s): the add-on runs this on a background thread when it is registered, so
    F12 and the viewport do not pay it.
    """
    start = time.perf_counter()
    corners = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-3.0, -2.0)])
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    # The box grey and Lambertian as well: that scene takes the bounce rounds' kernel (integrator.rounds).
    for bsdf in (Principled(), Lambertian(0.5)):
        scene = Scene()
        scene.add(TriangleMesh(corners, faces), Material(bsdf=bsdf))
        scene.add(Sphere(0.5), emitter(1.0), translate(0.0, 2.0, -1.0))
        Session(scene, PinholeCamera((4, 4), 1.0), band=Band(400.0, 700.0, 1), threads=1).run(4)
    return time.perf_counter() - start
