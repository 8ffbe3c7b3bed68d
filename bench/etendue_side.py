"""The benchmark scenes built and observed in Étendue."""

import time

import numpy as np

from etendue import engine as et

from . import scenes

BAND = et.Band(scenes.BAND_MIN_NM, scenes.BAND_MAX_NM, scenes.BAND_BINS)
# Étendue observers look along local -Z: this turns local -Z into world +Z (looking up).
LOOK_UP = et.rotate_x(np.pi)


def fibre(spec: scenes.FibreScene, sampling):
    scene = et.Scene()
    scene.add(et.Sphere(spec.sphere_radius), et.emitter(spec.radiance), et.translate(0, 0, spec.distance))
    observer = et.Fibre(spec.fibre_radius, np.radians(spec.acceptance_deg), sampling=sampling, transform=LOOK_UP)
    return scene, observer


def pixel(spec: scenes.DiskScene, sampling):
    vertices, triangles = spec.mesh()
    scene = et.Scene()
    scene.add(et.TriangleMesh(vertices, triangles), et.emitter(spec.radiance, two_sided=True))
    observer = et.Pixel(spec.pixel_size, spec.pixel_size, sampling=sampling, transform=LOOK_UP)
    return scene, observer


def ccd(spec: scenes.CCDScene):
    """The (b) scene seen by a CCD whose sensor is the (b) pixel (same place, size and sampling)."""
    scene, _ = pixel(spec.disk, "cosine")
    observer = et.CCDArray(spec.pixels, spec.width, spec.height, sampling="cosine", transform=LOOK_UP)
    return scene, observer


def ccd_pixel_centre(observer, row, col, n=256):
    """World centre of the ray origins of image pixel [row, col] (images are (ny, nx), row-major)."""
    pixel = np.full(n, row * observer.pixels[0] + col)
    origins = observer.generate(np.random.default_rng(0), pixel, None).origins
    return origins.mean(axis=1)


def camera(spec: scenes.CameraScene):
    scene = et.Scene()
    for item in spec.items:
        material = et.lambertian(et.TabulatedSpectrum(scenes.TABLE_NM, scenes.REFLECTANCES[item.colour]))
        if item.kind == "sphere":
            scene.add(et.Sphere(item.radius), material, et.translate(*item.centre))
        else:
            scene.add(et.TriangleMesh(*scenes.box_mesh(item.lower, item.upper)), material)
    lamp = et.emitter(et.BlackbodySpectrum(spec.lamp_temperature_K, scale=spec.lamp_scale))
    scene.add(et.Sphere(spec.lamp_radius), lamp, et.translate(*spec.lamp_centre))
    forward, up, right = spec.camera_frame()
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, up, -forward, spec.position
    observer = et.PinholeCamera(spec.pixels, np.radians(spec.fov_deg), transform=et.Transform(m))
    return scene, observer


def observe(scene, observer, samples, batch, threads=2, max_depth=1000, seed=0, band=BAND):
    """One timed observation -> a measurement dict (plus the images under "_image").

    ``batch`` None lets the Session choose (its automatic batch); "batch_used" is what it ran with.
    ``et.Session(...).run()`` is exactly what ``et.observe()`` does; the session is kept to read its batch.
    """
    start = time.perf_counter()
    return {**measure(session(scene, observer, batch, threads, max_depth, seed, band), samples, start), "batch": batch}


def session(scene, observer, batch=None, threads=2, max_depth=1000, seed=0, band=BAND):
    """The session that observes ``scene`` with ``observer`` (it compiles the scene for the band)."""
    return et.Session(scene, observer, band=band, seed=seed, threads=threads, batch=batch, max_depth=max_depth)


def measure(session, samples, start=None):
    """One timed ``session.run(samples)`` -> a measurement dict (see :func:`observe`), timed from ``start``
    (a ``time.perf_counter()`` reading; None: from the run's start)."""
    start = time.perf_counter() if start is None else start
    reading = session.run(samples)
    wall = time.perf_counter() - start
    observer, threads, max_depth = session.observer, session.threads, session.max_depth
    n_pixels = observer.pixels[0] * observer.pixels[1]
    if reading.power_W is not None and np.ndim(reading.power_W) == 0:  # a single aperture
        value, value_error = float(reading.power_W), float(reading.power_error_W)
        rel = float(reading.rel_error)
        mean_img = err_img = None
    else:  # an image: power (W per pixel) for a CCD, radiance for a camera
        if reading.power_W is not None:
            mean_img, err_img = reading.power_W, reading.power_error_W
        else:
            mean_img, err_img = reading.radiance_W_m2_sr, reading.radiance_error_W_m2_sr
        mean_img, err_img = np.asarray(mean_img, dtype=float), np.asarray(err_img, dtype=float)
        value = float(mean_img.mean())
        value_error = float(np.sqrt(np.sum(err_img**2)) / err_img.size)
        rel = scenes.lit_rms_rel_error(mean_img, err_img)
    seconds = wall  # like Raysect's observe(): includes compiling the scene for the band
    total = samples * n_pixels
    return {
        "samples": int(total),
        "seconds": seconds,
        "reading_seconds": float(reading.seconds),
        "samples_per_s": total / seconds,
        "rel_error": rel,
        "efficiency": 1.0 / (rel**2 * seconds) if rel > 0 else float("inf"),
        "value": value,
        "value_error": value_error,
        "rays": int(reading.counters.get("rays", 0)) + int(reading.counters.get("light_rays", 0))
        + int(reading.counters.get("shadow_rays", 0)),
        "batch": session.batch,
        "batch_used": session.batch,
        "threads": threads,
        "max_depth": max_depth,
        "_image": (mean_img, err_img),
    }


def box_field(spec: scenes.BoxField, instanced):
    """(e): every box its own world-space mesh (flat copies), or one box mesh placed by translations
    (``Scene.add_instances``: one stack of matrices)."""
    scene = et.Scene()
    material = et.lambertian(spec.reflectance)
    lower, size = spec.placements()
    if instanced:
        matrices = np.tile(np.eye(4), (len(lower), 1, 1))
        matrices[:, :3, 3] = lower
        scene.add_instances(et.TriangleMesh(*scenes.box_mesh((0, 0, 0), size)), material, matrices)
    else:
        for corner in lower:
            scene.add(et.TriangleMesh(*scenes.box_mesh(corner, corner + size)), material)
    scene.add(et.Sphere(spec.lamp_radius), et.emitter(spec.lamp_radiance), et.translate(*spec.lamp_centre))
    observer = et.Pixel(spec.pixel_size, spec.pixel_size, transform=et.translate(0, 0, spec.pixel_height))
    return scene, observer


def room(spec: scenes.RoomScene):
    """(f), (g): the walls as 12-triangle boxes, the patch a one-sided Rectangle facing down."""
    scene = et.Scene()
    wall = et.lambertian(spec.reflectance)
    for lower, upper in spec.walls():
        scene.add(et.TriangleMesh(*scenes.box_mesh(lower, upper)), wall)
    scene.add(et.Rectangle(spec.patch, spec.patch), et.emitter(spec.radiance),
              et.translate(0, 0, spec.patch_height) @ LOOK_UP)
    return scene


def room_band(spec: scenes.RoomScene):
    return et.Band(*spec.band_nm, 1)


def room_pixel(spec: scenes.RoomScene):
    return room(spec), et.Pixel(spec.pixel_size, spec.pixel_size, sampling="cosine",
                                transform=et.translate(0, 0, spec.pixel_height) @ LOOK_UP)


def room_camera(spec: scenes.RoomScene):
    forward, up, right = spec.camera_frame()
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, up, -forward, spec.camera_position
    camera = et.PinholeCamera(spec.camera_pixels, np.radians(spec.camera_fov_deg), transform=et.Transform(m))
    return room(spec), camera
