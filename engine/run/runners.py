"""Where a session's tasks run: the one protocol :meth:`Session.run <etendue.engine.run.session.Session.run>`
drives, and its in-process implementation on threads.

A :class:`Runner` is opened for one run of one session and closed at its end. The session submits at
most ``window`` tasks ahead, takes their results strictly in task order (so the merge, and with it the
reading, does not depend on where or how fast tasks ran) and, when it stops early, keeps the finished
prefix of the pending tasks. The caller chooses the runner: :meth:`Session.run` takes a *runner
factory*, a callable ``session -> Runner`` (None: :class:`ThreadRunner`, this process's threads);
:func:`etendue.engine.run.cluster.runner` gives the one for a Dask cluster. The session therefore
never imports the cluster module (only the cluster module imports the session, to rebuild it on its
workers).
"""

from abc import ABC, abstractmethod
from concurrent.futures import ThreadPoolExecutor

_POLL_S = 0.05  # how often a wait for a task's result looks at the cancel token and the clock


class Runner(ABC):
    """Runs one session's tasks for one run.

    ``window``: the number of tasks that may be pending at once; ``submit(task)`` -> a future;
    ``result(future, cancel)`` -> the task's result (None if ``cancel``, any object with a
    ``cancelled`` flag, was set first); ``stop(pending)`` -> the (task, result) pairs kept when a run
    stops early (a prefix of ``pending``, a list of (task, future) in task order; the rest cancelled);
    ``close()`` releases whatever the run holds. A task's result is what
    ``Session._run_task(task)`` returns, wherever it ran.
    """

    window: int

    @abstractmethod
    def submit(self, task):
        """Start ``task``; returns a future for :meth:`result` and :meth:`stop`."""

    @abstractmethod
    def result(self, future, cancel):
        """The task's result (its exception re-raised here), or None once ``cancel`` is set."""

    @abstractmethod
    def stop(self, pending):
        """The (task, result) pairs kept of ``pending`` when the run stops early: a prefix, in order."""

    @abstractmethod
    def close(self):
        """Release the run's resources (threads, the cluster's copies of the session)."""


class ThreadRunner(Runner):
    """Runs a session's tasks on a pool of its ``threads`` threads in this process (the default runner)."""

    def __init__(self, session):
        self.window = 2 * session.threads
        self._run_task = session._run_task
        self._pool = ThreadPoolExecutor(max_workers=session.threads)

    def submit(self, task):
        return self._pool.submit(self._run_task, task)

    def result(self, future, cancel):
        while True:
            try:
                return future.result(timeout=_POLL_S)
            except TimeoutError:
                if cancel is not None and cancel.cancelled:
                    return None

    def stop(self, pending):
        """Tasks not started are cancelled; those already running finish and are kept, in order."""
        for _, future in pending:
            future.cancel()
        return [(task, future.result()) for task, future in pending if not future.cancelled()]

    def close(self):
        self._pool.shutdown()
