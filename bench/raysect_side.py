"""The benchmark scenes built and observed in Raysect 0.9.1 (only the benchmark imports Raysect).

Raysect observers look along their local +Z axis, so the world-up observers of ``scenes`` need no
rotation here. Raysect's default render engine (``MulticoreEngine``, one worker process per core) is
kept for every observer, so on this machine both tools use 2 cores.
"""

import time

import numpy as np
from raysect.core import AffineMatrix3D, Point3D, translate
from raysect.optical import ConstantSF, InterpolatedSF, Ray, World
from raysect.optical.material import Lambert, UniformSurfaceEmitter
from raysect.optical.observer import (CCDArray, FibreOptic, FullFrameSampler2D, PinholeCamera, Pixel,
                                      PowerPipeline0D, PowerPipeline2D, TargetedPixel)
from raysect.primitive import Box, Mesh, Sphere

from . import scenes

SPECTRAL = dict(spectral_bins=scenes.BAND_BINS, min_wavelength=scenes.BAND_MIN_NM,
                max_wavelength=scenes.BAND_MAX_NM, quiet=True)
# Flat-spectrum scenes ((e)): one bin over the same band (Étendue traces them with one bin too).
SPECTRAL_FLAT = dict(SPECTRAL, spectral_bins=1)


def fibre(spec: scenes.FibreScene):
    world = World()
    Sphere(spec.sphere_radius, parent=world, transform=translate(0, 0, spec.distance),
           material=UniformSurfaceEmitter(ConstantSF(spec.radiance)))
    pipeline = PowerPipeline0D(accumulate=False)
    observer = FibreOptic([pipeline], acceptance_angle=spec.acceptance_deg, radius=spec.fibre_radius,
                          parent=world, **SPECTRAL)
    return world, observer, pipeline


def pixel(spec: scenes.DiskScene, targeted):
    vertices, triangles = spec.mesh()
    world = World()
    material = UniformSurfaceEmitter(ConstantSF(spec.radiance))
    material.importance = 1.0
    disk = Mesh(vertices, triangles, closed=False, parent=world, material=material)
    pipeline = PowerPipeline0D(accumulate=False)
    kwargs = dict(x_width=spec.pixel_size, y_width=spec.pixel_size, parent=world, **SPECTRAL)
    if targeted:
        observer = TargetedPixel([disk], pipelines=[pipeline], **kwargs)
    else:
        observer = Pixel([pipeline], **kwargs)
    return world, observer, pipeline


def ccd(spec: scenes.CCDScene):
    """The (b) scene seen by a ``CCDArray`` whose sensor is the (b) pixel.

    Raysect 0.9.1's ``CCDArray(pixels, width, parent, transform, name, pipelines)`` has square pixels
    (height = width ny / nx) and samples each pixel like ``Pixel``: uniform points on the pixel,
    ``HemisphereCosineSampler`` directions with weight 0.5 and sensitivity 2 pi A (so G = pi A per pixel),
    frame sampler ``FullFrameSampler2D``. It takes no ``pixel_samples`` or spectral keywords: they are
    attributes, set here and in ``observe``.
    """
    world = World()
    vertices, triangles = spec.disk.mesh()
    material = UniformSurfaceEmitter(ConstantSF(spec.disk.radiance))
    material.importance = 1.0  # as in (b); cosine sampling ignores it
    Mesh(vertices, triangles, closed=False, parent=world, material=material)
    pipeline = PowerPipeline2D(accumulate=False, display_progress=False)
    observer = CCDArray(pixels=spec.pixels, width=spec.width, parent=world, pipelines=[pipeline])
    for key, value in SPECTRAL.items():
        setattr(observer, key, value)
    return world, observer, pipeline


def small_ccd(world, spec: scenes.CCDScene, pixels=(16, 16)):
    """A small CCD in ``world`` to warm up (kd-tree, workers) without a 1-spp pass over a megapixel:
    Raysect renders one task per pixel, so that alone takes seconds."""
    pipeline = PowerPipeline2D(accumulate=False, display_progress=False)
    observer = CCDArray(pixels=pixels, width=spec.width, parent=world, pipelines=[pipeline])
    for key, value in SPECTRAL.items():
        setattr(observer, key, value)
    return observer, pipeline


def ccd_pixel_centre(observer, ix, iy, n=256):
    """World centre of the ray origins of frame pixel (ix, iy) (observer at the world origin, unrotated)."""
    rays = observer._generate_rays(ix, iy, Ray(), n)
    return np.mean([[r.origin.x, r.origin.y, r.origin.z] for r, _ in rays], axis=0)


def camera(spec: scenes.CameraScene):
    world = World()
    for item in spec.items:
        material = Lambert(InterpolatedSF(scenes.TABLE_NM, scenes.REFLECTANCES[item.colour]))
        if item.kind == "sphere":
            Sphere(item.radius, parent=world, transform=translate(*item.centre), material=material)
        else:
            Box(Point3D(*item.lower), Point3D(*item.upper), parent=world, material=material)
    wl, radiance = spec.lamp_table()
    lamp = UniformSurfaceEmitter(InterpolatedSF(wl, radiance))
    lamp.importance = 1.0  # Raysect's analogue of light sampling: Lambert bounces aim at it
    Sphere(spec.lamp_radius, parent=world, transform=translate(*spec.lamp_centre), material=lamp)
    forward, up, right = spec.camera_frame()
    m = np.eye(4)
    # Raysect: +Z forward, +Y up, right-handed, so +X = up x forward = -right.
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = -right, up, forward, spec.position
    pipeline = PowerPipeline2D(accumulate=False, display_progress=False)
    observer = PinholeCamera(spec.pixels, fov=spec.fov_deg, parent=world, pipelines=[pipeline],
                             frame_sampler=FullFrameSampler2D(), transform=AffineMatrix3D(m.tolist()))
    for key, value in SPECTRAL.items():  # PinholeCamera takes these as attributes only
        setattr(observer, key, value)
    return world, observer, pipeline


def box_field(spec: scenes.BoxField, instanced):
    """(e): every box its own ``Mesh`` (flat copies), or translated ``instance()``s of one box mesh
    (Raysect's instancing: the triangles and their kd-tree shared)."""
    world = World()
    material = Lambert(ConstantSF(spec.reflectance))
    lower, size = spec.placements()
    unit = Mesh(*scenes.box_mesh((0, 0, 0), size), closed=True) if instanced else None
    for corner in lower:
        if instanced:
            unit.instance(parent=world, transform=translate(*corner), material=material)
        else:
            Mesh(*scenes.box_mesh(corner, corner + size), closed=True, parent=world, material=material)
    lamp = UniformSurfaceEmitter(ConstantSF(spec.lamp_radiance))
    lamp.importance = 1.0
    Sphere(spec.lamp_radius, parent=world, transform=translate(*spec.lamp_centre), material=lamp)
    pipeline = PowerPipeline0D(accumulate=False)
    # Raysect observers look along local +Z: rotate 180 deg about x to look down.
    observer = Pixel([pipeline], x_width=spec.pixel_size, y_width=spec.pixel_size, parent=world,
                     transform=translate(0, 0, spec.pixel_height) * AffineMatrix3D(np.diag([1.0, -1.0, -1.0, 1.0]).tolist()),
                     **SPECTRAL_FLAT)
    return world, observer, pipeline


def room_pixel(spec: scenes.RoomScene):
    """(f): Box walls; the patch a two-triangle ``Mesh`` (its emitter also emits from the back, into the
    0.1 mm gap under the ceiling, whose light the patch's black back absorbs); importance = 1 on the
    patch, Raysect's way of aiming Lambert bounces at a light."""
    world = World()
    wall = Lambert(ConstantSF(spec.reflectance))
    for lower, upper in spec.walls():
        Box(Point3D(*lower), Point3D(*upper), parent=world, material=wall)
    h, z = 0.5 * spec.patch, spec.patch_height
    lamp = UniformSurfaceEmitter(ConstantSF(spec.radiance))
    lamp.importance = 1.0
    Mesh(np.array([[-h, -h, z], [h, -h, z], [h, h, z], [-h, h, z]]), np.array([[0, 2, 1], [0, 3, 2]]),
         closed=False, parent=world, material=lamp)
    pipeline = PowerPipeline0D(accumulate=False)
    observer = Pixel([pipeline], x_width=spec.pixel_size, y_width=spec.pixel_size, parent=world,
                     transform=translate(0, 0, spec.pixel_height), min_wavelength=spec.band_nm[0],
                     max_wavelength=spec.band_nm[1], spectral_bins=1, quiet=True)
    return world, observer, pipeline


def observe(observer, pipeline, samples, max_depth=None, imaging=False):
    """One timed ``observe()`` -> a measurement dict (plus the image under "_image")."""
    observer.pixel_samples = int(samples)
    if max_depth is not None:
        observer.ray_max_depth = int(max_depth)
    start = time.perf_counter()
    observer.observe()
    seconds = time.perf_counter() - start
    if imaging:
        frame = pipeline.frame
        # Raysect frames are indexed (x, y); transpose to (ny, nx) rows like Étendue's images (which way
        # the rows and columns run is each observer's own: see ``ccd_orientation`` in __main__).
        mean_img = np.array(frame.mean, dtype=float).T
        err_img = np.array(frame.errors(), dtype=float).T
        n_pixels = mean_img.size
        value = float(mean_img.mean())
        value_error = float(np.sqrt(np.sum(err_img**2)) / err_img.size)
        rel = scenes.lit_rms_rel_error(mean_img, err_img)
    else:
        mean_img = err_img = None
        n_pixels = 1
        value, value_error = float(pipeline.value.mean), float(pipeline.value.error())
        rel = value_error / abs(value) if value else float("inf")
    total = int(samples) * n_pixels
    return {
        "samples": total,
        "seconds": seconds,
        "samples_per_s": total / seconds,
        "rel_error": rel,
        "efficiency": 1.0 / (rel**2 * seconds) if rel > 0 else float("inf"),
        "value": value,
        "value_error": value_error,
        "processes": observer.render_engine.processes,
        "samples_per_task": observer.samples_per_task if hasattr(observer, "samples_per_task") else None,
        "max_depth": observer.ray_max_depth,
        "_image": (mean_img, err_img),
    }
