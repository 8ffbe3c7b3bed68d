"""Étendue vs Raysect 0.9.1, Mitsuba 3 and Cycles: ``python -m bench [--quick] [--repeats N] [--out DIR]``
(see bench/README.md): (a)-(d) and (f) against Raysect here, (e) object scaling in :mod:`.scaling`, (g) the
room camera against Mitsuba and Cycles in :mod:`.room_camera`."""

import argparse
import json
import os
import platform
import sys
import time
from importlib.metadata import version
from pathlib import Path

import numpy as np

from . import etendue_side as E
from . import raysect_side as R
from . import room_camera, scaling, scenes

OUT = Path(__file__).resolve().parent / "out"
# Étendue batch candidates; None = the Session's own choice (65536 rays per task for flat scenes, 32768
# for many-bin ones), timed like the others.
BATCHES = (None, 32768, 65536)
THREADS = 2
# Raysect observers default to ray_max_depth = 500; Étendue's max_depth is set to match in (c).
RAYSECT_MAX_DEPTH = 500
# A comparison whose round takes longer than this (either tool) gets one timed round instead of ``repeats``.
LONG_ROUND_S = 10.0
CALIBRATION_ROUNDS = 2


def _clean(m):
    return {k: v for k, v in m.items() if not k.startswith("_")}


def _race(runners, repeats, long_round_s=None, log=None):
    """Run every runner (name -> callable) once per round, ``repeats`` rounds, interleaved so that a
    change of machine load hits both tools alike; keep each runner's fastest run (all times recorded).
    With ``long_round_s``, stop after the first round in which any run took longer than that."""
    runs = {name: [] for name in runners}
    for k in range(repeats):
        for name, runner in runners.items():
            runs[name].append(runner())
        slowest = max(runs[name][-1]["seconds"] for name in runners)
        if long_round_s is not None and slowest > long_round_s and k + 1 < repeats:
            if log is not None:
                log(f"    {k + 1} timed round(s) only: a run took {slowest:.1f} s > {long_round_s:g} s")
            break
    best = {}
    for name, results in runs.items():
        best[name] = min(results, key=lambda m: m["seconds"])
        best[name]["all_seconds"] = [r["seconds"] for r in results]
        best[name]["rounds"] = len(results)
    return best


def _prepare_etendue(label, scene, obs, samples, max_depth, warmups, log, band=E.BAND):
    """Warm up (Embree build), choose the batch; returns the timed runner and the calibration."""
    t = time.perf_counter()
    E.observe(scene, obs, 1 if obs.pixels != (1, 1) else 20_000, None, THREADS, max_depth, band=band)
    warmups[f"etendue {label}"] = time.perf_counter() - t
    batch, rates = _choose_batch(scene, obs, samples[1], max_depth, log, band=band)

    auto = next(int(k.split("(")[1].rstrip(")")) for k in rates if k.startswith("auto"))

    def runner():
        m = E.observe(scene, obs, samples[0], batch, THREADS, max_depth, band=band)
        m["batch_calibration"] = rates
        m["batch_auto"] = auto
        return m

    return runner


def _prepare_raysect(label, obs, pipe, samples, warmups, max_depth=None, imaging=False, warm=None):
    """Warm up (kd-tree build, worker processes), with (observer, pipeline) ``warm`` if given;
    returns the timed runner."""
    t = time.perf_counter()
    w_obs, w_pipe = warm if warm is not None else (obs, pipe)
    R.observe(w_obs, w_pipe, 1 if imaging else 20_000, max_depth, imaging)
    warmups[f"raysect {label}"] = time.perf_counter() - t
    return lambda: R.observe(obs, pipe, samples, max_depth, imaging)


def _batch_label(batch, used=None):
    return str(batch) if batch is not None else (f"auto ({used})" if used is not None else "auto")


def _choose_batch(scene, observer, samples, max_depth, log, rounds=CALIBRATION_ROUNDS, band=E.BAND):
    """Short runs with each batch size (None = the Session's automatic one), ``rounds`` interleaved rounds;
    the fastest is used for the timed runs. Rates are samples / the session's own run time
    (``reading.seconds``): scene compilation and building the Reading do not depend on the batch and only
    add noise (for a megapixel image building the Reading alone varies by 0.1-0.6 s here).
    Returns the chosen batch and {label: best samples/s}; the auto label names what auto ran."""
    rates, by_label = {}, {}
    for _ in range(rounds):
        for batch in BATCHES:
            m = E.observe(scene, observer, samples, batch, THREADS, max_depth, band=band)
            label = _batch_label(batch, m["batch_used"])
            rates[label] = max(rates.get(label, 0.0), m["samples"] / m["reading_seconds"])
            by_label[label] = batch
    best = max(rates, key=rates.get)
    log(f"    batch calibration (samples/s of the run itself, best of {rounds}): "
        + ", ".join(f"{b}: {r:,.0f}" for b, r in rates.items()) + f" -> {best}")
    return by_label[best], rates


def _agreement(a, b):
    diff = a["value"] - b["value"]
    sigma = float(np.hypot(a["value_error"], b["value_error"]))
    return {"difference": diff, "relative_difference": diff / b["value"], "combined_sigma": sigma,
            "n_sigma": abs(diff) / sigma if sigma > 0 else float("inf")}


def _entry(scene, strategy, et_m, rs_m, note=""):
    return {"scene": scene, "strategy": strategy, "etendue": _clean(et_m), "raysect": _clean(rs_m),
            "ratio": et_m["efficiency"] / rs_m["efficiency"], "note": note}


def _machine():
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"nproc": os.cpu_count(), "cpu": cpu, "python": sys.version.split()[0], "platform": platform.platform(),
            "numpy": np.__version__, "embreex": version("embreex"), "raysect": version("raysect"),
            "loadavg_start": list(os.getloadavg())}


def run(quick=False, repeats=3, out=OUT, log=print):
    out.mkdir(parents=True, exist_ok=True)
    n0d = 400_000 if quick else 4_000_000  # samples per 0D observation, per tool
    n_cal = 200_000 if quick else 1_000_000
    spp = 4 if quick else 16  # camera samples per pixel
    started = time.perf_counter()
    machine = _machine()
    log(f"Étendue vs Raysect {machine['raysect']} on {machine['nproc']} x {machine['cpu']}, "
        f"load average {machine['loadavg_start'][0]:.2f}")
    comparisons, best, agreement, warmups = [], [], {}, {}

    # ------------------------------------------------------------------ (a) fibre and sphere
    fs = scenes.FibreScene()
    log(f"\n(a) fibre r = {fs.fibre_radius * 1e3:g} mm, {fs.acceptance_deg:g} deg, {fs.distance:g} m from an "
        f"emitting sphere R = {fs.sphere_radius:g} m (sphere within {fs.sphere_half_angle_deg():.2f} deg)")
    runners = {}
    for sampling in ("cone", "targeted"):
        scene, obs = E.fibre(fs, sampling)
        runners[sampling] = _prepare_etendue(f"a {sampling}", scene, obs, (n0d, n_cal), 1000, warmups, log)
    world, obs, pipe = R.fibre(fs)
    runners["FibreOptic"] = _prepare_raysect("a FibreOptic", obs, pipe, n0d, warmups)
    got = _race(runners, repeats)
    et_a = {k: got[k] for k in ("cone", "targeted")}
    rs_a = got["FibreOptic"]
    comparisons.append(_entry("a", "Fibre(cone) vs FibreOptic", et_a["cone"], rs_a))
    best.append(_entry("a", "Fibre(targeted) vs FibreOptic (Raysect's only fibre)", et_a["targeted"], rs_a))
    analytic = fs.analytic_power()
    agreement["a"] = {
        "analytic_W": analytic,
        "etendue_cone_W": [et_a["cone"]["value"], et_a["cone"]["value_error"]],
        "etendue_targeted_W": [et_a["targeted"]["value"], et_a["targeted"]["value_error"]],
        "raysect_W": [rs_a["value"], rs_a["value_error"]],
        "etendue_cone_vs_raysect": _agreement(et_a["cone"], rs_a),
        "etendue_targeted_vs_raysect": _agreement(et_a["targeted"], rs_a),
        "etendue_cone_vs_analytic_sigma": abs(et_a["cone"]["value"] - analytic) / et_a["cone"]["value_error"],
        "etendue_targeted_vs_analytic_sigma":
            abs(et_a["targeted"]["value"] - analytic) / et_a["targeted"]["value_error"],
        "raysect_vs_analytic_sigma": abs(rs_a["value"] - analytic) / rs_a["value_error"],
    }

    # ------------------------------------------------------------------ (b) pixel and disk mesh
    ds = scenes.DiskScene()
    n_tri = len(ds.mesh()[1])
    log(f"\n(b) {ds.pixel_size * 100:g} cm pixel {ds.height:g} m below an emitting disk R = {ds.disk_radius:g} m "
        f"({n_tri} triangles, same mesh in both)")
    runners = {}
    for sampling in ("cosine", "targeted"):
        scene, obs = E.pixel(ds, sampling)
        runners[sampling] = _prepare_etendue(f"b {sampling}", scene, obs, (n0d, n_cal), 1000, warmups, log)
    for targeted, name in ((False, "Pixel"), (True, "TargetedPixel")):
        world, obs, pipe = R.pixel(ds, targeted)
        runners[name] = _prepare_raysect(f"b {name}", obs, pipe, n0d, warmups)
    got = _race(runners, repeats)
    et_b = {k: got[k] for k in ("cosine", "targeted")}
    rs_b = {k: got[k] for k in ("Pixel", "TargetedPixel")}
    comparisons.append(_entry("b", "Pixel(cosine) vs Pixel", et_b["cosine"], rs_b["Pixel"]))
    comparisons.append(_entry("b", "Pixel(targeted) vs TargetedPixel", et_b["targeted"], rs_b["TargetedPixel"]))
    et_best = max(et_b, key=lambda k: et_b[k]["efficiency"])
    rs_best = max(rs_b, key=lambda k: rs_b[k]["efficiency"])
    best.append(_entry("b", f"Pixel({et_best}) vs {rs_best}", et_b[et_best], rs_b[rs_best]))
    analytic_b = ds.analytic_power()
    agreement["b"] = {
        "analytic_W (point-receiver irradiance of the polygon x pixel area)": analytic_b,
        **{f"etendue_{k}_W": [v["value"], v["value_error"]] for k, v in et_b.items()},
        **{f"raysect_{k}_W": [v["value"], v["value_error"]] for k, v in rs_b.items()},
        "etendue_cosine_vs_raysect_Pixel": _agreement(et_b["cosine"], rs_b["Pixel"]),
        "etendue_targeted_vs_raysect_TargetedPixel": _agreement(et_b["targeted"], rs_b["TargetedPixel"]),
    }

    # ------------------------------------------------------------------ (c) camera
    cs = scenes.CameraScene()
    log(f"\n(c) {cs.pixels[0]}x{cs.pixels[1]} pinhole camera, {spp} spp, {scenes.BAND_BINS} bins "
        f"{scenes.BAND_MIN_NM:g}-{scenes.BAND_MAX_NM:g} nm, max depth {RAYSECT_MAX_DEPTH} in both")
    scene, obs = E.camera(cs)
    runners = {"etendue": _prepare_etendue("c camera", scene, obs, (spp, 2), RAYSECT_MAX_DEPTH, warmups, log)}
    world, robs, pipe = R.camera(cs)
    runners["raysect"] = _prepare_raysect("c camera", robs, pipe, spp, warmups, RAYSECT_MAX_DEPTH, imaging=True)
    got = _race(runners, repeats)
    et_c, rs_c = got["etendue"], got["raysect"]
    _camera_common(cs, et_c, rs_c, agreement)
    strategy = "Pinhole (NEE+MIS) vs PinholeCamera (importance)"
    comparisons.append(_entry("c", strategy, et_c, rs_c,
                              "Étendue: next-event estimation + MIS at Lambert vertices; Raysect: importance sampling of "
                              "Lambert bounces towards the lamp (importance = 1). rel_error = RMS of sigma/mean over "
                              "pixels lit in both images"))
    best.append(_entry("c", strategy, et_c, rs_c))
    _save_images(out, et_c, rs_c)

    # ------------------------------------------------------------------ (d) CCD array under the (b) disk
    cd = scenes.CCDScene(spp=2 if quick else 16)
    nx, ny = cd.pixels
    log(f"\n(d) {nx}x{ny} CCD, {cd.width * 100:g} cm x {cd.height * 100:g} cm (the (b) pixel) under the (b) disk, "
        f"{cd.spp} spp, cosine sampling in both")
    scene, obs = E.ccd(cd)
    runners = {"etendue": _prepare_etendue("d ccd", scene, obs, (cd.spp, 1 if quick else 2), 1000, warmups, log)}
    world, robs, pipe = R.ccd(cd)
    warm = R.small_ccd(world, cd)  # added before either observes, so the world is built once
    runners["raysect"] = _prepare_raysect("d ccd", robs, pipe, cd.spp, warmups, imaging=True, warm=warm)
    flips = _ccd_orientation(obs, robs)
    got = _race(runners, repeats, LONG_ROUND_S, log)
    et_d, rs_d = got["etendue"], got["raysect"]
    _ccd_common(cd, flips, et_d, rs_d, agreement, et_b["cosine"], rs_b["Pixel"])
    strategy = f"CCD {nx}x{ny} (cosine) vs CCDArray"
    note = ("rel_error = RMS of sigma/mean over pixels lit in both images; "
            f"{et_d['rounds']} timed round(s)")
    comparisons.append(_entry("d", strategy, et_d, rs_d, note))
    best.append(_entry("d", strategy, et_d, rs_d, "targeted variants not run: in (b) neither tool's targeted "
                                                  "pixel beats its cosine one"))

    # ------------------------------------------------------------------ (f) pixel in a closed grey room
    rm = scenes.RoomScene()
    log(f"\n(f) {rm.pixel_size * 100:g} cm cosine pixel on the floor of a closed Lambert room (rho = "
        f"{rm.reflectance:g}) lit by a {rm.patch:g} m emitting patch; {rm.band_nm[0]:g}-{rm.band_nm[1]:g} nm, 1 bin")
    n_room = n0d // 20
    scene, obs = E.room_pixel(rm)
    runners = {"etendue": _prepare_etendue("f room", scene, obs, (n_room, n_room // 4), 1000, warmups, log,
                                           band=E.room_band(rm))}
    world, robs, pipe = R.room_pixel(rm)
    runners["raysect"] = _prepare_raysect("f room", robs, pipe, n_room, warmups)
    got = _race(runners, repeats, LONG_ROUND_S, log)
    comparisons.append(_entry("f", "Pixel(cosine) vs Pixel, multi-bounce room", got["etendue"], got["raysect"],
                              "Étendue: NEE + MIS at every Lambert vertex; Raysect: importance sampling of the "
                              "patch (importance = 1)"))
    best.append(_entry("f", "Pixel(cosine) vs Pixel, multi-bounce room", got["etendue"], got["raysect"]))
    agreement["f"] = {"etendue_W": [got["etendue"]["value"], got["etendue"]["value_error"]],
                      "raysect_W": [got["raysect"]["value"], got["raysect"]["value_error"]],
                      "etendue_vs_raysect": _agreement(got["etendue"], got["raysect"])}

    machine["loadavg_end"] = list(os.getloadavg())
    results = {
        "comparisons": comparisons,
        "best_vs_best": best,
        "agreement": agreement,
        "warmup_seconds": warmups,
        "settings": {
            "band_nm": [scenes.BAND_MIN_NM, scenes.BAND_MAX_NM], "bins": scenes.BAND_BINS,
            "samples_0d": n0d, "camera_spp": spp, "repeats (fastest kept)": repeats,
            "ccd_pixels": list(cd.pixels), "ccd_spp": cd.spp, "long_round_s (one timed round above)": LONG_ROUND_S,
            "etendue_threads": THREADS, "etendue_batches_tried": [_batch_label(b) for b in BATCHES],
            "raysect_engine": "MulticoreEngine (default), processes = cpu_count",
            "timing": "wall time of et.Session(...).run(), i.e. et.observe() (scene compile and building the "
                      "Reading included) / of Raysect observe()",
        },
        "machine": machine,
    }
    results["scaling"] = scaling.run(quick=quick, log=log, counts=scaling.COUNTS[:-1] if quick else scaling.COUNTS)
    results["room_camera"] = room_camera.run(quick=quick, log=log)
    results["total_seconds"] = time.perf_counter() - started
    (out / "results.json").write_text(json.dumps(results, indent=2, default=_json_default))
    _print_report(results, log)
    log(f"\nwrote {out / 'results.json'} ({results['total_seconds']:.0f} s)")
    return results


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(repr(o))


def _raysect_cos(cs):
    """Raysect's pinhole weights each ray by cos(angle to the optical axis): per-pixel centre cosines."""
    nx, ny = cs.pixels
    half = np.tan(0.5 * np.radians(cs.fov_deg))
    fit = max(nx, ny)
    x = ((np.arange(nx) + 0.5) / nx * 2 - 1) * half * nx / fit
    y = ((np.arange(ny) + 0.5) / ny * 2 - 1) * half * ny / fit
    X, Y = np.meshgrid(x, y)
    return 1.0 / np.sqrt(1.0 + X**2 + Y**2)


def _known_errors(err):
    """Étendue's error image with its unknown errors (NaN: a pixel whose every sample was 0, whose error
    Étendue does not claim to know) as 0, the sample deviation Raysect reports for such a pixel, for sums
    over the image; and how many there were."""
    unknown = np.isnan(err)
    return np.where(unknown, 0.0, err), int(unknown.sum())


def _camera_common(cs, et_c, rs_c, agreement):
    """Same lit-pixel mask for both images; Raysect's cos-weighted image turned into radiance."""
    e_mean, e_err = et_c["_image"]
    e_err, unknown = _known_errors(e_err)
    r_mean, r_err = rs_c["_image"]
    cos = _raysect_cos(cs)
    r_mean, r_err = r_mean / cos, r_err / cos
    rs_c["_image"] = (r_mean, r_err)
    both = (e_mean > 0) & (r_mean > 0)
    for m, (mean, err) in ((et_c, (e_mean, e_err)), (rs_c, (r_mean, r_err))):
        m["rel_error"] = scenes.lit_rms_rel_error(mean, err, both)
        m["efficiency"] = 1.0 / (m["rel_error"] ** 2 * m["seconds"])
        m["lit_fraction"] = float((mean > 0).mean())
        m["value"] = float(mean.mean())
        m["value_error"] = float(np.sqrt(np.sum(err**2)) / err.size)
    m_e, m_r = e_mean, r_mean
    lamp = e_mean > 0.5 * e_mean.max()
    rest = ~lamp  # every pixel but the lamp's own (zeros included: a noise-independent mask)
    agreement["c"] = {
        "mean_radiance_W_m2_sr (whole image; Raysect divided by its cos weight)":
            {"etendue": [et_c["value"], et_c["value_error"]], "raysect": [rs_c["value"], rs_c["value_error"]]},
        "mean_radiance_non_lamp_pixels": {
            "etendue": [float(m_e[rest].mean()), float(np.sqrt(np.sum(e_err[rest] ** 2)) / rest.sum())],
            "raysect": [float(m_r[rest].mean()), float(np.sqrt(np.sum(r_err[rest] ** 2)) / rest.sum())],
        },
        "lit_pixels_in_both": int(both.sum()),
        "etendue_pixels_with_unknown_error (every sample 0; counted as 0 in the sums)": unknown,
    }


def _ccd_orientation(eobs, robs):
    """(row_step, col_step) that turn Raysect's transposed CCD frame ([iy, ix]) into Étendue's image layout,
    found from where each tool puts its corner pixels in the world (its ray origins)."""
    nx, ny = eobs.pixels
    tol = 0.25 * eobs.pixel_width
    corners = [(0, 0), (0, nx - 1), (ny - 1, 0)]
    for row_step in (1, -1):
        for col_step in (1, -1):
            ok = True
            for row, col in corners:
                iy = row if row_step == 1 else ny - 1 - row
                ix = col if col_step == 1 else nx - 1 - col
                if np.linalg.norm(E.ccd_pixel_centre(eobs, row, col) - R.ccd_pixel_centre(robs, ix, iy)) > tol:
                    ok = False
                    break
            if ok:
                return row_step, col_step
    raise RuntimeError("the two CCDs' pixel grids do not match under any flip")


def _block_sums(img, var, block):
    ny, nx = img.shape
    shape = (ny // block, block, nx // block, block)
    return img.reshape(shape).sum(axis=(1, 3)), var.reshape(shape).sum(axis=(1, 3))


def _ccd_common(cd, flips, et_d, rs_d, agreement, et_b, rs_b):
    """Same lit-pixel mask for both images; summed power against (b) and the exact value; pixel checks."""
    e_mean, e_err = et_d["_image"]
    e_err, unknown = _known_errors(e_err)
    r_mean, r_err = rs_d["_image"]
    r_mean, r_err = r_mean[::flips[0], ::flips[1]], r_err[::flips[0], ::flips[1]]
    both = (e_mean > 0) & (r_mean > 0)
    totals = {}
    for name, m, (mean, err) in (("etendue", et_d, (e_mean, e_err)), ("raysect", rs_d, (r_mean, r_err))):
        m["rel_error"] = scenes.lit_rms_rel_error(mean, err, both)
        m["efficiency"] = 1.0 / (m["rel_error"] ** 2 * m["seconds"])
        m["lit_fraction"] = float((mean > 0).mean())
        totals[name] = {"value": float(mean.sum()), "value_error": float(np.sqrt(np.sum(err**2)))}
    exact = cd.disk.finite_pixel_power()

    def sig(t, ref):
        return (t["value"] - ref) / t["value_error"]

    # Pixel by pixel: the true image is flat to ~1e-4 across 1 cm (far below the per-pixel noise), so
    # the scatter of each image over its pixels must equal its reported sigma, and the two images must
    # agree in 64 x 64-pixel blocks within the combined sigma.
    block = 64 if min(e_mean.shape) >= 64 else 1
    eb, evar = _block_sums(e_mean, e_err**2, block)
    rb, rvar = _block_sums(r_mean, r_err**2, block)
    sigma2 = e_err**2 + r_err**2
    has = both & (sigma2 > 0)
    z = (e_mean - r_mean)[has] / np.sqrt(sigma2[has])
    agreement["d"] = {
        "summed_image_W": {k: [v["value"], v["value_error"]] for k, v in totals.items()},
        "exact_finite_pixel_W (the (b) pixel, irradiance integrated over it)": exact,
        "b_analytic_point_W": cd.disk.analytic_power(),
        "b_measured_W": {"etendue_cosine": [et_b["value"], et_b["value_error"]],
                         "raysect_Pixel": [rs_b["value"], rs_b["value_error"]]},
        "n_sigma_vs_exact": {k: sig(v, exact) for k, v in totals.items()},
        "etendue_vs_raysect": _agreement(totals["etendue"], totals["raysect"]),
        "etendue_vs_b_etendue": _agreement(totals["etendue"], et_b),
        "raysect_vs_b_raysect": _agreement(totals["raysect"], rs_b),
        "orientation (row, col steps applied to Raysect's [iy, ix] frame)": list(flips),
        "pixel_scatter_over_sigma (all pixels)": {
            "etendue": float(e_mean.std() / np.sqrt(np.mean(e_err**2))),
            "raysect": float(r_mean.std() / np.sqrt(np.mean(r_err**2)))},
        "pixel_z2_mean (etendue - raysect)^2 / (sigma_e^2 + sigma_r^2)": float(np.mean(z**2)),
        f"block_chi2_per_dof ({block}x{block} blocks, {eb.size} dof)": float(np.mean((eb - rb) ** 2 / (evar + rvar))),
        "lit_pixels_in_both": int(both.sum()),
        "etendue_pixels_with_unknown_error (every sample 0; counted as 0 in the sums)": unknown,
    }


def _save_images(out, et_c, rs_c):
    e, r = et_c["_image"][0], rs_c["_image"][0]
    np.save(out / "camera_etendue.npy", e)
    np.save(out / "camera_raysect.npy", r)
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    top = np.percentile(e[e > 0], 90) if (e > 0).any() else 1.0
    fig, axes = plt.subplots(1, 2, figsize=(10, 5.3))
    for ax, img, name, m in ((axes[0], e, "Étendue", et_c), (axes[1], r, "Raysect", rs_c)):
        ax.imshow(np.clip(img / top, 0, 1) ** 0.5, cmap="gray")
        ax.set_title(f"{name}: {m['seconds']:.1f} s, rel. error {m['rel_error']:.3f}")
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(out / "camera.png", dpi=80)
    plt.close(fig)


def _fmt(m):
    return f"{m['samples_per_s']:>11,.0f} {m['rel_error']:>9.2e} {m['efficiency']:>9.3g} {m['seconds']:>6.2f}"


def _print_report(results, log):
    head = f"{'':>3} {'comparison':<52} | {'Étendue samples/s':>11} {'rel.err':>9} {'eff.':>9} {'t (s)':>6} | " \
           f"{'Raysect samples/s':>11} {'rel.err':>9} {'eff.':>9} {'t (s)':>6} | {'ratio':>6}"
    for title, rows in (("same strategy", results["comparisons"]), ("best vs best", results["best_vs_best"])):
        log(f"\n{title}  (efficiency = 1 / (rel_error^2 t), ratio = Étendue / Raysect)")
        log(head)
        for row in rows:
            log(f"({row['scene']}) {row['strategy'][:52]:<52} | {_fmt(row['etendue'])} | {_fmt(row['raysect'])} | "
                f"{row['ratio']:>6.2f}")
    ag = results["agreement"]
    a = ag["a"]
    log("\nvalues (W over 375-740 nm, +/- 1 sigma)")
    log(f"(a) analytic {a['analytic_W']:.6e} | Étendue cone {a['etendue_cone_W'][0]:.6e} +/- {a['etendue_cone_W'][1]:.1e}"
        f" ({a['etendue_cone_vs_analytic_sigma']:.1f} sigma) | Étendue targeted {a['etendue_targeted_W'][0]:.6e} +/- "
        f"{a['etendue_targeted_W'][1]:.1e} ({a['etendue_targeted_vs_analytic_sigma']:.1f} sigma) | Raysect "
        f"{a['raysect_W'][0]:.6e} +/- {a['raysect_W'][1]:.1e} ({a['raysect_vs_analytic_sigma']:.1f} sigma)")
    log(f"    Étendue cone vs Raysect: {a['etendue_cone_vs_raysect']['relative_difference']:+.2e} relative, "
        f"{a['etendue_cone_vs_raysect']['n_sigma']:.1f} combined sigma")
    b = ag["b"]
    analytic_b = next(v for k, v in b.items() if k.startswith("analytic"))
    log(f"(b) analytic {analytic_b:.6e} | " + " | ".join(
        f"{k[:-2].replace('_', ' ')} {v[0]:.6e} +/- {v[1]:.1e} ({abs(v[0] - analytic_b) / v[1]:.1f} sigma)"
        for k, v in b.items() if k.endswith("_W")))
    for key in ("etendue_cosine_vs_raysect_Pixel", "etendue_targeted_vs_raysect_TargetedPixel"):
        log(f"    {key.replace('_', ' ')}: {b[key]['relative_difference']:+.2e} relative, "
            f"{b[key]['n_sigma']:.1f} combined sigma")
    c = ag["c"]
    for key, v in c.items():
        if isinstance(v, dict):
            log(f"(c) {key}: Étendue {v['etendue'][0]:.5g} +/- {v['etendue'][1]:.2g}, "
                f"Raysect {v['raysect'][0]:.5g} +/- {v['raysect'][1]:.2g}")
    d = ag.get("d")
    if d:
        exact = next(v for k, v in d.items() if k.startswith("exact"))
        tot = d["summed_image_W"]
        log(f"(d) summed image power: Étendue {tot['etendue'][0]:.6e} +/- {tot['etendue'][1]:.1e}, Raysect "
            f"{tot['raysect'][0]:.6e} +/- {tot['raysect'][1]:.1e}; exact (the (b) pixel) {exact:.6e} "
            f"[{d['n_sigma_vs_exact']['etendue']:+.1f} / {d['n_sigma_vs_exact']['raysect']:+.1f} sigma]; "
            f"(b) analytic point value {d['b_analytic_point_W']:.6e}")
        log(f"    Étendue vs Raysect {d['etendue_vs_raysect']['relative_difference']:+.2e} relative "
            f"({d['etendue_vs_raysect']['n_sigma']:.1f} sigma); vs their own (b) pixel: Étendue "
            f"{d['etendue_vs_b_etendue']['relative_difference']:+.2e} ({d['etendue_vs_b_etendue']['n_sigma']:.1f} sigma), "
            f"Raysect {d['raysect_vs_b_raysect']['relative_difference']:+.2e} "
            f"({d['raysect_vs_b_raysect']['n_sigma']:.1f} sigma)")
        chi = next(k for k in d if k.startswith("block_chi2"))
        z2 = next(k for k in d if k.startswith("pixel_z2"))
        orient = next(k for k in d if k.startswith("orientation"))
        scatter = next(k for k in d if k.startswith("pixel_scatter"))
        row = next(r for r in results["comparisons"] if r["scene"] == "d")
        log(f"    Étendue wall {row['etendue']['seconds']:.2f} s, of which the session's run "
            f"{row['etendue']['reading_seconds']:.2f} s (the rest: compiling, building the megapixel Reading); "
            f"{row['etendue']['rounds']} timed round(s)")
        log(f"    pixel checks (Raysect frame flipped by {d[orient]}): scatter/sigma Étendue "
            f"{d[scatter]['etendue']:.3f}, Raysect {d[scatter]['raysect']:.3f}; "
            f"{chi} {d[chi]:.2f}; mean pixel z^2 {d[z2]:.2f}")
    f = ag.get("f")
    if f:
        log(f"(f) room pixel: Étendue {f['etendue_W'][0]:.6e} +/- {f['etendue_W'][1]:.1e} W, Raysect "
            f"{f['raysect_W'][0]:.6e} +/- {f['raysect_W'][1]:.1e} W; "
            f"{f['etendue_vs_raysect']['relative_difference']:+.2e} relative, "
            f"{f['etendue_vs_raysect']['n_sigma']:.1f} combined sigma")
    log("warm-up (first observation: BVH / kd-tree build, Raysect worker spin-up), s: " + ", ".join(
        f"{k} {v:.2f}" for k, v in results["warmup_seconds"].items()))
    chosen = {f"({r['scene']}) {r['strategy'].split(' vs ')[0]}":
              _batch_label(r["etendue"]["batch"], r["etendue"].get("batch_used"))
              if r["etendue"]["batch"] is None else f"{r['etendue']['batch']} (auto: {r['etendue'].get('batch_auto')})"
              for r in results["comparisons"] + results["best_vs_best"]}
    log("Étendue batch used: " + ", ".join(f"{k} {v}" for k, v in chosen.items()) + f"; threads={THREADS}")
    rounds = {f"({r['scene']})": r["etendue"].get("rounds") for r in results["comparisons"]}
    log("timed rounds: " + ", ".join(f"{k} {v}" for k, v in rounds.items()))
    m = results["machine"]
    log(f"load average start {m['loadavg_start'][0]:.2f}, end {m['loadavg_end'][0]:.2f}")


def markdown(results):
    """The README table of a results dict."""
    lines = ["| | comparison | Étendue samples/s | Étendue rel. err | Étendue eff. | Raysect samples/s | "
             "Raysect rel. err | Raysect eff. | ratio |", "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for title, rows in (("same strategy", results["comparisons"]), ("best vs best", results["best_vs_best"])):
        lines.append(f"| **{title}** | | | | | | | | |")
        for row in rows:
            e, r = row["etendue"], row["raysect"]
            lines.append(f"| ({row['scene']}) | {row['strategy']} | {e['samples_per_s']:,.0f} | {e['rel_error']:.2e} | "
                         f"{e['efficiency']:.3g} | {r['samples_per_s']:,.0f} | {r['rel_error']:.2e} | "
                         f"{r['efficiency']:.3g} | **{row['ratio']:.2f}** |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m bench", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="10x fewer samples (a smoke test, noisy timings)")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per observation, fastest kept")
    parser.add_argument("--out", type=Path, default=OUT, help="output folder (default bench/out)")
    parser.add_argument("--markdown", action="store_true",
                        help="only print the table of an existing OUT/results.json as Markdown")
    args = parser.parse_args(argv)
    if args.markdown:
        print(markdown(json.loads((args.out / "results.json").read_text())))
        return
    run(quick=args.quick, repeats=max(1, args.repeats), out=args.out)


if __name__ == "__main__":
    main()
