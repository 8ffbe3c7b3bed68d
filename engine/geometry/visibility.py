"""Ray visibility: which kinds of ray see a primitive or a light, as Cycles' ray-visibility flags.

Every ray the integrator traces has a *kind*, a :class:`RayKind` bit: CAMERA (an observer's own rays),
DIFFUSE, GLOSSY, TRANSMISSION or VOLUME_SCATTER (what the vertex it left did), SHADOW (a shadow ray
towards a delta light), or a *light ray* (next-event estimation towards a smooth emitter: an area
light, an emitting sphere or mesh, a sun of finite size) of a vertex of kind K, :func:`light_ray` (K).
Each primitive and light has a flag word (:func:`primitive_word`, :func:`light_word`) with a bit per
kind of ray that sees it; the closest-hit query skips every primitive whose word lacks the ray's bit
(``word & mask == 0``), meshes through Embree's instance masks, so a scene whose flags are all on
costs nothing more.

Cycles' semantics (``intern/cycles``: ``path_state_ray_visibility``, ``is_light_shader_visible_to_path``
and ``_surface_shader_exclude``; Blender manual, Object > Visibility > Ray Visibility):

* the kind of the next ray follows from the scattering event: a diffuse lobe gives a DIFFUSE ray, a
  glossy or specular reflection a GLOSSY ray, any transmission (refraction, a thin diffuser, a
  transparent surface) a TRANSMISSION ray, which sees only what is visible to transmission (Cycles
  drops the diffuse and glossy bits of transmitted rays), a collision in a medium a VOLUME_SCATTER ray,
  which also sees what is visible to diffuse rays (Cycles: "not supported as its own ray visibility
  yet"); a model whose smooth lobes are of several kinds (diffuse and glossy reflection) gives a ray
  with both bits, which sees what is visible to either (Cycles knows the lobe it sampled: an
  approximation there);
* ``visible_shadow`` off: the object casts no shadow: shadow rays and the occlusion test of light rays
  pass through it (but it is still met by diffuse, glossy, ... rays);
* a light's own flags (an area light, an emitting object, a sun, a point light): ``visible_diffuse``
  off removes its light from diffuse reflection by both strategies (next-event estimation and a
  bounced ray meeting it), and so on for glossy, transmission and volume scatter; ``visible_camera``
  off hides it from observers' rays. A light ray is therefore tested against non-emitting primitives
  by their SHADOW bit and against emitting ones by their bit of the vertex's kind
  (:func:`primitive_word` sets its light-ray bits so);
* a light's ``cast_shadow`` (``Light.use_shadow``) off: its shadow rays are not traced (delta lights:
  SHADOW bit of :func:`light_word`).

Light rays and bounced rays of a vertex see the same emitters exactly when every occluder's SHADOW
bit equals its bit of the vertex's kind; where they differ (an object with ``visible_shadow`` off that
diffuse rays still meet), the two strategies integrate different functions and the estimate is their
blend by the multiple-importance weights, as in Cycles (whose weights differ from ours: such scenes
agree with Cycles only where light sampling dominates, e.g. a delta light, which only light sampling
reaches).
"""

import enum

import numpy as np


class RayKind(enum.IntFlag):
    """The kinds of ray (bits of a visibility word); ALL: every kind."""

    CAMERA = 1
    DIFFUSE = 2
    GLOSSY = 4
    TRANSMISSION = 8
    VOLUME_SCATTER = 16
    SHADOW = 32
    ALL = 63


#: The kinds of vertex a light ray can leave (the kinds of scattering event).
SCATTERING = RayKind.DIFFUSE | RayKind.GLOSSY | RayKind.TRANSMISSION | RayKind.VOLUME_SCATTER
_LIGHT_SHIFT = 5  # light_ray(DIFFUSE) = 64, ... light_ray(VOLUME_SCATTER) = 512: above SHADOW
#: Every bit a compiled word can hold (the six kinds and the four kinds of light ray).
EVERY = int(RayKind.ALL) | (int(SCATTERING) << _LIGHT_SHIFT)
CAMERA, DIFFUSE, GLOSSY, TRANSMISSION, VOLUME_SCATTER, SHADOW = (int(k) for k in (
    RayKind.CAMERA, RayKind.DIFFUSE, RayKind.GLOSSY, RayKind.TRANSMISSION, RayKind.VOLUME_SCATTER, RayKind.SHADOW))


def bounce_mask(kinds):
    """The masks of rays leaving vertices by scattering of ``kinds`` (ints of :data:`SCATTERING` bits,
    an array): a transmitted ray is a TRANSMISSION ray only, a volume-scatter ray also sees what
    diffuse rays see (Cycles)."""
    kinds = np.asarray(kinds, dtype=np.int64)
    return np.where(kinds & TRANSMISSION, TRANSMISSION, np.where(kinds & VOLUME_SCATTER, kinds | DIFFUSE, kinds))


def light_ray(kinds):
    """The mask of a light ray leaving a vertex of ``kinds`` (an int of :data:`SCATTERING` bits, or an
    array of them)."""
    return (kinds & int(SCATTERING)) << _LIGHT_SHIFT


def visibility_flags(value, name="visibility"):
    """``value`` checked as a :class:`RayKind` combination (an int within ALL)."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= int(value) <= int(RayKind.ALL):
        raise ValueError(f"{name} must be a combination of RayKind flags (0 to {int(RayKind.ALL)}), got {value!r}")
    return RayKind(int(value))


def primitive_word(flags, emits):
    """The compiled word of a primitive of visibility ``flags`` (:class:`RayKind`): its own bits, and
    for light rays of each kind: its SHADOW bit if it does not emit (an occluder), else its bit of that
    kind (the light's own flag)."""
    flags = int(flags)
    seen_by_light_rays = flags & int(SCATTERING) if emits else (int(SCATTERING) if flags & SHADOW else 0)
    return flags | (seen_by_light_rays << _LIGHT_SHIFT)


def light_word(flags):
    """The compiled word of a light that is not a primitive (a point light or a sun): its own bits (for
    delta lights SHADOW means it casts shadows) and its bit of each kind for light rays of that kind."""
    flags = int(flags)
    return flags | ((flags & int(SCATTERING)) << _LIGHT_SHIFT)
