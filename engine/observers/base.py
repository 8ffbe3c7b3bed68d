"""The observer interface: the ray batches an observer starts (:class:`RayBatch`), its pixels, étendue and
area per pixel, and the checks every observer's settings pass.

Units: metres, steradians; a batch's weights W make (1/N) sum W_j L_j the estimate of power (W per nm
of spectral radiance, W = A cos / p in m^2 sr) or of radiance itself (W = 1, observers without area).
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from .. import arguments
from ..geometry.transform import Transform


def pixel_counts(pixels):
    try:
        nx, ny = pixels
    except (TypeError, ValueError):
        raise ValueError(f"pixels must be a pair of integers (nx, ny), got {pixels!r}") from None
    nx, ny = arguments.integer("pixels (nx)", nx), arguments.integer("pixels (ny)", ny)
    if nx < 1 or ny < 1:
        raise ValueError(f"pixels must be >= 1 in each direction, got {pixels!r}")
    return nx, ny


def rigid_frame(transform):
    """The rotation + translation part of ``transform`` (observer sizes are given explicitly)."""
    transform = transform if transform is not None else Transform()
    if not isinstance(transform, Transform):
        raise ValueError("transform must be a Transform")
    u, _, vt = np.linalg.svd(transform.linear)
    rotation = u @ vt
    if np.linalg.det(rotation) < 0:
        raise ValueError("observer transform must not mirror the frame")
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = rotation, transform.offset
    return Transform(m)


@dataclass(frozen=True)
class RayBatch:
    """The rays of k samples, structure-of-arrays.

    ``origins`` (3, k) world points (m); ``directions`` (3, k) unit world directions; ``weights`` (k,)
    the estimator weights W_j: A cos(theta_j) / p(w_j) in m^2 sr for apertures (power), 1 for observers
    without area (radiance); ``area_points`` (3, k) the sampled aperture points (m), where delta lights'
    irradiance is added, or None for observers without area.
    """

    origins: np.ndarray
    directions: np.ndarray
    weights: np.ndarray
    area_points: np.ndarray | None


class Observer(ABC):
    """Base: ``pixels`` is (nx, ny); ``etendue`` per pixel (m^2 sr); ``area`` per pixel (m^2).

    ``targets``: the names of the emitting primitives targeted sampling aims at (None: every
    light-sampling target of the scene; observers that do not target keep None).
    """

    kind = "observer"
    area = 0.0
    etendue = 0.0
    acceptance = np.pi / 2
    pixels = (1, 1)
    sampling_name = ""
    imaging = False
    targets = None

    @property
    @abstractmethod
    def dimensions(self):
        """Uniforms per sample :meth:`generate` uses (0: it does not sample)."""

    @abstractmethod
    def generate(self, rng, pixel, lights, uniforms=None):
        """The :class:`RayBatch` of one sample per entry of ``pixel`` (k,) (pixel indices, row-major).

        ``rng`` the task's random stream (:class:`~etendue.engine.sampling.random.Stream`; anything with
        numpy's ``random(shape)`` serves), ``lights`` the :class:`~etendue.engine.lights.sampler.LightSampler`
        targeted sampling uses, ``uniforms`` ((dimensions, k), e.g. randomised quasi-random points)
        replace draws from ``rng``.
        """

    @property
    def n_pixels(self):
        return self.pixels[0] * self.pixels[1]

    @property
    def has_power(self):
        return self.etendue > 0
