"""Fluorescence in media: absorb in an excitation band, re-emit a given spectrum isotropically.

A fluorescent medium absorbs with coefficient sigma_f(lambda') (1/m, part of its absorption) and
re-emits a fraction Phi (the quantum yield) of the absorbed photons with the normalised spectrum S:

    epsilon(x, lambda) = Phi S(lambda) int sigma_f(l') (l' / lambda) E0(x, l') / (4 pi) dl'

(W/m^3/sr/nm; E0 = int L dw the scalar irradiance; l' / lambda converts absorbed to emitted energy
per photon). The excitation band need not overlap the observed one: the excitation field is traced
in a scene compiled for the excitation band (by the scene compiler, next to the observed band's).
Along a segment [0, t] of an observed path in the medium the tracer estimates
int_0^t T(s) epsilon(x(s)) ds with one point s (pdf proportional to exp(-sigma s) for the mean
obs-band attenuation sigma, uniform where it is 0) and one direction w uniform over the sphere,
L(x, w, l') from a path traced at the excitation wavelengths:

    T_b(s) / p(s) * Phi <S W / lambda>_b * sum_e <sigma_f lambda>_e dl_e L_e(x, w),

<.>_b bin averages over the observed bins (W the observer's response weight), <.>_e over the
excitation bins. A path traced in the excitation band does not fluoresce again (no cascades).
"""

from dataclasses import dataclass

import numpy as np

from ..sampling import warps
from ..spectral.spectrum import (
    Band,
    ProductSpectrum,
    SpectralFunction,
    TabulatedSpectrum,
    as_spectrum,
)

_SPHERE = warps.UniformSphere()
_NORMALISATION_RANGE_NM = (1.0, 1.0e5)


class _Reciprocal(SpectralFunction):
    """1 / lambda (1/nm), or lambda (nm) with ``power`` = 1."""

    def __init__(self, power):
        self.power = power

    @property
    def is_constant(self):
        return False

    def _integrals(self, edges_nm):
        lo, hi = edges_nm[:-1], edges_nm[1:]
        return np.log(hi / lo) if self.power == -1 else 0.5 * (hi * hi - lo * lo)

    def scaled(self, factor):
        return ProductSpectrum(self, as_spectrum(factor, "factor"))

    def __call__(self, wavelength_nm):
        return np.asarray(wavelength_nm, dtype=np.float64) ** self.power


class Fluorescence:
    """``absorption`` sigma_f (1/m) over ``excitation_band`` (a :class:`Band`: its bins are traced),
    ``emission`` the re-emitted spectrum's shape (normalised here over all wavelengths),
    ``quantum_yield`` Phi in [0, 1]."""

    def __init__(self, excitation_band, absorption, emission, quantum_yield=1.0):
        if not isinstance(excitation_band, Band):
            raise ValueError("excitation_band must be a Band")
        self.excitation_band = excitation_band
        self.absorption = as_spectrum(absorption, "absorption")
        emission = as_spectrum(emission, "emission")
        total = emission.integral(*_NORMALISATION_RANGE_NM)
        if not (np.isfinite(total) and total > 0):
            raise ValueError("the fluorescence emission spectrum must have a finite, positive integral")
        self.emission = emission.scaled(1.0 / total)
        self.quantum_yield = float(quantum_yield)
        if not 0.0 <= self.quantum_yield <= 1.0:
            raise ValueError(f"quantum_yield must lie in [0, 1], got {quantum_yield!r}")
        # sigma_f absorbs only inside the excitation band (the Band's bins are what is traced there).
        box = TabulatedSpectrum([excitation_band.min_nm, excitation_band.max_nm], [1.0, 1.0], outside="zero")
        self.absorption_in_band = ProductSpectrum(self.absorption, box)

    def spectra(self):
        return (self.absorption_in_band, self.emission)


@dataclass
class CompiledFluorescence:
    """One fluorescent medium for one observation: the excitation scene and the two bin factors."""

    excitation: object  # the CompiledScene of the excitation band (fluorescence off)
    observed: np.ndarray  # (bins,) Phi <S W / lambda>_b
    excited: np.ndarray  # (excitation bins,) <sigma_f lambda>_e dl_e

    @classmethod
    def bind(cls, fluorescence, excitation, bins_of, emission_weight):
        """The factors of ``fluorescence`` observed through ``bins_of`` (the observed band's
        :class:`~etendue.engine.spectral.spectrum.Binning`) with the observer's ``emission_weight``
        (None: 1); ``excitation`` is the scene compiled for the excitation band, without fluorescence
        (the scene compiler builds it: :meth:`~etendue.engine.scene.scene.Scene.compile`)."""
        weight = fluorescence.emission if emission_weight is None else ProductSpectrum(
            fluorescence.emission, emission_weight)
        observed = fluorescence.quantum_yield * np.asarray(bins_of(ProductSpectrum(weight, _Reciprocal(-1))))
        ex_band = fluorescence.excitation_band
        per_bin = ProductSpectrum(fluorescence.absorption_in_band, _Reciprocal(1)).bin_average(ex_band)
        excited = per_bin * ex_band.bin_width_nm
        if excitation.bins == 1:
            excited = np.array([excited.sum()])  # a flat excitation scene carries one value for all bins
        return cls(excitation, observed, excited)


def add_emission(cs, rng, records, L, path, trace, counters):
    """Add the fluorescence estimate of each recorded segment to ``L[:, path]``.

    ``records``: (rows, media, starts (3, k), directions (3, k), lengths (k,), beta (bins, k)) of the
    segments in fluorescent media (a ray may have several), ``beta`` the throughput at each segment's
    start; ``trace(cs_ex,
    origins, directions)`` gives the excitation-band radiance (bins_ex, k).
    """
    rows, media, starts, directions, lengths, beta = records
    for m in np.unique(media):
        sel = np.flatnonzero(media == m)
        fl = cs.fluorescence[m]
        sigma = cs.media.sigma_t[m][:, None]  # (bins, 1) obs-band attenuation
        mean = float(sigma.mean())
        t = lengths[sel]
        u = rng.random((3, sel.size))
        if mean > 0:
            span = -np.expm1(-mean * t)
            s = -np.log1p(-u[0] * span) / mean
            pdf = mean * np.exp(-mean * s) / span
        else:
            s, pdf = u[0] * t, 1.0 / t
        counters["fluorescence_paths"] += sel.size
        points = starts[:, sel] + s * directions[:, sel]
        excitation = trace(fl.excitation, points, _SPHERE.sample(u[1:]))
        source = (fl.excited[:, None] * excitation).sum(axis=0)
        value = beta[:, sel] * np.exp(-sigma * s) / pdf * fl.observed[:, None] * source
        np.add.at(L, (slice(None), path[rows[sel]]), value)  # a ray can cross one medium twice
