"""Linear RGB -> reflectance spectrum per texel, through a precomputed table (no fit at render time).

:func:`~etendue.engine.spectral.colour.rgb_to_spectrum` (the Jakob & Hanika sigmoid fit the untextured
materials use) makes a colour c of largest channel m the spectrum m s(c / m), s fitted to the
normalised colour c / m, which lies on one of the three faces of the RGB unit cube where a channel is 1.
The table holds s on a grid of N x N nodes of each face (N = :data:`FACE_NODES`; the face of the
largest channel, the first on ties, and the other two channels in order): a texel's colour, clipped to
[0, 1], gets m times the bilinear interpolation of the four nodes around c / m (Jakob & Hanika tabulate
their sigmoid coefficients the same way, by largest channel, 3 x 64^2 nodes x 64 brightness steps).

Why interpolating spectra is enough: the RGB of a spectrum is linear in it, so the interpolated
spectrum's RGB is m times the bilinear interpolation of the nodes' colours, which is c itself to the
accuracy of the node fits (0.4 % of max(rgb), :mod:`~etendue.engine.spectral.colour`): the colour is
exact whatever N; only the spectral shape between nodes is a blend of the nodes' (smooth, within [0,
1]). A colour whose normalised colour is a node, every grey among them, gets exactly the untextured
material's spectrum (greys: the flat spectrum).

Memory: 3 N^2 bins float64 values, 6.9 kB per bin for N = 17 (277 kB for 40 bins), whatever the images'
size. The 3 N^2 = 867 fits are made once per process (7 s on the shared 2-core test machine), their bin
averages once per band (1.3 s for 20 bins): the first textured scene of a process pays them.
"""

from functools import lru_cache

import numpy as np

from ..jit import per_ray, ray_loop
from ..spectral.colour import rgb_to_spectrum
from ..spectral.spectrum import Binning

FACE_NODES = 17
"""Nodes per axis of each face's grid (spacing 1/16)."""


def _face_colour(face, a, b):
    """The colour of channel ``face`` 1 and the other two channels, in order, ``a`` and ``b``."""
    rgb = [a, b]
    rgb.insert(face, 1.0)
    return tuple(rgb)


@lru_cache(maxsize=1)
def _node_spectra():
    """rgb_to_spectrum of every node, in (face, a, b) index order (fitted once per process)."""
    axis = np.linspace(0.0, 1.0, FACE_NODES)
    return tuple(rgb_to_spectrum(_face_colour(face, a, b)) for face in range(3) for a in axis for b in axis)


@lru_cache(maxsize=8)
def _table(band, flat):
    values = np.array([Binning(band, flat)(s) for s in _node_spectra()])
    table = np.ascontiguousarray(values.reshape(3, FACE_NODES, FACE_NODES, -1))
    table.flags.writeable = False
    return table


def reflectance_table(binning):
    """The table (3, N, N, bins) of the unit-peak node spectra's bin averages for a
    :class:`~etendue.engine.spectral.spectrum.Binning`
    (read-only; shared by every scene compiled for the same band)."""
    return _table(binning.band, binning.flat)


@per_ray
def _cell(value, last):
    """(lower node index, fraction) of a normalised channel ``value`` in [0, 1] on nodes 0 .. ``last``."""
    x = value * last
    i = min(int(x), last - 1)
    return i, x - i


@per_ray
def colour_cell(table, r, g, b, limit):
    """Where linear RGB (r, g, b), each channel clipped to [0, ``limit``] (1 for a reflectance, inf for an
    emission colour), lies in ``table``: (m = the largest channel, face, i, fraction, j, fraction)."""
    r, g, b = min(max(r, 0.0), limit), min(max(g, 0.0), limit), min(max(b, 0.0), limit)
    m = max(r, g, b)
    if m == 0.0:
        return 0.0, 0, 0, 0.0, 0, 0.0
    if r == m:
        face, a, c = 0, g / m, b / m
    elif g == m:
        face, a, c = 1, r / m, b / m
    else:
        face, a, c = 2, r / m, g / m
    last = table.shape[1] - 1
    i, ta = _cell(a, last)
    j, tc = _cell(c, last)
    return m, face, i, ta, j, tc


@per_ray
def cell_value(table, m, face, i, ta, j, tc, q):
    """Bin ``q`` of the spectrum at a :func:`colour_cell`: m times the bilinear blend of the face's nodes."""
    if m == 0.0:
        return 0.0
    low = (1.0 - tc) * table[face, i, j, q] + tc * table[face, i, j + 1, q]
    high = (1.0 - tc) * table[face, i + 1, j, q] + tc * table[face, i + 1, j + 1, q]
    return m * ((1.0 - ta) * low + ta * high)


@ray_loop
def _spectra(table, rgb, limit, out):
    for i in range(rgb.shape[1]):
        m, face, a, ta, c, tc = colour_cell(table, rgb[0, i], rgb[1, i], rgb[2, i], limit)
        for q in range(out.shape[0]):
            out[q, i] = cell_value(table, m, face, a, ta, c, tc, q)


def colour_spectra(binning, rgb, limit=1.0):
    """Bin averages (bins, k) of linear RGB colours ``rgb`` (3, k) clipped to [0, ``limit``], as a textured
    hit gets them: reflectances (``limit`` 1) or emission colours (``limit`` inf)."""
    table = reflectance_table(binning)
    rgb = np.ascontiguousarray(rgb, dtype=np.float64).reshape(3, -1)
    out = np.empty((table.shape[3], rgb.shape[1]))
    _spectra(table, rgb, float(limit), out)
    return out
