"""Blender lights -> engine lights and emitting primitives: one converter per light type (:data:`LIGHTS`).

Lights (Cycles' radiometric definitions; P = energy 2^exposure times the colour, per channel)
    * point, radius r = 0: ``PointLight`` of intensity I = P / (4 pi) W/sr (P / pi with normalize off).
    * point, r > 0, soft falloff off: an emitting sphere of radius r (m) with radiance
      L = P / (4 pi^2 r^2) (P / pi with normalize off).
    * point, r > 0, soft falloff on (Blender's default): approximated by a delta point light of the
      same intensity (pi r^2 L), with a warning of its measured size.
    * spot: ``PointLight`` with ``SpotProfile(spot_size / 2, spot_blend)``; the intensity is the point
      light's (the cone is not renormalised). A radius > 0 is ignored (warning of its measured size).
    * area (SQUARE, RECTANGLE, DISK, ELLIPSE): a one-sided emitting Rectangle or Disk (an ellipse is a
      disk scaled by the transform) facing the light's local -Z, of radiance L = P / (pi A), A in m^2
      (sizes x object scale x scale_length; pi/4 for round shapes), or P / pi with normalize off.
      A spread below 180 deg is Cycles' soft-box attenuation of that radiance (``Material.spread``,
      power-preserving); below 0.1 deg (a collimated beam) it is traced at 0.1 deg, with a warning.
    * sun: ``DistantLight`` of irradiance E = strength 2^exposure along the light's -Z with angular
      radius angle / 2 (E pi sin^2(angle / 2) with normalize off and angle > 0).
    * Temperature (use_temperature): the colour is multiplied by Blender's ``Light.temperature_color``
      (luminance-normalised RGB, as Cycles does). Without that property (older Blender), by the
      linear Rec.709 colour of a Planck spectrum over 380-780 nm scaled to luminance 1.
    * The point/spot radius is ``shadow_soft_size`` x scale_length (Cycles ignores the object scale
      for it).
    * Ray visibility (:mod:`.visibility`): the light object's visible_camera, visible_diffuse, ...
      flags and Cast Shadow as Cycles reads them, for every type. Cast Shadow off is honoured for delta
      lights (point, spot, a sun of angle 0); on an emitting surface (area, sphere) or a sun disk it is
      not (their light stays occluded), with a warning.
    * Measured sizes (stated in the warnings, asserted in tests/addon/test_cycles_parity.py): the image
      regions of a Cycles parity scene, a grey floor and sphere under the light 2 m above: soft falloff
      of radius 0.3 m -8 % to +5 %; a spot of radius 0.2 m -29 % to +4 %. Point (radius 0, or r > 0 with
      soft falloff off), spot with blend, sun with angle, the four area shapes and an area spread agree
      with Cycles per region within noise (4 sigma).

A new light type is one converter taking the :class:`Emitter` and returning (lights, primitives), and
one entry in :data:`LIGHTS`.
"""

from dataclasses import dataclass

import numpy as np

from ...engine import (
    Disk,
    DistantLight,
    Material,
    PointLight,
    Primitive,
    RayKind,
    Rectangle,
    Sphere,
    SpotProfile,
    Transform,
)
from ...engine import translate as translate_to
from ..settings import to_metres
from .units import blackbody_rgb, spectral
from .visibility import light_visibility

# Rotation by pi about local X: the engine's planar shapes face +Z, Blender area lights emit along -Z.
_FLIP_Z = Transform(np.diag([1.0, -1.0, -1.0, 1.0]))


@dataclass(frozen=True)
class Emitter:
    """What every light converter reads of one Blender light instance.

    ``light``: the Light datablock; ``colour``: its linear Rec.709 colour (temperature applied);
    ``energy``: P = energy 2^exposure (W for point, spot and area lights, W/m^2 for the sun);
    ``normalize``: Blender's Normalize; ``transform``: local BU -> world metres; ``visibility``: the
    light's :class:`~etendue.engine.RayKind` word (:func:`.visibility.light_visibility`); ``owner``:
    "light 'name'" for warnings.
    """

    light: object
    name: str
    colour: np.ndarray
    energy: float
    normalize: bool
    transform: Transform
    metres_per_unit: float
    visibility: RayKind
    warn: object

    @property
    def owner(self):
        return f"light '{self.name}'"

    def surface_visibility(self):
        """The word of the light's emitting surface: its flags without SHADOW (a light is not an occluder);
        Cast Shadow off cannot be honoured there (warned)."""
        if not self.visibility & RayKind.SHADOW:
            self.warn(f"{self.owner}: Cast Shadow off is not supported for emitting surfaces and sun disks "
                      "(its light is still occluded)")
        return self.visibility & ~RayKind.SHADOW


def _light_colour(light):
    colour = np.array(tuple(light.color)[:3], dtype=np.float64)
    if getattr(light, "use_temperature", False):
        if hasattr(light, "temperature_color"):
            colour = colour * np.array(tuple(light.temperature_color)[:3])
        else:
            colour = colour * blackbody_rgb(light.temperature)
    return colour


def _radius_m(e):
    """The point / spot radius in metres (``shadow_soft_size`` x scale_length)."""
    return float(e.light.shadow_soft_size) * e.metres_per_unit


def _intensity(e, radius):
    """(radiance of the sphere of ``radius`` m or None, intensity W/sr) of a point or spot light."""
    if radius > 0:
        # Sphere (or Cycles' soft-falloff disk) of radiance L; its intensity is pi r^2 L.
        radiance = e.energy / (4.0 * np.pi**2 * radius**2) if e.normalize else e.energy / np.pi
        return radiance, np.pi * radius**2 * radiance
    return None, e.energy / (4.0 * np.pi) if e.normalize else e.energy / np.pi


def _point(e):
    radius = _radius_m(e)
    radiance, intensity = _intensity(e, radius)
    if radius > 0 and getattr(e.light, "use_soft_falloff", False):
        e.warn(f"{e.owner}: soft falloff approximated by a point light (turn Soft Falloff off for an "
               "emitting sphere; radius 0.3 m, 2 m above a floor: parity regions -8 % to +5 %)")
    elif radius > 0:
        centre = translate_to(*e.transform.origin)  # the radius is in metres already: no scale
        primitive = Primitive(Sphere(radius), Material(emission=spectral(radiance, e.colour)), centre, True,
                              e.name, e.surface_visibility())
        return [], [primitive]
    return [PointLight(spectral(intensity, e.colour), e.transform, visibility=e.visibility)], []


def _spot(e):
    radius = _radius_m(e)
    _, intensity = _intensity(e, radius)
    if radius > 0:
        e.warn(f"{e.owner}: spot radius {e.light.shadow_soft_size:g} ignored (traced as a point spot; radius "
               "0.2 m, 2 m above a floor: parity regions -29 % to +4 %)")
    spot = SpotProfile(0.5 * float(e.light.spot_size), float(e.light.spot_blend))
    return [PointLight(spectral(intensity, e.colour), e.transform, spot=spot, visibility=e.visibility)], []


def _sun(e):
    irradiance = e.energy
    half = 0.5 * float(e.light.angle)
    limit = 0.5 * np.pi - 1e-6
    if half > limit:
        e.warn(f"{e.owner}: sun angle above 180 deg clamped")
        half = limit
    if not e.normalize and half > 0:
        irradiance *= np.pi * np.sin(half) ** 2
    direction = -e.transform.axis_z
    visibility = e.surface_visibility() if half > 0 else e.visibility  # a disk is a surface: a delta casts shadows
    return [DistantLight(spectral(irradiance, e.colour), direction, half, visibility)], []


def _area(e):
    light = e.light
    shape = light.shape
    size_x = float(light.size)
    size_y = float(light.size_y) if shape in ("RECTANGLE", "ELLIPSE") else size_x
    if size_x <= 0 or size_y <= 0:
        return [], []
    spread = min(float(getattr(light, "spread", np.pi)), np.pi)
    if spread < _MIN_SPREAD:
        e.warn(f"{e.owner}: area spread below {np.degrees(_MIN_SPREAD):g} deg (a collimated beam) traced at "
               f"{np.degrees(_MIN_SPREAD):g} deg")
        spread = _MIN_SPREAD
    columns = np.linalg.norm(e.transform.linear[:, :2], axis=0)
    area = size_x * size_y * columns[0] * columns[1]  # m^2: transform already holds scale_length
    if shape in ("DISK", "ELLIPSE"):
        area *= np.pi / 4.0
        local = Transform(np.diag([size_x, size_y, 1.0, 1.0])) if size_x != size_y else None
        surface = Disk(0.5) if local is not None else Disk(0.5 * size_x)
    else:
        local = None
        surface = Rectangle(size_x, size_y)
    if area <= 0:
        return [], []
    radiance = e.energy / (np.pi * area) if e.normalize else e.energy / np.pi
    placed = e.transform @ _FLIP_Z if local is None else e.transform @ _FLIP_Z @ local
    return [], [Primitive(surface, Material(emission=spectral(radiance, e.colour), spread=spread), placed, True,
                          e.name, e.surface_visibility())]


_MIN_SPREAD = np.radians(0.1)  # rad: narrower area-light spreads are traced at this one (Cycles': a beam)

LIGHTS = {"POINT": _point, "SPOT": _spot, "SUN": _sun, "AREA": _area}
"""Blender ``Light.type`` -> converter(:class:`Emitter`) returning (engine lights, emitting primitives)."""


def convert_light(obj, matrix_world, metres_per_unit, name, warn):
    """Engine lights / emitting primitives of a Blender light: (lights, primitives)."""
    light = obj.data
    colour = _light_colour(light)
    gain = 2.0 ** float(getattr(light, "exposure", 0.0))
    energy = float(light.energy) * gain
    if energy <= 0 or max(colour) <= 0:
        return [], []
    convert = LIGHTS.get(light.type)
    if convert is None:
        warn(f"light '{name}': light type {light.type} is not supported: skipped")
        return [], []
    return convert(Emitter(light, name, colour, energy, bool(getattr(light, "normalize", True)),
                           to_metres(matrix_world, metres_per_unit), metres_per_unit, light_visibility(obj), warn))
