"""A surface light passes straight through (a null interface: no refraction, no loss).

One delta lobe: wi = -wo with weight t (the dimensionless bin-averaged transmittance), choice
probability 1; the surface bounds no medium.
"""

from ..spectral.spectrum import as_spectrum
from .base import BSDF, BoundModel, Lobe
from .parameters import albedo


class Transparent(BSDF):
    """Light passes straight through, scaled by ``transmittance`` (Blender's Transparent BSDF)."""

    def __init__(self, transmittance=1.0):
        self.transmittance = as_spectrum(transmittance, "transmittance")

    def spectra(self):
        return (self.transmittance,)

    def bind(self, binning):
        return _TransparentModel(albedo(binning, self.transmittance, "transmittance"))


class _TransparentModel(BoundModel):
    lobes = (Lobe.TRANSMISSION | Lobe.SPECULAR,)

    def __init__(self, T):
        super().__init__(T.shape[0])
        self.T = T

    def sample(self, wo, u):
        return self.delta_sample(-wo, self.T)
