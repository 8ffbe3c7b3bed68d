"""Compiled kernels: numba's ``njit`` with the options every kernel of the tracer is compiled with, where
their machine code is cached, and the notice a cold start gives.

``nogil=True`` lets the session's worker threads run kernels side by side; ``cache=True`` keeps the
machine code on disk, so only the first run on a machine pays the compile time. Four variants, all compiled
without reference counting: :func:`ray_loop` (a loop over rays that allocates nothing), :func:`per_ray`
(one ray's work, inlined into its caller), :func:`per_vertex` (a large stage of one vertex, inlined
into its callers' machine code) and :func:`per_ray_call` (called: a rarely taken branch).

The cache directory: ``NUMBA_CACHE_DIR`` when the user set it; otherwise the one the caller names with
:func:`use_cache_directory` (the extension calls it at register time with Blender's user directory for
the extension, which is writable even when the extension itself is installed read-only); otherwise
numba's default (``__pycache__`` beside the source, or a user-wide cache when that is read-only).

A cold start (a kernel compiled because the cache held no machine code for it) prints
:data:`COLD_START_NOTICE` on stderr once per process, then each compiled kernel's name and compile time,
and tells the functions given to :func:`watch_compiling` (the render stats, the Measure status).
"""

import os
import sys
import time

import numba
import numpy as np
from numba.core import config, event

COLD_START_NOTICE = "compiling kernels (first run on this machine) ..."

_KERNELS = set()  # every dispatcher made by kernel(): the cache directory is applied to them


def kernel(function=None, **options):
    """Decorate ``function`` as a compiled kernel: ``numba.njit(nogil=True, cache=True, **options)``.

    Usable bare (``@kernel``) or with numba options (``@kernel(parallel=True)``).
    """
    options = {"nogil": True, "cache": True, **options}

    def compiled(f):
        dispatcher = numba.njit(**options)(f)
        _KERNELS.add(dispatcher)
        return dispatcher

    return compiled if function is None else compiled(function)


def per_ray(function):
    """Decorate a function of one ray or vertex, called from :func:`ray_loop` kernels (or with scalars
    only, from any kernel): inlined into its caller and compiled without numba's reference counting.
    It must not allocate arrays; it reads and writes the ones it is given.

    Why: a call that passes arrays costs far more than its arithmetic (its arguments are copied
    field by field, and where counting is on, every array costs two atomic operations); inlined into a
    loop compiled without counting, a closest-hit query over one rectangle costs ~14 ns instead of ~90.
    """
    return kernel(function, _nrt=False, inline="always")


def per_vertex(function):
    """Like :func:`per_ray`, for a large function (a whole vertex stage: light selection, a traced light
    ray, sampling) called from several kernels: compiled once, then inlined by LLVM into each caller's
    machine code (``forceinline``) rather than by numba into each caller's IR.

    Why: numba's IR inlining recompiles the inlined function at every call site, and nested inlining
    multiplies that: inlined so, the Lambertian vertex made the bounce-round kernel's cold compile ~1.5x
    longer (its inlining pass alone took half the time). Called instead of inlined, it cost ~400 ns a
    vertex on top of its ~200 ns of work (its arguments, the scene's ~70 tables, are copied field by field).
    """
    return kernel(function, _nrt=False, forceinline=True)


def per_ray_call(function):
    """Like :func:`per_ray`, but called rather than inlined: for a branch that few rays take (a textured
    emitter's lookup), which kernels should not compile into themselves. A call pays for copying its
    arguments field by field (~400 ns for a function given the scene's ~70 tables), so nothing that
    every ray or vertex runs is called."""
    return kernel(function, _nrt=False)


def ray_loop(function=None, **options):
    """Decorate a kernel that loops over rays or vertices calling :func:`per_ray` functions: compiled
    without reference counting, so it allocates nothing: its caller passes every array it reads or
    writes, scratch space included."""
    return kernel(function, _nrt=False, **options)


def kernel_array(value, shape, dtype):
    """``value`` broadcast to ``shape`` in a new writable C-contiguous array of ``dtype``, for a kernel's
    argument: numba types a read-only array (a broadcast view, say) apart from a writable one, and
    compiles every kernel it reaches once more for it."""
    out = np.empty(shape, dtype=dtype)
    out[...] = value
    return out


def use_cache_directory(directory):
    """Cache the kernels' machine code in ``directory`` (created if needed), unless the user set
    ``NUMBA_CACHE_DIR``; ``None`` keeps the user's or numba's default.

    Applies to the kernels defined so far (their on-disk cache is re-opened there: call it before they
    first run) and to every kernel defined later. Returns the directory in use, ``None`` for numba's
    default.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    if directory is None:
        return config.CACHE_DIR or None
    os.makedirs(directory, exist_ok=True)
    config.CACHE_DIR = str(directory)
    for dispatcher in _KERNELS:
        dispatcher.enable_caching()  # a new FunctionCache, located by config.CACHE_DIR
    return config.CACHE_DIR


class ColdStart(event.Listener):
    """Times the compilations of the kernels whose cache was cold (numba's ``numba:compile`` event fires
    only when no cached machine code was found); a kernel compiled while another compiles (a kernel
    calling a kernel) counts within the outer one.

    ``seconds`` is the total compile time in this process (s), ``kernels`` the names compiled, in order
    (a compilation that fails is in neither), ``compiling`` whether a compilation is running now.
    """

    def __init__(self):
        self.seconds, self.kernels, self.compiling = 0.0, [], False
        self._depth, self._started, self._noticed = 0, 0.0, False
        self._watchers = []

    def on_start(self, event):
        if event.data["dispatcher"] not in _KERNELS:
            return
        self._depth += 1
        if self._depth > 1:
            return
        self._started, self.compiling = time.perf_counter(), True
        if not self._noticed:
            self._noticed = True
            print(f"étendue: {COLD_START_NOTICE}", file=sys.stderr, flush=True)
        self._tell(COLD_START_NOTICE)

    def on_end(self, event):
        dispatcher = event.data["dispatcher"]
        if dispatcher not in _KERNELS:
            return
        self._depth -= 1
        if self._depth:
            return
        self.compiling = False
        # Compiled: the dispatcher holds the overload (numba 0.68's Event.is_failed reads inverted).
        if tuple(event.data["args"]) in dispatcher.overloads:  # a failed compilation raises its own error
            took = time.perf_counter() - self._started
            self.seconds += took
            self.kernels.append(dispatcher.py_func.__name__)
            print(f"étendue: compiled {self.kernels[-1]} in {took:.2f} s", file=sys.stderr, flush=True)
        self._tell(self.status())

    def status(self):
        """One line for the render stats and the Measure status: ``""`` before any cold compile."""
        if self.compiling:
            return COLD_START_NOTICE
        if not self.kernels:
            return ""
        return f"kernels compiled in {self.seconds:.1f} s (first run on this machine)"

    def watch(self, callback):
        """Call ``callback(status line)`` when a cold compile starts and ends; returns the function that
        stops it."""
        self._watchers.append(callback)
        return lambda: self._watchers.remove(callback)

    def _tell(self, line):
        for callback in list(self._watchers):
            callback(line)


# numba compiles under its global compiler lock, so on_start/on_end never run side by side.
COLD_START = ColdStart()
event.register("numba:compile", COLD_START)
watch_compiling = COLD_START.watch
