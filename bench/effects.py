"""What simulating only the effects a scene calls for saves, and what dispersion costs:
``python -m bench.effects [--quick] [--repeats N]`` (see bench/README.md).

Each row times one scene twice: as the effect analysis compiles it, and with the skipped stage forced
on (the same scene, compiled with that stage enabled), and checks that both readings agree within
their errors (|z| < 4):

1. spectral bins: a spectrally flat scene (Lambertian room, constant spectra) traced with one bin vs
   all 40 bins of 380-780 nm;
2. media stages: a scene without media traced by plain intersection vs through the media traversal
   (boundary crossings, transmittance on shadow rays), forced by an empty medium box out of view;
3. bounces: emitters and absorbers only, where no path bounces, vs the bounce loop forced on.

A last row times a 60 deg prism (40 bins, a sky of sloped spectrum) of constant index vs N-BK7's
Sellmeier index: dispersion
makes each path single-wavelength after the prism, so its cost shows as time per sample and as
efficiency 1 / (sigma_rel^2 t) per bin (RMS over bins of each bin's relative error). Fastest of
``repeats`` runs after a warm-up; writes ``bench/out/effects.json``.
"""

import dataclasses
import os
import time

import numpy as np

from etendue import engine as et
from etendue.engine.spectral import optical_data
from etendue.engine.media.medium import Medium
from etendue.engine.run.session import Session

from . import command

BAND = et.Band(380.0, 780.0, 40)


def _room():
    """A Lambertian box room (constant spectra) lit by an emitting sphere, seen by a fibre."""
    scene = et.Scene()
    scene.add(et.TriangleMesh.box((4.0, 4.0, 3.0)), et.lambertian(0.6))
    scene.add_primitive(et.sphere_light(5.0, 0.1, et.translate(0.5, 0.3, 0.8)))
    return scene, et.Fibre(1e-3, 0.3, transform=et.translate(0.0, 0.0, -1.0) @ et.rotate_x(np.pi))


def _emitters_only():
    scene = et.Scene()
    scene.add(et.Sphere(0.5), et.emitter(2.0), et.translate(0.0, 0.0, -3.0))
    scene.add(et.Rectangle(10.0, 10.0), et.absorber(), et.translate(0.0, 0.0, -5.0))
    return scene, et.Pixel(1e-2, 1e-2, sampling="cosine")


def _prism(index):
    """A 60 deg prism (side 0.1 m) in a sky of rising radiance, seen by a pixel through one face."""
    side = 0.1
    scene = et.Scene(background=et.TabulatedSpectrum([380.0, 780.0], [1.0, 2.0]))
    scene.add(et.TriangleMesh.prism([(-side / 2, 0.0), (side / 2, 0.0), (0.0, side * np.sqrt(3) / 2)], 0.2),
              et.Material(bsdf=et.Dielectric(index)))
    return scene, et.Pixel(1e-3, 1e-3, sampling="cosine", transform=et.look_at((0.3, 0.0, 0.0), (0.0, 0.0, 0.04)))


def _session(scene, observer, force=None, seed=1):
    """A Session of ``scene``; ``force`` edits its compiled scene to run a stage it would skip."""
    session = Session(scene, observer, band=BAND, seed=seed, threads=2)
    if force is not None:
        force(session)
    return session


def _flat_as_spectral(session):
    """The flat scene compiled with 40 bins (a constant weight given as a table), and the Session's
    batch for many-bin scenes."""
    session.compiled = session.scene.compile(BAND, emission_weight=et.TabulatedSpectrum([380.0, 780.0], [1.0, 1.0]))
    session.observer_lights = session.compiled.lights
    session.batch = 32768


def _media_forced(session):
    scene = session.scene
    scene.add(et.TriangleMesh.box((0.1, 0.1, 0.1)), et.Material(interior=Medium(absorption=1e-30)),
              et.translate(100.0, 100.0, 100.0))
    session.compiled = scene.compile(BAND)
    session.observer_lights = session.compiled.lights
    assert session.compiled.has_media


def _bounces_forced(session):
    effects = session.compiled.effects
    session.compiled.effects = dataclasses.replace(effects, bounces=True)


def _timed(make, samples, repeats):
    make().run(max(samples // 20, 1000))
    best = None
    for _ in range(repeats):
        session = make()
        start = time.perf_counter()
        reading = session.run(samples)
        seconds = time.perf_counter() - start
        if best is None or seconds < best[0]:
            best = (seconds, reading)
    return best


def _row(name, make_scene, force, samples, repeats, log):
    fast_s, fast = _timed(lambda: _session(*make_scene()), samples, repeats)
    full_s, full = _timed(lambda: _session(*make_scene(), force=force), samples, repeats)
    value = lambda r: r.power_W if r.power_W is not None else r.radiance_W_m2_sr  # noqa: E731
    error = lambda r: r.power_error_W if r.power_W is not None else r.radiance_error_W_m2_sr  # noqa: E731
    z = (value(fast) - value(full)) / np.hypot(error(fast), error(full))
    if not abs(z) < 4:
        raise RuntimeError(f"{name}: the skipped and the full simulation disagree (z = {z:.1f})")
    log(f"  {name}: {fast_s:.2f} s as analysed vs {full_s:.2f} s forced ({full_s / fast_s:.1f}x), z = {z:+.2f}")
    return {"scene": name, "samples": samples, "analysed_s": fast_s, "forced_s": full_s,
            "saving": full_s / fast_s, "z": z, "skipped": list(fast.effects_skipped)}


def _dispersion(samples, repeats, log):
    rows = {}
    for name, index in (("constant n = 1.5168", 1.5168), ("N-BK7 Sellmeier", optical_data.glass("N-BK7"))):
        seconds, reading = _timed(lambda: _session(*_prism(index)), samples, repeats)
        per_bin = reading.spectral_power_error_W_nm / reading.spectral_power_W_nm
        rel = float(np.sqrt(np.mean(per_bin**2)))
        rows[name] = {"seconds": seconds, "samples_per_s": samples / seconds, "rel_error_per_bin": rel,
                      "rel_error_total": reading.rel_error, "efficiency": 1.0 / (rel * rel * seconds),
                      "dispersed_paths": reading.counters.get("dispersed_paths", 0)}
        log(f"  prism, {name}: {samples / seconds:,.0f} samples/s, rel. error per bin {rel:.2e} "
            f"(total {reading.rel_error:.2e}), efficiency {rows[name]['efficiency']:.3g} /s")
    return rows


def run(quick=False, repeats=3, log=print):
    samples = 200_000 if quick else 2_000_000
    machine = {"nproc": os.cpu_count(), "loadavg_start": list(os.getloadavg())}
    log(f"Effects skipped vs forced: {samples:,} samples, fastest of {repeats}")
    rows = [
        _row("1. flat room: 1 bin vs 40 bins", _room, _flat_as_spectral, samples, repeats, log),
        _row("2. no media: intersection vs media traversal", _room, _media_forced, samples, repeats, log),
        _row("3. emitters and absorbers: no bounce vs bounce loop", _emitters_only, _bounces_forced, samples,
             repeats, log),
    ]
    dispersion = _dispersion(samples, repeats, log)
    machine["loadavg_end"] = list(os.getloadavg())
    return {"skipping": rows, "dispersion": dispersion, "repeats": repeats, "machine": machine}


def markdown(results):
    lines = ["| scene | as analysed (s) | stage forced on (s) | saving | z (agreement) |", "|---|---:|---:|---:|---:|"]
    lines += [f"| {r['scene']} | {r['analysed_s']:.2f} | {r['forced_s']:.2f} | {r['saving']:.1f}x | {r['z']:+.2f} |"
              for r in results["skipping"]]
    lines += ["", "| prism (40 bins) | samples/s | rel. error per bin (RMS) | of the band total | "
              "efficiency per bin 1/(sigma^2 t) |", "|---|---:|---:|---:|---:|"]
    lines += [f"| {name} | {r['samples_per_s']:,.0f} | {r['rel_error_per_bin']:.2e} | {r['rel_error_total']:.2e} "
              f"| {r['efficiency']:.3g} |" for name, r in results["dispersion"].items()]
    return "\n".join(lines)


if __name__ == "__main__":
    command.main("effects", __doc__, run, markdown)
