"""Where compiled kernels keep their machine code, and what a cold start says: each case in fresh Python
processes (numba's cache and the cold-start notice are per process), with a tiny kernel module written
by the test (numba caches only functions defined in a source file)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import etendue
import numba
import pytest
from etendue.engine.jit import COLD_START, COLD_START_NOTICE, kernel, watch_compiling

KERNELS = '''from etendue.engine.jit import kernel


@kernel
def twice(x):
    return 2.0 * x


@kernel
def quadruple(x):
    return twice(twice(x))
'''

# Imports the kernels first, then (as the extension's register does) names a cache directory, then calls
# one kernel that calls the other; prints what it saw as JSON.
RUN = '''
import json, sys, time
import tiny_kernels
from etendue.engine import jit
heard = []
jit.watch_compiling(heard.append)
directory = jit.use_cache_directory(sys.argv[1] if len(sys.argv) > 1 else None)
start = time.perf_counter()
value, twice = tiny_kernels.quadruple(1.5), tiny_kernels.twice(2)
calls_s = time.perf_counter() - start
stats = tiny_kernels.quadruple.stats
print(json.dumps({"value": value, "twice": twice, "directory": directory,
                  "cache_path": stats.cache_path, "hits": sum(stats.cache_hits.values()),
                  "misses": sum(stats.cache_misses.values()), "heard": heard, "status": jit.COLD_START.status(),
                  "seconds": jit.COLD_START.seconds, "compiled": jit.COLD_START.kernels,
                  "calls_s": calls_s}))
'''


def run(tmp_path, *arguments, cache_dir=None):
    """One fresh process running RUN: (its JSON report, its stderr)."""
    (tmp_path / "tiny_kernels.py").write_text(KERNELS)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = os.pathsep.join((str(tmp_path), str(Path(etendue.__file__).parents[1])))
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    result = subprocess.run([sys.executable, "-c", RUN, *map(str, arguments)], capture_output=True, text=True,
                            env=env, cwd=tmp_path, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    return json.loads(result.stdout.splitlines()[-1]), result.stderr


def test_a_cold_cache_says_so_once_and_a_warm_one_is_silent(tmp_path):
    """First process on a fresh NUMBA_CACHE_DIR: quadruple(float) compiles (with twice(float), which it
    calls, inside the same compilation), then twice(int) compiles on its own: stderr carries the notice
    once and each of the two compile times, the watcher hears notice and summary for each, and the total
    compile time is positive and within the two calls' wall time. Second process: the machine code comes
    from the cache, nothing is printed or heard. quadruple(1.5) = 6 and twice(2) = 4 either way."""
    cache = tmp_path / "cache"
    cold, cold_err = run(tmp_path, cache_dir=cache)
    assert (cold["value"], cold["twice"]) == (6.0, 4.0)
    assert cold_err.count(COLD_START_NOTICE) == 1 and cold_err.count("étendue: compiled ") == 2
    assert "étendue: compiled quadruple in " in cold_err and "étendue: compiled twice in " in cold_err
    assert cold["compiled"] == ["quadruple", "twice"] and (cold["hits"], cold["misses"]) == (0, 1)
    assert 0 < cold["seconds"] <= cold["calls_s"]
    assert cold["heard"][0::2] == [COLD_START_NOTICE] * 2 and cold["heard"][-1] == cold["status"]
    assert cold["heard"][1].startswith("kernels compiled in ") and len(cold["heard"]) == 4
    assert cold["status"] == f"kernels compiled in {cold['seconds']:.1f} s (first run on this machine)"
    assert cold["directory"] == str(cache) and Path(cold["cache_path"]).is_relative_to(cache)
    assert {p.name.split("-")[0] for p in cache.rglob("*.nbi")} == {"tiny_kernels.quadruple", "tiny_kernels.twice"}

    warm, warm_err = run(tmp_path, cache_dir=cache)
    assert (warm["value"], warm["twice"]) == (6.0, 4.0)
    assert "étendue:" not in warm_err and COLD_START_NOTICE not in warm_err
    assert (warm["hits"], warm["misses"]) == (1, 0)
    assert warm["heard"] == [] and warm["status"] == "" and warm["compiled"] == [] and warm["seconds"] == 0


def test_the_named_cache_directory_is_used_unless_numba_cache_dir_is_set(tmp_path):
    """use_cache_directory (called after the kernels were defined, as register is) moves their cache
    there when NUMBA_CACHE_DIR is unset; when the user set NUMBA_CACHE_DIR, that wins and nothing is
    written to the named directory."""
    named, users = tmp_path / "extension-user-dir", tmp_path / "users-cache"
    report, _ = run(tmp_path, named)
    assert report["directory"] == str(named) and Path(report["cache_path"]).is_relative_to(named)
    assert report["misses"] == 1 and len(list(named.rglob("tiny_kernels.quadruple-*.nbi"))) == 1

    other = tmp_path / "another-extension-dir"
    report, _ = run(tmp_path, other, cache_dir=users)
    assert report["directory"] == str(users) and Path(report["cache_path"]).is_relative_to(users)
    assert report["misses"] == 1 and not other.exists()
    assert len(list(users.rglob("tiny_kernels.quadruple-*.nbi"))) == 1


@kernel
def _untypable(x):
    return x.no_such_attribute


def test_a_failed_compilation_is_not_reported_as_compiled():
    """A kernel that cannot be typed raises numba's error; the status does not stay on "compiling" and
    the kernel is not counted among those compiled."""
    heard = []
    stop = watch_compiling(heard.append)
    try:
        with pytest.raises(numba.core.errors.TypingError):
            _untypable(1.0)
    finally:
        stop()
    assert heard == [COLD_START_NOTICE, COLD_START.status()] and COLD_START.status() != COLD_START_NOTICE
    assert not COLD_START.compiling and "_untypable" not in COLD_START.kernels
