"""The run layer's one protocol: a session runs its tasks through whatever Runner its caller gives, and
the engine's modules import one another without a circle (the session never imports the cluster)."""

import ast
from concurrent.futures import Future
from pathlib import Path

import numpy as np

from etendue import engine as et
from etendue.engine.run.runners import Runner

ENGINE = Path(et.__file__).parent
BAND = et.Band(400.0, 500.0, 1)


def _module_name(path):
    parts = path.relative_to(ENGINE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts), parts[-1] == "__init__"


def _imports(path, modules):
    """The engine modules ``path`` imports anywhere in its text (module level or inside a function: a
    lazy import hides a circle, it does not remove it), by relative import."""
    name, is_package = _module_name(path)
    package = name.split(".") if is_package else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = ".".join(package[:len(package) - (node.level - 1)] + ([node.module] if node.module else []))
            submodules = [f"{base}.{alias.name}" for alias in node.names if f"{base}.{alias.name}" in modules]
            found.update(submodules or ([base] if base in modules else []))
    found.discard(name)
    return found


def _circles(graph):
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on_stack, circles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return circles


def test_the_engine_has_no_import_circle():
    """Every import between engine modules, lazy ones included, runs one way: no module reaches itself
    (the session used to import the cluster module inside ``run``, which imports the session)."""
    paths = sorted(ENGINE.rglob("*.py"))
    modules = {_module_name(p)[0] for p in paths}
    graph = {_module_name(p)[0]: _imports(p, modules) for p in paths}
    assert "engine.run.session" in graph["engine.run.cluster"]  # the detector sees real imports
    assert "engine.run.cluster" not in graph["engine.run.session"]
    assert _circles(graph) == []
    assert _circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


class _Deferred(Runner):
    """Runs nothing when a task is submitted; on the first wait it runs every pending task, last
    submitted first (finishing out of order, as a cluster may). Records what it ran."""

    instances = []

    def __init__(self, session):
        self.window, self.ran, self.most_pending, self.closed = 3, [], 0, False
        self._session, self._pending = session, []
        _Deferred.instances.append(self)

    def submit(self, task):
        future = Future()
        self._pending.append((task, future))
        self.most_pending = max(self.most_pending, len(self._pending))
        return future

    def result(self, future, cancel):
        for task, pending in reversed(self._pending):
            self.ran.append(task.index)
            pending.set_result(self._session._run_task(task))
        self._pending.clear()
        return future.result()

    def stop(self, pending):
        return []

    def close(self):
        self.closed = True


def test_a_session_runs_its_tasks_through_the_runner_it_is_given():
    """A fixed-seed reading through a runner that finishes tasks out of order is bit-identical to the
    default thread runner's: the session keeps at most ``window`` tasks pending, takes results in task
    order and closes the runner."""
    scene = et.Scene()
    scene.add(et.Sphere(0.1), et.emitter(1.0), et.translate(0, 0, -1))
    ccd = et.CCDArray((4, 3), 0.02, 0.01)
    threads = et.observe(scene, ccd, 40, band=BAND, seed=5, batch=96)
    deferred = et.observe(scene, ccd, 40, band=BAND, seed=5, batch=96, runner=_Deferred)
    runner = _Deferred.instances[-1]
    assert runner.ran == [2, 1, 0, 3, 4, 5]  # 12 pixels in tiles of 96 // 40 = 2: six tasks, window 3
    assert runner.most_pending == 3 and runner.closed
    assert np.array_equal(deferred.power_W, threads.power_W)
    assert np.array_equal(deferred.power_error_W, threads.power_error_W, equal_nan=True)
    assert deferred.pixel_samples.tolist() == threads.pixel_samples.tolist()
