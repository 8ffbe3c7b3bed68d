"""(g) A camera in the closed grey room against Mitsuba 3 and Cycles: ``python -m bench.room_camera``.

The same 128 x 128 pinhole view (``scenes.RoomScene``), 16 samples per pixel, rendered twice with two
seeds by each tool, all on 2 threads, each with its own sampler: Étendue (``PinholeCamera``, 1 bin over
400-700 nm, randomised quasi-Monte Carlo), Mitsuba 3 ``scalar_spectral`` (``mitsuba_side``, the
independent sampler) and Cycles through ``bpy`` (``cycles_side``, its default quasi-random pattern).
Each tool's noise is measured the same way, from its two images (``scenes.two_seed_noise``), never from its
own error estimate; efficiency = 1 / (noise^2 t) with t the mean render time. Mean spectral radiances
(W/m^2/sr/nm) must agree: they are printed with the two-seed error of each mean.
Targets (issue 10): Étendue's efficiency >= Mitsuba scalar_spectral's and >= 2x Cycles'.
"""

import argparse
import os
import time

import numpy as np

from etendue import engine as et

from . import cycles_side as C
from . import etendue_side as E
from . import mitsuba_side as M
from . import scenes

SEEDS = (1, 2)
#: Étendue's randomisations: the fewest that still give each pixel an error bar (two 8-point nets at 16 spp;
#: measured on this room at 16 spp, noise 0.087 with 2, 0.094 with 4, 0.100 with 8, 0.110 pseudo-random).
RANDOMISATIONS = 2


def _etendue(spec, spp):
    """Étendue's renders: randomised quasi-Monte Carlo with RANDOMISATIONS scrambled Sobol sequences (each
    pixel's spp points are RANDOMISATIONS nets of spp / RANDOMISATIONS points, its error bar their spread),
    the points carrying on into the first bounce rounds' uniforms, as Cycles' own sampler stratifies its
    pixels and first bounces."""
    scene, camera = E.room_camera(spec)
    band = E.room_band(spec)
    width = band.width_nm

    def render(seed):
        # Timed from the session's making (the scene compiled, Embree's BVHs built), as Cycles' time
        # includes its scene sync and BVH build.
        start = time.perf_counter()
        reading = et.Session(scene, camera, band=band, seed=seed, threads=2, quasi_random=True,
                             randomisations=RANDOMISATIONS).run(spp)
        return np.asarray(reading.radiance_W_m2_sr) / width, time.perf_counter() - start

    return render


def _summary(images, times, spp, pixels):
    a, b = images
    noise = scenes.two_seed_noise(a, b)
    t = float(np.mean(times))
    mean = 0.5 * (a.mean() + b.mean())
    return {"seconds": t, "all_seconds": list(times), "samples_per_s": spp * pixels / t, "noise": noise,
            "efficiency": 1.0 / (noise**2 * t), "mean_radiance_W_m2_sr_nm": float(mean),
            "mean_error": float(abs(a.mean() - b.mean()) / 2.0)}


def run(quick=False, log=print):
    spec = scenes.RoomScene()
    spp = 4 if quick else 16
    pixels = spec.camera_pixels[0] * spec.camera_pixels[1]
    load0 = os.getloadavg()
    log(f"\n(g) {spec.camera_pixels[0]}x{spec.camera_pixels[1]} camera in the closed room, {spp} spp, two seeds "
        f"each; Étendue vs Mitsuba {M.VARIANT} vs Cycles (CPU, 2 threads)")
    renderers = {"etendue": _etendue(spec, spp)}
    mitsuba_scene = M.room_camera(spec, spp)
    renderers["mitsuba"] = lambda seed: M.render(mitsuba_scene, seed)
    cycles_scene = C.room_camera(spec, spp)
    renderers["cycles"] = lambda seed: C.render(cycles_scene, seed)
    for render in renderers.values():  # warm-up: BVH builds, Cycles kernels, Embree
        render(99)
    images = {name: [] for name in renderers}
    times = {name: [] for name in renderers}
    for seed in SEEDS:  # interleaved, so a change of load hits every tool alike
        for name, render in renderers.items():
            image, seconds = render(seed)
            images[name].append(image)
            times[name].append(seconds)
    out = {name: _summary(images[name], times[name], spp, pixels) for name in renderers}
    for name, m in out.items():
        log(f"    {name:8s} {m['samples_per_s']:>11,.0f} samples/s  noise {m['noise']:.3e}  efficiency "
            f"{m['efficiency']:9.3g}  t {m['seconds']:.2f} s  mean L {m['mean_radiance_W_m2_sr_nm']:.5e} "
            f"+/- {m['mean_error']:.1e} W/m^2/sr/nm")
    ratios = {f"etendue_over_{peer}": out["etendue"]["efficiency"] / out[peer]["efficiency"]
              for peer in ("mitsuba", "cycles")}
    log("    efficiency ratios: " + ", ".join(f"{k} {v:.3g}" for k, v in ratios.items()))
    return {"tools": out, "ratios": ratios, "spp": spp, "loadavg_start": list(load0),
            "loadavg_end": list(os.getloadavg())}


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m bench.room_camera", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="4 spp")
    run(quick=parser.parse_args(argv).quick)


if __name__ == "__main__":
    main()
