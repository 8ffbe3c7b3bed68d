"""The kinds of observer a Blender object can carry, in one table: :data:`KINDS`.

An entry holds all the add-on needs of a kind: its label and tooltip in the Kind menu, its Add menu entry,
the aperture properties its panel shows (and any shown after the shared ones), its outline in the
viewport, the sampling it accepts and the engine observer it builds. Properties, operators, panels,
the outline, :mod:`.observers` and the command line read it, so a new kind is one entry (plus its own
properties on ``EtendueObserverSettings`` if it needs new ones).

Units: sizes in the settings are scene units (BU); :class:`ObserverKind` ``build`` gets the metres per
BU, ``aperture`` works in BU (the outline is drawn in the scene).
"""

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .. import engine

_SEGMENTS = 48  # points on a drawn circle


def float32_bound(value, bound):
    """A float property read back: ``bound`` itself where ``value`` is ``bound`` rounded to float32.

    Blender stores properties as float32: the acceptance's own maximum, 90 degrees, reads back as
    1.5707963705062866, just above pi/2, which the engine (exact) refuses. Only that one float32 value
    maps to the bound; every other value passes unchanged.
    """
    return float(bound) if value == float(np.float32(bound)) else value


def circle(radius, depth=0.0):
    """(_SEGMENTS, 3) points of a circle of ``radius`` about local Z at z = ``depth``."""
    phi = np.linspace(0.0, 2.0 * np.pi, _SEGMENTS, endpoint=False)
    return np.stack([radius * np.cos(phi), radius * np.sin(phi), np.full_like(phi, depth)], axis=1)


def _fibre_aperture(settings):
    return circle(settings.radius), settings.acceptance_angle, settings.radius


def _rectangle_aperture(settings):
    w, h = 0.5 * settings.width, 0.5 * settings.height
    return np.array([[-w, -h, 0.0], [w, -h, 0.0], [w, h, 0.0], [-w, h, 0.0]]), 0.5 * np.pi, max(w, h)


def _fibre(settings, s, sampling, transform):
    return engine.Fibre(settings.radius * s, float32_bound(settings.acceptance_angle, np.pi / 2),
                        sampling=sampling, transform=transform)


def _pixel(settings, s, sampling, transform):
    return engine.Pixel(settings.width * s, settings.height * s, sampling=sampling, transform=transform)


def _ccd(settings, s, sampling, transform):
    return engine.CCDArray((settings.pixels_x, settings.pixels_y), settings.width * s, settings.height * s,
                           sampling=sampling, transform=transform)


@dataclass(frozen=True)
class ObserverKind:
    """One kind of observer.

    ``label``, ``description``: its Kind menu item; ``menu``: its Add menu entry; ``shape``: the aperture
    properties of its panel (a tuple in it is drawn as one row); ``extra``: properties shown after the
    shared ones; ``imaging``: an array of pixels (samples are per pixel, the reading is a power map);
    ``samplings``: the Sampling items it accepts besides AUTO, which means ``default_sampling``;
    ``refusal``: the error for any other (``{sampling}`` in it: the refused item's name);
    ``aperture(settings)``: (aperture outline points (n, 3), acceptance half-angle (rad), aperture size),
    local frame in BU, the view along -Z; ``build(settings, metres_per_unit, sampling, transform)``: the
    engine observer (``sampling`` the engine's name, ``transform`` rigid, metres).
    """

    label: str
    description: str
    menu: str
    shape: tuple
    samplings: tuple
    default_sampling: str
    refusal: str
    aperture: Callable
    build: Callable
    extra: tuple = ()
    imaging: bool = False

    def pixels(self, settings):
        """Pixels of the observer of ``settings``: 1 unless it images."""
        return settings.pixels_x * settings.pixels_y if self.imaging else 1


_HEMISPHERE = ("COSINE", "UNIFORM", "TARGETED")
_NOT_CONE = "pixels and CCD arrays sample 'Cosine', 'Uniform hemisphere' or 'Targeted'"

KINDS = {
    "FIBRE": ObserverKind("Fibre", "Optical fibre: a disk of radius r accepting a cone of half-angle theta_max",
                          "Étendue Fibre", ("radius", "acceptance_angle"), ("CONE", "TARGETED"), "CONE",
                          "a fibre samples 'Uniform cone' or 'Targeted', not {sampling}", _fibre_aperture, _fibre),
    "PIXEL": ObserverKind("Pixel", "Rectangular detector pixel accepting the hemisphere in front of it",
                          "Étendue Pixel", ("width", "height"), _HEMISPHERE, "COSINE", _NOT_CONE,
                          _rectangle_aperture, _pixel),
    "CCD": ObserverKind("CCD array", "Grid of pixels giving a power image", "Étendue CCD Array",
                        ("width", "height", ("pixels_x", "pixels_y")), _HEMISPHERE, "COSINE", _NOT_CONE,
                        _rectangle_aperture, _ccd, extra=("map_scale",), imaging=True),
}
"""``Object.etendue.observer.kind`` -> :class:`ObserverKind` (NONE, not an observer, has no entry)."""
