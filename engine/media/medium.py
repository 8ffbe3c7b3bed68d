"""Participating media: homogeneous absorption, scattering (Henyey-Greenstein) and emission.

A :class:`Medium` fills the inside of a closed surface (``Material(interior=...)``) or the whole world
(``Scene(medium=...)``). Coefficients are per metre and spectral: absorption sigma_a, scattering
sigma_s (sigma_t = sigma_a + sigma_s), emission epsilon in W/m^3/sr/nm (isotropic), uniform or
epsilon(lambda) g(x) with g a :class:`~etendue.engine.media.voxels.VoxelGrid` (integrated exactly per cell).

Along a ray segment of length t inside a medium the radiance transfer is

    L(0) = int_0^t T(s) [epsilon + sigma_s int p L_i] ds + T(t) L(t),   T(s) = exp(-sigma_t s).

The tracer adds the emission term in closed form, epsilon (1 - exp(-sigma_t t)) / sigma_t (epsilon t
when sigma_t = 0), with no variance. In a medium that does not scatter it multiplies the throughput by
T(t). In a scattering medium it samples a collision distance: one bin c is chosen uniformly and
s ~ sigma_t,c exp(-sigma_t,c s); the pdf is the mean over bins (spectral MIS, Wilkie et al. 2014), so a
collision weighs sigma_s,b T_b(s) / pdf(s) and passing to the surface T_b(t) / P(s > t) per bin.
"""

from dataclasses import dataclass

import numpy as np

from ..spectral.spectrum import as_spectrum
from .fluorescence import Fluorescence
from .voxels import VoxelGrid


class Medium:
    """A homogeneous medium: ``absorption`` and ``scattering`` (1/m), ``g`` in (-1, 1), ``emission``.

    ``emission_grid``: a :class:`~etendue.engine.media.voxels.VoxelGrid` g(x) (world box); the emission is
    then ``emission``(lambda) g(x) (``emission`` defaults to 1: the grid in W/m^3/sr/nm).
    ``fluorescence``: a :class:`~etendue.engine.media.fluorescence.Fluorescence` (its absorption adds to
    ``absorption`` inside its excitation band).
    """

    def __init__(self, absorption=0.0, scattering=0.0, g=0.0, emission=None, emission_grid=None,
                 fluorescence=None):
        if fluorescence is not None and not isinstance(fluorescence, Fluorescence):
            raise ValueError(f"fluorescence must be a Fluorescence, got {fluorescence!r}")
        self.fluorescence = fluorescence
        self.absorption = as_spectrum(absorption, "absorption")
        self.scattering = as_spectrum(scattering, "scattering")
        if emission_grid is not None and not isinstance(emission_grid, VoxelGrid):
            raise ValueError(f"emission_grid must be a VoxelGrid, got {emission_grid!r}")
        self.emission_grid = emission_grid
        if emission is None and emission_grid is not None:
            emission = 1.0
        self.emission = None if emission is None else as_spectrum(emission, "emission")
        g = float(g)
        if not (np.isfinite(g) and -1.0 < g < 1.0):
            raise ValueError(f"the Henyey-Greenstein g must lie in (-1, 1), got {g!r}")
        self.g = g

    def spectra(self):
        own = (self.absorption, self.scattering) + (() if self.emission is None else (self.emission,))
        return own + (() if self.fluorescence is None else self.fluorescence.spectra())


@dataclass
class MediaTables:
    """Compiled media (bins per medium); medium 0 is the clear one (nothing in it).

    ``sigma_a``, ``sigma_s``, ``emission`` (media, bins); ``g`` (media,); ``scatters`` and
    ``present`` (media,) bool: scattering somewhere in the band / anything at all.
    """

    sigma_a: np.ndarray
    sigma_s: np.ndarray
    g: np.ndarray
    emission: np.ndarray
    grids: list

    def __post_init__(self):
        self.sigma_t = self.sigma_a + self.sigma_s
        self.scatters = self.sigma_s.max(axis=1) > 0
        scale = np.array([1.0 if grid is None else grid.max_value for grid in self.grids])
        self.present = (self.sigma_t.max(axis=1) > 0) | (self.emission.max(axis=1) * scale > 0)
        self.gridded = np.array([grid is not None for grid in self.grids])

    @classmethod
    def compile(cls, media, bins_of, emission_bins_of, bins):
        """Tables for ``media`` (list of :class:`Medium`), with the clear medium prepended."""
        rows = [(np.zeros(bins), np.zeros(bins), 0.0, np.zeros(bins))]
        for medium in media:
            sigma_a, sigma_s = np.asarray(bins_of(medium.absorption)), np.asarray(bins_of(medium.scattering))
            if medium.fluorescence is not None:
                sigma_a = sigma_a + np.asarray(bins_of(medium.fluorescence.absorption_in_band))
            emission = np.zeros(bins) if medium.emission is None else np.asarray(emission_bins_of(medium.emission))
            rows.append((sigma_a, sigma_s, medium.g, emission))
        sigma_a, sigma_s, g, emission = (np.array(column, dtype=np.float64) for column in zip(*rows))
        grids = [None] + [medium.emission_grid for medium in media]
        tables = cls(sigma_a.reshape(-1, bins), sigma_s.reshape(-1, bins), g, emission.reshape(-1, bins), grids)
        tables.fluorescent = np.array([False] + [medium.fluorescence is not None for medium in media])
        tables.present |= tables.fluorescent
        return tables

    def emitted(self, medium, t, origins, directions):
        """Emission integral int_0^t T(s) epsilon(o + s d) ds (bins, k) over the rays' segments of
        length ``t`` (k,) from ``origins`` along ``directions`` (3, k)."""
        sigma = self.sigma_t[medium].T
        epsilon = self.emission[medium].T
        with np.errstate(invalid="ignore", divide="ignore"):
            attenuated = -np.expm1(-sigma * t) / sigma
            value = np.where(epsilon > 0, epsilon * np.where(sigma > 0, attenuated, t), 0.0)
        for m in np.unique(medium[self.gridded[medium]]):
            rows = np.flatnonzero(medium == m)
            value[:, rows] = epsilon[:, rows] * self.grids[m].attenuated_integrals(
                origins[:, rows], directions[:, rows], t[rows], sigma[:, rows])
        return value

    def transmittance(self, medium, t):
        """T = exp(-sigma_t t) (bins, k); 1 in the clear medium whatever t (even infinite)."""
        sigma = self.sigma_t[medium].T
        with np.errstate(invalid="ignore"):
            return np.where(sigma > 0, np.exp(-sigma * t), 1.0)

    def sample_distance(self, medium, t_surface, u):
        """Collision sampling in scattering media: (collided (k,) bool, s (k,), weight (bins, k)).

        ``weight`` is sigma_s T(s) / pdf(s) where the ray collides at s < t_surface, else
        T(t_surface) / P(no collision before t_surface).
        """
        sigma = self.sigma_t[medium].T  # (bins, k)
        bins, k = sigma.shape
        channel = np.minimum((u[0] * bins).astype(np.int64), bins - 1)
        chosen = sigma[channel, np.arange(k)]
        with np.errstate(divide="ignore"):
            s = np.where(chosen > 0, -np.log1p(-u[1]) / np.where(chosen > 0, chosen, 1.0), np.inf)
        collided = s < t_surface
        at = np.where(collided, s, t_surface)
        with np.errstate(invalid="ignore"):
            T = np.where(sigma > 0, np.exp(-sigma * at), 1.0)  # clear bins: 1 even over an infinite path
        with np.errstate(invalid="ignore", divide="ignore"):
            pdf = np.mean(sigma * T, axis=0)
            passing = np.mean(T, axis=0)
            weight = np.where(collided, self.sigma_s[medium].T * T / pdf, T / passing)
        return collided, s, np.where(np.isfinite(weight), weight, 0.0)
