"""Sobol points with random linear matrix scrambling and digital shift (randomized quasi-Monte Carlo).

Pure numpy, so Blender needs no extra wheel. Direction numbers are Joe & Kuo's (2008, "Constructing
Sobol sequences with better two-dimensional projections", the new-joe-kuo-6.21201 set) for the first
16 dimensions, 32-bit. Point i is the XOR of the direction numbers selected by the bits of its Gray
code. A randomisation applies, per dimension, a random lower-triangular binary matrix with unit
diagonal to every direction number (Matousek's linear matrix scramble, which keeps the (t, s)-net
structure) and XORs a random digital shift: each randomised point is uniform on [0, 1)^d, and
independent randomisations give independent estimates whose spread is an honest error bar.
"""

import numpy as np

_BITS = 32
# (degree s, coefficients a, initial m_1..m_s) of dimensions 2..16 (dimension 1 is van der Corput).
_JOE_KUO = (
    (1, 0, (1,)), (2, 1, (1, 3)), (3, 1, (1, 3, 1)), (3, 2, (1, 1, 1)), (4, 1, (1, 1, 3, 3)),
    (4, 4, (1, 3, 5, 13)), (5, 2, (1, 1, 5, 5, 17)), (5, 4, (1, 1, 5, 5, 5)), (5, 7, (1, 1, 7, 11, 19)),
    (5, 11, (1, 1, 5, 1, 1)), (5, 13, (1, 1, 1, 3, 11)), (5, 14, (1, 3, 5, 5, 31)),
    (6, 1, (1, 3, 3, 9, 7, 49)), (6, 13, (1, 1, 1, 15, 21, 21)), (6, 16, (1, 3, 1, 13, 27, 49)),
)
MAX_DIMENSIONS = 1 + len(_JOE_KUO)


def _direction_numbers(dimensions):
    """(dimensions, 32) uint64 direction numbers v_{j,b}, left-aligned in 32 bits."""
    v = np.zeros((dimensions, _BITS), dtype=np.uint64)
    v[0] = [1 << (_BITS - 1 - b) for b in range(_BITS)]
    for j, (s, a, m) in enumerate(_JOE_KUO[: dimensions - 1], start=1):
        row = [m[b] << (_BITS - 1 - b) for b in range(s)] + [0] * (_BITS - s)
        for b in range(s, _BITS):
            x = row[b - s] ^ (row[b - s] >> s)
            for k in range(1, s):
                if (a >> (s - 1 - k)) & 1:
                    x ^= row[b - k]
            row[b] = x
        v[j] = row
    return v


class Sobol:
    """The first ``dimensions`` (<= 16) coordinates of the Sobol sequence, optionally randomised.

    ``rng``: None for the plain sequence (as scipy.stats.qmc.Sobol(scramble=False)), or a numpy
    Generator whose draws fix one randomisation (scramble matrices and digital shift).
    """

    def __init__(self, dimensions, rng=None):
        if not 1 <= int(dimensions) <= MAX_DIMENSIONS:
            raise ValueError(f"dimensions must be in [1, {MAX_DIMENSIONS}], got {dimensions!r}")
        self.dimensions = int(dimensions)
        v = _direction_numbers(self.dimensions)
        self.shift = np.zeros(self.dimensions, dtype=np.uint64)
        if rng is not None:
            v = self._scramble(v, rng)
            self.shift = rng.integers(0, 2**_BITS, self.dimensions, dtype=np.uint64)
        self._v = v

    @staticmethod
    def _scramble(v, rng):
        """Apply a random unit lower-triangular binary matrix per dimension to every direction number."""
        out = np.zeros_like(v)
        for j in range(v.shape[0]):
            # Row r of the matrix acts on output bit r (bit 31 - r of the 32-bit word, counting from
            # the top): it has a 1 on the diagonal and random bits below it (towards the top bits).
            below = np.tril(rng.integers(0, 2, (_BITS, _BITS), dtype=np.uint64), k=-1)
            matrix = below + np.eye(_BITS, dtype=np.uint64)
            bits = (v[j][None, :] >> np.arange(_BITS - 1, -1, -1, dtype=np.uint64)[:, None]) & np.uint64(1)
            scrambled = (matrix @ bits) & np.uint64(1)  # (32 output bits, 32 direction numbers)
            out[j] = (scrambled << np.arange(_BITS - 1, -1, -1, dtype=np.uint64)[:, None]).sum(axis=0)
        return out

    def points(self, start, count):
        """Points ``start`` .. ``start + count - 1`` as a (dimensions, count) float64 array in [0, 1)."""
        index = np.arange(start, start + count, dtype=np.uint64)
        gray = index ^ (index >> np.uint64(1))
        words = np.broadcast_to(self.shift[:, None], (self.dimensions, count)).copy()
        for b in range(_BITS):
            selected = ((gray >> np.uint64(b)) & np.uint64(1)).astype(bool)
            if selected.any():
                words[:, selected] ^= self._v[:, b][:, None]
        return words.astype(np.float64) * 2.0**-_BITS


_GOLDEN, _MIX1, _MIX2 = np.uint64(0x9E3779B97F4A7C15), np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)


def hashed_uniforms(key, index, dimensions):
    """Uniforms (dimensions, k) in [0, 1) that depend only on (``key``, ``index`` (k,), dimension):
    the SplitMix64 finaliser of a Weyl sequence over the three. Used as per-pixel Cranley-Patterson
    rotations of one scrambled sequence, so any tile of pixels gets its shifts without state."""
    with np.errstate(over="ignore"):
        z = (np.full((dimensions, len(index)), np.uint64(key) * _GOLDEN)
             + np.asarray(index, dtype=np.uint64)[None, :] * _MIX1
             + (np.arange(1, dimensions + 1, dtype=np.uint64) * _MIX2)[:, None])
        z ^= z >> np.uint64(30)
        z *= _MIX1
        z ^= z >> np.uint64(27)
        z *= _MIX2
        z ^= z >> np.uint64(31)
    return (z >> np.uint64(11)).astype(np.float64) * 2.0**-53
