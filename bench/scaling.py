"""(e) Cost against the number of objects: a pixel over 1 ... 10,000 Lambert boxes, flat copies and
instances of one mesh, in Étendue and Raysect: ``python -m bench.scaling [--quick]``.

Each (tool, count, flat | instanced) case runs in a fresh process of its own, so that its memory is
its own: the resident set grown by building the scene and a warm-up observation (Embree's or the
kd-tree's memory included) is the scene's memory; Étendue first observes a one-box scene with the
pilot's sample count, so that the compiled kernels, the Embree device and the ray batches' buffers (the
process's, not the scene's) are loaded before. Étendue's session is made once per case (it compiles the
scene, Embree's BVHs included: the build time includes it), as Raysect's world builds its kd-tree once,
on its first observe() (the warm-up); each timed run then traces. The timed observation runs for about
``seconds`` (its sample count from a second, warm pilot's rate). Targets (issue 10): samples/s at 10,000
objects >= 1/3 of one object's; instances < 1/10 of the flat copies' memory.
"""

import argparse
import json
import os
import subprocess
import sys
import time

from . import scenes

COUNTS = (1, 100, 1000, 10_000)
TOOLS = ("etendue", "raysect")
PILOT_SAMPLES = 2000  # the warm-up observation whose resident set is the scene's memory


def _rss_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _case(tool, count, instanced, seconds):
    """One case, in this process: a measurement dict (samples/s, rel. error, value, memory, times)."""
    spec = scenes.BoxField(count=count)
    if tool == "etendue":  # the process's one-off memory (kernels, Embree's device, batch buffers) is not the scene's
        from . import etendue_side as E

        E.observe(*E.box_field(scenes.BoxField(count=1), instanced), PILOT_SAMPLES, None)
    rss0 = _rss_bytes()
    t = time.perf_counter()
    if tool == "etendue":
        from . import etendue_side as E

        # The session compiles the scene (Embree's BVHs included) once, as Raysect's world builds its
        # kd-tree once on the first observe(): each timed run() then traces, as each observe() does.
        session = E.session(*E.box_field(spec, instanced))

        def observe(n):
            return E.measure(session, n)
    else:
        from . import raysect_side as R

        world, obs, pipe = R.box_field(spec, instanced)

        def observe(n):
            return R.observe(obs, pipe, n)
    build = time.perf_counter() - t
    pilot = observe(PILOT_SAMPLES)
    memory = _rss_bytes() - rss0
    # The warm-up's rate includes one-off costs (kernels loaded from the JIT cache, Embree scenes built):
    # a second pilot sizes the timed run.
    n = int(min(4_000_000, max(4000, observe(20_000)["samples_per_s"] * seconds)))
    m = observe(n)
    keep = ("samples", "seconds", "samples_per_s", "rel_error", "efficiency", "value", "value_error")
    return {"tool": tool, "count": count, "instanced": instanced, "build_seconds": build,
            "warmup_seconds": pilot["seconds"], "memory_bytes": memory, **{k: m[k] for k in keep}}


def run(quick=False, log=print, counts=COUNTS):
    """Every case in its own process; returns {"cases": [...], "ratios": {...}, "loadavg": ...}."""
    seconds = 0.5 if quick else 3.0
    cases = []
    load0 = os.getloadavg()
    log(f"\n(e) 1 cm pixel over N Lambert boxes under a sphere light (flat copies / instances), about "
        f"{seconds:g} s per timed run, each case in its own process")
    log(f"    {'tool':8s} {'N':>6s} {'kind':9s} {'samples/s':>11s} {'rel.err':>9s} {'value W':>12s} "
        f"{'memory MB':>10s} {'build s':>8s}")
    for tool in TOOLS:
        for count in counts:
            for instanced in (False, True):
                out = subprocess.run([sys.executable, "-m", "bench.scaling", "--case", tool, str(count),
                                      "instanced" if instanced else "flat", "--seconds", str(seconds)],
                                     capture_output=True, text=True, check=True)
                case = json.loads(out.stdout.strip().splitlines()[-1])
                cases.append(case)
                log(f"    {tool:8s} {count:>6d} {'instanced' if instanced else 'flat':9s} "
                    f"{case['samples_per_s']:>11,.0f} {case['rel_error']:>9.2e} {case['value']:>12.5e} "
                    f"{case['memory_bytes'] / 2**20:>10.1f} {case['build_seconds']:>8.2f}")
    ratios = {}
    for tool in TOOLS:
        rate = {(c["count"], c["instanced"]): c for c in cases if c["tool"] == tool}
        top = max(counts)
        ratios[tool] = {
            f"samples_per_s_{top}_over_1 (flat)": rate[top, False]["samples_per_s"] / rate[1, False]["samples_per_s"],
            f"samples_per_s_{top}_over_1 (instanced)":
                rate[top, True]["samples_per_s"] / rate[1, True]["samples_per_s"],
            f"memory_instanced_over_flat ({top})": rate[top, True]["memory_bytes"] / max(rate[top, False]["memory_bytes"], 1),
        }
        log(f"    {tool}: " + ", ".join(f"{k} {v:.3g}" for k, v in ratios[tool].items()))
    return {"cases": cases, "ratios": ratios, "loadavg_start": list(load0), "loadavg_end": list(os.getloadavg()),
            "seconds_per_run": seconds}


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m bench.scaling", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="short runs, counts up to 1,000")
    parser.add_argument("--case", nargs=3, metavar=("TOOL", "COUNT", "KIND"), help=argparse.SUPPRESS)
    parser.add_argument("--seconds", type=float, default=3.0, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.case:
        tool, count, kind = args.case
        print(json.dumps(_case(tool, int(count), kind == "instanced", args.seconds)))
        return
    run(quick=args.quick, counts=COUNTS[:-1] if args.quick else COUNTS)


if __name__ == "__main__":
    main()
