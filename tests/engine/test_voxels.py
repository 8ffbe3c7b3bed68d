"""Voxel-grid emission: exact attenuated line integrals through piecewise-constant grids.

The oracle is independent of the DDA: it collects every crossing of the grid's cell planes along the
ray (all x, y and z planes, sorted), evaluates the grid at each piece's midpoint and sums the closed
forms g (exp(-sigma s0) - exp(-sigma s1)) / sigma.
"""

import numpy as np
import pytest

from etendue import engine as et
from etendue.engine.media.medium import Medium
from etendue.engine.media.voxels import VoxelGrid


def _oracle(grid, o, d, length, sigma):
    ts = [0.0, length]
    for axis in range(3):
        if d[axis] != 0:
            planes = grid.lower[axis] + np.arange(grid.shape[axis] + 1) * grid.cell[axis]
            ts.extend((planes - o[axis]) / d[axis])
    ts = np.unique(np.clip(ts, 0.0, length))
    total = 0.0
    for s0, s1 in zip(ts[:-1], ts[1:]):
        mid = o + 0.5 * (s0 + s1) * d
        cell = np.floor((mid - grid.lower) / grid.cell).astype(int)
        if np.all((cell >= 0) & (cell < grid.shape)):
            g = grid.values[tuple(cell)]
            total += g * ((s1 - s0) if sigma == 0 else (np.exp(-sigma * s0) - np.exp(-sigma * s1)) / sigma)
    return total


@pytest.mark.parametrize("sigma", [0.0, 0.7, 40.0])
def test_attenuated_integrals_match_the_plane_crossing_oracle(sigma):
    """Random rays (starting inside, outside, parallel to axes) through a random 5 x 4 x 3 grid: the DDA
    integral equals the oracle to 1e-12 relative (plus 1e-15 absolute)."""
    rng = np.random.default_rng(7)
    grid = VoxelGrid(rng.random((5, 4, 3)), (-1.0, -0.5, 0.0), (1.5, 1.0, 0.9))
    k = 300
    o = rng.uniform(-2.0, 2.5, (3, k))
    o[:, :60] = rng.uniform(grid.lower, grid.upper, (60, 3)).T  # starting inside the grid
    target = rng.uniform(grid.lower, grid.upper, (k, 3)).T
    d = target - o
    d[:, 60:80] = [[1.0], [0.0], [0.0]]  # axis-parallel rays
    d[:, 80:100] = [[0.0], [0.0], [-1.0]]
    d /= np.linalg.norm(d, axis=0)
    length = rng.uniform(0.0, 6.0, k)
    value = grid.attenuated_integrals(o, d, length, np.full((1, k), sigma))[0]
    expected = np.array([_oracle(grid, o[:, i], d[:, i], length[i], sigma) for i in range(k)])
    assert np.count_nonzero(expected) > 100
    np.testing.assert_allclose(value, expected, rtol=1e-12, atol=1e-15)


def test_layered_emitting_slab():
    """A slab of 4 emitting layers (g_i, thickness l_i = 0.05 m, absorption sigma) seen along its normal
    from above reads L = eps sum_i g_i exp(-sigma z_i) (1 - exp(-sigma l_i)) / sigma, z_i the depth of
    layer i's top. The voxel box is the slab's interior (index-matched boundary); every sample is exact
    (closed-form per cell), so the reading matches to 1e-6 (the 1e-4 rad fibre's path-length spread)."""
    g = np.array([1.0, 3.0, 0.5, 2.0])  # from the top layer down
    eps, sigma, l = 2.0, 4.0, 0.05
    values = g[::-1].reshape(1, 1, 4)  # z index 0 is the bottom layer
    grid = VoxelGrid(values, (-20.0, -20.0, -4 * l), (20.0, 20.0, 0.0))
    scene = et.Scene()
    scene.add(et.TriangleMesh.box((40.0, 40.0, 4 * l)),
              et.Material(interior=Medium(absorption=sigma, emission=eps, emission_grid=grid)),
              et.translate(0.0, 0.0, -2 * l))
    fibre = et.Fibre(1e-5, 1e-4, transform=et.translate(0.0, 0.0, 1.0))
    band = et.Band(500.0, 600.0, 1)
    reading = et.observe(scene, fibre, 500, band=band)
    depths = l * np.arange(4)
    expected = eps * np.sum(g * np.exp(-sigma * depths) * -np.expm1(-sigma * l) / sigma)
    assert reading.radiance_W_m2_sr / 100.0 == pytest.approx(expected, rel=1e-6)
    assert "volume emission" in reading.effects


def test_invalid_grids_are_refused():
    with pytest.raises(ValueError, match="3-D"):
        VoxelGrid(np.ones((2, 2)), (0, 0, 0), (1, 1, 1))
    with pytest.raises(ValueError, match=">= 0"):
        VoxelGrid(-np.ones((2, 2, 2)), (0, 0, 0), (1, 1, 1))
    with pytest.raises(ValueError, match="lower < upper"):
        VoxelGrid(np.ones((2, 2, 2)), (0, 0, 0), (1, 0, 1))
    with pytest.raises(ValueError, match="VoxelGrid"):
        Medium(emission_grid=np.ones((2, 2, 2)))
