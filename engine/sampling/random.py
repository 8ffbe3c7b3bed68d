"""Counter-based random streams.

Every batch of work (a *task*) draws its random numbers from its own stream of Philox-4x32-10 (Salmon,
Moraes, Dror & Shaw 2011, the Random123 counter-based generator): block j of task t under seed s is
Philox applied to the 128-bit counter (j, t) with the 64-bit key s, four 32-bit words, which make two
uniform doubles of 53 bits each. A task's numbers therefore depend only on the seed, the task's index
and how many it has drawn, never on which thread or machine ran it or in which order tasks finished,
so a fixed-sample observation is bit-identical however the tasks are scheduled, and it can be split
across processes or machines. The blocks are computed by a compiled loop that the compiler vectorises
(32-bit products in 64-bit lanes): 3.5 ns a double here, against 11 for numpy's Philox-4x64.
"""

import numpy as np

from ..jit import per_ray, ray_loop

_UINT64_MAX = 2**64 - 1
_LOW = np.uint64(0xFFFFFFFF)
_32 = np.uint64(32)
# Philox-4x32's multipliers and Weyl key increments (Random123's PHILOX_M4x32_0/1, PHILOX_W32_0/1).
_M0, _M1 = np.uint64(0xD2511F53), np.uint64(0xCD9E8D57)
_W0, _W1 = np.uint64(0x9E3779B9), np.uint64(0xBB67AE85)
_ROUNDS = 10
_HIGH_BITS, _LOW_BITS = np.uint64(5), np.uint64(6)  # 27 + 26 = 53 bits of a double
_UNIT = 2.0**-53


@per_ray
def philox4x32(c0, c1, c2, c3, k0, k1):
    """Philox-4x32-10 of the counter (c0, c1, c2, c3) under the key (k0, k1): 32-bit words held in uint64."""
    for _ in range(_ROUNDS):
        p0, p1 = _M0 * c0, _M1 * c2
        c0, c1, c2, c3 = (p1 >> _32) ^ c1 ^ k0, p1 & _LOW, (p0 >> _32) ^ c3 ^ k1, p0 & _LOW
        k0, k1 = (k0 + _W0) & _LOW, (k1 + _W1) & _LOW
    return c0, c1, c2, c3


@per_ray
def _unit(high, low):
    """A double uniform on [0, 1) from the top 27 bits of ``high`` and 26 of ``low``."""
    return np.float64((high >> _HIGH_BITS) * np.uint64(1 << 26) + (low >> _LOW_BITS)) * _UNIT


@ray_loop
def _fill(k0, k1, t0, t1, first, out):
    """Doubles ``out`` (n,) from blocks ``first``, ``first + 1``, ... of the stream of task (t0, t1) under key
    (k0, k1) (32-bit halves, low first): block j gives out[2 j'], out[2 j' + 1], j' = j - first."""
    n = out.shape[0]
    for j in range(n // 2):
        block = first + np.uint64(j)
        x0, x1, x2, x3 = philox4x32(block & _LOW, block >> _32, t0, t1, k0, k1)
        out[2 * j], out[2 * j + 1] = _unit(x0, x1), _unit(x2, x3)
    if n % 2:
        block = first + np.uint64(n // 2)
        x0, x1, _, _ = philox4x32(block & _LOW, block >> _32, t0, t1, k0, k1)
        out[n - 1] = _unit(x0, x1)


class Stream:
    """The random stream of one task: :meth:`random` draws uniform doubles in [0, 1) block by block (an odd
    count leaves the rest of its last block unused); :meth:`integers` (numpy's, for the quasi-random
    scrambles) comes from numpy's Philox-4x64 keyed by the same (seed, task), a stream of its own."""

    def __init__(self, seed, task_index):
        self.seed, self.task_index = int(seed), int(task_index)
        self._key = (np.uint64(self.seed & 0xFFFFFFFF), np.uint64(self.seed >> 32))
        self._task = (np.uint64(self.task_index & 0xFFFFFFFF), np.uint64(self.task_index >> 32))
        self._block = 0
        self._numpy = None

    def random(self, shape=None):
        """Uniform doubles in [0, 1) of ``shape`` (None: one float)."""
        out = np.empty(() if shape is None else shape)
        flat = out.reshape(-1)
        _fill(*self._key, *self._task, np.uint64(self._block), flat)
        self._block += (flat.size + 1) // 2
        return float(out) if shape is None else out

    def integers(self, *args, **kwargs):
        """numpy's ``Generator.integers``, from Philox-4x64 keyed by (seed, task)."""
        if self._numpy is None:
            key = np.array([self.seed, self.task_index], dtype=np.uint64)
            self._numpy = np.random.Generator(np.random.Philox(key=key))
        return self._numpy.integers(*args, **kwargs)


def stream(seed, task_index):
    """The random :class:`Stream` of task ``task_index`` of an observation with seed ``seed``.

    Both keys must be integers in [0, 2**64). Uniform draws come from :meth:`Stream.random` and lie in
    [0, 1).
    """
    for name, value in (("seed", seed), ("task_index", task_index)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value <= _UINT64_MAX:
            raise ValueError(f"{name} must be an integer in [0, 2**64), got {value!r}")
    return Stream(seed, task_index)
