"""Étendue on a Dask cluster: ``python -m bench.cluster [--quick] [--repeats N]`` (see bench/README.md).

1. Samples/s of the bench's (a) fibre (cone sampling) and (b) pixel (cosine, 336-triangle mesh) scenes
   in-process on 1 and 2 threads, and on local clusters of 1 and 2 single-threaded worker processes on
   127.0.0.1 (2 workers also with tasks of 262144 rays); every cluster reading is checked bit-identical
   to the in-process one of the same batch.
2. Scheduling overhead per task: one observation of many tiny tasks (64 rays each) in-process on one
   thread and on one worker; (cluster time - in-process time) / tasks.

Each configuration is warmed up once (worker start, Embree builds), then timed ``repeats`` times
(fastest kept). Writes ``bench/out/cluster.json``.
"""

import os
import time

from etendue import engine as et
from etendue.engine.run import cluster

from . import command
from . import etendue_side as E
from . import scenes

TINY_BATCH = 64
# A cluster-sized task (4x the default 65536 rays of these flat scenes) amortises Dask's per-task cost.
LARGE_BATCH = 262144


def _timed(scene, observer, samples, repeats, client=None, threads=2, batch=None):
    """(fastest wall time in s, reading) of ``repeats`` observations after one untimed warm-up run;
    the time covers Session construction and run, as ``et.observe`` does."""
    runner = cluster.runner(client)
    et.observe(scene, observer, samples, band=E.BAND, seed=1, threads=threads, batch=batch, runner=runner)
    best = None
    for _ in range(repeats):
        start = time.perf_counter()
        reading = et.observe(scene, observer, samples, band=E.BAND, seed=1, threads=threads, batch=batch,
                             runner=runner)
        seconds = time.perf_counter() - start
        if best is None or seconds < best[0]:
            best = (seconds, reading)
    return best


def _overhead(scene, observer, tasks, repeats, client):
    """Per-task cost of the cluster: ``tasks`` tiny tasks on one worker vs on one in-process thread."""
    samples = tasks * TINY_BATCH
    here, _ = _timed(scene, observer, samples, repeats, threads=1, batch=TINY_BATCH)
    there, _ = _timed(scene, observer, samples, repeats, client=client, batch=TINY_BATCH)
    return {"tasks": tasks, "rays_per_task": TINY_BATCH, "in_process_s": here, "one_worker_s": there,
            "overhead_ms_per_task": 1e3 * (there - here) / tasks}


def run(quick=False, repeats=3, log=print):
    samples = 2_000_000 if quick else 20_000_000
    cases = {"(a) Fibre(cone)": E.fibre(scenes.FibreScene(), "cone"),
             "(b) Pixel(cosine)": E.pixel(scenes.DiskScene(), "cosine")}
    machine = {"nproc": os.cpu_count(), "loadavg_start": list(os.getloadavg())}
    log(f"Étendue on Dask: {samples:,} samples per observation, fastest of {repeats}, "
        f"load average {machine['loadavg_start'][0]:.2f}")
    rates, references, starts, overhead = {name: {} for name in cases}, {}, {}, None
    for threads in (1, 2):
        for name, (scene, observer) in cases.items():
            seconds, references[name] = _timed(scene, observer, samples, repeats, threads=threads)
            rates[name][f"in-process, {threads} thread{'s' * (threads > 1)}"] = samples / seconds
            log(f"  {name} in-process, {threads} thread(s): {samples / seconds:,.0f} samples/s")
    for workers in (1, 2):
        name_of_cluster = f"{workers} worker{'s' * (workers > 1)}"
        start = time.perf_counter()
        with cluster.connect(workers=workers) as client:
            starts[name_of_cluster] = time.perf_counter() - start
            for batch in (None, LARGE_BATCH) if workers == 2 else (None,):
                label = name_of_cluster + (f", batch {batch}" if batch else "")
                for name, (scene, observer) in cases.items():
                    seconds, reading = _timed(scene, observer, samples, repeats, client=client, batch=batch)
                    expected = references[name] if batch is None else et.observe(
                        scene, observer, samples, band=E.BAND, seed=1, batch=batch)
                    if (reading.power_W, reading.power_error_W) != (expected.power_W, expected.power_error_W):
                        raise RuntimeError(f"{name} on {label} differs from the in-process reading")
                    rates[name][label] = samples / seconds
                    log(f"  {name} on {label}: {samples / seconds:,.0f} samples/s (bit-identical)")
            if workers == 1:
                overhead = _overhead(*cases["(a) Fibre(cone)"], 500 if quick else 3000, repeats, client)
                log(f"  scheduling overhead: {overhead['overhead_ms_per_task']:.2f} ms per task")
    machine["loadavg_end"] = list(os.getloadavg())
    return {"samples_per_s": rates, "cluster_start_s": starts, "task_overhead": overhead, "samples": samples,
            "repeats": repeats, "machine": machine}


def markdown(results):
    """The README table: samples/s per scene and configuration, then the overhead line."""
    table = results["samples_per_s"]
    columns = list(next(iter(table.values())))
    lines = ["| scene | " + " | ".join(columns) + " |", "|---|" + "---:|" * len(columns)]
    lines += [f"| {name} | " + " | ".join(f"{rates[c]:,.0f}" for c in columns) + " |" for name, rates in table.items()]
    o = results["task_overhead"]
    lines.append("")
    lines.append(f"Scheduling overhead: {o['overhead_ms_per_task']:.2f} ms per task ({o['tasks']} tasks of "
                 f"{o['rays_per_task']} rays: {o['one_worker_s']:.2f} s on one worker, {o['in_process_s']:.2f} s "
                 "in-process on one thread). Cluster start: " + ", ".join(
                     f"{k} {v:.1f} s" for k, v in results["cluster_start_s"].items()) + ".")
    return "\n".join(lines)


if __name__ == "__main__":
    command.main("cluster", __doc__, run, markdown)
