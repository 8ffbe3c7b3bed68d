"""Observers attached to Blender objects -> engine observers, placed in metres.

An observer object's local -Z is its view direction (like Blender cameras and lights). Its sizes come
from ``Object.etendue.observer`` in scene units and are converted with ``scale_length``; the object's own
scale does not resize the aperture (only its orientation and location are used).

Orientation (one convention for the measurement, the viewport outline and the camera,
:func:`observer_rotation`): the view direction is the object's transformed -Z axis normalised, the
direction the user sees its arrow point; local X is the transformed X axis made perpendicular to it.
Under a non-uniformly scaled parent the transformed axes are not perpendicular, and the rotation of a
polar decomposition (the engine's choice for a general matrix) would look elsewhere (33.7 degrees off
for a parent scaled (1, 1, 0.2) and a child turned 45 degrees about X).
"""

import numpy as np

from .. import engine
from .kinds import KINDS
from .settings import frame_to_metres

_SAMPLING = {"CONE": "cone", "COSINE": "cosine", "UNIFORM": "uniform", "TARGETED": "targeted"}


def observer_rotation(matrix_world):
    """The observer's orientation (3x3 rotation, columns its world X, Y, Z) of a Blender ``matrix_world``.

    Z: the transformed Z axis normalised (the view is its negative); X: the transformed X axis minus
    its component along Z, normalised; Y = Z x X. ValueError for a matrix that collapses an axis (a zero
    scale), holds NaN or infinity, or mirrors the frame.
    """
    linear = np.array(matrix_world, dtype=np.float64).reshape(4, 4)[:3, :3]
    if not np.all(np.isfinite(linear)):
        raise ValueError("transform matrix must be finite")
    det = np.linalg.det(linear)
    if not abs(det) > 1e-12 * np.abs(linear).max() ** 3:
        raise ValueError("transform matrix is singular (a zero scale collapses the object)")
    if det < 0:
        raise ValueError("observer transform must not mirror the frame")
    z = linear[:, 2] / np.linalg.norm(linear[:, 2])
    x = linear[:, 0] - (linear[:, 0] @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def observer_transform(matrix_world, metres_per_unit):
    """Orientation (:func:`observer_rotation`) and location (m) of a Blender ``matrix_world``, as a
    rigid engine Transform (:func:`~etendue.addon.settings.frame_to_metres`)."""
    location = np.array(matrix_world, dtype=np.float64).reshape(4, 4)[:3, 3]
    return frame_to_metres(observer_rotation(matrix_world), location, metres_per_unit)


def engine_observer(settings, matrix_world, metres_per_unit):
    """The engine observer described by ``settings`` (an ``EtendueObserverSettings``; its kind's entry in
    :data:`~etendue.addon.kinds.KINDS` builds it).

    Raises ValueError with the engine's message (naming the parameter) for invalid sizes or angles.
    """
    transform = observer_transform(matrix_world, metres_per_unit)
    kind = KINDS.get(settings.kind)
    if kind is None:
        raise ValueError(f"object is not an observer (kind {settings.kind!r})")
    sampling = kind.default_sampling if settings.sampling == "AUTO" else settings.sampling
    if sampling not in kind.samplings:
        raise ValueError(kind.refusal.format(sampling=sampling.title()))
    return kind.build(settings, metres_per_unit, _SAMPLING[sampling], transform)


def response(settings, owner):
    """The observer's spectral response (dimensionless, 0 outside its table), or None for none."""
    if not settings.response.strip():
        return None
    from .translate.tables import parse_table

    wavelengths, values = parse_table(settings.response, f"{owner}: response")
    return engine.TabulatedSpectrum(wavelengths, values)


def engine_camera(camera_object, matrix_world, metres_per_unit, resolution, warnings):
    """A pinhole camera matching a Blender perspective camera for an image of ``resolution`` (nx, ny).

    Field of view from lens and sensor (``sensor_fit`` AUTO fits ``sensor_width`` to the larger image
    side, as Cycles does), lens shift in units of the fitted side. Depth of field, and anything but a
    perspective projection, is reported in ``warnings`` and rendered as a pinhole.
    """
    data = camera_object.data
    nx, ny = resolution
    if data.type != "PERSP":
        warnings.append(f"{camera_object.name}: {data.type.lower()} cameras are not supported; "
                        "rendered as a perspective pinhole")
    if data.dof.use_dof:
        warnings.append(f"{camera_object.name}: depth of field is ignored (pinhole camera)")
    fit = data.sensor_fit
    if fit == "AUTO":
        fit, sensor = ("HORIZONTAL" if nx >= ny else "VERTICAL"), data.sensor_width
    else:
        sensor = data.sensor_width if fit == "HORIZONTAL" else data.sensor_height
    fov = 2.0 * np.arctan(0.5 * sensor / data.lens)
    return engine.PinholeCamera((nx, ny), fov, transform=observer_transform(matrix_world, metres_per_unit),
                                sensor_fit=fit.lower(), shift=(data.shift_x, data.shift_y))
