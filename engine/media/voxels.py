"""Voxel grids: piecewise-constant fields on an axis-aligned box, integrated exactly along rays.

A :class:`VoxelGrid` holds values g >= 0 on nx x ny x nz equal cells filling the world box
[lower, upper] (m); g = 0 outside. Along a ray the attenuated line integral

    I = int_0^t exp(-sigma s) g(o + s d) ds

is a sum over the cells the ray crosses (3-D DDA, Amanatides & Woo 1987) of
g_v exp(-sigma s_0) (1 - exp(-sigma (s_1 - s_0))) / sigma (g_v (s_1 - s_0) where sigma = 0), with no
sampling error: a medium's voxel emission adds no variance.
"""

import numpy as np


def _attenuated_length(sigma, length):
    """int_0^length exp(-sigma s) ds, cancellation-free, (length where sigma = 0)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        value = -np.expm1(-sigma * length) / sigma
    return np.where(sigma > 0, value, length)


class VoxelGrid:
    """``values`` (nx, ny, nz) >= 0 on the box from ``lower`` to ``upper`` (3-vectors, m, world)."""

    def __init__(self, values, lower, upper):
        values = np.array(values, dtype=np.float64)
        lower, upper = np.array(lower, dtype=np.float64), np.array(upper, dtype=np.float64)
        if values.ndim != 3 or min(values.shape) < 1:
            raise ValueError(f"voxel values must be a 3-D array with at least one cell per axis, got {values.shape}")
        if not np.all(np.isfinite(values)) or np.any(values < 0):
            raise ValueError("voxel values must be finite and >= 0")
        if lower.shape != (3,) or upper.shape != (3,) or not np.all(np.isfinite(lower) & np.isfinite(upper)) \
                or np.any(upper <= lower):
            raise ValueError(f"the voxel box needs finite corners with lower < upper, got {lower} and {upper}")
        self.values, self.lower, self.upper = values, lower, upper
        self.shape = np.array(values.shape)
        self.cell = (upper - lower) / self.shape

    @property
    def max_value(self):
        return float(self.values.max())

    def attenuated_integrals(self, origins, directions, length, sigma):
        """I (bins, k) for rays (3, k) over [0, length] (k,), attenuation coefficients sigma (bins, k)."""
        total = np.zeros(sigma.shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            inverse = 1.0 / directions
            t0 = (self.lower[:, None] - origins) * inverse
            t1 = (self.upper[:, None] - origins) * inverse
        # Rays parallel to a slab: inside it for every t (nan from 0 * inf) or never.
        inside = (origins >= self.lower[:, None]) & (origins <= self.upper[:, None])
        near = np.where(np.isnan(t0) | np.isnan(t1), np.where(inside, -np.inf, np.inf), np.minimum(t0, t1))
        far = np.where(np.isnan(t0) | np.isnan(t1), np.where(inside, np.inf, -np.inf), np.maximum(t0, t1))
        start = np.maximum(near.max(axis=0), 0.0)
        stop = np.minimum(far.min(axis=0), length)
        active = start < stop
        rows = np.flatnonzero(active)
        if not rows.size:
            return total
        o, d, t = origins[:, rows], directions[:, rows], start[rows]
        stop, s = stop[rows], sigma[:, rows]
        inv = inverse[:, rows]
        point = o + t * d
        index = np.clip(np.floor((point - self.lower[:, None]) / self.cell[:, None]).astype(np.int64), 0,
                        self.shape[:, None] - 1)
        step = np.where(d > 0, 1, -1)
        boundary = self.lower[:, None] + (index + (step > 0)) * self.cell[:, None]
        t_next = np.where(d != 0, t + (boundary - point) * inv, np.inf)
        t_delta = np.where(d != 0, self.cell[:, None] * np.abs(inv), np.inf)
        live = np.arange(rows.size)
        for _ in range(int(self.shape.sum()) + 2):
            axis = np.argmin(t_next[:, live], axis=0)
            exit_t = np.minimum(t_next[axis, live], stop[live])
            g = self.values[index[0, live], index[1, live], index[2, live]]
            segment = np.maximum(exit_t - t[live], 0.0)
            sl = s[:, live]
            total[:, rows[live]] += g * np.exp(-sl * t[live]) * _attenuated_length(sl, segment)
            t[live] = exit_t
            index[axis, live] += step[axis, live]
            t_next[axis, live] += t_delta[axis, live]
            within = np.all((index[:, live] >= 0) & (index[:, live] < self.shape[:, None]), axis=0)
            live = live[(exit_t < stop[live]) & within]
            if not live.size:
                break
        return total
