"""The task streams' generator, Philox-4x32-10: Random123's known-answer vectors, uniform doubles, and
streams that differ with the seed and the task."""

import numpy as np
import pytest
from scipy import stats

from etendue.engine.sampling import random


@pytest.mark.parametrize("counter, key, expected", [
    ((0, 0, 0, 0), (0, 0), (0x6627E8D5, 0xE169C58D, 0xBC57AC4C, 0x9B00DBD8)),
    ((0xFFFFFFFF,) * 4, (0xFFFFFFFF,) * 2, (0x408F276D, 0x41C83B0E, 0xA20BC7C6, 0x6D5451FD)),
    ((0x243F6A88, 0x85A308D3, 0x13198A2E, 0x03707344), (0xA4093822, 0x299F31D0),
     (0xD16CFE09, 0x94FDCCEB, 0x5001E420, 0x24126EA1)),
])
def test_philox4x32_matches_random123_known_answers(counter, key, expected):
    """The known-answer vectors of Random123's kat_vectors file for philox4x32 with 10 rounds."""
    got = random.philox4x32(*(np.uint64(c) for c in counter), *(np.uint64(k) for k in key))
    assert [int(x) for x in got] == list(expected)


def test_uniform_doubles_and_pairs():
    """2^20 draws lie in [0, 1) and are uniform (chi-square over 1000 cells, p > 1e-3); consecutive pairs
    are uniform over 32 x 32 cells (p > 1e-3): no correlation within a block or between blocks."""
    u = random.stream(7, 3).random(2**20)
    assert u.min() >= 0.0 and u.max() < 1.0
    counts = np.bincount((u * 1000).astype(int), minlength=1000)
    assert stats.chisquare(counts).pvalue > 1e-3
    for pairs in (u.reshape(-1, 2), u[1:-1].reshape(-1, 2)):
        cells = np.bincount((pairs[:, 0] * 32).astype(int) * 32 + (pairs[:, 1] * 32).astype(int), minlength=1024)
        assert stats.chisquare(cells).pvalue > 1e-3


def test_streams_differ_with_seed_and_task_and_continue_block_by_block():
    """(seed, task) keys give uncorrelated streams (|r| < 5 / sqrt(n)); the same key gives the same numbers;
    draws of even counts continue one stream exactly, an odd count leaves the rest of its last block."""
    n = 2**16
    base = random.stream(1, 2).random(n)
    for other in (random.stream(2, 2), random.stream(1, 3), random.stream(1, 2**40 + 2), random.stream(2**40 + 1, 2)):
        r = np.corrcoef(base, other.random(n))[0, 1]
        assert abs(r) < 5 / np.sqrt(n)
    assert np.array_equal(base, random.stream(1, 2).random(n))
    s = random.stream(1, 2)
    assert np.array_equal(np.concatenate([s.random(6), s.random((2, 5)).ravel()]), base[:16])
    s = random.stream(1, 2)
    assert np.array_equal(np.concatenate([s.random(3), s.random(4)]), np.concatenate([base[:3], base[4:8]]))
    assert isinstance(s.random(), float)


@pytest.mark.parametrize("seed, task", [(-1, 0), (0, 2**64), (1.5, 0), (True, 0)])
def test_stream_keys_must_be_64_bit_integers(seed, task):
    with pytest.raises(ValueError, match="must be an integer in"):
        random.stream(seed, task)
