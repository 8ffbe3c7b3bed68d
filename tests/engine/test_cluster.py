"""Observations on a Dask cluster on loopback: the same readings as in-process, bit for bit.

Two clusters for the module: two single-threaded worker processes (the command line's ``--workers 2``)
and one worker process with two threads. Fixed seeds throughout.
"""

import json
import os
import pickle
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import distributed  # noqa: F401 -- a hard requirement (./dev installs the cluster extra): fail, never skip
import numpy as np
import pytest

from etendue import engine as et
from etendue.engine.run import cluster

BAND = et.Band(400.0, 500.0, 1)
BATCH = 4096


def _scene():
    """An emitting sphere above a Lambertian slab (a mesh: each worker builds its own Embree scene)."""
    scene = et.Scene()
    scene.add(et.Sphere(0.1), et.emitter(1.0), et.translate(0, 0, -1))
    scene.add(et.TriangleMesh.box((2.0, 2.0, 0.1)), et.lambertian(0.5), et.translate(0, 0, -1.5))
    return scene


def _values(reading):
    """Everything a reading records except its wall time."""
    record = reading.record("observer")
    del record["seconds"]
    return record, reading.counters


def _estimates(reading):
    """What a reading estimates: its record without the wall time and how the run was asked for and
    ended (status, stop reason, request, limit, target)."""
    record, counters = _values(reading)
    for key in ("status", "stopped_by", "samples_requested", "time_limit_s", "target_rel_error",
                "target_reached", "samples_to_target", "seconds_to_target"):
        del record[key]
    return record, counters


@pytest.fixture(scope="module")
def two_workers():
    with cluster.connect(workers=2) as client:
        yield client


@pytest.fixture(scope="module")
def one_worker():
    with cluster.connect(workers=1, threads_per_worker=2) as client:
        yield client


def _etendue_keys(client):
    """Keys of Étendue's tasks and shipped sessions the scheduler still holds."""
    def keys(dask_scheduler):
        return [str(k) for k in dask_scheduler.tasks if str(k).startswith(("etendue-", "_Shipped-"))]

    return client.run_on_scheduler(keys)


def _wait_until_released(client, timeout=5.0):
    deadline = time.monotonic() + timeout
    while _etendue_keys(client) and time.monotonic() < deadline:
        time.sleep(0.05)
    return _etendue_keys(client)


@pytest.mark.parametrize("observer, samples, options", [
    (et.Fibre(1e-3, 0.1, sampling="targeted"), 60_000, {}),
    (et.Fibre(1e-3, 0.1, sampling="cone"), 40_000, {"quasi_random": True, "randomisations": 4}),
    (et.CCDArray((7, 5), 0.02, 0.01), 40, {"passes": 4}),
    (et.PinholeCamera((6, 4), 0.3), 30, {}),
], ids=["fibre", "fibre-rqmc", "ccd", "camera"])
def test_fixed_samples_are_bit_identical_on_one_and_two_workers(two_workers, one_worker, observer, samples,
                                                                options):
    """In-process (2 threads), one worker with two threads and two single-threaded workers give the
    same reading bit for bit: tasks draw from (seed, task) streams and merge in task order."""
    options = dict(options)
    passes = options.pop("passes", 1)

    def observe(seed, client=None):
        session = et.Session(_scene(), observer, band=BAND, seed=seed, batch=BATCH, **options)
        return _values(session.run(samples, passes=passes, runner=cluster.runner(client)))

    reference = observe(7)
    assert reference[0]["status"] == "complete" and np.all(np.asarray(reference[0]["radiance_W_m2_sr"]) > 0)
    assert observe(7, one_worker) == reference
    assert observe(7, two_workers) == reference
    assert observe(8, two_workers)[0] != reference[0]


def test_each_worker_builds_the_session_once(two_workers):
    """The scene goes to each worker once per run, not with every task: each worker builds one session
    (compiled scene, Embree scenes) however many of the run's tasks it runs (and however often Dask
    moves the scattered copy around), and drops it when the run ends."""
    def count_sessions():
        from etendue.engine.run import cluster as worker_cluster

        class Counting(worker_cluster.Session):
            built = 0

            def __init__(self, *args, **kwargs):
                Counting.built += 1
                super().__init__(*args, **kwargs)

        worker_cluster.Session = Counting

    def read_and_restore():
        from etendue.engine.run import cluster as worker_cluster

        built = worker_cluster.Session.built
        worker_cluster.Session = worker_cluster.Session.__mro__[1]
        return built, len(worker_cluster._sessions)

    tasks = 40
    two_workers.run(count_sessions)
    try:
        reading = et.observe(_scene(), et.Fibre(1e-3, 0.1, sampling="targeted"), tasks * BATCH, band=BAND,
                             seed=3, batch=BATCH, runner=cluster.runner(two_workers))
    finally:
        built = two_workers.run(read_and_restore)
    assert reading.samples == tasks * BATCH
    assert sorted(built.values()) == [(1, 0), (1, 0)]  # one session each, dropped at the end of the run


RENAMED_CLIENT = r'''
import json, sys
sys.path.insert(0, sys.argv[1])
import distributed
from renamed_etendue import engine as et
from renamed_etendue.engine.run import cluster

scene = et.Scene()
scene.add(et.Sphere(0.1), et.emitter(1.0), et.translate(0, 0, -1))
scene.add(et.TriangleMesh.box((2.0, 2.0, 0.1)), et.lambertian(0.5), et.translate(0, 0, -1.5))
with distributed.Client(sys.argv[2], timeout=10) as client:
    reading = et.observe(scene, et.Fibre(1e-3, 0.1, sampling="targeted"), int(sys.argv[3]),
                         band=et.Band(400.0, 500.0, 1), seed=6, batch=int(sys.argv[4]),
                         runner=cluster.runner(client))
record = reading.record("observer")
del record["seconds"]
print(json.dumps({"record": record, "plain_etendue_imported": "etendue" in sys.modules}))
'''


def test_a_client_importing_etendue_under_another_name_uses_plain_etendue_workers(two_workers, tmp_path):
    """The Blender extension imports Étendue as ``bl_ext.<repo>.etendue``, workers as ``etendue``:
    scenes, tasks and results name classes relative to the package, so such a client (here the package
    imported as ``renamed_etendue``, never as ``etendue``) reads what the plain package reads."""
    (tmp_path / "renamed_etendue").symlink_to(Path(et.__file__).resolve().parents[1], target_is_directory=True)
    samples = 30 * BATCH
    result = subprocess.run([sys.executable, "-c", RENAMED_CLIENT, str(tmp_path), two_workers.scheduler.address,
                             str(samples), str(BATCH)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    answer = json.loads(result.stdout.splitlines()[-1])
    assert not answer["plain_etendue_imported"]
    expected = et.observe(_scene(), et.Fibre(1e-3, 0.1, sampling="targeted"), samples, band=BAND, seed=6,
                          batch=BATCH)
    assert answer["record"] == _values(expected)[0]


def test_only_engine_objects_go_to_workers():
    """Workers import only the engine (no Blender): anything else in a scene is refused, by name."""
    from etendue import cli

    with pytest.raises(ValueError, match="_Ticker .*cannot go to cluster workers"):
        cluster._pack({"scene": cli._Ticker()})
    assert b"etendue.engine" not in cluster._pack(et.Session(_scene(), et.Fibre(1e-3, 0.1), band=BAND).description())


def test_mesh_pickles_without_its_embree_scene():
    """A pickled mesh leaves its Embree scene behind and builds its own on first use: same hits."""
    mesh = et.TriangleMesh.box((1.0, 2.0, 3.0))
    o = np.array([[0.1, -0.2], [0.2, 0.3], [5.0, -5.0]])
    d = np.array([[0.0, 0.0], [0.0, 0.0], [-1.0, 1.0]])
    before = mesh.intersect(o, d)
    copy = pickle.loads(pickle.dumps(mesh))
    assert copy._embree is None
    after = copy.intersect(o, d)
    assert np.array_equal(before[0], after[0]) and np.array_equal(before[1], after[1])
    np.testing.assert_allclose(before[0], [3.5, 3.5], rtol=1e-12)  # the faces at z = +-1.5


def test_unreachable_scheduler_fails_fast_naming_it():
    """No scheduler at the address: ConnectionError naming it, after the connect timeout only."""
    with socket.socket() as probe:  # a free loopback port: nothing listens there once it is closed
        probe.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{probe.getsockname()[1]}"
    start = time.monotonic()
    with pytest.raises(ConnectionError, match=address):
        with cluster.connect(address, timeout=1.0):
            pass
    assert time.monotonic() - start < 5.0
    with pytest.raises(ValueError, match="not both"):
        with cluster.connect(address, workers=2):
            pass


def test_missing_distributed_names_the_extra(monkeypatch):
    """Without the distributed package, asking for a cluster says which extra to install."""
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ImportError, match=r"'cluster' extra"):
        with cluster.connect(workers=1):
            pass


def test_cancel_stops_every_task_and_keeps_the_merged_prefix(two_workers):
    """Cancelling a long run (here from another thread, after 0.5 s) returns promptly with status
    'partial'; no task of it is left on the cluster, and what was merged is exactly the fixed-sample
    reading of that many samples (a prefix of the tasks)."""
    scene, fibre = _scene(), et.Fibre(1e-3, 0.1, sampling="targeted")
    token = et.CancelToken()
    timer = threading.Timer(0.5, token.cancel)
    start = time.monotonic()
    timer.start()
    reading = et.observe(scene, fibre, 10_000 * BATCH, band=BAND, seed=4, batch=BATCH, cancel=token,
                         runner=cluster.runner(two_workers))
    assert time.monotonic() - start < 5.0
    assert reading.status == "partial" and 0 < reading.samples < 10_000 * BATCH
    assert reading.samples % BATCH == 0
    assert _wait_until_released(two_workers) == []
    prefix = et.observe(scene, fibre, reading.samples, band=BAND, seed=4, batch=BATCH)
    assert _estimates(reading) == _estimates(prefix) and reading.stopped_by == "cancel"


def test_target_error_run_stops_at_the_target_and_is_reproducible_in_its_task_count(two_workers):
    """A target-error run on the cluster completes at the target; its reading is the fixed-sample
    reading of the samples it merged (which depends on how fast tasks finished, not its values)."""
    scene, fibre = _scene(), et.Fibre(1e-3, 0.1, sampling="targeted")
    reading = et.observe(scene, fibre, 1000 * BATCH, band=BAND, seed=9, batch=BATCH, target_rel_error=0.01,
                         runner=cluster.runner(two_workers))
    assert reading.status == "complete" and reading.rel_error <= 0.01 and reading.target_reached
    assert reading.samples < 1000 * BATCH and reading.samples % BATCH == 0
    fixed = et.observe(scene, fibre, reading.samples, band=BAND, seed=9, batch=BATCH)
    assert _estimates(reading) == _estimates(fixed)


def test_progress_reports_each_merged_task(two_workers):
    """Progress and the current error update as tasks finish, in task order."""
    seen = []
    reading = et.observe(_scene(), et.Fibre(1e-3, 0.1, sampling="targeted"), 12 * BATCH, band=BAND, seed=2,
                         batch=BATCH, runner=cluster.runner(two_workers), progress=lambda p: seen.append(p))
    assert [p.samples_done for p in seen] == [BATCH * (k + 1) for k in range(12)]
    assert np.isfinite(seen[-1].rel_error) and seen[-1].rel_error == pytest.approx(reading.rel_error)


def test_killed_worker_loses_nothing(two_workers):
    """A worker process killed (SIGKILL) while it runs tasks: Dask re-runs them on the other worker and
    the reading equals the undisturbed in-process one bit for bit. (Runs last: the nanny restarts the
    killed worker.)"""
    scene, fibre = _scene(), et.Fibre(1e-3, 0.1, sampling="targeted")
    samples = 80 * BATCH
    reference = _values(et.observe(scene, fibre, samples, band=BAND, seed=13, batch=BATCH))
    pids = two_workers.run(os.getpid)
    killed = []

    def progress(p):
        if not killed and p.samples_done >= 5 * BATCH:
            # Tasks running or queued on each worker, and results of ours it holds, not yet fetched.
            processing, has_what = two_workers.processing(), two_workers.has_what()
            held = {address: len(processing.get(address, ()))
                    + sum(str(key).startswith("etendue-") for key in has_what.get(address, ())) for address in pids}
            victim = max(held, key=held.get)
            os.kill(pids[victim], signal.SIGKILL)
            killed.append(held[victim])

    reading = et.observe(scene, fibre, samples, band=BAND, seed=13, batch=BATCH,
                         runner=cluster.runner(two_workers), progress=progress)
    assert killed and killed[0] > 0  # the victim had tasks or results in hand: they were lost with it
    assert _values(reading) == reference


def test_a_task_that_outlives_its_workers_gives_one_clear_error():
    """When Dask gives up on a task (KilledWorker: its workers died more often than allowed), the run
    fails with a RuntimeError saying so, not with Dask's exception."""

    class Lost:
        def done(self):
            return True

        def result(self):
            raise distributed.KilledWorker("task-0", SimpleNamespace(address="tcp://127.0.0.1:1"), 3)

    runner = cluster.DaskRunner.__new__(cluster.DaskRunner)
    runner._outstanding = set()
    with pytest.raises(RuntimeError, match="workers died"):
        runner.result(Lost(), None)
