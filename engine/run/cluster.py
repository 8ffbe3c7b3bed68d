"""Observations on a Dask cluster: the same tasks as in-process, run by ``distributed`` workers.

:meth:`Session.run(..., runner=runner(client)) <etendue.engine.Session.run>` hands its tasks to a
:class:`DaskRunner` (the :class:`~.runners.Runner` protocol). The session's description (scene, observer, options: :meth:`Session.description`)
is scattered to every worker once per run; each worker builds its own session, compiled scene and
Embree scenes from it on its first task and reuses them for every later task of the run (kept by the
run's token, dropped when the run ends). Descriptions, tasks and results travel as bytes that name
Étendue's classes relative to the package, so a client that imports Étendue under another name (the
Blender extension, ``bl_ext.<repo>.etendue``) works with workers that have the plain ``etendue``
installed; only ``etendue.engine`` objects can travel (workers have no Blender).

Tasks are the in-process ones, (seed, task index) keyed, and their results merge in task order on the
client, so a fixed-sample reading is bit-identical for 1, 2 or N workers (on identical CPUs and library
builds) and to the in-process run. A worker that dies loses nothing: Dask
re-runs its tasks elsewhere (tasks are deterministic, so a re-run gives the same result), up to
``distributed.scheduler.allowed-failures`` deaths per task.

:func:`connect` opens a client on an existing scheduler (failing within a few seconds when it cannot be
reached) or on a local cluster of worker processes on 127.0.0.1. ``distributed`` is the optional
``cluster`` extra, imported only here and only when a cluster is asked for.
"""

import importlib
import io
import pickle
import threading
import types
import uuid
from collections import OrderedDict
from contextlib import contextmanager
from functools import partial

from .runners import Runner
from .session import Session

# This copy of Étendue's package ("bl_ext.<repo>.etendue" in an installed extension), and the workers'.
_ROOT = __name__.rsplit(".", 3)[0]  # "etendue": this module is etendue.engine.run.cluster
_WORKER_ROOT = "etendue"

CONNECT_TIMEOUT_S = 5.0
# Tasks pending per worker thread: enough to hide Dask's per-task round trips (a few ms here, see
# bench/README.md) behind running tasks, few enough that a long run neither floods the scheduler nor
# holds many results on the workers (measured: 8 beats 2 and 4 by 5-35 %, 16 gains nothing more).
WINDOW_PER_THREAD = 8
# How often (s) a wait for a result looks at the cancel token.
_POLL_S = 0.1


def _distributed():
    try:
        import distributed
    except ImportError:
        raise ImportError("running on a Dask cluster needs the 'distributed' package: install Étendue's "
                          "'cluster' extra (pip install 'etendue[cluster]') or pip install distributed") from None
    return distributed


@contextmanager
def connect(scheduler=None, workers=None, threads_per_worker=1, timeout=CONNECT_TIMEOUT_S):
    """A ``distributed.Client``: on the scheduler at address ``scheduler`` (e.g. "tcp://host:8786"), or
    on a local cluster of ``workers`` worker processes of ``threads_per_worker`` threads, bound to
    127.0.0.1, without dashboard (closed on exit), or None (run in-process) when neither is given.

    An unreachable scheduler raises ConnectionError naming it after ``timeout`` seconds.
    """
    if scheduler is not None and workers is not None:
        raise ValueError("give a scheduler address or a number of local workers, not both")
    if scheduler is None and workers is None:
        yield None
        return
    distributed = _distributed()
    if workers is not None:
        if isinstance(workers, bool) or int(workers) != workers or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        # The scheduler's HTTP server (health checks only, no dashboard) on any free loopback port.
        with distributed.LocalCluster(n_workers=int(workers), threads_per_worker=int(threads_per_worker),
                                      processes=True, host="127.0.0.1", dashboard_address=None,
                                      scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}) as local, \
                distributed.Client(local) as client:
            yield client
        return
    try:
        client = distributed.Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError) as error:
        raise ConnectionError(f"cannot reach the Dask scheduler at {scheduler!r} within {timeout:g} s "
                              f"({error})") from None
    with client:
        yield client


class _Pickler(pickle.Pickler):
    """Pickles Étendue's classes and functions by their names inside the package (``engine.scene.scene``,
    ``Primitive``), so that each side finds them in its own copy of Étendue: workers import it as
    ``etendue``, Blender as ``bl_ext.<repo>.etendue``. Only the engine travels: workers have no bpy."""

    def persistent_id(self, obj):
        if not (isinstance(obj, (type, types.FunctionType)) and obj.__module__.startswith(_ROOT + ".")):
            return None
        module = obj.__module__[len(_ROOT) + 1:]
        if module.split(".")[0] != "engine":
            raise ValueError(f"{obj.__qualname__} (from {obj.__module__}) cannot go to cluster workers: scenes "
                             "sent there may hold only etendue.engine objects (workers have no Blender)")
        return module, obj.__qualname__


class _Unpickler(pickle.Unpickler):
    def persistent_load(self, pid):
        module, qualname = pid
        obj = importlib.import_module(f"{_ROOT}.{module}")
        for name in qualname.split("."):
            obj = getattr(obj, name)
        return obj


def _pack(obj):
    """Bytes that :func:`_unpack` turns back into ``obj`` in any copy of Étendue."""
    buffer = io.BytesIO()
    _Pickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(obj)
    return buffer.getvalue()


def _unpack(data):
    return _Unpickler(io.BytesIO(data)).load()


class _OnWorker:
    """A function of this module as the workers name it: it pickles as ``getattr(import_module(
    "etendue.engine.run.cluster"), name)``, resolved in the worker's own Étendue (``name`` None: the module)."""

    def __init__(self, name=None):
        self.name = name

    def __call__(self, *args):  # in this process (Dask wants a callable): the function itself
        return globals()[self.name](*args)

    def __reduce__(self):
        if self.name is None:
            return importlib.import_module, (f"{_WORKER_ROOT}.engine.run.cluster",)
        return getattr, (_OnWorker(), self.name)


# On a worker: the sessions of the runs it takes part in, by token, least recently used first.
_sessions = OrderedDict()
_sessions_lock = threading.Lock()
_SESSIONS_KEPT = 2  # memory bound for runs whose end a worker never heard of (its client died)


def _session(token, description):
    """This worker's session of run ``token``: built (from the packed description) on its first task,
    then reused. Cached by token, not on the scattered data: Dask may drop a worker's replica of it and
    fetch it again (its active memory manager does), which must not rebuild the scene."""
    with _sessions_lock:
        session = _sessions.pop(token, None) or Session(**_unpack(description))
        _sessions[token] = session
        while len(_sessions) > _SESSIONS_KEPT:
            _sessions.popitem(last=False)
    return session


def _forget(token):
    """On a worker, when a run ends: drop its session (compiled scene, Embree scenes)."""
    with _sessions_lock:
        _sessions.pop(token, None)


def run_task(token, description, task):
    """Run one (packed) task on a worker: the packed (Accumulator, counters) of ``Session._run_task``."""
    return _pack(_session(token, description)._run_task(_unpack(task)))


def runner(client):
    """The runner factory of :meth:`Session.run` for ``client``'s Dask cluster (a ``distributed.Client``):
    a callable session -> :class:`DaskRunner`; None (this process's threads) when ``client`` is None."""
    return None if client is None else partial(DaskRunner, client=client)


class DaskRunner(Runner):
    """Runs a session's tasks on a Dask cluster (the :class:`~.runners.Runner` protocol).

    At most :data:`WINDOW_PER_THREAD` tasks per worker thread (counted when the run starts) are pending;
    results are fetched in task order as they finish. Stopping early keeps the finished prefix of the
    pending tasks and cancels the rest on the cluster.
    """

    def __init__(self, session, client):
        self._client = client
        self._token = uuid.uuid4().hex
        self.window = WINDOW_PER_THREAD * max(1, sum(client.nthreads().values()))
        self._shipped = client.scatter(_pack(session.description()), broadcast=True, hash=False)
        self._outstanding = set()  # futures submitted whose result has not been taken

    def submit(self, task):
        future = self._client.submit(_OnWorker("run_task"), self._token, self._shipped, _pack(task),
                                     key=f"etendue-{self._token}-{task.index}")
        self._outstanding.add(future)
        return future

    def result(self, future, cancel):
        distributed = _distributed()
        while not future.done():
            if cancel is not None and cancel.cancelled:
                return None
            try:
                distributed.wait(future, timeout=None if cancel is None else _POLL_S)
            except TimeoutError:
                pass
        self._outstanding.discard(future)
        try:
            return _unpack(future.result())
        except distributed.KilledWorker as error:
            raise RuntimeError(f"a task was lost with every worker that ran it ({error}): the workers died "
                               "(out of memory? killed?) more often than the scheduler allows a task "
                               "(distributed.scheduler.allowed-failures)") from None

    def stop(self, pending):
        kept = 0
        while kept < len(pending) and pending[kept][1].status == "finished":
            kept += 1
        self._client.cancel([future for _, future in pending[kept:]])
        self._outstanding.clear()
        return [(task, _unpack(future.result())) for task, future in pending[:kept]]

    def close(self):
        """Cancel whatever is still pending and release the workers' copies of the session."""
        self._client.cancel(list(self._outstanding) + [self._shipped])
        self._outstanding.clear()
        self._client.run(_OnWorker("_forget"), self._token, on_error="ignore")
