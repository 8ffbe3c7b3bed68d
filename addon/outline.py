"""What the viewport draws for an observer, to scale: its aperture and its acceptance.

Line segments in the object's local frame (scene units): the aperture outline in the local XY plane (its
kind's, :mod:`.kinds`: a fibre's circle of radius r, a pixel's or CCD's rectangle) and the acceptance
drawn along the view direction -Z: a fibre's cone of half-angle theta_max, a pixel's hemisphere as a
90-degree fan. :func:`world_outline` places them as the measurement places the observer (its orientation
from :func:`~etendue.addon.observers.observer_rotation`, its location; sizes the observer's own, not the
object's scale). The overlay (panels/overlay.py) draws them; this module only computes them, so it is
testable without a display.
"""

import numpy as np

from .kinds import KINDS, circle
from .observers import observer_rotation


def _loop(points):
    return np.stack([points, np.roll(points, -1, axis=0)], axis=1)


def outline(settings, length=None):
    """Segments (n, 2, 3) for an observer's aperture and acceptance; ``length`` of the cone lines.

    ``length`` defaults to 20 aperture sizes. Lengths in scene units, local frame, view along -Z.
    """
    aperture, half, size = KINDS[settings.kind].aperture(settings)
    length = 20.0 * size if length is None else length
    segments = [_loop(aperture)]
    # Acceptance: the cone's rim circle at distance `length` along -Z, and four generators.
    rim = circle(length * np.sin(half), -length * np.cos(half))
    segments.append(_loop(rim))
    for k in range(0, len(rim), len(rim) // 4):
        segments.append(np.array([[[0.0, 0.0, 0.0], rim[k]]]))
    return np.concatenate(segments, axis=0)


def world_outline(settings, matrix_world):
    """:func:`outline` placed in the world (scene units) by the observer's ``matrix_world``.

    ValueError (the message of :func:`observer_rotation`) for a matrix no observer can be placed by.
    """
    m = np.array(matrix_world, dtype=np.float64).reshape(4, 4)
    return outline(settings) @ observer_rotation(m).T + m[:3, 3]
