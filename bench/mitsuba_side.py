"""The benchmark's room camera (g) built and rendered in Mitsuba 3 (``mitsuba``, a bench extra).

Variant ``scalar_spectral`` (Mitsuba's own threads, one per core), ``path`` integrator (unbounded depth,
Russian roulette), ``independent`` sampler, ``box`` reconstruction filter (the pixel footprint, as
Étendue's jittered pinhole), ``hdrfilm`` developed to luminance Y: for a flat spectrum Mitsuba's Y is
the spectral radiance in W/m^2/sr/nm, the quantity Étendue's band radiance over the band width is.
Walls are Mitsuba ``cube`` shapes ([-1, 1]^3, placed by scale and translation), the patch a one-sided
``rectangle`` facing down.
"""

import time

import numpy as np

from . import scenes

VARIANT = "scalar_spectral"


def _mitsuba():
    import mitsuba as mi

    mi.set_variant(VARIANT)
    return mi


def room_camera(spec: scenes.RoomScene, spp):
    """The loaded Mitsuba scene of (g), rendering ``spp`` samples per pixel."""
    mi = _mitsuba()
    T = mi.ScalarTransform4f
    wall = {"type": "diffuse", "reflectance": {"type": "spectrum", "value": spec.reflectance}}
    shapes = {}
    for k, (lower, upper) in enumerate(spec.walls()):
        lower, upper = np.asarray(lower), np.asarray(upper)
        centre, half = 0.5 * (lower + upper), 0.5 * (upper - lower)
        shapes[f"wall{k}"] = {"type": "cube", "bsdf": wall,
                              "to_world": T().translate(centre.tolist()) @ T().scale(half.tolist())}
    h = 0.5 * spec.patch
    shapes["patch"] = {  # Mitsuba's rectangle is [-1, 1]^2 facing +Z: flipped to face down
        "type": "rectangle",
        "to_world": T().translate([0.0, 0.0, spec.patch_height]) @ T().rotate([1, 0, 0], 180) @ T().scale([h, h, 1]),
        "emitter": {"type": "area", "radiance": {"type": "spectrum", "value": spec.radiance}},
        "bsdf": {"type": "diffuse", "reflectance": {"type": "spectrum", "value": 0.0}},
    }
    forward, up, _ = spec.camera_frame()
    nx, ny = spec.camera_pixels
    sensor = {
        "type": "perspective", "fov": spec.camera_fov_deg, "fov_axis": "larger",
        "to_world": T().look_at(origin=list(spec.camera_position),
                                target=(np.asarray(spec.camera_position) + forward).tolist(), up=up.tolist()),
        "sampler": {"type": "independent", "sample_count": int(spp)},
        "film": {"type": "hdrfilm", "width": nx, "height": ny, "pixel_format": "luminance",
                 "rfilter": {"type": "box"}},
    }
    return mi.load_dict({"type": "scene", "integrator": {"type": "path", "max_depth": -1},
                         "sensor": sensor, **shapes})


def render(scene, seed):
    """One timed render -> (image (ny, nx) of spectral radiance W/m^2/sr/nm, seconds)."""
    mi = _mitsuba()
    start = time.perf_counter()
    image = np.array(mi.render(scene, seed=int(seed)), dtype=np.float64)
    return image.reshape(image.shape[0], image.shape[1], -1)[..., 0], time.perf_counter() - start
