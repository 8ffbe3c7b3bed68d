"""Étendue's run settings read from Blender in one place: metres, the observation band, the session.

The render engine (F12 and the rendered viewport), Measure and the command line build their engine
:class:`~etendue.engine.Session` with :func:`session`, so a setting means the same on every path.

Metres
    Lengths are Blender units (BU) times ``unit_settings.scale_length`` (:func:`metres_per_unit`: metres
    per BU; a stored 0 reads as 1). Cycles ignores ``scale_length``; Étendue does not, so with
    scale_length != 1 its irradiances differ from Cycles' by 1 / scale_length^2. Geometry keeps its
    local BU coordinates and is placed by ``s M`` (:func:`to_metres`): world metres = s (M @ v_local).
    Observers and cameras are rigid frames (:func:`frame_to_metres`): a rotation and a location in metres;
    their sizes are scaled by s where they are read.

Band
    The observation band of the scene (the camera) or of an observer: ``band_min`` to ``band_max`` nm
    in ``bins`` equal bins (:func:`band`).

Session options
    From the scene (``Scene.etendue``): seed, max_depth, threads and rays per task (``batch``, 0:
    automatic). From the settings of what observes (the scene's for the camera and the viewport, an
    observer's for Measure): the band and quasi-random sampling (with a target error too: the engine
    then checks the target at whole scrambled nets, :meth:`~etendue.engine.Session.run`).
"""

import math

import numpy as np

from .. import engine


def metres_per_unit(scene):
    """Metres per Blender unit of ``scene``: its ``unit_settings.scale_length``, a stored 0 read as 1."""
    return float(scene.unit_settings.scale_length) or 1.0


def to_metres(matrix_world, metres_per_unit):
    """Engine :class:`Transform` of a Blender 4x4 world matrix (BU), mapping local BU to world metres.

    world_m = s (M @ v_local_BU) with s = ``metres_per_unit``: both the linear part (rotation and
    object scale) and the translation are multiplied by s. Geometry given in local BU (mesh vertices,
    shape sizes) is thus placed and sized in metres; lights keep their origin and axes of it.
    """
    m = np.array(matrix_world, dtype=np.float64).reshape(4, 4)
    s = float(metres_per_unit)
    if not (math.isfinite(s) and s > 0):
        raise ValueError(f"metres_per_unit must be finite and > 0, got {metres_per_unit!r}")
    m[:3, :] *= s
    return engine.Transform(m)


def frame_to_metres(rotation, location, metres_per_unit):
    """The rigid engine Transform of a frame: ``rotation`` (3x3, columns its X, Y, Z) at ``location`` (BU),
    moved to metres (the location times ``metres_per_unit``; nothing is scaled)."""
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = np.asarray(location, dtype=np.float64) * metres_per_unit
    return engine.Transform(m)


def band(settings):
    """The observation band of ``settings`` (``Scene.etendue`` or an observer's): ``bins`` bins from
    ``band_min`` to ``band_max`` nm (ValueError for an empty band)."""
    return engine.Band(settings.band_min, settings.band_max, settings.bins)


def session(scene, observer, scene_settings, settings=None, **options):
    """The engine Session observing ``scene`` (engine) with ``observer`` (module docstring).

    ``scene_settings``: ``Scene.etendue``; ``settings``: what observes (an observer's settings; None: the
    scene's, for the camera). ``options``: further Session options (Measure's ``photons`` and
    ``response``). ValueError (the engine's message) for a scene or options it refuses.
    """
    settings = scene_settings if settings is None else settings
    return engine.Session(scene, observer, band=band(settings), seed=scene_settings.seed,
                          max_depth=scene_settings.max_depth, threads=scene_settings.threads,
                          batch=scene_settings.batch or None,
                          quasi_random=settings.quasi_random, randomisations=settings.randomisations,
                          **options)
