"""The light interface, and the light-sampling candidates a light becomes in a scene compiled for one band.

A :class:`Light` (point and spot lights, distant lights, the targets of emitting primitives) states
its spectra and binds, for one band, to one candidate row of the
:class:`~etendue.engine.lights.sampler.LightSampler`: a cone (aimed at through a bounding sphere, or
fixed at infinity), a planar target or a delta. A new kind of light that fits one of these candidates
is one new :class:`Light` subclass.

Each record holds one row per emitter (the first axis of every array), in SI units per nm, with the
observer's emission weight W(lambda) already folded into every bin value:

* :class:`BoundingSpheres` — emitting primitives sampled by the projection method (the cone that
  subtends each one's world bounding sphere);
* :class:`DistantCones` — distant lights of finite angular size (suns): fixed cones at infinity;
* :class:`PointDeltas` — point and spot lights (delta positions);
* :class:`DistantDeltas` — distant lights of zero angular size (delta directions).

Flat emitters are the fifth kind, :class:`~etendue.engine.lights.planar.PlanarTarget` (sampled by area).
``scale`` is each row's selection weight factor: its largest bin value.
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass, field, fields

import numpy as np


class Light(ABC):
    """An emitter that light sampling aims at."""

    @abstractmethod
    def spectra(self):
        """Every spectral function of the light (a scene whose functions are all constant is flat)."""

    @abstractmethod
    def bind(self, emission_bins):
        """The light's candidate for one band: a one-row :class:`BoundingSpheres`, :class:`DistantCones`,
        :class:`PointDeltas` or :class:`DistantDeltas` record, or a
        :class:`~etendue.engine.lights.planar.PlanarTarget`.

        ``emission_bins`` maps an emitted spectral function to the values (bins,) rays carry: bin
        averages over the band with the observer's emission weight included.
        """


def _column(tail):
    """A per-emitter field whose rows have shape ``tail`` ("bins": the number of spectral bins), or a
    tuple of objects when ``tail`` is None."""
    return field(metadata={"tail": tail})


class _Rows:
    """A record of per-emitter rows; :meth:`stack` joins records (each emitter binds to one row)."""

    @classmethod
    def stack(cls, records, bins):
        """One record with the rows of ``records`` in order (none: zero rows of ``bins`` values)."""
        values = []
        for f in fields(cls):
            parts = [getattr(r, f.name) for r in records]
            tail = f.metadata["tail"]
            if tail is None:
                values.append(tuple(x for part in parts for x in part))
            else:
                shape = (0,) + tuple(bins if d == "bins" else d for d in tail)
                values.append(np.concatenate(parts) if parts else np.zeros(shape))
        return cls(*values)

    def __len__(self):
        return len(getattr(self, fields(self)[0].name))


@dataclass(frozen=True)
class BoundingSpheres(_Rows):
    """Emitting primitives aimed at through their world bounding spheres (K rows).

    ``centres`` (K, 3) m, ``radii`` (K,) m, ``scale`` (K,) the largest bin radiance (W/m^2/sr/nm).
    """

    centres: np.ndarray = _column((3,))
    radii: np.ndarray = _column(())
    scale: np.ndarray = _column(())


@dataclass(frozen=True)
class DistantCones(_Rows):
    """Distant lights of finite size (S rows): uniform disks of radiance at infinity.

    ``axes`` (S, 3) unit directions towards the light, ``sin2_half`` (S,) sin^2(a/2) of the angular
    radius a, ``radiance`` (S, bins) W/m^2/sr/nm inside the cone.
    """

    axes: np.ndarray = _column((3,))
    sin2_half: np.ndarray = _column(())
    radiance: np.ndarray = _column(("bins",))

    @property
    def scale(self):
        return self.radiance.max(axis=1)


@dataclass(frozen=True)
class PointDeltas(_Rows):
    """Point and spot lights (D rows).

    ``positions`` (D, 3) m, ``axes`` (D, 3) unit spot axes (the light's world -Z), ``spots`` (D,)
    :class:`~etendue.engine.lights.point.SpotProfile` or None, ``intensity`` (D, bins) W/sr/nm.
    """

    positions: np.ndarray = _column((3,))
    axes: np.ndarray = _column((3,))
    spots: tuple = _column(None)
    intensity: np.ndarray = _column(("bins",))

    @property
    def scale(self):
        return self.intensity.max(axis=1)


@dataclass(frozen=True)
class DistantDeltas(_Rows):
    """Distant lights of zero size (E rows): ``axes`` (E, 3) unit directions towards the light,
    ``irradiance`` (E, bins) W/m^2/nm on a surface facing it."""

    axes: np.ndarray = _column((3,))
    irradiance: np.ndarray = _column(("bins",))

    @property
    def scale(self):
        return self.irradiance.max(axis=1)
