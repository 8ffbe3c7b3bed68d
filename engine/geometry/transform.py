"""Affine transforms between an object's local frame and the world frame (float64, metres).

A :class:`Transform` maps local coordinates to world coordinates. Points take the full 4x4 matrix,
directions only its linear part and normals the inverse transpose of the linear part. Directions are not
renormalised by :meth:`Transform.vector`, so a ray parameter ``t`` means the same point in both frames.
Batches of vectors are structure-of-arrays, shape (3, m); a single vector may be given as (3,).
"""

import numpy as np


def _apply(matrix, v):
    """``matrix`` (3, 3) @ ``v`` (3, m) or (3,), by numpy's own loops: a BLAS matrix product would wake
    OpenBLAS's thread pool, whose threads then spin on the cores the session's workers render on."""
    return np.einsum("ij,j...->i...", matrix, v)


_CHECK_BLOCK = 4096  # matrices checked at a time: the checks' temporaries stay under ~1 MB for any stack


def affine_matrices(matrices, name="transform matrix"):
    """``matrices`` (..., 4, 4) as float64, checked: finite, affine (last row 0, 0, 0, 1) and not singular
    (|det M| above 1e-300 and above 1e-12 max|M_ij|^3: no zero scale collapses the object). A stack's
    error names its first bad one, ``name[k]`` (checked block by block of ``_CHECK_BLOCK``)."""
    m = np.asarray(matrices, dtype=np.float64)
    if m.ndim not in (2, 3) or m.shape[-2:] != (4, 4):
        raise ValueError(f"{name} must be a finite 4x4 array (or a stack of them), got shape {m.shape}")
    stack = m.reshape(-1, 4, 4)
    for start in range(0, len(stack), _CHECK_BLOCK):
        fault = _first_fault(stack[start:start + _CHECK_BLOCK])
        if fault is not None:
            what, k = fault
            raise ValueError(f"{name}{'' if m.ndim == 2 else f'[{start + k}]'} {what}")
    return m


def _first_fault(m):
    """(what is wrong, index) of the first of matrices ``m`` (k, 4, 4) that :func:`affine_matrices` refuses,
    by kind of fault in the order checked; None if all pass."""
    linear = m[:, :3, :3]
    with np.errstate(invalid="ignore", over="ignore"):
        det = np.linalg.det(linear) if np.all(np.isfinite(linear)) else np.full(len(m), np.nan)
        faults = (("must be a finite 4x4 array", ~np.all(np.isfinite(m), axis=(-2, -1))),
                  ("must be affine (last row 0, 0, 0, 1)",
                   ~np.all(np.abs(m[:, 3, :] - (0.0, 0.0, 0.0, 1.0)) <= 1e-12, axis=-1)),
                  ("is singular (a zero scale collapses the object)",
                   ~(np.isfinite(det) & (np.abs(det) > 1e-300)
                     & ~(np.abs(det) < 1e-12 * np.abs(linear).max(axis=(-2, -1)) ** 3))))
    for what, bad in faults:
        if np.any(bad):
            return what, int(np.argmax(bad))
    return None


_IDENTITY = np.eye(4)
_IDENTITY.flags.writeable = False


class Transform:
    """Local -> world affine map ``x_world = M @ x_local + b`` held as one read-only 4x4 float64 matrix.

    A placement costs that matrix and nothing more: the linear part ``M`` and offset ``b`` are views of
    it, and the inverse (for world -> local maps and normals) and the largest stretch are derived on
    first use and kept. Scene-wide tables over many placements (the
    :class:`~etendue.engine.geometry.accelerator.Accelerator`'s) derive them stacked instead, so ten
    thousand instances hold ten thousand matrices, not ten thousand inverses.
    """

    __slots__ = ("matrix", "is_identity", "_inverse_linear", "_max_scale")

    def __init__(self, matrix=None):
        if matrix is None:  # the identity: one shared read-only matrix, known to be valid
            self.matrix, self.is_identity, self._inverse_linear, self._max_scale = _IDENTITY, True, None, None
            return
        m = np.array(matrix, dtype=np.float64)
        if m.shape != (4, 4):
            raise ValueError("transform matrix must be a finite 4x4 array")
        self.__setstate__((affine_matrices(m),))

    def __getstate__(self):
        return (self.matrix,)  # pickles (to cluster workers) carry the matrix only

    def __setstate__(self, state):
        (matrix,) = state
        matrix.flags.writeable = False
        self.matrix = matrix
        self.is_identity = bool(np.array_equal(matrix, np.eye(4)))
        self._inverse_linear = self._max_scale = None

    @property
    def linear(self):
        """The linear part M (3, 3), a view of :attr:`matrix`."""
        return self.matrix[:3, :3]

    @property
    def offset(self):
        """The translation b (3,) (m), a view of :attr:`matrix`."""
        return self.matrix[:3, 3]

    @property
    def inverse_linear(self):
        """M^-1 (3, 3), computed on first use."""
        if self._inverse_linear is None:
            self._inverse_linear = np.linalg.inv(self.linear)
        return self._inverse_linear

    @property
    def normal_matrix(self):
        """The inverse transpose M^-T (3, 3) that maps normals."""
        return self.inverse_linear.T

    @property
    def max_scale(self):
        """The largest stretch of the map (its spectral norm): bounds how local lengths grow in the world."""
        if self._max_scale is None:
            self._max_scale = float(np.linalg.norm(self.linear, ord=2))
        return self._max_scale

    def __matmul__(self, other):
        """Composition: ``(self @ other)`` applies ``other`` first."""
        return Transform(self.matrix @ other.matrix)

    def inverse(self):
        return Transform(np.linalg.inv(self.matrix))

    def point(self, p):
        """Local points (3, m) or (3,) -> world points."""
        p = np.asarray(p, dtype=np.float64)
        return _apply(self.linear, p) + (self.offset if p.ndim == 1 else self.offset[:, None])

    def vector(self, v):
        """Local directions (3, m) or (3,) -> world directions (not renormalised)."""
        return _apply(self.linear, np.asarray(v, dtype=np.float64))

    def normal(self, n):
        """Local normals (3, m) -> unit world normals."""
        w = _apply(self.normal_matrix, np.asarray(n, dtype=np.float64))
        return w / np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])

    def to_local_point(self, p):
        """World points (3, m) or (3,) -> local points."""
        p = np.asarray(p, dtype=np.float64)
        offset = self.offset
        return _apply(self.inverse_linear, p - (offset if p.ndim == 1 else offset[:, None]))

    def to_local_vector(self, v):
        """World directions (3, m) -> local directions (not renormalised)."""
        return _apply(self.inverse_linear, np.asarray(v, dtype=np.float64))

    @property
    def origin(self):
        """The world position of the local origin (m)."""
        return self.offset.copy()

    @property
    def axis_z(self):
        """The unit world direction of the local +Z axis (observers look along its negative)."""
        z = self.linear[:, 2]
        return z / np.linalg.norm(z)


def translate(x, y, z):
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return Transform(m)


def scale(sx, sy=None, sz=None):
    sy = sx if sy is None else sy
    sz = sx if sz is None else sz
    return Transform(np.diag([sx, sy, sz, 1.0]))


def _rotation(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(4)
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return Transform(m)


def rotate_x(angle):
    """Rotation about +X by ``angle`` radians (right-handed)."""
    return _rotation(0, angle)


def rotate_y(angle):
    """Rotation about +Y by ``angle`` radians (right-handed)."""
    return _rotation(1, angle)


def rotate_z(angle):
    """Rotation about +Z by ``angle`` radians (right-handed)."""
    return _rotation(2, angle)


def look_at(position, target, up=(0.0, 0.0, 1.0)):
    """A rigid transform placing an object at ``position`` with its local -Z pointing at ``target``.

    Local +Y is as close to ``up`` as possible. Observers and cameras look along local -Z.
    """
    position = np.asarray(position, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    for name, value in (("position", position), ("target", target), ("up", np.asarray(up, dtype=np.float64))):
        if value.shape != (3,) or not np.all(np.isfinite(value)):
            raise ValueError(f"look_at: {name} must be a finite 3-vector, got {value!r}")
    forward = target - position
    if not np.linalg.norm(forward) > 0:
        raise ValueError("look_at: target must differ from position")
    z = -forward / np.linalg.norm(forward)
    up = np.asarray(up, dtype=np.float64)
    x = np.cross(up, z)
    if np.linalg.norm(x) < 1e-12:
        x = np.cross((1.0, 0.0, 0.0) if abs(z[0]) < 0.9 else (0.0, 1.0, 0.0), z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, position
    return Transform(m)
