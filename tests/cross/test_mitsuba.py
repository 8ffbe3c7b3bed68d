"""Cross-checks against Mitsuba 3 (scalar_spectral) for what has no closed form.

Each test builds the same geometry, materials and spectra in both renderers and compares Étendue's
sight line or pixel with Mitsuba's radiancemeter or irradiancemeter within 4 combined sigma
(Étendue's reported standard error; Mitsuba's from the scatter of SEEDS independent renders).

Conventions matched here:
* Spectra are flat over the 400-500 nm band (one Étendue bin). Mitsuba's ``specfilm`` with a box
  sensitivity s(lambda) on 400-500 nm records int L s dlambda (checked below against a uniform
  emitter: zero variance), so its reading divided by int s dlambda is the band-average radiance
  (or irradiance), and Étendue's band totals divided by 100 nm are the same quantity.
* Mitsuba's shapes: ``rectangle`` is [-1, 1]^2 in z = 0 with normal +Z, ``cube`` [-1, 1]^3,
  ``sphere`` of given radius; area emitters emit on the normal's side, like Étendue's one-sided ones.
* Differences by design, and why they do not show here: Mitsuba's microfacet models use the
  separable Smith G1(wo) G1(wi), Étendue the height-correlated 1 / (1 + Lambda_o + Lambda_i); they
  differ by the factor (1 + Lo + Li) / ((1 + Lo)(1 + Li)), below 0.1 % for alpha <= 0.3 at incidences
  <= 45 deg (Lambda ~ 0.02), so the rough scenes keep their main lobes there (the residual at
  grazing internal paths of the slab is well below the noise: measured agreement). Mitsuba's
  ``dielectric`` takes only a scalar index (a spectral int_ior is refused), so dispersion is
  compared bin by bin against a Mitsuba render per bin with that bin's index (see the test).
"""

import mitsuba as mi
import numpy as np
import pytest

from etendue import engine as et
from etendue.engine.media.medium import Medium

mi.set_variant("scalar_spectral")

BAND = et.Band(400.0, 500.0, 1)
DL = 100.0
SEEDS = 8
EDGE = 1e-3  # nm ramps of Mitsuba's box sensitivity


def _box_band(lo=400.0, hi=500.0):
    """Mitsuba spectrum s = 1 on [lo, hi] with EDGE-wide linear ramps, and its integral."""
    return ({"type": "spectrum", "value": [(lo - EDGE, 0.0), (lo, 1.0), (hi, 1.0), (hi + EDGE, 0.0)]},
            hi - lo + EDGE)


def _uniform(value):
    return {"type": "uniform", "value": float(value)}


def _T():
    return mi.ScalarTransform4f()


def mitsuba_reading(objects, sensor, spp, lo=400.0, hi=500.0, integrator=None):
    """(mean, sigma of the mean) over SEEDS renders of a one-pixel specfilm, per nm of the box band.

    ``objects`` a dict of Mitsuba scene objects; ``sensor`` a radiancemeter dict (film added here) or
    (shape dict, irradiancemeter) for a detector shape."""
    band, integral = _box_band(lo, hi)
    film = {"type": "specfilm", "width": 1, "height": 1, "rfilter": {"type": "box"}, "band": band}
    sampler = {"type": "independent", "sample_count": spp}
    scene = {"type": "scene", "integrator": integrator or {"type": "path", "max_depth": -1}}
    scene.update(objects)
    if isinstance(sensor, tuple):
        shape, meter = sensor
        scene["detector"] = dict(shape, sensor=dict(meter, film=film, sampler=sampler))
    else:
        scene["sensor"] = dict(sensor, film=film, sampler=sampler)
    loaded = mi.load_dict(scene)
    values = np.array([float(np.array(mi.render(loaded, seed=seed)).ravel()[0]) for seed in range(SEEDS)]) / integral
    return values.mean(), values.std(ddof=1) / np.sqrt(SEEDS)


def radiancemeter(origin, target):
    origin, target = np.asarray(origin, float), np.asarray(target, float)
    direction = (target - origin) / np.linalg.norm(target - origin)
    return {"type": "radiancemeter", "origin": origin.tolist(), "direction": direction.tolist()}


def etendue_radiance(scene, origin, target, samples, seed=0, **kw):
    """(band-average radiance, its standard error) of a sight line from ``origin`` towards ``target``."""
    line = et.SightLine(et.look_at(origin, target))
    reading = et.observe(scene, line, samples, band=BAND, seed=seed, threads=2, **kw)
    assert reading.status == "complete"
    return reading.radiance_W_m2_sr / DL, reading.radiance_error_W_m2_sr / DL


def assert_agree(etendue, mitsuba, limit=4.0):
    (a, sa), (b, sb) = etendue, mitsuba
    sigma = np.hypot(sa, sb)
    print(f"Étendue {a:.6g} +/- {sa:.2g}, Mitsuba {b:.6g} +/- {sb:.2g}, z = {(a - b) / sigma:+.2f}")
    assert sigma > 0 and abs(a - b) < limit * sigma, f"Étendue {a:.6g} +/- {sa:.2g}, Mitsuba {b:.6g} +/- {sb:.2g}"
    return (a - b) / sigma


def test_mitsuba_specfilm_reads_band_integrals():
    """The convention check: a radiancemeter facing a uniform emitter of radiance 1.7 reads 1.7 per nm
    of the box band (zero variance in both), and an irradiancemeter in a uniform emitting sphere reads
    pi times that (a uniform field of radiance L gives irradiance pi L)."""
    wall = {"wall": {"type": "rectangle", "to_world": _T().scale(5.0), "emitter": {"type": "area",
                                                                                "radiance": _uniform(1.7)}}}
    value, sigma = mitsuba_reading(wall, radiancemeter([0, 0, 2], [0, 0, 0]), 64)
    assert value == pytest.approx(1.7, rel=1e-5) and sigma < 1e-5
    cavity = {"cavity": {"type": "sphere", "radius": 1.0, "flip_normals": True,
                         "emitter": {"type": "area", "radiance": _uniform(1.7)}}}
    shape = {"type": "rectangle", "to_world": _T().scale(0.005)}
    value, sigma = mitsuba_reading(cavity, (shape, {"type": "irradiancemeter"}), 256)
    assert value == pytest.approx(np.pi * 1.7, rel=1e-4)


def test_rough_conductor_highlight():
    """A GGX conductor plane (n = 0.2, k = 3.0, alpha = 0.25) reflecting a sphere light, seen near the
    mirror direction at 40 deg incidence: the sight line's radiance agrees with Mitsuba's
    ``roughconductor`` (visible-normal sampling) within 4 combined sigma."""
    n, k, alpha, Ls, r = 0.2, 3.0, 0.25, 5.0, 0.3
    light_at, eye = np.array([-1.0, 0.0, 1.2]), np.array([1.0, 0.1, 1.2])
    scene = et.Scene()
    scene.add(et.Rectangle(4.0, 4.0), et.Material(bsdf=et.Conductor(n, k, alpha=alpha)))
    scene.add(et.Sphere(r), et.emitter(Ls), et.translate(*light_at))
    ours = etendue_radiance(scene, eye, [0.0, 0.0, 0.0], 40000, seed=1)
    objects = {
        "plane": {"type": "rectangle", "to_world": _T().scale(2.0),
                  "bsdf": {"type": "roughconductor", "distribution": "ggx", "alpha": alpha,
                           "eta": _uniform(n), "k": _uniform(k)}},
        "light": {"type": "sphere", "center": light_at.tolist(), "radius": r,
                  "emitter": {"type": "area", "radiance": _uniform(Ls)}},
    }
    theirs = mitsuba_reading(objects, radiancemeter(eye, [0.0, 0.0, 0.0]), 5000)
    assert ours[0] > 0.05 * Ls
    assert_agree(ours, theirs)


def test_rough_dielectric_cube_over_an_emitter():
    """A 1 m cube of rough glass (GGX alpha = 0.3, n = 1.5) over a uniform emitting plane, seen from
    above at 22 deg: transmission through two rough interfaces and internal reflections. Agrees with
    Mitsuba's ``roughdielectric`` within 4 combined sigma."""
    n, alpha, L = 1.5, 0.3, 2.0
    eye = np.array([0.6, 0.0, 1.5])
    scene = et.Scene()
    scene.add(et.TriangleMesh.box((1.0, 1.0, 1.0)), et.Material(bsdf=et.Dielectric(n, alpha=alpha)))
    scene.add(et.Rectangle(4.0, 4.0), et.emitter(L), et.translate(0.0, 0.0, -1.5))
    ours = etendue_radiance(scene, eye, [0.0, 0.0, 0.0], 30000, seed=2)
    objects = {
        "glass": {"type": "cube", "to_world": _T().scale(0.5),
                  "bsdf": {"type": "roughdielectric", "distribution": "ggx", "alpha": alpha,
                           "int_ior": n, "ext_ior": 1.0}},
        "floor": {"type": "rectangle", "to_world": _T().translate([0.0, 0.0, -1.5]).scale(2.0),
                  "emitter": {"type": "area", "radiance": _uniform(L)}},
    }
    theirs = mitsuba_reading(objects, radiancemeter(eye, [0.0, 0.0, 0.0]), 4000)
    assert 0.2 * L < ours[0] < L
    assert_agree(ours, theirs)


def test_absorbing_hg_medium_lit_from_above():
    """A 1 m cube of an absorbing Henyey-Greenstein medium (sigma_s = 2, sigma_a = 0.5 per m, g = 0.5)
    with index-matched boundaries, lit by a sphere light above it and seen sideways through its centre:
    multiply scattered light only (nothing is behind the cube). Light sampling at collisions inside
    the medium, shadow rays through it. Agrees with Mitsuba's ``volpath`` and ``homogeneous`` medium
    (sigma_t = 2.5, albedo 0.8, hg g = 0.5) within 4 combined sigma."""
    sigma_s, sigma_a, g, Ls, r = 2.0, 0.5, 0.5, 10.0, 0.2
    light_at, eye = np.array([0.0, 0.0, 1.2]), np.array([2.0, 0.3, 0.1])
    scene = et.Scene()
    scene.add(et.TriangleMesh.box((1.0, 1.0, 1.0)),
              et.Material(interior=Medium(absorption=sigma_a, scattering=sigma_s, g=g)))
    scene.add(et.Sphere(r), et.emitter(Ls), et.translate(*light_at))
    ours = etendue_radiance(scene, eye, [0.0, 0.0, 0.0], 20000, seed=3)
    objects = {
        "medium_box": {"type": "cube", "to_world": _T().scale(0.5), "bsdf": {"type": "null"},
                       "interior": {"type": "homogeneous", "sigma_t": sigma_s + sigma_a,
                                    "albedo": sigma_s / (sigma_s + sigma_a),
                                    "phase": {"type": "hg", "g": g}}},
        "light": {"type": "sphere", "center": light_at.tolist(), "radius": r,
                  "emitter": {"type": "area", "radiance": _uniform(Ls)}},
    }
    theirs = mitsuba_reading(objects, radiancemeter(eye, [0.0, 0.0, 0.0]), 4000,
                             integrator={"type": "volpath", "max_depth": -1})
    assert ours[0] > 0.0
    assert_agree(ours, theirs)


def _room_objects(rho, L, patch):
    return {
        "room": {"type": "cube", "flip_normals": True, "bsdf": {"type": "diffuse", "reflectance": _uniform(rho)}},
        "patch": {"type": "rectangle",
                  "to_world": _T().translate([0.0, 0.0, 0.95]).rotate([1.0, 0.0, 0.0], 180.0).scale(patch / 2.0),
                  "emitter": {"type": "area", "radiance": _uniform(L)}},
    }


def test_multi_bounce_room_irradiance_and_radiance():
    """A closed 2 m grey room (Lambertian walls rho = 0.6) lit by a 0.6 m emitting patch under the
    ceiling: the irradiance on a 1 cm floor pixel (Étendue's power / area against Mitsuba's
    irradiancemeter) and the radiance of a wall point (sight line against radiancemeter), both
    dominated by many bounces (rho / (1 - rho) = 1.5 of the first bounce), within 4 combined sigma."""
    rho, L, patch = 0.6, 3.0, 0.6
    scene = et.Scene()
    scene.add(et.TriangleMesh.box((2.0, 2.0, 2.0)), et.lambertian(rho))
    scene.add(et.Rectangle(patch, patch), et.emitter(L), et.translate(0.0, 0.0, 0.95) @ et.rotate_x(np.pi))
    at = np.array([0.3, -0.2, -1.0 + 1e-4])
    pixel = et.Pixel(0.01, 0.01, transform=et.translate(*at) @ et.rotate_x(np.pi))
    reading = et.observe(scene, pixel, 40000, band=BAND, seed=4, threads=2)
    ours = reading.power_W / pixel.area / DL, reading.power_error_W / pixel.area / DL
    shape = {"type": "rectangle", "to_world": _T().translate(at.tolist()).scale(0.005)}
    theirs = mitsuba_reading(_room_objects(rho, L, patch), (shape, {"type": "irradiancemeter"}), 5000)
    assert_agree(ours, theirs)
    eye, target = np.array([0.2, 0.3, -0.4]), np.array([1.0, -0.3, 0.2])
    ours = etendue_radiance(scene, eye, target, 40000, seed=5)
    theirs = mitsuba_reading(_room_objects(rho, L, patch), radiancemeter(eye, target), 5000)
    assert_agree(ours, theirs)


def test_dispersive_glass_sphere_bin_by_bin():
    """A smooth glass sphere whose index steps between three bins (1.4, 1.6, 1.8 over 400-420, 420-440,
    440-460 nm), seen against a Lambertian floor lit by two sphere lights (one under the sphere, one
    beside it): each bin of Étendue's one dispersive render agrees with a Mitsuba render of the same
    scene with that bin's index.

    Mitsuba 3's ``dielectric`` takes a scalar index only, so the comparable quantity is per bin with the
    index constant within each bin (a stepped table, steps 1e-9 nm wide): Étendue's paths collapse to
    one wavelength at the glass and the bin's value comes from collapsed paths only; the index steps
    change the refracted view of the floor and of the lower light (0.64, 0.48, 0.36 in the three bins,
    errors ~0.004), so a path carried at the wrong bin's index, or a wrong weight on collapsed
    paths, shows. 4 combined sigma per bin.
    """
    indices, rho, Ls = (1.4, 1.6, 1.8), 0.7, 20.0
    edges = [400.0, 420.0, 440.0, 460.0]
    band = et.Band(edges[0], edges[-1], 3)
    wl, values = [], []
    for i, n in enumerate(indices):
        wl += [edges[i] + (1e-9 if i else 0.0), edges[i + 1] - (1e-9 if i < 2 else 0.0)]
        values += [n, n]
    lights = [(np.array([0.3, 0.0, -1.0]), 0.15), (np.array([1.0, 0.0, 1.0]), 0.2)]
    eye, target = np.array([0.0, 0.05, 2.0]), np.array([0.15, 0.0, 0.0])
    scene = et.Scene()
    scene.add(et.Sphere(0.4), et.Material(bsdf=et.Dielectric(et.TabulatedSpectrum(wl, values))))
    scene.add(et.Rectangle(6.0, 6.0), et.lambertian(rho), et.translate(0.0, 0.0, -1.5))
    for centre, radius in lights:
        scene.add(et.Sphere(radius), et.emitter(Ls), et.translate(*centre))
    reading = et.observe(scene, et.SightLine(et.look_at(eye, target)), 60000, band=band, seed=6, threads=2)
    assert reading.counters["dispersed_paths"] > 0
    ours = np.asarray(reading.spectral_radiance_W_m2_sr_nm), np.asarray(reading.spectral_radiance_error_W_m2_sr_nm)
    assert np.ptp(ours[0]) > 10 * ours[1].max()  # the bins really differ
    for b, n in enumerate(indices):
        objects = {
            "glass": {"type": "sphere", "radius": 0.4, "bsdf": {"type": "dielectric", "int_ior": n, "ext_ior": 1.0}},
            "floor": {"type": "rectangle", "to_world": _T().translate([0.0, 0.0, -1.5]).scale(3.0),
                      "bsdf": {"type": "diffuse", "reflectance": _uniform(rho)}},
        }
        for j, (centre, radius) in enumerate(lights):
            objects[f"light{j}"] = {"type": "sphere", "center": centre.tolist(), "radius": radius,
                                    "emitter": {"type": "area", "radiance": _uniform(Ls)}}
        theirs = mitsuba_reading(objects, radiancemeter(eye, target), 5000, lo=edges[b], hi=edges[b + 1])
        assert_agree((ours[0][b], ours[1][b]), theirs)
